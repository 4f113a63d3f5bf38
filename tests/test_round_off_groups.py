"""Rows equal to round-off are one row (a stated relative tolerance, never a rounding): the groups do not
depend on ulps or on the rows' order, a corner with a twin a few ulps away is kept once, and the peg's plan
does not move when its wrenches are scaled by 1 +- a few ulps."""
from __future__ import annotations

import numpy as np
import pytest
from conftest import TASKS
from hypothesis import given, settings
from hypothesis import strategies as st

from kdh_kb.io.taskfile import load_task
from kdh_kb.knowledge.planner import plan_grasp
from kdh_kb.math.hull import GROUP_RTOL, extreme_groups, round_off_groups, unique_row_indices

EPS = np.finfo(float).eps


def test_the_tolerance_is_relative_to_the_largest_entry():
    """max|V| = 1e3: entries 0.5e-9 apart are one row, 2e-9 apart two (GROUP_RTOL 1e-12)."""
    assert GROUP_RTOL == 1e-12
    V = np.array([[1e3, 0.0], [1e3, 0.5e-9], [1e3, 2.5e-9], [-1e3, 7.0]])
    assert round_off_groups(V).tolist() == [0, 0, 2, 3]
    assert unique_row_indices(V).tolist() == [0, 2, 3]


def test_a_chain_is_one_group_whatever_the_order():
    """a ~ b ~ c with a and c further apart than the tolerance: one group, labelled by its lowest index, in
    every order of the rows."""
    tol = GROUP_RTOL * 10.0
    chain = np.array([[10.0, 0.0], [10.0, 0.8 * tol], [10.0, 1.6 * tol]])
    V = np.vstack([chain, [[-3.0, 1.0], [5.0, 5.0]]])
    rng = np.random.default_rng(3)
    for _ in range(6):
        p = rng.permutation(len(V))
        first = round_off_groups(V[p])
        in_chain = np.isin(p, [0, 1, 2])
        assert np.all(first[in_chain] == np.flatnonzero(in_chain).min())
        assert np.all(first[~in_chain] == np.flatnonzero(~in_chain))


def test_a_corner_with_a_twin_a_few_ulps_away_is_kept_once():
    """A square whose corner (0.4999999999995 - 1 ulp, 1) sits on a 12-decimal rounding boundary, and a twin
    2 ulps away: rounding made them two rows, kept the twin and sent the corner itself "inside the hull"
    (weight 1, index -1); as one group the corner is kept, with weight 2, and every row maps to a kept one."""
    x = np.nextafter(0.4999999999995, 0.0)
    twin = np.nextafter(np.nextafter(x, 1.0), 1.0)
    V = np.array([[-0.5, -0.5], [x, -0.5], [x, 1.0], [-0.5, 1.0], [twin, 1.0]])
    assert np.round(x, 12) != np.round(twin, 12)                         # the case rounding gets wrong
    keep, weights, index = extreme_groups(V)
    assert keep.tolist() == [0, 1, 2, 3]
    assert weights.tolist() == [1.0, 1.0, 2.0, 1.0] and index.tolist() == [0, 1, 2, 3, 2]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_peg_plan_does_not_move_when_its_wrenches_move_by_ulps(seed):
    """Every vertex of the peg's force area scaled by 1 + k eps, |k| <= 4: the same 8 groups of 8 vertices
    and the same plan (rounding split groups and moved lambda by up to 225 mN)."""
    task = load_task(TASKS / "peg_in_hole.yaml")
    W = task.force_area.vertices
    base = plan_grasp(task.grasp, W, task.planner)
    k = np.random.default_rng(seed).integers(-4, 5, size=(len(W), 1))
    W_moved = W * (1.0 + k * EPS)
    assert not np.array_equal(W_moved, W)
    _, weights, index = extreme_groups(task.grasp.manipulation_force(W_moved))
    assert weights.tolist() == [8.0] * 8 and np.all(index >= 0)
    moved = plan_grasp(task.grasp, W_moved, task.planner)
    assert moved.success == base.success
    np.testing.assert_allclose(moved.lam, base.lam, rtol=0, atol=1e-9)
    np.testing.assert_allclose(moved.stability_interval, base.stability_interval, rtol=0, atol=1e-9)


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 6), st.integers(1, 30), st.integers(0, 2**31 - 1))
def test_copies_a_few_ulps_apart_are_one_row_in_any_order(d, n, seed):
    """Distinct lattice rows (any scale) each copied up to 4 times, every copy moved by up to 8 ulps per
    entry and the rows shuffled: exactly one group per original row, labelled by its first copy."""
    rng = np.random.default_rng(seed)
    base = np.unique(rng.integers(-5, 6, size=(n, d)).astype(float), axis=0) * 10.0 ** rng.integers(-3, 7)
    owner = np.repeat(np.arange(len(base)), rng.integers(1, 5, size=len(base)))
    V = base[owner] * (1.0 + rng.integers(-8, 9, size=(len(owner), d)) * EPS)
    p = rng.permutation(len(V))
    V, owner = V[p], owner[p]
    first = round_off_groups(V)
    for o in np.unique(owner):
        rows = np.flatnonzero(owner == o)
        assert np.all(first[rows] == rows.min())
