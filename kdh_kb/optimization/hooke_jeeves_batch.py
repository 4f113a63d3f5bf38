"""Hooke-Jeeves from many starting points at once: the serial search of :mod:`hooke_jeeves`, vectorised.

Every start runs its own search (the same exploratory moves, pattern moves and step reductions, in the
same order, with the same ``better`` test), but all starts take their k-th exploratory move together:
the trial points of coordinate i of every start still searching are evaluated as one array operation
over the stacked constraint rows.  The per-start trajectory is that of
:func:`kdh_kb.optimization.hooke_jeeves.hooke_jeeves` with the same ``f``: tests hold every start's end
point, value, iteration and evaluation counts equal.

The margin ``d(lambda) = min_j (A_j lambda - b_j) / s_j`` is evaluated by :func:`margin_values`, a sum
over the ndim columns in a fixed order (elementwise multiply-adds; a BLAS product blocks differently for a
batch of one), so a point gives the same bits whether it is evaluated alone or in a batch.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kdh_kb.optimization.hooke_jeeves import GAIN_RTOL


def scaled_rows(A, b, s):
    """Rows divided by their scales, rows of scale 0 dropped: (A_s (r, n), b_s (r,)).

    >>> A_s, b_s = scaled_rows(np.array([[2.0, 0.0], [0.0, 1.0]]), np.array([2.0, 0.0]), np.array([2.0, 0.0]))
    >>> A_s.tolist(), b_s.tolist()
    ([[1.0, 0.0]], [1.0])
    """
    keep = np.asarray(s) > 0
    return np.ascontiguousarray(A[keep] / s[keep, None]), b[keep] / s[keep]


def margin_values(A_s, b_s, X):
    """``d(x) = min_j (A_s x - b_s)_j`` for every row x of X (m, n): (m,); +inf without rows.

    >>> margin_values(np.eye(2), np.zeros(2), np.array([[3.0, 1.0], [-1.0, 2.0]])).tolist()
    [1.0, -1.0]
    """
    X = np.asarray(X, float)
    if A_s.shape[0] == 0:
        return np.full(X.shape[0], np.inf)
    acc = np.multiply.outer(X[:, 0], A_s[:, 0])          # (m, r), columns added in a fixed order
    for i in range(1, A_s.shape[1]):
        acc += np.multiply.outer(X[:, i], A_s[:, i])
    acc -= b_s
    return acc.min(axis=1)


def margin_function_exact(A, b, s):
    """The single-point d(lambda) with the bits of :func:`margin_values` (for the serial search)."""
    A_s, b_s = scaled_rows(A, b, s)
    return lambda lam: float(margin_values(A_s, b_s, np.asarray(lam, float)[None, :])[0])


@dataclass
class HJBatchResult:
    """Per start: x (m, n), value (m,), iterations (m,), evaluations (m,), final step (m,), reason (m,)."""

    x: np.ndarray
    value: np.ndarray
    iterations: np.ndarray
    evaluations: np.ndarray
    step: np.ndarray
    reason: list

    def best(self):
        """Index of the best end point (the first of equal values: deterministic)."""
        return int(np.argmax(self.value))


def _to_beat(f):
    """What a new value must exceed to improve on f: ``better`` of the serial search, for arrays."""
    return f + GAIN_RTOL * np.maximum(1.0, np.abs(f))


def _explore(F, X, FX, H, rows):
    """Exploratory moves of the starts ``rows`` about X[rows] (in place); evaluations per start.

    The +h and -h trials of a coordinate are evaluated for every start in one call; a start counts, and
    keeps, the -h trial only where the +h trial did not improve, as the serial search does.
    """
    if len(rows) == 0:
        return np.zeros(0, int)
    x, fx, h = X[rows], FX[rows], H[rows]
    m = len(rows)
    evals = np.zeros(m, int)
    for i in range(x.shape[1]):
        trials = np.concatenate([x, x])                  # +h and -h trials in one evaluation
        trials[:m, i] += h[:, i]
        trials[m:, i] -= h[:, i]
        f_trials = F(trials)
        f_plus, f_minus = f_trials[:m], f_trials[m:]
        beat = _to_beat(fx)
        up = f_plus > beat
        down = ~up & (f_minus > beat)
        evals += 2 - up
        x[up], fx[up] = trials[:m][up], f_plus[up]
        x[down], fx[down] = trials[m:][down], f_minus[down]
    X[rows], FX[rows] = x, fx
    return evals


def hooke_jeeves_many(F, X0, step=1.0, rho=0.5, tol=1e-6, max_iter=100000):
    """Maximise from every row of X0 (m, n) by Hooke-Jeeves; F maps (k, n) -> (k,).

    Parameters
    ----------
    F : callable, (k, n) array -> (k,) values (e.g. ``lambda X: margin_values(A_s, b_s, X)``)
    X0 : (m, n) start points
    step, rho, tol, max_iter : as for :func:`kdh_kb.optimization.hooke_jeeves.hooke_jeeves` (step scalar
        or (n,), the same for every start)

    Returns
    -------
    HJBatchResult

    >>> F = lambda X: -((X[:, 0] - 1) ** 2 + (X[:, 1] + 2) ** 2)
    >>> r = hooke_jeeves_many(F, np.zeros((2, 2)), step=0.5, tol=1e-9)
    >>> np.round(r.x, 6).tolist()
    [[1.0, -2.0], [1.0, -2.0]]
    """
    if not 0 < rho < 1:
        raise ValueError(f"rho must lie in (0, 1), got {rho}")
    base = np.array(X0, float)
    m, n = base.shape
    H = np.array(np.broadcast_to(np.asarray(step, float), (m, n)), float)
    if np.any(H <= 0):
        raise ValueError(f"the initial step must be positive, got {step}")
    f_base = np.asarray(F(base), float).copy()
    evals, its = np.ones(m, int), np.zeros(m, int)
    reason = ["step below tolerance"] * m
    point, f_point = base.copy(), f_base.copy()     # where the next exploration starts (base or pattern)
    in_pattern = np.zeros(m, bool)                   # exploring about a pattern point, not the base
    active = np.ones(m, bool)

    def stop_check(rows):
        small = H[rows].max(axis=1, initial=0.0) < tol
        spent = ~small & (its[rows] >= max_iter)
        active[rows[small | spent]] = False
        for k in rows[spent]:
            reason[k] = "iteration budget spent"

    stop_check(np.arange(m))
    while active.any():
        rows = np.flatnonzero(active)
        evals[rows] += _explore(F, point, f_point, H, rows)
        its[rows] += 1
        gain = f_point[rows] > _to_beat(f_base[rows])
        cont = gain & (~in_pattern[rows] | (its[rows] < max_iter))
        go = rows[cont]                                   # a new base and a pattern move from it
        pattern = point[go] + (point[go] - base[go])
        base[go], f_base[go] = point[go], f_point[go]
        if len(go):
            point[go], f_point[go] = pattern, F(pattern)
            evals[go] += 1
        in_pattern[go] = True
        back = rows[~cont]                                # exploration failed: back to the base
        shrink = back[~in_pattern[back]]                  # a failed exploration about the base shrinks h
        H[shrink] *= rho
        in_pattern[back] = False
        point[back], f_point[back] = base[back], f_base[back]
        stop_check(back)
    return HJBatchResult(x=base, value=f_base, iterations=its, evaluations=evals,
                         step=H.max(axis=1, initial=0.0), reason=reason)
