"""Bench case ``forces``: the force simulator's sweep and the force area's extreme points, each against a
baseline measured in the same run."""
from __future__ import annotations

import time

import numpy as np

from kdh_kb.bench.runner import bench_case, best_time
from kdh_kb.resources import find_task


def extreme_rows_by_elimination(V, rtol=1e-9):
    """The plain exact method, as baseline: each row in turn is tested by an LP against the rows still kept
    (unit columns) and dropped when it lies in their hull.

    A dropped row lies in the hull of the rows kept, so their hull stays the whole hull; of two near-twin
    vertices the first is dropped and the second kept (a test of every row against all the others would
    drop both and lose the corner).

    Parameters
    ----------
    V : (K, d) array
        Distinct rows.
    rtol : float
        L1 distance (unit columns) above which a row is outside the hull of the others.

    Returns
    -------
    (E, d) array
        The rows kept, in order.
    """
    from kdh_kb.math.hull import l1_distance_to_hull

    scale = np.abs(V).max(axis=0)
    scale[scale == 0] = 1.0
    Vs = V / scale
    keep = np.ones(len(V), bool)
    for k in range(len(V)):
        keep[k] = False
        keep[k] = l1_distance_to_hull(Vs[keep], Vs[k]) > rtol
    return V[keep]


@bench_case("forces")
def bench_forces(quick=False):
    """Peg sweep (kdh-plan forces) per state, and the extreme points of its wrench cloud (qhull candidates
    confirmed by LP, kdh_kb.math.hull) against an LP test of each row against the rows still kept, same cloud.

    Parameters
    ----------
    quick : bool
        Thin the distinct wrenches to about 150 rows.

    Returns
    -------
    list of dict
        Bench rows: the sweep (s, with ``per_state_us``) and the extreme points against elimination by LP
        (ms).
    """
    from kdh_kb.documents import forces as F
    from kdh_kb.io.taskfile import load_task
    from kdh_kb.math.hull import extreme_rows, unique_rows

    task = load_task(find_task("peg_in_hole"))
    t0 = time.perf_counter()
    _, _, res = F.simulate_task(task)
    t_sweep = time.perf_counter() - t0
    W = unique_rows(res.wrenches)
    if quick:
        W = W[:: max(1, len(W) // 150)]
    t_hull = best_time(lambda: extreme_rows(W), repeat=3)
    t_lp = best_time(lambda: extreme_rows_by_elimination(W), repeat=1, number=1)
    n_hull, n_lp = len(extreme_rows(W)), len(extreme_rows_by_elimination(W))
    return [
        {"what": f"peg sweep: {len(res.runs)} runs, {len(res.wrenches)} quasi-static states", "value": t_sweep,
         "unit": "s", "per_state_us": t_sweep / len(res.wrenches) * 1e6},
        {"what": f"extreme points of {len(W)} distinct wrenches ({n_hull} rows; elimination by LP keeps {n_lp})",
         "value": t_hull * 1e3, "unit": "ms", "baseline": t_lp * 1e3,
         "baseline_what": "rows eliminated one by one by LP", "ratio": t_lp / t_hull},
    ]
