"""Batch at scale: jobs wait in a helper's input behind the running one (and survive a timeout or a
death ahead of them), helpers warmed with the job kinds, Dask chunks, the sweep checks' count, helpers
launched before the jobs are read and ended when the input is refused."""
import json
import os
import platform
from pathlib import Path

import pytest
from conftest import PEG

from kdh_kb import batch
from kdh_kb.batch import dask_backend as backends
from kdh_kb.batch import jobs as batch_jobs
from kdh_kb.batch.worker import HELPER_MALLOC_ENV, WorkerProcess, answer, one_by_one
from kdh_kb.cli.main import main
from kdh_kb.errors import TaskError

TESTS = Path(__file__).resolve().parent


@pytest.fixture(autouse=True)
def kinds_importable(monkeypatch):
    """The helper processes (and Dask workers) import the test kinds through PYTHONPATH."""
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")]))
    monkeypatch.syspath_prepend(str(TESTS))


def job(mu, kind="test_batch_kinds:mixed_document", options=None, **extra):
    data = batch.read_yaml(PEG)[1]
    data = batch.set_key(data, ["contacts", "*", "mu_t"], mu)
    return {"kind": kind, "options": options or {}, "data": data, "path": str(PEG),
            "params": {"mu": mu}, "source": "t", "index": 0, "hash": batch.job_hash(kind, options or {}, data),
            **extra}


def test_the_next_job_is_sent_before_the_running_one_answers():
    events = []
    todo = [job(0.2, "grasp"), job(0.3, "grasp"), job(0.4, "grasp")]

    def take(ahead):
        events.append(("take", ahead))
        return todo.pop(0) if todo else None

    w = WorkerProcess()
    try:
        for part in w.run_jobs(take):
            events.append(("answer", part["status"]))
    finally:
        w.close()
    # the second job is taken (to wait behind the first) before the first answer arrives
    assert events[:3] == [("take", False), ("take", True), ("answer", "ok")]
    assert [e for e in events if e[0] == "answer"] == [("answer", "ok")] * 3


def test_a_timeout_or_a_death_ahead_does_not_lose_the_jobs_queued_behind():
    """mu 0.7 sleeps past its 1 s limit and 0.9 kills its helper while the next job waits in its input:
    each is recorded, the helper is restarted and the waiting jobs run there."""
    jobs = [job(0.7, timeout=1.0), job(0.2), job(0.9), job(0.3)]
    w = WorkerProcess()
    try:
        parts = list(w.run_jobs(one_by_one(jobs)))
    finally:
        w.close()
    assert [p["hash"] for p in parts] == [j["hash"] for j in jobs]
    assert [p["status"] for p in parts] == ["timeout", "ok", "error", "ok"]
    assert parts[0]["time"] >= 1.0 and "time limit of 1 s" in parts[0]["error"]
    assert "worker process died (exit code 3)" in parts[2]["error"]
    for p, mu in ((parts[1], 0.2), (parts[3], 0.3)):
        assert {c["mu_t"] for c in json.loads(p["result_json"])["contacts"]} == {mu}


def test_a_warm_up_imports_the_kinds_and_a_bad_kind_only_is_noted():
    reply = json.loads(answer(json.dumps({"warm": ["grasp", "no_such_module:doc"]})))
    assert reply["warmed"] == ["grasp", "no_such_module:doc"]
    assert list(reply["failed"]) == ["no_such_module:doc"] and "no_such_module" in reply["failed"]["no_such_module:doc"]
    with batch.LocalPool(1) as pool:
        pool.start(["no_such_module:doc", "grasp"])         # answered before the job's answer
        (part,) = list(pool.run([job(0.3, "grasp")]))
    assert part["status"] == "ok", part["error"]
    assert json.loads(part["result_json"])["task"] == "peg_in_hole"


