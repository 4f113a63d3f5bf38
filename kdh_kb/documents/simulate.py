"""``kdh-plan simulate TASK [--json] [--csv DIR] [--plot DIR] [--planner rules] [--kinematics ik]``.

Runs the task's ``motions`` (FREE_MOVE, GUARDED_MOVE, COMPLIANT_MOVE; section 2) with rolling fingertips
(section 3) and the grasp forces at every step (section 6 optimiser, or the section 5 planner with
``--planner rules``).  The JSON document is the contract plus ``steps`` (one record per motion step) and
``events`` (guarded-move terminations, limits met, lost contacts), plus ``moves`` (how each move ended).
"""
from __future__ import annotations

import numpy as np

from kdh_kb.documents.contract import base_document
from kdh_kb.errors import TaskError
from kdh_kb.io.taskfile import _object_surfaces, key_path_str, line_of
from kdh_kb.motion.moves import Move, simulate
from kdh_kb.motion.rolling import RollingContact


def _fail(task, message, path):
    raise TaskError(message, task.path, key_path_str(path), line_of(task.lines, path))


def moves_from_task(task):
    """The task's ``motions`` as a list of :class:`Move` (schema-validated; task angle units applied)."""
    ang = np.pi / 180.0 if task.units.get("angle") == "deg" else 1.0
    moves = []
    for i, m in enumerate(task.motions):
        path = ("motions", i)
        ms = m["motion_spec"]
        fs = m.get("force_spec", {})
        kind = m["type"]
        if kind == "GUARDED_MOVE" and not m.get("sensor_spec"):
            _fail(task, "a GUARDED_MOVE needs a sensor_spec (its termination conditions)", path)
        if kind == "COMPLIANT_MOVE" and "stiffness_spec" not in m:
            _fail(task, "a COMPLIANT_MOVE needs a stiffness_spec", path)
        if kind != "GUARDED_MOVE" and "sensor_spec" in m:
            _fail(task, f"only a GUARDED_MOVE takes a sensor_spec (this is a {kind})", path + ("sensor_spec",))
        if kind != "COMPLIANT_MOVE" and "stiffness_spec" in m:
            _fail(task, f"only a COMPLIANT_MOVE takes a stiffness_spec (this is a {kind})",
                  path + ("stiffness_spec",))
        direction = np.asarray(ms.get("axis_direction", [0.0, 0.0, 1.0]), float)
        if np.linalg.norm(direction) < 1e-12:
            _fail(task, "the screw axis direction must not be the zero vector",
                  path + ("motion_spec", "axis_direction"))
        fingers = [c.finger for c in task.grasp.contacts]
        for j, s in enumerate(m.get("sensor_spec", [])):
            if s["kind"] == "plane" and np.linalg.norm(s["normal"]) < 1e-12:
                _fail(task, "a plane's normal must not be the zero vector", path + ("sensor_spec", j, "normal"))
            if "finger" in s and str(s["finger"]) not in fingers:
                _fail(task, f"no contact is made by finger {s['finger']!r} (fingers: {fingers})",
                      path + ("sensor_spec", j, "finger"))
        w_end = np.asarray(fs.get("wrench", np.zeros(6)), float)
        w_start = np.asarray(fs.get("wrench_start", w_end), float)
        stiffness = None
        if "stiffness_spec" in m:
            ss = m["stiffness_spec"]
            stiffness = np.concatenate([np.broadcast_to(np.asarray(ss["translational"], float), (3,)),
                                        np.broadcast_to(np.asarray(ss["rotational"], float), (3,))])
        sensors = []
        for j, s in enumerate(m.get("sensor_spec", [])):
            s = dict(s)
            if s["kind"] == "joint_limit" and "within" in s:
                s["within"] = float(s["within"]) * ang
            s["index"] = j
            sensors.append(s)
        moves.append(Move(
            kind=kind, name=str(m.get("name", f"move{i + 1}")), direction=direction,
            point=np.asarray(ms.get("axis_point", [0.0, 0.0, 0.0]), float),
            phi_ges=float(ms.get("phi_ges", 0.0)) * ang, s_ges=float(ms.get("s_ges", 0.0)),
            law=ms.get("time_law", "quintic"), duration=float(ms.get("duration", 1.0)),
            steps=int(ms.get("steps", 100)), wrench_start=w_start, wrench_end=w_end,
            use_force_area=fs.get("force_area") == "task", sensors=sensors, stiffness=stiffness, index=i))
    return moves


def rolling_contacts(task):
    """One :class:`RollingContact` per contact: the finger and the object surface the contact lies on."""
    g = task.grasp
    if g.hand is None:
        _fail(task, "a motion needs a hand (the task has hand: none)", ("hand",))
    if task.object.get("shape") == "mesh":
        _fail(task, "rolling on a mesh object is not supported: rolling needs the surface's curvature, which a "
              "triangle mesh does not give (give the object as a sphere, cylinder, box or ellipsoid)", ("motions",))
    surfaces = _object_surfaces(task.object, None)
    out = []
    for i, (c, spec) in enumerate(zip(g.contacts, task.raw["contacts"])):
        if "surface" in spec:
            surf = surfaces[spec["surface"]]
        else:  # the nearest surface, as the loader chose it
            surf = surfaces[min(surfaces, key=lambda n: surfaces[n].on_surface_error(c.r_oi_o))]
        A_gauss = surf.frame(surf.parameters_of(c.r_oi_o))
        x_off = float(np.arctan2(A_gauss[:, 1] @ c.A_oi_o[:, 0], A_gauss[:, 0] @ c.A_oi_o[:, 0]))
        out.append(RollingContact(g.hand.finger(c.finger), surf, c.name, x_offset=x_off))
    return out


def simulate_task(task, *, planner="optimizer", forces=True, kinematics="rolling", record=True):
    """Run a task's motions (a :class:`kdh_kb.motion.moves.SimResult`)."""
    if not task.motions:
        _fail(task, "the task has no motions: add a 'motions' section (FREE_MOVE, GUARDED_MOVE, COMPLIANT_MOVE)",
              ())
    method = "none" if not forces else ("planner" if planner == "rules" else "optimizer")
    opts = {k: v for k, v in task.optimizer.items() if k != "hj"}
    from kdh_kb.knowledge.planner import (
        plan_grasp,  # handed down: methods/ does not import the knowledge layer
    )
    return simulate(task.grasp, rolling_contacts(task), moves_from_task(task), task.force_area.vertices,
                    kinematics=kinematics, forces=method, record=record, solver_options=opts,
                    planner_settings=task.planner, plan_grasp=plan_grasp)


def simulate_document(task, **opts):
    """The contract document plus ``steps``, ``events`` and ``moves``."""
    res = simulate_task(task, **opts)
    doc = base_document(task)
    success, reason = simulation_verdict(res.events, res.force_method)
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
    return doc


def simulation_verdict(events, force_method):
    """(success, reason): every move ran to its end, and where forces were computed the grasp forces passed
    their check at every step (an event that stops a move, or a step without forces, is a failure)."""
    bad = [e for e in events if e["stop"] or e["kind"] == "no_forces"]
    if bad:
        e = bad[0]
        return False, (f"{len(bad)} event(s) broke the simulation; the first: step {e['step']} ({e['move']}): "
                       f"{e['kind']}: {e['message']}")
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
