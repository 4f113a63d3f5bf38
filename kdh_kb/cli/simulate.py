"""``kdh-plan simulate TASK [--json] [--csv DIR] [--plot DIR] [--planner rules] [--kinematics ik]``.

Runs the task's ``motions`` (FREE_MOVE, GUARDED_MOVE, COMPLIANT_MOVE; section 2) with rolling fingertips
(section 3) and the grasp forces at every step (section 6 optimiser, or the section 5 planner with
``--planner rules``).  The JSON document is the contract plus ``steps`` (one record per motion step) and
``events`` (guarded-move terminations, limits met, lost contacts), plus ``moves`` (how each move ended).
"""
from __future__ import annotations

import csv
import sys
from pathlib import Path

import numpy as np

from kdh_kb.documents.contract import base_document
from kdh_kb.documents.simulate import simulate_document
from kdh_kb.documents.steps import NoSteps, StepSpool, write_document
from kdh_kb.errors import KdhError
from kdh_kb.io import options
from kdh_kb.io.taskfile import load_task
from kdh_kb.motion.moves import rotation_vector
from kdh_kb.resources import find_task


def register(sub):
    """Add ``kdh-plan simulate`` to the command parsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-parsers; ``simulate`` adds ``task``, ``--json``, ``--csv``, ``--plot``, ``--planner``, ``--forces``
        and ``--kinematics``.
    """
    p = sub.add_parser("simulate", help="the task's motions: rolling fingertips, forces and torques at every step")
    p.add_argument("task", help=options.TASK_HELP)
    p.add_argument("--json", action="store_true", help="print the JSON document (contract + steps + events)")
    p.add_argument("--csv", type=options.nonempty, metavar="DIR",
                   help="write the time series as CSV files into DIR (default: none written)")
    p.add_argument("--plot", type=options.nonempty, metavar="DIR",
                   help="draw the motion plots into DIR (default: no pictures)")
    p.add_argument("--planner", choices=["optimizer", "rules"], default="optimizer",
                   help="grasp forces at every step: the section 6 optimiser (default) or the section 5 rules")
    p.add_argument("--forces", choices=["on", "off"], default="on", help="off: kinematics only")
    p.add_argument("--kinematics", choices=["rolling", "ik"], default="rolling",
                   help="rolling (RK4 of section 3.3, default) or ik (the simple method: no rolling)")
    p.set_defaults(func=run_simulate)


# ------------------------------------------------------------------------------------------------
class CsvSteps:
    """steps.csv (one row per step, written as the steps come) and events.csv (at :meth:`close`) in ``outdir``;
    nothing is written before the first step (a task refused before its run leaves no files).

    ``head``: the document's contract keys (``fingers``, ``ndim``, ``units``, ``contacts``: the columns)."""

    def __init__(self, head, outdir):
        out = Path(outdir)
        self.paths = [out / "steps.csv", out / "events.csv"]
        self.head, self.contacts, self.ndim = head, head["contacts"], head["ndim"]
        self._fh = self._w = None

    def _open(self):
        try:
            self.paths[0].parent.mkdir(parents=True, exist_ok=True)
            self._fh = self.paths[0].open("w", newline="")
        except OSError as exc:
            raise KdhError(f"--csv: cannot write the CSV files into {self.paths[0].parent}: {exc.strerror}") from None
        self._w = csv.writer(self._fh)
        self._w.writerow(csv_header(self.head))

    def append(self, s):
        """Write one step's row (steps.csv is opened with its header at the first step).

        Parameters
        ----------
        s : dict
            A step record: pose, per-contact joint angles, surface parameters, forces, torques, margins,
            residuals, condition, and lambda (forces, torques, margins and lambda may be None: empty cells).

        Raises
        ------
        KdhError
            When steps.csv cannot be written.
        """
        if self._fh is None:
            self._open()
        pose = s["object_pose"]
        row = [s["step"], s["t"], s["move"], *np.asarray(pose["position"], float),
               *rotation_vector(np.asarray(pose["rotation"], float))]
        for i, c in enumerate(self.contacts):
            nj = len(np.ravel(c["joint_angles"]))
            row += list(s["joint_angles"][i]) + list(s["eta"][i]) + list(s["xi"][i]) + [s["gamma"][i]]
            row += list(s["contact_forces"][i]) if s["contact_forces"] is not None else [""] * c["cmod"]
            row += list(s["joint_torques"][i]) if s["joint_torques"] is not None else [""] * nj
            row += [s["margins"][i] if s["margins"] is not None else "", s["residuals"][i]["position"],
                    s["residuals"][i]["normal"], s["condition"][i] if s["condition"][i] is not None else ""]
        row += list(s["lambda"]) if s["lambda"] is not None else [""] * self.ndim
        self._w.writerow([_cell(v) for v in row])

    def close(self, events):
        """steps.csv closed, events.csv written; the two paths.

        Parameters
        ----------
        events : list of dict
            The run's events, one row each.

        Returns
        -------
        list of Path
            steps.csv and events.csv.
        """
        if self._fh is None:
            self._open()
        self._fh.close()
        keys = ["step", "t", "move", "kind", "finger", "quantity", "value", "limit", "stop", "message"]
        with self.paths[1].open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(keys)
            for e in events:
                w.writerow([_cell(e.get(k)) for k in keys])
        return self.paths


