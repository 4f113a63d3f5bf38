"""``kdh-plan batch SPEC|TASK... --out results.jsonl``: many planning jobs, locally or on a Dask cluster.

Exit codes: 0 every job ran ok, 1 some job failed or passed its time limit (its record says why),
2 bad input, 130 interrupted (Ctrl-C), 143 / 129 stopped by SIGTERM / SIGHUP (everything finished is
kept, ``--resume`` goes on; the helper processes are ended).
"""
from __future__ import annotations

import math
import os
import sys
from pathlib import Path

from kdh_kb import batch
from kdh_kb.batch.outputs import check_batch_paths
from kdh_kb.errors import KdhError
from kdh_kb.resources import find_task


def register(sub):
    """Add the ``batch`` command to the CLI's subparsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
    """
    p = sub.add_parser("batch", help="run sweeps and many task files in parallel (worker processes or Dask), "
                                     "results as JSON lines")
    p.add_argument("inputs", nargs="+", metavar="SPEC|TASK",
                   help="sweep specs (YAML with a top-level 'sweep' key) and task files")
    p.add_argument("--out", required=True,
                   metavar="FILE", help="results file (JSON lines, one per job)")
    p.add_argument("--jobs", type=int, default=None,
                   help="worker processes (default: the number of CPUs; 0 runs in this process, no time limit)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on a Dask scheduler, e.g. tcp://10.0.0.5:8786 (default: local worker processes)")
    g.add_argument("--dask-local", type=int, metavar="N", help="run on a new local Dask cluster of N worker "
                                                               "threads (one Dask worker in this process, its N "
                                                               "helper processes sharing the jobs; default: none)")
    p.add_argument("--resume", action="store_true", help="skip the jobs already recorded ok in --out")
    p.add_argument("--overwrite", action="store_true", help="start --out afresh")
    p.add_argument("--timeout", type=float, metavar="S",
                   help="time limit per job in seconds (default: the spec's timeout, else none)")
    p.add_argument("--kind", choices=list(batch.KIND_FUNCTIONS),
                   help="job kind (default: the spec's kind, else plan)")
    p.add_argument("--summary", metavar="CSV", help="write the summary table as CSV (and a plot, the same "
                                                    "name with .png, when matplotlib is installed; "
                                                    "default: the table is only printed)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar or progress lines (as --quiet)")
    p.add_argument("--quiet", action="store_true", help="no progress bar or progress lines")
    p.add_argument("--allow-rules", action="store_true",
                   help="let plan jobs load the rule files their tasks name (CLIPS rules can run system commands)")
    p.add_argument("--allow-code", action="store_true",
                   help="let sweep specs name their own job kind as module:function (it is imported and run)")
    p.set_defaults(func=run_batch_command)


def run_batch_command(args, out=None, err=None):
    """``kdh-plan batch``: check the arguments, launch the local helpers (they import while the jobs are
    read), run the jobs.

    Parameters
    ----------
    args : argparse.Namespace
    out, err : text file or None
        Where the summary and the messages go (None: stdout, stderr).

    Returns
    -------
    int
        The exit code: 0 every job ok, 1 some job failed, 128 + signal when interrupted.

    Raises
    ------
    KdhError
        Bad arguments (the CLI says them in one line, exit 2).
    """
    out, err = out or sys.stdout, err or sys.stderr
    if args.jobs is not None and args.jobs < 0:
        raise KdhError(f"--jobs must be 0 (in this process) or more, got {args.jobs}")
    if args.timeout is not None and not (math.isfinite(args.timeout) and args.timeout > 0):
        raise KdhError(f"--timeout must be a positive finite number of seconds, got {args.timeout}")
    if args.scheduler is not None and not args.scheduler.strip():
        raise KdhError("--scheduler needs an address, e.g. tcp://10.0.0.5:8786 (got an empty string)")
    if args.dask_local is not None and args.dask_local < 1:
        raise KdhError(f"--dask-local needs at least 1 worker thread, got {args.dask_local}")
    if args.jobs is not None and (args.scheduler or args.dask_local):
        raise KdhError("--jobs sets local worker processes; with --scheduler or --dask-local the Dask workers "
                       "run the jobs (give --dask-local N for N of them)")
    if args.resume and args.overwrite:
        raise KdhError("--resume and --overwrite contradict each other: choose one")
    pool = None
    if not (args.scheduler or args.dask_local) and args.jobs != 0:
        # the helpers import while the jobs are read and checked; run_batch closes them
        pool = batch.LocalPool(args.jobs or os.cpu_count() or 1).launch([args.kind] if args.kind else [])
    try:
        return run_batch_jobs(args, out, err, pool)
    except BaseException:
        if pool is not None:
            pool.kill()         # not waited for: a refused input is said at once
        raise


