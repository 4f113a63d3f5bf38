"""Exact friction cones (section 4.1) instead of pyramids: a second-order cone program, Clarabel direct.

Variables ``x = (lambda, t)``.  For every vertex k and every contact i with friction (PF, SF) the
force ``f_ik = f_p,ik + N_i lambda`` must lie in its circular cone with margin t (a convex condition on
``f_p,ik``, so only the extreme points of each contact's cloud ``{f_p,ik}_k`` get a cone):

.. math::  \\|f_{t,ik}\\| \\le \\mu_i (-f_{z,ik}) - \\sigma_i t

with ``sigma_i = sqrt(1 + mu_i^2)`` for the ``force`` distance (then t is the Euclidean distance of f_ik
to the cone's side in the contact's force space, exactly ``models.contact.cone_margins``' ``side``) or
``sigma_i = 1`` for ``literal``.  Every other row of H (push, force limit, SF torsion, joint torques)
stays linear, ``H_j f >= g_j`` with margin ``s_j t`` as in optimization.lp (robust rows collapse to the
row-wise maximum over the vertices).  The lambda-space (``geometric``) distance of a cone is not a
second-order cone constraint, so it is refused here rather than approximated.

Because inscribed pyramid ⊂ cone ⊂ circumscribed pyramid contact by contact, and distances to the
boundary of a convex set grow with the set, the optimal values obey
``LP(inscribed) <= SOCP <= LP(circumscribed)`` for the same (force or literal) distance when the task is
feasible (margins >= 0).  Below 0 the margins are no longer distances to the sets and the order can break
(seen on random infeasible grasps, e.g. -5.93, -6.74, -4.62).
"""
from __future__ import annotations

import clarabel
import numpy as np
import scipy.sparse as sp

from kdh_kb.math.hull import extreme_indices


def socp_rows(grasp, cs, F_p, objective="margin", distance="force", scales=None, nz_rows=None, every_vertex=False):
    """Assemble Clarabel's ``A x + s = b, s in K`` for the exact-cone problem.

    The cone of contact i at vertex k asks ``f_p,i^k + N_i lambda`` (its force part) to lie in a convex set,
    so it holds for every vertex when it holds at the extreme points of the contact's own cloud
    ``{f_p,i^k}_k`` (3 components): one cone per such point, not per vertex (``every_vertex`` keeps one per
    vertex, the plain program).

    Parameters
    ----------
    grasp : Grasp
    cs : ConstraintSystem (its friction side rows are replaced by cones)
    F_p : (K, m) manipulation forces of the vertices solved together
    objective : "margin" (maximise t) or "min-max-normal" / "min-sum-normal" (minimise t)
    distance : "force" or "literal" (row scales ``scales`` for the linear rows come with it)
    scales : (r,) row scales of the linear rows (optimization.constraints.row_scales)
    nz_rows : (Nz (q, ndim), rhs (q,)) normal-force rows for the normal objectives
    every_vertex : bool, one cone per vertex and contact instead of per extreme point of the contact's cloud

    Returns
    -------
    (A (rows, ndim+1) sparse, b (rows,), cones list, q (ndim+1,), linear row index -> H row)
    """
    N = grasp.N
    ndim = N.shape[1]
    side = np.array([lab["kind"] == "friction" and lab["constraint"].startswith("friction ") for lab in cs.labels],
                    bool)
    lin = np.flatnonzero(~side)
    margin_obj = objective == "margin"
    A_lin = cs.H[lin] @ N
    B_lin = cs.g[lin][None, :] - F_p @ cs.H[lin].T
    b_lin = B_lin.max(axis=0) if len(lin) else np.zeros(0)
    w = scales[lin] if margin_obj else np.zeros(len(lin))
    blocks_A = [np.hstack([-A_lin, w[:, None]])]
    blocks_b = [-b_lin]
    cones = [clarabel.NonnegativeConeT(len(lin))] if len(lin) else []
    if nz_rows is not None:
        Nz, rhs = nz_rows
        blocks_A.append(np.hstack([-Nz, -np.ones((len(Nz), 1))]))
        blocks_b.append(-np.asarray(rhs, float))
        cones.append(clarabel.NonnegativeConeT(len(Nz)))
    for c, sl in zip(grasp.contacts, grasp.slices):
        if c.model == "P":
            continue
        N_i = N[sl][:3]
        sigma = (np.sqrt(1.0 + c.mu_t ** 2) if distance == "force" else 1.0) if margin_obj else 0.0
        F_i = F_p[:, sl][:, :3]
        for fp in (F_i if every_vertex else F_i[extreme_indices(F_i)]):
            # s0 = mu (-f_z) - sigma t, (s1, s2) = f_t
            blocks_A.append(np.array([np.r_[c.mu_t * N_i[2], sigma], np.r_[-N_i[0], 0.0], np.r_[-N_i[1], 0.0]]))
            blocks_b.append(np.array([-c.mu_t * fp[2], fp[0], fp[1]]))
            cones.append(clarabel.SecondOrderConeT(3))
    A = sp.csc_matrix(np.vstack(blocks_A).reshape(-1, ndim + 1))
    q = np.zeros(ndim + 1)
    q[-1] = -1.0 if margin_obj else 1.0
    return A, np.concatenate(blocks_b), cones, q, lin


def cone_dims(cones):
    """The number of rows of each cone block.

    Parameters
    ----------
    cones : list of clarabel cones
        The blocks of ``K``, in row order (``NonnegativeConeT``, ``SecondOrderConeT``, ...).

    Returns
    -------
    list of int
        Each block's ``dim``.
    """
    return [int(c.dim) for c in cones]


