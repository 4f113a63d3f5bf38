"""``kdh-plan bench --case optimize``: time per margin solve on the peg (three PF fingers, torque limits).

Measured in the same run, interleaved round by round (each figure the best round), over a stream of
changing grasps (the peg moved through its tolerance box: new G, G*, N, D every call):

- ``MarginStream.solve``: everything included (A = H N, b, scales, the lexicographic stages from the last
  active sets, the forces, the check outside the solver, binding rows, words, the result), with the
  forces made and checked by the compiled kernel where numba is installed (``kernel="auto"``, the ``fast``
  extra) and by the numpy path (the default) as well (each row names its kernel);
- the bare active-set solve of the same changed LP: A, b, s built from the grasp (by the stream's own
  ``rows``, so on the same bitwise-distinct wrenches: the peg's 64 vertices hold 8) and the stages solved
  from the same active sets, nothing else (no forces, no check, no words): the stream's bookkeeping is
  the difference;
- a real warm re-solve of the changed LP by HiGHS: the same rows, every stage re-solved by the dual
  simplex from the last basis (``MarginStream(warm=False)``);
- the same three for the first stage alone (``lexicographic=False``: the simplex's vertex), as the LP
  was solved before the lexicographic point;
- a single ``optimize(...)`` call (constraint system built from scratch) and the baseline
  ``scipy.optimize.linprog(method="highs")`` called plainly on the same LP (A, b, s given as arrays), and
  on the LP stacked over all 64 vertices as one would write it without the row-wise maximum.
"""
from __future__ import annotations

import time

import numpy as np

from kdh_kb.bench.runner import bench_case, best_time
from kdh_kb.resources import find_task


def peg_stream(task, steps=40):
    """Grasps of the task's object displaced through the peg's tolerance box (x in [-5, 5] mm, phi_y in
    [-7, 7] deg), the contacts carried with the object.

    Parameters
    ----------
    task : Task, whose grasp is moved
    steps : int, how many grasps, evenly along the box's diagonal

    Returns
    -------
    list of models.grasp.Grasp
    """
    from kdh_kb.math.rigid import rot_y
    from kdh_kb.models.grasp import Grasp

    g0 = task.grasp
    out = []
    for s in np.linspace(0.0, 1.0, steps):
        dx, phi = -5.0 + 10.0 * s, np.deg2rad(-7.0 + 14.0 * s)
        out.append(Grasp(g0.contacts, g0.hand, g0.r_o_h + np.array([dx, 0.0, 0.0]), rot_y(phi) @ g0.A_o_h))
    return out


def interleaved_best(fns, rounds=25, min_time=0.001):
    """Best per-call time of each function, the functions timed in turn within every round (so a burst of
    load on the shared machine hits them alike), in the one order and then in the other (so what a
    function leaves in the caches weighs on its neighbours alike).

    Parameters
    ----------
    fns : dict name -> callable without arguments
    rounds : int, how many rounds (each figure is the best round)
    min_time : float, seconds: each function's calls per round double until they take this long

    Returns
    -------
    dict name -> seconds per call
    """
    number = {}
    for name, fn in fns.items():
        n, t = 1, 0.0
        while t < min_time and n < 1 << 16:
            n *= 2
            t0 = time.perf_counter()
            for _ in range(n):
                fn()
            t = time.perf_counter() - t0
        number[name] = n
    best = dict.fromkeys(fns, np.inf)
    names = list(fns)
    for k in range(rounds):
        for name in names if k % 2 else names[::-1]:      # each follows the same neighbours both ways round
            fn = fns[name]
            t0 = time.perf_counter()
            for _ in range(number[name]):
                fn()
            best[name] = min(best[name], (time.perf_counter() - t0) / number[name])
    return best


def stream_steps(task, grasps, lexicographic):
    """Step functions over the changing grasps: the stream, the bare active-set solve, HiGHS warm.

    Parameters
    ----------
    task : Task, the force area's vertices are the wrenches
    grasps : list of models.grasp.Grasp of the task's structure, gone through in turn
    lexicographic : bool, the lexicographic point (True) or the first stage's vertex

    Returns
    -------
    (dict name -> step function ("stream", "bare", "highs", "words": the stream's answer read in words, and
    "stream numpy": the stream with the numpy kernel, where the default kernel is numba), the stream)
        every active set and basis seen once before
    """
    from kdh_kb.optimization.lexicographic import MarginSolver
    from kdh_kb.optimization.stream import MarginStream

    W = task.force_area.vertices
    stream = MarginStream(task.grasp, lexicographic=lexicographic, kernel="auto")
    highs = MarginStream(task.grasp, lexicographic=lexicographic, warm=False, kernel="auto")
    bare = MarginSolver(lexicographic=lexicographic)

    def bare_solve(g):
        problem, b, s, _ = stream.rows(g, W)
        return bare.solve(problem["A"], b, s)

    steps = {}
    words = MarginStream(task.grasp, lexicographic=lexicographic, kernel="auto")
    solves = [("stream", lambda g: stream.solve(g, W)), ("bare", bare_solve), ("highs", lambda g: highs.solve(g, W)),
              ("words", lambda g: words.solve(g, W).message)]
    if stream.kernel != "numpy":
        numpy_stream = MarginStream(task.grasp, lexicographic=lexicographic, kernel="numpy")
        solves.append(("stream numpy", lambda g: numpy_stream.solve(g, W)))
    for name, solve in solves:
        for g in grasps:
            solve(g)                                    # every active set and basis seen once
        state = {"i": 0}

        def step(solve=solve, state=state):
            state["i"] = (state["i"] + 1) % len(grasps)
            return solve(grasps[state["i"]])
        steps[name] = step
    return steps, stream


