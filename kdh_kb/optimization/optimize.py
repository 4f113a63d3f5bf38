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

The back-ends sit in one registry, ``BACKENDS`` (name -> :class:`Backend`: the objectives it optimises and
its function), filled by :func:`register_solver`; :func:`solve_problem` is the one dispatch point and every
back-end's answer is made by ``optimization.result.checked_answer``.  The margin LP is solved by
``optimization.lexicographic.MarginSolver``, the same code ``MarginStream`` (optimization.stream) re-solves
warm along a motion, so both give the same lambda (the lexicographic max-min point) for the same grasp.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from kdh_kb.errors import KdhError, SolverError, UnboundedError
from kdh_kb.optimization.check import lp_certificate
from kdh_kb.optimization.constraints import (
    DISTANCES,
    constraint_system,
    lambda_system,
    normal_force_rows,
    refuse_bad_wrenches,
    robust_rhs,
    row_scales,
    unbalanced_wrenches,
)
from kdh_kb.optimization.lexicographic import MarginSolver
from kdh_kb.optimization.lp import normal_lp
from kdh_kb.optimization.margin_answer import exact_margin, margin_answer
from kdh_kb.optimization.result import (
    OptResult,
    check_choice,
    checked_answer,
    message_units,
    weakest_status,
)
from kdh_kb.optimization.stream import MarginStream

__all__ = ["BACKENDS", "DISTANCES", "MODES", "OBJECTIVES", "SOLVERS", "MarginStream", "OptResult", "SolverError",
           "UnboundedError", "checked_answer", "exact_margin", "optimize", "register_solver", "solve_problem"]

OBJECTIVES = ("margin", "min-max-normal", "min-sum-normal")
MODES = ("robust", "per-vertex")
PYRAMID_CHOICES = ("inscribed", "circumscribed")
SOCP_NOTE = ("the exact-cone SOCP measures margins in contact-force space (distance 'force'): the lambda-space "
             "distance to a circular cone is not a second-order cone constraint")


@dataclass(frozen=True)
class Backend:
    """A solver of the dispatch.

    name : what ``solver=`` says;  objectives : the objectives it optimises;
    solve : ``solve(problem, B, b, s, vertex, vertices) -> answer`` (the dict of ``checked_answer``) for the
    rows ``A lambda >= b`` (b (r,) the row-wise maximum of B (k, r) over the problem's vertices ``vertices``
    (k,), ``vertex`` (r,) the vertex of each row) and the row scales s (r,)
    """

    name: str
    objectives: tuple
    solve: Callable


BACKENDS: dict[str, Backend] = {}


def register_solver(name, objectives):
    """Add a back-end to the dispatch (a decorator of its solve function).

    Parameters
    ----------
    name : str, what ``solver=`` will say
    objectives : iterable of str, the objectives it optimises

    Returns
    -------
    callable
        the decorator: it registers ``solve`` under ``name`` and returns it unchanged
    """
    def add(solve):
        BACKENDS[name] = Backend(name, tuple(objectives), solve)
        return solve
    return add


@register_solver("lp", OBJECTIVES)
def _solve_lp(problem, B, b, s, vertex, vertices):
    """The ``lp`` back-end (arguments and answer: :class:`Backend`): the margin LP's lexicographic max-min point
    by a fresh :class:`MarginSolver`, or the normal-force LP."""
    if problem["objective"] != "margin":
        return solve_normal(problem, B, b, vertex, vertices)
    solver = MarginSolver(lexicographic=problem["opts"].get("lexicographic", True), warm=False)
    return margin_answer(problem, solver, b, s, vertex, vertices)


@register_solver("socp", OBJECTIVES)
def _solve_socp(problem, B, b, s, vertex, vertices):
    """The ``socp`` back-end (arguments and answer: :class:`Backend`): exact cones, optimization.cone_answer."""
    from kdh_kb.optimization.cone_answer import solve_exact_cone

    return solve_exact_cone(problem, B, b, vertex, vertices)


@register_solver("hooke-jeeves", ("margin",))
def _solve_hooke_jeeves(problem, B, b, s, vertex, vertices):
    """The ``hooke-jeeves`` back-end (arguments and answer: :class:`Backend`): optimization.direct_search."""
    from kdh_kb.optimization.direct_search import solve_direct_search

    return solve_direct_search("hooke-jeeves", problem, problem["A"], b, s, vertex, vertices)


