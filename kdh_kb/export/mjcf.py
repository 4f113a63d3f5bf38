"""A task's hand alone as an MJCF description (SI units), as ``hand: {mjcf: ...}`` reads it back.

Each finger is a body tree below the palm body (the hand frame): a fixed base body, one body per joint
(the joint's origin as the body pose, a hinge or slide at the body origin, its range and actuator force
range) and a tip body with the fingertip sphere geom.  The whole task as a MuJoCo scene (hand, free
object, contact pairs, motors, in the task's units) is the physics check's model,
:func:`kdh_kb.physics.scene.build_mjcf`, which ``kdh-plan export --mjcf`` writes.
"""
from __future__ import annotations

import numpy as np

from kdh_kb.errors import KdhError
from kdh_kb.export.frames import finger_joints, fmt, quat_of
from kdh_kb.export.urdf import link_name, si_scales

LINK_INERTIAL = '<inertial pos="0 0 0" mass="0.001" diaginertia="1e-08 1e-08 1e-08"/>'


def _pose(A, r, ls):
    return f'pos="{fmt(np.asarray(r) / ls)}" quat="{fmt(quat_of(A))}"'


def finger_mjcf(finger, ls, fs, indent="      "):
    """The nested bodies of one finger: base, one body per joint, tip with its sphere geom.

    Parameters
    ----------
    finger : Finger
    ls : float
        Task length units per metre (lengths are divided by it).
    fs : float
        Task force units per newton (efforts are divided by it, torques by ``fs * ls``).
    indent : str
        The indentation of the base body's line.

    Returns
    -------
    list of str
        The MJCF lines, without line ends.
    """
    joints, (A_tip, r_tip) = finger_joints(finger)
    lines = [f'{indent}<body name="{link_name(finger.name, "base")}" {_pose(finger.A_b_h, finger.r_b_h, ls)}>']
    depth = 1
    for k, j in enumerate(joints, 1):
        pad = indent + "  " * depth
        lin = j.kind == "prismatic"
        qs = ls if lin else 1.0
        attrs = f'type="{"slide" if lin else "hinge"}" axis="{fmt(j.axis)}"'
        if np.isfinite(j.q_min) and np.isfinite(j.q_max):
            attrs += f' limited="true" range="{fmt([j.q_min / qs, j.q_max / qs])}"'
        if np.isfinite(j.effort):
            t = j.effort / (fs if lin else fs * ls)
            attrs += f' actuatorfrclimited="true" actuatorfrcrange="{fmt([-t, t])}"'
        lines += [f'{pad}<body name="{link_name(finger.name, f"link{k}")}" {_pose(j.A, j.r, ls)}>',
                  f'{pad}  <joint name="{link_name(finger.name, j.name)}" {attrs}/>', f"{pad}  {LINK_INERTIAL}"]
        depth += 1
    pad = indent + "  " * depth
    tip = link_name(finger.name, "tip")
    lines.append(f'{pad}<body name="{tip}" {_pose(A_tip, r_tip, ls)}>')
    if finger.tip_radius > 0:
        lines.append(f'{pad}  <geom name="{tip}_sphere" type="sphere" size="{fmt(finger.tip_radius / ls)}" '
                     f'pos="{fmt(finger.tip_center / ls)}"/>')
    lines.append(f"{pad}</body>")
    for d in range(depth - 1, -1, -1):
        lines.append(f"{indent}{'  ' * d}</body>")
    return lines


def hand_mjcf(task):
    """The MJCF text of a task's hand alone (SI units): the description ``hand: {mjcf: ...}`` reads back.

    Parameters
    ----------
    task : Task

    Returns
    -------
    str
        The whole file, ending in a newline.

    Raises
    ------
    KdhError
        When the task has no hand, or its units have no SI scale.
    """
    ls, fs = si_scales(task.units.as_dict())
    hand = task.grasp.hand
    if hand is None:
        raise KdhError("the task has no hand (hand: none): nothing to write with --hand-only")
    lines = [f"<!-- hand {hand.name}, written by kdh-plan export; SI units (m, rad, N, N*m); the palm body is "
             "the hand frame -->", f'<mujoco model="{hand.name}">', '  <compiler angle="radian" autolimits="true"/>',
             "  <worldbody>", '    <body name="palm">']
    for f in hand.fingers:
        lines += finger_mjcf(f, ls, fs)
    lines += ["    </body>", "  </worldbody>", "</mujoco>"]
    return "\n".join(lines) + "\n"
