"""A task's hand, object and contacts as URDF (SI units, as URDF tools expect).

The palm link is the hand frame h; each finger is a fixed base link, one link per joint and a tip link
with the fingertip sphere as its collision geometry; the object is a link fixed in the palm at the task's
pose; every contact frame oi is a link ``c1..cN`` fixed to the object (z = the outward normal), so RViz,
meshcat or MuJoCo show the grasp as planned.  Reading the file back (``hand: {urdf: ...}``) gives the same
kinematics to rounding (tests/test_descriptions.py).
"""
from __future__ import annotations

import numpy as np

from kdh_kb.errors import KdhError
from kdh_kb.export.frames import finger_joints, fmt, mesh_file_for, rpy_of, unit_scales

VELOCITY = 1.0   # rad/s or m/s written in <limit> (URDF requires one; kdh_kb uses none)
# a nominal inertia on every moving link: kdh_kb ignores it, simulators (MuJoCo) refuse massless moving links
LINK_INERTIAL = ('<inertial><mass value="0.001"/>'
                 '<inertia ixx="1e-08" ixy="0" ixz="0" iyy="1e-08" iyz="0" izz="1e-08"/></inertial>')


def link_name(finger_name, part):
    """The name of one link or joint of a finger in a written description.

    Parameters
    ----------
    finger_name : str
    part : str
        E.g. ``base``, ``link2``, ``tip`` or the joint's own name.

    Returns
    -------
    str
        ``finger_<finger_name>_<part>``.
    """
    return f"finger_{finger_name}_{part}"


def si_scales(units):
    """(length units per metre, force units per newton) or a KdhError naming the unknown unit.

    Parameters
    ----------
    units : mapping
        The task's units, read at ``length`` and ``force``.

    Returns
    -------
    ls, fs : float

    Raises
    ------
    KdhError
        When the length is not m, cm or mm, or the force not N or mN.
    """
    ls, fs = unit_scales(units)
    if ls is None or fs is None:
        raise KdhError(f"cannot write SI units from length {units.get('length')!r} and force "
                       f"{units.get('force')!r} (known: m, cm, mm and N, mN)")
    return ls, fs


def _origin(A, r, ls):
    return f'<origin xyz="{fmt(np.asarray(r) / ls)}" rpy="{fmt(rpy_of(A))}"/>'


def _fixed(name, parent, child, A, r, ls):
    return (f'  <joint name="{name}" type="fixed">\n    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
            f'    {_origin(A, r, ls)}\n  </joint>')


def finger_urdf(finger, ls, fs, parent="palm"):
    """URDF elements of one finger below ``parent``: base link, one link and joint per joint, tip link.

    Parameters
    ----------
    finger : Finger
    ls : float
        Task length units per metre.
    fs : float
        Task force units per newton.
    parent : str
        The link the finger's base is fixed to.

    Returns
    -------
    list of str
        Link and joint elements, each possibly over several lines.
    """
    out = []
    base = link_name(finger.name, "base")
    out += [f'  <link name="{base}"/>', _fixed(link_name(finger.name, "base_fixed"), parent, base,
                                                finger.A_b_h, finger.r_b_h, ls)]
    joints, (A_tip, r_tip) = finger_joints(finger)
    prev = base
    for k, j in enumerate(joints, 1):
        link = link_name(finger.name, f"link{k}")
        lin = j.kind == "prismatic"
        kind = "continuous" if not lin and not (np.isfinite(j.q_min) and np.isfinite(j.q_max)) else j.kind
        qs = ls if lin else 1.0
        effort = j.effort / (fs if lin else fs * ls) if np.isfinite(j.effort) else 0.0
        limit = f'effort="{fmt(effort)}" velocity="{VELOCITY}"'
        if kind != "continuous":
            limit = f'lower="{fmt(j.q_min / qs)}" upper="{fmt(j.q_max / qs)}" ' + limit
        joint = (f'  <joint name="{link_name(finger.name, j.name)}" type="{kind}">\n    <parent link="{prev}"/>\n'
                 f'    <child link="{link}"/>\n    {_origin(j.A, j.r, ls)}\n    <axis xyz="{fmt(j.axis)}"/>\n'
                 f'    <limit {limit}/>\n  </joint>')
        out += [f'  <link name="{link}">{LINK_INERTIAL}</link>', joint]
        prev = link
    tip = link_name(finger.name, "tip")
    sphere = ""
    if finger.tip_radius > 0:
        sphere = (f'\n    <collision name="{tip}_sphere">\n      {_origin(np.eye(3), finger.tip_center, ls)}\n'
                  f'      <geometry><sphere radius="{fmt(finger.tip_radius / ls)}"/></geometry>\n    </collision>')
    out += [f'  <link name="{tip}">{sphere}\n  </link>',
            _fixed(link_name(finger.name, "tip_fixed"), prev, tip, A_tip, r_tip, ls)]
    return out


