"""The exact per-vertex search (``planner.rule1: exact``): Rule 2's best grasp force at one vertex as an SOCP.

The paper picks the best of the enumerated grasp forces at every vertex.  Over the whole applicable set
(Rule 1: ``f_h = N lambda`` inside every truncated exact cone) the best one is a convex problem in lambda,
because every margin that makes up Psi is concave in the force and ``sum_i |f_h,i|`` is convex:

- stability with minimum security omega0:  max t  s.t.  every margin of ``f_p^k + N lambda`` >= t,
  ``sum_i |N_i lambda| <= Omega_max - omega0``, lambda applicable;
- security with minimum stability psi0:    min sum_i u_i  s.t.  ``|N_i lambda| <= u_i``, every margin of
  ``f_p^k + N lambda`` >= psi0, lambda applicable;
- the closest force at a vertex (the largest signed margin, no Omega bound), for a vertex where Rule 2
  finds nothing and for the bound ``min_k max_lambda Psi``.

Margins as in ``grasp_planning.min_margin``: side ``(mu (-f_z) - |f_t|)/sqrt(1 + mu^2)`` (a second-order
cone), bottom ``f_max -+ f_z``, push ``-f_z``, SF torsion ``(mu_n (-f_z) -+ m_r)/sqrt(1 + mu_n^2)`` (linear).
The programs are solved by Clarabel over their closures (``>=`` where the printed rules say ``>``: a strict
bound that binds has no maximiser), and each answer is judged by its Psi and Omega recomputed from the
forces, not by the solver's value.

Variables ``x = (lambda (n), t, u (n_contacts))``; rows in Clarabel's form ``A x + s = b, s in K``.
"""
from __future__ import annotations

import numpy as np

from kdh_kb.errors import KdhError

FOUND_RTOL = 1e-9     # a recomputed criterion may miss its closed bound by this much of f_max (solver accuracy)


def _contact_rows(c, N_i, t_coef):
    """The margin rows of one contact for ``f = f_p + N_i lambda`` as ``s = c + E f_p - A (lambda, t)``: linear
    (A (r, n+1), c (r,), E (r, cmod)) and second-order cone (A (3, n+1), c (3,), E (3, cmod)) rows; the last
    column of A multiplies t (``t_coef``: 1 for a vertex's margins, 0 for Rule 1's ``f = N_i lambda``)."""
    z = 0 if c.model == "P" else 2
    cmod, n = N_i.shape
    e = np.eye(cmod)
    lin_A = [np.append(N_i[z], t_coef), np.append(N_i[z], t_coef), np.append(-N_i[z], t_coef)]   # push, bottom
    lin_c, lin_E = [0.0, c.f_max, c.f_max], [-e[z], -e[z], e[z]]
    if c.model == "SF":
        sn = np.sqrt(1.0 + c.mu_n**2) * t_coef
        for sign in (1.0, -1.0):                                              # mu_n (-f_z) -+ m_r >= sn t
            lin_A.append(np.append(c.mu_n * N_i[z] + sign * N_i[3], sn))
            lin_c.append(0.0)
            lin_E.append(-c.mu_n * e[z] - sign * e[3])
    soc = None
    if c.model != "P":                                                        # |f_t| <= mu (-f_z) - sigma t
        s = t_coef * np.sqrt(1.0 + c.mu_t**2)
        soc = (np.array([np.append(c.mu_t * N_i[z], s), np.append(-N_i[0], 0.0), np.append(-N_i[1], 0.0)]),
               np.zeros(3), np.array([-c.mu_t * e[z], e[0], e[1]]))
    return (np.array(lin_A), np.array(lin_c), np.array(lin_E)), soc


