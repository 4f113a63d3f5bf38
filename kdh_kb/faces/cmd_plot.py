"""``kdh-plan plot TASK --out DIR [--format png|svg] [--report] [--vertex K] [--lambda L..] [--no-animation]``.

Runs every command that is installed on the task -- grasp always; forces (the insertion simulator's jamming
diagram), plan, optimize and simulate when their modules exist and the task gives them what they need --
and draws everything each document holds
(:func:`kdh_kb.faces.plots.plot_document`).  ``--report`` also writes ``DIR/TASK_report.html``, one
self-contained file with every picture and the numbers.  A command that cannot run on the task is skipped
with its reason printed (and written in the report); the grasp pictures are always made.  ``--lambda``
adds the forces of a given internal force (e.g. the paper's result on our assumed peg geometry).
"""
from __future__ import annotations

import importlib
import sys
from pathlib import Path

from ..errors import KdhError
from ..resources import find_task
from .taskfile import load_task

# (command, module, document function); the later ones are written by other issues and may be absent
COMMANDS = [
    ("grasp", "kdh_kb.faces.cmd_grasp", "grasp_document"),
    ("forces", "kdh_kb.faces.cmd_forces", "forces_document"),
    ("plan", "kdh_kb.faces.cmd_plan", "plan_document"),
    ("optimize", "kdh_kb.faces.cmd_optimize", "optimize_document"),
    ("simulate", "kdh_kb.faces.cmd_simulate", "simulate_document"),
]


def register(sub):
    p = sub.add_parser("plot", help="draw Fig. 8 / Fig. 9, motion plots and an animation; --report for HTML")
    p.add_argument("task", help="task file (or the name of a bundled task, e.g. peg_in_hole)")
    p.add_argument("--out", required=True, help="directory for the pictures (created if missing)")
    p.add_argument("--format", choices=["png", "svg"], default="png", help="picture format (default png)")
    p.add_argument("--report", action="store_true", help="also write one self-contained HTML report")
    p.add_argument("--vertex", type=int, default=None,
                   help="draw only this force-area vertex (0-based; default: all vertices)")
    p.add_argument("--no-animation", dest="animate", action="store_false", help="no GIF of the motion")
    p.add_argument("--frames", type=int, default=None,
                   help="at most this many frames in the GIF (default 40; the steps are subsampled evenly)")
    p.add_argument("--lambda", dest="lam", nargs="+", type=float, default=None, metavar="L",
                   help="also draw the contact forces f = f_p + N lambda for this internal force (ndim numbers, "
                        "e.g. the paper's 5400 6300 5200)")
    p.add_argument("--only", nargs="+", choices=[c for c, _, _ in COMMANDS], default=None,
                   help="run only these commands (default: all that are available)")
    p.add_argument("--allow-rules", action="store_true",
                   help="plan: load the task's own rule files (key 'rules'; CLIPS rules can run system commands)")
    p.set_defaults(func=run_plot)


def document_function(module, func):
    """The document function of a command module, or None when the module does not exist (yet)."""
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name == module:
            return None
        raise
    return getattr(mod, func, None)


def lambda_document(task, lam):
    """The grasp document plus the contact forces f = f_p + N lambda of a given internal force, per vertex."""
    import numpy as np

    from .cmd_grasp import grasp_document
    from .contract import per_vertex_contact_forces

    g = task.grasp
    lam = np.asarray(lam, float)
    if lam.shape != (g.ndim,):
        raise KdhError(f"--lambda needs ndim = {g.ndim} numbers for this grasp ({g.null_kind} null basis), "
                       f"got {lam.size}")
    if not np.all(np.isfinite(lam)):
        raise KdhError(f"--lambda must be finite numbers, got {lam.tolist()}")
    F = g.contact_force(task.force_area.vertices, lam)
    doc = grasp_document(task)
    doc.update({"command": "lambda", "lambda": lam, "contact_forces": per_vertex_contact_forces(g, F),
                "joint_torques": g.joint_torques(F),
                "equilibrium_residual": float(np.abs(g.equilibrium_residual(F, task.force_area.vertices)).max())})
    return doc


def collect_documents(task, only=None, allow_rules=False):
    """[(command, doc)] for every available command, and the notes on those skipped.
    ``allow_rules``: the plan may load the task's own rule files (as ``kdh-plan plan --allow-rules``)."""
    docs, notes = [], []
    for command, module, func in COMMANDS:
        if only and command not in only:
            continue
        make = document_function(module, func)
        if make is None:
            notes.append(f"{command}: not available in this installation ({module}.{func} missing)")
            continue
        if command == "forces" and not task.simulator:
            notes.append("forces: skipped, the task has no simulator section (no insertion to simulate)")
            continue
        try:
            doc = make(task, allow_rules=True) if command == "plan" and allow_rules else make(task)
            if isinstance(doc, tuple):   # a (doc, result) pair: the document is the dict in it
                doc = next(d for d in doc if isinstance(d, dict))
            docs.append((command, doc))
        except KdhError as exc:
            if command == "grasp":
                raise
            notes.append(f"{command}: skipped, {exc}")
    return docs, notes


def run_plot(args):
    from .plots import plot_document, require_matplotlib
    from .report import write_report

    require_matplotlib()
    task = load_task(find_task(args.task))
    if args.frames is not None and args.frames < 1:
        raise KdhError(f"--frames must be at least 1, got {args.frames}")
    given = lambda_document(task, args.lam) if args.lam is not None else None   # refuse a bad --lambda first
    docs, notes = collect_documents(task, args.only, allow_rules=getattr(args, "allow_rules", False))
    if given is not None:
        docs.append(("lambda", given))
    for n in notes:
        print(f"kdh-plan plot: {n}", file=sys.stderr)
    sections = []
    for command, doc in docs:
        pictures = []
        paths = plot_document(task, doc, args.out, command, fmt=args.format, vertex=args.vertex,
                              animate=args.animate, collect=pictures, frames=args.frames)
        sections.append({"command": command, "doc": doc, "pictures": pictures})
        for p in paths:
            print(p)
    if args.report:
        print(write_report(Path(args.out) / f"{task.name}_report.html", task.name, sections, notes=notes))
    return 0
