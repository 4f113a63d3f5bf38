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

from kdh_kb.documents.contract import dumps
from kdh_kb.documents.simulate import simulate_document
from kdh_kb.errors import KdhError
from kdh_kb.io.taskfile import load_task
from kdh_kb.motion.moves import rotation_vector
from kdh_kb.resources import find_task


def register(sub):
    p = sub.add_parser("simulate", help="the task's motions: rolling fingertips, forces and torques at every step")
    p.add_argument("task", help="task file (or the name of a bundled task, e.g. peg_in_hole)")
    p.add_argument("--json", action="store_true", help="print the JSON document (contract + steps + events)")
    p.add_argument("--csv", metavar="DIR", help="write the time series as CSV files into DIR")
    p.add_argument("--plot", metavar="DIR", help="draw the motion plots into DIR")
    p.add_argument("--planner", choices=["optimizer", "rules"], default="optimizer",
                   help="grasp forces at every step: the section 6 optimiser (default) or the section 5 rules")
    p.add_argument("--forces", choices=["on", "off"], default="on", help="off: kinematics only")
    p.add_argument("--kinematics", choices=["rolling", "ik"], default="rolling",
                   help="rolling (RK4 of section 3.3, default) or ik (the simple method: no rolling)")
    p.set_defaults(func=run_simulate)


# ------------------------------------------------------------------------------------------------
def write_csv(doc, outdir):
    """steps.csv (one row per step) and events.csv into ``outdir``; returns the two paths."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    fingers = doc["fingers"]
    ndim = doc["ndim"]
    head = ["step", "t", "move", "x", "y", "z", "rot_x", "rot_y", "rot_z"]
    contacts = doc["contacts"]
    for f, c in zip(fingers, contacts):
        nj = len(np.ravel(c["joint_angles"]))
        head += [f"q{j + 1}_{f}" for j in range(nj)]
        head += [f"eta1_{f}", f"eta2_{f}", f"xi1_{f}", f"xi2_{f}", f"gamma_{f}"]
        head += [f"f{j + 1}_{f}" for j in range(c["cmod"])]
        head += [f"tau{j + 1}_{f}" for j in range(nj)]
        head += [f"margin_{f}", f"res_pos_{f}", f"res_normal_{f}", f"cond_{f}"]
    head += [f"lambda{j + 1}" for j in range(ndim)]
    p_steps = out / "steps.csv"
    with p_steps.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(head)
        for s in doc["steps"]:
            pose = s["object_pose"]
            row = [s["step"], s["t"], s["move"], *np.asarray(pose["position"], float),
                   *rotation_vector(np.asarray(pose["rotation"], float))]
            for i, c in enumerate(contacts):
                nj = len(np.ravel(c["joint_angles"]))
                row += list(s["joint_angles"][i]) + list(s["eta"][i]) + list(s["xi"][i]) + [s["gamma"][i]]
                row += list(s["contact_forces"][i]) if s["contact_forces"] is not None else [""] * c["cmod"]
                row += list(s["joint_torques"][i]) if s["joint_torques"] is not None else [""] * nj
                row += [s["margins"][i] if s["margins"] is not None else "", s["residuals"][i]["position"],
                        s["residuals"][i]["normal"], s["condition"][i] if s["condition"][i] is not None else ""]
            row += list(s["lambda"]) if s["lambda"] is not None else [""] * ndim
            w.writerow([_cell(v) for v in row])
    p_events = out / "events.csv"
    keys = ["step", "t", "move", "kind", "finger", "quantity", "value", "limit", "stop", "message"]
    with p_events.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(keys)
        for e in doc["events"]:
            w.writerow([_cell(e.get(k)) for k in keys])
    return [p_steps, p_events]


def _cell(v):
    if v is None:
        return ""
    if isinstance(v, (float, np.floating)):
        return repr(float(v)) if np.isfinite(v) else ""
    return v


def run_simulate(args):
    task = load_task(find_task(args.task))
    doc = simulate_document(task, planner="rules" if args.planner == "rules" else "optimizer",
                            forces=args.forces == "on", kinematics=args.kinematics)
    if args.csv:
        try:
            paths = write_csv(doc, args.csv)
        except OSError as exc:
            raise KdhError(f"--csv: cannot write the CSV files into {args.csv}: {exc.strerror}") from None
        for p in paths:
            print(f"wrote {p}", file=sys.stderr)
    if args.plot:
        from kdh_kb.viz.plots import write_plots
        write_plots(task, doc, args.plot, "simulate")
    stops = [e for e in doc["events"] if e["stop"] or e["kind"] == "no_forces"]
    stops += [i for i in doc.get("insertions", []) if not i["success"]]   # jammed, wedged, stuck: no success
    if args.json:
        print(dumps(doc))
        return 1 if stops else 0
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
    return 1 if stops else 0


def _fmt(v):
    return "n/a" if v is None else f"{v:.3g}"
