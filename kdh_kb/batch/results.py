"""The results file: JSON lines, one record per finished job, each flushed as its job finishes (in the
system's hands: a crash of the batch, even ``kill -9``, loses at most the jobs in flight) and fsynced
within SYNC_INTERVAL and one fsync (in a thread of its own, so that the disk's latency does not hold
up the batch);
``--resume`` skips every job whose hash is recorded ``ok`` and rewrites the file first so that no job
ever has two lines."""
from __future__ import annotations

import json
import os
import re
import threading
from datetime import UTC, datetime
from pathlib import Path

from kdh_kb.batch.base import BatchError
from kdh_kb.batch.keys import get_key, parse_key_path
from kdh_kb.documents.contract import jsonable

TIMING_KEYS = ("time", "worker", "finished")   # record fields that differ between runs of one job
STATUSES = ("ok", "error", "timeout")


def _not_a_constant(name):
    raise ValueError(f"the number {name} (a result is never NaN or infinite)")


def parse_record(raw):
    """The record of one raw line of a results file, or the reason it is unreadable.

    Parameters
    ----------
    raw : bytes
        One line, with its newline.

    Returns
    -------
    dict or str
        The record, or the reason (a torn line, not UTF-8, not JSON, NaN, no valid hash or status).
    """
    if not raw.endswith(b"\n"):
        return "a torn line (no newline: a crash while it was written)"
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        return f"not UTF-8 (byte {exc.start})"
    try:
        rec = json.loads(text, parse_constant=_not_a_constant)
    except RecursionError:
        return "JSON nested too deep"
    except ValueError as exc:
        return f"not JSON ({exc})" if not isinstance(exc, json.JSONDecodeError) else f"not JSON ({exc.msg})"
    if not isinstance(rec, dict):
        return f"a JSON {type(rec).__name__}, not a record (an object)"
    h = rec.get("hash")
    if not (isinstance(h, str) and h):
        return f"the job hash {h!r} is not a string" if "hash" in rec else "no job hash"
    if rec.get("status") not in STATUSES:
        return f"the status {rec.get('status')!r} is none of {list(STATUSES)}"
    if not isinstance(rec.get("params", {}), dict):
        return "'params' is not a mapping"
    return rec


def iter_records(path, skipped=None):
    """The records of a results file one by one.  A line that is not a record (torn by a crash, not
    UTF-8, not a JSON object, without a valid hash or status, holding NaN) is skipped.

    Parameters
    ----------
    path : str or Path
        The results file (none there: no records).
    skipped : list or None
        (line number, reason) of each skipped line is appended to it.

    Yields
    ------
    dict
    """
    p = Path(path)
    if not p.is_file():
        return
    with open(p, "rb") as fh:
        for lineno, raw in enumerate(fh, 1):
            if not raw.strip():
                continue
            rec = parse_record(raw)
            if isinstance(rec, str):
                if skipped is not None:
                    skipped.append((lineno, rec))
                continue
            yield rec


def describe_skipped(skipped, limit=5):
    """'3 unreadable line(s) skipped: line 4 (not UTF-8), ...' for a user.

    Parameters
    ----------
    skipped : list of (int, str)
    limit : int
        Lines named before "and N more".

    Returns
    -------
    str
    """
    shown = ", ".join(f"line {n} ({why})" for n, why in skipped[:limit])
    more = f", and {len(skipped) - limit} more" if len(skipped) > limit else ""
    return f"{len(skipped)} unreadable line(s) skipped: {shown}{more}"


def read_records(path):
    """All records of a results file (see ``iter_records``).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    list of dict
    """
    return list(iter_records(path))


def slim_record(rec, figures=None):
    """A record with only what the summary needs: the result's top-level scalars and the ``figures``
    (key paths) -- so that summing up thousands of large documents does not hold them all.

    Parameters
    ----------
    rec : dict
    figures : list of str or None

    Returns
    -------
    dict
        ``hash``, ``kind``, ``task``, ``params``, ``status``, ``result``.
    """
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


SYNC_INTERVAL = 0.1     # s between the starts of two fsyncs: one covers every line of its interval


_HASH_PREFIX = re.compile(rb'\{"hash": "([0-9a-f]{64})"')     # how record_line begins a line


