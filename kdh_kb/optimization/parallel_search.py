"""Parallel multi-start Hooke-Jeeves: the future work of section 8.

"... splitting the whole search space into several regular shaped areas from which independent working
processes could start their parameter search".  The search box (centre c, half-width R per axis) is
cut into ``2^q`` cells by halving the first ``q = min(ndim, MAX_SPLIT_AXES)`` axes; each cell gets its
own random start points, drawn in the calling process from the seed, so the answer does not depend on
how many workers search or where.  The starts of a chunk of cells are searched together by the vectorised
Hooke-Jeeves of :mod:`hooke_jeeves_batch` (the serial search's trajectory, start by start).  Cells are
handed out in chunks to

- ``serial``: this process;
- ``processes``: a pool of worker processes started once per process (:func:`process_pool`) and kept for
  every later search of the same command (per-vertex mode, a batch worker's jobs);
- ``dask``: a Dask ``distributed`` client (one kept actor per worker, a chunk each: :mod:`parallel_dask`);

and the best end point is reduced as results arrive (ties go to the lower cell index: deterministic).
"""
from __future__ import annotations

import atexit
import itertools
import os

import numpy as np

from kdh_kb.errors import KdhError
from kdh_kb.optimization.hooke_jeeves_batch import MarginRows, hooke_jeeves_many, scaled_rows

MAX_SPLIT_AXES = 4
STALL_RTOL = 1e-6     # a start ending this far (relative) below the exact optimum has stalled
BACKENDS = ("serial", "processes", "dask")
# with the worker count not set, searches of fewer multiply-adds per evaluation round (starts * rows * ndim,
# search_size) than this stay in this process: 64 peg starts (36 rows, ndim 3).  Set from the quiet-machine
# figures of kdh-plan bench --case parallel-search, where 32 peg starts took 8.5 ms in this process and
# 9.1 ms on 2 warm worker processes (processes pay from a little above 32 starts on); the bench's rows
# "2 warm worker processes (vs this process)" measure the crossover for 32, 64 and 128 starts
IN_PROCESS_BELOW = 64 * 36 * 3


def regions(center, half_width, ndim):
    """The cells of the split box: its first ``min(ndim, MAX_SPLIT_AXES)`` axes halved.

    Parameters
    ----------
    center : float or (ndim,) array
        The centre of the box.
    half_width : float or (ndim,) array
        Its half-width per axis.
    ndim : int
        The number of axes.

    Returns
    -------
    list of tuple of ((ndim,) array, (ndim,) array)
        ``2^q`` cells, each (lower corner, upper corner).

    >>> [(lo.tolist(), hi.tolist()) for lo, hi in regions(0.0, 1.0, 1)]
    [([-1.0], [0.0]), ([0.0], [1.0])]
    """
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


def region_starts(cells, starts, seed):
    """Start points per cell, ``ceil(starts / cells)`` each, uniform in the cell.

    Every cell draws from its own stream, spawned from the seed, so a cell's first k starts are the same
    for any number of starts: the starts of a smaller search are among those of a larger one, and the best
    value found can only rise as the starts grow.

    Parameters
    ----------
    cells : list of tuple of ((ndim,) array, (ndim,) array)
        The cells, as :func:`regions` gives them.
    starts : int
        The number of starts in all.
    seed : int
        The seed the cells' streams are spawned from.

    Returns
    -------
    list of (per_cell, ndim) array
        The start points of each cell.
    """
    per_cell = max(1, int(np.ceil(starts / len(cells))))
    streams = np.random.SeedSequence(seed).spawn(len(cells))
    return [np.random.default_rng(stream).uniform(lo, hi, size=(per_cell, len(lo)))
            for stream, (lo, hi) in zip(streams, cells)]


def search_chunk(A_s, b_s, chunk, step, tol, max_iter, kernel="numpy"):
    """Search the cells of one chunk, all their starts in one call of the chosen kernel.

    Parameters
    ----------
    A_s : (r, n) array
        The scaled margin rows.
    b_s : (r,) array
        Their scaled right-hand sides.
    chunk : list of (int, (m, n) array)
        The cells of the chunk: cell index and start points.
    step : float or (n,) array
        The initial step.
    tol : float
        The step tolerance.
    max_iter : int
        The budget of exploratory moves per start.
    kernel : {"numpy", "numba"}
        The vectorised numpy search (:func:`hooke_jeeves_many`) or the compiled one
        (:func:`kdh_kb.optimization.hooke_jeeves_kernel.hooke_jeeves_compiled`): the same end points.

    Returns
    -------
    list of tuple
        Per cell: (index, end values (m,), best x (n,), iterations, evaluations, starts out of budget).
    """
    X0 = np.concatenate([X for _, X in chunk])
    if kernel == "numba":
        from kdh_kb.optimization.hooke_jeeves_kernel import hooke_jeeves_compiled

        r = hooke_jeeves_compiled(A_s, b_s, X0, step=step, tol=tol, max_iter=max_iter)
    else:
        r = hooke_jeeves_many(MarginRows(A_s, b_s), X0, step=step, tol=tol, max_iter=max_iter)
    spent = np.array([reason == "iteration budget spent" for reason in r.reason])
    out, i = [], 0
    for index, X in chunk:
        cell = slice(i, i + len(X))
        k = i + int(np.argmax(r.value[cell]))
        out.append((index, r.value[cell], r.x[k], int(r.iterations[cell].sum()), int(r.evaluations[cell].sum()),
                    int(spent[cell].sum())))
        i += len(X)
    return out


