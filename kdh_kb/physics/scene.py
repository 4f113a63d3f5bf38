"""The MuJoCo scene of a task as MJCF text: the one place that writes MJCF (importable without mujoco).

The hand frame h is MuJoCo's world frame.  Every finger is a chain of bodies, one per Denavit-Hartenberg
joint: body j sits at the origin of DH frame j-1 and turns with joint j about its local z axis; the
grasp's joint angles are baked into the body orientations and given as each hinge's ``ref``, so the
model's initial configuration (``qpos0``) *is* the planned configuration, the hinge values are the
task's joint angles, and a viewer opens on the grasp.  The fingertip is a sphere of the finger's tip
radius (geom ``tip_<finger>``, site ``tip_<finger>`` at its centre); links are capsules that collide
with nothing.  Each joint has a torque motor (``ctrlrange`` from the torque limits).

The object is a free body whose frame is the task's object frame (at the centre of mass for the bundled
shapes), with one geom of the task's shape.  Only the explicit contact pairs ``c1..cN`` (object, tip)
collide, each with the condim of its contact model (P 1, PF 3, SF 4), friction (mu_t, mu_t, mu_n) and
the soft-contact settings below (docs/physics.md explains the choice).

Units: the task's length and force units with seconds; the consistent mass unit is then force /
(length / s^2), i.e. kg for mm and mN (and for m and N).  Defaults (documented, override by keyword):
object mass from ``object.mass`` (kg) or a density of 1000 kg/m^3; 20 g per link and 10 g per tip.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from kdh_kb.errors import KdhError
from kdh_kb.math.rigid import rotation_about_axis

CONDIM = {"P": 1, "PF": 3, "SF": 4}
DENSITY_KG_M3 = 1000.0
LENGTH_PER_METRE = {"mm": 1e3, "m": 1.0, "cm": 1e2}
GRAVITY_M_S2 = 9.81


class SceneError(KdhError):
    """A task whose hand or object cannot be written as a MuJoCo model (says which part and why)."""


@dataclass(frozen=True)
class SceneSettings:
    """Numerical settings of the scene (docs/physics.md).

    - timestep : s.  solref : (time constant s, damping ratio) of every contact.
    - solimp : MuJoCo's impedance (d0, dwidth, width, midpoint, power); width in length units.
    - margin : contact detection distance (length units).  MuJoCo's contact acts from ``dist < margin`` on
      (a contact surface ``margin`` out), so it is kept tiny: the tips start touching (dist = 0) and are
      detected at once.
    - tip_stiffness : force/length at each fingertip from the joint stiffness about the planned angles.
    - joint_damping : force*length*s/rad, armature : rotor inertia (mass*length^2), on every finger joint.
    - noslip_iterations : MuJoCo's no-slip post-solver (Coulomb friction without creep).
    - link_mass, tip_mass, object_mass : kg (None: the task's ``object.mass`` or the density default).
    - gravity : along the hand frame's -z, off by default as in the planner; the fingers' links are
      gravity compensated (``gravcomp``), as a hand's controller does.
    - friction_scale : the simulated mu_t and mu_n are the task's times this factor (a what-if).
    - cone : MuJoCo's friction cone, ``elliptic`` (the paper's exact cone) or ``pyramidal``.
    """

    timestep: float = 2e-4
    solref: tuple = (2e-3, 1.0)
    solimp: tuple = (0.99, 0.999, 0.01, 0.5, 2.0)
    margin: float = 1e-4
    tip_stiffness: float = 500.0
    joint_damping: float = 200.0
    armature: float = 50.0
    noslip_iterations: int = 5
    link_mass: float = 0.02
    tip_mass: float = 0.01
    object_mass: float | None = None
    gravity: bool = False
    friction_scale: float = 1.0
    cone: str = "elliptic"

    def with_(self, **kw):
        """A copy with the given fields replaced; a keyword whose value is None keeps the field as it is.

        Parameters
        ----------
        **kw
            Field names and their new values.

        Returns
        -------
        SceneSettings
        """
        return replace(self, **{k: v for k, v in kw.items() if v is not None})


def _num(x):
    return f"{float(x):.17g}"


def _vec(v):
    return " ".join(_num(x) for x in np.asarray(v, float).ravel())


def _xyaxes(A):
    """MJCF orientation of a rotation matrix: its first two columns."""
    A = np.asarray(A, float)
    return _vec(np.concatenate([A[:, 0], A[:, 1]]))


def _mass_unit_scale(units):
    """Length units per metre of the task's ``units`` (the mass unit follows from it)."""
    length = units.length
    if length not in LENGTH_PER_METRE:
        raise SceneError(f"length unit {length!r} is not one of {sorted(LENGTH_PER_METRE)}: the MuJoCo scene needs "
                         f"a length unit it can scale gravity and density to")
    return LENGTH_PER_METRE[length]


