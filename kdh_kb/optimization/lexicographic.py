"""The margin LP of section 6.3 and its lexicographic max-min point: the one path of every margin answer.

The epigraph LP maximises t subject to ``A_j lambda - s_j t >= b_j``.  Its optimal face is often more
than a point, so the answer is its lexicographic max-min point, which is unique: maximise the smallest
distance, hold the rows that are tight in *every* optimum of that stage at its level t_k (the rows with a
positive dual: complementary slackness), maximise the smallest distance of the others, and so on until
the held rows fix lambda (rank ndim).  Whichever optimal dual a stage's solver returns, each held row is
tight on the whole optimal face of its stage, so the nested faces and the point they end in are the same:
a stage solved by HiGHS and the same stage solved from an active set give the same lambda.

Each stage is solved in one of two ways, both exact:

1. from a warm active set (the n = ndim + 1 rows that were basic at this stage last time): the square
   system ``M_J x = lo_J`` and its multipliers ``y = M_J^{-T} c``; accepted only when they are the
   stage's KKT point (``y >= 0`` and every row ``M x >= lo`` holds to the rounding of its own terms);
2. otherwise HiGHS (one model kept, its values replaced, the dual simplex restarted from the last basis),
   whose basis then seeds the next solve of that stage.

When the last answer was pinned and every stage had an active set, all stages are first tried at once
(:class:`StageStructure`): the held rows at their levels give lambda and the levels in one linear solve,
the stages' bases give their multipliers in one stacked inverse, and the answer is taken only when every
stage's KKT conditions hold (multipliers >= 0, the same rows held, every row feasible at its level):
the same point as stage by stage, at the cost of about one stage.

``MarginSolver(warm=False)`` always takes the second way; ``optimize()`` uses a fresh solver per call and
``MarginStream`` keeps one across a motion, so both end in the same point.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

KKT_RTOL = 1e-9       # a warm KKT point: multipliers and row residuals may miss by this much of their terms
DUAL_TOL = 1e-9       # a stage's row is held when its dual exceeds this (times the largest, at least 1)
COND_MAX = 1e12       # an active set this ill-conditioned is not trusted: HiGHS solves the stage


@dataclass
class MarginAnswer:
    """The outcome of :meth:`MarginSolver.solve`.

    status : "optimal", "unbounded" or HiGHS's status in words (of the first stage; later stages that stop
        keep the last lambda, as the remaining rows do not bound the margin)
    x : (ndim + 1,) the first stage's optimum (lambda, t): t is the margin
    y : (r,) the first stage's row duals (>= 0)
    lam : (ndim,) the lexicographic max-min point (``x[:-1]`` without the lexicographic stages)
    levels : the stages' margins t_0 <= t_1 <= ...
    iterations : simplex iterations (0 for stages solved from the warm active set)
    warm_stages : stages solved from the warm active set
    certified : the first stage is a proven optimum (warm KKT point here; HiGHS's duals are certified by
        the caller, optimization.check.lp_certificate)
    pinned : the held rows fix lambda (rank ndim): it is the unique lexicographic max-min point, whichever
        duals and stages led there
    """

    status: str
    x: np.ndarray
    y: np.ndarray
    lam: np.ndarray
    levels: list = field(default_factory=list)
    iterations: int = 0
    warm_stages: int = 0
    certified: bool = False
    pinned: bool = False


def stage_kkt_point(M, lo, c, J):
    """The KKT point of ``min c^T x s.t. M x >= lo`` on the active rows J, or None when it is not one.

    Parameters
    ----------
    M : (r, n) array, the rows
    lo : (r,) array, their lower bounds
    c : (n,) array, the objective
    J : (n,) int array, the active rows

    Returns
    -------
    tuple or None
        (x (n,) array, y (r,) array) with y >= 0 zero off J; None when J's square system is singular or
        ill-conditioned, a multiplier is negative or a row is broken
    """
    M_J = M[J]
    try:
        M_J_inv = np.linalg.inv(M_J)
    except np.linalg.LinAlgError:
        return None
    if not np.abs(M_J_inv).max() * np.abs(M_J).max() < COND_MAX:
        return None
    x = M_J_inv @ lo[J]
    y_J = c @ M_J_inv                            # c = M_J^T y_J: optimal iff y_J >= 0 and x is feasible
    if y_J.min() < -KKT_RTOL * float(np.abs(y_J).max()):
        return None
    r = M @ x - lo
    if r.min() < 0 and (r < -KKT_RTOL * (np.abs(lo) + np.abs(M) @ np.abs(x))).any():
        return None
    y = np.zeros(len(lo))
    y[J] = np.maximum(y_J, 0.0)
    return x, y


class StageStructure:
    """The stages of a pinned answer, kept to check all of them at once on a changed problem.

    Parameters
    ----------
    J : (S, n) int, each stage's basis (n = ndim + 1)
    stage_of : (r,) int, the stage that held each row (-1: never held)
    """

    def __init__(self, J, stage_of):
        S, n = J.shape
        self.J, self.S, self.ndim = J, S, n - 1
        stage_J = stage_of[J]
        k = np.arange(S)[:, None]
        self.open_J = (stage_J < 0) | (stage_J >= k)         # rows of J[k] with their t column at stage k
        self.minus_open = -self.open_J.astype(float)
        self.held_J = stage_J == k                            # rows held at stage k
        self.T = np.flatnonzero(stage_of >= 0)                # held rows: at their levels they fix lambda
        self.T_rows, self.T_cols = np.arange(len(self.T)), self.ndim + stage_of[self.T]
        self.row_level = np.where(stage_of >= 0, stage_of, S - 1)     # the level each row must keep
        self.square = len(self.T) == self.ndim + S
        self.M_J, self.K = np.empty((S, n, n)), np.zeros((len(self.T), self.ndim + S))

    def kkt_point(self, A, b, s):
        """The answer of a changed problem from this structure, when it is still the problem's.

        Stage k's basis J[k] gives its multipliers ``y = -(M_J^{-1})[-1]`` (``M_J^T y = -e_t`` for
        ``min -t``): they must be >= 0 and positive exactly on the rows held at stage k.  The held rows at
        their levels give (lambda, levels) in one square solve; then every row must hold at its level (the
        held rows at theirs, the others at the last) and the levels must not decrease.  The multipliers of
        rows that are not held are below ``DUAL_TOL``, so what they weigh of the duality gap is too.

        Parameters
        ----------
        A : (r, ndim) array, the rows of ``A lambda - s t >= b``
        b : (r,) array, their right-hand sides
        s : (r,) array, the row scales

        Returns
        -------
        tuple or None
            (lambda (ndim,) array, the levels (S,) array, the first stage's multipliers y0 (r,) array), or
            None when some stage's KKT conditions fail (the structure changed)
        """
        if not self.square or s.min() <= 0:
            return None
        M_J = self.M_J
        M_J[:, :, :-1] = A[self.J]
        np.multiply(s[self.J], self.minus_open, out=M_J[:, :, -1])
        try:
            M_J_inv = np.linalg.inv(M_J)
        except np.linalg.LinAlgError:
            return None
        minus_Y = M_J_inv[:, -1, :]                          # -y of every stage
        y_max = np.abs(minus_Y).max(axis=1, keepdims=True)
        if (not np.abs(M_J_inv).max() * np.abs(M_J).max() < COND_MAX or (minus_Y > KKT_RTOL * y_max).any()
                or not ((self.open_J & (minus_Y < -DUAL_TOL * np.maximum(1.0, y_max))) == self.held_J).all()):
            return None                                       # another row would be held: the structure changed
        K = self.K
        K[:, :-self.S] = A[self.T]
        K[self.T_rows, self.T_cols] = -s[self.T]
        try:
            z = np.linalg.solve(K, b[self.T])
        except np.linalg.LinAlgError:
            return None
        lam, levels = z[:self.ndim], z[self.ndim:]
        t = levels.tolist()
        if any(t_next < t_k - KKT_RTOL * (1.0 + abs(t_next)) for t_k, t_next in zip(t, t[1:])):
            return None
        need = s * levels[self.row_level]
        r = A @ lam - b - need
        if r.min() < 0 and (r < -KKT_RTOL * (np.abs(b) + np.abs(A) @ np.abs(lam) + np.abs(need))).any():
            return None
        y0 = np.zeros(len(b))
        y0[self.J[0]] = -np.minimum(minus_Y[0], 0.0)
        return lam, levels, y0


class MarginSolver:
    """Solves the margin LP and its lexicographic stages, warm from the active sets of its last answer.

    Parameters
    ----------
    lexicographic : take the lexicographic max-min point (True) or the first stage's vertex (False)
    warm : try the last answer's active sets before HiGHS
    """

    def __init__(self, lexicographic=True, warm=True):
        self.lexicographic, self.warm = lexicographic, warm
        self.lp = [None, None]          # HiGHS models: the first stage's and the later stages'
        self.bases = []                 # per stage: the n active rows of the last answer (or None)
        self.structure = None           # the stages of the last pinned answer (StageStructure)
        self.last = None                # the last MarginAnswer

    def solve(self, A, b, s):
        """The margin answer of ``A lambda - s t >= b``: all stages at once, or stage by stage.

        Parameters
        ----------
        A : (r, ndim) array, the rows
        b : (r,) array, their right-hand sides
        s : (r,) array, the row scales (0: a row that never limits the margin)

        Returns
        -------
        MarginAnswer
        """
        joint = self._joint(A, b, s)
        if joint is not None:
            self.last = joint
            return joint
        r, ndim = A.shape
        c = np.zeros(ndim + 1)
        c[-1] = -1.0
        level = np.full(r, np.nan)              # the level a held row is held at
        stage_of = np.full(r, -1)
        M = np.empty((r, ndim + 1))
        M[:, :-1] = A
        out = None
        stages = r if self.lexicographic else 1          # each stage holds one row at least
        for k in range(stages):
            free = np.isnan(level) & (s > 0)
            if k > 0 and not free.any():
                break
            M[:, -1] = np.where(free, -s, 0.0)
            lo = b if k == 0 else b + np.where(free, 0.0, s * np.nan_to_num(level))
            status, x, y, iters, warm = self._stage(k, M, lo, c)
            if k == 0:
                if status != "optimal":
                    self.last = MarginAnswer(status, np.zeros(ndim + 1), np.zeros(r), np.zeros(ndim))
                    return self.last
                out = MarginAnswer(status, x, y, x[:-1], certified=warm)
            elif status != "optimal":
                break
            out.lam = x[:-1]
            out.levels.append(float(x[-1]))
            out.iterations += iters
            out.warm_stages += warm
            if not self.lexicographic:
                break
            pinned = self._hold(level, stage_of, k, free, y, x[-1], A)
            out.pinned = bool(pinned)
            if pinned is not False:
                break
        del self.bases[k + 1:]
        complete = out.pinned and self.lexicographic and all(J is not None for J in self.bases)
        self.structure = StageStructure(np.array(self.bases), stage_of) if complete else None
        self.last = out
        return out

    def _joint(self, A, b, s):
        """All stages at once from the last pinned answer's structure (StageStructure), or None."""
        if not (self.warm and self.structure is not None and len(self.structure.row_level) == len(b)):
            return None
        found = self.structure.kkt_point(A, b, s)
        if found is None:
            return None
        lam, levels, y0 = found
        x = np.empty(len(lam) + 1)
        x[:-1], x[-1] = lam, levels[0]
        return MarginAnswer("optimal", x, y0, lam, levels.tolist(), 0, len(levels), True, True)

    @staticmethod
    def _hold(level, stage_of, k, free, y, t, A):
        """Hold the stage's rows with a positive dual at its level t.  Returns True when the held rows fix
        lambda, None when none was held (the stages end unpinned), False to go on."""
        tight = free & (np.abs(y) > DUAL_TOL * max(1.0, float(np.abs(y).max())))
        if not tight.any():
            return None
        level[tight] = t
        stage_of[tight] = k
        held = ~np.isnan(level)
        return bool(held.sum() >= A.shape[1] and np.linalg.matrix_rank(A[held]) >= A.shape[1])

    def _stage(self, k, M, lo, c):
        """One stage: (status, x, y, iterations, solved warm)."""
        J = self.bases[k] if self.warm and k < len(self.bases) else None
        if J is not None:
            kkt = stage_kkt_point(M, lo, c, J)
            if kkt is not None:
                return "optimal", kkt[0], kkt[1], 0, True
        lp = self.lp[min(k, 1)]         # the first stage restarts from its own last basis, the later ones share one
        if lp is None:
            from kdh_kb.optimization.lp import HighsLP
            lp = self.lp[min(k, 1)] = HighsLP(M, lo, c)
        else:
            lp.set_matrix(M, lo)
        status, x, y, iters = lp.solve()
        basis = lp.active_rows() if status == "optimal" else None
        if k < len(self.bases):
            self.bases[k] = basis
        else:
            self.bases.append(basis)
        return status, x, y, iters, False
