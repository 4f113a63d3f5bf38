"""Execution back-ends: each yields record parts as jobs finish -- serial (this process), a local pool
of helper processes, a Dask cluster (one helper per Dask worker thread).  Results are the same either way
(same hashes, same payloads apart from the timing fields ``time``, ``worker``, ``finished``)."""
from __future__ import annotations

import queue
import signal
import threading
import time

from kdh_kb.batch.jobs import BatchError
from kdh_kb.batch.worker import WorkerProcess, execute_job, one_by_one


def run_serial(jobs, timeout=None):
    """In this process, one after the other; ``timeout`` cannot be enforced here and is ignored (the
    bench's baseline, and a debugging aid)."""
    for job in jobs:
        yield execute_job(job)


class LocalPool:
    """``n`` helper processes driven by ``n`` threads.  ``launch()`` starts them without waiting (they
    import while the caller reads its jobs), ``start(kinds)`` waits for them and has each import the
    modules of the job kinds, ``close()`` ends them; ``run(jobs)`` yields record parts as jobs finish."""

    def __init__(self, n):
        if n < 1:
            raise BatchError(f"--jobs must be at least 1 (0 runs in this process), got {n}")
        self.workers = [WorkerProcess() for _ in range(n)]

    def launch(self, kinds=()):
        for w in self.workers:
            if w.proc is None:
                w.launch(kinds)
        return self

    def start(self, kinds=()):
        """Every helper started (at once) and warmed up; the first that cannot start is raised here."""
        self.launch(kinds)
        try:
            for w in self.workers:
                w.warm(kinds)
            for w in self.workers:      # they start side by side: waiting in turn costs no time
                w.ready()
        except BatchError:
            self.close()
            raise
        return self

    def shrink(self, n):
        """Keep at most ``n`` helpers (a batch with fewer jobs than helpers ends the others at once: they
        have run nothing)."""
        for w in self.workers[max(1, n):]:
            w.kill()
        del self.workers[max(1, n):]
        return self

    def run(self, jobs, timeout=None, stop=None):
        todo, done = queue.Queue(), queue.Queue()
        for job in jobs:
            todo.put(job)
        stop = stop or threading.Event()

        def take(ahead):
            if stop.is_set() or (ahead and todo.qsize() < len(self.workers)):
                return None         # a job queued behind another while a helper may soon be idle: not yet
            try:
                return todo.get_nowait()
            except queue.Empty:
                return None

        def drive(worker):
            try:
                for rec in worker.run_jobs(take, timeout, stop=stop):
                    if not stop.is_set():
                        done.put(rec)
            except Exception as exc:  # noqa: BLE001 (no thread may die with a traceback: said, the rest go on)
                if not stop.is_set():
                    done.put(exc)
            done.put(None)

        threads = [threading.Thread(target=drive, args=(w,), daemon=True) for w in self.workers]
        for t in threads:
            t.start()
        yield from self._collect(threads, done, stop)

    def _collect(self, threads, done, stop):
        """The parts the drive threads put in ``done`` (None: one thread ended), as they come."""
        running = len(threads)
        try:
            while running:
                try:
                    rec = done.get(timeout=0.2)   # a short wait keeps Ctrl-C responsive
                except queue.Empty:
                    continue
                if rec is None:
                    running -= 1
                elif isinstance(rec, Exception):
                    raise rec
                else:
                    yield rec
        finally:
            if running:               # interrupted (Ctrl-C, the consumer stopped, a helper that cannot start)
                stop.set()
                for w in self.workers:
                    w.kill()
            for t in threads:
                t.join(timeout=5)

    def close(self):
        for w in self.workers:
            w.close()

    def kill(self):
        for w in self.workers:
            w.kill()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()


# ------------------------------------------------------------------------------------------------
# Dask: chunks of jobs, each run through a helper process kept by the Dask worker
DASK_DROP_ENV = ("MALLOC_TRIM_THRESHOLD_",)    # see WORKER_ENVIRON below
CHUNK_SECONDS = 0.5         # a chunk's work: Dask's few ms per task become a small share of it
MAX_CHUNK = 32              # jobs; also what a lost Dask worker takes with it
_IDLE_HELPERS = []          # in a Dask worker process: helpers between two tasks
_IDLE_LOCK = threading.Lock()


def _borrow_helper():
    with _IDLE_LOCK:
        return _IDLE_HELPERS.pop() if _IDLE_HELPERS else WorkerProcess(drop_env=DASK_DROP_ENV)


def _give_back(helper):
    with _IDLE_LOCK:
        _IDLE_HELPERS.append(helper)


def dask_run_jobs(jobs, timeout=None):
    """The Dask task: run a chunk of jobs, one after the other, in a helper process of this Dask
    worker (kept for the next chunk).  Returns their record parts."""
    helper = _borrow_helper()
    try:
        return list(helper.run_jobs(one_by_one(jobs), timeout))
    finally:
        _give_back(helper)


def dask_warm(kinds, dask_worker=None):
    """Run on every Dask worker (``Client.run`` passes the worker as ``dask_worker``): one helper per
    worker thread launched and told to import ``kinds``, so that the first chunk finds it ready
    (returns at once; the helpers start in the background)."""
    nthreads = dask_worker.state.nthreads
    with _IDLE_LOCK:
        while len(_IDLE_HELPERS) < nthreads:
            _IDLE_HELPERS.append(WorkerProcess(drop_env=DASK_DROP_ENV).launch(kinds))
        for helper in _IDLE_HELPERS:
            helper.warm(kinds)
    return nthreads


