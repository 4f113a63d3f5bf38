"""Grasp statics of section 4: grip matrix G, right inverse G*, null matrix N, D, f = f_p + N lambda.

Conventions (guide section 2): contact forces per contact in its frame oi, pushing f_z < 0;
``G f = w_o = -w_ext`` (the contact forces balance the external wrench on the object, object frame);
``tau = D f`` are the joint torques the motors must give.

Null basis.  For three non-collinear PF contacts we use the paper's triangle basis: column j is a unit
squeezing pair along edge j, edges ordered (1,2), (2,3), (3,1), so lambda_j is the squeezing force in
mN between those two contacts.  Otherwise an orthonormal basis of null(G) (rank tolerance
``RANK_RTOL * sigma_max``) that depends only on the null space, not on the particular singular vectors
LAPACK returns (``canonical_null_basis``).

A moving grasp (section 6.2: "D_i actualised in each motion step") is :meth:`Grasp.moved`: the same
contacts at new points and frames, the same fingers at new joint angles, G, N and D computed anew.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from kdh_kb.errors import GraspError
from kdh_kb.math.rigid import check_rotation, check_vector3, skew, wrench_transform
from kdh_kb.models.contact import CMOD, check_model, contact_matrix

RANK_RTOL = 1e-9
PIVOT_RTOL = 1e-9    # force components whose projections onto null(G) are this close in length count as equal
TRIANGLE_EDGES = ((0, 1), (1, 2), (2, 0))
_Q = {model: contact_matrix(model) for model in CMOD}     # Q_i per model, built once
for _q in _Q.values():
    _q.flags.writeable = False


def pseudo_inverse(M, rtol, svd=None):
    """The Moore-Penrose pseudo-inverse ``M* = V_r S_r^{-1} U_r^T`` over the r singular values above
    ``rtol * s_max``, from the SVD ``(U, s, V^T)`` of M (full or reduced) when the caller has it.

    Parameters
    ----------
    M : (p, q) array
    rtol : float
    svd : tuple of (p, p or k), (k,), (q or k, q) arrays, k = min(p, q), optional

    Returns
    -------
    (q, p) array
    """
    u, s, vt = np.linalg.svd(M, full_matrices=False) if svd is None else svd
    r = int(np.sum(s > rtol * s[0])) if s.size else 0
    return vt[:r].T @ (u[:, :r].T / s[:r, None])


def canonical_null_basis(N):
    """The orthonormal basis of the span of N that depends only on that span: ``N_c = N polar(N_S^T)``.

    S are ndim force components (rows) chosen from the projector ``P = N N^T`` alone, by pivoted
    Gram-Schmidt on the rows of N: each time the row with the longest residual, the first (lowest
    index) of those within ``PIVOT_RTOL`` of the longest, so that round-off cannot swap equal rows.
    ``polar(M)`` is the orthogonal factor of M.  Then ``N_c[S]`` is symmetric positive definite, which
    fixes order and signs: ``N_c`` is the symmetric (Loewdin) orthonormalisation of the projections
    ``P e_s`` (s in S, ascending) of the coordinate axes onto the span, i.e. ``P[:, S] P[S, S]^{-1/2}``.
    For any orthogonal Q, ``N Q`` gives the same ``N_c`` (``polar(Q^T M) = Q^T polar(M)``); the pivoting
    keeps ``N_S`` well conditioned (its smallest singular value is that of the pivoted residuals).

    Parameters
    ----------
    N : (m, ndim) array with orthonormal columns

    Returns
    -------
    N_c : (m, ndim) array with orthonormal columns, the same span

    Examples
    --------
    >>> import numpy as np
    >>> N = np.array([[1.0], [-1.0]]) / np.sqrt(2.0)
    >>> canonical_null_basis(-N).ravel().round(4).tolist()
    [0.7071, -0.7071]
    """
    u, _, vt = np.linalg.svd(N[null_pivots(N)].T)
    return N @ (u @ vt)


def null_pivots(N):
    """The rows S of ``canonical_null_basis``, by pivoted Gram-Schmidt on the rows of N (ascending).

    Parameters
    ----------
    N : (m, ndim) array with orthonormal columns

    Returns
    -------
    S : list of ndim int, ascending
    """
    residual, S = N.copy(), []
    for _ in range(N.shape[1]):
        length2 = np.einsum("ij,ij->i", residual, residual)
        i = int(np.flatnonzero(length2 >= (1.0 - PIVOT_RTOL) * length2.max())[0])
        S.append(i)
        q = residual[i] / np.sqrt(length2[i])
        residual = residual - np.outer(residual @ q, q)
    return sorted(S)


def torque_submatrix(J_c, A_oi_h, model):
    """D_i = J_c^T diag(A_oi_h, A_oi_h) Q_i (section 4.2): contact force components to joint torques.

    Parameters
    ----------
    J_c : (6, jno) geometric Jacobian (linear rows, then angular) of the finger point at the contact, hand frame
    A_oi_h : (3, 3) contact frame oi in the hand frame
    model : str, the contact model (P, PF, SF)

    Returns
    -------
    (jno, cmod) array
    """
    Q = _Q[model]
    return J_c[:3].T @ (A_oi_h @ Q[:3]) + J_c[3:].T @ (A_oi_h @ Q[3:])


@dataclass
class Contact:
    """One contact: where it is on the object, how it transmits force, which finger makes it."""

    model: str
    r_oi_o: np.ndarray           # contact point in the object frame
    A_oi_o: np.ndarray           # contact frame axes in object coordinates; z = outward normal
    mu_t: float = 0.0
    mu_n: float = 0.0
    f_max: float = np.inf
    finger: str | None = None    # finger name in the hand, None for a bare contact
    name: str = ""

    def __post_init__(self):
        check_model(self.model)
        self.r_oi_o = check_vector3(self.r_oi_o, f"contact {self.name} position")
        self.A_oi_o = check_rotation(self.A_oi_o, f"contact {self.name} rotation")

    @property
    def cmod(self):
        """The number of force components this contact transmits (P 1, PF 3, SF 4)."""
        return CMOD[self.model]

    @property
    def normal_o(self):
        """The outward surface normal at the contact, object frame: the z axis of frame oi, (3,)."""
        return self.A_oi_o[:, 2]

    def moved(self, r_oi_o, A_oi_o):
        """This contact at a new point and frame (object frame), without the checks of the constructor: for
        frames orthonormal by construction (the Gauss frames of a surface along a motion, where
        ``check_rotation`` at every step costs a tenth of the step's forces).

        Parameters
        ----------
        r_oi_o : (3,) array, the contact point
        A_oi_o : (3, 3) array, the contact frame's axes

        Returns
        -------
        Contact
        """
        moved = object.__new__(Contact)
        moved.__dict__.update(self.__dict__, r_oi_o=r_oi_o, A_oi_o=A_oi_o)
        return moved


@dataclass
class Grasp:
    """A hand (optional) holding an object at fixed contacts; every matrix of section 4."""

    contacts: list
    hand: object = None                     # kinematics.Hand or None (object-only analysis)
    r_o_h: np.ndarray = field(default_factory=lambda: np.zeros(3))
    A_o_h: np.ndarray = field(default_factory=lambda: np.eye(3))
    joint_angles: dict | None = None        # finger name -> q; computed by IK when None
    null_basis: str = "auto"                # "auto", "triangle" or "svd"

    def __post_init__(self):
        if not self.contacts:
            raise GraspError("a grasp needs at least one contact")
        self.r_o_h = check_vector3(self.r_o_h, "object position")
        self.A_o_h = check_rotation(self.A_o_h, "object rotation")
        sizes = [c.cmod for c in self.contacts]
        offsets = np.concatenate([[0], np.cumsum(sizes)])
        self.slices = [slice(int(a), int(b)) for a, b in zip(offsets[:-1], offsets[1:])]
        self.m = int(offsets[-1])
        self._fingers_of_contacts()
        self.G = self.grip_matrix()
        self.null_space()
        self.D, self.tau_min, self.tau_max, self.joint_slices = self._torque_map()

    @classmethod
    def moved(cls, start, points, frames, r_o_h, A_o_h, joint_angles, jacobians=None):
        """The grasp ``start`` moved: contact i at ``points[i]`` with frame ``frames[i]`` (object frame), the
        object at (r_o_h, A_o_h) (hand frame), the fingers at ``joint_angles``.

        The structure of ``start`` (slices, fingers, torque limits, joint order) is kept; G, the null space and
        D are computed anew.  The contacts' frames are not checked (see :meth:`Contact.moved`).

        Parameters
        ----------
        start : Grasp
        points : (n_contacts, 3) array, or a list of (3,) arrays
        frames : (n_contacts, 3, 3) array, or a list of (3, 3) arrays
        r_o_h : (3,) array
        A_o_h : (3, 3) array
        joint_angles : dict, finger name -> (jno,) joint angles
        jacobians : dict, optional
            finger name -> (6, jno) Jacobian of the finger point at the contact (hand frame), when the caller
            has them: they spare the finger kinematics

        Returns
        -------
        Grasp
        """
        g = object.__new__(cls)
        g.contacts = [c.moved(r, A) for c, r, A in zip(start.contacts, points, frames)]
        g.hand, g.r_o_h, g.A_o_h, g.joint_angles = start.hand, r_o_h, A_o_h, joint_angles
        g.null_basis = start.null_basis
        g.slices, g.m, g.joint_slices = start.slices, start.m, start.joint_slices
        g.tau_min, g.tau_max = start.tau_min, start.tau_max
        g.G = g.grip_matrix()
        g.null_space()
        g.D = np.zeros((len(g.tau_min), g.m))
        jacobians = jacobians or {}
        for c, sl, js in zip(g.contacts, g.slices, g.joint_slices):
            if c.finger is None:
                continue
            J = jacobians.get(c.finger)
            g.D[js, sl] = torque_submatrix(J, g.A_oi_h(c), c.model) if J is not None else \
                g.finger_torque_submatrix(c, g.hand.finger(c.finger), np.asarray(joint_angles[c.finger], float))
        return g

    # --------------------------------------------------------------------------------------------
    def _fingers_of_contacts(self):
        used = [c.finger for c in self.contacts if c.finger is not None]
        if len(set(used)) != len(used):
            raise GraspError(f"each finger makes at most one contact; fingers used: {used}")
        if used and self.hand is None:
            raise GraspError("contacts name fingers but the grasp has no hand")
        if self.hand is not None:
            for c in self.contacts:
                if c.finger is not None:
                    self.hand.finger(c.finger)  # KeyError names the finger

    def contact_point_h(self, c):
        """The contact point of c in the hand frame, ``r_o_h + A_o_h r_oi_o``.

        Parameters
        ----------
        c : Contact
            Its r_oi_o (object frame) is read.

        Returns
        -------
        (3,) array
            r_oi_h (length unit of the task).
        """
        return self.r_o_h + self.A_o_h @ c.r_oi_o

    def A_oi_h(self, c):
        """The contact frame oi of c in the hand frame, ``A_o_h A_oi_o``.

        Parameters
        ----------
        c : Contact
            Its A_oi_o, the contact frame's axes as columns in the object frame, is turned.

        Returns
        -------
        (3, 3) array
            A_oi_h: columns are the contact's tangents and outward normal in the hand frame.
        """
        return self.A_o_h @ c.A_oi_o

    def grip_submatrix(self, c):
        """G_i = T_oi,o Q_i; for PF, Q_i = [I; 0] keeps the force columns [A_oi_o; S(r_oi_o) A_oi_o].

        Parameters
        ----------
        c : Contact
            Its model (which force components it transmits) and frame (A_oi_o, r_oi_o).

        Returns
        -------
        (6, cmod) array
            Maps the contact's force (its frame) to the wrench on the object (object frame).
        """
        if c.model == "PF":
            G_i = np.empty((6, 3))
            G_i[:3] = c.A_oi_o
            G_i[3:] = skew(c.r_oi_o) @ c.A_oi_o
            return G_i
        return wrench_transform(c.A_oi_o, c.r_oi_o) @ _Q[c.model]

    def grip_matrix(self):
        """G = [G_1 ... G_n], the contact forces (contact frames) to the object wrench (object frame).

        Returns
        -------
        (6, m) array
        """
        return np.hstack([self.grip_submatrix(c) for c in self.contacts])

    def null_space(self):
        """Rank and singular values of G (rank tolerance ``RANK_RTOL * s_max``), the pseudo-inverse G* with
        the same tolerance (from the same SVD), the null basis N (the triangle basis, or the canonical basis
        of the SVD's null space) and its pseudo-inverse N*."""
        svd = np.linalg.svd(self.G)      # full U and V (for small G faster than the reduced ones)
        s = svd[1]
        self.rank = int(np.sum(s > RANK_RTOL * s[0]))
        self.singular_values = s
        self.G_pinv = pseudo_inverse(self.G, RANK_RTOL, svd)
        triangle_ok = (len(self.contacts) == 3 and all(c.model == "PF" for c in self.contacts)
                       and self.rank == 6)
        if self.null_basis == "triangle" and not triangle_ok:
            raise GraspError("the triangle null basis needs exactly three non-collinear PF contacts")
        if self.null_basis in ("auto", "triangle") and triangle_ok:
            self.N = self.triangle_basis()
            self.null_kind = "triangle"
        elif self.null_basis in ("auto", "svd"):
            self.N = canonical_null_basis(svd[2][self.rank:].T)
            self.null_kind = "svd"
        else:
            raise GraspError(f"null_basis must be auto, triangle or svd, got {self.null_basis!r}")
        self.ndim = self.N.shape[1]
        # N has full column rank (a basis): N* = (N^T N)^{-1} N^T
        self.N_pinv = np.linalg.solve(self.N.T @ self.N, self.N.T) if self.ndim else np.zeros((0, self.m))

    def triangle_basis(self):
        """The paper's basis: column j squeezes the contacts of edge j with unit forces.

        Returns
        -------
        (m, 3) array
        """
        N = np.zeros((self.m, 3))
        for j, (a, b) in enumerate(TRIANGLE_EDGES):
            ca, cb = self.contacts[a], self.contacts[b]
            u = cb.r_oi_o - ca.r_oi_o
            u = u / np.linalg.norm(u)
            N[self.slices[a], j] = ca.A_oi_o.T @ u      # finger a pushes towards b
            N[self.slices[b], j] = cb.A_oi_o.T @ (-u)   # finger b pushes towards a
        return N

    def _torque_map(self):
        """D = diag(D_i), D_i = J_c^T diag(A_oi_h, A_oi_h) Q_i; J_c the finger Jacobian at the contact."""
        if self.hand is None:
            return np.zeros((0, self.m)), np.zeros(0), np.zeros(0), [slice(0, 0)] * len(self.contacts)
        if self.joint_angles is None:
            self.joint_angles = {}
        blocks, tmin, tmax, jslices, row = [], [], [], [], 0
        for c in self.contacts:
            if c.finger is None:
                jslices.append(slice(row, row))
                continue
            finger = self.hand.finger(c.finger)
            if c.finger not in self.joint_angles:
                self.joint_angles[c.finger] = finger.inverse(self.tip_center_target(c))
            q = np.asarray(self.joint_angles[c.finger], float)
            blocks.append(self.finger_torque_submatrix(c, finger, q))
            tmin.append(finger.tau_min)
            tmax.append(finger.tau_max)
            jslices.append(slice(row, row + finger.jno))
            row += finger.jno
        D = np.zeros((row, self.m))
        for c, sl, js in zip(self.contacts, self.slices, jslices):
            if c.finger is not None:
                D[js, sl] = blocks.pop(0)
        tau_min = np.concatenate(tmin) if tmin else np.zeros(0)
        tau_max = np.concatenate(tmax) if tmax else np.zeros(0)
        return D, tau_min, tau_max, jslices

    def tip_center_target(self, c):
        """Fingertip sphere centre for contact c: on the outward normal, one tip radius off the object.

        Parameters
        ----------
        c : Contact
            A contact made by a finger of the hand (``c.finger`` set).

        Returns
        -------
        (3,) array, hand frame
        """
        finger = self.hand.finger(c.finger)
        return self.contact_point_h(c) + finger.tip_radius * (self.A_oi_h(c)[:, 2])

    def finger_torque_submatrix(self, c, finger, q):
        """D_i of contact c from the finger kinematics at joint angles q.

        Parameters
        ----------
        c : Contact
            Its point and frame in the hand frame, and its model, shape D_i.
        finger : the finger of the hand that makes contact c (``Hand.finger``)
        q : (jno,) array, its joint angles

        Returns
        -------
        (jno, cmod) array
        """
        r_f_h, A_f_h = finger.forward_hand(q)
        point_f = A_f_h.T @ (self.contact_point_h(c) - r_f_h)
        return torque_submatrix(finger.jacobian(q, point_f), self.A_oi_h(c), c.model)

    # --------------------------------------------------------------------------------------------
    def manipulation_force(self, w_ext):
        """f_p = G* w_o = -G* w_ext for external wrench(es).

        Parameters
        ----------
        w_ext : (..., 6) array, object frame

        Returns
        -------
        (..., m) array
        """
        return -np.asarray(w_ext, float) @ self.G_pinv.T

    def contact_force(self, w_ext, lam):
        """f = f_p + N lambda (section 4.3).

        Parameters
        ----------
        w_ext : (..., 6) array, object frame
        lam : (ndim,) or (..., ndim) array

        Returns
        -------
        (..., m) array
        """
        return self.manipulation_force(w_ext) + np.asarray(lam, float) @ self.N.T

    def joint_torques(self, f):
        """tau = D f (section 4.2).

        Parameters
        ----------
        f : (..., m) array
            Contact forces (contact frames), stacked in the grasp's order.

        Returns
        -------
        (..., n_joints) array
            The joint torques (a force at a prismatic joint); shape (..., 0) for a grasp without a hand.
        """
        return np.asarray(f, float) @ self.D.T

    def equilibrium_residual(self, f, w_ext):
        """G f + w_ext, zero when the contact forces balance the external wrench.

        Parameters
        ----------
        f : (..., m) array
        w_ext : (..., 6) array

        Returns
        -------
        (..., 6) array
        """
        return np.asarray(f, float) @ self.G.T + np.asarray(w_ext, float)

    def split(self, f):
        """Per-contact pieces of a stacked contact force vector.

        Parameters
        ----------
        f : (..., m) array
            Any stacked per-contact vector: contact forces, grasp forces f_h or manipulation forces f_p.

        Returns
        -------
        list of (..., cmod_i) arrays
            One per contact, in the grasp's order.
        """
        f = np.asarray(f, float)
        return [f[..., sl] for sl in self.slices]

    def joint_angles_of(self, c):
        """The joint angles of the finger that makes contact c (empty for a bare contact).

        Parameters
        ----------
        c : Contact
            Any contact of the grasp, made by a finger or bare.

        Returns
        -------
        (jno,) array
            In radians; (0,) when c has no finger or the grasp no hand.
        """
        if c.finger is None or self.hand is None:
            return np.zeros(0)
        return np.asarray(self.joint_angles[c.finger], float)
