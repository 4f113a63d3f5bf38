"""Hand and finger kinematics (sections 3.2 and 7).

A finger is a serial chain of joints.  Joint j moves frame j against frame j-1 by a motion about
(revolute) or along (prismatic) a fixed axis of frame j-1, followed by a fixed transform:
``T_j_jm1(q) = Motion(axis_j, q_j + offset_j) Fixed_j``.  Two joint types build such chains:

- :class:`Joint`, standard Denavit-Hartenberg parameters (our documented choice for typed-in hands):
  the axis is z of frame j-1 and ``Fixed_j = Tz(d_j) Tx(a_j) Rx(alpha_j)``;
- :class:`AxisJoint`, any axis and any fixed transform: what a URDF or MJCF chain becomes once the next
  joint's origin (and every fixed joint in between) is folded into ``Fixed_j`` (kdh_kb/models/loaders.py).
  Frame 0 is the finger base b_i, placed in the hand
frame h by ``(r_b_h, A_b_h)``; the last frame is the fingertip frame f_i.  The fingertip surface is a
sphere of radius ``tip_radius`` about ``tip_center`` (in f_i coordinates).

For the Karlsruhe Dextrous Hand the DH rows (a, alpha, d) = (l1, 90 deg, 0), (l2, 0, 0), (l3, 0, 0)
reproduce the closed form of section 7 exactly (see tests/test_kinematics.py).

The chain product is coded once, in :class:`~kdh_kb.models.chain.ChainStack`: F chains of n joints each
evaluated together (stacked ``(F, ...)`` arrays), a single finger being the case F = 1 (:meth:`Finger.forward_hand`,
:meth:`Finger.jacobian`); the rolling fingertips of :mod:`kdh_kb.motion` use the same stack.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from kdh_kb.errors import UnreachableError
from kdh_kb.math.rigid import check_rotation, check_vector3, rot_x, rot_z
from kdh_kb.models.chain import Z_AXIS as Z_AXIS  # re-exported: the chain's names are read from here too
from kdh_kb.models.chain import ChainStack
from kdh_kb.models.chain import cross_columns as cross_columns


@dataclass(frozen=True)
class Joint:
    """One revolute joint: DH parameters (a, alpha, d, offset), limits and torque limits."""

    a: float
    alpha: float
    d: float = 0.0
    offset: float = 0.0
    q_min: float = -np.pi
    q_max: float = np.pi
    tau_min: float = -np.inf
    tau_max: float = np.inf

    def transform(self, q):
        """Frame j in frame j-1 for joint angle q: ``Rz(q + offset) Tz(d) Tx(a) Rx(alpha)``.

        Parameters
        ----------
        q : float
            Joint angle (rad).

        Returns
        -------
        A_j_jm1 : (3, 3) array
            Rotation of frame j in frame j-1.
        r_j_jm1 : (3,) array
            Origin of frame j in frame j-1 (length units).
        """
        A = rot_z(q + self.offset) @ rot_x(self.alpha)
        r = rot_z(q + self.offset) @ np.array([self.a, 0.0, self.d])
        return A, r

    kind = "revolute"
    axis = None  # z of frame j-1

    @property
    def length(self):
        """A length scale of the link (for IK tolerances)."""
        return abs(self.a) + abs(self.d)


@dataclass(frozen=True)
class AxisJoint:
    """A revolute or prismatic joint about/along ``axis`` (unit, frame j-1), then the fixed (A_post, r_post).

    Frame j in frame j-1: revolute ``A = R(axis, q + offset) A_post``, ``r = R(axis, q + offset) r_post``;
    prismatic ``A = A_post``, ``r = (q + offset) axis + r_post``.  Limits in radians or length units,
    torque limits in moment or force units.
    """

    axis: np.ndarray
    A_post: np.ndarray
    r_post: np.ndarray
    kind: str = "revolute"
    name: str = ""
    offset: float = 0.0
    q_min: float = -np.pi
    q_max: float = np.pi
    tau_min: float = -np.inf
    tau_max: float = np.inf

    def __post_init__(self):
        if self.kind not in ("revolute", "prismatic"):
            raise ValueError(f"joint {self.name}: kind must be revolute or prismatic, got {self.kind!r}")
        axis = check_vector3(self.axis, f"joint {self.name} axis")
        n = np.linalg.norm(axis)
        if not n > 0:
            raise ValueError(f"joint {self.name}: the axis is zero")
        object.__setattr__(self, "axis", axis / n)
        object.__setattr__(self, "A_post", check_rotation(self.A_post, f"joint {self.name} fixed rotation"))
        object.__setattr__(self, "r_post", check_vector3(self.r_post, f"joint {self.name} fixed offset"))
        # Rodrigues R(axis, th) A_post = A_post + sin(th) K A_post + (1 - cos(th)) K^2 A_post, K = [axis]x:
        # the three constant (3, 4) blocks [A_post | r_post], [K A_post | K r_post], [K^2 ...] once
        K = np.array([[0.0, -self.axis[2], self.axis[1]], [self.axis[2], 0.0, -self.axis[0]],
                      [-self.axis[1], self.axis[0], 0.0]])
        P = np.column_stack([self.A_post, self.r_post])
        object.__setattr__(self, "_blocks", (P, K @ P, K @ K @ P))

    def transform(self, q):
        """Frame j in frame j-1 for joint value q (the class docstring's formulas; Rodrigues' blocks for revolute).

        Parameters
        ----------
        q : float
            Joint value: an angle (rad) for a revolute joint, a length for a prismatic one.

        Returns
        -------
        A_j_jm1 : (3, 3) array
            A_post, turned about the axis for a revolute joint.
        r_j_jm1 : (3,) array
            Origin of frame j in frame j-1 (length units).
        """
        if self.kind == "prismatic":
            return self.A_post, (q + self.offset) * self.axis + self.r_post
        P, KP, KKP = self._blocks
        th = q + self.offset
        X = P + np.sin(th) * KP + (1.0 - np.cos(th)) * KKP
        return X[:, :3], X[:, 3]

    @property
    def length(self):
        """A length scale of the link, |r_post| (for IK tolerances)."""
        return float(np.linalg.norm(self.r_post))


@dataclass(frozen=True)
class Finger:
    """A finger: base pose in the hand frame, a chain of revolute joints, a spherical fingertip."""

    name: str
    r_b_h: np.ndarray
    A_b_h: np.ndarray
    joints: tuple
    tip_radius: float = 0.0
    tip_center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    elbow: float = -1.0  # closed-form IK branch: sign of the last joint angle (KDH: -1 curls inward)
    closed_form: str | None = None  # "kdh" when the KDH closed-form IK applies

    def __post_init__(self):
        object.__setattr__(self, "r_b_h", check_vector3(self.r_b_h, f"finger {self.name} base position"))
        object.__setattr__(self, "A_b_h", check_rotation(self.A_b_h, f"finger {self.name} base rotation"))
        object.__setattr__(self, "tip_center", check_vector3(self.tip_center, f"finger {self.name} tip centre"))
        object.__setattr__(self, "joints", tuple(self.joints))
        object.__setattr__(self, "chain", ChainStack([self]))

    @property
    def jno(self):
        """The number of joints."""
        return len(self.joints)

    @property
    def is_dh(self):
        """True when every joint is a DH joint (the batched DH paths of motion/ apply)."""
        return all(isinstance(j, Joint) for j in self.joints)

    def per_joint(self, key):
        """One attribute of every joint: ``per_joint("q_min")`` are the lower joint limits.

        Parameters
        ----------
        key : str
            A joint attribute (``q_min``, ``q_max``, ``tau_min``, ``tau_max``, ``offset``, ...).

        Returns
        -------
        (jno,) array
        """
        return np.array([getattr(j, key) for j in self.joints])

    q_min = property(lambda self: self.per_joint("q_min"), doc="Lower joint limits, shape (jno,).")
    q_max = property(lambda self: self.per_joint("q_max"), doc="Upper joint limits, shape (jno,).")
    tau_min = property(lambda self: self.per_joint("tau_min"), doc="Lower joint torque limits, shape (jno,).")
    tau_max = property(lambda self: self.per_joint("tau_max"), doc="Upper joint torque limits, shape (jno,).")

    def check_q(self, q):
        """Joint values as a float array of the finger's length.

        Parameters
        ----------
        q : (jno,) array_like
            Joint values (rad or length units per joint).

        Returns
        -------
        (jno,) array

        Raises
        ------
        ValueError
            When ``q`` does not have shape (jno,).
        """
        q = np.asarray(q, dtype=float)
        if q.shape != (self.jno,):
            raise ValueError(f"finger {self.name} has {self.jno} joints, got joint angles of shape {q.shape}")
        return q

    def joint_frames(self, q):
        """Frames 0..jno of the chain in the base frame b.

        Parameters
        ----------
        q : (jno,) array_like
            Joint values.

        Returns
        -------
        A_j_b : list of (3, 3) array
            Rotation of frame j in frame b, j = 0..jno (frame 0 is b itself, the last the fingertip frame f).
        r_j_b : list of (3,) array
            Origin of frame j in frame b.
        """
        H = self.chain.poses(self.check_q(q)[None], base=False)[:, 0]
        return list(H[:, :3, :3]), list(H[:, :3, 3])

    def forward(self, q):
        """Direct kinematics of the fingertip frame in the base frame.

        Parameters
        ----------
        q : (jno,) array_like
            Joint values (rad, or length units for prismatic joints).

        Returns
        -------
        r_f_b : (3,) array
            Origin of the fingertip frame f in frame b.
        A_f_b : (3, 3) array
            Rotation of frame f in frame b.
        """
        As, rs = self.joint_frames(q)
        return rs[-1], As[-1]

    def forward_hand(self, q):
        """The fingertip frame in the hand frame: ``r_f_h = r_b_h + A_b_h r_f_b(q)``, ``A_f_h = A_b_h A_f_b(q)`` (3.2).

        Parameters
        ----------
        q : (jno,) array_like
            One value per joint.

        Returns
        -------
        r_f_h : (3,) array
            Origin of the fingertip frame f in the hand frame h.
        A_f_h : (3, 3) array
            Rotation of frame f in frame h.
        """
        H = self.chain.poses(self.check_q(q)[None])[-1, 0]
        return H[:3, 3], H[:3, :3]

    def jacobian(self, q, point_f=None):
        """Geometric Jacobian in the hand frame of a point fixed to the fingertip frame.

        Parameters
        ----------
        q : (jno,) array_like
            The configuration.
        point_f : (3,) array_like, optional
            The point in fingertip coordinates (default: the fingertip frame origin).

        Returns
        -------
        (6, jno) array
            Rows 0-2: linear velocity of the point (J_v); rows 3-5: angular velocity (J_w), per unit joint rate.
        """
        A, r, Z, P = self.chain.frames(self.check_q(q)[None])
        p_h = r if point_f is None else r + A @ np.asarray(point_f, float)
        J_v, J_w = self.chain.jacobian(Z, P, p_h)
        return np.concatenate([J_v[0], J_w[0]])

    def tip_center_hand(self, q):
        """Centre of the fingertip sphere in the hand frame.

        Parameters
        ----------
        q : (jno,) array_like
            Joint values of the finger, in order from the base.

        Returns
        -------
        (3,) array
            r_f_h + A_f_h tip_center.
        """
        r_f_h, A_f_h = self.forward_hand(q)
        return r_f_h + A_f_h @ self.tip_center

    def within_limits(self, q, tol=1e-9):
        """Whether every joint value lies within its limits (``tol`` slack).

        Parameters
        ----------
        q : (jno,) array_like
            Values to test against q_min and q_max.
        tol : float
            Slack on each limit (rad or length units).

        Returns
        -------
        bool
        """
        q = self.check_q(q)
        return bool(np.all(q >= self.q_min - tol) and np.all(q <= self.q_max + tol))

    # ----------------------------------------------------------------------------------------------
    # inverse kinematics
    def inverse(self, target_h, q0=None):
        """Joint angles that put the fingertip sphere's centre at ``target_h`` (hand frame).

        Closed form for the KDH finger, damped least squares otherwise (and as a fallback when the
        closed form's solutions break a joint limit).

        Parameters
        ----------
        target_h : (3,) array_like
            Wanted tip-sphere centre in the hand frame.
        q0 : (jno,) array_like, optional
            First start of the damped least squares (default zeros); the closed form ignores it.

        Returns
        -------
        (jno,) array
            Joint values within the limits.

        Raises
        ------
        UnreachableError
            Naming the finger and how far the target is out of reach.
        """
        target_h = check_vector3(target_h, "IK target")
        if self.closed_form == "kdh":
            q = self._inverse_kdh(target_h)
            if q is not None:
                return q
        return self.inverse_dls(target_h, q0=q0)

    def _inverse_kdh(self, target_h):
        """Closed-form IK of the KDH finger (base revolute + planar two-link), tip centre at origin of f."""
        if np.linalg.norm(self.tip_center) > 0:
            return None
        p = self.A_b_h.T @ (target_h - self.r_b_h)
        l1, l2, l3 = (j.a for j in self.joints)
        candidates = []
        base = np.arctan2(p[1], p[0])
        rho_xy = np.hypot(p[0], p[1])
        for q1, rho in ((base, rho_xy - l1), (base + np.pi, -rho_xy - l1)):
            z = p[2]
            c3 = (rho**2 + z**2 - l2**2 - l3**2) / (2 * l2 * l3)
            if abs(c3) > 1.0 + 1e-12:
                continue
            c3 = float(np.clip(c3, -1.0, 1.0))
            for sign in (self.elbow, -self.elbow):
                q3 = sign * np.arccos(c3)
                q2 = np.arctan2(z, rho) - np.arctan2(l3 * np.sin(q3), l2 + l3 * np.cos(q3))
                q = np.array([q1, q2, q3]) - np.array([j.offset for j in self.joints])
                q = (q + np.pi) % (2 * np.pi) - np.pi
                if self.within_limits(q):
                    candidates.append(q)
        if not candidates:
            return None
        return candidates[0]

    def inverse_dls(self, target_h, q0=None, damping=1e-2, tol=1e-9, max_iter=300, restarts=8):
        """Damped least-squares IK on the tip centre, joint limits clamped at every step.

        Clamped DLS can stall in a local minimum; it restarts from the middle of the joint ranges and from
        seeded random points (deterministic), and reports the closest approach when all fail.

        Parameters
        ----------
        target_h : (3,) array
            Wanted tip-sphere centre in the hand frame.
        q0 : (jno,) array_like, optional
            First start (default zeros).
        damping : float
            Damping factor, relative to the chain's length scale (lambda = damping * scale, 1e-2 of it near
            the target).
        tol : float
            Stop a start when the error is below ``tol`` times the length scale.
        max_iter : int
            Iterations per start.
        restarts : int
            Random starts after the given one and the mid-range one.

        Returns
        -------
        (jno,) array
            The first start's result whose error is below 1e-6 times the length scale.

        Raises
        ------
        UnreachableError
            When no start gets there (with the smallest error reached).
        """
        starts = [np.zeros(self.jno) if q0 is None else np.asarray(q0, float)]
        lo = np.where(np.isfinite(self.q_min), self.q_min, -np.pi)
        hi = np.where(np.isfinite(self.q_max), self.q_max, np.pi)
        starts.append((lo + hi) / 2)
        rng = np.random.default_rng(12345)
        starts += [rng.uniform(lo, hi) for _ in range(restarts)]
        best_err = np.inf
        for q_start in starts:
            q, err = self._dls_from(target_h, q_start, damping, tol, max_iter)
            best_err = min(best_err, err)
            if err < 1e-6 * self._scale():
                return q
        raise UnreachableError(self.name, best_err, target_h)

    def _scale(self):
        return max(sum(j.length for j in self.joints), 1.0)

    def _dls_from(self, target_h, q, damping, tol, max_iter):
        q = np.clip(q, self.q_min, self.q_max)
        best_q, best_err = q.copy(), np.inf
        scale = self._scale()
        for _ in range(max_iter):
            e = target_h - self.tip_center_hand(q)
            err = np.linalg.norm(e)
            if err < best_err:
                best_q, best_err = q.copy(), err
            if err < tol * scale:
                return q, err
            J = self.jacobian(q, self.tip_center)[:3]
            lam2 = (damping * scale) ** 2 * (1.0 if err > 1e-3 * scale else 1e-4)
            dq = J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(3), e)
            q = np.clip(q + dq, self.q_min, self.q_max)
        return best_q, best_err


@dataclass(frozen=True)
class Hand:
    """A hand: any number of fingers (fno), each with its own number of joints (jno_i)."""

    name: str
    fingers: tuple

    def __post_init__(self):
        object.__setattr__(self, "fingers", tuple(self.fingers))
        names = [f.name for f in self.fingers]
        if len(set(names)) != len(names):
            raise ValueError(f"hand {self.name}: finger names must be unique, got {names}")

    @property
    def fno(self):
        """The number of fingers."""
        return len(self.fingers)

    def finger(self, key):
        """Finger by 1-based index or by name.

        Parameters
        ----------
        key : int or str
            1..fno, or a finger's name.

        Returns
        -------
        Finger

        Raises
        ------
        KeyError
            When no finger has that index or name.
        """
        if isinstance(key, (int, np.integer)) and not isinstance(key, bool):
            if not 1 <= key <= self.fno:
                raise KeyError(f"hand {self.name} has fingers 1..{self.fno}, not {key}")
            return self.fingers[key - 1]
        for f in self.fingers:
            if f.name == str(key):
                return f
        raise KeyError(f"hand {self.name} has no finger {key!r} (fingers: {[f.name for f in self.fingers]})")
