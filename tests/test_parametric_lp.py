"""Rule 1's conditional bounds by critical regions: the exact LP optimum at every prefix (a closed form, and an
independent solve per prefix), a dual bound that is never above the optimum, and one solve per region."""
from __future__ import annotations

import numpy as np
import pytest
from conftest import TASKS
from scipy.optimize import linprog

from kdh_kb.io.taskfile import load_task
from kdh_kb.planning.parametric_lp import CriticalRegions, conditional_bounds, dual_simplex, parametric_minimum
from kdh_kb.planning.rule1 import applicable_grasp_forces, applicable_mask, lambda_bounds, pyramid_rows


def test_a_wedge_has_the_closed_form_interval():
    """{(p, y) : y >= p, y >= -p, y <= 1} (the first row twice: a degenerate vertex): y in [|p|, 1] for
    |p| <= 1, empty outside."""
    A = np.array([[-1.0, 1.0], [-1.0, 1.0], [1.0, 1.0], [0.0, -1.0]])
    b = np.array([0.0, 0.0, 0.0, -1.0])
    p = np.linspace(-2.0, 2.0, 41)
    lo, hi = conditional_bounds(A, b, p[:, None])
    inside = np.abs(p) <= 1.0
    np.testing.assert_allclose(lo[inside], np.abs(p[inside]), rtol=0, atol=1e-15)
    np.testing.assert_allclose(hi[inside], 1.0, rtol=0, atol=1e-15)
    assert np.all(lo[~inside] == np.inf) and np.all(hi[~inside] == -np.inf)


def reference_minimum(A_y, r, c):
    """min c^T y over A_y y >= r by scipy's linprog with tolerances 1e-10 (inf when infeasible)."""
    tight = {"dual_feasibility_tolerance": 1e-10, "primal_feasibility_tolerance": 1e-10}
    res = linprog(c, A_ub=-A_y, b_ub=-r, bounds=(None, None), method="highs", options=tight)
    return res.fun if res.status == 0 else np.inf


@pytest.mark.parametrize("j", [2, 5])
def test_every_prefix_gets_the_lp_optimum_from_few_solves(j):
    """bare_sphere_5pf's pyramids, 300 prefixes (of applicable points and of points beside them): the
    minimum of lambda_(j+1) equals an independent solve per prefix to 1e-9 of f_max, with far fewer solves
    than prefixes, and every known basis's dual value is a lower bound at every prefix."""
    g = load_task(TASKS / "bare_sphere_5pf.yaml").grasp
    A, b = pyramid_rows(g)
    rng = np.random.default_rng(1)
    scale = max(ct.f_max for ct in g.contacts)
    L, _ = applicable_grasp_forces(g, 5)                                  # applicable points (to round-off)
    assert applicable_mask(g, L, tol=1e-9 * scale).all()
    S = L[rng.choice(len(L), 150, replace=False), :j]
    S = np.vstack([S, S + rng.normal(scale=200.0, size=S.shape)])        # some of these have no completion
    A_y, R = A[:, j:], b[None, :] - S @ A[:, :j].T
    c = np.eye(A_y.shape[1])[0]
    value, solves = parametric_minimum(A_y, R, c, window=64)
    ref = np.array([reference_minimum(A_y, r, c) for r in R])
    assert np.array_equal(np.isinf(value), np.isinf(ref)) and np.isfinite(ref).sum() >= 150
    np.testing.assert_allclose(value[np.isfinite(ref)], ref[np.isfinite(ref)], rtol=0, atol=1e-9 * scale)
    assert solves < len(S) / 2
    regions = CriticalRegions(A_y, c, 0.0)
    for k in rng.choice(np.flatnonzero(np.isfinite(ref)), 20, replace=False):
        res = linprog(c, A_ub=-A_y, b_ub=-R[k], bounds=(None, None), method="highs")
        J = np.flatnonzero(np.abs(res.ineqlin.marginals) > 1e-12)
        if len(J) == A_y.shape[1]:
            regions.add(J, np.linalg.inv(A_y[J]))
    assert len(regions.slack_maps) >= 5
    lower = regions.dual_values(R[np.isfinite(ref)]).max(axis=1)
    assert np.all(lower <= ref[np.isfinite(ref)] + 1e-9 * scale)


