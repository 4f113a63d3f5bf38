"""The ``kdh-plan`` command.  ``main(argv=None) -> int`` so tests call it directly.

Each sub-command lives in its own module under kdh_kb/cli/ and registers itself through
``register(subparsers)``; the table ``COMMANDS`` below is the one place that names them, with the module
and the one-line summary of each.  Only the module of the command being run is imported: ``kdh-plan
--help`` and a mistyped command list the summaries from the table, so start-up does not pay for every
command's imports (numpy, scipy, the rule engine).
Exit codes: 0 success, 1 the planner ran but found no answer (e.g. an infeasible grasp), 2 bad input
(message on stderr, never a traceback for a user's mistake).  A mistyped sub-command or option names the
nearest ones, and a bad option prints the usage of its sub-command.  Every option's help says its default
and its allowed values.  Commands that take more than a moment show progress on a terminal (``--quiet``:
none); on a pipe they stay quiet.
"""
from __future__ import annotations

import argparse
import importlib
import re
import sys

from kdh_kb import __version__, progress
from kdh_kb.errors import KdhError
from kdh_kb.resources import nearest_names
from kdh_kb.threads import one_blas_thread

COMMANDS = {     # name: (module that registers it, its summary in ``kdh-plan --help``)
    "tasks": ("kdh_kb.cli.tasks", "list the bundled tasks and sweep specs, one line each"),
    "validate": ("kdh_kb.cli.grasp", "check a task file and report every problem with its line"),
    "grasp": ("kdh_kb.cli.grasp", "contacts, frames, joint angles, G, N, ndim, f_p and its torques"),
    "forces": ("kdh_kb.cli.forces", "regenerate the task force area from the tolerances (peg-in-hole simulator)"),
    "plan": ("kdh_kb.cli.plan", "rule-based grasp force planning (section 5: Rules 1-5 in CLIPS)"),
    "readings": ("kdh_kb.cli.readings", "plan once per reading of the paper's open steps, beside its result"),
    "optimize": ("kdh_kb.cli.optimize", "grasp force optimisation of section 6 (LP, SOCP, Hooke-Jeeves)"),
    "compare": ("kdh_kb.cli.optimize", "section 5 planner, Hooke-Jeeves, LP and SOCP on the same task"),
    "simulate": ("kdh_kb.cli.simulate", "the task's motions: rolling fingertips, forces and torques at every step"),
    "plot": ("kdh_kb.cli.plot", "draw Fig. 8 / Fig. 9, motion plots and an animation; --report for HTML"),
    "bench": ("kdh_kb.bench.runner", "benchmarks, each against a baseline measured in the same run"),
    "batch": ("kdh_kb.cli.batch", "run sweeps and many task files in parallel (worker processes or Dask), "
                                  "results as JSON lines"),
    "export": ("kdh_kb.cli.export", "write the task's hand, object and contact frames as URDF and/or MJCF"),
    "verify": ("kdh_kb.cli.verify", "check the planned grip in MuJoCo, vertex by vertex (needs the physics extra)"),
}
COMMAND_MODULES = list(dict.fromkeys(module for module, _ in COMMANDS.values()))

EXIT_OK, EXIT_NO_ANSWER, EXIT_BAD_INPUT = 0, 1, 2


class HelpFormatter(argparse.HelpFormatter):
    """Every option's help ends with its allowed values and its default, unless the text already says them."""

    def _get_help_string(self, action):
        text = action.help or ""
        if action.help is argparse.SUPPRESS or not action.option_strings:
            return text
        if action.choices is not None and "one of" not in text:
            text += f" (one of: {', '.join(map(str, action.choices))})"
        default = action.default
        if ("default" not in text and default not in (None, False, argparse.SUPPRESS)
                and not isinstance(action, argparse._VersionAction)):
            shown = " ".join(map(str, default)) if isinstance(default, (list, tuple)) else default
            text += f" (default: {shown})"
        return text


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message):  # argparse's own usage errors: exit 2 like every other bad input
        self.print_usage(sys.stderr)
        raise SystemExit(f"{self.prog}: error: {message}{self._suggestion(message)}") from None

    def _suggestion(self, message):
        """'did you mean ...' for a mistyped sub-command or option."""
        m = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
        if m:
            choices = re.findall(r"'([^']*)'", m.group(2)) or [c.strip() for c in m.group(2).split(",")]
            close = nearest_names(m.group(1), choices)
            return f"; did you mean {' or '.join(close)}?" if close else ""
        m = re.search(r"unrecognized arguments: (.*)", message)
        if m:
            options = [o for a in self._actions for o in a.option_strings]
            given = [w for w in m.group(1).split() if w.startswith("-")]
            if given and all(w.split("=")[0] in options for w in given):     # known, but before the command
                return f"; give {' '.join(given)} after the command: {self.prog} ... {' '.join(given)}"
            hints = [f"{' or '.join(c)} (for {w})" for w in given for c in [nearest_names(w.split("=")[0], options)]
                     if c]
            return f"; did you mean {', '.join(hints)}?" if hints else ""
        return ""


