"""Rolling per contact model: the rows the P and SF contacts change in the paper's PF equations of 3.3.

The paper's nine equations ``M' (q', eta', xi') = R' (v, w)`` are those of a point contact with friction:
the material points of tip and object have the same velocity (no slip), the contact points coincide and
the normals stay opposite; the relative spin about the normal is free.  The other contact models of 4.1
constrain the relative motion differently:

- SF (soft finger): no slip *and* no relative spin about the normal, ``n . (J_w q' - w) = 0``: a tenth row
  ``[n^T J_w, 0, 0] = [0, n^T]``.  With three joints the no-slip rows already fix q', so the row could
  only be met by a special object motion; it is added for fingers of four joints or more (where it makes
  the otherwise underdetermined rates unique), and for three joints the spin the motion needs is
  reported instead (:func:`relative_spin`).
- P (frictionless point): the tip may slide.  Only the normal component of the no-slip condition holds;
  the tangential one is replaced by the rule that the fingertip's material point follows the object point
  along the normal only, ``J_c q' = n n^T (v + w x r_oi)`` (a frictionless contact cannot drag the finger
  sideways), and the coincidence rows take the whole relative velocity,
  ``J_c q' + A_f J_rt eta' - A_o J_ro xi' = v + w x r_oi``, so the contact point moves over the object by
  the tangential slip.

Every row is in the hand frame; ``n`` is the object's outward normal at the contact.
"""
from __future__ import annotations

import numpy as np

from kdh_kb.math.rigid import skew

SPIN_JOINTS = 4        # fingers with at least this many joints get the SF no-spin row


def has_spin_row(rc):
    """Whether the contact gets the SF no-spin row: an SF contact on a sphere tip of a finger with at least
    ``SPIN_JOINTS`` joints.

    Parameters
    ----------
    rc : RollingContact

    Returns
    -------
    bool
    """
    return rc.model == "SF" and rc.jno >= SPIN_JOINTS and not rc.point_tip


def model_rows(rc, g, A_o_h, M, R):
    """The PF rows turned into the contact model's (new arrays; the inputs are not changed).

    Parameters
    ----------
    rc : RollingContact
        Its ``model`` says which rows change (P: the no-slip and coincidence rows; SF: a tenth row).
    g : dict
        :meth:`RollingContact.geometry` at the state.
    A_o_h : (3, 3) array
        Object rotation in the hand frame.
    M : (9, jno + 4) array
        The PF M'.
    R : (9, 6) array
        The PF R'.

    Returns
    -------
    M : (9, jno + 4) or (10, jno + 4) array
    R : (9, 6) or (10, 6) array
    """
    j = rc.jno
    n_h = A_o_h @ g["n_o"]
    if rc.model == "P":
        N = np.outer(n_h, n_h)
        M, R = M.copy(), R.copy()
        R[0:3] = N @ R[0:3]                     # J_c q' = n n^T (v - S(r_oi) w)
        M[3:6, :j] = g["J_c"]                   # the whole relative velocity moves the contact points
        R[3:6, :3] = np.eye(3)
        R[3:6, 3:] = -skew(A_o_h @ g["r_oi_o"])
        return M, R
    if has_spin_row(rc):
        row_M = np.zeros((1, j + 4))
        row_M[0, :j] = n_h @ g["Jw"]
        row_R = np.zeros((1, 6))
        row_R[0, 3:] = n_h
        return np.vstack([M, row_M]), np.vstack([R, row_R])
    return M, R


def relative_spin(rc, x, r_o_h, A_o_h, twist, xdot=None):
    """n . (w_f - w_o): the fingertip's angular velocity relative to the object about the contact normal
    (hand frame, rad per time unit) at state x under the object twist.

    Parameters
    ----------
    rc : RollingContact
    x : (jno + 4,) array
        The state.
    r_o_h, A_o_h : (3,) array, (3, 3) array
        Object pose, hand frame.
    twist : (6,) array_like
        Object twist (v, w), hand frame.
    xdot : (jno + 4,) array, optional
        The state's rates (default: the contact's own :meth:`~RollingContact.rate`).

    Returns
    -------
    float
    """
    xdot = rc.rate(x, r_o_h, A_o_h, twist) if xdot is None else xdot
    g = rc.geometry(x, r_o_h, A_o_h)
    n_h = A_o_h @ g["n_o"]
    return float(n_h @ (g["Jw"] @ xdot[:rc.jno] - np.asarray(twist, float)[3:]))


