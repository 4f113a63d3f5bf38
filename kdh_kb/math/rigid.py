"""Rigid-body geometry: skew matrices, rotations, homogeneous poses, wrench transforms, screw motion.

Naming follows the guide: ``A_a_b`` is the rotation of frame a expressed in frame b (its columns are
a's axes in b coordinates), ``r_a_b`` is the origin of a in b, so ``A_a_c = A_b_c @ A_a_b`` and
``r_a_c = r_b_c + A_b_c @ r_a_b``.  Wrenches are (force, moment) 6-vectors.
"""
from __future__ import annotations

import numpy as np


def check_vector3(v, name="vector"):
    """Return ``v`` as a float array of shape (3,) or raise ``ValueError`` naming the shape got.

    Parameters
    ----------
    v : array_like (3,)
    name : str
        What ``v`` is, for the message.

    Returns
    -------
    (3,) ndarray of float

    Raises
    ------
    ValueError
        When ``v`` does not have shape (3,).
    """
    v = np.asarray(v, dtype=float)
    if v.shape != (3,):
        raise ValueError(f"{name} must have shape (3,), got {v.shape}")
    return v


def check_rotation(A, name="rotation", tol=1e-6):
    """Return ``A`` as a proper 3x3 rotation or raise ``ValueError`` saying what is wrong.

    Parameters
    ----------
    A : array_like (3, 3)
    name : str
        What ``A`` is, for the message.
    tol : float
        Largest accepted entry of ``|A^T A - I|``.

    Returns
    -------
    (3, 3) ndarray of float

    Raises
    ------
    ValueError
        When ``A`` is not (3, 3), not orthonormal or a reflection.
    """
    A = np.asarray(A, dtype=float)
    if A.shape != (3, 3):
        raise ValueError(f"{name} must have shape (3, 3), got {A.shape}")
    err = np.abs(A.T @ A - np.eye(3)).max()
    if err > tol:
        raise ValueError(f"{name} is not orthonormal (max |A^T A - I| = {err:.3g})")
    if np.linalg.det(A) < 0:
        raise ValueError(f"{name} has determinant -1 (a reflection, not a rotation)")
    return A


def skew(r):
    """Skew matrix S(r) with ``S(r) @ v == cross(r, v)`` (the paper's operator S).

    Parameters
    ----------
    r : array_like (3,)

    Returns
    -------
    (3, 3) ndarray

    Examples
    --------
    >>> skew([1, 2, 3]) @ np.array([4, 5, 6])
    array([-3.,  6., -3.])
    """
    x, y, z = np.asarray(r, dtype=float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def cross3(a, b):
    """a x b for two 3-vectors (numpy's cross costs ~20 us of axis handling on such small arrays).

    Parameters
    ----------
    a, b : (3,) array
        The two vectors.

    Returns
    -------
    (3,) array
        Their cross product.

    Examples
    --------
    >>> cross3(np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    array([0., 0., 1.])
    """
    (a0, a1, a2), (b0, b1, b2) = a.tolist(), b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def rot_x(angle):
    """Rotation by ``angle`` (rad) about the x axis.

    Parameters
    ----------
    angle : float

    Returns
    -------
    (3, 3) ndarray

    Examples
    --------
    >>> rot_x(np.pi / 2).round(12) + 0.0
    array([[ 1.,  0.,  0.],
           [ 0.,  0., -1.],
           [ 0.,  1.,  0.]])
    """
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle):
    """Rotation by ``angle`` (rad) about the y axis; ``rot_y(-a)`` is its inverse.

    Parameters
    ----------
    angle : float
        Right-handed about y: z turns towards x.

    Returns
    -------
    (3, 3) ndarray

    Examples
    --------
    >>> np.allclose(rot_y(0.3) @ rot_y(-0.3), np.eye(3))
    True
    """
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle):
    """Rotation by ``angle`` (rad) about the z axis (a DH joint's rotation).

    Parameters
    ----------
    angle : float

    Returns
    -------
    A : (3, 3) ndarray
        Its first column is (cos angle, sin angle, 0).

    Examples
    --------
    >>> np.round(rot_z(np.pi / 2) @ [1.0, 0.0, 0.0], 12) + 0.0
    array([0., 1., 0.])
    """
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_about_axis(r, phi):
    """The paper's R(a, phi) of section 3.1: rotation by ``phi`` about the unit direction ``r``.

    Written out as printed (Rodrigues' formula with v_phi = 1 - cos phi).

    Parameters
    ----------
    r : array_like (3,)
        Direction of the axis (normalised here).
    phi : float
        Angle (rad), right-handed about ``r``.

    Returns
    -------
    (3, 3) ndarray

    Examples
    --------
    >>> np.allclose(rotation_about_axis([0, 0, 1], np.pi / 2) @ [1, 0, 0], [0, 1, 0])
    True
    """
    rx, ry, rz = check_vector3(r, "screw direction") / np.linalg.norm(r)
    s, c = np.sin(phi), np.cos(phi)
    v = 1.0 - c
    return np.array([
        [(ry**2 + rz**2) * c + rx**2, -rz * s + rx * ry * v, ry * s + rx * rz * v],
        [rz * s + rx * ry * v, (rx**2 + rz**2) * c + ry**2, -rx * s + ry * rz * v],
        [-ry * s + rx * rz * v, rx * s + ry * rz * v, (rx**2 + ry**2) * c + rz**2],
    ])


