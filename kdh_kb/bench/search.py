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
    """A seeded max-min problem d(x) = min_j (a_j x - b_j)/|a_j| with a bounded optimum near the origin.

    Parameters
    ----------
    seed : int
        The seed of the rows.
    ndim : int
        The number of unknowns.
    rows : int
        The number of rows.

    Returns
    -------
    tuple of ((rows, ndim) array, (rows,) array, (rows,) array)
        A, b and the scales |a_j|.
    """
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(rows, ndim))
    return A, rng.normal(size=rows) - 3.0, np.linalg.norm(A, axis=1)


def _best_of(fn, rounds, clock=time.perf_counter):
    best, out = np.inf, None
    for _ in range(rounds):
        t0 = clock()
        out = fn()
        best = min(best, clock() - t0)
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


def _compiled_vs_vectorised(A, b, s, R, n, rounds):
    """The compiled kernel against the vectorised numpy search on the same n starts, in this process."""
    from kdh_kb.optimization.hooke_jeeves_batch import MarginRows, hooke_jeeves_many, scaled_rows
    from kdh_kb.optimization.hooke_jeeves_kernel import hooke_jeeves_compiled

    A_s, b_s = scaled_rows(A, b, s)
    X0 = np.random.default_rng(0).uniform(-R, R, size=(n, A.shape[1]))
    kw = dict(step=R / 4, tol=1e-9 * R, max_iter=5000)
    hooke_jeeves_compiled(A_s, b_s, X0[:1], **kw)               # compiled (or loaded from the cache) first
    t_many, many = _best_of(lambda: hooke_jeeves_many(MarginRows(A_s, b_s), X0, **kw), rounds)
    t_comp, comp = _best_of(lambda: hooke_jeeves_compiled(A_s, b_s, X0, **kw), rounds + 2)
    same = bool(np.array_equal(comp.x, many.x) and np.array_equal(comp.value, many.value))
    return {"what": f"peg: {n} starts, the compiled (numba) kernel in one call (vs the vectorised numpy search; "
                    f"the same end points, bit for bit: {same})",
            "value": t_comp * 1e3, "unit": "ms", "baseline": t_many * 1e3, "baseline_what": "vectorised numpy",
            "ratio": t_many / t_comp}


def _here_or_processes(A, b, s, R, sizes, rounds):
    """The search in this process against 2 warm worker processes for growing numbers of peg starts: where
    the processes overtake (``IN_PROCESS_BELOW``, the default with no worker count, is set from it)."""
    from kdh_kb.optimization.parallel_search import parallel_hooke_jeeves, process_pool, search_size

    rows = []
    for n in sizes:
        def search(where, starts=n, budget=5000):
            return lambda: parallel_hooke_jeeves(A, b, s, center=np.zeros(A.shape[1]), half_width=R, seed=0,
                                                 starts=starts, max_iter=budget, **where)

        where = {"here": dict(workers=1), 2: dict(pool=process_pool(2), workers=2)}
        t, out = _interleaved({k: search(w) for k, w in where.items()},
                              {k: search(w, starts=1, budget=1) for k, w in where.items()}, rounds)
        size = search_size(out["here"]["starts"], np.shape(A[s > 0]))
        rows.append({"what": f"peg: {n} starts (size {size}), 2 warm worker processes (vs this process)",
                     "value": t[2] * 1e3, "unit": "ms", "baseline": t["here"] * 1e3,
                     "baseline_what": "this process", "ratio": t["here"] / t[2]})
    return rows


def _per_vertex(n_vertices, rounds):
    """Per-vertex mode on the peg: whole vertices to each of 2 warm worker processes against this process."""
    from kdh_kb.io.taskfile import load_task
    from kdh_kb.optimization.optimize import optimize

    task = load_task(find_task("peg_in_hole"))
    g, W = task.grasp, task.force_area.vertices[:n_vertices]

    def run(workers, vertices=W):
        return lambda: optimize(g, vertices, solver="parallel-hooke-jeeves", mode="per-vertex", workers=workers)

    t, out = _interleaved({1: run(1), 2: run(2)}, {2: run(2, W[:2])}, rounds)
    same = bool(np.array_equal(out[1].lam, out[2].lam))
    return {"what": f"peg, per-vertex mode ({len(W)} vertices, 8 starts each): whole vertices to 2 warm worker "
                    f"processes (vs this process; the same lambdas: {same})",
            "value": t[2] * 1e3, "unit": "ms", "baseline": t[1] * 1e3, "baseline_what": "this process",
            "ratio": t[1] / t[2]}


