"""``bench --case batch``: batch throughput with 1 and 2 worker processes, and on a local Dask cluster
against the local pool, every figure measured in the same run."""
from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
import tempfile
import time
from contextlib import ExitStack
from pathlib import Path

import numpy as np

from kdh_kb.batch import (
    BatchError,
    LocalPool,
    ResultsFile,
    execute_job,
    job_hash,
    read_yaml,
    record_line,
    resolve_kind,
    run_serial,
    set_key,
)
from kdh_kb.bench.runner import bench_case
from kdh_kb.resources import find_task


def _bench_jobs(n, kind="grasp"):
    """``n`` peg jobs of ``kind``, friction swept over [0.1, 0.8]."""
    path = find_task("peg_in_hole")
    text, data, _ = read_yaml(path)
    jobs = []
    for i, mu in enumerate(np.linspace(0.1, 0.8, n)):
        d = set_key(copy.deepcopy(data), ["contacts", "*", "mu_t"], float(mu))
        jobs.append({"kind": kind, "options": {}, "data": d, "path": str(path), "params": {"mu": float(mu)},
                     "source": "bench", "index": i, "hash": job_hash(kind, {}, d)})
    return jobs


def _throughput(parts, jobs, out):
    """Jobs per second of draining ``parts`` into a results file, as run_batch does."""
    by_hash = {j["hash"]: j for j in jobs}
    results = ResultsFile(out, overwrite=True)
    t0 = time.perf_counter()
    n = 0
    for part in parts:
        results.append(record_line(by_hash[part["hash"]], part))
        n += 1
    results.close()                 # the last fsync included
    return n / (time.perf_counter() - t0)


def _fsync_time(out, line, n=30):
    """Median wall time of writing, flushing and fsyncing one results line (what each finished job cost
    the batch's main thread when it fsynced there)."""
    times = []
    with open(out, "w") as fh:
        for _ in range(n):
            t0 = time.perf_counter()
            fh.write(line + "\n")
            fh.flush()
            os.fsync(fh.fileno())
            times.append(time.perf_counter() - t0)
    return float(np.median(times))


def _random_plan_spec(folder, n):
    """The bundled random sample of the peg (friction, f_max, contact height, force-area scale) as a
    spec of ``n`` plan jobs in ``folder``."""
    import yaml

    data = read_yaml(find_task("sweep_peg_random"))[1]
    data.update(samples=n, kind="plan", base=str(find_task("peg_in_hole")))
    spec = Path(folder) / "plan_sweep.yaml"
    spec.write_text(yaml.safe_dump(data))
    return spec


# the command run as ``kdh-plan batch`` runs it, then the CPU of its own process and of its helpers (reaped
# by then) written to the file named first: what each side spent, whatever the load
_ACCOUNTED = """import json, resource, sys
from kdh_kb.cli.main import main
code = main(sys.argv[2:])
own, helpers = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
with open(sys.argv[1], "w") as fh:
    json.dump({"own": own.ru_utime + own.ru_stime, "helpers": helpers.ru_utime + helpers.ru_stime}, fh)
sys.exit(code)
"""


def _whole_batches(spec, out, rounds):
    """Wall time of ``kdh-plan batch SPEC --jobs K`` for K = 1 and 2, from the command's start to its
    end (start-up, reading the sweep, helpers started and warmed, results, summary), best of ``rounds``
    interleaved; the CPU seconds of the command's own process and of its helpers (least over the
    rounds); and the cores they got in the 2-worker run (CPU seconds per wall second: 2 on an idle
    2-core machine; less means other work took the rest)."""
    best, cores = {1: np.inf, 2: np.inf}, 0.0
    cpu = {k: {"own": np.inf, "helpers": np.inf} for k in (1, 2)}
    acct = Path(out).with_suffix(".cpu.json")
    for _ in range(rounds):
        for k in (1, 2):
            t0 = time.perf_counter()
            res = subprocess.run([sys.executable, "-c", _ACCOUNTED, str(acct), "batch", str(spec), "--jobs", str(k),
                                  "--out", str(out), "--overwrite", "--quiet"], capture_output=True, text=True)
            wall = time.perf_counter() - t0
            if res.returncode not in (0, 1):
                raise BatchError(f"bench batch: kdh-plan batch failed: {res.stderr.strip()}")
            best[k] = min(best[k], wall)
            used = json.loads(acct.read_text())
            cpu[k] = {side: min(cpu[k][side], used[side]) for side in cpu[k]}
            if k == 2:
                cores = max(cores, (used["own"] + used["helpers"]) / wall)
    return best, cores, cpu


