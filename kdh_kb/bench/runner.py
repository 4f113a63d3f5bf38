"""``kdh-plan bench``: the home of every benchmark.

Each case measures the project's code and a baseline *in the same run* and reports the ratio, so the
numbers mean something on a shared, noisy machine.  A case is a function registered with
``@bench_case(name)`` that returns a list of rows (dicts with at least ``what``, ``value``, ``unit``,
and where it applies ``baseline`` and ``ratio``).  Cases live next to the code they measure and are
imported through ``CASE_MODULES``.
"""
from __future__ import annotations

import importlib
import json
import sys
import time

import numpy as np

from kdh_kb import progress
from kdh_kb.resources import find_task

CASES = {}
CASE_MODULES = ["kdh_kb.bench.runner", "kdh_kb.bench.batch", "kdh_kb.bench.optimize",
                "kdh_kb.bench.plan", "kdh_kb.bench.motion", "kdh_kb.bench.plots",
                "kdh_kb.bench.forces", "kdh_kb.bench.physics", "kdh_kb.bench.hands", "kdh_kb.bench.search",
                "kdh_kb.bench.plan_scaling",
                "kdh_kb.bench.startup"]


def bench_case(name):
    """Register the decorated function as the bench case ``name`` (in ``CASES``).

    Parameters
    ----------
    name : str
        The case's name for ``kdh-plan bench --case``.

    Returns
    -------
    callable
        The decorator; it returns the function unchanged.
    """
    def deco(fn):
        CASES[name] = fn
        return fn
    return deco


def best_time(fn, repeat=5, number=None, min_time=0.05):
    """Best per-call wall time over ``repeat`` rounds (each round long enough to be measurable).

    Parameters
    ----------
    fn : callable
        Called with no arguments.
    repeat : int
        Rounds; the best one counts.
    number : int or None
        Calls per round; None: doubled from 1 until a round takes ``min_time`` (at most 2**20 calls).
    min_time : float
        Seconds a round should last when ``number`` is chosen.

    Returns
    -------
    float
        Seconds per call.
    """
    if number is None:
        number, t = 1, 0.0
        while True:
            t0 = time.perf_counter()
            for _ in range(number):
                fn()
            t = time.perf_counter() - t0
            if t >= min_time or number >= 1 << 20:
                break
            number *= 2
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


@bench_case("statics")
def bench_statics(quick=False):
    """f_p = -G* w_ext and tau = D f_p for the peg's 64 vertices: one vectorised call vs a per-vertex
    least-squares loop (the plain way), same run.

    Parameters
    ----------
    quick : bool
        Not read: the case is short either way.

    Returns
    -------
    list of dict
        One bench row (``what``, ``value`` in us, ``unit``, ``baseline``, ``baseline_what``, ``ratio``).
    """
    from kdh_kb.io.taskfile import load_task

    task = load_task(find_task("peg_in_hole"))
    g, W = task.grasp, task.force_area.vertices

    def ours():
        F = g.manipulation_force(W)
        return g.joint_torques(F)

    def baseline():
        out = []
        for w in W:
            f = np.linalg.lstsq(g.G, -w, rcond=None)[0]
            out.append(g.D @ f)
        return out

    t_ours, t_base = best_time(ours), best_time(baseline)
    return [{"what": "f_p and tau for 64 vertices", "value": t_ours * 1e6, "unit": "us",
             "baseline": t_base * 1e6, "baseline_what": "per-vertex lstsq loop", "ratio": t_base / t_ours}]


def register(sub):
    """Add the ``bench`` command (``--case``, ``--list``, ``--quick``, ``--json``) to the command parsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-parsers of ``kdh-plan``.
    """
    p = sub.add_parser("bench", help="benchmarks, each against a baseline measured in the same run")
    p.add_argument("--case", action="append",
                   help="run only this case; repeat for several (default: every case; --list names them)")
    p.add_argument("--list", action="store_true", help="list the cases")
    p.add_argument("--quick", action="store_true", help="fewer repeats (for a smoke test)")
    p.add_argument("--json", action="store_true", help="print the rows as one JSON document")
    p.set_defaults(func=run_bench)


def load_cases():
    """Import every module of ``CASE_MODULES``, so that their cases register themselves.

    Returns
    -------
    dict of str to callable
        ``CASES``: name -> case function.
    """
    for m in CASE_MODULES:
        importlib.import_module(m)
    return CASES


TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}


def against_baseline(row):
    """The row against its baseline in one direction: "N x faster" or "N x slower" (times: baseline/value;
    rates per second: value/baseline); another kind of figure keeps the case's own ratio.

    Parameters
    ----------
    row : dict
        A bench row (``value``, ``unit``, optional ``baseline`` and ``ratio``).

    Returns
    -------
    str
        Empty when the row has neither a baseline nor a ratio.
    """
    value, base = row.get("value"), row.get("baseline")
    if base is not None and value and base and row["unit"] in TIME_UNITS:
        speed = base / value
    elif base is not None and value and base and row["unit"].endswith("/s"):
        speed = value / base
    elif "ratio" in row:
        return f"ratio {row['ratio']:.3g}"
    else:
        return ""
    return f"{speed:.3g}x faster than the baseline" if speed >= 1 else f"{1 / speed:.3g}x slower than the baseline"


def run_bench(args):
    """``kdh-plan bench``: list the cases, or run the chosen ones and print their rows (or one JSON document).

    A case whose optional extra is missing is skipped with a line on stderr; the others still run.

    Parameters
    ----------
    args : argparse.Namespace
        ``case`` (list of names or None: all), ``list``, ``quick``, ``json``.

    Returns
    -------
    int
        0.

    Raises
    ------
    KdhError
        For an unknown case name.
    """
    from kdh_kb.errors import KdhError, MissingExtraError

    cases = load_cases()
    if args.list:
        for name, fn in cases.items():
            summary = " ".join((fn.__doc__ or "").strip().split("\n\n")[0].split())   # the first paragraph
            print(f"{name}: {summary}")
        return 0
    names = args.case or list(cases)
    unknown = [n for n in names if n not in cases]
    if unknown:
        raise KdhError(f"unknown bench case(s) {unknown}; known: {sorted(cases)}")
    results, skipped = {}, {}
    for i, name in enumerate(names):
        progress.note(f"bench: case {i + 1} of {len(names)}: {name}")
        try:
            rows = cases[name](quick=args.quick)
        except MissingExtraError as exc:      # say so and run the rest
            skipped[name] = str(exc)
            print(f"kdh-plan bench: skipped case {name}: {exc}", file=sys.stderr, flush=True)
            continue
        results[name] = rows
        if not args.json:
            for r in rows:
                line = f"{name:>12} | {r['what']}: {r['value']:.4g} {r['unit']}"
                if "baseline" in r:
                    line += f" | baseline ({r.get('baseline_what', '')}) {r['baseline']:.4g} {r['unit']}"
                compared = against_baseline(r)
                if compared:
                    line += f" | {compared}"
                print(line, flush=True)
    if skipped and args.json:
        results["skipped"] = skipped
    if args.json:
        from kdh_kb.documents.contract import jsonable
        print(json.dumps(jsonable(results), indent=1))
    return 0
