"""``kdh-plan bench --case plan-scaling`` and ``--case robust-socp``: how the planner and the robust SOCP grow.

plan-scaling, in one run: the whole plan (CLIPS included) of the bare-sphere tasks of ndim 3, 6, 9 and 12 and
of the peg, with Rule 1 by nested intervals against the full outer grid where the grid fits in memory
(same candidates, tested); and the peak RSS of a peg plan whose force area has 4096 or 10000 distinct
vertices, all of them extreme (on an ellipsoid), each in a fresh process, against the stated memory cap of
the Psi matrix.

robust-socp: the exact-cone optimiser on a sphere held at 8 PF contacts with 10000 force-area vertices (the
64 corners of a wrench box and points inside it, or uniform random points in the box), one cone per extreme
point of each contact's force cloud, against the program with a cone per vertex and contact, each in a
fresh process (time and peak RSS).
"""
from __future__ import annotations

import json
import subprocess
import sys
import time
from dataclasses import replace

import numpy as np

from kdh_kb.bench.runner import bench_case
from kdh_kb.resources import find_task

GRID_OUTER_LIMIT = 2_000_000     # outer points above which the reference grid is not run (memory, minutes)
ROUNDS = 3                       # plans timed per row, the best kept
LONG_PLAN = 5.0                  # s: a plan this long is timed once

_RSS_SCRIPT = """
import json, resource, sys, time
from dataclasses import replace
import numpy as np
from kdh_kb.io.taskfile import load_task
from kdh_kb.knowledge.planner import plan_grasp
from kdh_kb.resources import find_task
task = load_task(find_task("peg_in_hole"))
W = task.force_area.vertices
lo, hi = W.min(axis=0), W.max(axis=0)
n = int(sys.argv[1])
u = np.random.default_rng(0).normal(size=(n, 3))
W = np.tile((lo + hi) / 2, (n, 1))
W[:, [0, 2, 4]] += (hi - lo)[[0, 2, 4]] / 2 * u / np.linalg.norm(u, axis=1)[:, None]   # every vertex extreme
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.perf_counter()
res = plan_grasp(task.grasp, W, replace(task.planner, grid=int(sys.argv[2])))
print(json.dumps({"rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, "before_mb": before / 1024,
                  "time": time.perf_counter() - t0, "success": bool(res.success)}))
"""


def _plan_times(name, grid, methods, rounds=ROUNDS):
    """Per Rule 1 method the best wall time of ``rounds`` plans, the methods taking turns within each round
    (so that both meet the same disturbances of a shared machine; one round when a plan takes over
    ``LONG_PLAN`` s): ({method: seconds}, {method: PlanResult}, ndim)."""
    from kdh_kb.io.taskfile import load_task
    from kdh_kb.knowledge.planner import plan_grasp

    task = load_task(find_task(name))
    best, res = dict.fromkeys(methods, np.inf), {}
    for _ in range(rounds):
        for m in methods:
            planner = replace(task.planner, grid=grid, rule1=m, budget=10**8)
            t0 = time.perf_counter()
            res[m] = plan_grasp(task.grasp, task.force_area.vertices, planner)
            best[m] = min(best[m], time.perf_counter() - t0)
        if max(best.values()) > LONG_PLAN:
            break
    return best, res, task.grasp.ndim


def _plan_time(name, grid, rule1, rounds=ROUNDS):
    best, res, ndim = _plan_times(name, grid, (rule1,), rounds)
    return best[rule1], res[rule1], ndim


def _exact_row(name, grid, t_nested, res):
    """The same plan with Rule 2 solved exactly per vertex (``rule1: exact``) against nested intervals."""
    t_exact, res_exact, ndim = _plan_time(name, grid, "exact")
    return {"what": f"{name} (ndim {ndim}): plan with the exact per-vertex search (success {res_exact.success}, "
                    f"Psi {res_exact.psi:.5g}, I_psi [0, {res_exact.stability_interval[1]:.5g}]; nested: "
                    f"{res.success}, {res.psi:.5g}, [0, {res.stability_interval[1]:.5g}])",
            "value": t_exact, "unit": "s", "baseline": t_nested, "baseline_what": f"nested intervals, grid {grid}"}


def _exact_sphere_row(n):
    """A sphere at n PF contacts (ndim 3 n - 6), beyond any grid: the plan with the exact per-vertex search."""
    from kdh_kb.knowledge.planner import plan_grasp
    from kdh_kb.knowledge.planner_section import PlannerSection

    grasp = sphere_at_contacts(n)
    W = np.array([[fx, 0.0, fz, 0.0, 0.0, 0.0] for fx in (-500.0, 500.0) for fz in (-2000.0, -1000.0)])  # bare spheres'
    t0 = time.perf_counter()
    res = plan_grasp(grasp, W, PlannerSection(rule1="exact"))
    return {"what": f"sphere at {n} PF contacts (ndim {grasp.ndim}), {len(W)} vertices: plan with the exact per-vertex "
                    f"search (success {res.success}, Psi {res.psi:.5g})", "value": time.perf_counter() - t0,
            "unit": "s"}