def object_geometry_urdf(obj, ls, out_dir=None, base_dir=None):
    """The <geometry> of a task's object section (an ellipsoid has none in URDF: its bounding sphere).

    Parameters
    ----------
    obj : ObjectSection
    ls : float
        Task length units per metre.
    out_dir : str or Path or None
        The written file's directory (a mesh below it is named relative to it).
    base_dir : str or Path or None
        The task file's directory (None: the current one), against which a relative mesh path is read.

    Returns
    -------
    str
        One element: ``<mesh>``, ``<cylinder>``, ``<box>`` or ``<sphere>``.
    """
    if obj.shape == "mesh":
        s = obj.scale / ls
        return f'<mesh filename="{mesh_file_for(obj, base_dir or ".", out_dir)}" scale="{fmt([s, s, s])}"/>'
    if obj.shape == "cylinder":
        return f'<cylinder radius="{fmt(obj.radius / ls)}" length="{fmt(obj.length / ls)}"/>'
    if obj.shape == "box":
        return f'<box size="{fmt(np.asarray(obj.size, float) / ls)}"/>'
    radius = obj.radius if obj.shape == "sphere" else max(obj.semi_axes)
    return f'<sphere radius="{fmt(radius / ls)}"/>'


def scene_urdf(task, hand_only=False, out_dir=None):
    """The URDF text of a task: hand (if any), object and contact frames (unless ``hand_only``).

    Parameters
    ----------
    task : Task
    hand_only : bool
        Write the hand alone, named after it.
    out_dir : str or Path or None
        The written file's directory (for the object's mesh path).

    Returns
    -------
    str
        The whole file, ending in a newline.

    Raises
    ------
    KdhError
        When the task's units have no SI scale.
    """
    ls, fs = si_scales(task.units.as_dict())
    g = task.grasp
    name = task.name if not hand_only or g.hand is None else g.hand.name
    lines = ['<?xml version="1.0"?>',
             (f"<!-- {'hand' if hand_only else 'task'} {name}, written by kdh-plan export; SI units "
              "(m, rad, N, N*m); the palm link is the hand frame -->"),
             f'<robot name="{name}">', '  <link name="palm"/>']
    if g.hand is not None:
        for f in g.hand.fingers:
            lines += finger_urdf(f, ls, fs)
    if not hand_only:
        geom = object_geometry_urdf(task.object, ls, out_dir, task.base_dir)
        lines += [(f'  <link name="object">\n    <visual><geometry>{geom}</geometry></visual>\n'
                   f'    <collision><geometry>{geom}</geometry></collision>\n  </link>'),
                  _fixed("object_fixed", "palm", "object", g.A_o_h, g.r_o_h, ls)]
        for c in g.contacts:
            lines += [f'  <link name="{c.name}"/>', _fixed(f"{c.name}_fixed", "object", c.name, c.A_oi_o, c.r_oi_o, ls)]
    lines.append("</robot>")
    return "\n".join(lines) + "\n"