def streamed_slim(job, part):
    """What the summary needs of a job that just finished, from its record part's ``top`` and ``nested``
    (the helper's ``top_scalars`` of its document and the names of the other top-level keys), without
    decoding its result; None when the part has none (a failed job, a document that is not a mapping).

    Parameters
    ----------
    job : dict
    part : dict

    Returns
    -------
    dict or None
        ``slim``: its ``slim_record`` without figures; ``nested``: set of str.
    """
    if part.get("top") is None or part["status"] != "ok":
        return None
    slim = {"hash": job["hash"], "kind": job["kind"], "task": job["data"].get("task"),
            "params": json.loads(json.dumps(jsonable(job["params"]), allow_nan=False)), "status": part["status"],
            "result": part["top"]}
    return {"slim": slim, "nested": set(part.get("nested", ()))}


def _top_level(figure):
    try:
        return parse_key_path(figure) == [figure]
    except ValueError:
        return False


def _kept_slim(kept, figures):
    """``slim_record(record, figures)`` from a job's kept summary, or None when a figure is not a
    top-level value of its document (a key path into it, or a top-level list or mapping)."""
    if kept is None or not all(_top_level(f) and f not in kept["nested"] for f in figures or ()):
        return None
    slim = dict(kept["slim"], result=dict(kept["slim"]["result"]))
    for f in figures or ():
        slim["result"][f] = slim["result"].get(f)            # get_key's None where the document has none
    return slim


def summary_records(path, hashes, figures=None, streamed=None):
    """The slim records (``slim_record``) of the jobs ``hashes`` in a results file, in file order.  The
    line of a job in ``streamed`` (``streamed_slim``, kept as the batch ran) is not decoded when every
    figure is a top-level value of its document; every other line is read as ``iter_records`` reads it.

    Parameters
    ----------
    path : str or Path
    hashes : set of str
    figures : list of str or None
    streamed : dict or None
        Job hash -> what ``streamed_slim`` kept of it.

    Yields
    ------
    dict
    """
    streamed = streamed or {}
    p = Path(path)
    if not p.is_file():
        return
    with open(p, "rb") as fh:
        for raw in fh:
            m = _HASH_PREFIX.match(raw)
            slim = _kept_slim(streamed.get(m.group(1).decode()), figures) if m and raw.endswith(b"\n") else None
            if slim is not None:
                if slim["hash"] in hashes:
                    yield slim
                continue
            rec = parse_record(raw) if raw.strip() else "blank"
            if isinstance(rec, dict) and rec["hash"] in hashes:
                yield slim_record(rec, figures)


class Syncer:
    """fsync of one open file in a thread of its own, run again whenever lines were written since the
    last one began, at most one each ``interval`` seconds (group commit: a batch of short jobs costs
    one fsync per interval, not one per line; ``finish`` does not wait for it).  An fsync error is
    raised by the next ``request`` or by ``finish``."""

    def __init__(self, fh, interval=SYNC_INTERVAL):
        self.fh, self.error, self.stopping, self.interval = fh, None, False, interval
        self.wanted, self.closing = threading.Event(), threading.Event()
        self.thread = threading.Thread(target=self._loop, daemon=True, name="kdh-results-fsync")
        self.thread.start()

    def _loop(self):
        while True:
            self.wanted.wait()
            self.wanted.clear()
            stopping = self.stopping
            try:
                os.fsync(self.fh.fileno())
            except (OSError, ValueError) as exc:
                self.error = exc
                return
            if stopping:
                return
            self.closing.wait(self.interval)        # the lines of the next interval wait for one fsync

    def request(self):
        """Ask for an fsync of what was written so far (it runs in the syncer's thread).

        Raises
        ------
        OSError
            The error of an earlier fsync.
        """
        if self.error is not None:
            raise self.error
        self.wanted.set()

    def finish(self):
        """The last fsync done (it covers every line written before this call)."""
        self.stopping = True
        self.closing.set()
        self.wanted.set()
        self.thread.join()
        if self.error is not None:
            raise self.error


