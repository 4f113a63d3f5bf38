"""Hands in task files: inline (Denavit-Hartenberg or the built-in KDH) and from robot descriptions,
``hand: {urdf: path}`` or ``hand: {mjcf: path}``.

The path is relative to the task file.  Lengths in the description are metres and efforts N or N*m
(as URDF and MJCF are written); they are scaled to the task's units (``units.length`` m, cm or mm,
``units.force`` N or mN), or by ``length_scale`` / ``force_scale`` when the task uses other units.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from kdh_kb.errors import DescriptionError
from kdh_kb.math.rigid import check_rotation, rot_x, rot_y, rot_z
from kdh_kb.models.descriptions import (
    FORCE_PER_NEWTON,
    LENGTH_PER_METRE,
    FingerSpec,
    load_hand,
)
from kdh_kb.models.kdh import kdh_hand
from kdh_kb.models.kinematics import Finger, Hand, Joint


def is_described(spec):
    """Whether a ``hand`` section names a robot description (``urdf`` or ``mjcf`` key).

    Parameters
    ----------
    spec : object
        The ``hand`` value as read from the file.

    Returns
    -------
    bool
    """
    return isinstance(spec, dict) and ("urdf" in spec or "mjcf" in spec)


def _scale(spec, key, table, unit, ctx):
    if key in spec:
        return float(spec[key])
    if unit not in table:
        ctx.fail(f"units {unit!r} have no known factor from the description's SI units "
                 f"(known: {sorted(table)}); give hand.{key}", ("hand",))
    return table[unit]


def described_hand(spec, units, ang, ctx, base_dir):
    """The Hand of a ``hand: {urdf|mjcf: ...}`` section; every failure is a located TaskError.

    Parameters
    ----------
    spec : dict
        The ``hand`` mapping: ``urdf`` or ``mjcf`` path, ``fingers`` (name, tip, base, tip_radius,
        tip_center, elbow, tau_limit), optional ``name``, ``palm``, ``tau_limit``, ``length_scale``,
        ``force_scale``.
    units : mapping
        The task's units at ``length`` and ``force`` (the SI factors unless the scales are given).
    ang : float
        Radians per task angle unit (not read: a description's angles are radians).
    ctx : object
        Error helper of the task file: ``ctx.fail(message, key_path)`` raises a located TaskError.
    base_dir : str or Path
        The task file's directory, against which a relative description path is read.

    Returns
    -------
    Hand
        Lengths in task units (metres times the length scale), efforts in task units.
    """
    kind = "urdf" if "urdf" in spec else "mjcf"
    path = Path(spec[kind])
    if not path.is_absolute():
        path = Path(base_dir) / path
    ls = _scale(spec, "length_scale", LENGTH_PER_METRE, units.get("length"), ctx)
    fs = _scale(spec, "force_scale", FORCE_PER_NEWTON, units.get("force"), ctx)
    specs = []
    for f in spec["fingers"]:
        tau = f.get("tau_limit", spec.get("tau_limit"))
        centre = np.asarray(f["tip_center"], float) if "tip_center" in f else None
        specs.append(FingerSpec(name=str(f["name"]), tip=f["tip"], base=f.get("base"),
                                tip_radius=f.get("tip_radius"), tip_center=centre,
                                elbow=f.get("elbow", -1), tau_limit=tau))
    name = spec.get("name", path.stem)
    try:
        return load_hand(path, kind, name, specs, spec.get("palm"), ls, fs)
    except DescriptionError as exc:   # at the finger's key when the error is about one finger
        where = ("hand", kind)
        if exc.finger is not None:
            i = next(i for i, s in enumerate(specs) if s.name == exc.finger)
            where = ("hand", "fingers", i, exc.key) if exc.key else ("hand", "fingers", i)
        elif exc.key == "palm":
            where = ("hand", "palm")
        ctx.fail(str(exc), where)
    except ValueError as exc:   # duplicate finger names, a degenerate axis
        ctx.fail(str(exc), ("hand", "fingers"))


def rotation_of(spec, ang, ctx, path):
    """A rotation key (a 3x3 matrix or ``{rpy}`` in task angle units) as a checked rotation matrix.

    Parameters
    ----------
    spec : None, (3, 3) nested list or dict
        None (identity), a matrix, or ``{rpy: [roll, pitch, yaw]}`` meaning Rz(yaw) Ry(pitch) Rx(roll).
    ang : float
        Radians per task angle unit.
    ctx : object
        Error helper: ``ctx.fail(message, key_path)`` raises a located TaskError.
    path : tuple
        The key path of the rotation, for the error (a matrix that is not a rotation).

    Returns
    -------
    (3, 3) array
    """
    if spec is None:
        return np.eye(3)
    if isinstance(spec, dict):
        r, p, y = np.asarray(spec["rpy"], float) * ang
        return rot_z(y) @ rot_y(p) @ rot_x(r)
    try:
        return check_rotation(spec, "rotation")
    except ValueError as exc:
        ctx.fail(str(exc), path)


def inline_hand(spec, ang, ctx):
    """The Hand of ``hand: none`` (None), ``{builtin: kdh}`` or an inline Denavit-Hartenberg hand.

    Parameters
    ----------
    spec : str or dict
        The ``hand`` value: ``none``, ``{builtin: kdh, tau_limit}``, or ``{name, fingers}`` with each
        finger's ``base`` (position, rotation) and DH ``joints`` (a, alpha, d, offset, q_min, q_max,
        tau_min, tau_max; angles in task angle units, a full turn when q limits are not given).
    ang : float
        Radians per task angle unit.
    ctx : object
        Error helper: ``ctx.fail(message, key_path)`` raises a located TaskError (q_min > q_max,
        tau_min > tau_max, a bad rotation, duplicate finger names).

    Returns
    -------
    Hand or None
    """
    if spec == "none":
        return None
    if "builtin" in spec:
        kw = {"tau_limit": spec["tau_limit"]} if "tau_limit" in spec else {}
        return kdh_hand(**kw)
    fingers = []
    for i, f in enumerate(spec["fingers"]):
        joints = []
        for j, js in enumerate(f["joints"]):
            q_min, q_max = js.get("q_min", -np.pi / ang), js.get("q_max", np.pi / ang)  # default: a full turn
            if q_min > q_max:
                ctx.fail("q_min is larger than q_max", ("hand", "fingers", i, "joints", j))
            t_min, t_max = js.get("tau_min", -np.inf), js.get("tau_max", np.inf)
            if t_min > t_max:
                ctx.fail("tau_min is larger than tau_max", ("hand", "fingers", i, "joints", j))
            joints.append(Joint(a=js["a"], alpha=js["alpha"] * ang, d=js.get("d", 0.0),
                                offset=js.get("offset", 0.0) * ang, q_min=q_min * ang, q_max=q_max * ang,
                                tau_min=t_min, tau_max=t_max))
        A_b_h = rotation_of(f["base"].get("rotation"), ang, ctx, ("hand", "fingers", i, "base", "rotation"))
        fingers.append(Finger(name=str(f["name"]), r_b_h=f["base"]["position"], A_b_h=A_b_h, joints=joints,
                              tip_radius=f.get("tip_radius", 0.0), elbow=f.get("elbow", -1)))
    try:
        return Hand(spec["name"], fingers)
    except ValueError as exc:
        ctx.fail(str(exc), ("hand", "fingers"))
