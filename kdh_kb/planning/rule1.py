"""Rule 1 of section 5: the applicable grasp forces, enumerated by nested intervals.

The paper enumerates the grasp forces ``f_h = N lambda`` that lie in every truncated friction cone by
nested intervals: the admissible interval of the first parameter (alpha), for each of its values the
interval of the next (beta) given the first, and so on down to the innermost one (gamma), whose exact
interval ``[gamma_S, gamma_E]`` is the intersection over the contacts of a line with a cone.

Two enumerations give the same candidates (tested):

- ``grid`` (the reference): every point of the full outer grid (``grid`` points per outer axis spanning
  its bounds), ``grid^(ndim-1)`` of them whatever survives, then the exact innermost interval;
- ``nested`` (the default): level by level, the grid values of parameter j are kept only inside the
  interval that parameter j can take given the earlier ones (an LP over the circumscribed pyramid,
  which contains the exact cone, so nothing applicable is cut), and only non-empty intervals are
  recursed into, so the cost follows the number of admissible prefixes, not ``grid^(ndim-1)``.

The outer values are the grid method's own points (the same linspace over the global LP bounds), and a
prefix that the LP drops has no applicable completion, so both give the same final set.
"""
from __future__ import annotations

import numpy as np

from kdh_kb.errors import BudgetError, InfeasibleError
from kdh_kb.models.contact import NORMAL_INDEX, cone_margins
from kdh_kb.optimization.constraints import friction_block
from kdh_kb.optimization.lp import HighsLP, row_norms
from kdh_kb.planning.parametric_lp import conditional_bounds

ENUMERATIONS = ("nested", "grid")
RULE1_METHODS = ENUMERATIONS + ("exact",)     # exact: no enumeration, a convex program per vertex (rule1_exact)
KEEP_RTOL = 1e-7     # a grid value this close (relative to the axis span) outside an LP interval is kept
TAIL_OUTER = 2**16   # outer points a nested level leaves to the grid rather than to LPs (about 20 ms to test)


def pyramid_rows(grasp):
    """The circumscribed pyramids of every contact as rows over lambda: ``A lambda >= b`` (section 6's friction
    rows times N).

    Parameters
    ----------
    grasp : Grasp

    Returns
    -------
    A : (r, ndim) array
    b : (r,) array
    """
    F, c, _, _ = friction_block(grasp, "circumscribed")
    return F @ grasp.N, c


def lambda_bounds(grasp):
    """[lo, hi] of every lambda_j over the applicable set, from 2 ndim LPs on the circumscribed pyramid.

    The circumscribed pyramid (mu' = mu) contains the exact cone, so these are valid outer bounds of
    ``{lambda : N_i lambda in cone_i for all i}``.  One HiGHS model (``HighsLP``) is built once and
    re-solved warm with the cost ``+-e_j`` changed; its final vertex is then made exactly optimal by
    ``optimal_vertex`` (HiGHS stops within its dual tolerance, 1e-7, which on a 12-dimensional sphere
    grasp left a bound 1.5e-4 mN inside the true one).

    Parameters
    ----------
    grasp : Grasp

    Returns
    -------
    bounds : (ndim, 2) array
        ``bounds[j] = (min lambda_j, max lambda_j)`` over the pyramids.

    Raises
    ------
    InfeasibleError
        When an LP is not solved to optimality (the set is unbounded along lambda_j, or HiGHS stopped).
    """
    A, b = pyramid_rows(grasp)
    n = grasp.ndim
    lp = HighsLP(A, b, np.zeros(n))
    columns = np.arange(n, dtype=np.int32)
    out = np.zeros((n, 2))
    for j in range(n):
        for s, col in ((1.0, 0), (-1.0, 1)):
            cost = np.zeros(n)
            cost[j] = s
            lp.h.changeColsCost(n, columns, cost)
            status, x, _, _ = lp.solve()
            J = lp.active_rows() if status == "optimal" else None
            x = optimal_vertex(A, b, cost, J if J is not None else tightest_rows(A, b, x)) \
                if status == "optimal" else None
            if x is None:
                raise InfeasibleError(f"Rule 1: the applicable grasp forces are {status} along lambda_{j + 1} "
                                      f"(the LP bound of lambda_{j + 1} over the friction pyramids)")
            out[j, col] = x[j] + 0.0     # no "-0" in reports
    return out


