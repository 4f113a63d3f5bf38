"""Rule 1's conditional bounds as one parametric LP per level, solved by its critical regions.

At level j of the nested intervals every admissible prefix p (the values of lambda_1 .. lambda_j) asks the
same LP with another right-hand side ``r(p) = b - A_p p``:

    lo(p) = min y_1  subject to  A_y y >= r(p)        (hi(p) = max y_1 likewise).

The dual feasible set ``{u >= 0 : A_y^T u = c}`` does not depend on p.  So a basis J (``len(J)`` rows of A_y,
square and regular) with multipliers ``u_J = A_J^-T c >= 0`` gives at every prefix

- a lower bound ``c^T y_J(p) = u_J^T r_J(p) <= lo(p)``, ``y_J(p) = A_J^-1 r_J(p)`` (weak duality), and
- the optimum itself wherever its vertex ``y_J(p)`` is feasible, ``A_y y_J(p) >= r(p)`` (the basis's
  critical region: primal and dual feasible, so optimal).

One optimal basis per critical region met, not one LP per prefix: for the first prefix not yet covered the
basis is found by dual simplex pivots from the known basis of the best dual bound there (HiGHS when none
is known or the pivots do not get there), certified, and tested at the prefixes still open; those inside
its region take its value.
A value is never above the true minimum (beyond the round-off of one solve of a ``len(J)`` system), so an
interval built from these values is an outer bound and Rule 1 cuts nothing applicable.
"""
from __future__ import annotations

import numpy as np

from kdh_kb.optimization.lp import HighsLP, row_norms

FEASIBLE_RTOL = 1e-9   # a vertex within this (relative to the largest right-hand side) of a row is on it
DUAL_RTOL = 1e-12      # a multiplier this far below 0 (relative to the largest one) is round-off of a 0
MAX_COND = 1e10        # a basis worse conditioned than this (1-norm, scaled rows) is not reused
MAX_PIVOTS = 30        # dual simplex pivots from a known basis before HiGHS is asked instead
WINDOW = 256           # right-hand sides (consecutive prefixes) whose regions are sought together
FLAT_RTOL = 1e-9       # a row whose later coefficients are below this (relative to its largest) does not reach y


def parametric_minimum(A_y, R, c, window=WINDOW):
    """``min c^T y`` subject to ``A_y y >= R[k]``, for every right-hand side R[k], by critical regions.

    The right-hand sides are taken in windows of ``window`` consecutive rows (neighbours on the grid share
    regions): first every open row of a window is tried with the known basis of the best dual bound there
    (``CriticalRegions.resolve``), then the first row still open is solved by HiGHS (warm, from the last
    basis) and its basis is tried on the rest of the window, until the window is covered.

    Parameters
    ----------
    A_y : (r, n) array
        The rows, the same for every k.
    R : (P, r) array
        The right-hand sides.
    c : (n,) array
        The cost.
    window : int
        Rows taken together.

    Returns
    -------
    value : (P,) array
        The minimum of each LP; +inf where it is infeasible, -inf where HiGHS stopped otherwise (no bound).
    solves : int
        How many LPs HiGHS solved (the regions the pivots from a known basis did not reach, and the
        infeasible right-hand sides).
    """
    P = len(R)
    value = np.full(P, np.nan)
    if P == 0:
        return value, 0
    lp = HighsLP(A_y, R[0], c)
    regions = CriticalRegions(A_y, c, FEASIBLE_RTOL * max(1.0, float(np.abs(R / row_norms(A_y)).max())))
    solves = 0
    for a in range(0, P, window):
        rows = np.arange(a, min(a + window, P))
        open_ = rows[~regions.resolve(R, rows, value)]
        while len(open_):
            k = open_[0]
            basis, value[k], used = optimal_basis(lp, regions, R[k])
            solves += used
            if basis is None:
                open_ = open_[1:]
                continue
            regions.add(*basis)
            done = regions.resolve(R, open_, value, only_last=True)
            if not done[0]:        # round-off at k itself: J is HiGHS's optimal basis there, its dual value is safe
                value[k], done[0] = regions.dual_values(R[k:k + 1])[0, -1], True
            open_ = open_[~done]
    return value, solves


