"""The one chain coding: F serial chains of n joints each, evaluated together with stacked arrays.

A chain is the product ``T_f_h = T_b_h prod_j Motion_j(q_j + offset_j) Fixed_j`` of
:mod:`kdh_kb.models.kinematics` (DH and axis joints alike); a single finger is the case F = 1, and the
rolling fingertips of :mod:`kdh_kb.motion` use the same stack.
"""
from __future__ import annotations

import numpy as np

Z_AXIS = (0.0, 0.0, 1.0)     # the axis of a DH joint (``Joint.axis`` None): z of frame j-1


class ChainStack:
    """F serial chains of n joints each, evaluated together: ``T_f_h = T_b_h prod_j Motion_j(q_j + offset_j)
    Fixed_j`` (the chain of :mod:`kdh_kb.models.kinematics`) with stacked arrays, a single chain being F = 1.

    Parameters
    ----------
    fingers : sequence of Finger, all with the same number of joints n (DH and axis joints alike)
    """

    def __init__(self, fingers):
        fingers = list(fingers)
        n = len(fingers[0].joints)
        if any(len(f.joints) != n for f in fingers):
            raise ValueError(f"a chain stack needs chains of one length, got {[len(f.joints) for f in fingers]}")
        F = self.F = len(fingers)
        self.n = n
        self.H_b = np.zeros((F, 4, 4))      # base poses T_b_h
        self.H_b[:, 3, 3] = 1.0
        self._C = np.zeros((n, F, 4, 4))    # the fixed parts [A_post, r_post] of every joint
        self._C[..., 3, 3] = 1.0
        self._axes = np.zeros((n, F, 3))
        self._prismatic = np.zeros((n, F), bool)
        self.offsets = np.zeros((F, n))
        for i, f in enumerate(fingers):
            self.H_b[i, :3, :3], self.H_b[i, :3, 3] = f.A_b_h, f.r_b_h
            for k, j in enumerate(f.joints):
                # the fixed part: the joint's transform where its motion is the identity (q + offset = 0)
                self._C[k, i, :3, :3], self._C[k, i, :3, 3] = j.transform(-j.offset)
                self._axes[k, i] = Z_AXIS if j.axis is None else j.axis
                self._prismatic[k, i], self.offsets[i, k] = j.kind == "prismatic", j.offset
        # revolute joints about z (DH): the motion is Rz(th), whose fixed zeros and ones make products exact
        self._about_z = bool(np.all(self._axes == (0.0, 0.0, 1.0)) and not self._prismatic.any())
        K = np.zeros((n, F, 3, 3))
        K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -self._axes[..., 2], self._axes[..., 1], -self._axes[..., 0]
        K -= np.swapaxes(K, -1, -2)
        self._K, self._K2 = K, K @ K
        self._M0 = np.zeros((n, F, 4, 4))
        self._M0[..., 2, 2] = self._M0[..., 3, 3] = 1.0

    def motions(self, th):
        """The joint motions Motion_j(th) of every joint and chain.

        Parameters
        ----------
        th : (n, F) array
            Joint values plus offsets (rad or length units).

        Returns
        -------
        (n, F, 4, 4) array
            Homogeneous transforms: rotations about the joint axes (Rodrigues), translations for prismatic joints.
        """
        c, s = np.cos(th), np.sin(th)
        if self._about_z:
            M = self._M0.copy()
            M[..., 0, 0], M[..., 0, 1], M[..., 1, 0], M[..., 1, 1] = c, -s, s, c
            return M
        # Rodrigues: R(axis, th) = I + sin(th) K + (1 - cos(th)) K^2; a prismatic joint translates along its axis
        rev = ~self._prismatic
        M = np.zeros(th.shape + (4, 4))
        M[..., :3, :3] = np.eye(3) + np.where(rev, s, 0.0)[..., None, None] * self._K \
            + np.where(rev, 1.0 - c, 0.0)[..., None, None] * self._K2
        M[..., :3, 3] = np.where(rev, 0.0, th)[..., None] * self._axes
        M[..., 3, 3] = 1.0
        return M

    def poses(self, Q, base=True):
        """Frames 0..n of every chain at joint values Q.

        Parameters
        ----------
        Q : (F, n) array_like
            Joint values, one row per chain.
        base : bool
            True: in the hand frame (frame 0 is the base pose T_b_h); False: in each chain's base frame.

        Returns
        -------
        (n + 1, F, 4, 4) array
            Homogeneous transforms of frames 0..n.
        """
        H_k = self.motions((np.asarray(Q, float) + self.offsets).T) @ self._C
        Hs = np.empty((self.n + 1, self.F, 4, 4))
        Hs[0] = self.H_b if base else np.eye(4)
        for k in range(self.n):
            np.matmul(Hs[k], H_k[k], out=Hs[k + 1])
        return Hs

    def frames(self, Q):
        """Fingertip frames and joint axes and origins, in the hand frame.

        Parameters
        ----------
        Q : (F, n) array_like
            Joint values, one row per chain.

        Returns
        -------
        A_f_h : (F, 3, 3) array
            Fingertip rotations.
        r_f_h : (F, 3) array
            Fingertip origins.
        Z : (F, 3, n) array
            Unit joint axes (columns).
        P : (F, 3, n) array
            Points on the joint axes: the origins of frames 0..n-1.
        """
        Hs = self.poses(Q)
        if self._about_z:
            Z = Hs[:-1, :, :3, 2]
        else:
            Z = np.einsum("kfij,kfj->kfi", Hs[:-1, :, :3, :3], self._axes)
        return Hs[-1, :, :3, :3], Hs[-1, :, :3, 3], Z.transpose(1, 2, 0), Hs[:-1, :, :3, 3].transpose(1, 2, 0)

    def jacobian(self, Z, P, p_h):
        """Point Jacobians of points fixed to the fingertips: revolute ``z_k x (p - p_k)`` and ``z_k``, prismatic
        ``z_k`` and 0.

        Parameters
        ----------
        Z : (F, 3, n) array
            Joint axes from :meth:`frames`.
        P : (F, 3, n) array
            Joint origins from :meth:`frames`.
        p_h : (F, 3) array_like
            The points in the hand frame.

        Returns
        -------
        J_v : (F, 3, n) array
            Linear velocity columns.
        J_w : (F, 3, n) array
            Angular velocity columns.
        """
        J_v = cross_columns(Z, np.asarray(p_h, float)[:, :, None] - P)
        if not self._prismatic.any():
            return J_v, Z
        pm = self._prismatic.T[:, None, :]
        return np.where(pm, Z, J_v), np.where(pm, 0.0, Z)


_I1, _I2 = np.array([1, 2, 0]), np.array([2, 0, 1])     # index arrays: a list would be converted per call


def cross_columns(Z, D):
    """Column-wise cross products over a batch (either argument broadcasts against the other).

    Parameters
    ----------
    Z, D : (F, 3, n) array
        Two stacks of column vectors.

    Returns
    -------
    (F, 3, n) array
        Z[:, :, k] x D[:, :, k] for every chain and column.
    """
    return Z[:, _I1] * D[:, _I2] - Z[:, _I2] * D[:, _I1]
