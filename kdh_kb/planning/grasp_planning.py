"""Numeric helpers of the rule-based grasp force planner (section 5 of the paper); no CLIPS here.  The
criteria (Psi, Omega, margins) are in ``planning.criteria`` and importable from here.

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

from kdh_kb.errors import KdhError
from kdh_kb.math.centroid import hull_centroid
from kdh_kb.math.hull import extreme_groups
from kdh_kb.planning.criteria import (  # noqa: F401
    check_truncated,
    constraint_keys,
    contact_psi,
    first_within,
    margins_of,
    min_margin,
    omega,
    omega_max,
    psi,
    search_score,
    signed_margin,
)
from kdh_kb.planning.rule1 import (  # noqa: F401
    RULE1_METHODS,
    applicable_grasp_forces,
    applicable_mask,
    lambda_bounds,
    line_cone_interval,
)
from kdh_kb.planning.rule1_exact import FOUND_RTOL, solve_vertices

DEFAULTS = {"eps0": 0.01, "omega0": 0.0, "grid": 41, "budget": 400_000, "refine": 0,
            "interval_when_unstable": True, "max_bisection_steps": 200,
            "security_success": "printed", "psi_max": "min-over-vertices", "range_force": "mean",
            "rule1": "nested"}
READINGS = {"security_success": ("printed", "positive"), "psi_max": ("min-over-vertices", "grasp-force-alone"),
            "range_force": ("mean", "hull-centroid"), "interval_when_unstable": (True, False)}
CONSTRAINT_NAMES = {"side": "side surface of the friction cone (|f_t| <= mu_t |f_z|)",
                    "limit": "bottom face of the truncated cone (|f_z| <= f_max)",
                    "push": "push (f_z <= 0)",
                    "torsion": "torsion (|m_r| <= mu_n |f_z|)"}
MEMORY_CAP = 256 * 2**20   # bytes the Psi matrix and its temporaries may take (planner.memory_mb overrides)
TEMPORARIES = 4            # (c, V, m) float arrays alive at once while a block of Psi is computed
TIE_RTOL = 1e-9            # scores this close (of f_max for Psi, of Omega_max for Omega) are equally good


# ------------------------------------------------------------------------------------------------
def check_settings(settings):
    """The numeric settings the rules compare against must be finite (a NaN compares true in CLIPS).

    Parameters
    ----------
    settings : dict, the planner settings (keys of ``DEFAULTS``)

    Raises
    ------
    KdhError
        Naming the key, what it must be and the value given.
    """
    for key in ("eps0", "omega0"):
        v = settings[key]
        if not (isinstance(v, (int, float)) and np.isfinite(v)) or (key == "eps0" and v <= 0):
            raise KdhError(f"planner.{key} must be a finite number{' > 0' if key == 'eps0' else ''}, got {v!r}")
    for key, values in READINGS.items() | {("rule1", RULE1_METHODS)}:
        if settings[key] not in values:
            raise KdhError(f"planner.{key} must be one of {', '.join(map(str, values))}, got {settings[key]!r}")
    for key, lo, hi in (("grid", 2, 10_000), ("budget", 1, None), ("max_bisection_steps", 1, 10_000),
                        ("refine", 0, 30)):
        v = settings[key]
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo or (hi is not None and v > hi):
            raise KdhError(f"planner.{key} must be an integer in [{lo}, {hi if hi is not None else 'inf'}], got {v!r}")


# ------------------------------------------------------------------------------------------------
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
        """f_p^k = G* (-w_ext^k) for the distinct extreme points of the mapped force area.

        Psi is concave in f (a minimum of concave margins), so min_k Psi(f_p^k + f_h) over the whole area is
        taken at its extreme points: a vertex inside the mapped area (``index`` -1) can bind no constraint
        and takes no part in the searches.  Sets ``W_d`` (V, 6), ``F_p`` (V, m), ``weights`` (V,) and ``index`` (K,).

        Returns
        -------
        int
            V, the number of distinct extreme points
        """
        F_all = self.grasp.manipulation_force(self.W)
        keep, self.weights, self.index = extreme_groups(F_all)
        self.W_d, self.F_p = self.W[keep], F_all[keep]                      # (V, 6), (V, m)
        return len(keep)

    # Rule 1 ---------------------------------------------------------------------------------------
    def enumerate_applicable(self):
        """Candidates Lambda (C, ndim), Omega (C,) and the Psi matrix (C, V) (Rule 1).

        With ``rule1: exact`` none are enumerated, only the LP bounds are kept.  The Psi matrix is kept when it
        fits half of the memory cap (``planner.memory_mb``, default 256 MB) and computed again block by block for
        every search otherwise; blocks of candidates are sized so that the (block, V, m) temporaries fit the cap
        too, whatever the number of vertices.

        Returns
        -------
        int
            C, the number of candidates (``rule1: exact``: 1, the applicable set is never empty)
        """
        s = self.settings
        if s["rule1"] == "exact":        # nothing enumerated: every search is a convex program per vertex
            self.Lam, self.Psi = np.zeros((0, self.grasp.ndim)), None
            self.enum_info = {"bounds": lambda_bounds(self.grasp), "grid": int(s["grid"]), "outer": 0,
                              "outer_nonempty": 0, "method": "exact", "psi_matrix": "none"}
            return 1                     # the applicable set is convex and holds f_h = 0 (every cone's apex)
        self.Lam, self.enum_info = applicable_grasp_forces(self.grasp, int(s["grid"]), int(s["budget"]),
                                                           s["rule1"])
        C, V = len(self.Lam), len(self.W_d)
        cap = float(s.get("memory_mb", MEMORY_CAP / 2**20)) * 2**20
        self.block = max(1, int(cap / 2 // (TEMPORARIES * 8 * V * max(self.grasp.m, 1))))   # half: temporaries
        self.Omega = omega(self.grasp, self.Lam @ self.grasp.N.T)
        self.Psi = None
        if C * V * 8 <= cap / 2:
            kept = np.empty((C, V))
            for a, P in self.psi_blocks():
                kept[a:a + len(P)] = P
            self.Psi = kept
        self.enum_info["psi_matrix"] = "kept" if self.Psi is not None else "streamed"
        return C

    def psi_blocks(self):
        """Psi over all candidates, block by block, from the kept matrix or computed anew.

        Yields
        ------
        a : int
            the first candidate row of the block
        P : (c, V) array
            Psi of candidates ``a .. a + c`` at every distinct vertex
        """
        for a in range(0, len(self.Lam), self.block):
            yield a, self.psi_block(a)

    def psi_block(self, a):
        """Psi rows ``a .. a + block`` of the candidates at every distinct vertex: a view of the kept matrix (in
        blocks too: a search's (c, V) temporaries stay within the cap) or computed anew.

        Parameters
        ----------
        a : int, the first candidate row

        Returns
        -------
        (c, V) array
        """
        if self.Psi is not None:
            return self.Psi[a:a + self.block]
        F_h = self.Lam[a:a + self.block] @ self.grasp.N.T                               # (c, m)
        return psi(self.grasp, F_h[:, None, :] + self.F_p[None, :, :])

    def tie_tolerance(self, kind):
        """How close two scores of a search count as equal: ``TIE_RTOL`` of the largest Psi (max f_max) for
        the stability search, of Omega_max for the security search.

        Parameters
        ----------
        kind : str, "stability" or "security"

        Returns
        -------
        float, in force units
        """
        g = self.grasp
        return TIE_RTOL * (max(c.f_max for c in g.contacts) if kind == "stability" else omega_max(g))

    # Rules 2 + 3 ------------------------------------------------------------------------------------
    def single_search(self, kind, threshold):
        """Rule 2 for every vertex at once: the per-vertex stability or security search.

        stability (minimum security omega0): argmax_c Psi[c, k] over {Omega > omega0, Psi > 0};
        security (minimum stability psi0):  argmax_c Omega[c] over {Psi[c, k] > psi0, Omega > 0}.
        Of candidates whose scores are within ``tie_tolerance`` of the best, the first in grid order is
        taken, so that round-off cannot choose between equally good candidates (``first_best``).

        Parameters
        ----------
        kind : str, "stability" or "security"
        threshold : float, omega0 (stability) or psi0 (security), force units

        Returns
        -------
        int
            the new search's id (``searches[id]``)
        """
        if kind not in ("stability", "security"):
            raise KdhError(f"unknown search kind {kind!r}")
        if self.settings["rule1"] == "exact":
            sid = len(self.searches) + 1
            self.searches[sid] = Search(sid, kind, float(threshold), *self._exact_search(kind, threshold))
            return sid
        best, value_k = self.first_best(kind, threshold)
        found = best >= 0
        lam_k = np.where(found[:, None], self.Lam[best], np.nan)
        if int(self.settings["refine"]) > 0 and found.any():
            lam_k, value_k = self._refine(kind, threshold, lam_k, value_k, found)
        sid = len(self.searches) + 1
        self.searches[sid] = Search(sid, kind, float(threshold), lam_k, found, value_k)
        return sid

    def first_best(self, kind, threshold):
        """Per distinct vertex the first candidate (grid order) whose score is within ``tie_tolerance`` of the
        best score.

        One pass over the Psi blocks keeps, per block and vertex, the block's best score and its first
        candidate within the tolerance of it.  The answer lies in the first block whose best is within the
        tolerance of the overall best, and it is that block's kept candidate unless that one falls short of
        the overall best by more than the tolerance; only such blocks are computed again.

        Parameters
        ----------
        kind : str, "stability" or "security"
        threshold : float, omega0 or psi0 (force units)

        Returns
        -------
        best : (V,) int array
            the candidate row, -1 where no candidate qualifies
        value : (V,) array
            its score (Psi or Omega), nan where none qualifies
        """
        tol = self.tie_tolerance(kind)
        starts, tops, firsts, first_scores = [], [], [], []
        for a, P in self.psi_blocks():
            score = search_score(kind, threshold, P, self.Omega[a:a + len(P), None])
            m = score.max(axis=0)
            j = np.argmax(score >= m - tol, axis=0)                     # first within the tolerance of m
            starts.append(a)
            tops.append(m)
            firsts.append(a + j)
            first_scores.append(score[j, np.arange(score.shape[1])])
        tops, firsts, first_scores = np.array(tops), np.array(firsts), np.array(first_scores)    # (blocks, V)
        top = tops.max(axis=0)
        found = np.isfinite(top)
        V = len(top)
        block = np.argmax(tops >= top - tol, axis=0)                    # the first block holding an answer
        best, value = firsts[block, np.arange(V)], first_scores[block, np.arange(V)]
        again = found & (value < top - tol)
        for b in np.unique(block[again]):
            a = starts[b]
            P = self.psi_block(a)
            score = search_score(kind, threshold, P, self.Omega[a:a + len(P), None])
            ks = np.flatnonzero(again & (block == b))
            j = np.argmax(score[:, ks] >= (top[ks] - tol)[None, :], axis=0)
            best[ks], value[ks] = a + j, score[j, ks]
        return np.where(found, best, -1), np.where(found, value, np.nan)

    def _exact_search(self, kind, threshold):
        """Rule 2 at every vertex by its convex program (``rule1_exact``), judged by Psi and Omega recomputed
        from the forces: (lam_k (V, ndim), found (V,), value_k (V,)).  A program's closure may put an
        answer on its bound, so the bound is met to ``FOUND_RTOL`` of f_max."""
        g = self.grasp
        V = len(self.F_p)
        lam_k, value_k = np.full((V, g.ndim), np.nan), np.full(V, np.nan)
        tol = FOUND_RTOL * max(c.f_max for c in g.contacts)
        bound = omega_max(g) - threshold if kind == "stability" else threshold
        for k, lam in enumerate(solve_vertices(g, self.F_p, kind, bound)):
            if lam is None or not applicable_mask(g, lam[None], tol=tol)[0]:
                continue
            f_h = g.N @ lam
            P, O = float(psi(g, self.F_p[k] + f_h)), float(omega(g, f_h))
            if kind == "stability" and P > 0.0 and O >= threshold - tol:
                lam_k[k], value_k[k] = lam, P
            elif kind == "security" and P >= threshold - tol and O > 0.0:
                lam_k[k], value_k[k] = lam, O
        return lam_k, np.isfinite(value_k), value_k

    def closest_at(self, k):
        """The applicable lambda with the largest signed margin at distinct vertex k: the first candidate within
        the tie tolerance of the best (grid) or the exact optimum (``rule1: exact``).

        Parameters
        ----------
        k : int, the distinct vertex

        Returns
        -------
        (ndim,) array
        """
        g = self.grasp
        if self.settings["rule1"] == "exact":      # never infeasible: lambda = 0 meets every row (t is free)
            return solve_vertices(g, self.F_p[k], "closest")[0]
        margin = signed_margin(g, self.F_p[k] + self.Lam @ g.N.T)
        return self.Lam[first_within(margin, self.tie_tolerance("stability"))]

    def _refine(self, kind, threshold, lam_k, value_k, found):
        """Local pattern refinement of each per-vertex answer (``refine`` halvings of the grid step)."""
        g = self.grasp
        h = (self.enum_info["bounds"][:, 1] - self.enum_info["bounds"][:, 0]) / (int(self.settings["grid"]) - 1)
        offs = np.stack(np.meshgrid(*[[-1.0, 0.0, 1.0]] * g.ndim, indexing="ij"), -1).reshape(-1, g.ndim)
        scale, tie = max(c.f_max for c in g.contacts), self.tie_tolerance(kind)
        for _ in range(int(self.settings["refine"])):
            h = h / 2.0
            for k in np.flatnonzero(found):
                cand = lam_k[k] + offs * h
                cand = cand[applicable_mask(g, cand, tol=1e-9 * scale)]
                F_h = cand @ g.N.T
                sc = search_score(kind, threshold, psi(g, F_h + self.F_p[k]), omega(g, F_h))
                j = first_within(sc, tie)
                if sc[j] > value_k[k] + tie:          # a move only for a real gain, not for round-off
                    lam_k[k], value_k[k] = cand[j], sc[j]
        return lam_k, value_k

    def range_force(self, sid, how="mean"):
        """Rule 3: f_h,best = N lam from the per-vertex answers, and how it does at every vertex.

        ``how``: ``"mean"``, the mean of the per-vertex answers weighted by multiplicity (the mean over all
        K vertices as printed), or ``"hull-centroid"``, the centre of gravity of their convex hull (the
        grasp force area HA).  Fills the search's lam, psi_k, psi = min_k Psi(f_p^k + f_h,best), omega and
        ``worst`` (vertex, contact, constraint, margins).  The success test is the rules' (RANGE).

        Parameters
        ----------
        sid : int, the search
        how : str, "mean" or "hull-centroid"

        Returns
        -------
        bool
            False when Rule 2 found no answer at some vertex (no range force is formed), else True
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
        """Psi(f_h,best) of the search's range force by itself (no manipulation force added).

        Parameters
        ----------
        sid : int, the search

        Returns
        -------
        float
        """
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
            lam = self.closest_at(k)
            out["best_single_psi"] = float(psi(g, self.F_p[k] + g.N @ lam))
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
        """min_k max_c Psi[c, k]: no common grasp force can be more stable than this (interval bound).

        Returns
        -------
        float, force units
        """
        if self.settings["rule1"] == "exact":
            lam = np.array(solve_vertices(self.grasp, self.F_p, "closest"))
            return float(psi(self.grasp, self.F_p + lam @ self.grasp.N.T).min())
        if len(self.Lam) == 0:
            return 0.0
        return float(np.max([P.max(axis=0) for _, P in self.psi_blocks()], axis=0).min())

    # mapping backward -------------------------------------------------------------------------------
    def map_backward(self, sid):
        """The general rule's last step: lambda_opt = N* f_h,opt, the contact forces at every vertex of W (in its
        order) and their joint torques.

        Parameters
        ----------
        sid : int, the search whose range force is f_h,opt

        Returns
        -------
        lam : (ndim,) array
        f_h : (m,) array
        F : (K, m) array
        tau : (K, n_joints) array
        """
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
    """A wrench as the text ``(fx=.., fy=.., fz=.., mx=.., my=.., mz=..)``.

    Parameters
    ----------
    w : (6,) array

    Returns
    -------
    str
    """
    return "(" + ", ".join(f"{k}={v:g}" for k, v in zip(("fx", "fy", "fz", "mx", "my", "mz"), w)) + ")"