@register_solver("parallel-hooke-jeeves", ("margin",))
def _solve_parallel_hooke_jeeves(problem, B, b, s, vertex, vertices):
    """The ``parallel-hooke-jeeves`` back-end (arguments and answer: :class:`Backend`): multi-start over regions."""
    from kdh_kb.optimization.direct_search import solve_direct_search

    return solve_direct_search("parallel-hooke-jeeves", problem, problem["A"], b, s, vertex, vertices)


SOLVERS = tuple(BACKENDS)


def solve_problem(problem, solver, B, vertices):
    """The one dispatch point: the problem ``A lambda >= rows of B`` (robust over the rows of B) by ``solver``.

    Parameters
    ----------
    problem : dict, the problem (``grasp``, ``W``, ``cs``, ``A`` (r, ndim), the choices, ``opts``)
    solver : str, a name of ``BACKENDS``
    B : (k, r) array, the right-hand sides of the k vertices taken
    vertices : (k,) int array, which vertices of the problem's W those are

    Returns
    -------
    dict, the back-end's answer (``checked_answer``)
    """
    b, which = robust_rhs(B)
    vertex = vertices[which]
    A, cs = problem["A"], problem["cs"]
    s = row_scales(A, b, problem["distance"], cs.H) if problem["objective"] == "margin" else np.zeros(len(b))
    if problem["grasp"].ndim == 0 and problem["distance"] == "geometric":
        s = row_scales(A, b, "force", cs.H)  # no lambda to move: measure in force space
    return BACKENDS[solver].solve(problem, B, b, s, vertex, vertices)


# -----------------------------------------------------------------------------------------------------
def optimize(grasp, W, *, solver="lp", objective="margin", distance="geometric", pyramid="inscribed",
             torque_limits=True, mode="robust", **solver_options):
    """Choose lambda for the external wrenches W (K, 6) under the constraints of section 6.

    Parameters
    ----------
    grasp : models.grasp.Grasp
    W : (K, 6) or (6,) external wrenches, object frame
    solver : a name of ``BACKENDS``: "lp" | "socp" | "hooke-jeeves" | "parallel-hooke-jeeves"
    objective : "margin" | "min-max-normal" | "min-sum-normal"
    distance : "geometric" | "literal" | "force" (margin only).  The SOCP cannot measure a cone in
        lambda-space; with "geometric" it uses "force" and says so in ``details['note']``.
    pyramid : "inscribed" | "circumscribed" (LP and Hooke-Jeeves; the SOCP uses the exact cone)
    torque_limits : include the joint-torque rows (where the grasp has a hand)
    mode : "robust" | "per-vertex"
    solver_options : LP ``lexicographic`` (default True: among the optimal lambdas take the lexicographic
        max-min point, unique; False: whichever vertex of the optimal face the simplex ends on);
        Hooke-Jeeves ``step``, ``tol``, ``max_iter``, ``start``; parallel ``starts``, ``workers``,
        ``seed``; ``units`` (the task's units, for messages)

    Returns
    -------
    OptResult
    """
    W = check_arguments(W, solver, objective, distance, mode, pyramid)
    refuse_non_finite_grasp(grasp)
    units = message_units(solver_options)
    note = None
    if solver == "socp" and distance == "geometric":
        distance, note = "force", SOCP_NOTE
    t0 = time.perf_counter()
    cs = constraint_system(grasp, pyramid, torque_limits)
    A, B = lambda_system(grasp, W, cs)
    problem = dict(grasp=grasp, W=W, cs=cs, A=A, B=B, objective=objective, distance=distance, units=units,
                   torque_limits=torque_limits, pyramid=pyramid, opts=solver_options)
    if mode == "robust":
        res = solve_problem(problem, solver, B, np.arange(len(W)))
        lam, vertex_values, F = res["lam"], None, grasp.contact_force(W, res["lam"])
    else:
        res, lam, vertex_values = per_vertex(problem, solver)
        F = grasp.manipulation_force(W) + lam @ grasp.N.T
    details = res["details"]
    if note:
        details["note"] = note
    unbalanced, why = unbalanced_wrenches(grasp, W)
    if why:                     # no lambda helps: G f + w_ext is the same for every internal force
        res.update(success=False, status="infeasible", message=why, reason=why)
        details["unbalanced_vertices"] = unbalanced.tolist()
    return OptResult(success=res["success"], status=res["status"], message=res["message"], reason=res["reason"],
                     lam=lam, value=float(res["value"]), F=F, tau=grasp.joint_torques(F), binding=res["binding"],
                     iterations=int(res["iterations"]), time=time.perf_counter() - t0, solver=solver,
                     objective=objective, distance=distance, pyramid=pyramid if solver != "socp" else "exact cone",
                     mode=mode, vertex_values=vertex_values, details=details)


