"""Convex hulls of point sets in any dimension: distinct rows, extreme rows, membership.

Distinct rows are decided by a tolerance, never a rounding (``round_off_groups``: rows within ``GROUP_RTOL``
of the largest entry in every entry are one row, the first of them represents it).

One extreme-point method for the whole package (task files' ``keep: extreme``, the force simulator's wrench
cloud, the planner's and the optimiser's vertices).  First, without qhull: every row is tried as the strict
maximiser of its whitened direction (``whitened_directions``), which certifies every corner of a
parallelotope, the shape of a box force area mapped by G*; when every row is certified the answer is all
rows.  Otherwise qhull proposes candidates in the points' own affine
subspace, with every column scaled to unit size (forces in mN and moments in mN*mm differ by orders of
magnitude); a candidate that is the strict maximiser of a linear function (the sum of its facets' normals) is
extreme at once, and an exact LP keeps only those of the others that are not convex combinations of the other
candidates.  qhull's vertex set contains every extreme point; the LP removes the points that qhull keeps on a
facet within its precision.  A convex constraint that holds
at the extreme rows holds at every row.
"""
from __future__ import annotations

import numpy as np

FLAT_RTOL = 1e-9       # relative singular value below which a direction of the point set is flat
EXTREME_RTOL = 1e-9    # a row is extreme when its L1 distance to the hull of the others exceeds this (unit columns)
GROUP_RTOL = 1e-12     # rows this close (relative to the largest entry) in every entry are one row (round-off)
WHITENED_MAX = 2048    # rows up to which every row is first tried as the strict maximiser of its whitened direction


def round_off_groups(V, rtol=GROUP_RTOL):
    """For every row of V the first row (lowest index) of its group: rows that differ by at most
    ``rtol max|V|`` in every entry are one row, and so are chains of such rows (a ~ b ~ c: one group, in
    whatever order the rows come).

    A tolerance relative to the largest entry, not a rounding: rows a few ulps apart fall on either side of
    a rounding boundary, never on either side of a tolerance.  The rows are sorted by one fixed projection
    and only rows whose projections lie within reach of each other are compared.

    Parameters
    ----------
    V : (K, d) array
        The rows, e.g. a force area's wrenches or their manipulation forces.
    rtol : float
        Entries this close, relative to max|V|, are equal.

    Returns
    -------
    first : (K,) int array
        ``first[k]`` is the lowest index of the rows in row k's group (``first[k] == k`` for the first).

    >>> round_off_groups(np.array([[1.0, 2.0], [0.0, 1.0], [1.0, 2.0 + 1e-15], [0.0, 1.0]])).tolist()
    [0, 1, 0, 1]
    """
    V = np.asarray(V, float)
    K, d = V.shape
    if K < 2 or d == 0:
        return np.zeros(K, int) if d == 0 else np.arange(K)
    _, lowest, exact = np.unique(V, axis=0, return_index=True, return_inverse=True)   # exact copies first
    D = V[lowest]                                  # (U, d) distinct rows, each labelled by its lowest index
    label = lowest.copy()
    edges = _near_pairs(D, rtol * np.abs(V).max())
    while edges.shape[1]:                          # the smallest label along the edges, until stable
        low = np.minimum(label[edges[0]], label[edges[1]])
        if np.all(label[edges[0]] == low) and np.all(label[edges[1]] == low):
            break
        np.minimum.at(label, edges[0], low)
        np.minimum.at(label, edges[1], low)
    return label[exact.ravel()]


def _near_pairs(D, tol):
    """The pairs (2, p) of rows of D that differ by at most tol in every entry: rows sorted by one fixed
    projection, each compared with those whose projection is within reach."""
    K, d = D.shape
    w = 1.0 / np.sqrt(np.arange(1.0, d + 1.0) + 0.5)            # a fixed generic direction
    key = D @ w
    order = np.argsort(key, kind="stable")
    ks = key[order]
    reach = np.searchsorted(ks, ks + 2.0 * tol * w.sum(), side="right") - np.arange(K)   # >= 1 (itself)
    pairs = [np.zeros((2, 0), int)]
    for offset in range(1, int(reach.max())):
        a = np.flatnonzero(reach > offset)
        near = np.abs(D[order[a]] - D[order[a + offset]]).max(axis=1) <= tol
        pairs.append(np.stack([order[a[near]], order[a[near] + offset]]))
    return np.concatenate(pairs, axis=1)


