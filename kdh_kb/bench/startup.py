"""Bench case ``startup``: the peg plan through the CLI, start-up included, against what it cannot avoid.

Measured in one run, each the best of a few interleaved rounds: the wall clock of ``kdh-plan plan
peg_in_hole`` in a fresh process; of ``python -c "import numpy"`` (the floor of any process that computes);
and of the same plan in this process once its imports are done.  The target is the CLI at most 2.5x the
sum of the other two.  The same rows for ``kdh-plan --help`` (against a bare ``python -c pass``), and the
gain of one BLAS thread: the plan in this process and through the CLI with the library's default thread
count (``OPENBLAS_NUM_THREADS`` set to the number of CPUs, which the CLI honours as the user's own).

The child processes keep their compiled bytecode in a temporary folder, as an installed package has it
(pip compiles at install time; an environment with ``PYTHONDONTWRITEBYTECODE`` and an editable install
would compile kdh_kb's sources in every process): one more row gives the CLI plan as this environment
runs it.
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
    """The command line that starts ``kdh-plan``.

    Returns
    -------
    list of str
        The installed ``kdh-plan`` script beside this interpreter, else ``python -m kdh_kb``.
    """
    script = Path(sys.executable).with_name("kdh-plan")
    return [str(script)] if script.exists() else [sys.executable, "-m", "kdh_kb"]


def run_process(argv, threads=None, env=None):
    """Wall and CPU seconds (user + system) of one child process.

    Parameters
    ----------
    argv : list of str
    threads : int, optional
        A BLAS thread count for it (default: none set, the CLI chooses).
    env : dict, optional
        Variables to set on top of this process's environment; a value None removes one.

    Returns
    -------
    wall, cpu : float
        Seconds.  A process that exits other than 0 raises RuntimeError with the end of its stderr.
    """
    child = {k: v for k, v in os.environ.items() if k not in BLAS_THREAD_VARS}
    if threads is not None:
        child.update({var: str(threads) for var in BLAS_THREAD_VARS})
    for key, value in (env or {}).items():
        if value is None:
            child.pop(key, None)
        else:
            child[key] = value
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run(argv, env=child, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} exited {done.returncode}: {done.stderr.strip()[-500:]}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def best_processes(commands, rounds, env=None):
    """The best wall and CPU seconds of each command over ``rounds`` rounds, interleaved within each round.

    Parameters
    ----------
    commands : dict
        ``{name: (argv, threads)}`` or ``{name: (argv, threads, env of its own)}`` (see :func:`run_process`).
    rounds : int
    env : dict, optional
        The environment changes of the commands without their own.

    Returns
    -------
    dict
        ``{name: (best wall, best CPU)}``.
    """
    best = {name: (float("inf"), float("inf")) for name in commands}
    for _ in range(rounds):
        for name, (argv, threads, *own) in commands.items():
            wall, cpu = run_process(argv, threads, own[0] if own else env)
            best[name] = (min(best[name][0], wall), min(best[name][1], cpu))
    return best


def installed_bytecode(folder):
    """The environment of a child that keeps its compiled bytecode in ``folder``, as an installed package
    has it (pip compiles at install); the first round compiles, and only the best round counts.

    Parameters
    ----------
    folder : Path

    Returns
    -------
    dict
        Environment changes for :func:`run_process`.
    """
    return {"PYTHONDONTWRITEBYTECODE": None, "PYTHONPYCACHEPREFIX": str(folder)}


def in_process_plan(repeat):
    """Best seconds of loading and planning the peg in this process, its imports done.

    Parameters
    ----------
    repeat : int

    Returns
    -------
    one, default, cpu : float
        Wall seconds with one BLAS thread and with one a CPU; CPU seconds (user + system) with one.
    """
    from threadpoolctl import threadpool_limits

    from kdh_kb.documents.plan import plan_document
    from kdh_kb.io.taskfile import load_task

    path = find_task("peg_in_hole")

    def plan():
        plan_document(load_task(path))

    def cpu_time():
        t0 = time.process_time()
        plan()
        return time.process_time() - t0

    plan()                                              # the imports and first-call costs are start-up
    with threadpool_limits(limits=1, user_api="blas"):
        one = best_time(plan, repeat=repeat, number=1)
        cpu = min(cpu_time() for _ in range(repeat))
    with threadpool_limits(limits=os.cpu_count() or 1, user_api="blas"):   # the bench itself runs on one
        default = best_time(plan, repeat=repeat, number=1)
    return one, default, cpu


def schema_checks(repeat):
    """Best seconds of the peg task file's schema check: the plain-Python yes (``task_conforms``) and
    jsonschema's full list of errors (empty) on the same parsed data, jsonschema's validator built once.

    Parameters
    ----------
    repeat : int

    Returns
    -------
    fast, full : float
        Seconds per check.
    """
    from kdh_kb.io.validation import task_conforms, task_validator
    from kdh_kb.io.yaml_lines import load_yaml_with_lines

    path = find_task("peg_in_hole")
    data, _ = load_yaml_with_lines(path.read_text(), str(path))
    validator = task_validator()
    if not task_conforms(data) or list(validator.iter_errors(data)):
        raise RuntimeError("the peg task file does not conform to its schema")
    return (best_time(lambda: task_conforms(data), repeat=repeat),
            best_time(lambda: list(validator.iter_errors(data)), repeat=repeat))


HEAVY = ("scipy.optimize", "scipy.spatial", "scipy.linalg", "scipy.sparse", "jsonschema", "clips", "highspy",
         "clarabel", "matplotlib", "yaml")


def heavy_imports(argv):
    """The heavy libraries a fresh ``kdh-plan ARGV`` process has imported when it ends.

    Parameters
    ----------
    argv : list of str

    Returns
    -------
    list of str
        Names from ``HEAVY``.
    """
    code = ("import sys\nfrom kdh_kb.cli.main import main\ncode = main(sys.argv[1:])\n"
            f"print(' '.join(m for m in {HEAVY!r} if m in sys.modules), file=sys.stderr)")
    done = subprocess.run([sys.executable, "-c", code, *argv], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                          text=True)
    return done.stderr.strip().splitlines()[-1].split() if done.stderr.strip() else []


def batch_in_process(tmp, rounds, env):
    """Best wall seconds of ``kdh-plan batch sweep_peg_friction --kind plan --jobs 0`` (30 plans in one
    process).

    Parameters
    ----------
    tmp : path
        A folder for the results file.
    rounds : int
    env : dict
        Environment changes for the processes (see :func:`run_process`).

    Returns
    -------
    one, default : float
        With the CLI's one BLAS thread, and with the library's default (one a CPU).
    """
    argv = cli_command() + ["batch", "sweep_peg_friction", "--kind", "plan", "--jobs", "0", "--overwrite",
                            "--quiet", "--out", str(Path(tmp) / "plans.jsonl")]
    t = best_processes({"one": (argv, None), "default": (argv, os.cpu_count() or 1)}, rounds, env)
    return t["one"][0], t["default"][0]


def compared(what, value, baseline, baseline_what, unit="ms"):
    """A bench row of a time against its baseline.

    Parameters
    ----------
    what, baseline_what : str
    value, baseline : float
        Seconds.
    unit : {"us", "ms", "s"}
        How the row shows them.

    Returns
    -------
    dict
        The row; its ratio is value / baseline.
    """
    scale = {"us": 1e6, "ms": 1e3, "s": 1.0}[unit]
    return {"what": what, "value": value * scale, "unit": unit, "baseline": baseline * scale,
            "baseline_what": baseline_what, "ratio": value / baseline}


@bench_case("startup")
def bench_startup(quick=False):
    """The peg plan through the CLI (fresh process) vs python -c "import numpy" plus the plan in this process
    (target: at most 2.5x); kdh-plan --help vs python -c pass; the gain of one BLAS thread (in-process plan,
    CLI plan, 30 plans with --jobs 0).

    Parameters
    ----------
    quick : bool
        Fewer rounds.

    Returns
    -------
    list of dict
        The rows.
    """
    import tempfile

    rounds = 2 if quick else 5
    cli, py = cli_command(), sys.executable
    cpus = os.cpu_count() or 1
    plan = cli + ["plan", "peg_in_hole"]
    with tempfile.TemporaryDirectory() as tmp:
        env = installed_bytecode(Path(tmp) / "bytecode")
        t = best_processes({"cli plan": (plan, None), "cli plan default threads": (plan, cpus),
                            "cli plan as this environment is": (plan, None, {}),
                            "import numpy": ([py, "-c", "import numpy"], None),
                            "import scipy": ([py, "-c", "import numpy, scipy.optimize, scipy.spatial"], None),
                            "cli help": (cli + ["--help"], None), "python": ([py, "-c", "pass"], None)},
                           rounds, env)
        batch_one, batch_default = batch_in_process(tmp, 2 if quick else 3, env)
    plan_one, plan_default, plan_cpu = in_process_plan(rounds)
    schema_fast, schema_full = schema_checks(rounds)
    heavy = heavy_imports(["plan", "peg_in_hole"])
    (cli_wall, cli_cpu), (numpy_wall, numpy_cpu) = t["cli plan"], t["import numpy"]
    default_threads = f"OPENBLAS_NUM_THREADS={cpus}"
    no_write = os.environ.get("PYTHONDONTWRITEBYTECODE", "unset")
    return [
        compared(f"peg plan through the CLI, fresh process (target: <= {TARGET}x the baseline)", cli_wall,
                 numpy_wall + plan_one, "python -c 'import numpy' + the plan in-process"),
        compared("  its CPU time (user + system) against the same floor in CPU time", cli_cpu,
                 numpy_cpu + plan_cpu, "import numpy + the plan in-process, CPU time"),
        {"what": f"  heavy libraries it imports: {', '.join(heavy) or 'none'}", "value": len(heavy),
         "unit": "libraries"},
        compared("  python -c 'import numpy, scipy.optimize, scipy.spatial' (scipy's part of a start-up)",
                 t["import scipy"][0], numpy_wall, "import numpy"),
        compared(f"  the CLI plan as this environment runs it (PYTHONDONTWRITEBYTECODE={no_write})",
                 t["cli plan as this environment is"][0], cli_wall, "bytecode kept, as installed"),
        compared("  the peg task's schema check, plain Python (jsonschema only words a breach)", schema_fast,
                 schema_full, "jsonschema, validator built", unit="us"),
        compared("peg load + plan in this process, imports done, one BLAS thread", plan_one, plan_default,
                 f"{cpus} BLAS threads (one a CPU)"),
        compared("peg plan through the CLI, one BLAS thread", cli_wall, t["cli plan default threads"][0],
                 default_threads),
        compared("30 plans, kdh-plan batch --jobs 0, one BLAS thread", batch_one, batch_default, default_threads,
                 unit="s"),
        compared("kdh-plan --help, fresh process", t["cli help"][0], t["python"][0], "python -c pass"),
        {"what": "machine load (1-minute average) at the end", "value": os.getloadavg()[0], "unit": f"/ {cpus} CPUs"},
    ]
