"""A CLI that helps: --version, kdh-plan tasks, the nearest names for typos, a sub-command's own usage on a
bad option, and help texts that give every option's default and allowed values."""
from __future__ import annotations

import argparse

import pytest

from kdh_kb import __version__
from kdh_kb.cli.main import build_parser, main
from kdh_kb.resources import bundled_tasks


def test_version(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"kdh-plan (kdh_kb) {__version__}"


def test_tasks_lists_every_bundled_task_on_one_line(capsys):
    assert main(["tasks"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split()[0] for ln in lines] == sorted(bundled_tasks())
    peg = next(ln for ln in lines if ln.startswith("peg_in_hole "))
    assert "Karlsruhe Dextrous Hand" in peg
    assert all(len(ln.split(maxsplit=1)) == 2 for ln in lines)        # every task has its description


def test_a_mistyped_subcommand_names_the_nearest(capsys):
    assert main(["pln", "peg_in_hole"]) == 2
    assert "did you mean plan?" in capsys.readouterr().err


def test_a_mistyped_task_name_names_the_nearest_bundled_task(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["plan", "peg_in_hol"]) == 2
    err = capsys.readouterr().err
    assert "did you mean peg_in_hole" in err and "kdh-plan tasks" in err and "Traceback" not in err


def test_a_bad_option_prints_its_subcommands_usage_and_the_nearest_option(capsys):
    assert main(["plan", "peg_in_hole", "--explian"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: kdh-plan plan ")
    assert "kdh-plan plan: error: unrecognized arguments: --explian" in err and "did you mean --explain" in err
    assert main(["optimize", "peg_in_hole", "--solver", "sopc"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: kdh-plan optimize ") and "did you mean socp?" in err


def _options():
    for name, sub in build_parser().subcommands.items():
        fmt = sub._get_formatter()
        for a in sub._actions:
            if a.option_strings and not isinstance(a, argparse._HelpAction):
                yield name, a, fmt._get_help_string(a) if a.help else ""


@pytest.mark.parametrize("name", sorted(build_parser().subcommands))
def test_every_option_has_help_with_its_default_and_allowed_values(name):
    for command, action, text in _options():
        if command != name:
            continue
        where = f"{command} {action.option_strings[0]}"
        assert text, f"{where} has no help"
        if action.choices is not None:
            assert all(str(c) in text for c in action.choices), where
        if action.nargs != 0 and not action.required:                 # takes a value: say what happens without
            assert "default" in text, where


def test_optimize_help_shows_solvers_and_defaults(capsys):
    assert main(["optimize", "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "one of: lp, socp, hooke-jeeves, parallel-hooke-jeeves" in out
    assert "default: the task's optimizer.solver, else lp" in out


def test_a_commands_option_given_before_the_command_says_where_it_goes(capsys):
    assert main(["--quiet", "plan", "peg_in_hole"]) == 2
    err = capsys.readouterr().err
    assert "unrecognized arguments: --quiet; give --quiet after the command: kdh-plan plan ... --quiet" in err
