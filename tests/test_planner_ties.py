"""Rule 2's choice among equally good candidates: scores within a stated tolerance are ties, and the first
in grid order wins, so round-off in the inputs cannot change the plan."""
from __future__ import annotations

import itertools

import numpy as np
import pytest
from conftest import PEG, TASKS

import kdh_kb.planning.rule1 as rule1
from kdh_kb.io.taskfile import load_task
from kdh_kb.knowledge.planner import plan_task
from kdh_kb.planning import grasp_planning as gp


def test_first_within_is_the_first_index_near_the_largest():
    assert gp.first_within(np.array([1.0, 1.0 + 1e-13, 0.5]), 1e-9) == 0
    assert gp.first_within(np.array([1.0, 1.0 + 1e-6, 0.5]), 1e-9) == 1
    assert gp.first_within(np.array([0.5, 1.0, 1.0]), 0.0) == 1
    assert gp.first_within(np.array([-np.inf, -np.inf]), 1e-9) == 0


@pytest.mark.parametrize("kind", ["stability", "security"])
def test_each_vertex_takes_the_first_candidate_within_the_tolerance_of_the_best(kind):
    """Brute force over the peg's candidates, one by one; the peg has exact mirror-image ties (swapping
    lambda_1 and lambda_2 mirrors the grasp), so the rule is exercised, not only the plain argmax."""
    task = load_task(PEG)
    g = task.grasp
    p = gp.PlanningProblem(g, task.force_area.vertices, {"grid": 41})
    p.map_forward()
    p.enumerate_applicable()
    threshold = 0.0 if kind == "stability" else 400.0
    s = p.searches[p.single_search(kind, threshold)]
    tol = gp.TIE_RTOL * (max(c.f_max for c in g.contacts) if kind == "stability" else gp.omega_max(g))
    ties = 0
    for k in range(len(p.W_d)):
        F_h = p.Lam @ g.N.T
        P, Om = gp.psi(g, p.F_p[k] + F_h), gp.omega(g, F_h)
        score = np.where((Om > 0) & (P > 0), P, -np.inf) if kind == "stability" else \
            np.where((P > threshold) & (Om > 0), Om, -np.inf)
        near = np.flatnonzero(score >= score.max() - tol)
        ties += len(near) > 1
        np.testing.assert_array_equal(s.lam_k[k], p.Lam[near[0]])
        assert s.value_k[k] == score[near[0]]
    assert kind == "security" or ties >= 3


def perturbed_bounds(bounds, j, col, direction):
    out = bounds.copy()
    out[j, col] = np.nextafter(out[j, col], direction * np.inf)
    return out


def test_a_one_ulp_change_of_a_lambda_bound_leaves_the_peg_plan(monkeypatch):
    """A bound one float step off moves every grid value by round-off; the plan stays (it moved 27 mN when
    round-off decided between the mirror-image candidates)."""
    reference = plan_task(load_task(PEG))
    bounds = rule1.lambda_bounds(load_task(PEG).grasp)
    for j, col, direction in itertools.product(range(3), (0, 1), (-1, 1)):
        changed = perturbed_bounds(bounds, j, col, direction)
        monkeypatch.setattr(rule1, "lambda_bounds", lambda grasp, b=changed: b.copy())
        res = plan_task(load_task(PEG))
        np.testing.assert_allclose(res.lam, reference.lam, rtol=1e-9)
        np.testing.assert_allclose(res.stability_interval, reference.stability_interval, rtol=1e-9)


@pytest.mark.parametrize("name,seed", [("peg_in_hole", 0), ("peg_in_hole", 1), ("peg_mixed_contacts", 0)])
def test_round_off_in_the_contact_points_leaves_the_plan(name, seed):
    """Every contact point moved by a few ulps per coordinate (G, N, f_p and the LP bounds change by
    round-off): the same plan to 1e-9."""
    reference = plan_task(load_task(TASKS / f"{name}.yaml"))
    task = load_task(TASKS / f"{name}.yaml")
    rng = np.random.default_rng(seed)
    for c in task.grasp.contacts:
        c.r_oi_o = c.r_oi_o * (1.0 + rng.integers(-4, 5, size=3) * np.finfo(float).eps)
    task.grasp.G = task.grasp.grip_matrix()
    task.grasp.null_space()
    assert not np.array_equal(task.grasp.G, load_task(TASKS / f"{name}.yaml").grasp.G)
    res = plan_task(task)
    assert res.success == reference.success
    np.testing.assert_allclose(res.lam, reference.lam, rtol=1e-9)
    np.testing.assert_allclose(res.stability_interval, reference.stability_interval, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("block", [1, 2, 3, 5])
def test_first_best_over_blocks_is_the_first_within_the_tolerance_of_the_overall_best(block):
    """Scores chosen so that a block's first candidate near its own best falls short of the overall best
    (block 2: rows 0, 1 = 0.85, 0.95 against the best 1.02, tolerance 0.1: row 1, not row 0)."""
    P = np.array([[0.85, 0.3], [0.95, 0.3], [1.0, 0.7], [1.02, 0.71], [0.2, 0.71], [0.0, 0.0]])
    p = object.__new__(gp.PlanningProblem)
    p.Psi, p.block, p.W_d = P, block, np.zeros((2, 6))
    p.Lam, p.Omega = np.zeros((len(P), 1)), np.ones(len(P))
    p.tie_tolerance = lambda kind: 0.1
    best, value = p.first_best("stability", 0.0)
    assert best.tolist() == [1, 2] and value.tolist() == [0.95, 0.7]
    p.Omega = np.zeros(len(P))                        # Omega > omega0 nowhere: no candidate qualifies
    best, value = p.first_best("stability", 0.0)
    assert best.tolist() == [-1, -1] and np.isnan(value).all()
