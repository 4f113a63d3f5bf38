"""All fingers of a hand at once (section 3.3): the rolling rates M'_i^+ R'_i V and the contact states of
every finger from stacked arrays, the same numbers as :class:`kdh_kb.motion.rolling.RollingContact`'s
finger-by-finger evaluation (tests hold the two together).
"""
from __future__ import annotations

import numpy as np

from kdh_kb.errors import KdhError
from kdh_kb.math.rigid import skew
from kdh_kb.math.surfaces import BoxFace, Cylinder, Plane, Sphere
from kdh_kb.motion.rolling import left_inverse_solve


class RollingHand:
    """All fingers of a hand at once: the same M'_i and R'_i V as :meth:`RollingContact.rate`, evaluated
    for every finger with stacked arrays (one numpy call serves all fingers), then one batched solve.

    Needs every finger to have the same number of joints and a spherical tip (radius > 0); use
    :func:`batchable` to check.  The object surfaces are evaluated finger by finger (they may differ).
    """

    def __init__(self, contacts):
        if not batchable(contacts):
            raise KdhError("a RollingHand needs fingers with the same number of joints and spherical tips")
        self.contacts = list(contacts)
        f0 = contacts[0].finger
        self.jno = f0.jno
        fs = [rc.finger for rc in contacts]
        self.A_b = np.stack([f.A_b_h for f in fs])
        self.r_b = np.stack([f.r_b_h for f in fs])
        dh = np.array([[(np.cos(j.alpha), np.sin(j.alpha), j.a, j.d, j.offset) for j in f.joints] for f in fs])
        self.off = dh[:, :, 4]
        self._off_eta = np.concatenate([self.off, np.zeros((len(fs), 2))], axis=1)
        # the homogeneous chain of :meth:`_chain`: base pose (F, 4, 4), the constant part Tz(d) Tx(a) Rx(alpha)
        # of every joint (jno, F, 4, 4) and the fixed entries of Rz(th)
        F, j = len(fs), self.jno
        self._H_b = np.zeros((F, 4, 4))
        self._H_b[:, :3, :3], self._H_b[:, :3, 3], self._H_b[:, 3, 3] = self.A_b, self.r_b, 1.0
        ca, sa, a, d = (dh[:, :, k].T for k in range(4))
        C = np.zeros((j, F, 4, 4))
        C[..., 0, 0], C[..., 0, 3], C[..., 3, 3] = 1.0, a, 1.0
        C[..., 1, 1], C[..., 1, 2], C[..., 2, 1], C[..., 2, 2], C[..., 2, 3] = ca, -sa, sa, ca, d
        self._dh_const = C
        self._Rz_template = np.zeros((j, F, 4, 4))
        self._Rz_template[..., 2, 2] = self._Rz_template[..., 3, 3] = 1.0
        self.rho = np.array([f.tip_radius for f in fs])
        offs = [rc.x_offset for rc in contacts]     # the task's x_axis turn of each object contact frame
        self.x_turn = None if not any(offs) else np.array(
            [[[np.cos(o), -np.sin(o), 0.0], [np.sin(o), np.cos(o), 0.0], [0.0, 0.0, 1.0]] for o in offs])
        self.c_t = np.stack([f.tip_center for f in fs])
        self._last_key, self._last = None, None     # memo of :meth:`_geometry`

    def _geometry(self, X):
        """:meth:`_chain` and :func:`surface_stack` at the states X (F, jno + 4), kept for the last X:
        a step's checks (:meth:`contact_states`) and the next RK4 step's first evaluation (:meth:`rates`)
        ask for the same states.  The arrays are shared, callers must not write to them."""
        key = X.tobytes()                              # X is float (F, jno + 4): its bytes are its values
        if key != self._last_key:
            self._last_key = None                      # no stale hit if an evaluation raises
            self._last = self._chain(X) + surface_stack(self.contacts, X[:, self.jno + 2:])
            self._last_key = key
        return self._last

    def _chain(self, X):
        """Stacked kinematics of all fingers: A_f_h, r_f_h, joint axes Z and origins P (F, 3, jno), the tip
        normal n_t_f and J_nt (unit sphere), r_t_h (f origin to the contact, hand axes), n_t_h, A_f_h J_nt."""
        F, j = len(X), self.jno
        # the joint angles (joint-major, so H_k[k] is contiguous) and the tip parameters in one cos and sin
        th = (X[:, :j + 2] + self._off_eta).T          # (jno + 2, F); + 0 leaves eta as it is
        cos, sin = np.cos(th), np.sin(th)
        ct, st = cos[:j], sin[:j]
        # every frame k-1 -> k at once as a homogeneous transform Rz(th) [Tz(d) Tx(a) Rx(alpha)]
        # (jno, F, 4, 4); the bracket is constant, and its zeros and ones make the product exact
        Rz = self._Rz_template.copy()
        Rz[..., 0, 0], Rz[..., 0, 1], Rz[..., 1, 0], Rz[..., 1, 1] = ct, -st, st, ct
        H_k = Rz @ self._dh_const
        H = self._H_b
        Z = np.empty((F, 3, j))
        P = np.empty((F, 3, j))
        for k in range(j):
            Z[:, :, k] = H[:, :3, 2]
            P[:, :, k] = H[:, :3, 3]
            H = H @ H_k[k]
        A, r = H[:, :3, :3], H[:, :3, 3]
        c1, s1, c2, s2 = cos[j], sin[j], cos[j + 1], sin[j + 1]
        n_t_f = np.empty((F, 3))
        n_t_f[:, 0], n_t_f[:, 1], n_t_f[:, 2] = c2 * c1, c2 * s1, s2
        J_nt = np.zeros((F, 3, 2))
        J_nt[:, 0, 0], J_nt[:, 0, 1] = -c2 * s1, -s2 * c1
        J_nt[:, 1, 0], J_nt[:, 1, 1] = c2 * c1, -s2 * s1
        J_nt[:, 2, 1] = c2
        r_t_h = (A @ (self.c_t + self.rho[:, None] * n_t_f)[:, :, None])[:, :, 0]
        n_t_h = (A @ n_t_f[:, :, None])[:, :, 0]
        return A, r, Z, P, n_t_f, J_nt, r_t_h, n_t_h

    def contact_states(self, X, r_o_h, A_o_h):
        """Per finger what a motion step reports and checks: q, eta, xi, the contact Jacobian J_c (3, jno),
        J_w and both stacked (J, (6, jno)), the object contact point (hand frame), the residuals
        |p_tip - p_obj| and |n_t + n_o|, the contact angle gamma, the object contact frame A_oi_o, cond(J_c)
        and det(J_c).  The same numbers as :meth:`RollingContact.contact_state`, stacked over the fingers."""
        X = np.asarray(X, dtype=float)
        j = self.jno
        A, r, Z, P, n_t_f, J_nt, r_t_h, n_t_h, p_o, n_o, J_ro, _ = self._geometry(X)
        J_c = _batch_cross(Z, (r + r_t_h)[:, :, None] - P)
        p_tip = r + r_t_h
        p_obj = r_o_h + p_o @ A_o_h.T
        n_o_h = n_o @ A_o_h.T
        A_oi_o = _batch_gauss_frames(n_o, J_ro)
        x_t_f = _batch_tangent_x(n_t_f, J_nt)   # of the tip's frame only the x axis is needed
        if A_oi_o is None or x_t_f is None:   # a pole of a parametrisation: the careful per-finger frames
            A_oi_o = np.array([rc.object_contact_frame(x[j + 2:]) for rc, x in zip(self.contacts, X)])
            x_t_f = np.array([rc.tip_contact_frame(x[j:j + 2])[:, 0] for rc, x in zip(self.contacts, X)])
        elif self.x_turn is not None:
            A_oi_o = A_oi_o @ self.x_turn
        x_t = (A @ x_t_f[:, :, None])[:, :, 0]
        x_o = A_oi_o[:, :, 0] @ A_o_h.T
        gamma = np.arctan2(np.einsum("fi,fi->f", _batch_cross(x_t[:, :, None], x_o[:, :, None])[:, :, 0], n_t_h),
                           np.einsum("fi,fi->f", x_t, x_o))
        pos = np.linalg.norm(p_tip - p_obj, axis=1)
        nrm = np.linalg.norm(n_t_h + n_o_h, axis=1)
        sv = np.linalg.svd(J_c, compute_uv=False)
        det = np.linalg.det(J_c) if j == 3 else [None] * len(X)
        J = np.concatenate([J_c, Z], axis=1)
        out = []
        for i, x in enumerate(X):
            out.append({"q": x[:j], "eta": x[j:j + 2], "xi": x[j + 2:], "J_c": J_c[i], "Jw": Z[i], "J": J[i],
                        "p_obj_h": p_obj[i],
                        "pos": float(pos[i]), "nrm": float(nrm[i]), "gamma": float(gamma[i]), "A_oi_o": A_oi_o[i],
                        "cond": float(sv[i, 0] / sv[i, -1]) if sv[i, -1] > 0 else float("inf"),
                        "det": None if det[i] is None else float(det[i])})
        return out

    def rates(self, X, r_o_h, A_o_h, twist):
        """States (F, jno + 4) -> rates (F, jno + 4) for the object pose and twist."""
        X = np.asarray(X, dtype=float)
        F, j = len(X), self.jno
        A, r, Z, P, n_t_f, J_nt, r_t_h, n_t_h, p_o, n_o, J_ro, J_no = self._geometry(X)
        AJn = A @ J_nt
        # J_v - S(r_t) J_w = z_k x (p_contact - p_k) and -S(n_t) J_w = z_k x n_t: both in one cross product
        D2 = np.empty((F, 3, 2, j))
        D2[:, :, 0] = (r + r_t_h)[:, :, None] - P
        D2[:, :, 1] = n_t_h[:, :, None]
        C = _batch_cross(Z[:, :, None, :], D2)
        M = np.zeros((F, 9, j + 5))        # [M' | b]: M'^T [M' | b] gives M'^T M' and M'^T b in one product
        M[:, 0:3, :j] = C[:, :, 0]
        M[:, 3:6, j:j + 2] = self.rho[:, None, None] * AJn
        M[:, 3:6, j + 2:j + 4] = -(A_o_h @ J_ro)
        M[:, 6:9, :j] = C[:, :, 1]
        M[:, 6:9, j:j + 2] = AJn
        M[:, 6:9, j + 2:j + 4] = A_o_h @ J_no
        # right-hand sides v + w x r_oi (= v - S(A r_oi) w) and n_o x w (= S(A n_o) w), hand frame:
        # w x (A_o_h p) = (S(w) A_o_h) p, one product for all fingers
        SA = skew(twist[3:]) @ A_o_h
        M[:, 0:3, -1] = twist[:3] + p_o @ SA.T
        M[:, 6:9, -1] = -(n_o @ SA.T)
        Mt = np.swapaxes(M[:, :, :-1], 1, 2)
        normal = Mt @ M
        try:
            return np.linalg.solve(normal[:, :, :-1], normal[:, :, -1:])[:, :, 0]
        except np.linalg.LinAlgError:
            return np.stack([left_inverse_solve(Mi[:, :-1], Mi[:, -1]) for Mi in M])


