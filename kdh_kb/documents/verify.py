"""``kdh-plan verify TASK``: the planned grip held in MuJoCo, vertex by vertex (docs/physics.md).

The planned contact forces come from one method (``plan``: the section 5 planner; ``optimize``: the task's
optimizer settings; ``socp``; ``hooke-jeeves``) or from a given lambda (f = f_p + N lambda at every vertex).
Exit codes of the command: 0 every checked vertex held, 1 a vertex did not (or the method found no
forces), 2 bad input (the hand cannot be built, the extra is missing, the start configuration is off).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from kdh_kb.documents.contract import base_document
from kdh_kb.errors import KdhError
from kdh_kb.io.taskfile import load_task
from kdh_kb.physics.scene import SceneSettings
from kdh_kb.physics.verify import (
    Timing,
    Tolerances,
    check_grasp,
    choose_vertices,
    force_table,
    require_mujoco,
    stiffness_share,
)
from kdh_kb.resources import find_task

METHODS = ("plan", "optimize", "socp", "hooke-jeeves")


def planned_forces(task, method="optimize", lam=None, allow_rules=False):
    """(F (K, m), lambda, success, message): the contact forces at every vertex of the task's force area.

    Parameters
    ----------
    task : Task
    method : str
        One of ``METHODS``; not read when ``lam`` is given.
    lam : (ndim,) array_like or None
        A given internal force: f = f_p + N lambda at every vertex.
    allow_rules : bool
        Let the planner load the task's own rule files.

    Returns
    -------
    F : (K, m) array
        Contact forces per vertex of ``force_area.vertices``, each in its contact frame.
    lam : (ndim,) array
    success : bool
        Whether the method found forces (True for a given lambda).
    message : str

    Raises
    ------
    KdhError
        When ``lam`` has not ndim numbers or ``method`` is unknown.
    """
    g, W = task.grasp, task.force_area.vertices
    if lam is not None:
        lam = np.asarray(lam, float)
        if lam.shape != (g.ndim,):
            raise KdhError(f"--lambda: the grasp has ndim = {g.ndim}, got {lam.size} value(s)")
        return g.contact_force(W, lam), lam, True, "the given lambda"
    if method == "plan":
        from kdh_kb.documents.plan import require_finite_force_limits
        from kdh_kb.knowledge.planner import plan_task

        require_finite_force_limits(task)
        res = plan_task(task, allow_rules=allow_rules)
        return np.atleast_2d(res.F), np.asarray(res.lam), bool(res.success), res.verdict or ""
    if method not in METHODS:
        raise KdhError(f"--method {method!r}: one of {list(METHODS)}")
    from kdh_kb.documents.optimize import optimize_run

    solver = {"optimize": None, "socp": "socp", "hooke-jeeves": "hooke-jeeves"}[method]
    _, r = optimize_run(task, solver=solver)
    return np.atleast_2d(r.F), np.asarray(r.lam), bool(r.success), r.message or ""


def verify(task, method="optimize", lam=None, vertices="all", duration=None, settings=None, timing=None,
           tolerances=None, allow_rules=False, **settings_overrides):
    """Check a task's planned grip in MuJoCo, vertex by vertex.

    Parameters
    ----------
    task : Task, str or Path
        A Task, a task file's path or a bundled task's name (``"peg_in_hole"``).
    method : str
        One of ``METHODS``.
    lam : (ndim,) array_like or None
        A given internal force instead of a method.
    vertices : str
        ``all``, ``K`` (the K most critical distinct vertices) or ``i,j,...`` (0-based force-area indices).
    duration : float or None
        Seconds of each vertex check (more than the squeeze and load ramps); None: ``timing``'s.
    settings, timing, tolerances : SceneSettings, Timing, Tolerances or None
        The scene, the phases of a check and the verdict thresholds (None: their defaults).
    allow_rules : bool
        Let the planner load the task's own rule files.
    **settings_overrides
        Single SceneSettings fields to replace (``friction_scale=0.5``, ``gravity=True``).

    Returns
    -------
    doc : dict
        The contract plus ``method``, ``lambda``, ``success``, ``reason``, ``vertices`` (per checked
        vertex: verdict, drift, forces planned vs simulated per contact), ``summary``.
    check : PhysicsCheck or None
        None when the method found no contact forces (nothing was simulated).

    Raises
    ------
    KdhError
        Without MuJoCo, for a duration too short, a bad lambda or an unknown method.
    """
    require_mujoco()
    if isinstance(task, (str, Path)):
        task = load_task(find_task(task))
    settings = (settings or SceneSettings()).with_(**settings_overrides)
    timing = timing or Timing()
    if duration is not None:
        if not duration > timing.squeeze + timing.ramp:
            raise KdhError(f"--duration {duration:g}: at least the squeeze and load ramps "
                           f"({timing.squeeze + timing.ramp:g} s) plus a hold")
        timing = Timing(timing.squeeze, timing.ramp, float(duration), timing.record)
    tolerances = tolerances or Tolerances()
    F, lam_used, ok, message = planned_forces(task, method, lam, allow_rules)
    doc = base_document(task)
    doc.update({"command": "verify", "method": "lambda" if lam is not None else method, "lambda": lam_used,
                "planned_success": ok})
    if not ok:
        doc.update({"success": False, "reason": f"the {method} method found no contact forces: {message}",
                    "vertices": [], "summary": None})
        return doc, None
    idx = choose_vertices(vertices, task.grasp, task.force_area.vertices, F)
    check = check_grasp(task, F, idx, settings, timing, tolerances)
    doc.update(check_document(task, check))
    return doc, check


def check_document(task, check):
    """The verify document's own keys from a PhysicsCheck.

    Parameters
    ----------
    task : Task
    check : PhysicsCheck

    Returns
    -------
    dict
        ``success``, ``reason``, ``vertices`` (per checked vertex: verdict, drift and rotation, stiffness
        share, joint torques, per-contact forces), ``summary``, ``settings``, ``timing``, ``tolerances``,
        ``start_distances`` and ``start_gaps_bridged``.
    """
    g = task.grasp
    entries = []
    for run, v in zip(check.runs, check.verdicts):
        rows = force_table(run, g)
        for row, slide, sep in zip(rows, run.slide, run.separated_at):
            row.update(slide=float(slide), separated_at=sep)
        entries.append({"vertex": run.vertex, "wrench": run.wrench, "verdict": v.verdict, "held": v.held,
                        "culprit": v.culprit, "reason": v.reason,
                        "drift_end": float(run.drift[-1]), "drift_peak": float(run.drift.max()),
                        "rotation_end_deg": float(run.rotation_deg[-1]),
                        "rotation_peak_deg": float(run.rotation_deg.max()),
                        "stiffness_share": float(stiffness_share(run, g).max()),
                        "joint_torques": run.tau, "torques_clipped": run.tau_clipped, "contacts": rows})
    failed = [e for e in entries if not e["held"]]
    held = [e for e in entries if e["held"]]
    summary = {
        "checked": len(entries), "held": len(held), "failed": len(failed),
        "worst_drift": max((e["drift_peak"] for e in entries), default=None),
        "worst_rotation_deg": max((e["rotation_peak_deg"] for e in entries), default=None),
        "worst_force_error_held": max((r["relative_error"] for e in held for r in e["contacts"]), default=None),
        "time": check.time,
    }
    if failed:
        e = failed[0]
        reason = (f"{len(failed)} of {len(entries)} vertices did not hold; first: vertex {e['vertex']} "
                  f"{e['verdict']}: {e['reason']}")
    else:
        reason = "the checked vertex held" if len(entries) == 1 else f"all {len(entries)} checked vertices held"
    s, t, tol = check.settings, check.timing, check.tolerances
    return {
        "success": check.success, "reason": reason, "vertices": entries, "summary": summary,
        "settings": {"timestep": s.timestep, "solref": s.solref, "solimp": s.solimp, "cone": s.cone,
                     "margin": s.margin, "tip_stiffness": s.tip_stiffness, "joint_damping": s.joint_damping,
                     "armature": s.armature, "gravity": s.gravity, "friction_scale": s.friction_scale,
                     "noslip_iterations": s.noslip_iterations},
        "timing": {"squeeze": t.squeeze, "ramp": t.ramp, "duration": t.duration, "record": t.record},
        "tolerances": {"drift": tol.drift, "rotation_deg": tol.rotation_deg, "slide": tol.slide,
                       "separation": tol.separation, "stiffness_share": tol.stiffness_share},
        "start_distances": check.start_distances, "start_gaps_bridged": check.extra["start_gaps"],
    }
