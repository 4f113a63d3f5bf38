"""Object trajectories of section 3.1: screw motions with a time law.

A screw motion turns the object by ``phi`` about the axis a: x = p + u r (point ``p`` and unit direction
``r`` given in the object frame at the start of the motion) and slides it by ``s`` along r.  With the
pose (r_o_h, A_o_h) at the start, the paper's t(a, phi) and R(a, phi) give at every time

.. math::  r'_{o,h} = r_{o,h} + A_{o,h} (t(a, \\phi) + s r), \\qquad A'_{o,h} = A_{o,h} R(a, \\phi)

``phi(t) = phi_ges * sigma(t / T)`` and ``s(t) = s_ges * sigma(t / T)`` share one time law sigma
(linear, cubic or quintic, sigma(0) = 0, sigma(1) = 1).  The object twist in the hand frame follows in
closed form: ``w_o_h = phi' A_o_h r`` and ``v_o_h = w_o_h x (r_o_h(t) - x_h) + s' A_o_h r`` with x_h the
axis point in the hand frame, i.e. ``d/dt`` of the pose above (tests check it by finite differences).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from kdh_kb.math.rigid import (
    check_rotation,
    check_vector3,
    rotation_about_axis,
    screw_translation,
    skew,
)


def _linear(tau):
    return tau, np.ones_like(tau)


def _cubic(tau):
    return 3 * tau**2 - 2 * tau**3, 6 * tau - 6 * tau**2


def _quintic(tau):
    return 10 * tau**3 - 15 * tau**4 + 6 * tau**5, 30 * tau**2 - 60 * tau**3 + 30 * tau**4


TIME_LAWS = {"linear": _linear, "cubic": _cubic, "quintic": _quintic}


def time_law(name, tau):
    """(sigma, dsigma/dtau) of a time law at normalised time ``tau`` in [0, 1] (clipped).

    Parameters
    ----------
    name : str
        ``linear``, ``cubic`` or ``quintic``.
    tau : float
        Normalised time t / T.

    Returns
    -------
    sigma : float
        The fraction of the motion done, sigma(0) = 0, sigma(1) = 1.
    dsigma : float
        Its derivative with respect to tau.

    Raises
    ------
    ValueError
        For an unknown law.

    Examples
    --------
    >>> time_law("cubic", 0.5)
    (0.5, 1.5)
    """
    if name not in TIME_LAWS:
        raise ValueError(f"time law must be one of {sorted(TIME_LAWS)}, got {name!r}")
    tau = min(max(float(tau), 0.0), 1.0)     # np.clip's value; np.clip on a float costs ~3 us a call
    s, ds = TIME_LAWS[name](tau)
    return float(s), float(ds)


@dataclass(frozen=True)
class ScrewTrajectory:
    """A screw motion of the object from the start pose (r0_o_h, A0_o_h) over ``duration``.

    Parameters
    ----------
    r0_o_h, A0_o_h : (3,), (3, 3)
        Object pose in the hand frame at the start.
    direction : (3,)
        Screw axis direction r in start-object coordinates (normalised here).
    point : (3,)
        A point p of the screw axis in start-object coordinates.
    phi_ges, s_ges : float
        Total rotation angle (rad) and total translation along r.
    duration : float
        T > 0; ``law`` the time law name.
    """

    r0_o_h: np.ndarray
    A0_o_h: np.ndarray
    direction: np.ndarray
    point: np.ndarray
    phi_ges: float
    s_ges: float
    duration: float
    law: str = "linear"
    _r_h: np.ndarray = field(init=False, repr=False, compare=False)    # the axis direction, hand frame
    _x_h: np.ndarray = field(init=False, repr=False, compare=False)    # a point of the axis, hand frame

    def __post_init__(self):
        object.__setattr__(self, "r0_o_h", check_vector3(self.r0_o_h, "start position"))
        object.__setattr__(self, "A0_o_h", check_rotation(self.A0_o_h, "start rotation"))
        r = check_vector3(self.direction, "screw direction")
        n = np.linalg.norm(r)
        if n < 1e-12:
            raise ValueError("the screw direction must not be the zero vector")
        object.__setattr__(self, "direction", r / n)
        object.__setattr__(self, "point", check_vector3(self.point, "screw axis point"))
        if not self.duration > 0:
            raise ValueError(f"a motion's duration must be positive, got {self.duration}")
        time_law(self.law, 0.0)  # raises for an unknown law
        # the axis direction and a point of it in the hand frame: fixed along the motion
        object.__setattr__(self, "_r_h", self.A0_o_h @ self.direction)
        object.__setattr__(self, "_x_h", self.r0_o_h + self.A0_o_h @ self.point)

    def phi_s(self, t):
        """(phi, s, phi', s') at time t.

        Parameters
        ----------
        t : float
            Time since the start of the motion, clipped to [0, duration].

        Returns
        -------
        phi, s, dphi, ds : float
            Angle (rad) and slide done by time t, and their rates.
        """
        sig, dsig = time_law(self.law, t / self.duration)
        rate = dsig / self.duration
        return self.phi_ges * sig, self.s_ges * sig, self.phi_ges * rate, self.s_ges * rate

    def pose(self, t):
        """(r_o_h, A_o_h) at time t: the paper's t(a, phi) and R(a, phi).

        Parameters
        ----------
        t : float

        Returns
        -------
        r_o_h : (3,) ndarray
            The object's origin in the hand frame.
        A_o_h : (3, 3) ndarray
            Its rotation.

        Examples
        --------
        >>> half_turn = ScrewTrajectory(np.zeros(3), np.eye(3), [0, 0, 1], [1, 0, 0], np.pi, 0.0, 1.0)
        >>> np.round(half_turn.pose(1.0)[0], 12) + 0.0
        array([2., 0., 0.])
        """
        phi, s, _, _ = self.phi_s(t)
        r_o_h = self.r0_o_h + self.A0_o_h @ (screw_translation(self.direction, self.point, phi)
                                             + s * self.direction)
        A_o_h = self.A0_o_h @ rotation_about_axis(self.direction, phi)
        return r_o_h, A_o_h

    def twist(self, t):
        """Object twist (v_o_h, w_o_h), shape (6,): velocity of the object origin and angular velocity,
        both in hand coordinates.

        Parameters
        ----------
        t : float

        Returns
        -------
        (6,) ndarray
        """
        return self.pose_twist(t)[2]

    def pose_twist(self, t):
        """(r_o_h, A_o_h, twist) at time t in one evaluation.

        Parameters
        ----------
        t : float
            As for :meth:`phi_s`.

        Returns
        -------
        r_o_h, A_o_h : ndarray (3,) and (3, 3)
            The pose, as :meth:`pose` gives it.
        twist : (6,) ndarray
            (v_o_h, w_o_h) as :meth:`twist`.
        """
        phi, s, dphi, ds = self.phi_s(t)
        R = rotation_about_axis(self.direction, phi)
        p = self.point
        r_o_h = self.r0_o_h + self.A0_o_h @ (p - R @ p + s * self.direction)
        A_o_h = self.A0_o_h @ R
        r_h, x_h = self._r_h, self._x_h                       # the axis is fixed in the hand frame
        w = dphi * r_h
        v = skew(w) @ (r_o_h - x_h) + ds * r_h
        return r_o_h, A_o_h, np.concatenate([v, w])


def step_times(duration, steps):
    """The ``steps + 1`` sample times 0, T/steps, ..., T.

    Parameters
    ----------
    duration : float
    steps : int
        At least 1.

    Returns
    -------
    (steps + 1,) ndarray

    Examples
    --------
    >>> step_times(1.0, 4)
    array([0.  , 0.25, 0.5 , 0.75, 1.  ])
    """
    if int(steps) < 1:
        raise ValueError(f"a motion needs at least one step, got {steps}")
    return np.linspace(0.0, float(duration), int(steps) + 1)