def screw_translation(r, p, phi):
    """The paper's t(a, phi): displacement of the frame origin by a rotation ``phi`` about the
    axis through ``p`` with direction ``r`` (both in the moving frame), i.e. ``(I - R) p``.

    The printed components are exactly ``p - R(a, phi) p`` for a unit ``r``; we evaluate that form.

    Parameters
    ----------
    r : array_like (3,)
        Direction of the axis.
    p : array_like (3,)
        A point of the axis.
    phi : float
        Angle (rad).

    Returns
    -------
    (3,) ndarray

    Examples
    --------
    >>> np.allclose(screw_translation([0, 0, 1], [1, 0, 0], np.pi), [2, 0, 0])
    True
    """
    p = check_vector3(p, "screw axis point")
    return p - rotation_about_axis(r, phi) @ p


def screw_pose_update(r_o_h, A_o_h, r, p, phi, s):
    """Pose update of section 3.1 for a screw motion about axis a: x = p + u r (object frame).

    ``r_o_h' = r_o_h + A_o_h (t(a, phi) + s r)`` and ``A_o_h' = A_o_h R(a, phi)``.

    Parameters
    ----------
    r_o_h : array_like (3,)
        Object origin in the hand frame.
    A_o_h : array_like (3, 3)
        Object rotation in the hand frame.
    r, p : array_like (3,)
        Direction and point of the screw axis, object frame.
    phi : float
        Rotation about the axis (rad).
    s : float
        Translation along the unit axis direction.

    Returns
    -------
    r_new : (3,) ndarray
    A_new : (3, 3) ndarray

    Examples
    --------
    >>> r, A = screw_pose_update(np.zeros(3), np.eye(3), [0, 0, 1], [0, 0, 0], 0.0, 2.0)
    >>> r
    array([0., 0., 2.])
    """
    r_o_h = check_vector3(r_o_h, "r_o_h")
    A_o_h = np.asarray(A_o_h, dtype=float)
    r_unit = check_vector3(r, "screw direction") / np.linalg.norm(r)
    r_new = r_o_h + A_o_h @ (screw_translation(r_unit, p, phi) + s * r_unit)
    A_new = A_o_h @ rotation_about_axis(r_unit, phi)
    return r_new, A_new


def homogeneous(A_a_b, r_a_b):
    """4x4 homogeneous pose X_b_from_a = [[A, r], [0, 1]].

    Parameters
    ----------
    A_a_b : array_like (3, 3)
        Rotation of frame a in frame b.
    r_a_b : array_like (3,)
        Origin of a in b.

    Returns
    -------
    (4, 4) ndarray
        Maps homogeneous points of frame a to frame b.

    Examples
    --------
    >>> homogeneous(np.eye(3), [1, 2, 3]) @ [0, 0, 0, 1]
    array([1., 2., 3., 1.])
    """
    X = np.eye(4)
    X[:3, :3] = A_a_b
    X[:3, 3] = r_a_b
    return X


def wrench_transform(A_a_b, r_a_b):
    """The 6x6 wrench transform T_{a,b} of section 4.2.

    Maps a wrench (force, moment about a's origin) in frame a to the same wrench in frame b,
    taken about b's origin: ``T = [[A, 0], [S(r) A, A]]``.

    Parameters
    ----------
    A_a_b, r_a_b : array_like (3, 3) and (3,)
        The pose of frame a in frame b, as :func:`homogeneous` takes it.

    Returns
    -------
    (6, 6) ndarray

    Examples
    --------
    >>> T = wrench_transform(np.eye(3), [0, 0, 1])
    >>> T @ [1, 0, 0, 0, 0, 0]
    array([1., 0., 0., 0., 1., 0.])
    """
    A = np.asarray(A_a_b, dtype=float)
    T = np.zeros((6, 6))
    T[:3, :3] = A
    T[3:, 3:] = A
    T[3:, :3] = skew(r_a_b) @ A
    return T


