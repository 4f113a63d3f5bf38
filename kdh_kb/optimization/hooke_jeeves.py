"""Direct search of Hooke & Jeeves (1961), the paper's method of section 6.3, written as a maximiser.

Hooke, R., Jeeves, T. A. "Direct search solution of numerical and statistical problems", J. ACM 8 (1961):

1. *Exploratory move* about a point: for each coordinate in turn try ``+h``; keep it if the function
   improves, else try ``-h`` and keep that if it improves.
2. *Pattern move*: after a successful exploration from base ``b0`` to ``b1`` jump to ``b1 + (b1 - b0)``
   and explore there; if that exploration beats ``f(b1)`` it becomes the new base and the pattern
   continues, otherwise the search returns to ``b1``.
3. *Step reduction*: when exploration about the base fails, ``h <- rho h``; stop when ``h < tol``.

No gradient is used and the start may be anywhere (also outside the allowed region).  On a max-min of
linear functions the search can stall on a kink where no coordinate move improves although a diagonal
one would: the exact LP (optimization.lp) is the reference it is measured against (tests, ``compare``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class HJResult:
    """x (n,), value f(x), iterations (exploratory moves), evaluations, final step, reason for stopping."""

    x: np.ndarray
    value: float
    iterations: int
    evaluations: int
    step: float
    reason: str


GAIN_RTOL = 1e-12   # an "improvement" must beat rounding noise, else the search cycles on 1e-12 gains


def start_points_and_steps(X0, step, rho):
    """The start point(s) of a search (or of a batch of searches) and their initial steps, checked.

    Parameters
    ----------
    X0 : (n,) or (m, n) array_like
        The start point, or one start point a row.
    step : float or array_like
        The initial step, broadcast to the shape of ``X0``; every one must be positive.
    rho : float
        The step's reduction factor, in (0, 1).

    Returns
    -------
    X0 : (n,) or (m, n) array
        A float copy of the start point(s).
    H : (n,) or (m, n) array
        The initial steps.
    """
    if not 0 < rho < 1:
        raise ValueError(f"rho must lie in (0, 1), got {rho}")
    X0 = np.array(X0, float)
    H = np.array(np.broadcast_to(np.asarray(step, float), X0.shape), float)
    if np.any(H <= 0):
        raise ValueError(f"the initial step must be positive, got {step}")
    return X0, H


def better(a, b):
    """Whether a improves on b by more than rounding noise.

    Parameters
    ----------
    a : float
        The value at a trial point (the search maximises).
    b : float
        The value at the current base point, to beat.

    Returns
    -------
    bool
        ``a > b + GAIN_RTOL * max(1, |b|)``.

    >>> better(1.0 + 1e-13, 1.0), better(1.0 + 1e-9, 1.0)
    (False, True)
    """
    return a > b + GAIN_RTOL * max(1.0, abs(b))


def exploratory_move(f, x, fx, h):
    """One exploratory move about x: per coordinate try +h, else -h, and keep a trial where it improves.

    Parameters
    ----------
    f : callable
        The function maximised, (n,) array -> float.
    x : (n,) array
        The point explored about.
    fx : float
        f(x).
    h : float or (n,) array
        The step per coordinate.

    Returns
    -------
    tuple of ((n,) array, float, int)
        The point the move ends on, f there, and the number of evaluations.

    >>> x, fx, n = exploratory_move(lambda x: -abs(x[0] + 1.0) - abs(x[1] - 2.0), [0.0, 0.0], -3.0, 1.0)
    >>> x.tolist(), float(fx), n
    ([-1.0, 1.0], -1.0, 3)
    """
    x = np.array(x, float)
    h = np.broadcast_to(np.asarray(h, float), x.shape)
    evals = 0
    for i in range(x.size):
        for direction in (1.0, -1.0):
            trial = x.copy()
            trial[i] += direction * h[i]
            ft = f(trial)
            evals += 1
            if better(ft, fx):
                x, fx = trial, ft
                break
    return x, fx, evals


def hooke_jeeves(f, x0, step=1.0, rho=0.5, tol=1e-6, max_iter=100000):
    """Maximise f from x0 by Hooke-Jeeves direct search.

    Parameters
    ----------
    f : callable (n,) -> float
    x0 : (n,) start point (any point: feasibility is not required)
    step : initial step length h (scalar or (n,))
    rho : step reduction factor, 0 < rho < 1
    tol : stop when every step is below tol
    max_iter : budget of exploratory moves

    Returns
    -------
    HJResult

    >>> r = hooke_jeeves(lambda x: -((x[0] - 1) ** 2 + (x[1] + 2) ** 2), [0.0, 0.0], step=0.5, tol=1e-9)
    >>> np.round(r.x, 6).tolist()
    [1.0, -2.0]
    """
    base, h = start_points_and_steps(x0, step, rho)
    f_base = f(base)
    evals, it = 1, 0
    reason = "step below tolerance"
    while np.max(h, initial=0.0) >= tol:
        if it >= max_iter:
            reason = "iteration budget spent"
            break
        x_new, f_new, n = exploratory_move(f, base, f_base, h)
        evals += n
        it += 1
        if better(f_new, f_base):
            while True:                       # pattern moves while they pay
                pattern = x_new + (x_new - base)
                base, f_base = x_new, f_new
                f_pat = f(pattern)
                evals += 1
                x_try, f_try, n = exploratory_move(f, pattern, f_pat, h)
                evals += n
                it += 1
                if better(f_try, f_base) and it < max_iter:
                    x_new, f_new = x_try, f_try
                else:
                    break
        else:
            h = h * rho
    return HJResult(x=base, value=float(f_base), iterations=it, evaluations=evals, step=float(np.max(h, initial=0.0)),
                    reason=reason)
