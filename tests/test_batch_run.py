"""Batch jobs in worker processes and on a real Dask LocalCluster: identical results, a job that raises
or dies does not stop the others, time limits, a batch SIGKILLed mid-run and resumed, Ctrl-C."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import PEG, ROOT

from kdh_kb import batch
from kdh_kb.cli.main import main

TESTS = Path(__file__).resolve().parent


@pytest.fixture(autouse=True)
def kinds_importable(monkeypatch):
    """The helper processes (and Dask workers) import the test kinds through PYTHONPATH."""
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")]))
    monkeypatch.syspath_prepend(str(TESTS))


def mixed_spec(tmp_path, values, timeout=2.0, name="mixed.yaml"):
    p = tmp_path / name
    p.write_text(f"""sweep: mixed
base: {PEG}
kind: test_batch_kinds:mixed_document
timeout: {timeout}
parameters:
  - key: contacts[*].mu_t
    values: {list(values)}
""")
    return p


def by_hash(path):
    recs = batch.read_records(path)
    assert len(recs) == len({r["hash"] for r in recs}), "a job has two lines"
    return {r["hash"]: r for r in recs}


def check_mixed(recs, jobs):
    for job in jobs:
        r = recs[job["hash"]]
        mu = job["params"]["contacts[*].mu_t"]
        if mu == 0.5:
            assert r["status"] == "error" and r["error"] == "ValueError: mu_t 0.5 is refused on purpose"
            assert "mixed_document" in r["traceback"]
        elif mu == 0.7:
            assert r["status"] == "timeout" and "passed its time limit of 2 s" in r["error"]
            assert r["time"] >= 2.0
        elif mu == 0.9:
            assert r["status"] == "error" and "worker process died (exit code 3)" in r["error"]
        else:
            assert r["status"] == "ok" and r["result"]["task"] == "peg_in_hole"
            assert all(c["mu_t"] == mu for c in r["result"]["contacts"])
        assert r["params"] == job["params"] and r["index"] == job["index"]


def test_local_workers_and_dask_local_cluster_give_identical_records(tmp_path):
    """One sweep, three ways: the batch goes on past a job that raises, one that passes its time
    limit and one that kills its process; the records agree apart from the timing fields."""
    from distributed import Client, LocalCluster

    values = [0.2, 0.5, 0.7, 0.9, 0.3]
    jobs, _ = batch.load_jobs([mixed_spec(tmp_path, values)], allow_code=True)
    assert batch.run_batch(jobs, tmp_path / "local.jsonl", workers=2, progress=False)["ok"] == 2
    local = by_hash(tmp_path / "local.jsonl")
    check_mixed(local, jobs)

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address="127.0.0.1:0") as cluster, Client(cluster) as client:
        counts = batch.run_batch(jobs, tmp_path / "dask.jsonl", client=client, progress=False)
        workers = {w["host"] for w in client.scheduler_info()["workers"].values()}
    assert workers == {"127.0.0.1"}
    assert counts == {"total": 5, "skipped": 0, "ran": 5, "ok": 2, "error": 2, "timeout": 1}
    dask = by_hash(tmp_path / "dask.jsonl")
    check_mixed(dask, jobs)
    assert set(dask) == set(local)
    for h in local:
        assert batch.strip_timing(dask[h]) == batch.strip_timing(local[h])
    # the in-process loop gives the same ok payloads
    ok_jobs = [j for j in jobs if j["params"]["contacts[*].mu_t"] in (0.2, 0.3)]
    batch.run_batch(ok_jobs, tmp_path / "serial.jsonl", workers=0, progress=False)
    for h, r in by_hash(tmp_path / "serial.jsonl").items():
        assert batch.strip_timing(r) == batch.strip_timing(local[h])


def test_killed_batch_resumes_with_every_job_recorded_once(tmp_path):
    spec = tmp_path / "slow.yaml"
    n = 16
    spec.write_text(f"""sweep: slow
base: {PEG}
kind: test_batch_kinds:sleepy_document
options: {{seconds: 0.25}}
parameters:
  - key: contacts[*].mu_t
    linspace: [0.1, 0.6, {n}]
""")
    out = tmp_path / "r.jsonl"
    cmd = [sys.executable, "-m", "kdh_kb.cli.main", "batch", str(spec), "--allow-code",
           "--out", str(out), "--jobs", "2"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    t_end = time.monotonic() + 60
    while time.monotonic() < t_end and (not out.exists() or len(batch.read_records(out)) < 4):
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    before = by_hash(out)
    assert 4 <= len(before) < n, "the kill came too late to test anything"
    # without --resume the file is not touched
    assert main(["batch", str(spec), "--allow-code", "--out", str(out), "--no-progress"]) == 2
    assert by_hash(out) == before
    assert main(["batch", str(spec), "--allow-code",
                 "--out", str(out), "--jobs", "2", "--resume", "--no-progress"]) == 0
    after = by_hash(out)
    jobs, _ = batch.load_jobs([spec], allow_code=True)
    assert set(after) == {j["hash"] for j in jobs} and len(batch.read_records(out)) == n
    for h, r in before.items():     # what was finished before the kill is kept as it was
        assert after[h] == r
    # resuming a finished batch runs nothing and still writes no second line
    assert main(["batch", str(spec), "--allow-code", "--out", str(out), "--resume", "--no-progress"]) == 0
    assert len(batch.read_records(out)) == n


def test_resume_reruns_failed_jobs_without_duplicates(tmp_path):
    spec = mixed_spec(tmp_path, [0.2, 0.5])
    out = tmp_path / "r.jsonl"
    assert main(["batch", str(spec), "--allow-code", "--out", str(out), "--jobs", "1", "--no-progress"]) == 1
    first = by_hash(out)
    assert sorted(r["status"] for r in first.values()) == ["error", "ok"]
    assert main(["batch", str(spec), "--allow-code",
                 "--out", str(out), "--jobs", "1", "--resume", "--no-progress"]) == 1
    again = by_hash(out)
    assert set(again) == set(first)
    ok = next(h for h, r in first.items() if r["status"] == "ok")
    assert again[ok] == first[ok]       # the ok job was skipped, the failed one ran again


@pytest.mark.parametrize("backend", [["--jobs", "2"], ["--dask-local", "2"]])
def test_ctrl_c_stops_cleanly_and_keeps_finished_jobs(tmp_path, backend):
    """SIGINT to the whole process group, as a terminal's Ctrl-C does: exit 130, no traceback from
    any process, every finished job kept, and --resume finishes the rest."""
    spec = tmp_path / "slow.yaml"
    spec.write_text(f"""sweep: slow
