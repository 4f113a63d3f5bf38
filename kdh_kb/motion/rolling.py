"""Rolling and slipping fingertips (sections 3.2-3.4).

For every finger i the state is ``x_i = (q_i, eta_i, xi_i)``: the joint angles, the contact parameters
on the fingertip surface (eta, in the fingertip frame f_i) and on the object surface (xi, in the
object frame o).  Given the object pose (r_o_h, A_o_h) and twist (v_o_h, w_o_h) (hand frame), the
three constraints of 3.3 - the contact points have the same velocity (point contact with friction:
no slip), the contact points coincide, the normals stay opposite - give nine equations in
``jno_i + 4`` unknowns:

.. math::  M'_i \\, (\\dot q_i, \\dot\\eta_i, \\dot\\xi_i) = R'_i \\, (v_{o,h}, w_{o,h})

    M'_i = \\begin{pmatrix} J_{v,i} - S(A_{f,h} r_t) J_{w,i} & 0 & 0 \\\\
                           0 & A_{f,h} J_{r,t} & -A_{o,h} J_{r,o} \\\\
                           -S(A_{f,h} n_t) J_{w,i} & A_{f,h} J_{n,t} & A_{o,h} J_{n,o} \\end{pmatrix},
    \\quad
    R'_i = \\begin{pmatrix} I_3 & -S(A_{o,h} r_{oi,o}) \\\\ 0 & 0 \\\\ 0 & S(A_{o,h} n_o) \\end{pmatrix}

solved with the left generalised inverse ``(M'^T M')^{-1} M'^T`` (a least-squares solve; the nine
equations are consistent and of rank 7 on the contact manifold: the position and normal rows have one
redundant component each, along the normal) and integrated with the classical Runge-Kutta method
(four evaluations per motion step, as the paper says).

Difference from the printed formulas: the paper writes ``A_{f,h} S(r_t) hw_f``, mixing frames (hw_f is
in hand coordinates); the correct hand-frame term is ``S(A_{f,h} r_t) hw_f = A_{f,h} S(r_t) A_{f,h}^T hw_f``,
which is what we use (the same for the normal rows and for R').

A fingertip of radius 0 is a point: it has no normal, eta is not used (kept at 0) and the rows reduce
to the no-slip and coincidence rows, so xi stays constant - the simple IK method's assumption.

Slipping (3.4): the contact angle gamma_i between the x axes of the tip contact frame t_i and the object
contact frame oi (both Gauss frames of their surfaces, z = outward normal) and the rotation
``A_oi,ti = [[c, s, 0], [s, -c, 0], [0, 0, -1]]``.  We return the signed angle (atan2 about z_ti);
the paper's ``cos^-1`` is its absolute value.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from math import cos, sin

import numpy as np

from kdh_kb.errors import KdhError
from kdh_kb.math.rigid import skew, wrench_transform
from kdh_kb.math.surfaces import BoxFace, Cylinder, Plane, Sphere, Surface
from kdh_kb.models.contact import contact_matrix
from kdh_kb.models.kinematics import Finger
from kdh_kb.motion.contact_kinematics import model_rows

HEMISPHERE_COS = 0.0   # the KDH tip is a half sphere about link 3's x axis (paper, section 7)


@dataclass(frozen=True)
class RollingContact:
    """Static geometry of one finger's contact: the finger, its tip surface, the object surface.

    Parameters
    ----------
    finger : Finger
        The chain; its ``tip_radius`` and ``tip_center`` define the fingertip sphere in frame f.
    surface : Surface
        The object surface the tip touches, in object coordinates.
    name : str
        The contact's name (for messages).
    x_offset : float
        Angle (rad) about the normal from the surface's Gauss frame to the task's contact frame
        (0 unless the task gave an ``x_axis``); kept constant while the contact rolls.
    tip_cos_min, tip_axis : float, (3,)
        The usable part of the tip sphere: the points whose normal n (fingertip frame) has
        ``n . tip_axis >= tip_cos_min`` (default: the KDH's half sphere about the x axis, along link 3).
    model : str
        The contact model (P, PF, SF): which relative motions the rolling equations allow
        (:mod:`kdh_kb.motion.contact_kinematics`; PF: the paper's equations).
    """

    finger: Finger
    surface: Surface
    name: str = ""
    x_offset: float = 0.0
    tip_cos_min: float = HEMISPHERE_COS
    tip_axis: tuple = (1.0, 0.0, 0.0)
    model: str = "PF"
    tip: Surface = field(init=False)

    def __post_init__(self):
        object.__setattr__(self, "tip", Sphere(self.finger.tip_radius))
        dh = self.finger.is_dh
        object.__setattr__(self, "_dh", [(cos(j.alpha), sin(j.alpha), j.a, j.d) for j in self.finger.joints]
                           if dh else None)
        object.__setattr__(self, "_offsets", np.array([j.offset for j in self.finger.joints]))

    @property
    def jno(self):
        return self.finger.jno

    @property
    def point_tip(self):
        return self.finger.tip_radius <= 0.0

    def split(self, x):
        """(q, eta, xi) of a state vector of length jno + 4."""
        j = self.jno
        return x[:j], x[j:j + 2], x[j + 2:j + 4]

    # -------------------------------------------------------------------------------------------
    def kinematics(self, q):
        """(r_f_h, A_f_h, J_v, J_w): fingertip frame pose and the Jacobian of its origin (hand frame).

        The same DH chain as :meth:`Finger.joint_frames` (frame j-1 -> j is Rz(q_j + offset) Tz(d) Tx(a)
        Rx(alpha)), written out with scalar sines and cosines because it runs 12 times per motion step.
        """
        f = self.finger
        if self._dh is None:       # a chain from a robot description: the general joint frames
            J = f.jacobian(q)
            r_f_h, A_f_h = f.forward_hand(q)
            return r_f_h, A_f_h, J[:3], J[3:]
        n = f.jno
        A = f.A_b_h
        r = f.r_b_h
        Z = np.empty((3, n))
        P = np.empty((3, n))
        for j, (th, (ca, sa, a, d)) in enumerate(zip((q + self._offsets).tolist(), self._dh)):
            Z[:, j] = A[:, 2]
            P[:, j] = r
            ct, st = cos(th), sin(th)
            # frame j-1 -> j: Rz(th) Rx(alpha), origin Rz(th) (a, 0, d)
            r = r + A @ np.array([a * ct, a * st, d])
            A = A @ np.array([[ct, -st * ca, st * sa], [st, ct * ca, -ct * sa], [0.0, sa, ca]])
        Jv = _cols_cross(Z, r[:, None] - P)
        return r, A, Jv, Z

    def tip_point_f(self, eta):
        """Contact point on the tip in fingertip coordinates, r_t_f(eta)."""
        if self.point_tip:
            return self.finger.tip_center.copy()
        return self.finger.tip_center + self.tip.point(eta)

    def geometry(self, x, r_o_h, A_o_h):
        """Every quantity of the contact at state x: a dict of hand-frame vectors and Jacobians."""
        q, eta, xi = self.split(x)
        r_f_h, A_f_h, Jv, Jw = self.kinematics(q)
        r_t_f = self.tip_point_f(eta)
        r_t_h = A_f_h @ r_t_f                                  # from the f origin, hand axes
        s = self.surface
        r_oi_o = s.point(xi)
        g = {
            "q": q, "eta": eta, "xi": xi, "r_f_h": r_f_h, "A_f_h": A_f_h, "Jv": Jv, "Jw": Jw,
            "r_t_f": r_t_f, "r_oi_o": r_oi_o, "n_o": s.normal(xi),
            "J_ro": s.jacobian_point(xi), "J_no": s.jacobian_normal(xi),
            "p_tip_h": r_f_h + r_t_h, "p_obj_h": r_o_h + A_o_h @ r_oi_o,
            "J_c": Jv - skew(r_t_h) @ Jw,                       # velocity of the tip's contact point
        }
        if not self.point_tip:
            g["n_t_f"] = self.tip.normal(eta)
            g["J_rt"] = self.tip.jacobian_point(eta)
            g["J_nt"] = self.tip.jacobian_normal(eta)
        return g

    def rolling_matrices(self, x, r_o_h, A_o_h, g=None):
        """The paper's M'_i (9 x (jno+4)) and R'_i (9 x 6) of 3.3 at state x.

        For a point tip the normal rows are zero (there is no tip normal) and the eta columns too.  For P and
        SF contacts the rows of their model (:func:`kdh_kb.motion.contact_kinematics.model_rows`; SF on a
        finger of four joints or more: a tenth row).
        """
        g = self.geometry(x, r_o_h, A_o_h) if g is None else g
        j = self.jno
        A_f_h = g["A_f_h"]
        M = np.zeros((9, j + 4))
        R = np.zeros((9, 6))
        M[0:3, :j] = g["J_c"]
        M[3:6, j + 2:] = -A_o_h @ g["J_ro"]
        R[0:3, :3] = np.eye(3)
        R[0:3, 3:] = -skew(A_o_h @ g["r_oi_o"])
        if not self.point_tip:
            M[3:6, j:j + 2] = A_f_h @ g["J_rt"]
            M[6:9, :j] = -skew(A_f_h @ g["n_t_f"]) @ g["Jw"]
            M[6:9, j:j + 2] = A_f_h @ g["J_nt"]
            M[6:9, j + 2:] = A_o_h @ g["J_no"]
            R[6:9, 3:] = skew(A_o_h @ g["n_o"])
        if self.model != "PF" and not self.point_tip:
            return model_rows(self, g, A_o_h, M, R)
        return M, R

    def rate(self, x, r_o_h, A_o_h, twist):
        """(q', eta', xi') = M'^+ R' (v_o_h, w_o_h): the left generalised inverse (least squares).

        The same M' and R' V as :meth:`rolling_matrices` (tests hold the two together), assembled
        directly because this runs four times per finger and motion step.
        """
        if self.model != "PF" and not self.point_tip:
            M, R = self.rolling_matrices(x, r_o_h, A_o_h)
            return left_inverse_solve(M, R @ twist)
        if self.point_tip:
            M, R = self.rolling_matrices(x, r_o_h, A_o_h)
            M = np.delete(M, np.s_[self.jno:self.jno + 2], axis=1)
            dx = left_inverse_solve(M[:6], R[:6] @ twist)
            return np.concatenate([dx[:self.jno], [0.0, 0.0], dx[self.jno:]])
        j = self.jno
        _, A_f_h, Jv, Jw = self.kinematics(x[:j])
        n_t_f, J_nt = sphere_normal_and_jacobian(float(x[j]), float(x[j + 1]))
        rho = self.finger.tip_radius
        r_t_h = A_f_h @ (self.finger.tip_center + rho * n_t_f)
        n_t_h = A_f_h @ n_t_f
        s = self.surface
        xi = x[j + 2:j + 4]
        r_oi_h = A_o_h @ s.point(xi)
        n_o_h = A_o_h @ s.normal(xi)
        AJn = A_f_h @ J_nt
        M = np.zeros((9, j + 4))
        M[0:3, :j] = Jv - skew_times(r_t_h, Jw)
        M[3:6, j:j + 2] = rho * AJn
        M[3:6, j + 2:] = -A_o_h @ s.jacobian_point(xi)
        M[6:9, :j] = -skew_times(n_t_h, Jw)
        M[6:9, j:j + 2] = AJn
        M[6:9, j + 2:] = A_o_h @ s.jacobian_normal(xi)
        v, w = twist[:3], twist[3:]
        b = np.zeros(9)
        b[0:3] = v + cross3(w, r_oi_h)        # I v - S(A r_oi) w
        b[6:9] = cross3(n_o_h, w)             # S(A n_o) w
        return left_inverse_solve(M, b)

    # -------------------------------------------------------------------------------------------
    def initial_state(self, q, r_oi_o, r_o_h, A_o_h):
        """State (q, eta, xi) for joint angles q touching the object point r_oi_o (object frame)."""
        q = self.finger.check_q(q)
        xi = self.surface.parameters_of(r_oi_o)
        if self.point_tip:
            eta = np.zeros(2)
        else:
            r_f_h, A_f_h, _, _ = self.kinematics(q)
            p_h = r_o_h + A_o_h @ r_oi_o
            eta = self.tip.parameters_of(A_f_h.T @ (p_h - r_f_h) - self.finger.tip_center)
        return np.concatenate([q, eta, xi])

    def residuals(self, x, r_o_h, A_o_h, g=None):
        """(position, normal) residuals: |p_tip - p_obj| and |n_t + n_o| (hand frame, both 0 in contact)."""
        g = self.geometry(x, r_o_h, A_o_h) if g is None else g
        pos = float(np.linalg.norm(g["p_tip_h"] - g["p_obj_h"]))
        if self.point_tip:
            return pos, 0.0
        nrm = float(np.linalg.norm(g["A_f_h"] @ g["n_t_f"] + A_o_h @ g["n_o"]))
        return pos, nrm

    def object_contact_frame(self, xi):
        """A_oi_o at xi: the surface's Gauss frame turned by ``x_offset`` about the normal."""
        A = gauss_frame(self.surface, xi)
        if self.x_offset:
            c, s = np.cos(self.x_offset), np.sin(self.x_offset)
            A = A @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return A

    def tip_contact_frame(self, eta):
        """A_t_f at eta: the tip sphere's Gauss frame (z = the tip's outward normal)."""
        if self.point_tip:
            return np.eye(3)
        return gauss_frame(self.tip, eta)

    def contact_angle(self, x, r_o_h, A_o_h, g=None, A_oi_o=None):
        """(gamma_i, A_oi_ti) of 3.4: the angle from x_ti to x_oi about z_ti and the relative rotation.

        ``g`` (the step's geometry) and ``A_oi_o`` (the object contact frame) when the caller has them."""
        q, eta, xi = self.split(x)
        A_f_h = self.kinematics(q)[1] if g is None else g["A_f_h"]
        A_ti_h = A_f_h @ self.tip_contact_frame(eta)
        A_oi_h = A_o_h @ (self.object_contact_frame(xi) if A_oi_o is None else A_oi_o)
        x_t, x_o, z_t = A_ti_h[:, 0], A_oi_h[:, 0], A_ti_h[:, 2]
        gamma = float(np.arctan2(cross3(x_t, x_o) @ z_t, x_t @ x_o))
        return gamma, contact_angle_rotation(gamma)

    def contact_state(self, x, r_o_h, A_o_h):
        """What a motion step reports and checks for this finger (see :meth:`RollingHand.contact_states`)."""
        g = self.geometry(x, r_o_h, A_o_h)
        pos, nrm = self.residuals(x, r_o_h, A_o_h, g)
        A_oi_o = self.object_contact_frame(g["xi"])
        gamma, _ = self.contact_angle(x, r_o_h, A_o_h, g, A_oi_o)
        sv = np.linalg.svd(g["J_c"], compute_uv=False)
        J_c = g["J_c"]
        return {"q": g["q"], "eta": g["eta"], "xi": g["xi"], "J_c": J_c, "Jw": g["Jw"],
                "J": np.vstack([J_c, g["Jw"]]), "p_obj_h": g["p_obj_h"], "pos": pos, "nrm": nrm, "gamma": gamma,
                "A_oi_o": A_oi_o,
                "cond": float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf"),
                "det": float(np.linalg.det(J_c)) if J_c.shape[0] == J_c.shape[1] else None}

    def on_hemisphere(self, eta, cos_min=None):
        """True while the tip contact lies on the tip's usable cap (``tip_cos_min``, ``tip_axis``; by default
        the half sphere facing along the fingertip x axis)."""
        if self.point_tip:
            return True
        cos_min = self.tip_cos_min if cos_min is None else cos_min
        return bool(self.tip.normal(eta) @ np.asarray(self.tip_axis, float) >= cos_min)

    def ik_joint_angles(self, xi, r_o_h, A_o_h, q0=None):
        """The simple method of 3.2: joint angles putting the tip centre at contact + radius * normal
        for the object contact xi (no rolling: the contact point on the tip is not tracked)."""
        p_h = r_o_h + A_o_h @ self.surface.point(xi)
        n_h = A_o_h @ self.surface.normal(xi)
        return self.finger.inverse(p_h + self.finger.tip_radius * n_h, q0=q0)


def _cols_cross(Z, D):
    """Column-wise cross products Z[:, j] x D[:, j], shape (3, n)."""
    return np.array([Z[1] * D[2] - Z[2] * D[1], Z[2] * D[0] - Z[0] * D[2], Z[0] * D[1] - Z[1] * D[0]])


def sphere_normal_and_jacobian(u1, u2):
    """Unit-sphere normal n(u) and J_n = dn/du (the :class:`Sphere` parametrisation), shapes (3,), (3, 2)."""
    c1, s1, c2, s2 = cos(u1), sin(u1), cos(u2), sin(u2)
    n = np.array([c2 * c1, c2 * s1, s2])
    J = np.array([[-c2 * s1, -s2 * c1], [c2 * c1, -s2 * s1], [0.0, c2]])
    return n, J


def skew_times(r, J):
    """S(r) @ J for a 3-vector r and a (3, n) matrix J."""
    x, y, z = r.tolist()
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]]) @ J