_POOLS: dict = {}


def process_pool(workers):
    """A process pool of ``workers`` processes, made on first use and kept until the process exits.

    Parameters
    ----------
    workers : int
        The number of worker processes.

    Returns
    -------
    concurrent.futures.ProcessPoolExecutor
        The kept pool of that size.
    """
    pool = _POOLS.get(workers)
    if pool is None:
        from concurrent.futures import ProcessPoolExecutor

        pool = _POOLS[workers] = ProcessPoolExecutor(max_workers=workers)
        if len(_POOLS) == 1:
            atexit.register(close_pools)
    return pool


def close_pools():
    """Shut every pool of :func:`process_pool` down."""
    while _POOLS:
        _POOLS.popitem()[1].shutdown(cancel_futures=True)


def contiguous_chunks(items, n):
    """``items`` in ``n`` contiguous chunks of near-equal size, the longer ones first (empty chunks dropped).

    Parameters
    ----------
    items : list
        What is cut, in order.
    n : int
        How many chunks at the most (fewer when there are fewer items).

    Returns
    -------
    list of list
        The chunks, in order.

    >>> contiguous_chunks([0, 1, 2, 3, 4], 2), contiguous_chunks([0], 3)
    ([[0, 1, 2], [3, 4]], [[0]])
    """
    k, r = divmod(len(items), n)
    out, i = [], 0
    for j in range(n):
        size = k + (1 if j < r else 0)
        if size:
            out.append(items[i:i + size])
        i += size
    return out


def _run_chunks(chunks, args, backend, workers, client, pool):
    """Yield the per-cell results of every chunk as they arrive."""
    if backend == "serial":
        for chunk in chunks:
            yield from search_chunk(*args[:2], chunk, *args[2:])
    elif backend == "processes":
        from concurrent.futures import as_completed

        pool = pool or process_pool(workers)
        futures = [pool.submit(search_chunk, *args[:2], chunk, *args[2:]) for chunk in chunks]
        for fut in as_completed(futures):
            yield from fut.result()
    elif backend == "dask":
        from kdh_kb.optimization.parallel_dask import dask_chunks

        yield from dask_chunks(chunks, args, client)
    else:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")


def check_kernel(kernel):
    """The kernel's name, checked: one of ``KERNELS``, and ``numba`` only where numba is installed.

    Parameters
    ----------
    kernel : str
        ``"numpy"`` or ``"numba"``.

    Returns
    -------
    str
        The same name.

    Raises
    ------
    KdhError
        An unknown kernel, or ``numba`` without numba installed (what to install is said).
    """
    from kdh_kb.optimization.hooke_jeeves_kernel import KERNELS, available

    if kernel not in KERNELS:
        raise KdhError(f"the Hooke-Jeeves kernel must be one of {', '.join(KERNELS)}, got {kernel!r}")
    if kernel == "numba" and not available():
        raise KdhError('the compiled Hooke-Jeeves kernel needs numba: pip install "kdh_kb[fast]" (or use the '
                       'numpy kernel: the same answers)')
    return kernel


def search_size(starts, rows_shape):
    """The multiply-adds of one evaluation of every start: ``starts * rows * ndim`` (the rows of scale > 0).

    Parameters
    ----------
    starts : int
        The number of start points.
    rows_shape : tuple of int
        ``(rows, ndim)``, the shape of the scaled rows ``A_s``.

    Returns
    -------
    int
        The size that :data:`IN_PROCESS_BELOW` is compared with.

    >>> search_size(32, (36, 3))
    3456
    """
    return int(starts) * int(rows_shape[0]) * int(rows_shape[1])