def stream_times(task, quick):
    """The stream, the bare active-set solve, the stream read in words and HiGHS, timed over the peg's moves.

    Parameters
    ----------
    task : Task, the peg
    quick : bool, 10 grasps and 40 rounds instead of 40 and 200

    Returns
    -------
    (dict name -> seconds per call ("lex stream", "vertex bare", ...), the lexicographic stream)
    """
    grasps = peg_stream(task, 10 if quick else 40)
    lex, stream = stream_steps(task, grasps, True)
    vertex, _ = stream_steps(task, grasps, False)
    vertex.pop("words")
    # many short rounds: on a shared machine a round of about 1 ms is often not preempted, so the best
    # round of each is its unloaded time.  HiGHS's re-solves are timed apart: a millisecond of simplex
    # sweeps the caches of whatever is timed after it
    highs = {f"{kind} highs": steps.pop("highs") for kind, steps in (("lex", lex), ("vertex", vertex))}
    t = interleaved_best({**{f"lex {k}": f for k, f in lex.items()}, **{f"vertex {k}": f for k, f in vertex.items()}},
                         rounds=40 if quick else 200)
    t.update(interleaved_best(highs, rounds=8 if quick else 20))
    return t, stream


def stream_rows(t, kernel):
    """The stream's rows of the bench: against the bare active-set solve and a real warm HiGHS re-solve.

    Parameters
    ----------
    t : dict name -> seconds per call (``interleaved_best`` of ``stream_steps``' functions, "lex " and
        "vertex " names; "lex words": the stream with its binding rows and message read; "lex stream numpy":
        the numpy kernel, where ``kernel`` is numba)
    kernel : str, the kernel of the default stream ("numba" or "numpy")

    Returns
    -------
    list of dicts, the bench's rows
    """
    rows = []
    for kind, words in (("lex", "lexicographic point"), ("vertex", "first stage only")):
        ts, tb, th = t[f"{kind} stream"], t[f"{kind} bare"], t[f"{kind} highs"]
        rows += [
            {"what": f"{words}: bare active-set solve of the changed LP (rows built, stages solved, nothing else)",
             "value": tb * 1e6, "unit": "us"},
            {"what": f"{words}: MarginStream.solve, {kernel} kernel, changing grasp every call (vs the bare "
                     f"active-set solve; target <= 1.3x)", "value": ts * 1e6, "unit": "us", "baseline": tb * 1e6,
             "baseline_what": "bare active-set solve", "ratio": ts / tb},
        ]
        if f"{kind} stream numpy" in t:
            tn = t[f"{kind} stream numpy"]
            rows.append({"what": f"{words}: MarginStream.solve, numpy kernel (vs the bare active-set solve)",
                         "value": tn * 1e6, "unit": "us", "baseline": tb * 1e6,
                         "baseline_what": "bare active-set solve", "ratio": tn / tb})
        rows.append({"what": f"{words}: MarginStream.solve, {kernel} kernel (vs a real warm HiGHS re-solve of the "
                             f"changed LP, everything else the same)", "value": ts * 1e6, "unit": "us",
                     "baseline": th * 1e6, "baseline_what": "MarginStream(warm=False)", "ratio": th / ts})
    rows.append({"what": "lexicographic point: MarginStream.solve with its binding rows and message read (a caller "
                         "that prints every step; vs the bare active-set solve)", "value": t["lex words"] * 1e6,
                 "unit": "us", "baseline": t["lex bare"] * 1e6, "baseline_what": "bare active-set solve",
                 "ratio": t["lex words"] / t["lex bare"]})
    return rows