def cross3(a, b):
    """a x b for 3-vectors (numpy's cross costs ~20 us of axis handling on such small arrays)."""
    (a0, a1, a2), (b0, b1, b2) = a.tolist(), b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def gauss_frame(surface, u):
    """The same frame as :meth:`Surface.frame` (x along dr/du1 in the tangent plane, z the normal),
    computed with :func:`cross3`."""
    n = surface.normal(u)
    J = surface.jacobian_point(u)
    x = J[:, 0] - (J[:, 0] @ n) * n
    if x @ x < 1e-24:  # degenerate parameter line (pole): use the second one
        x = J[:, 1] - (J[:, 1] @ n) * n
        x = cross3(x, n)
    x = x / np.sqrt(x @ x)
    return np.column_stack([x, cross3(n, x), n])


def left_inverse_solve(M, b):
    """x = (M^T M)^{-1} M^T b, the paper's left generalised inverse (Gaussian elimination on the normal
    equations, as the paper solves it); falls back to a least-squares SVD solve when M^T M is singular."""
    try:
        return np.linalg.solve(M.T @ M, M.T @ b)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(M, b, rcond=None)[0]


def contact_angle_rotation(gamma):
    """A_oi,ti of 3.4: frame oi in frame ti when the normals are opposite and x_oi is x_ti turned by gamma."""
    c, s = np.cos(gamma), np.sin(gamma)
    return np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])


