"""``kdh-plan plot TASK --out DIR [--format png|svg] [--report] [--vertex K] [--lambda L..] [--no-animation]``.

Runs every command that is installed on the task -- grasp always; forces (the insertion simulator's jamming
diagram), plan, optimize and simulate when their modules exist and the task gives them what they need --
and draws everything each document holds
(:func:`kdh_kb.viz.plots.plot_document`).  ``--report`` also writes ``DIR/TASK_report.html``, one
self-contained file with every picture and the numbers.  A command that cannot run on the task is skipped
with its reason printed (and written in the report); the grasp pictures are always made.  ``--lambda``
adds the forces of a given internal force (e.g. the paper's result on our assumed peg geometry).
"""
from __future__ import annotations

import sys
from pathlib import Path

# (command, module, document function); the later ones are written by other issues and may be absent
from kdh_kb import progress
from kdh_kb.documents.collect import COMMANDS, collect_documents, lambda_document
from kdh_kb.errors import KdhError
from kdh_kb.io import options
from kdh_kb.io.taskfile import load_task
from kdh_kb.resources import find_task


def register(sub):
    """Add ``kdh-plan plot`` to the command parsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-parsers; ``plot`` adds ``task``, ``--out``, ``--format``, ``--report``, ``--vertex``,
        ``--no-animation``, ``--frames``, ``--lambda``, ``--only`` and ``--allow-rules``.
    """
    p = sub.add_parser("plot", help="draw Fig. 8 / Fig. 9, motion plots and an animation; --report for HTML")
    p.add_argument("task", help=options.TASK_HELP)
    p.add_argument("--out", required=True, type=options.nonempty,
                   help="directory for the pictures (created if missing)")
    p.add_argument("--format", choices=["png", "svg"], default="png", help="picture format (default png)")
    p.add_argument("--report", action="store_true", help="also write one self-contained HTML report")
    p.add_argument("--vertex", type=int, default=None,
                   help="draw only this force-area vertex (0-based; default: all vertices)")
    p.add_argument("--no-animation", dest="animate", action="store_false", help="no GIF of the motion")
    p.add_argument("--frames", type=int, default=None,
                   help="at most this many frames in the GIF (default 40; the steps are subsampled evenly)")
    p.add_argument("--lambda", dest="lam", nargs="+", type=options.finite_float(), default=None, metavar="L",
                   help="also draw the contact forces f = f_p + N lambda for this internal force (ndim numbers, "
                        "e.g. the paper's 5400 6300 5200; default: none)")
    p.add_argument("--only", nargs="+", choices=[c for c, _, _ in COMMANDS], default=None,
                   help="run only these commands (default: all that are available)")
    p.add_argument("--allow-rules", action="store_true",
                   help="plan: load the task's own rule files (key 'rules'; CLIPS rules can run system commands)")
    p.set_defaults(func=run_plot)


def run_plot(args):
    """``kdh-plan plot``: run the commands the task can run, draw every document into ``--out`` (printing
    each picture's path), and write the HTML report on ``--report``.

    Parameters
    ----------
    args : argparse.Namespace
        ``task``, ``out``, ``format``, ``report``, ``vertex``, ``animate``, ``frames``, ``lam``, ``only``,
        ``allow_rules``.

    Returns
    -------
    int
        0 (a skipped command is a note on stderr and in the report, not a failure).

    Raises
    ------
    KdhError
        Without matplotlib, for ``--frames`` below 1 or a bad ``--lambda``.
    """
    from kdh_kb.viz.names import display_name, file_stem
    from kdh_kb.viz.plots import plot_document, require_matplotlib
    from kdh_kb.viz.report import write_report

    require_matplotlib()
    task = load_task(find_task(args.task))
    task.name = display_name(task.name)          # shown in pictures and the report
    if args.frames is not None and args.frames < 1:
        raise KdhError(f"--frames must be at least 1, got {args.frames}")
    given = lambda_document(task, args.lam) if args.lam is not None else None   # refuse a bad --lambda first
    commands = [c for c, _, _ in COMMANDS if not args.only or c in args.only]
    docs, notes, sections = [], [], []
    with progress.bar(total=2 * len(commands) + (given is not None) + args.report, desc="plot", unit="step") as bar:
        for command in commands:        # one at a time, so the bar says which command runs
            bar.set_description_str(f"plot: running {command}")
            d, n = collect_documents(task, [command], allow_rules=getattr(args, "allow_rules", False))
            docs += d
            notes += n
            bar.update()
        if given is not None:
            docs.append(("lambda", given))
        for n in notes:
            print(f"kdh-plan plot: {n}", file=sys.stderr)
        bar.update(len(commands) + (given is not None) - len(docs))     # the skipped ones draw nothing
        for command, doc in docs:
            bar.set_description_str(f"plot: drawing {command}")
            pictures = []
            paths = plot_document(task, doc, args.out, command, fmt=args.format, vertex=args.vertex,
                                  animate=args.animate, collect=pictures, frames=args.frames)
            sections.append({"command": command, "doc": doc, "pictures": pictures})
            for p in paths:
                print(p)
            bar.update()
        if args.report:
            bar.set_description_str("plot: comparing the methods for the report")
            compare = report_compare(task, notes, allow_rules=getattr(args, "allow_rules", False))
            print(write_report(Path(args.out) / f"{file_stem(task.name)}_report.html", task.name, sections, notes=notes,
                               compare=compare))
            bar.update()
    return 0


def report_compare(task, notes, allow_rules=False):
    """The rows of ``kdh-plan compare`` for the report, or None with a note when the task cannot be compared.

    Parameters
    ----------
    task : Task
    notes : list of str
        The report's notes; the reason is appended when the comparison raised a KdhError.
    allow_rules : bool
        Let the planner load the task's own rule files.

    Returns
    -------
    list of dict or None
    """
    from kdh_kb.documents.optimize import compare_rows

    try:
        return compare_rows(task, allow_rules=allow_rules)
    except KdhError as exc:
        notes.append(f"compare: skipped, {exc}")
        return None