def rotation_between(z_from, z_to):
    """Smallest rotation turning unit vector ``z_from`` into ``z_to`` (the paper's R(d, delta) of 3.3).

    Antiparallel vectors give a half turn about an axis perpendicular to ``z_from``.

    Parameters
    ----------
    z_from, z_to : array_like (3,)
        Directions (normalised here).

    Returns
    -------
    (3, 3) ndarray
        ``A`` with ``A @ z_from`` parallel to ``z_to``.

    Examples
    --------
    >>> np.allclose(rotation_between([0, 0, 1], [0, 1, 0]) @ [0, 0, 1], [0, 1, 0])
    True
    """
    a = np.asarray(z_from, float) / np.linalg.norm(z_from)
    b = np.asarray(z_to, float) / np.linalg.norm(z_to)
    axis = np.cross(a, b)
    s = np.linalg.norm(axis)
    c = float(np.clip(a @ b, -1.0, 1.0))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        # antiparallel: half turn about any axis perpendicular to a
        perp = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(perp) < 1e-6:
            perp = np.cross(a, [0.0, 1.0, 0.0])
        return rotation_about_axis(perp / np.linalg.norm(perp), np.pi)
    return rotation_about_axis(axis / s, np.arctan2(s, c))


def frame_from_normal(n, x_hint=None):
    """Right-handed frame (columns x, y, z) whose z axis is the unit normal ``n``.

    The x axis is ``x_hint`` projected onto the tangent plane when given (and not parallel to n),
    else the axis chosen by :func:`rotation_between` from the canonical frame.

    Parameters
    ----------
    n : array_like (3,)
        The normal (normalised here).
    x_hint : array_like (3,), optional
        Preferred x direction.

    Returns
    -------
    (3, 3) ndarray
        Columns x, y, z of the frame.

    Examples
    --------
    >>> frame_from_normal([0, 0, 2], x_hint=[1, 0, 5])
    array([[1., 0., 0.],
           [0., 1., 0.],
           [0., 0., 1.]])
    """
    z = np.asarray(n, float) / np.linalg.norm(n)
    if x_hint is not None:
        x = np.asarray(x_hint, float)
        x = x - (x @ z) * z
        if np.linalg.norm(x) > 1e-9:
            x = x / np.linalg.norm(x)
            return np.column_stack([x, np.cross(z, x), z])
    return rotation_between([0.0, 0.0, 1.0], z)


def rotation_angle_axis(A):
    """(angle, unit axis) of a rotation matrix; angle in [0, pi].

    Parameters
    ----------
    A : (3, 3) array_like
        A rotation.

    Returns
    -------
    angle : float
        In [0, pi] (rad); the identity gives 0 about z.
    axis : (3,) ndarray
        Unit axis, right-handed with the angle.

    Examples
    --------
    >>> angle, axis = rotation_angle_axis(rot_x(0.5))
    >>> round(angle, 12), axis
    (0.5, array([1., 0., 0.]))
    """
    c = np.clip((np.trace(A) - 1.0) / 2.0, -1.0, 1.0)
    angle = float(np.arccos(c))
    w = np.array([A[2, 1] - A[1, 2], A[0, 2] - A[2, 0], A[1, 0] - A[0, 1]])
    n = np.linalg.norm(w)
    if n < 1e-12:
        if angle < 1e-9:
            return 0.0, np.array([0.0, 0.0, 1.0])
        # angle ~ pi: axis from the symmetric part
        M = (A + np.eye(3)) / 2.0
        axis = M[:, int(np.argmax(np.diag(M)))]
        return angle, axis / np.linalg.norm(axis)
    return angle, w / n


def so3_exp(theta):
    """exp(S(theta)): the rotation by |theta| about theta / |theta| (the identity below 1e-15).

    Parameters
    ----------
    theta : (3,) array_like
        Rotation vector (rad).

    Returns
    -------
    (3, 3) array
    """
    a = float(np.linalg.norm(theta))
    return np.eye(3) if a < 1e-15 else rotation_about_axis(np.asarray(theta) / a, a)


def so3_log(A):
    """Rotation vector of a rotation matrix away from pi, accurate for small angles (atan2 of the skew part's
    norm and the trace, not arccos of the trace).

    Parameters
    ----------
    A : (3, 3) array
        A rotation by less than pi.

    Returns
    -------
    (3,) array
        Axis times angle (rad).
    """
    w = 0.5 * np.array([A[2, 1] - A[1, 2], A[0, 2] - A[2, 0], A[1, 0] - A[0, 1]])
    s = float(np.linalg.norm(w))
    if s == 0.0:
        return np.zeros(3)
    angle = float(np.arctan2(s, 0.5 * (np.trace(A) - 1.0)))
    return w * (angle / s)
