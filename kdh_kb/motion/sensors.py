"""The sensor conditions of a guarded move (section 2's sensor_spec): checked after every step, the first
that holds ends the move.

A condition is a :class:`Sensor`: its ``kind``, its parameters and ``index``, its place in the move's
sensor_spec:

- ``plane``: an object point (``point``, object frame) reaches the plane ``n . p_h = offset`` (hand frame);
- ``target``: the object origin within ``tol`` of ``position``;
- ``margin``: the smallest cone margin below ``below``;
- ``joint_limit``: a joint within ``within`` (rad) of a limit;
- ``torque_limit``: a joint torque at ``fraction`` of its limit;
- ``force``: a normal contact force of at least ``above`` (on ``finger`` when given);
- ``external_force``: the external force of at least ``above``;
- ``hole_force``, ``depth``: the closed loop's sensed axial force or tip depth of at least ``above``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Sensor:
    """One termination condition of a guarded move (an entry of its ``sensor_spec``), read and checked by
    :mod:`kdh_kb.io.motions`.

    The numbers are kept as the task file writes them (an integer stays an integer, so that the condition in
    words reads as the file), apart from ``within``, which is in radians.  A parameter the kind does not take
    is None.

    Attributes
    ----------
    kind : str
        plane, target, margin, joint_limit, torque_limit, force, external_force, hole_force or depth.
    index : int
        The condition's place in the move's sensor_spec (0 first).
    point : (3,) tuple
        plane: the object point (object frame) that reaches the plane.
    normal : (3,) tuple or None
        plane: the plane's normal n (hand frame, not normalised).
    offset : float or None
        plane: the plane is n . p_h / |n| = offset (length unit).
    position : (3,) tuple or None
        target: the object origin's target (hand frame).
    tol : float
        target: how near the target counts as reached (length unit).
    below : float or None
        margin: the smallest cone margin that ends the move (force unit).
    within : float
        joint_limit: how near a joint limit ends the move (rad).
    fraction : float
        torque_limit: the fraction of a joint's torque limit that ends the move.
    above : float or None
        force, external_force (force unit), hole_force (force unit), depth (length unit): the value that
        ends the move.
    finger : str or None
        force: the finger whose contact force counts (None: every finger).
    """

    kind: str
    index: int = 0
    point: tuple = (0, 0, 0)
    normal: tuple | None = None
    offset: float | None = None
    position: tuple | None = None
    tol: float = 1e-3
    below: float | None = None
    within: float = 0.0
    fraction: float = 1.0
    above: float | None = None
    finger: str | None = None


def _plane(s, rec, ctx):
    p_h = ctx["r_o_h"] + ctx["A_o_h"] @ np.asarray(s.point, float)
    n = np.asarray(s.normal, float)
    value = float(n @ p_h / np.linalg.norm(n) - s.offset)
    return value, value <= 0.0


def _target(s, rec, ctx):
    value = float(np.linalg.norm(ctx["r_o_h"] - np.asarray(s.position, float)))
    return value, value <= s.tol


def _margin(s, rec, ctx):
    value = float(min(rec["margins"]))
    return value, value < s.below


def _joint_limit(s, rec, ctx):
    gaps = [np.min(np.minimum(q - rc.finger.q_min, rc.finger.q_max - q))
            for rc, q in zip(ctx["rcs"], rec["joint_angles"])]
    value = float(min(gaps))
    return value, value <= s.within


def _torque_limit(s, rec, ctx):
    ratios = []
    for rc, tau in zip(ctx["rcs"], rec["joint_torques"]):
        lim = np.where(tau >= 0, rc.finger.tau_max, -rc.finger.tau_min)
        ratios.append(np.max(np.abs(tau) / lim))
    value = float(max(ratios))
    return value, value >= s.fraction


def _force(s, rec, ctx):
    vals = [abs(float(f[-1 if c.model == "P" else 2])) for f, c in zip(rec["contact_forces"], ctx["contacts"])
            if s.finger is None or s.finger == c.finger]
    value = max(vals) if vals else 0.0
    return value, value >= s.above


def _hole(s, rec, ctx):
    value = float(rec["hole"]["axial_force" if s.kind == "hole_force" else "depth"])
    return value, value >= s.above


def _external_force(s, rec, ctx):
    value = float(np.linalg.norm(ctx["w_nom"][:3]))
    return value, value >= s.above


# kind -> (the step record's entry the condition needs, None: always there; value and hit)
SENSORS = {
    "plane": (None, _plane), "target": (None, _target), "margin": ("margins", _margin),
    "joint_limit": (None, _joint_limit), "torque_limit": ("joint_torques", _torque_limit),
    "force": ("contact_forces", _force), "hole_force": (None, _hole), "depth": (None, _hole),
    "external_force": (None, _external_force),
}


def sensor_hit(move, rec, r_o_h, A_o_h, w_nom, rcs, contacts, log):
    """The first sensor condition of a guarded move that holds at this step and its value, or None.

    Parameters
    ----------
    move : Move
        The guarded move.
    rec : dict
        The step's record (joint angles, margins, forces, torques, the hole's step).
    r_o_h, A_o_h : (3,), (3, 3)
        The object pose at the step (hand frame).
    w_nom : (6,)
        The move's external wrench at the step (object frame).
    rcs : list of RollingContact
        The fingers' contacts (their limits).
    contacts : list of Contact
        The grasp's contacts (their models and fingers).
    log : EventLog
        Where a condition that needs forces the step does not have is reported (once per move).

    Returns
    -------
    (Sensor, float) or None
        The condition that holds and its value, None when none holds.
    """
    ctx = {"r_o_h": r_o_h, "A_o_h": A_o_h, "w_nom": w_nom, "rcs": rcs, "contacts": contacts}
    for s in move.sensors:
        needs, value_of = SENSORS[s.kind]
        if needs is not None and rec[needs] is None:
            log.event("sensor_unavailable", rec["step"], rec["t"], move,
                      f"{move.name}: sensor condition {s.index + 1} ({s.kind}) needs the contact forces, "
                      f"which this step does not have (forces off or not found): it cannot end the move",
                      quantity=s.kind, once_key=(move.index, "sensor", s.index))
            continue
        value, hit = value_of(s, rec, ctx)
        if hit:
            return s, value
    return None


def _force_words(s):
    on = f" on finger {s.finger}" if s.finger else ""
    return f"a normal contact force of at least {s.above}{on}"


DESCRIPTIONS = {     # kind -> the condition in words (vectors as lists, as the file writes them)
    "plane": lambda s: f"object point {list(s.point)} reached the plane n = {list(s.normal)}, offset {s.offset}",
    "target": lambda s: f"object within {s.tol} of {list(s.position)}",
    "margin": lambda s: f"smallest cone margin below {s.below}",
    "joint_limit": lambda s: f"a joint within {np.rad2deg(s.within):.4g} deg of its limit",
    "torque_limit": lambda s: f"a joint torque at {s.fraction:g} of its limit",
    "force": _force_words,
    "hole_force": lambda s: f"the axial force pushing the peg into the hole reached {s.above}",
    "depth": lambda s: f"the peg's tip reached the depth {s.above} below the hole's top face",
    "external_force": lambda s: f"external force of at least {s.above}",
}


def describe_sensor(s):
    """The condition ``s`` in words (for the guarded stop's event).

    Parameters
    ----------
    s : Sensor
        The condition.

    Returns
    -------
    str
        E.g. ``smallest cone margin below 0``.
    """
    return DESCRIPTIONS[s.kind](s)