def tightest_rows(A, b, x):
    """n linearly independent rows of ``A x >= b`` with the smallest slacks at x, greedily: (n,) int array.

    Parameters
    ----------
    A : (r, n) array
    b : (r,) array
    x : (n,) array, a point on the polyhedron's boundary

    Returns
    -------
    (n,) int array, or fewer entries when A has rank below n
    """
    slack = (A @ x - b) / row_norms(A)
    J = []
    for i in np.argsort(slack, kind="stable"):
        if np.linalg.matrix_rank(A[J + [i]]) == len(J) + 1:
            J.append(int(i))
            if len(J) == A.shape[1]:
                break
    return np.array(J, dtype=int)


def optimal_vertex(A, b, c, J, rtol=1e-12):
    """The minimiser of ``c^T x`` over ``A x >= b`` from the vertex of rows J, by dense simplex pivots.

    At the vertex ``A_J x = b_J`` the multipliers ``y = A_J^{-T} c`` prove optimality when ``y >= 0``
    (``c^T x' = y^T A_J x' >= y^T b_J = c^T x`` for every feasible x').  While one is negative
    (below ``-rtol`` in the scale of c and its row), its row leaves (the lowest such position) and the
    first row met along the edge enters (ties to the lowest index): Bland's rule, which does not cycle.

    Parameters
    ----------
    A : (r, n) array
    b : (r,) array
    c : (n,) array
    J : (n,) int array, rows active at a feasible vertex
    rtol : float

    Returns
    -------
    x : (n,) array, or None when J is not a vertex (rank) or the LP is unbounded along an edge
    """
    J = [int(i) for i in J]
    n = A.shape[1]
    if len(J) != n or np.linalg.matrix_rank(A[J]) < n:
        return None
    scale = row_norms(A)
    for _ in range(10 * len(A)):
        x = np.linalg.solve(A[J], b[J])
        y = np.linalg.solve(A[J].T, c) * scale[J]
        leaving = np.flatnonzero(y < -rtol * np.abs(c).max())
        if len(leaving) == 0:
            return x
        k = leaving[np.argmin(np.asarray(J)[leaving])]
        d = np.linalg.solve(A[J], np.eye(n)[k])           # row J[k] leaves its bound, the others stay
        rate = (A @ d) / scale
        rate[J] = 0.0
        hits = np.flatnonzero(rate < -1e-14)
        if len(hits) == 0:
            return None
        t = np.maximum((A[hits] @ x - b[hits]) / scale[hits], 0.0) / -rate[hits]
        J[k] = int(hits[np.flatnonzero(t <= t.min())[0]])
    return None


