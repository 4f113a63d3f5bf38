"""Execution back-ends: each yields record parts as jobs finish -- serial (this process), a local pool
of helper processes, a Dask cluster (one helper per Dask worker thread, ``dask_backend.py``).  Results
are the same either way (same hashes, same payloads apart from the timing fields ``time``, ``worker``,
``finished``)."""
from __future__ import annotations

import queue
import threading

from kdh_kb.batch.base import BatchError
from kdh_kb.batch.dask_backend import dask_client, run_dask  # noqa: F401  (the back-ends, one import)
from kdh_kb.batch.worker import WorkerProcess, execute_job


def run_serial(jobs, timeout=None):
    """In this process, one after the other (the bench's baseline, and a debugging aid).

    Parameters
    ----------
    jobs : list of dict
        Jobs (``jobs.py``).
    timeout : float or None
        Ignored: a job in this process cannot be stopped at a time limit.

    Yields
    ------
    dict
        The record part of each job (``execute_job``), in the order of ``jobs``.
    """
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
        """Start every helper not running yet, without waiting for it (it imports while the caller goes on).

        Parameters
        ----------
        kinds : iterable of str
            Job kinds whose modules each helper imports at once.

        Returns
        -------
        LocalPool
            This pool.
        """
        for w in self.workers:
            if w.proc is None:
                w.launch(kinds)
        return self

    def start(self, kinds=()):
        """Every helper started (at once) and warmed up; the first that cannot start is raised here.

        Parameters
        ----------
        kinds : iterable of str
            Job kinds whose modules each helper imports before its first job.

        Returns
        -------
        LocalPool
            This pool.

        Raises
        ------
        BatchError
            A helper that does not say it is ready within ``START_TIMEOUT`` (every helper is then closed).
        """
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
        have run nothing).

        Parameters
        ----------
        n : int
            Helpers to keep (at least one is kept).

        Returns
        -------
        LocalPool
            This pool.
        """
        for w in self.workers[max(1, n):]:
            w.kill()
        del self.workers[max(1, n):]
        return self

    def run(self, jobs, timeout=None, stop=None):
        """Run ``jobs`` on the helpers, each helper taking the next job as it frees up.

        Parameters
        ----------
        jobs : list of dict
            Jobs (``jobs.py``).
        timeout : float or None
            Time limit per job in seconds where the job sets none (None: no limit).
        stop : threading.Event or None
            Set by the caller to stop the drive threads (the jobs in flight are dropped).

        Yields
        ------
        dict
            The record part of each job, as it finishes.
        """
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
        """End every helper: its input closed (it leaves at once), killed if it lingers."""
        for w in self.workers:
            w.close()

    def kill(self):
        """Kill every helper now (a refused input, Ctrl-C)."""
        for w in self.workers:
            w.kill()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()
