"""The small linear algebra of the rolling equations (:mod:`kdh_kb.motion.rolling`): S(r) J, the paper's
left generalised inverse, the relative rotation of the contact frames of 3.4 and the torque chain of 4.2.
"""
from __future__ import annotations

import numpy as np

from kdh_kb.math.rigid import wrench_transform
from kdh_kb.models.contact import contact_matrix


def skew_times(r, J):
    """S(r) @ J, the cross product of r with every column of J.

    Parameters
    ----------
    r : (3,) array
    J : (3, n) array

    Returns
    -------
    (3, n) array
    """
    x, y, z = r.tolist()
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]]) @ J


def left_inverse_solve(M, b):
    """x = (M^T M)^{-1} M^T b, the paper's left generalised inverse (Gaussian elimination on the normal
    equations, as the paper solves it); falls back to a least-squares SVD solve when M^T M is singular.

    Parameters
    ----------
    M : (k, n) array
        The equations' matrix (k >= n).
    b : (k,) array

    Returns
    -------
    (n,) array
    """
    try:
        return np.linalg.solve(M.T @ M, M.T @ b)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(M, b, rcond=None)[0]


def contact_angle_rotation(gamma):
    """A_oi,ti of 3.4: frame oi in frame ti when the normals are opposite and x_oi is x_ti turned by gamma.

    Parameters
    ----------
    gamma : float
        Contact angle (rad).

    Returns
    -------
    (3, 3) array
        [[c, s, 0], [s, -c, 0], [0, 0, -1]].
    """
    c, s = np.cos(gamma), np.sin(gamma)
    return np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])


def torque_matrix_paper(rc, x, A_oi_ti, model="PF"):
    """D_i = f_J^T T_ti,fi T_oi,ti Q_i (section 4.2), with the Jacobian in fingertip coordinates.

    Used to check that the chain of 3.4/4.2 gives the same torques as the hand-frame D of grasp.py.

    Parameters
    ----------
    rc : RollingContact
    x : (jno + 4,) array
        The finger's state.
    A_oi_ti : (3, 3) array
        Frame oi in the tip contact frame (:func:`contact_angle_rotation`).
    model : str
        Contact model of Q_i.

    Returns
    -------
    (jno, cmod) array
        Joint torques per contact force component.
    """
    q, eta, _ = rc.split(x)
    _, A_f_h, Jv, Jw = rc.kinematics(q)
    J_f = np.vstack([A_f_h.T @ Jv, A_f_h.T @ Jw])              # f_J: twist of the f origin in f axes
    T_t_f = wrench_transform(rc.tip_contact_frame(eta), rc.tip_point_f(eta))
    T_oi_t = wrench_transform(A_oi_ti, np.zeros(3))
    return J_f.T @ T_t_f @ T_oi_t @ contact_matrix(model)
