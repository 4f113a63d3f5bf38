"""All fingers of a hand at once (section 3.3): the rolling rates M'_i^+ R'_i V and the contact states of
every finger from stacked arrays, the same numbers as :class:`kdh_kb.motion.rolling.RollingContact`'s
finger-by-finger evaluation (tests hold the two together).
"""
from __future__ import annotations

import numpy as np

from kdh_kb.errors import KdhError
from kdh_kb.math.rigid import skew
from kdh_kb.math.surfaces import gauss_frames, gauss_x
from kdh_kb.models.chain import ChainStack, cross_columns
from kdh_kb.motion.rolling import UNIT_SPHERE
from kdh_kb.motion.rolling_math import left_inverse_solve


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
        self.chain = ChainStack(fs)       # the fingers' kinematics, stacked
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
        j = self.jno
        A, r, Z, P = self.chain.frames(X[:, :j])
        _, n_t_f, _, J_nt = UNIT_SPHERE.evaluate(X[:, j:j + 2])
        r_t_h = (A @ (self.c_t + self.rho[:, None] * n_t_f)[:, :, None])[:, :, 0]
        n_t_h = (A @ n_t_f[:, :, None])[:, :, 0]
        return A, r, Z, P, n_t_f, J_nt, r_t_h, n_t_h

    def contact_states(self, X, r_o_h, A_o_h):
        """Per finger what a motion step reports and checks, the same numbers as
        :meth:`RollingContact.contact_state`, stacked over the fingers.

        Parameters
        ----------
        X : (F, jno + 4) array_like
            The fingers' states, one row each.
        r_o_h, A_o_h : (3,) array, (3, 3) array
            Object pose, hand frame.

        Returns
        -------
        list of dict
            One per finger: ``q``, ``eta``, ``xi``, ``J_c`` (3, jno), ``Jw`` (3, jno), ``J`` (6, jno),
            ``p_obj_h`` (hand frame), ``r_oi_o`` (object frame), the residuals ``pos`` = |p_tip - p_obj| and
            ``nrm`` = |n_t + n_o|, the contact angle ``gamma``, ``A_oi_o``, ``cond`` = cond(J_c) and ``det`` =
            det(J_c) (None unless jno = 3).
        """
        X = np.asarray(X, dtype=float)
        j = self.jno
        A, r, Z, P, n_t_f, J_nt, r_t_h, n_t_h, p_o, n_o, J_ro, _ = self._geometry(X)
        J_c = cross_columns(Z, (r + r_t_h)[:, :, None] - P)
        p_tip = r + r_t_h
        p_obj = r_o_h + p_o @ A_o_h.T
        n_o_h = n_o @ A_o_h.T
        A_oi_o = gauss_frames(n_o, J_ro)
        if self.x_turn is not None:
            A_oi_o = A_oi_o @ self.x_turn
        x_t_f = gauss_x(n_t_f, J_nt)   # of the tip's frame only the x axis is needed
        x_t = (A @ x_t_f[:, :, None])[:, :, 0]
        x_o = A_oi_o[:, :, 0] @ A_o_h.T
        gamma = np.arctan2(np.einsum("fi,fi->f", cross_columns(x_t[:, :, None], x_o[:, :, None])[:, :, 0], n_t_h),
                           np.einsum("fi,fi->f", x_t, x_o))
        pos = np.linalg.norm(p_tip - p_obj, axis=1)
        nrm = np.linalg.norm(n_t_h + n_o_h, axis=1)
        sv = np.linalg.svd(J_c, compute_uv=False)
        det = np.linalg.det(J_c) if j == 3 else [None] * len(X)
        J = np.concatenate([J_c, Z], axis=1)
        out = []
        for i, x in enumerate(X):
            out.append({"q": x[:j], "eta": x[j:j + 2], "xi": x[j + 2:], "J_c": J_c[i], "Jw": Z[i], "J": J[i],
                        "p_obj_h": p_obj[i], "r_oi_o": p_o[i],
                        "pos": float(pos[i]), "nrm": float(nrm[i]), "gamma": float(gamma[i]), "A_oi_o": A_oi_o[i],
                        "cond": float(sv[i, 0] / sv[i, -1]) if sv[i, -1] > 0 else float("inf"),
                        "det": None if det[i] is None else float(det[i])})
        return out

    def rates(self, X, r_o_h, A_o_h, twist):
        """The rolling rates M'_i^+ R'_i V of every finger, in one batched solve of the normal equations.

        Parameters
        ----------
        X : (F, jno + 4) array_like
            States.
        r_o_h, A_o_h : (3,) array, (3, 3) array
            The object's pose.
        twist : (6,) array
            Object twist (v, w), hand frame.

        Returns
        -------
        (F, jno + 4) array
            The states' time derivatives.
        """
        X = np.asarray(X, dtype=float)
        F, j = len(X), self.jno
        A, r, Z, P, n_t_f, J_nt, r_t_h, n_t_h, p_o, n_o, J_ro, J_no = self._geometry(X)
        AJn = A @ J_nt
        # J_v - S(r_t) J_w = z_k x (p_contact - p_k) and -S(n_t) J_w = z_k x n_t: both in one cross product
        D2 = np.empty((F, 3, 2, j))
        D2[:, :, 0] = (r + r_t_h)[:, :, None] - P
        D2[:, :, 1] = n_t_h[:, :, None]
        C = cross_columns(Z[:, :, None, :], D2)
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
    """Points, normals, J_r and J_n of the object surfaces at the parameters U.  One evaluation of the surface's
    formulas for all fingers when every contact lies on the same surface (:mod:`kdh_kb.math.surfaces` takes
    stacked parameters); finger by finger otherwise.

    Parameters
    ----------
    contacts : list of RollingContact
    U : (F, 2) array
        Object surface parameters xi, one row per contact.

    Returns
    -------
    r : (F, 3) array
    n : (F, 3) array
    J_r : (F, 3, 2) array
    J_n : (F, 3, 2) array
        All in the object frame.
    """
    surf = contacts[0].surface
    if all(rc.surface is surf for rc in contacts):
        return surf.evaluate(U)
    obj = [rc.surface.evaluate(u) for rc, u in zip(contacts, U)]
    return tuple(np.array([o[k] for o in obj]) for k in range(4))


def batchable(contacts):
    """True when :class:`RollingHand` can take these contacts: at least one, all PF on sphere tips of DH
    fingers with one number of joints.

    Parameters
    ----------
    contacts : sequence of RollingContact

    Returns
    -------
    bool
    """
    return bool(contacts) and all(rc.finger.jno == contacts[0].finger.jno and not rc.point_tip
                                  and rc.model == "PF" and rc.finger.is_dh for rc in contacts)
