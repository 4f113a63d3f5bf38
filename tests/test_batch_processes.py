"""Batch processes: a job holding a non-finite number never deadlocks the worker protocol, the helper
processes end with their parent (SIGTERM, SIGHUP: ended by it; SIGKILL: they notice their input pipe
close), a scheduler address that is not one or does not answer is one line in the stated time, and the
CLI works where ``fcntl`` does not exist."""
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from conftest import PEG, ROOT

from kdh_kb import batch

TESTS = Path(__file__).resolve().parent
HANG_GUARD = 120        # s: only to turn a hang into a failure, never a measurement
ENV = dict(os.environ, PYTHONPATH=os.pathsep.join([str(TESTS), str(ROOT), os.environ.get("PYTHONPATH", "")]))


def cli(*argv, env=ENV):
    return subprocess.run([sys.executable, "-m", "kdh_kb.cli.main", *map(str, argv)], capture_output=True,
                          text=True, timeout=HANG_GUARD, env=env)


def spec(tmp_path, values="[0.3]", extra="", kind="grasp", name="s.yaml"):
    p = tmp_path / name
    p.write_text(f"sweep: s\nbase: {PEG}\nkind: {kind}\n{extra}parameters:\n  - key: contacts[*].mu_t\n"
                 f"    values: {values}\n")
    return p


def refused(res, *words):
    assert res.returncode == 2, (res.returncode, res.stderr)
    assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    for w in words:
        assert w in res.stderr.lower(), res.stderr


# ------------------------------------------------------------------------------------------------
# non-finite numbers: refused up front, and never a deadlock in the protocol
@pytest.mark.parametrize("case", ["values_nan", "linspace_nan", "timeout_inf", "cli_timeout_inf", "task_nan"])
def test_non_finite_numbers_are_refused_not_a_deadlock(tmp_path, case):
    out = tmp_path / "r.jsonl"
    if case == "task_nan":
        task = tmp_path / "t.yaml"
        task.write_text(PEG.read_text().replace("mu_t: 0.3", "mu_t: .nan", 1))
        assert ".nan" in task.read_text()
        res = cli("batch", task, "--kind", "grasp", "--out", out, "--jobs", "1", "--no-progress")
    else:
        p = {"values_nan": lambda: spec(tmp_path, "[.nan, 0.3]"),
             "linspace_nan": lambda: spec(tmp_path).write_text(spec(tmp_path).read_text().replace(
                 "values: [0.3]", "linspace: [.nan, 0.5, 3]")) and tmp_path / "s.yaml",
             "timeout_inf": lambda: spec(tmp_path, extra="timeout: .inf\n"),
             "cli_timeout_inf": lambda: spec(tmp_path)}[case]()
        more = ["--timeout", "inf"] if case == "cli_timeout_inf" else []
        res = cli("batch", p, "--out", out, "--jobs", "1", "--no-progress", *more)
    refused(res)
    assert any(w in res.stderr.lower() for w in ("finite", "nan", "inf")), res.stderr


def worker_job(**changes):
    data = batch.read_yaml(PEG)[1]
    job = {"kind": "grasp", "options": {}, "data": data, "path": str(PEG), "params": {}, "source": "t",
           "index": 0, "hash": "h" * 64}
    job.update(changes)
    return job


def in_thread(fn):
    box = {}
    t = threading.Thread(target=lambda: box.setdefault("value", fn()), daemon=True)
    t.start()
    t.join(HANG_GUARD)
    assert not t.is_alive(), "the worker protocol hung"
    return box["value"]


@pytest.mark.parametrize("change", ["nan_data", "inf_timeout", "nan_timeout"])
def test_the_worker_protocol_answers_a_non_finite_job_and_goes_on(change):
    data = batch.read_yaml(PEG)[1]
    data["contacts"][0]["mu_t"] = float("nan")
    bad = {"nan_data": worker_job(data=data), "inf_timeout": worker_job(timeout=float("inf")),
           "nan_timeout": worker_job(timeout=float("nan"))}[change]
    w = batch.WorkerProcess()
    try:
        rec = in_thread(lambda: w.run(bad, timeout=30))
        assert rec["status"] == "error" and ("JSON cannot carry" in rec["error"] or "time limit" in rec["error"])
        good = in_thread(lambda: w.run(worker_job(), timeout=60))      # the same helper goes on
        assert good["status"] == "ok", good
    finally:
        w.close()


