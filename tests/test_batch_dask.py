"""The Dask back-end's local cluster of worker threads: one worker whose helpers share the jobs of its
chunks, they end with the cluster, the workers are warmed once per client, and no job of a chunk goes
unrecorded."""
import json
import os
from pathlib import Path

import psutil
import pytest
from conftest import PEG

from kdh_kb import batch
from kdh_kb.batch import dask_backend

TESTS = Path(__file__).resolve().parent


@pytest.fixture(autouse=True)
def kinds_importable(monkeypatch):
    """The helper processes import the test kinds through PYTHONPATH."""
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")]))
    monkeypatch.syspath_prepend(str(TESTS))


def job(mu, kind="test_batch_kinds:sleepy_document", options=None):
    data = batch.set_key(batch.read_yaml(PEG)[1], ["contacts", "*", "mu_t"], mu)
    options = {"seconds": 0.0} if options is None else options
    return {"kind": kind, "options": options, "data": data, "path": str(PEG), "params": {"mu": mu},
            "source": "t", "index": 0, "hash": batch.job_hash(kind, options, data)}


def helper_pids():
    return {p.pid for p in psutil.Process().children(recursive=True)
            if "kdh_kb.batch.worker" in " ".join(p.cmdline())}


def test_a_local_cluster_of_threads_is_one_worker_whose_helpers_share_the_jobs_and_end_with_it(monkeypatch):
    before = helper_pids()
    runs = []
    client, cluster = batch.dask_client(local=2, threads=True)
    try:
        workers = client.scheduler_info()["workers"]
        assert [w["nthreads"] for w in workers.values()] == [2]
        assert all(addr.startswith("inproc://") for addr in workers)        # a thread of this process
        real_run = client.run
        monkeypatch.setattr(client, "run", lambda *a, **k: runs.append(a[0].__name__) or real_run(*a, **k))
        jobs = [job(round(0.1 + 0.02 * i, 2)) for i in range(16)]
        parts = list(batch.run_dask(jobs, client))
        again = list(batch.run_dask(jobs[:4], client))
        twins = list(batch.run_dask([jobs[0], jobs[0]], client))    # two chunks of the same job: two tasks
        (addr,) = workers
        pids = [h.pid for h in dask_backend.helpers_of(addr).started]
        assert len(pids) == 2 and len(set(pids)) == 2                   # one helper per worker thread
        assert set(pids) <= helper_pids() - before
    finally:
        client.close()
        cluster.close()
    assert sorted(p["hash"] for p in parts) == sorted(j["hash"] for j in jobs)
    assert all(p["status"] == "ok" for p in parts + again + twins)
    assert [p["hash"] for p in twins] == [jobs[0]["hash"]] * 2
    assert {int(p["worker"].rsplit(":", 1)[1]) for p in parts} == set(pids)   # both worked
    assert runs == ["dask_warm"]                        # the second batch on the same workers: no warm-up
    assert helper_pids() - before == set()              # ended with their worker
    assert addr not in dask_backend._HELPERS


def test_the_helpers_of_one_worker_share_a_chunk_and_none_queues_a_job_while_another_is_idle():
    """One chunk of a long job and a short one, handed to a feeder of two helpers: each helper takes one
    (a chunk is not tied to one helper, and the short job does not wait behind the long one); a job of a
    second chunk handed over meanwhile goes to the helper that is free (fewer jobs are queued than there
    are helpers, so none waits behind a running one)."""
    import threading

    from kdh_kb.batch.feeder import HelperFeeder

    helpers = [batch.WorkerProcess(), batch.WorkerProcess()]
    feeder = HelperFeeder(helpers, threading.Event())
    long, short = job(0.2, options={"seconds": 1.5}), job(0.3, options={"seconds": 0.0})
    try:
        box = feeder.hand_over([long, short])
        later = feeder.collect(feeder.hand_over([job(0.4)]))
        parts = feeder.collect(box)
    finally:
        feeder.stop.set()
        for h in helpers:
            h.close()
    by_hash = {p["hash"]: p["worker"] for p in parts + later}
    assert [p["hash"] for p in parts] == [short["hash"], long["hash"]]      # the short one did not wait
    assert by_hash[long["hash"]] != by_hash[short["hash"]]
    assert [p["worker"] for p in later] == [by_hash[short["hash"]]]    # the free helper's
    assert all(p["status"] == "ok" for p in parts + later) and feeder.queued == 0