def test_chunk_sizes():
    assert backends.chunk_size(None, 200, 2) == 1                       # nothing measured yet
    assert backends.chunk_size(0.08, 200, 2) == 6                       # 0.5 s of 80 ms jobs
    assert backends.chunk_size(0.0001, 100000, 2) == backends.MAX_CHUNK
    assert backends.chunk_size(0.01, 40, 2) == 10                       # the tail spreads over both workers
    assert backends.chunk_size(0.01, 40, 1) == 40                       # one worker's queue balances its helpers
    assert backends.chunk_size(0.01, 6, 2) == 2                         # in chunks of 20 ms of work at least
    assert backends.chunk_size(0.01, 6, 2, threads=2) == 4              # ... for each thread of a worker
    assert backends.chunk_size(0.001, 10, 2) == 10                      # 10 ms: one task costs less than two
    assert backends.chunk_size(0.001, 3, 2) == 3
    assert backends.chunk_size(10.0, 200, 2) == 1


def test_dask_runs_chunks_through_helpers_without_the_nannys_malloc_setting(tmp_path, monkeypatch):
    from distributed import Client, LocalCluster

    sizes = []
    real = backends.chunk_size
    monkeypatch.setattr(backends, "chunk_size", lambda *a: sizes.append(real(*a)) or sizes[-1])
    jobs = [job(round(0.1 + 0.05 * i, 2), "test_batch_kinds:sleepy_document", {"seconds": 0.0})
            for i in range(12)]
    probe = job(0.3, "test_batch_kinds:malloc_env_document")
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address="127.0.0.1:0") as cluster, Client(cluster) as client:
        parts = list(batch.run_dask(jobs, client))
        chunks = list(sizes)
        (env,) = batch.run_dask([probe], client)
        nanny = client.run(lambda: os.environ.get("MALLOC_TRIM_THRESHOLD_"))
        kept = client.run(lambda dask_worker: [h.pid for h in backends.helpers_of(dask_worker.address).started])
    assert sorted(p["hash"] for p in parts) == sorted(j["hash"] for j in jobs)
    assert all(p["status"] == "ok" for p in parts)
    serial = {p["hash"]: json.loads(p["result_json"]) for p in batch.run_serial(jobs)}
    assert all(json.loads(p["result_json"]) == serial[p["hash"]] for p in parts)
    assert sum(chunks) == 12 and max(chunks) > 1, chunks             # chunks of several jobs went out
    assert list(nanny.values()) != [None], "the nanny no longer sets the variable: the check says nothing"
    assert json.loads(env["result_json"]) == {"MALLOC_TRIM_THRESHOLD_": HELPER_MALLOC_ENV["MALLOC_TRIM_THRESHOLD_"],
                                              "MALLOC_MMAP_THRESHOLD_": HELPER_MALLOC_ENV["MALLOC_MMAP_THRESHOLD_"]}
    # one helper, warmed when the batch started, ran every chunk and is kept for the next batch
    (pids,) = kept.values()
    assert len(pids) == 1 and {p["worker"].rsplit(":", 1)[1] for p in parts + [env]} == {str(pids[0])}


RANDOM = f"""sweep: r
base: {PEG}
kind: grasp
sample: random
samples: 30
seed: 7
parameters:
  - key: contacts[*].mu_t
    uniform: [0.1, 0.6]
  - key: force_area.scale
    uniform: [0.5, 1.5]
"""


def test_a_random_sample_is_checked_once_per_job_and_a_bad_value_is_still_named(tmp_path, monkeypatch):
    calls = []

    def counted(real):
        return lambda *a, **k: calls.append(1) or real(*a, **k)

    for name in ("validate", "check_task_data"):       # a value alone; a job's task by section
        monkeypatch.setattr(batch_jobs, name, counted(getattr(batch_jobs, name)))
    spec = tmp_path / "r.yaml"
    spec.write_text(RANDOM)
    by_job, _ = batch.load_jobs([spec])
    assert len(by_job) == 30 and len(calls) == 30                  # one per job, not one per value (60)
    monkeypatch.setattr(batch_jobs, "_distinct_values", lambda points: 0)     # force one check per value
    calls.clear()
    by_value, _ = batch.load_jobs([spec])
    assert len(calls) == 60 and by_value == by_job
    monkeypatch.undo()
    spec.write_text(RANDOM.replace("uniform: [0.1, 0.6]", "uniform: [-0.6, -0.1]"))
    with pytest.raises(TaskError) as exc:
        batch.load_jobs([spec])
    assert f"{spec}:9: at 'parameters[0].uniform'" in str(exc.value), str(exc.value)
    assert "makes an invalid task" in str(exc.value)


