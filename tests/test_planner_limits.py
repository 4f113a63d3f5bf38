"""Limits the rule-based planner must honour: joint torques, a bisection that ends, a bounded rule run,
errors inside rules and helpers that stop the plan with a message."""
import dataclasses
import json
import re
from dataclasses import replace

import clips
import numpy as np
import pytest
from conftest import PEG, TASKS

from kdh_kb.cli.main import main
from kdh_kb.errors import KdhError, RuleEngineError
from kdh_kb.io.taskfile import load_task
from kdh_kb.knowledge.budget import RuleBudget
from kdh_kb.knowledge.helpers import PlannerHelpers
from kdh_kb.knowledge.planner import plan_grasp, plan_task
from kdh_kb.planning.joint_torques import joint_owners

WITH_HAND = ["peg_in_hole", "peg_in_hole_simulated", "peg_mixed_contacts", "four_finger_box"]


def scaled_limits(task, s):
    g = task.grasp
    g.tau_min[:], g.tau_max[:] = g.tau_min * s, g.tau_max * s


@pytest.mark.parametrize("name", WITH_HAND)
def test_tightened_torque_limits_fail_the_plan_naming_joint_and_vertex(name):
    task = load_task(TASKS / f"{name}.yaml")
    res = plan_task(task)
    assert res.success
    g = task.grasp
    ratio = np.max(np.where(res.tau >= 0, res.tau / g.tau_max, res.tau / g.tau_min))
    assert 0 < ratio < 1                                   # the bundled limits hold, and they are finite
    loose = load_task(TASKS / f"{name}.yaml")
    scaled_limits(loose, ratio * 1.001)                    # just above the largest torque: still holds
    assert plan_task(loose).success
    tight = load_task(TASKS / f"{name}.yaml")
    scaled_limits(tight, ratio * 0.999)                    # just below it: binds
    bad = plan_task(tight)
    assert not bad.success and bad.failed_rule == "joint-torque-limits"
    f = bad.failure
    j = next(k for k, (_, finger, jj) in enumerate(joint_owners(tight.grasp))
             if finger == f["finger"] and jj == f["joint"])
    tau = bad.tau[f["vertex"], j]                          # the named joint and vertex really break it
    bound = tight.grasp.tau_max[j] if f["limit"] == "tau_max" else tight.grasp.tau_min[j]
    assert tau == pytest.approx(f["tau"]) and bound == pytest.approx(f["bound"])
    assert (tau > bound) if f["limit"] == "tau_max" else (tau < bound)
    assert f"vertex {f['vertex']}" in bad.verdict and f"joint {f['joint']}" in bad.verdict


