"""Move sequences of section 2 and the motion computation of section 3, with forces at every step.

A task's ``motions`` is a list of moves::

    FREE_MOVE      ::= motion_spec force_spec
    GUARDED_MOVE   ::= motion_spec force_spec sensor_spec
    COMPLIANT_MOVE ::= motion_spec force_spec stiffness_spec

- motion_spec: a screw (axis direction and point in the object frame at the start of the move, the total
  angle phi_ges and length s_ges), a time law, the duration and the number of steps
  (:mod:`kdh_kb.math.screw`).
- force_spec: the external wrench on the object along the move (object frame): ``wrench`` (reached at the
  end; ``wrench_start`` at the start, default the same, linear in the time law in between) and/or
  ``force_area: task`` (the grasp forces must then hold every vertex of the task's force area).
- sensor_spec (guarded moves): termination conditions on simulated quantities, checked after every step;
  the first that holds ends the move (an event) and the next move starts from there.
- stiffness_spec (compliant moves): a diagonal Cartesian stiffness (translational, rotational) in the
  object frame.  The object deflects quasi-statically from its commanded pose by
  ``delta = K^{-1} (w(t) - w(0))`` (measured from the start of the move so that the pose is continuous),
  ``A = A_cmd exp(S(delta_rot))``, ``r = r_cmd + A_cmd delta_trans``; the twist of that pose is exact
  (right Jacobian of SO(3)), so the rolling constraints hold along the executed motion.

The run itself (rolling, forces and checks at every step) is :mod:`kdh_kb.motion.simulator`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from kdh_kb.math.rigid import rotation_angle_axis, skew, so3_exp  # noqa: F401  (so3_exp: also imported from here)
from kdh_kb.math.screw import ScrewTrajectory, time_law

if TYPE_CHECKING:
    from kdh_kb.motion.driven import FingerDrive
    from kdh_kb.motion.sensors import Sensor


# ------------------------------------------------------------------------------------------------
# move specifications
@dataclass
class Move:
    """One move of a sequence (angles in radians, wrenches in the object frame)."""

    kind: str
    name: str
    direction: np.ndarray
    point: np.ndarray
    phi_ges: float
    s_ges: float
    law: str
    duration: float
    steps: int
    wrench_start: np.ndarray = field(default_factory=lambda: np.zeros(6))
    wrench_end: np.ndarray = field(default_factory=lambda: np.zeros(6))
    use_force_area: bool = False
    sensors: tuple[Sensor, ...] = ()        # in the order of the sensor_spec
    stiffness: np.ndarray | None = None     # (6,) diagonal: translational then rotational
    index: int = 0
    hole: object = None                     # a compliance.HoleFrame: the wrench comes from the force simulator
    drives: tuple[FingerDrive, ...] = ()    # one a driven finger
    object_free: bool = False               # the driven fingers move the object (no screw)

    def drive_of(self, finger):
        """The drive of one finger, None when the move does not drive it.

        Parameters
        ----------
        finger : str
            The finger's name.

        Returns
        -------
        FingerDrive or None
        """
        return next((d for d in self.drives if d.finger == finger), None)

    def wrench(self, t):
        """External wrench at time t of the move and its time derivative, linear in the time law from
        ``wrench_start`` to ``wrench_end``.

        Parameters
        ----------
        t : float
            Time since the move's start.

        Returns
        -------
        w : (6,) array
            (force, moment), object frame.
        w_dot : (6,) array
            dw/dt.
        """
        sig, dsig = time_law(self.law, t / self.duration)
        dw = self.wrench_end - self.wrench_start
        return self.wrench_start + sig * dw, dsig / self.duration * dw


# ------------------------------------------------------------------------------------------------
# executed object motion (commanded screw plus the compliant deflection)
def so3_right_jacobian(theta):
    """J_r(theta) with d/dt exp(S(theta)) = exp(S(theta)) S(J_r(theta) theta') (a series for |theta| < 1e-8).

    Parameters
    ----------
    theta : (3,) array
        Rotation vector (rad).

    Returns
    -------
    (3, 3) array
    """
    a = float(np.linalg.norm(theta))
    S = skew(theta)
    if a < 1e-8:
        return np.eye(3) - 0.5 * S + S @ S / 6.0
    return np.eye(3) - (1 - np.cos(a)) / a**2 * S + (a - np.sin(a)) / a**3 * S @ S


@dataclass
class ExecutedMotion:
    """Pose and twist of the object along one move: the screw, deflected when a stiffness is given."""

    trajectory: ScrewTrajectory
    move: Move
    _cache: dict = field(default_factory=dict, repr=False)

    def deflection(self, t):
        """The compliant deflection K^{-1} (w(t) - w(0)) and its rate, in the object frame; zero without stiffness.

        Parameters
        ----------
        t : float
            Time since the start of the move, where the wrench is read.

        Returns
        -------
        delta : (6,) array
            (translation, rotation vector).
        delta_dot : (6,) array
            Its time derivative.
        """
        if self.move.stiffness is None:
            return np.zeros(6), np.zeros(6)
        w, dw = self.move.wrench(t)
        return (w - self.move.wrench_start) / self.move.stiffness, dw / self.move.stiffness

    def __call__(self, t):
        """(r_o_h, A_o_h, twist (6,)) at time t of the move (read-only arrays: they are cached, since
        RK4 asks for t + h/2 twice and the step's record for t + h again)."""
        hit = self._cache.get(t)
        if hit is None:
            if len(self._cache) > 8:
                self._cache.clear()
            hit = self._cache[t] = self._evaluate(t)
        return hit

    def _evaluate(self, t):
        r_c, A_c, V = self.trajectory.pose_twist(t)
        if self.move.stiffness is None:
            return r_c, A_c, V
        d, dd = self.deflection(t)
        E = so3_exp(d[3:])
        A = A_c @ E
        r = r_c + A_c @ d[:3]
        w = V[3:] + A @ (so3_right_jacobian(d[3:]) @ dd[3:])
        v = V[:3] + skew(V[3:]) @ (A_c @ d[:3]) + A_c @ dd[:3]
        return r, A, np.concatenate([v, w])


def rotation_vector(A):
    """Rotation vector (axis times angle) of a rotation matrix (for the CSV time series).

    Parameters
    ----------
    A : (3, 3) array
        Orthonormal, determinant +1.

    Returns
    -------
    (3,) array
        Angle in [0, pi] (rad) times the unit axis.
    """
    angle, axis = rotation_angle_axis(A)
    return angle * axis
