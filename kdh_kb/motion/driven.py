"""Finger-driven motion: moves that prescribe the fingers' motion instead of (or besides) the object's.

A move's ``drives`` map a finger to

- ``joint_end``: its joint trajectory q(t) = q_0 + sigma(t / T) (q_end - q_0) from the joint angles at the
  start of the move, with the move's time law sigma; the contact points follow the tip and the object
  (:func:`rate_with_joint_rates`), and a tip that has to slip for it is reported;
- ``relative_rotation``: the fingertip's total rotation relative to the object, a vector in the contact
  frame oi (rolling about the tangent axes x, y and spinning about the normal z), distributed over the move
  by the time law; the joint rates follow from no slip and that relative angular velocity
  (:func:`rate_with_relative_rotation`, exact for fingers of six joints, least squares with fewer).

The object follows the move's screw (no screw: it stays fixed).  Fingers without a drive roll as the object
moves (the rolling equations of their contact model).
"""
from __future__ import annotations

import numpy as np

from kdh_kb.math.screw import time_law
from kdh_kb.motion.contact_kinematics import (
    rate_with_joint_rates,
    rate_with_relative_rotation,
)


class DrivenFingers:
    """The rates of all fingers for a move with drives (a callable for :func:`rk4`)."""

    def __init__(self, rcs, move, X_start):
        self.rcs, self.move = rcs, move
        self.q_start = {rc.finger.name: np.asarray(x[:rc.jno], float).copy() for rc, x in zip(rcs, X_start)}

    def sigma_rate(self, t):
        T = self.move.duration
        return time_law(self.move.law, t / T)[1] / T

    def rates(self, X, r_o_h, A_o_h, twist, t):
        out = []
        ds = self.sigma_rate(t)
        for rc, x in zip(self.rcs, X):
            spec = self.move.drives.get(rc.finger.name)
            if spec is None:
                out.append(rc.rate(x, r_o_h, A_o_h, twist))
            elif "joint_end" in spec:
                qdot = ds * (np.asarray(spec["joint_end"], float) - self.q_start[rc.finger.name])
                out.append(rate_with_joint_rates(rc, x, r_o_h, A_o_h, twist, qdot))
            else:
                A_oi_h = A_o_h @ rc.object_contact_frame(x[rc.jno + 2:])
                w_rel_h = ds * (A_oi_h @ np.asarray(spec["relative_rotation"], float))
                out.append(rate_with_relative_rotation(rc, x, r_o_h, A_o_h, twist, w_rel_h))
        return out

    def step(self, X, pose_rate, t, h):
        """One classical Runge-Kutta step of all fingers from t to t + h."""
        def f(tt, XX):
            r, A, V = pose_rate(tt)
            return self.rates(XX, r, A, V, tt)

        k1 = f(t, X)
        k2 = f(t + h / 2, [x + h / 2 * k for x, k in zip(X, k1)])
        k3 = f(t + h / 2, [x + h / 2 * k for x, k in zip(X, k2)])
        k4 = f(t + h, [x + h * k for x, k in zip(X, k3)])
        return [x + h / 6 * (a + 2 * b + 2 * c + d) for x, a, b, c, d in zip(X, k1, k2, k3, k4)]
