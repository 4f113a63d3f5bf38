"""The helper process that runs batch jobs (``python -m kdh_kb.batch.worker``) and its parent's handle.

The protocol: one job per line (JSON) on the helper's stdin, one record per line on its stdout (a JSON
header, a tab, the result document as JSON text).  Each helper has its own CLIPS environment (clipspy
objects neither pickle nor leave their process), and a job over its time limit is stopped by killing
its helper, which is then restarted.
"""
from __future__ import annotations

import copy
import json
import os
import select
import signal
import socket
import subprocess
import sys
import threading
import time
import traceback
from pathlib import Path

from kdh_kb.batch.jobs import BatchError, resolve_kind
from kdh_kb.documents.contract import jsonable
from kdh_kb.errors import KdhError
from kdh_kb.io.taskfile import build_task

BLAS_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
_KIND_CACHE = {}


def execute_job(job):
    """Run one job in this process: build its task, call its document function.

    Returns the part of the record the job decides: hash, status, time, error, result, worker.
    Never raises for a job's own failure: an exception becomes ``status: error`` with its message.
    """
    t0 = time.perf_counter()
    out = {"hash": job["hash"], "status": "ok", "error": None, "result": None}
    try:
        fn = _KIND_CACHE.get(job["kind"])
        if fn is None:
            fn = _KIND_CACHE[job["kind"]] = resolve_kind(job["kind"])
        task = build_task(copy.deepcopy(job["data"]), Path(job["path"]) if job.get("path") else None)
        doc = fn(task, **job["options"])
        if isinstance(doc, tuple):      # optimize_document returns (doc, OptResult): keep the document
            doc = doc[0]
        out["result"] = jsonable(doc)
        json.dumps(out["result"], allow_nan=False)    # must be writable: catch non-JSON values here
    except Exception as exc:  # a job's failure is data, the batch goes on
        out["status"] = "error"
        out["result"] = None
        out["error"] = f"{type(exc).__name__}: {exc}"
        if not isinstance(exc, KdhError):
            out["traceback"] = traceback.format_exc(limit=-4)
    out["time"] = time.perf_counter() - t0
    out["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return out


def serve(stdin=None, stdout=None):
    """The helper process: one job per line in, one record per line out, until end of input.

    The protocol uses a duplicate of the original stdout; fd 1 itself is pointed at stderr so that
    anything a job prints (CLIPS, a library) cannot corrupt the protocol.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # Ctrl-C is the parent's business
    if stdout is None:
        stdout = os.fdopen(os.dup(1), "w")
        os.dup2(2, 1)
        sys.stdout = sys.stderr
    stdin = stdin or sys.stdin
    stdout.write(json.dumps({"ready": os.getpid()}) + "\n")
    stdout.flush()
    for line in stdin:
        if not line.strip():
            continue
        rec = execute_job(json.loads(line))
        result = rec.pop("result")
        # header, a tab (never inside JSON text), the result: the parent copies the result without decoding it
        stdout.write(json.dumps(rec, allow_nan=False) + "\t" + json.dumps(result, allow_nan=False) + "\n")
        stdout.flush()


class WorkerProcess:
    """One helper process (``python -m kdh_kb.batch.worker``), started on first use and after a kill."""

    def __init__(self):
        self.proc = None
        self._lock = threading.Lock()

    def start(self):
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        # one BLAS thread per helper: the parallelism is across jobs, and OpenBLAS threads spinning
        # between the small calls of a plan job doubled its CPU time for no gain (measured); a user's
        # own setting wins
        for var in BLAS_THREAD_VARS:
            env.setdefault(var, "1")
        # a session of its own: a terminal's Ctrl-C reaches only the batch, which stops the helpers itself
        self.proc = subprocess.Popen([sys.executable, "-m", "kdh_kb.batch.worker"], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, env=env, bufsize=0, start_new_session=True)
        line = self._read_line(self.proc, None)
        if line is None:
            code = self.proc.wait()
            self.proc = None
            raise BatchError(f"a batch worker process could not start (exit code {code}); is kdh_kb installed "
                             f"for {sys.executable}?")

    @staticmethod
    def _read_line(proc, deadline):
        """One line from the helper ``proc``, or None at end of output; TimeoutError past ``deadline``."""
        buf = bytearray()
        fd = proc.stdout.fileno()
        while True:
            wait = None if deadline is None else max(0.0, deadline - time.monotonic())
            ready, _, _ = select.select([fd], [], [], wait)
            if not ready:
                raise TimeoutError
            chunk = os.read(fd, 1 << 16)
            if not chunk:
                return None
            buf += chunk
            if buf.endswith(b"\n"):
                return bytes(buf)

    def run(self, job, timeout=None):
        """Run ``job`` in the helper; a record part like ``execute_job``'s, also for timeouts and crashes.

        The job's own ``timeout`` (seconds, from its spec or ``--timeout``) wins over ``timeout``.
        """
        timeout = job.get("timeout", timeout)
        with self._lock:
            if self.proc is None or self.proc.poll() is not None:
                self.start()
            proc = self.proc        # kill() from another thread (Ctrl-C) may reset self.proc meanwhile
            t0 = time.monotonic()
            deadline = None if timeout is None else t0 + timeout
            try:
                proc.stdin.write((json.dumps(job, allow_nan=False) + "\n").encode())
                line = self._read_line(proc, deadline)
            except TimeoutError:
                self.kill()
                return self._failed(job, "timeout", f"the job passed its time limit of {timeout:g} s; its worker "
                                                    f"process was stopped (and is restarted for the next job)", t0)
            except (BrokenPipeError, ValueError, OSError):   # the pipe closed under us: the helper is gone
                line = None
            if line is None:
                code = proc.wait()
                if self.proc is proc:
                    self.proc = None
                return self._failed(job, "error", f"the worker process died (exit code {code}) while running "
                                                  f"the job", t0)
            header, _, result = line.rstrip(b"\n").partition(b"\t")
            part = json.loads(header)
            part["result_json"] = result.decode()
            return part

    @staticmethod
    def _failed(job, status, message, t0):
        return {"hash": job["hash"], "status": status, "error": message, "result": None,
                "time": time.monotonic() - t0, "worker": f"{socket.gethostname()}:{os.getpid()}"}

    def kill(self):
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
        if self.proc is not None:
            try:
                self.proc.stdin.close()   # end of input: the helper leaves its loop
                self.proc.wait(timeout=5)
            except (OSError, subprocess.TimeoutExpired):
                self.kill()
            self.proc = None


if __name__ == "__main__":
    serve()