def surface_stack(contacts, U):
    """Points, normals, J_r, J_n of the object surfaces at the parameters U (F, 2): (F, 3), (F, 3),
    (F, 3, 2), (F, 3, 2).  One vectorised evaluation when every contact lies on the same cylinder, sphere,
    plane or box face (the formulas of :mod:`kdh_kb.math.surfaces`); finger by finger otherwise."""
    surf = contacts[0].surface
    F = len(U)
    if all(rc.surface is surf for rc in contacts) and type(surf) in (Cylinder, Sphere, Plane, BoxFace):
        u1, u2 = U[:, 0], U[:, 1]
        Jn = np.zeros((F, 3, 2))
        if type(surf) is Cylinder:
            c, s = np.cos(u1), np.sin(u1)
            n = np.zeros((F, 3))
            n[:, 0], n[:, 1] = c, s
            p = np.empty((F, 3))
            p[:, 0], p[:, 1], p[:, 2] = surf.radius * c, surf.radius * s, u2
            Jr = np.zeros((F, 3, 2))
            Jr[:, 0, 0], Jr[:, 1, 0], Jr[:, 2, 1] = -surf.radius * s, surf.radius * c, 1.0
            Jn[:, 0, 0], Jn[:, 1, 0] = -s, c
            return p, n, Jr, Jn
        if type(surf) is Sphere:
            c1, s1, c2, s2 = np.cos(u1), np.sin(u1), np.cos(u2), np.sin(u2)
            n = np.stack([c2 * c1, c2 * s1, s2], axis=1)
            Jn[:, 0, 0], Jn[:, 0, 1] = -c2 * s1, -s2 * c1
            Jn[:, 1, 0], Jn[:, 1, 1] = c2 * c1, -s2 * s1
            Jn[:, 2, 1] = c2
            return surf.radius * n, n, surf.radius * Jn, Jn
        # plane or box face: constant normal and J_r, points affine in u
        n0, J0 = surf.normal(U[0]), surf.jacobian_point(U[0])
        p0 = surf.point(np.zeros(2))
        return p0 + U @ J0.T, np.broadcast_to(n0, (F, 3)), np.broadcast_to(J0, (F, 3, 2)), Jn
    obj = [(rc.surface.point(u), rc.surface.normal(u), rc.surface.jacobian_point(u), rc.surface.jacobian_normal(u))
           for rc, u in zip(contacts, U)]
    return tuple(np.array([o[k] for o in obj]) for k in range(4))


