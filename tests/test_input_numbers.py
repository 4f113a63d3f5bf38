"""Finite numbers only, in every numeric field of task files, sweep specs and options; stated work limits."""
import math
import os
import re

import pytest
import yaml
from conftest import PEG, TASKS

from kdh_kb.batch.jobs import load_jobs
from kdh_kb.cli.main import main
from kdh_kb.errors import TaskError
from kdh_kb.io import limits
from kdh_kb.io.sweep import load_sweep_text
from kdh_kb.io.taskfile import key_path_str, load_task, load_task_text, load_yaml_with_lines

BAD_NUMBERS = [float("nan"), float("inf"), float("-inf"), 10**400, -(10**30), 1e101, 1e-101]
TASK_FILES = ["peg_in_hole.yaml", "four_finger_box.yaml", "peg_mixed_contacts.yaml", "bare_box_mixed.yaml"]


def leaves(x, path=()):
    """Every (key path, scalar) of loaded data."""
    if isinstance(x, dict):
        for k, v in x.items():
            yield from leaves(v, path + (k,))
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from leaves(v, path + (i,))
    else:
        yield path, x


def numeric_leaves(x):
    """Every (key path, number) of loaded data (booleans are not numbers)."""
    return [(p, v) for p, v in leaves(x) if isinstance(v, (int, float)) and not isinstance(v, bool)]


def replaced(data, path, value):
    import copy
    out = copy.deepcopy(data)
    node = out
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value
    return out


@pytest.mark.parametrize("name", TASK_FILES)
def test_every_numeric_field_refuses_non_finite_and_overflowing_numbers(name):
    data, _ = load_yaml_with_lines((TASKS / name).read_text())
    leaves = list(numeric_leaves(data))
    assert len(leaves) > 20
    for i, (path, _) in enumerate(leaves):
        bad = BAD_NUMBERS[i % len(BAD_NUMBERS)]
        text = yaml.safe_dump(replaced(data, path, bad), sort_keys=False)
        with pytest.raises(TaskError) as err:
            load_task_text(text, "bad.yaml")
        assert err.value.key_path == key_path_str(path), (path, bad, str(err.value))
        assert err.value.line is not None


@pytest.mark.parametrize("literal, needle", [(".nan", "not a finite number"), (".inf", "not a finite number"),
                                             ("-.inf", "not a finite number"), ("1e400", "not a finite number"),
                                             ("9" * 400, "400-digit integer"), ("1e200", "out of range")])
