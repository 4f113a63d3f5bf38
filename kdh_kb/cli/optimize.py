"""``kdh-plan optimize TASK`` (section 6 grasp force optimisation) and ``kdh-plan compare TASK``.

Options come from the task's ``optimizer`` section; command-line flags override them.  Exit 0 when the
optimum is feasible, 1 when the task is infeasible (the verdict names the constraints), 2 on bad input.
"""
from __future__ import annotations

import numpy as np

from kdh_kb.cli.output import plot_and_print_json
from kdh_kb.documents.contract import dumps
from kdh_kb.documents.optimize import compare_rows, optimize_run
from kdh_kb.io import options
from kdh_kb.io.taskfile import load_task
from kdh_kb.optimization.optimize import DISTANCES, MODES, OBJECTIVES, SOLVERS
from kdh_kb.resources import find_task


def register(sub):
    """Add ``kdh-plan optimize`` and ``kdh-plan compare`` to the command parsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-parsers; ``optimize`` adds ``task`` and the optimizer's flags; ``compare`` adds ``task``,
        ``--json`` and ``--allow-rules``.
    """
    p = sub.add_parser("optimize", help="grasp force optimisation of section 6 (LP, SOCP, Hooke-Jeeves)")
    p.add_argument("task", help=options.TASK_HELP)
    p.add_argument("--solver", choices=SOLVERS,
                   help="lp: exact epigraph LP (HiGHS); socp: exact friction cones (Clarabel); hooke-jeeves: the "
                        "paper's search; parallel-hooke-jeeves: regions in separate processes (default: the task's "
                        "optimizer.solver, else lp)")
    p.add_argument("--objective", choices=OBJECTIVES,
                   help="margin: the paper's max-min d(lambda); min-max-normal / min-sum-normal: the smallest "
                        "largest / total normal force (default: the task's optimizer.objective, else margin)")
    p.add_argument("--distance", choices=DISTANCES,
                   help="margin measure: geometric (row-normalised, a ball in lambda-space), literal (the paper's "
                        "d_k), force (default: the task's optimizer.distance, else geometric)")
    p.add_argument("--pyramid", choices=("inscribed", "circumscribed"),
                   help="friction pyramid inside (mu/sqrt 2, conservative) or around the cone; socp ignores it "
                        "(default: the task's optimizer.pyramid, else inscribed)")
    p.add_argument("--mode", choices=MODES,
                   help="robust: one lambda for every force-area vertex; per-vertex: one lambda per vertex (default:"
                        " the task's optimizer.mode, else robust)")
    p.add_argument("--no-torque-limits", action="store_true", help="leave the joint-torque rows out")
    p.add_argument("--no-lexicographic", action="store_true",
                   help="LP: keep the simplex's vertex of the optimal face instead of the lexicographic max-min point")
    p.add_argument("--starts", type=options.STARTS,
                   help="parallel Hooke-Jeeves: start points in all (default: the task's optimizer.hj.starts, else 8)")
    p.add_argument("--workers", type=options.WORKERS,
                   help="parallel Hooke-Jeeves: processes (default: the task's optimizer.hj.workers, else this process "
                        "for a small search, up to 8 processes for a large one)")
    p.add_argument("--seed", type=options.SEED,
                   help="parallel Hooke-Jeeves: random seed and the restarts' directions (default: the task's "
                        "optimizer.hj.seed, else 0)")
    p.add_argument("--restarts", type=options.integer(0, 1000, "restarts after a stall"), metavar="N",
                   help="Hooke-Jeeves: up to N restarts along random directions after a stall (default 0)")
    p.add_argument("--polish", action="store_true", default=None,
                   help="Hooke-Jeeves: finish with an exact local LP step about the end point (default off)")
    p.add_argument("--scheduler", type=options.nonempty, metavar="ADDRESS",
                   help="parallel Hooke-Jeeves: search the regions on this Dask scheduler (tcp://host:8786; "
                        "default: local processes)")
    p.add_argument("--dask-local", type=options.integer(1, 64, "local Dask worker processes"), metavar="N",
                   help="parallel Hooke-Jeeves: search the regions on a local Dask cluster of N processes "
                        "(default: none)")
    p.add_argument("--json", action="store_true", help="print the JSON document (contract + optimisation)")
    p.add_argument("--plot", type=options.nonempty, metavar="DIR",
                   help="draw the result into DIR (default: no pictures)")
    p.set_defaults(func=run_optimize)
    p = sub.add_parser("compare", help="section 5 planner, Hooke-Jeeves, LP and SOCP on the same task")
    p.add_argument("task", help=options.TASK_HELP)
    p.add_argument("--json", action="store_true", help="print the rows as JSON ({task, rows}; not the contract)")
    p.add_argument("--allow-rules", action="store_true",
                   help="planner row: load the task's own rule files (key 'rules'; CLIPS rules can run system "
                        "commands)")
    p.set_defaults(func=run_compare)


