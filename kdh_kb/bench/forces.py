"""Bench case ``forces``: the force simulator's sweep and the force area's extreme points, each against a
baseline measured in the same run."""
from __future__ import annotations

import time

import numpy as np

from kdh_kb.bench.runner import bench_case, best_time
from kdh_kb.resources import find_task


def extreme_rows_per_row_lp(V, rtol=1e-9):
    """The plain method, as baseline: every row tested by an LP against all the other rows (unit columns).

    Parameters
    ----------
    V : (K, 6) array
        Distinct rows.
    rtol : float
        A row whose L1 distance to the hull of the others (columns scaled by their largest |value|) is
        above this is extreme.

    Returns
    -------
    (E, 6) array
        The extreme rows, in their order in ``V``.
    """
    from kdh_kb.math.hull import l1_distance_to_hull

    scale = np.abs(V).max(axis=0)
    scale[scale == 0] = 1.0
    Vs = V / scale
    return V[[k for k in range(len(V)) if l1_distance_to_hull(np.delete(Vs, k, axis=0), Vs[k]) > rtol]]


@bench_case("forces")
def bench_forces(quick=False):
    """Peg sweep (kdh-plan forces) per state, and the extreme points of its wrench cloud (qhull candidates
    confirmed by LP, kdh_kb.math.hull) against an LP test of every row, same cloud.

    Parameters
    ----------
    quick : bool
        Thin the distinct wrenches to about 150 rows.

    Returns
    -------
    list of dict
        Bench rows: the sweep (s, with ``per_state_us``) and the extreme points against the per-row LP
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
    t_lp = best_time(lambda: extreme_rows_per_row_lp(W), repeat=1, number=1)
    n_hull, n_lp = len(extreme_rows(W)), len(extreme_rows_per_row_lp(W))
    return [
        {"what": f"peg sweep: {len(res.runs)} runs, {len(res.wrenches)} quasi-static states", "value": t_sweep,
         "unit": "s", "per_state_us": t_sweep / len(res.wrenches) * 1e6},
        {"what": f"extreme points of {len(W)} distinct wrenches ({n_hull} rows; the per-row LP finds {n_lp})",
         "value": t_hull * 1e3, "unit": "ms", "baseline": t_lp * 1e3,
         "baseline_what": "LP extreme-point test of every row", "ratio": t_lp / t_hull},
    ]