class CriticalRegions:
    """The dual feasible bases met so far of ``min c^T y, A_y y >= r`` and the test of their regions.

    Parameters
    ----------
    A_y : (r, n) array
        The rows.
    c : (n,) array
        The cost.
    tol : float
        How far (in the units of the scaled rows) a vertex may fall short of a row and count as on it.
    """

    def __init__(self, A_y, c, tol):
        self.A_y, self.c, self.tol = A_y, c, tol
        self.scale = row_norms(A_y)
        self.A_s = A_y / self.scale[:, None]    # the rows scaled, in which slacks and multipliers are compared
        self.bases = []                        # the row sets J
        self.slack_maps = []                   # per basis J: (r, r) map from r to the scaled slacks at y_J(r)
        self.U = np.zeros((A_y.shape[0], 0))   # (r, nb) their multipliers, 0 off J

    def add(self, J, A_J_inv):
        """Keep basis J (dual feasible: ``A_J^T u = c``, ``u >= 0``).

        Parameters
        ----------
        J : (n,) int array
        A_J_inv : (n, n) array, the inverse of its rows ``A_y[J]``
        """
        r = self.A_y.shape[0]
        u = np.zeros(r)
        u[J] = A_J_inv.T @ self.c
        S = -np.eye(r)
        S[:, J] += self.A_y @ A_J_inv            # A_y y_J(r) - r, linear in r
        self.slack_maps.append(S / self.scale[:, None])
        self.bases.append(np.asarray(J))
        self.U = np.column_stack([self.U, u])

    def dual_values(self, R):
        """``u_J^T r`` of every known basis at every right-hand side: lower bounds of the minimum.

        Parameters
        ----------
        R : (P, r) array
            One right-hand side per prefix, a row each.

        Returns
        -------
        (P, nb) array
        """
        return R @ self.U

    def resolve(self, R, rows, value, only_last=False):
        """Set ``value[rows]`` where the basis of the best dual bound (or only the newest) is primal feasible.

        Parameters
        ----------
        R : (P, r) array
            The right-hand sides.
        rows : (w,) int array
            The ones to try.
        value : (P,) array
            Filled in place where resolved.
        only_last : bool
            Try only the newest basis.

        Returns
        -------
        (w,) bool array
            True where the row is resolved (its minimum is the basis's value).
        """
        done = np.zeros(len(rows), bool)
        nb = len(self.slack_maps)
        if nb == 0:
            return done
        R_w = R[rows]
        L = R_w @ self.U[:, -1:] if only_last else self.dual_values(R_w)
        best = np.full(len(rows), nb - 1) if only_last else np.argmax(L, axis=1)
        for b in np.unique(best):
            s = np.flatnonzero(best == b)
            ok = (R_w[s] @ self.slack_maps[b].T).min(axis=1) >= -self.tol        # y_J(r) feasible: optimal
            value[rows[s[ok]]] = L[s[ok], 0 if only_last else b]
            done[s[ok]] = True
        return done


def optimal_basis(lp, regions, r):
    """The optimal basis of ``min c^T y, A_y y >= r``: by dual simplex pivots from the known basis of the best
    dual bound at r (``dual_simplex``), else by HiGHS (warm, from its last basis).

    Parameters
    ----------
    lp : HighsLP
        The LP's HiGHS model.
    regions : CriticalRegions
        The bases known.
    r : (r,) array
        The right-hand side.

    Returns
    -------
    basis : (J (n,) int array, A_J_inv (n, n) array) or None
        None when no certified basis was found (then ``value`` is the answer).
    value : float
        nan with a basis; else HiGHS's minimum, +inf when infeasible, -inf when it stopped otherwise.
    solves : int
        1 when HiGHS was called, else 0.
    """
    if regions.bases:
        start = regions.bases[int(np.argmax(regions.dual_values(r[None, :])[0]))]
        basis = dual_simplex(regions, r / regions.scale, start)
        if basis is not None:
            return basis, np.nan, 0
    lp.set_rhs(r)
    status, y, _, _ = lp.solve()
    J = lp.active_rows() if status == "optimal" else None
    basis = certified_basis(regions, J) if J is not None else None
    if basis is not None:
        return basis, np.nan, 1
    return None, {"optimal": regions.c @ y, "infeasible": np.inf}.get(status, -np.inf), 1