def vertex_program(grasp, kind, bound=0.0):
    """Clarabel data of the search at any vertex: ``A x + s = c + E f_p, s in cones``, minimise ``q^T x``.

    Parameters
    ----------
    grasp : Grasp
    kind : "stability" (max t with ``sum_i |f_h,i| <= bound``, i.e. ``bound = Omega_max - omega0``),
        "security" (min ``sum_i |f_h,i|`` with every margin ``>= bound = psi0``) or "closest" (max t)
    bound : float

    Returns
    -------
    A : sparse (rows, ndim + 1 + n_contacts);  c : array (rows,);  E : array (rows, m), so that a vertex with
    manipulation force f_p (m,) has ``b = c + E f_p``;  cones : list of Clarabel cones;  q : array (ndim + 1 +
    n_contacts,)
    """
    import clarabel
    import scipy.sparse as sp

    n, nc, m = grasp.ndim, len(grasp.contacts), grasp.m
    width = n + 1 + nc
    lin, socs = [], []                               # (A (r, width), c (r,), E (r, m)) blocks
    for c, sl in zip(grasp.contacts, grasp.slices):
        for t_coef in (1.0, 0.0):                    # the vertex's margins, then Rule 1 for f_h alone
            blocks = _contact_rows(c, grasp.N[sl], t_coef)
            for A_i, c_i, E_i in filter(None, blocks):
                A, E = np.zeros((len(A_i), width)), np.zeros((len(A_i), m))
                A[:, :n + 1] = A_i
                E[:, sl] = E_i * t_coef              # Rule 1's rows do not see f_p
                (lin if A_i is blocks[0][0] else socs).append((A, c_i, E))
    extra = np.zeros((1, width))
    if kind == "stability":                          # sum u <= Omega_max - omega0
        extra[0, n + 1:] = 1.0
        lin.append((extra, np.array([bound]), np.zeros((1, m))))
    elif kind == "security":                         # t >= psi0
        extra[0, n] = -1.0
        lin.append((extra, np.array([-bound]), np.zeros((1, m))))
    blocks = [tuple(np.concatenate(part) for part in zip(*lin))] + socs
    cones = [clarabel.NonnegativeConeT(len(blocks[0][1]))] + [clarabel.SecondOrderConeT(3)] * len(socs)
    if kind != "closest":
        for i, (c, sl) in enumerate(zip(grasp.contacts, grasp.slices)):     # |N_i lambda| <= u_i (force part)
            N_f = grasp.N[sl][: 1 if c.model == "P" else 3]
            A = np.zeros((1 + len(N_f), width))
            A[0, n + 1 + i] = -1.0
            A[1:, :n] = -N_f
            blocks.append((A, np.zeros(len(A)), np.zeros((len(A), m))))
            cones.append(clarabel.SecondOrderConeT(len(A)))
    q = np.zeros(width)
    if kind == "security":
        q[n + 1:] = 1.0
    else:
        q[n] = -1.0
    A, c, E = (np.concatenate(part) for part in zip(*blocks))
    return sp.csc_matrix(A), c, E, cones, q


def solve_vertices(grasp, F_p, kind, bound=0.0):
    """lambda of every vertex's search (``vertex_program``, built once).

    Parameters
    ----------
    grasp : Grasp
    F_p : (V, m) array, manipulation forces
    kind : str, as ``vertex_program``
    bound : float, as ``vertex_program``

    Returns
    -------
    list of (ndim,) arrays, None where the program is infeasible

    Raises
    ------
    KdhError
        When the solver stops without either answer: "no grasp force" is said only when the solver
        proved it.
    """
    from kdh_kb.optimization.socp import solve_socp  # here: Clarabel and scipy.sparse load only for rule1: exact

    A, c, E, cones, q = vertex_program(grasp, kind, bound)
    scale = max(ct.f_max for ct in grasp.contacts)
    out = []
    for f_p in np.atleast_2d(F_p):
        status, x, _, _, _ = solve_socp(A, c + E @ f_p, cones, q, x_scale=scale)
        if status not in ("optimal", "infeasible"):
            raise KdhError(f"Rule 2 ({kind} search, exact): Clarabel stopped with status {status} on the program "
                           f"of the vertex with manipulation force {np.round(f_p, 6).tolist()}; use planner.rule1: "
                           f"nested")
        out.append(x[:grasp.ndim] if status == "optimal" else None)
    return out
