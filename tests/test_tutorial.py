"""docs/tutorial.md: every python block runs, in order, in one namespace, from a fresh folder."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TUTORIAL = ROOT / "docs" / "tutorial.md"


def python_blocks(text):
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.MULTILINE | re.DOTALL)


def test_the_tutorial_has_code_for_every_step():
    blocks = python_blocks(TUTORIAL.read_text())
    assert len(blocks) >= 10
    for name in ("load_task", "plan", "optimize", "simulate", "plot", "batch", "TaskError"):
        assert any(f"kb.{name}" in b for b in blocks), name


def test_every_tutorial_block_runs_in_order(tmp_path, monkeypatch, capsys):
    pytest.importorskip("matplotlib", reason="the tutorial's pictures need the plot extra")
    monkeypatch.chdir(tmp_path)                  # outside the clone: bundled tasks are found by name
    namespace = {"__name__": "tutorial"}
    for i, block in enumerate(python_blocks(TUTORIAL.read_text())):
        try:
            exec(compile(block, f"{TUTORIAL.name}, block {i + 1}", "exec"), namespace)
        except Exception as exc:       # the block's number and its output so far say where it broke
            raise AssertionError(f"tutorial block {i + 1} failed: {exc!r}\n{capsys.readouterr().out}") from exc
    out = capsys.readouterr().out
    assert "did you mean peg_in_hole" in out and "success: True" in out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]    # everything it writes goes to out/
