"""Rule 1 by nested intervals: the same applicable grasp forces as the full outer grid, for a cost that
follows the admissible prefixes; the Psi matrix streamed under a memory cap gives the same plan."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from conftest import TASKS

from kdh_kb.io.taskfile import load_task
from kdh_kb.knowledge.planner import plan_grasp
from kdh_kb.planning.grasp_planning import PlanningProblem
from kdh_kb.planning.rule1 import (
    applicable_grasp_forces,
    applicable_mask,
    conditional_bounds,
    lambda_bounds,
    pyramid_rows,
)

CASES = [("peg_in_hole", 41), ("peg_mixed_contacts", 12), ("four_finger_box", 8), ("bare_box_mixed", 8),
         ("bare_sphere_3pf", 12), ("bare_sphere_4pf", 8)]


@pytest.mark.parametrize("name,grid", CASES)
def test_nested_intervals_give_the_grid_candidates(name, grid):
    """With an LP at every inner level (tail 0) and with the default tail left to the grid."""
    g = load_task(TASKS / f"{name}.yaml").grasp
    L_grid, info_grid = applicable_grasp_forces(g, grid, 10**7, "grid")
    L_lp, info_lp = applicable_grasp_forces(g, grid, 10**7, "nested", tail=0)
    L_nested, info_nested = applicable_grasp_forces(g, grid, 10**7, "nested")
    assert len(L_grid) > 0
    assert np.array_equal(L_grid, L_lp) and np.array_equal(L_grid, L_nested)
    if g.ndim > 3:      # the LPs examined fewer outer points than the grid's grid^(ndim-1)
        assert info_lp["outer"] < info_grid["outer"] == grid ** (g.ndim - 1)
    assert info_nested["outer"] <= info_grid["outer"]


def test_a_level_leaves_a_small_tail_to_the_grid():
    """bare_sphere_5pf at grid 4: a tail of at most 4^8 outer points is the whole grid, no LP at all; a tail of
    500 lets the LPs cut the first levels and the grid take the last ones (more points than LPs throughout,
    fewer than the grid), and every variant keeps the same candidates."""
    g = load_task(TASKS / "bare_sphere_5pf.yaml").grasp
    L_grid, info_grid = applicable_grasp_forces(g, 4, 10**7, "grid")
    L_all, info_all = applicable_grasp_forces(g, 4, 10**7, "nested", tail=4**8)
    L_mid, info_mid = applicable_grasp_forces(g, 4, 10**7, "nested", tail=500)
    L_lp, info_lp = applicable_grasp_forces(g, 4, 10**7, "nested", tail=0)
    assert info_all["outer"] == info_grid["outer"] == 4**8
    assert info_lp["outer"] < info_mid["outer"] < info_grid["outer"]
    for L in (L_all, L_mid, L_lp):
        assert np.array_equal(L, L_grid)


def test_conditional_bounds_hold_every_applicable_point():
    """Every applicable lambda (sampled) lies inside the interval its prefix allows for the next parameter."""
    g = load_task(TASKS / "four_finger_box.yaml").grasp
    A, b = pyramid_rows(g)
    bounds = lambda_bounds(g)
    rng = np.random.default_rng(0)
    S = rng.uniform(bounds[:, 0], bounds[:, 1], size=(200000, g.ndim))
    S = S[applicable_mask(g, S)][:40]
    assert len(S) >= 10
    for j in (1, 3, 5):
        lo, hi = conditional_bounds(A, b, S[:, :j])
        tol = 1e-7 * (bounds[j, 1] - bounds[j, 0])
        assert np.all(S[:, j] >= lo - tol) and np.all(S[:, j] <= hi + tol)
    lo, hi = conditional_bounds(A, b, np.array([[bounds[0, 1] + 1e3]]))     # outside: no completion
    assert lo[0] == np.inf and hi[0] == -np.inf


def test_a_plan_under_a_tiny_memory_cap_streams_psi_and_is_the_same_plan():
    task = load_task(TASKS / "peg_in_hole.yaml")
    W = task.force_area.vertices
    kept = plan_grasp(task.grasp, W, task.planner)
    streamed = plan_grasp(task.grasp, W, replace(task.planner, memory_mb=0.5))
    assert np.array_equal(kept.lam, streamed.lam)
    assert np.array_equal(kept.stability_interval, streamed.stability_interval)
    assert np.array_equal(kept.final_interval, streamed.final_interval) and kept.explanation == streamed.explanation
    prob = PlanningProblem(task.grasp, W, task.planner.settings() | {"memory_mb": 0.5})
    prob.map_forward()
    prob.enumerate_applicable()
    assert prob.Psi is None and prob.enum_info["psi_matrix"] == "streamed"
    assert prob.block * 4 * 8 * len(prob.W_d) * task.grasp.m <= 0.25 * 2**20
