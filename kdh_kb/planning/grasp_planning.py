"""Numeric helpers of the rule-based grasp force planner (section 5 of the paper); no CLIPS here.

The rules in ``rules/*.clp`` decide *what* to compute and in which order; this module computes it,
vectorised over candidates and force-area vertices.  Symbols follow the paper:

- ``f = f_p + f_h``: contact force = manipulation force ``f_p = -G* w_ext`` + grasp force ``f_h = N lambda``;
- Psi (stability, 5.): for each contact the distance of ``f_i`` to the side surface and to the bottom
  face (``|f_z| = f_max``) of its truncated exact friction cone, 0 outside; Psi(f) = min over contacts;
- Omega (security, 5.): ``Omega(f_h) = Omega_max - sum_i |f_h,i|`` with
  ``Omega_max = sum_i sqrt((mu_i f_max,i)^2 + f_max,i^2)`` (the maximal length);
- Rule 1 (applicable grasp forces): ``f_h`` itself lies in every truncated cone.

Arrays live here; the rule engine refers to them by integer ids (:class:`PlanningProblem.searches`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linprog

from kdh_kb.errors import BudgetError, InfeasibleError, KdhError
from kdh_kb.math.centroid import hull_centroid
from kdh_kb.models.contact import cone_margins, friction_constraints

DEFAULTS = {"eps0": 0.01, "omega0": 0.0, "grid": 41, "budget": 400_000, "refine": 0,
            "interval_when_unstable": True, "max_bisection_steps": 200,
            "security_success": "printed", "psi_max": "min-over-vertices", "range_force": "mean"}
READINGS = {"security_success": ("printed", "positive"), "psi_max": ("min-over-vertices", "grasp-force-alone"),
            "range_force": ("mean", "hull-centroid"), "interval_when_unstable": (True, False)}
CONSTRAINT_NAMES = {"side": "side surface of the friction cone (|f_t| <= mu_t |f_z|)",
                    "limit": "bottom face of the truncated cone (|f_z| <= f_max)",
                    "push": "push (f_z <= 0)",
                    "torsion": "torsion (|m_r| <= mu_n |f_z|)"}
CHUNK = 16384   # candidates per block when the Psi matrix is built (bounds temporary memory)


# ------------------------------------------------------------------------------------------------
# Criteria
def contact_psi(grasp, F):
    """Psi_i of every contact: distance to the truncated exact cone's side and bottom, 0 outside.

    Parameters
    ----------
    grasp : Grasp
    F : array (..., m) stacked contact forces (contact frames, pushing f_z < 0)

    Returns
    -------
    psi : array (..., n_contacts)
    binding : array (..., n_contacts) of int, index into ``constraint_keys(c)`` of the smallest margin
    """
    F = np.asarray(F, float)
    psi, binding = [], []
    for c, sl in zip(grasp.contacts, grasp.slices):
        M = margins_of(c, F[..., sl])
        stack = np.stack(list(M.values()), axis=-1)
        k = np.argmin(stack, axis=-1)
        low = np.take_along_axis(stack, k[..., None], axis=-1)[..., 0]
        psi.append(np.where(low >= 0.0, low, 0.0))
        binding.append(k)
    return np.stack(psi, axis=-1), np.stack(binding, axis=-1)


def margins_of(c, f):
    """The margins that make up Psi for one contact, in a fixed order (see ``constraint_keys``).

    ``side`` is the Euclidean distance to the cone surface; for P (no tangential force) the side is the
    push plane f_z = 0; for SF the torsion margin ``(mu_n |f_z| - |m_r|)/sqrt(1 + mu_n^2)`` is added
    (a distance in the (f_z, m_r) plane, mixing force and moment units: documented in docs/planner.md).
    """
    M = cone_margins(c.model, f, c.mu_t, c.mu_n, c.f_max)
    out = {"side": M["push"] if c.model == "P" else M["side"], "limit": M["limit"], "push": M["push"]}
    if c.model == "SF":
        out["torsion"] = M["torsion"] / np.sqrt(1.0 + c.mu_n**2)
    return out


def constraint_keys(c):
    return ["side", "limit", "push"] + (["torsion"] if c.model == "SF" else [])


def min_margin(c, f):
    """min of ``margins_of(c, f)`` written out (the hot loop of the Psi matrix); array (...)."""
    if c.model == "P":
        push = -f[..., 0]
        return np.minimum(push, c.f_max - np.abs(f[..., 0]))
    push = -f[..., 2]
    side = (c.mu_t * push - np.hypot(f[..., 0], f[..., 1])) / np.sqrt(1.0 + c.mu_t**2)
    low = np.minimum(np.minimum(side, c.f_max - np.abs(f[..., 2])), push)
    if c.model == "SF":
        low = np.minimum(low, (c.mu_n * push - np.abs(f[..., 3])) / np.sqrt(1.0 + c.mu_n**2))
    return low


def signed_margin(grasp, F):
    """min over contacts and constraints of the unclipped margins: > 0 inside, < 0 outside; array (...)."""
    F = np.asarray(F, float)
    low = None
    for c, sl in zip(grasp.contacts, grasp.slices):
        m = min_margin(c, F[..., sl])
        low = m if low is None else np.minimum(low, m)
    return low


def psi(grasp, F):
    """Psi(f) = min over contacts of Psi_i(f_i) = max(signed margin, 0); array (...)."""
    return np.maximum(signed_margin(grasp, F), 0.0)


def omega_max(grasp):
    """Omega_max = sum_i sqrt((mu_i f_max,i)^2 + f_max,i^2), the maximal length of the grasp forces."""
    return float(sum(np.hypot(c.mu_t * c.f_max, c.f_max) for c in grasp.contacts))


def omega(grasp, F_h):
    """Omega(f_h) = Omega_max - sum_i |f_h,i| (force part; an SF torsion is not a length); array (...)."""
    F_h = np.asarray(F_h, float)
    total = 0.0
    for c, sl in zip(grasp.contacts, grasp.slices):
        part = F_h[..., sl][..., :3] if c.model != "P" else F_h[..., sl]
        total = total + np.linalg.norm(part, axis=-1)
    return omega_max(grasp) - total


def check_truncated(grasp):
    """The planner's criteria need a finite f_max at every contact (the cone is truncated there)."""
    for c in grasp.contacts:
        if not np.isfinite(c.f_max):
            raise KdhError(f"contact {c.name}: the rule-based planner needs a finite f_max (the truncated cone "
                           f"of Psi and Omega_max); give contacts[..].f_max for {c.name}")