def task_copy(tmp_path, name, old, new):
    text = (TASKS / f"{name}.yaml").read_text()
    assert old in text
    path = tmp_path / f"{name}.yaml"
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize("name,old,new", [
    ("peg_in_hole", "tau_limit: 1.5e6", "tau_limit: 1.0e-12"),
    ("four_finger_box", "tau_min: -1.5e6, tau_max: 1.5e6", "tau_min: 0, tau_max: 0"),
])
def test_plan_command_fails_on_limits_it_breaks(tmp_path, capsys, name, old, new):
    path = task_copy(tmp_path, name, old, new)
    assert main(["plan", str(path), "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["success"] is False and doc["failed_rule"] == "joint-torque-limits"
    assert {"vertex", "finger", "joint", "tau", "limit", "bound"} <= set(doc["failure"])
    assert "breaks a joint torque limit" in doc["verdict"]


def test_a_grasp_without_hand_says_there_is_nothing_to_check():
    res = plan_task(load_task(TASKS / "bare_box_mixed.yaml"))
    assert res.success
    assert any("no finite joint torque limit, nothing to check" in line for line in res.explanation)


def test_eps0_below_the_float_spacing_ends_at_float_resolution():
    task = load_task(PEG)
    res = plan_task_with(task, eps0=1e-13)
    assert res.success and res.extra["stop"] == "float-resolution"
    lo, hi = res.final_interval
    assert hi - lo >= 1e-13 and (lo + hi) / 2 in (lo, hi)   # the midpoint is no float inside the interval
    assert any("float resolution" in line for line in res.explanation)
    np.testing.assert_allclose(res.lam, plan_task(task).lam)   # the same f_h,opt as with eps0 = 0.01


def test_bisection_stops_at_its_step_cap_with_a_note():
    res = plan_task_with(load_task(PEG), max_bisection_steps=3)
    assert res.success and res.bisection_steps == 3 and res.extra["stop"] == "step-cap"
    assert any("cap of 3 steps" in line for line in res.explanation)


@pytest.mark.parametrize("value", [float("nan"), float("inf"), 0.0, -1.0])
def test_eps0_must_be_finite_and_positive(value):
    with pytest.raises(KdhError, match="planner.eps0 must be a finite number > 0"):
        plan_task_with(load_task(PEG), eps0=value)


def plan_task_with(task, **settings):
    return plan_grasp(task.grasp, task.force_area.vertices, replace(task.planner, **settings))


def rule_task(tmp_path, rules):
    (tmp_path / "extra.clp").write_text(rules)
    text = PEG.read_text().replace("planner:", "rules: [extra.clp]\nplanner:", 1)
    path = tmp_path / "task.yaml"
    path.write_text(text)
    return path


LOOP_BETWEEN_FIRINGS = """
(deftemplate MAIN::tick (slot n))
(defrule MAIN::start (goal) => (assert (tick (n 0))))
(defrule MAIN::again ?t <- (tick (n ?n)) => (assert (tick (n (+ ?n 1)))))
"""
LOOP_IN_ONE_FIRING = "(defrule MAIN::spin (goal) => (while TRUE do (bind ?x 1)))\n"


def test_a_rule_that_keeps_asserting_is_stopped_by_the_fact_budget(tmp_path):
    task = load_task(rule_task(tmp_path, LOOP_BETWEEN_FIRINGS))
    with pytest.raises(RuleEngineError, match=r"stopped after \d+ rule firings, \d+ facts .*budget"):
        plan_task(task, allow_rules=True, budget=RuleBudget(seconds=60, facts=20_000))


def test_a_rule_that_loops_inside_one_firing_is_stopped_by_the_time_budget(tmp_path):
    task = load_task(rule_task(tmp_path, LOOP_IN_ONE_FIRING))
    with pytest.raises(RuleEngineError, match="longer than its time budget of 2 s"):
        plan_task(task, allow_rules=True, budget=RuleBudget(seconds=2))


def test_exit_in_a_rule_is_an_error_not_an_empty_success(tmp_path, capsys):
    path = rule_task(tmp_path, "(defrule MAIN::leave (goal) => (exit 0))\n")
    assert main(["plan", str(path), "--json", "--allow-rules"]) == 2
    out = capsys.readouterr()
    assert out.out == "" and "ended without an answer" in out.err and "(exit)" in out.err


def test_division_by_zero_in_a_rule_is_detected(tmp_path, capsys):
    path = rule_task(tmp_path, "(defrule MAIN::divide (goal) => (bind ?x (/ 1 0)))\n")
    assert main(["plan", str(path), "--json", "--allow-rules"]) == 2
    err = capsys.readouterr().err
    assert "divide by zero" in err and "divide" in err and len(err.strip().splitlines()) == 1


def test_a_helper_returning_a_symbol_outside_allowed_symbols_is_an_error(monkeypatch):
    def maybe(self, sid, k):
        return [clips.Symbol("maybe"), 0.0]                 # compensation status allows found | none
    monkeypatch.setattr(PlannerHelpers, "compensation", maybe)
    task = load_task(PEG)
    with pytest.raises(RuleEngineError, match="maybe.*does not match the allowed values"):
        plan_task(task)


def test_what_rules_print_stays_out_of_the_json(tmp_path, capsys):
    path = rule_task(tmp_path, '(defrule MAIN::chatty (goal) => (printout t "hello" crlf))\n')
    assert main(["plan", str(path), "--json", "--allow-rules"]) == 0
    json.loads(capsys.readouterr().out)


def test_the_equilibrium_verdict_is_a_rule(tmp_path):
    # two contacts on one line cannot balance a moment about that line: the FORWARD rule says so
    text = """
task: unbalanced
units: {length: mm, force: mN, moment: mN*mm, angle: deg}
object: {shape: sphere, radius: 20, position: [0, 0, 0]}
contacts:
  - {model: PF, point: [20, 0, 0], mu_t: 0.5, f_max: 1000}
  - {model: PF, point: [-20, 0, 0], mu_t: 0.5, f_max: 1000}
force_area:
  vertices:
    - [0, 0, 0, 0, 0, 0]
    - [0, 0, 0, 100, 0, 0]
"""
    path = tmp_path / "t.yaml"
    path.write_text(text)
    trace = tmp_path / "trace.txt"
    res = plan_task(load_task(path), trace=str(trace))
    assert not res.success and res.failed_rule == "equilibrium" and res.failure["vertex"] == 1
    fired = re.findall(r"^FIRE\s+\d+\s+(\S+):", trace.read_text(), re.MULTILINE)
    assert "equilibrium-fails" in fired


def test_explain_on_the_peg_fits_one_screen_and_keeps_every_decision(capsys):
    assert main(["plan", str(PEG), "--explain"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) <= 40
    text = "\n".join(out)
    res = plan_task(load_task(PEG), explain=True)
    security = [s for s in res.extra["searches"] if s["kind"] == "security"]
    # every bisection step is accounted for: the merged lines' step ranges and outcomes cover them all
    runs = re.findall(r"bisection steps (\d+)-(\d+): .*?, (accepted|rejected) (\d+) times", text)
    covered = [(i, outcome) for a, b, outcome, n in runs for i in range(int(a), int(b) + 1)]
    single = len(re.findall(r"^  - Rule 5 search, Rule 3 range force: ", text, re.M))
    assert len(covered) + single == len(security) == res.bisection_steps
    assert [o == "accepted" for _, o in covered] == [s["accepted"] for s in security][:len(covered)]
    for decision in ("Rule 1 (applicable grasp forces)", "Rule 4 search", "Stability interval", "Interval search:",
                     "Mapping backward", "Joint torques", "Verdict:"):
        assert decision in text
    assert "Rule 3:" not in text                      # searches are labelled by their rule
    # vertices by position in force_area.vertices, the distinct index in brackets
    assert re.search(r"vertex 8 \[2\] \(8 entries\)", text)


def test_plan_document_marks_each_search_accepted_or_rejected(capsys):
    assert main(["plan", str(PEG), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    panels = {s["name"]: s for s in doc["searches"]}
    assert panels["stability"]["accepted"] and panels["stability"]["optimum"]
    assert not panels["security"]["accepted"] and not panels["security"]["optimum"]
    assert panels["security"]["psi"] < panels["security"]["threshold"]     # rejected: Psi below psi0
    log = doc["search_log"]
    assert len(log) == 1 + doc["bisection_steps"] and log[0]["rule"] == "rule-4-most-stable-grasp-force"
    assert all(s["accepted"] == (s["psi"] > s["needed"]) for s in log)
    assert doc["interval_stop"] == "accuracy"


@pytest.mark.parametrize("key,value", [("refine", 10**9), ("max_bisection_steps", 0), ("grid", 1), ("refine", 1.5)])
def test_every_search_loop_has_a_bounded_count(key, value):
    with pytest.raises(KdhError, match=f"planner.{key} must be an integer in"):
        plan_task_with(load_task(PEG), **{key: value})


def test_explain_merges_only_alike_steps_when_outcomes_alternate():
    res = plan_task_with_explain(load_task(PEG), security_success="positive")
    security = [s for s in res.extra["searches"] if s["kind"] == "security"]
    assert {s["accepted"] for s in security} == {True, False}
    text = "\n".join(res.explanation)
    runs = re.findall(r"bisection steps (\d+)-(\d+): .*?, (accepted|rejected) (\d+) times", text)
    singles = len(re.findall(r"^Rule 5 search, Rule 3 range force: ", text, re.M))
    outcomes = {i: o == "accepted" for a, b, o, n in runs for i in range(int(a), int(b) + 1)}
    assert all(int(n) == int(b) - int(a) + 1 for a, b, _, n in runs)
    assert len(outcomes) + singles == len(security)
    assert all(security[i - 1]["accepted"] == ok for i, ok in outcomes.items())


def plan_task_with_explain(task, **settings):
    return plan_grasp(task.grasp, task.force_area.vertices, replace(task.planner, **settings), explain=True)


def test_plan_command_with_eps0_below_float_spacing_ends(tmp_path, capsys):
    # a task file cannot ask for it (the loader's floor: eps0 >= 1e-9 x the smallest f_max) ...
    path = task_copy(tmp_path, "peg_in_hole", "eps0: 0.01 ", "eps0: 1.0e-13 ")
    assert main(["plan", str(path), "--json"]) == 2
    assert "at 'planner.eps0': eps0 = 1e-13 is below 1e-09 x the smallest f_max" in capsys.readouterr().err
    # ... and a task built in code that does ends at float resolution, said in its document
    from kdh_kb.documents.contract import jsonable
    from kdh_kb.documents.plan import plan_document
    task = load_task(PEG)
    task.planner = dataclasses.replace(task.planner, eps0=1e-13)
    doc = jsonable(plan_document(task))
    assert doc["interval_stop"] == "float-resolution" and doc["bisection_steps"] < 200
    np.testing.assert_allclose(doc["lambda"], [4606.088913, 4798.009285, 4761.648219], rtol=1e-9)


@pytest.mark.parametrize("name", WITH_HAND)
def test_tightened_torque_limits_fail_optimize_naming_a_torque_row(name):
    """The optimizer honours the same limits: with every limit a thousandth of what the grasp needs, no lambda
    holds and the verdict names a joint-torque row."""
    from kdh_kb.optimization.optimize import optimize

    task = load_task(TASKS / f"{name}.yaml")
    W = task.force_area.vertices
    assert optimize(task.grasp, W, units=task.units.as_dict()).success
    scaled_limits(task, 1e-3)
    r = optimize(task.grasp, W, units=task.units.as_dict())
    assert not r.success and r.status == "infeasible"
    assert re.search(r"joint \d+ tau_m(in|ax)", r.message)


def test_tightened_torque_limits_fail_simulate():
    """A motion whose torques pass the limits somewhere is not a success."""
    from kdh_kb.documents.simulate import simulate_document

    task = load_task(PEG)
    assert simulate_document(task)["success"]
    scaled_limits(task, 0.3)
    doc = simulate_document(task)
    assert not doc["success"]
    assert {e["kind"] for e in doc["events"]} & {"no_forces", "torque_limit"}, doc["reason"]