def build_parser(commands=None):
    """The ``kdh-plan`` parser.

    Parameters
    ----------
    commands : iterable of str or None
        The commands whose modules are imported to register their full parsers; every other command is a
        stub that carries only its summary (enough for ``kdh-plan --help`` and for naming the nearest
        command).  None: all of them (for the tests and the docs, which read every option).

    Returns
    -------
    argparse.ArgumentParser
        With ``subcommands``: the full parsers by name.
    """
    parser = _Parser(prog="kdh-plan", description="Knowledge-based grasp planning for dextrous hands (kdh_kb). "
                                                  "'kdh-plan COMMAND --help' shows a command's options.")
    parser.add_argument("--version", action="version", version=f"kdh-plan (kdh_kb) {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    wanted = set(COMMANDS) if commands is None else set(commands) & set(COMMANDS)
    for module in dict.fromkeys(COMMANDS[name][0] for name in COMMANDS if name in wanted):
        importlib.import_module(module).register(sub)
    parser.subcommands = dict(sub.choices)                  # the full parsers; the rest are stubs
    for name, (_, summary) in COMMANDS.items():
        if name not in sub.choices:
            sub.add_parser(name, help=summary, add_help=False)
    sub._choices_actions.sort(key=lambda a: list(COMMANDS).index(a.dest))      # the table's order in --help
    for p in parser.subcommands.values():
        if "--quiet" not in p._option_string_actions:
            p.add_argument("--quiet", action="store_true", help="no progress bars (they show only on a terminal)")
    return parser


def command_of(argv):
    """The command that ``argv`` names: its first word that is not an option.

    Parameters
    ----------
    argv : list of str

    Returns
    -------
    str or None
        None when every word is an option.
    """
    return next((word for word in argv if not word.startswith("-")), None)


def parse(parser, argv):
    """Parse ``argv``; options a sub-command does not know are its error (its usage, the nearest options).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        From :func:`build_parser`.
    argv : list of str

    Returns
    -------
    argparse.Namespace
    """
    args, extra = parser.parse_known_args(argv)
    if extra:
        parser.subcommands[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    return args


def main(argv=None) -> int:
    """Run ``kdh-plan`` with one BLAS thread.

    Parameters
    ----------
    argv : list of str, optional
        Default: the command line.

    Returns
    -------
    int
        The exit code: 0 success, 1 ran and found no answer, 2 bad input.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    with one_blas_thread():       # entered before the command's module loads numpy
        return run(argv)


def run(argv) -> int:
    """Parse ``argv`` (importing only the named command's module), run the command, map errors to exit codes.

    Parameters
    ----------
    argv : list of str

    Returns
    -------
    int
        The exit code.
    """
    parser = build_parser([command_of(argv)])
    try:
        args = parse(parser, argv)
    except SystemExit as exc:
        if exc.code in (0, None):
            return 0
        if isinstance(exc.code, str):
            print(exc.code, file=sys.stderr)
        return EXIT_BAD_INPUT
    if progress.wanted(quiet=args.quiet):
        progress.enable(sys.stderr)
    try:
        return int(args.func(args) or 0)
    except KdhError as exc:
        print(f"kdh-plan {args.command}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:
        return 0
    except OSError as exc:     # a full disk, /dev/full as stdout, a folder gone: one line, not a traceback
        where = exc.filename if exc.filename else "the output"
        _quiet_stdout()
        print(f"kdh-plan {args.command}: cannot write {where}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    finally:
        progress.disable()


def _quiet_stdout():
    """Point stdout at the null device, so the interpreter's last flush cannot fail a second time."""
    import os

    try:
        sys.stdout.flush()
    except OSError:
        pass
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass


if __name__ == "__main__":
    raise SystemExit(main())
