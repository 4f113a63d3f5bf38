"""Hooke-Jeeves on the margin d(lambda) as the solvers' dispatch calls it: scale, status, remedies.

- **Scale.**  The start step (R/4) and the tolerance (1e-9 R) come from the problem's *active* scale R:
  the distance from the origin to the farthest plane of the rows that bound the allowed region on their
  own.  When every contact has an ``f_max`` those are the friction rows (force units): the forces, and so
  lambda, are bounded without any torque row, and a torque limit that never binds cannot change R, the
  search path or the answer.  Without ``f_max`` the torque rows are what bounds the forces and count too.
- **Status.**  The search ends with ``converged`` when it is within ``GAP_RTOL * R`` of the exact LP
  optimum (HiGHS, solved alongside), else ``stalled``; the gap is reported either way.  A direct search
  is never "optimal": it has no certificate.
- **Remedies** for the stalls on the kinks of a max-min (every coordinate move lowers the value although
  a diagonal one raises it), both off by default so the 1961 search stays the default path:
  ``restarts`` (n): from the end point, try moves along seeded random unit directions at the steps the
  search used; a better point restarts the search from there (at most n times);
  ``polish``: an exact local step at the end point, the margin LP restricted to a box of half-width R/4
  around it (the box doubled while it binds); d(lambda) is concave, so a box that does not bind holds
  the global optimum.
"""
from __future__ import annotations

import numpy as np

from kdh_kb.errors import KdhError
from kdh_kb.optimization.constraints import margin_function
from kdh_kb.optimization.hooke_jeeves import better, hooke_jeeves

GAP_RTOL = 1e-6          # converged: within this (times the active scale R) of the exact LP optimum
RESTART_DIRECTIONS = 64  # random unit directions tried per restart and step level
POLISH_ROUNDS = 30       # box doublings of the exact polish


def active_scale(A, b, ctx):
    """The active scale R of the margin problem (see the module docstring).

    Parameters
    ----------
    A : (r, n) array
        The margin rows.
    b : (r,) array
        Their right-hand sides.
    ctx : dict
        The problem: ``grasp`` (its contacts' ``f_max``) and ``cs`` (the rows' labels).

    Returns
    -------
    float
        The distance from the origin to the farthest plane of the rows that bound the region on their own;
        1.0 when there is none (R > 0 always).
    """
    norms = np.linalg.norm(A, axis=1)
    bounded_by_forces = all(np.isfinite(c.f_max) for c in ctx["grasp"].contacts)
    rows = np.array([lab["kind"] == "friction" or not bounded_by_forces for lab in ctx["cs"].labels], bool)
    ok = (norms > 0) & rows
    R = float(np.max(np.abs(b[ok]) / norms[ok], initial=0.0))
    return R if R > 0 else 1.0


def random_restarts(f, x, fx, step, tol, n, seed, max_iter):
    """Up to n restarts of Hooke-Jeeves from better points found along random unit directions about x.

    Parameters
    ----------
    f : callable
        The margin, (ndim,) array -> float.
    x : (ndim,) array
        The end point of the search.
    fx : float
        f(x).
    step : float
        The first step length tried along the directions (halved down to tol).
    tol : float
        The step tolerance.
    n : int
        The most restarts.
    seed : int
        The seed of the directions.
    max_iter : int
        The budget of each restarted search.

    Returns
    -------
    tuple of ((ndim,) array, float, dict)
        The best point, its value, and the counts (``restarts``, ``iterations``, ``evaluations``).
    """
    rng = np.random.default_rng(seed)
    used, iters, evals = 0, 0, 0
    while used < n:
        found = None
        h = step
        while h >= tol and found is None:
            for u in rng.standard_normal((RESTART_DIRECTIONS, x.size)):
                trial = x + h * u / np.linalg.norm(u)
                ft = f(trial)
                evals += 1
                if better(ft, fx):
                    found = (trial, h)
                    break
            h *= 0.5
        if found is None:
            break
        r = hooke_jeeves(f, found[0], step=found[1], tol=tol, max_iter=max_iter)
        used, iters, evals = used + 1, iters + r.iterations, evals + r.evaluations
        if better(r.value, fx):
            x, fx = r.x, r.value
    return x, fx, {"restarts": used, "iterations": iters, "evaluations": evals}