# ------------------------------------------------------------------------------------------------
# helpers end with their parent
def helper_state(pid):
    """'gone', 'zombie' or 'alive' for a PID (Linux /proc)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return "gone"
    return "zombie" if stat.rsplit(")", 1)[1].split()[0] in "ZX" else "alive"


def wait_for(predicate, what):
    deadline = time.monotonic() + HANG_GUARD
    while not predicate():
        assert time.monotonic() < deadline, f"no {what} after {HANG_GUARD} s"
        time.sleep(0.1)


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads helper PIDs from /proc (Linux)")
@pytest.mark.parametrize("sig", ["SIGTERM", "SIGHUP", "SIGKILL"])
def test_no_helper_outlives_its_batch(tmp_path, sig):
    marks = tmp_path / "marks"
    marks.mkdir()
    s = spec(tmp_path, "[0.3, 0.4]", kind="test_batch_kinds:marked_document",
             extra=f"options: {{folder: {marks}, seconds: 300}}\n")
    proc = subprocess.Popen([sys.executable, "-m", "kdh_kb.cli.main", "batch", str(s), "--allow-code", "--out",
                             str(tmp_path / "r.jsonl"), "--jobs", "2", "--no-progress"], env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: len(list(marks.iterdir())) == 2, "two running jobs")
        helpers = [int(p.name) for p in marks.iterdir()]
        assert all(helper_state(pid) == "alive" for pid in helpers)
        proc.send_signal(getattr(signal, sig))
        _, err = proc.communicate(timeout=HANG_GUARD)
        wait_for(lambda: all(helper_state(pid) != "alive" for pid in helpers), "end of every helper")
        if sig != "SIGKILL":
            assert proc.returncode == 128 + getattr(signal, sig), err
            assert f"stopped by {sig}" in err and "--resume" in err and "Traceback" not in err, err
    finally:
        if proc.poll() is None:
            proc.kill()
        for p in marks.iterdir():
            try:
                os.kill(int(p.name), signal.SIGKILL)
            except OSError:
                pass


# ------------------------------------------------------------------------------------------------
# schedulers
def test_a_scheduler_that_is_not_an_address_is_one_line(tmp_path):
    pytest.importorskip("distributed")
    res = cli("batch", spec(tmp_path), "--out", tmp_path / "r.jsonl", "--scheduler", "notanaddress")
    refused(res, "notanaddress", "not a scheduler address")
    res = cli("batch", spec(tmp_path), "--out", tmp_path / "r.jsonl", "--scheduler", "")
    refused(res, "--scheduler needs an address")


def test_a_silent_scheduler_is_reported_within_the_stated_time():
    """A local socket that accepts connections and never answers (loopback only)."""
    pytest.importorskip("distributed")
    import socket

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    accepted = []

    def accept():
        while True:
            try:
                accepted.append(server.accept()[0])
            except OSError:
                return

    threading.Thread(target=accept, daemon=True).start()
    code = (f"from kdh_kb.batch.backends import dask_client\nfrom kdh_kb.batch import BatchError\n"
            f"try:\n    dask_client('tcp://127.0.0.1:{server.getsockname()[1]}', timeout=2.0)\n"
            f"except BatchError as exc:\n    print(exc)\n")
    try:
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=HANG_GUARD,
                             env=ENV)
    finally:
        server.close()
        for c in accepted:
            c.close()
    assert "did not answer within 2 s" in res.stdout, (res.stdout, res.stderr)
    assert accepted, "the client never connected"


# ------------------------------------------------------------------------------------------------
# portability
def test_the_cli_runs_where_fcntl_does_not_exist(tmp_path):
    out = tmp_path / "r.jsonl"
    code = ("import sys\nsys.modules['fcntl'] = None\n"
            "from kdh_kb.cli.main import main\n"
            f"sys.exit(main(['validate', {str(PEG)!r}]) or main(['grasp', {str(PEG)!r}, '--json'])\n"
            f"         or main(['batch', {str(PEG)!r}, '--kind', 'grasp', '--out', {str(out)!r}, '--jobs', '1',\n"
            f"                  '--no-progress']))\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=HANG_GUARD, env=ENV)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout[res.stdout.index("{"):res.stdout.rindex("}") + 1])["task"] == "peg_in_hole"
    assert [r["status"] for r in batch.read_records(out)] == ["ok"]


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full (a device that is always full)")
@pytest.mark.parametrize("argv", [["grasp", "peg_in_hole", "--json"],
                                  ["batch", "peg_in_hole", "--kind", "grasp", "--jobs", "0", "--no-progress"]])
def test_a_full_output_is_one_line_not_a_traceback(tmp_path, argv):
    if argv[0] == "batch":
        argv = [*argv, "--out", str(tmp_path / "r.jsonl")]
    with open("/dev/full", "w") as full:
        res = subprocess.run([sys.executable, "-m", "kdh_kb.cli.main", *argv], stdout=full, stderr=subprocess.PIPE,
                             text=True, timeout=HANG_GUARD, env=ENV)
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    assert res.stderr.strip().splitlines() == [f"kdh-plan {argv[0]}: cannot write the output: No space left on device"]


def test_the_helper_starts_without_a_warning_and_leaves_at_end_of_input():
    res = subprocess.run([sys.executable, "-W", "error::RuntimeWarning", "-m", "kdh_kb.batch.worker"], input="",
                         capture_output=True, text=True, timeout=HANG_GUARD, env=ENV)
    assert res.returncode == 0 and res.stderr == "", res.stderr
    assert list(json.loads(res.stdout)) == ["ready"]