def test_dual_simplex_pivots_from_the_origin_to_the_optimum():
    """min x + y over x, y >= 0, x + 2y >= 2, 2x + y >= 2: from the dual feasible basis {x >= 0, y >= 0} (the
    vertex (0, 0) violates both cuts) to the basis of the two cuts, the vertex (2/3, 2/3); with the cuts
    contradicting the bounds (x + y <= -1) no row may leave and the answer is left to HiGHS (None)."""
    A_y = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 2.0], [2.0, 1.0]])
    r = np.array([0.0, 0.0, 2.0, 2.0])
    c = np.array([1.0, 1.0])
    regions = CriticalRegions(A_y, c, 1e-12)
    J, A_J_inv = dual_simplex(regions, r / regions.scale, [0, 1])
    assert sorted(J.tolist()) == [2, 3]
    np.testing.assert_allclose(A_J_inv @ r[J], [2 / 3, 2 / 3], rtol=0, atol=1e-15)
    A_bad, r_bad = np.vstack([A_y, [-1.0, -1.0]]), np.append(r, 1.0)
    regions = CriticalRegions(A_bad, c, 1e-12)
    assert dual_simplex(regions, r_bad / regions.scale, [0, 1]) is None


def test_without_the_pivots_every_prefix_goes_to_highs_with_the_same_bounds(monkeypatch):
    """bare_sphere_5pf's level-4 intervals of the nested enumeration at grid 6: the same values when every
    region is found by HiGHS (the pivots switched off), from more solves."""
    import kdh_kb.planning.parametric_lp as plp

    g = load_task(TASKS / "bare_sphere_5pf.yaml").grasp
    A, b = pyramid_rows(g)
    bounds = lambda_bounds(g)
    axes = [np.linspace(lo, hi, 6) for lo, hi in bounds[:4]]
    S = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 4)
    A_y, R = A[:, 4:], b[None, :] - S @ A[:, :4].T
    c = np.eye(A_y.shape[1])[0]
    value, solves = parametric_minimum(A_y, R, c)
    monkeypatch.setattr(plp, "dual_simplex", lambda *args: None)
    value_highs, solves_highs = parametric_minimum(A_y, R, c)
    finite = np.isfinite(value_highs)
    assert np.array_equal(np.isfinite(value), finite) and finite.sum() > 100
    scale = max(ct.f_max for ct in g.contacts)
    np.testing.assert_allclose(value[finite], value_highs[finite], rtol=0, atol=1e-9 * scale)
    assert solves < solves_highs


def test_a_row_that_reaches_the_later_lambdas_only_by_round_off_never_narrows_the_interval():
    """``p <= 0`` written with a round-off coefficient 1e-17 on y, beside ``-1 <= y <= 1``: scaled by that
    round-off the first row was a constraint on y, which gave [0, 1] at p = 0 (the interval is [-1, 1]) and no
    interval at all at p = 1e-13; an outer bound may only be too wide."""
    A = np.array([[-1.0, 1e-17], [0.0, 1.0], [0.0, -1.0]])
    b = np.array([0.0, -1.0, -1.0])
    for p in (0.0, 1e-13, -1e-13):
        lo, hi = conditional_bounds(A, b, np.array([[p]]))
        assert lo[0] <= -1.0 + 1e-12 and hi[0] >= 1.0 - 1e-12, (p, lo, hi)
    lo, hi = conditional_bounds(np.vstack([A, [1.0, 1.0]]), np.r_[b, -5.0], np.array([[0.0], [-0.5]]))
    assert np.all(lo <= -1.0 + 1e-12) and np.all(hi >= 1.0 - 1e-12), (lo, hi)


def test_bare_box_mixed_plans_the_same_candidates_with_every_level_on_lps():
    """bare_box_mixed has push and force-limit rows whose later coefficients are round-off (1e-17 of the
    row): with no level left to the grid the nested enumeration still gives the grid's candidates."""
    g = load_task(TASKS / "bare_box_mixed.yaml").grasp
    for grid in (6, 8):
        nested, _ = applicable_grasp_forces(g, grid=grid, method="nested", tail=0)
        full, _ = applicable_grasp_forces(g, grid=grid, method="grid")
        assert np.array_equal(nested, full), grid
