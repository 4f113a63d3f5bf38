"""What the parent of a batch needs before it imports the rest: the job kinds' names, the batch's errors
and the time limit check (the command line is built and the helpers are launched with only this,
``worker.py``'s handle and the standard library, so they import kdh_kb while the parent does)."""
from __future__ import annotations

import math

from kdh_kb.errors import KdhError

KIND_FUNCTIONS = {      # job kind -> (module, document function), imported when a job needs it
    "grasp": ("kdh_kb.documents.grasp", "grasp_document"),
    "plan": ("kdh_kb.documents.plan", "plan_document"),
    "optimize": ("kdh_kb.documents.optimize", "optimize_document"),
    "simulate": ("kdh_kb.documents.simulate", "simulate_document"),
}


class BatchError(KdhError):
    """A batch that cannot start or cannot go on (results file, back-end, job kind)."""


class BatchInterrupted(KdhError):
    """Ctrl-C, SIGTERM or SIGHUP: the batch stopped; every finished job is in the results file.

    ``signum``: the signal (the command exits with 128 + signum, 130 for Ctrl-C)."""

    def __init__(self, message, signum=2):
        super().__init__(message)
        self.signum = signum


def time_limit(timeout):
    """``timeout`` checked: None (no limit) or a positive finite number of seconds.

    Parameters
    ----------
    timeout : object

    Returns
    -------
    float or None

    Raises
    ------
    BatchError
    """
    if timeout is None:
        return None
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not math.isfinite(timeout) \
            or timeout <= 0:
        raise BatchError(f"a job's time limit must be a positive finite number of seconds, got {timeout!r}")
    return float(timeout)
