"""Bench case ``startup``: the peg plan through the CLI, start-up included, against what it cannot avoid.

Measured in one run, each the best of a few interleaved rounds: the wall clock of ``kdh-plan plan
peg_in_hole`` in a fresh process; of ``python -c "import numpy"`` (the floor of any process that computes);
and of the same plan in this process once its imports are done.  The target is the CLI at most 2.5x the
sum of the other two.  The same rows for ``kdh-plan --help`` (against a bare ``python -c pass``), and the
gain of one BLAS thread: the plan in this process and through the CLI with the library's default thread
count (``OPENBLAS_NUM_THREADS`` set to the number of CPUs, which the CLI honours as the user's own).
"""
from __future__ import annotations

import os
import resource
import subprocess
import sys
import time
from pathlib import Path

from kdh_kb.bench.runner import bench_case, best_time
from kdh_kb.resources import find_task
from kdh_kb.threads import BLAS_THREAD_VARS

TARGET = 2.5


def cli_command():
    """The installed ``kdh-plan`` script beside this interpreter, else ``python -m kdh_kb``."""
    script = Path(sys.executable).with_name("kdh-plan")
    return [str(script)] if script.exists() else [sys.executable, "-m", "kdh_kb"]


def run_process(argv, threads=None):
    """Wall and CPU seconds (user + system) of one child process; ``threads``: a BLAS thread count for it."""
    env = {k: v for k, v in os.environ.items() if k not in BLAS_THREAD_VARS}
    if threads is not None:
        env.update({var: str(threads) for var in BLAS_THREAD_VARS})
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} exited {done.returncode}: {done.stderr.strip()[-500:]}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def best_processes(commands, rounds):
    """{name: (best wall, best CPU)} over ``rounds`` rounds, the commands interleaved within each round."""
    best = {name: (float("inf"), float("inf")) for name in commands}
    for _ in range(rounds):
        for name, (argv, threads) in commands.items():
            wall, cpu = run_process(argv, threads)
            best[name] = (min(best[name][0], wall), min(best[name][1], cpu))
    return best


def in_process_plan(repeat):
    """Best wall seconds of loading and planning the peg here, with one BLAS thread and with one a CPU."""
    from kdh_kb.documents.plan import plan_document
    from kdh_kb.io.taskfile import load_task

    path = find_task("peg_in_hole")

    def plan():
        plan_document(load_task(path))

    from threadpoolctl import threadpool_limits

    plan()                                              # the imports and first-call costs are start-up
    with threadpool_limits(limits=1, user_api="blas"):
        one = best_time(plan, repeat=repeat, number=1)
    with threadpool_limits(limits=os.cpu_count() or 1, user_api="blas"):   # the bench itself runs on one
        default = best_time(plan, repeat=repeat, number=1)
    return one, default


@bench_case("startup")
def bench_startup(quick=False):
    """The peg plan through the CLI (fresh process) vs python -c "import numpy" plus the plan in this process
    (target: at most 2.5x); kdh-plan --help vs python -c pass; the gain of one BLAS thread."""
    rounds = 2 if quick else 5
    cli, py = cli_command(), sys.executable
    cpus = os.cpu_count() or 1
    t = best_processes({"cli plan": (cli + ["plan", "peg_in_hole"], None),
                        "cli plan default threads": (cli + ["plan", "peg_in_hole"], cpus),
                        "import numpy": ([py, "-c", "import numpy"], None),
                        "cli help": (cli + ["--help"], None),
                        "python": ([py, "-c", "pass"], None)}, rounds)
    plan_one, plan_default = in_process_plan(rounds)
    floor = t["import numpy"][0] + plan_one
    floor_cpu = t["import numpy"][1] + plan_one
    cli_wall, cli_cpu = t["cli plan"]
    threads_wall, help_wall, python_wall = t["cli plan default threads"][0], t["cli help"][0], t["python"][0]
    return [
        {"what": f"peg plan through the CLI, fresh process (target: <= {TARGET}x the baseline)",
         "value": cli_wall * 1e3, "unit": "ms", "baseline": floor * 1e3,
         "baseline_what": "python -c 'import numpy' + the plan in-process", "ratio": cli_wall / floor},
        {"what": "  its CPU time (user + system) against the same floor in CPU time", "value": cli_cpu * 1e3,
         "unit": "ms", "baseline": floor_cpu * 1e3, "baseline_what": "import numpy CPU + the plan in-process",
         "ratio": cli_cpu / floor_cpu},
        {"what": "python -c 'import numpy'", "value": t["import numpy"][0] * 1e3, "unit": "ms"},
        {"what": "peg load + plan in this process, imports done, one BLAS thread", "value": plan_one * 1e3,
         "unit": "ms", "baseline": plan_default * 1e3, "baseline_what": f"{cpus} BLAS threads (one a CPU)",
         "ratio": plan_default / plan_one},
        {"what": "peg plan through the CLI, one BLAS thread", "value": cli_wall * 1e3, "unit": "ms",
         "baseline": threads_wall * 1e3, "baseline_what": f"OPENBLAS_NUM_THREADS={cpus}",
         "ratio": threads_wall / cli_wall},
        {"what": "kdh-plan --help, fresh process", "value": help_wall * 1e3, "unit": "ms",
         "baseline": python_wall * 1e3, "baseline_what": "python -c pass", "ratio": help_wall / python_wall},
        {"what": "machine load (1-minute average) at the end", "value": os.getloadavg()[0], "unit": f"/ {cpus} CPUs"},
    ]
