"""Extreme points (kdh_kb.math.hull): the hull of the kept rows holds every row, even with near-twin vertices."""
from __future__ import annotations

import numpy as np

from kdh_kb.math.hull import extreme_rows, in_hull, l1_distance_to_hull


def per_row_lp(V, rtol=1e-9):
    """The plain method: a row is extreme when it is not in the hull of all the other rows."""
    return V[[k for k in range(len(V)) if l1_distance_to_hull(np.delete(V, k, axis=0), V[k]) > rtol]]


def test_near_twin_vertices_keep_the_hull_whole():
    """Two copies of a vertex 1e-10 apart: each is in the hull of the other rows, so testing every row against
    all the others drops both and the corner is lost; the extreme rows keep one and hold every row."""
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    twin = square[2] + [1e-10, 0.0]
    V = np.vstack([square, twin, [[0.5, 0.5]]])
    plain = per_row_lp(V)
    assert not np.all(in_hull(plain, V, tol=1e-6))          # the plain method loses the corner (1, 1)
    E = extreme_rows(V)
    assert len(E) == 4 and np.all(in_hull(E, V, tol=1e-9))


def test_random_clouds_agree_with_the_definition():
    rng = np.random.default_rng(3)
    for d in (2, 3, 6):
        V = rng.normal(size=(60, d)) * rng.uniform(1, 1e4, size=d)     # columns of very different sizes
        E = extreme_rows(V)
        assert np.all(in_hull(E, V, tol=1e-9))
        expected = per_row_lp(V / np.abs(V).max(axis=0))
        assert len(E) == len(expected)
