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
from kdh_kb.optimization.socp import solve_socp

FOUND_RTOL = 1e-9     # a recomputed criterion may miss its closed bound by this much of f_max (solver accuracy)


def _contact_rows(c, N_i, f_p, t_coef, sigma_side):
    """The margin rows of one contact for ``f = f_p + N_i lambda``: (linear A (r, n+1), b (r,), SOC blocks
    [(A (3, n+1), b (3,))]); the last column multiplies t (``t_coef`` on the linear rows)."""
    z = 0 if c.model == "P" else 2
    Nz, fz = N_i[z], f_p[z]
    lin_A = [np.r_[Nz, t_coef], np.r_[Nz, t_coef], np.r_[-Nz, t_coef]]        # push, bottom (two sides)
    lin_b = [-fz, c.f_max - fz, c.f_max + fz]
    if c.model == "SF":
        sn = np.sqrt(1.0 + c.mu_n**2) if t_coef else 0.0
        for sign in (1.0, -1.0):                                              # mu_n (-f_z) -+ m_r >= sn t
            lin_A.append(np.r_[c.mu_n * Nz + sign * N_i[3], sn])
            lin_b.append(-c.mu_n * fz - sign * f_p[3])
    socs = []
    if c.model != "P":                                                        # |f_t| <= mu (-f_z) - sigma t
        s = sigma_side * np.sqrt(1.0 + c.mu_t**2)
        socs.append((np.array([np.r_[c.mu_t * Nz, s], np.r_[-N_i[0], 0.0], np.r_[-N_i[1], 0.0]]),
                     np.array([-c.mu_t * fz, f_p[0], f_p[1]])))
    return np.array(lin_A), np.array(lin_b), socs


def vertex_program(grasp, f_p, kind, bound=0.0):
    """Clarabel data of one vertex's search.

    Parameters
    ----------
    grasp : Grasp
    f_p : array (m,) manipulation force of the vertex
    kind : "stability" (max t with ``sum_i |f_h,i| <= bound``, i.e. ``bound = Omega_max - omega0``),
        "security" (min ``sum_i |f_h,i|`` with every margin ``>= bound = psi0``) or "closest" (max t)
    bound : float

    Returns
    -------
    A : sparse (rows, ndim + 1 + n_contacts);  b : array (rows,);  cones : list of Clarabel cones;
    q : array (ndim + 1 + n_contacts,) the linear objective (minimised)
    """
    import clarabel
    import scipy.sparse as sp

    n, nc = grasp.ndim, len(grasp.contacts)
    width = n + 1 + nc
    lin_A, lin_b, socs = [], [], []
    for c, sl in zip(grasp.contacts, grasp.slices):
        N_i = grasp.N[sl]
        for f, t_coef in ((f_p[sl], 1.0), (np.zeros(len(N_i)), 0.0)):        # the vertex, then Rule 1 for f_h
            A, b, blocks = _contact_rows(c, N_i, f, t_coef, t_coef)
            lin_A.append(A)
            lin_b.append(b)
            socs += blocks
    lin_A = np.hstack([np.vstack(lin_A), np.zeros((sum(len(b) for b in lin_b), nc))])
    lin_b = np.concatenate(lin_b)
    extra_A, extra_b = [], []
    if kind == "stability":                       # sum u <= Omega_max - omega0
        extra_A.append(np.r_[np.zeros(n + 1), np.ones(nc)])
        extra_b.append(bound)
    elif kind == "security":                      # t >= psi0
        extra_A.append(np.r_[np.zeros(n), -1.0, np.zeros(nc)])
        extra_b.append(-bound)
    blocks_A = [np.vstack([lin_A] + [np.atleast_2d(a) for a in extra_A])]
    blocks_b = [np.r_[lin_b, extra_b]]
    cones = [clarabel.NonnegativeConeT(len(blocks_b[0]))]
    for A, b in socs:
        blocks_A.append(np.hstack([A, np.zeros((3, nc))]))
        blocks_b.append(b)
        cones.append(clarabel.SecondOrderConeT(3))
    if kind != "closest":
        for i, (c, sl) in enumerate(zip(grasp.contacts, grasp.slices)):     # |N_i lambda| <= u_i (force part)
            N_f = grasp.N[sl][: 1 if c.model == "P" else 3]
            u = np.zeros((1, width))
            u[0, n + 1 + i] = -1.0
            blocks_A.append(np.vstack([u, np.hstack([-N_f, np.zeros((len(N_f), 1 + nc))])]))
            blocks_b.append(np.zeros(1 + len(N_f)))
            cones.append(clarabel.SecondOrderConeT(1 + len(N_f)))
    q = np.zeros(width)
    if kind == "security":
        q[n + 1:] = 1.0
    else:
        q[n] = -1.0
    return sp.csc_matrix(np.vstack(blocks_A)), np.concatenate(blocks_b), cones, q


def solve_vertex(grasp, f_p, kind, bound=0.0):
    """lambda (ndim,) of one vertex's search (``vertex_program``), or None where the program is infeasible.

    Raises KdhError when the solver stops without either answer: "no grasp force" is said only when the
    solver proved it."""
    A, b, cones, q = vertex_program(grasp, f_p, kind, bound)
    scale = max(c.f_max for c in grasp.contacts)
    status, x, _, _, _ = solve_socp(A, b, cones, q, x_scale=scale)
    if status == "infeasible":
        return None
    if status != "optimal":
        raise KdhError(f"Rule 2 ({kind} search, exact): Clarabel stopped with status {status} on the program of "
                       f"the vertex with manipulation force {np.round(f_p, 6).tolist()}; use planner.rule1: nested")
    return x[:grasp.ndim]
