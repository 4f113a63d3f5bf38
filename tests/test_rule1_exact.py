"""The exact per-vertex search (planner.rule1: exact): closed forms, never worse than the enumeration, and equal
to an independent optimum of the same convex problem."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from conftest import PEG, TASKS, TWO_FINGERS
from scipy.optimize import minimize

from kdh_kb.io.taskfile import load_task, load_task_text
from kdh_kb.knowledge.planner import plan_grasp
from kdh_kb.planning import grasp_planning as gp


def problem(task, **settings):
    p = gp.PlanningProblem(task.grasp, task.force_area.vertices, task.planner.settings() | settings)
    p.map_forward()
    p.enumerate_applicable()
    return p


def test_two_fingers_closed_form():
    """Two fingers on the x axis, f_t = 0: with squeeze s (|f_z| of the grasp force) and r = mu/sqrt(1 + mu^2),
    vertex w = 0 has Psi(s) = min(r s, f_max - s), best r f_max/(1 + r); vertex w = 900 mN along x loads the
    fingers with -+450 mN, Psi(s) = min(r (s - 450), 550 - s), best 100 r/(1 + r).  At psi0 the most secure
    squeeze is the smallest s with r (s - f) = psi0: Omega = Omega_max - 2 (f + psi0/r)."""
    p = problem(load_task_text(TWO_FINGERS), rule1="exact")
    assert p.W_d[:, 0].tolist() == [900.0, 0.0]
    r = 0.5 / np.sqrt(1.25)
    s = p.searches[p.single_search("stability", 0.0)]
    np.testing.assert_allclose(s.value_k, [100 * r / (1 + r), 1000 * r / (1 + r)], rtol=1e-7)
    omega_max = 2 * np.hypot(500.0, 1000.0)
    s = p.searches[p.single_search("security", 20.0)]
    np.testing.assert_allclose(s.value_k, omega_max - 2 * (np.array([450.0, 0.0]) + 20.0 / r), rtol=1e-7)
    assert s.found.all() and not p.searches[p.single_search("security", 40.0)].found[0]   # 40 > 100 r/(1 + r)


def smooth_margins(grasp, f_p, lam):
    """Every margin of Psi at f_p + N lambda and of Rule 1 at N lambda, written out independently of the code
    (side as mu (-f_z) - |f_t| over sqrt(1 + mu^2)); PF contacts only."""
    out, rule1 = [], []
    for c, sl in zip(grasp.contacts, grasp.slices):
        for f, dest in ((f_p[sl] + grasp.N[sl] @ lam, out), (grasp.N[sl] @ lam, rule1)):
            side = (c.mu_t * -f[2] - np.sqrt(f[0] ** 2 + f[1] ** 2 + 1e-18)) / np.sqrt(1 + c.mu_t ** 2)
            dest += [side, -f[2], c.f_max - f[2], c.f_max + f[2]]
    return np.array(out), np.array(rule1)


def independent_best(grasp, f_p, kind, threshold, start):
    """The same convex problem by SLSQP on its epigraph form, from the enumeration's answer."""
    omega_max = sum(np.hypot(c.mu_t * c.f_max, c.f_max) for c in grasp.contacts)
    norms = lambda lam: sum(np.linalg.norm(grasp.N[sl] @ lam) for sl in grasp.slices)   # noqa: E731
    n = grasp.ndim
    if kind == "stability":
        cons = [{"type": "ineq", "fun": lambda x: smooth_margins(grasp, f_p, x[:n])[0] - x[n]},
                {"type": "ineq", "fun": lambda x: smooth_margins(grasp, f_p, x[:n])[1]},
                {"type": "ineq", "fun": lambda x: omega_max - threshold - norms(x[:n])}]
        x0 = np.r_[start, smooth_margins(grasp, f_p, start)[0].min()]
        res = minimize(lambda x: -x[n], x0, constraints=cons, method="SLSQP", options={"ftol": 1e-12, "maxiter": 500})
        return -res.fun
    cons = [{"type": "ineq", "fun": lambda x: smooth_margins(grasp, f_p, x)[0] - threshold},
            {"type": "ineq", "fun": lambda x: smooth_margins(grasp, f_p, x)[1]}]
    res = minimize(norms, start, constraints=cons, method="SLSQP", options={"ftol": 1e-12, "maxiter": 500})
    return omega_max - res.fun