class ResultsFile:
    """Append-only JSON lines, one per finished job, each flushed at once and fsynced by a ``Syncer``.

    Every file operation goes to the resolved path (through symlinks), and a lock on it (``OUT.lock``
    beside the resolved file, through ``filelock``: released by the system when the process ends however
    it ends) keeps two batches from writing one file, whatever names they reach it by.  ``skipped``:
    (line number, reason) of each unreadable line met when resuming, dropped by the rewrite.
    """

    def __init__(self, path, resume=False, overwrite=False):
        from filelock import FileLock, Timeout  # imported here: only a batch needs it

        self.path = Path(path)
        self.real = Path(os.path.realpath(self.path))
        self.done, self.skipped = set(), []
        try:
            self.real.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BatchError(f"cannot create the folder of the results file {self.path}: {exc.strerror}") from None
        self._lock_path = self.real.with_name(self.real.name + ".lock")
        self._lock = FileLock(str(self._lock_path))
        try:
            self._lock.acquire(blocking=False)
        except Timeout:
            raise BatchError(f"another batch is writing {self.real} (it holds {self._lock_path}); wait for it "
                             f"or choose another --out") from None
        except OSError as exc:
            raise BatchError(f"cannot lock the results file {self.path} ({self._lock_path}): {exc.strerror}") from None
        try:
            self._open(resume, overwrite)
        except BaseException:
            self._lock.release()
            raise

    def _open(self, resume, overwrite):
        if self.real.is_file() and self.real.stat().st_size > 0 and not (resume or overwrite):
            n = sum(1 for _ in iter_records(self.real))
            raise BatchError(f"{self.path} already holds {n} record(s): pass --resume to go on with it, "
                             f"--overwrite to start again, or choose another --out")
        if resume:
            self._compact()
        try:
            self.fh = open(self.real, "w" if overwrite else "a")    # noqa: SIM115 (closed in close())
        except OSError as exc:
            raise BatchError(f"cannot write the results file {self.path}: {exc.strerror}") from None
        self._syncer = Syncer(self.fh)

    def _compact(self):
        """Keep one line per job (its ok line if it has one) and drop the failed and unreadable ones
        (their jobs run again).  Streamed to a temporary file renamed over the old one: a crash here
        loses nothing."""
        if not self.real.is_file():
            return
        tmp = self.real.with_name(self.real.name + ".tmp")
        with open(tmp, "w") as fh:
            for r in iter_records(self.real, self.skipped):
                h = r["hash"]
                if h in self.done or r["status"] != "ok":
                    continue
                self.done.add(h)
                fh.write(json.dumps(r, allow_nan=False) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, self.real)

    def append(self, line):
        """Append one record: flushed now, fsynced soon.

        Parameters
        ----------
        line : str or dict
            A line from ``record_line`` (without its newline), or a record.

        Raises
        ------
        BatchError
            The file cannot be written (the records so far are kept).
        """
        if isinstance(line, dict):
            line = json.dumps(line, allow_nan=False)
        try:
            self.fh.write(line + "\n")
            self.fh.flush()
            self._syncer.request()
        except OSError as exc:
            raise self._write_error(exc) from None

    def _write_error(self, exc):
        return BatchError(f"cannot write the results file {self.path}: {exc.strerror or exc}; the jobs recorded "
                          f"so far are kept, --resume goes on")

    def close(self):
        """Every line on disk (the last fsync), the file closed, the lock released."""
        try:
            self._syncer.finish()
        except OSError as exc:
            raise self._write_error(exc) from None
        finally:
            self.fh.close()
            self._lock.release()


def record_line(job, part):
    """A results-file line: the job's identity and parameters, then what running it gave, ``result`` last.

    A helper's result arrives as JSON text (``result_json``) and is copied in without being decoded.

    Parameters
    ----------
    job : dict
    part : dict
        The job's record part (``execute_job``, a helper's answer).

    Returns
    -------
    str
        One JSON object, without a newline.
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
    """A record without the fields that differ between runs (for comparing back-ends).

    Parameters
    ----------
    record : dict

    Returns
    -------
    dict
    """
    def strip(x):
        if isinstance(x, dict):
            return {k: strip(v) for k, v in x.items() if not (k in TIMING_KEYS or k.startswith("time_"))}
        if isinstance(x, list):
            return [strip(v) for v in x]
        return x
    return strip(record)