def _warm_rates(jobs, out, runners, rounds, best):
    """Best jobs/s of each runner (name -> function of the jobs giving record parts) into ``best``,
    interleaved rounds so that a change of load hits every runner; each runner first runs a few jobs
    untimed (start-up, the kind's imports, the first chunks)."""
    for run in runners.values():
        list(run(jobs[:4]))
    for _ in range(rounds):
        for name, run in runners.items():
            best[name] = max(best.get(name, 0.0), _throughput(run(jobs), jobs, out))


def _pool_rates(sets, out, pools, best):
    for kind, (jobs, rounds) in sets.items():
        runners = {"serial in-process loop": run_serial}
        runners.update({_pool_name(k): pool.run for k, pool in pools.items()})
        _warm_rates(jobs, out, runners, rounds, best[kind])


def _local_clusters():
    """``(k, run)`` for local Dask clusters of k = 1 and 2 (as ``--dask-local``), each alone in this process
    while its turn lasts, as it is in the command's; ``run(jobs)`` runs jobs on it.  Nothing without
    dask.distributed."""
    from kdh_kb.batch import dask_client, run_dask

    for k in (1, 2):
        try:
            client, cluster = dask_client(local=k, threads=True)
        except BatchError:
            return
        try:
            yield k, lambda js, c=client: run_dask(js, c)
        finally:
            client.close()
            cluster.close()


def _dask_rates(sets, out, best):
    """The jobs/s of each local Dask cluster on each kind's jobs, into ``best``."""
    for k, run in _local_clusters():
        for kind, (jobs, rounds) in sets.items():
            _warm_rates(jobs, out, {f"Dask local cluster of {k}": run}, rounds, best[kind])


def _batch_seconds(run, jobs):
    """Wall seconds of ``run(jobs)`` drained, start to last part."""
    t0 = time.perf_counter()
    for _ in run(jobs):
        pass
    return time.perf_counter() - t0


def _marginal_rows(kind, pools, n, rounds):
    """The time per job of a local Dask cluster over the local pool's, of k = 1 and 2 workers, from the
    slope between batches of ``n`` and ``4 n`` jobs (the small batch every fourth job of the large):
    ``(T(4n) - T(n)) / 3n``, free of what a batch costs once whatever its size (on Dask the first
    chunk's round trip through the scheduler and the last one's, 10-30 ms on a local cluster: Dask
    batches the messages of each connection, 2-10 ms apart), which is given beside it as ``T(n)`` less
    ``n`` times the slope.  Best of ``rounds`` interleaved rounds; nothing without dask.distributed."""
    large = _bench_jobs(4 * n, kind)
    small = large[::4]
    rows = []
    for k, dask_run in _local_clusters():
        runners = {"pool": pools[k].run, "dask": dask_run}
        for run in runners.values():
            list(run(small[:4]))
        best = {(name, len(js)): np.inf for name in runners for js in (small, large)}
        for _ in range(rounds):
            for name, run in runners.items():
                for js in (small, large):
                    best[name, len(js)] = min(best[name, len(js)], _batch_seconds(run, js))
        slope = {name: (best[name, len(large)] - best[name, len(small)]) / (len(large) - len(small))
                 for name in runners}
        rows.append({"what": f"{kind}: time per job from the slope between {len(small)} and {len(large)} jobs, "
                             f"Dask local cluster of {k} over local pool of {k} (1.15: 15 % slower)",
                     "value": slope["dask"] / slope["pool"], "unit": "x"})
        for name, what in (("dask", f"Dask local cluster of {k}"), ("pool", f"local pool of {k}")):
            rows.append({"what": f"{kind}: what a batch costs once (T({len(small)}) less {len(small)} times the "
                                 f"slope), {what}",
                         "value": (best[name, len(small)] - len(small) * slope[name]) * 1e3, "unit": "ms"})
    return rows


def _pool_name(k):
    return f"{k} worker process{'es' if k > 1 else ''}"


def _rate_rows(kind, n, best, base, base_what):
    """Rows of jobs/s against the runner ``base``."""
    rows = []
    for name, rate in best.items():
        row = {"what": f"{kind}: {name}, {n} jobs", "value": rate, "unit": "jobs/s"}
        if name != base:
            row.update(baseline=best[base], baseline_what=base_what, ratio=rate / best[base])
        rows.append(row)
    return rows


