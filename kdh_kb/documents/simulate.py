"""The simulate document (``kdh-plan simulate``): the task's moves (read by ``io.motions``) run, and
recorded step by step with the verdict.
"""
from __future__ import annotations

from contextlib import nullcontext

from kdh_kb import progress
from kdh_kb.documents.contract import base_document, refuse_nan_success
from kdh_kb.documents.steps import StepRecorder, nan_places
from kdh_kb.motion.simulator import simulate


def simulate_task(task, *, planner="optimizer", forces=True, kinematics="rolling", record=True, steps=None):
    """Run a task's motions (a :class:`kdh_kb.motion.simulator.SimResult`); ``steps``: where the step records
    go as they are made (anything with ``append``), instead of a list.

    Parameters
    ----------
    task : Task
        With a ``motions`` section.
    planner : str
        ``rules``: the section 5 planner gives the forces at every step; anything else the optimizer.
    forces : bool
        Compute the grasp forces at every step (False: kinematics only).
    kinematics : str
        ``rolling`` (section 3.3) or ``ik`` (section 3.2, contact points fixed on the object).
    record : bool
        Keep every step's record.
    steps : object with ``append`` or None
        Where the step records go.

    Returns
    -------
    SimResult

    Raises
    ------
    TaskError
        When the task has no motions.
    """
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
                        kinematics=kinematics, forces=method, record=record, steps=steps,
                        solver_options=task.optimizer.options(),
                        planner_settings=task.planner, plan_grasp=plan_grasp_step)


def simulate_document(task, *, steps=None, writers=(), **opts):
    """The contract document plus ``steps``, ``events`` and ``moves``.

    ``steps``: where the step records go, the document's ``steps`` (a list by default;
    :class:`kdh_kb.documents.steps.StepSpool` or ``NoSteps`` keep the memory flat in the number of steps);
    ``writers``: more sinks given every record as it is made (e.g. a CSV writer).

    Parameters
    ----------
    task : Task
    steps : list, StepSpool, NoSteps or None
        The step records' first sink.
    writers : sequence
        More sinks (each with ``append``).
    **opts
        ``planner``, ``forces``, ``kinematics``, ``record`` of :func:`simulate_task`.

    Returns
    -------
    dict
        A success holding a NaN is turned into a failure.
    """
    steps = [] if steps is None else steps
    recorder = StepRecorder(steps, *writers)
    res = simulate_task(task, steps=recorder, **opts)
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
        "steps": steps,
        "events": res.events,
        "summary": summary(res, recorder.stats),
    })
    if res.insertions:
        doc["insertions"] = res.insertions
    return refuse_nan_success(doc, nan_places)


def simulation_verdict(events, force_method, insertions=()):
    """(success, reason): every move ran to its end, every closed-loop insertion succeeded, and where forces
    were computed the grasp forces passed their check at every step (an event that stops a move, a step
    without forces, or an insertion that jammed, wedged or stuck, is a failure).

    Parameters
    ----------
    events : list of dict
        The run's events (``stop``, ``kind``, ``step``, ``move``, ``message``).
    force_method : str
        ``none`` when no forces were computed.
    insertions : sequence of dict
        Closed-loop insertions (``success``, ``outcome``, ``message``).

    Returns
    -------
    success : bool
    reason : str
        The first breaking event or failed insertion, in words.
    """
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


def summary(res, stats):
    """The document's ``summary``: counts, times and the figures of :class:`StepStats` ``stats``.

    Parameters
    ----------
    res : SimResult
        The finished run: its step count, total time and events are read.
    stats : StepStats
        The figures gathered step by step as the run was written.

    Returns
    -------
    dict
        ``steps``, ``time_total`` and ``time_per_step`` (s), the figures, ``events`` (their count).
    """
    return {
        "steps": res.n_steps,
        "time_total": res.time_total,
        "time_per_step": res.time_total / max(res.n_steps, 1),
        **stats.figures(),
        "events": len(res.events),
    }


# ------------------------------------------------------------------------------------------------
