"""The optimize document (``kdh-plan optimize``) and the compare rows (``kdh-plan compare``).

Options come from the task's ``optimizer`` section; keyword arguments override them.  The force answer of
every method is checked again here (worst exact-cone margin, largest normal force, torque ratio).
"""
from __future__ import annotations

import time

import numpy as np

from kdh_kb.documents.contract import base_document, per_vertex_contact_forces, refuse_nan_success
from kdh_kb.errors import KdhError
from kdh_kb.models.contact import cone_margins, normal_columns
from kdh_kb.optimization.optimize import optimize

# what a parallel search reports: regions and starts searched, where, and (with the exact LP optimum) how far
# the best end point is below it and how many starts stalled
SEARCH_KEYS = ("regions", "starts", "workers", "backend", "evaluations", "optimum", "gap", "stalled", "budget_spent")


def quality(grasp, F, tau):
    """Independent checks of a force answer: worst exact-cone margin (min over vertices and contacts of the
    push, cone-side, force-limit and torsion margins), largest normal force, largest |tau|/tau_max.

    Parameters
    ----------
    grasp : Grasp
    F : (K, m) array
        Contact forces per vertex, each contact's in its contact frame (pushing f_z < 0).
    tau : (K, n_joints) array
        Joint torques per vertex (``n_joints`` may be 0: no hand).

    Returns
    -------
    dict
        ``worst_cone_margin`` (a torsion margin is a moment), ``largest_normal_force`` (the largest
        -f_z) and ``largest_torque_ratio`` (|tau| over the limit on its side, unlimited joints 0; None
        without joints).
    """
    worst = np.inf
    for c, sl in zip(grasp.contacts, grasp.slices):
        m = cone_margins(c.model, F[:, sl], c.mu_t, c.mu_n, c.f_max)
        worst = min(worst, min(float(np.min(v)) for v in m.values()))
    z = normal_columns(grasp.contacts, grasp.slices)
    largest_normal = float(np.max(-F[:, z]))
    ratio = None
    if tau.size:
        lim = np.where(tau >= 0, grasp.tau_max[None, :], -grasp.tau_min[None, :])
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(np.isfinite(lim) & (lim > 0), np.abs(tau) / lim, 0.0)
        ratio = float(r.max())
    return {"worst_cone_margin": worst, "largest_normal_force": largest_normal, "largest_torque_ratio": ratio}


def optimize_document(task, **opts):
    """The optimize JSON document (before jsonable): the contract plus the optimisation's keys.

    Parameters
    ----------
    task : Task
    **opts
        Keywords of ``optimize()``; the non-None ones override the task's optimizer section.

    Returns
    -------
    dict
    """
    return optimize_run(task, **opts)[0]


def optimize_run(task, **opts):
    """(document, OptResult) of ``optimize_document``.

    Parameters
    ----------
    task : Task
    **opts
        Keywords of ``optimize()``; the non-None ones override the task's optimizer section.

    Returns
    -------
    doc : dict
        The contract plus solver, objective, success, lambda, contact forces, joint torques, binding rows,
        the independent ``checks`` (:func:`quality` and the equilibrium residual) and, for a robust
        parallel Hooke-Jeeves search, ``search``.
    result : OptResult
    """
    opts = task.optimizer.options(**opts)
    r = optimize(task.grasp, task.force_area.vertices, units=task.units.as_dict(), **opts)
    g, W = task.grasp, task.force_area.vertices
    doc = base_document(task)
    doc.update({
        "command": "optimize",
        "method": "optimization",
        "solver": r.solver,
        "objective": r.objective,
        "distance": r.distance,
        "pyramid": r.pyramid,
        "mode": r.mode,
        "torque_limits": opts.get("torque_limits", True),
        "success": r.success,
        "reason": r.reason,
        "status": r.status,
        "message": r.message,
        "lambda": r.lam,
        "value": r.value,
        "vertex_values": r.vertex_values,
        "contact_forces": per_vertex_contact_forces(g, r.F),
        "joint_torques": r.tau,
        "binding": r.binding,
        "iterations": r.iterations,
        "time": r.time,
        "checks": dict(quality(g, r.F, r.tau),
                       equilibrium_residual=float(np.abs(g.equilibrium_residual(r.F, W)).max())),
        "note": r.details.get("note"),
    })
    if r.solver == "parallel-hooke-jeeves" and r.mode == "robust":
        doc["search"] = {k: r.details[k] for k in SEARCH_KEYS if k in r.details}
    return refuse_nan_success(doc), r



def compare_rows(task, allow_rules=False):
    """One row per method on the same task: name, success, lambda, quality, time (s), note.
    ``allow_rules``: let the planner load the task's own rule files (as ``kdh-plan plan --allow-rules``).

    Parameters
    ----------
    task : Task
    allow_rules : bool

    Returns
    -------
    list of dict
        The planner first (``available`` False when it raised a KdhError), then Hooke-Jeeves, the
        geometric and the literal LP and the exact-cone SOCP, each with the :func:`quality` keys; the
        time is wall-clock seconds.
    """
    g, W = task.grasp, task.force_area.vertices
    rows = []
    from kdh_kb.knowledge.planner import plan_task

    t0 = time.perf_counter()
    try:
        p = plan_task(task, allow_rules=allow_rules)
        F, tau = np.atleast_2d(p.F), np.atleast_2d(p.tau)
        rows.append({"method": "planner (section 5)", "available": True, "success": bool(p.success),
                     "reason": "the planner's rules accepted the grasp" if p.success else p.verdict,
                     "lambda": np.asarray(p.lam), "time": time.perf_counter() - t0,
                     **quality(g, F, tau), "note": "" if p.success else p.verdict})
    except KdhError as exc:
        rows.append({"method": "planner (section 5)", "available": False, "success": False,
                     "reason": f"failed: {exc}", "note": f"failed: {exc}"})
    opts = task.optimizer.options()
    base = {k: v for k, v in opts.items() if k in ("pyramid", "torque_limits", "lexicographic")}
    hj = {k: v for k, v in opts.items() if k in ("step", "tol", "max_iter", "start", "restarts", "polish")}
    for label, kw in (("hooke-jeeves", dict(solver="hooke-jeeves", **hj)),
                      ("lp (geometric)", dict(solver="lp")),
                      ("lp (literal)", dict(solver="lp", distance="literal")),
                      ("socp (exact cone)", dict(solver="socp"))):
        r = optimize(g, W, units=task.units.as_dict(), **base, **kw)
        rows.append({"method": label, "available": True, "success": r.success, "reason": r.reason,
                     "status": r.status, "lambda": r.lam,
                     "value": r.value, "time": r.time, **quality(g, r.F, r.tau),
                     "note": "" if r.success else r.message})
    return rows


