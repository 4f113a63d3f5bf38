"""One helper process fed by several callers at once: the chunks of one Dask worker.

A Dask task hands its chunk of jobs to a feeder and waits for their record parts; the feeder's thread
keeps the helper's input full from every chunk handed over, so the helper goes from the last job of
one chunk to the first of the next without waiting for Dask to finish one task and start the next
(a round trip through the worker, its event loop and a thread, a few ms each time: as long as a short
job).  The helper's own rules hold as with one caller (``WorkerProcess.run_jobs``): a job past its
time limit or one whose helper dies is recorded, the helper is restarted and the jobs behind it are
sent again.
"""
from __future__ import annotations

import queue
import threading
import time

from kdh_kb.batch.worker import WorkerProcess

FEED_DEPTH = 4      # jobs in the helper's input at a time: the next ones are there while one runs


class _Box:
    """Where the parts of one handed-over chunk gather; its waiter is woken once, when all are in."""

    def __init__(self, n):
        self.parts, self.n, self.full = [], n, threading.Event()
        if n == 0:
            self.full.set()

    def put(self, part):
        self.parts.append(part)
        if len(self.parts) >= self.n:
            self.full.set()


class HelperFeeder:
    """The feeder of one helper (``WorkerProcess``); ``stop`` (a threading.Event) ends it."""

    def __init__(self, helper, stop):
        self.helper, self.stop = helper, stop
        self.todo = queue.Queue()
        self.waiting = {}           # job hash -> [(reply queue, job)], oldest first
        self.lock = threading.Lock()
        self.thread = None

    @property
    def queued(self):
        """Jobs handed over and not answered yet.

        Returns
        -------
        int
        """
        with self.lock:
            return sum(len(w) for w in self.waiting.values())

    def hand_over(self, jobs, timeout=None):
        """Queue ``jobs`` for the helper (behind those handed over before) and return at once.

        Parameters
        ----------
        jobs : list of dict
            Jobs (``jobs.py``).
        timeout : float or None
            Time limit per job in seconds where the job sets none.

        Returns
        -------
        object
            Where their record parts gather (``collect``).
        """
        box = _Box(len(jobs))
        with self.lock:
            for job in jobs:
                if timeout is not None and job.get("timeout") is None:
                    job = {**job, "timeout": timeout}
                self.waiting.setdefault(job["hash"], []).append((box, job))
                self.todo.put(job)
            if self.thread is None:
                self.thread = threading.Thread(target=self._drive, daemon=True, name="kdh-helper-feeder")
                self.thread.start()
        return box

    def warm(self, kinds):
        """Have an idle helper import the modules of ``kinds`` (a helper at work is left alone: its
        answers must come in the order its jobs went in, and its next jobs import what they need).

        Parameters
        ----------
        kinds : iterable of str
            Job kinds.
        """
        with self.lock:
            if self.thread is None:
                self.helper.warm(kinds)

    def collect(self, box):
        """The record parts of the jobs handed over with ``box``, in the order they finished; fewer when
        the feeder is stopped meanwhile (the worker closes).

        Parameters
        ----------
        box : object
            From ``hand_over``.

        Returns
        -------
        list of dict
        """
        while not box.full.wait(0.2):
            if self.stop.is_set():
                break
        with self.lock:
            return list(box.parts)

    def _take(self, ahead):
        """The next job for the helper; None when none is queued (with none in the helper either, the
        thread then ends, under the lock that ``hand_over`` starts a new one under)."""
        if self.stop.is_set():
            return None
        try:
            return self.todo.get_nowait()
        except queue.Empty:
            pass
        if ahead:
            return None
        with self.lock:
            if self.todo.empty():
                self.thread = None
                return None
        return self.todo.get_nowait()

    def _drive(self):
        try:
            for part in self.helper.run_jobs(self._take, None, depth=FEED_DEPTH, stop=self.stop):
                self._route(part)
        except Exception as exc:  # noqa: BLE001 (no job waits forever: each is answered with the reason)
            self._fail_all(f"the helper's relay thread failed: {type(exc).__name__}: {exc}")

    def _route(self, part):
        with self.lock:
            waiting = self.waiting[part["hash"]]
            box, _ = waiting.pop(0)
            if not waiting:
                del self.waiting[part["hash"]]
            box.put(part)

    def _fail_all(self, why):
        with self.lock:
            pending = [item for items in self.waiting.values() for item in items]
            self.waiting.clear()
            while not self.todo.empty():
                self.todo.get_nowait()
            self.thread = None
        t0 = time.monotonic()
        for box, job in pending:
            box.put(WorkerProcess._failed(job, "error", why, t0))
