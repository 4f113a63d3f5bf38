"""The helper process that runs batch jobs (``python -m kdh_kb.batch.worker``) and its parent's handle.

The protocol: one job per line (JSON) on the helper's stdin, one record per line on its stdout (a JSON
header, a tab, the result document as JSON text).  Each helper has its own CLIPS environment (clipspy
objects neither pickle nor leave their process), and a job over its time limit is stopped by killing
its helper, which is then restarted.

Nothing here waits forever on a live helper: a job that cannot be encoded is refused before it is sent,
a helper whose pipe breaks is killed before it is waited for, and the parent reads each helper's output
in a thread (portable: no ``select`` on pipes), so every wait has a deadline or ends at end of output.
The helper, in turn, reads its input in a thread and exits as soon as that pipe closes: when the parent
dies in any way (even ``kill -9``) its helpers follow, also in the middle of a job.
"""
from __future__ import annotations

import copy
import importlib
import json
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
import traceback
from pathlib import Path

from kdh_kb.batch.base import BatchError, time_limit
from kdh_kb.errors import KdhError

BLAS_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
# glibc's allocator in a helper: arrays up to 256 MB come from the heap and freed memory stays there
# (up to 512 MB at its top) for the next job.  With glibc's defaults every array above its mmap
# threshold (at most 32 MB) is mapped afresh and every page touched again faults: a peg plan job took
# about 1200 minor page faults and 5 ms of system time (of 80 ms), and none with these (measured).
# Both are needed: either alone turns off glibc's adaptive threshold and faults more.  Other C
# libraries ignore the variables; a user's own setting wins.
HELPER_MALLOC_ENV = {"MALLOC_MMAP_THRESHOLD_": str(256 << 20), "MALLOC_TRIM_THRESHOLD_": str(512 << 20)}
_KIND_CACHE = {}