def csv_header(head):
    """The columns of steps.csv, with their units.

    Parameters
    ----------
    head : dict
        The contract keys ``units``, ``fingers``, ``contacts`` and ``ndim``.

    Returns
    -------
    list of str
        Step, time, object pose, then per finger its joint angles, surface parameters, contact force,
        torques, margin, residuals and condition, then lambda.
    """
    u = head["units"]
    L, F, M, ang = (f" [{u[k]}]" for k in ("length", "force", "moment", "angle"))
    cols = ["step", "t [s]", "move", f"x{L}", f"y{L}", f"z{L}", f"rot_x{ang}", f"rot_y{ang}", f"rot_z{ang}"]
    for f, c in zip(head["fingers"], head["contacts"]):
        nj = len(np.ravel(c["joint_angles"]))
        cols += [f"q{j + 1}_{f}{ang}" for j in range(nj)]
        # surface parameters (eta: the fingertip's, xi: the object's) in the surfaces' own coordinates
        cols += [f"eta1_{f} [surface]", f"eta2_{f} [surface]", f"xi1_{f} [surface]", f"xi2_{f} [surface]",
                 f"gamma_{f}{ang}"]
        cols += [f"f{j + 1}_{f} [{u['moment'] if j == 3 else u['force']}]" for j in range(c["cmod"])]
        cols += [f"tau{j + 1}_{f}{M}" for j in range(nj)]
        cols += [f"margin_{f}{F}", f"res_pos_{f}{L}", f"res_normal_{f} [1]", f"cond_{f} [1]"]
    return cols + [f"lambda{j + 1}{F}" for j in range(head["ndim"])]


def write_csv(doc, outdir):
    """steps.csv and events.csv of a whole document into ``outdir``; returns the two paths.

    Parameters
    ----------
    doc : dict
        A simulate document with its ``steps`` and ``events``.
    outdir : str or Path

    Returns
    -------
    list of Path
    """
    out = CsvSteps(doc, outdir)
    for s in doc["steps"]:
        out.append(s)
    return out.close(doc["events"])


def _cell(v):
    if v is None:
        return ""
    if isinstance(v, (float, np.floating)):
        return repr(float(v)) if np.isfinite(v) else ""
    return v


def csv_head(task):
    """The contract keys the CSV columns come from, known before the run.

    Parameters
    ----------
    task : Task

    Returns
    -------
    dict
        The base document with ``fingers`` (each contact's finger).
    """
    return dict(base_document(task), fingers=[c.finger for c in task.grasp.contacts])


def run_simulate(args):
    """``kdh-plan simulate``: run the task's motions; steps to the JSON document, CSV files or pictures.

    Parameters
    ----------
    args : argparse.Namespace
        ``task``, ``json``, ``csv`` and ``plot`` (folders, or None), ``planner``, ``forces``, ``kinematics``.

    Returns
    -------
    int
        0 when the run succeeded (every move to its end, every insertion, feasible forces at every step
        where they were computed), else 1 (the verdict printed).

    Raises
    ------
    KdhError
        When the CSV files cannot be written.
    """
    task = load_task(find_task(args.task))
    # the steps go out as they are made (memory flat in their number), except for --plot, which draws them all
    steps = [] if args.plot else StepSpool() if args.json else NoSteps()
    writers = [CsvSteps(csv_head(task), args.csv)] if args.csv else []
    doc = simulate_document(task, planner="rules" if args.planner == "rules" else "optimizer",
                            forces=args.forces == "on", kinematics=args.kinematics, steps=steps, writers=writers)
    if args.csv:
        try:
            paths = writers[0].close(doc["events"])
        except OSError as exc:
            raise KdhError(f"--csv: cannot write the CSV files into {args.csv}: {exc.strerror}") from None
        for p in paths:
            print(f"wrote {p}", file=sys.stderr)
    if args.plot:
        from kdh_kb.viz.plots import write_plots
        write_plots(task, doc, args.plot, "simulate")
    if args.json:
        write_document(doc, sys.stdout)
        print()
        return 0 if doc["success"] else 1
    print_report(task, doc)
    return 0 if doc["success"] else 1


def print_report(task, doc):
    """The run in a few lines: steps and time, how each move ended, residuals and margin, events, verdict.

    Parameters
    ----------
    task : Task
    doc : dict
        The simulate document.
    """
    sm = doc["summary"]
    print(f"task {task.name}: {sm['steps']} steps in {sm['time_total']:.3g} s "
          f"({1e3 * sm['time_per_step']:.3g} ms/step; kinematics {doc['kinematics']}, forces {doc['force_method']})")
    for m in doc["moves"]:
        print(f"  {m['type']:<14} {m['name']}: {m['steps']} steps, t = {m['t_start']:.4g} .. {m['t_end']:.4g}, "
              f"ended by {m['ended_by']}")
    print(f"  largest contact residuals: points {_fmt(sm['max_residual_position'])}, "
          f"normals {_fmt(sm['max_residual_normal'])}; smallest cone margin {_fmt(sm['min_margin'])}")
    for e in doc["events"]:
        print(f"  event step {e['step']} (t = {e['t']:.4g}, {e['move']}): {e['kind']}: {e['message']}")
    for i in doc.get("insertions", []):
        print(f"  insertion {i['outcome']}{'' if i['success'] else ' (no success)'}: {i['message']}")
    if not doc["success"]:
        print(f"  VERDICT: {doc['reason']}")


def _fmt(v):
    return "n/a" if v is None else f"{v:.3g}"
