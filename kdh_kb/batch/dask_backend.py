"""The Dask back-end: chunks of jobs, each run through a helper process kept by the Dask worker, on a
scheduler's cluster or on a local cluster (of worker threads for batch jobs, which run in helpers)."""
from __future__ import annotations

import itertools
import signal
import threading
import time
import uuid
import weakref

from kdh_kb.batch.base import BatchError
from kdh_kb.batch.chunks import (  # noqa: F401  (part of this module's interface)
    CHUNK_SECONDS,
    MAX_CHUNK,
    MIN_CHUNK_SECONDS,
    Sealed,
    chunk_size,
    unsealed,
)
from kdh_kb.batch.feeder import HelperFeeder
from kdh_kb.batch.worker import WorkerProcess

DASK_DROP_ENV = ("MALLOC_TRIM_THRESHOLD_",)    # see WORKER_ENVIRON below


class WorkerHelpers:
    """The helper processes of one Dask worker (one per worker thread), the feeder that serves them all
    from one queue, and the event that stops its chunks when the worker closes.  A process may hold
    several workers (the threads of a local cluster of several workers), so helpers are kept per worker
    address, never shared between workers."""

    def __init__(self):
        self.stop = threading.Event()
        self.feeder = HelperFeeder([], self.stop)

    @property
    def started(self):
        """Every helper of the worker, launched or not (list of WorkerProcess; the feeder's)."""
        return list(self.feeder.helpers)

    def fill(self, nthreads, kinds=None):
        """Give the worker ``nthreads`` helpers (new ones launched at once when ``kinds`` is given, else
        on their first job); the ones it has are kept.

        Parameters
        ----------
        nthreads : int
            The worker's threads: one helper for each thread that may run a chunk at the same time.
        kinds : list of str or None
            Job kinds the new helpers import as they start (None: they start with their first job).

        Returns
        -------
        HelperFeeder
            The feeder of all of them.
        """
        with _HELPERS_LOCK:
            while len(self.feeder.helpers) < max(1, nthreads):
                helper = WorkerProcess(drop_env=DASK_DROP_ENV)
                self.feeder.add(helper.launch(kinds) if kinds is not None else helper)
        return self.feeder

    def close(self):
        """Stop the chunks in flight and end every helper (the worker is closing)."""
        self.stop.set()
        for helper in self.started:
            helper.kill()


_HELPERS = {}               # Dask worker address -> WorkerHelpers (in the worker's process)
_HELPERS_LOCK = threading.Lock()


def helpers_of(address):
    """The WorkerHelpers of the Dask worker at ``address`` (created on first use).

    Parameters
    ----------
    address : str
        The worker's address (``Worker.address``).

    Returns
    -------
    WorkerHelpers
    """
    with _HELPERS_LOCK:
        return _HELPERS.setdefault(address, WorkerHelpers())


def dask_run_jobs(jobs, timeout=None):
    """The Dask task: run a chunk of jobs in the helper processes of this Dask worker (kept for the next
    chunk).  The chunk joins the queue of the worker's feeder, which every helper of the worker takes
    from, and the task then leaves the worker's thread pool (``secede``) while it waits, so that the
    worker starts the next chunk at once and its jobs queue behind these: no helper waits between two
    chunks, nor while another helper of the worker has jobs queued.

    Parameters
    ----------
    jobs : Sealed or list of dict
        The chunk's jobs.
    timeout : float or None
        Time limit per job in seconds where the job sets none.

    Returns
    -------
    Sealed
        Their record parts (a list of dict), in the order they finished; fewer than ``jobs`` only when
        the worker closed meanwhile (``chunk_parts`` records the others).
    """
    from distributed import get_worker, secede

    jobs = unsealed(jobs)
    worker = get_worker()
    feeder = helpers_of(worker.address).fill(getattr(getattr(worker, "state", None), "nthreads", 1))
    box = feeder.hand_over(jobs, timeout)
    try:
        secede()
    except Exception:  # noqa: BLE001 (outside a worker's thread pool: the wait simply keeps the thread)
        pass
    return Sealed(feeder.collect(box))


def dask_warm(kinds, dask_worker=None):
    """Run on every Dask worker (``Client.run`` passes the worker as ``dask_worker``): one helper per
    worker thread launched and told to import ``kinds``, so that the first chunk finds it ready.

    Parameters
    ----------
    kinds : list of str
        Job kinds whose modules the helpers import.
    dask_worker : distributed.Worker
        The worker it runs on.

    Returns
    -------
    int
        The worker's threads (returned at once: the helpers start in the background).
    """
    nthreads = dask_worker.state.nthreads
    helpers_of(dask_worker.address).fill(nthreads, kinds).warm(kinds)
    return nthreads


_WARMED = weakref.WeakKeyDictionary()      # client -> (worker addresses, kinds) its workers were told to import


