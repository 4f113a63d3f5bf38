"""The CLIPS-driven planner end to end: physics of every returned force, the same answer as a plain-Python
driver of the same helpers, the failing task explained, the paper's two readings, the command."""
import json
from dataclasses import replace

import numpy as np
import pytest
from conftest import PEG, ROOT, TASKS, TWO_FINGERS

from kdh_kb.cli.main import main
from kdh_kb.io.taskfile import load_task, load_task_text
from kdh_kb.knowledge.planner import plan_grasp, plan_task
from kdh_kb.models.contact import cone_margins
from kdh_kb.planning import grasp_planning as gp

CHECK = ROOT.parent / "shared" / "contract" / "check_contract.py"
HOLDABLE = [PEG, TASKS / "peg_mixed_contacts.yaml", TASKS / "four_finger_box.yaml"]

def range_success(p, sid):
    """Rule 3 with the default readings (mean range force, printed success test), written out in Python."""
    s = p.searches[sid]
    s.success = bool(p.range_force(sid, "mean") and s.psi > (0.0 if s.kind == "stability" else s.threshold))
    return s.success


def plain_driver(grasp, W, settings):
    """Section 5 written out in Python on the same helpers: the reference for the CLIPS control."""
    p = gp.PlanningProblem(grasp, W, settings)
    p.map_forward()
    p.enumerate_applicable()
    first = p.single_search("stability", float(p.settings["omega0"]))
    ok = range_success(p, first)
    if not ok and not p.searches[first].found.all():
        return p, 0, (0.0, 0.0), (0.0, 0.0)
    if not ok and not p.settings["interval_when_unstable"]:
        return p, 0, (0.0, 0.0), (0.0, 0.0)
    best = first if ok else 0
    lo, hi = 0.0, (p.searches[first].psi if ok else p.best_single_stability())
    start = (lo, hi)
    while hi - lo >= p.settings["eps0"]:
        psi0 = (lo + hi) / 2.0
        s = p.single_search("security", psi0)
        if range_success(p, s):
            hi, best = psi0, s
        else:
            lo = psi0
    return p, best, start, (lo, hi)


def check_physics(grasp, W, res):
    """G f + w_ext = 0 and every contact force inside its exact cone with margin >= psi, at every vertex."""
    F = res.F
    assert F.shape == (len(W), grasp.m)
    np.testing.assert_allclose(F @ grasp.G.T + W, 0.0, atol=1e-6 * max(1.0, np.abs(W).max()))
    for c, sl in zip(grasp.contacts, grasp.slices):
        M = cone_margins(c.model, F[:, sl], c.mu_t, c.mu_n, c.f_max)
        for key in ("push", "side", "limit"):
            assert np.all(M[key] >= res.psi - 1e-6), (c.name, key)
        if c.model == "SF":   # Psi's torsion distance is the margin / sqrt(1 + mu_n^2)
            assert np.all(M["torsion"] / np.sqrt(1 + c.mu_n**2) >= res.psi - 1e-6)
    assert res.psi > 0
    np.testing.assert_allclose(res.tau, F @ grasp.D.T)
    np.testing.assert_allclose(grasp.N @ res.lam, res.f_h, atol=1e-6)


@pytest.fixture(scope="module")
def plans():
    return {p.name: (load_task(p), plan_task(load_task(p))) for p in HOLDABLE}


@pytest.mark.parametrize("path", HOLDABLE, ids=lambda p: p.stem)
def test_every_returned_force_is_in_equilibrium_and_inside_its_cone(plans, path):
    task, res = plans[path.name]
    assert res.success, res.verdict
    check_physics(task.grasp, task.force_area.vertices, res)
    assert not np.isnan(res.F).any() and not np.isnan(res.lam).any()


