"""Extreme points (kdh_kb.math.hull): the hull of the kept rows holds every row, even with near-twin vertices."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import kdh_kb.math.hull as hull
from kdh_kb.math.hull import (
    certified_vertices,
    extreme_indices,
    extreme_rows,
    in_hull,
    l1_distance_to_hull,
    strict_maximisers,
)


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


def cube_with_points_on_its_faces(d):
    """The 2^d corners of the unit cube, the centres of its edges and faces and its centre: only the corners are
    extreme, and every other row lies exactly on the boundary or inside (what qhull may keep by precision)."""
    corners = np.array(np.meshgrid(*[[0.0, 1.0]] * d, indexing="ij")).reshape(d, -1).T
    halves = np.array(np.meshgrid(*[[0.0, 0.5, 1.0]] * d, indexing="ij")).reshape(d, -1).T
    return corners, np.vstack([halves, corners])


def test_extreme_indices_of_a_cube_with_boundary_points_are_its_corners():
    for d in (2, 3, 4):
        corners, V = cube_with_points_on_its_faces(d)
        idx = extreme_indices(V)
        assert sorted(map(tuple, V[idx])) == sorted(map(tuple, corners))
        assert np.all(np.diff(idx) > 0)                       # ascending: the first of equal rows, in order


def test_extreme_indices_agree_with_an_lp_of_every_row_in_a_flat_subspace():
    """A cloud in a 4-dimensional affine subspace of R^7 (as the mapped force area of a grasp lies in range G*),
    half of it inside: the same rows as the plain per-row LP, and the hull of the kept rows holds every row."""
    rng = np.random.default_rng(7)
    P = rng.normal(size=(25, 4))
    V = np.vstack([P, rng.dirichlet(np.ones(25), size=25) @ P]) @ rng.normal(size=(4, 7)) + rng.normal(size=7)
    idx = extreme_indices(V)
    Vs = V / np.abs(V).max(axis=0)
    expected = [k for k in range(len(V)) if l1_distance_to_hull(np.delete(Vs, k, axis=0), Vs[k]) > 1e-9]
    assert idx.tolist() == expected
    assert np.all(in_hull(V[idx], V, tol=1e-9))


def test_a_certified_row_is_always_extreme():
    """strict_maximisers only certifies rows that the exact LP also calls extreme, whatever the direction given."""
    rng = np.random.default_rng(11)
    Y = np.vstack([rng.normal(size=(30, 3)), np.zeros((1, 3))])
    cand = np.arange(len(Y))
    D_centre = Y - Y.mean(axis=0)
    for D in (D_centre, D_centre + rng.normal(size=(len(Y), 3)), np.tile(rng.normal(size=3), (len(Y), 1))):
        sure = strict_maximisers(Y, cand, D)
        assert sure.any()
        for k in np.flatnonzero(sure):
            assert l1_distance_to_hull(np.delete(Y, k, axis=0), Y[k]) > 1e-9
    assert not strict_maximisers(Y, np.array([30]), np.ones((1, 3)))[0]    # the origin is inside


def test_without_qhull_every_row_is_tested_and_the_answer_is_the_same(monkeypatch):
    import scipy.spatial

    corners, V = cube_with_points_on_its_faces(3)
    expected = extreme_indices(V)

    def fails(*args, **kwargs):
        raise scipy.spatial.QhullError("QH6154 initial simplex is flat")

    monkeypatch.setattr(scipy.spatial, "ConvexHull", fails)
    assert extreme_indices(V).tolist() == expected.tolist()


def test_affinely_independent_and_collinear_rows():
    simplex = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 3.0]])
    assert extreme_indices(simplex).tolist() == [0, 1, 2, 3]
    line = np.array([[1.0, 1.0], [0.0, 0.0], [0.5, 0.5], [2.0, 2.0], [2.0, 2.0]])
    assert extreme_indices(line).tolist() == [1, 3]
    assert extreme_indices(np.ones((3, 4))).tolist() == [0]


@settings(max_examples=30, deadline=None)
@given(st.integers(2, 4), st.integers(3, 40), st.integers(0, 2**31 - 1))
def test_lattice_clouds_agree_with_the_per_row_lp(d, n, seed):
    """Points of a small integer lattice (many on edges and facets, repeated rows): the same rows as the plain
    per-row LP on the distinct rows, whatever qhull keeps by precision."""
    V = np.random.default_rng(seed).integers(0, 4, size=(n, d)).astype(float)
    idx = extreme_indices(V)
    U = V[np.sort(np.unique(V, axis=0, return_index=True)[1])]
    expected = per_row_lp(U)
    assert sorted(map(tuple, V[idx])) == sorted(map(tuple, expected))


def qhull_path(monkeypatch, V):
    """extreme_indices(V) with the certificate switched off: qhull's candidates and the LP, as the reference."""
    with monkeypatch.context() as m:
        m.setattr(hull, "WHITENED_MAX", 0)
        return extreme_indices(V)


