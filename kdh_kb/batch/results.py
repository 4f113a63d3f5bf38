"""The results file: JSON lines, one record per finished job, each flushed and fsynced, so a crash
loses at most the jobs in flight; ``--resume`` skips every job whose hash is recorded ``ok`` and rewrites
the file first so that no job ever has two lines."""
from __future__ import annotations

import fcntl
import json
import os
from datetime import UTC, datetime
from pathlib import Path

from kdh_kb.batch.jobs import BatchError, get_key
from kdh_kb.documents.contract import jsonable

TIMING_KEYS = ("time", "worker", "finished")   # record fields that differ between runs of one job
STATUSES = ("ok", "error", "timeout")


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
           "worker": part.get("worker"), "finished": datetime.now(UTC).isoformat(timespec="seconds")}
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
