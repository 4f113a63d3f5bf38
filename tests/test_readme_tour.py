"""The README's tour pastes: every command, in order, from a fresh folder, on the install the README gives,
exits 0, writes only into out/, and leaves nothing in the clone.  The docs name no machine paths."""
from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
INSTALL = 'python -m pip install -e ".[plot,physics]"'


def tour_commands():
    text = README.read_text().split("## A tour\n", 1)[1]
    block = re.search(r"```bash\n(.*?)```", text, flags=re.DOTALL).group(1)
    return [ln.split("  #")[0].strip() for ln in block.splitlines() if ln.strip()]


def clone_state():
    run = subprocess.run(["git", "status", "--porcelain", "--untracked-files=all"], cwd=ROOT, capture_output=True,
                         text=True, check=False)
    return set(run.stdout.splitlines()) if run.returncode == 0 else None


def test_the_tour_is_one_install_line_and_plain_commands():
    cmds = tour_commands()
    assert cmds[0] == INSTALL
    assert all(c.startswith(("kdh-plan ", "mkdir ")) for c in cmds[1:]), cmds
    assert not any("|" in c.split(">")[0] for c in cmds), "a shell pipe in the tour"
    solvers = [c.split("--solver ")[1] for c in cmds if "--solver" in c]
    assert solvers == ["lp", "socp", "hooke-jeeves", "parallel-hooke-jeeves"]
    for c in cmds[1:]:                       # every output is named under out/
        words = shlex.split(c)
        for flag in ("--out", "--csv", "--trace", "--summary", ">"):
            if flag in words:
                assert words[words.index(flag) + 1].startswith("out/"), c


def test_every_tour_command_runs_from_a_fresh_folder_and_leaves_the_clone_as_it_was(tmp_path):
    for module in ("matplotlib", "PIL", "plotly", "mujoco"):      # what the tour's install line brings
        pytest.importorskip(module, reason=f"the tour's install line ({INSTALL}) was not run here")
    before = clone_state()
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}", MPLBACKEND="Agg")
    for cmd in tour_commands()[1:]:
        run = subprocess.run(["bash", "-c", cmd], cwd=tmp_path, env=env, capture_output=True, text=True,
                             check=False)
        assert run.returncode == 0, f"{cmd}: exit {run.returncode}\n{run.stdout[-1500:]}\n{run.stderr[-1500:]}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    made = {p.name for p in (tmp_path / "out").iterdir()}
    assert {"grasp.json", "trace.txt", "my_task.yaml", "pictures", "r.jsonl", "steps.csv"} <= made
    assert (tmp_path / "out" / "pictures" / "peg_in_hole_report.html").is_file()
    if before is not None:
        assert clone_state() == before


def test_the_docs_name_no_machine_paths():
    for page in [README, *sorted((ROOT / "docs").glob("*.md"))]:
        text = page.read_text()
        for pattern in ("../shared", "/work/", "/home/", "/root/"):
            assert pattern not in text, f"{page.name} names {pattern}"