def warm_workers(client, kinds):
    """Have every worker of ``client`` start its helpers and import ``kinds``, unless the same workers
    were asked already (one round trip; the helpers start in the background).

    Parameters
    ----------
    client : distributed.Client
    kinds : set of str
        The job kinds of the batch.

    Returns
    -------
    dict
        Worker address -> its threads.
    """
    nthreads = client.nthreads()
    asked = (frozenset(nthreads), frozenset(kinds))
    if _WARMED.get(client) != asked:
        try:
            client.run(dask_warm, sorted(kinds))
        except Exception:  # noqa: BLE001 (only a head start: without it each helper starts with its first chunk)
            return nthreads
        _WARMED[client] = asked
    return nthreads


def run_dask(jobs, client, timeout=None):
    """Run ``jobs`` on a Dask distributed cluster; yields as jobs finish.

    Jobs go out in chunks (``chunk_size``), at most two per worker thread at a time, each to the worker
    with the least work queued per thread, so each worker's helpers always have their next jobs and
    Dask's per-task cost is spread over several jobs (one job each until a job's time is known).

    Parameters
    ----------
    jobs : list of dict
        Jobs (``jobs.py``).
    client : distributed.Client
    timeout : float or None
        Time limit per job in seconds where the job sets none.

    Yields
    ------
    dict
        The record part of each job, chunk by chunk as chunks finish; every job gets one, also when
        Dask loses its chunk.
    """
    from distributed import as_completed

    slots = warm_workers(client, {j["kind"] for j in jobs})
    threads = sum(slots.values()) or 1
    todo, token, chunks = list(jobs), uuid.uuid4().hex[:12], itertools.count()
    futures, done_time, done_jobs = {}, 0.0, 0
    queued = dict.fromkeys(slots, 0)       # jobs sent to each worker and not back yet
    pending = as_completed()

    def submit():
        while todo and len(futures) < 2 * threads:
            size = chunk_size(done_time / done_jobs if done_jobs else None, len(todo), len(slots),
                              threads / max(len(slots), 1))
            chunk, todo[:size] = todo[:size], []
            where = min(queued, key=lambda a: queued[a] / slots[a]) if queued else None   # a preference only
            placed = {} if where is None else {"workers": [where], "allow_other_workers": True}
            key = f"kdh-batch-{chunk[0]['hash'][:16]}-{len(chunk)}-{token}-{next(chunks)}"
            fut = client.submit(dask_run_jobs, Sealed(chunk), timeout, pure=False, retries=0, key=key, **placed)
            if where is not None:
                queued[where] += len(chunk)
            futures[fut] = chunk, where
            pending.add(fut)

    finished = False
    try:
        submit()
        for fut in pending:
            chunk, where = futures.pop(fut)
            if where is not None:
                queued[where] -= len(chunk)
            for rec in chunk_parts(fut, chunk):
                done_time, done_jobs = done_time + rec["time"], done_jobs + 1
                yield rec
            submit()
        finished = True
    finally:
        if not finished:
            client.cancel(list(futures), force=True)


def chunk_parts(fut, chunk):
    """The record parts of the finished chunk ``fut``; each job without a part is recorded as failed
    (Dask lost the task: KilledWorker, ...; or its worker closed while the chunk ran).

    Parameters
    ----------
    fut : distributed.Future
        The chunk's task, finished (or failed).
    chunk : list of dict
        Its jobs.

    Returns
    -------
    list of dict
        One record part per job of ``chunk``.
    """
    try:
        parts, why = unsealed(fut.result()), "the Dask worker closed while the job waited or ran"
    except Exception as exc:  # noqa: BLE001 (a lost task: each of its jobs is recorded with the reason)
        parts, why = [], f"Dask could not run the job: {type(exc).__name__}: {exc}"
    answered = {p["hash"] for p in parts}
    t0 = time.monotonic()
    return parts + [WorkerProcess._failed(job, "error", why, t0) for job in chunk if job["hash"] not in answered]


CONNECT_TIMEOUT = 20.0     # s to reach a scheduler and hear it answer
WORKERS_TIMEOUT = 60.0     # s for a reached scheduler to have a worker


def connect_scheduler(scheduler, timeout=CONNECT_TIMEOUT):
    """``distributed.Client(scheduler)``, reported within ``timeout`` seconds whatever the other end
    does: the Client's own timeout does not cover a server that accepts the connection and then stays
    silent, so the connection is made in a thread that is given up on (it is a daemon) after the limit.

    Parameters
    ----------
    scheduler : str
        The scheduler's address, e.g. ``tcp://10.0.0.5:8786``.
    timeout : float
        Seconds to wait.

    Returns
    -------
    distributed.Client

    Raises
    ------
    BatchError
        An address that is not one, a scheduler that cannot be reached or does not answer in time.
    """
    from distributed import Client

    box = {}

    def connect():
        try:
            box["client"] = Client(scheduler, timeout=f"{timeout}s")
        except Exception as exc:  # noqa: BLE001 (whatever it is, it becomes the user's one line below)
            box["error"] = exc

    thread = threading.Thread(target=connect, daemon=True, name="kdh-dask-connect")
    thread.start()
    thread.join(timeout + 2.0)
    if "client" in box:
        return box["client"]
    exc = box.get("error")
    if exc is None:
        raise BatchError(f"the Dask scheduler at {scheduler} did not answer within {timeout:g} s (something "
                         f"accepts connections there but does not speak to a Dask client)")
    if isinstance(exc, (ValueError, TypeError)):
        raise BatchError(f"--scheduler {scheduler!r} is not a scheduler address such as tcp://10.0.0.5:8786 "
                         f"({exc})")
    raise BatchError(f"cannot reach the Dask scheduler at {scheduler} within {timeout:g} s: "
                     f"{type(exc).__name__}: {exc}")


