"""The helper processes of one Dask worker fed from one queue by all of the worker's tasks at once.

A Dask task hands its chunk of jobs to the worker's feeder and waits for their record parts.  The jobs
join one queue that every helper of the worker takes from, one job at a time as it frees up (the local
pool's rule: a job waits in a helper's input behind another only while enough are queued for every
helper), so no helper idles while another has jobs waiting, and a helper goes from the last job of one
chunk to the first of the next without waiting for Dask to finish one task and start the next (a round
trip through the worker, its event loop and a thread: a few ms each time, as long as a short job).  The
helpers' own rules hold as with one caller (``WorkerProcess.run_jobs``): a job past its time limit or one
whose helper dies is recorded, the helper is restarted and the jobs behind it are sent again.
"""
from __future__ import annotations

import queue
import threading
import time

from kdh_kb.batch.worker import WorkerProcess

FEED_DEPTH = 4      # jobs in a helper's input at a time: the next ones are there while one runs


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
    """The feeder of a Dask worker's helpers (``WorkerProcess``), one relay thread each while it has
    work; ``stop`` (a threading.Event) ends them.

    Parameters
    ----------
    helpers : list of WorkerProcess
        The worker's helpers, launched or not (more may be added with :meth:`add`).
    stop : threading.Event
        Set when the worker closes: the relays end and every waiter is woken.
    """

    def __init__(self, helpers, stop):
        self.helpers, self.stop = list(helpers), stop
        self.todo = queue.Queue()
        self.waiting = {}           # job hash -> [(box, job)], oldest first
        self.lock = threading.Lock()
        self.threads = {}           # helper index -> its relay thread, while it has work

    def add(self, helper):
        """Feed ``helper`` too, from the next hand-over on.

        Parameters
        ----------
        helper : WorkerProcess
        """
        with self.lock:
            self.helpers.append(helper)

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
        """Queue ``jobs`` for the helpers (behind those handed over before) and return at once.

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
            idle = [i for i in range(len(self.helpers)) if i not in self.threads]
            for i in idle[:self.todo.qsize()]:          # a relay for each job queued, at most one per helper
                self.threads[i] = threading.Thread(target=self._drive, args=(i, self.helpers[i]), daemon=True,
                                                   name="kdh-helper-feeder")
                self.threads[i].start()
        return box

    def warm(self, kinds):
        """Have the idle helpers import the modules of ``kinds`` (a helper at work is left alone: its
        answers must come in the order its jobs went in, and its next jobs import what they need).

        Parameters
        ----------
        kinds : iterable of str
            Job kinds.
        """
        with self.lock:
            for i, helper in enumerate(self.helpers):
                if i not in self.threads:
                    helper.warm(kinds)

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

    def _take(self, i, ahead):
        """The next job for helper ``i``; None when none is queued, or when ``ahead`` (it would wait in the
        helper behind another) and too few are queued for every helper to have one.  With none in the
        helper either, its relay then ends, under the lock that ``hand_over`` starts a new one under."""
        if self.stop.is_set() or (ahead and self.todo.qsize() < len(self.helpers)):
            return None
        try:
            return self.todo.get_nowait()
        except queue.Empty:
            pass
        if ahead:
            return None
        with self.lock:
            if self.todo.empty():
                del self.threads[i]
                return None
        return self.todo.get_nowait()

    def _drive(self, i, helper):
        try:
            for part in helper.run_jobs(lambda ahead: self._take(i, ahead), None, depth=FEED_DEPTH,
                                        stop=self.stop):
                self._route(part)
        except Exception as exc:  # noqa: BLE001 (no job waits forever: each is answered with the reason)
            self._fail_all(f"the helper's relay thread failed: {type(exc).__name__}: {exc}")
        finally:
            with self.lock:         # ended otherwise than by _take (stopped, failed): helper i is idle again
                if self.threads.get(i) is threading.current_thread():
                    del self.threads[i]

    def _route(self, part):
        with self.lock:
            waiting = self.waiting.get(part["hash"])
            if not waiting:                     # answered already, as failed with a relay (_fail_all)
                return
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
        t0 = time.monotonic()
        for box, job in pending:
            box.put(WorkerProcess._failed(job, "error", why, t0))
