"""The margin stream's forces and their check in one compiled call (optional: ``pip install "kdh_kb[fast]"``).

:class:`~kdh_kb.optimization.stream.MarginStream` imports this module only when it runs the numba kernel.
:func:`checked_forces` does after the solve what the numpy path does with some fourteen numpy calls:
the forces ``f_q = N lambda - G* w_q`` of the distinct wrenches, their torques ``D f_q``, every vertex's
copy of its distinct wrench's forces and torques, and :func:`forces_pass`, the test of
:func:`~kdh_kb.optimization.check.stacked_check` on those very forces: every row at its worst vertex,
the margin recomputed and compared with the solver's, every vertex balanced within ``EQ_RTOL`` of a lower
bound of its force scale.  Each sum runs term by term in column order (numba compiles without
fast-math: no reordering, no fused multiply-add), so the forces are the numpy path's to round-off
(``np.dot``'s BLAS may fuse or reorder), and every comparison is written so that a NaN fails it.
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def row_dot(A, j, f):
    """``A_j . f``, summed term by term in column order.

    Parameters
    ----------
    A : (p, m) array, the rows
    j : int, the row
    f : (m,) array

    Returns
    -------
    float
    """
    acc = A[j, 0] * f[0]
    for i in range(1, f.shape[0]):
        acc += A[j, i] * f[i]
    return acc


@njit(cache=True)
def forces_and_torques(N, lam, GW, D, F_d, tau_d):
    """The forces ``f_q = N lambda - G* w_q`` and torques ``tau_q = D f_q`` of the distinct wrenches.

    Parameters
    ----------
    N : (m, ndim) array, the null-space basis
    lam : (ndim,) array, the internal forces
    GW : (k, m) array, ``G* w_q`` of the k distinct wrenches
    D : (n_joints, m) array, the joint torques per unit contact force
    F_d : (k, m) array, out: the forces
    tau_d : (k, n_joints) array, out: the torques
    """
    m = GW.shape[1]
    N_lam = np.empty(m)
    for i in range(m):
        N_lam[i] = row_dot(N, i, lam)
    for q in range(GW.shape[0]):
        for i in range(m):
            F_d[q, i] = N_lam[i] - GW[q, i]
        for j in range(D.shape[0]):
            tau_d[q, j] = row_dot(D, j, F_d[q])


@njit(cache=True)
def rows_hold(F_d, H, g, res):
    """Whether every row holds at every vertex (``H_j f_q - g_j >= 0``, NaN fails), and each row's worst.

    The products run over the rows innermost (``H^T`` copied once, contiguous), so that the compiler can
    work on several rows at once; each row's sum is still taken term by term in column order.

    Parameters
    ----------
    F_d : (k, m) array, the forces of k vertices
    H : (r, m) array, the rows ``H f >= g``
    g : (r,) array, their bounds
    res : (r,) array, out: ``min_q (H_j f_q - g_j)`` (complete when the rows hold)

    Returns
    -------
    bool
    """
    k, m = F_d.shape
    r = H.shape[0]
    H_T, R = np.empty((m, r)), np.empty(r)
    for j in range(r):
        for i in range(m):
            H_T[i, j] = H[j, i]
    res[:] = np.inf
    for q in range(k):
        f = F_d[q]
        for j in range(r):
            R[j] = H_T[0, j] * f[0]
        for i in range(1, m):
            for j in range(r):
                R[j] += H_T[i, j] * f[i]
        for j in range(r):
            v = R[j] - g[j]
            if not v >= 0.0:                             # broken at vertex q (or NaN)
                return False
            res[j] = min(res[j], v)
    return True


@njit(cache=True)
def least_scale(F_d, u):
    """``min_q u . f_q`` over the vertices (inf for none), NaN when any ``u . f_q`` is NaN.

    Parameters
    ----------
    F_d : (k, m) array, the forces of k vertices
    u : (m,) array, the scale direction

    Returns
    -------
    float
    """
    scale_min = np.inf
    for q in range(F_d.shape[0]):
        uf = u[0] * F_d[q, 0]
        for i in range(1, u.shape[0]):
            uf += u[i] * F_d[q, i]
        if np.isnan(uf):
            return np.nan
        scale_min = min(scale_min, uf)
    return scale_min


@njit(cache=True)
def forces_pass(F_d, W_d, G, H, g, u, s, lam, value, value_rtol, eq_rtol, res, d):
    """The test of :func:`~kdh_kb.optimization.check.stacked_check` on forces F_d against wrenches W_d.

    The forces pass when every scale ``s_j`` is positive, every row holds at every vertex
    (``H_j f_q - g_j >= 0``), the margin ``min_j res_j / s_j`` is the solver's ``value`` to
    ``value_rtol * max(|value|, |lambda|)``, and every ``|G f_q + w_q|`` is within ``eq_rtol`` of
    ``min_q u . f_q`` (u of ``|u|_1 <= 1``: a lower bound of every ``max |f_q|``).  A NaN anywhere fails,
    and so do no vertices at all.  The tolerances come as arguments: a constant read here would be compiled
    into numba's cache, which follows only this file.

    Parameters
    ----------
    F_d : (k, m) array, the forces of k vertices
    W_d : (k, 6) array, their external wrenches
    G : (6, m) array, the grasp matrix
    H : (r, m) array, the rows ``H f >= g``
    g : (r,) array, their bounds
    u : (m,) array, the scale direction (``|u|_1 <= 1``)
    s : (r,) array, the rows' scales
    lam : (ndim,) array, the solver's lambda (the scale of the margin's tolerance)
    value : float, the solver's margin
    value_rtol : float, the margin's tolerance relative to ``max(|value|, |lambda|)`` (``VALUE_RTOL``)
    eq_rtol : float, the equilibrium's tolerance relative to ``min_q u . f_q`` (``EQ_RTOL``)
    res : (r,) array, out: ``min_q (H_j f_q - g_j)``, each row at its worst vertex
    d : (r,) array, out: each row's distance ``res_j / s_j``

    Returns
    -------
    bool
        True when the forces pass (res and d are then complete)
    """
    k = F_d.shape[0]
    scale_min = least_scale(F_d, u)
    if k == 0 or np.isnan(scale_min) or not rows_hold(F_d, H, g, res):
        return False
    margin = np.inf
    for j in range(H.shape[0]):
        if not s[j] > 0.0:
            return False
        d[j] = res[j] / s[j]
        if not d[j] >= 0.0:                              # NaN (inf / inf): min() below would drop it
            return False
        margin = min(margin, d[j])
    size = abs(value)
    for i in range(lam.shape[0]):
        size = max(size, abs(lam[i]))
    if not abs(margin - value) <= value_rtol * size:
        return False
    bound = eq_rtol * scale_min
    for q in range(k):
        for c in range(6):
            if not abs(row_dot(G, c, F_d[q]) + W_d[q, c]) <= bound:
                return False
    return True


@njit(cache=True)
def checked_forces(N, lam, GW, W_d, G, D, H, g, u, s, inv, value, value_rtol, eq_rtol, F, tau, res, d):
    """Every vertex's forces and torques, and whether the forces pass (:func:`forces_pass`).

    Parameters
    ----------
    N : (m, ndim) array, the null-space basis
    lam : (ndim,) array, the solver's lambda
    GW : (k, m) array, ``G* w_q`` of the k distinct wrenches
    W_d : (k, 6) array, the distinct wrenches
    G : (6, m) array, the grasp matrix
    D : (n_joints, m) array, the joint torques per unit contact force
    H : (r, m) array, the rows ``H f >= g``
    g : (r,) array, their bounds
    u : (m,) array, the scale direction (``|u|_1 <= 1``)
    s : (r,) array, the rows' scales
    inv : (K,) int array, the distinct wrench of each vertex
    value : float, the solver's margin
    value_rtol : float, ``VALUE_RTOL`` (:func:`forces_pass`)
    eq_rtol : float, ``EQ_RTOL`` (:func:`forces_pass`)
    F : (K, m) array, out: every vertex's forces (its distinct wrench's, bit for bit)
    tau : (K, n_joints) array, out: every vertex's torques
    res : (r,) array, out: each row's residual at its worst vertex (when the forces pass)
    d : (r,) array, out: each row's distance (when the forces pass)

    Returns
    -------
    bool
        True when the forces pass; F and tau are complete either way
    """
    F_d, tau_d = np.empty(GW.shape), np.empty((GW.shape[0], D.shape[0]))
    forces_and_torques(N, lam, GW, D, F_d, tau_d)
    for K in range(inv.shape[0]):                      # element by element: a slice copy costs more here
        q = inv[K]
        for i in range(F.shape[1]):
            F[K, i] = F_d[q, i]
        for j in range(tau.shape[1]):
            tau[K, j] = tau_d[q, j]
    return forces_pass(F_d, W_d, G, H, g, u, s, lam, value, value_rtol, eq_rtol, res, d)