def refuse_non_finite_grasp(grasp):
    """Refuse a grasp whose grip matrix G, null basis N or torque matrix D holds NaN or infinity, naming
    the entry (a solver would fail on it without saying why, and a check's tolerance would be infinite).

    Parameters
    ----------
    grasp : models.grasp.Grasp

    Raises
    ------
    KdhError
        the first entry that is not finite, with its contact (and joint, for D)
    """
    for name, M in (("grip matrix G", grasp.G), ("null-space basis N", grasp.N), ("torque matrix D", grasp.D)):
        if not np.isfinite(M).all():
            i, j = np.argwhere(~np.isfinite(M))[0]
            component = i if name.startswith("null") else j            # N's rows, G's and D's columns
            contact = next(c.name for c, sl in zip(grasp.contacts, grasp.slices) if sl.start <= component < sl.stop)
            joint = f"joint {i}, " if name.startswith("torque") else ""
            raise KdhError(f"the grasp's {name} holds {M[i, j]} at row {i}, column {j} ({joint}a force component "
                           f"of contact {contact}): its geometry or kinematics gave a number that is not finite")


def check_arguments(W, solver, objective, distance, mode, pyramid):
    """The choices checked against what the dispatch offers; W as a finite (K, 6) array.

    Parameters
    ----------
    W : (K, 6) or (6,) array, the external wrenches
    solver, objective, distance, mode, pyramid : str, the choices of ``optimize()``

    Returns
    -------
    (K, 6) array

    Raises
    ------
    KdhError
        a choice that is not offered, an objective the solver does not optimise, or wrenches that are not
        finite 6-vectors
    """
    check_choice("solver", solver, tuple(BACKENDS))
    check_choice("objective", objective, OBJECTIVES)
    check_choice("distance", distance, DISTANCES)
    check_choice("mode", mode, MODES)
    check_choice("pyramid", pyramid, PYRAMID_CHOICES)
    if objective not in BACKENDS[solver].objectives:
        raise KdhError(f"{solver} maximises the paper's margin d(lambda) only; use --solver lp or socp "
                       f"for {objective}")
    W = np.atleast_2d(np.asarray(W, float))
    refuse_bad_wrenches(W)
    return W


def per_vertex(problem, solver):
    """One lambda per vertex, each vertex's problem solved by ``solver``.

    Parameters
    ----------
    problem : dict, the problem of ``optimize()`` (``W`` (K, 6), ``B`` (K, r), ``opts``, ...)
    solver : str, a name of ``BACKENDS``

    Returns
    -------
    (the answer taken together (dict, :func:`combined_answer`), lam (K, ndim) array, the vertices' values (K,) array)
    """
    W, opts = problem["W"], problem["opts"]
    workers = opts.get("workers")
    if solver == "parallel-hooke-jeeves" and opts.get("client") is None and (workers is None or workers > 1):
        from kdh_kb.optimization.parallel_search import process_pool
        problem["pool"] = process_pool(workers or min(8, os.cpu_count() or 1))   # kept: start-up paid once
    if solver == "hooke-jeeves" and "start" not in opts and problem["objective"] == "margin":
        # each vertex's search starts from the robust search's end point, which holds every vertex when
        # anything does: from lambda = 0 the search stalled below 0 at 16 of the peg's 64 vertices
        robust = solve_problem(problem, solver, problem["B"], np.arange(len(W)))
        problem["opts"] = dict(opts, start=np.asarray(robust["lam"], float))
    if getattr(problem.get("pool"), "_max_workers", 1) > 1:     # whole vertices to each worker process
        from kdh_kb.optimization.direct_search import solve_vertices
        rs = solve_vertices(problem, solver)
    else:
        rs = [solve_problem(problem, solver, problem["B"][k:k + 1], np.array([k])) for k in range(len(W))]
    lam = np.array([r["lam"] for r in rs]).reshape(len(W), problem["grasp"].ndim)
    values = np.array([r["value"] for r in rs])
    return combined_answer(rs, values, problem["objective"]), lam, values