def exact_polish(A, b, s, x, half_width):
    """The margin LP in a box about x, the box doubled while it binds.

    Parameters
    ----------
    A, b, s : (r, ndim) array, (r,) array, (r,) array
        The margin rows, their right-hand sides and their scales.
    x : (ndim,) array
        The centre of the first box (the search's end point).
    half_width : float
        The first box's half-width.

    Returns
    -------
    tuple of ((ndim,) array, float or None, int)
        lambda, its margin (None when the LP did not solve) and the rounds used.
    """
    from kdh_kb.optimization.lp import HighsLP

    M = np.hstack([A, -s[:, None]])
    c = np.zeros(A.shape[1] + 1)
    c[-1] = -1.0
    w = half_width
    for rounds in range(1, POLISH_ROUNDS + 1):
        status, z, _, _ = HighsLP(M, b, c, x_lower=np.r_[x - w, -1e30], x_upper=np.r_[x + w, 1e30]).solve()
        if status != "optimal":
            return x, None, rounds
        lam = z[:-1]
        if np.all(np.abs(lam - x) < w * (1 - 1e-9)):      # the box does not bind: the global optimum
            return lam, float(z[-1]), rounds
        x, w = lam, 2 * w
    return lam, float(z[-1]), POLISH_ROUNDS


def search(solver, A, b, s, ctx, R, optimum=None):
    """The direct search itself, with the remedies the options ask for.

    Parameters
    ----------
    solver : str
        ``"hooke-jeeves"`` or ``"parallel-hooke-jeeves"``.
    A, b, s : (r, ndim) array, (r,) array, (r,) array
        The margin rows, their right-hand sides and their scales.
    ctx : dict
        The problem: ``opts`` (the solver options), ``pool`` (a kept process pool, optional).
    R : float
        The active scale (start step R/4, tolerance 1e-9 R unless the options say).
    optimum : float, optional
        The exact LP value (the parallel search counts its stalled starts against it).

    Returns
    -------
    tuple of ((ndim,) array, float, int, dict)
        lambda, its margin, the iterations and the details (scale, step, tol, the search's counts).
    """
    from kdh_kb.optimization.parallel_search import parallel_hooke_jeeves

    opts = ctx["opts"]
    step = float(opts.get("step", R / 4))
    tol = float(opts.get("tol", 1e-9 * R))
    max_iter = int(opts.get("max_iter", 5000))   # a search creeping along a kink can use them all
    details = {"scale": R, "step": step, "tol": tol}
    if solver == "hooke-jeeves":
        start = np.asarray(opts.get("start", np.zeros(A.shape[1])), float)
        if start.shape != (A.shape[1],):
            raise KdhError(f"the Hooke-Jeeves start must have ndim = {A.shape[1]} numbers, got {start.tolist()}")
        r = hooke_jeeves(margin_function(A, b, s), start, step=step, tol=tol, max_iter=max_iter)
        details.update(evaluations=r.evaluations, stop=r.reason, start=start)
        lam, value, iters = r.x, r.value, r.iterations
    else:
        out = parallel_hooke_jeeves(A, b, s, center=np.zeros(A.shape[1]), half_width=R,
                                    starts=int(opts.get("starts", 8)), workers=opts.get("workers"),
                                    seed=int(opts.get("seed", 0)), step=step, tol=tol, max_iter=max_iter,
                                    pool=ctx.get("pool"), client=opts.get("client"), optimum=optimum,
                                    kernel=opts.get("kernel") or "numpy")
        lam, value, iters = out.pop("x"), out.pop("value"), out.pop("iterations")
        details.update(out)
    n = int(opts.get("restarts", 0) or 0)
    if n > 0:
        lam, value, info = random_restarts(margin_function(A, b, s), lam, value, step, tol, n,
                                           int(opts.get("seed", 0)), max_iter)
        iters += info.pop("iterations")
        details.update(info)
    if opts.get("polish"):
        lam_p, value_p, rounds = exact_polish(A, b, s, lam, step)
        details["polish_rounds"] = rounds
        if value_p is not None and value_p > value:
            lam, value = lam_p, float(margin_function(A, b, s)(lam_p))
            details["polished"] = True
    return lam, value, iters, details


