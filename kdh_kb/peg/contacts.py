"""The planar contact geometry of the peg in the hole: the x-z rotation, material point Jacobians, generalised
forces, the contact candidates at a pose and the wedging test (conventions: :mod:`kdh_kb.peg.insertion`).
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from kdh_kb.peg.insertion import PegHole


def rot2(theta):
    """The x-z block of rot_y(theta): maps (x, z) of the peg to the hole frame.

    Parameters
    ----------
    theta : float
        The peg's tilt about +y (rad).

    Returns
    -------
    (2, 2) array
        [[cos, sin], [-sin, cos]].
    """
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, s], [-s, c]])


def point_jacobian(p_rel):
    """d p / d q of a material point of the peg, for q = (x_C, z_C, theta).

    Parameters
    ----------
    p_rel : (2,) array
        The point minus the compliance centre C, hole frame (mm).

    Returns
    -------
    (2, 3) array
        [[1, 0, p_rel_z], [0, 1, -p_rel_x]].
    """
    return np.array([[1.0, 0.0, p_rel[1]], [0.0, 1.0, -p_rel[0]]])


def generalized_force(p_rel, f):
    """B = J^T f: the generalised force (F_x, F_z, M_y about C) of a force applied to the peg.

    Parameters
    ----------
    p_rel : (2,) array
        Where it acts, minus C (hole frame, mm).
    f : (2,) array
        The force (x, z), hole frame (mN).

    Returns
    -------
    (3,) array
        (F_x, F_z, M_y) in mN, mN, mN*mm.
    """
    return point_jacobian(p_rel).T @ f


def wrench_about(points, forces, origin):
    """Total planar wrench of point forces about ``origin``: (sum f_x, sum f_z, sum (dz f_x - dx f_z)).

    Parameters
    ----------
    points : (n, 2) array_like
        Application points (x, z), hole frame.
    forces : (n, 2) array_like
        The forces at them; n may be 0.
    origin : (2,) array
        The moment's reference point.

    Returns
    -------
    (3,) array
        (f_x, f_z, m_y).
    """
    F = np.sum(forces, axis=0) if len(forces) else np.zeros(2)
    m = sum((p[1] - origin[1]) * f[0] - (p[0] - origin[0]) * f[1] for p, f in zip(points, forces))
    return np.array([F[0], F[1], m])


# ------------------------------------------------------------------------------------------------
# contact candidates: gap, point, normal on the peg, friction tangent (pointing out of the hole)
def contact_candidates(model: PegHole, q):
    """Every contact candidate at pose ``q``: on each side the peg's corner against the hole's body (the top
    face, the wall or the chamfer, whichever gap is largest), the corner against the bottom, and the hole's
    edge against the peg's side once the edge is above the tip.

    ``gap`` is the signed distance along ``n`` (>= 0 apart); ``point`` the peg's material point that would
    touch; ``n`` the unit direction the hole pushes the peg; ``t`` the unit tangent along which friction
    acts on a peg moving into the hole.

    Parameters
    ----------
    model : PegHole
    q : (3,) array
        Pose (x_C, z_C, theta) of the compliance centre, hole frame (mm, rad).

    Returns
    -------
    list of dict
        Keys ``id`` (("corner" | "bottom" | "edge", side)), ``kind``, ``side`` (+1 right, -1 left), ``gap``
        (mm), ``point``, ``p_rel`` (point - C), ``n`` and ``t``, the last four (2,) arrays in the hole frame.
    """
    m = model
    A = rot2(q[2])
    C = q[:2]
    axis = A @ np.array([0.0, 1.0])          # the peg's axis (up) in the hole frame
    h = m.chamfer_depth
    sa, ca = np.sin(m.chamfer_angle), np.cos(m.chamfer_angle)
    out = []
    for side in (+1, -1):
        corner = C + A @ np.array([side * m.r, -m.L])
        x, z = corner
        xs = side * x                          # mirrored: the side's wall at xs = R
        # the peg's corner against the hole's body on this side: the body is the convex intersection
        # of three half-planes (below the top face, beyond the wall, beyond the chamfer face), so the
        # corner's gap is the largest of the three (continuous across the hole's edges)
        faces = [("corner-top", z, np.array([0.0, 1.0]), np.array([0.0, 0.0])),
                 ("corner-wall", m.R - xs, np.array([-side * 1.0, 0.0]), np.array([0.0, 1.0]))]
        if m.chamfer_width > 0:
            n = np.array([-side * ca, sa])     # free-side normal of the face through (R, -h), (R + w, 0)
            faces.append(("corner-chamfer", n @ (corner - np.array([side * m.R, -h])), n,
                          np.array([side * sa, ca])))
        kind, gap, n, t = max(faces, key=lambda f: f[1])
        out.append(dict(id=("corner", side), kind=kind, side=side, gap=gap, point=corner, n=n, t=t))
        out.append(dict(id=("bottom", side), kind="corner-bottom", side=side, gap=z + m.hole_depth, point=corner,
                        n=np.array([0.0, 1.0]), t=np.array([0.0, 0.0])))
        # the hole's edge (chamfer meets wall) against the peg's side on this side
        E = np.array([side * m.R, -h])
        e_b = A.T @ (E - C)                    # the edge in peg coordinates about C
        if e_b[1] >= -m.L:
            gap = side * e_b[0] - m.r
            n = -side * (A @ np.array([1.0, 0.0]))
            p_peg = C + A @ np.array([side * m.r, e_b[1]])   # the side's material point facing the edge
            out.append(dict(id=("edge", side), kind="edge-side", side=side, gap=gap, point=p_peg, n=n, t=axis))
    for c in out:
        c["p_rel"] = c["point"] - C
    return out


def is_wedged(model, p1, n1, p2, n2):
    """Wedging (Whitney/Simunovic): the line between the two contact points lies inside both friction
    cones, so a pair of equal and opposite forces along it holds the peg with no spring force at all.

    Parameters
    ----------
    model : PegHole
        Only ``mu`` is read (cone half-angle atan(mu)).
    p1, p2 : (2,) array_like
        The two contact points, hole frame.
    n1, n2 : (2,) array
        Their unit normals (the direction the hole pushes the peg).

    Returns
    -------
    bool
        False for coincident points.
    """
    d = np.asarray(p2, float) - np.asarray(p1, float)
    L = np.linalg.norm(d)
    if L == 0:
        return False
    u = d / L
    half = np.arctan(model.mu)
    # at contact 1 the force on the peg is along +u (from 1 to 2) ... it must point into its cone
    a1 = np.arccos(np.clip(n1 @ u, -1, 1))
    a2 = np.arccos(np.clip(n2 @ (-u), -1, 1))
    return bool(a1 <= half and a2 <= half)
