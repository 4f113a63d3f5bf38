"""Every search runs over the distinct extreme points of the mapped force area: a vertex inside the area binds
no convex constraint, so the LP, the SOCP and the planner give the same answer with or without it."""
from __future__ import annotations

import numpy as np
import pytest
from conftest import PEG

from kdh_kb.io.taskfile import load_task
from kdh_kb.math.hull import affine_basis
from kdh_kb.optimization import socp
from kdh_kb.optimization.check import check_forces
from kdh_kb.optimization.constraints import constraint_system
from kdh_kb.optimization.optimize import optimize

RNG = np.random.default_rng(5)


def peg_with_inside_points(n=60):
    """The peg's 64-vertex box with n random points inside it and its centre, spread among the vertices."""
    task = load_task(PEG)
    W = task.force_area.vertices
    inside = np.vstack([RNG.dirichlet(np.ones(len(W)), size=n) @ W, W.mean(axis=0)])
    return task, W, np.vstack([inside[: n // 2], W, inside[n // 2:]])


@pytest.mark.parametrize("solver", ["lp", "socp"])
def test_points_inside_the_area_leave_the_robust_answer_unchanged(solver):
    task, W, W_more = peg_with_inside_points()
    plain, more = optimize(task.grasp, W, solver=solver), optimize(task.grasp, W_more, solver=solver)
    assert plain.success and more.success and more.status == plain.status
    np.testing.assert_allclose(more.lam, plain.lam, rtol=0, atol=1e-9 * np.abs(plain.lam).max())
    assert more.value == pytest.approx(plain.value, rel=1e-12)
    assert {e["vertex"] for e in more.binding} - {None} <= set(range(30, 30 + 64))   # labels: rows of W_more
    # the answer holds at every vertex, the inside ones too, checked from the forces
    chk = check_forces(task.grasp, W_more, more.F, constraint_system(task.grasp, more.pyramid if solver == "lp"
                                                                      else "inscribed"),
                       exact_cone=solver == "socp")
    assert chk.ok, chk.reason


def test_the_cone_program_is_built_over_the_extreme_points_only(monkeypatch):
    """49 distinct rows of which 8 extreme: the SOCP gets 8 vertices' cones (3 contacts each), not 49."""
    task, _, W_more = peg_with_inside_points()
    seen = []
    original = socp.socp_rows

    def spy(grasp, cs, F_p, *args, **kwargs):
        seen.append(len(F_p))
        return original(grasp, cs, F_p, *args, **kwargs)

    monkeypatch.setattr("kdh_kb.optimization.cone_answer.socp_rows", spy)
    assert optimize(task.grasp, W_more, solver="socp").success
    assert seen == [8]


def test_affine_basis_counts_the_directions_an_svd_counts():
    """Random affine subspaces of R^9, one of them with a short but real extent (1e-6 of the others) and
    one with rounding-size noise (1e-14): the same dimension as the SVD's singular values say, and a basis
    that spans the rows."""
    for k in (1, 3, 6):
        P = RNG.normal(size=(200, k)) @ RNG.normal(size=(k, 9))
        short = 1e-6 * RNG.normal(size=(200, 1)) @ RNG.normal(size=(1, 9))
        noise = 1e-14 * RNG.normal(size=(200, 9))
        for V, dim in ((P + 3.0, k), (P + short, k + 1), (P + noise, k)):
            c, B = affine_basis(V)
            s = np.linalg.svd(V - V.mean(axis=0), compute_uv=False)
            assert len(B) == dim == int(np.sum(s > 1e-9 * max(1.0, np.abs(V).max()) * np.sqrt(len(V))))
            np.testing.assert_allclose(B @ B.T, np.eye(dim), atol=1e-12)
            X = V - c
            assert np.abs(X - (X @ B.T) @ B).max() <= 1e-8 * np.abs(X).max() + 1e-12
