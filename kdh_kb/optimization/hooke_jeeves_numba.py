"""The compiled Hooke-Jeeves of :mod:`kdh_kb.optimization.hooke_jeeves_kernel` (imported only when it runs)."""
from __future__ import annotations

import numpy as np
from numba import njit

from kdh_kb.optimization.hooke_jeeves import GAIN_RTOL


@njit(cache=True)
def margin(A_s, b_s, x):
    """min_j (A_s x - b_s)_j, each row summed term by term in column order; +inf without rows."""
    value = np.inf
    for j in range(A_s.shape[0]):
        acc = x[0] * A_s[j, 0]
        for i in range(1, x.shape[0]):
            acc += x[i] * A_s[j, i]
        acc -= b_s[j]
        if acc < value:
            value = acc
    return value


@njit(cache=True)
def better(a, b):
    """a improves on b by more than rounding noise (hooke_jeeves.better)."""
    return a > b + GAIN_RTOL * max(1.0, abs(b))


@njit(cache=True)
def explore(A_s, b_s, x, fx, h, trial):
    """The exploratory move about x (x updated in place): returns (f(x'), evaluations)."""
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
    """One start's search, its end point into base (n,): (value, iterations, evaluations, step, budget spent)."""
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
    """search_one for every row of X0 (m, n), the results into the arrays given."""
    for k in range(X0.shape[0]):
        value[k], its[k], evals[k], step[k], spent[k] = search_one(A_s, b_s, X0[k], H0[k], rho, tol, max_iter,
                                                                   X[k])
