"""The centre of gravity of the convex hull of a point set (its volume centroid, in the points' own span).

The hull of a few points (Rule 3's per-vertex answers: 4 to 8 points in 2 to 6 dimensions) is cut into
cones, one per facet, with their apex at the mean point; a facet is found as a plane through r of the points
with every point on one side, and its own centroid and (r-1)-volume come from the same construction one
dimension down, so a facet with more than r points needs no triangulation.  Cone over a base B of
(r-1)-volume A at height h: volume A h / r, centroid at r / (r + 1) of the way from the apex to B's centroid.
Exact up to round-off and without qhull; qhull's triangulation is used only where the planes through r of
the points would be too many to try (``ENUMERATION_MAX``).
"""
from __future__ import annotations

from itertools import combinations
from math import comb, factorial

import numpy as np

RANK_RTOL = 1e-9    # singular values below this (times the largest) span no direction of the hull
FACET_RTOL = 1e-9   # a point this close to a supporting plane (times the hull's radius) lies on its facet
ENUMERATION_MAX = 1000    # planes through r points tried at most; more, and qhull triangulates the hull


def hull_centroid(P):
    """Centre of gravity of the solid convex hull CH(P), taken in the affine span of the points.

    Parameters
    ----------
    P : (n, d) array
        Points (repeated points count once: a hull is a set).

    Returns
    -------
    c : (d,) array
        The centroid.  In a span of dimension r the hull is an r-dimensional solid: r = 0 gives the point,
        r = 1 the midpoint of the segment, r >= 2 the volume centroid (``solid_volume_centroid``).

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
    Y = np.unique(Q @ Vt[:r].T, axis=0)                                  # (n, r) coordinates in the span
    if r == 1 or comb(len(Y), r) <= ENUMERATION_MAX:
        tol = FACET_RTOL * float(np.linalg.norm(Y - Y.mean(axis=0), axis=1).max())
        c = solid_volume_centroid(Y, tol)[1]
        if not np.all(np.isfinite(c)):           # a slab thinner than the tolerance: no volume to weigh by
            c = qhull_centroid(Y)
    else:
        c = qhull_centroid(Y)
    return origin + c @ Vt[:r]


def supporting_facets(Y, tol):
    """The facets of the hull of the rows of Y: the planes through r of the rows with no row beyond them.

    Parameters
    ----------
    Y : (n, r) array
        Distinct points spanning R^r, r >= 2.
    tol : float
        A point this close to a plane lies on it; r points whose differences have a singular value below
        tol span no plane.

    Returns
    -------
    on : (F, n) bool array
        The rows on each facet (each facet once).
    normal : (F, r) array
        Each facet's outward unit normal.
    """
    n, r = Y.shape
    idx = np.array(list(combinations(range(n), r)))                      # (S, r) the planes tried
    _, s, Vt = np.linalg.svd(Y[idx[:, 1:]] - Y[idx[:, :1]])              # (S, r - 1, r) edge vectors
    normal = Vt[:, -1]                                                   # (S, r) unit normal of each plane
    H = normal @ Y.T - np.einsum("sr,sr->s", normal, Y[idx[:, 0]])[:, None]   # (S, n) heights of every row
    below, above = H.max(axis=1) <= tol, H.min(axis=1) >= -tol
    keep = (s[:, -1] > tol) & (below | above)
    normal = np.where(below[:, None], normal, -normal)                   # outward: every row at or below
    on, first = np.unique(np.abs(H[keep]) <= tol, axis=0, return_index=True)
    return on, normal[keep][first]


def solid_volume_centroid(Y, tol):
    """Volume and centroid of the convex hull of the rows of Y, full-dimensional in R^r.

    Parameters
    ----------
    Y : (n, r) array
        Distinct points spanning R^r (r >= 1).
    tol : float
        Distance below which a point lies on a plane (see ``supporting_facets``).

    Returns
    -------
    volume : float
        The r-dimensional volume (length for r = 1, area for r = 2).
    centroid : (r,) array

    >>> v, c = solid_volume_centroid(np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 3.0]]), 1e-12)
    >>> round(v, 12), c.round(12).tolist()
    (4.5, [1.0, 1.0])
    """
    n, r = Y.shape
    if r == 1:
        lo, hi = float(Y.min()), float(Y.max())
        return hi - lo, np.array([0.5 * (lo + hi)])
    apex = Y.mean(axis=0)
    on, normal = supporting_facets(Y, tol)
    simplex = on.sum(axis=1) == r                                       # r points: the cone is a simplex
    tips = Y[np.nonzero(on[simplex])[1].reshape(-1, r)]                 # (F, r, r) their vertices
    vol = np.abs(np.linalg.det(tips - apex)) / factorial(r)
    total, moment = float(vol.sum()), vol @ ((tips.sum(axis=1) + apex) / (r + 1))
    for on_f, u in zip(on[~simplex], normal[~simplex]):                # more than r points on the facet
        F = Y[on_f]
        basis = np.linalg.svd(u[None, :])[2][1:]                        # (r - 1, r) orthonormal, normal to u
        base = F.mean(axis=0)
        area, c_z = solid_volume_centroid((F - base) @ basis.T, tol)    # the facet, one dimension down
        height = float(u @ (base - apex))
        volume = area * height / r
        total += volume
        moment += volume * (apex + r / (r + 1) * (base + c_z @ basis - apex))
    return total, moment / total


def qhull_centroid(Y):
    """The volume centroid of the hull of the rows of Y from qhull's triangulation (many points).

    Parameters
    ----------
    Y : (n, r) array
        Points spanning R^r, r >= 2.

    Returns
    -------
    centroid : (r,) array
        The volume-weighted mean of the centroids of the simplices joining each facet to an inner point.
    """
    from scipy.spatial import ConvexHull  # here: scipy.spatial is a third of a plan's start-up

    r = Y.shape[1]
    hull = ConvexHull(Y)
    inner = Y[hull.vertices].mean(axis=0)
    tips = Y[hull.simplices]                                            # (F, r, r) facet vertices
    vol = np.abs(np.linalg.det(tips - inner)) / factorial(r)
    cen = (tips.sum(axis=1) + inner) / (r + 1)
    return (vol @ cen) / vol.sum()
