"""Progress on a terminal: the long commands draw a bar (or bench its "case n of m") while they run, on a
pseudo-terminal; nothing with --quiet or on a pipe; the API stays silent."""
from __future__ import annotations

import os
import pty
import re
import select
import subprocess
import sys

import pytest

from kdh_kb import progress


def on_a_terminal(args, until, cwd):
    """Run ``kdh-plan ARGS`` with stderr on a pseudo-terminal until ``until`` shows there (then stop it) or
    it exits.  Returns (text seen on the terminal, whether the command was still running when it showed)."""
    master, slave = pty.openpty()
    env = dict(os.environ, COLUMNS="120", MPLBACKEND="Agg")
    proc = subprocess.Popen([sys.executable, "-m", "kdh_kb", *args], stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=slave, cwd=cwd, env=env)
    os.close(slave)
    seen, running = b"", False
    try:
        while True:
            ready, _, _ = select.select([master], [], [], 0.5)
            if ready:
                try:
                    chunk = os.read(master, 4096)
                except OSError:          # the other end closed: the command ended
                    break
                if not chunk:
                    break
                seen += chunk
                if re.search(until, seen.decode(errors="replace")):
                    running = proc.poll() is None
                    break
            elif proc.poll() is not None:
                break
    finally:
        proc.kill()
        proc.wait()
        os.close(master)
    return seen.decode(errors="replace"), running


@pytest.mark.parametrize("args, until", [
    (["simulate", "peg_in_hole", "--planner", "rules"], r"simulate \(planner\).*step"),
    (["forces", "peg_in_hole"], r"forces: insertion runs.*run"),
    (["plot", "peg_in_hole", "--out", "pictures", "--report"], r"plot: running \w+"),
    (["bench"], r"bench: case 1 of \d+: statics"),
])
def test_long_commands_show_progress_while_they_run(args, until, tmp_path):
    if args[0] == "plot":
        pytest.importorskip("matplotlib", reason="pictures need the plot extra")
    seen, running = on_a_terminal(args, until, tmp_path)
    assert re.search(until, seen), seen[-2000:]
    assert running, "the progress showed only after the command had ended"


def test_quiet_and_pipes_draw_no_bar(tmp_path):
    pytest.importorskip("matplotlib", reason="pictures need the plot extra")
    cmd = ["plot", "peg_in_hole", "--only", "grasp", "--out", "pictures", "--no-animation"]
    seen, _ = on_a_terminal(cmd, r"$^", tmp_path)             # runs to the end
    assert "plot: running grasp" in seen
    seen, _ = on_a_terminal([*cmd, "--quiet"], r"$^", tmp_path)
    assert "plot:" not in seen and "it/s" not in seen and "step/s" not in seen
    run = subprocess.run([sys.executable, "-m", "kdh_kb", *cmd], cwd=tmp_path, capture_output=True, text=True,
                         check=True)
    assert "plot:" not in run.stderr and "\r" not in run.stderr


def test_the_library_is_silent_until_a_front_end_enables_progress(capsys):
    assert not progress.enabled()
    with progress.bar(total=2, desc="x") as b:
        b.update()
        progress.tick()
        progress.note("nobody sees this")
    assert b.n == 2 and capsys.readouterr() == ("", "")
