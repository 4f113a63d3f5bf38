"""The fixed frames of a hand chain, written the way robot descriptions want them (SI units).

Every joint of a :class:`~kdh_kb.models.kinematics.Finger` becomes an origin (a fixed transform from the
previous joint's frame, in which the joint's axis is given) and an axis; the last joint's fixed part is
the tip link's origin.  A DH joint ``Rz(q + offset) Tz(d) Tx(a) Rx(alpha)`` has axis z, its offset turns
the origin (Rz(offset)), and its fixed part ``Tz(d) Tx(a) Rx(alpha)`` is the next joint's origin.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kdh_kb.models.descriptions import FORCE_PER_NEWTON, LENGTH_PER_METRE
from kdh_kb.models.kinematics import Z_AXIS


def unit_scales(units):
    """(length units per metre, force units per newton) of a task's ``units``, or None where unknown.

    Parameters
    ----------
    units : mapping
        The task's units, read at its ``length`` and ``force`` keys (e.g. ``mm``, ``mN``).

    Returns
    -------
    length_per_metre, force_per_newton : float or None
    """
    return LENGTH_PER_METRE.get(units.get("length")), FORCE_PER_NEWTON.get(units.get("force"))


@dataclass
class JointOut:
    name: str
    kind: str                   # "revolute" or "prismatic"
    A: np.ndarray               # origin in the previous frame (task length units)
    r: np.ndarray
    axis: np.ndarray
    q_min: float
    q_max: float
    effort: float               # largest |tau| (task units), inf when unlimited


def joint_fixed_part(joint):
    """(A_post, r_post) of a joint: frame j in the joint's moved frame, i.e. the joint's own transform where
    its motion is the identity (q + offset = 0), as :class:`~kdh_kb.models.kinematics.ChainStack` takes it.

    Parameters
    ----------
    joint : Joint or AxisJoint
        Anything with ``transform(q)`` and ``offset``.

    Returns
    -------
    A_post : (3, 3) array
    r_post : (3,) array
        In the task's length unit.
    """
    return joint.transform(-joint.offset)


def joint_offset_turn(joint):
    """(A, r) that the joint's zero offset adds in front of its motion: Motion(offset) = T(0) Fixed^-1, from
    the joint's own transform (a turn about the axis, or a shift along it for a prismatic joint).

    Parameters
    ----------
    joint : Joint or AxisJoint
        Anything with ``transform(q)`` and ``offset``.

    Returns
    -------
    A : (3, 3) array
    r : (3,) array
        In the task's length unit.
    """
    A_0, r_0 = joint.transform(0.0)
    A_f, r_f = joint_fixed_part(joint)
    A = A_0 @ A_f.T
    return A, r_0 - A @ r_f


def finger_joints(finger):
    """The finger's joints as (origin, axis) records and the tip link's origin (A_tip, r_tip).

    Parameters
    ----------
    finger : Finger

    Returns
    -------
    joints : list of JointOut
        One per joint, in chain order: origin in the previous joint's frame (offset included), axis,
        limits and effort.
    tip : tuple of ((3, 3) array, (3,) array)
        The last joint's fixed part: the tip link's origin in that joint's moved frame.
    """
    out = []
    A_prev, r_prev = np.eye(3), np.zeros(3)
    for k, j in enumerate(finger.joints):
        A_off, r_off = joint_offset_turn(j)
        axis = np.array(Z_AXIS if j.axis is None else j.axis, float)
        name = getattr(j, "name", "") or f"joint{k + 1}"
        effort = max(abs(j.tau_min), abs(j.tau_max))
        out.append(JointOut(name, j.kind, A_prev @ A_off, r_prev + A_prev @ r_off, axis, j.q_min, j.q_max, effort))
        A_prev, r_prev = joint_fixed_part(j)
    return out, (A_prev, r_prev)


def rpy_of(A):
    """URDF roll-pitch-yaw of a rotation: A = Rz(yaw) Ry(pitch) Rx(roll).

    Parameters
    ----------
    A : (3, 3) array
        A rotation matrix.

    Returns
    -------
    (3,) array
        (roll, pitch, yaw) in radians; at gimbal lock (cos pitch < 1e-12) yaw is 0 and the turn is roll.
    """
    A = np.asarray(A, float)
    pitch = np.arctan2(-A[2, 0], np.hypot(A[0, 0], A[1, 0]))
    if np.hypot(A[0, 0], A[1, 0]) < 1e-12:      # gimbal lock: put the whole turn into roll
        return np.array([np.arctan2(-A[1, 2], A[1, 1]), pitch, 0.0])
    return np.array([np.arctan2(A[2, 1], A[2, 2]), pitch, np.arctan2(A[1, 0], A[0, 0])])


def quat_of(A):
    """Unit quaternion (w, x, y, z) of a rotation (MJCF's convention).

    Parameters
    ----------
    A : (3, 3) array
        A rotation matrix.

    Returns
    -------
    (4,) array
        (w, x, y, z), normalised, with w >= 0.
    """
    A = np.asarray(A, float)
    t = np.trace(A)
    if t > 0:
        s = 2.0 * np.sqrt(t + 1.0)
        q = [0.25 * s, (A[2, 1] - A[1, 2]) / s, (A[0, 2] - A[2, 0]) / s, (A[1, 0] - A[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(A)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + A[i, i] - A[j, j] - A[k, k])
        q = [0.0] * 4
        q[0] = (A[k, j] - A[j, k]) / s
        q[1 + i], q[1 + j], q[1 + k] = 0.25 * s, (A[j, i] + A[i, j]) / s, (A[k, i] + A[i, k]) / s
    q = np.array(q)
    return q / np.linalg.norm(q) * (1.0 if q[0] >= 0 else -1.0)


def fmt(values):
    """Numbers written so that they read back exactly (repr of a float).

    Parameters
    ----------
    values : float or (n,) array
        A scalar counts as one number.

    Returns
    -------
    str
        The numbers separated by spaces, a zero written ``0``.
    """
    return " ".join(repr(float(v)) if v != 0 else "0" for v in np.atleast_1d(values))


def mesh_file_for(obj, base_dir, out_dir):
    """The object's mesh file as a written description names it: relative to the output's directory when
    it lies below it, else absolute.

    Parameters
    ----------
    obj : ObjectSection
        Its ``mesh`` path, relative to ``base_dir`` unless absolute.
    base_dir : str or Path
        The task file's directory.
    out_dir : str or Path or None
        The directory of the written description (None: always absolute).

    Returns
    -------
    str
        A POSIX path.
    """
    path = Path(obj.mesh)
    if not path.is_absolute():
        path = Path(base_dir) / path
    path = path.resolve()
    if out_dir is not None:
        rel = Path(os.path.relpath(path, Path(out_dir).resolve()))
        if ".." not in rel.parts:
            return rel.as_posix()
    return path.as_posix()