def test_helpers_launched_before_the_jobs_are_read_end_when_the_input_is_refused(tmp_path, monkeypatch):
    launched = []
    real = batch.LocalPool.launch

    def spy(self, kinds=()):
        launched.append(self)
        return real(self, kinds)

    monkeypatch.setattr(batch.LocalPool, "launch", spy)
    bad = tmp_path / "bad.yaml"
    bad.write_text(RANDOM.replace("samples: 30", "samples: 3").replace("uniform: [0.1, 0.6]", "values: [-1]")
                   .replace("sample: random\n", ""))
    assert main(["batch", str(bad), "--out", str(tmp_path / "r.jsonl"), "--jobs", "2", "--no-progress"]) == 2
    pids = [w.pid for pool in launched for w in pool.workers]
    assert len(launched) == 1 and len(launched[0].workers) == 2 and pids == [None, None]
    assert not (tmp_path / "r.jsonl").exists()


def test_results_lines_are_flushed_at_once_and_the_last_fsync_covers_them_all(tmp_path, monkeypatch):
    from kdh_kb.batch import results

    synced = []
    real = os.fsync
    monkeypatch.setattr(results.os, "fsync", lambda fd: synced.append(os.fstat(fd).st_size) or real(fd))
    out = tmp_path / "r.jsonl"
    rf = batch.ResultsFile(out, overwrite=True)
    for i in range(50):
        rf.append({"hash": f"h{i}", "status": "ok"})
        assert out.read_text().count("\n") == i + 1          # readable by others at once: a kill -9 keeps it
    rf.close()
    assert synced and synced[-1] == out.stat().st_size and len(batch.read_records(out)) == 50


def test_lines_of_one_interval_share_an_fsync_and_each_line_is_fsynced_within_it(tmp_path, monkeypatch):
    """However fast lines come, fsyncs start at most once per interval (counted against the time the
    lines took, so a slow machine only makes fewer); a line written is covered by an fsync without
    waiting for the next line or for close()."""
    import time

    from kdh_kb.batch import results

    synced = []
    real = os.fsync
    monkeypatch.setattr(results.os, "fsync", lambda fd: synced.append(os.fstat(fd).st_size) or real(fd))
    out = tmp_path / "r.jsonl"
    rf = batch.ResultsFile(out, overwrite=True)
    t0 = time.monotonic()
    for i in range(2000):
        rf.append({"hash": f"h{i}", "status": "ok"})
    elapsed = time.monotonic() - t0
    assert len(synced) <= 2 + elapsed / results.SYNC_INTERVAL, (len(synced), elapsed)
    rf.append({"hash": "last", "status": "ok"})
    size, deadline = out.stat().st_size, time.monotonic() + 30
    while not any(s >= size for s in synced) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert any(s >= size for s in synced), "the last line was never fsynced while the file stayed open"
    n = len(synced)
    rf.close()
    assert len(synced) == n + 1 and synced[-1] == out.stat().st_size


@pytest.mark.parametrize("when", ["append", "close"])
def test_an_fsync_error_is_a_results_file_error(tmp_path, monkeypatch, when):
    from kdh_kb.batch import results

    def fail(fd):
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(results.os, "fsync", fail)
    rf = batch.ResultsFile(tmp_path / "r.jsonl", overwrite=True)
    rf.append({"hash": "a", "status": "ok"})
    with pytest.raises(batch.BatchError, match=r"cannot write the results file .*Input/output error.*--resume"):
        if when == "append":
            rf._syncer.thread.join()            # the fsync has failed: the next line says so
            rf.append({"hash": "b", "status": "ok"})
        else:
            rf.close()
    if when == "append":
        with pytest.raises(batch.BatchError):
            rf.close()
    assert not rf._lock.is_locked


