"""The knowledge base and its bridge: structure of rules/*.clp, trace, open knowledge base, engine errors."""
import re

import numpy as np
import pytest
from conftest import PEG, TASKS

from kdh_kb.cli.main import main
from kdh_kb.errors import BudgetError, RuleEngineError, TaskError
from kdh_kb.io.taskfile import load_task
from kdh_kb.knowledge import engine as eng
from kdh_kb.knowledge.planner import plan_grasp, plan_task
from kdh_kb.knowledge.planner_section import PlannerSection
from kdh_kb.planning import grasp_planning as gp

EXTRA = TASKS / "peg_extra_rule.yaml"


def kb_text():
    return "\n".join(p.read_text() for p in eng.builtin_rule_files())


def test_knowledge_base_names_rules_1_to_5_and_uses_no_salience():
    text = kb_text()
    rules = re.findall(r"\(defrule\s+(\S+)", text)
    for n in range(1, 6):
        assert any(f"::rule-{n}-" in r for r in rules), n
    assert "MAIN::general-rule-grasp-parameter-optimisation" in rules
    assert "(declare" not in text          # no salience declarations
    modules = set(re.findall(r"\(defmodule\s+(\S+)", text))
    assert modules == {"MAIN", "FORWARD", "APPLICABLE", "STABILITY", "COMPENSATION", "RANGE", "INTERVAL", "BACKWARD",
                       "REPORT"}
    assert "allowed-symbols" in text


def test_trace_file_holds_firings_and_fact_changes(tmp_path):
    trace = tmp_path / "trace.txt"
    assert main(["plan", str(PEG), "--trace", str(trace)]) == 0
    text = trace.read_text()
    fired = re.findall(r"^FIRE\s+\d+\s+(\S+):", text, re.M)
    for rule in ("general-rule-grasp-parameter-optimisation", "map-forward-into-contact-space",
                 "rule-1-applicable-grasp-forces", "rule-4-most-stable-grasp-force",
                 "rule-2-single-compensating-grasp-force", "rule-3-range-compensating-grasp-force",
                 "rule-3-stable-at-every-vertex", "rule-3-secure-as-printed", "rule-5-most-secure-grasp-force",
                 "equilibrium-of-every-manipulation-force", "joint-torque-limits",
                 "interval-converged", "map-backward-into-object-space", "report-optimal-internal-force"):
        assert rule in fired, rule
    # the numbers of the trace agree with the plan
    res = plan_task(load_task(PEG))
    assert len(fired) == res.rules_fired
    assert re.search(r"==> f-\d+\s+\(verdict \(status success\)", text)
    assert re.search(r"==> f-\d+\s+\(candidates \(count %d\)" % res.n_candidates, text)
    assert text.count("(compensation (search 1)") == 8     # Rule 2 once per distinct vertex


def test_task_rules_are_refused_without_allow_rules(capsys):
    task = load_task(EXTRA)
    with pytest.raises(TaskError) as exc:
        plan_task(task)
    msg = str(exc.value)
    assert str(EXTRA) in msg and "'rules'" in msg and "--allow-rules" in msg and "system commands" in msg
    assert exc.value.line == task.lines[("rules",)]
    assert main(["plan", str(EXTRA)]) == 2
    assert "--allow-rules" in capsys.readouterr().err


def test_task_rules_are_loaded_with_allow_rules():
    res = plan_task(load_task(EXTRA), allow_rules=True)
    assert res.success
    assert any("Task rule (peg_extra_rule.clp): the planned grip keeps Psi" in line for line in res.explanation)


def test_a_task_rule_can_fail_the_plan(tmp_path):
    clp = tmp_path / "strict.clp"
    clp.write_text((TASKS / "peg_extra_rule.clp").read_text().replace("= 500.0)", "= 5000.0)"))
    task = load_task(PEG)
    res = plan_grasp(task.grasp, task.force_area.vertices, task.planner, extra_rules=[clp])
    assert not res.success and res.failed_rule == "task-minimum-stability-reserve"
    assert "Psi = " in res.verdict and "< 5000.0 mN at vertex" in res.verdict


def test_missing_rule_file_names_the_key(tmp_path):
    t = tmp_path / "t.yaml"
    t.write_text(EXTRA.read_text().replace("peg_extra_rule.clp", "nowhere.clp"))
    with pytest.raises(TaskError, match=r"rules\[0\].*rule file nowhere.clp not found"):
        plan_task(load_task(t), allow_rules=True)


def test_a_rule_file_that_does_not_parse_is_named(tmp_path):
    clp = tmp_path / "broken.clp"
    clp.write_text("(defrule REPORT::oops (verdict) => (assert (x)\n")
    task = load_task(PEG)
    with pytest.raises(RuleEngineError, match=r"broken.clp does not load"):
        plan_grasp(task.grasp, task.force_area.vertices, task.planner, extra_rules=[clp])


def test_a_python_error_in_a_helper_is_a_rule_engine_error(tmp_path):
    clp = tmp_path / "bad_call.clp"   # asks for a search that does not exist
    clp.write_text("(defrule FORWARD::ask-for-nothing (manipulation-force) => (py-compensation 999 0))\n")
    task = load_task(PEG)
    with pytest.raises(RuleEngineError) as exc:
        plan_grasp(task.grasp, task.force_area.vertices, task.planner, extra_rules=[clp])
    msg = str(exc.value)
    assert "helper py-compensation raised KeyError: 999" in msg
    assert "ask-for-nothing" in msg


def test_a_helper_that_raises_stops_the_plan(monkeypatch):
    def boom(self, kind, threshold):
        raise ZeroDivisionError("deliberately")
    monkeypatch.setattr(gp.PlanningProblem, "single_search", boom)
    task = load_task(PEG)
    with pytest.raises(RuleEngineError, match=r"helper py-single-search raised ZeroDivisionError: deliberately"):
        plan_task(task)


def test_a_kdh_error_in_a_helper_keeps_its_own_message():
    task = load_task(TASKS / "four_finger_box.yaml")
    with pytest.raises(BudgetError, match=r"9\^6 = 5.31e\+05 candidates, more than the budget of 1000"):
        plan_grasp(task.grasp, task.force_area.vertices, PlannerSection(grid=9, budget=1000, rule1="grid"))
    with pytest.raises(BudgetError, match=r"admissible values of \(lambda_1..lambda_\d\) .* budget of 1000"):
        plan_grasp(task.grasp, task.force_area.vertices, PlannerSection(grid=9, budget=1000))


def test_each_plan_gets_a_fresh_environment():
    task = load_task(PEG)
    a = plan_task(task)
    b = plan_task(task)
    assert a.rules_fired == b.rules_fired
    np.testing.assert_array_equal(a.lam, b.lam)
