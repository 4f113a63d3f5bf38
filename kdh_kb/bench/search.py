"""``kdh-plan bench --case parallel-search``: section 8's parallel Hooke-Jeeves against its baselines.

Rows, all measured in the same run: the vectorised multi-start search against the same starts searched
one after another; 2 worker processes against 1 (pools started and warmed before the clock runs); a
local Dask cluster against the process pool; and on a seeded random max-min problem (ndim 6) how the
best value approaches the exact LP optimum as the number of starts grows, with the time per 100 starts.
"""
from __future__ import annotations

import time

import numpy as np

from kdh_kb.batch.jobs import BatchError
from kdh_kb.bench.runner import bench_case
from kdh_kb.resources import find_task


def _peg_rows():
    from kdh_kb.io.taskfile import load_task
    from kdh_kb.optimization.constraints import constraint_system, lambda_system, robust_rhs, row_scales

    task = load_task(find_task("peg_in_hole"))
    cs = constraint_system(task.grasp)
    A, B = lambda_system(task.grasp, task.force_area.vertices, cs)
    b, _ = robust_rhs(B)
    return A, b, row_scales(A, b, "geometric", cs.H)


def random_max_min(seed, ndim=6, rows=60):
    """A seeded max-min problem d(x) = min_j (a_j x - b_j)/|a_j| with a bounded optimum near the origin."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(rows, ndim))
    return A, rng.normal(size=rows) - 3.0, np.linalg.norm(A, axis=1)


def _best_of(fn, rounds):
    best, out = np.inf, None
    for _ in range(rounds):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _vectorised_vs_serial(A, b, s, R, n, rounds):
    from kdh_kb.optimization.constraints import margin_function
    from kdh_kb.optimization.hooke_jeeves import hooke_jeeves
    from kdh_kb.optimization.hooke_jeeves_batch import MarginRows, hooke_jeeves_many, scaled_rows

    A_s, b_s = scaled_rows(A, b, s)
    X0 = np.random.default_rng(0).uniform(-R, R, size=(n, A.shape[1]))
    kw = dict(step=R / 4, tol=1e-9 * R, max_iter=5000)
    f = margin_function(A, b, s)
    t_serial, ends = _best_of(lambda: [hooke_jeeves(f, x0, **kw).value for x0 in X0], rounds)
    t_many, many = _best_of(lambda: hooke_jeeves_many(MarginRows(A_s, b_s), X0, **kw), rounds)
    same = bool(np.allclose(ends, many.value, rtol=1e-9, atol=0))
    return {"what": f"peg: {n} starts, vectorised in one call (vs one after another; same end values: {same})",
            "value": t_many * 1e3, "unit": "ms", "baseline": t_serial * 1e3,
            "baseline_what": f"{n} serial Hooke-Jeeves runs", "ratio": t_serial / t_many}


def _pools(A, b, s, R, n, rounds, label="peg", max_iter=5000):
    """2 worker processes against 1 on the same n starts (pools started and warmed before the clock)."""
    from kdh_kb.optimization.parallel_search import parallel_hooke_jeeves, process_pool

    kw = dict(center=np.zeros(A.shape[1]), half_width=R, starts=n, seed=0, max_iter=max_iter)
    t, v = {}, {}
    for k in (1, 2):
        pool = process_pool(k)
        parallel_hooke_jeeves(A, b, s, pool=pool, workers=k, **kw)            # warm: imports, first task
        t[k], out = _best_of(lambda p=pool, k=k: parallel_hooke_jeeves(A, b, s, pool=p, workers=k, **kw), rounds)
        v[k] = out["value"]
    row = {"what": f"{label}: {n} starts, 2 worker processes (vs 1; same answer: {v[1] == v[2]})",
           "value": t[2] * 1e3, "unit": "ms", "baseline": t[1] * 1e3, "baseline_what": "1 worker process",
           "ratio": t[1] / t[2]}
    return row, t[2], v[2]


def _dask(A, b, s, R, n, rounds, t_pool, v_pool, label="peg", max_iter=5000):
    """A local Dask cluster of 2 processes against the 2-process pool on the same n starts."""
    from kdh_kb.optimization.parallel_search import parallel_hooke_jeeves
    try:
        from kdh_kb.batch.backends import dask_client

        client, cluster = dask_client(local=2)
    except BatchError as exc:     # the dask extra is missing: say so, run the rest
        return {"what": f"Dask: skipped ({exc})", "value": float("nan"), "unit": "-"}
    kw = dict(center=np.zeros(A.shape[1]), half_width=R, starts=n, seed=0, max_iter=max_iter, workers=2)
    try:
        parallel_hooke_jeeves(A, b, s, client=client, **kw)
        t_dask, out = _best_of(lambda: parallel_hooke_jeeves(A, b, s, client=client, **kw), rounds)
    finally:
        client.close()
        cluster.close()
    return {"what": f"{label}: {n} starts, local Dask cluster of 2 processes (vs the 2-process pool; same answer: "
                    f"{out['value'] == v_pool})", "value": t_dask * 1e3, "unit": "ms", "baseline": t_pool * 1e3,
            "baseline_what": "2-process pool", "ratio": t_pool / t_dask}


def _approach_table(quick):
    from kdh_kb.optimization.lp import margin_lp
    from kdh_kb.optimization.parallel_search import parallel_hooke_jeeves

    A, b, s = random_max_min(11)
    opt = float(margin_lp(A, b, s).solve()[1][-1])
    rows = []
    for n in ((16, 64, 256) if quick else (16, 64, 256, 1024)):
        t0 = time.perf_counter()
        out = parallel_hooke_jeeves(A, b, s, center=np.zeros(6), half_width=5.0, starts=n, seed=3, workers=1,
                                    optimum=opt, max_iter=1000)
        dt = time.perf_counter() - t0
        rows.append({"what": f"random ndim 6, LP optimum {opt:.6g}: gap of the best of {out['starts']} starts "
                             f"({out['stalled']} stalled; {dt / out['starts'] * 100 * 1e3:.0f} ms per 100 starts)",
                     "value": out["gap"], "unit": "-"})
    return rows


@bench_case("parallel-search")
def bench_parallel_search(quick=False):
    """Section 8's parallel Hooke-Jeeves: the vectorised search of many starts against serial runs, 2 worker
    processes against 1, Dask against the process pool, and the gap to the LP optimum as starts grow."""
    A, b, s = _peg_rows()
    norms = np.linalg.norm(A, axis=1)
    R = float(np.max(np.abs(b) / np.where(norms > 0, norms, np.inf)))     # the farthest row plane: the box
    rounds = 1 if quick else 3
    rows = [_vectorised_vs_serial(A, b, s, R, 32, rounds)]
    rows.append(_pools(A, b, s, R, 32, rounds)[0])
    # a search large enough for processes to pay: the random problem, many starts
    A6, b6, s6 = random_max_min(11)
    n = 128 if quick else 1024
    row, t_pool, v_pool = _pools(A6, b6, s6, 5.0, n, 1, "random ndim 6", max_iter=1000)
    rows += [row, _dask(A6, b6, s6, 5.0, n, 1, t_pool, v_pool, "random ndim 6", max_iter=1000)]
    from kdh_kb.optimization.parallel_search import close_pools

    close_pools()
    rows += _approach_table(quick)
    return rows
