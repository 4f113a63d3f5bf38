"""``kdh-plan forces TASK [--out TASK_OUT] [--vertices hull|box] [--json] [--plot DIR]``.

Sweeps the task's ``tolerances`` with the quasi-static peg-in-hole simulator (kdh_kb/peg/insertion.py)
over the insertion depth, collects the hole's wrenches on the peg (object frame, at the centre of mass) and
turns them into the task force area: the vertices of their convex hull, or their bounding box (the paper's
2^6 = 64 vertices, 8 distinct).  ``--out`` writes a copy of the task file with only the ``force_area``
block (and the comment right above it) replaced, so every other key and comment stays as it was.
"""
from __future__ import annotations

import sys
from pathlib import Path

from kdh_kb.documents.contract import dumps
from kdh_kb.documents.forces import (
    force_area_yaml,
    forces_document,
    replace_top_level_block,
)
from kdh_kb.errors import KdhError
from kdh_kb.io import options
from kdh_kb.io.schema import WRENCH_KEYS
from kdh_kb.io.taskfile import load_task
from kdh_kb.resources import find_task


def register(sub):
    p = sub.add_parser("forces", help="regenerate the task force area from the tolerances (peg-in-hole simulator)")
    p.add_argument("task", help="task file with `tolerances` and `simulator` sections (or a bundled task name)")
    p.add_argument("--out", type=options.nonempty,
                   metavar="TASK_OUT", help="write the task with the simulated force area to this file")
    p.add_argument("--vertices", choices=["hull", "box"], default="hull",
                   help="force area as the hull's vertices (default) or the bounding box (64 vertices)")
    p.add_argument("--json", action="store_true", help="print the JSON document")
    p.add_argument("--plot", type=options.nonempty,
                   metavar="DIR", help="draw the jamming diagram with the simulated states into DIR")
    p.set_defaults(func=run_forces)


# ------------------------------------------------------------------------------------------------
def summary_line(W):
    lo, hi = W.min(axis=0), W.max(axis=0)
    return ", ".join(f"{k} in [{lo[i]:.4g}, {hi[i]:.4g}]" for i, k in enumerate(WRENCH_KEYS) if lo[i] or hi[i])


def write_task(task, W, mode, out):
    text = Path(task.path).read_text()
    new = replace_top_level_block(text, "force_area", force_area_yaml(W, mode, summary_line(W)))
    out = Path(out)
    try:
        out.write_text(new)
    except OSError as exc:
        raise KdhError(f"--out: cannot write the task file {out}: {exc.strerror}") from None
    load_task(out)   # what we write must load (it raises with the line if not)
    return out


def run_forces(args):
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
    print(f"  states: {dict(sorted(sim['state_counts'].items()))}", file=out)
    print(f"  final states: {dict(sorted(sim['final_states'].items()))}", file=out)
    print(f"  force area: {len(doc['force_area']['vertices'])} vertices ({args.vertices})", file=out)
    if args.out:
        print(f"  written to {args.out}", file=out)
    return 0
