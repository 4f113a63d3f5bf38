"""The classical Runge-Kutta integration of the rolling states of section 3.3 (four evaluations per motion
step, as the paper says), finger by finger (:class:`~kdh_kb.motion.rolling.RollingContact`) or for the
whole hand in one evaluation (:class:`~kdh_kb.motion.rolling_hand.RollingHand`).
"""
from __future__ import annotations

import numpy as np

from kdh_kb.errors import KdhError


def rk4_step(contacts, X, pose_rate, t, h):
    """One classical Runge-Kutta step for all fingers.

    Parameters
    ----------
    contacts : list of RollingContact, or RollingHand
        The fingers (a RollingHand evaluates all of them at once).
    X : list of (jno_i + 4,) array
        The states at time t (for a RollingHand, rows of one stacked array).
    pose_rate : callable
        t -> (r_o_h (3,), A_o_h (3, 3), twist (6,)): the object's pose and twist in the hand frame.
    t, h : float
        The time and the step (s).

    Returns
    -------
    list of (jno_i + 4,) array
        The states at t + h.
    """
    if hasattr(contacts, "rates"):           # a RollingHand: all fingers in one evaluation
        X = np.asarray(X)

        def f(tt, XX):
            r, A, V = pose_rate(tt)
            return contacts.rates(XX, r, A, V)

        k1 = f(t, X)
        k2 = f(t + h / 2, X + h / 2 * k1)
        k3 = f(t + h / 2, X + h / 2 * k2)
        k4 = f(t + h, X + h * k3)
        return list(X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4))

    def f(tt, XX):
        r, A, V = pose_rate(tt)
        return [rc.rate(x, r, A, V) for rc, x in zip(contacts, XX)]

    k1 = f(t, X)
    k2 = f(t + h / 2, [x + h / 2 * k for x, k in zip(X, k1)])
    k3 = f(t + h / 2, [x + h / 2 * k for x, k in zip(X, k2)])
    k4 = f(t + h, [x + h * k for x, k in zip(X, k3)])
    return [x + h / 6 * (a + 2 * b + 2 * c + d) for x, a, b, c, d in zip(X, k1, k2, k3, k4)]


def integrate(contacts, X0, pose_rate, t0, t1, steps):
    """Integrate from t0 to t1 in ``steps`` RK4 steps (:func:`rk4_step`).

    Parameters
    ----------
    contacts : list of RollingContact, or RollingHand
    X0 : list of (jno_i + 4,) array
        States at t0.
    pose_rate : callable
        t -> (r_o_h, A_o_h, twist) of the object.
    t0, t1 : float
        Start and end times.
    steps : int
        Number of equal steps, at least 1.

    Returns
    -------
    list of list of (jno_i + 4,) array
        The states at the steps + 1 times t0, t0 + h, ..., t1.

    Raises
    ------
    KdhError
        For fewer than one step.
    """
    if steps < 1:
        raise KdhError(f"rolling integration needs at least one step, got {steps}")
    h = (t1 - t0) / steps
    out = [list(X0)]
    X = list(X0)
    for k in range(steps):
        X = rk4_step(contacts, X, pose_rate, t0 + k * h, h)
        out.append(X)
    return out