def default_backend(starts, rows_shape, workers, pool, client):
    """Where a search goes when the caller named no backend.

    A client means Dask.  With ``workers`` set, a pool passed or ``workers > 1`` means the process pool and
    ``workers=1`` alone this process.  With ``workers`` not set, a search smaller than
    :data:`IN_PROCESS_BELOW` stays in this process (handing it to worker processes costs more than it
    saves, a kept pool offered or not) and a larger one goes to the pool.

    Parameters
    ----------
    starts : int
        The number of start points.
    rows_shape : tuple of int
        ``(rows, ndim)`` of the scaled rows.
    workers : int or None
        The worker count the caller asked for, None when not set.
    pool : concurrent.futures.Executor or None
        An open pool the caller passed (used with a worker count, offered without one).
    client : distributed.Client or None
        A Dask client the caller passed.

    Returns
    -------
    str
        ``"dask"``, ``"processes"`` or ``"serial"``.

    >>> default_backend(8, (36, 3), None, None, None), default_backend(8, (36, 3), 2, None, None)
    ('serial', 'processes')
    """
    if client is not None:
        return "dask"
    if workers is None:
        return "serial" if search_size(starts, rows_shape) < IN_PROCESS_BELOW else "processes"
    return "processes" if pool is not None or workers > 1 else "serial"


def parallel_hooke_jeeves(A, b, s, *, center, half_width, starts=8, workers=None, seed=0, step=None, tol=None,
                          max_iter=100000, pool=None, backend=None, client=None, optimum=None, kernel="numpy"):
    """Multi-start Hooke-Jeeves over the cells of a box, maximising d(lambda) = min_j (A_j lambda - b_j)/s_j.

    Parameters
    ----------
    A, b, s : (r, n), (r,), (r,) the margin rows and their scales
    center, half_width : the search box (scalars or (n,))
    starts : number of start points in all (rounded up to a multiple of the number of cells)
    workers : worker processes (``processes``) or Dask chunks (default: the client's workers); the cells
        are cut into that many chunks
    seed : the start points' seed (the answer is the same for every backend and number of workers)
    step, tol, max_iter : as for Hooke-Jeeves (default R/4 and 1e-9 R with R = max(half_width))
    pool : an open ``concurrent.futures`` executor to use
    backend : ``serial`` | ``processes`` | ``dask`` (default: :func:`default_backend`: ``dask`` with a client,
        ``serial`` with ``workers=1`` and no pool or, ``workers`` not set, below :data:`IN_PROCESS_BELOW`,
        else ``processes``: the pool's size, or ``min(cells, cpu count)``, unless ``workers`` says)
    client : a ``distributed.Client`` for the ``dask`` backend
    optimum : the exact optimum (e.g. the LP's), to count stalled starts and report the gap
    kernel : ``numpy`` (the vectorised search) | ``numba`` (compiled, the ``fast`` extra): the same answer

    Returns
    -------
    dict with x (n,), value, iterations, evaluations, regions, starts, budget_spent (starts stopped by
    max_iter, not by the step tolerance), workers, backend, kernel, values (per region), and with ``optimum``:
    gap (optimum - value), stalled (starts ending more than STALL_RTOL below it)
    """
    ndim = A.shape[1]
    cells = regions(center, half_width, ndim)
    X0s = region_starts(cells, starts, seed)
    R = float(np.max(half_width))
    step = R / 4 if step is None else step
    tol = 1e-9 * max(R, 1.0) if tol is None else tol
    A_s, b_s = scaled_rows(A, b, s)
    if backend is None:
        backend = default_backend(sum(len(X) for X in X0s), A_s.shape, workers, pool, client)
    if backend == "processes":         # a kept pool of its own size gets that many chunks
        workers = workers or getattr(pool, "_max_workers", None) or min(len(cells), os.cpu_count() or 1)
    if backend == "dask":
        workers = workers or max(1, len(client.scheduler_info().get("workers", {})))
    workers = workers or 1
    n_chunks = 1 if backend == "serial" else min(len(cells), workers)
    chunks = contiguous_chunks(list(enumerate(X0s)), n_chunks)
    out = _reduce(_run_chunks(chunks, (A_s, b_s, step, tol, max_iter, check_kernel(kernel)), backend, workers,
                              client, pool),
                  len(cells), optimum)
    out.update(regions=len(cells), starts=sum(len(X) for X in X0s), workers=workers, backend=backend, kernel=kernel)
    return out


def _reduce(results, n_cells, optimum):
    """The best end point of the per-cell results as they arrive (ties to the lower cell) and the totals."""
    best, values, its, evals, spent, ends = None, [None] * n_cells, 0, 0, 0, []
    for index, vals, x, it, ev, sp in results:
        values[index] = float(vals.max())
        ends.append(vals)
        its, evals, spent = its + it, evals + ev, spent + sp
        if best is None or (vals.max(), -index) > (best[0], -best[1]):
            best = (float(vals.max()), index, x)
    out = {"x": best[2], "value": best[0], "iterations": its, "evaluations": evals, "budget_spent": spent,
           "values": values}
    if optimum is not None:
        ends = np.concatenate(ends)
        out["optimum"] = float(optimum)
        out["gap"] = float(optimum) - best[0]
        out["stalled"] = int(np.sum(ends < optimum - STALL_RTOL * max(1.0, abs(optimum))))
    return out