def check_settings(settings):
    """The numeric settings the rules compare against must be finite (a NaN compares true in CLIPS)."""
    for key in ("eps0", "omega0"):
        v = settings[key]
        if not (isinstance(v, (int, float)) and np.isfinite(v)) or (key == "eps0" and v <= 0):
            raise KdhError(f"planner.{key} must be a finite number{' > 0' if key == 'eps0' else ''}, got {v!r}")
    for key, values in READINGS.items():
        if settings[key] not in values:
            raise KdhError(f"planner.{key} must be one of {', '.join(map(str, values))}, got {settings[key]!r}")
    for key, lo, hi in (("grid", 2, 10_000), ("budget", 1, None), ("max_bisection_steps", 1, 10_000),
                        ("refine", 0, 30)):
        v = settings[key]
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo or (hi is not None and v > hi):
            raise KdhError(f"planner.{key} must be an integer in [{lo}, {hi if hi is not None else 'inf'}], got {v!r}")


# ------------------------------------------------------------------------------------------------
# Rule 1: applicable grasp forces
def lambda_bounds(grasp):
    """[lo, hi] of every lambda_j over the applicable set, from 2 ndim LPs on the circumscribed pyramid.

    The circumscribed pyramid (mu' = mu) contains the exact cone, so these are valid outer bounds of
    {lambda : N_i lambda in cone_i for all i}.  Returns an array (ndim, 2).
    """
    rows, rhs = [], []
    for c, sl in zip(grasp.contacts, grasp.slices):
        F_i, c_i = friction_constraints(c.model, c.mu_t, c.mu_n, c.f_max, "circumscribed")
        rows.append(F_i @ grasp.N[sl])
        rhs.append(c_i)
    A, b = np.vstack(rows), np.concatenate(rhs)
    out = np.zeros((grasp.ndim, 2))
    for j in range(grasp.ndim):
        for s, col in ((1.0, 0), (-1.0, 1)):
            cost = np.zeros(grasp.ndim)
            cost[j] = s
            res = linprog(cost, A_ub=-A, b_ub=-b, bounds=(None, None), method="highs")
            if res.status != 0:
                raise InfeasibleError(f"Rule 1: the applicable grasp forces are {res.message.lower()} "
                                      f"along lambda_{j + 1}")
            out[j, col] = res.x[j] + 0.0     # no "-0" in reports
    return out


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

    Parameters
    ----------
    c : Contact
    a : array (P, cmod) points of the lines; b : array (cmod,) their common direction

    The side |f_t| <= mu (-f_z) is the quadratic q(t) = A t^2 + B t + C <= 0 restricted to the push
    half-space, where it is convex, so the result is one interval.
    """
    a = np.atleast_2d(np.asarray(a, float))
    P = a.shape[0]
    lo, hi = np.full(P, -np.inf), np.full(P, np.inf)
    z = 0 if c.model == "P" else 2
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


def applicable_grasp_forces(grasp, grid=41, budget=400_000):
    """Enumerate applicable grasp forces (Rule 1) by nested intervals; returns (Lambda (C, ndim), info).

    The outer parameters (the paper's alpha, beta for ndim = 3) run over a grid of ``grid`` points
    spanning their LP bounds; for each outer point the innermost parameter (gamma) runs over ``grid``
    points of its exact interval, the intersection over contacts of ``line_cone_interval`` (the paper's
    [gamma_S, gamma_E] = [gamma1_L, gamma1_U] ^ [gamma2_L, gamma2_U]).  Every candidate is checked
    against the exact truncated cones once more (round-off at the interval ends).
    """
    n = grasp.ndim
    if n == 0:
        return np.zeros((1, 0)), {"bounds": np.zeros((0, 2)), "grid": grid, "outer": 1, "outer_nonempty": 1}
    size = float(grid) ** n
    if size > budget:
        raise BudgetError(f"Rule 1: enumerating applicable grasp forces on a grid of {grid} points per axis in "
                          f"ndim = {n} gives up to {grid}^{n} = {size:.3g} candidates, more than the budget of "
                          f"{budget}; lower planner.grid (e.g. {int(budget ** (1.0 / n))}) or raise planner.budget")
    bounds = lambda_bounds(grasp)
    axes = [np.linspace(lo, hi, grid) for lo, hi in bounds[:-1]]
    outer = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, n - 1) if n > 1 else np.zeros((1, 0))
    lo, hi = np.full(len(outer), bounds[-1, 0]), np.full(len(outer), bounds[-1, 1])
    for c, sl in zip(grasp.contacts, grasp.slices):
        N_i = grasp.N[sl]
        l_i, h_i = line_cone_interval(c, outer @ N_i[:, :-1].T, N_i[:, -1])
        lo, hi = np.maximum(lo, l_i), np.minimum(hi, h_i)
    keep = hi >= lo
    outer, lo, hi = outer[keep], lo[keep], hi[keep]
    s = np.linspace(0.0, 1.0, grid)
    inner = lo[:, None] + (hi - lo)[:, None] * s[None, :]                  # (P, grid)
    Lam = np.concatenate([np.repeat(outer, grid, axis=0), inner.reshape(-1, 1)], axis=1)
    scale = max(c.f_max for c in grasp.contacts)
    ok = applicable_mask(grasp, Lam, tol=1e-9 * scale)
    Lam = np.unique(Lam[ok], axis=0) if n == 1 else Lam[ok]
    return Lam, {"bounds": bounds, "grid": grid, "outer": int(keep.size), "outer_nonempty": int(keep.sum())}


def applicable_mask(grasp, Lam, tol=0.0):
    """True where f_h = N lambda lies in every truncated exact cone (Rule 1), array (C,)."""
    F_h = np.asarray(Lam, float) @ grasp.N.T
    ok = np.ones(len(F_h), dtype=bool)
    for c, sl in zip(grasp.contacts, grasp.slices):
        for v in cone_margins(c.model, F_h[:, sl], c.mu_t, c.mu_n, c.f_max).values():
            ok &= v >= -tol
    return ok


# ------------------------------------------------------------------------------------------------
def distinct_vertices(W):
    """Distinct rows of W in order of first appearance: (W_d (V, 6), weights (V,), index (K,) into W_d)."""
    W = np.asarray(W, float)
    _, first, inverse, counts = np.unique(np.round(W, 9), axis=0, return_index=True, return_inverse=True,
                                          return_counts=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return W[first[order]], counts[order].astype(float), rank[inverse.ravel()]


@dataclass
class Search:
    """One search over the manipulation force area (Rules 2 and 3): per-vertex answers and their mean."""

    id: int
    kind: str                      # "stability" (with minimum security) or "security" (with minimum stability)
    threshold: float               # omega0 or psi0
    lam_k: np.ndarray              # (V, ndim) per-vertex compensating grasp force parameters (nan: none)
    found: np.ndarray              # (V,) bool
    value_k: np.ndarray            # (V,) the criterion each per-vertex answer reached (Psi or Omega)
    lam: np.ndarray = None         # (ndim,) mean of the per-vertex answers (f_h,best = N lam)
    psi_k: np.ndarray = None       # (V,) Psi(f_p^k + f_h,best)
    success: bool = False
    needed: float = 0.0            # the bound the rules held psi against (0 or psi0)
    psi: float = 0.0               # min_k psi_k
    omega: float = 0.0             # Omega(f_h,best)
    worst: dict = field(default_factory=dict)


class PlanningProblem:
    """Everything numeric one plan needs: f_p per distinct vertex, candidates, the Psi matrix, searches.

    Parameters
    ----------
    grasp : Grasp
    W : array (K, 6) external wrenches of the task force area (object frame)
    settings : dict, keys of ``DEFAULTS`` (the task's ``planner`` section)
    """

    def __init__(self, grasp, W, settings=None):
        self.grasp = grasp
        self.settings = DEFAULTS | dict(settings or {})
        check_settings(self.settings)
        check_truncated(grasp)
        self.W = np.atleast_2d(np.asarray(W, float))
        if self.W.shape[1] != 6:
            raise KdhError(f"the force area needs 6-vectors (fx..mz), got shape {self.W.shape}")
        self.searches = {}
        self.details = {}              # failure details of the checks (equilibrium, joint torques), by rule
        self.Lam = None

    # mapping forward ------------------------------------------------------------------------------
    def map_forward(self):
        """f_p^k = G* (-w_ext^k) for the distinct vertices; returns their number V."""
        self.W_d, self.weights, self.index = distinct_vertices(self.W)
        self.F_p = self.grasp.manipulation_force(self.W_d)                 # (V, m)
        return len(self.W_d)

    # Rule 1 ---------------------------------------------------------------------------------------
    def enumerate_applicable(self):
        """Candidates Lambda (C, ndim), Omega (C,) and the Psi matrix (C, V); returns C."""
        s = self.settings
        self.Lam, self.enum_info = applicable_grasp_forces(self.grasp, int(s["grid"]), int(s["budget"]))
        C = len(self.Lam)
        self.Omega = omega(self.grasp, self.Lam @ self.grasp.N.T)
        self.Psi = np.empty((C, len(self.W_d)))
        for a in range(0, C, CHUNK):
            F_h = self.Lam[a:a + CHUNK] @ self.grasp.N.T                   # (c, m)
            self.Psi[a:a + CHUNK] = psi(self.grasp, F_h[:, None, :] + self.F_p[None, :, :])
        return C

    # Rules 2 + 3 ------------------------------------------------------------------------------------
    def single_search(self, kind, threshold):
        """Rule 2 for every vertex at once: the per-vertex stability or security search.

        stability (minimum security omega0): argmax_c Psi[c, k] over {Omega > omega0, Psi > 0};
        security (minimum stability psi0):  argmax_c Omega[c] over {Psi[c, k] > psi0, Omega > 0}.
        Returns the new search id.
        """
        if kind == "stability":
            mask = (self.Omega > threshold)[:, None] & (self.Psi > 0.0)
            score = np.where(mask, self.Psi, -np.inf)
        elif kind == "security":
            mask = (self.Psi > threshold) & (self.Omega > 0.0)[:, None]
            score = np.where(mask, self.Omega[:, None], -np.inf)
        else:
            raise KdhError(f"unknown search kind {kind!r}")
        best = np.argmax(score, axis=0)                                    # (V,)
        V = np.arange(score.shape[1])
        found = np.isfinite(score[best, V])
        lam_k = np.where(found[:, None], self.Lam[best], np.nan)
        value_k = np.where(found, score[best, V], np.nan)
        if int(self.settings["refine"]) > 0 and found.any():
            lam_k, value_k = self._refine(kind, threshold, lam_k, value_k, found)
        sid = len(self.searches) + 1
        self.searches[sid] = Search(sid, kind, float(threshold), lam_k, found, value_k)
        return sid

    def _refine(self, kind, threshold, lam_k, value_k, found):
        """Local pattern refinement of each per-vertex answer (``refine`` halvings of the grid step)."""
        g = self.grasp
        h = (self.enum_info["bounds"][:, 1] - self.enum_info["bounds"][:, 0]) / (int(self.settings["grid"]) - 1)
        offs = np.stack(np.meshgrid(*[[-1.0, 0.0, 1.0]] * g.ndim, indexing="ij"), -1).reshape(-1, g.ndim)
        scale = max(c.f_max for c in g.contacts)
        for _ in range(int(self.settings["refine"])):
            h = h / 2.0
            for k in np.flatnonzero(found):
                cand = lam_k[k] + offs * h
                cand = cand[applicable_mask(g, cand, tol=1e-9 * scale)]
                F_h = cand @ g.N.T
                P, O = psi(g, F_h + self.F_p[k]), omega(g, F_h)
                if kind == "stability":
                    sc = np.where((O > threshold) & (P > 0), P, -np.inf)
                else:
                    sc = np.where((P > threshold) & (O > 0), O, -np.inf)
                j = int(np.argmax(sc))
                if sc[j] > value_k[k]:
                    lam_k[k], value_k[k] = cand[j], sc[j]
        return lam_k, value_k

    def range_force(self, sid, how="mean"):
        """Rule 3: f_h,best = N lam from the per-vertex answers, and how it does at every vertex.

        ``how``: ``"mean"``, the mean of the per-vertex answers weighted by multiplicity (the mean over all
        K vertices as printed), or ``"hull-centroid"``, the centre of gravity of their convex hull (the
        grasp force area HA).  Fills the search's lam, psi_k, psi = min_k Psi(f_p^k + f_h,best), omega and
        ``worst`` (vertex, contact, constraint, margins).  The success test is the rules' (RANGE).
        Returns False when Rule 2 found no answer at some vertex (no range force is formed), else True.
        """
        s = self.searches[sid]
        g = self.grasp
        if not s.found.all():
            k = int(np.flatnonzero(~s.found)[0])
            s.worst = self._describe_vertex(k, None)
            s.worst["reason"] = "no single compensating grasp force"
            return False
        s.lam = RANGE_FORCES[how](s.lam_k, self.weights)
        f_h = g.N @ s.lam
        s.psi_k = psi(g, self.F_p + f_h)
        s.omega = float(omega(g, f_h))
        s.psi = float(s.psi_k.min())
        s.worst = self._describe_vertex(int(np.argmin(s.psi_k)), s.lam)
        return True

    def psi_of_grasp_force(self, sid):
        """Psi(f_h,best) of the search's range force by itself (no manipulation force added)."""
        return float(psi(self.grasp, self.grasp.N @ self.searches[sid].lam))

    def _describe_vertex(self, k, lam):
        """Vertex k, its wrench, and (for lam given) the weakest contact and its binding constraint."""
        g = self.grasp
        K_all = np.flatnonzero(self.index == k)
        out = {"vertex": int(K_all[0]), "vertices": K_all.tolist(), "distinct": int(k),
               "wrench": self.W_d[k].copy()}
        if lam is None:
            # the applicable candidate that comes closest at this vertex (largest signed margin), and
            # the constraint it breaks or touches
            c_best = int(np.argmax(signed_margin(g, self.F_p[k] + self.Lam @ g.N.T)))
            lam = self.Lam[c_best]
            out["best_single_psi"] = float(self.Psi[c_best, k])
        f = self.F_p[k] + g.N @ lam
        # the contact and constraint with the smallest signed margin: broken (< 0) or binding (>= 0)
        lows = [min(margins_of(c, f[sl]).items(), key=lambda kv: float(kv[1]))
                for c, sl in zip(g.contacts, g.slices)]
        i = int(np.argmin([float(v) for _, v in lows]))
        c, (key, margin) = g.contacts[i], lows[i]
        out.update({"contact": c.name, "contact_index": i, "constraint": key,
                    "constraint_text": CONSTRAINT_NAMES[key], "margin": float(margin),
                    "psi_contact": max(float(margin), 0.0), "force": f[g.slices[i]].copy()})
        return out

    def best_single_stability(self):
        """min_k max_c Psi[c, k]: no common grasp force can be more stable than this (interval bound)."""
        return float(self.Psi.max(axis=0).min()) if len(self.Psi) else 0.0

    # mapping backward -------------------------------------------------------------------------------
    def map_backward(self, sid):
        """lambda_opt = N* f_h,opt, F (K, m) for every vertex of W (in its order) and tau (K, n_joints)."""
        s = self.searches[sid]
        f_h = self.grasp.N @ s.lam
        lam = self.grasp.N_pinv @ f_h
        F = self.grasp.manipulation_force(self.W) + f_h
        return lam, f_h, F, self.grasp.joint_torques(F)


RANGE_FORCES = {   # the range force of Rule 3 from the per-vertex answers (V, ndim) and their multiplicities
    "mean": lambda lam_k, weights: (weights @ lam_k) / weights.sum(),
    "hull-centroid": lambda lam_k, weights: hull_centroid(lam_k),
}


def describe_wrench(w):
    return "(" + ", ".join(f"{k}={v:g}" for k, v in zip(("fx", "fy", "fz", "mx", "my", "mz"), w)) + ")"
