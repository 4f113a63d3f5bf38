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
    contacts : list of RollingContact, or a RollingHand (all fingers in one evaluation)
    X : list of (jno_i + 4,) arrays, the states at time t
    pose_rate : callable t -> (r_o_h, A_o_h, twist (6,))
    t, h : float, the time and the step

    Returns the list of states at t + h.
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
    """Integrate from t0 to t1 in ``steps`` RK4 steps; returns the list of state lists (steps + 1)."""
    if steps < 1:
        raise KdhError(f"rolling integration needs at least one step, got {steps}")
    h = (t1 - t0) / steps
    out = [list(X0)]
    X = list(X0)
    for k in range(steps):
        X = rk4_step(contacts, X, pose_rate, t0 + k * h, h)
        out.append(X)
    return out
