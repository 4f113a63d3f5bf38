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
from kdh_kb.optimization.check import check_forces, lp_certificate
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
VALUE_RTOL = 1e-6         # the solver's value and the one recomputed from the forces agree to this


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
    success : the forces passed the check outside the solver (optimization.check), whatever the status;
    status : what is known: ``optimal`` (certified by LP duals or SOCP KKT residuals), ``feasible`` (checked,
    not certified), ``converged`` / ``stalled`` (Hooke-Jeeves, with its gap to the exact LP in details),
    ``infeasible``, ``no feasible point found``, ``failed check``;  reason : why success is what it is.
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
    reason: str = ""

    def raise_if_infeasible(self):
        if not self.success:
            raise InfeasibleError(self.message)
        return self


def weakest_status(statuses):
    """The status of answers taken together: the least that is known of any of them."""
    order = ("stalled", "feasible", "converged", "optimal")
    return min(statuses, key=lambda st: order.index(st) if st in order else -1)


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
    return bool(np.abs(A.T @ y).max(initial=0.0) <= rtol * scale
                and b @ y > rtol * np.abs(b).max(initial=1.0) * y.sum())


def verdict(binding, units, certificate_rows=None, vertex_note=""):
    """Words for an infeasible task: which constraints cannot be met together and by how much."""
    rows = binding if certificate_rows is None else [e for e in binding if e["row"] in certificate_rows] or binding
    parts = [f"{describe_row(e, e['vertex'])} (short by {-e['slack']:.4g} {units[e['kind']]})" for e in rows]
    head = ("infeasible" + vertex_note + ": no internal force lambda meets these constraints together"
            + (" (an LP dual certificate: a non-negative combination of them reads 0 >= a positive number)"
               if certificate_rows is not None else "")
            + "; at the least-violated lambda they miss by: ")
    return head + "; ".join(parts)


STATUS_WORDS = {"optimal": "optimal (certified by the LP duals)", "feasible": "feasible (optimality not certified)",
                "converged": "converged", "stalled": "stalled"}
CHECKED = ("every vertex balanced, every force in its {cone} and every torque within its limit "
           "(checked outside the solver)")


