"""Every answer checked outside its solver: the check, not the solver's status, decides ``success``.

For contact forces F (K, m), one row per vertex of the task force area, the check recomputes from the
forces themselves (not from the solver's rows in lambda, nor from its status):

- equilibrium ``G f_k + w_k = 0`` per vertex;
- each contact force in its friction pyramid (the rows ``H f >= g`` of optimization.constraints with the
  pyramid the answer was computed for; LP and Hooke-Jeeves) or with its sides in the exact circular cone
  (``cone_margins``; SOCP answers): push, sides, torsion, force limit;
- each joint torque ``tau = D f_k`` within ``[tau_min, tau_max]`` (the torque rows, where they apply).

Each test is made in the scale of what it tests, never in the scale of an unrelated bound: a row
``h . f >= g`` holds when ``h . f - g >= -FEAS_RTOL * (|g| + sum|h| max|f|)``, the rounding error of that
row's own terms (a torque row in moment units against its own limit, a friction row in force units).
So a margin of -5 mN fails whatever the torque limits are (a tolerance built from ``max|b|`` over all
rows would grow with a torque limit of 1e13 mN*mm to 1e4 mN).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from kdh_kb.models.contact import cone_margins

FEAS_RTOL = 1e-9        # a row may miss by this much of the size of its own terms (rounding, solver tolerance)
CERT_RTOL = 1e-7        # dual residual and duality gap of an optimality certificate, relative to their terms
EQ_RTOL = 1e-9          # |G f + w| relative to |G| |f| + |w|, per wrench component


@dataclass
class AnswerCheck:
    """The outcome of ``check_forces``.

    ok : every vertex balanced and every force and torque within its constraints (to its own tolerance)
    reason : "" when ok, else the first failure in words (vertex, contact, constraint, amount, unit)
    equilibrium : largest |G f + w| relative to its own scale
    worst : dict with the most violated constraint (relative miss, vertex, contact, constraint, miss, kind)
    failures : number of (vertex, constraint) pairs that fail
    """

    ok: bool
    reason: str
    equilibrium: float
    worst: dict | None = None
    failures: int = 0
    details: dict = field(default_factory=dict)


def force_size(F):
    """The size of a vertex's forces, (K,): the scale of the rounding in every row that sums them."""
    return np.abs(F).max(axis=1, initial=0.0)


def row_check(R, size):
    """Relative misses of rows ``R >= 0`` whose own terms have size ``size`` (same shape); > 1 fails."""
    tol = FEAS_RTOL * size
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(R >= -tol, 0.0, np.where(tol > 0, -R / np.where(tol > 0, tol, 1.0), np.inf))


def cone_side_misses(grasp, F):
    """(vertex, contact, constraint, miss, relative miss) for every force outside its exact circular cone."""
    out = []
    for c, sl in zip(grasp.contacts, grasp.slices):
        if c.model == "P":
            continue
        f = F[:, sl]
        side = cone_margins(c.model, f, c.mu_t, c.mu_n, c.f_max)["side"]
        size = (c.mu_t * np.abs(f[:, 2]) + np.linalg.norm(f[:, :2], axis=1)) / np.sqrt(1 + c.mu_t ** 2)
        rel = row_check(side, size)
        out += [(int(k), c.name, "friction cone", float(side[k]), float(rel[k])) for k in np.flatnonzero(rel > 1)]
    return out


def row_misses(cs, F, rows):
    """(vertex, contact, constraint, miss, relative miss) for every failing row ``H_j f_k >= g_j`` in rows."""
    H, g = cs.H[rows], cs.g[rows]
    R = F @ H.T - g
    rel = row_check(R, force_size(F)[:, None] * np.abs(H).sum(axis=1) + np.abs(g))
    return [(int(k), cs.labels[rows[j]]["contact"], cs.labels[rows[j]]["constraint"], float(R[k, j]),
             float(rel[k, j])) for k, j in np.argwhere(rel > 1)]


