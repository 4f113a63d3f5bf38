"""The simulate document (``kdh-plan simulate``): the task's motions read into moves, run, and recorded
step by step with the verdict.
"""
from __future__ import annotations

import dataclasses
from contextlib import nullcontext

import numpy as np

from kdh_kb import progress
from kdh_kb.documents.contract import base_document, refuse_nan_success
from kdh_kb.errors import TaskError
from kdh_kb.io.taskfile import _object_surfaces, key_path_str, line_of
from kdh_kb.motion.compliance import HoleFrame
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
        closed = fs.get("environment") == "simulator"
        if kind == "COMPLIANT_MOVE" and "stiffness_spec" not in m:
            _fail(task, "a COMPLIANT_MOVE needs a stiffness_spec", path)
        if kind != "GUARDED_MOVE" and "sensor_spec" in m:
            _fail(task, f"only a GUARDED_MOVE takes a sensor_spec (this is a {kind})", path + ("sensor_spec",))
        if kind == "FREE_MOVE" and closed:
            _fail(task, "a FREE_MOVE has no contact with the environment: environment: simulator needs a "
                        "COMPLIANT_MOVE or a GUARDED_MOVE", path + ("force_spec", "environment"))
        if closed and "stiffness_spec" not in m:
            _fail(task, "environment: simulator needs the move's stiffness_spec (the stiffness law the hole "
                        "acts against)", path)
        if kind != "COMPLIANT_MOVE" and "stiffness_spec" in m and not closed:
            _fail(task, f"only a COMPLIANT_MOVE (or a GUARDED_MOVE closed through the force simulator, "
                        f"environment: simulator) takes a stiffness_spec (this is a {kind})",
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
            if s["kind"] in ("hole_force", "depth") and not closed:
                _fail(task, f"a {s['kind']} sensor needs the hole in the loop (force_spec.environment: simulator)",
                      path + ("sensor_spec", j, "kind"))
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
            use_force_area=fs.get("force_area") == "task", sensors=sensors, stiffness=stiffness, index=i,
            hole=hole_frame(task, stiffness, path) if closed else None,
            drives=finger_drives(task, m.get("finger_spec", {}), ang, path + ("finger_spec",)),
            object_free=free_object(task, m, path)))
    return moves


def free_object(task, m, path):
    """True for a move whose object the driven fingers move (``object: free``), checked."""
    if m.get("object", "screw") != "free":
        return False
    ms = m["motion_spec"]
    if ms.get("s_ges", 0) or ms.get("phi_ges", 0):
        _fail(task, "a free object follows its driven fingers: the move's screw must be empty (s_ges and phi_ges 0)",
              path + ("motion_spec",))
    drives = m.get("finger_spec", {})
    if not drives or any("joint_end" not in d for d in drives.values()):
        _fail(task, "object: free needs fingers driven by joint_end (their joint trajectories move the object)",
              path + ("finger_spec",))
    if m.get("force_spec", {}).get("environment") == "simulator":
        _fail(task, "object: free and environment: simulator exclude each other", path + ("object",))
    return True


def finger_drives(task, spec, ang, path):
    """A move's ``finger_spec`` as :class:`Move` drives (radians), checked against the hand."""
    fingers = {c.finger: task.grasp.hand.finger(c.finger) for c in task.grasp.contacts if c.finger is not None}
    drives = {}
    for name, d in spec.items():
        if str(name) not in fingers:
            _fail(task, f"no contact is made by finger {name!r} (fingers: {sorted(fingers)})", path + (name,))
        f = fingers[str(name)]
        if "joint_end" in d:
            if len(d["joint_end"]) != f.jno:
                _fail(task, f"finger {name} has {f.jno} joints, joint_end gives {len(d['joint_end'])} angles",
                      path + (name, "joint_end"))
            drives[str(name)] = {"joint_end": np.asarray(d["joint_end"], float) * ang}
        else:
            drives[str(name)] = {"relative_rotation": np.asarray(d["relative_rotation"], float) * ang}
    return drives