def run_optimize(args):
    """``kdh-plan optimize``: the task's optimisation with the flags over its optimizer section, printed
    as a table (or the document), drawn with ``--plot``.

    With ``--scheduler`` or ``--dask-local`` the search runs on a Dask client, closed afterwards.

    Parameters
    ----------
    args : argparse.Namespace
        ``task``, ``solver``, ``objective``, ``distance``, ``pyramid``, ``mode``, ``no_torque_limits``,
        ``no_lexicographic``, ``starts``, ``workers``, ``seed``, ``restarts``, ``polish``, ``scheduler``,
        ``dask_local``, ``json``, ``plot``.

    Returns
    -------
    int
        0 when the optimum is feasible, 1 when not (the verdict printed).
    """
    task = load_task(find_task(args.task))
    overrides = dict(solver=args.solver, objective=args.objective, distance=args.distance, pyramid=args.pyramid,
                     mode=args.mode, starts=args.starts, workers=args.workers, seed=args.seed,
                     restarts=args.restarts, polish=args.polish)
    if args.no_torque_limits:
        overrides["torque_limits"] = False
    if args.no_lexicographic:
        overrides["lexicographic"] = False
    if args.scheduler or args.dask_local:
        from kdh_kb.batch.backends import dask_client

        client, cluster = dask_client(args.scheduler, args.dask_local)
        try:
            doc, r = optimize_run(task, client=client, **overrides)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    else:
        doc, r = optimize_run(task, **overrides)
    code = plot_and_print_json(task, doc, args, "optimize")
    if code is not None:
        return code
    u = task.units.as_dict()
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
    return 0 if doc["success"] else 1


# -----------------------------------------------------------------------------------------------------
def run_compare(args):
    """``kdh-plan compare``: the planner, Hooke-Jeeves, both LPs and the SOCP on the task, one row each.

    Parameters
    ----------
    args : argparse.Namespace
        ``task``, ``json``, ``allow_rules`` (the task's rule files, for the planner's row).

    Returns
    -------
    int
        0, whatever the methods found (each row says).
    """
    task = load_task(find_task(args.task))
    rows = compare_rows(task, allow_rules=getattr(args, "allow_rules", False))
    if args.json:
        print(dumps({"task": task.name, "rows": rows}))
        return 0
    u = task.units.force
    print(f"task {task.name}: the same grasp and force area for every method ({len(task.force_area.vertices)} "
          f"vertices); margins and forces in {u}")
    lams = {id(r): "(" + ", ".join(f"{v:.1f}" for v in np.ravel(np.asarray(r["lambda"], float))) + ")"
            for r in rows if "lambda" in r}
    width = max([len("lambda")] + [len(v) for v in lams.values()])
    head = f"{'method':<22} {'ok':<4} {'lambda':<{width}} {'worst cone margin':>17} {'max normal':>11} " \
           f"{'max|tau|/lim':>12} {'time ms':>9}"
    print(head)
    print("-" * len(head))
    for r in rows:
        if not r.get("available", True) or "lambda" not in r:
            print(f"{r['method']:<22} {r['note']}")
            continue
        lam = lams[id(r)]
        ratio = "n/a" if r["largest_torque_ratio"] is None else f"{r['largest_torque_ratio']:.4f}"
        print(f"{r['method']:<22} {'yes' if r['success'] else 'NO':<4} {lam:<{width}} "
              f"{r['worst_cone_margin']:>17.2f} {r['largest_normal_force']:>11.2f} {ratio:>12} "
              f"{r['time'] * 1e3:>9.2f}")
        if r["note"]:
            print(f"{'':<22} {r['note'][:300]}")
    return 0
