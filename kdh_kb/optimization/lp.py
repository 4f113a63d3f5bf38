"""The exact linear programs of section 6.3, solved with HiGHS through highspy.

The paper maximises ``d(lambda) = min_j d_j(lambda)`` with Hooke-Jeeves because the function is not
linear.  Its epigraph is: maximise t subject to ``A_j lambda - s_j t >= b_j`` for every row j, a linear
program in (lambda, t); with ``s_j = ||A_j||`` its optimum is the Chebyshev centre of the allowed
polyhedron (the largest inscribed ball).  The other objectives use the same rows with t in the role of
the largest normal force (``-f_z,i <= t`` for every contact and vertex) or of the sum of normal forces.

Speed: the model is built once (dense column-wise matrix, presolve off); a re-solve changes only the
row bounds (``set_rhs``) or the matrix values (``set_matrix``, which passes the model again and
restarts from the previous optimal basis), then runs the dual simplex from that basis.
"""
from __future__ import annotations

import ctypes
import os
import sys

import highspy
import numpy as np

INF = highspy.kHighsInf
_banner_done = False


def new_highs():
    """A silent highspy.Highs.  The first one in a process prints HiGHS's banner on the C-level stdout
    (it would corrupt ``--json`` output), so that construction runs with file descriptor 1 on /dev/null.

    Returns
    -------
    highspy.Highs
        with ``output_flag`` off
    """
    global _banner_done
    if _banner_done:
        h = highspy.Highs()
    else:
        sys.stdout.flush()
        saved = os.dup(1)
        try:
            with open(os.devnull, "w") as null:
                os.dup2(null.fileno(), 1)
                h = highspy.Highs()
                try:
                    ctypes.CDLL(None).fflush(None)   # the banner sits in C's stdout buffer
                except (OSError, AttributeError):  # pragma: no cover - no libc symbol table
                    pass
        finally:
            os.dup2(saved, 1)
            os.close(saved)
        _banner_done = True
    h.setOptionValue("output_flag", False)
    return h


def row_norms(M):
    """The scale of each row: its largest coefficient in magnitude (1 for an all-zero row).

    Parameters
    ----------
    M : (r, n) array

    Returns
    -------
    (r,) array

    Examples
    --------
    >>> row_norms(np.array([[3.0, -4.0], [0.0, 0.0]])).tolist()
    [4.0, 1.0]
    """
    n = np.abs(M).max(axis=1, initial=0.0)
    return np.where(n > 0, n, 1.0)


