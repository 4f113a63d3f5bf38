"""The behaviour-kept comparer of tools/snapshot_documents.py: what it reports, what it lets pass, and a
round trip through a real command."""
from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def snap():
    spec = importlib.util.spec_from_file_location("snapshot_documents", ROOT / "tools" / "snapshot_documents.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_numbers_within_1e9_relative_agree_and_others_do_not(snap):
    a = {"lambda": [4484.0, 5530.0, 1e-13], "value": 879.05}
    near = {"lambda": [4484.0 * (1 + 5e-10), 5530.0, 8e-13], "value": 879.05 * (1 - 5e-10)}
    assert snap.document_differences(a, near) == []
    far = {"lambda": [4484.0 * (1 + 2e-9), 5530.0, 1e-13], "value": 879.05}
    assert snap.document_differences(a, far) == [f"lambda[0]: 4484.0 vs {4484.0 * (1 + 2e-9)!r}"]
    assert snap.document_differences({"x": 0.0}, {"x": 2e-9}) == ["x: 0.0 vs 2e-09"]    # absolute below 1


def test_timing_keys_are_left_out_and_everything_else_is_compared(snap):
    a = {"time": 0.1, "summary": {"time_total": 1.0, "time_per_step": 1e-3, "steps": 1001}, "t": 0.5}
    b = {"time": 9.0, "summary": {"time_total": 7.0, "time_per_step": 7e-3, "steps": 1001}, "t": 0.6}
    assert snap.document_differences(a, b) == ["t: 0.5 vs 0.6"]


def test_missing_keys_lengths_words_and_types_are_differences(snap):
    a = {"success": True, "reason": "holds", "steps": [1, 2], "only_here": 1, "n": None}
    b = {"success": 1, "reason": "slips", "steps": [1, 2, 3], "n": 0}
    assert snap.document_differences(a, b) == [
        "n: null vs 0", ".only_here: only in the first", 'reason: "holds" vs "slips"', "steps: 2 items vs 3",
        "success: true vs 1"]
    assert snap.document_differences({"v": float("nan")}, {"v": float("nan")}) == []
    assert snap.document_differences({"v": float("nan")}, {"v": 1.0}) == ["v: nan vs 1.0"]


def _record(folder, name, exit_code, document):
    folder.mkdir(exist_ok=True)
    (folder / name).write_text(json.dumps({"argv": [], "exit": exit_code, "document": document, "stderr": ""}))


def test_folders_are_compared_file_by_file(snap, tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    _record(a, "t.grasp.json", 0, {"ndim": 3})
    _record(b, "t.grasp.json", 0, {"ndim": 3})
    _record(a, "t.plan.json", 0, {"success": True})
    _record(b, "t.plan.json", 1, {"success": False})
    _record(a, "t.forces.json", 2, None)
    assert snap.compare_snapshots(a, b) == {
        "t.forces.json": [f"only in {a}"], "t.plan.json": ["exit 0 vs 1", "success: true vs false"]}
    assert snap.main(["compare", str(a), str(b)]) == 1
    assert "2 of 3 files differ" in capsys.readouterr().out
    assert snap.main(["compare", str(a), str(tmp_path / "none")]) == 2
    assert "holds no snapshot" in capsys.readouterr().err


def test_a_written_snapshot_agrees_with_itself_and_shows_a_changed_number(snap, tmp_path):
    """Two runs of the same command agree; a number moved by 1e-6 in one of them is named with its place."""
    first, second = tmp_path / "first", tmp_path / "second"
    for folder in (first, second):
        assert snap.write_snapshot(folder, ["peg_in_hole"], ["grasp"], echo=lambda line: None) == 1
    record = json.loads((first / "peg_in_hole.grasp.json").read_text())
    assert record["exit"] == 0 and record["document"]["command"] == "grasp"
    assert record["argv"] == ["grasp", "peg_in_hole", "--json", "--quiet"]
    assert snap.compare_snapshots(first, second) == {}
    record["document"]["contacts"][1]["f_max"] *= 1 + 1e-6
    (second / "peg_in_hole.grasp.json").write_text(json.dumps(record))
    found = snap.compare_snapshots(first, second)
    assert list(found) == ["peg_in_hole.grasp.json"]
    assert found["peg_in_hole.grasp.json"][0].startswith("contacts[1].f_max: 10000.0 vs 10000.00")


def test_every_command_and_every_solver_is_run_for_a_task(snap, capsys):
    """The runs cover grasp, plan, simulate, forces and optimize with each solver the command offers."""
    from kdh_kb.cli.main import main

    assert main(["optimize", "--help"]) == 0
    offered = re.search(r"--solver \{([^}]*)\}", capsys.readouterr().out).group(1)
    assert set(offered.split(",")) == set(snap.SOLVERS)
    labels = [label for label, _ in snap.runs_of("peg_in_hole")]
    assert labels == ["grasp", "plan", "optimize-lp", "optimize-socp", "optimize-hooke-jeeves",
                      "optimize-parallel-hooke-jeeves", "simulate", "forces"]
    assert all(argv[-2:] == ["--json", "--quiet"] for _, argv in snap.runs_of("peg_in_hole"))
    assert "peg_in_hole" in snap.bundled_task_names()
    assert not any(name.startswith("sweep_") for name in snap.bundled_task_names())
