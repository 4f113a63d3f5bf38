"""One BLAS thread in every entry point: the CLI (a fresh process and in-process), the public API; a user's
own thread setting is kept; the limits are undone afterwards."""
from __future__ import annotations

import os
import subprocess
import sys

import numpy  # noqa: F401  (its BLAS library loaded: the in-process cases limit a loaded library)
import pytest
from threadpoolctl import threadpool_info, threadpool_limits

import kdh_kb as kb
from kdh_kb.cli.main import main
from kdh_kb.threads import BLAS_THREAD_VARS, one_blas_thread


def blas_threads():
    """The thread count of every loaded BLAS library."""
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


@pytest.fixture
def no_thread_setting(monkeypatch):
    for var in BLAS_THREAD_VARS:
        monkeypatch.delenv(var, raising=False)


def test_loaded_libraries_get_one_thread_and_are_restored(no_thread_setting):
    with threadpool_limits(limits=2, user_api="blas"):
        assert set(blas_threads()) == {2}
        with one_blas_thread() as how:
            assert how == "threadpoolctl" and set(blas_threads()) == {1}
        assert set(blas_threads()) == {2}


def test_a_users_own_setting_is_kept(monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")
    with threadpool_limits(limits=2, user_api="blas"):
        with one_blas_thread() as how:
            assert how == "user" and set(blas_threads()) == {2}


SPY = """
import json, os, subprocess, sys
import kdh_kb.cli.tasks as tasks

def spy(args):
    import numpy
    from threadpoolctl import threadpool_info
    child = subprocess.run([sys.executable, "-c", "import os; print(os.environ.get('OPENBLAS_NUM_THREADS'))"],
                           capture_output=True, text=True).stdout.strip()
    print(json.dumps({"blas": [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"],
                      "child": child}))
    return 0

tasks.run_tasks = spy
from kdh_kb.cli.main import main
assert main(["tasks"]) == 0
print(json.dumps({"after": os.environ.get("OPENBLAS_NUM_THREADS")}))
"""


def test_a_fresh_cli_process_loads_blas_with_one_thread_and_so_do_its_children():
    import json

    env = {k: v for k, v in os.environ.items() if k not in BLAS_THREAD_VARS}
    done = subprocess.run([sys.executable, "-c", SPY], capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    during, after = (json.loads(line) for line in done.stdout.splitlines())
    assert during["blas"] and set(during["blas"]) == {1} and during["child"] == "1"
    assert after == {"after": None}                  # the environment is put back when the command ends


def test_the_cli_in_process_runs_its_command_with_one_thread(no_thread_setting, monkeypatch, capsys):
    import kdh_kb.cli.tasks as tasks

    seen = []
    monkeypatch.setattr(tasks, "run_tasks", lambda args: seen.append(blas_threads()) or 0)
    with threadpool_limits(limits=2, user_api="blas"):
        assert main(["tasks"]) == 0
        assert seen and set(seen[0]) == {1}
        assert set(blas_threads()) == {2}


def test_the_api_plans_with_one_thread(no_thread_setting, monkeypatch):
    import kdh_kb.documents.plan as plan_module

    real, seen = plan_module.plan_document, []

    def spy(*args, **kwargs):
        seen.append(blas_threads())
        return real(*args, **kwargs)

    monkeypatch.setattr(plan_module, "plan_document", spy)
    with threadpool_limits(limits=2, user_api="blas"):
        assert kb.plan("peg_in_hole").success
        assert set(seen[0]) == {1} and set(blas_threads()) == {2}


def test_without_threadpoolctl_a_loaded_library_and_the_environment_are_left_alone(no_thread_setting, monkeypatch):
    import kdh_kb.threads as threads

    monkeypatch.setattr(threads, "loaded_libraries", lambda: None)
    with threadpool_limits(limits=2, user_api="blas"):
        with one_blas_thread() as how:
            assert how == "none" and set(blas_threads()) == {2}
            assert not any(var in os.environ for var in BLAS_THREAD_VARS)


def _report_threads(queue):
    queue.put(blas_threads())


def test_a_process_forked_inside_keeps_the_one_thread(no_thread_setting):
    import multiprocessing

    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    with threadpool_limits(limits=2, user_api="blas"):
        with one_blas_thread():
            proc = ctx.Process(target=_report_threads, args=(queue,))
            proc.start()
        assert set(queue.get(timeout=60)) == {1}
        proc.join(timeout=60)


KEPT = """
import json
import numpy
from threadpoolctl import threadpool_info
from kdh_kb.threads import one_blas_thread

def counts():
    return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]

with one_blas_thread():
    before = counts()
import scipy.linalg            # a second BLAS library, loaded after the first limit
with one_blas_thread() as how:
    print(json.dumps({"before": before, "after": counts(), "how": how}))
"""


def test_a_library_loaded_after_a_first_limit_is_limited_the_next_time():
    import json

    env = {k: v for k, v in os.environ.items() if k not in BLAS_THREAD_VARS}
    done = subprocess.run([sys.executable, "-c", KEPT], capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    seen = json.loads(done.stdout)
    assert seen["how"] == "threadpoolctl" and len(seen["after"]) == len(seen["before"]) + 1
    assert set(seen["after"]) == {1}