class HighsLP:
    """``min c^T x`` subject to ``M x >= lo`` (rows), ``x_lower <= x <= x_upper``; M dense (r, n).

    HiGHS sees every row divided by its largest coefficient (a torque row in mN*mm per mN as well as a
    friction row reads in the unit of its unknowns), so its absolute tolerances mean the same on every
    row; the row duals are returned for the rows as given.

    Parameters
    ----------
    M : (r, n) array
    lo : (r,) array, row lower bounds (upper bounds are +inf)
    c : (n,) array
    x_lower, x_upper : (n,) arrays or None (free columns)
    """

    def __init__(self, M, lo, c, x_lower=None, x_upper=None):
        M = np.asarray(M, float)
        self.r, self.n = M.shape
        self.sigma = row_norms(M)
        M, lo = M / self.sigma[:, None], np.asarray(lo, float) / self.sigma
        self.h = new_highs()
        self.h.setOptionValue("presolve", "off")
        lp = highspy.HighsLp()
        lp.num_col_, lp.num_row_ = self.n, self.r
        lp.col_cost_ = np.asarray(c, float)
        lp.col_lower_ = np.full(self.n, -INF) if x_lower is None else np.asarray(x_lower, float)
        lp.col_upper_ = np.full(self.n, INF) if x_upper is None else np.asarray(x_upper, float)
        lp.row_lower_ = np.asarray(lo, float)
        lp.row_upper_ = np.full(self.r, INF)
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.start_ = np.arange(0, self.r * self.n + 1, self.r, dtype=np.int32)
        lp.a_matrix_.index_ = np.tile(np.arange(self.r, dtype=np.int32), self.n)
        lp.a_matrix_.value_ = M.T.ravel()
        self.lp = lp
        self._rows = np.arange(self.r, dtype=np.int32)
        self._upper = np.full(self.r, INF)
        self.h.passModel(lp)
        self.solved_once = False

    def set_rhs(self, lo):
        """New row lower bounds (same matrix): the basis is kept.

        Parameters
        ----------
        lo : (r,) array, the rows' lower bounds as given (unscaled)
        """
        lo = np.asarray(lo, float) / self.sigma
        self.lp.row_lower_ = lo
        self.h.changeRowsBounds(self.r, self._rows, lo, self._upper)

    def set_matrix(self, M, lo=None):
        """New matrix values (and bounds), same shape: pass the model again, restart from the last basis.

        Parameters
        ----------
        M : (r, n) array, the new rows as given (unscaled)
        lo : (r,) array or None, the new lower bounds (None: the last ones)
        """
        basis = self.h.getBasis() if self.solved_once else None
        M = np.asarray(M, float)
        sigma = row_norms(M)
        self.lp.a_matrix_.value_ = (M / sigma[:, None]).T.ravel()
        self.lp.row_lower_ = (np.asarray(lo, float) if lo is not None else self.lp.row_lower_ * self.sigma) / sigma
        self.sigma = sigma
        self.h.passModel(self.lp)
        if basis is not None and basis.valid:
            self.h.setBasis(basis)

    def active_rows(self):
        """The rows at their bound in the last basis: the active set a warm re-solve starts from.

        Returns
        -------
        (n,) int array or None
            the nonbasic rows when the basis is a vertex of n such rows (every column basic), else None
        """
        basis = self.h.getBasis()
        basic = highspy.HighsBasisStatus.kBasic
        if any(st != basic for st in basis.col_status):
            return None
        J = np.array([i for i, st in enumerate(basis.row_status) if st != basic], dtype=int)
        return J if len(J) == self.n else None

    def solve(self):
        """Run the simplex (the dual simplex from the last basis when there is one).

        Returns
        -------
        (status, x (n,) array, row duals (r,) array, iterations)
            status is "optimal", "infeasible", "unbounded" (HiGHS's UnboundedOrInfeasible is resolved by
            the caller's problem structure: our margin LPs are always feasible in (lambda, t)) or HiGHS's
            status in words; x and the duals are zeros unless optimal
        """
        self.h.run()
        self.solved_once = True
        st = self.h.getModelStatus()
        MS = highspy.HighsModelStatus
        if st == MS.kOptimal:
            status = "optimal"
        elif st == MS.kInfeasible:
            status = "infeasible"
        elif st in (MS.kUnbounded, MS.kUnboundedOrInfeasible):
            status = "unbounded"
        else:
            status = self.h.modelStatusToString(st)
        sol = self.h.getSolution()
        x = np.asarray(sol.col_value, float) if status == "optimal" else np.zeros(self.n)
        y = np.asarray(sol.row_dual, float) / self.sigma if status == "optimal" else np.zeros(self.r)
        try:
            iters = int(self.h.getInfoValue("simplex_iteration_count")[1])
        except AttributeError:      # older highspy
            iters = int(self.h.getInfo().simplex_iteration_count)
        return status, x, y, iters


def margin_lp(A, b, s):
    """The Chebyshev-centre / epigraph LP: maximise t s.t. ``A lambda - s t >= b``.  Columns (lambda, t).

    Parameters
    ----------
    A : (r, ndim) array, the rows
    b : (r,) array, their right-hand sides
    s : (r,) array, the row scales

    Returns
    -------
    HighsLP
    """
    A = np.asarray(A, float)
    ndim = A.shape[1]
    M = np.hstack([A, -np.asarray(s, float)[:, None]])
    c = np.zeros(ndim + 1)
    c[-1] = -1.0
    return HighsLP(M, b, c)


def normal_lp(A, b, Nz, nz_rhs):
    """Minimise t s.t. ``A lambda >= b`` and ``Nz_q lambda + t >= nz_rhs_q`` (the normal-force rows).

    For min-max-normal row q is a contact (its pushing force ``-f_z = -(f_pz + n_z lambda) <= t``);
    for min-sum-normal a single row sums the contacts.

    Parameters
    ----------
    A : (r, ndim) array, the constraint rows ``A lambda >= b``
    b : (r,) array, their right-hand sides
    Nz : (q, ndim) array, the normal-force rows
    nz_rhs : (q,) array, their right-hand sides

    Returns
    -------
    HighsLP
        columns (lambda, t)
    """
    A = np.asarray(A, float)
    ndim = A.shape[1]
    Nz = np.atleast_2d(np.asarray(Nz, float))
    M = np.vstack([np.hstack([A, np.zeros((len(A), 1))]), np.hstack([Nz, np.ones((len(Nz), 1))])])
    c = np.zeros(ndim + 1)
    c[-1] = 1.0
    return HighsLP(M, np.concatenate([b, nz_rhs]), c)
