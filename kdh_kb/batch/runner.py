"""Batch planning jobs: sweep expansion, content hashes, execution back-ends, JSON-lines results, summary.

A *job* is one task (a base task file with some keys changed) and one document function (its *kind*:
grasp, plan, optimize, simulate or ``module:function``).  Jobs are plain dicts so that they pickle and
travel as JSON::

    {"index", "hash", "kind", "options", "data" (the task data), "path" (base task file),
     "params" ({key path: value}), "source" (the spec or task file given)}

Every back-end runs a job the same way: in a *helper process* (``python -m kdh_kb.batch.runner``) that
reads one job per line on stdin and answers one record per line.  Each helper has its own CLIPS
environment (clipspy objects neither pickle nor leave their process), and a job over its time limit is
stopped by killing its helper, which is then restarted.  The local back-end drives ``--jobs N`` helpers
from threads; the Dask back-end runs one helper per Dask worker thread.  Results are therefore the same
(same hashes, same payloads apart from the timing fields ``time``, ``worker``, ``finished``).

Records are appended to the results file one line per finished job, flushed and fsynced, so a crash loses
at most the jobs in flight; ``--resume`` skips every job whose hash is recorded ``ok`` and rewrites the
file first so that no job ever has two lines.
"""
from __future__ import annotations

import copy
import csv
import fcntl
import hashlib
import importlib
import inspect
import itertools
import json
import math
import os
import queue
import select
import signal
import socket
import subprocess
import sys
import threading
import time
import traceback
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from kdh_kb import __version__
from kdh_kb.documents.contract import jsonable
from kdh_kb.errors import KdhError, TaskError
from kdh_kb.io.sweep import is_sweep_data, parse_key_path, sweep_from_data
from kdh_kb.io.taskfile import (
    build_task,
    key_path_str,
    load_task_text,
    load_yaml_with_lines,
    read_source,
    validate,
)
from kdh_kb.resources import find_task

KIND_FUNCTIONS = {
    "grasp": ("kdh_kb.documents.grasp", "grasp_document"),
    "plan": ("kdh_kb.documents.plan", "plan_document"),
    "optimize": ("kdh_kb.documents.optimize", "optimize_document"),
    "simulate": ("kdh_kb.documents.simulate", "simulate_document"),
}
BLAS_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
TIMING_KEYS = ("time", "worker", "finished")   # record fields that differ between runs of one job
STATUSES = ("ok", "error", "timeout")


class BatchError(KdhError):
    """A batch that cannot start or cannot go on (results file, back-end, job kind)."""


class BatchInterrupted(KdhError):
    """Ctrl-C: the batch stopped; every finished job is in the results file."""


# ------------------------------------------------------------------------------------------------
# key paths into task data
def set_key(data, tokens, value):
    """Set ``value`` at the key path ``tokens`` (from ``parse_key_path``) of ``data``, in place.

    ``'*'`` selects every item of a list.  Missing mapping keys are created (``optimizer.solver`` in a
    task without an ``optimizer`` section); a missing list item or a wrong type raises ``KeyError`` with
    the part of the path that failed.
    """
    def walk(node, i, done):
        tok = tokens[i]
        last = i == len(tokens) - 1
        where = key_path_str(done) or "<top>"
        if tok == "*" or isinstance(tok, int):
            if not isinstance(node, list):
                raise KeyError(f"'{where}' is not a list, so [{tok}] selects nothing")
            idx = range(len(node)) if tok == "*" else [tok]
            if tok != "*" and not -len(node) <= tok < len(node):
                raise KeyError(f"'{where}' has {len(node)} items, so [{tok}] is out of range")
            for j in idx:
                if last:
                    node[j] = copy.deepcopy(value)
                else:
                    walk(node[j], i + 1, done + (j,))
            return
        if not isinstance(node, dict):
            raise KeyError(f"'{where}' is not a mapping, so it has no key '{tok}'")
        if last:
            node[tok] = copy.deepcopy(value)
            return
        if tok not in node:
            node[tok] = [] if isinstance(tokens[i + 1], int) or tokens[i + 1] == "*" else {}
        walk(node[tok], i + 1, done + (tok,))

    walk(data, 0, ())
    return data


