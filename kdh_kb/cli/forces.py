"""``kdh-plan forces TASK [--out TASK_OUT] [--vertices hull|box] [--json] [--plot DIR]``.

Sweeps the task's ``tolerances`` with the quasi-static peg-in-hole simulator (kdh_kb/peg/insertion.py)
over the insertion depth, collects the hole's wrenches on the peg (object frame, at the centre of mass) and
turns them into the task force area: the vertices of their convex hull, or their bounding box (the paper's
2^6 = 64 vertices, 8 distinct).  ``--out`` writes a copy of the task file with only the ``force_area``
block (and the comment right above it) replaced, so every other key and comment stays as it was.
"""
from __future__ import annotations

import sys

from kdh_kb.documents.contract import dumps
from kdh_kb.documents.forces import forces_document, summary_line, write_task
from kdh_kb.errors import KdhError
from kdh_kb.io import options
from kdh_kb.io.taskfile import load_task
from kdh_kb.resources import find_task


def register(sub):
    """Add ``kdh-plan forces`` to the command parsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-parsers; ``forces`` adds ``task``, ``--out``, ``--vertices``, ``--json`` and ``--plot``.
    """
    p = sub.add_parser("forces", help="regenerate the task force area from the tolerances (peg-in-hole simulator)")
    p.add_argument("task", help="task file with `tolerances` and `simulator` sections (or a bundled task name)")
    p.add_argument("--out", type=options.nonempty,
                   metavar="TASK_OUT",
                   help="write the task with the simulated force area to this file (default: not written)")
    p.add_argument("--vertices", choices=["hull", "box"], default="hull",
                   help="force area as the hull's vertices (default) or the bounding box (64 vertices)")
    p.add_argument("--json", action="store_true", help="print the JSON document")
    p.add_argument("--plot", type=options.nonempty,
                   metavar="DIR",
                   help="draw the jamming diagram with the simulated states into DIR (default: no pictures)")
    p.set_defaults(func=run_forces)


def counts_in_words(counts):
    """``{'free': 2, 'jammed': 6}`` -> ``jammed 6, free 2`` (most first).

    Parameters
    ----------
    counts : mapping of str to int
        States and how often they occurred.

    Returns
    -------
    str
        Ties in name order.
    """
    return ", ".join(f"{k} {v}" for k, v in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))


def run_forces(args):
    """``kdh-plan forces``: sweep the tolerances, print the force area (or the document), write and draw.

    Parameters
    ----------
    args : argparse.Namespace
        ``task``, ``out``, ``vertices``, ``json``, ``plot``.

    Returns
    -------
    int
        0, or 1 when the simulator found no balance at some step (the verdict printed).

    Raises
    ------
    KdhError
        When ``--out`` or ``--plot`` cannot be written.
    """
    task = load_task(find_task(args.task))
    doc, W = forces_document(task, args.vertices)
    if not doc["success"]:
        if args.json:
            print(dumps(doc))
        print(f"kdh-plan forces: VERDICT: {doc['reason']}", file=sys.stderr if args.json else sys.stdout)
        return 1
    for w in doc["warnings"]:
        print(f"kdh-plan forces: warning: {w}", file=sys.stderr)
    if args.out:
        write_task(task, W, args.vertices, args.out)
    if args.plot:
        from kdh_kb.viz.jamming import plot_jamming
        try:
            plot_jamming(doc, args.plot)
        except OSError as exc:
            raise KdhError(f"--plot: cannot write the pictures into {args.plot}: {exc.strerror}") from None
    if args.json:
        print(dumps(doc))
        return 0 if doc.get("success", True) else 1
    sim = doc["simulated"]
    out = sys.stdout
    print(f"task {task.name}: {sim['runs']} insertion runs, {sim['states']} quasi-static states", file=out)
    print(f"  simulated wrenches (object frame, at the CoM): {summary_line(W)}", file=out)
    print(f"  quasi-static states by kind: {counts_in_words(sim['state_counts'])}", file=out)
    print(f"  how the {sim['runs']} runs ended: {counts_in_words(sim['final_states'])}", file=out)
    print(f"  force area: {len(doc['force_area']['vertices'])} vertices ({args.vertices})", file=out)
    if args.out:
        print(f"  written to {args.out}", file=out)
    return 0