def test_the_message_names_file_line_and_key(tmp_path, capsys, literal, needle):
    text = PEG.read_text().replace("tau_limit: 1.5e6", f"tau_limit: {literal}")
    p = tmp_path / "t.yaml"
    p.write_text(text)
    line = next(i for i, s in enumerate(text.splitlines(), 1) if "tau_limit" in s)
    for command in ("validate", "grasp", "plan", "optimize"):
        assert main([command, str(p)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and f"{p}:{line}: at 'hand.tau_limit': " in err and needle in err, err


def test_text_with_nul_or_lone_surrogate_is_refused():
    for s in ('"a\\0b"', '"a\\ud800"'):
        with pytest.raises(TaskError, match="NUL character or a lone surrogate") as err:
            load_task_text(PEG.read_text().replace("task: peg_in_hole", f"task: {s}"), "t.yaml")
        assert err.value.key_path == "task"


SWEEP = """\
sweep: s
base: {base}
kind: optimize
{extra}
parameters:
  - key: contacts[*].mu_t
    {axis}
"""


def sweep_text(axis="values: [0.3]", extra=""):
    return SWEEP.format(base=PEG, axis=axis, extra=extra)


@pytest.mark.parametrize("axis, extra, key", [
    ("values: [0.3, .nan]", "", "parameters[0].values[1]"),
    ("linspace: [0.1, .inf, 3]", "", "parameters[0].linspace[1]"),
    ("uniform: [0.1, .nan]", "sample: random\nsamples: 3", "parameters[0].uniform[1]"),
    ("values: [0.3]", "timeout: .inf", "timeout"),
    ("values: [0.3]", "options: {solver: lp, tol: .nan}", "options.tol"),
    ("values: [0.3]", "seed: 1e400", "seed"),
])
def test_sweep_specs_refuse_non_finite_numbers_with_their_key(axis, extra, key):
    with pytest.raises(TaskError) as err:
        load_sweep_text(sweep_text(axis, extra), "s.yaml")
    assert err.value.key_path == key and err.value.line is not None, str(err.value)


def test_sweep_options_counts_are_checked_and_workers_capped():
    spec = load_sweep_text(sweep_text(extra="options: {solver: parallel-hooke-jeeves, workers: 300}"), "s.yaml")
    assert spec.options["workers"] == min(300, os.cpu_count() or 1)
    for bad in ("starts: 1000000000", "seed: -1", "starts: 2.5", "max_iter: 0"):
        with pytest.raises(TaskError) as err:
            load_sweep_text(sweep_text(extra=f"options: {{solver: parallel-hooke-jeeves, {bad}}}"), "s.yaml")
        assert err.value.key_path == "options." + bad.split(":")[0] and err.value.line == 4, str(err.value)


@pytest.mark.parametrize("options, key, needle", [
    ("{sovler: socp}", "options", "unknown key(s) ['sovler']"),
    ("{solver: nosuch}", "options.solver", "'nosuch' is not one of"),
    ("{solver: lp, mode: sideways}", "options.mode", "'sideways' is not one of"),
])
def test_optimize_options_of_a_sweep_are_checked_up_front(options, key, needle):
    with pytest.raises(TaskError, match=re.escape(needle)) as err:
        load_sweep_text(sweep_text(extra=f"options: {options}"), "s.yaml")
    assert err.value.key_path == key and err.value.line == 4


def test_sweep_seed_and_timeout_ranges():
    with pytest.raises(TaskError, match="minimum"):
        load_sweep_text(sweep_text(extra="seed: -1"), "s.yaml")
    with pytest.raises(TaskError, match="maximum"):
        load_sweep_text(sweep_text(extra="timeout: 1.0e+30"), "s.yaml")


# ------------------------------------------------------------------------------------------------
# sizes refused before any work, with the size
def test_a_huge_grid_is_refused_before_expansion_with_its_size():
    text = sweep_text(axis="linspace: [0.1, 0.5, 1000]\n  - key: contacts[*].f_max\n    linspace: [1, 2, 1000]")
    with pytest.raises(TaskError, match=r"expands to 1000000 jobs \(1 x 1000 x 1000") as err:
        load_sweep_text(text, "s.yaml")
    assert err.value.line is not None
    with pytest.raises(TaskError, match="expands to 1000000000 jobs"):
        load_sweep_text(sweep_text(axis="uniform: [0.1, 0.5]", extra="sample: random\nsamples: 1000000000"), "s.yaml")


def test_a_non_finite_number_in_a_sweeps_base_task_is_refused_at_its_line(tmp_path):
    """The base task is read as any task file is: its NaN is named with the base's file, line and key."""
    base = tmp_path / "base.yaml"
    base.write_text(PEG.read_text().replace("mu_t: 0.3", "mu_t: .nan", 1))
    spec = tmp_path / "s.yaml"
    spec.write_text(SWEEP.format(base=base, axis="values: [0.3]", extra=""))
    line = next(i for i, t in enumerate(base.read_text().splitlines(), 1) if ".nan" in t)
    with pytest.raises(TaskError, match=re.escape(f"{base}:{line}: at 'contacts[0].mu_t'")) as err:
        load_jobs([str(spec)])
    assert err.value.key_path == "base" and err.value.line == 2 and "not a finite number" in str(err.value)


def test_a_sweep_within_the_limit_expands(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text(sweep_text(axis="linspace: [0.2, 0.5, 4]"))
    jobs, _ = load_jobs([str(p)])
    assert len(jobs) == 4


def test_a_binary_base_task_is_refused_in_one_line(tmp_path, capsys):
    base = tmp_path / "base.yaml"
    base.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")
    spec = tmp_path / "s.yaml"
    spec.write_text(SWEEP.format(base=base, axis="values: [0.3]", extra=""))
    assert main(["batch", str(spec), "--out", str(tmp_path / "r.jsonl"), "--jobs", "0", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "NUL byte" in err and f"{spec}:2: at 'base'" in err, err


@pytest.mark.parametrize("old, new, key, needle", [
    ("step: 0.25", "step: 1.0e-9", "simulator.depth.step", "takes 3.1e+10 steps"),
    ("sampling: {x: 2.5,", "sampling: {x: 1.0e-6,", "simulator.sampling.x", "simulator steps"),
    ("steps: 850}", "steps: 100000000}", "motions[2].motion_spec.steps", "100000300 steps in all"),
    ("eps0: 0.01", "eps0: 1.0e-13", "planner.eps0", "below 1e-09 x the smallest f_max (10000)"),
])
def test_steps_too_fine_are_refused_with_the_number_of_steps(old, new, key, needle):
    text = PEG.read_text()
    assert old in text
    with pytest.raises(TaskError, match=re.escape(needle)) as err:
        load_task_text(text.replace(old, new), "t.yaml")
    assert err.value.key_path == key


def test_eps0_is_bounded_by_f_max_only_where_every_contact_gives_one():
    """The bound reads the grasp's contacts: one contact without f_max (no limit) leaves eps0 unbounded, and
    the smallest f_max given sets the floor."""
    text = PEG.read_text().replace("eps0: 0.01", "eps0: 1.0e-13")
    assert load_task_text(text.replace(", f_max: 10000}", "}", 1)).planner.eps0 == 1e-13
    with pytest.raises(TaskError, match=re.escape("the smallest f_max (500)")):
        load_task_text(text.replace("f_max: 10000}", "f_max: 500}", 1))


def test_eps0_at_the_floor_is_accepted():
    t = load_task_text(PEG.read_text().replace("eps0: 0.01", "eps0: 1.0e-5"))
    assert t.planner.eps0 == 1e-5


def test_workers_from_a_file_are_capped_by_the_machine_and_starts_by_the_limit():
    text = PEG.read_text() + "\noptimizer: {solver: parallel-hooke-jeeves, hj: {workers: 300, starts: 4}}\n"
    t = load_task_text(text)
    assert t.optimizer.hj.workers == min(300, os.cpu_count() or 1)
    assert t.optimizer.options()["workers"] == t.optimizer.hj.workers and t.optimizer.options()["starts"] == 4
    with pytest.raises(TaskError, match="maximum"):
        load_task_text(text.replace("starts: 4", f"starts: {limits.MAX_HJ_STARTS + 1}"))
    with pytest.raises(TaskError, match="minimum"):
        load_task_text(text.replace("starts: 4", "seed: -1"))


# ------------------------------------------------------------------------------------------------
# command-line options
@pytest.mark.parametrize("argv, needle", [
    (["optimize", "peg_in_hole", "--starts", "1000000000"], "--starts: must be at most 10000"),
    (["optimize", "peg_in_hole", "--seed", "-1"], "--seed: must be at least 0, got -1"),
    (["optimize", "peg_in_hole", "--workers", str((os.cpu_count() or 1) + 1)], "--workers: must be at most"),
    (["optimize", "peg_in_hole", "--plot", ""], "--plot: must not be empty"),
    (["plan", "peg_in_hole", "--plot", ""], "--plot: must not be empty"),
    (["forces", "peg_in_hole", "--out", ""], "--out: must not be empty"),
    (["batch", "peg_in_hole", "--out", "r.jsonl", "--scheduler", ""], "--scheduler needs an address"),
    (["plot", "peg_in_hole", "--out", "d", "--lambda", "nan", "1", "1"], "--lambda: must be a finite number"),
])
def test_bad_options_are_one_line_errors(capsys, argv, needle):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and needle in err.strip().splitlines()[-1], err


def test_limits_are_far_above_the_bundled_tasks():
    t = load_task(PEG)
    depth = t.simulator.depth
    assert (depth.end - depth.start) / depth.step < limits.MAX_DEPTH_STEPS / 100
    assert sum(m.steps for m in t.motions) < limits.MAX_MOTION_STEPS / 100
    assert limits.EPS0_RTOL * 10000 < t.planner.eps0 / 100
    assert math.isfinite(limits.MAX_MAGNITUDE ** 3) and math.isfinite(1 / limits.MIN_MAGNITUDE ** 3)
