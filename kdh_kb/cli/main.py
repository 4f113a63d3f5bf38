"""The ``kdh-plan`` command.  ``main(argv=None) -> int`` so tests call it directly.

Each sub-command lives in its own module under kdh_kb/cli/ and registers itself through
``register(subparsers)``; the module list below is the one place that names them.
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

COMMAND_MODULES = [
    "kdh_kb.cli.tasks",
    "kdh_kb.cli.grasp",
    "kdh_kb.cli.forces",
    "kdh_kb.cli.plan",
    "kdh_kb.cli.readings",
    "kdh_kb.cli.optimize",
    "kdh_kb.cli.simulate",
    "kdh_kb.cli.plot",
    "kdh_kb.bench.runner",
    "kdh_kb.cli.batch",
    "kdh_kb.cli.export",
    "kdh_kb.cli.verify",
]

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
            hints = [f"{' or '.join(c)} (for {w})" for w in m.group(1).split() if w.startswith("-")
                     for c in [nearest_names(w.split("=")[0], options)] if c]
            return f"; did you mean {', '.join(hints)}?" if hints else ""
        return ""


def build_parser():
    parser = _Parser(prog="kdh-plan", description="Knowledge-based grasp planning for dextrous hands (kdh_kb). "
                                                  "'kdh-plan COMMAND --help' shows a command's options.")
    parser.add_argument("--version", action="version", version=f"kdh-plan (kdh_kb) {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    for p in sub.choices.values():
        if "--quiet" not in p._option_string_actions:
            p.add_argument("--quiet", action="store_true", help="no progress bars (they show only on a terminal)")
    parser.subcommands = sub.choices
    return parser


def parse(parser, argv):
    """Parse ``argv``; options a sub-command does not know are its error (its usage, the nearest options)."""
    args, extra = parser.parse_known_args(argv)
    if extra:
        parser.subcommands[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    return args


def main(argv=None) -> int:
    parser = build_parser()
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
