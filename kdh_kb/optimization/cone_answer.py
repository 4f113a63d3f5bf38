"""The exact-cone answer (SOCP, optimization.socp) as the dispatch of optimization.optimize reports it.

The circumscribed-pyramid margin LP is solved first: its feasible set holds the exact-cone problem's, so
its optimum bounds the SOCP's (a valid cut ``t <= t_circ``), proves the SOCP bounded when it is bounded
itself, and its answer's size is the unit the cone solver works in.  The answer is then checked outside
the solver with the exact cones (optimization.check) and is ``optimal`` only when Clarabel's KKT
residuals certify it.
"""
from __future__ import annotations

import numpy as np

from kdh_kb.errors import SolverError, UnboundedError
from kdh_kb.optimization.constraints import (
    constraint_system,
    describe_row,
    margins,
    normal_force_rows,
    row_scales,
)
from kdh_kb.optimization.lexicographic import MarginSolver
from kdh_kb.optimization.result import (
    BINDING_RTOL,
    binding_list,
    checked_answer,
    success_message,
    tight_rows,
    unbounded_message,
)
from kdh_kb.optimization.socp import socp_rows, solve_socp

KKT_CERT = 1e-7     # Clarabel's relative KKT residuals below this certify the optimum


def solve_exact_cone(ctx, B, b, vertex, vertices):
    """One robust set of vertices' exact-cone problem by Clarabel, checked, labelled (or Unbounded/SolverError).

    Parameters
    ----------
    ctx : dict
        The problem of ``optimization.optimize`` (``grasp``, ``W`` (K, 6), ``cs``, ``A`` (r, ndim) = H N, ...).
    B : (k, r) array
        The vertices' right-hand sides ``g - H f_p(w)``; read only for a normal-force problem's verdict.
    b, vertex : (r,) array
        The row-wise maximum of B (``A lambda >= b``) and the vertex (index into ``W``) that sets it.
    vertices : (k,) int array

    Returns
    -------
    dict
        ``result.checked_answer``'s; "optimal" only if the KKT residuals are <= ``KKT_CERT``, else "feasible".
    """
    grasp, cs = ctx["grasp"], ctx["cs"]
    F_p = grasp.manipulation_force(ctx["W"][vertices])
    F_p = np.unique(np.round(F_p, 12), axis=0)       # repeated vertices give repeated cones
    nz = normal_force_rows(grasp, F_p, ctx["objective"]) if ctx["objective"] != "margin" else None
    scales = row_scales(cs.H @ grasp.N, (cs.g[None, :] - F_p @ cs.H.T).max(axis=0), ctx["distance"], cs.H)
    Acl, bcl, cones, q, lin = socp_rows(grasp, cs, F_p, ctx["objective"], ctx["distance"], scales, nz)
    bound = circumscribed_margin(ctx, F_p)        # bounds the SOCP; its size is the SOCP's scale
    x_scale = 1.0 if bound is None else max(float(np.abs(bound).max()), 1e-300)
    if bound is not None and ctx["objective"] == "margin":
        # t <= t_circ, implied by the cones (circumscribed_margin): Clarabel then cannot say unbounded
        Acl, bcl, cones = _margin_cut(Acl, bcl, cones, bound[-1])
    status, x, iters, t_solve, kkt = solve_socp(Acl, bcl, cones, q, x_scale=x_scale)
    if status == "unbounded":
        if bound is not None:
            raise SolverError("Clarabel reported the exact-cone problem unbounded, but the circumscribed-pyramid LP "
                              "(which bounds it) is bounded: a numerical failure of the cone solver, not of the task")
        raise UnboundedError(unbounded_message(grasp, ctx["torque_limits"]))
    if status == "infeasible" and ctx["objective"] != "margin":
        from kdh_kb.optimization.optimize import infeasible_by_margin

        return infeasible_by_margin(ctx, B, vertices)
    if status != "optimal":
        raise SolverError(f"Clarabel stopped with status {status} on the exact-cone problem")
    lam, value = x[:-1], float(x[-1])
    binding, sides = socp_binding(ctx, b, lin, scales, vertex, lam, value, F_p)
    certified = max(kkt.values()) <= KKT_CERT
    details = {"solve_time": t_solve, "kkt_residuals": kkt,
               "cone_side_margin": {grasp.contacts[i].name: m for m, i in sides}}
    res = checked_answer(ctx, ctx["A"], b, scales if ctx["objective"] == "margin" else np.zeros(len(b)), vertex, lam,
                  value, iters, details, vertices=vertices, exact_cone=True,
                  status="optimal" if certified else "feasible")
    res["binding"] = binding
    if res["success"]:
        res["message"] = (success_message(binding, value, ctx["objective"], ctx["distance"], res["status"])
                          .replace("the LP duals", "the KKT residuals") + " (exact cones)")
    elif res["status"] == "infeasible":
        parts = [describe_row(e, e["vertex"]) + f" (short by {-e['slack']:.4g} {ctx['units'][e['kind']]})"
                 for e in binding]
        res["message"] = res["reason"] = ("infeasible with exact cones: no internal force lambda meets these "
                                          "constraints together; at the least-violated lambda they miss by: "
                                          + "; ".join(parts))
    return res


def _margin_cut(Acl, bcl, cones, t_circ):
    """Clarabel's rows ``(A, b, cones)`` with the row ``t <= t_circ`` (t the last variable) added."""
    import clarabel
    import scipy.sparse as sp

    cut = np.zeros((1, Acl.shape[1]))
    cut[0, -1] = 1.0
    return (sp.vstack([Acl, sp.csc_matrix(cut)]).tocsc(), np.r_[bcl, t_circ + 1e-9 * abs(t_circ)],
            cones + [clarabel.NonnegativeConeT(1)])


