"""Start-up: ``kdh-plan --help`` lists every command without importing any command's module, a command's
own help imports only its module, and no command module imports the heavy libraries at import time."""
from __future__ import annotations

import argparse
import importlib
import json
import os
import subprocess
import sys

import pytest

from kdh_kb.bench.startup import cli_command, run_process
from kdh_kb.cli.main import COMMAND_MODULES, COMMANDS, HelpFormatter, build_parser, command_of
from kdh_kb.threads import BLAS_THREAD_VARS

HEAVY = ("scipy.optimize", "scipy.spatial", "scipy.sparse", "jsonschema", "matplotlib", "clips", "mujoco",
         "trimesh", "dask", "distributed", "clarabel")


def _fresh_env():
    return {k: v for k, v in os.environ.items() if k not in BLAS_THREAD_VARS}


def modules_after(code):
    """Run ``code`` in a fresh interpreter; its stdout and the names in its ``sys.modules`` at the end."""
    script = f"{code}\nimport json, sys\nprint(json.dumps(sorted(sys.modules)), file=sys.stderr)"
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=_fresh_env())
    assert done.returncode == 0, done.stderr
    return done.stdout, set(json.loads(done.stderr.strip().splitlines()[-1]))


def test_help_lists_every_command_and_imports_no_command_module():
    out, loaded = modules_after("from kdh_kb.cli.main import main\nassert main(['--help']) == 0")
    text = " ".join(out.split())
    for name, (_, summary) in COMMANDS.items():
        assert f"{name} {' '.join(summary.split()[:4])}" in text, name
    assert loaded.isdisjoint(COMMAND_MODULES), sorted(loaded & set(COMMAND_MODULES))
    assert loaded.isdisjoint(HEAVY + ("numpy", "scipy", "yaml")), sorted(loaded & set(HEAVY + ("numpy", "scipy")))


@pytest.mark.parametrize("name", list(COMMANDS))
def test_a_commands_help_imports_its_module_only_and_no_heavy_library(name):
    out, loaded = modules_after(f"from kdh_kb.cli.main import main\nassert main([{name!r}, '--help']) == 0")
    assert out.startswith(f"usage: kdh-plan {name} ")
    own = COMMANDS[name][0]
    assert own in loaded
    assert loaded.isdisjoint(set(COMMAND_MODULES) - {own}), sorted(loaded & set(COMMAND_MODULES) - {own})
    assert loaded.isdisjoint(HEAVY), sorted(loaded & set(HEAVY))


def test_the_table_names_exactly_the_commands_each_module_registers():
    for module in COMMAND_MODULES:
        parser = argparse.ArgumentParser()
        sub = parser.add_subparsers()
        importlib.import_module(module).register(sub)
        assert set(sub.choices) == {n for n, (m, _) in COMMANDS.items() if m == module}, module
        shown = {a.dest: a.help for a in sub._choices_actions}
        for name in sub.choices:
            assert shown[name] == COMMANDS[name][1], f"{module} registers {name} with another summary"


def test_the_lazy_parser_gives_a_command_the_same_options_as_the_full_one():
    full = build_parser().subcommands
    assert set(full) == set(COMMANDS)
    for name in COMMANDS:
        lazy = build_parser([name]).subcommands
        assert set(lazy) == {n for n, (m, _) in COMMANDS.items() if m == COMMANDS[name][0]}   # its module's
        assert lazy[name].format_help() == full[name].format_help()
        assert lazy[name].formatter_class is HelpFormatter


def test_the_command_is_the_first_word_that_is_not_an_option():
    assert command_of(["plan", "peg_in_hole", "--json"]) == "plan"
    assert command_of(["--version"]) is None and command_of([]) is None
    assert command_of(["-h", "optimize"]) == "optimize"


def test_the_bench_times_a_child_and_says_why_one_failed():
    wall, cpu = run_process([sys.executable, "-c", "sum(range(10**6))"])
    assert wall > 0 and cpu > 0
    with pytest.raises(RuntimeError, match="exited 3: no such task"):
        run_process([sys.executable, "-c", "import sys; print('no such task', file=sys.stderr); sys.exit(3)"])
    done = subprocess.run(cli_command() + ["--version"], capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.startswith("kdh-plan (kdh_kb) ")


def test_the_peg_plan_loads_only_the_libraries_a_plan_uses():
    out, loaded = modules_after("from kdh_kb.cli.main import main\nassert main(['plan', 'peg_in_hole']) == 0")
    assert "rule-based plan success" in out
    unused = ("matplotlib", "mujoco", "trimesh", "dask", "distributed", "clarabel", "plotly", "yourdfpy", "tqdm")
    assert loaded.isdisjoint(unused), sorted(loaded & set(unused))
    assert loaded.isdisjoint(set(COMMAND_MODULES) - {"kdh_kb.cli.plan"})
    assert {"clips", "highspy", "yaml"} <= loaded                     # what it does use
    assert "jsonschema" not in loaded                                  # the task file's schema by the fast check
    assert "scipy" not in loaded          # Rule 1's bounds on HiGHS, extreme points certified without qhull


IMPORTERS = """
import sys, importlib.abc
importers = {}
class Recorder(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("scipy", "jsonschema") and name not in importers:
            f = sys._getframe(1)
            while f is not None and f.f_globals.get("__name__", "").startswith(("importlib", "_frozen")):
                f = f.f_back
            importers[name] = f.f_globals.get("__name__", "") if f is not None else ""
        return None
sys.meta_path.insert(0, Recorder())
"""


def test_no_step_of_the_peg_plan_imports_scipy_or_jsonschema_itself():
    """Which module first asks for each scipy and jsonschema module during a peg plan: none (Rule 1's bounds
    are solved by HiGHS, the extreme points certified without qhull, the task file checked by the fast
    check)."""
    out, _ = modules_after(IMPORTERS + "from kdh_kb.cli.main import main\nassert main(['plan', 'peg_in_hole']) == 0\n"
                           "import json\nprint(json.dumps(importers))")
    importers = json.loads(out.strip().splitlines()[-1])
    assert not importers, importers                # {module: the module that first asked for it}