def get_key(data, key, default=None):
    """The value at a key path without ``*`` (``value``, ``stability_interval[1]``), else ``default``."""
    node = data
    for tok in parse_key_path(key):
        try:
            node = node[tok]
        except (KeyError, IndexError, TypeError):
            return default
    return node


# ------------------------------------------------------------------------------------------------
# jobs and their hashes
def canonical_json(x):
    return json.dumps(jsonable(x), sort_keys=True, separators=(",", ":"), allow_nan=False)


def job_hash(kind, options, data):
    """SHA-256 of everything that decides a job's result: kind, options, the task data, the code version.

    The base file's path is left out on purpose: the same task content is the same job wherever the
    file lives (so results move between machines).
    """
    payload = canonical_json({"kind": kind, "options": options, "task": data, "kdh_kb": __version__})
    return hashlib.sha256(payload.encode()).hexdigest()


def resolve_kind(kind):
    """The document function of a job kind (imported lazily: the plan/optimize/simulate modules are
    optional here)."""
    if kind in KIND_FUNCTIONS:
        module, name = KIND_FUNCTIONS[kind]
    elif ":" in kind:
        module, name = kind.split(":", 1)
    else:
        raise BatchError(f"unknown job kind {kind!r}: one of {list(KIND_FUNCTIONS)} or 'module:function'")
    try:
        mod = importlib.import_module(module)
    except ImportError as exc:
        raise BatchError(f"job kind {kind!r} needs the module {module}, which cannot be imported ({exc})") from None
    fn = getattr(mod, name, None)
    if not callable(fn):
        raise BatchError(f"job kind {kind!r}: the module {module} has no function {name}()")
    return fn


def check_options(kind, options, fail):
    """Refuse options the kind's document function does not take (a typo would fail every job)."""
    fn = resolve_kind(kind)
    params = inspect.signature(fn).parameters.values()
    if any(p.kind == p.VAR_KEYWORD for p in params):
        return
    allowed = [p.name for p in params if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)][1:]
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        fail(f"job kind {kind!r} takes no option(s) {unknown}; its options are {allowed}")


def _read_yaml(path):
    text = read_source(path, "file")
    data, lines = load_yaml_with_lines(text, str(path))
    return text, data, lines


def _base_path(spec, base):
    """A base task named in a spec: relative to the spec's folder, else a bundled task by name."""
    p = Path(base)
    if not p.is_absolute() and spec.path is not None and (spec.path.parent / p).exists():
        return spec.path.parent / p
    return find_task(base)


def parameter_axes(spec):
    """The values of each parameter of a grid sweep (``values`` or ``linspace``), in spec order."""
    axes = []
    for p in spec.parameters:
        if "values" in p:
            axes.append(list(p["values"]))
        else:
            lo, hi, num = p["linspace"]
            axes.append([float(v) for v in np.linspace(lo, hi, num)])
    return axes


def random_points(spec):
    """``samples`` parameter points drawn with ``numpy.random.default_rng(seed)``: reproducible anywhere."""
    rng = np.random.default_rng(spec.seed)
    cols = []
    for p in spec.parameters:
        if "uniform" in p:
            cols.append([float(v) for v in rng.uniform(p["uniform"][0], p["uniform"][1], spec.samples)])
        elif "integers" in p:
            cols.append([int(v) for v in rng.integers(p["integers"][0], p["integers"][1], spec.samples,
                                                       endpoint=True)])
        else:
            vals = p["values"]
            cols.append([copy.deepcopy(vals[int(k)]) for k in rng.integers(0, len(vals), spec.samples)])
    return [tuple(c[s] for c in cols) for s in range(spec.samples)]


