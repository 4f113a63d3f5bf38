"""Bench case ``forces``: the force simulator's sweep and the force area's hull, each against a baseline
measured in the same run."""
from __future__ import annotations

import time

from kdh_kb.bench.runner import bench_case, best_time
from kdh_kb.resources import find_task


@bench_case("forces")
def bench_forces(quick=False):
    """Peg sweep (kdh-plan forces) per state, and hull vertices by qhull in the cloud's affine subspace vs
    the foundation's LP extreme-point test (taskfile.extreme_rows), same wrench cloud."""
    from kdh_kb.documents import forces as F
    from kdh_kb.io.taskfile import extreme_rows, load_task, unique_rows

    task = load_task(find_task("peg_in_hole"))
    t0 = time.perf_counter()
    _, _, res = F.simulate_task(task)
    t_sweep = time.perf_counter() - t0
    W = unique_rows(res.wrenches)
    if quick:
        W = W[:: max(1, len(W) // 150)]
    t_hull = best_time(lambda: F.hull_vertices(W), repeat=3)
    t_lp = best_time(lambda: extreme_rows(W), repeat=1, number=1)
    n_hull, n_lp = len(F.hull_vertices(W)), len(extreme_rows(W))   # qhull may keep a few boundary points
    return [
        {"what": f"peg sweep: {len(res.runs)} runs, {len(res.wrenches)} quasi-static states", "value": t_sweep,
         "unit": "s", "per_state_us": t_sweep / len(res.wrenches) * 1e6},
        {"what": f"hull vertices of {len(W)} distinct wrenches (qhull {n_hull} rows, LP {n_lp})",
         "value": t_hull * 1e3, "unit": "ms", "baseline": t_lp * 1e3,
         "baseline_what": "LP extreme-point test per row", "ratio": t_lp / t_hull},
    ]
