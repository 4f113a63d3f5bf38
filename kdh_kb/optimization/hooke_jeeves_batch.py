"""Hooke-Jeeves from many starting points at once: the serial search of :mod:`hooke_jeeves`, vectorised.

Every start runs its own search (the same exploratory moves, pattern moves and step reductions, in the
same order, with the same ``better`` test), but all starts take their k-th exploratory move together:
the trial points of coordinate i of every start still searching are evaluated as one array operation
over the stacked constraint rows.  The per-start trajectory is that of
:func:`kdh_kb.optimization.hooke_jeeves.hooke_jeeves` with the same ``f``: tests hold every start's end
point, value, iteration and evaluation counts equal.

The margin ``d(lambda) = min_j (A_j lambda - b_j) / s_j`` is evaluated by :func:`margin_values`, a sum
over the ndim columns in a fixed order (elementwise multiply-adds; a BLAS product blocks differently for a
batch of one), so a point gives the same bits whether it is evaluated alone or in a batch;
:class:`MarginRows` computes the same sums into kept buffers.  Starts that stop leave the working arrays,
so a move costs what the starts still searching need, plus a fixed cost per array operation that every
call pays whatever the number of starts (``kdh-plan bench --case parallel-search`` measures both).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kdh_kb.optimization.hooke_jeeves import GAIN_RTOL, start_points_and_steps


def scaled_rows(A, b, s):
    """The margin rows divided by their scales, rows of scale 0 dropped.

    Parameters
    ----------
    A, b, s : (r0, n) array, (r0,) array, (r0,) array
        The margin rows, their right-hand sides and their scales (0: the row is dropped).

    Returns
    -------
    tuple of ((r, n) array, (r,) array)
        ``A_s`` (C-contiguous) and ``b_s``, the r rows of positive scale.

    >>> A_s, b_s = scaled_rows(np.array([[2.0, 0.0], [0.0, 1.0]]), np.array([2.0, 0.0]), np.array([2.0, 0.0]))
    >>> A_s.tolist(), b_s.tolist()
    ([[1.0, 0.0]], [1.0])
    """
    keep = np.asarray(s) > 0
    return np.ascontiguousarray(A[keep] / s[keep, None]), b[keep] / s[keep]


def margin_values(A_s, b_s, X):
    """The margin ``d(x) = min_j (A_s x - b_s)_j`` of every row x of X, summed column by column in order.

    Parameters
    ----------
    A_s, b_s : (r, n) array, (r,) array
        The scaled rows and their scaled right-hand sides.
    X : (m, n) array
        The points.

    Returns
    -------
    (m,) array
        The margin of each point; +inf without rows.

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
    """The single-point margin d(lambda) with the bits of :func:`margin_values` (for the serial search).

    Parameters
    ----------
    A, b, s : (r0, n) array, (r0,) array, (r0,) array
        The margin rows, their right-hand sides and their scales.

    Returns
    -------
    callable
        ``(n,) array -> float``.
    """
    A_s, b_s = scaled_rows(A, b, s)
    return lambda lam: float(margin_values(A_s, b_s, np.asarray(lam, float)[None, :])[0])


class MarginRows:
    """``F(X) = d(x)`` for every row x of X (k, n): :func:`margin_values` with its bits, into kept buffers.

    The vectorised search calls F a few hundred times on small batches; reusing two work buffers (grown
    to the largest batch seen) instead of allocating the (k, r) products on every call is most of its
    per-call cost.

    >>> F = MarginRows(np.eye(2), np.zeros(2))
    >>> F(np.array([[3.0, 1.0], [-1.0, 2.0]])).tolist()
    [1.0, -1.0]
    """

    def __init__(self, A_s, b_s):
        self.A_s_t = np.ascontiguousarray(np.asarray(A_s, float).T)      # (n, r): column i contiguous
        self.b_s = np.asarray(b_s, float)
        self._acc = self._term = np.empty((0, self.b_s.size))

    def __call__(self, X):
        X = np.asarray(X, float)
        k, r = X.shape[0], self.b_s.size
        if r == 0:
            return np.full(k, np.inf)
        if self._acc.shape[0] < k:
            self._acc, self._term = np.empty((k, r)), np.empty((k, r))
        acc, term = self._acc[:k], self._term[:k]
        np.multiply(X[:, :1], self.A_s_t[0], out=acc)               # columns added in margin_values' order
        for i in range(1, X.shape[1]):
            np.multiply(X[:, i:i + 1], self.A_s_t[i], out=term)
            acc += term
        acc -= self.b_s
        return acc.min(axis=1)

    def __getstate__(self):          # the buffers are scratch: do not ship them to a worker
        return {"A_s_t": self.A_s_t, "b_s": self.b_s}

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._acc = self._term = np.empty((0, self.b_s.size))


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
        """The index of the best end point (the first of equal values: deterministic).

        Returns
        -------
        int
            ``argmax(value)``.
        """
        return int(np.argmax(self.value))