def chunk_size(job_seconds, remaining, threads):
    """Jobs per Dask task: about CHUNK_SECONDS of work (``job_seconds`` a job; None: not known yet, one
    job), at most MAX_CHUNK, and small enough that the last ``remaining`` jobs still spread over every
    thread (two chunks each)."""
    if job_seconds is None:
        return 1
    size = int(CHUNK_SECONDS / max(job_seconds, 1e-6))
    return max(1, min(size, MAX_CHUNK, remaining // (2 * max(threads, 1))))


def run_dask(jobs, client, timeout=None):
    """On a Dask distributed cluster (``client`` a ``distributed.Client``); yields as jobs finish.

    Jobs go out in chunks (``chunk_size``), at most two per worker thread at a time, so each thread
    always has its next chunk and Dask's per-task cost is spread over several jobs."""
    import uuid

    from distributed import as_completed

    threads = sum(client.nthreads().values()) or 1
    try:
        client.run(dask_warm, sorted({j["kind"] for j in jobs}))
    except Exception:  # noqa: BLE001 (only a head start: without it each helper starts with its first chunk)
        pass
    todo, token = list(jobs), uuid.uuid4().hex[:12]
    futures, done_time, done_jobs = {}, 0.0, 0
    pending = as_completed()

    def submit():
        while todo and len(futures) < 2 * threads:
            size = chunk_size(done_time / done_jobs if done_jobs else None, len(todo), threads)
            chunk, todo[:size] = todo[:size], []
            fut = client.submit(dask_run_jobs, chunk, timeout, pure=False, retries=0,
                                key=f"kdh-batch-{chunk[0]['hash'][:16]}-{len(chunk)}-{token}")
            futures[fut] = chunk
            pending.add(fut)

    finished = False
    try:
        submit()
        for fut in pending:
            chunk = futures.pop(fut)
            for rec in _chunk_parts(fut, chunk):
                done_time, done_jobs = done_time + rec["time"], done_jobs + 1
                yield rec
            submit()
        finished = True
    finally:
        if not finished:
            client.cancel(list(futures), force=True)


def _chunk_parts(fut, chunk):
    """The record parts of a finished chunk; each of its jobs recorded as failed if Dask lost it."""
    try:
        return fut.result()
    except Exception as exc:  # a Dask worker lost the task (KilledWorker, ...): record it
        t0 = time.monotonic()
        return [WorkerProcess._failed(job, "error", f"Dask could not run the job: {type(exc).__name__}: {exc}",
                                      t0) for job in chunk]


CONNECT_TIMEOUT = 20.0     # s to reach a scheduler and hear it answer
WORKERS_TIMEOUT = 60.0     # s for a reached scheduler to have a worker


def connect_scheduler(scheduler, timeout=CONNECT_TIMEOUT):
    """``distributed.Client(scheduler)``, reported within ``timeout`` seconds whatever the other end
    does: the Client's own timeout does not cover a server that accepts the connection and then stays
    silent, so the connection is made in a thread that is given up on (it is a daemon) after the limit."""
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


def dask_client(scheduler=None, local=None, timeout=CONNECT_TIMEOUT):
    """A ``distributed.Client`` on ``scheduler`` (``tcp://host:8786``) or on a new LocalCluster of
    ``local`` worker processes (one thread each) on loopback.  Returns (client, cluster or None).

    A scheduler that cannot be reached, or does not answer, is a BatchError after ``timeout`` seconds;
    one without workers after 60 s more."""
    try:
        import logging

        from distributed import Client, LocalCluster
    except ImportError:
        raise BatchError('the Dask back-end needs dask.distributed: pip install "kdh_kb[dask]"') from None
    if scheduler:
        client = connect_scheduler(scheduler, timeout)
        try:
            client.wait_for_workers(1, timeout=WORKERS_TIMEOUT)
        except TimeoutError:
            client.close()
            raise BatchError(f"the Dask scheduler at {scheduler} has no workers after 60 s: start some with "
                             f"'dask worker {scheduler} --nthreads 1 --nworkers N'") from None
        return client, None
    # dashboard_address=None does not disable the dashboard (dask/distributed#8136): a random loopback
    # port at least never collides with another cluster's :8787
    # the worker processes inherit an ignored SIGINT: a terminal's Ctrl-C (sent to the whole process group)
    # then stops the batch here, cleanly, instead of killing every Dask worker with a traceback
    main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        import dask

        with dask.config.set({"distributed.nanny.pre-spawn-environ": WORKER_ENVIRON}):
            cluster = LocalCluster(n_workers=local, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
    finally:
        if main:
            signal.signal(signal.SIGINT, old)
    return Client(cluster), cluster


# Dask's default worker environment without MALLOC_TRIM_THRESHOLD_=65536: setting it turns off glibc's dynamic
# mmap threshold, so every array above 128 kB is mapped and unmapped afresh; the vectorised Hooke-Jeeves ran
# 1.9x slower in such workers than in a plain process (measured).  One BLAS thread per worker stays.
WORKER_ENVIRON = {"OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1, "OPENBLAS_NUM_THREADS": 1}