def unique_row_indices(V, rtol=GROUP_RTOL):
    """Indices of the first of every group of equal rows of V (equal to ``rtol``: ``round_off_groups``),
    ascending.

    Parameters
    ----------
    V : (K, d) array
        The rows to compare, e.g. a force area's vertices.
    rtol : float
        Rows equal to this, relative to max|V|, in every entry are one row.

    Returns
    -------
    idx : (U,) int array
        Ascending.

    >>> unique_row_indices(np.array([[1.0, 2.0], [0.0, 1.0], [1.0, 2.0]])).tolist()
    [0, 1]
    """
    first = round_off_groups(V, rtol)
    return np.flatnonzero(first == np.arange(len(first)))


def unique_rows(V, rtol=GROUP_RTOL):
    """The distinct rows of V (equal to ``rtol``: ``round_off_groups``) in order of first appearance.

    Parameters
    ----------
    V : (K, d) array
        Rows, kept in their first order.
    rtol : float
        As ``unique_row_indices``.

    Returns
    -------
    (U, d) array
        The first of every group of equal rows, as given.

    >>> unique_rows(np.array([[1.0, 2.0], [1.0, 2.0], [0.0, 1.0]])).tolist()
    [[1.0, 2.0], [0.0, 1.0]]
    """
    V = np.asarray(V, float)
    return V[unique_row_indices(V, rtol)]


def affine_basis(W, rtol=FLAT_RTOL):
    """Centre (d,) and orthonormal basis (k, d) of the affine hull of the rows of W (rank tolerance rtol).

    The directions are the eigenvectors q of the (d, d) scatter matrix; whether one is flat is decided by
    ``|(W - c) q|`` computed from the rows themselves (the singular value, to the rounding of the rows, not
    of its square), against ``rtol max(1, max|W|) sqrt(n)``.  Only products of the tall matrix, no
    factorisation of it: an SVD of 10000 x 24 rows took a second with contended BLAS threads, this 1 ms.

    Parameters
    ----------
    W : (n, d) array
        Rows.
    rtol : float
        Relative tolerance of a flat direction.

    Returns
    -------
    c : (d,) array
        The mean row.
    B : (k, d) array
        Orthonormal rows spanning the directions of W about c, the widest first.

    >>> c, B = affine_basis(np.array([[0.0, 0.0, 1.0], [2.0, 0.0, 1.0]]))
    >>> c.tolist(), np.abs(B).round(12).tolist()
    ([1.0, 0.0, 1.0], [[1.0, 0.0, 0.0]])
    """
    W = np.asarray(W, float)
    c = W.mean(axis=0)
    X = W - c
    _, Q = np.linalg.eigh(X.T @ X)
    s = np.linalg.norm(X @ Q, axis=0)                   # |X q| per direction
    order = np.argsort(-s, kind="stable")
    scale = max(1.0, np.abs(W).max())
    k = int(np.sum(s > rtol * scale * np.sqrt(len(W))))
    return c, Q[:, order[:k]].T


def whitened_directions(Y):
    """One direction per row: ``d_i = S^-1 (y_i - c)``, c the mean row and S the scatter matrix
    ``(Y - c)^T (Y - c)``.

    In whitened coordinates ``z = S^(-1/2) (y - c)`` the height of row j along ``d_i`` is ``z_i . z_j``, so
    row i is the strict maximiser of its own direction whenever ``|z_i|`` exceeds its projection on every
    other ``z_j``.  That is always so for the vertex set of a parallelotope (the affine image of a cube's
    corners, whose whitened image is a rotated cube), which is what a box-shaped force area mapped by
    G* gives; for any point set it is a candidate certificate, to be checked by ``strict_maximisers``.

    Parameters
    ----------
    Y : (n, k) array
        Rows in full-dimensional coordinates (rank k after centring).

    Returns
    -------
    D : (n, k) array
        The direction of each row.

    >>> square = np.array([[0.0, 0.0], [4.0, 0.0], [5.0, 1.0], [1.0, 1.0]])   # a parallelogram
    >>> bool(strict_maximisers(square, np.arange(4), whitened_directions(square)).all())
    True
    """
    X = Y - Y.mean(axis=0)
    try:
        return np.linalg.solve(X.T @ X, X.T).T
    except np.linalg.LinAlgError:               # singular to the last bit: the plain directions, still checked
        return X


