"""Finger-driven motion: moves that prescribe the fingers' motion instead of (or besides) the object's.

A move's ``drives`` are :class:`FingerDrive` entries, one a driven finger, each giving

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

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from kdh_kb.math.rigid import skew, so3_exp
from kdh_kb.math.screw import time_law
from kdh_kb.motion.contact_kinematics import (
    rate_with_joint_rates,
    rate_with_relative_rotation,
)


@dataclass(frozen=True)
class FingerDrive:
    """How a move drives one finger (an entry of its ``finger_spec``, read by :mod:`kdh_kb.io.motions`).

    Exactly one of the three is given.

    Attributes
    ----------
    finger : str
        The finger's name.
    joint_end : (n,) tuple of float or None
        The joint angles (rad) the finger's n joints reach at the end of the move.
    relative_rotation : (3,) tuple of float or None
        The fingertip's total rotation relative to the object (rad), a vector in the contact frame oi.
    joint_rate : callable or None
        For programs (a task file cannot give one): ``(rc, x, r_o_h, A_o_h, t) -> q'``, the finger's joint
        rates (n,) at time t of the move.
    """

    finger: str
    joint_end: tuple | None = None
    relative_rotation: tuple | None = None
    joint_rate: Callable | None = None


class DrivenFingers:
    """The rates of all fingers for a move with drives (a callable for :func:`rk4`)."""

    def __init__(self, rcs, move, X_start):
        self.rcs, self.move = rcs, move
        self.q_start = {rc.finger.name: np.asarray(x[:rc.jno], float).copy() for rc, x in zip(rcs, X_start)}

    def sigma_rate(self, t):
        """d sigma / dt of the move's time law at time t (per time unit).

        Parameters
        ----------
        t : float
            Time within the move (0..duration).

        Returns
        -------
        float
        """
        T = self.move.duration
        return time_law(self.move.law, t / T)[1] / T

    def joint_rates(self, X, r_o_h, A_o_h, t):
        """q' of every joint-driven finger (None for the others): the time law's, or a ``joint_rate``
        callable's (rc, x, r_o_h, A_o_h, t) -> q' (for programs; task files give ``joint_end``).

        Parameters
        ----------
        X : list of (jno_i + 4,) array
            The fingers' states.
        r_o_h, A_o_h : (3,) array, (3, 3) array
            Object pose, hand frame.
        t : float
            Time within the move.

        Returns
        -------
        list of (jno_i,) array or None
        """
        ds = self.sigma_rate(t)
        out = []
        for rc, x in zip(self.rcs, X):
            drive = self.move.drive_of(rc.finger.name)
            if drive is not None and drive.joint_rate is not None:
                out.append(np.asarray(drive.joint_rate(rc, x, r_o_h, A_o_h, t), float))
            elif drive is not None and drive.joint_end is not None:
                out.append(ds * (np.asarray(drive.joint_end, float) - self.q_start[rc.finger.name]))
            else:
                out.append(None)
        return out

    def rates(self, X, r_o_h, A_o_h, twist, t):
        """The state rates of every finger: rolling for an undriven finger, the contact points following a
        joint-driven one, no slip with the prescribed relative rotation for a rotation-driven one.

        Parameters
        ----------
        X : list of (jno_i + 4,) array
            States, one per finger.
        r_o_h, A_o_h : (3,) array, (3, 3) array
        twist : (6,) array
            Object twist (v, w), hand frame.
        t : float

        Returns
        -------
        list of (jno_i + 4,) array
        """
        out = []
        ds = self.sigma_rate(t)
        qdots = self.joint_rates(X, r_o_h, A_o_h, t)
        for rc, x, qdot in zip(self.rcs, X, qdots):
            drive = self.move.drive_of(rc.finger.name)
            if drive is None:
                out.append(rc.rate(x, r_o_h, A_o_h, twist))
            elif qdot is not None:
                out.append(rate_with_joint_rates(rc, x, r_o_h, A_o_h, twist, qdot))
            else:
                A_oi_h = A_o_h @ rc.object_contact_frame(x[rc.jno + 2:])
                w_rel_h = ds * (A_oi_h @ np.asarray(drive.relative_rotation, float))
                out.append(rate_with_relative_rotation(rc, x, r_o_h, A_o_h, twist, w_rel_h))
        return out

    def step(self, X, pose_rate, t, h):
        """One classical Runge-Kutta step of all fingers from t to t + h, the object following ``pose_rate``.

        Parameters
        ----------
        X : list of (jno_i + 4,) array
            States at t.
        pose_rate : callable
            t -> (r_o_h, A_o_h, twist) of the object.
        t, h : float
            Time and step.

        Returns
        -------
        list of (jno_i + 4,) array
            States at t + h.
        """
        def f(tt, XX):
            r, A, V = pose_rate(tt)
            return self.rates(XX, r, A, V, tt)

        k1 = f(t, X)
        k2 = f(t + h / 2, [x + h / 2 * k for x, k in zip(X, k1)])
        k3 = f(t + h / 2, [x + h / 2 * k for x, k in zip(X, k2)])
        k4 = f(t + h, [x + h * k for x, k in zip(X, k3)])
        return [x + h / 6 * (a + 2 * b + 2 * c + d) for x, a, b, c, d in zip(X, k1, k2, k3, k4)]

    def step_free(self, X, motion, t, h):
        """One Runge-Kutta-Munthe-Kaas step of the fingers and the free object they move: the object pose
        as (r, theta) with A = exp(S(theta)) A_t, theta' = dexp^-1(theta) w; updates ``motion``.

        Parameters
        ----------
        X : list of (jno_i + 4,) array
            The fingers' states at t.
        motion : FreeObjectMotion
            The object's pose at t; on return its pose, twist, residual and rank at t + h.
        t, h : float
            Time and step.

        Returns
        -------
        list of (jno_i + 4,) array
            The fingers' states at t + h.
        """
        r0, A0 = motion.r_o_h, motion.A_o_h
        n = [len(x) for x in X]

        def f(tt, Z):
            Xs = np.split(Z[6:], np.cumsum(n)[:-1])
            r, th = Z[:3], Z[3:6]
            A = so3_exp(th) @ A0
            V, _, _ = object_twist(self.rcs, Xs, r, A, self.joint_rates(Xs, r, A, tt))
            rates = self.rates(Xs, r, A, V, tt)
            return np.concatenate([V[:3], dexp_inv(th, V[3:]), *rates])

        Z = np.concatenate([r0, np.zeros(3), *X])
        k1 = f(t, Z)
        k2 = f(t + h / 2, Z + h / 2 * k1)
        k3 = f(t + h / 2, Z + h / 2 * k2)
        k4 = f(t + h, Z + h * k3)
        Z = Z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        X = np.split(Z[6:], np.cumsum(n)[:-1])
        motion.r_o_h, motion.A_o_h = Z[:3], so3_exp(Z[3:6]) @ A0
        qd = self.joint_rates(X, motion.r_o_h, motion.A_o_h, t + h)
        motion.twist, motion.residual, motion.rank = object_twist(self.rcs, X, motion.r_o_h, motion.A_o_h, qd)
        return list(X)


# ------------------------------------------------------------------------------------------------
# a free object moved by its driven fingers
def object_twist(rcs, X, r_o_h, A_o_h, qdots):
    """The object twist the driven fingers impose, least squares over their no-slip rows
    (PF, SF: v + w x r_i = J_c,i q'_i; SF also n_i . w = n_i . J_w,i q'_i; P: the normal component only).

    Parameters
    ----------
    rcs : list of RollingContact
    X : list of (jno_i + 4,) array
        The fingers' states.
    r_o_h, A_o_h : (3,) array, (3, 3) array
        Object pose.
    qdots : list of (jno_i,) array or None
        Joint rates of the driven fingers (None: a finger that follows the object).

    Returns
    -------
    V : (6,) array
        Object twist (v, w), hand frame.
    residual : float
        |A V - b| / |b| (0: the fingers agree on one rigid motion).
    rank : int
        Rank of the rows.
    """
    rows, rhs = [], []
    for rc, x, qd in zip(rcs, X, qdots):
        if qd is None:                                  # an undriven finger follows the object
            continue
        g = rc.geometry(x, r_o_h, A_o_h)
        r = A_o_h @ g["r_oi_o"]
        n = A_o_h @ g["n_o"]
        R = np.hstack([np.eye(3), -skew(r)])          # v + w x r = [I, -S(r)] (v, w)
        v_f = g["J_c"] @ qd
        if rc.model == "P":
            rows.append((n @ R)[None]), rhs.append([n @ v_f])
        else:
            rows.append(R), rhs.append(v_f)
        if rc.model == "SF":
            rows.append(np.concatenate([np.zeros(3), n])[None]), rhs.append([n @ (g["Jw"] @ qd)])
    A, b = np.vstack(rows), np.concatenate(rhs)
    V, _, rank, _ = np.linalg.lstsq(A, b, rcond=None)
    scale = max(1e-12, float(np.linalg.norm(b)))
    return V, float(np.linalg.norm(A @ V - b)) / scale, int(rank)


def dexp_inv(theta, w):
    """theta' for A = exp(S(theta)) A_0 turning with the hand-frame angular velocity w (inverse left Jacobian;
    a series for |theta| < 1e-8).

    Parameters
    ----------
    theta : (3,) array
        Rotation vector.
    w : (3,) array
        Angular velocity, hand frame.

    Returns
    -------
    (3,) array
    """
    a = float(np.linalg.norm(theta))
    S = skew(theta)
    if a < 1e-8:
        return w - 0.5 * S @ w + S @ S @ w / 12.0
    c = 1.0 / a**2 - (1.0 + np.cos(a)) / (2.0 * a * np.sin(a))
    return w - 0.5 * S @ w + c * (S @ S @ w)


class FreeObjectMotion:
    """Pose and twist of a free object as the driven fingers move it (updated by :meth:`DrivenFingers.step_free`)."""

    def __init__(self, r_o_h, A_o_h):
        self.r_o_h, self.A_o_h, self.twist = np.array(r_o_h, float), np.array(A_o_h, float), np.zeros(6)
        self.residual, self.rank = 0.0, 6

    def __call__(self, t):
        return self.r_o_h, self.A_o_h, self.twist

    def deflection(self, t):
        """No deflection: a free object is where its fingers put it.

        Parameters
        ----------
        t : float
            Unused.

        Returns
        -------
        delta : (6,) array
            Zeros.
        None
            No wrench.
        """
        return np.zeros(6), None