@pytest.mark.parametrize("kind, threshold", [("stability", 0.0), ("stability", 6000.0), ("security", 400.0),
                                             ("security", 800.0)])
def test_never_worse_than_the_enumeration_and_equal_to_an_independent_optimum(kind, threshold):
    """The peg at every distinct vertex: the exact answer reaches at least the best enumerated candidate's Psi
    (or Omega), and the value an independent solver finds for the same problem (started from that candidate)."""
    task = load_task(PEG)
    exact, grid = problem(task, rule1="exact"), problem(task, grid=21)
    e = exact.searches[exact.single_search(kind, threshold)]
    g = grid.searches[grid.single_search(kind, threshold)]
    assert g.found.any() and np.all(e.found >= g.found)
    scale = max(c.f_max for c in task.grasp.contacts)
    for k in np.flatnonzero(g.found):
        assert e.value_k[k] >= g.value_k[k] - 1e-9 * scale
        best = independent_best(task.grasp, exact.F_p[k], kind, threshold, g.lam_k[k])
        assert e.value_k[k] == pytest.approx(best, rel=1e-6, abs=1e-6 * scale)


@pytest.mark.parametrize("name", ["peg_mixed_contacts", "four_finger_box", "bare_box_mixed"])
def test_never_worse_on_mixed_contacts(name):
    """P and SF contacts (torsion rows) and four fingers: per vertex never below the enumeration."""
    task = load_task(TASKS / f"{name}.yaml")
    exact, grid = problem(task, rule1="exact"), problem(task, grid=9, budget=10**6)
    scale = max(c.f_max for c in task.grasp.contacts)
    for kind, threshold in (("stability", 0.0), ("security", 0.5 * grid.best_single_stability())):
        e = exact.searches[exact.single_search(kind, threshold)]
        g = grid.searches[grid.single_search(kind, threshold)]
        assert np.all(e.found >= g.found)
        assert np.all(e.value_k[g.found] >= g.value_k[g.found] - 1e-9 * scale)
    assert exact.best_single_stability() >= grid.best_single_stability() - 1e-9 * scale


def test_exact_plan_holds_every_vertex_and_says_how_rule1_ran():
    task = load_task(PEG)
    res = plan_grasp(task.grasp, task.force_area.vertices, replace(task.planner, rule1="exact"))
    assert res.success and res.psi > 0 and res.n_candidates == 0
    assert gp.psi(task.grasp, res.F).min() == pytest.approx(res.psi, rel=1e-12)
    assert any("not enumerated (planner.rule1: exact)" in line for line in res.explanation)


def test_a_solver_that_stops_is_not_taken_for_no_grasp_force(monkeypatch):
    """Rule 2 may say "no applicable grasp force" only when the program is proved infeasible; a solver that
    stops for another reason is an error that names the search and the way out."""
    from kdh_kb.errors import KdhError
    from kdh_kb.optimization import socp

    p = problem(load_task_text(TWO_FINGERS), rule1="exact")
    assert not p.searches[p.single_search("security", 1e6)].found.any()           # proved infeasible
    monkeypatch.setattr(socp, "solve_socp", lambda *a, **k: ("MaxIterations", None, 0, 0.0, {}))
    with pytest.raises(KdhError, match="stability search, exact.*MaxIterations.*planner.rule1: nested"):
        p.single_search("stability", 0.0)


def test_the_plan_command_with_rule1_exact_keeps_the_contract(tmp_path, capsys):
    """From a task file: the setting is read, the document is the plan command's, and a misspelt value is
    refused with the file, line and key."""
    import json

    from conftest import contract_checker

    from kdh_kb.cli.main import main

    task = tmp_path / "peg_exact.yaml"
    task.write_text(PEG.read_text().replace("  eps0: 0.01", "  eps0: 0.01\n  rule1: exact"))
    assert main(["plan", str(task), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["success"] is True and doc["psi"] > 0
    assert contract_checker().check(doc, "plan") == []
    task.write_text(PEG.read_text().replace("  eps0: 0.01", "  eps0: 0.01\n  rule1: exakt"))
    assert main(["plan", str(task)]) == 2
    err = capsys.readouterr().err
    line = next(i for i, t in enumerate(task.read_text().splitlines(), 1) if "rule1: exakt" in t)
    assert f"peg_exact.yaml:{line}" in err and "exact" in err