base: {PEG}
kind: test_batch_kinds:sleepy_document
options: {{seconds: 0.25}}
parameters:
  - key: contacts[*].mu_t
    linspace: [0.1, 0.6, 24]
""")
    out = tmp_path / "r.jsonl"
    cmd = [sys.executable, "-m", "kdh_kb.cli.main", "batch", str(spec), "--allow-code", "--out", str(out)] + backend
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    t_end = time.monotonic() + 60
    while time.monotonic() < t_end and (not out.exists() or len(batch.read_records(out)) < 2):
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "interrupted:" in stderr and "Run again with --resume" in stderr and "Traceback" not in stderr, stderr
    kept = batch.read_records(out)
    assert 2 <= len(kept) < 24 and all(r["status"] == "ok" for r in kept)
    assert out.read_text().endswith("\n")
    assert main(["batch", str(spec), "--allow-code",
                 "--out", str(out), "--resume", "--jobs", "2", "--no-progress"]) == 0
    after = by_hash(out)
    assert len(after) == 24 and all(after[r["hash"]] == r for r in kept)


def test_cli_summary_csv_and_threshold(tmp_path):
    """The sleepy kind succeeds from mu_t = 0.3 on: the summary finds that threshold."""
    spec = tmp_path / "t.yaml"
    spec.write_text(f"""sweep: t
base: {PEG}
kind: test_batch_kinds:sleepy_document
options: {{seconds: 0}}
parameters:
  - key: contacts[*].mu_t
    values: [0.1, 0.2, 0.3, 0.4]
""")
    out, csv_path = tmp_path / "r.jsonl", tmp_path / "s.csv"
    import io
    from contextlib import redirect_stdout
    buf = io.StringIO()
    with redirect_stdout(buf):
        assert main(["batch", str(spec), "--allow-code", "--out", str(out), "--jobs", "1", "--summary", str(csv_path),
                     "--no-progress"]) == 0
    text = buf.getvalue()
    assert "smallest contacts[*].mu_t at which every job succeeds: 0.3" in text
    lines = csv_path.read_text().splitlines()
    assert lines[0] == "contacts[*].mu_t,n,ok,error,timeout,success_rate,mu"
    assert [line.split(",")[5] for line in lines[1:]] == ["0.0", "0.0", "1.0", "1.0"]
    assert csv_path.with_suffix(".png").stat().st_size > 0


def test_cli_bad_input_exit_2(tmp_path, capsys):
    spec = mixed_spec(tmp_path, [0.2])
    assert main(["batch", str(spec), "--allow-code", "--out", str(tmp_path / "r.jsonl"), "--timeout", "-1"]) == 2
    assert "--timeout must be a positive finite number of seconds" in capsys.readouterr().err
    assert main(["batch", str(spec), "--allow-code",
                 "--out", str(tmp_path / "r.jsonl"), "--resume", "--overwrite"]) == 2
    assert "contradict" in capsys.readouterr().err
    assert main(["batch", str(spec), "--allow-code",
                 "--out", str(tmp_path / "r.jsonl"), "--jobs", "2", "--dask-local", "2"]) == 2
    assert "with --scheduler or --dask-local the Dask workers run the jobs" in capsys.readouterr().err
    assert not (tmp_path / "r.jsonl").exists()


def test_helpers_run_one_blas_thread_unless_the_user_says(tmp_path, monkeypatch):
    job = {"kind": "test_batch_kinds:env_document", "options": {}, "data": batch.read_yaml(PEG)[1],
           "path": str(PEG), "params": {}, "source": "t", "index": 0, "hash": "h"}
    for var in batch.BLAS_THREAD_VARS:
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("MKL_NUM_THREADS", "3")
    with batch.LocalPool(1) as pool:
        (part,) = list(pool.run([job]))
    assert part["status"] == "ok", part["error"]
    assert json.loads(part["result_json"]) == {"blas_threads": ["1", "1", "3"]}


def test_a_job_printing_to_stdout_does_not_corrupt_the_protocol():
    job = {"kind": "test_batch_kinds:noisy_document", "options": {}, "data": batch.read_yaml(PEG)[1],
           "path": str(PEG), "params": {}, "source": "t", "index": 0, "hash": "h"}
    with batch.LocalPool(1) as pool:
        parts = list(pool.run([job, dict(job, hash="h2")]))
    assert [p["status"] for p in parts] == ["ok", "ok"]
    assert [json.loads(p["result_json"]) for p in parts] == [{"quiet": True}] * 2
