"""Parallel multi-start Hooke-Jeeves: the future work of section 8.

"... splitting the whole search space into several regular shaped areas from which independent working
processes could start their parameter search".  The search box (centre c, half-width R per axis) is
cut into ``2^q`` cells by halving the first ``q = min(ndim, MAX_SPLIT_AXES)`` axes; each cell gets its
own random start points (seeded) and is searched by a separate process (concurrent.futures
ProcessPoolExecutor); the best end point over all cells wins.  Only numpy arrays travel to the workers.
"""
from __future__ import annotations

import itertools
import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from kdh_kb.optimization.constraints import margin_function
from kdh_kb.optimization.hooke_jeeves import hooke_jeeves

MAX_SPLIT_AXES = 4


def regions(center, half_width, ndim):
    """The cells of the split box: list of (lower (ndim,), upper (ndim,))."""
    center = np.broadcast_to(np.asarray(center, float), (ndim,))
    half = np.broadcast_to(np.asarray(half_width, float), (ndim,))
    lo, hi = center - half, center + half
    q = min(ndim, MAX_SPLIT_AXES)
    out = []
    for halves in itertools.product((0, 1), repeat=q):
        a, b = lo.copy(), hi.copy()
        for axis, side in enumerate(halves):
            if side == 0:
                b[axis] = center[axis]
            else:
                a[axis] = center[axis]
        out.append((a, b))
    return out


def search_region(A, b, s, starts, step, tol, max_iter):
    """Hooke-Jeeves on d(lambda) from each start of one region; the best (x, value, iterations, evals)."""
    f = margin_function(A, b, s)
    best, its, evals = None, 0, 0
    for x0 in starts:
        r = hooke_jeeves(f, x0, step=step, tol=tol, max_iter=max_iter)
        its += r.iterations
        evals += r.evaluations
        if best is None or r.value > best.value:
            best = r
    return best.x, best.value, its, evals


def parallel_hooke_jeeves(A, b, s, *, center, half_width, starts=8, workers=None, seed=0, step=None, tol=None,
                          max_iter=100000, pool=None):
    """Multi-start Hooke-Jeeves over the cells of a box, one process per cell (``workers`` at a time).

    ``pool``: an open ``concurrent.futures`` executor to use instead of starting one (many problems in a
    row, e.g. per-vertex mode, pay the process start-up once).

    Returns
    -------
    dict with x (ndim,), value, iterations, evaluations, regions, starts, workers, values (per region)
    """
    ndim = A.shape[1]
    cells = regions(center, half_width, ndim)
    per_cell = max(1, int(np.ceil(starts / len(cells))))
    rng = np.random.default_rng(seed)
    step = float(np.max(half_width)) / 4 if step is None else step
    tol = 1e-9 * max(float(np.max(half_width)), 1.0) if tol is None else tol
    jobs = [(A, b, s, rng.uniform(lo, hi, size=(per_cell, ndim)), step, tol, max_iter) for lo, hi in cells]
    workers = workers or min(len(cells), os.cpu_count() or 1)
    if pool is not None:
        results = list(pool.map(search_region, *zip(*jobs)))
    elif workers <= 1:
        results = [search_region(*job) for job in jobs]
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            results = list(pool.map(search_region, *zip(*jobs)))
    k = int(np.argmax([r[1] for r in results]))
    return {"x": results[k][0], "value": float(results[k][1]), "iterations": sum(r[2] for r in results),
            "evaluations": sum(r[3] for r in results), "regions": len(cells), "starts": per_cell * len(cells),
            "workers": workers, "values": [float(r[1]) for r in results]}