def _linear_interval(p, q, lo, hi):
    """Intersect [lo, hi] with {t : p + t q >= 0} (arrays)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -p / q
    lo = np.where(q > 0, np.maximum(lo, t), lo)
    hi = np.where(q < 0, np.minimum(hi, t), hi)
    bad = (q == 0) & (p < 0)
    return np.where(bad, np.inf, lo), np.where(bad, -np.inf, hi)


def line_cone_interval(c, a, b):
    """{t : a + t b in the truncated exact cone of contact c} as [lo, hi] (empty when lo > hi).

    The side |f_t| <= mu (-f_z) is the quadratic q(t) = A t^2 + B t + C <= 0 restricted to the push
    half-space, where it is convex, so the result is one interval.

    Parameters
    ----------
    c : Contact
    a : (P, cmod) array, points of the lines
    b : (cmod,) array, their common direction

    Returns
    -------
    lo, hi : (P,) arrays
    """
    a = np.atleast_2d(np.asarray(a, float))
    P = a.shape[0]
    lo, hi = np.full(P, -np.inf), np.full(P, np.inf)
    z = NORMAL_INDEX[c.model]
    lo, hi = _linear_interval(-a[:, z], -b[z], lo, hi)                 # push: -f_z >= 0
    lo, hi = _linear_interval(c.f_max + a[:, z], b[z], lo, hi)         # bottom: f_z >= -f_max
    if c.model == "SF":
        lo, hi = _linear_interval(-c.mu_n * a[:, 2] - a[:, 3], -c.mu_n * b[2] - b[3], lo, hi)
        lo, hi = _linear_interval(-c.mu_n * a[:, 2] + a[:, 3], -c.mu_n * b[2] + b[3], lo, hi)
    if c.model == "P":
        return lo, hi
    mu2 = c.mu_t**2
    at, az, bt, bz = a[:, :2], a[:, 2], b[:2], b[2]
    A = bt @ bt - mu2 * bz**2
    B = 2.0 * (at @ bt - mu2 * az * bz)
    C = np.einsum("ij,ij->i", at, at) - mu2 * az**2
    tiny = 1e-12 * (bt @ bt + mu2 * bz**2)
    if A > tiny:
        disc = B**2 - 4 * A * C
        sq = np.sqrt(np.maximum(disc, 0.0))
        r1, r2 = (-B - sq) / (2 * A), (-B + sq) / (2 * A)
        lo, hi = np.maximum(lo, r1), np.minimum(hi, r2)
        hi = np.where(disc < 0, -np.inf, hi)
    elif A < -tiny:
        disc = np.maximum(B**2 - 4 * A * C, 0.0)
        sq = np.sqrt(disc)
        r_small, r_big = np.minimum((-B - sq) / (2 * A), (-B + sq) / (2 * A)), \
            np.maximum((-B - sq) / (2 * A), (-B + sq) / (2 * A))
        if bz < 0:      # pushing harder as t grows: the pushing nappe is the ray t >= r_big
            lo = np.maximum(lo, r_big)
        else:
            hi = np.minimum(hi, r_small)
    else:
        lo, hi = _linear_interval(-C, -B * np.ones(P), lo, hi)
    return lo, hi


def outer_points_grid(bounds, grid):
    """Every point of the outer grid (grid^(ndim-1), the reference enumeration).

    Parameters
    ----------
    bounds : (ndim, 2) array, ``lambda_bounds``
    grid : int, points per axis

    Returns
    -------
    (P, ndim - 1) array
    """
    n = len(bounds)
    if n == 1:
        return np.zeros((1, 0))
    axes = [np.linspace(lo, hi, grid) for lo, hi in bounds[:-1]]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, n - 1)


def outer_points_nested(grasp, bounds, grid, budget, tail=TAIL_OUTER):
    """The outer grid points that the nested intervals reach, in the grid's order.

    A level whose prefixes would give at most ``tail`` outer points (and no more than ``budget``) on the full
    grid of the levels left is expanded on that grid without LPs: the exact innermost interval of an outer
    point costs far less than an LP, so a small tail is cheaper to test than to bound (the same points are
    kept in the end: a prefix an LP would drop has no applicable completion).

    Parameters
    ----------
    grasp : Grasp
    bounds : (ndim, 2) array, ``lambda_bounds``
    grid : int, points per axis
    budget : int, the most admissible prefixes a level may hold
    tail : int, the most outer points a level may leave to the grid (0: an LP at every inner level)

    Returns
    -------
    (P, ndim - 1) array

    Raises
    ------
    BudgetError
        When a level holds more admissible prefixes than ``budget``.
    """
    last = len(bounds) - 2
    rows = None
    prefixes = np.zeros((1, 0))
    for j in range(last + 1):
        axis = np.linspace(bounds[j, 0], bounds[j, 1], grid)
        left = len(prefixes) * float(grid) ** (last + 1 - j)       # outer points if the grid takes over here
        if j == 0 or j == last or left <= min(tail, budget):      # the last level: the exact innermost interval
            lo, hi = np.full(len(prefixes), bounds[j, 0]), np.full(len(prefixes), bounds[j, 1])
        else:
            rows = pyramid_rows(grasp) if rows is None else rows
            lo, hi = conditional_bounds(*rows, prefixes)
        slack = KEEP_RTOL * max(bounds[j, 1] - bounds[j, 0], 1.0)
        inside = (axis[None, :] >= lo[:, None] - slack) & (axis[None, :] <= hi[:, None] + slack)   # (P, grid)
        parent, child = np.nonzero(inside)
        if len(parent) > budget:
            raise BudgetError(f"Rule 1: {len(parent)} admissible values of (lambda_1..lambda_{j + 1}) on a grid "
                              f"of {grid} points per axis, more than the budget of {budget}; lower planner.grid "
                              f"or raise planner.budget")
        prefixes = np.concatenate([prefixes[parent], axis[child][:, None]], axis=1)
    return prefixes


def applicable_grasp_forces(grasp, grid=41, budget=400_000, method="nested", tail=TAIL_OUTER):
    """Enumerate applicable grasp forces (Rule 1).

    The outer parameters (the paper's alpha, beta for ndim = 3) take the values of a grid of ``grid``
    points spanning their LP bounds, reached by ``method`` (``nested`` or ``grid``, see the module);
    for each outer point the innermost parameter (gamma) runs over ``grid`` points of its exact
    interval, the intersection over contacts of ``line_cone_interval`` (the paper's
    [gamma_S, gamma_E] = [gamma1_L, gamma1_U] ^ [gamma2_L, gamma2_U]).  Every candidate is checked
    against the exact truncated cones once more (round-off at the interval ends).  ``budget`` bounds
    the outer points examined (grid: grid^(ndim-1) up front; nested: the admissible prefixes of a level)
    and the candidates.

    Parameters
    ----------
    grasp : Grasp
    grid : int, points per axis
    budget : int
    method : str, "nested" or "grid"
    tail : int, with ``nested``: the most outer points a level leaves to the grid (``outer_points_nested``)

    Returns
    -------
    Lam : (C, ndim) array
        the candidates, in grid order
    info : dict
        "bounds" (ndim, 2), "grid", "outer" (outer points examined), "outer_nonempty", "method"
    """
    n = grasp.ndim
    if n == 0:
        return np.zeros((1, 0)), {"bounds": np.zeros((0, 2)), "grid": grid, "outer": 1, "outer_nonempty": 1,
                                  "method": method}
    if method not in ENUMERATIONS:
        raise ValueError(f"Rule 1 enumeration must be one of {ENUMERATIONS}, got {method!r}")
    if method == "grid" and float(grid) ** n > budget:
        raise BudgetError(f"Rule 1: enumerating applicable grasp forces on a grid of {grid} points per axis in "
                          f"ndim = {n} gives up to {grid}^{n} = {float(grid) ** n:.3g} candidates, more than the "
                          f"budget of {budget}; lower planner.grid (e.g. {int(budget ** (1.0 / n))}), raise "
                          f"planner.budget or use planner.rule1: nested")
    bounds = lambda_bounds(grasp)
    if method == "grid":
        outer = outer_points_grid(bounds, grid)
    else:
        outer = outer_points_nested(grasp, bounds, grid, budget, tail)
    lo, hi = innermost_intervals(grasp, outer, bounds[-1])
    keep = hi >= lo
    examined = len(outer)
    outer, lo, hi = outer[keep], lo[keep], hi[keep]
    if len(outer) * grid > budget:
        raise BudgetError(f"Rule 1: {len(outer)} admissible outer points x {grid} inner values = "
                          f"{len(outer) * grid} candidates, more than the budget of {budget}; lower planner.grid "
                          f"or raise planner.budget")
    s = np.linspace(0.0, 1.0, grid)
    inner = lo[:, None] + (hi - lo)[:, None] * s[None, :]                  # (P, grid)
    Lam = np.concatenate([np.repeat(outer, grid, axis=0), inner.reshape(-1, 1)], axis=1)
    scale = max(c.f_max for c in grasp.contacts)
    ok = applicable_mask(grasp, Lam, tol=1e-9 * scale)
    Lam = np.unique(Lam[ok], axis=0) if n == 1 else Lam[ok]
    return Lam, {"bounds": bounds, "grid": grid, "outer": examined, "outer_nonempty": int(keep.sum()),
                 "method": method}


def innermost_intervals(grasp, outer, bounds):
    """The exact interval of the innermost parameter at every outer point: the intersection over contacts of
    ``line_cone_interval`` and of its LP bounds (the paper's [gamma_S, gamma_E]).

    Parameters
    ----------
    grasp : Grasp
    outer : (P, ndim - 1) array, outer points
    bounds : (2,) array, the LP bounds of the innermost parameter

    Returns
    -------
    lo, hi : (P,) arrays, empty where lo > hi
    """
    lo, hi = np.full(len(outer), bounds[0]), np.full(len(outer), bounds[1])
    for c, sl in zip(grasp.contacts, grasp.slices):
        N_i = grasp.N[sl]
        l_i, h_i = line_cone_interval(c, outer @ N_i[:, :-1].T, N_i[:, -1])
        lo, hi = np.maximum(lo, l_i), np.minimum(hi, h_i)
    return lo, hi


def applicable_mask(grasp, Lam, tol=0.0):
    """True where f_h = N lambda lies in every truncated exact cone (Rule 1).

    Parameters
    ----------
    grasp : Grasp
    Lam : (C, ndim) array
    tol : float, how far (force units) a margin may fall below 0

    Returns
    -------
    (C,) bool array
    """
    F_h = np.asarray(Lam, float) @ grasp.N.T
    ok = np.ones(len(F_h), dtype=bool)
    for c, sl in zip(grasp.contacts, grasp.slices):
        for v in cone_margins(c.model, F_h[:, sl], c.mu_t, c.mu_n, c.f_max).values():
            ok &= v >= -tol
    return ok
