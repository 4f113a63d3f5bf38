"""Convex hulls of point sets in any dimension: distinct rows, extreme rows, membership.

One extreme-point method for the whole package (task files' ``keep: extreme``, the force simulator's wrench
cloud): qhull proposes candidates in the points' own affine subspace, with every column scaled to unit size
(forces in mN and moments in mN*mm differ by orders of magnitude), and an exact LP keeps only the candidates
that are not convex combinations of the other candidates.  qhull's vertex set contains every extreme point;
the LP removes the points that qhull keeps on a facet within its precision.  A convex constraint that holds
at the extreme rows holds at every row.
"""
from __future__ import annotations

import numpy as np

FLAT_RTOL = 1e-9       # relative singular value below which a direction of the point set is flat
EXTREME_RTOL = 1e-9    # a row is extreme when its L1 distance to the hull of the others exceeds this (unit columns)


def unique_rows(V, decimals=12):
    """The distinct rows of V (rounded to ``decimals``) in order of first appearance.

    >>> unique_rows(np.array([[1.0, 2.0], [1.0, 2.0], [0.0, 1.0]])).tolist()
    [[1.0, 2.0], [0.0, 1.0]]
    """
    V = np.asarray(V, float)
    _, idx = np.unique(np.round(V, decimals), axis=0, return_index=True)
    return V[np.sort(idx)]


def affine_basis(W, rtol=FLAT_RTOL):
    """Centre (d,) and orthonormal basis (k, d) of the affine hull of the rows of W (SVD, rank tolerance rtol).

    >>> c, B = affine_basis(np.array([[0.0, 0.0, 1.0], [2.0, 0.0, 1.0]]))
    >>> c.tolist(), np.abs(B).round(12).tolist()
    ([1.0, 0.0, 1.0], [[1.0, 0.0, 0.0]])
    """
    W = np.asarray(W, float)
    c = W.mean(axis=0)
    _, s, Vt = np.linalg.svd(W - c, full_matrices=False)
    scale = max(1.0, np.abs(W).max())
    k = int(np.sum(s > rtol * scale * np.sqrt(len(W))))
    return c, Vt[:k]


def _column_scaled(V):
    scale = np.abs(V).max(axis=0)
    scale[scale == 0] = 1.0
    return V / scale


def _qhull_candidates(Vs):
    """Indices of the rows that qhull calls vertices, in the rows' affine subspace (a superset of the extremes)."""
    from scipy.spatial import ConvexHull, QhullError

    c, B = affine_basis(Vs)
    if len(B) == 0:
        return np.array([0])
    Y = (Vs - c) @ B.T
    if len(B) == 1:
        return np.unique([int(np.argmin(Y[:, 0])), int(np.argmax(Y[:, 0]))])
    try:
        return np.sort(ConvexHull(Y).vertices)
    except QhullError:            # degenerate in qhull's own precision: every row stays a candidate
        return np.arange(len(Vs))


def l1_distance_to_hull(P, x):
    """min ||x - P^T a||_1 over a >= 0, sum a = 1 (an LP): how far x lies outside the convex hull of the rows of P."""
    from scipy.optimize import linprog

    n, d = P.shape
    A_eq = np.block([[P.T, np.eye(d), -np.eye(d)], [np.ones((1, n)), np.zeros((1, 2 * d))]])
    b_eq = np.concatenate([x, [1.0]])
    cost = np.concatenate([np.zeros(n), np.ones(2 * d)])
    res = linprog(cost, A_eq=A_eq, b_eq=b_eq, bounds=(0, None), method="highs")
    return float(res.fun) if res.status == 0 else np.inf


def extreme_rows(V, rtol=EXTREME_RTOL):
    """The distinct rows of V that are not convex combinations of the others, in order (flat sets too).

    >>> square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.5, 0.5], [0.5, 0.0]])
    >>> extreme_rows(square).tolist()
    [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
    """
    V = unique_rows(V)
    if len(V) <= 1:
        return V
    Vs = _column_scaled(V)
    cand = _qhull_candidates(Vs)
    keep = [k for i, k in enumerate(cand)
            if len(cand) == 1 or l1_distance_to_hull(Vs[np.delete(cand, i)], Vs[k]) > rtol]
    return V[np.asarray(keep, int)]


def in_hull(V, W, tol=1e-7):
    """For each row of W: is it a convex combination of the rows of V, up to tol (relative, L1)?

    >>> in_hull(np.eye(2), np.array([[0.5, 0.5], [1.0, 1.0]])).tolist()
    [True, False]
    """
    V, W = np.atleast_2d(np.asarray(V, float)), np.atleast_2d(np.asarray(W, float))
    scale = max(1.0, np.abs(V).max())
    return np.array([l1_distance_to_hull(V / scale, w / scale) <= tol for w in W])
