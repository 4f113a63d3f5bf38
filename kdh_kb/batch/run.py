"""``run_batch``: jobs through a back-end into the results file, with a progress bar."""
from __future__ import annotations

import math
import os
import signal
import sys
import threading
import time
from contextlib import contextmanager

from kdh_kb.batch.backends import LocalPool, run_serial
from kdh_kb.batch.base import BatchInterrupted
from kdh_kb.batch.dask_backend import run_dask
from kdh_kb.batch.outputs import check_batch_paths
from kdh_kb.batch.results import STATUSES, ResultsFile, record_line, streamed_slim


class Progress:
    """tqdm bar (rate, ETA) on a terminal; otherwise a quiet line every 10 % or 30 s."""

    def __init__(self, total, initial=0, stream=None, bar=None):
        self.stream = stream or sys.stderr
        self.total, self.initial, self.n = total, initial, initial
        self.counts = dict.fromkeys(STATUSES, 0)
        self.t0 = self.last = time.monotonic()
        self.bar = None
        if bar is None:
            bar = hasattr(self.stream, "isatty") and self.stream.isatty()
        if bar:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, unit="job", file=self.stream, dynamic_ncols=True)

    def update(self, status):
        """Count one finished job.

        Parameters
        ----------
        status : str
            One of STATUSES.
        """
        self.n += 1
        self.counts[status] += 1
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix({k: v for k, v in self.counts.items() if v}, refresh=False)
            return
        now = time.monotonic()
        step = max(1, self.total // 10)
        if self.n == self.total or self.n % step == 0 or now - self.last > 30:
            self.last = now
            ran = self.n - self.initial
            rate = ran / max(now - self.t0, 1e-9)
            eta = (self.total - self.n) / rate if rate > 0 else float("inf")
            eta_s = f", ETA {eta:.0f} s" if math.isfinite(eta) else ""
            print(f"batch: {self.n}/{self.total} jobs ({self._counts()}), {rate:.3g} jobs/s{eta_s}",
                  file=self.stream, flush=True)

    def _counts(self):
        return ", ".join(f"{v} {k}" for k, v in self.counts.items() if v) or "none run"

    def close(self):
        """Close the tqdm bar (nothing for the quiet lines)."""
        if self.bar is not None:
            self.bar.close()


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP: handled like Ctrl-C (helpers ended, finished jobs kept)."""

    def __init__(self, signum):
        super().__init__(signum)
        self.signum = signum


STOP_SIGNALS = ("SIGTERM", "SIGHUP")      # the ones a platform has


@contextmanager
def signals_stop_the_batch():
    """While a batch runs, SIGTERM and SIGHUP raise ``Terminated`` in the main thread, so the same
    clean-up as for Ctrl-C ends every helper process (which run in sessions of their own and so do not
    get the terminal's signals).  A repeated signal during the clean-up is ignored.  Outside the main
    thread nothing is changed.

    Yields
    ------
    None
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum, frame):
        for sig in old:
            signal.signal(sig, signal.SIG_IGN)
        raise Terminated(signum)

    old = {}
    for name in STOP_SIGNALS:
        if hasattr(signal, name):
            sig = getattr(signal, name)
            old[sig] = signal.signal(sig, stop)
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


def run_batch(jobs, out, *, workers=None, client=None, timeout=None, resume=False, overwrite=False,
              progress=True, stream=None, unreadable=None, pool=None, summaries=None):
    """Run ``jobs`` and append their records to ``out``.

    Parameters
    ----------
    jobs : list of dict
        Jobs of ``load_jobs``.
    out : str or Path
        The results file; it may not be one of the jobs' files (BatchError before anything is written).
    workers : int or None
        0 runs in this process, N >= 1 in N helper processes (None: the number of CPUs).
    client : distributed.Client or None
        Run on Dask instead (overrides ``workers``).
    timeout : float or None
        Time limit per job in seconds where the job sets none.
    resume, overwrite : bool
        Skip the jobs recorded ok in ``out``; start ``out`` afresh.
    progress : bool
        Show a progress bar (or lines) on ``stream`` (text file or None: stderr).
    stream : text file or None
    unreadable : list or None
        Gets (line, reason) of each line of ``out`` that ``resume`` found unreadable (and dropped).
    pool : LocalPool or None
        Helpers launched beforehand, used instead of ``workers`` and closed here.
    summaries : dict or None
        Gets job hash -> what the summary needs of each job of this run (``streamed_slim``), so that it
        need not decode the job's line again (``summary_records``).

    Returns
    -------
    dict
        Counts: ``total``, ``skipped``, ``ran`` and one per status.

    Raises
    ------
    BatchInterrupted
        Ctrl-C, SIGTERM or SIGHUP, after closing the file with every finished job kept.
    """
    check_batch_paths(out, jobs=jobs)
    results = ResultsFile(out, resume=resume, overwrite=overwrite)
    todo = [j for j in jobs if j["hash"] not in results.done]
    counts = {"total": len(jobs), "skipped": len(jobs) - len(todo), "ran": 0} | dict.fromkeys(STATUSES, 0)
    if unreadable is not None:
        unreadable.extend(results.skipped)
    bar = Progress(len(jobs), counts["skipped"], stream=stream) if progress else None
    pools = [] if pool is None else [pool]
    try:
        with signals_stop_the_batch():
            _drain(todo, results, counts, bar, workers=workers, client=client, timeout=timeout, pools=pools,
                   summaries=summaries)
    except KeyboardInterrupt as exc:
        raise _interrupted(exc, counts, out) from None
    finally:
        for pool in pools:
            pool.close()
        results.close()
        if bar:
            bar.close()
    return counts


def _interrupted(exc, counts, out):
    """The BatchInterrupted that says what Ctrl-C or a stop signal left in ``out``."""
    signum = getattr(exc, "signum", signal.SIGINT)
    how = "interrupted" if signum == signal.SIGINT else f"stopped by {signal.Signals(signum).name}"
    return BatchInterrupted(f"{how}: {counts['ran']} job(s) of this run recorded in {out} "
                            f"({counts['skipped']} were already there); the jobs in flight were dropped. "
                            f"Run again with --resume to finish.", signum=int(signum))


def _drain(todo, results, counts, bar, *, workers, client, timeout, pools, summaries=None):
    """Run ``todo`` through the chosen back-end, each finished job's line into ``results``."""
    if not todo:
        return
    by_hash = {j["hash"]: j for j in todo}
    if client is not None:
        parts = run_dask(todo, client, timeout)
    elif workers == 0 and not pools:
        parts = run_serial(todo, timeout)
    else:
        if not pools:
            pools.append(LocalPool(min(workers or os.cpu_count() or 1, len(todo))))
        kinds = sorted({j["kind"] for j in todo})
        parts = pools[-1].shrink(len(todo)).start(kinds).run(todo, timeout)
    try:
        for part in parts:
            job = by_hash[part["hash"]]
            results.append(record_line(job, part))
            if summaries is not None and (slim := streamed_slim(job, part)) is not None:
                summaries[job["hash"]] = slim
            counts["ran"] += 1
            counts[part["status"]] += 1
            if bar:
                bar.update(part["status"])
    finally:
        parts.close()
