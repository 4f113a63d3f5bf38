"""Bench case ``physics``: the MuJoCo check of kdh-plan verify against bare ``mj_step`` on the same model
for the same number of steps, measured in the same run."""
from __future__ import annotations

import time

from kdh_kb.bench.runner import bench_case, best_time
from kdh_kb.resources import find_task


@bench_case("physics")
def bench_physics(quick=False):
    """One peg vertex check (squeeze, load ramp, hold; forces, drift and sliding recorded every 1 ms) vs bare
    mj_step for the same model and step count; a whole peg check (8 distinct vertices, the optimize grip).

    Parameters
    ----------
    quick : bool
        1 round instead of 3.

    Returns
    -------
    list of dict
        Bench rows: one vertex check (ms) and the whole check (s), each against bare mj_step.

    Raises
    ------
    MissingExtraError
        Without MuJoCo (the runner skips the case).
    """
    from kdh_kb.physics.verify import require_mujoco

    mujoco = require_mujoco()
    from kdh_kb.documents.verify import planned_forces, verify
    from kdh_kb.io.taskfile import load_task
    from kdh_kb.physics.simulate import GraspModel, run_vertex
    from kdh_kb.physics.verify import Timing

    task = load_task(find_task("peg_in_hole"))
    F, _, _, _ = planned_forces(task, "optimize")
    W = task.force_area.vertices
    timing = Timing()
    gm = GraspModel(task)
    steps = round(timing.duration / gm.model.opt.timestep)
    repeat = 1 if quick else 3

    def check_one():
        run_vertex(gm, 40, W[40], F[40], timing)

    tau = task.grasp.joint_torques(F[40])

    def bare():             # the same loads held constant from the start, nothing recorded
        gm.reset()
        gm.data.ctrl[:] = tau
        gm.apply_wrench(W[40])
        mujoco.mj_step(gm.model, gm.data, nstep=steps)

    t_check = best_time(check_one, repeat=repeat, number=1)
    t_bare = best_time(bare, repeat=repeat, number=1)
    t0 = time.perf_counter()
    doc, check = verify(task, method="optimize", vertices="all", timing=timing)
    t_all = time.perf_counter() - t0
    n = len(doc["vertices"])
    return [
        {"what": f"one vertex check, peg ({steps} steps of {gm.model.opt.timestep * 1e3:g} ms)", "value": t_check * 1e3,
         "unit": "ms", "baseline": t_bare * 1e3, "baseline_what": f"bare mj_step x {steps}, same model and loads",
         "ratio": t_check / t_bare},
        {"what": f"whole peg check, {n} distinct vertices (optimize grip, {doc['summary']['held']} held)",
         "value": t_all, "unit": "s", "baseline": n * t_bare, "baseline_what": f"bare mj_step x {steps} x {n}",
         "ratio": t_all / (n * t_bare), "check_only_s": check.time},
    ]
