"""A task's hand, object and contacts as MJCF (SI units), readable by MuJoCo's compiler and viewer.

Each finger is a body tree below the palm body (the hand frame): a fixed base body, one body per joint
(the joint's origin as the body pose, a hinge or slide at the body origin, its range and actuator force
range) and a tip body with the fingertip sphere geom.  The object is a fixed body with its geom and one
site per contact frame (``c1..cN``); a keyframe ``grasp`` holds the task's joint angles.

The physics check builds its own simulation scene (kdh_kb/physics/scene.py when present); this writer is
the export's, and reading its file back (``hand: {mjcf: ...}``) gives the DH model's kinematics.
"""
from __future__ import annotations

import numpy as np

from kdh_kb.export.frames import finger_joints, fmt, mesh_file_for, quat_of
from kdh_kb.export.urdf import link_name, si_scales

LINK_INERTIAL = '<inertial pos="0 0 0" mass="0.001" diaginertia="1e-08 1e-08 1e-08"/>'


def _pose(A, r, ls):
    return f'pos="{fmt(np.asarray(r) / ls)}" quat="{fmt(quat_of(A))}"'


def finger_mjcf(finger, ls, fs, indent="      "):
    """The nested bodies of one finger (a list of lines)."""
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


def object_geom_mjcf(obj, ls):
    """(geom attributes, asset line or None) of a task's object section."""
    if "mesh" in obj:
        return 'type="mesh" mesh="object_mesh"', None
    shape = obj["shape"]
    if shape == "sphere":
        return f'type="sphere" size="{fmt(obj["radius"] / ls)}"', None
    if shape == "cylinder":
        return f'type="cylinder" size="{fmt([obj["radius"] / ls, obj["length"] / ls / 2])}"', None
    if shape == "box":
        return f'type="box" size="{fmt(np.asarray(obj["size"], float) / ls / 2)}"', None
    return f'type="ellipsoid" size="{fmt(np.asarray(obj["semi_axes"], float) / ls)}"', None


def _mesh_asset(task, ls, out_dir):
    s = float(task.object.get("scale", 1.0)) / ls
    return (f'    <mesh name="object_mesh" file="{mesh_file_for(task.object, task.base_dir, out_dir)}" '
            f'scale="{fmt([s, s, s])}"/>')


def scene_mjcf(task, hand_only=False, out_dir=None):
    """The MJCF text of a task: hand (if any), object with contact sites and a ``grasp`` keyframe."""
    ls, fs = si_scales(task.units)
    g = task.grasp
    name = task.name if not hand_only or g.hand is None else g.hand.name
    lines = [(f"<!-- {'hand' if hand_only else 'task'} {name}, written by kdh-plan export; SI units (m, rad, N, "
              "N*m); the palm body is the hand frame -->"), f'<mujoco model="{name}">',
             '  <compiler angle="radian" autolimits="true"/>']
    if not hand_only and "mesh" in task.object:
        lines += ["  <asset>", _mesh_asset(task, ls, out_dir), "  </asset>"]
    lines += ["  <worldbody>", '    <body name="palm">']
    if g.hand is not None:
        for f in g.hand.fingers:
            lines += finger_mjcf(f, ls, fs)
    if not hand_only:
        geom, _ = object_geom_mjcf(task.object, ls)
        lines += [f'      <body name="object" {_pose(g.A_o_h, g.r_o_h, ls)}>', f'        <geom name="object" {geom}/>']
        lines += [f'        <site name="{c.name}" {_pose(c.A_oi_o, c.r_oi_o, ls)} size="{fmt(0.002)}"/>'
                  for c in g.contacts]
        lines.append("      </body>")
    lines += ["    </body>", "  </worldbody>"]
    if not hand_only and g.hand is not None and g.joint_angles:
        qpos = []
        for f in g.hand.fingers:
            q = g.joint_angles.get(f.name, np.zeros(f.jno))
            qpos += [qj / (ls if j.kind == "prismatic" else 1.0) for qj, j in zip(q, f.joints)]
        lines += ["  <keyframe>", f'    <key name="grasp" qpos="{fmt(qpos)}"/>', "  </keyframe>"]
    lines.append("</mujoco>")
    return "\n".join(lines) + "\n"
