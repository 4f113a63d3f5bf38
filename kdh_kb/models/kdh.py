"""The built-in Karlsruhe Dextrous Hand of section 7 (mm, mN, mN*mm).

Three identical fingers at the corners of an equilateral triangle of circumradius 50 mm, 80 mm below
the hand frame; links l1, l2, l3 = 20, 55, 54 mm; a hemispherical fingertip of radius 10 mm whose centre
we put at the end of link three (the fingertip frame origin).

The paper gives neither joint limits nor torque limits.  Our assumptions (override them in a task file):
q1 in [-90, 90] deg, q2 in [-120, 120] deg, q3 in [-150, 150] deg; |tau| <= 1.5e6 mN*mm (1.5 N m) on every joint.
"""
from __future__ import annotations

import numpy as np

from kdh_kb.models.kinematics import Finger, Hand, Joint

L1, L2, L3 = 20.0, 55.0, 54.0
TIP_RADIUS = 10.0
TAU_LIMIT = 1.5e6
Q_LIMITS = np.deg2rad([[-90.0, 90.0], [-120.0, 120.0], [-150.0, 150.0]])

_c30, _s30 = np.cos(np.pi / 6), np.sin(np.pi / 6)
BASES = {
    "1": (np.array([0.0, 50.0, -80.0]), np.array([[0, -1, 0], [0, 0, 1], [-1, 0, 0]], float)),
    "2": (np.array([-50 * _c30, -50 * _s30, -80.0]), np.array([[0, _s30, -_c30], [0, -_c30, -_s30], [-1, 0, 0]])),
    "3": (np.array([50 * _c30, -50 * _s30, -80.0]), np.array([[0, _s30, _c30], [0, _c30, -_s30], [-1, 0, 0]])),
}


def kdh_finger(name, r_b_h, A_b_h, tau_limit=TAU_LIMIT, q_limits=Q_LIMITS):
    """One KDH finger: three revolute DH joints (a, alpha) = (l1, pi/2), (l2, 0), (l3, 0) and a 10 mm tip.

    Parameters
    ----------
    name : str
        The finger's name.
    r_b_h : (3,) array
        Origin of the finger's base frame b in the hand frame h (mm).
    A_b_h : (3, 3) array
        Rotation of frame b in frame h.
    tau_limit : float or (3,) array_like
        Torque limit per joint (mN*mm): tau in [-tau_limit, tau_limit].
    q_limits : (3, 2) array_like
        Joint limits (q_min, q_max) per joint (rad).

    Returns
    -------
    Finger
        With the paper's closed-form kinematics (``closed_form="kdh"``) and elbow -1.
    """
    links = ((L1, np.pi / 2), (L2, 0.0), (L3, 0.0))
    tau = np.broadcast_to(np.asarray(tau_limit, float), (3,))
    joints = [Joint(a=a, alpha=alpha, q_min=lo, q_max=hi, tau_min=-t, tau_max=t)
              for (a, alpha), (lo, hi), t in zip(links, q_limits, tau)]
    return Finger(name=name, r_b_h=r_b_h, A_b_h=A_b_h, joints=joints, tip_radius=TIP_RADIUS,
                  elbow=-1.0, closed_form="kdh")


def kdh_hand(tau_limit=TAU_LIMIT, q_limits=Q_LIMITS):
    """The Karlsruhe Dextrous Hand with fingers named "1", "2", "3" at the bases ``BASES``.

    Parameters
    ----------
    tau_limit : float or (3,) array_like
        Torque limit per joint (mN*mm), the same for every finger.
    q_limits : (3, 2) array_like
        Joint limits (q_min, q_max) per joint (rad), the same for every finger.

    Returns
    -------
    Hand
    """
    return Hand("kdh", [kdh_finger(n, r, A, tau_limit, q_limits) for n, (r, A) in BASES.items()])


def kdh_closed_form(q):
    """The paper's closed-form direct kinematics of one KDH finger (section 7).

    Parameters
    ----------
    q : (3,) array_like
        Joint angles q1, q2, q3 (rad).

    Returns
    -------
    r_f_b : (3,) array
        Origin of the fingertip frame f in the base frame b (mm).
    A_f_b : (3, 3) array
        Rotation of frame f in frame b.
    """
    q1, q2, q3 = q
    c1, s1, c2, s2, c3, s3 = np.cos(q1), np.sin(q1), np.cos(q2), np.sin(q2), np.cos(q3), np.sin(q3)
    reach = L3 * (c2 * c3 - s2 * s3) + L2 * c2 + L1
    r = np.array([c1 * reach, s1 * reach, L3 * (c2 * s3 + s2 * c3) + L2 * s2])
    A = np.array([
        [c1 * (c2 * c3 - s2 * s3), -c1 * (c2 * s3 + s2 * c3), s1],
        [s1 * (c2 * c3 - s2 * s3), -s1 * (c2 * s3 + s2 * c3), -c1],
        [c2 * s3 + s2 * c3, c2 * c3 - s2 * s3, 0.0],
    ])
    return r, A