def block_row_scales(A, b, cones):
    """One positive scale per row, equal within a second-order cone block: max(|row|, |b|) of the block.

    Dividing a block by a positive number keeps it in its cone, so the scaled problem has the same
    solutions; every row then reads in units of its own size (a torque row by its limit, a friction row
    by its forces), which keeps Clarabel well conditioned for torque limits from 1e3 to 1e15 (unscaled,
    a limit of 1e12 mN*mm made it report a bounded problem dual infeasible after one iteration).

    Parameters
    ----------
    A : (p, n) array or sparse matrix
        The rows of ``A x + s = b``.
    b : (p,) array
    cones : list of clarabel cones
        The blocks of the rows, in order; their dimensions add up to p.

    Returns
    -------
    (p,) array
        ``max(||A_i||_2, |b_i|)`` for a row of a nonnegative cone, the largest of these over its block
        for a row of any other cone; a row (or block) of size 0 gets 1.
    """
    A = sp.csc_matrix(A)
    size = np.maximum(np.sqrt(np.bincount(A.indices, weights=A.data**2, minlength=A.shape[0])), np.abs(b))
    out, i = np.empty(len(b)), 0
    for c, n in zip(cones, cone_dims(cones)):
        blk = size[i:i + n]
        out[i:i + n] = blk if isinstance(c, clarabel.NonnegativeConeT) else blk.max(initial=0.0)
        i += n
    return np.where(out > 0, out, 1.0)


def kkt_residuals(A, b, q, x, s, z):
    """Relative KKT residuals of ``min q^T x, A x + s = b, s in K`` at (x, s, z): primal, dual, gap.

    Each is a max-norm divided by the size of its terms (at least 1): primal ``|A x + s - b|``, dual
    ``|A^T z + q|`` (no quadratic term), gap ``|q^T x + b^T z|``.  Cone membership of s and z is not checked.

    Parameters
    ----------
    A : (p, n) array or sparse matrix
    b : (p,) array
    q : (n,) array
    x : (n,) array
        Primal point.
    s : (p,) array
        Primal slacks.
    z : (p,) array
        Dual variables of the rows.

    Returns
    -------
    dict
        ``{"primal": float, "dual": float, "gap": float}``.
    """
    Ax = A @ x
    primal = np.abs(Ax + s - b).max(initial=0.0) / max(1.0, np.abs(b).max(initial=0.0), np.abs(Ax).max(initial=0.0))
    ATz = A.T @ z
    dual = np.abs(ATz + q).max(initial=0.0) / max(1.0, np.abs(q).max(initial=0.0), np.abs(ATz).max(initial=0.0))
    gap = abs(q @ x + b @ z) / max(1.0, abs(q @ x), abs(b @ z))
    return {"primal": float(primal), "dual": float(dual), "gap": float(gap)}


def solve_socp(A, b, cones, q, tol=1e-9, x_scale=1.0):
    """Clarabel on ``min q^T x, A x + s = b, s in cones``, in units of ``x_scale`` (the expected size of x,
    e.g. from the circumscribed LP: ``x = x_scale x'``), rows scaled (``block_row_scales``).

    Parameters
    ----------
    A : (p, n) array or sparse matrix
        The rows of ``A x + s = b`` (copied, not changed).
    b : (p,) array
    cones : list of clarabel cones
        The blocks of K, in row order.
    q : (n,) array
        The objective (minimised; no quadratic term).
    tol : float
        Clarabel's ``tol_gap_abs``, ``tol_gap_rel`` and ``tol_feas``.
    x_scale : float
        The expected size of x (> 0); the solver works on ``x' = x / x_scale``.

    Returns
    -------
    status : str
        "optimal" (Clarabel's ``Solved`` or ``AlmostSolved``), "unbounded" (dual infeasible),
        "infeasible" (primal infeasible), else Clarabel's own status name.
    x : (n,) array
        Clarabel's last iterate in the units of x (whatever the status).
    iterations : int
    solve_time : float
        Clarabel's solve time, seconds.
    kkt : dict
        ``kkt_residuals`` of the scaled problem (rows over ``block_row_scales``, x over x_scale) when
        optimal, else empty.
    """
    A, q = sp.csc_matrix(A, dtype=float, copy=True), np.asarray(q, float)   # q * x_scale: the same minimisers
    A.data *= x_scale
    d = block_row_scales(A, b, cones)
    A.data /= d[A.indices]                       # row i of A divided by d_i (csc: indices are rows)
    b = np.asarray(b, float) / d
    n = A.shape[1]
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = tol
    settings.tol_gap_rel = tol
    settings.tol_feas = tol
    P = sp.csc_matrix((n, n))
    solver = clarabel.DefaultSolver(P, q, A, b, cones, settings)
    sol = solver.solve()
    st = str(sol.status).split(".")[-1]       # "Solved" (older releases print "SolverStatus.Solved")
    if st in ("Solved", "AlmostSolved"):
        status = "optimal"
    elif "DualInfeasible" in st:
        status = "unbounded"
    elif "PrimalInfeasible" in st:
        status = "infeasible"
    else:
        status = st
    x = np.asarray(sol.x, float)
    kkt = kkt_residuals(A, b, q, x, np.asarray(sol.s, float), np.asarray(sol.z, float)) if status == "optimal" else {}
    return status, x * x_scale, int(sol.iterations), float(sol.solve_time), kkt
