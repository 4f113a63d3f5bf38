"""``kdh-plan bench --case plan-scaling``: how the section 5 planner grows with ndim and with the force area.

Rows, in one run: the whole plan (CLIPS included) of the bare-sphere tasks of ndim 3, 6, 9 and 12 and
of the peg, with Rule 1 by nested intervals against the full outer grid where the grid fits in memory
(same candidates, tested); and the peak RSS of a peg plan whose force area has 4096 or 10000 distinct
vertices, each in a fresh process, against the stated memory cap of the Psi matrix.
"""
from __future__ import annotations

import json
import subprocess
import sys
import time

from kdh_kb.bench.runner import bench_case
from kdh_kb.resources import find_task

GRID_OUTER_LIMIT = 2_000_000     # outer points above which the reference grid is not run (memory, minutes)

_RSS_SCRIPT = """
import json, resource, sys, time
import numpy as np
from kdh_kb.io.taskfile import load_task
from kdh_kb.knowledge.planner import plan_grasp
from kdh_kb.resources import find_task
task = load_task(find_task("peg_in_hole"))
W = task.force_area.vertices
lo, hi = W.min(axis=0), W.max(axis=0)
n = int(sys.argv[1])
W = np.random.default_rng(0).uniform(lo, hi, size=(n, 6))
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.perf_counter()
res = plan_grasp(task.grasp, W, task.planner.settings() | {"grid": int(sys.argv[2])})
print(json.dumps({"rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, "before_mb": before / 1024,
                  "time": time.perf_counter() - t0, "success": bool(res.success)}))
"""


def _plan_time(name, grid, rule1):
    from kdh_kb.io.taskfile import load_task
    from kdh_kb.knowledge.planner import plan_grasp

    task = load_task(find_task(name))
    settings = task.planner.settings() | {"grid": grid, "rule1": rule1, "budget": 10**8}
    t0 = time.perf_counter()
    res = plan_grasp(task.grasp, task.force_area.vertices, settings)
    return time.perf_counter() - t0, res, task.grasp.ndim


@bench_case("plan-scaling")
def bench_plan_scaling(quick=False):
    """The planner against ndim (bare spheres at 3-6 PF contacts, Rule 1 nested vs the full grid) and its peak
    memory with 4096 and 10000 distinct force-area vertices (fresh processes) against the Psi memory cap."""
    from kdh_kb.planning.grasp_planning import MEMORY_CAP

    cases = [("peg_in_hole", 41), ("bare_sphere_3pf", 8), ("bare_sphere_4pf", 8), ("bare_sphere_5pf", 8),
             ("bare_sphere_6pf", 5)]
    if quick:
        cases = cases[:3]
    rows = []
    _plan_time("peg_in_hole", 41, "grid")          # warm: imports, CLIPS, HiGHS, before any clock runs
    for name, grid in cases:
        t_nested, res, ndim = _plan_time(name, grid, "nested")
        row = {"what": f"{name} (ndim {ndim}), grid {grid}: plan with Rule 1 by nested intervals", "value": t_nested,
               "unit": "s"}
        if grid ** (ndim - 1) <= GRID_OUTER_LIMIT:
            t_grid, res_grid, _ = _plan_time(name, grid, "grid")
            same = bool((res.lam == res_grid.lam).all())
            row.update({"what": row["what"] + f" (vs the full grid; same lambda: {same})", "baseline": t_grid,
                        "baseline_what": f"full grid, {grid}^{ndim - 1} outer points", "ratio": t_grid / t_nested})
        rows.append(row)
    grid = 21     # ~4000 candidates: every search streams Psi (C x V x 8 bytes is over the cap), in minutes, not hours
    for n in ((4096,) if quick else (4096, 10000)):
        run = subprocess.run([sys.executable, "-c", _RSS_SCRIPT, str(n), str(grid)], capture_output=True, text=True)
        if run.returncode != 0:
            rows.append({"what": f"peg plan, {n} distinct vertices: failed ({run.stderr.strip()[-200:]})",
                         "value": float("nan"), "unit": "MB"})
            continue
        out = json.loads(run.stdout.strip().splitlines()[-1])
        rows.append({"what": f"peg plan, grid {grid}, {n} distinct vertices: peak RSS ({out['time']:.1f} s; Psi cap "
                             f"{MEMORY_CAP / 2**20:.0f} MB, the process held {out['before_mb']:.0f} MB before)",
                     "value": out["rss_mb"], "unit": "MB"})
    return rows
