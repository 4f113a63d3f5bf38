"""How a batch's jobs go to Dask: chunks of a size measured in seconds of work, sealed for the trip."""
from __future__ import annotations

CHUNK_SECONDS = 0.5         # a chunk's work: Dask's few ms per task become a small share of it
MAX_CHUNK = 256             # jobs (of at most CHUNK_SECONDS of work): what a lost Dask worker takes with it
# the least work a chunk carries per worker thread: a task costs the batch process 2-5 ms of CPU (scheduler,
# client, worker threads; measured on a local cluster of threads), so the tail is not cut into one-job chunks
MIN_CHUNK_SECONDS = 0.02


class Sealed:
    """A list Dask carries as one object: ``Client.submit`` walks a list or dict argument to its leaves
    looking for futures (``dask._task_spec.parse_input``), and a chunk of jobs holds every job's whole
    task; sealed, the walk stops at once (it took 3.3 ms for a chunk of 32 peg jobs, about as much as the
    rest of a task's cost in the batch process).

    Parameters
    ----------
    items : list
        The jobs of a chunk, or its record parts.
    """

    __slots__ = ("items",)

    def __init__(self, items):
        self.items = items

    def __getstate__(self):
        return self.items

    def __setstate__(self, items):
        self.items = items


def unsealed(value):
    """The list inside a :class:`Sealed` (a plain list is given back as it is).

    Parameters
    ----------
    value : Sealed or list

    Returns
    -------
    list
    """
    return value.items if isinstance(value, Sealed) else value


def chunk_size(job_seconds, remaining, workers, threads=1):
    """Jobs per Dask task: about CHUNK_SECONDS of work, at most MAX_CHUNK, and with several workers small
    enough that the last ``remaining`` jobs still spread over every worker (two chunks each) -- but never
    less than MIN_CHUNK_SECONDS of work for each of a worker's threads while that many jobs remain.  A
    worker's helpers share its chunks' jobs (one queue), so within a worker a smaller chunk would only
    add a task's cost, and one worker needs no split of the rest.

    Parameters
    ----------
    job_seconds : float or None
        Mean seconds a job took so far; None: not known yet (one job).
    remaining : int
        Jobs not sent yet.
    workers : int
        Workers of the cluster.
    threads : int
        Threads of a worker (the mean over the cluster's workers).

    Returns
    -------
    int
        At least 1.
    """
    if job_seconds is None:
        return 1
    per_job = max(job_seconds, 1e-6)
    spread = remaining // (2 * workers) if workers > 1 else remaining
    size = min(int(CHUNK_SECONDS / per_job), MAX_CHUNK, spread)
    least = min(int(MIN_CHUNK_SECONDS * max(threads, 1) / per_job), MAX_CHUNK, remaining)
    return max(1, size, least)