def expand_sweep(spec, kind=None, options=None):
    """The jobs of a sweep spec: every base task x every parameter point (grid or random sample).

    Each (parameter, value) is checked once against the task schema so that a bad value is reported at
    its spec line, before any job runs.  Geometry (an unreachable contact) is left to the job: it
    fails with its own error and the others go on.
    """
    kind = kind or spec.kind or "plan"
    options = spec.options if options is None else options
    check_options(kind, options, lambda msg: spec.fail(msg, ("options",) if "options" in spec.raw else ("kind",)))
    keys = [p["key"] for p in spec.parameters]
    tokens = [parse_key_path(k) for k in keys]
    points = list(itertools.product(*parameter_axes(spec))) if spec.sample == "grid" else random_points(spec)
    jobs = []
    for b, base in enumerate(spec.bases):
        path = _base_path(spec, base)
        where_base = ("base", b) if isinstance(spec.raw["base"], list) else ("base",)
        try:
            text, data0, lines0 = _read_yaml(path)
            load_task_text(text, path)          # the base itself must be a valid task
        except TaskError as exc:
            spec.fail(f"base task {base!r} cannot be used: {exc}", where_base)
        checked = set()
        for point in points:
            data = copy.deepcopy(data0)
            for i, (tok, value) in enumerate(zip(tokens, point)):
                try:
                    set_key(data, tok, value)
                except KeyError as exc:
                    spec.fail(f"key {keys[i]!r} does not fit the base task {base!r}: {exc.args[0]}",
                              ("parameters", i, "key"))
                marker = (i, canonical_json(value))
                if marker not in checked:   # the schema check of this one value, alone on the base
                    checked.add(marker)
                    single = set_key(copy.deepcopy(data0), tok, value)
                    try:
                        validate(single, str(path), {})
                    except TaskError as exc:
                        source = next(k for k in ("values", "linspace", "uniform", "integers")
                                      if k in spec.parameters[i])
                        spec.fail(f"the value {value!r} for {keys[i]!r} makes an invalid task: {exc}",
                                  ("parameters", i, source))
            job = {"kind": kind, "options": options, "data": data, "path": str(path),
                   "params": dict(zip(keys, point)), "source": str(spec.path or "<sweep>")}
            if spec.timeout is not None:
                job["timeout"] = spec.timeout
            jobs.append(job)
    return jobs


def task_job(path, kind="plan", options=None):
    """The job of one plain task file (no sweep)."""
    text, data, _ = _read_yaml(path)
    load_task_text(text, path)
    return {"kind": kind, "options": options or {}, "data": data, "path": str(path), "params": {},
            "source": str(path)}


def load_jobs(inputs, kind=None, options=None):
    """Jobs from sweep specs and task files (a file with a top-level ``sweep`` key is a spec).

    Returns (jobs, specs).  Jobs get their ``index`` (order of expansion) and ``hash``; a job that
    appears twice (same hash) is kept once.
    """
    jobs, specs = [], []
    for item in inputs:
        path = find_task(item)
        text, data, lines = _read_yaml(path)
        if is_sweep_data(data):
            spec = sweep_from_data(data, Path(path), lines)
            specs.append(spec)
            jobs.extend(expand_sweep(spec, kind, options))
        else:
            k = kind or "plan"
            check_options(k, options or {}, lambda msg: (_ for _ in ()).throw(BatchError(msg)))
            jobs.append(task_job(path, k, options))
    seen, out = set(), []
    for job in jobs:
        job["hash"] = job_hash(job["kind"], job["options"], job["data"])
        if job["hash"] not in seen:
            seen.add(job["hash"])
            job["index"] = len(out)
            out.append(job)
    return out, specs