@bench_case("optimize")
def bench_optimize(quick=False):
    """Margin LP on the peg: MarginStream over changing grasps vs the bare active-set solve vs HiGHS warm.

    Parameters
    ----------
    quick : bool, 10 grasps and 8 rounds instead of 40 and 40

    Returns
    -------
    list of dicts, a row per figure (value, unit; a baseline and ratio where one is compared)
    """
    from scipy.optimize import linprog

    from kdh_kb.io.taskfile import load_task
    from kdh_kb.optimization.constraints import constraint_system, lambda_system, robust_rhs, row_scales
    from kdh_kb.optimization.optimize import optimize

    task = load_task(find_task("peg_in_hole"))
    g, W = task.grasp, task.force_area.vertices
    cs = constraint_system(g)
    A, B = lambda_system(g, W, cs)
    b, _ = robust_rhs(B)
    s = row_scales(A, b)
    t, stream = stream_times(task, quick)
    c = np.zeros(A.shape[1] + 1)
    c[-1] = -1.0
    A_ub, b_ub = -np.hstack([A, -s[:, None]]), -b
    K = len(W)
    A_stack, b_stack = -np.hstack([np.tile(A, (K, 1)), -np.tile(s, K)[:, None]]), -B.ravel()
    hits = 100.0 * stream.warm_hits / stream.solves
    stream.solve(g, W)
    agree = abs(-linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=(None, None), method="highs").fun - stream.solve(g, W).value)
    repeat = 2 if quick else 5
    t_single = best_time(lambda: optimize(g, W), repeat)
    t_plain = best_time(lambda: linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=(None, None), method="highs"), repeat)
    t_stacked = best_time(lambda: linprog(c, A_ub=A_stack, b_ub=b_stack, bounds=(None, None), method="highs"),
                          repeat)
    rows = stream_rows(t, stream.kernel)
    rows += [
        {"what": "steps of the stream solved without HiGHS (certified warm active sets)", "value": hits, "unit": "%"},
        {"what": f"bitwise-distinct wrenches among the {K} vertices (the stream's rows, forces and check work on "
                 f"these; every vertex's forces are its distinct wrench's)", "value": len(stream.wrenches.first),
         "unit": "rows"},
        {"what": f"MarginStream.solve, {stream.kernel} kernel (vs plain linprog on the same LP; target >= 10x)",
         "value": t["lex stream"] * 1e6,
         "unit": "us", "baseline": t_plain * 1e6, "baseline_what": "scipy linprog, same 36-row LP",
         "ratio": t_plain / t["lex stream"]},
        {"what": "optimize() single call, built from scratch", "value": t_single * 1e6, "unit": "us",
         "baseline": t_plain * 1e6, "baseline_what": "scipy linprog, same 36-row LP", "ratio": t_plain / t_single},
        {"what": f"MarginStream.solve, {stream.kernel} kernel (vs linprog on the LP stacked over 64 vertices)",
         "value": t["lex stream"] * 1e6,
         "unit": "us", "baseline": t_stacked * 1e6, "baseline_what": "scipy linprog, 2304-row stacked LP",
         "ratio": t_stacked / t["lex stream"]},
        {"what": "|stream value - linprog value| (same LP, check)", "value": agree, "unit": "mN"},
        {"what": f"1000 motion steps with forces (stream, {stream.kernel} kernel"
                 + ("; numba's import and the kernel's load, some 0.5 s once per process, not counted)"
                    if stream.kernel == "numba" else ")"), "value": t["lex stream"] * 1000, "unit": "s"},
    ]
    return rows


def random_max_min_gap(problems, starts_each, seed=1):
    """Hooke-Jeeves against the LP on seeded random max-min problems (14 rows, 3 unknowns, geometric
    distance), where the kinks of d(lambda) are not aligned with the coordinate axes as they often are on
    the peg: the share of starts that end more than 1e-3 below the LP optimum.

    Parameters
    ----------
    problems : int, how many problems at least (infeasible or unbounded ones are drawn again)
    starts_each : int, random starts per problem
    seed : int

    Returns
    -------
    dict, a bench row (percent of starts)
    """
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
    gap relative to the LP optimum, for the plain 1961 search, random-direction restarts and the exact polish.

    Parameters
    ----------
    problems : int, how many problems (only those with an optimum are kept)
    seed : int

    Returns
    -------
    list of dicts, a bench row per remedy
    """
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
    """Hooke-Jeeves against the exact LP (peg, random max-min problems), and 2 warm worker processes against 1.

    Parameters
    ----------
    quick : bool
        Fewer starts and problems.

    Returns
    -------
    list of dict
        The bench rows.
    """
    from kdh_kb.bench.search import warm_pools_row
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

    task = load_task(find_task("peg_in_hole"))
    g, W = task.grasp, task.force_area.vertices
    cs = constraint_system(g)
    A, B = lambda_system(g, W, cs)
    b, _ = robust_rhs(B)
    rows = []
    for distance in ("geometric", "literal"):
        s = row_scales(A, b, distance, cs.H)
        lp = margin_lp(A, b, s)
        t_lp = best_time(lambda lp=lp: lp.solve(), 3)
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
    rows.append(warm_pools_row(A, b, s, center, R, 8 if quick else 32, 1 if quick else 3))
    return rows
