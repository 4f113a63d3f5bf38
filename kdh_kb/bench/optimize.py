"""``kdh-plan bench --case optimize``: time per margin solve on the peg (three PF fingers, torque limits).

Measured in the same run:

- the bare solver core: HiGHS re-solving the built 36-row model after a right-hand-side change;
- ``MarginStream.solve`` over a stream of changing grasps (the peg moved through its tolerance box:
  new G, G*, N, D every step), everything included (A = H N, b, scales, HiGHS, forces, torques, binding);
- a single ``optimize(...)`` call (constraint system built from scratch);
- the baseline: ``scipy.optimize.linprog(method="highs")`` called plainly on the same LP (A, b, s
  given as arrays), and on the LP stacked over all 64 vertices as one would write it without the
  row-wise maximum.
"""
from __future__ import annotations

import numpy as np

from kdh_kb.bench.runner import bench_case, best_time
from kdh_kb.resources import find_task


def peg_stream(task, steps=40):
    """Grasps of the peg displaced through its tolerance box (x in [-5, 5] mm, phi_y in [-7, 7] deg)."""
    from kdh_kb.math.rigid import rot_y
    from kdh_kb.models.grasp import Grasp

    g0 = task.grasp
    out = []
    for s in np.linspace(0.0, 1.0, steps):
        dx, phi = -5.0 + 10.0 * s, np.deg2rad(-7.0 + 14.0 * s)
        out.append(Grasp(g0.contacts, g0.hand, g0.r_o_h + np.array([dx, 0.0, 0.0]), rot_y(phi) @ g0.A_o_h))
    return out


@bench_case("optimize")
def bench_optimize(quick=False):
    """Margin LP on the peg: MarginStream over changing grasps vs the bare HiGHS core vs plain linprog."""
    from scipy.optimize import linprog

    from kdh_kb.io.taskfile import load_task
    from kdh_kb.optimization.constraints import (
        constraint_system,
        lambda_system,
        robust_rhs,
        row_scales,
    )
    from kdh_kb.optimization.lp import margin_lp
    from kdh_kb.optimization.optimize import MarginStream, optimize

    task = load_task(find_task("peg_in_hole"))
    g, W = task.grasp, task.force_area.vertices
    repeat = 2 if quick else 5
    cs = constraint_system(g)
    A, B = lambda_system(g, W, cs)
    b, _ = robust_rhs(B)
    s = row_scales(A, b)
    lp = margin_lp(A, b, s)
    lp.solve()

    def core():
        lp.set_rhs(b)
        return lp.solve()

    grasps = peg_stream(task, 10 if quick else 40)
    stream = MarginStream(g)
    stream_highs = MarginStream(g, warm=False)
    stream.solve(grasps[0], W)
    stream_highs.solve(grasps[0], W)
    state = {"i": 0, "j": 0}

    def stream_step():
        state["i"] = (state["i"] + 1) % len(grasps)
        return stream.solve(grasps[state["i"]], W)

    def stream_highs_step():
        state["j"] = (state["j"] + 1) % len(grasps)
        return stream_highs.solve(grasps[state["j"]], W)

    c = np.zeros(A.shape[1] + 1)
    c[-1] = -1.0
    A_ub, b_ub = -np.hstack([A, -s[:, None]]), -b
    K = len(W)
    A_stack = -np.hstack([np.tile(A, (K, 1)), -np.tile(s, K)[:, None]])
    b_stack = -B.ravel()

    def plain():
        return linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=(None, None), method="highs")

    def plain_stacked():
        return linprog(c, A_ub=A_stack, b_ub=b_stack, bounds=(None, None), method="highs")

    ref = plain()
    mine = stream.solve(g, W)
    agree = abs(-ref.fun - mine.value)
    t_core = best_time(core, repeat)
    t_stream = best_time(stream_step, repeat)
    t_stream_highs = best_time(stream_highs_step, repeat)
    t_single = best_time(lambda: optimize(g, W), repeat)
    t_plain = best_time(plain, repeat)
    t_stacked = best_time(plain_stacked, repeat)
    rows = [
        {"what": "bare HiGHS core (rhs change + re-solve, 36 x 4)", "value": t_core * 1e6, "unit": "us"},
        {"what": "MarginStream.solve, changing grasp every call (vs bare core; target <= 2x)",
         "value": t_stream * 1e6, "unit": "us", "baseline": t_core * 1e6, "baseline_what": "bare HiGHS core",
         "ratio": t_stream / t_core},
        {"what": "MarginStream.solve, HiGHS every call (warm=False; vs bare core)", "value": t_stream_highs * 1e6,
         "unit": "us", "baseline": t_core * 1e6, "baseline_what": "bare HiGHS core", "ratio": t_stream_highs / t_core},
        {"what": "certified warm active-set answers in the stream", "value": 100.0 * stream.warm_hits / stream.solves,
         "unit": "%"},
        {"what": "MarginStream.solve (vs plain linprog on the same LP; target >= 10x)", "value": t_stream * 1e6,
         "unit": "us", "baseline": t_plain * 1e6, "baseline_what": "scipy linprog, same 36-row LP",
         "ratio": t_plain / t_stream},
        {"what": "optimize() single call, built from scratch", "value": t_single * 1e6, "unit": "us",
         "baseline": t_plain * 1e6, "baseline_what": "scipy linprog, same 36-row LP", "ratio": t_plain / t_single},
        {"what": "MarginStream.solve (vs linprog on the LP stacked over 64 vertices)", "value": t_stream * 1e6,
         "unit": "us", "baseline": t_stacked * 1e6, "baseline_what": "scipy linprog, 2304-row stacked LP",
         "ratio": t_stacked / t_stream},
        {"what": "|stream value - linprog value| (same LP, check)", "value": agree, "unit": "mN"},
        {"what": "1000 motion steps with forces (stream)", "value": t_stream * 1000, "unit": "s"},
    ]
    return rows


