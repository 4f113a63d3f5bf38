"""Hands from robot descriptions: URDF (through yourdfpy) and MJCF (through the mujoco package).

A description is read into one tree: every link (URDF) or body (MJCF) knows its parent and the list of
*items* that carry the parent's frame to its own, each either a fixed transform or a joint (revolute or
prismatic, its axis, limits and effort limit).  A finger is the path of items from the palm (the hand
frame) to its tip link; the fixed transforms before the first joint give the base pose (r_b_h, A_b_h),
those after joint j (the next joint's origin and every fixed joint on the way) its fixed part, so the
chain is one :class:`~kdh_kb.models.kinematics.Finger` of :class:`~kdh_kb.models.kinematics.AxisJoint`.

Units: descriptions are in SI (metres, radians, N and N*m, as URDF and MuJoCo models are written); the
caller passes ``length_scale`` (task length units per metre) and ``force_scale`` (task force units per
newton); moments scale with their product.

The parsers are optional (the ``hands`` extra).  yourdfpy reads URDF as it is written (fixed joints kept,
names as given, no mesh loading needed); mujoco compiles MJCF exactly as the simulator will use it
(defaults, childclass, frames, angle units, joint ``ref``).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from kdh_kb.errors import DescriptionError
from kdh_kb.models.kinematics import AxisJoint, Finger, Hand

LENGTH_PER_METRE = {"m": 1.0, "cm": 100.0, "mm": 1000.0}   # task length units per metre
FORCE_PER_NEWTON = {"N": 1.0, "mN": 1000.0}                # task force units per newton
EXTRA_HINT = "install the 'hands' extra: pip install 'kdh_kb[hands]'"
NAMES_SHOWN = 40


@dataclass(frozen=True)
class FingerSpec:
    """What a task file says about one finger of a described hand (lengths in task units)."""

    name: str
    tip: str
    base: str | None = None
    tip_radius: float | None = None       # None: the tip link's sphere in the file (else a point tip)
    tip_center: np.ndarray | None = None  # None: that sphere's centre (else the tip link's origin)
    elbow: float = -1.0
    tau_limit: object = None   # None (the file's effort limits), a number or one per joint


@dataclass
class _Item:
    """One step from a parent frame towards a child frame: a fixed transform or a joint."""

    kind: str                  # "fixed", "revolute", "prismatic"
    X: np.ndarray | None = None  # 4x4 for a fixed item (task length units)
    axis: np.ndarray | None = None
    name: str = ""
    q_min: float = -np.inf
    q_max: float = np.inf
    effort: float = np.inf
    offset: float = 0.0


@dataclass
class Tree:
    """Links/bodies: parent name and the items from the parent's frame to the link's frame."""

    path: str
    root: str
    parent: dict = field(default_factory=dict)   # child -> parent
    items: dict = field(default_factory=dict)    # child -> [ _Item ]
    what: str = "link"
    spheres: dict = field(default_factory=dict)  # link -> (radius, centre (3,)) of its first sphere geometry

    def names(self):
        """Every link/body name, the root first.

        Returns
        -------
        list of str
        """
        return [self.root] + list(self.parent)

    def check_name(self, name, key, finger=None):
        """Check that a task names a link/body of this tree.

        Parameters
        ----------
        name : str
            The name the task gives.
        key : str
            The task key it came from (``"palm"``, ``"tip"``, ``"base"``), for the message.
        finger : str, optional
            The finger it belongs to, for the message.

        Raises
        ------
        DescriptionError
            When no link/body has that name (the message lists up to ``NAMES_SHOWN`` of the names).
        """
        if name not in self.parent and name != self.root:
            names = self.names()
            shown = ", ".join(names[:NAMES_SHOWN]) + (" ..." if len(names) > NAMES_SHOWN else "")
            what = f"finger {finger} {key}" if finger is not None else key
            raise DescriptionError(f"{what}: no {self.what} named {name!r} (the {self.what}s: {shown})", self.path,
                                   finger=finger, key=key)

    def path_items(self, top, tip):
        """Items from ``top`` down to ``tip``, in order (parent to child).

        Parameters
        ----------
        top, tip : str
            The upper link/body (the palm or a finger's base) and one below it.

        Returns
        -------
        list of _Item
            Fixed transforms and joints from the frame of ``top`` to the frame of ``tip``.

        Raises
        ------
        DescriptionError
            When ``tip`` is not below ``top`` (the message names its ancestors).
        """
        chain, node = [], tip
        while node != top:
            if node not in self.parent:
                raise DescriptionError(f"the tip {self.what} {tip!r} is not below {top!r} "
                                       f"(its ancestors: {self._ancestors(tip)})", self.path)
            chain = self.items[node] + chain
            node = self.parent[node]
        return chain

    def _ancestors(self, name):
        out = []
        while name in self.parent:
            name = self.parent[name]
            out.append(name)
        return ", ".join(out) or "none"


def homogeneous4(A, r):
    """The 4x4 homogeneous transform [[A, r], [0, 1]] of a rotation A (3, 3) and a translation r (3,).

    Parameters
    ----------
    A : (3, 3) array
    r : (3,) array

    Returns
    -------
    (4, 4) array
    """
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = A, r
    return X


def _translation4(r):
    return homogeneous4(np.eye(3), r)


# ------------------------------------------------------------------------------------------------
# files
def check_xml(path):
    """Parse ``path`` as XML; a syntax error becomes one line with the parser's line number.

    Parameters
    ----------
    path : str or Path
        A URDF or MJCF file.

    Returns
    -------
    xml.etree.ElementTree.Element
        The root element.

    Raises
    ------
    DescriptionError
        When the file is missing, not a regular file, or malformed XML.
    """
    path = Path(path)
    if not path.is_file():
        raise DescriptionError("the file does not exist" if not path.exists() else "not a regular file", path)
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as exc:
        line = exc.position[0] if getattr(exc, "position", None) else None
        raise DescriptionError(f"malformed XML: {exc.msg if hasattr(exc, 'msg') else exc}", path, line) from None


def urdf_tree(path, length_scale=1.0):
    """The link tree of a URDF file (yourdfpy).

    Parameters
    ----------
    path : str or Path
        The URDF file (SI units).
    length_scale : float
        Task length units per metre: joint origins, prismatic limits and tip spheres are scaled by it.

    Returns
    -------
    Tree
        Links with their parent and items (each joint's origin as a fixed item, then the joint), and the
        first sphere geometry of each link.

    Raises
    ------
    DescriptionError
        When the root is not <robot>, yourdfpy is missing, the links do not form one tree, or a joint is
        mimic, floating, planar or has bad limits or a zero axis.
    """
    root = check_xml(path)
    if root.tag != "robot":
        raise DescriptionError(f"a URDF file has a <robot> root element, this one has <{root.tag}>", path)
    try:
        import yourdfpy
    except ImportError:
        raise DescriptionError(f"reading URDF needs yourdfpy: {EXTRA_HINT}", path) from None
    robot = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False,
                               build_collision_scene_graph=False, load_collision_meshes=False).robot
    children = {j.child for j in robot.joints}
    roots = [lk.name for lk in robot.links if lk.name not in children]
    if len(roots) != 1:
        raise DescriptionError(f"a URDF is a tree with one root link, this one has {len(roots)}: {roots}", path)
    tree = Tree(str(path), roots[0], what="link")
    for j in robot.joints:
        X = np.eye(4) if j.origin is None else np.array(j.origin, float)
        X[:3, 3] *= length_scale
        items = [_Item("fixed", X)]
        if j.mimic is not None:
            raise DescriptionError(f"joint {j.name!r} mimics {j.mimic.joint!r}: coupled joints are not "
                                   "supported (give each joint its own value)", path)
        if j.type in ("revolute", "continuous", "prismatic"):
            items.append(_urdf_joint(j, length_scale, path))
        elif j.type != "fixed":
            raise DescriptionError(f"joint {j.name!r} is {j.type}: only revolute, continuous, prismatic "
                                   "and fixed joints make finger chains", path)
        tree.parent[j.child], tree.items[j.child] = j.parent, items
    for link in robot.links:
        for geom in list(link.collisions) + list(link.visuals):
            if geom.geometry is not None and geom.geometry.sphere is not None:
                centre = np.zeros(3) if geom.origin is None else np.asarray(geom.origin, float)[:3, 3]
                tree.spheres[link.name] = (float(geom.geometry.sphere.radius) * length_scale, centre * length_scale)
                break
    return tree


def _urdf_joint(j, length_scale, path):
    kind = "prismatic" if j.type == "prismatic" else "revolute"
    scale = length_scale if kind == "prismatic" else 1.0
    lo, hi, effort = -np.inf, np.inf, np.inf
    lim = j.limit
    if lim is not None:
        if j.type != "continuous":
            lo = -np.inf if lim.lower is None else float(lim.lower) * scale
            hi = np.inf if lim.upper is None else float(lim.upper) * scale
        if lim.effort is not None and float(lim.effort) > 0:
            effort = float(lim.effort)
    if lo > hi:
        raise DescriptionError(f"joint {j.name!r}: lower limit {lo} above upper limit {hi}", path)
    axis = np.array([1.0, 0.0, 0.0] if j.axis is None else j.axis, float)
    if not np.linalg.norm(axis) > 0:
        raise DescriptionError(f"joint {j.name!r}: the axis is zero", path)
    return _Item(kind, axis=axis / np.linalg.norm(axis), name=j.name, q_min=lo, q_max=hi, effort=effort)


def mjcf_tree(path, length_scale=1.0):
    """The body tree of an MJCF file, as mujoco compiles it.

    Parameters
    ----------
    path : str or Path
        The MJCF file (SI units; mujoco resolves its includes and defaults).
    length_scale : float
        Task length units per metre: body and joint positions, slide limits and sphere geometry are scaled.

    Returns
    -------
    Tree
        Bodies with their parent and items (the body pose, then each joint about its anchor), and the first
        sphere geometry of each body.

    Raises
    ------
    DescriptionError
        When mujoco is missing, the file does not compile, or a joint is free or ball.
    """
    check_xml(path)
    try:
        import mujoco
    except ImportError:
        raise DescriptionError(f"reading MJCF needs mujoco: {EXTRA_HINT}", path) from None
    try:
        m = mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        lines = [s.strip() for s in str(exc).splitlines() if s.strip()]
        raise DescriptionError("MuJoCo cannot compile it: " + "; ".join(lines[:3]), path) from None
    tree = Tree(str(path), m.body(0).name or "world", what="body")
    names = [m.body(i).name or f"body{i}" for i in range(m.nbody)]
    tree.root = names[0]
    for b in range(1, m.nbody):
        X_body = homogeneous4(_quat_matrix(m.body_quat[b]), m.body_pos[b] * length_scale)
        items = [_Item("fixed", X_body)]
        for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
            items += _mjcf_joint(m, j, length_scale, path)
        tree.parent[names[b]], tree.items[names[b]] = names[m.body_parentid[b]], items
    for g in range(m.ngeom):
        b = names[m.geom_bodyid[g]]
        if int(m.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_SPHERE) and b not in tree.spheres:
            tree.spheres[b] = (float(m.geom_size[g, 0]) * length_scale, np.array(m.geom_pos[g]) * length_scale)
    return tree


def _quat_matrix(quat):
    w, x, y, z = np.asarray(quat, float) / np.linalg.norm(quat)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def _mjcf_joint(m, j, length_scale, path):
    import mujoco

    name = m.joint(j).name or f"joint{j}"
    jtype = int(m.jnt_type[j])
    if jtype not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
        raise DescriptionError(f"joint {name!r} is a free or ball joint: only hinge and slide joints make "
                               "finger chains", path)
    kind = "revolute" if jtype == int(mujoco.mjtJoint.mjJNT_HINGE) else "prismatic"
    scale = length_scale if kind == "prismatic" else 1.0
    lo, hi = (m.jnt_range[j] * scale) if m.jnt_limited[j] else (-np.inf, np.inf)
    effort = np.inf
    if m.jnt_actfrclimited[j]:
        effort = float(np.max(np.abs(m.jnt_actfrcrange[j])))
    else:  # actuators on this joint with a force range: the largest joint effort they can give
        for a in range(m.nu):
            if m.actuator_trnid[a, 0] == j and m.actuator_forcelimited[a]:
                gear = abs(float(m.actuator_gear[a, 0]))
                effort = min(effort, float(np.max(np.abs(m.actuator_forcerange[a]))) * gear)
    anchor = m.jnt_pos[j] * length_scale
    offset = -float(m.qpos0[m.jnt_qposadr[j]]) * scale   # mujoco measures joint values from qpos0 (ref)
    return [_Item("fixed", _translation4(anchor)),
            _Item(kind, axis=np.array(m.jnt_axis[j], float), name=name, q_min=float(lo), q_max=float(hi),
                  effort=effort, offset=offset),
            _Item("fixed", _translation4(-anchor))]


# ------------------------------------------------------------------------------------------------
# chains
def _fold(items):
    """Product of fixed items."""
    X = np.eye(4)
    for it in items:
        X = X @ it.X
    return X


def finger_from_items(spec, items, moment_scale, force_scale, where):
    """One Finger from the items between the palm and the tip link.

    Parameters
    ----------
    spec : FingerSpec
        The task's finger (name, tip sphere, elbow, tau_limit).
    items : list of _Item
        The items from the palm's frame to the tip's frame (:meth:`Tree.path_items`).
    moment_scale, force_scale : float
        Task moment units per N*m (revolute effort limits) and force units per N (prismatic ones).
    where : str
        The description file, for error messages.

    Returns
    -------
    Finger
        Base pose from the fixed items before the first joint, one AxisJoint per joint with the fixed
        items after it; torque limits +-tau from the file's efforts unless ``spec.tau_limit`` overrides them.

    Raises
    ------
    DescriptionError
        When there is no joint on the path or tau_limit has the wrong number of values.
    """
    jidx = [k for k, it in enumerate(items) if it.kind != "fixed"]
    if not jidx:
        raise DescriptionError(f"finger {spec.name}: no revolute or prismatic joint between the palm and "
                               f"the tip {spec.tip!r}", where, finger=spec.name, key="tip")
    X_b = _fold(items[:jidx[0]])
    taus = _tau_overrides(spec, len(jidx), where)
    joints = []
    for n, k in enumerate(jidx):
        it = items[k]
        nxt = jidx[n + 1] if n + 1 < len(jidx) else len(items)
        X_post = _fold(items[k + 1:nxt])
        scale = force_scale if it.kind == "prismatic" else moment_scale
        tau = it.effort * scale if taus is None else taus[n]
        joints.append(AxisJoint(axis=it.axis, A_post=X_post[:3, :3], r_post=X_post[:3, 3], kind=it.kind,
                                name=it.name, offset=it.offset, q_min=it.q_min, q_max=it.q_max,
                                tau_min=-tau, tau_max=tau))
    return Finger(name=spec.name, r_b_h=X_b[:3, 3], A_b_h=_orthonormal(X_b[:3, :3]), joints=joints,
                  tip_radius=float(spec.tip_radius or 0.0),
                  tip_center=np.zeros(3) if spec.tip_center is None else spec.tip_center, elbow=spec.elbow)


def _orthonormal(A):
    U, _, Vt = np.linalg.svd(A)
    return U @ Vt


def _tau_overrides(spec, jno, where):
    if spec.tau_limit is None:
        return None
    t = np.atleast_1d(np.asarray(spec.tau_limit, float))
    if t.size not in (1, jno):
        raise DescriptionError(f"finger {spec.name}: tau_limit gives {t.size} values for {jno} joints", where,
                               finger=spec.name, key="tau_limit")
    return np.broadcast_to(t, (jno,))


def _with_tip_sphere(spec, tree):
    """The spec with the tip link's sphere (radius, centre) from the file where the task gives none."""
    if spec.tip_radius is not None or spec.tip not in tree.spheres:
        return spec
    radius, centre = tree.spheres[spec.tip]
    return replace(spec, tip_radius=radius, tip_center=centre if spec.tip_center is None else spec.tip_center)


def hand_from_tree(tree, name, specs, palm=None, length_scale=1.0, force_scale=1.0):
    """A Hand whose frame is the ``palm`` link/body (default: the tree's root).

    Parameters
    ----------
    tree : Tree
        From :func:`urdf_tree` or :func:`mjcf_tree` (already in task length units).
    name : str
    specs : sequence of FingerSpec
        One per finger.
    palm : str, optional
    length_scale, force_scale : float
        Task length units per metre and force units per newton (moment limits scale with their product).

    Returns
    -------
    Hand

    Raises
    ------
    DescriptionError
        When a name is unknown, a tip is not below its palm/base, or joints lie between the palm and a base.
    """
    palm = tree.root if palm is None else palm
    tree.check_name(palm, "palm")
    fingers = []
    for spec in specs:
        tree.check_name(spec.tip, "tip", spec.name)
        top = palm
        if spec.base is not None:
            tree.check_name(spec.base, "base", spec.name)
            above = tree.path_items(palm, spec.base)
            moving = [it.name for it in above if it.kind != "fixed"]
            if moving:
                raise DescriptionError(f"finger {spec.name}: joints {moving} lie between the palm {palm!r} "
                                       f"and the base {spec.base!r} (name a palm below them)", tree.path,
                                       finger=spec.name, key="base")
            top = spec.base
        try:
            items = (tree.path_items(palm, top) if top != palm else []) + tree.path_items(top, spec.tip)
        except DescriptionError as exc:
            exc.finger, exc.key = spec.name, "tip"
            raise
        fingers.append(finger_from_items(_with_tip_sphere(spec, tree), items, length_scale * force_scale,
                                         force_scale, tree.path))
    return Hand(name, fingers)


def load_hand(path, kind, name, specs, palm=None, length_scale=1.0, force_scale=1.0):
    """A Hand from a URDF (``kind="urdf"``) or MJCF (``kind="mjcf"``, or anything else) file.

    Parameters
    ----------
    path : str or Path
    kind : str
    name : str
    specs : sequence of FingerSpec
    palm : str, optional
        The link/body whose frame is the hand frame (default: the tree's root).
    length_scale, force_scale : float
        Task length units per metre and force units per newton.

    Returns
    -------
    Hand
    """
    tree = (urdf_tree if kind == "urdf" else mjcf_tree)(path, length_scale)
    return hand_from_tree(tree, name, specs, palm, length_scale, force_scale)
