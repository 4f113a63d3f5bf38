"""``kdh-plan optimize TASK`` (section 6 grasp force optimisation) and ``kdh-plan compare TASK``.

Options come from the task's ``optimizer`` section; command-line flags override them.  Exit 0 when the
optimum is feasible, 1 when the task is infeasible (the verdict names the constraints), 2 on bad input.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from ..errors import KdhError
from ..methods.optimize import DISTANCES, MODES, OBJECTIVES, SOLVERS, optimize
from ..models.contact import cone_margins
from ..resources import find_task
from .contract import base_document, dumps, per_vertex_contact_forces
from .taskfile import load_task

HJ_KEYS = ("step", "tol", "max_iter", "starts", "workers", "seed", "start")


def _at_least_one(text):
    """argparse type of --starts / --workers: an integer >= 1 (as the task file's optimizer.hj keys)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid int value: {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {n}")
    return n


def register(sub):
    p = sub.add_parser("optimize", help="grasp force optimisation of section 6 (LP, SOCP, Hooke-Jeeves)")
    p.add_argument("task", help="task file (or the name of a bundled task, e.g. peg_in_hole)")
    p.add_argument("--solver", choices=SOLVERS)
    p.add_argument("--objective", choices=OBJECTIVES)
    p.add_argument("--distance", choices=DISTANCES, help="margin measure (default geometric: lambda-space)")
    p.add_argument("--pyramid", choices=("inscribed", "circumscribed"))
    p.add_argument("--mode", choices=MODES)
    p.add_argument("--no-torque-limits", action="store_true", help="leave the joint-torque rows out")
    p.add_argument("--no-lexicographic", action="store_true",
                   help="LP: keep the simplex's vertex of the optimal face instead of the lexicographic max-min point")
    p.add_argument("--starts", type=_at_least_one, help="parallel Hooke-Jeeves: start points in all")
    p.add_argument("--workers", type=_at_least_one, help="parallel Hooke-Jeeves: processes")
    p.add_argument("--seed", type=int, help="parallel Hooke-Jeeves: random seed")
    p.add_argument("--json", action="store_true", help="print the JSON document (contract + optimisation)")
    p.add_argument("--plot", metavar="DIR", help="draw the result into DIR")
    p.set_defaults(func=run_optimize)
    p = sub.add_parser("compare", help="section 5 planner, Hooke-Jeeves, LP and SOCP on the same task")
    p.add_argument("task", help="task file (or the name of a bundled task, e.g. peg_in_hole)")
    p.add_argument("--json", action="store_true", help="print the rows as JSON ({task, rows}; not the contract)")
    p.add_argument("--allow-rules", action="store_true",
                   help="planner row: load the task's own rule files (key 'rules'; CLIPS rules can run system commands)")
    p.set_defaults(func=run_compare)


def options_of(task, **overrides):
    """The optimize() keywords from the task's optimizer section, overridden by non-None arguments."""
    sec = dict(task.optimizer)
    hj = sec.pop("hj", {})
    opts = {k: v for k, v in sec.items() if k in ("solver", "objective", "distance", "pyramid", "mode",
                                                 "torque_limits", "lexicographic")}
    opts.update({k: hj[k] for k in HJ_KEYS if k in hj})
    opts.update({k: v for k, v in overrides.items() if v is not None})
    return opts


def quality(grasp, F, tau):
    """Independent checks of a force answer: worst exact-cone margin (min over vertices and contacts of the
    push, cone-side, force-limit and torsion margins), largest normal force, largest |tau|/tau_max."""
    worst = np.inf
    for c, sl in zip(grasp.contacts, grasp.slices):
        m = cone_margins(c.model, F[:, sl], c.mu_t, c.mu_n, c.f_max)
        worst = min(worst, min(float(np.min(v)) for v in m.values()))
    z = [sl.start + (0 if c.model == "P" else 2) for c, sl in zip(grasp.contacts, grasp.slices)]
    largest_normal = float(np.max(-F[:, z]))
    ratio = None
    if tau.size:
        lim = np.where(tau >= 0, grasp.tau_max[None, :], -grasp.tau_min[None, :])
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(np.isfinite(lim) & (lim > 0), np.abs(tau) / lim, 0.0)
        ratio = float(r.max())
    return {"worst_cone_margin": worst, "largest_normal_force": largest_normal, "largest_torque_ratio": ratio}


def optimize_document(task, **opts):
    """The optimize JSON document (before jsonable): the contract plus the optimisation's keys."""
    return optimize_run(task, **opts)[0]


def optimize_run(task, **opts):
    """(document, OptResult) of ``optimize_document``."""
    opts = options_of(task, **opts)
    r = optimize(task.grasp, task.force_area.vertices, units=task.units, **opts)
    g, W = task.grasp, task.force_area.vertices
    doc = base_document(task)
    doc.update({
        "command": "optimize",
        "method": "optimization",
        "solver": r.solver,
        "objective": r.objective,
        "distance": r.distance,
        "pyramid": r.pyramid,
        "mode": r.mode,
        "torque_limits": opts.get("torque_limits", True),
        "success": r.success,
        "status": r.status,
        "message": r.message,
        "lambda": r.lam,
        "value": r.value,
        "vertex_values": r.vertex_values,
        "contact_forces": per_vertex_contact_forces(g, r.F),
        "joint_torques": r.tau,
        "binding": r.binding,
        "iterations": r.iterations,
        "time": r.time,
        "checks": dict(quality(g, r.F, r.tau),
                       equilibrium_residual=float(np.abs(g.equilibrium_residual(r.F, W)).max())),
        "note": r.details.get("note"),
    })
    return doc, r



def run_optimize(args):
    task = load_task(find_task(args.task))
    overrides = dict(solver=args.solver, objective=args.objective, distance=args.distance, pyramid=args.pyramid,
                     mode=args.mode, starts=args.starts, workers=args.workers, seed=args.seed)
    if args.no_torque_limits:
        overrides["torque_limits"] = False
    if args.no_lexicographic:
        overrides["lexicographic"] = False
    doc, r = optimize_run(task, **overrides)
    if args.plot:
        from .plots import write_plots
        write_plots(task, doc, args.plot, "optimize")
    if args.json:
        print(dumps(doc))
        return 0 if r.success else 1
    u = task.units
    lam = np.atleast_2d(r.lam)
    print(f"task {task.name}: {r.solver}, objective {r.objective}, {r.mode}, distance {r.distance}, "
          f"pyramid {r.pyramid}, torque limits {'on' if doc['torque_limits'] else 'off'}")
    if doc["note"]:
        print(f"  note: {doc['note']}")
    if r.mode == "robust":
        print(f"  lambda = {np.round(r.lam, 2).tolist()} {u['force']}")
    else:
        print(f"  lambda per vertex: {len(lam)} rows, e.g. vertex 0: {np.round(lam[0], 2).tolist()} {u['force']}")
    print(f"  value = {r.value:.6g}   ({r.iterations} iterations, {r.time * 1e3:.2f} ms)")
    ch = doc["checks"]
    ratio = "n/a" if ch["largest_torque_ratio"] is None else f"{ch['largest_torque_ratio']:.4f}"
    print(f"  worst exact-cone margin {ch['worst_cone_margin']:.6g} {u['force']}, largest normal force "
          f"{ch['largest_normal_force']:.6g} {u['force']}, largest |tau|/tau_max {ratio}, "
          f"max |G f + w_ext| {ch['equilibrium_residual']:.3g}")
    print(("  " if r.success else "  VERDICT: ") + r.message)
    return 0 if r.success else 1


# -----------------------------------------------------------------------------------------------------
def compare_rows(task, allow_rules=False):
    """One row per method on the same task: name, success, lambda, quality, time (s), note.
    ``allow_rules``: let the planner load the task's own rule files (as ``kdh-plan plan --allow-rules``)."""
    g, W = task.grasp, task.force_area.vertices
    rows = []
    try:
        from ..knowledge.planner import plan_task
    except ImportError as exc:
        rows.append({"method": "planner (section 5)", "available": False, "note": f"unavailable ({exc})"})
    else:
        t0 = time.perf_counter()
        try:
            p = plan_task(task, allow_rules=allow_rules)
            F, tau = np.atleast_2d(p.F), np.atleast_2d(p.tau)
            rows.append({"method": "planner (section 5)", "available": True, "success": bool(p.success),
                         "lambda": np.asarray(p.lam), "time": time.perf_counter() - t0,
                         **quality(g, F, tau), "note": "" if p.success else p.verdict})
        except KdhError as exc:
            rows.append({"method": "planner (section 5)", "available": False, "note": f"failed: {exc}"})
    opts = options_of(task)
    base = {k: v for k, v in opts.items() if k in ("pyramid", "torque_limits", "lexicographic")}
    hj = {k: v for k, v in opts.items() if k in ("step", "tol", "max_iter", "start")}
    for label, kw in (("hooke-jeeves", dict(solver="hooke-jeeves", **hj)),
                      ("lp (geometric)", dict(solver="lp")),
                      ("lp (literal)", dict(solver="lp", distance="literal")),
                      ("socp (exact cone)", dict(solver="socp"))):
        r = optimize(g, W, units=task.units, **base, **kw)
        rows.append({"method": label, "available": True, "success": r.success, "lambda": r.lam,
                     "value": r.value, "time": r.time, **quality(g, r.F, r.tau),
                     "note": "" if r.success else r.message})
    return rows


def run_compare(args):
    task = load_task(find_task(args.task))
    rows = compare_rows(task, allow_rules=getattr(args, "allow_rules", False))
    if args.json:
        print(dumps({"task": task.name, "rows": rows}))
        return 0
    u = task.units["force"]
    print(f"task {task.name}: the same grasp and force area for every method ({len(task.force_area.vertices)} "
          f"vertices); margins and forces in {u}")
    head = f"{'method':<22} {'ok':<4} {'lambda':<34} {'worst cone margin':>17} {'max normal':>11} " \
           f"{'max|tau|/lim':>12} {'time ms':>9}"
    print(head)
    print("-" * len(head))
    for r in rows:
        if not r.get("available", True) or "lambda" not in r:
            print(f"{r['method']:<22} {r['note']}")
            continue
        lam = np.round(np.asarray(r["lambda"], float), 1).tolist()
        ratio = "n/a" if r["largest_torque_ratio"] is None else f"{r['largest_torque_ratio']:.4f}"
        print(f"{r['method']:<22} {'yes' if r['success'] else 'NO':<4} {str(lam):<34} "
              f"{r['worst_cone_margin']:>17.2f} {r['largest_normal_force']:>11.2f} {ratio:>12} "
              f"{r['time'] * 1e3:>9.2f}")
        if r["note"]:
            print(f"{'':<22} {r['note'][:300]}")
    return 0
