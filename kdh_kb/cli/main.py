"""The ``kdh-plan`` command.  ``main(argv=None) -> int`` so tests call it directly.

Each sub-command lives in its own module under kdh_kb/cli/ and registers itself through
``register(subparsers)``; the module list below is the one place that names them.
Exit codes: 0 success, 1 the planner ran but found no answer (e.g. an infeasible grasp), 2 bad input
(message on stderr, never a traceback for a user's mistake).
"""
from __future__ import annotations

import argparse
import importlib
import sys

from kdh_kb.errors import KdhError

COMMAND_MODULES = [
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


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own usage errors: exit 2 like every other bad input
        self.print_usage(sys.stderr)
        raise SystemExit(f"{self.prog}: error: {message}") from None


def build_parser():
    parser = _Parser(prog="kdh-plan", description="Knowledge-based grasp planning for dextrous hands (kdh_kb)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        if exc.code in (0, None):
            return 0
        if isinstance(exc.code, str):
            print(exc.code, file=sys.stderr)
        return EXIT_BAD_INPUT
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