def object_geom(obj):
    """The MJCF geom type and size string of the task's object shape (object frame = geom frame).

    MuJoCo sizes a cylinder by radius and half length, a box by half extents:

    Parameters
    ----------
    obj : object section
        With ``shape`` and that shape's sizes (``radius``, ``length``, ``size``, ``semi_axes``).

    Returns
    -------
    gtype : str
        ``"cylinder"``, ``"sphere"``, ``"box"``, ``"ellipsoid"`` or ``"mesh"``.
    size : str or None
        MJCF ``size`` attribute (length units); None for a mesh.

    Raises
    ------
    SceneError
        For a shape with no MuJoCo geom.

    Examples
    --------
    >>> from types import SimpleNamespace as Section
    >>> object_geom(Section(shape="cylinder", radius=12.5, length=120))
    ('cylinder', '12.5 60')
    >>> object_geom(Section(shape="box", size=(30, 30, 60)))
    ('box', '15 15 30')
    """
    shape = obj.shape
    if shape == "cylinder":
        return "cylinder", _vec([obj.radius, obj.length / 2])
    if shape == "sphere":
        return "sphere", _vec([obj.radius])
    if shape == "box":
        return "box", _vec(np.asarray(obj.size, float) / 2)
    if shape == "ellipsoid":
        return "ellipsoid", _vec(obj.semi_axes)
    if shape == "mesh":
        return "mesh", None
    raise SceneError(f"object shape {shape!r} has no MuJoCo geom")


def object_volume(obj):
    """Volume of the object section's shape (length units cubed); any shape not named here is read as an
    ellipsoid.

    Parameters
    ----------
    obj : object section
        A cylinder, sphere, box or ellipsoid.

    Returns
    -------
    float
    """
    shape = obj.shape
    if shape == "cylinder":
        return np.pi * obj.radius ** 2 * obj.length
    if shape == "sphere":
        return 4.0 / 3.0 * np.pi * obj.radius ** 3
    if shape == "box":
        return float(np.prod(obj.size))
    return 4.0 / 3.0 * np.pi * float(np.prod(obj.semi_axes))


def object_mass(task, settings):
    """The object's mass: the settings', the task's ``object.mass``, else 1000 kg/m^3 times its volume.

    Parameters
    ----------
    task : Task
        Reads ``task.object`` and ``task.units``.
    settings : SceneSettings
        Its ``object_mass`` wins when set.

    Returns
    -------
    float or None
        Mass in the consistent mass unit (kg for mm and mN); None for a mesh without a mass (MuJoCo
        integrates the density over the mesh itself).
    """
    if settings.object_mass is not None:
        return float(settings.object_mass)
    if task.object.mass:
        return float(task.object.mass)
    if task.object.shape == "mesh":
        return None
    per_m = _mass_unit_scale(task.units)
    return DENSITY_KG_M3 * object_volume(task.object) / per_m**3


def _object_xml(task, settings):
    """(asset lines, body lines) of the object: a free body in the object frame with its geom, a site at
    the frame origin and one site per contact frame (named as the contacts, ``c1..cN``)."""
    g, obj = task.grasp, task.object
    gtype, gsize = object_geom(obj)
    mass = object_mass(task, settings)
    inertia = (f'mass="{_num(mass)}"' if mass is not None
               else f'density="{_num(DENSITY_KG_M3 / _mass_unit_scale(task.units) ** 3)}"')
    assets = []
    if gtype == "mesh":
        assets = ["  <asset>", f'    <mesh name="object" file="{obj.mesh}" scale="{_vec([obj.scale] * 3)}"/>',
                  "  </asset>"]
        shape = 'type="mesh" mesh="object"'
    else:
        shape = f'type="{gtype}" size="{gsize}"'
    body = [f'    <body name="object" pos="{_vec(g.r_o_h)}" xyaxes="{_xyaxes(g.A_o_h)}">',
            '      <freejoint name="object"/>',
            f'      <geom name="object" {shape} {inertia} contype="0" conaffinity="0" rgba="0.3 0.6 0.9 1"/>',
            '      <site name="object" size="1"/>']
    body += [f'      <site name="{c.name}" pos="{_vec(c.r_oi_o)}" xyaxes="{_xyaxes(c.A_oi_o)}" size="0.5"/>'
             for c in g.contacts]
    body.append("    </body>")
    return assets, body