def torque_matrix_paper(rc, x, A_oi_ti, model="PF"):
    """D_i = f_J^T T_ti,fi T_oi,ti Q_i (section 4.2), with the Jacobian in fingertip coordinates.

    Used to check that the chain of 3.4/4.2 gives the same torques as the hand-frame D of grasp.py.
    """
    q, eta, _ = rc.split(x)
    _, A_f_h, Jv, Jw = rc.kinematics(q)
    J_f = np.vstack([A_f_h.T @ Jv, A_f_h.T @ Jw])              # f_J: twist of the f origin in f axes
    T_t_f = wrench_transform(rc.tip_contact_frame(eta), rc.tip_point_f(eta))
    T_oi_t = wrench_transform(A_oi_ti, np.zeros(3))
    return J_f.T @ T_t_f @ T_oi_t @ contact_matrix(model)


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


def rk4_step(contacts, X, pose_rate, t, h):
    """One classical Runge-Kutta step for all fingers.

    Parameters
    ----------
    contacts : list of RollingContact, or a RollingHand (all fingers in one evaluation)
    X : list of (jno_i + 4,) arrays, the states at time t
    pose_rate : callable t -> (r_o_h, A_o_h, twist (6,))
    t, h : float, the time and the step

    Returns the list of states at t + h.
    """
    if isinstance(contacts, RollingHand):
        X = np.asarray(X)

        def f(tt, XX):
            r, A, V = pose_rate(tt)
            return contacts.rates(XX, r, A, V)

        k1 = f(t, X)
        k2 = f(t + h / 2, X + h / 2 * k1)
        k3 = f(t + h / 2, X + h / 2 * k2)
        k4 = f(t + h, X + h * k3)
        return list(X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4))

    def f(tt, XX):
        r, A, V = pose_rate(tt)
        return [rc.rate(x, r, A, V) for rc, x in zip(contacts, XX)]

    k1 = f(t, X)
    k2 = f(t + h / 2, [x + h / 2 * k for x, k in zip(X, k1)])
    k3 = f(t + h / 2, [x + h / 2 * k for x, k in zip(X, k2)])
    k4 = f(t + h, [x + h * k for x, k in zip(X, k3)])
    return [x + h / 6 * (a + 2 * b + 2 * c + d) for x, a, b, c, d in zip(X, k1, k2, k3, k4)]


def integrate(contacts, X0, pose_rate, t0, t1, steps):
    """Integrate from t0 to t1 in ``steps`` RK4 steps; returns the list of state lists (steps + 1)."""
    if steps < 1:
        raise KdhError(f"rolling integration needs at least one step, got {steps}")
    h = (t1 - t0) / steps
    out = [list(X0)]
    X = list(X0)
    for k in range(steps):
        X = rk4_step(contacts, X, pose_rate, t0 + k * h, h)
        out.append(X)
    return out
