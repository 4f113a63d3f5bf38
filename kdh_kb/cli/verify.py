"""``kdh-plan verify TASK``: does the planned grip hold when MuJoCo integrates the physics (docs/physics.md)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from kdh_kb.documents.contract import dumps
from kdh_kb.documents.verify import METHODS, verify
from kdh_kb.errors import KdhError
from kdh_kb.io import options
from kdh_kb.io.taskfile import load_task
from kdh_kb.physics.verify import Timing
from kdh_kb.resources import find_task


def _positive(text):
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid number: {text!r}") from None
    if not 0 < x < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text}")
    return x


def register(sub):
    """Add ``kdh-plan verify`` to the command parsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-parsers; ``verify`` adds ``task``, ``--method``, ``--lambda``, ``--vertices``, ``--duration``,
        ``--friction-scale``, ``--gravity``, ``--allow-rules``, ``--json``, ``--plot`` and ``--save-model``.
    """
    p = sub.add_parser("verify", help="check the planned grip in MuJoCo, vertex by vertex (needs the physics extra)")
    p.add_argument("task", help=options.TASK_HELP)
    p.add_argument("--method", choices=METHODS, default="optimize",
                   help="where the planned contact forces come from (default: optimize)")
    p.add_argument("--lambda", dest="lam", type=float, nargs="+", metavar="L",
                   help="use this internal force lambda instead of a method (f = f_p + N lambda; default: the "
                        "method's)")
    p.add_argument("--vertices", default="all", metavar="SPEC",
                   help="'all' distinct vertices (default), K: the K most critical, or indices i,j,... (0-based)")
    p.add_argument("--duration", type=_positive, metavar="S",
                   help=f"simulated seconds per vertex (default {Timing().duration:g}: squeeze {Timing().squeeze:g} s, "
                        f"load ramp {Timing().ramp:g} s, then hold)")
    p.add_argument("--friction-scale", type=_positive, metavar="X",
                   help="simulate with mu_t and mu_n times this factor (a what-if; default 1)")
    p.add_argument("--gravity", action="store_true", help="gravity on (the plan's force area has none by default)")
    p.add_argument("--allow-rules", action="store_true", help="--method plan: load the task's own rule files")
    p.add_argument("--json", action="store_true", help="print the JSON document")
    p.add_argument("--plot", metavar="DIR", help="one picture per vertex: drift over time, planned vs simulated "
                   "forces (default: no pictures)")
    p.add_argument("--save-model", metavar="FILE", help="write the MuJoCo scene (MJCF) to FILE, for MuJoCo's "
                   "viewer (default: not written)")
    p.set_defaults(func=run_verify)


def run_verify(args):
    """``kdh-plan verify``: the planned grip in MuJoCo; the report (or the document), the scene and pictures.

    Parameters
    ----------
    args : argparse.Namespace
        ``task``, ``method``, ``lam``, ``vertices``, ``duration``, ``friction_scale``, ``gravity``,
        ``allow_rules``, ``json``, ``plot``, ``save_model``.

    Returns
    -------
    int
        0 when every checked vertex held, 1 when one did not or the method found no forces.

    Raises
    ------
    KdhError
        When ``--save-model`` names the task file or cannot be written, or ``--plot`` cannot be written
        (and the errors of :func:`kdh_kb.documents.verify.verify`).
    """
    task = load_task(find_task(args.task))
    overrides = {"friction_scale": args.friction_scale, "gravity": True if args.gravity else None}
    doc, check = verify(task, method=args.method, lam=args.lam, vertices=args.vertices, duration=args.duration,
                        allow_rules=args.allow_rules, **overrides)
    if args.save_model and check is not None:
        out = Path(args.save_model)
        if task.path is not None and out.resolve() == Path(task.path).resolve():
            raise KdhError(f"--save-model {out}: that is the task file itself")
        try:
            out.write_text(check.xml)
        except OSError as exc:
            raise KdhError(f"--save-model {out}: cannot write it ({exc.strerror})") from None
        print(f"wrote {out}", file=sys.stderr)
    if args.plot and check is not None:
        from kdh_kb.viz.verify import plot_check
        try:
            paths = plot_check(task, check, args.plot)
        except OSError as exc:
            raise KdhError(f"--plot {args.plot}: cannot write the pictures there ({exc.strerror})") from None
        for p in paths:
            print(f"wrote {p}", file=sys.stderr)
    if args.json:
        print(dumps(doc))
    else:
        print_report(task, doc)
    return 0 if doc["success"] else 1


def _contact_line(r, F, L):
    line = (f"{r['contact']}: normal {r['normal_planned']:.0f} planned / {r['normal_simulated']:.0f} simulated, "
            f"tangential {r['tangential_planned']:.0f} / {r['tangential_simulated']:.0f} {F}, error "
            f"{r['relative_error']:.2%}, cone use {r['cone_use_planned']:.2f} / {r['cone_use_simulated']:.2f}, "
            f"slid {r['slide']:.3g} {L}")
    return line if r["separated_at"] is None else line + f", SEPARATED at {r['separated_at']:.3f} s"


def print_report(task, doc, out=None):
    """The check in lines: lambda, each vertex's verdict, drift and per-contact forces, the summary, the verdict.

    Parameters
    ----------
    task : Task
    doc : dict
        The verify document.
    out : writable text stream or None
        Where to print (None: stdout).
    """
    out = out or sys.stdout
    L, F = task.units.length, task.units.force
    best = "" if doc["planned_success"] else " (best attempt)"
    print(f"task {task.name}: MuJoCo check of the {doc['method']} grip, lambda{best} = ("
          + ", ".join(f"{v:.1f}" for v in doc["lambda"]) + f") {F}", file=out)
    for e in doc["vertices"]:
        w = ", ".join(f"{v:.4g}" for v in e["wrench"])
        print(f"  vertex {e['vertex']:>3} w_ext = ({w}): {e['verdict'].upper()}  drift {e['drift_end']:.3g} "
              f"{L} (peak {e['drift_peak']:.3g}), {e['rotation_end_deg']:.3g} deg (peak {e['rotation_peak_deg']:.3g})",
              file=out)
        for r in e["contacts"]:
            print("      " + _contact_line(r, F, L), file=out)
        if e["torques_clipped"]:
            print("      torques beyond their limits, clipped by the motors: " + ", ".join(e["torques_clipped"]),
                  file=out)
        if not e["held"]:
            print(f"      {e['reason']}", file=out)
    s = doc["summary"]
    if s:
        print(f"  summary: {s['held']} of {s['checked']} vertices held; worst drift {s['worst_drift']:.3g} {L}, "
              f"{s['worst_rotation_deg']:.3g} deg; {s['time']:.2f} s", file=out)
    print(f"  verdict: {doc['reason']}", file=out)