def success_message(binding, value, objective, distance, status="optimal"):
    what = {"margin": f"margin {value:.6g} ({distance} distance)",
            "min-max-normal": f"largest normal force {value:.6g}",
            "min-sum-normal": f"sum of normal forces {value:.6g}"}[objective]
    tight = "; ".join(describe_row(e, e["vertex"]) for e in binding[:8])
    return (f"{STATUS_WORDS.get(status, status)}: {what}; binding: {tight}"
            + (f" (and {len(binding) - 8} more)" if len(binding) > 8 else ""))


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
        details, reason = res["details"], res["reason"]
    else:
        workers = solver_options.get("workers")
        if (solver == "parallel-hooke-jeeves" and solver_options.get("client") is None
                and (workers is None or workers > 1)):
            from kdh_kb.optimization.parallel_search import process_pool
            ctx["pool"] = process_pool(workers or min(8, os.cpu_count() or 1))   # kept: start-up paid once
        if solver == "hooke-jeeves" and "start" not in solver_options and objective == "margin":
            # each vertex's search starts from the robust search's end point, which holds every vertex when
            # anything does: from lambda = 0 the search stalled below 0 at 16 of the peg's 64 vertices
            robust = _solve_one(solver, ctx, B, vertices=np.arange(len(W)))
            ctx["opts"] = dict(ctx["opts"], start=np.asarray(robust["lam"], float))
        rs = [_solve_one(solver, ctx, B[k:k + 1], vertices=np.array([k])) for k in range(len(W))]
        lam = np.array([r["lam"] for r in rs]).reshape(len(W), grasp.ndim)
        F = grasp.manipulation_force(W) + lam @ grasp.N.T
        vertex_values = np.array([r["value"] for r in rs])
        worst = int(np.argmin(vertex_values)) if objective == "margin" else int(np.argmax(vertex_values))
        value = float(vertex_values[worst])
        binding = [e for r in rs for e in r["binding"]]
        failed = [k for k, r in enumerate(rs) if not r["success"]]
        success, iters = not failed, sum(r["iterations"] for r in rs)
        status = weakest_status([r["status"] for r in rs]) if success else rs[failed[0]]["status"]
        if success:
            counts = {}
            for r in rs:
                counts[r["status"]] = counts.get(r["status"], 0) + 1
            how = (f"{status} at every vertex" if len(counts) == 1 else
                   "feasible at every vertex (" + ", ".join(f"{s} at {n}" for s, n in counts.items()) + ")")
            message = f"{how}; the worst vertex is {worst}: " + rs[worst]["message"]
            reason = rs[worst]["reason"] + " at every vertex"
        else:
            message = (f"{status} at {len(failed)} of {len(W)} vertices ({failed[:10]}"
                       f"{' ...' if len(failed) > 10 else ''}); vertex {failed[0]}: " + rs[failed[0]]["message"])
            reason = message
        details = {}
    if note:
        details["note"] = note
    unbalanced, why = unbalanced_wrenches(grasp, W)
    if why:                     # no lambda helps: G f + w_ext is the same for every internal force
        success, status, message, reason = False, "infeasible", why, why
        details["unbalanced_vertices"] = unbalanced.tolist()
    return OptResult(success=success, status=status, message=message, reason=reason, lam=lam, value=float(value), F=F,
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
    if solver != "lp":
        from kdh_kb.optimization.direct_search import solve_direct_search
        return solve_direct_search(solver, ctx, A, b, s, vertex, vertices)
    x, y, iters = exact_margin(A, b, s, ctx)
    lam, value, details = x[:-1], float(x[-1]), {"duals": y}
    cert = lp_certificate(np.hstack([A, -s[:, None]]), b, -np.eye(len(x))[-1], x, y)
    if ctx["opts"].get("lexicographic", True):
        # the optimal face is often more than a point: take its lexicographic max-min point
        st, lam_lex, levels, it2 = lexicographic_margin(A, b, s, first=(x, y))
        if st == "optimal" and float(margins(A, b, s, lam_lex).min()) >= value - BINDING_RTOL * max(1, abs(value)):
            lam, iters, details["levels"] = lam_lex, iters + it2, levels
    return _result(ctx, A, b, s, vertex, lam, value, iters, details, y, vertices=vertices,
                   status="optimal" if cert[0] else "feasible")


def exact_margin(A, b, s, ctx):
    """The margin LP solved by HiGHS: (x = (lambda, t), row duals, iterations); raises when unbounded."""
    status, x, y, iters = margin_lp(A, b, s).solve()
    if status == "unbounded":
        raise UnboundedError(unbounded_message(ctx["grasp"], ctx["torque_limits"]))
    if status != "optimal":
        raise SolverError(f"HiGHS stopped with status {status} on the margin LP")
    return x, y, iters


def vertex_forces(ctx, vertices, lam):
    """Contact forces (K, m) of the vertices for one lambda."""
    grasp = ctx["grasp"]
    return grasp.manipulation_force(ctx["W"][vertices]) + np.asarray(lam, float) @ grasp.N.T


def _result(ctx, A, b, s, vertex, lam, value, iters, details, y=None, status="optimal", vertices=None,
            exact_cone=False, F=None):
    """Binding rows, the check of the forces outside the solver, status and message of an answer lambda.

    ``status`` is what the solver knows when the answer passes the check ("optimal" with a certificate,
    "feasible", "converged", "stalled"); the check alone decides success."""
    F = vertex_forces(ctx, vertices, lam) if F is None else F
    margin_obj = ctx["objective"] == "margin" and not exact_cone
    W = ctx["W"] if vertices is None else ctx["W"][vertices]      # None: every vertex
    chk = check_forces(ctx["grasp"], W, F, ctx["cs"], exact_cone=exact_cone, units=ctx["units"], H=ctx.get("H"))
    # the rows' residuals at their worst vertex, from the checked forces (= A lambda - b up to rounding)
    res = A @ lam - b if exact_cone else chk.row_residual
    d = margins(A, b, s, lam) if exact_cone else np.divide(res, s, out=np.full(len(s), np.inf), where=s > 0)
    if ctx["objective"] == "margin":
        rows = np.flatnonzero(d <= value + BINDING_RTOL * max(1.0, abs(value)))
    else:
        rows = tight_rows(A, b, lam)
    binding = binding_list(rows, ctx["cs"].labels, vertex, res, d)
    reason = chk.reason
    if chk.ok and margin_obj:
        recomputed = details["margin_recomputed"] = float(d.min(initial=np.inf))   # from the checked forces
        size = max(abs(value), float(np.abs(lam).max(initial=0.0)))
        if np.isfinite(value) and abs(recomputed - value) > VALUE_RTOL * size:
            reason = f"the solver's margin {value:.6g} disagrees with {recomputed:.6g} recomputed from the forces"
    details["check"] = reason or "passed"
    if not reason:
        cone = "exact cone" if exact_cone else f"{ctx['pyramid']} pyramid"
        return dict(lam=lam, value=value, binding=binding, success=True, status=status,
                    message=success_message(binding, value, ctx["objective"], ctx["distance"], status),
                    reason=CHECKED.format(cone=cone), iterations=iters, details=details)
    if ctx["objective"] != "margin" or value >= 0:     # the solver claimed a feasible answer
        message = f"the solver's answer fails the check outside it: {reason}"
        return dict(lam=lam, value=value, binding=binding, success=False, status="failed check", message=message,
                    reason=message, iterations=iters, details=details)
    cert = None
    if y is not None and farkas_check(A[rows], b[rows], y[rows]):
        cert = {int(j) for j in rows[np.abs(y[rows]) > 1e-9 * np.abs(y).max()]}
        details["certificate_rows"] = sorted(cert)
    message = verdict(binding, ctx["units"], cert)
    return dict(lam=lam, value=value, binding=binding, success=False, status="infeasible", message=message,
                reason=message, iterations=iters, details=details)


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
        M = np.vstack([np.hstack([A, np.zeros((len(A), 1))]), np.hstack([Nz, np.ones((len(Nz), 1))])])
        cert = lp_certificate(M, np.concatenate([b, rhs]), np.eye(len(x))[-1], x, y)
        return _result(ctx, A, b, np.zeros(len(b)), vertex, x[:-1], float(x[-1]), iters, {}, vertices=vertices,
                       status="optimal" if cert[0] else "feasible")
    if status == "unbounded":
        raise SolverError(f"the {ctx['objective']} LP is unbounded: the pushing forces can be made arbitrarily "
                          "small, which needs a contact without the push row")
    return _infeasible_by_margin(ctx, B, vertices)


def _infeasible_by_margin(ctx, B, vertices):
    """The verdict of an infeasible normal-force problem: the geometric margin LP's least-violated answer."""
    sub = dict(ctx, objective="margin", distance="geometric" if ctx["distance"] != "literal" else "literal")
    res = _solve_one("lp", sub, B, vertices)
    if res["success"]:          # a borderline task: the margin LP's answer passes the check within rounding
        res["message"] = (f"the {ctx['objective']} problem is infeasible for its solver, although the margin LP's "
                          f"answer (margin {res['value']:.4g}) passes the check: a task on the border of feasibility")
    res["success"], res["status"], res["reason"] = False, "infeasible", res["message"]
    return res


def _solve_socp(ctx, B, b, s, vertex, vertices):
    from kdh_kb.optimization.cone_answer import solve_exact_cone

    return solve_exact_cone(ctx, B, b, vertex, vertices)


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
        self.ctx = {"cs": self.cs, "objective": "margin", "distance": distance, "units": self.units,
                    "pyramid": pyramid}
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
        if y.min() < 0 and y.min() < -self.KKT_RTOL * float(np.abs(y).max()):
            return None
        r = M @ x - b
        # every row to the rounding of its own terms (a bound of 1e13 on a torque row says nothing of the others)
        if r.min() < 0 and (r < -self.KKT_RTOL * (np.abs(b) + np.abs(M) @ np.abs(x))).any():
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
        WG = W @ grasp.G_pinv.T                            # -f_p(w_k), every vertex
        B = WG @ H.T
        B += self.cs.g                                     # g - H f_p(w_k)
        which = B.argmax(axis=0)
        b = B.max(axis=0)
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
        certified = y is None or lp_certificate(M, b, self.c, x, y)[0]     # the warm answer is KKT-certified
        F = lam @ N.T - WG
        ctx = dict(self.ctx, grasp=grasp, W=W, H=H)
        r = _result(ctx, A, b, s, which, lam, value, iters, {}, y, status="optimal" if certified else "feasible",
                    F=F)
        unbalanced, why = unbalanced_wrenches(grasp, W)
        if why:
            r.update(success=False, status="infeasible", message=why, reason=why)
        rows = [e["row"] for e in r["binding"]]
        self.active = np.array(rows) if len(rows) == len(x) else None
        return OptResult(success=r["success"], status=r["status"], message=r["message"], reason=r["reason"],
                         lam=lam, value=value,
                         F=F, tau=F @ grasp.D.T, binding=r["binding"], iterations=iters,
                         time=time.perf_counter() - t0, solver="lp", objective="margin", distance=self.distance,
                         pyramid=self.pyramid, mode="robust", details={"warm": iters == 0 and y is None})