def batchable(contacts):
    """True when :class:`RollingHand` can take these contacts."""
    return bool(contacts) and all(rc.finger.jno == contacts[0].finger.jno and not rc.point_tip
                                  and rc.model == "PF" and rc.finger.is_dh for rc in contacts)


_I1, _I2 = np.array([1, 2, 0]), np.array([2, 0, 1])     # index arrays: a list would be converted per call


def _batch_tangent_x(n, J):
    """x axes (F, 3) of the Gauss frames of :func:`_batch_gauss_frames`; None at a pole."""
    x = J[:, :, 0] - np.einsum("fi,fi->f", J[:, :, 0], n)[:, None] * n
    norm = np.linalg.norm(x, axis=1)
    if (norm < 1e-12).any():
        return None
    return x / norm[:, None]


def _batch_gauss_frames(n, J):
    """Gauss frames (F, 3, 3) from normals n (F, 3) and J_r (F, 3, 2) as :meth:`Surface.frame` builds them
    (x = dr/du1 in the tangent plane); None when a first parameter line degenerates (a pole)."""
    x = _batch_tangent_x(n, J)
    if x is None:
        return None
    A = np.empty((len(n), 3, 3))
    A[:, :, 0], A[:, :, 1], A[:, :, 2] = x, _batch_cross(n[:, :, None], x[:, :, None])[:, :, 0], n
    return A


def _batch_cross(Z, D):
    """Column-wise cross products over a batch: Z (F, 3, n) x D (F, 3, n) (either broadcasts), (F, 3, n)."""
    return Z[:, _I1] * D[:, _I2] - Z[:, _I2] * D[:, _I1]