def _where_the_time_goes(A, b, s, R, rounds):
    """The vectorised search's cost split into what every call pays whatever the number of starts (one array
    operation per move: 1 start alone) and what each start adds, and a warm worker's round trip: the ratio
    2 processes can reach on 32 starts is bounded by T(32) / T(16) in one process."""
    from concurrent.futures import ProcessPoolExecutor

    from kdh_kb.optimization.hooke_jeeves_batch import MarginRows, hooke_jeeves_many, scaled_rows
    from kdh_kb.optimization.hooke_jeeves_kernel import available

    F = MarginRows(*scaled_rows(A, b, s))
    X0 = np.random.default_rng(0).uniform(-R, R, size=(32, A.shape[1]))
    kw = dict(step=R / 4, tol=1e-9 * R, max_iter=5000)
    t = {m: _best_of(lambda m=m: hooke_jeeves_many(F, X0[:m], **kw), rounds + 2, time.process_time)[0]
         for m in (1, 16, 32)}        # CPU time: one process's work, less disturbed by others on the cores
    with ProcessPoolExecutor(max_workers=1) as pool:
        pool.submit(int).result()
        t_trip = _best_of(lambda: pool.submit(int).result(), 10)[0]
    bound = _compiled_bound(A, b, s, R, t_trip, rounds) if available() else []
    return bound + [{"what": "peg: the vectorised search of 1 start, CPU time (what every call pays: array operations "
                     "per move whatever the number of starts)",
             "value": t[1] * 1e3, "unit": "ms"},
            {"what": "peg: each further start, CPU time ((T(32) - T(1)) / 31)",
             "value": (t[32] - t[1]) / 31 * 1e3, "unit": "ms"},
            {"what": "peg: a round trip to a warm worker process (an empty task)", "value": t_trip * 1e3, "unit": "ms"},
            {"what": "peg: 16 starts against 32 in one process, CPU time (the most 2 processes can gain on 32 starts)",
             "value": t[16] * 1e3, "unit": "ms", "baseline": t[32] * 1e3, "baseline_what": "32 starts",
             "ratio": t[32] / t[16]}]


def _compiled_bound(A, b, s, R, t_trip, rounds):
    """With the compiled kernel a start costs its own arithmetic, so T(32) / T(16) nears 2; what bounds 2
    processes on 32 starts is the hand-off.  Either half on a worker costs at least the kernel's T(16) plus a
    warm worker's round trip (an empty task, the cheapest hand-off), so 2 processes gain at most
    T(32) / (T(16) + round trip) over this process; a whole search call (cells, seeded starts, the kernel,
    the reduction) adds a fixed cost to both sides, which only lowers the bound (also shown)."""
    from kdh_kb.optimization.hooke_jeeves_batch import scaled_rows
    from kdh_kb.optimization.hooke_jeeves_kernel import hooke_jeeves_compiled
    from kdh_kb.optimization.parallel_search import parallel_hooke_jeeves, region_starts, regions

    A_s, b_s = scaled_rows(A, b, s)
    X0 = np.concatenate(region_starts(regions(np.zeros(A.shape[1]), R, A.shape[1]), 32, 0))     # a call's starts
    hooke_jeeves_compiled(A_s, b_s, X0[:1], step=R / 4, tol=1e-9 * R, max_iter=5000)   # compiled (or loaded) first

    def kernel(n):
        return lambda: hooke_jeeves_compiled(A_s, b_s, X0[:n], step=R / 4, tol=1e-9 * R, max_iter=5000)

    def call(n):
        return lambda: parallel_hooke_jeeves(A, b, s, center=np.zeros(A.shape[1]), half_width=R, seed=0, starts=n,
                                             max_iter=5000, workers=1, kernel="numba")

    k = {n: _best_of(kernel(n), 4 * rounds + 8, time.process_time)[0] for n in (16, 32)}
    c = {n: _best_of(call(n), 4 * rounds + 8, time.process_time)[0] for n in (16, 32)}
    return [{"what": "peg, compiled kernel: 16 starts against 32, the kernel alone, CPU time (a whole search call: "
                     f"{c[16] * 1e3:.3g} ms against {c[32] * 1e3:.3g} ms, {c[32] / c[16]:.2f}x)",
             "value": k[16] * 1e3, "unit": "ms", "baseline": k[32] * 1e3, "baseline_what": "32 starts",
             "ratio": k[32] / k[16]},
            {"what": "peg, compiled kernel: the most 2 processes can gain on 32 starts over this process, "
                     "T(32) / (T(16) + a warm worker's round trip) (with the whole calls' times: "
                     f"{c[32] / (c[16] + t_trip):.2f}x)",
             "value": (k[16] + t_trip) * 1e3, "unit": "ms", "baseline": k[32] * 1e3, "baseline_what": "T(32)",
             "ratio": k[32] / (k[16] + t_trip)}]