def check_buildable(task):
    """Raise SceneError (one line) when the task's hand cannot become a MuJoCo model.

    Parameters
    ----------
    task : Task
        Its grasp must have a hand, every contact a finger with a tip sphere; its length unit must be one
        of ``LENGTH_PER_METRE`` and its object shape one MuJoCo has.

    Raises
    ------
    SceneError
        Naming the contact, finger or unit at fault.
    """
    g = task.grasp
    if g.hand is None:
        raise SceneError("the task has no hand (hand: none): a MuJoCo check needs fingers that hold the object")
    for c in g.contacts:
        if c.finger is None:
            raise SceneError(f"contact {c.name} names no finger: every contact needs a fingertip in MuJoCo")
        f = g.hand.finger(c.finger)
        if not f.tip_radius > 0:
            raise SceneError(f"finger {f.name} has no fingertip sphere (tip_radius 0): MuJoCo needs a tip geom "
                             f"to make contact {c.name}")
    _mass_unit_scale(task.units)
    object_geom(task.object)


def joint_parts(joint, q):
    """Split frame j in frame j-1 at joint value q into the joint's motion and the fixed transform after it.

    ``A_j_jm1 = A_motion A_post`` and ``r_j_jm1 = r_motion + A_motion r_post``.  A revolute joint turns by
    q + offset about ``axis`` (z of frame j-1 for a Denavit-Hartenberg joint); a prismatic one slides along
    it.  Works for any joint with ``transform(q)`` (and ``kind``, ``axis``, ``offset`` when not DH).

    Parameters
    ----------
    joint : Joint or AxisJoint
    q : float
        Joint value (rad or length units).

    Returns
    -------
    kind : str
        ``"revolute"`` or ``"prismatic"``.
    axis : (3,) array
        Unit joint axis in frame j-1.
    A_motion : (3, 3) array
        Rotation by q + offset about the axis (the identity for a prismatic joint).
    r_motion : (3,) array
        (q + offset) axis for a prismatic joint, else zero.
    A_post : (3, 3) array
        Fixed rotation after the motion.
    r_post : (3,) array
        Fixed offset after the motion.

    Raises
    ------
    SceneError
        For a joint kind that is neither revolute nor prismatic (no MuJoCo hinge or slide).

    Examples
    --------
    >>> from kdh_kb.math.rigid import rot_x
    >>> from kdh_kb.models.kinematics import Joint
    >>> kind, axis, A_m, r_m, A_post, r_post = joint_parts(Joint(a=20.0, alpha=np.pi / 2), 0.3)
    >>> kind, axis.tolist(), np.allclose(A_post, rot_x(np.pi / 2)), r_post.round(12).tolist()
    ('revolute', [0.0, 0.0, 1.0], True, [20.0, 0.0, 0.0])
    """
    kind = getattr(joint, "kind", "revolute")
    axis = getattr(joint, "axis", None)
    axis = np.array([0.0, 0.0, 1.0]) if axis is None else np.asarray(axis, float) / np.linalg.norm(axis)
    s = q + getattr(joint, "offset", 0.0)
    A, r = joint.transform(q)
    if kind == "prismatic":
        return kind, axis, np.eye(3), s * axis, A, r - s * axis
    if kind != "revolute":
        raise SceneError(f"a joint of kind {kind!r} has no MuJoCo hinge or slide")
    A_m = rotation_about_axis(axis, s)
    return kind, axis, A_m, np.zeros(3), A_m.T @ A, A_m.T @ r


