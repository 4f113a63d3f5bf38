"""The hull centroid (kdh_kb.math.centroid) by facet cones, without qhull: closed forms, the affine identity,
and qhull's triangulation on random clouds and on Rule 3's per-vertex answers of every bundled task."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import kdh_kb.math.centroid as centroid
from kdh_kb.math.centroid import hull_centroid, solid_volume_centroid


def by_qhull(P):
    """hull_centroid with qhull's triangulation for every hull (the reference)."""
    saved = centroid.ENUMERATION_MAX
    centroid.ENUMERATION_MAX = -1
    try:
        return hull_centroid(P)
    finally:
        centroid.ENUMERATION_MAX = saved


@pytest.fixture
def no_qhull(monkeypatch):
    import scipy.spatial

    def fails(*args, **kwargs):
        raise AssertionError("qhull was called")

    monkeypatch.setattr(scipy.spatial, "ConvexHull", fails)


def cube_grid(d):
    return np.array(np.meshgrid(*[[0.0, 0.5, 1.0]] * d, indexing="ij")).reshape(d, -1).T


def test_closed_forms(no_qhull):
    # square pyramid, base 2 x 2 at z = 0, apex at height 4: volume 16/3, centroid a quarter up
    pyramid = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0], [0.3, -0.2, 4.0]])
    v, c = solid_volume_centroid(pyramid, 1e-12)
    assert v == pytest.approx(16 / 3, rel=1e-12)
    np.testing.assert_allclose(c, [0.3 / 4, -0.2 / 4, 1.0], atol=1e-12)
    # trapezoid with parallel sides 4 (y = 0) and 2 (y = 3): area 9, centroid height h (a + 2b) / (3 (a + b))
    trapezoid = np.array([[0.0, 0.0], [4.0, 0.0], [3.0, 3.0], [1.0, 3.0], [2.0, 1.0]])
    v, c = solid_volume_centroid(trapezoid, 1e-12)
    assert v == pytest.approx(9.0, rel=1e-12)
    np.testing.assert_allclose(c, [2.0, 3 * (4 + 2 * 2) / (3 * 6)], atol=1e-12)
    # a cube with points on every edge and face (facets of nine points); a tesseract and its centre
    tesseract = np.array(np.meshgrid(*[[0.0, 1.0]] * 4, indexing="ij")).reshape(4, -1).T
    for P in (cube_grid(3), np.vstack([tesseract, np.full((1, 4), 0.5)])):
        v, c = solid_volume_centroid(P, 1e-12)
        assert v == pytest.approx(1.0, rel=1e-12)
        np.testing.assert_allclose(c, 0.5, atol=1e-12)
    # a simplex: the mean of its vertices, in a 3-plane of R^5
    rng = np.random.default_rng(3)
    S = rng.normal(size=(4, 5))
    np.testing.assert_allclose(hull_centroid(np.vstack([S, S.mean(axis=0)])), S.mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(hull_centroid([[1.0, 2.0], [3.0, 6.0], [2.0, 4.0]]), [2.0, 4.0], atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 5), st.integers(0, 6), st.integers(0, 2**31 - 1))
def test_qhulls_triangulation_gives_the_same_centroid(r, extra, seed):
    rng = np.random.default_rng(seed)
    P = rng.normal(size=(r + 1 + extra, r)) @ rng.normal(size=(r, r + 2)) * 10.0 ** rng.integers(-3, 4)
    if extra:                                               # a repeated point and a lattice-like facet
        P = np.vstack([P, P[:1], np.round(P[:2], 0)])
    scale = np.abs(P).max()
    np.testing.assert_allclose(hull_centroid(P), by_qhull(P), atol=1e-12 * scale)


@settings(max_examples=20, deadline=None)
@given(st.integers(2, 4), st.integers(0, 2**31 - 1))
def test_the_centroid_moves_with_an_affine_map(r, seed):
    """CH(A P + b) = A CH(P) + b, so its centroid is A c + b (A invertible)."""
    rng = np.random.default_rng(seed)
    P = np.vstack([cube_grid(r), rng.uniform(size=(4, r))])
    A, b = rng.normal(size=(r, r)) + 3 * np.eye(r), rng.normal(size=r)
    np.testing.assert_allclose(hull_centroid(P @ A.T + b), A @ hull_centroid(P) + b, atol=1e-11)


def test_rule_3s_per_vertex_answers_of_every_bundled_task(monkeypatch):
    """The hull-centroid reading on every bundled task (the two of ndim 9 and 12 at grid 4): each range force
    as qhull's triangulation gives it, and no qhull on the way."""
    import dataclasses

    import scipy.spatial

    import kdh_kb.planning.grasp_planning as gp
    from kdh_kb.io.taskfile import load_task
    from kdh_kb.knowledge.planner import plan_grasp
    from kdh_kb.resources import bundled_tasks, find_task

    seen = []

    def recorded(lam_k, weights):
        seen.append(np.array(lam_k))
        return hull_centroid(lam_k)

    monkeypatch.setitem(gp.RANGE_FORCES, "hull-centroid", recorded)
    with monkeypatch.context() as m:
        m.setattr(scipy.spatial, "ConvexHull", None)             # any call of qhull fails
        for name, about in bundled_tasks().items():
            if about.startswith("[sweep spec") or name == "peg_extra_rule":
                continue
            t = load_task(find_task(name))
            coarse = {"grid": 4} if t.grasp.ndim >= 9 else {}     # ndim 9 and 12 at grid 8 take seconds and more
            plan_grasp(t.grasp, t.force_area.vertices,
                       dataclasses.replace(t.planner, range_force="hull-centroid", **coarse))
    spans = {np.linalg.matrix_rank(P - P.mean(axis=0), tol=1e-6 * np.abs(P).max()) for P in seen}
    assert len(seen) > 50 and {0, 1, 2, 3} <= spans
    for P in seen:
        np.testing.assert_allclose(hull_centroid(P), by_qhull(P), atol=1e-12 * np.abs(P).max())