def _interleaved(runs, warm, rounds):
    """Best wall time and output of each named run, the runs taken in turn every round (a change in the
    machine's load then touches all of them alike); ``warm`` runs once each first (imports, first task)."""
    for fn in warm.values():
        fn()
    best, out = dict.fromkeys(runs, np.inf), {}
    for _ in range(rounds):
        for key, fn in runs.items():
            t0 = time.perf_counter()
            out[key] = fn()
            best[key] = min(best[key], time.perf_counter() - t0)
    return best, out


def _backends(client, skipped, A, b, s, R, n, rounds, label="peg", max_iter=5000, dask=True, kernel="numpy"):
    """2 worker processes against 1, and a local Dask cluster of 2 processes against the 2-process pool, on
    the same n starts, the pools and the cluster warmed before the clock."""
    from kdh_kb.optimization.parallel_search import parallel_hooke_jeeves, process_pool

    def search(where, starts=n, budget=max_iter):
        return lambda: parallel_hooke_jeeves(A, b, s, center=np.zeros(A.shape[1]), half_width=R, seed=0,
                                             starts=starts, max_iter=budget, kernel=kernel, **where)

    where = {1: dict(pool=process_pool(1), workers=1), 2: dict(pool=process_pool(2), workers=2)}
    if kernel != "numpy":
        label = f"{label}, {kernel} kernel"
    if dask and client is not None:
        where["dask"] = dict(client=client, workers=2)
    t, out = _interleaved({k: search(w) for k, w in where.items()},
                          {k: search(w, starts=1, budget=1) for k, w in where.items()}, rounds)
    same = out[1]["value"] == out[2]["value"]
    rows = [{"what": f"{label}: {n} starts, 2 worker processes (vs 1; same answer: {same})", "value": t[2] * 1e3,
             "unit": "ms", "baseline": t[1] * 1e3, "baseline_what": "1 worker process", "ratio": t[1] / t[2]}]
    if "dask" in where:
        rows.append({"what": f"{label}: {n} starts, local Dask cluster of 2 processes (vs the 2-process pool; same "
                             f"answer: {out['dask']['value'] == out[2]['value']})", "value": t["dask"] * 1e3,
                     "unit": "ms", "baseline": t[2] * 1e3, "baseline_what": "2-process pool",
                     "ratio": t[2] / t["dask"]})
    elif dask:
        rows.append(skipped)
    return rows


def _process_cpu(pids):
    """The CPU time (user and system, s) the processes ``pids`` have used so far."""
    import psutil

    return sum(sum(psutil.Process(pid).cpu_times()[:2]) for pid in pids)


