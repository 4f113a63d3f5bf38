"""The ``motions`` section: each move read once into a :class:`~kdh_kb.motion.moves.Move` (radians, object
frame), and the rolling geometry of every contact, with the cross-key checks the schema cannot make.

Every breach is a located TaskError (``ctx.fail(message, key_path)``): a GUARDED_MOVE without sensors, a
stiffness on a move that takes none, a sensor of a finger that makes no contact, a hole in the loop without
the simulator section, rolling on a mesh.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from kdh_kb.motion.compliance import HoleFrame
from kdh_kb.motion.driven import FingerDrive
from kdh_kb.motion.moves import Move
from kdh_kb.motion.rolling import RollingContact
from kdh_kb.motion.sensors import Sensor


def read_moves(motions, grasp, simulator, per_angle, ctx):
    """The ``motions`` list as a tuple of Moves, checked against the grasp and the simulator section.

    Parameters
    ----------
    motions : list of dict
        The schema-validated ``motions`` section (empty: no motions).
    grasp : Grasp
        The task's grasp: the fingers that make a contact, their joints.
    simulator : SimulatorSection or None
        The force simulator a move closed through the hole (``environment: simulator``) acts against.
    per_angle : float
        Radians per task angle unit (the screw's angle, sensors' and drives' angles).
    ctx : object
        Raises the located TaskError of a breach: ``ctx.fail(message, key_path)``.

    Returns
    -------
    tuple of Move
        In the order of the section, each with its ``index``.
    """
    return tuple(_read_move(i, m, grasp, simulator, per_angle, ctx) for i, m in enumerate(motions))


def _read_move(i, m, grasp, simulator, per_angle, ctx):
    """Move ``i`` of the section (the mapping ``m``): its screw, wrenches, stiffness, sensors and drives."""
    path = ("motions", i)
    ms, fs = m["motion_spec"], m.get("force_spec", {})
    closed = fs.get("environment") == "simulator"
    _check_move_kind(m, closed, path, ctx)
    direction = np.asarray(ms.get("axis_direction", [0.0, 0.0, 1.0]), float)
    if np.linalg.norm(direction) < 1e-12:
        ctx.fail("the screw axis direction must not be the zero vector", path + ("motion_spec", "axis_direction"))
    w_end = np.asarray(fs.get("wrench", np.zeros(6)), float)
    stiffness = None
    if "stiffness_spec" in m:
        ss = m["stiffness_spec"]
        stiffness = np.concatenate([np.broadcast_to(np.asarray(ss["translational"], float), (3,)),
                                    np.broadcast_to(np.asarray(ss["rotational"], float), (3,))])
    return Move(
        kind=m["type"], name=str(m.get("name", f"move{i + 1}")), direction=direction,
        point=np.asarray(ms.get("axis_point", [0.0, 0.0, 0.0]), float),
        phi_ges=float(ms.get("phi_ges", 0.0)) * per_angle, s_ges=float(ms.get("s_ges", 0.0)),
        law=ms.get("time_law", "quintic"), duration=float(ms.get("duration", 1.0)),
        steps=int(ms.get("steps", 100)), wrench_start=np.asarray(fs.get("wrench_start", w_end), float),
        wrench_end=w_end, use_force_area=fs.get("force_area") == "task",
        sensors=read_sensors(m.get("sensor_spec", []), grasp, closed, per_angle, path, ctx),
        stiffness=stiffness, index=i,
        hole=_hole_frame(simulator, stiffness, path, ctx) if closed else None,
        drives=finger_drives(grasp, m.get("finger_spec", {}), per_angle, path + ("finger_spec",), ctx),
        object_free=_free_object(m, path, ctx))


def _check_move_kind(m, closed, path, ctx):
    """Which specs the move's type takes: sensors only on a GUARDED_MOVE (which needs them), a stiffness on a
    COMPLIANT_MOVE (which needs one) or on a move closed through the simulator (which needs one too)."""
    kind = m["type"]
    if kind == "GUARDED_MOVE" and not m.get("sensor_spec"):
        ctx.fail("a GUARDED_MOVE needs a sensor_spec (its termination conditions)", path)
    if kind == "COMPLIANT_MOVE" and "stiffness_spec" not in m:
        ctx.fail("a COMPLIANT_MOVE needs a stiffness_spec", path)
    if kind != "GUARDED_MOVE" and "sensor_spec" in m:
        ctx.fail(f"only a GUARDED_MOVE takes a sensor_spec (this is a {kind})", path + ("sensor_spec",))
    if kind == "FREE_MOVE" and closed:
        ctx.fail("a FREE_MOVE has no contact with the environment: environment: simulator needs a "
                 "COMPLIANT_MOVE or a GUARDED_MOVE", path + ("force_spec", "environment"))
    if closed and "stiffness_spec" not in m:
        ctx.fail("environment: simulator needs the move's stiffness_spec (the stiffness law the hole acts "
                 "against)", path)
    if kind != "COMPLIANT_MOVE" and "stiffness_spec" in m and not closed:
        ctx.fail(f"only a COMPLIANT_MOVE (or a GUARDED_MOVE closed through the force simulator, "
                 f"environment: simulator) takes a stiffness_spec (this is a {kind})", path + ("stiffness_spec",))


def read_sensors(spec, grasp, closed, per_angle, path, ctx):
    """The move's sensor conditions as Sensors, checked: planes with a normal, fingers that make a contact,
    the hole's sensors only with the hole in the loop.

    Parameters
    ----------
    spec : list of dict
        The move's ``sensor_spec`` (schema-validated).
    grasp : Grasp
        The task's grasp (its contacts' fingers).
    closed : bool
        Whether the move runs against the force simulator (``environment: simulator``).
    per_angle : float
        Radians per task angle unit (``joint_limit``'s ``within``).
    path : tuple
        The move's key path, ``("motions", i)``.
    ctx : object
        The file's error helper: ``ctx.fail(message, key_path)`` raises a located TaskError.

    Returns
    -------
    tuple of Sensor
        In the order of the spec, each with its ``index``.
    """
    fingers = [c.finger for c in grasp.contacts]
    sensors = []
    for j, s in enumerate(spec):
        at = path + ("sensor_spec", j)
        if s["kind"] == "plane" and np.linalg.norm(s["normal"]) < 1e-12:
            ctx.fail("a plane's normal must not be the zero vector", at + ("normal",))
        if "finger" in s and str(s["finger"]) not in fingers:
            ctx.fail(f"no contact is made by finger {s['finger']!r} (fingers: {fingers})", at + ("finger",))
        if s["kind"] in ("hole_force", "depth") and not closed:
            ctx.fail(f"a {s['kind']} sensor needs the hole in the loop (force_spec.environment: simulator)",
                     at + ("kind",))
        given = {k: tuple(v) if isinstance(v, list) else v for k, v in s.items()}
        if "finger" in s:
            given["finger"] = str(s["finger"])
        if "within" in s:
            given["within"] = float(s["within"]) * per_angle
        sensors.append(Sensor(**given, index=j))
    return tuple(sensors)


def _free_object(m, path, ctx):
    """True for a move whose object the driven fingers move (``object: free``), checked."""
    if m.get("object", "screw") != "free":
        return False
    ms = m["motion_spec"]
    if ms.get("s_ges", 0) or ms.get("phi_ges", 0):
        ctx.fail("a free object follows its driven fingers: the move's screw must be empty (s_ges and phi_ges 0)",
                 path + ("motion_spec",))
    drives = m.get("finger_spec", {})
    if not drives or any("joint_end" not in d for d in drives.values()):
        ctx.fail("object: free needs fingers driven by joint_end (their joint trajectories move the object)",
                 path + ("finger_spec",))
    if m.get("force_spec", {}).get("environment") == "simulator":
        ctx.fail("object: free and environment: simulator exclude each other", path + ("object",))
    return True


def finger_drives(grasp, spec, per_angle, path, ctx):
    """A move's ``finger_spec`` as FingerDrives (radians), checked against the hand.

    Parameters
    ----------
    grasp : Grasp
        The task's grasp (its hand and the fingers that make a contact).
    spec : dict
        The ``finger_spec`` (schema-validated): finger name -> ``joint_end`` or ``relative_rotation``.
    per_angle : float
        Radians per task angle unit.
    path : tuple
        The key path of the ``finger_spec``.
    ctx : object
        The file's error helper: ``ctx.fail(message, key_path)`` raises a located TaskError.

    Returns
    -------
    tuple of FingerDrive
        One a driven finger, in the order of the spec.
    """
    fingers = {c.finger: grasp.hand.finger(c.finger) for c in grasp.contacts if c.finger is not None}
    drives = []
    for name, d in spec.items():
        if str(name) not in fingers:
            ctx.fail(f"no contact is made by finger {name!r} (fingers: {sorted(fingers)})", path + (name,))
        f = fingers[str(name)]
        if "joint_end" in d:
            if len(d["joint_end"]) != f.jno:
                ctx.fail(f"finger {name} has {f.jno} joints, joint_end gives {len(d['joint_end'])} angles",
                         path + (name, "joint_end"))
            drives.append(FingerDrive(str(name), joint_end=_radians(d["joint_end"], per_angle)))
        else:
            drives.append(FingerDrive(str(name), relative_rotation=_radians(d["relative_rotation"], per_angle)))
    return tuple(drives)


def _radians(angles, per_angle):
    """Angles in task units as a tuple of floats in radians."""
    return tuple(float(a) * per_angle for a in angles)


def _hole_frame(simulator, stiffness, path, ctx):
    """The force simulator's model with the move's stiffness law, placed at the hole's mouth
    (``simulator.hole_position``, hand frame; the hole's axes are the hand's)."""
    if simulator is None:
        ctx.fail("environment: simulator needs the task's simulator section (docs/force-simulator.md)",
                 path + ("force_spec", "environment"))
    if simulator.hole_position is None:
        ctx.fail("environment: simulator needs simulator.hole_position (the centre of the hole's mouth in "
                 "the hand frame)", ("simulator",))
    # the planar law acts on (x_C, z_C, theta about y): the move's x, z and y-rotation stiffness
    model = dataclasses.replace(simulator.peg, k_x=float(stiffness[0]), k_z=float(stiffness[2]),
                                k_theta=float(stiffness[4]))
    return HoleFrame(model, np.asarray(simulator.hole_position, float))


def rolling_contacts(grasp, obj, contacts, fingertip, ctx):
    """One RollingContact per contact: the finger, the object surface the contact lies on (the loader's
    choice), the frame's turn from the surface's Gauss frame and the fingertip's usable cap.

    Parameters
    ----------
    grasp : Grasp
        The grasp (its hand and contacts).
    obj : ObjectSection
        The object and its surfaces (rolling needs a surface's curvature: no mesh).
    contacts : tuple of ContactSection
        Per contact, the name of the surface it lies on.
    fingertip : Fingertip
        The usable cap of the fingertips.
    ctx : object
        Its ``fail(message, key_path)`` raises the TaskError of a task without a hand or with a mesh.

    Returns
    -------
    tuple of RollingContact
        In the order of the grasp's contacts.
    """
    if grasp.hand is None:
        ctx.fail("a motion needs a hand (the task has hand: none)", ("hand",))
    if obj.shape == "mesh":
        ctx.fail("rolling on a mesh object is not supported: rolling needs the surface's curvature, which a "
                 "triangle mesh does not give (give the object as a sphere, cylinder, box or ellipsoid)", ("motions",))
    tip = fingertip.rolling_keywords()
    out = []
    for c, spec in zip(grasp.contacts, contacts):
        surf = obj.surfaces[spec.surface]
        A_gauss = surf.frame(surf.parameters_of(c.r_oi_o))
        x_off = float(np.arctan2(A_gauss[:, 1] @ c.A_oi_o[:, 0], A_gauss[:, 0] @ c.A_oi_o[:, 0]))
        out.append(RollingContact(grasp.hand.finger(c.finger), surf, c.name, x_offset=x_off, model=c.model, **tip))
    return tuple(out)
