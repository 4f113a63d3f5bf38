"""``bench --case batch``: batch throughput with 1 and 2 worker processes against the serial loop."""
from __future__ import annotations

import copy
import time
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
    """Jobs per second of draining ``parts`` into a results file, as run_batch does (fsync per line)."""
    by_hash = {j["hash"]: j for j in jobs}
    results = ResultsFile(out, overwrite=True)
    t0 = time.perf_counter()
    n = 0
    for part in parts:
        results.append(record_line(by_hash[part["hash"]], part))
        n += 1
    dt = time.perf_counter() - t0
    results.close()
    return n / dt


@bench_case("batch")
def bench_batch(quick=False):
    """Batch throughput (peg jobs, results written as run_batch does) with 1 and 2 worker processes vs
    the serial in-process loop, same run: best of 3 interleaved rounds, workers started and warmed (one
    job each) before the clock runs."""
    import tempfile

    rounds = 1 if quick else 3
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.jsonl"
        for kind, n in (("grasp", 24 if quick else 96), ("optimize", 8 if quick else 32),
                        ("plan", 4 if quick else 16)):
            try:
                resolve_kind(kind)
            except BatchError:
                continue
            jobs = _bench_jobs(n, kind)
            if execute_job(jobs[0])["status"] != "ok":   # also warms this process's imports
                continue
            pools = {k: LocalPool(k).start() for k in (1, 2)}
            try:
                for k, pool in pools.items():
                    list(pool.run(jobs[:k]))    # each worker's first job pays the kind's imports (CLIPS load)
                best = {0: 0.0, 1: 0.0, 2: 0.0}
                for _ in range(rounds):         # interleaved, so a change of load hits every variant
                    best[0] = max(best[0], _throughput(run_serial(jobs), jobs, out))
                    for k, pool in pools.items():
                        best[k] = max(best[k], _throughput(pool.run(jobs), jobs, out))
            finally:
                for pool in pools.values():
                    pool.close()
            rows.append({"what": f"{kind}: serial in-process loop, {n} jobs", "value": best[0], "unit": "jobs/s"})
            for k in (1, 2):
                rows.append({"what": f"{kind}: {k} worker process{'es' if k > 1 else ''}, {n} jobs",
                             "value": best[k], "unit": "jobs/s", "baseline": best[0],
                             "baseline_what": "serial in-process loop", "ratio": best[k] / best[0]})
            rows.append({"what": f"{kind}: 2 vs 1 worker processes", "value": best[2] / best[1], "unit": "x"})
    return rows


