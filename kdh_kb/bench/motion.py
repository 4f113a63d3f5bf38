"""``kdh-plan bench --case motion``: the cost of a motion step for the three-finger hand.

Rows (each measured against a baseline in the same run):

- one RK4 step of the rolling equations for the three fingers, all fingers in one stacked evaluation
  (:class:`RollingHand`) vs finger by finger (:meth:`RollingContact.rate`); the stacked step's first
  evaluation reuses the kept geometry of its start states, as in the simulator (where the previous step's
  checks computed it);
- one step's forces: the step's Grasp plus the warm-started margin LP (:class:`MarginStream`) vs the same
  Grasp plus a fresh :func:`optimize` call;
- the whole peg insertion of ``tasks/peg_in_hole.yaml`` (about 1000 steps, forces at every step over the
  65 wrenches of the force area) vs the same run without forces (the ratio is the share of the forces);
- the insertion of ``tasks/peg_insert_closed.yaml`` closed through the force simulator (1000 steps, its
  depth sensor left out so that it runs to the end) vs the same move open loop (the hole out of the loop:
  no external wrench), both with forces at every step.
"""
from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from kdh_kb.bench.runner import bench_case, best_time
from kdh_kb.resources import find_task


@bench_case("motion")
def bench_motion(quick=False):
    """cost per motion step (rolling RK4, forces, the whole peg insertion) for the three-finger hand

    Parameters
    ----------
    quick : bool
        Fewer repetitions (``kdh-plan bench --quick``).
    Returns
    -------
    list of dict
        Bench rows: ``what``, ``value``, ``unit`` and, against a baseline, ``baseline``, ``baseline_what``,
        ``ratio``.
    """
    repeat = 3 if quick else 5
    peg = peg_last_move()
    return rk4_rows(peg, repeat) + step_force_rows(peg, repeat) + insertion_rows(peg.task, quick) + \
        closed_loop_rows(quick)


def peg_last_move():
    """The peg task at the start of its last move: the rolling hand, the finger states and the executed move.

    Returns
    -------
    types.SimpleNamespace
        ``task``, ``grasp``, ``rcs`` (one rolling contact per finger), ``hand`` (the stacked RollingHand),
        ``X`` (list of finger states), ``sim`` (its Simulator), ``move``, ``motion`` (ExecutedMotion) and
        ``h`` (the step length of the move).
    """
    from types import SimpleNamespace

    from kdh_kb.io.taskfile import load_task
    from kdh_kb.math.screw import ScrewTrajectory
    from kdh_kb.motion.moves import ExecutedMotion
    from kdh_kb.motion.rolling_hand import RollingHand
    from kdh_kb.motion.simulator import Simulator

    task = load_task(find_task("peg_in_hole"))
    g = task.grasp
    rcs = list(task.rolling_contacts)
    X = [rc.initial_state(g.joint_angles[c.finger], c.r_oi_o, g.r_o_h, g.A_o_h) for rc, c in zip(rcs, g.contacts)]
    moves = list(task.motions)
    m = moves[-1]
    motion = ExecutedMotion(ScrewTrajectory(g.r_o_h, g.A_o_h, m.direction, m.point, m.phi_ges, m.s_ges,
                                            m.duration, m.law), m)
    return SimpleNamespace(task=task, grasp=g, rcs=rcs, hand=RollingHand(rcs), X=X, move=m, motion=motion,
                           sim=Simulator(g, rcs, moves, task.force_area.vertices), h=m.duration / m.steps)


def rk4_rows(peg, repeat):
    """One RK4 step of the stacked hand against the same step finger by finger.

    Parameters
    ----------
    peg : types.SimpleNamespace
        As :func:`peg_last_move` gives it.
    repeat : int
        Rounds of :func:`best_time`.

    Returns
    -------
    list of dict
        One bench row.
    """
    from kdh_kb.motion.rolling import rk4_step

    t_hand = best_time(lambda: rk4_step(peg.hand, peg.X, peg.motion, 1.0, peg.h), repeat=repeat)
    t_fingers = best_time(lambda: rk4_step(peg.rcs, peg.X, peg.motion, 1.0, peg.h), repeat=repeat)
    return [{"what": "RK4 step, 3 fingers (4 evaluations of M'_i, R'_i each)", "value": t_hand * 1e6,
             "unit": "us", "baseline": t_fingers * 1e6, "baseline_what": "finger by finger",
             "ratio": t_fingers / t_hand}]