def random_max_min_gap(problems, starts_each, seed=1):
    """Hooke-Jeeves against the LP on seeded random max-min problems (14 rows, 3 unknowns, geometric
    distance), where the kinks of d(lambda) are not aligned with the coordinate axes as they often are on
    the peg: the share of starts that end more than 1e-3 below the LP optimum."""
    from kdh_kb.optimization.constraints import margin_function
    from kdh_kb.optimization.hooke_jeeves import hooke_jeeves
    from kdh_kb.optimization.lp import margin_lp

    rng = np.random.default_rng(seed)
    stalled = total = 0
    while total < problems * starts_each:
        A = rng.normal(size=(14, 3))
        b = rng.normal(size=14) - 2.0
        s = np.linalg.norm(A, axis=1)
        status, x, _, _ = margin_lp(A, b, s).solve()
        if status != "optimal":
            continue
        f = margin_function(A, b, s)
        for x0 in rng.normal(scale=5.0, size=(starts_each, 3)):
            stalled += hooke_jeeves(f, x0, step=1.0, tol=1e-9, max_iter=1000).value < x[-1] - 1e-3
            total += 1
    return {"what": f"random max-min problems: starts ending > 1e-3 below the LP optimum ({total} starts, seed {seed})",
            "value": 100.0 * stalled / total, "unit": "%"}


def remedies_gap(problems, seed=2):
    """The kink-stall remedies on seeded random max-min problems (14 rows, 3 unknowns, start at 0, step and
    tolerance from the active scale as optimize() sets them): stall rate (gap > 1e-6 R), median and worst
    gap relative to the LP optimum, for the plain 1961 search, random-direction restarts and the exact polish."""
    from kdh_kb.optimization.direct_search import GAP_RTOL, search
    from kdh_kb.optimization.lp import margin_lp

    rng = np.random.default_rng(seed)
    cases = []
    while len(cases) < problems:
        A = rng.normal(size=(14, 3))
        b = rng.normal(size=14) - 2.0
        s = np.linalg.norm(A, axis=1)
        status, x, _, _ = margin_lp(A, b, s).solve()
        if status == "optimal":
            cases.append((A, b, s, float(x[-1]), float(np.max(np.abs(b) / s))))
    rows = []
    for label, opts in (("plain (the 1961 search)", {}), ("restarts: 3", {"restarts": 3}),
                        ("exact polish", {"polish": True})):
        gaps, stalled = [], 0
        for A, b, s, best, R in cases:
            _, value, _, _ = search("hooke-jeeves", A, b, s, {"opts": opts}, R)
            gaps.append((best - value) / abs(best))
            stalled += best - value > GAP_RTOL * R
        gaps = np.array(gaps)
        rows.append({"what": f"random max-min, Hooke-Jeeves {label}: stalled ({len(cases)} problems, seed {seed}; "
                             f"median gap {np.median(gaps):.3g}, worst {gaps.max():.3g} of the LP optimum)",
                     "value": 100.0 * stalled / len(cases), "unit": "%"})
    return rows