def _joint_xml(finger, j, joint, qj, settings, pad):
    """The hinge or slide of joint j (1-based) at the body origin, its value ``ref`` = the grasp's."""
    kind, axis = joint_parts(joint, qj)[:2]
    rng = (f' range="{_num(joint.q_min)} {_num(joint.q_max)}" limited="true"'
           if np.isfinite(joint.q_min) and np.isfinite(joint.q_max) else ' limited="false"')
    return (f'{pad}  <joint name="q_{finger.name}_{j}" type="{"slide" if kind == "prismatic" else "hinge"}" '
            f'axis="{_vec(axis)}" ref="{_num(qj)}"{rng} damping="{_num(settings.joint_damping)}" '
            f'armature="{_num(settings.armature)}"/>')


def _finger_xml(finger, q, settings, indent):
    """The body chain of one finger at joint values q (list of lines): body j at the origin of frame j-1,
    turned (or slid) by joint j's value, so that the model's qpos0 is q."""
    n = finger.name
    pad = " " * indent
    lines = [f'{pad}<body name="base_{n}" pos="{_vec(finger.r_b_h)}" xyaxes="{_xyaxes(finger.A_b_h)}">']
    pos, A_prev = np.zeros(3), np.eye(3)
    for j, (joint, qj) in enumerate(zip(finger.joints, q), start=1):
        pad = " " * (indent + 2 * j)
        _, _, A_m, r_m, A_post, r_post = joint_parts(joint, qj)
        lines.append(f'{pad}<body name="link_{n}_{j}" pos="{_vec(pos + A_prev @ r_m)}" '
                     f'xyaxes="{_xyaxes(A_prev @ A_m)}" gravcomp="1">')
        lines.append(_joint_xml(finger, j, joint, qj, settings, pad))
        if np.linalg.norm(r_post) > 1e-9:
            lines.append(f'{pad}  <geom name="link_{n}_{j}" type="capsule" fromto="0 0 0 {_vec(r_post)}" '
                         f'size="{_num(max(finger.tip_radius, 1.0) / 2)}" mass="{_num(settings.link_mass)}" '
                         f'contype="0" conaffinity="0" rgba="0.6 0.6 0.7 1"/>')
        else:
            lines.append(f'{pad}  <inertial pos="0 0 0" mass="{_num(settings.link_mass)}" '
                         f'diaginertia="{_vec([settings.link_mass] * 3)}"/>')
        pos, A_prev = r_post, A_post
    tip = pos + A_prev @ finger.tip_center
    pad = " " * (indent + 2 * finger.jno + 2)
    lines.append(f'{pad}<geom name="tip_{n}" type="sphere" pos="{_vec(tip)}" size="{_num(finger.tip_radius)}" '
                 f'mass="{_num(settings.tip_mass)}" contype="0" conaffinity="0" rgba="0.9 0.5 0.2 1"/>')
    lines.append(f'{pad}<site name="tip_{n}" pos="{_vec(tip)}" size="{_num(finger.tip_radius / 5)}"/>')
    for j in range(finger.jno, -1, -1):
        lines.append(" " * (indent + 2 * j) + "</body>")
    return lines


def joint_stiffness(finger, q, k_tip):
    """Per-joint stiffness that gives about ``k_tip`` at the fingertip: ``k_j = k_tip |J_v[:, j]|^2``, the
    diagonal of J_v^T k_tip J_v at the grasp (J_v: the tip centre's).

    A stretched planar two-link finger (links 2 and 1): the tip is 3 and 1 from the joint axes.

    Parameters
    ----------
    finger : Finger
    q : (jno,) array_like
        The grasp's joint values.
    k_tip : float
        Wanted tip stiffness (force/length).

    Returns
    -------
    (jno,) array
        k_j in force*length/rad (force/length for a prismatic joint).

    Examples
    --------
    >>> from kdh_kb.models.kinematics import Finger, Joint
    >>> f = Finger("1", np.zeros(3), np.eye(3), [Joint(a=2.0, alpha=0.0), Joint(a=1.0, alpha=0.0)])
    >>> joint_stiffness(f, np.zeros(2), 10.0).tolist()
    [90.0, 10.0]
    """
    J_v = finger.jacobian(q, finger.tip_center)[:3]
    return k_tip * np.sum(J_v**2, axis=0)