def step_force_rows(peg, repeat):
    """The forces of one step through the warm stream against a fresh ``optimize()``.

    Parameters
    ----------
    peg : types.SimpleNamespace
        The peg at its last move; its simulator builds the step's grasp.
    repeat : int
        Rounds of :func:`best_time` for each.

    Returns
    -------
    list of dict
        One bench row: the stream's time, the fresh solve as the baseline.
    """
    from kdh_kb.optimization.optimize import MarginStream, optimize

    W = np.vstack([peg.task.force_area.vertices, peg.move.wrench_end[None]])
    r_o_h, A_o_h, _ = peg.motion(1.0)
    stream = MarginStream(peg.grasp)
    # the step's grasp as the simulator builds it: from the stacked contact states (Jacobians, frames)
    states = peg.hand.contact_states(np.array(peg.X), r_o_h, A_o_h)
    jac = {rc.finger.name: np.vstack([st["J_c"], st["Jw"]]) for rc, st in zip(peg.rcs, states)}
    frames = [st["A_oi_o"] for st in states]

    def forces_stream():
        return stream.solve(peg.sim.step_grasp(peg.X, r_o_h, A_o_h, jac, frames), W)

    def forces_fresh():
        return optimize(peg.sim.step_grasp(peg.X, r_o_h, A_o_h, jac, frames), W)

    t_stream = best_time(forces_stream, repeat=repeat)
    t_fresh = best_time(forces_fresh, repeat=repeat)
    return [{"what": f"forces of one step (step Grasp + margin LP over {len(W)} wrenches)",
             "value": t_stream * 1e6, "unit": "us", "baseline": t_fresh * 1e6,
             "baseline_what": "step Grasp + fresh optimize()", "ratio": t_fresh / t_stream}]


def insertion_rows(task, quick=False):
    """The whole peg insertion with forces at every step against the same motion kinematics only.

    Parameters
    ----------
    task : Task
        The peg task.
    quick : bool
        One run each instead of the best of three.

    Returns
    -------
    list of dict
        Three bench rows: the wall time against kinematics only, the time per step, the CPU time.
    """
    from kdh_kb.documents.simulate import simulate_task

    best_full, best_kin, cpu_full, cpu_kin, n = np.inf, np.inf, np.inf, np.inf, 0
    for _ in range(1 if quick else 3):
        t0, c0 = time.perf_counter(), time.process_time()
        res = simulate_task(task, record=False)
        best_full, cpu_full = min(best_full, time.perf_counter() - t0), min(cpu_full, time.process_time() - c0)
        n = res.n_steps
        t0, c0 = time.perf_counter(), time.process_time()
        simulate_task(task, record=False, forces=False)
        best_kin, cpu_kin = min(best_kin, time.perf_counter() - t0), min(cpu_kin, time.process_time() - c0)
    rows = [{"what": f"peg insertion, {n} steps with forces at every step", "value": best_full, "unit": "s",
             "baseline": best_kin, "baseline_what": "same motion, kinematics only",
             "ratio": best_kin / best_full}]
    rows.append({"what": "peg insertion, cost per motion step", "value": best_full / n * 1e3, "unit": "ms"})
    # the CPU time of this process: less disturbed than the wall time when the machine is shared
    rows.append({"what": f"peg insertion, {n} steps with forces, CPU time", "value": cpu_full, "unit": "s",
                 "baseline": cpu_kin, "baseline_what": "kinematics only, CPU time", "ratio": cpu_kin / cpu_full})
    return rows


def closed_loop_rows(quick=False):
    """The closed-loop insertion against the same move open loop (wall and CPU time, best of runs).

    Parameters
    ----------
    quick : bool
        A single run of each loop.

    Returns
    -------
    list of dict
        Two bench rows, wall and CPU time, the open loop as the baseline.
    """
    from kdh_kb.documents.simulate import simulate_task
    from kdh_kb.io.taskfile import load_task

    loaded = load_task(find_task("peg_insert_closed"))
    move = loaded.motions[0]
    task = replace(loaded, motions=(replace(move, sensors=tuple(s for s in move.sensors if s.kind != "depth")),))
    # no hole: a compliant move without external wrench
    no_wrench = np.zeros(6)
    open_move = replace(move, kind="COMPLIANT_MOVE", sensors=(), hole=None, use_force_area=False,
                        wrench_start=no_wrench, wrench_end=no_wrench)
    open_task = replace(loaded, motions=(open_move,))
    best = {"closed": [np.inf, np.inf], "open": [np.inf, np.inf]}
    n = {}
    for _ in range(1 if quick else 3):
        for key, t in (("closed", task), ("open", open_task)):
            t0, c0 = time.perf_counter(), time.process_time()
            res = simulate_task(t, record=False)
            best[key] = [min(best[key][0], time.perf_counter() - t0), min(best[key][1], time.process_time() - c0)]
            n[key] = res.n_steps
    (w_c, c_c), (w_o, c_o) = best["closed"], best["open"]
    return [{"what": f"closed-loop insertion (force simulator in the loop), {n['closed']} steps with forces",
             "value": w_c, "unit": "s", "baseline": w_o,
             "baseline_what": f"the same move open loop, {n['open']} steps", "ratio": w_o / w_c},
            {"what": "closed-loop insertion, CPU time", "value": c_c, "unit": "s", "baseline": c_o,
             "baseline_what": "open loop, CPU time", "ratio": c_o / c_c}]