@bench_case("hooke-jeeves-gap")
def bench_hooke_jeeves_gap(quick=False):
    """Hooke-Jeeves (the paper's method) against the exact LP on the peg and on random max-min problems: gap over
    random starts, time, and the parallel multi-start search with 2 processes against the same starts in one process."""
    import time

    from kdh_kb.io.taskfile import load_task
    from kdh_kb.optimization.constraints import (
        constraint_system,
        lambda_system,
        margin_function,
        robust_rhs,
        row_scales,
    )
    from kdh_kb.optimization.direct_search import active_scale
    from kdh_kb.optimization.hooke_jeeves import hooke_jeeves
    from kdh_kb.optimization.lp import margin_lp
    from kdh_kb.optimization.parallel_search import parallel_hooke_jeeves

    task = load_task(find_task("peg_in_hole"))
    g, W = task.grasp, task.force_area.vertices
    cs = constraint_system(g)
    A, B = lambda_system(g, W, cs)
    b, _ = robust_rhs(B)
    rows = []
    for distance in ("geometric", "literal"):
        s = row_scales(A, b, distance, cs.H)
        lp = margin_lp(A, b, s)
        t_lp = best_time(lp.solve, 3)
        best = lp.solve()[1][-1]
        R = active_scale(A, b, {"grasp": g, "cs": cs})
        rng = np.random.default_rng(0)
        starts = rng.uniform(-R, R, size=(40 if quick else 200, A.shape[1]))
        f = margin_function(A, b, s)
        t0 = time.perf_counter()
        vals = np.array([hooke_jeeves(f, x0, step=R / 4, tol=1e-9 * R, max_iter=20000).value for x0 in starts])
        t_hj = (time.perf_counter() - t0) / len(starts)
        gap = best - vals
        rows += [
            {"what": f"{distance}: starts ending > 1e-3 below the LP optimum ({len(starts)} random starts)",
             "value": 100.0 * np.mean(gap > 1e-3), "unit": "%"},
            {"what": f"{distance}: median gap below the LP optimum (LP value {best:.6g}, worst gap {gap.max():.3g})",
             "value": float(np.median(gap)), "unit": "mN"},
            {"what": f"{distance}: one Hooke-Jeeves run (vs the LP re-solve)", "value": t_hj * 1e3, "unit": "ms",
             "baseline": t_lp * 1e3, "baseline_what": "HiGHS margin LP", "ratio": t_hj / t_lp},
        ]
    rows.append(random_max_min_gap(10 if quick else 40, 5))
    rows += remedies_gap(20 if quick else 100)
    s = row_scales(A, b, "geometric")
    center, R = np.zeros(A.shape[1]), active_scale(A, b, {"grasp": g, "cs": cs})
    n = 8 if quick else 32
    t0 = time.perf_counter()
    one = parallel_hooke_jeeves(A, b, s, center=center, half_width=R, starts=n, workers=1)
    t_one = time.perf_counter() - t0
    t0 = time.perf_counter()
    two = parallel_hooke_jeeves(A, b, s, center=center, half_width=R, starts=n, workers=2)
    t_two = time.perf_counter() - t0
    rows.append({"what": f"parallel Hooke-Jeeves, {one['starts']} starts in {one['regions']} regions, 2 processes "
                         f"(vs 1; same answer: {one['value'] == two['value']})", "value": t_two * 1e3, "unit": "ms",
                 "baseline": t_one * 1e3, "baseline_what": "one process", "ratio": t_one / t_two})
    return rows