def circumscribed_margin(ctx, F_p):
    """x = (lambda, t) of the margin LP over the circumscribed pyramid, in the problem's distance, or None.

    Its feasible set holds the exact-cone problem's with the same t: each pyramid side
    ``mu (-f_z) -+ f_x >= s t`` follows from the cone's ``mu (-f_z) - |f_t| >= sigma t``, because
    ``|f_x| <= |f_t|`` and the side's scale s equals the cone's sigma in either distance (``sqrt(1 + mu^2)``
    for ``force``, 1 for ``literal``); the other rows are the same rows.  So its optimum bounds the SOCP's t
    (``solve_exact_cone`` adds the cut ``t <= t_circ`` to margin problems) only when it is measured in the
    SOCP's own distance, which it is.

    Parameters
    ----------
    ctx : dict
        The problem (``grasp``, ``torque_limits``, ``distance`` are read).
    F_p : (k, m) array
        Manipulation forces of the vertices solved together, one row per vertex.

    Returns
    -------
    (ndim + 1,) array or None
        ``(lambda, t)`` at the LP's optimum; None when the LP is unbounded (it then bounds nothing).

    Raises
    ------
    SolverError
        HiGHS stopped on the LP without an answer: without the bound, an "unbounded" from the cone solver
        could not be told from a failure, so no verdict is given.
    """
    grasp = ctx["grasp"]
    cs = constraint_system(grasp, "circumscribed", ctx["torque_limits"])
    A = cs.H @ grasp.N
    b = (cs.g[None, :] - F_p @ cs.H.T).max(axis=0)
    ans = MarginSolver(lexicographic=False, warm=False).solve(A, b, row_scales(A, b, ctx["distance"], cs.H))
    if ans.status not in ("optimal", "unbounded"):
        raise SolverError(f"HiGHS stopped with status {ans.status} on the circumscribed-pyramid LP that bounds the "
                          "exact-cone problem; no exact-cone answer was attempted")
    return ans.x if ans.status == "optimal" else None


def socp_binding(ctx, b, lin, scales, vertex, lam, value, F_p):
    """The binding rows of an exact-cone answer: the linear rows plus the cone sides at the answer.

    Margin: a row or cone within ``10 BINDING_RTOL max(1, |t|)`` of t binds; normal-force: rows tight to a
    relative 1e-6 (``tight_rows``), cones with ``mu (-f_z) - |f_t| <= 1e-6 max(1, max |f_i|)``.

    Parameters
    ----------
    ctx : dict
        The problem (``grasp``, ``cs``, ``A`` (r, ndim), ``objective``, ``distance``).
    b, vertex : (r,) array
        Robust right-hand sides of ``A lambda >= b`` and the vertex that sets each.
    lin : (r_lin,) int array
        The rows of H kept linear (all but the friction sides), as ``socp_rows`` returns them.
    scales : (r,) array
        Row scales: the binding rows' distances (margin: also which rows bind).
    lam : (ndim,) array
        The answer's internal force.
    value : float
        The answer's t (margin, or largest / summed normal force).
    F_p : (k, m) array
        Manipulation forces of the vertices (the cones' points).

    Returns
    -------
    binding : list of dict
        ``optimization.result.binding_list`` entries for the linear rows, then one per tight cone (its
        ``vertex`` and ``row`` None, ``slack`` = ``mu (-f_z) - |f_t|`` at the worst vertex, force units,
        ``distance`` = the slack over ``sqrt(1 + mu^2)`` for the force distance, the slack for literal).
    sides : list of tuple
        ``(smallest cone_margins side over the vertices (force units), contact index)``, PF/SF contacts.
    """
    from kdh_kb.models.contact import cone_margins

    grasp, cs = ctx["grasp"], ctx["cs"]
    F = F_p + lam @ grasp.N.T
    sides = []
    for i, (c, sl) in enumerate(zip(grasp.contacts, grasp.slices)):
        if c.model != "P":
            m = cone_margins(c.model, F[:, sl], c.mu_t, c.mu_n, c.f_max)["side"]
            sides.append((float(np.min(m)), i))
    A_lin, b_lin = ctx["A"][lin], b[lin]
    s_lin = scales[lin] if ctx["objective"] == "margin" else np.zeros(len(lin))
    d_lin = margins(A_lin, b_lin, s_lin, lam)
    tol = BINDING_RTOL * max(1.0, abs(value)) * 10
    rows = lin[np.flatnonzero(d_lin <= value + tol)] if ctx["objective"] == "margin" else lin[
        tight_rows(A_lin, b_lin, lam, rtol=1e-6)]
    res_all = ctx["A"] @ lam - b
    binding = binding_list(rows, cs.labels, vertex, res_all, margins(ctx["A"], b, scales, lam))
    for m_side, i in sides:
        c = grasp.contacts[i]
        raw = m_side * np.sqrt(1 + c.mu_t ** 2)               # mu (-f_z) - |f_t| at the worst vertex
        d_side = raw / (np.sqrt(1 + c.mu_t ** 2) if ctx["distance"] == "force" else 1.0)
        tight = (d_side <= value + tol) if ctx["objective"] == "margin" else (
            raw <= 1e-6 * max(1.0, float(np.abs(F[:, grasp.slices[i]]).max())))
        if tight:
            binding.append({"vertex": None, "contact": c.name, "finger": c.finger, "constraint": "friction cone",
                            "kind": "friction", "slack": float(raw), "distance": float(d_side), "row": None})
    return binding, sides
