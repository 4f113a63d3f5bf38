"""The plan document (``kdh-plan plan``): the section 5 planner's answer, searches and explanation.
"""
from __future__ import annotations

import numpy as np

from kdh_kb.documents.contract import base_document, per_vertex_contact_forces, refuse_nan_success
from kdh_kb.planning.grasp_planning import READINGS


def require_finite_force_limits(task):
    """The planner's truncated cones need f_max at every contact: say which contact, file and line.

    Parameters
    ----------
    task : Task

    Raises
    ------
    TaskError
        At ``contacts[i]`` of the first contact whose f_max is not finite.
    """
    for i, c in enumerate(task.grasp.contacts):
        if not np.isfinite(c.f_max):
            raise task.error(f"contact {c.name}: the rule-based planner needs a finite f_max (its cones are "
                             f"truncated there); give 'f_max' for this contact", ("contacts", i))


def plan_document(task, *, explain=False, trace=None, allow_rules=False, budget=None):
    """The plan's JSON document: the contract plus method, success, lambda, f_h, stability_interval, psi,
    omega, contact_forces (per vertex of force_area.vertices, per contact), joint_torques, explanation.

    Parameters
    ----------
    task : Task
    explain : bool
        Add the per-vertex answers of the most stable search to the explanation.
    trace : None, path or writable text stream
        Receives the rule firings and fact changes.
    allow_rules : bool
        Load the task's own rule files.
    budget : RuleBudget or None
        Limits of the rule engine's run (None: grown with the force area).

    Returns
    -------
    dict

    Raises
    ------
    TaskError
        When a contact has no finite f_max, or the task's rule files are not allowed.
    """
    from kdh_kb.knowledge.planner import plan_task

    require_finite_force_limits(task)
    res = plan_task(task, explain=explain, trace=trace, allow_rules=allow_rules, budget=budget)
    g = task.grasp
    doc = base_document(task)
    doc.update({
        "command": "plan",
        "method": "rules",
        "success": bool(res.success),
        "reason": "the planner's rules accepted the grasp" if res.success else str(res.verdict),
        "lambda": res.lam,
        "f_h": [res.f_h[sl] for sl in g.slices],
        "stability_interval": res.stability_interval,
        "final_interval": res.final_interval,
        "psi": res.psi,
        "omega": res.omega,
        "contact_forces": per_vertex_contact_forces(g, res.F),
        "joint_torques": res.tau,
        "equilibrium_residual": float(np.abs(g.equilibrium_residual(res.F, task.force_area.vertices)).max()),
        "explanation": res.explanation,
        "verdict": res.verdict,
        "failed_rule": res.failed_rule,
        "failure": res.failure,
        "bisection_steps": res.bisection_steps,
        "candidates": res.n_candidates,
        "rules_fired": res.rules_fired,
        "time": {"total": res.time_total, "engine": res.time_engine},
        "searches": _searches(task, res),
        "search_log": res.extra.get("searches", []),
        "readings": readings_of(task, res.settings),
        "interval_stop": res.extra.get("stop", ""),
    })
    return refuse_nan_success(doc)


def readings_of(task, settings):
    """The readings of the paper a plan used: the planner's switches and the object's contact frames.

    Parameters
    ----------
    task : Task
    settings : dict
        The plan's settings (each key of ``READINGS`` is read).

    Returns
    -------
    dict
        The switches and ``contact_frames`` (the contacts' frame kinds joined by ``/``).
    """
    frames = {c.frame for c in task.contacts} or {task.object.contact_frames}
    return {**{k: settings[k] for k in READINGS}, "contact_frames": "/".join(sorted(frames))}


def _searches(task, res):
    """The most stable force and the final most secure attempt, for the Fig. 8 panels.

    Each says whether the plan accepted it (``accepted``: it held every vertex by its search's success
    test) and whether it is the plan's f_h,opt (``optimum``), with its rule, threshold, Psi and Omega.
    """
    out = []
    log = {s["id"]: s for s in res.extra.get("searches", [])}
    for name, key in (("stability", "most_stable"), ("security", "most_secure")):
        lam = res.extra.get(key)
        if lam is not None:
            F = task.grasp.contact_force(task.force_area.vertices, lam)
            rec = log[res.extra[key + "_id"]]
            out.append({"name": name, "lambda": lam, "contact_forces": per_vertex_contact_forces(task.grasp, F),
                        "accepted": rec["accepted"], "optimum": rec["id"] == res.extra.get("optimum_id"),
                        "rule": rec["rule"], "threshold": rec["threshold"], "psi": rec["psi"],
                        "omega": rec["omega"]})
    return out