def _cpu_per_search(client, A, b, s, R, n, blocks, per_block=40):
    """The CPU time per search of this process and of the worker processes doing it, local Dask against the
    2-process pool on the same n starts: what each way of handing out the chunks costs, which the load of
    the machine enters less than it enters wall time, though it does enter: Dask's event loops do periodic
    work for as long as a search lasts (blocks of searches, for the 10 ms tick of the counts)."""
    import os

    import psutil

    from kdh_kb.optimization.parallel_search import parallel_hooke_jeeves, process_pool

    def search(where):
        return lambda: parallel_hooke_jeeves(A, b, s, center=np.zeros(A.shape[1]), half_width=R, seed=0, starts=n,
                                             max_iter=5000, **where)

    runs = {"pool": search(dict(pool=process_pool(2), workers=2)), "dask": search(dict(client=client, workers=2))}
    for fn in runs.values():
        fn()                                                       # warm: the workers started, the actors made
    dask = set(client.run(os.getpid).values())
    dask = (dask | {psutil.Process(pid).ppid() for pid in dask}) - {os.getpid()}          # workers and nannies
    pids = {"dask": dask, "pool": {p.pid for p in psutil.Process().children(recursive=True)} - dask}
    cpu = {key: [0.0, 0.0] for key in runs}
    for _ in range(blocks):
        for key, fn in runs.items():
            here, there = time.process_time(), _process_cpu(pids[key])
            for _ in range(per_block):
                fn()
            cpu[key][0] += time.process_time() - here
            cpu[key][1] += _process_cpu(pids[key]) - there
    per = {key: (mine / (blocks * per_block), theirs / (blocks * per_block)) for key, (mine, theirs) in cpu.items()}
    return {"what": f"peg: {n} starts, CPU time per search of this process and its workers, local Dask cluster of "
                    f"2 processes (this process {per['dask'][0] * 1e3:.2f} ms, workers {per['dask'][1] * 1e3:.2f} ms; "
                    f"vs the 2-process pool: {per['pool'][0] * 1e3:.2f} ms and {per['pool'][1] * 1e3:.2f} ms)",
            "value": sum(per["dask"]) * 1e3, "unit": "ms", "baseline": sum(per["pool"]) * 1e3,
            "baseline_what": "2-process pool", "ratio": sum(per["pool"]) / sum(per["dask"])}


def warm_pools_row(A, b, s, center, R, n, rounds):
    """2 warm worker processes against 1 warm worker process on the same n starts: one bench row.

    Both pools are started, and their workers' imports done, by a search of one start before the clock
    runs, so the row times the searches and the hand-off, not the start of the processes.

    Parameters
    ----------
    A, b, s : (r, n_lambda) array, (r,) array, (r,) array
        The margin rows, their right-hand sides and their scales.
    center : (n_lambda,) array
        The centre of the search box.
    R : float
        The half-width of the search box.
    n : int
        The number of starts.
    rounds : int
        Rounds of the interleaved timing (the best is kept).

    Returns
    -------
    dict
        The bench row (what, value and baseline in ms, ratio).
    """
    from kdh_kb.optimization.parallel_search import close_pools, parallel_hooke_jeeves, process_pool

    def search(workers, starts=n, budget=5000):
        return lambda: parallel_hooke_jeeves(A, b, s, center=center, half_width=R, starts=starts, max_iter=budget,
                                             workers=workers, pool=process_pool(workers))

    try:
        t, out = _interleaved({w: search(w) for w in (1, 2)}, {w: search(w, 1, 1) for w in (1, 2)}, rounds)
    finally:
        close_pools()
    one, two = out[1], out[2]
    return {"what": f"parallel Hooke-Jeeves, {one['starts']} starts in {one['regions']} regions, 2 warm worker "
                    f"processes (vs 1 warm worker process; same answer: {one['value'] == two['value']})",
            "value": t[2] * 1e3, "unit": "ms", "baseline": t[1] * 1e3, "baseline_what": "1 warm worker process",
            "ratio": t[1] / t[2]}


