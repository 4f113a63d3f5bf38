"""Grasp force optimisation (section 6): one dispatch point, one result type, our own exceptions.

``optimize(grasp, W, solver=..., objective=..., ...)`` chooses the internal force lambda for the
external wrenches ``W`` (K, 6) (the task polytope's vertices):

- ``mode="robust"``: one lambda for every vertex at once (rows of all vertices: ``A lambda >= max_k B[k]``);
- ``mode="per-vertex"``: one lambda per vertex, ``lam`` (K, ndim).

Objectives on the same constraints ``H (f_p + N lambda) >= g``: ``margin`` (the paper's max-min
``d(lambda)``, distance ``geometric`` (default), ``literal`` or ``force``: see optimization.constraints),
``min-max-normal`` (the smallest largest pushing force ``max_i -f_z,i``), ``min-sum-normal`` (the
smallest sum of pushing forces).  Solvers: ``lp`` (exact, HiGHS, the default), ``socp`` (exact circular
cones, Clarabel), ``hooke-jeeves`` (the paper's direct search) and ``parallel-hooke-jeeves``
(section 8: multi-start over regions, one process per region).

A task with no feasible lambda is not an exception here: the result has ``success=False``, status
``infeasible`` and a verdict in words naming the constraints that cannot be met together (from the
LP's dual certificate where there is one) at the least-violated lambda.  Callers that want an
exception call ``result.raise_if_infeasible()`` (InfeasibleError carrying the verdict).
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np

from kdh_kb.errors import GraspError, InfeasibleError, KdhError
from kdh_kb.optimization.constraints import (
    DISTANCES,
    constraint_system,
    describe_row,
    lambda_system,
    margins,
    robust_rhs,
    row_scales,
    unbalanced_wrenches,
)
from kdh_kb.optimization.lp import lexicographic_margin, margin_lp, normal_lp

SOLVERS = ("lp", "socp", "hooke-jeeves", "parallel-hooke-jeeves")
OBJECTIVES = ("margin", "min-max-normal", "min-sum-normal")
MODES = ("robust", "per-vertex")
BINDING_RTOL = 1e-6       # a row is binding when its distance is within this (relative) of the optimum
FEAS_RTOL = 1e-9          # a margin above -FEAS_RTOL * scale counts as feasible


class UnboundedError(KdhError):
    """The margin grows without bound: nothing limits the squeezing forces."""


class SolverError(KdhError):
    """A back-end solver stopped without an answer (its status is translated into words)."""


@dataclass
class OptResult:
    """The answer of every solver.

    lam : (ndim,) robust or (K, ndim) per-vertex;  F : (K, m) contact forces per vertex;
    tau : (K, n_joints) joint torques per vertex;  binding : list of dicts (vertex, contact, finger,
    constraint, slack (row residual in its own units), distance (in the chosen distance));
    value : the objective (margin, largest normal force or sum of normal forces).
    """

    success: bool
    status: str
    message: str
    lam: np.ndarray
    value: float
    F: np.ndarray
    tau: np.ndarray
    binding: list
    iterations: int
    time: float
    solver: str
    objective: str
    distance: str = "geometric"
    pyramid: str = "inscribed"
    mode: str = "robust"
    vertex_values: np.ndarray | None = None
    details: dict = field(default_factory=dict)

    def raise_if_infeasible(self):
        if not self.success:
            raise InfeasibleError(self.message)
        return self


def check_choice(name, value, allowed):
    if value not in allowed:
        raise KdhError(f"{name} must be one of {', '.join(allowed)}; got {value!r}")


def unbounded_message(grasp, torque_limits):
    open_contacts = [c.name for c in grasp.contacts if not np.isfinite(c.f_max)]
    has_tau = torque_limits and grasp.D.shape[0] and np.isfinite(np.r_[grasp.tau_min, grasp.tau_max]).any()
    why = ([f"contacts {open_contacts} have no f_max"] if open_contacts else []) + (
        [] if has_tau else ["no joint torque limits apply"])
    return ("the margin grows without bound: nothing limits the squeezing forces"
            + (f" ({', and '.join(why)})" if why else "") + "; give f_max or torque limits")


def _units(solver_options):
    u = solver_options.pop("units", None) or {}
    return {"friction": u.get("force", "force units"), "torque": u.get("moment", "moment units")}


def tight_rows(A, b, lam, rtol=BINDING_RTOL):
    """Rows with zero slack (relative to the row's own size) for the objectives without a margin."""
    size = np.maximum(1.0, np.maximum(np.abs(b), np.linalg.norm(A, axis=1) * np.linalg.norm(lam)))
    return np.flatnonzero(np.abs(A @ lam - b) <= rtol * size)


def binding_rows(d, value, tol):
    return np.flatnonzero(d <= value + tol)


def binding_list(rows, labels, vertex, res, d):
    """Binding rows as dicts: vertex, contact, finger, constraint, kind, slack (raw residual), distance."""
    out = []
    for j in rows:
        lab = labels[j]
        dj = d[j]
        out.append({"vertex": int(vertex[j]), "contact": lab["contact"], "finger": lab["finger"],
                    "constraint": lab["constraint"], "kind": lab["kind"], "slack": float(res[j]),
                    "distance": float(dj) if dj != np.inf else None, "row": int(j)})
    return out


def farkas_check(A, b, y, rtol=1e-7):
    """True if y >= 0 certifies that ``A lambda >= b`` has no solution: ``A^T y = 0`` and ``b^T y > 0``."""
    y = np.abs(y)
    if not y.any():
        return False
    scale = np.abs(A).max(initial=1.0) * y.sum()
    return bool(np.abs(A.T @ y).max(initial=0.0) <= rtol * scale and b @ y > rtol * np.abs(b).max(initial=1.0) * y.sum())


def verdict(binding, units, certificate_rows=None, vertex_note=""):
    """Words for an infeasible task: which constraints cannot be met together and by how much."""
    rows = binding if certificate_rows is None else [e for e in binding if e["row"] in certificate_rows] or binding
    parts = [f"{describe_row(e, e['vertex'])} (short by {-e['slack']:.4g} {units[e['kind']]})" for e in rows]
    head = ("infeasible" + vertex_note + ": no internal force lambda meets these constraints together"
            + (" (an LP dual certificate: a non-negative combination of them reads 0 >= a positive number)"
               if certificate_rows is not None else "")
            + "; at the least-violated lambda they miss by: ")
    return head + "; ".join(parts)


def success_message(binding, value, objective, distance):
    what = {"margin": f"margin {value:.6g} ({distance} distance)", "min-max-normal": f"largest normal force {value:.6g}",
            "min-sum-normal": f"sum of normal forces {value:.6g}"}[objective]
    tight = "; ".join(describe_row(e, e["vertex"]) for e in binding[:8])
    return f"optimal: {what}; binding: {tight}" + (f" (and {len(binding) - 8} more)" if len(binding) > 8 else "")


# -----------------------------------------------------------------------------------------------------
def optimize(grasp, W, *, solver="lp", objective="margin", distance="geometric", pyramid="inscribed",
             torque_limits=True, mode="robust", **solver_options):
    """Choose lambda for the external wrenches W (K, 6) under the constraints of section 6.

    Parameters
    ----------
    grasp : models.grasp.Grasp
    W : (K, 6) or (6,) external wrenches, object frame
    solver : "lp" | "socp" | "hooke-jeeves" | "parallel-hooke-jeeves"
    objective : "margin" | "min-max-normal" | "min-sum-normal"
    distance : "geometric" | "literal" | "force" (margin only).  The SOCP cannot measure a cone in
        lambda-space; with "geometric" it uses "force" and says so in ``details['note']``.
    pyramid : "inscribed" | "circumscribed" (LP and Hooke-Jeeves; the SOCP uses the exact cone)
    torque_limits : include the joint-torque rows (where the grasp has a hand)
    mode : "robust" | "per-vertex"
    solver_options : LP ``lexicographic`` (default True: among the optimal lambdas take the lexicographic
        max-min one, unique; False: whichever vertex of the optimal face the simplex ends on);
        Hooke-Jeeves ``step``, ``tol``, ``max_iter``, ``start``; parallel ``starts``, ``workers``,
        ``seed``; ``units`` (the task's units, for messages)

    Returns
    -------
    OptResult
    """
    check_choice("solver", solver, SOLVERS)
    check_choice("objective", objective, OBJECTIVES)
    check_choice("distance", distance, DISTANCES)
    check_choice("mode", mode, MODES)
    check_choice("pyramid", pyramid, ("inscribed", "circumscribed"))
    W = np.atleast_2d(np.asarray(W, float))
    if W.shape[1] != 6 or not np.all(np.isfinite(W)):
        raise KdhError(f"external wrenches must be finite 6-vectors, got shape {W.shape}")
    units = _units(solver_options)
    if objective != "margin" and solver in ("hooke-jeeves", "parallel-hooke-jeeves"):
        raise KdhError(f"{solver} maximises the paper's margin d(lambda) only; use --solver lp or socp "
                       f"for {objective}")
    note = None
    if solver == "socp" and distance == "geometric":
        distance = "force"
        note = ("the exact-cone SOCP measures margins in contact-force space (distance 'force'): the lambda-space "
                "distance to a circular cone is not a second-order cone constraint")
    t0 = time.perf_counter()
    cs = constraint_system(grasp, pyramid, torque_limits)
    A, B = lambda_system(grasp, W, cs)
    ctx = dict(grasp=grasp, W=W, cs=cs, A=A, B=B, objective=objective, distance=distance, units=units,
               torque_limits=torque_limits, pyramid=pyramid, opts=solver_options)
    if mode == "robust":
        res = _solve_one(solver, ctx, B, vertices=np.arange(len(W)))
        F = grasp.contact_force(W, res["lam"])
        lam, value, vertex_values = res["lam"], res["value"], None
        binding, success, status, message, iters = (res["binding"], res["success"], res["status"], res["message"],
                                                    res["iterations"])
        details = res["details"]
    else:
        workers = solver_options.get("workers")
        if (solver == "parallel-hooke-jeeves" and solver_options.get("client") is None
                and (workers is None or workers > 1)):
            from kdh_kb.optimization.parallel_search import process_pool
            ctx["pool"] = process_pool(workers or min(8, os.cpu_count() or 1))   # kept: start-up paid once
        rs = [_solve_one(solver, ctx, B[k:k + 1], vertices=np.array([k])) for k in range(len(W))]
        lam = np.array([r["lam"] for r in rs]).reshape(len(W), grasp.ndim)
        F = grasp.manipulation_force(W) + lam @ grasp.N.T
        vertex_values = np.array([r["value"] for r in rs])
        worst = int(np.argmin(vertex_values)) if objective == "margin" else int(np.argmax(vertex_values))
        value = float(vertex_values[worst])
        binding = [e for r in rs for e in r["binding"]]
        failed = [k for k, r in enumerate(rs) if not r["success"]]
        success, iters = not failed, sum(r["iterations"] for r in rs)
        status = "optimal" if success else rs[failed[0]]["status"]
        if success:
            message = f"optimal at every vertex; the worst vertex is {worst}: " + rs[worst]["message"]
        else:
            message = (f"{'infeasible' if status == 'infeasible' else 'no feasible point found'} at {len(failed)} "
                       f"of {len(W)} vertices ({failed[:10]}"
                       f"{' ...' if len(failed) > 10 else ''}); vertex {failed[0]}: " + rs[failed[0]]["message"])
        details = {}
    if note:
        details["note"] = note
    unbalanced, why = unbalanced_wrenches(grasp, W)
    if why:                     # no lambda helps: G f + w_ext is the same for every internal force
        success, status, message = False, "infeasible", why
        details["unbalanced_vertices"] = unbalanced.tolist()
    return OptResult(success=success, status=status, message=message, lam=lam, value=float(value), F=F,
                     tau=grasp.joint_torques(F), binding=binding, iterations=int(iters),
                     time=time.perf_counter() - t0, solver=solver, objective=objective, distance=distance,
                     pyramid=pyramid if solver != "socp" else "exact cone", mode=mode, vertex_values=vertex_values,
                     details=details)


def _solve_one(solver, ctx, B, vertices):
    """One problem ``A lambda >= rows of B`` (robust over the rows of B)."""
    b, which = robust_rhs(B)
    vertex = vertices[which]
    A, cs = ctx["A"], ctx["cs"]
    s = row_scales(A, b, ctx["distance"], cs.H) if ctx["objective"] == "margin" else np.zeros(len(b))
    if ctx["grasp"].ndim == 0 and ctx["distance"] == "geometric":
        s = row_scales(A, b, "force", cs.H)  # no lambda to move: measure in force space
    if solver == "socp":
        return _solve_socp(ctx, B, b, s, vertex, vertices)
    if ctx["objective"] != "margin":
        return _solve_normal(ctx, B, b, vertex, vertices)
    if solver == "lp":
        lp = margin_lp(A, b, s)
        status, x, y, iters = lp.solve()
        if status == "unbounded":
            raise UnboundedError(unbounded_message(ctx["grasp"], ctx["torque_limits"]))
        if status != "optimal":
            raise SolverError(f"HiGHS stopped with status {status} on the margin LP")
        lam, value, details = x[:-1], float(x[-1]), {"duals": y}
        if ctx["opts"].get("lexicographic", True):
            # the optimal face is often more than a point: take its lexicographic max-min point
            st, lam_lex, levels, it2 = lexicographic_margin(A, b, s, first=(x, y))
            if st == "optimal" and float(margins(A, b, s, lam_lex).min()) >= value - BINDING_RTOL * max(1, abs(value)):
                lam, iters, details["levels"] = lam_lex, iters + it2, levels
    else:
        lam, value, iters, details = _solve_hj(solver, A, b, s, ctx)
        res = _result(ctx, A, b, s, vertex, lam, value, iters, details)
        if not res["success"]:      # a direct search that ends below 0 has not shown that nothing is above 0
            res["status"] = "no feasible point found"
            res["message"] = (f"{solver} found no feasible lambda (it cannot prove infeasibility: the exact LP can, "
                              f"run --solver lp); at its best point these constraints miss by: "
                              + res["message"].split("they miss by: ", 1)[-1])
        return res
    return _result(ctx, A, b, s, vertex, lam, value, iters, details, y)


def _result(ctx, A, b, s, vertex, lam, value, iters, details, y=None, status=None):
    """Binding rows, feasibility and the message (or the verdict) of an answer lambda."""
    res = A @ lam - b
    pos = s > 0
    d = np.full(len(b), np.inf)
    d[pos] = res[pos] / s[pos]
    b_scale = max(1.0, float(np.abs(b).max(initial=0.0)))
    if ctx["objective"] == "margin":
        rows = np.flatnonzero(d <= value + BINDING_RTOL * max(1.0, abs(value)))
        feasible = value >= -FEAS_RTOL * b_scale or bool(res.min(initial=0.0) >= -FEAS_RTOL * b_scale)
    else:
        rows = tight_rows(A, b, lam)
        feasible = bool(res.min(initial=0.0) >= -FEAS_RTOL * b_scale)
    binding = binding_list(rows, ctx["cs"].labels, vertex, res, d)
    if feasible:
        message = success_message(binding, value, ctx["objective"], ctx["distance"])
        return dict(lam=lam, value=value, binding=binding, success=True, status=status or "optimal",
                    message=message, iterations=iters, details=details)
    cert = None
    if y is not None and farkas_check(A[rows], b[rows], y[rows]):
        cert = {int(j) for j in rows[np.abs(y[rows]) > 1e-9 * np.abs(y).max()]}
        details["certificate_rows"] = sorted(cert)
    message = verdict(binding, ctx["units"], cert)
    return dict(lam=lam, value=value, binding=binding, success=False, status="infeasible", message=message,
                iterations=iters, details=details)


def _search_box(A, b, s):
    """A box for the search: centre 0, half-width the distance of the origin to the farthest row plane."""
    norms = np.linalg.norm(A, axis=1)
    ok = norms > 0
    R = float(np.max(np.abs(b[ok]) / norms[ok], initial=1.0)) if ok.any() else 1.0
    return np.zeros(A.shape[1]), max(R, 1.0)


def _solve_hj(solver, A, b, s, ctx):
    from kdh_kb.optimization.constraints import margin_function
    from kdh_kb.optimization.hooke_jeeves import hooke_jeeves
    from kdh_kb.optimization.parallel_search import parallel_hooke_jeeves

    opts = dict(ctx["opts"])
    center, R = _search_box(A, b, s)
    step = float(opts.get("step", R / 4))
    tol = float(opts.get("tol", 1e-9 * R))
    max_iter = int(opts.get("max_iter", 5000))   # a search creeping along a kink can use them all
    if solver == "hooke-jeeves":
        start = np.asarray(opts.get("start", np.zeros(A.shape[1])), float)
        if start.shape != (A.shape[1],):
            raise KdhError(f"the Hooke-Jeeves start must have ndim = {A.shape[1]} numbers, got {start.tolist()}")
        r = hooke_jeeves(margin_function(A, b, s), start, step=step, tol=tol, max_iter=max_iter)
        details = {"evaluations": r.evaluations, "reason": r.reason, "start": start}
        value, lam, iters = r.value, r.x, r.iterations
    else:
        from kdh_kb.optimization.lp import margin_lp

        lp_status, lp_x = margin_lp(A, b, s).solve()[:2]     # the exact optimum: gap and stalled starts
        optimum = float(lp_x[-1]) if lp_status == "optimal" else np.nan
        out = parallel_hooke_jeeves(A, b, s, center=center, half_width=R, starts=int(opts.get("starts", 8)),
                                    workers=opts.get("workers"), seed=int(opts.get("seed", 0)), step=step, tol=tol,
                                    max_iter=max_iter, pool=ctx.get("pool"), client=opts.get("client"),
                                    optimum=optimum if np.isfinite(optimum) else None)
        lam, value, iters = out.pop("x"), out.pop("value"), out.pop("iterations")
        details = out
    if not np.isfinite(value) or value > 1e6 * R * max(1.0, np.abs(s).max(initial=1.0)):
        raise UnboundedError(unbounded_message(ctx["grasp"], ctx["torque_limits"]))
    return lam, value, iters, details


def normal_rows(grasp, F_p, objective):
    """Normal-force rows ``Nz lambda + t >= rhs`` (robust over the rows of F_p (K, m))."""
    z = [sl.start + (0 if c.model == "P" else 2) for c, sl in zip(grasp.contacts, grasp.slices)]
    Nz = grasp.N[z]                    # f_z,i = f_pz,i + Nz_i lambda
    rhs = -F_p[:, z]                   # -f_z,i <= t  <=>  Nz_i lambda + t >= -f_pz,i
    if objective == "min-sum-normal":
        return Nz.sum(axis=0, keepdims=True), rhs.sum(axis=1, keepdims=True).max(axis=0)
    return Nz, rhs.max(axis=0)


def _solve_normal(ctx, B, b, vertex, vertices):
    grasp, A = ctx["grasp"], ctx["A"]
    F_p = grasp.manipulation_force(ctx["W"][vertices])
    Nz, rhs = normal_rows(grasp, F_p, ctx["objective"])
    lp = normal_lp(A, b, Nz, rhs)
    status, x, y, iters = lp.solve()
    if status == "optimal":
        return _result(ctx, A, b, np.zeros(len(b)), vertex, x[:-1], float(x[-1]), iters, {})
    if status == "unbounded":
        raise SolverError(f"the {ctx['objective']} LP is unbounded: the pushing forces can be made arbitrarily "
                          "small, which needs a contact without the push row")
    return _infeasible_by_margin(ctx, B, vertices)


def _infeasible_by_margin(ctx, B, vertices):
    """The verdict of an infeasible normal-force problem: the geometric margin LP's least-violated answer."""
    sub = dict(ctx, objective="margin", distance="geometric" if ctx["distance"] != "literal" else "literal")
    res = _solve_one("lp", sub, B, vertices)
    res["success"], res["status"] = False, "infeasible"
    return res


def _solve_socp(ctx, B, b, s, vertex, vertices):
    from kdh_kb.optimization.socp import socp_rows, solve_socp

    grasp, cs = ctx["grasp"], ctx["cs"]
    F_p = grasp.manipulation_force(ctx["W"][vertices])
    F_p = np.unique(np.round(F_p, 12), axis=0)       # repeated vertices give repeated cones
    nz = normal_rows(grasp, F_p, ctx["objective"]) if ctx["objective"] != "margin" else None
    scales = row_scales(cs.H @ grasp.N, (cs.g[None, :] - F_p @ cs.H.T).max(axis=0), ctx["distance"], cs.H)
    Acl, bcl, cones, q, lin = socp_rows(grasp, cs, F_p, ctx["objective"], ctx["distance"], scales, nz)
    status, x, iters, t_solve = solve_socp(Acl, bcl, cones, q)
    if status == "unbounded":
        raise UnboundedError(unbounded_message(grasp, ctx["torque_limits"]))
    if status == "infeasible" and ctx["objective"] != "margin":
        return _infeasible_by_margin(ctx, B, vertices)
    if status != "optimal":
        raise SolverError(f"Clarabel stopped with status {status} on the exact-cone problem")
    lam, value = x[:-1], float(x[-1])
    # report the rows of the pyramid system plus the exact cone margins at the answer
    F = F_p + lam @ grasp.N.T
    from kdh_kb.models.contact import cone_margins
    sides = []
    for i, (c, sl) in enumerate(zip(grasp.contacts, grasp.slices)):
        if c.model != "P":
            m = cone_margins(c.model, F[:, sl], c.mu_t, c.mu_n, c.f_max)["side"]
            sides.append((float(np.min(m)), i))
    lin_mask = np.zeros(len(b), bool)
    lin_mask[lin] = True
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
    details = {"solve_time": t_solve, "cone_side_margin": {grasp.contacts[i].name: m for m, i in sides}}
    if value >= -FEAS_RTOL * max(1.0, np.abs(bcl).max(initial=0.0)) or ctx["objective"] != "margin":
        message = success_message(binding, value, ctx["objective"], ctx["distance"]) + " (exact cones)"
        return dict(lam=lam, value=value, binding=binding, success=True, status="optimal", message=message,
                    iterations=iters, details=details)
    parts = [describe_row(e, e["vertex"]) + f" (short by {-e['slack']:.4g} {ctx['units'][e['kind']]})"
             for e in binding]
    return dict(lam=lam, value=value, binding=binding, success=False, status="infeasible",
                message="infeasible with exact cones: no internal force lambda meets these constraints together; "
                        "at the least-violated lambda they miss by: " + "; ".join(parts),
                iterations=iters, details=details)


# -----------------------------------------------------------------------------------------------------
class MarginStream:
    """The robust margin LP built once for a grasp's structure, re-solved fast for changing grasps.

    The structure (contacts, models, friction coefficients, fingers, joints, the rows kept) is fixed at
    construction; each ``solve(grasp, W)`` takes a grasp of the same structure (new G, N, D from a
    motion step) and the wrenches W (K, 6), rebuilds ``A = H N`` and ``b = max_k (g - H f_p(w_k))``
    with a few numpy products and solves the margin LP:

    1. warm active set: the ndim + 1 rows binding at the previous optimum give a square system
       ``[A_J, -s_J] x = b_J``; its solution is accepted only if it is certified optimal (every row
       ``A lambda - s t >= b`` holds and the multipliers of J are non-negative: the LP's KKT conditions),
       which is exact, not an approximation;
    2. otherwise HiGHS: the new values are passed to the model built once and the dual simplex restarts
       from the previous optimal basis.

    Use it for the motion simulator::

        stream = MarginStream(task.grasp)
        for grasp_t, W_t in steps:
            r = stream.solve(grasp_t, W_t)      # r.lam, r.F (K, m), r.tau, r.value, r.success

    ``stream.warm_hits`` / ``stream.solves`` count the certified warm answers; ``warm=False`` always
    calls HiGHS.  Only the margin objective
    with the LP; the result's binding rows and message are as for ``optimize``.
    """

    KKT_RTOL = 1e-9

    def __init__(self, grasp, *, distance="geometric", pyramid="inscribed", torque_limits=True, units=None,
                 warm=True):
        check_choice("distance", distance, DISTANCES)
        self.distance, self.pyramid, self.torque_limits, self.warm = distance, pyramid, torque_limits, warm
        self.cs = constraint_system(grasp, pyramid, torque_limits)
        self.nf = len(self.cs.friction_rows)
        self.t_joint = self.cs.torque_joint[self.nf:]
        self.t_sign = self.cs.torque_sign[self.nf:, None]
        self.signature = self._signature(grasp)
        self.units = _units({"units": units})
        self.ctx = {"cs": self.cs, "objective": "margin", "distance": distance, "units": self.units}
        self.lp = None
        self.H = self.cs.H.copy()
        self.c = np.zeros(grasp.ndim + 1)
        self.c[-1] = -1.0
        self.active = None
        self.solves = self.warm_hits = 0

    @staticmethod
    def _signature(grasp):
        return (tuple((c.model, c.mu_t, c.mu_n, c.f_max, c.finger) for c in grasp.contacts), grasp.m, grasp.ndim,
                grasp.D.shape)

    def _warm(self, M, b):
        """Certified optimum from the previous active set, or None."""
        J = self.active
        if J is None or not self.warm:
            return None
        M_J = M[J]
        try:
            M_J_inv = np.linalg.inv(M_J)
        except np.linalg.LinAlgError:
            return None
        x = M_J_inv @ b[J]
        y = self.c @ M_J_inv                          # c = M_J^T y; optimal for min c^T x iff y >= 0
        tol = self.KKT_RTOL * max(1.0, float(np.abs(b).max()))
        if (M @ x - b).min() < -tol or y.min() < -self.KKT_RTOL * max(1.0, float(np.abs(y).max())):
            return None
        return x

    def solve(self, grasp, W):
        """Re-solve for a grasp of the same structure; returns OptResult (robust mode)."""
        t0 = time.perf_counter()
        if grasp.m != self.H.shape[1] or grasp.ndim != self.signature[2] or grasp.D.shape != self.signature[3]:
            raise GraspError("MarginStream: the grasp's structure changed (contacts, models, ndim or joints); "
                             "build a new stream")
        W = np.atleast_2d(W)
        H = self.H
        if len(self.t_joint):
            H[self.nf:] = self.t_sign * grasp.D[self.t_joint]
        N = grasp.N
        A = H @ N
        F_p = W @ (-grasp.G_pinv.T)
        B = self.cs.g + W @ (H @ grasp.G_pinv).T           # g - H f_p(w_k), every vertex
        which = B.argmax(axis=0)
        b = B[which, np.arange(B.shape[1])]
        s = row_scales(A, b, self.distance, H)
        M = np.empty((A.shape[0], A.shape[1] + 1))
        M[:, :-1] = A
        M[:, -1] = -s
        self.solves += 1
        x = self._warm(M, b)
        y = None
        if x is not None:
            self.warm_hits += 1
            iters = 0
        else:
            if self.lp is None:
                from kdh_kb.optimization.lp import HighsLP
                self.lp = HighsLP(M, b, self.c)
            else:
                self.lp.set_matrix(M, b)
            status, x, y, iters = self.lp.solve()
            if status == "unbounded":
                raise UnboundedError(unbounded_message(grasp, self.torque_limits))
            if status != "optimal":
                raise SolverError(f"HiGHS stopped with status {status} on the margin LP")
        lam, value = x[:-1], float(x[-1])
        r = _result(self.ctx, A, b, s, which, lam, value, iters, {}, y)
        unbalanced, why = unbalanced_wrenches(grasp, W)
        if why:
            r.update(success=False, status="infeasible", message=why)
        rows = [e["row"] for e in r["binding"]]
        self.active = np.array(rows) if len(rows) == len(x) else None
        F = F_p + lam @ N.T
        return OptResult(success=r["success"], status=r["status"], message=r["message"], lam=lam, value=value,
                         F=F, tau=F @ grasp.D.T, binding=r["binding"], iterations=iters,
                         time=time.perf_counter() - t0, solver="lp", objective="margin", distance=self.distance,
                         pyramid=self.pyramid, mode="robust", details={"warm": iters == 0 and y is None})
