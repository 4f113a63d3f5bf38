"""The compiled Hooke-Jeeves of :mod:`kdh_kb.optimization.hooke_jeeves_kernel` (imported only when it runs)."""
from __future__ import annotations

import numpy as np
from numba import njit

from kdh_kb.optimization import hooke_jeeves


@njit(cache=True)
def margin(A_s, b_s, x):
    """The margin ``min_j (A_s x - b_s)_j``, each row summed term by term in column order.

    Parameters
    ----------
    A_s, b_s : (r, n) array, (r,) array
        The scaled rows and their right-hand sides.
    x : (n,) array
        The point.

    Returns
    -------
    float
        The margin at x; +inf without rows.
    """
    value = np.inf
    for j in range(A_s.shape[0]):
        acc = x[0] * A_s[j, 0]
        for i in range(1, x.shape[0]):
            acc += x[i] * A_s[j, i]
        acc -= b_s[j]
        if acc < value:
            value = acc
    return value


better = njit(cache=True)(hooke_jeeves.better)    # the serial search's test itself, compiled


@njit(cache=True)
def explore(A_s, b_s, x, fx, h, trial):
    """The exploratory move about x: per coordinate +h, else -h, each kept where it improves.

    Parameters
    ----------
    A_s, b_s : (r, n) array, (r,) array
        The scaled rows and their right-hand sides.
    x : (n,) array
        The point explored about; overwritten with the point the move ends on.
    fx : float
        The margin at x.
    h : (n,) array
        The step per coordinate.
    trial : (n,) array
        Scratch for the trial points.

    Returns
    -------
    tuple of (float, int)
        The margin at the end point and the number of evaluations.
    """
    evals = 0
    for i in range(x.shape[0]):
        for direction in (1.0, -1.0):
            trial[:] = x
            trial[i] += direction * h[i]
            ft = margin(A_s, b_s, trial)
            evals += 1
            if better(ft, fx):
                x[:] = trial
                fx = ft
                break
    return fx, evals


@njit(cache=True)
def search_one(A_s, b_s, x0, h0, rho, tol, max_iter, base):
    """One start's Hooke-Jeeves search (:func:`kdh_kb.optimization.hooke_jeeves.hooke_jeeves`).

    Parameters
    ----------
    A_s, b_s : (r, n) array, (r,) array
        The scaled rows and their right-hand sides.
    x0 : (n,) array
        The start point.
    h0 : (n,) array
        The initial step per coordinate.
    rho, tol : float
        The step reduction factor and the step tolerance.
    max_iter : int
        The budget of exploratory moves.
    base : (n,) array
        Overwritten with the end point.

    Returns
    -------
    tuple of (float, int, int, float, bool)
        The value at the end point, iterations, evaluations, the final step and whether the budget stopped it.
    """
    n = x0.shape[0]
    h = h0.copy()
    base[:] = x0
    x_new, pattern, trial = np.empty(n), np.empty(n), np.empty(n)
    f_base = margin(A_s, b_s, base)
    evals, it, spent = 1, 0, False
    while h.max() >= tol:
        if it >= max_iter:
            spent = True
            break
        x_new[:] = base
        f_new, k = explore(A_s, b_s, x_new, f_base, h, trial)
        evals += k
        it += 1
        if better(f_new, f_base):
            while True:                                    # pattern moves while they pay
                for i in range(n):
                    pattern[i] = x_new[i] + (x_new[i] - base[i])
                base[:] = x_new
                f_base = f_new
                f_pat = margin(A_s, b_s, pattern)
                evals += 1
                f_try, k = explore(A_s, b_s, pattern, f_pat, h, trial)
                evals += k
                it += 1
                if better(f_try, f_base) and it < max_iter:
                    x_new[:] = pattern
                    f_new = f_try
                else:
                    break
        else:
            h = h * rho
    return f_base, it, evals, h.max(), spent


@njit(cache=True)
def search_all(A_s, b_s, X0, H0, rho, tol, max_iter, X, value, its, evals, step, spent):
    """:func:`search_one` from every row of X0, the results written into the arrays given.

    Parameters
    ----------
    A_s, b_s : (r, n) array, (r,) array
        The scaled rows and their right-hand sides.
    X0 : (m, n) array
        The start points.
    H0 : (m, n) array
        The initial steps.
    rho, tol : float
        The step reduction factor and the step tolerance.
    max_iter : int
        The budget of exploratory moves per start.
    X : (m, n) array
        Out: the end points.
    value : (m,) array
        Out: the values at the end points.
    its : (m,) array
        Out: the iterations.
    evals : (m,) array
        Out: the evaluations.
    step : (m,) array
        Out: the final steps.
    spent : (m,) array
        Out: whether the budget stopped the start.
    """
    for k in range(X0.shape[0]):
        value[k], its[k], evals[k], step[k], spent[k] = search_one(A_s, b_s, X0[k], H0[k], rho, tol, max_iter,
                                                                   X[k])