def dual_simplex(regions, r_s, J, max_pivots=MAX_PIVOTS):
    """Dual simplex pivots from a dual feasible basis J to the optimal basis at the scaled right-hand side r_s.

    The most violated row i enters; the row l of J that leaves is the dual ratio test's
    ``argmin u_l / w_l`` over ``w_l > 0``, ``w = A_J^-T a_i``, which keeps every multiplier ``>= 0`` and
    raises the dual value by ``t (r_i - a_i y)``.  The answer is certified (``certified_basis`` and every
    row held), so the pivoting rule can cost only pivots, never a wrong value.

    Parameters
    ----------
    regions : CriticalRegions
        The rows (scaled), the cost and the tolerance.
    r_s : (r,) array
        The right-hand side of the scaled rows.
    J : (n,) int array
        A dual feasible basis.
    max_pivots : int

    Returns
    -------
    (J (n,) int array, A_J_inv (n, n) array) or None
        None after ``max_pivots``, at a singular basis, or when no row may leave (an infeasible LP: left to
        HiGHS to say).
    """
    A_s, c = regions.A_s, regions.c
    J = np.array(J)
    for _ in range(max_pivots):
        try:
            B_inv = np.linalg.inv(A_s[J])
        except np.linalg.LinAlgError:
            return None
        slack = A_s @ (B_inv @ r_s[J]) - r_s
        i = int(np.argmin(slack))
        if slack[i] >= -regions.tol:
            return certified_basis(regions, J)
        u, w = B_inv.T @ c, B_inv.T @ A_s[i]
        leave = w > 1e-12 * np.abs(w).max()
        if not leave.any():
            return None
        ratio = np.where(leave, np.maximum(u, 0.0) / np.where(leave, w, 1.0), np.inf)
        J[int(np.argmin(ratio))] = i
    return None


def certified_basis(regions, J):
    """Rows J with their inverse when they form a well-conditioned basis with multipliers >= 0.

    Parameters
    ----------
    regions : CriticalRegions
        The rows (scaled) and the cost.
    J : (n,) int array
        Row indices.

    Returns
    -------
    (J (n,) int array, A_J_inv (n, n) array) or None
        The inverse is of the unscaled rows ``A_y[J]``.  None when the rows are singular or worse
        conditioned than ``MAX_COND`` (scaled, 1-norm), or a multiplier is below ``-DUAL_RTOL`` of the
        largest.
    """
    A_J = regions.A_s[J]
    try:
        A_J_inv = np.linalg.inv(A_J)
    except np.linalg.LinAlgError:
        return None
    u = A_J_inv.T @ regions.c                     # the multipliers of the scaled rows
    cond = np.abs(A_J).sum(axis=0).max() * np.abs(A_J_inv).sum(axis=0).max()
    if not (np.all(np.isfinite(u)) and cond <= MAX_COND) or u.min() < -DUAL_RTOL * max(np.abs(u).max(), 1e-300):
        return None
    return np.asarray(J), A_J_inv / regions.scale[None, J]


def conditional_bounds(A, b, prefixes):
    """For each prefix p the interval of lambda_j over ``{y : A [p, y] >= b}``.

    The minimum and the maximum are each one parametric LP over the prefixes (``parametric_minimum``); a
    status other than optimal or infeasible keeps the prefix (an outer bound may only be too wide).  A row
    that reaches the later lambdas only through round-off (its coefficients there below ``FLAT_RTOL`` of its
    largest) is left out: scaled by that round-off it would be a spurious constraint on y that can empty an
    admissible prefix, and leaving a row out only widens the interval (the candidates' own check decides).

    Parameters
    ----------
    A : (r, ndim) array
    b : (r,) array
    prefixes : (P, j) array, values of lambda_1 .. lambda_j

    Returns
    -------
    lo, hi : (P,) arrays
        the interval of lambda_(j+1); (+inf, -inf) where the prefix has no completion
    """
    j = prefixes.shape[1]
    reaches = np.abs(A[:, j:]).max(axis=1) > FLAT_RTOL * np.abs(A).max(axis=1)
    A, b = A[reaches], b[reaches]
    A_p, A_y = A[:, :j], A[:, j:]
    R = b[None, :] - prefixes @ A_p.T                                           # (P, r)
    e_1 = np.eye(A_y.shape[1])[0]
    lo, _ = parametric_minimum(A_y, R, e_1)
    neg_hi, _ = parametric_minimum(A_y, R, -e_1)
    hi = -neg_hi
    empty = (lo == np.inf) | (hi == -np.inf)
    return np.where(empty, np.inf, lo), np.where(empty, -np.inf, hi)