def _to_beat(f):
    """What a new value must exceed to improve on f: ``better`` of the serial search, for arrays."""
    return f + GAIN_RTOL * np.maximum(1.0, np.abs(f))


def _explore(F, x, fx, h):
    """Exploratory moves of every row of x (k, n) about itself, x and fx (k,) in place; evaluations (k,).

    The +h and -h trials of a coordinate are evaluated for every start in one call; a start counts, and
    keeps, the -h trial only where the +h trial did not improve, as the serial search does (which never
    evaluates it there).  A trial differs from x in coordinate i only, so only that column and fx are
    updated.
    """
    k, n = x.shape
    evals = np.full(k, 2 * n)
    trials = np.concatenate([x, x])
    plus_minus = trials.reshape(2, k, n)
    for i in range(n):
        x_i, h_i = x[:, i], h[:, i]
        x_pm = plus_minus[:, :, i]                        # (2, k): the +h and the -h trials' coordinate i
        np.add(x_i, h_i, out=x_pm[0])
        np.subtract(x_i, h_i, out=x_pm[1])
        f_pm = F(trials).reshape(2, k)
        gain = f_pm > _to_beat(fx)
        evals -= gain[0]
        for j in (1, 0):                                  # the +h trial, written last, wins where both gain
            np.copyto(x_i, x_pm[j], where=gain[j])
            np.copyto(fx, f_pm[j], where=gain[j])
        x_pm[:] = x_i
    return evals


@dataclass
class _Searching:
    """The starts still searching (k of them), by their index in the batch: base point and value, where
    the next exploration starts (the base, or a pattern point), step lengths, counters."""

    index: np.ndarray
    base: np.ndarray
    f_base: np.ndarray
    point: np.ndarray
    f_point: np.ndarray
    H: np.ndarray
    its: np.ndarray
    evals: np.ndarray
    in_pattern: np.ndarray

    def keep(self, rows):
        """The same starts less those not in ``rows`` (a boolean mask)."""
        return _Searching(*(getattr(self, f)[rows] for f in self.__dataclass_fields__))


def _advance(F, s, rho, max_iter):
    """One exploratory move of every start of s, then its pattern move or its return to the base (and a
    smaller step when the exploration about the base failed); returns where the search went back (k,)."""
    s.evals += _explore(F, s.point, s.f_point, s.H)
    s.its += 1
    cont = (s.f_point > _to_beat(s.f_base)) & (~s.in_pattern | (s.its < max_iter))
    back = ~cont
    pattern = s.point + (s.point - s.base)
    np.copyto(s.base, s.point, where=cont[:, None])
    np.copyto(s.f_base, s.f_point, where=cont)
    s.point, s.f_point = np.where(cont[:, None], pattern, s.base), s.f_base.copy()
    go = cont.nonzero()[0]
    if go.size:
        s.f_point[go] = F(s.point[go])
        s.evals[go] += 1
    np.multiply(s.H, rho, out=s.H, where=(back & ~s.in_pattern)[:, None])
    s.in_pattern = cont
    return back


def _retire(s, rows, tol, max_iter, ends):
    """Starts among ``rows`` (k,) whose step fell below tol or whose budget is spent: written into ``ends``
    and dropped from s; returns the starts still searching."""
    small = s.H.max(axis=1, initial=0.0) < tol
    spent = ~small & (s.its >= max_iter)
    stop = rows & (small | spent)
    if not stop.any():
        return s
    k = s.index[stop]
    ends.x[k], ends.value[k], ends.iterations[k] = s.base[stop], s.f_base[stop], s.its[stop]
    ends.evaluations[k], ends.step[k] = s.evals[stop], s.H[stop].max(axis=1, initial=0.0)
    for j in s.index[stop & spent]:
        ends.reason[j] = "iteration budget spent"
    return s.keep(~stop)


def hooke_jeeves_many(F, X0, step=1.0, rho=0.5, tol=1e-6, max_iter=100000):
    """Maximise from every row of X0 (m, n) by Hooke-Jeeves; F maps (k, n) -> (k,).

    Parameters
    ----------
    F : callable, (k, n) array -> (k,) values (e.g. ``MarginRows(A_s, b_s)``)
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
    base, H = start_points_and_steps(X0, step, rho)
    m = len(base)
    f_base = np.array(F(base), float)
    s = _Searching(np.arange(m), base, f_base, base.copy(), f_base.copy(), H, np.zeros(m, int), np.ones(m, int),
                   np.zeros(m, bool))
    ends = HJBatchResult(x=base.copy(), value=f_base.copy(), iterations=np.zeros(m, int),
                         evaluations=np.ones(m, int), step=H.max(axis=1, initial=0.0),
                         reason=["step below tolerance"] * m)
    s = _retire(s, np.ones(m, bool), tol, max_iter, ends)
    while s.index.size:
        s = _retire(s, _advance(F, s, rho, max_iter), tol, max_iter, ends)
    return ends