# the child process of the memory rows: one simulate run through the CLI; its peak RSS and steps on stderr
_RSS_CHILD = """
import json, re, resource, sys
from kdh_kb.cli.main import main
task, out, fmt = sys.argv[1:4]
if fmt == "memory":          # the whole document built in memory, then written (the library's path)
    from kdh_kb.documents.contract import dumps
    from kdh_kb.documents.simulate import simulate_document
    from kdh_kb.io.taskfile import load_task
    doc = simulate_document(load_task(task))
    with open(out, "w") as fh:
        fh.write(dumps(doc))
    rc, n = 0, doc["summary"]["steps"]
else:
    sys.stdout = open(out, "w")
    rc = main(["simulate", task, "--json"] if fmt == "json" else ["simulate", task, "--csv", out + ".csv"])
    sys.stdout.close()
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
if fmt == "json":            # the summary's step count, from the end of the document
    with open(out, "rb") as fh:
        fh.seek(max(0, fh.seek(0, 2) - 4096))
        n = int(re.search(rb'"summary": [{]\\s*"steps": (\\d+)', fh.read()).group(1))
elif fmt == "csv":
    with open(out + ".csv/steps.csv") as fh:
        n = sum(1 for _ in fh) - 1
print(json.dumps({"rc": rc, "maxrss_kb": rss, "steps": n}), file=sys.stderr)
"""
# a small process between the bench and the child: on Linux a process's peak RSS starts from that of the
# process that spawned it (the mm it was spawned from), so the child must not be spawned by the bench itself
_RSS_LAUNCHER = "import subprocess, sys; sys.exit(subprocess.run([sys.executable, '-c', *sys.argv[1:]]).returncode)"


def simulate_peak_rss(task_path, fmt, workdir):
    """Peak RSS (MB) of one ``kdh-plan simulate`` run in a fresh process (``resource.getrusage``) and its
    number of steps.

    ``fmt``: ``json`` (``--json``), ``csv`` (``--csv``) or ``memory`` (the document built whole in memory
    and written with ``dumps``).

    Parameters
    ----------
    task_path : str or Path
        The task file to simulate.
    fmt : str
        ``json``, ``csv`` or ``memory``.
    workdir : str or Path
        Where the output is written.

    Returns
    -------
    peak_mb : float
        The child's peak RSS in MB.
    steps : int
        The run's steps (from the document's summary, or the rows of steps.csv).

    Raises
    ------
    KdhError
        When the run failed or reported nothing.
    """
    import json
    import subprocess
    import sys
    from pathlib import Path

    out = Path(workdir) / f"{Path(task_path).stem}.{fmt}.out"
    proc = subprocess.run([sys.executable, "-c", _RSS_LAUNCHER, _RSS_CHILD, str(task_path), str(out), fmt],
                          capture_output=True, text=True, check=False)
    lines = proc.stderr.strip().splitlines()
    if proc.returncode != 0 or not lines or not lines[-1].startswith("{"):
        from kdh_kb.errors import KdhError
        raise KdhError(f"the simulate run of {task_path} ({fmt}) failed: {' / '.join(lines[-3:])}")
    report = json.loads(lines[-1])
    return report["maxrss_kb"] / 1024.0, report["steps"]


@bench_case("motion_memory")
def bench_motion_memory(quick=False):
    """peak RSS of ``simulate --json`` and ``--csv`` (steps written as they are made) for the peg insertion
    at its own steps and with ten times as many, each in a fresh process (``resource.getrusage``)

    Parameters
    ----------
    quick : bool
        Measure only ``--json`` and ``--csv``, not the document built in memory (``simulate_document`` +
        ``dumps``).

    Returns
    -------
    list of dict
        One bench row per output kind: peak RSS (MB) at ten times the steps against the task's own steps.
    """
    import re
    import tempfile
    from pathlib import Path

    text = find_task("peg_in_hole").read_text()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        paths = {}
        for factor in (1, 10):
            paths[factor] = Path(tmp) / f"peg_steps_x{factor}.yaml"
            paths[factor].write_text(re.sub(r"steps: (\d+)", lambda m, k=factor: f"steps: {int(m[1]) * k}", text))
        for fmt in ("json", "csv") if quick else ("json", "csv", "memory"):
            (small, n_small), (large, n_large) = (simulate_peak_rss(paths[f], fmt, tmp) for f in (1, 10))
            what = {"json": "simulate --json", "csv": "simulate --csv",
                    "memory": "document built in memory (simulate_document + dumps)"}[fmt]
            rows.append({"what": f"peak RSS, {what}, {n_large} steps", "value": large, "unit": "MB",
                         "baseline": small, "baseline_what": f"the same, {n_small} steps", "ratio": large / small})
    return rows