def run_batch_jobs(args, out, err, pool):
    """Load, check and run the jobs of ``args``, then print the summary.

    Parameters
    ----------
    args : argparse.Namespace
    out, err : text file
    pool : LocalPool or None
        Helpers launched beforehand (None: Dask, or in this process).

    Returns
    -------
    int
        The exit code.
    """
    jobs, specs = batch.load_jobs(args.inputs, kind=args.kind, allow_code=args.allow_code,
                                  allow_rules=args.allow_rules)
    inputs = [find_task(item) for item in args.inputs]
    check_batch_paths(args.out, args.summary, inputs, jobs)        # before any job runs
    if args.timeout is not None:
        for job in jobs:
            job["timeout"] = args.timeout
    if args.jobs == 0 and any("timeout" in j for j in jobs):
        print("kdh-plan batch: note: --jobs 0 runs in this process and cannot stop a job at its time limit",
              file=err)
    client = cluster = None
    if args.scheduler or args.dask_local:
        client, cluster = batch.dask_client(args.scheduler, args.dask_local, threads=True)
    try:
        counts = batch.run_batch(jobs, args.out, workers=args.jobs, client=client, resume=args.resume,
                                 overwrite=args.overwrite,
                                 progress=not (args.no_progress or getattr(args, "quiet", False)), stream=err,
                                 unreadable=(unreadable := []), pool=pool, summaries=(streamed := {}))
    except batch.BatchInterrupted as exc:
        print(f"kdh-plan batch: {exc}", file=err)
        return 128 + exc.signum
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    if unreadable:
        print(f"kdh-plan batch: note: {args.out}: {batch.describe_skipped(unreadable)} (dropped; "
              f"their jobs run again)", file=err)
    print(f"{counts['total']} job(s): {counts['skipped']} already recorded, {counts['ran']} run "
          f"({counts['ok']} ok, {counts['error']} error, {counts['timeout']} timeout) -> {args.out}", file=out)
    write_summary(jobs, specs, args.out, args.summary, out, streamed)
    return 0 if counts["error"] == counts["timeout"] == 0 else 1


def write_summary(jobs, specs, results_path, csv_path, out, streamed=None):
    """The summary of this batch's jobs as recorded in ``results_path`` (one record per job).

    Parameters
    ----------
    jobs : list of dict
    specs : list of SweepSpec
    results_path : str or Path
    csv_path : str or Path or None
        Also write the table as CSV (and its plot beside it).
    out : text file
    streamed : dict or None
        Job hash -> slim record of the jobs this run ran (their lines are then not decoded again).

    Returns
    -------
    list of dict
        The summary rows.

    Raises
    ------
    KdhError
        The CSV or the plot cannot be written.
    """
    hashes = {j["hash"] for j in jobs}
    figures = next((s.figures for s in specs if s.figures), None)
    records = list(batch.summary_records(results_path, hashes, figures, streamed))
    keys = [k for k, values in (("kind", {j["kind"] for j in jobs}), ("task", {j["data"].get("task") for j in jobs}))
            if len(values) > 1]                      # a batch of several kinds or tasks: one row each
    for j in jobs:
        keys += [k for k in j["params"] if k not in keys]
    rows, figures = batch.summarize(records, keys, figures)
    shown = rows[:60]
    print(batch.format_table(shown, keys, figures), file=out)
    print(batch.table_legend(figures), file=out)
    if len(rows) > len(shown):
        print(f"... ({len(rows) - len(shown)} more rows; see --summary CSV)", file=out)
    threshold = next((s.threshold for s in specs if s.threshold), None)
    if threshold is None:
        numeric = [k for k in keys if rows and all(isinstance(r[k], (int, float)) and not isinstance(r[k], bool)
                                                   for r in rows)]
        threshold = numeric[0] if len(numeric) == 1 else None
    if threshold is not None:
        report_threshold(records, rows, keys, threshold, out)
    if csv_path:
        try:
            path = batch.write_csv(rows, keys, figures, csv_path)
            png = batch.plot_summary(rows, keys, figures, Path(csv_path).with_suffix(".png"))
        except OSError as exc:
            raise KdhError(f"cannot write the summary {csv_path}: {exc.strerror or exc}; the results are kept in "
                           f"{results_path}") from None
        print(f"summary: {path}" + (f", {png}" if png else " (no plot: matplotlib is not installed)"), file=out)
    return rows


MAX_THRESHOLD_LINES = 10


def report_threshold(records, rows, keys, key, out):
    """The smallest value of ``key`` at which every job succeeds, per setting of the other keys; for a
    random sample (one job per setting) the success rate in bins of ``key`` instead.

    Parameters
    ----------
    records : list of dict
        Slim records of the batch.
    rows : list of dict
        Rows of ``summarize``.
    keys : list of str
    key : str
        The threshold key.
    out : text file
    """
    found = batch.thresholds(rows, keys, key)
    if len(found) > 1 and all(t["values"] == 1 for t in found):
        ok = [r["params"][key] for r in records if batch.record_success(r) and key in r.get("params", {})]
        print(f"success rate against {key} (a random sample: {len(records)} jobs in bins)", file=out)
        for b in batch.binned_success(records, key):
            print(f"  [{b['lo']:.4g}, {b['hi']:.4g}]: {b['n']:4d} jobs, success rate {b['success_rate']:.2f}",
                  file=out)
        print(f"smallest {key} of a successful job: {min(ok):g}" if ok else "no job succeeds", file=out)
        return
    for t in found[:MAX_THRESHOLD_LINES]:
        at = ", ".join(f"{k}={batch.format_value(v)}" for k, v in t["others"].items())
        at = f" (at {at})" if at else ""
        if t["smallest_success"] is None:
            print(f"no value of {key} succeeds{at}", file=out)
        else:
            note = "" if t["monotone"] else f"; but {t['largest_failure']:g} above it fails (not monotone)"
            print(f"smallest {key} at which every job succeeds{at}: {t['smallest_success']:g}{note}", file=out)
    if len(found) > MAX_THRESHOLD_LINES:
        print(f"... ({len(found) - MAX_THRESHOLD_LINES} more settings of the other keys; see --summary CSV)",
              file=out)
