"""A vertex inside the mapped force area binds no convex constraint: the LP (its row-wise maximum), the SOCP
(one cone per extreme point of each contact's force cloud) and the planner give the same answer with or
without it."""
from __future__ import annotations

import numpy as np
import pytest
from conftest import PEG

from kdh_kb.io.taskfile import load_task
from kdh_kb.math.hull import affine_basis
from kdh_kb.optimization import socp
from kdh_kb.optimization.check import check_forces
from kdh_kb.optimization.constraints import constraint_system, row_scales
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
    # the answer holds at every vertex, the inside ones too, checked from the forces
    chk = check_forces(task.grasp, W_more, more.F, constraint_system(task.grasp, more.pyramid if solver == "lp"
                                                                      else "inscribed"),
                       exact_cone=solver == "socp")
    assert chk.ok, chk.reason


def test_the_cone_program_has_one_cone_per_extreme_point_of_each_contacts_cloud(monkeypatch):
    """69 distinct rows, 8 extreme: at most 8 cones per contact (3 contacts), not 69; and the plain program with a
    cone per vertex and contact has the same optimum."""
    task, _, W_more = peg_with_inside_points()
    built = []
    original = socp.socp_rows

    def spy(*args, **kwargs):
        out = original(*args, **kwargs)
        built.append((len(args[2]), sum(int(c.dim) == 3 for c in out[2])))
        return out

    monkeypatch.setattr("kdh_kb.optimization.cone_answer.socp_rows", spy)
    res = optimize(task.grasp, W_more, solver="socp")
    assert res.success and built[0][0] == 69 and built[0][1] <= 3 * 8
    g, cs = task.grasp, constraint_system(task.grasp, "inscribed", True)
    F_p = np.unique(np.round(g.manipulation_force(W_more), 12), axis=0)
    scales = row_scales(cs.H @ g.N, (cs.g[None, :] - F_p @ cs.H.T).max(axis=0), "force", cs.H)
    values = []
    for every in (False, True):
        A, b, cones, q, _ = socp.socp_rows(g, cs, F_p, "margin", "force", scales, every_vertex=every)
        status, x, _, _, _ = socp.solve_socp(A, b, cones, q, x_scale=1e4)
        values.append(x[-1])
        assert status == "optimal" and sum(int(c.dim) == 3 for c in cones) == (3 * 69 if every else built[0][1])
    assert values[0] == pytest.approx(values[1], rel=1e-7) and res.value == pytest.approx(values[0], rel=1e-7)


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