def _plan_rows(quick, out):
    n = 8 if quick else 200
    best, cores, cpu = _whole_batches(_random_plan_spec(out.parent, n), out, 1 if quick else 3)
    what = f"plan: kdh-plan batch of {n} random peg jobs, wall clock of the command"
    rows = [{"what": f"{what}, --jobs 1", "value": best[1], "unit": "s"},
            {"what": f"{what}, --jobs 2", "value": best[2], "unit": "s",
             "baseline": best[1], "baseline_what": "--jobs 1", "ratio": best[1] / best[2]},
            {"what": "plan: cores the command and its 2 helpers got (CPU s per wall s; 2 on an idle machine)",
             "value": cores, "unit": "cores"}]
    for k in (1, 2):
        rows.append({"what": f"plan: CPU of the command's own process (start-up, reading and checking the sweep, "
                             f"relaying, results, summary), --jobs {k}", "value": cpu[k]["own"], "unit": "s"})
    rows.append({"what": f"plan: CPU of the helpers for the {n} jobs (their start-up included), --jobs 1",
                 "value": cpu[1]["helpers"], "unit": "s"})
    rows.append({"what": f"plan: CPU of the helpers for the {n} jobs, --jobs 2 (both cores busy: each job costs "
                         f"more)", "value": cpu[2]["helpers"], "unit": "s", "baseline": cpu[1]["helpers"],
                 "baseline_what": "--jobs 1", "ratio": cpu[2]["helpers"] / cpu[1]["helpers"]})
    return rows


def _kind_rows(kind, jobs, best, out):
    """Rows of one kind: every runner against the serial loop, 2 vs 1 workers, Dask over the pool."""
    rows = _rate_rows(kind, len(jobs), best, "serial in-process loop", "serial in-process loop")
    rows.append({"what": f"{kind}: 2 vs 1 worker processes", "value": best[_pool_name(2)] / best[_pool_name(1)],
                 "unit": "x"})
    if kind == "optimize":
        fsync = _fsync_time(out, record_line(jobs[0], execute_job(jobs[0])))
        rows.append({"what": "write + fsync of one optimize record (1/fsync jobs/s bounded a batch that "
                             "fsynced each line on its main thread)", "value": fsync * 1e3, "unit": "ms"})
    for k in (1, 2):
        if f"Dask local cluster of {k}" in best:
            rows.append({"what": f"{kind}: time per job, Dask local cluster of {k} over local pool of {k} "
                                 f"(1.15: 15 % slower)", "value": best[_pool_name(k)] /
                         best[f"Dask local cluster of {k}"], "unit": "x"})
    return rows


@bench_case("batch")
def bench_batch(quick=False):
    """Batch throughput on peg jobs: ``kdh-plan batch`` of 200 random plan jobs with --jobs 1 and 2, wall
    clock of the whole command (best of 3 interleaved rounds); plan, optimize and grasp jobs through warm
    pools of 1 and 2 workers and warm local Dask clusters of 1 and 2 workers (as ``--dask-local``)
    against the serial in-process loop (best of 2-3 interleaved rounds; each cluster alone in this
    process, the pools before and after with none); the time per job on Dask against the local pool of
    the same size, over the bench's batches and from the slope between grasp batches of 96 and 384 jobs
    (what a batch costs once apart).

    Parameters
    ----------
    quick : bool
        A few jobs of each kind and one round (checks that the case runs).

    Returns
    -------
    list of dict
        The bench rows (``what``, ``value``, ``unit``; ratios with their baseline).
    """
    rows = []
    with tempfile.TemporaryDirectory() as tmp, ExitStack() as stack:
        out = Path(tmp) / "bench.jsonl"
        resolve_kind("plan")
        rows += _plan_rows(quick, out)
        sets = {kind: (_bench_jobs(8 if quick else n, kind), 1 if quick else rounds)
                for kind, n, rounds in (("plan", 24, 2), ("optimize", 200, 3), ("grasp", 96, 3))}
        for jobs, _ in sets.values():
            execute_job(jobs[0])                            # this process's imports
        pools = {k: stack.enter_context(LocalPool(k)) for k in (1, 2)}
        best = {kind: {} for kind in sets}
        _pool_rates(sets, out, pools, best)     # no Dask cluster in this process: as with --jobs N
        _dask_rates(sets, out, best)
        _pool_rates(sets, out, pools, best)     # again, so that the pools' best brackets the Dask runs
        for kind, (jobs, _) in sets.items():
            rows += _kind_rows(kind, jobs, best[kind], out)
        rows += _marginal_rows("grasp", pools, 8 if quick else 96, 1 if quick else 5)
    return rows
