"""Hooke-Jeeves on the margin d(lambda), compiled: the serial search of :mod:`hooke_jeeves`, start by start.

An optional kernel (``pip install "kdh_kb[fast]"``: numba).  Each start runs
:func:`kdh_kb.optimization.hooke_jeeves.hooke_jeeves` on the margin of
:func:`kdh_kb.optimization.hooke_jeeves_batch.margin_values`, the same operations in the same order: the
trial points ``x_i + h_i`` and ``x_i + (-h_i)``, the pattern point ``x1 + (x1 - x0)``, the step ``h rho``,
the test ``better`` and each row's sum ``x_0 a_0 + x_1 a_1 + ... - b`` term by term (no fused multiply-add:
numba compiles without fast-math), so every start ends on the bits the numpy search ends on (tested).

Compiled, a start costs its own arithmetic only: the per-move cost of the vectorised numpy search (the
calls of every move, whatever the number of starts) is gone.  The first call in a process compiles the
kernel (or loads it from numba's cache); :func:`available` says whether numba is installed.
"""
from __future__ import annotations

import numpy as np

from kdh_kb.optimization.hooke_jeeves import start_points_and_steps
from kdh_kb.optimization.hooke_jeeves_batch import HJBatchResult

KERNELS = ("numpy", "numba")


def available():
    """Whether the compiled kernel can run here (numba is installed).

    Returns
    -------
    bool
        True when numba can be imported (looked up, not imported: the import costs 0.4 s).
    """
    from importlib.util import find_spec

    return find_spec("numba") is not None


def hooke_jeeves_compiled(A_s, b_s, X0, step=1.0, rho=0.5, tol=1e-6, max_iter=100000):
    """Maximise ``d(x) = min_j (A_s x - b_s)_j`` from every row of X0 by Hooke-Jeeves, compiled.

    The same result as ``hooke_jeeves_many(MarginRows(A_s, b_s), X0, ...)``
    (:mod:`kdh_kb.optimization.hooke_jeeves_batch`), start by start.

    Parameters
    ----------
    A_s : (r, n) array
        The scaled margin rows (rows of scale 0 dropped: :func:`~kdh_kb.optimization.hooke_jeeves_batch.scaled_rows`).
    b_s : (r,) array
        Their scaled right-hand sides.
    X0 : (m, n) array
        The start points.
    step : float or (n,) array
        The initial step length, the same for every start.
    rho : float
        The step reduction factor, 0 < rho < 1.
    tol : float
        Stop when every step is below tol.
    max_iter : int
        The budget of exploratory moves per start.

    Returns
    -------
    HJBatchResult
        Per start: end point (m, n), value (m,), iterations (m,), evaluations (m,), final step (m,), reason.
    """
    X0, H0 = start_points_and_steps(X0, step, rho)
    m, n = X0.shape
    from kdh_kb.optimization.hooke_jeeves_numba import search_all

    A_s = np.ascontiguousarray(A_s, float).reshape(-1, n)
    b_s = np.ascontiguousarray(b_s, float)
    X, value, step_end = np.empty((m, n)), np.empty(m), np.empty(m)
    its, evals, spent = np.empty(m, np.int64), np.empty(m, np.int64), np.empty(m, np.bool_)
    search_all(A_s, b_s, X0, H0, float(rho), float(tol), int(max_iter), X, value, its, evals, step_end, spent)
    reason = ["iteration budget spent" if sp else "step below tolerance" for sp in spent]
    return HJBatchResult(x=X, value=value, iterations=its, evaluations=evals, step=step_end, reason=reason)