def dask_client(scheduler=None, local=None, timeout=CONNECT_TIMEOUT, threads=False):
    """A ``distributed.Client`` on ``scheduler`` or on a new local cluster of ``local`` workers.

    Parameters
    ----------
    scheduler : str or None
        Address of a running scheduler (``tcp://host:8786``); None: start a local cluster.
    local : int or None
        Workers of the local cluster: worker processes of one thread each, or with ``threads`` the
        threads of one worker.
    timeout : float
        Seconds to reach ``scheduler`` and hear it answer (its workers get 60 s more).
    threads : bool
        The local workers are the threads of one worker in this process (True) or processes on
        loopback (False).  Batch jobs run in helper processes of each worker, so a worker only relays
        them: here it costs no process, nanny or serialisation, and its helpers (one per thread) share
        the jobs of all its chunks, as a local pool's helpers do.

    Returns
    -------
    client : distributed.Client
    cluster : distributed.LocalCluster or None
        None on ``scheduler``.

    Raises
    ------
    BatchError
        Without dask.distributed; a scheduler that cannot be reached, does not answer, or has no
        workers.
    """
    try:
        import logging

        import dask
        from distributed import Client, LocalCluster
    except ImportError:
        raise BatchError('the Dask back-end needs dask.distributed: pip install "kdh_kb[dask]"') from None
    if scheduler:
        return _scheduler_client(scheduler, timeout), None
    # dashboard_address=None does not disable the dashboard (dask/distributed#8136): a random loopback
    # port at least never collides with another cluster's :8787
    if threads:
        with dask.config.set(QUIET_CLUSTER):
            cluster = LocalCluster(n_workers=1, threads_per_worker=local, processes=False, memory_limit=0,
                                   dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
        client = Client(cluster)
        client.register_plugin(helper_teardown_plugin())
        return client, cluster
    # the worker processes inherit an ignored SIGINT: a terminal's Ctrl-C (sent to the whole process group)
    # then stops the batch here, cleanly, instead of killing every Dask worker with a traceback
    main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        with dask.config.set({"distributed.nanny.pre-spawn-environ": WORKER_ENVIRON, **QUIET_CLUSTER}):
            cluster = LocalCluster(n_workers=local, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
    finally:
        if main:
            signal.signal(signal.SIGINT, old)
    return Client(cluster), cluster


def _scheduler_client(scheduler, timeout):
    """A client of the scheduler at ``scheduler`` that has at least one worker."""
    client = connect_scheduler(scheduler, timeout)
    try:
        client.wait_for_workers(1, timeout=WORKERS_TIMEOUT)
    except TimeoutError:
        client.close()
        raise BatchError(f"the Dask scheduler at {scheduler} has no workers after 60 s: start some with "
                         f"'dask worker {scheduler} --nthreads 1 --nworkers N'") from None
    return client


def helper_teardown_plugin():
    """A Dask worker plugin that ends its worker's helpers when the worker closes.

    A worker process that ends takes its helpers with it (their input closes); the workers of a local
    cluster of threads close inside this process, and this is what ends their helpers then.

    Returns
    -------
    distributed.WorkerPlugin
    """
    from distributed import WorkerPlugin

    class HelperTeardown(WorkerPlugin):
        name = "kdh-batch-helpers"

        def teardown(self, worker):
            from kdh_kb.batch.dask_backend import close_helpers  # the module itself, also when pickled by value

            close_helpers(worker.address)

    return HelperTeardown()


def close_helpers(address):
    """End the helpers of the Dask worker at ``address`` and stop its chunks in flight.

    Parameters
    ----------
    address : str
        The worker's address (``Worker.address``).
    """
    with _HELPERS_LOCK:
        helpers = _HELPERS.pop(address, None)
    if helpers is not None:
        helpers.close()


# What a local cluster's servers do besides the work, for the dashboard only: a stack sample of every worker
# thread each 10 ms, psutil figures each 500 ms, an event-loop watch each 20 ms.  An idle 2-worker cluster of
# processes took 5.1-6.6 % of a core with Dask's defaults, 2.2 % with these (measured).
QUIET_CLUSTER = {"distributed.worker.profile.enabled": False, "distributed.admin.system-monitor.interval": "2s",
                 "distributed.admin.tick.interval": "500ms"}


# Dask's default worker environment without MALLOC_TRIM_THRESHOLD_=65536: setting it turns off glibc's dynamic
# mmap threshold, so every array above 128 kB is mapped and unmapped afresh; the vectorised Hooke-Jeeves ran
# 1.9x slower in such workers than in a plain process (measured).  One BLAS thread per worker stays.
WORKER_ENVIRON = {"OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1, "OPENBLAS_NUM_THREADS": 1}