def solve_direct_search(solver, ctx, A, b, s, vertex, vertices):
    """Hooke-Jeeves (or its parallel multi-start) on one margin problem, checked and labelled.

    Parameters
    ----------
    solver : str
        ``"hooke-jeeves"`` or ``"parallel-hooke-jeeves"``.
    ctx : dict
        The problem (as the solvers' dispatch builds it).
    A, b, s : (r, ndim) array, (r,) array, (r,) array
        The margin rows, their right-hand sides and their scales.
    vertex : (r,) array
        Per row, the index of the force-area vertex its right-hand side comes from.
    vertices : (K,) array
        The indices of the vertices the answer is checked at.

    Returns
    -------
    dict
        The checked answer (``success``, ``status`` converged or stalled, ``message``, ``lam``, ``value``,
        ``details`` with the gap to the exact LP optimum).
    """
    from kdh_kb.optimization.optimize import checked_answer, exact_margin

    R = active_scale(A, b, ctx)
    x_lp, _, _ = exact_margin(A, b, s, ctx)       # the exact reference (raises when the margin is unbounded)
    lp_value = float(x_lp[-1])
    lam, value, iters, details = search(solver, A, b, s, ctx, R, optimum=lp_value)
    gap = lp_value - value
    status = "converged" if gap <= GAP_RTOL * R else "stalled"
    details.update(lp_value=lp_value, gap=gap, relative_gap=gap / max(abs(lp_value), 1e-300))
    res = checked_answer(ctx, A, b, s, vertex, lam, value, iters, details, vertices=vertices, status=status)
    words = ((" after the exact polish" if details.get("polished") else "")
             + (f" after {details['restarts']} random-direction restart(s)" if details.get("restarts") else "")
             + f" (the exact LP optimum is {lp_value:.6g}; gap {gap:.3g}"
             + (f", {100 * gap / abs(lp_value):.3g} %" if lp_value else "") + ")")
    if res["success"]:
        res["message"] += words
    elif res["status"] == "infeasible":   # a direct search that ends below 0 has not shown that nothing is above 0
        res["status"] = "no feasible point found"
        res["message"] = (f"{solver} found no feasible lambda (it cannot prove infeasibility: the exact LP can, "
                          f"run --solver lp){words}; at its best point these constraints miss by: "
                          + res["message"].split("they miss by: ", 1)[-1])
        res["reason"] = res["message"]
    return res


def solve_vertices(problem, solver):
    """Per-vertex mode's searches with whole vertices handed to the kept pool's worker processes.

    Each vertex's margin problem is small (on the peg 8 starts, a few milliseconds), too small to split
    over processes; the vertices are cut into one contiguous run per worker instead, and every vertex is
    searched whole in its worker's own process (``workers`` 1 there).  Each vertex's answer is the one it
    gets in this process (the same starts, the same search: tested); the answers come back in vertex order.
    A problem that cannot be pickled is searched from this process, vertex after vertex (each vertex's
    search where its own size sends it).

    Parameters
    ----------
    problem : dict
        The problem as the solvers' dispatch builds it, with ``pool`` (the kept process pool) and ``B``
        (K, r) the right-hand sides per vertex.
    solver : str
        The back-end's name (``"parallel-hooke-jeeves"``).

    Returns
    -------
    list of dict
        The K checked answers, one per vertex, in vertex order.
    """
    import pickle

    from kdh_kb.optimization.parallel_search import contiguous_chunks

    pool, vertices = problem["pool"], list(range(len(problem["B"])))
    sent = {key: value for key, value in problem.items() if key != "pool"}
    sent["opts"] = dict(problem["opts"], workers=1)
    try:
        pickle.dumps(sent)
    except Exception:          # a grasp that cannot be sent (a model held open): vertex after vertex, from here
        return _solve_vertex_run(problem, solver, vertices)
    runs = contiguous_chunks(vertices, getattr(pool, "_max_workers", 1))
    futures = [pool.submit(_solve_vertex_run, sent, solver, ks) for ks in runs]
    return [answer for fut in futures for answer in fut.result()]


def _solve_vertex_run(problem, solver, vertices):
    """The answers of a run of vertices, each its own margin problem (in a worker process)."""
    from kdh_kb.optimization.optimize import solve_problem

    return [solve_problem(problem, solver, problem["B"][k:k + 1], np.array([k])) for k in vertices]