def slip_velocity(rc, x, r_o_h, A_o_h, twist, xdot=None):
    """Velocity of the tip's material point relative to the object's at the contact (hand frame).

    Parameters
    ----------
    rc : RollingContact
    x : (jno + 4,) array
        State (q, eta, xi).
    r_o_h, A_o_h : (3,) array, (3, 3) array
        Where the object is.
    twist : (6,) array_like
        How it moves (v, w).
    xdot : (jno + 4,) array, optional
        Rates of the state; only q' is read (default: :meth:`~RollingContact.rate`).

    Returns
    -------
    (3,) array
        J_c q' - (v + w x r_oi), length units per time unit.
    """
    xdot = rc.rate(x, r_o_h, A_o_h, twist) if xdot is None else xdot
    g = rc.geometry(x, r_o_h, A_o_h)
    V = np.asarray(twist, float)
    return g["J_c"] @ xdot[:rc.jno] - (V[:3] + np.cross(V[3:], A_o_h @ g["r_oi_o"]))


# ------------------------------------------------------------------------------------------------
# finger-driven rates: the fingertip's motion is prescribed, the contact points follow
def _tip_rows(rc, g, A_o_h, twist):
    """The contact-point rows with the finger's joint rates as known: (M (6, 4) on (eta', xi'), b0 (6,), B (6,
    jno)) with M (eta', xi') = b0 - B q' the full coincidence (3) and the normal rows (3), hand frame."""
    j = rc.jno
    A_f_h = g["A_f_h"]
    V = np.asarray(twist, float)
    r_oi_h = A_o_h @ g["r_oi_o"]
    n_t_h = A_f_h @ g["n_t_f"]
    M = np.zeros((6, 4))
    M[0:3, :2] = A_f_h @ g["J_rt"]
    M[0:3, 2:] = -A_o_h @ g["J_ro"]
    M[3:6, :2] = A_f_h @ g["J_nt"]
    M[3:6, 2:] = A_o_h @ g["J_no"]
    b0 = np.concatenate([V[:3] + np.cross(V[3:], r_oi_h), np.cross(A_o_h @ g["n_o"], V[3:])])
    B = np.zeros((6, j))
    B[0:3] = g["J_c"]
    B[3:6] = -skew(n_t_h) @ g["Jw"]
    return M, b0, B


def rate_with_joint_rates(rc, x, r_o_h, A_o_h, twist, qdot):
    """(q', eta', xi') for prescribed joint rates q': the contact points follow the tip and the object (the
    tip may slip: :func:`slip_velocity` tells by how much).

    Parameters
    ----------
    rc : RollingContact
        A contact with a sphere tip.
    x : (jno + 4,) array
    r_o_h, A_o_h : (3,) array, (3, 3) array
    twist : (6,) array_like
        The object's twist, hand frame.
    qdot : (jno,) array
        The prescribed joint rates.

    Returns
    -------
    (jno + 4,) array
        qdot followed by the least-squares (eta', xi').
    """
    g = rc.geometry(x, r_o_h, A_o_h)
    M, b0, B = _tip_rows(rc, g, A_o_h, twist)
    ex = np.linalg.lstsq(M, b0 - B @ qdot, rcond=None)[0]
    return np.concatenate([qdot, ex])


def rate_with_relative_rotation(rc, x, r_o_h, A_o_h, twist, w_rel_h):
    """(q', eta', xi') for a prescribed angular velocity w_rel_h (hand frame) of the fingertip relative to the
    object, without slip: J_c q' = v + w x r_oi and J_w q' = w + w_rel_h (least squares when the finger has
    fewer than six joints), then the contact points roll accordingly.

    Parameters
    ----------
    rc : RollingContact
    x : (jno + 4,) array
        The finger's state now.
    r_o_h, A_o_h : (3,) array, (3, 3) array
        Pose of the object.
    twist : (6,) array_like
    w_rel_h : (3,) array_like
        Relative angular velocity wanted (rad per time unit).

    Returns
    -------
    (jno + 4,) array
    """
    g = rc.geometry(x, r_o_h, A_o_h)
    V = np.asarray(twist, float)
    J = np.vstack([g["J_c"], g["Jw"]])
    target = np.concatenate([V[:3] + np.cross(V[3:], A_o_h @ g["r_oi_o"]), V[3:] + np.asarray(w_rel_h, float)])
    qdot = np.linalg.lstsq(J, target, rcond=None)[0]
    M, b0, B = _tip_rows(rc, g, A_o_h, twist)
    ex = np.linalg.lstsq(M, b0 - B @ qdot, rcond=None)[0]
    return np.concatenate([qdot, ex])