def check_forces(grasp, W, F, cs, *, exact_cone=False, units=None):
    """Check contact forces F (K, m) against the external wrenches W (K, 6) outside any solver.

    Parameters
    ----------
    grasp : models.grasp.Grasp
    W : (K, 6) external wrenches;  F : (K, m) contact forces, one row per vertex
    cs : the ConstraintSystem of the answer (its pyramid and its torque rows: ``H f >= g`` per vertex)
    exact_cone : the friction sides are the exact circular cones (SOCP answers), not cs's pyramid sides
    units : the task's units (force, moment) for the words

    Returns
    -------
    AnswerCheck
    """
    W, F = np.atleast_2d(np.asarray(W, float)), np.atleast_2d(np.asarray(F, float))
    u = dict(units or {})
    u.setdefault("force", u.get("friction", "force units"))      # optimize's message units name them so
    u.setdefault("moment", u.get("torque", "moment units"))
    R_eq = F @ grasp.G.T + W
    eq_size = force_size(F)[:, None] * np.abs(grasp.G).sum(axis=1) + np.abs(W)
    with np.errstate(divide="ignore", invalid="ignore"):
        eq_rel = np.where(np.abs(R_eq) <= EQ_RTOL * eq_size, 0.0, np.abs(R_eq) / np.maximum(eq_size, 1e-300))
    rows = np.arange(cs.rows)
    if exact_cone:
        rows = np.array([j for j, lab in enumerate(cs.labels) if not lab["constraint"].startswith("friction ")], int)
    misses = row_misses(cs, F, rows) + (cone_side_misses(grasp, F) if exact_cone else [])
    equilibrium = float(eq_rel.max(initial=0.0))
    if equilibrium > 0:
        k, j = np.unravel_index(int(np.argmax(eq_rel)), eq_rel.shape)
        comp = ("fx", "fy", "fz", "mx", "my", "mz")[j]
        unit = u.get("force", "force units") if j < 3 else u.get("moment", "moment units")
        return AnswerCheck(False, f"the contact forces do not balance vertex {k}: (G f + w_ext).{comp} = "
                                  f"{R_eq[k, j]:.4g} {unit}", equilibrium, failures=int((eq_rel > 0).sum()) + len(misses))
    if misses:
        k, name, what, miss, rel = max(misses, key=lambda e: e[4])
        unit = u.get("moment", "moment units") if what.startswith("joint") else u.get("force", "force units")
        worst = {"vertex": k, "contact": name, "constraint": what, "miss": miss, "relative": rel}
        return AnswerCheck(False, f"{len(misses)} constraint(s) broken; the worst: vertex {k}, contact {name}: "
                                  f"{what} misses by {-miss:.4g} {unit}", equilibrium, worst, len(misses))
    return AnswerCheck(True, "", equilibrium)


def recomputed_margin(cs, F, s):
    """The margin min_{k,j} (H_j f_k - g_j) / s_j recomputed from the forces (rows of scale 0 left out).

    F : (K, m);  s : (r,) or (K, r) row scales.  Returns (value, per-vertex values (K,))."""
    R = np.atleast_2d(F) @ cs.H.T - cs.g
    s = np.broadcast_to(s, R.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.where(s > 0, R / np.where(s > 0, s, 1.0), np.inf)
    per_vertex = d.min(axis=1, initial=np.inf)
    return float(per_vertex.min(initial=np.inf)), per_vertex


def lp_certificate(M, lo, c, x, y):
    """Is x a proven optimum of the LP ``min c^T x s.t. M x >= lo``?  From the back-end's row duals y.

    Weak duality: any y >= 0 with ``M^T y = c`` bounds every feasible objective from below by ``lo^T y``.
    Certified when the duals have the right sign, their residual ``|M^T y - c|`` is rounding noise
    (relative to ``|M|^T y + |c|``) and the duality gap ``c^T x - lo^T y`` is within the rows' own
    rounding (``y . (|M| |x| + |lo|)``).

    Returns
    -------
    (certified (bool), duality gap, relative dual residual)
    """
    if y is None or not len(y) or not np.all(np.isfinite(x)):
        return False, np.inf, np.inf
    M, lo, c, x, y = (np.asarray(v, float) for v in (M, lo, c, x, y))
    best = (False, np.inf, np.inf)
    for yy in (y, -y):                    # the back-end's sign convention
        if yy.min(initial=0.0) < -1e-9 * np.abs(yy).max(initial=0.0):
            continue
        yy = np.clip(yy, 0.0, None)
        scale = np.abs(M).T @ yy + np.abs(c)
        dual_res = float((np.abs(M.T @ yy - c) / np.maximum(scale, 1e-300)).max(initial=0.0))
        gap = float(c @ x - lo @ yy)
        size = float(yy @ (np.abs(M) @ np.abs(x) + np.abs(lo)))
        ok = dual_res <= CERT_RTOL and abs(gap) <= CERT_RTOL * max(size, 1e-300)
        if ok or dual_res < best[2]:
            best = (bool(ok), gap, dual_res)
        if ok:
            break
    return best
