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

import numpy as np

from kdh_kb.math.rigid import cross3, skew
from kdh_kb.math.surfaces import Sphere, Surface
from kdh_kb.models.kinematics import Finger
from kdh_kb.motion.contact_kinematics import model_rows
from kdh_kb.motion.rk4 import integrate as integrate  # re-exported: the integration is read from here too
from kdh_kb.motion.rk4 import rk4_step as rk4_step
from kdh_kb.motion.rolling_math import contact_angle_rotation, left_inverse_solve, skew_times

HEMISPHERE_COS = 0.0   # the KDH tip is a half sphere about link 3's x axis (paper, section 7)
UNIT_SPHERE = Sphere(1.0)   # the tip normal n_t_f(eta) and J_nt, whatever the radius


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

    @property
    def jno(self):
        """The finger's number of joints."""
        return self.finger.jno

    @property
    def point_tip(self):
        """True for a fingertip of radius 0 (a point: no normal, eta unused)."""
        return self.finger.tip_radius <= 0.0

    def split(self, x):
        """The three parts of a state vector.

        Parameters
        ----------
        x : (jno + 4,) array
            State (q, eta, xi).

        Returns
        -------
        q : (jno,) array
            Joint values.
        eta : (2,) array
            Contact parameters on the tip sphere.
        xi : (2,) array
            Contact parameters on the object surface.
        """
        j = self.jno
        return x[:j], x[j:j + 2], x[j + 2:j + 4]

    # -------------------------------------------------------------------------------------------
    def kinematics(self, q):
        """Fingertip frame pose and the Jacobian of its origin (hand frame), from the finger's chain
        (:class:`kdh_kb.models.chain.ChainStack`).

        Parameters
        ----------
        q : (jno,) array_like
            The finger's joint values (the first jno entries of a state).

        Returns
        -------
        r_f_h : (3,) array
            Origin of the fingertip frame f.
        A_f_h : (3, 3) array
            Rotation of frame f in the hand frame.
        J_v, J_w : (3, jno) array
            Linear and angular velocity Jacobians of the f origin.
        """
        chain = self.finger.chain
        A, r, Z, P = chain.frames(np.asarray(q, float)[None])
        J_v, J_w = chain.jacobian(Z, P, r)
        return r[0], A[0], J_v[0], J_w[0]

    def tip_point_f(self, eta):
        """Contact point on the tip in fingertip coordinates, r_t_f(eta) (the tip centre for a point tip).

        Parameters
        ----------
        eta : (2,) array
            Tip sphere parameters (longitude, latitude).

        Returns
        -------
        (3,) array
        """
        if self.point_tip:
            return self.finger.tip_center.copy()
        return self.finger.tip_center + self.tip.point(eta)

    def geometry(self, x, r_o_h, A_o_h):
        """Every quantity of the contact at state x, in the hand frame unless its name says otherwise.

        Parameters
        ----------
        x : (jno + 4,) array
            State (q, eta, xi).
        r_o_h, A_o_h : (3,) array, (3, 3) array
            Object pose in the hand frame.

        Returns
        -------
        dict
            ``q``, ``eta``, ``xi``; ``r_f_h``, ``A_f_h``, ``Jv``, ``Jw`` (:meth:`kinematics`); ``r_t_f``;
            ``r_oi_o``, ``n_o``, ``J_ro``, ``J_no`` (object surface at xi, object frame); ``p_tip_h``,
            ``p_obj_h`` (the two contact points); ``J_c`` (3, jno), the velocity Jacobian of the tip's contact
            point; for a sphere tip also ``n_t_f``, ``J_rt``, ``J_nt``.
        """
        q, eta, xi = self.split(x)
        r_f_h, A_f_h, Jv, Jw = self.kinematics(q)
        r_t_f = self.tip_point_f(eta)
        r_t_h = A_f_h @ r_t_f                                  # from the f origin, hand axes
        r_oi_o, n_o, J_ro, J_no = self.surface.evaluate(xi)
        g = {
            "q": q, "eta": eta, "xi": xi, "r_f_h": r_f_h, "A_f_h": A_f_h, "Jv": Jv, "Jw": Jw,
            "r_t_f": r_t_f, "r_oi_o": r_oi_o, "n_o": n_o, "J_ro": J_ro, "J_no": J_no,
            "p_tip_h": r_f_h + r_t_h, "p_obj_h": r_o_h + A_o_h @ r_oi_o,
            "J_c": Jv - skew(r_t_h) @ Jw,                       # velocity of the tip's contact point
        }
        if not self.point_tip:
            _, g["n_t_f"], g["J_rt"], g["J_nt"] = self.tip.evaluate(eta)
        return g

    def rolling_matrices(self, x, r_o_h, A_o_h, g=None):
        """The paper's M'_i and R'_i of 3.3 at state x.

        For a point tip the normal rows are zero (there is no tip normal) and the eta columns too.  For P and
        SF contacts the rows of their model (:func:`kdh_kb.motion.contact_kinematics.model_rows`; SF on a
        finger of four joints or more: a tenth row).

        Parameters
        ----------
        x : (jno + 4,) array
            The state at which M' and R' are taken.
        r_o_h, A_o_h : (3,) array, (3, 3) array
            Object pose.
        g : dict, optional
            :meth:`geometry` at x when the caller has it.

        Returns
        -------
        M : (9, jno + 4) or (10, jno + 4) array
            M'_i (rows no-slip, coincidence, normals; a tenth with the SF row).
        R : (9, 6) or (10, 6) array
            R'_i, acting on the object twist (v_o_h, w_o_h).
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

        Parameters
        ----------
        x : (jno + 4,) array
        r_o_h, A_o_h : (3,) array, (3, 3) array
        twist : (6,) array
            Object twist (v_o_h, w_o_h) in the hand frame.

        Returns
        -------
        (jno + 4,) array
            The state's time derivative (eta' = 0 for a point tip).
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
        _, n_t_f, _, J_nt = UNIT_SPHERE.evaluate(x[j:j + 2])
        rho = self.finger.tip_radius
        r_t_h = A_f_h @ (self.finger.tip_center + rho * n_t_f)
        n_t_h = A_f_h @ n_t_f
        r_oi_o, n_o, J_ro, J_no = self.surface.evaluate(x[j + 2:j + 4])
        r_oi_h = A_o_h @ r_oi_o
        n_o_h = A_o_h @ n_o
        AJn = A_f_h @ J_nt
        M = np.zeros((9, j + 4))
        M[0:3, :j] = Jv - skew_times(r_t_h, Jw)
        M[3:6, j:j + 2] = rho * AJn
        M[3:6, j + 2:] = -A_o_h @ J_ro
        M[6:9, :j] = -skew_times(n_t_h, Jw)
        M[6:9, j:j + 2] = AJn
        M[6:9, j + 2:] = A_o_h @ J_no
        v, w = twist[:3], twist[3:]
        b = np.zeros(9)
        b[0:3] = v + cross3(w, r_oi_h)        # I v - S(A r_oi) w
        b[6:9] = cross3(n_o_h, w)             # S(A n_o) w
        return left_inverse_solve(M, b)

    # -------------------------------------------------------------------------------------------
    def initial_state(self, q, r_oi_o, r_o_h, A_o_h):
        """State (q, eta, xi) for joint angles q touching the object point r_oi_o (object frame).

        Parameters
        ----------
        q : (jno,) array_like
            Joint angles that put the tip on the object.
        r_oi_o : (3,) array
            The contact point on the object, object frame.
        r_o_h, A_o_h : (3,) array, (3, 3) array
            Object pose.

        Returns
        -------
        (jno + 4,) array
            eta from the contact point seen from the tip centre (zeros for a point tip), xi from
            ``surface.parameters_of``.
        """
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
        """Position and normal residuals of the contact (hand frame, both 0 in contact).

        Parameters
        ----------
        x : (jno + 4,) array
            A state to check.
        r_o_h, A_o_h : (3,) array, (3, 3) array
            Object pose.
        g : dict, optional
            :meth:`geometry` at x.

        Returns
        -------
        pos : float
            |p_tip - p_obj| (length units).
        nrm : float
            |n_t + n_o| (0 for a point tip).
        """
        g = self.geometry(x, r_o_h, A_o_h) if g is None else g
        pos = float(np.linalg.norm(g["p_tip_h"] - g["p_obj_h"]))
        if self.point_tip:
            return pos, 0.0
        nrm = float(np.linalg.norm(g["A_f_h"] @ g["n_t_f"] + A_o_h @ g["n_o"]))
        return pos, nrm

    def object_contact_frame(self, xi):
        """A_oi_o at xi: the surface's Gauss frame turned by ``x_offset`` about the normal.

        Parameters
        ----------
        xi : (2,) array
            Object surface parameters.

        Returns
        -------
        (3, 3) array
            Columns x, y, z of the contact frame oi in the object frame.
        """
        A = self.surface.frame(xi)
        if self.x_offset:
            c, s = np.cos(self.x_offset), np.sin(self.x_offset)
            A = A @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return A

    def tip_contact_frame(self, eta):
        """A_t_f at eta: the tip sphere's Gauss frame (z = the tip's outward normal); the identity for a point tip.

        Parameters
        ----------
        eta : (2,) array
            Where on the tip.

        Returns
        -------
        (3, 3) array
        """
        if self.point_tip:
            return np.eye(3)
        return self.tip.frame(eta)

    def contact_angle(self, x, r_o_h, A_o_h, g=None, A_oi_o=None):
        """gamma_i and A_oi_ti of 3.4: the angle from x_ti to x_oi about z_ti and the relative rotation.

        Parameters
        ----------
        x : (jno + 4,) array
        r_o_h, A_o_h : (3,) array, (3, 3) array
        g : dict, optional
            The step's :meth:`geometry`, when the caller has it.
        A_oi_o : (3, 3) array, optional
            The object contact frame, when the caller has it.

        Returns
        -------
        gamma : float
            Signed angle (rad).
        A_oi_ti : (3, 3) array
            :func:`contact_angle_rotation` of gamma.
        """
        q, eta, xi = self.split(x)
        A_f_h = self.kinematics(q)[1] if g is None else g["A_f_h"]
        A_ti_h = A_f_h @ self.tip_contact_frame(eta)
        A_oi_h = A_o_h @ (self.object_contact_frame(xi) if A_oi_o is None else A_oi_o)
        x_t, x_o, z_t = A_ti_h[:, 0], A_oi_h[:, 0], A_ti_h[:, 2]
        gamma = float(np.arctan2(cross3(x_t, x_o) @ z_t, x_t @ x_o))
        return gamma, contact_angle_rotation(gamma)

    def contact_state(self, x, r_o_h, A_o_h):
        """What a motion step reports and checks for this finger (see :meth:`RollingHand.contact_states`).

        Parameters
        ----------
        x : (jno + 4,) array
            The finger's state at the step.
        r_o_h, A_o_h : (3,) array, (3, 3) array
            Object pose at the step.

        Returns
        -------
        dict
            ``q``, ``eta``, ``xi``, ``J_c`` (3, jno), ``Jw`` (3, jno), ``J`` (6, jno), ``p_obj_h``, ``pos``,
            ``nrm``, ``gamma``, ``A_oi_o``, ``r_oi_o``, ``cond`` (condition number of J_c) and ``det`` (its
            determinant when square, else None).
        """
        g = self.geometry(x, r_o_h, A_o_h)
        pos, nrm = self.residuals(x, r_o_h, A_o_h, g)
        A_oi_o = self.object_contact_frame(g["xi"])
        gamma, _ = self.contact_angle(x, r_o_h, A_o_h, g, A_oi_o)
        sv = np.linalg.svd(g["J_c"], compute_uv=False)
        J_c = g["J_c"]
        return {"q": g["q"], "eta": g["eta"], "xi": g["xi"], "J_c": J_c, "Jw": g["Jw"],
                "J": np.vstack([J_c, g["Jw"]]), "p_obj_h": g["p_obj_h"], "pos": pos, "nrm": nrm, "gamma": gamma,
                "A_oi_o": A_oi_o, "r_oi_o": g["r_oi_o"],
                "cond": float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf"),
                "det": float(np.linalg.det(J_c)) if J_c.shape[0] == J_c.shape[1] else None}

    def on_hemisphere(self, eta, cos_min=None):
        """True while the tip contact lies on the tip's usable cap (``tip_cos_min``, ``tip_axis``; by default
        the half sphere facing along the fingertip x axis); always for a point tip.

        Parameters
        ----------
        eta : (2,) array
            Tip sphere parameters.
        cos_min : float, optional
            A cap other than ``tip_cos_min``.

        Returns
        -------
        bool
        """
        if self.point_tip:
            return True
        cos_min = self.tip_cos_min if cos_min is None else cos_min
        return bool(self.tip.normal(eta) @ np.asarray(self.tip_axis, float) >= cos_min)

    def ik_joint_angles(self, xi, r_o_h, A_o_h, q0=None):
        """The simple method of 3.2: joint angles putting the tip centre at contact + radius * normal
        for the object contact xi (no rolling: the contact point on the tip is not tracked).

        Parameters
        ----------
        xi : (2,) array
            Object contact parameters.
        r_o_h, A_o_h : (3,) array, (3, 3) array
            The object's pose.
        q0 : (jno,) array_like, optional
            Start of the iterative IK.

        Returns
        -------
        (jno,) array

        Raises
        ------
        UnreachableError
            From :meth:`Finger.inverse`.
        """
        p_h = r_o_h + A_o_h @ self.surface.point(xi)
        n_h = A_o_h @ self.surface.normal(xi)
        return self.finger.inverse(p_h + self.finger.tip_radius * n_h, q0=q0)