def _actuators_xml(hand, q_all, fingers, settings):
    """One motor per joint: tau = ctrl + k_j (q_grasp - q), clipped to the torque limits (forcerange).
    ``ctrl`` carries the plan's tau = D f; the stiffness term is zero in the planned configuration."""
    lines = ["  <actuator>"]
    for name in fingers:
        finger = hand.finger(name)
        q = np.asarray(q_all[name], float)
        k = joint_stiffness(finger, q, settings.tip_stiffness)
        for j, joint in enumerate(finger.joints, start=1):
            lim = (f' forcelimited="true" forcerange="{_num(joint.tau_min)} {_num(joint.tau_max)}"'
                   if np.isfinite(joint.tau_min) and np.isfinite(joint.tau_max) else ' forcelimited="false"')
            lines.append(f'    <general name="tau_{name}_{j}" joint="q_{name}_{j}" gaintype="fixed" gainprm="1" '
                         f'biastype="affine" biasprm="{_num(k[j - 1] * q[j - 1])} {_num(-k[j - 1])} 0" '
                         f'ctrllimited="false"{lim}/>')
    lines.append("  </actuator>")
    return lines


def _pairs_xml(grasp, settings, gaps=None):
    """The contact pairs; ``gaps`` (contact name -> start gap) widen a pair's margin by its gap, so that
    a tip that starts that far off (a faceted mesh's surface) acts as touching."""
    lines = ["  <contact>"]
    for c in grasp.contacts:
        margin = settings.margin + max(0.0, float((gaps or {}).get(c.name, 0.0)))
        mu_t, mu_n = settings.friction_scale * c.mu_t, settings.friction_scale * c.mu_n
        friction = _vec([mu_t, mu_t, mu_n, 0.0, 0.0])
        lines.append(f'    <pair name="{c.name}" geom1="object" geom2="tip_{c.finger}" condim="{CONDIM[c.model]}" '
                     f'friction="{friction}" solref="{_vec(settings.solref)}" solimp="{_vec(settings.solimp)}" '
                     f'margin="{_num(margin)}" gap="0"/>')
    lines.append("  </contact>")
    return lines


def build_mjcf(task, q=None, settings=None, gaps=None, **overrides):
    """MJCF text of the task's hand holding its object in the planned configuration.

    Parameters
    ----------
    task : Task
        Uses ``task.grasp`` (hand, contacts, object pose, joint angles), ``task.object`` (shape, size,
        mass) and ``task.units``.
    q : dict, optional
        finger name -> joint angles (rad) replacing the grasp's IK angles.
    settings : SceneSettings, optional
        Numerical settings (default: ``SceneSettings()``).
    gaps : dict, optional
        contact name -> the tip's start distance from the object, added to that pair's margin.
    **overrides
        Single fields of ``settings`` replaced (``timestep=1e-4``; None keeps a field).

    Returns
    -------
    str
        The MJCF document (``mujoco.MjModel.from_xml_string`` reads it; MuJoCo's viewer opens it).

    Raises
    ------
    SceneError
        From :func:`check_buildable`.
    """
    settings = (settings or SceneSettings()).with_(**overrides)
    check_buildable(task)
    g = task.grasp
    q_all = dict(g.joint_angles or {})
    q_all.update({k: np.asarray(v, float) for k, v in (q or {}).items()})
    used = [c.finger for c in g.contacts]
    per_m = _mass_unit_scale(task.units)
    gravity = [0.0, 0.0, -GRAVITY_M_S2 * per_m] if settings.gravity else [0.0, 0.0, 0.0]
    assets, body = _object_xml(task, settings)
    lines = [f'<mujoco model="{task.name}">',
             '  <compiler angle="radian" autolimits="true"/>',
             *assets,
             (f'  <option timestep="{_num(settings.timestep)}" gravity="{_vec(gravity)}" cone="{settings.cone}" '
             f'integrator="implicitfast" noslip_iterations="{settings.noslip_iterations}"/>'),
             ('  <visual><scale contactwidth="0.05" contactheight="0.02" forcewidth="0.02"/>'
             '<map force="0.002"/></visual>'),
             "  <worldbody>",
             '    <light pos="0 0 200" dir="0 0 -1"/>']
    for name in used:
        finger = g.hand.finger(name)
        qf = finger.check_q(q_all[name])
        lines += _finger_xml(finger, qf, settings, indent=4)
    lines += [*body, "  </worldbody>"]
    lines += _pairs_xml(g, settings, gaps)
    lines += _actuators_xml(g.hand, q_all, used, settings)
    lines.append("</mujoco>")
    return "\n".join(lines) + "\n"