# ------------------------------------------------------------------------------------------------
# running one job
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
    """One helper process (``python -m kdh_kb.batch.runner``), started on first use and after a kill."""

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
        self.proc = subprocess.Popen([sys.executable, "-m", "kdh_kb.batch.runner"], stdin=subprocess.PIPE,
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


# ------------------------------------------------------------------------------------------------
# back-ends: each yields record parts as jobs finish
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
        threads = [threading.Thread(target=w.start) for w in self.workers]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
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


def dask_client(scheduler=None, local=None):
    """A ``distributed.Client`` on ``scheduler`` (``tcp://host:8786``) or on a new LocalCluster of
    ``local`` worker processes (one thread each) on loopback.  Returns (client, cluster or None)."""
    try:
        import logging

        from distributed import Client, LocalCluster
    except ImportError:
        raise BatchError('the Dask back-end needs dask.distributed: pip install "kdh_kb[dask]"') from None
    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise BatchError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        try:
            client.wait_for_workers(1, timeout=60)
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
        cluster = LocalCluster(n_workers=local, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
    finally:
        if main:
            signal.signal(signal.SIGINT, old)
    return Client(cluster), cluster


# ------------------------------------------------------------------------------------------------
# the results file
def iter_records(path):
    """The records of a results file one by one (a torn last line from a crash is skipped)."""
    p = Path(path)
    if not p.exists():
        return
    with open(p) as fh:
        for line in fh:
            if not line.endswith("\n"):
                break
            try:
                yield json.loads(line)
            except json.JSONDecodeError:
                continue


def read_records(path):
    """All records of a results file (see ``iter_records``)."""
    return list(iter_records(path))


def slim_record(rec, figures=None):
    """A record with only what the summary needs: the result's top-level scalars and the ``figures``
    (key paths) -- so that summing up thousands of large documents does not hold them all."""
    res = rec.get("result")
    out = {k: rec.get(k) for k in ("hash", "kind", "task", "params", "status")}
    if isinstance(res, dict):
        small = {k: v for k, v in res.items() if not isinstance(v, (dict, list))}
        for f in figures or ():
            small[f] = get_key(res, f)
        out["result"] = small
    else:
        out["result"] = res
    return out


class ResultsFile:
    """Append-only JSON lines, one per finished job, each flushed and fsynced.

    A lock (``flock`` on ``OUT.lock``, released by the system when the process ends however it ends)
    keeps two batches from writing one file.
    """

    def __init__(self, path, resume=False, overwrite=False):
        self.path = Path(path)
        self.done = set()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock_path = self.path.with_name(self.path.name + ".lock")
        self._lock = open(self._lock_path, "a")
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._lock.close()
            raise BatchError(f"another batch is writing {self.path} (it holds {self._lock_path}); wait for it "
                             f"or choose another --out") from None
        try:
            if self.path.exists() and self.path.stat().st_size > 0 and not (resume or overwrite):
                n = sum(1 for _ in iter_records(self.path))
                raise BatchError(f"{self.path} already holds {n} record(s): pass --resume to go on with it, "
                                 f"--overwrite to start again, or choose another --out")
            if resume:
                self._compact()
            elif overwrite and self.path.exists():
                self.path.unlink()
            self.fh = open(self.path, "a")
        except BaseException:
            self._unlock()
            raise

    def _compact(self):
        """Keep one line per job (its ok line if it has one) and drop the failed ones, which run again.

        Streamed to a temporary file and renamed over the old one, so a crash here loses nothing.
        """
        if not self.path.exists():
            return
        tmp = self.path.with_name(self.path.name + ".tmp")
        with open(tmp, "w") as fh:
            for r in iter_records(self.path):
                h = r.get("hash")
                if h is None or h in self.done or r.get("status") != "ok":
                    continue
                self.done.add(h)
                fh.write(json.dumps(r, allow_nan=False) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, self.path)

    def append(self, line):
        """Append one record (a line from ``record_line``, or a dict) and make it durable."""
        if isinstance(line, dict):
            line = json.dumps(line, allow_nan=False)
        try:
            self.fh.write(line + "\n")
            self.fh.flush()
            os.fsync(self.fh.fileno())
        except OSError as exc:
            raise BatchError(f"cannot write the results file {self.path}: {exc.strerror}; the jobs recorded so "
                             f"far are kept, --resume goes on") from None

    def _unlock(self):
        try:
            self._lock_path.unlink()
        except OSError:
            pass
        self._lock.close()      # closing releases the flock

    def close(self):
        self.fh.close()
        self._unlock()


def record_line(job, part):
    """A results-file line: the job's identity and parameters, then what running it gave, ``result`` last.

    A helper's result arrives as JSON text (``result_json``) and is copied in without being decoded.
    """
    rec = {"hash": job["hash"], "index": job["index"], "source": job["source"], "base": job["path"],
           "task": job["data"].get("task"), "kind": job["kind"], "params": jsonable(job["params"]),
           "status": part["status"], "time": part.get("time"), "error": part.get("error"),
           "worker": part.get("worker"), "finished": datetime.now(timezone.utc).isoformat(timespec="seconds")}
    if part.get("traceback"):
        rec["traceback"] = part["traceback"]
    result = part["result_json"] if "result_json" in part else json.dumps(part.get("result"), allow_nan=False)
    return json.dumps(rec, allow_nan=False)[:-1] + ', "result": ' + result + "}"


def strip_timing(record):
    """A record without the fields that differ between runs (for comparing back-ends)."""
    def strip(x):
        if isinstance(x, dict):
            return {k: strip(v) for k, v in x.items() if not (k in TIMING_KEYS or k.startswith("time_"))}
        if isinstance(x, list):
            return [strip(v) for v in x]
        return x
    return strip(record)


# ------------------------------------------------------------------------------------------------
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
            try:
                from tqdm import tqdm
                self.bar = tqdm(total=total, initial=initial, unit="job", file=self.stream, dynamic_ncols=True)
            except ImportError:
                self.bar = None

    def update(self, status):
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
        if self.bar is not None:
            self.bar.close()


def run_batch(jobs, out, *, workers=None, client=None, timeout=None, resume=False, overwrite=False,
              progress=True, stream=None):
    """Run ``jobs`` and append their records to ``out``.

    ``workers``: 0 runs in this process, N >= 1 in N helper processes (default: the number of CPUs);
    ``client``: a ``distributed.Client`` (overrides ``workers``).  Returns a dict of counts
    (``total``, ``skipped``, ``ran``, and one per status); raises BatchInterrupted on Ctrl-C after
    closing the file, with every finished job kept.
    """
    results = ResultsFile(out, resume=resume, overwrite=overwrite)
    todo = [j for j in jobs if j["hash"] not in results.done]
    counts = {"total": len(jobs), "skipped": len(jobs) - len(todo), "ran": 0} | dict.fromkeys(STATUSES, 0)
    bar = Progress(len(jobs), counts["skipped"], stream=stream) if progress else None
    by_hash = {j["hash"]: j for j in todo}
    pool = None
    try:
        if not todo:
            return counts
        if client is not None:
            parts = run_dask(todo, client, timeout)
        elif workers == 0:
            parts = run_serial(todo, timeout)
        else:
            pool = LocalPool(min(workers or os.cpu_count() or 1, len(todo))).start()
            parts = pool.run(todo, timeout)
        try:
            for part in parts:
                results.append(record_line(by_hash[part["hash"]], part))
                counts["ran"] += 1
                counts[part["status"]] += 1
                if bar:
                    bar.update(part["status"])
        finally:
            parts.close()
    except KeyboardInterrupt:
        raise BatchInterrupted(f"interrupted: {counts['ran']} job(s) of this run recorded in {out} "
                               f"({counts['skipped']} were already there); the jobs in flight were dropped. "
                               f"Run again with --resume to finish.") from None
    finally:
        if pool is not None:
            pool.close()
        results.close()
        if bar:
            bar.close()
    return counts


# ------------------------------------------------------------------------------------------------
# summary
def record_success(rec):
    """A job succeeded when it ran (status ok) and its document does not say otherwise (``success``)."""
    if rec.get("status") != "ok":
        return False
    res = rec.get("result") or {}
    return isinstance(res, dict) and res.get("success") is True


def default_figures(records):
    """Top-level numbers of the ok documents (psi, omega, value, ...); success, ndim and times left out."""
    names = []
    for r in records:
        res = r.get("result")
        if r.get("status") == "ok" and isinstance(res, dict):
            for k, v in res.items():
                if isinstance(v, (int, float)) and not isinstance(v, bool) and k not in names \
                        and k not in ("success", "ndim") and not k.startswith("time"):
                    names.append(k)
    return names


def _sort_key(v):
    return (0, v, "") if isinstance(v, (int, float)) and not isinstance(v, bool) else (1, 0, canonical_json(v))


def summarize(records, keys, figures=None):
    """One row per parameter point: n, ok, errors, timeouts, success rate, mean of each figure.

    ``keys``: the swept key paths and record fields (the grouping); ``figures``: key paths into the result documents
    (default: every top-level number).  Returns (rows, figures).
    """
    figures = list(figures) if figures is not None else default_figures(records)
    groups = {}
    for r in records:
        params = r.get("params", {})
        # a key is a swept key path, or a record field (``kind``, ``task``) when the batch mixes them
        point = tuple(canonical_json(params[k] if k in params else r.get(k)) for k in keys)
        groups.setdefault(point, []).append(r)
    rows = []
    for point, recs in groups.items():
        row = {k: json.loads(v) for k, v in zip(keys, point)}
        row["n"] = len(recs)
        for s in STATUSES:
            row[s] = sum(r.get("status") == s for r in recs)
        row["success_rate"] = sum(record_success(r) for r in recs) / len(recs)
        for f in figures:
            vals = [r["result"][f] if f in r["result"] else get_key(r["result"], f)
                    for r in recs if r.get("status") == "ok" and isinstance(r.get("result"), dict)]
            vals = [float(v) for v in vals if isinstance(v, (int, float)) and not isinstance(v, bool)
                    and math.isfinite(v)]
            row[f] = float(np.mean(vals)) if vals else None
        rows.append(row)
    rows.sort(key=lambda row: tuple(_sort_key(row[k]) for k in keys))
    return rows, figures


def thresholds(rows, keys, key):
    """Per setting of the other swept keys: the smallest value of ``key`` whose jobs all succeed, and
    whether every larger value succeeds too (monotone) -- e.g. the smallest friction coefficient at which
    the peg grasp still holds.  Returns a list of dicts (others, smallest_success, largest_failure,
    monotone)."""
    others = [k for k in keys if k != key]
    groups = {}
    for row in rows:
        if isinstance(row[key], (int, float)) and not isinstance(row[key], bool):
            groups.setdefault(tuple(canonical_json(row[k]) for k in others), []).append(row)
    out = []
    for g, grp in groups.items():
        grp.sort(key=lambda r: r[key])
        ok = [r[key] for r in grp if r["success_rate"] == 1.0]
        bad = [r[key] for r in grp if r["success_rate"] < 1.0]
        smallest = min(ok) if ok else None
        out.append({"others": {k: json.loads(v) for k, v in zip(others, g)}, "smallest_success": smallest,
                    "largest_failure": max(bad) if bad else None,
                    "monotone": smallest is not None and all(b < smallest for b in bad), "values": len(grp)})
    return out


def binned_success(records, key, bins=10):
    """Success rate of the jobs in ``bins`` equal intervals of the numeric swept ``key`` (a random
    sample has one job per point, so a threshold per point says nothing; this does).  Returns a list of
    dicts (lo, hi, n, success_rate), empty bins left out."""
    pts = [(r["params"][key], record_success(r)) for r in records
           if isinstance(r.get("params", {}).get(key), (int, float)) and not isinstance(r["params"][key], bool)]
    if not pts:
        return []
    x = np.array([p[0] for p in pts], float)
    ok = np.array([p[1] for p in pts], bool)
    edges = np.linspace(x.min(), x.max(), bins + 1)
    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, bins - 1)
    return [{"lo": float(edges[b]), "hi": float(edges[b + 1]), "n": int(np.sum(idx == b)),
             "success_rate": float(ok[idx == b].mean())} for b in range(bins) if np.any(idx == b)]


def _fmt(v):
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    return v if isinstance(v, str) else canonical_json(v)


def format_table(rows, keys, figures):
    cols = list(keys) + ["n", "ok", "error", "timeout", "success_rate"] + list(figures)
    cells = [[_fmt(r.get(c)) for c in cols] for r in rows]
    widths = [max([len(c)] + [len(row[i]) for row in cells]) for i, c in enumerate(cols)]
    lines = [" | ".join(c.rjust(w) for c, w in zip(cols, widths)), "-+-".join("-" * w for w in widths)]
    lines += [" | ".join(x.rjust(w) for x, w in zip(row, widths)) for row in cells]
    return "\n".join(lines)


def write_csv(rows, keys, figures, path):
    cols = list(keys) + ["n", "ok", "error", "timeout", "success_rate"] + list(figures)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in rows:
            w.writerow(["" if r.get(c) is None else (canonical_json(r[c]) if isinstance(r[c], (list, dict))
                                                      else r[c]) for c in cols])
    return Path(path)


def plot_summary(rows, keys, figures, path):
    """Success rate (and each figure) against the first numeric swept key; None without matplotlib."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    numeric = [k for k in keys if all(isinstance(r[k], (int, float)) and not isinstance(r[k], bool) for r in rows)]
    if not numeric or not rows:
        return None
    x_key = numeric[0]
    others = [k for k in keys if k != x_key]
    groups = {}
    for r in rows:
        groups.setdefault(tuple(_fmt(r[k]) for k in others), []).append(r)
    panels = ["success_rate"] + [f for f in figures if any(r.get(f) is not None for r in rows)][:3]
    fig, axes = plt.subplots(len(panels), 1, figsize=(6, 2.2 * len(panels) + 0.6), sharex=True, squeeze=False)
    if len(groups) > 8 and all(len(g) == 1 for g in groups.values()):
        # a random sample: the success rate in bins, each figure as a scatter coloured by success
        fake = [{"params": {x_key: r[x_key]}, "status": "ok", "result": {"success": r["success_rate"] == 1.0}}
                for r in rows]
        b = binned_success(fake, x_key)
        axes[0, 0].step([v["lo"] for v in b] + [b[-1]["hi"]], [v["success_rate"] for v in b] + [b[-1]["success_rate"]],
                        where="post")
        axes[0, 0].set_ylabel("success rate (binned)")
        for ax, name in zip(axes[1:, 0], panels[1:]):
            for ok, colour in ((True, "tab:green"), (False, "tab:red")):
                pts = [(r[x_key], r[name]) for r in rows if r.get(name) is not None and (r["success_rate"] == 1.0) == ok]
                if pts:
                    ax.scatter(*zip(*pts), s=8, c=colour, label="succeeds" if ok else "fails")
            ax.set_ylabel(name)
            ax.legend(fontsize=7)
        for ax in axes[:, 0]:
            ax.grid(alpha=0.3)
        axes[0, 0].set_ylim(-0.05, 1.05)
        axes[-1, 0].set_xlabel(x_key)
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)
        return Path(path)
    for ax, name in zip(axes[:, 0], panels):
        for g, grp in list(groups.items())[:8]:
            grp = sorted(grp, key=lambda r: r[x_key])
            xs = [r[x_key] for r in grp if r.get(name) is not None]
            ys = [r[name] for r in grp if r.get(name) is not None]
            label = ", ".join(f"{k}={v}" for k, v in zip(others, g)) or None
            ax.plot(xs, ys, "o-", ms=3, label=label)
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylim(-0.05, 1.05)
    if others:
        axes[0, 0].legend(fontsize=7)
    axes[-1, 0].set_xlabel(x_key)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


# ------------------------------------------------------------------------------------------------
# bench



if __name__ == "__main__":
    serve()
