"""The canonical null basis (``null_basis: svd``): it depends only on null(G), not on the orthonormal basis
the SVD happens to return, and so neither does a plan."""
from __future__ import annotations

import numpy as np
import pytest
from conftest import TASKS

from kdh_kb.io.taskfile import load_task
from kdh_kb.knowledge.planner import plan_task
from kdh_kb.models.grasp import canonical_null_basis, null_pivots

SVD_TASKS = ["bare_sphere_4pf", "bare_sphere_5pf", "four_finger_box", "bare_box_mixed", "peg_mixed_contacts"]


def orthogonal(n, seed, reflect):
    """A random orthogonal (n, n) matrix, with determinant -1 when ``reflect``."""
    Q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(n, n)))
    if reflect == (np.linalg.det(Q) > 0):
        Q[:, 0] = -Q[:, 0]
    return Q


@pytest.mark.parametrize("name", SVD_TASKS)
@pytest.mark.parametrize("seed,reflect", [(0, False), (1, True), (2, True)])
def test_a_rotated_or_reflected_basis_gives_the_same_canonical_basis(name, seed, reflect):
    g = load_task(TASKS / f"{name}.yaml").grasp
    assert g.null_kind == "svd"
    N_svd = np.linalg.svd(g.G)[2][g.rank:].T
    N_c = canonical_null_basis(N_svd)
    np.testing.assert_allclose(canonical_null_basis(N_svd @ orthogonal(g.ndim, seed, reflect)), N_c, atol=1e-12)
    np.testing.assert_allclose(N_c, g.N, atol=1e-12)
    # a basis of the same null space: G N = 0, N^T N = I, the same projector; well conditioned pivots
    np.testing.assert_allclose(g.G @ N_c, 0.0, atol=1e-12 * np.abs(g.G).max())
    np.testing.assert_allclose(N_c.T @ N_c, np.eye(g.ndim), atol=1e-12)
    np.testing.assert_allclose(N_c @ N_c.T, N_svd @ N_svd.T, atol=1e-12)


def test_canonical_basis_by_hand():
    """The span of (1, 1, 0) and (0, 0, 1): pivots rows 0 (first of the equal rows 0, 1) and 2, and the
    Loewdin orthonormalisation of P e_0 = (1/2, 1/2, 0) and P e_2 = e_2 is ((1, 1, 0)/sqrt 2, e_2)."""
    N = np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0]]) / np.array([np.sqrt(2.0), 1.0])
    Q = orthogonal(2, 5, True)
    expected = np.array([[1 / np.sqrt(2.0), 0.0], [1 / np.sqrt(2.0), 0.0], [0.0, 1.0]])
    np.testing.assert_allclose(canonical_null_basis(N @ Q), expected, atol=1e-15)
    # the S rows of the canonical basis form a symmetric positive definite block: order and signs fixed
    N = np.linalg.qr(np.random.default_rng(3).normal(size=(7, 3)))[0]
    S = null_pivots(N)
    assert S == null_pivots(N @ orthogonal(3, 4, True)) and len(set(S)) == 3
    block = canonical_null_basis(N)[S]
    assert np.allclose(block, block.T) and np.all(np.linalg.eigvalsh(block) > 0)


def test_round_off_in_g_leaves_the_canonical_basis():
    """Zeros of G replaced by 1e-33 change LAPACK's singular vectors, not the canonical basis."""
    g = load_task(TASKS / "bare_sphere_4pf.yaml").grasp
    G = g.G.copy()
    G_noisy = np.where(G == 0.0, 1e-33, G)
    N_a = canonical_null_basis(np.linalg.svd(G)[2][6:].T)
    N_b = canonical_null_basis(np.linalg.svd(G_noisy)[2][6:].T)
    np.testing.assert_allclose(N_a, N_b, atol=1e-12)


@pytest.mark.parametrize("name", ["bare_sphere_4pf", "four_finger_box"])
def test_a_plan_is_unchanged_when_the_svd_returns_a_rotated_null_basis(name, monkeypatch):
    task = load_task(TASKS / f"{name}.yaml")
    reference = plan_task(task)
    svd = np.linalg.svd

    def rotated_svd(a, full_matrices=True, compute_uv=True, **kw):
        out = svd(a, full_matrices=full_matrices, compute_uv=compute_uv, **kw)
        if not (compute_uv and full_matrices) or np.shape(a) != (6, task.grasp.m):
            return out
        u, s, vt = out
        r = int(np.sum(s > 1e-9 * s[0]))
        vt = vt.copy()
        vt[r:] = orthogonal(len(vt) - r, 7, True).T @ vt[r:]      # rows of V^T: N -> N Q
        return u, s, vt

    monkeypatch.setattr(np.linalg, "svd", rotated_svd)
    rotated = plan_task(load_task(TASKS / f"{name}.yaml"))
    assert reference.success == rotated.success
    np.testing.assert_allclose(rotated.lam, reference.lam, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(rotated.stability_interval, reference.stability_interval, rtol=1e-9, atol=1e-9)


def test_the_triangle_basis_is_untouched():
    g = load_task(TASKS / "peg_in_hole.yaml").grasp
    assert g.null_kind == "triangle"
    np.testing.assert_array_equal(g.N, g.triangle_basis())