def _approach_table(quick, compiled):
    """The best of 16 ... 1024 seeded starts against the LP optimum (each set holds the smaller ones), with the
    time per 100 starts of the numpy kernel (and of the compiled one, when installed: the same gap)."""
    from kdh_kb.optimization.lp import margin_lp
    from kdh_kb.optimization.parallel_search import parallel_hooke_jeeves

    A, b, s = random_max_min(11)
    opt = float(margin_lp(A, b, s).solve()[1][-1])
    if compiled:          # numba imported and the kernel compiled (or loaded from its cache) before the clock
        parallel_hooke_jeeves(A, b, s, center=np.zeros(6), half_width=5.0, starts=1, workers=1, kernel="numba")
    rows = []
    for n in ((16, 64, 256) if quick else (16, 64, 256, 1024)):
        per_100 = {}
        for kernel in ("numpy", "numba") if compiled else ("numpy",):
            t0 = time.perf_counter()
            out = parallel_hooke_jeeves(A, b, s, center=np.zeros(6), half_width=5.0, starts=n, seed=3, workers=1,
                                        optimum=opt, max_iter=1000, kernel=kernel)
            per_100[kernel] = f"{(time.perf_counter() - t0) / out['starts'] * 100 * 1e3:.0f} ms per 100 starts {kernel}"
        rows.append({"what": f"random ndim 6, LP optimum {opt:.6g}: gap of the best of {out['starts']} starts "
                             f"({out['stalled']} stalled, {out['budget_spent']} out of budget; "
                             f"{', '.join(per_100.values())})",
                     "value": out["gap"], "unit": "-"})
    return rows


def _local_dask():
    """A local Dask cluster of 2 processes, or the reason there is none."""
    try:
        from kdh_kb.batch.backends import dask_client

        return dask_client(local=2), None
    except BatchError as exc:     # the dask extra is missing: say so, run the rest
        return (None, None), {"what": f"Dask: skipped ({exc})", "value": float("nan"), "unit": "-"}


@bench_case("parallel-search")
def bench_parallel_search(quick=False):
    """Section 8's parallel Hooke-Jeeves: the vectorised search of many starts against serial runs, where its
    time goes, 2 worker processes against 1 and Dask against the process pool (on the peg and on a search
    large enough for processes to pay), and the gap to the LP optimum as starts grow.

    Parameters
    ----------
    quick : bool
        Fewer rounds and smaller searches.

    Returns
    -------
    list of dict
        The bench rows.
    """
    from kdh_kb.optimization.hooke_jeeves_kernel import available
    from kdh_kb.optimization.parallel_search import close_pools

    A, b, s = _peg_rows()
    norms = np.linalg.norm(A, axis=1)
    R = float(np.max(np.abs(b) / np.where(norms > 0, norms, np.inf)))     # the farthest row plane: the box
    rounds = 1 if quick else 3
    rows = [_vectorised_vs_serial(A, b, s, R, 32, rounds)] + _where_the_time_goes(A, b, s, R, rounds)
    compiled = available()
    if compiled:
        rows.append(_compiled_vs_vectorised(A, b, s, R, 32, rounds))
    else:
        rows.append({"what": 'compiled kernel: skipped (numba is not installed: pip install "kdh_kb[fast]")',
                     "value": float("nan"), "unit": "-"})
    rows += _here_or_processes(A, b, s, R, (32, 64) if quick else (32, 64, 128), rounds + 2)
    rows.append(_per_vertex(16 if quick else 64, rounds))
    (client, cluster), skipped = _local_dask()
    try:
        rows += _backends(client, skipped, A, b, s, R, 32, 4 * rounds + 8)     # searches of ms: many short rounds
        if client is not None:
            rows.append(_cpu_per_search(client, A, b, s, R, 32, 1 if quick else 3))
        if compiled:
            rows += _backends(client, skipped, A, b, s, R, 32, 4 * rounds + 8, kernel="numba")
        rows += _backends(client, skipped, A, b, s, R, 128 if quick else 512, rounds, dask=False)  # where they pay
        rows += _backends(client, skipped, *random_max_min(11), 5.0, 128 if quick else 1024, 1, "random ndim 6",
                          max_iter=1000)
        if compiled:
            rows += _backends(client, skipped, *random_max_min(11), 5.0, 128 if quick else 1024, 1, "random ndim 6",
                              max_iter=1000, kernel="numba")
    finally:
        close_pools()
        if client is not None:
            client.close()
            cluster.close()
    return rows + _approach_table(quick, compiled)
