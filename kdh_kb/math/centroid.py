"""The centre of gravity of the convex hull of a point set (its volume centroid, in the points' own span)."""
from __future__ import annotations

from math import factorial

import numpy as np

RANK_RTOL = 1e-9   # singular values below this (times the largest) span no direction of the hull


def hull_centroid(P):
    """Centre of gravity of the solid convex hull CH(P), taken in the affine span of the points.

    Parameters
    ----------
    P : array (n, d) points (repeated points count once: a hull is a set)

    Returns
    -------
    c : array (d,)

    In a span of dimension r the hull is an r-dimensional solid; it is cut into simplices (each facet
    joined to an interior point) whose centroids are averaged with their volumes as weights.  r = 0 gives
    the point, r = 1 the midpoint of the segment.

    >>> hull_centroid([[0, 0], [2, 0], [0, 2], [2, 2], [0.5, 0.5]]).round(12).tolist()
    [1.0, 1.0]
    """
    P = np.atleast_2d(np.asarray(P, float))
    origin = P.mean(axis=0)
    Q = P - origin
    _, s, Vt = np.linalg.svd(Q, full_matrices=False)
    r = int(np.sum(s > RANK_RTOL * max(float(s[0]) if s.size else 0.0, 1e-300)))
    if r == 0:
        return origin
    Y = Q @ Vt[:r].T                                                     # (n, r) coordinates in the span
    if r == 1:
        mid = 0.5 * (Y.min() + Y.max())
        return origin + mid * Vt[0]
    from scipy.spatial import ConvexHull  # here: scipy.spatial is a third of a plan's start-up

    hull = ConvexHull(Y)
    inner = Y[hull.vertices].mean(axis=0)
    tips = Y[hull.simplices]                                            # (F, r, r) facet vertices
    vol = np.abs(np.linalg.det(tips - inner)) / factorial(r)
    cen = (tips.sum(axis=1) + inner) / (r + 1)
    c = (vol @ cen) / vol.sum()
    return origin + c @ Vt[:r]