def certified_vertices(Y, rtol=EXTREME_RTOL):
    """Rows of Y certified as vertices of its hull without qhull or an LP: the strict maximisers (by more
    than rtol) of their whitened direction or of their direction from the mean row.

    Parameters
    ----------
    Y : (n, k) array
        Rows in full-dimensional coordinates (rank k after centring).
    rtol : float
        The margin (Euclidean, in the units of Y) by which a row must lead every other row.

    Returns
    -------
    sure : (n,) bool array
        True where the row is a vertex; False says only that neither direction proves it.

    >>> Y = np.array([[0.0, 0.0], [4.0, 0.0], [5.0, 1.0], [1.0, 1.0], [2.0, 0.5]])
    >>> certified_vertices(Y).tolist()
    [True, True, True, True, False]
    """
    rows = np.arange(len(Y))
    sure = strict_maximisers(Y, rows, whitened_directions(Y), rtol)
    if not sure.all():
        sure[~sure] = strict_maximisers(Y, rows[~sure], (Y - Y.mean(axis=0))[~sure], rtol)
    return sure


def _column_scaled(V):
    scale = np.abs(V).max(axis=0)
    scale[scale == 0] = 1.0
    return V / scale


def _qhull_candidates(Y):
    """qhull's vertices of the rows of Y (full-dimensional coordinates, k >= 2) and, for each, the sum of the
    outward normals of its facets: (indices (c,), directions (c, k)).  The vertex set holds every extreme row;
    a direction is None where qhull gave up (every row then stays a candidate, to be tested by LP)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(Y)
    except QhullError:            # degenerate in qhull's own precision: every row stays a candidate
        return np.arange(len(Y)), None
    D = np.zeros_like(Y)
    normals = hull.equations[:, :-1]
    np.add.at(D, hull.simplices.ravel(), np.repeat(normals, hull.simplices.shape[1], axis=0))
    cand = np.sort(hull.vertices)
    return cand, D[cand]


def strict_maximisers(Y, cand, D, rtol=EXTREME_RTOL, block=2**21):
    """For each candidate row cand[i]: does the direction D[i] take its maximum over the rows of Y at that row
    alone, ahead of every other row by more than rtol (Euclidean, D normalised)?  Such a row is a vertex of the
    hull (a linear function with a unique maximiser over a finite set peaks at a vertex), and its distance to
    the hull of the other rows exceeds rtol.

    Parameters
    ----------
    Y : (n, k) array
        Rows.
    cand : (c,) int array
        The candidate rows of Y.
    D : (c, k) array
        One direction per candidate (any length; zero: not certified).
    rtol : float
        The lead (Euclidean, in the units of Y) a certified row has over every other row.
    block : int
        The largest number of heights computed at once.

    Returns
    -------
    (c,) bool array
        True where the candidate is certified a vertex.

    >>> Y = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.5, 0.0]])
    >>> strict_maximisers(Y, np.array([1, 3]), np.array([[1.0, 0.0], [0.0, -1.0]])).tolist()
    [True, False]
    """
    norm = np.linalg.norm(D, axis=1)
    ok = norm > 0
    U = D / np.where(ok, norm, 1.0)[:, None]
    out = np.zeros(len(cand), bool)
    step = max(1, block // max(len(Y), 1))
    for a in range(0, len(cand), step):
        S = Y @ U[a:a + step].T                                   # (n, b) heights of every row
        own = S[cand[a:a + step], np.arange(S.shape[1])]
        S[cand[a:a + step], np.arange(S.shape[1])] = -np.inf
        out[a:a + step] = own - S.max(axis=0) > rtol
    return out & ok


def l1_distance_to_hull(P, x):
    """min ||x - P^T a||_1 over a >= 0, sum a = 1 (an LP): how far x lies outside the convex hull of the rows of P.

    Parameters
    ----------
    P : (n, d) array
        Rows spanning the hull.
    x : (d,) array
        The point.

    Returns
    -------
    float
        The L1 distance (0 inside, up to HiGHS's tolerances); inf when the LP is not solved.
    """
    from scipy.optimize import linprog

    n, d = P.shape
    A_eq = np.block([[P.T, np.eye(d), -np.eye(d)], [np.ones((1, n)), np.zeros((1, 2 * d))]])
    b_eq = np.concatenate([x, [1.0]])
    cost = np.concatenate([np.zeros(n), np.ones(2 * d)])
    res = linprog(cost, A_eq=A_eq, b_eq=b_eq, bounds=(0, None), method="highs")
    return float(res.fun) if res.status == 0 else np.inf


def extreme_indices(V, rtol=EXTREME_RTOL):
    """Indices into V of its distinct rows that are not convex combinations of the others (the first of equal
    rows), ascending; flat sets too.

    qhull proposes the candidates; a candidate that is the strict maximiser of the sum of its facets' normals
    is a vertex at once (``strict_maximisers``), and only the others are tested in turn by an exact LP
    against the candidates still kept (``l1_distance_to_hull``): a dropped row lies within rtol of the hull
    of the kept ones, and of two rows closer than rtol (each in the hull of the other) one is kept.

    Parameters
    ----------
    V : array (K, d) rows, any column scales (columns are scaled to unit size first)
    rtol : float, the L1 distance (unit columns) to the hull of the others above which a row is extreme

    Returns
    -------
    array (E,) of int, ascending

    >>> square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.5, 0.5], [0.0, 0.0]])
    >>> extreme_indices(square).tolist()
    [0, 1, 2, 3]
    """
    first = unique_row_indices(V)
    if len(first) <= 1:
        return first
    Vs = _column_scaled(np.asarray(V, float)[first])
    c, B = affine_basis(Vs)
    Y = (Vs - c) @ B.T                              # coordinates in the rows' own affine subspace
    if len(B) == 0:
        return first[:1]
    if len(first) <= len(B) + 1:                    # affinely independent: each row is a vertex of a simplex
        return first
    if len(B) == 1:
        return first[np.unique([int(np.argmin(Y[:, 0])), int(np.argmax(Y[:, 0]))])]
    if len(Y) <= WHITENED_MAX and certified_vertices(Y, rtol).all():
        return first                                # every row certified a vertex: no qhull, no LP
    cand, D = _qhull_candidates(Y)
    if D is None:
        D = Y[cand] - Y.mean(axis=0)
    sure = strict_maximisers(Y, cand, D, rtol)
    alive = np.ones(len(cand), bool)
    for i in np.flatnonzero(~sure):      # against the candidates still kept: of near twins one stays
        alive[i] = False
        alive[i] = l1_distance_to_hull(Vs[cand[alive]], Vs[cand[i]]) > rtol
    return first[cand[alive]]


def extreme_rows(V, rtol=EXTREME_RTOL):
    """The distinct rows of V that are not convex combinations of the others, in order (flat sets too).

    Parameters
    ----------
    V : (K, d) array
        Rows, any column scales.
    rtol : float
        As ``extreme_indices``.

    Returns
    -------
    (E, d) array
        ``V[extreme_indices(V, rtol)]``.

    >>> square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.5, 0.5], [0.5, 0.0]])
    >>> extreme_rows(square).tolist()
    [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
    """
    V = np.asarray(V, float)
    return V[extreme_indices(V, rtol)]


def extreme_groups(V, rtol=EXTREME_RTOL):
    """The distinct extreme rows of V and where every row of V went: (keep (E,) indices into V as
    ``extreme_indices``, weights (E,) how many rows equal each kept one, index (K,) the kept row each row
    equals, -1 for a row that lies inside the hull of the others).

    Parameters
    ----------
    V : (K, d) array
        Rows, e.g. the wrenches of a force area (a repeated row maps to its kept twin, an inner one to -1).
    rtol : float
        As ``extreme_indices``.

    Returns
    -------
    keep : (E,) int array
        The kept rows, as ``extreme_indices``.
    weights : (E,) array
        How many rows of V equal each kept row.
    index : (K,) int array
        The position in ``keep`` of the row each row equals; -1 inside the hull.

    >>> keep, weights, index = extreme_groups(np.array([[0.0], [2.0], [1.0], [0.0]]))
    >>> keep.tolist(), weights.tolist(), index.tolist()
    ([0, 1], [2.0, 1.0], [0, 1, -1, 0])
    """
    V = np.asarray(V, float)
    first = round_off_groups(V)                    # the groups of unique_row_indices
    keep = extreme_indices(V, rtol)
    slot = np.full(len(V), -1)
    slot[keep] = np.arange(len(keep))
    index = slot[first]
    return keep, np.bincount(index[index >= 0], minlength=len(keep)).astype(float), index


def in_hull(V, W, tol=1e-7):
    """For each row of W: is it a convex combination of the rows of V, up to tol (relative, L1)?

    Parameters
    ----------
    V : (n, d) array
        Rows spanning the hull.
    W : (m, d) array
        The points to test.
    tol : float
        L1 distance allowed, relative to max(1, max|V|).

    Returns
    -------
    (m,) bool array

    >>> in_hull(np.eye(2), np.array([[0.5, 0.5], [1.0, 1.0]])).tolist()
    [True, False]
    """
    V, W = np.atleast_2d(np.asarray(V, float)), np.atleast_2d(np.asarray(W, float))
    scale = max(1.0, np.abs(V).max())
    return np.array([l1_distance_to_hull(V / scale, w / scale) <= tol for w in W])