def cannot_start(helper, times):
    """Make ``helper`` fail to start its first ``times`` times, as a helper past its start-up limit does."""
    real, left = helper.start, [times]

    def start(kinds=()):
        if left[0]:
            left[0] -= 1
            raise batch.BatchError("a batch worker process could not start within 30 s")
        return real(kinds)
    helper.start = start


def test_a_helper_that_cannot_start_fails_only_the_job_it_took_and_the_others_run_the_rest():
    import threading

    from kdh_kb.batch.feeder import HelperFeeder

    broken, healthy = batch.WorkerProcess(), batch.WorkerProcess()
    cannot_start(broken, 1)
    feeder = HelperFeeder([broken, healthy], threading.Event())
    jobs = [job(round(0.2 + 0.1 * i, 1)) for i in range(4)]
    try:
        parts = feeder.collect(feeder.hand_over(jobs))
    finally:
        feeder.stop.set()
        for h in (broken, healthy):
            h.close()
    assert sorted(p["hash"] for p in parts) == sorted(j["hash"] for j in jobs)
    failed = [p for p in parts if p["status"] != "ok"]
    assert len(failed) == 1 and "could not start within 30 s" in failed[0]["error"]
    assert feeder.queued == 0


def test_a_chunk_handed_over_as_a_relay_fails_is_still_served():
    """One helper (a worker of one thread) whose relay fails: a chunk handed over while the failing
    relay is still ending gets a relay of its own (the failed one no longer counts as running)."""
    import threading

    from kdh_kb.batch.feeder import HelperFeeder

    helper = batch.WorkerProcess()
    cannot_start(helper, 1)
    feeder = HelperFeeder([helper], threading.Event())
    later, handed, real = [], threading.Event(), feeder._fail_taken

    def fail_then_hand_over(i, why):
        real(i, why)
        later.append(feeder.hand_over([job(0.5)]))      # in the failing relay, before it has ended
        handed.set()
    feeder._fail_taken = fail_then_hand_over
    try:
        first = feeder.collect(feeder.hand_over([job(0.4)]))
        assert handed.wait(60) and later[0].full.wait(60), "the second chunk was never served"
        second = feeder.collect(later[0])
    finally:
        feeder.stop.set()
        helper.close()
    assert [p["status"] for p in first] == ["error"] and [p["status"] for p in second] == ["ok"]


def test_a_sealed_chunk_is_one_object_to_dask_and_keeps_its_jobs_through_pickle():
    import pickle

    from dask._task_spec import parse_input

    chunk = [job(0.2), job(0.3)]
    sealed = dask_backend.Sealed(chunk)
    assert parse_input(sealed) is sealed                    # not walked: no job is looked into
    assert dask_backend.unsealed(pickle.loads(pickle.dumps(sealed))) == chunk   # a worker process gets them
    assert dask_backend.unsealed(chunk) is chunk


class FakeFuture:
    def __init__(self, result=None, error=None):
        self._result, self._error = result, error

    def result(self):
        if self._error is not None:
            raise self._error
        return self._result


def test_every_job_of_a_chunk_gets_a_record_whatever_dask_returns():
    chunk = [job(0.2), job(0.3), job(0.4)]
    done = {"hash": chunk[0]["hash"], "status": "ok", "time": 0.1, "error": None, "result_json": "{}"}
    parts = dask_backend.chunk_parts(FakeFuture([done]), chunk)     # the worker closed under the chunk
    assert [p["hash"] for p in parts] == [j["hash"] for j in chunk]
    assert parts[0] is done
    assert all(p["status"] == "error" and "worker closed" in p["error"] for p in parts[1:])
    lost = dask_backend.chunk_parts(FakeFuture(error=RuntimeError("KilledWorker: gone")), chunk)
    assert [p["hash"] for p in lost] == [j["hash"] for j in chunk]
    assert all(p["error"] == "Dask could not run the job: RuntimeError: KilledWorker: gone" for p in lost)


