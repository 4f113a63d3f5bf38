"""User-facing defects found in review: each test provokes one and checks the message."""
import pytest

from kdh_kb.errors import TaskError
from kdh_kb.faces.cli import main
from kdh_kb.faces.taskfile import load_task_text
from conftest import PEG

PEG_TEXT = PEG.read_text()


def load_fails(text):
    with pytest.raises(TaskError) as err:
        load_task_text(text, "bad.yaml")
    return str(err.value)


def test_unknown_builtin_hand_is_named_not_reported_as_unknown_keys():
    # the schema's hand is one of: none, {builtin, tau_limit}, {name, fingers}; a typo in the builtin's
    # name used to be explained by the inline-hand branch ("'builtin', 'tau_limit' were unexpected")
    msg = load_fails(PEG_TEXT.replace("builtin: kdh", "builtin: kdx"))
    assert "bad.yaml:23" in msg and "'kdx' is not one of ['kdh']" in msg, msg
    assert "unexpected" not in msg, msg


def test_typo_in_builtin_hand_key_names_the_key():
    msg = load_fails(PEG_TEXT.replace("tau_limit: 1.5e6", "tau_limt: 1.5e6"))
    assert "unknown key(s) ['tau_limt']" in msg and "'tau_limit'" in msg, msg


def test_compare_offers_allow_rules_that_its_refusal_names(capsys):
    # the planner row refuses a task's rule files and says "--allow-rules": compare must accept that flag
    task = str(PEG.parent / "peg_extra_rule.yaml")
    assert main(["compare", task]) == 0
    out = capsys.readouterr().out
    planner_row = next(l for l in out.splitlines() if l.startswith("planner (section 5)"))
    assert "failed" in planner_row and "--allow-rules" in planner_row, out
    assert main(["compare", task, "--allow-rules"]) == 0
    out = capsys.readouterr().out
    planner_row = next(l for l in out.splitlines() if l.startswith("planner (section 5)"))
    assert planner_row.split()[3] == "yes", out


def test_plot_offers_allow_rules_that_its_skipped_plan_names(capsys, tmp_path):
    task = str(PEG.parent / "peg_extra_rule.yaml")
    assert main(["plot", task, "--out", str(tmp_path / "no"), "--only", "plan"]) == 0
    err = capsys.readouterr().err
    assert "plan: skipped" in err and "--allow-rules" in err, err
    assert not (tmp_path / "no" / "peg_extra_rule_plan_cones.png").exists()
    assert main(["plot", task, "--out", str(tmp_path / "yes"), "--only", "plan", "--allow-rules"]) == 0
    assert "skipped" not in capsys.readouterr().err
    assert (tmp_path / "yes" / "peg_extra_rule_plan_cones.png").stat().st_size > 0