def test_a_helper_dead_before_the_next_job_is_sent_is_not_replaced_under_jobs_in_flight():
    """mu 0.9 kills its helper at once; the job after it is handed out only once the helper is dead.
    It must wait for the death to be read (and then go to a new helper), not start one while 0.9 is
    still in flight: that attributed answers to the wrong jobs and waited forever for the last."""
    import threading
    import time

    w = WorkerProcess()
    jobs = [job(0.2), job(0.9), job(0.3)]
    todo = list(jobs)

    def take(ahead):
        if not todo:
            return None
        if len(todo) == 1:                  # the job after 0.9: only once 0.9 has killed its helper
            deadline = time.monotonic() + 60
            while w.proc is not None and w.proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.01)
        return todo.pop(0)

    box = {}
    t = threading.Thread(target=lambda: box.setdefault("parts", list(w.run_jobs(take))), daemon=True)
    t.start()
    t.join(120)
    try:
        assert not t.is_alive(), "the pipeline hung"
    finally:
        w.kill()
    parts = box["parts"]
    assert [p["hash"] for p in parts] == [j["hash"] for j in jobs]
    assert [p["status"] for p in parts] == ["ok", "error", "ok"]
    assert "exit code 3" in parts[1]["error"]
    assert {c["mu_t"] for c in json.loads(parts[2]["result_json"])["contacts"]} == {0.3}


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="the allocator settings are glibc's")
def test_a_helper_reuses_freed_memory_instead_of_faulting_it_in_again(monkeypatch):
    """The second 64 MB array in a helper comes from the heap the first one left (glibc's defaults map
    it afresh: one fault per page); a user's own setting still wins."""
    for var in HELPER_MALLOC_ENV:       # a nanny of a local cluster of processes sets one in this process
        monkeypatch.delenv(var, raising=False)
    w = WorkerProcess()
    try:
        part = w.run(job(0.3, "test_batch_kinds:refault_document"))
        env = json.loads(w.run(job(0.3, "test_batch_kinds:malloc_env_document"))["result_json"])
    finally:
        w.close()
    got = json.loads(part["result_json"])
    assert env == HELPER_MALLOC_ENV
    assert got["faults"] < got["pages"] // 100, got
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "131072")
    monkeypatch.setenv("MALLOC_MMAP_THRESHOLD_", "131072")      # the user's: glibc's small default again
    w = WorkerProcess()
    try:
        part = w.run(job(0.3, "test_batch_kinds:refault_document"))
    finally:
        w.close()
    got = json.loads(part["result_json"])
    assert got["faults"] > got["pages"] // 2, got               # mapped afresh: the check can tell


LAUNCH_SPY = """import sys
from kdh_kb.batch import backends
real = backends.LocalPool.launch
def launch(self, kinds=()):
    heavy = sorted(m for m in ("numpy", "kdh_kb.batch.jobs", "kdh_kb.io.taskfile") if m in sys.modules)
    print("imported at launch:", heavy, flush=True)
    return real(self, kinds)
backends.LocalPool.launch = launch
from kdh_kb.cli.main import main
sys.exit(main(sys.argv[1:]))
"""


def test_the_command_launches_its_helpers_before_it_imports_numpy_and_the_sweep_code(tmp_path):
    """The helpers import kdh_kb side by side with the command (which has imported only the standard
    library and the batch's handles when it launches them), not after it."""
    import subprocess
    import sys

    res = subprocess.run([sys.executable, "-c", LAUNCH_SPY, "batch", str(PEG), "--kind", "grasp", "--jobs", "1",
                          "--out", str(tmp_path / "r.jsonl"), "--quiet"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "imported at launch: []" in res.stdout, res.stdout
    assert len(batch.read_records(tmp_path / "r.jsonl")) == 1
