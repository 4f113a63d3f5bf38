"""Execution back-ends: each yields record parts as jobs finish -- serial (this process), a local pool
of helper processes, a Dask cluster (one helper per Dask worker thread).  Results are the same either way
(same hashes, same payloads apart from the timing fields ``time``, ``worker``, ``finished``)."""
from __future__ import annotations

import queue
import signal
import threading
import time

from kdh_kb.batch.jobs import BatchError
from kdh_kb.batch.worker import WorkerProcess, execute_job


def run_serial(jobs, timeout=None):
    """In this process, one after the other; ``timeout`` cannot be enforced here and is ignored (the
    bench's baseline, and a debugging aid)."""
    for job in jobs:
        yield execute_job(job)


class LocalPool:
    """``n`` helper processes driven by ``n`` threads.  ``start()`` warms them up (imports), ``close()``
    ends them; ``run(jobs)`` yields record parts as jobs finish."""

    def __init__(self, n):
        if n < 1:
            raise BatchError(f"--jobs must be at least 1 (0 runs in this process), got {n}")
        self.workers = [WorkerProcess() for _ in range(n)]

    def start(self):
        """Start every helper at once; the first that cannot start is raised here, not in its thread."""
        errors = []

        def start(worker):
            try:
                worker.start()
            except BatchError as exc:
                errors.append(exc)

        threads = [threading.Thread(target=start, args=(w,)) for w in self.workers]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        if errors:
            self.close()
            raise errors[0]
        return self

    def run(self, jobs, timeout=None, stop=None):
        todo, done = queue.Queue(), queue.Queue()
        for job in jobs:
            todo.put(job)
        stop = stop or threading.Event()

        def drive(worker):
            while not stop.is_set():
                try:
                    job = todo.get_nowait()
                except queue.Empty:
                    break
                try:
                    rec = worker.run(job, timeout)
                except Exception as exc:  # no thread may die with a traceback; the job is recorded
                    if stop.is_set():
                        break
                    rec = WorkerProcess._failed(job, "error", f"{type(exc).__name__}: {exc}", time.monotonic())
                if not stop.is_set():
                    done.put(rec)
            done.put(None)

        threads = [threading.Thread(target=drive, args=(w,), daemon=True) for w in self.workers]
        for t in threads:
            t.start()
        running = len(threads)
        try:
            while running:
                try:
                    rec = done.get(timeout=0.2)   # a short wait keeps Ctrl-C responsive
                except queue.Empty:
                    continue
                if rec is None:
                    running -= 1
                else:
                    yield rec
        finally:
            if running:               # interrupted (Ctrl-C or the consumer stopped): drop jobs in flight
                stop.set()
                for w in self.workers:
                    w.kill()
            for t in threads:
                t.join(timeout=5)

    def close(self):
        for w in self.workers:
            w.close()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()


_THREAD_WORKER = threading.local()


def dask_run_job(job, timeout=None):
    """The Dask task: run ``job`` in this Dask worker thread's own helper process."""
    w = getattr(_THREAD_WORKER, "worker", None)
    if w is None:
        w = _THREAD_WORKER.worker = WorkerProcess()
    return w.run(job, timeout)


def run_dask(jobs, client, timeout=None):
    """On a Dask distributed cluster (``client`` a ``distributed.Client``); yields as jobs finish."""
    from distributed import as_completed

    futures = {client.submit(dask_run_job, job, timeout, key=f"kdh-batch-{job['hash'][:20]}", pure=False,
                             retries=0): job for job in jobs}
    finished = False
    try:
        for fut in as_completed(list(futures)):
            job = futures[fut]
            try:
                rec = fut.result()
            except Exception as exc:  # a Dask worker lost the task (KilledWorker, ...): record it
                rec = WorkerProcess._failed(job, "error", f"Dask could not run the job: {type(exc).__name__}: "
                                                          f"{exc}", time.monotonic())
            yield rec
        finished = True
    finally:
        if not finished:
            client.cancel(list(futures), force=True)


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