def hole_frame(task, stiffness, path):
    """The force simulator's model of the task with the move's stiffness law, placed at the hole's mouth
    (``simulator.hole_position``, hand frame; the hole's axes are the hand's)."""
    from kdh_kb.documents.forces import model_from_task

    if not task.simulator:
        _fail(task, "environment: simulator needs the task's simulator section (docs/force-simulator.md)",
              path + ("force_spec", "environment"))
    if "hole_position" not in task.simulator:
        _fail(task, "environment: simulator needs simulator.hole_position (the centre of the hole's mouth in "
                    "the hand frame)", ("simulator",))
    model, _ = model_from_task(task)
    # the planar law acts on (x_C, z_C, theta about y): the move's x, z and y-rotation stiffness
    model = dataclasses.replace(model, k_x=float(stiffness[0]), k_z=float(stiffness[2]),
                                k_theta=float(stiffness[4]))
    return HoleFrame(model, np.asarray(task.simulator["hole_position"], float))


def rolling_contacts(task):
    """One :class:`RollingContact` per contact: the finger and the object surface the contact lies on."""
    g = task.grasp
    if g.hand is None:
        _fail(task, "a motion needs a hand (the task has hand: none)", ("hand",))
    if task.object.get("shape") == "mesh":
        _fail(task, "rolling on a mesh object is not supported: rolling needs the surface's curvature, which a "
              "triangle mesh does not give (give the object as a sphere, cylinder, box or ellipsoid)", ("motions",))
    surfaces = _object_surfaces(task.object, None)
    tip = tip_shape(task)
    out = []
    for c, spec in zip(g.contacts, task.raw["contacts"]):
        if "surface" in spec:
            surf = surfaces[spec["surface"]]
        else:  # the nearest surface, as the loader chose it
            surf = surfaces[min(surfaces, key=lambda n: surfaces[n].on_surface_error(c.r_oi_o))]
        A_gauss = surf.frame(surf.parameters_of(c.r_oi_o))
        x_off = float(np.arctan2(A_gauss[:, 1] @ c.A_oi_o[:, 0], A_gauss[:, 0] @ c.A_oi_o[:, 0]))
        out.append(RollingContact(g.hand.finger(c.finger), surf, c.name, x_offset=x_off, model=c.model, **tip))
    return out


def tip_shape(task):
    """The ``fingertip`` section as RollingContact keywords (empty: the KDH's half sphere about x)."""
    spec = task.raw.get("fingertip") or {}
    out = {}
    if "usable_angle" in spec:
        ang = np.pi / 180.0 if task.units.get("angle") == "deg" else 1.0
        a = float(spec["usable_angle"]) * ang
        if a > np.pi * (1 + 1e-12):
            _fail(task, f"fingertip.usable_angle is the half-angle of a cap: at most 180 deg (got "
                        f"{np.rad2deg(a):.6g} deg)", ("fingertip", "usable_angle"))
        out["tip_cos_min"] = -1.0 if a >= np.pi else float(np.cos(a))
    if "axis" in spec:
        axis = np.asarray(spec["axis"], float)
        n = float(np.linalg.norm(axis))
        if n < 1e-12:
            _fail(task, "fingertip.axis must not be the zero vector", ("fingertip", "axis"))
        out["tip_axis"] = tuple((axis / n).tolist())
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
    moves = moves_from_task(task)

    def plan_grasp_step(*args, **kwargs):   # the planner at every step is the slow path: one tick each
        progress.tick()
        return plan_grasp(*args, **kwargs)

    with progress.bar(total=sum(m.steps for m in moves), desc="simulate (planner)", unit="step") \
            if method == "planner" else nullcontext():     # the optimiser's steps take about a second in all
        return simulate(task.grasp, rolling_contacts(task), moves, task.force_area.vertices,
                        kinematics=kinematics, forces=method, record=record, solver_options=opts,
                        planner_settings=task.planner, plan_grasp=plan_grasp_step)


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
