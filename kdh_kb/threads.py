"""One BLAS thread for the small dense problems of planning and optimisation.

The matrices of a grasp are a few dozen rows wide; OpenBLAS's worker threads cost more to wake and to
spin between such calls than they save, and on a machine shared with other processes they compete for
the same cores.  ``kdh-plan`` runs every command inside :func:`one_blas_thread`, and so do the public
API's planning, optimisation, simulation and batch functions.

A user's own setting wins: with ``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS`` or ``MKL_NUM_THREADS`` in
the environment nothing is changed.  Otherwise, before any BLAS library is loaded (a fresh ``kdh-plan``
process), the environment is set so that every BLAS library loaded from then on, and every child process
(batch workers, search pools), starts with one thread; once numpy is loaded, threadpoolctl limits the
loaded libraries and restores them afterwards.  Without threadpoolctl that second case is left alone.
"""
from __future__ import annotations

import os
import sys
from contextlib import contextmanager

BLAS_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def user_sets_threads(environ=None) -> bool:
    """Does the environment name a BLAS thread count of its own?

    >>> user_sets_threads({"OPENBLAS_NUM_THREADS": "4"}), user_sets_threads({"PATH": "/bin"})
    (True, False)
    """
    environ = os.environ if environ is None else environ
    return any(var in environ for var in BLAS_THREAD_VARS)


@contextmanager
def one_blas_thread():
    """Run the body with one BLAS thread (see the module's note for how, and when nothing is done).

    Yields
    ------
    how : str
        ``"user"`` (the environment's own setting kept), ``"environment"`` (no BLAS loaded yet: the thread
        variables set for the body, restored after), ``"threadpoolctl"`` (the loaded libraries limited and
        restored) or ``"none"`` (BLAS loaded and threadpoolctl not installed).

    Usable as a decorator too: ``@one_blas_thread()``.
    """
    if user_sets_threads():
        yield "user"
    elif "numpy" not in sys.modules:
        os.environ.update({var: "1" for var in BLAS_THREAD_VARS})
        try:
            yield "environment"
        finally:
            for var in BLAS_THREAD_VARS:
                os.environ.pop(var, None)
    else:
        try:
            from threadpoolctl import threadpool_limits
        except ImportError:
            yield "none"
            return
        with threadpool_limits(limits=1, user_api="blas"):
            yield "threadpoolctl"