def combined_answer(rs, values, objective):
    """The per-vertex answers taken together: the worst vertex's value, every binding row, the weakest status.

    Parameters
    ----------
    rs : list of K dicts, the vertices' answers (``checked_answer``)
    values : (K,) array, their objective values
    objective : str, "margin" (the worst is the smallest) or a normal-force objective (the largest)

    Returns
    -------
    dict
        success, status, message, reason, value, binding, iterations, details
    """
    worst = int(np.argmin(values)) if objective == "margin" else int(np.argmax(values))
    failed = [k for k, r in enumerate(rs) if not r["success"]]
    status = weakest_status([r["status"] for r in rs]) if not failed else rs[failed[0]]["status"]
    if not failed:
        counts = {}
        for r in rs:
            counts[r["status"]] = counts.get(r["status"], 0) + 1
        how = (f"{status} at every vertex" if len(counts) == 1 else
               "feasible at every vertex (" + ", ".join(f"{s} at {n}" for s, n in counts.items()) + ")")
        message = f"{how}; the worst vertex is {worst}: " + rs[worst]["message"]
        reason = rs[worst]["reason"] + " at every vertex"
    else:
        message = (f"{status} at {len(failed)} of {len(rs)} vertices ({failed[:10]}"
                   f"{' ...' if len(failed) > 10 else ''}); vertex {failed[0]}: " + rs[failed[0]]["message"])
        reason = message
    return {"success": not failed, "status": status, "message": message, "reason": reason,
            "value": float(values[worst]), "binding": [e for r in rs for e in r["binding"]],
            "iterations": sum(r["iterations"] for r in rs), "details": {}}


def solve_normal(ctx, B, b, vertex, vertices):
    """The min-max-normal or min-sum-normal LP of the rows b (r,) over the vertices (k,): the checked answer,
    or the margin LP's verdict when it is infeasible.

    Parameters
    ----------
    ctx : dict, the problem (``grasp``, ``W``, ``A`` (r, ndim), ``objective``, ...)
    B : (k, r) array, the right-hand sides of the vertices taken
    b : (r,) array, their row-wise maximum
    vertex : (r,) int array, the vertex that gives each row its right-hand side
    vertices : (k,) int array, which vertices of W are taken

    Returns
    -------
    dict, the answer of ``checked_answer``

    Raises
    ------
    SolverError
        the LP is unbounded (a contact without the push row)
    """
    grasp, A = ctx["grasp"], ctx["A"]
    F_p = grasp.manipulation_force(ctx["W"][vertices])
    Nz, rhs = normal_force_rows(grasp, F_p, ctx["objective"])
    lp = normal_lp(A, b, Nz, rhs)
    status, x, y, iters = lp.solve()
    if status == "optimal":
        M = np.vstack([np.hstack([A, np.zeros((len(A), 1))]), np.hstack([Nz, np.ones((len(Nz), 1))])])
        cert = lp_certificate(M, np.concatenate([b, rhs]), np.eye(len(x))[-1], x, y)
        return checked_answer(ctx, A, b, np.zeros(len(b)), vertex, x[:-1], float(x[-1]), iters, {}, vertices=vertices,
                       status="optimal" if cert[0] else "feasible")
    if status == "unbounded":
        raise SolverError(f"the {ctx['objective']} LP is unbounded: the pushing forces can be made arbitrarily "
                          "small, which needs a contact without the push row")
    return infeasible_by_margin(ctx, B, vertices)


def infeasible_by_margin(ctx, B, vertices):
    """The verdict of an infeasible normal-force problem: the geometric margin LP's least-violated answer.

    Parameters
    ----------
    ctx : dict, the normal-force problem
    B : (k, r) array, the right-hand sides of the vertices taken
    vertices : (k,) int array, which vertices of W are taken

    Returns
    -------
    dict
        the margin LP's answer with ``success`` False and status "infeasible"
    """
    sub = dict(ctx, objective="margin", distance="geometric" if ctx["distance"] != "literal" else "literal")
    res = solve_problem(sub, "lp", B, vertices)
    if res["success"]:          # a borderline task: the margin LP's answer passes the check within rounding
        res["message"] = (f"the {ctx['objective']} problem is infeasible for its solver, although the margin LP's "
                          f"answer (margin {res['value']:.4g}) passes the check: a task on the border of feasibility")
    res["success"], res["status"], res["reason"] = False, "infeasible", res["message"]
    return res