@bench_case("plan-scaling")
def bench_plan_scaling(quick=False):
    """The planner against ndim (bare spheres at 3-6 PF contacts, Rule 1 nested vs the full grid, and the exact
    per-vertex search up to ndim 18) and its peak memory with 4096 and 10000 distinct extreme force-area
    vertices (fresh processes) against the Psi memory cap.

    Parameters
    ----------
    quick : bool, only the three smallest tasks and 4096 vertices

    Returns
    -------
    list of dict
        bench rows: "what", "value", "unit" and, where measured in the same run, "baseline",
        "baseline_what" and "ratio"
    """
    from kdh_kb.io.taskfile import load_task
    from kdh_kb.planning.grasp_planning import MEMORY_CAP

    cases = [("peg_in_hole", 41), ("bare_sphere_3pf", 8), ("bare_sphere_4pf", 8), ("bare_sphere_5pf", 8),
             ("bare_sphere_6pf", 5)]
    if quick:
        cases = cases[:3]
    rows = []
    _plan_time("peg_in_hole", 41, "grid", rounds=1)    # warm: imports, CLIPS, HiGHS, before any clock runs
    for name, grid in cases:
        ndim = load_task(find_task(name)).grasp.ndim
        both = grid ** (ndim - 1) <= GRID_OUTER_LIMIT
        t, plans, _ = _plan_times(name, grid, ("nested", "grid") if both else ("nested",))
        t_nested, res = t["nested"], plans["nested"]
        row = {"what": f"{name} (ndim {ndim}), grid {grid}: plan with Rule 1 by nested intervals (best of {ROUNDS})",
               "value": t_nested, "unit": "s"}
        if both:
            t_grid, res_grid = t["grid"], plans["grid"]
            same = bool((res.lam == res_grid.lam).all())
            row.update({"what": row["what"] + f" (vs the full grid; same lambda: {same})", "baseline": t_grid,
                        "baseline_what": f"full grid, {grid}^{ndim - 1} outer points", "ratio": t_grid / t_nested})
        rows += [row, _exact_row(name, grid, t_nested, res)]
    rows.append(_exact_sphere_row(8))
    grid = 21     # ~4000 candidates: every search streams Psi (C x V x 8 bytes is over the cap), in minutes, not hours
    for n in ((4096,) if quick else (4096, 10000)):
        out, why = _fresh_process(_RSS_SCRIPT, n, grid)
        if out is None:
            rows.append({"what": f"peg plan, {n} distinct vertices: failed ({why})", "value": float("nan"),
                         "unit": "MB"})
            continue
        rows.append({"what": f"peg plan, grid {grid}, {n} distinct extreme vertices: peak RSS ({out['time']:.1f} s; "
                             f"Psi cap {MEMORY_CAP / 2**20:.0f} MB, the process held {out['before_mb']:.0f} MB before)",
                     "value": out["rss_mb"], "unit": "MB"})
    return rows


_SOCP_SCRIPT = """
import json, resource, sys, time
import clarabel, scipy.spatial
import numpy as np
from kdh_kb.bench.plan_scaling import sphere_at_contacts, force_area_cloud
from kdh_kb.math.hull import extreme_indices
from kdh_kb.optimization.constraints import constraint_system, row_scales
from kdh_kb.optimization.optimize import optimize
from kdh_kb.optimization.socp import socp_rows, solve_socp
grasp, W = sphere_at_contacts(8), force_area_cloud(int(sys.argv[1]), sys.argv[2])
F_p = grasp.manipulation_force(W)
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.perf_counter()
if sys.argv[3] == "reduced":
    res = optimize(grasp, W, solver="socp")
    out = {"value": res.value, "status": res.status}
else:
    cs = constraint_system(grasp, "inscribed", True)
    scales = row_scales(cs.H @ grasp.N, (cs.g[None, :] - F_p @ cs.H.T).max(axis=0), "force", cs.H)
    A, b, cones, q, _ = socp_rows(grasp, cs, F_p, "margin", "force", scales, every_vertex=True)
    status, x, _, _, _ = solve_socp(A, b, cones, q, x_scale=1e3)
    out = {"value": float(x[-1]), "status": status}
out.update(time=time.perf_counter() - t0, rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
           before_mb=before / 1024, cones=sum(len(extreme_indices(F_p[:, sl][:, :3])) for sl in grasp.slices))
print(json.dumps(out))
"""