def execute_job(job):
    """Run one job in this process: build its task, call its document function.

    Parameters
    ----------
    job : dict
        A job (``jobs.py``): ``hash``, ``kind``, ``options``, ``data``, ``path``.

    Returns
    -------
    dict
        The part of the record the job decides: ``hash``, ``status``, ``time`` (s), ``error``,
        ``result_json`` (the result document as JSON text), ``top`` (its top-level values that are
        neither mappings nor lists, ``top_scalars``) and ``nested`` (the names of the others), ``worker``;
        ``traceback`` for an
        unexpected exception.  A job's own failure never raises: it becomes ``status: error`` with
        its message.
    """
    # imported here, not above: a batch launches its helpers with only this module's handle imported
    from kdh_kb.batch.checked import check_task_data, document_json, top_scalars
    from kdh_kb.batch.jobs import resolve_kind
    from kdh_kb.io.taskfile import build_task

    t0 = time.perf_counter()
    out = {"hash": job["hash"], "status": "ok", "error": None}
    try:
        fn = _KIND_CACHE.get(job["kind"])
        if fn is None:
            fn = _KIND_CACHE[job["kind"]] = resolve_kind(job["kind"])
        path = Path(job["path"]) if job.get("path") else None
        data = copy.deepcopy(job["data"])
        check_task_data(data, str(path) if path else "<task>")     # each section once per content
        doc = fn(build_task(data, path, checked=True), **job["options"])
        if isinstance(doc, tuple):      # optimize_document returns (doc, OptResult): keep the document
            doc = doc[0]
        # encoded once, here: a non-JSON value fails this job, and the text is what the results file holds
        out["result_json"] = document_json(doc)
        out["top"] = top_scalars(doc)       # the summary's part of it, so that the batch need not decode it
        if out["top"] is not None:
            out["nested"] = sorted(str(k) for k in doc if str(k) not in out["top"])
    except Exception as exc:  # a job's failure is data, the batch goes on
        out["status"] = "error"
        out["result_json"] = "null"
        out["error"] = f"{type(exc).__name__}: {exc}"
        if not isinstance(exc, KdhError):
            out["traceback"] = traceback.format_exc(limit=-4)
    out["time"] = time.perf_counter() - t0
    out["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return out


JOB_FIELDS = ("hash", "kind", "options", "data", "path")     # what a helper needs of a job
START_TIMEOUT = 120.0      # s for a new helper to import kdh_kb (and a warm-up's kinds) and say so
PIPELINE_DEPTH = 2         # jobs waiting in a helper's input: it never idles between two jobs


def one_by_one(jobs):
    """A ``take`` for ``WorkerProcess.run_jobs`` that hands out ``jobs`` in order.

    Parameters
    ----------
    jobs : iterable of dict

    Returns
    -------
    callable
        ``take(ahead) -> dict or None``: the next job, None when there is none left.
    """
    it = iter(jobs)
    return lambda ahead: next(it, None)


def _read_jobs(stdin, lines, exit_at_end):
    """The helper's input thread: each line into ``lines``; at end of input (the parent closed the pipe,
    or died) leave at once -- also in the middle of a job, which nobody waits for any more."""
    try:
        for line in stdin:
            lines.put(line)
    except (OSError, ValueError):
        pass
    if exit_at_end:
        os._exit(0)
    lines.put(None)


def warm(kinds):
    """Import the document functions of ``kinds`` now, before the first job needs them.  A kind that
    cannot be imported is only noted: its jobs report the same error themselves.

    Parameters
    ----------
    kinds : list of str

    Returns
    -------
    dict
        ``{"warmed": kinds, "failed": {kind: reason}}``.
    """
    from kdh_kb.batch.jobs import resolve_kind

    failed = {}
    for kind in kinds:
        try:
            if kind not in _KIND_CACHE:
                _KIND_CACHE[kind] = resolve_kind(kind)
        except Exception as exc:  # noqa: BLE001 (reported by each job of the kind)
            failed[kind] = f"{type(exc).__name__}: {exc}"
    return {"warmed": list(kinds), "failed": failed}


def answer(line):
    """The answer line for one input line: for a job, its record (header, a tab, the result); for a
    warm-up request ``{"warm": [kinds]}``, one JSON line.

    Parameters
    ----------
    line : str
        One input line (JSON).

    Returns
    -------
    str
        One output line, with its newline.  A line that is not a job is answered with an error record.
    """
    try:
        job = json.loads(line)
        if isinstance(job, dict) and "warm" in job:
            return json.dumps(warm(job["warm"])) + "\n"
        rec = execute_job(job)
    except (ValueError, TypeError, KeyError) as exc:     # a line that is not a job: answered, not fatal
        rec = {"hash": None, "status": "error", "result_json": "null", "time": 0.0,
               "error": f"the worker could not read the job: {type(exc).__name__}: {exc}"}
    result = rec.pop("result_json")
    # header, a tab (never inside JSON text), the result: the parent copies the result without decoding it
    return json.dumps(rec, allow_nan=False) + "\t" + result + "\n"


def serve(stdin=None, stdout=None):
    """The helper process: one job per line in, one record per line out, until end of input.

    The protocol uses a duplicate of the original stdout; fd 1 itself is pointed at stderr so that
    anything a job prints (CLIPS, a library) cannot corrupt the protocol.

    Parameters
    ----------
    stdin : text file or None
        Where jobs come from (None: the process's stdin; the helper then leaves at its end at once).
    stdout : text file or None
        Where answers go (None: a duplicate of the process's stdout).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # Ctrl-C is the parent's business
    for module in ("kdh_kb.batch.checked", "kdh_kb.batch.jobs", "kdh_kb.io.taskfile"):   # every job's, before "ready"
        importlib.import_module(module)
    real = stdout is None
    if real:
        stdout = os.fdopen(os.dup(1), "w")
        os.dup2(2, 1)
        sys.stdout = sys.stderr
    stdout.write(json.dumps({"ready": os.getpid()}) + "\n")
    stdout.flush()
    lines = queue.Queue()       # read after "ready" is out: an input closed at once still hears it
    threading.Thread(target=_read_jobs, args=(stdin or sys.stdin, lines, real), daemon=True).start()
    while (line := lines.get()) is not None:
        if line.strip():
            stdout.write(answer(line))
            stdout.flush()


def _pump(stream, lines):
    """The parent's reader thread of one helper: its output lines into ``lines``, None at the end."""
    try:
        for line in iter(stream.readline, b""):
            lines.put(line)
    except (OSError, ValueError):
        pass
    lines.put(None)


class WorkerProcess:
    """One helper process (``python -m kdh_kb.batch.worker``), started on first use and after a kill.

    ``drop_env``: environment variables the helper must not inherit (the Dask path drops the nanny's
    ``MALLOC_TRIM_THRESHOLD_`` of 64 kB, which slows numpy in the helper; it gets HELPER_MALLOC_ENV).
    ``launch()`` starts the process and returns at once (it imports while the caller goes on); the first
    job, or ``start()``, waits for it.
    """

    def __init__(self, drop_env=()):
        self.proc = None
        self.drop_env, self.kinds = tuple(drop_env), ()
        self._lines = None
        self._unread = 0            # answers still due before job answers: "ready", warm-ups
        self._deadline = None       # by when they are due

    def launch(self, kinds=()):
        """Start the helper without waiting.

        Parameters
        ----------
        kinds : iterable of str
            Job kinds whose modules it imports at once.

        Returns
        -------
        WorkerProcess
            This handle.
        """
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        for var in self.drop_env:
            env.pop(var, None)
        # one BLAS thread per helper: the parallelism is across jobs, and OpenBLAS threads spinning
        # between the small calls of a plan job doubled its CPU time for no gain (measured); a user's
        # own setting wins
        for var in BLAS_THREAD_VARS:
            env.setdefault(var, "1")
        for var, value in HELPER_MALLOC_ENV.items():
            env.setdefault(var, value)
        # a session of its own: a terminal's Ctrl-C reaches only the batch, which stops the helpers itself
        self.proc = subprocess.Popen([sys.executable, "-m", "kdh_kb.batch.worker"], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, env=env, start_new_session=True)
        self._lines = queue.Queue()
        threading.Thread(target=_pump, args=(self.proc.stdout, self._lines), daemon=True).start()
        self._unread, self._deadline = 1, time.monotonic() + START_TIMEOUT
        self.kinds = ()
        self.warm(kinds)
        return self

    def warm(self, kinds):
        """Ask the helper to import the modules of ``kinds`` (answered before the next job's answer).

        Parameters
        ----------
        kinds : iterable of str
            Job kinds; those asked for before are not asked again.
        """
        new = tuple(k for k in kinds if k not in self.kinds)
        if not new or self.proc is None:
            return
        self.kinds += new
        try:
            self.proc.stdin.write((json.dumps({"warm": list(new)}) + "\n").encode())
            self.proc.stdin.flush()
        except (OSError, ValueError):     # gone already: the next wait says so
            return
        self._unread += 1
        self._deadline = time.monotonic() + START_TIMEOUT

    def ready(self):
        """Wait for the answers due before any job's (``ready``, warm-ups); BatchError if the helper
        does not give them within START_TIMEOUT."""
        while self._unread:
            try:
                line = self._read_line(self._deadline)
            except TimeoutError:
                line = None
            if line is None:
                self.kill()
                raise BatchError(f"a batch worker process could not start within {START_TIMEOUT:g} s; is "
                                 f"kdh_kb installed for {sys.executable}?")
            self._unread -= 1

    def start(self, kinds=()):
        """Start the helper and wait until it (and its warm-up) is ready.

        Parameters
        ----------
        kinds : iterable of str
            Job kinds whose modules it imports first.

        Returns
        -------
        WorkerProcess
            This handle.

        Raises
        ------
        BatchError
            The helper did not answer within START_TIMEOUT.
        """
        self.launch(kinds)
        self.ready()
        return self

    def _read_line(self, deadline):
        """The helper's next output line, or None at end of output; TimeoutError past ``deadline``."""
        if deadline is None:
            return self._lines.get()           # ends: the reader puts None when the helper's output closes
        try:
            return self._lines.get(timeout=max(0.0, deadline - time.monotonic()))
        except queue.Empty:
            raise TimeoutError from None

    def run(self, job, timeout=None):
        """Run ``job`` in the helper; a record part like ``execute_job``'s, also for timeouts and crashes.

        Parameters
        ----------
        job : dict
        timeout : float or None
            Seconds; the job's own ``timeout`` (from its spec or ``--timeout``) wins over it.

        Returns
        -------
        dict
            The record part.
        """
        return next(self.run_jobs(one_by_one([job]), timeout, depth=1))

    def run_jobs(self, take, timeout=None, depth=PIPELINE_DEPTH, stop=None):
        """Yield a record part for each job that ``take(ahead)`` hands out (None: no more for now).

        Up to ``depth`` jobs wait in the helper's input, so that it goes from one job to the next without
        waiting for this process; ``ahead`` tells ``take`` that the job would wait behind another (a pool
        refuses that when other helpers could start it sooner).  A job's clock starts when the one before
        it answers.  A job past its time limit, or one whose helper dies, is recorded; the helper is
        restarted and the jobs queued behind it are sent again.

        Parameters
        ----------
        take : callable
            ``take(ahead) -> dict or None``, the next job.
        timeout : float or None
            Seconds per job where the job sets none.
        depth : int
            Jobs in the helper at a time.
        stop : threading.Event or None
            Set: the stream ends, dropping the jobs in flight.

        Yields
        ------
        dict
            The record part of each job, in the order they were taken.
        """
        waiting, sent = [], []           # jobs to send again after a restart; (job, limit) in the helper
        head_start = time.monotonic()
        while stop is None or not stop.is_set():
            while len(sent) < depth:
                job = waiting.pop(0) if waiting else take(bool(sent))
                if job is None:
                    break
                line, limit, refused = self._encode(job, timeout)
                if refused is not None:
                    yield refused
                    continue
                # restarted only with nothing in flight: a helper that died under jobs already sent is
                # found by reading its end of output (below), and those jobs are sent again from there
                if not sent and (self.proc is None or self.proc.poll() is not None):
                    self.start(self.kinds)
                self.ready()
                if not sent:
                    head_start = time.monotonic()
                self._send(line)
                sent.append((job, limit))
            if not sent:
                return
            part, head_start, lost = self._answer(sent, head_start)
            waiting[:0] = lost
            yield part

    def _answer(self, sent, head_start):
        """The part of the first job in ``sent`` (removed from it); returns (part, the next job's start,
        the jobs lost with a stopped or dead helper, to be sent again)."""
        job, limit = sent.pop(0)
        proc = self.proc        # kill() from another thread (Ctrl-C) may reset self.proc meanwhile
        try:
            out = self._read_line(None if limit is None else head_start + limit)
        except TimeoutError:
            self.kill()
            lost = [j for j, _ in sent]
            sent.clear()
            return self._failed(job, "timeout", f"the job passed its time limit of {limit:g} s; its worker "
                                                f"process was stopped (and is restarted for the next job)",
                                head_start), time.monotonic(), lost
        if out is None:
            code = self._end(proc) if proc is not None else None
            lost = [j for j, _ in sent]
            sent.clear()
            return self._failed(job, "error", f"the worker process died (exit code {code}) while running "
                                              f"the job", head_start), time.monotonic(), lost
        header, _, result = out.rstrip(b"\n").partition(b"\t")
        part = json.loads(header)
        part["hash"] = job["hash"]
        part["result_json"] = result.decode()
        return part, time.monotonic(), []

    def _encode(self, job, timeout):
        """(line, time limit, None), or (None, None, the part of a job refused before the helper sees it)."""
        try:
            limit = time_limit(job.get("timeout", timeout))
            line = json.dumps({k: job.get(k) for k in JOB_FIELDS}, allow_nan=False) + "\n"
        except (BatchError, ValueError, TypeError) as exc:
            why = str(exc) if isinstance(exc, BatchError) else \
                f"the job holds a value JSON cannot carry (NaN, infinity or a non-JSON type): {exc}"
            return None, None, self._failed(job, "error", why, time.monotonic())
        return line, limit, None

    def _send(self, line):
        try:
            self.proc.stdin.write(line.encode())
            self.proc.stdin.flush()
        except (OSError, ValueError, AttributeError):   # the pipe broke: the answer's end of output says so
            pass

    def _end(self, proc):
        """Exit code of a helper whose output ended; killed first if it lingers (never waited on alive)."""
        try:
            code = proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            code = proc.wait()
        if self.proc is proc:
            self.kill()
        return code

    @staticmethod
    def _failed(job, status, message, t0):
        return {"hash": job["hash"], "status": status, "error": message, "result": None,
                "time": time.monotonic() - t0, "worker": f"{socket.gethostname()}:{os.getpid()}"}

    @property
    def pid(self):
        """The helper's process id, None when it is not running.

        Returns
        -------
        int or None
        """
        return None if self.proc is None else self.proc.pid

    def kill(self):
        """Kill the helper now and close its pipes (it is started again on next use)."""
        proc, self.proc = self.proc, None
        if proc is not None:
            try:
                proc.kill()
                proc.wait()
            except OSError:
                pass
            for pipe in (proc.stdin, proc.stdout):   # many timeouts must not leak file descriptors
                try:
                    pipe.close()
                except OSError:
                    pass

    def close(self):
        """End the helper: its input closed (it leaves at once), killed if it has not left within 5 s."""
        if self.proc is not None:
            try:
                self.proc.stdin.close()   # end of input: the helper leaves at once
                self.proc.wait(timeout=5)
            except (OSError, ValueError, subprocess.TimeoutExpired):
                pass
            self.kill()


if __name__ == "__main__":
    serve()