def test_a_chunk_runs_in_the_helper_back_to_back(monkeypatch):
    """The whole chunk waits in the helper's input (a job never waits for the relaying thread), and the
    answers keep the chunk's order, a time limit and a death in the middle included."""
    depths = []
    real = batch.WorkerProcess.run_jobs
    monkeypatch.setattr(batch.WorkerProcess, "run_jobs",
                        lambda self, take, timeout=None, depth=2, stop=None: depths.append(depth)
                        or real(self, take, timeout, depth, stop))
    jobs = [job(0.2, "test_batch_kinds:mixed_document", {}), job(0.9, "test_batch_kinds:mixed_document", {}),
            job(0.3, "test_batch_kinds:mixed_document", {})]

    class Worker:
        address = "test-worker"

    monkeypatch.setattr("distributed.get_worker", lambda: Worker)
    try:
        parts = dask_backend.unsealed(dask_backend.dask_run_jobs(jobs))
    finally:
        dask_backend.close_helpers("test-worker")
    assert len(depths) == 1 and depths[0] >= len(jobs)          # the whole chunk in the helper's input
    assert [p["hash"] for p in parts] == [j["hash"] for j in jobs]
    assert [p["status"] for p in parts] == ["ok", "error", "ok"]
    assert "worker process died (exit code 3)" in parts[1]["error"]
    assert json.loads(parts[2]["result_json"])["contacts"][0]["mu_t"] == 0.3


def test_the_next_chunk_queues_in_the_helper_behind_the_running_one(monkeypatch):
    """Two chunks handed to one helper's feeder: the second chunk's first job goes into the helper's
    input before the first chunk has answered (the helper never waits for a task to end and the next
    to start); each chunk gets exactly its own parts."""
    from kdh_kb.batch.feeder import HelperFeeder

    events = []
    real_send, real_answer = batch.WorkerProcess._send, batch.WorkerProcess._answer

    def send(self, line):
        events.append(("send", json.loads(line)["hash"]))
        return real_send(self, line)

    def answer(self, sent, head_start):
        out = real_answer(self, sent, head_start)
        events.append(("answer", out[0]["hash"]))
        return out

    monkeypatch.setattr(batch.WorkerProcess, "_send", send)
    monkeypatch.setattr(batch.WorkerProcess, "_answer", answer)
    first = [job(0.2, options={"seconds": 0.3}), job(0.3, options={"seconds": 0.3})]
    second = [job(0.4), job(0.6)]
    helper = batch.WorkerProcess()
    feeder = HelperFeeder([helper], __import__("threading").Event())
    try:
        box1 = feeder.hand_over(first)
        box2 = feeder.hand_over(second)
        parts2 = feeder.collect(box2)
        parts1 = feeder.collect(box1)
    finally:
        feeder.stop.set()
        helper.close()
    assert [p["hash"] for p in parts1] == [j["hash"] for j in first]
    assert [p["hash"] for p in parts2] == [j["hash"] for j in second]
    assert all(p["status"] == "ok" for p in parts1 + parts2)
    assert events.index(("send", second[0]["hash"])) < events.index(("answer", first[0]["hash"])), events
    assert feeder.queued == 0


def test_a_stopped_feeder_returns_what_finished_and_no_caller_waits():
    import threading

    from kdh_kb.batch.feeder import HelperFeeder

    stop = threading.Event()
    helper = batch.WorkerProcess()
    feeder = HelperFeeder([helper], stop)
    try:
        box = feeder.hand_over([job(0.2, options={"seconds": 60.0}), job(0.3)])
        threading.Timer(0.5, stop.set).start()
        parts = feeder.collect(box)
    finally:
        helper.kill()
    assert parts == []              # chunk_parts records both as lost with the worker
    lost = dask_backend.chunk_parts(FakeFuture(parts), [job(0.2, options={"seconds": 60.0}), job(0.3)])
    assert [p["status"] for p in lost] == ["error", "error"]


def test_a_feeder_applies_the_batch_time_limit_and_goes_on_with_the_jobs_behind():
    """mu 0.7 sleeps far past the batch's 1 s limit (it sets none itself): recorded as a timeout, the
    helper restarted, and the job queued behind it runs there."""
    import threading

    from kdh_kb.batch.feeder import HelperFeeder

    helper = batch.WorkerProcess()
    feeder = HelperFeeder([helper], threading.Event())
    jobs = [job(0.7, "test_batch_kinds:mixed_document", {}), job(0.3, "test_batch_kinds:mixed_document", {})]
    try:
        parts = feeder.collect(feeder.hand_over(jobs, timeout=1.0))
    finally:
        feeder.stop.set()
        helper.close()
    assert [p["hash"] for p in parts] == [j["hash"] for j in jobs]
    assert [p["status"] for p in parts] == ["timeout", "ok"]
    assert "time limit of 1 s" in parts[0]["error"]
    assert "timeout" not in jobs[0]                      # the caller's job is left as it was