@pytest.mark.parametrize("path", HOLDABLE, ids=lambda p: p.stem)
def test_clips_control_gives_the_plain_python_answer(plans, path):
    task, res = plans[path.name]
    p, best, start, end = plain_driver(task.grasp, task.force_area.vertices, task.planner.settings())
    f_h = task.grasp.N @ p.searches[best].lam
    np.testing.assert_allclose(res.f_h, f_h, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(res.stability_interval, start, rtol=1e-12)
    np.testing.assert_allclose(res.final_interval, end, rtol=1e-12)
    assert res.bisection_steps == sum(1 for s in p.searches.values() if s.kind == "security")


def test_peg_numbers_and_explanation(plans):
    task, res = plans[PEG.name]
    assert res.stability_interval[0] == 0.0 and res.stability_interval[1] == pytest.approx(res.psi, rel=1e-9)
    assert res.final_interval[1] - res.final_interval[0] < task.planner.eps0
    text = "\n".join(res.explanation)
    for phrase in ("Rule 1", "Rule 3", "Stability interval", "Interval search", "Mapping backward", "Success"):
        assert phrase in text
    # the lambda in the explanation is the one returned
    assert ", ".join(f"{v:.4g}" for v in res.lam) in text
    assert res.rules_fired > 50 and 0 < res.time_engine < res.time_total


def test_failing_task_is_explained_precisely():
    task = load_task(TASKS / "peg_slippery.yaml")
    res = plan_task(task)
    assert not res.success
    assert res.failed_rule == "rule-2-single-compensating-grasp-force"
    f = res.failure
    assert f["vertex"] == 0 and f["wrench"][4] == -33000 and f["contact"] in ("c2", "c3")
    assert f["constraint"] == "side" and f["margin"] < 0
    msg = res.explanation[-1]
    assert "FAILED in rule-2-single-compensating-grasp-force" in msg
    assert "vertex 0 (wrench (fx=0, fy=0, fz=0, mx=0, my=-33000, mz=0)" in msg
    assert f"contact {f['contact']}, side surface of the friction cone" in msg
    # the claim holds: at that vertex no applicable grasp force has Psi > 0 (brute force, finer grid)
    g = task.grasp
    Lam, _ = gp.applicable_grasp_forces(g, grid=61, budget=10**6)
    w = task.force_area.vertices[0]
    assert gp.psi(g, g.manipulation_force(w) + Lam @ g.N.T).max() == 0.0
    # and physically: my needs 1524 mN of axial friction at fingers 2 and 3, mu_t f_max = 1000 mN
    f_p = g.manipulation_force(w)
    assert abs(f_p[g.slices[1]][1]) == pytest.approx(33000 / (2 * 12.5 * np.cos(np.pi / 6)), rel=1e-9)


def test_section_7_reading_runs_the_interval_search_after_a_failed_stability_search():
    task = load_task_text(TWO_FINGERS)
    g, W = task.grasp, task.force_area.vertices
    res = plan_task(task)
    p, best, start, end = plain_driver(g, W, task.planner.settings())
    assert not p.searches[1].success                    # the mean of the most stable forces fails
    assert res.bisection_steps > 0                       # ... and the interval search still runs
    # its upper bound: min over vertices of the best single-vertex stability, computed one by one
    Lam = p.Lam
    bound = min(max(gp.psi(g, g.manipulation_force(w) + g.N @ lam) for lam in Lam) for w in W)
    assert res.stability_interval[1] == pytest.approx(bound)
    np.testing.assert_allclose(res.final_interval, end)
    assert res.success == (best > 0)
    # a common grasp force exists although the paper's mean-of-answers does not find it (docs/planner.md)
    common = np.min([gp.psi(g, g.manipulation_force(w) + Lam @ g.N.T) for w in W], axis=0)
    assert common.max() > 0 and not res.success
    squeeze = -735.0 * np.sign(g.N[2, 0])          # SVD sign is arbitrary: push at contact 1 (f_z < 0)
    assert gp.psi(g, g.contact_force(W, np.array([squeeze]))).min() > 0
    # section 5 reading: no interval search, the failure is Rule 4's
    res5 = plan_grasp(g, W, replace(task.planner, interval_when_unstable=False))
    assert not res5.success and res5.failed_rule == "rule-4-most-stable-grasp-force"
    assert res5.bisection_steps == 0
    assert "vertex 0 (wrench (fx=900" in res5.explanation[-1]


def test_refine_only_improves_the_per_vertex_answers():
    task = load_task(PEG)
    g, W = task.grasp, task.force_area.vertices
    a = gp.PlanningProblem(g, W, {"grid": 11})
    b = gp.PlanningProblem(g, W, {"grid": 11, "refine": 3})
    for p in (a, b):
        p.map_forward()
        p.enumerate_applicable()
    sa, sb = a.searches[a.single_search("stability", 0.0)], b.searches[b.single_search("stability", 0.0)]
    assert np.all(sb.value_k >= sa.value_k - 1e-9)
    assert np.any(sb.value_k > sa.value_k + 1.0)
    # the refined answers are still applicable and their reported Psi is true
    assert gp.applicable_mask(g, sb.lam_k, tol=1e-6).all()
    for k in range(len(b.W_d)):
        assert gp.psi(g, b.F_p[k] + g.N @ sb.lam_k[k]) == pytest.approx(sb.value_k[k])


def test_plan_command_json_keeps_the_contract(capsys, tmp_path):
    assert main(["plan", str(PEG), "--json"]) == 0
    text = capsys.readouterr().out
    assert "NaN" not in text and "Infinity" not in text
    doc = json.loads(text)
    for key in ("method", "success", "lambda", "f_h", "stability_interval", "psi", "omega", "contact_forces",
                "joint_torques", "explanation"):
        assert key in doc
    assert doc["method"] == "rules" and doc["success"] is True
    assert len(doc["contact_forces"]) == 64 and all(len(fk) == 3 for fk in doc["contact_forces"])
    assert np.asarray(doc["joint_torques"]).shape == (64, 9)
    assert doc["equilibrium_residual"] < 1e-6
    task = load_task(PEG)
    F = np.array([np.concatenate(fk) for fk in doc["contact_forces"]])
    assert gp.psi(task.grasp, F).min() == pytest.approx(doc["psi"])
    if CHECK.exists():
        import subprocess
        import sys
        f = tmp_path / "plan.json"
        f.write_text(text)
        r = subprocess.run([sys.executable, str(CHECK), "--command", "plan", str(f)], capture_output=True, text=True)
        assert r.returncode == 0, r.stdout


def test_plan_command_failure_exit_code_and_explain(capsys):
    assert main(["plan", str(TASKS / "peg_slippery.yaml"), "--explain"]) == 1
    out = capsys.readouterr().out
    assert "FAILED (rule-2-single-compensating-grasp-force)" in out
    assert "Rule 2 failed" in out and "side surface of the friction cone" in out


def test_plan_command_bad_input_exit_2(capsys, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(PEG.read_text().replace("  eps0: 0.01", "  eps0: 0.01\n  grid: 1"))
    assert main(["plan", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "planner.grid" in err and str(bad) in err


def test_a_contact_without_f_max_is_refused_with_file_line_and_key(tmp_path, capsys):
    from kdh_kb.cli.main import main

    text = (ROOT / "tasks" / "peg_in_hole.yaml").read_text()
    bad = tmp_path / "no_fmax.yaml"
    bad.write_text(text.replace("u: [210, 0], mu_t: 0.3, f_max: 10000}", "u: [210, 0], mu_t: 0.3}"))
    assert main(["plan", str(bad)]) == 2
    err = capsys.readouterr().err
    line = next(i for i, l in enumerate(bad.read_text().splitlines(), 1) if "u: [210, 0]" in l)
    assert f"no_fmax.yaml:{line}: at 'contacts[1]': contact c2: the rule-based planner needs a finite f_max" in err