def sphere_at_contacts(n, radius=30.0, mu_t=0.5, f_max=10_000.0):
    """A sphere held at n bare PF contacts spread around its equator, alternately 20 deg above and below.

    Parameters
    ----------
    n : int, contacts (ndim 3 n - 6)
    radius : float, mm
    mu_t : float
    f_max : float, mN

    Returns
    -------
    Grasp
    """
    from kdh_kb.io.taskfile import load_task_text

    phi = 2 * np.pi * np.arange(n) / n
    theta = np.deg2rad(np.where(np.arange(n) % 2, 20.0, -20.0))
    P = radius * np.c_[np.cos(theta) * np.cos(phi), np.cos(theta) * np.sin(phi), np.sin(theta)]
    contacts = "\n".join(f"  - {{name: c{i + 1}, model: PF, point: [{x:.6f}, {y:.6f}, {z:.6f}], mu_t: {mu_t}, "
                         f"f_max: {f_max}}}" for i, (x, y, z) in enumerate(P))
    text = (f"task: sphere_{n}pf\nunits: {{length: mm, force: mN, moment: mN*mm, angle: deg}}\nhand: none\n"
            f"object: {{name: ball, shape: sphere, radius: {radius}, position: [0, 0, 0]}}\n"
            f"contacts:\n{contacts}\nforce_area: {{vertices: [[0, 0, -1000, 0, 0, 0]]}}\n")
    return load_task_text(text).grasp


def force_area_cloud(n, kind, seed=0):
    """n wrenches in the box fx, fy in [-500, 500], fz in [-2000, -1000] mN, moments in [-5000, 5000] mN*mm.

    ``inside``: its 64 corners and n - 64 random convex combinations of them (a sampled force area, 64
    extreme points); ``box``: n uniform random points (about a sixth of them extreme in 6 dimensions).

    Parameters
    ----------
    n : int, wrenches (at least 64 for ``inside``)
    kind : str, "inside" or "box"
    seed : int

    Returns
    -------
    (n, 6) array
    """
    lo, hi = np.array([-500, -500, -2000, -5000, -5000, -5000.0]), np.array([500, 500, -1000, 5000, 5000, 5000.0])
    rng = np.random.default_rng(seed)
    if kind == "box":
        return rng.uniform(lo, hi, size=(n, 6))
    bits = np.array(np.meshgrid(*[[0.0, 1.0]] * 6, indexing="ij")).reshape(6, -1).T
    C = lo + bits * (hi - lo)
    return np.vstack([C, rng.dirichlet(np.ones(64), size=n - 64) @ C])


def _fresh_process(script, *args):
    run = subprocess.run([sys.executable, "-c", script, *map(str, args)], capture_output=True, text=True)
    if run.returncode != 0:
        return None, run.stderr.strip()[-200:]
    return json.loads(run.stdout.strip().splitlines()[-1]), ""


@bench_case("robust-socp")
def bench_robust_socp(quick=False):
    """The exact-cone optimiser, robust over 10000 force-area vertices at 8 PF contacts, one cone per extreme point
    of each contact's force cloud, against the program with a cone per vertex and contact (fresh processes;
    time and peak RSS), for a sampled area (64 extreme points) and a uniform cloud.

    Parameters
    ----------
    quick : bool, 2000 vertices and the sampled area only

    Returns
    -------
    list of dict
        bench rows: "what", "value" (s), "unit" and the per-vertex program as "baseline" and "ratio"
    """
    n = 2000 if quick else 10_000
    rows = []
    for kind in (("inside",) if quick else ("inside", "box")):
        red, why = _fresh_process(_SOCP_SCRIPT, n, kind, "reduced")
        if red is None:
            rows.append({"what": f"robust SOCP, {n} vertices ({kind}) x 8 contacts: failed ({why})",
                         "value": float("nan"), "unit": "s"})
            continue
        row = {"what": f"robust SOCP, {n} vertices ({kind}) x 8 contacts: {red['cones']} cones instead of {8 * n} "
                       f"({red['status']}, margin {red['value']:.6g}; peak RSS {red['rss_mb']:.0f} MB)",
               "value": red["time"], "unit": "s"}
        full, why = _fresh_process(_SOCP_SCRIPT, n, kind, "all")
        if full is None:
            row["baseline_what"] = f"the program with a cone per vertex failed: {why}"
        else:
            same = abs(full["value"] - red["value"]) <= 1e-6 * max(1.0, abs(red["value"]))
            row.update({"baseline": full["time"], "ratio": full["time"] / red["time"],
                        "baseline_what": f"a cone per vertex and contact ({full['status']}, margin {full['value']:.6g},"
                                         f" same: {same}; peak RSS {full['rss_mb']:.0f} MB)"})
        rows.append(row)
    return rows
