"""The simulate document (``kdh-plan simulate``): the task's moves (read by ``io.motions``) run, and
recorded step by step with the verdict.
"""
from __future__ import annotations

from contextlib import nullcontext

from kdh_kb import progress
from kdh_kb.documents.contract import base_document, refuse_nan_success
from kdh_kb.motion.moves import simulate


def simulate_task(task, *, planner="optimizer", forces=True, kinematics="rolling", record=True):
    """Run a task's motions (a :class:`kdh_kb.motion.moves.SimResult`)."""
    if not task.motions:
        raise task.error("the task has no motions: add a 'motions' section (FREE_MOVE, GUARDED_MOVE, "
                         "COMPLIANT_MOVE)")
    method = "none" if not forces else ("planner" if planner == "rules" else "optimizer")
    from kdh_kb.knowledge.planner import (
        plan_grasp,  # handed down: the motion layer does not import the knowledge layer
    )
    moves = list(task.motions)

    def plan_grasp_step(*args, **kwargs):   # the planner at every step is the slow path: one tick each
        progress.tick()
        return plan_grasp(*args, **kwargs)

    with progress.bar(total=sum(m.steps for m in moves), desc="simulate (planner)", unit="step") \
            if method == "planner" else nullcontext():     # the optimiser's steps take about a second in all
        return simulate(task.grasp, list(task.rolling_contacts), moves, task.force_area.vertices,
                        kinematics=kinematics, forces=method, record=record, solver_options=task.optimizer.options(),
                        planner_settings=task.planner.settings(), plan_grasp=plan_grasp_step)


def simulate_document(task, **opts):
    """The contract document plus ``steps``, ``events`` and ``moves``."""
    res = simulate_task(task, **opts)
    doc = base_document(task)
    success, reason = simulation_verdict(res.events, res.force_method, res.insertions)
    doc.update({
        "command": "simulate",
        "success": success,
        "reason": reason,
        "kinematics": res.kinematics,
        "force_method": res.force_method,
        "fingers": [c.finger for c in task.grasp.contacts],
        "moves": res.moves,
        "steps": res.steps,
        "events": res.events,
        "summary": summary(res),
    })
    if res.insertions:
        doc["insertions"] = res.insertions
    return refuse_nan_success(doc)


def simulation_verdict(events, force_method, insertions=()):
    """(success, reason): every move ran to its end, every closed-loop insertion succeeded, and where forces
    were computed the grasp forces passed their check at every step (an event that stops a move, a step
    without forces, or an insertion that jammed, wedged or stuck, is a failure)."""
    bad = [e for e in events if e["stop"] or e["kind"] == "no_forces"]
    if bad:
        e = bad[0]
        return False, (f"{len(bad)} event(s) broke the simulation; the first: step {e['step']} ({e['move']}): "
                       f"{e['kind']}: {e['message']}")
    failed = [i for i in insertions or () if not i["success"]]
    if failed:
        return False, f"insertion {failed[0]['outcome']}: {failed[0]['message']}"
    forces = "" if force_method == "none" else " and the grasp forces were feasible at every step"
    return True, "every move ran to its end" + forces


def summary(res):
    res_pos = [r["position"] for s in res.steps for r in s["residuals"]]
    res_nrm = [r["normal"] for s in res.steps for r in s["residuals"]]
    margins = [m for s in res.steps if s["margins"] is not None for m in s["margins"]]
    return {
        "steps": res.n_steps,
        "time_total": res.time_total,
        "time_per_step": res.time_total / max(res.n_steps, 1),
        "max_residual_position": max(res_pos) if res_pos else None,
        "max_residual_normal": max(res_nrm) if res_nrm else None,
        "min_margin": min(margins) if margins else None,
        "events": len(res.events),
    }


# ------------------------------------------------------------------------------------------------
