"""The helper processes of one Dask worker fed from one queue by all of the worker's tasks at once.

A Dask task hands its chunk of jobs to the worker's feeder and waits for their record parts.  The jobs
join one queue that every helper of the worker takes from, one job at a time as it frees up (the local
pool's rule: a job waits in a helper's input behind another only while enough are queued for every
helper), so no helper idles while jobs are queued, and a helper goes from the last job of one
chunk to the first of the next without waiting for Dask to finish one task and start the next (a round
trip through the worker, its event loop and a thread: a few ms each time, as long as a short job).  The
helpers' own rules hold as with one caller (``WorkerProcess.run_jobs``): a job past its time limit or one
whose helper dies is recorded, the helper is restarted and the jobs behind it are sent again.  A helper
whose relay fails (it cannot start, say) answers the jobs it took as failed, with the reason, and leaves
the queued ones to the others.
"""
from __future__ import annotations

import threading
import time
from collections import deque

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
        self.todo = deque()         # jobs handed over and not taken by a helper yet
        self.waiting = {}           # job hash -> [(box, job)], oldest first
        self.taken = [[] for _ in self.helpers]     # per helper: hashes of the jobs it took, not answered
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
            self.taken.append([])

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
                self.todo.append(job)
            self._start_relays()
        return box

    def _start_relays(self, but=None):
        """A relay for each idle helper (but ``but``) while jobs are queued, one per job at most (under
        the lock)."""
        idle = [i for i in range(len(self.helpers)) if i not in self.threads and i != but]
        for i in idle[:len(self.todo)]:
            self.threads[i] = threading.Thread(target=self._drive, args=(i, self.helpers[i]), daemon=True,
                                               name="kdh-helper-feeder")
            self.threads[i].start()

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
        with self.lock:
            if self.stop.is_set() or (ahead and len(self.todo) < len(self.helpers)):
                return None
            if not self.todo:
                if not ahead:
                    del self.threads[i]
                return None
            job = self.todo.popleft()
            self.taken[i].append(job["hash"])
            return job

    def _drive(self, i, helper):
        try:
            for part in helper.run_jobs(lambda ahead: self._take(i, ahead), None, depth=FEED_DEPTH,
                                        stop=self.stop):
                self._route(i, part)
        except Exception as exc:  # noqa: BLE001 (no job waits forever: each is answered with the reason)
            helper.kill()           # what it still holds would be read as the answers of the next jobs
            self._fail_taken(i, f"the helper's relay thread failed: {type(exc).__name__}: {exc}")
        finally:
            with self.lock:         # ended otherwise than by _take (stopped): helper i is idle again
                if self.threads.get(i) is threading.current_thread():
                    del self.threads[i]

    def _route(self, i, part):
        with self.lock:
            if part["hash"] in self.taken[i]:
                self.taken[i].remove(part["hash"])
            waiter = self._pop_waiter(part["hash"])
            if waiter is not None:              # None: answered already, as failed (_fail_taken)
                waiter[0].put(part)

    def _pop_waiter(self, h):
        """The oldest ``(box, job)`` waiting for an answer of hash ``h``, taken off; None when none waits
        (under the lock)."""
        waiting = self.waiting.get(h)
        if not waiting:
            return None
        waiter = waiting.pop(0)
        if not waiting:
            del self.waiting[h]
        return waiter

    def _fail_taken(self, i, why):
        """Answer the jobs helper ``i`` took and did not answer as failed with ``why``; the queued ones stay
        for the other helpers (idle ones get a relay), unless there is none (then nobody would take them:
        a relay started again for helper ``i`` could fail the same way before it took any)."""
        t0 = time.monotonic()
        with self.lock:
            if self.threads.get(i) is threading.current_thread():
                del self.threads[i]             # now: a hand-over from here on starts a new relay
            hashes, self.taken[i] = self.taken[i], []
            self._start_relays(but=i)
            if not self.threads:
                hashes += [job["hash"] for job in self.todo]
                self.todo.clear()
            for h in hashes:
                waiter = self._pop_waiter(h)
                if waiter is not None:
                    box, job = waiter
                    box.put(WorkerProcess._failed(job, "error", why, t0))
