"""Bench case ``plan``: the peg plan through the CLIPS knowledge base, its engine share and peak memory.

Baseline, measured in the same run: the same numeric helpers driven by a plain Python loop (the section 5
algorithms written out, no rule engine), so the ratio is the price of the knowledge base.
"""
from __future__ import annotations

import resource
import time
import tracemalloc

from kdh_kb.bench.runner import bench_case, best_time
from kdh_kb.planning.grasp_planning import PlanningProblem
from kdh_kb.resources import find_task


def range_success(p, sid):
    """Rule 3 with the default readings (mean range force, printed success test), written out in Python.

    Parameters
    ----------
    p : PlanningProblem
    sid : int
        A search id; its ``success`` is set.

    Returns
    -------
    bool
        Whether the range force was formed and its min Psi exceeds 0 (stability) or the search's
        threshold (security).
    """
    s = p.searches[sid]
    s.success = bool(p.range_force(sid, "mean") and s.psi > (0.0 if s.kind == "stability" else s.threshold))
    return s.success


def plain_plan(grasp, W, settings):
    """Section 5 without CLIPS: most stable force, interval, bisection with the most secure force.

    Parameters
    ----------
    grasp : Grasp
    W : (K, 6) array
        The force area's vertices (object frame).
    settings : dict
        The planner settings (``omega0``, ``eps0``, ``interval_when_unstable``, ...).

    Returns
    -------
    p : PlanningProblem
    best : int
        The search that gives f_h,opt (0: none).
    """
    p = PlanningProblem(grasp, W, settings)
    p.map_forward()
    p.enumerate_applicable()
    sid = p.single_search("stability", float(p.settings["omega0"]))
    ok = range_success(p, sid)
    best = sid if ok else 0
    hi = p.searches[sid].psi if ok else p.best_single_stability()
    lo = 0.0
    while hi - lo >= p.settings["eps0"] and (ok or p.settings["interval_when_unstable"]) and hi > 0:
        mid = (lo + hi) / 2.0
        s = p.single_search("security", mid)
        if range_success(p, s):
            hi, best = mid, s
        else:
            lo = mid
    return p, best


@bench_case("plan")
def bench_plan(quick=False):
    """Rule-based peg plan (CLIPS + numpy): total time, rule-engine share, peak memory; baseline the same
    helpers driven by a plain Python loop.

    Parameters
    ----------
    quick : bool
        2 rounds instead of 5.

    Returns
    -------
    list of dict
        Bench rows: the plan against the plain loop (ms), the engine's and the set-up's times and shares,
        rules fired, memory.
    """
    from kdh_kb.io.taskfile import load_task
    from kdh_kb.knowledge.planner import plan_task

    task = load_task(find_task("peg_in_hole"))
    repeat = 2 if quick else 5
    results = []
    t_rules = best_time(lambda: results.append(plan_task(task)), repeat=repeat, number=1)
    settings = task.planner.settings()
    t_plain = best_time(lambda: plain_plan(task.grasp, task.force_area.vertices, settings), repeat=repeat, number=1)
    best = min(results, key=lambda r: r.time_total)
    tracemalloc.start()
    t0 = time.perf_counter()
    plan_task(task)
    t_traced = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0    # kB on Linux
    return [
        {"what": "peg plan, CLIPS-driven (64 vertices, eps0 0.01)", "value": t_rules * 1e3, "unit": "ms",
         "baseline": t_plain * 1e3, "baseline_what": "same helpers, plain Python loop", "ratio": t_plain / t_rules},
        {"what": "time inside the rule engine (not in helpers)", "value": best.time_engine * 1e3, "unit": "ms"},
        {"what": "CLIPS environment + loading rules/*.clp", "value": best.time_setup * 1e3, "unit": "ms"},
        {"what": "rule-engine share of the plan (run + setup)",
         "value": 100.0 * (best.time_engine + best.time_setup) / best.time_total, "unit": "%"},
        {"what": "rule-engine share of the plan (run only)", "value": 100.0 * best.time_engine / best.time_total,
         "unit": "%"},
        {"what": "rules fired / applicable grasp forces", "value": best.rules_fired, "unit": f"/ {best.n_candidates}"},
        {"what": "peak traced memory of one plan (tracemalloc)", "value": peak / 2**20, "unit": "MB"},
        {"what": "process peak RSS (ru_maxrss)", "value": rss, "unit": "MB"},
        {"what": "one plan under tracemalloc", "value": t_traced * 1e3, "unit": "ms"},
    ]
