"""One BLAS thread for the small dense problems of planning and optimisation.

The matrices of a grasp are a few dozen rows wide; OpenBLAS's worker threads cost more to wake and to
spin between such calls than they save, and on a machine shared with other processes they compete for
the same cores.  ``kdh-plan`` runs every command inside :func:`one_blas_thread`, and so do the public
API's planning, optimisation, simulation and batch functions.

A user's own setting wins: with ``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS`` or ``MKL_NUM_THREADS`` in
the environment nothing is changed.  Otherwise, before any BLAS library is loaded (a fresh ``kdh-plan``
process loads numpy after this), the thread variables are set to 1 for the duration, so that every BLAS
library loaded meanwhile and every child process (batch workers, search pools, a local Dask cluster) has
one thread.  Once numpy is loaded (the public API, a test calling ``main``), threadpoolctl limits the
loaded libraries and restores them afterwards; the caller's environment is left alone, so nothing of the
limit outlives the call (forked pool processes started meanwhile keep the one thread they were forked
with).  Without threadpoolctl that second case changes nothing.
"""
from __future__ import annotations

import os
import sys
from contextlib import contextmanager

BLAS_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def user_sets_threads(environ=None) -> bool:
    """Does the environment name a BLAS thread count of its own?

    Parameters
    ----------
    environ : mapping, optional
        The environment to look at (default: this process's).

    Returns
    -------
    bool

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
        variables set for the body and removed after), ``"threadpoolctl"`` (the loaded libraries limited
        and restored after) or ``"none"`` (BLAS loaded and threadpoolctl not installed).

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
    elif (controller := loaded_libraries()) is None:
        yield "none"
    else:
        with controller.limit(limits=1, user_api="blas"):
            yield "threadpoolctl"


_CONTROLLER = {}      # {number of loaded modules: threadpoolctl's controller of the libraries loaded then}


def loaded_libraries():
    """threadpoolctl's controller of the thread pools loaded now.

    Finding the libraries reads the process's map of shared objects (about 0.8 ms); a library loads only with
    an import, so the controller is kept until the number of loaded modules changes (limiting through a
    kept one costs about 0.1 ms).

    Returns
    -------
    threadpoolctl.ThreadpoolController or None
        None when threadpoolctl is not installed.
    """
    try:
        from threadpoolctl import ThreadpoolController
    except ImportError:
        return None
    n = len(sys.modules)
    if n not in _CONTROLLER:
        _CONTROLLER.clear()
        _CONTROLLER[n] = ThreadpoolController()
    return _CONTROLLER[n]