def no_qhull(monkeypatch):
    import scipy.spatial

    def fails(*args, **kwargs):
        raise AssertionError("qhull was called")

    monkeypatch.setattr(scipy.spatial, "ConvexHull", fails)


@settings(max_examples=25, deadline=None)
@given(st.integers(2, 6), st.integers(0, 3), st.integers(0, 2**31 - 1))
def test_every_corner_of_a_parallelotope_is_certified_without_qhull(k, extra, seed):
    """The corners c + M s (s in {-1, 1}^k, M random and full rank, embedded in k + extra columns of mixed
    scales) are all certified and the centre is not; with repeats and the centre they are exactly the
    extreme indices."""
    rng = np.random.default_rng(seed)
    signs = np.array(np.meshgrid(*[[-1.0, 1.0]] * k)).reshape(k, -1).T
    M = rng.normal(size=(k, k)) + 2 * np.eye(k)
    E = rng.normal(size=(k, k + extra)) * 10.0 ** rng.integers(-2, 4, size=k + extra)
    corners = (rng.normal(size=k) + signs @ M.T) @ E
    assert certified_vertices(corners @ np.linalg.pinv(E)).all()
    centred = np.vstack([corners, corners.mean(axis=0, keepdims=True)])
    sure = certified_vertices(centred @ np.linalg.pinv(E))
    assert sure[:-1].all() and not sure[-1]
    V = np.vstack([corners, corners[:3], centred[-1:]])
    assert extreme_indices(corners).tolist() == list(range(len(corners)))
    assert extreme_indices(V).tolist() == list(range(len(corners)))


def test_a_certified_vertex_is_extreme_by_the_per_row_lp():
    """certified_vertices claims only rows that the exact LP, against all the other rows, calls extreme."""
    rng = np.random.default_rng(5)
    for Y in (rng.normal(size=(40, 3)), rng.uniform(size=(30, 4)), rng.integers(0, 3, size=(25, 2)) * 1.0):
        Y = np.unique(Y, axis=0)
        sure = certified_vertices(Y)
        assert 0 < sure.sum() < len(Y)
        for k in range(len(Y)):
            inside = l1_distance_to_hull(np.delete(Y, k, axis=0), Y[k]) <= 1e-9
            assert not (sure[k] and inside), k


def test_the_bundled_tasks_mapped_force_areas_need_no_qhull_and_keep_qhulls_answer(monkeypatch):
    """The planner's vertices (G* of every bundled task's force area): the same extreme groups as qhull's
    path, found without qhull."""
    from kdh_kb.io.taskfile import load_task
    from kdh_kb.math.hull import extreme_groups
    from kdh_kb.resources import bundled_tasks, find_task

    seen = 0
    for name, about in bundled_tasks().items():
        if about.startswith("[sweep spec"):
            continue
        task = load_task(find_task(name))
        F = task.grasp.manipulation_force(task.force_area.vertices)
        expected = qhull_path(monkeypatch, F)
        with monkeypatch.context() as m:
            no_qhull(m)
            keep, weights, index = extreme_groups(F)
        assert keep.tolist() == expected.tolist(), name
        assert weights.sum() == len(F) and np.all(index >= 0), name
        seen += 1
    assert seen >= 10


def test_clouds_the_certificate_cannot_settle_go_to_qhull_with_the_same_answer(monkeypatch):
    """A cube with points on its faces: some rows are not certified, and the answer is qhull's path's."""
    corners, V = cube_with_points_on_its_faces(3)
    assert not certified_vertices(V - V.mean(axis=0)).all()
    assert extreme_indices(V).tolist() == qhull_path(monkeypatch, V).tolist()


@settings(max_examples=15, deadline=None)
@given(st.integers(2, 3), st.integers(4, 25), st.integers(0, 2**31 - 1))
def test_elimination_by_lp_keeps_the_same_rows_near_twins_too(d, n, seed):
    """The forces bench's baseline (each row tested against the rows still kept) agrees with extreme_rows on
    lattice clouds with near-twin copies of some rows, 1.6e-11 apart: distinct rows (more than GROUP_RTOL
    of the largest entry), closer than EXTREME_RTOL (each in the hull of the other): the same corners, one of
    each pair of twins (testing each against all the others dropped both and lost the corner).  Twins
    1.6e-13 apart are equal rows: the same rows as without them."""
    from kdh_kb.bench.forces import extreme_rows_by_elimination

    rng = np.random.default_rng(seed)
    V = np.unique(rng.integers(0, 4, size=(n, d)).astype(float), axis=0)
    assert np.array_equal(extreme_rows(np.vstack([V, V[:2] + 1.6e-13])), extreme_rows(V))
    V = np.vstack([V, V[:2] + 1.6e-11])
    A, B = extreme_rows(V), extreme_rows_by_elimination(V)
    assert len(A) == len(B)                      # the same corners, either twin of a pair
    assert np.abs(A[:, None, :] - B[None, :, :]).sum(axis=2).min(axis=1).max() < 1e-10
