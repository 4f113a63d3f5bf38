"""Flat surfaces: the plane z = 0 and the faces of an axis-aligned box, in the protocol of
:mod:`kdh_kb.math.surfaces` (u of shape (2,) or (..., 2); J_n = 0).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kdh_kb.math.surfaces import Surface, _matrices, _vectors


@dataclass(frozen=True)
class Plane(Surface):
    """The plane z = 0 with normal +z; u = (x, y). ``half_size`` bounds the domain (box face)."""

    half_size: tuple = (np.inf, np.inf)
    kind = "plane"

    def point(self, u):
        """The point (u1, u2, 0) of the plane.

        Parameters
        ----------
        u : (2,) or (..., 2) array_like
            In-plane coordinates (x, y).

        Returns
        -------
        (..., 3) array
        """
        u = np.asarray(u, dtype=float)
        return _vectors(u, u[..., 0], u[..., 1], None)

    def normal(self, u):
        """The normal +z, the same at every parameter.

        Parameters
        ----------
        u : (2,) or (..., 2) array_like
            Only its batch shape is read.

        Returns
        -------
        (..., 3) array
            Copies of (0, 0, 1).
        """
        return _vectors(u, None, None, 1.0)

    def jacobian_point(self, u):
        """dr/du, constant: the first two unit columns of the identity.

        Parameters
        ----------
        u : (2,) or (..., 2) array_like
            Parameters, for the batch shape.

        Returns
        -------
        (..., 3, 2) array
        """
        return _matrices(u, {(0, 0): 1.0, (1, 1): 1.0})

    def jacobian_normal(self, u):
        """dn/du = 0: a plane does not curve.

        Parameters
        ----------
        u : (2,) or (..., 2) array_like
            Parameters; only their batch shape counts.

        Returns
        -------
        (..., 3, 2) array
            Zeros.
        """
        return _matrices(u, {})

    def parameters_of(self, point):
        """The (x, y) of ``point``: its orthogonal projection onto the plane.

        Parameters
        ----------
        point : (3,) array_like
            A point, in the plane's own frame.

        Returns
        -------
        (2,) array
        """
        return np.asarray(point, float)[:2].copy()

    def in_domain(self, u):
        """Whether |u1| <= half_size[0] and |u2| <= half_size[1], with 1e-9 slack.

        Parameters
        ----------
        u : (2,) array_like
            Plane coordinates (x, y).

        Returns
        -------
        bool
        """
        return abs(u[0]) <= self.half_size[0] + 1e-9 and abs(u[1]) <= self.half_size[1] + 1e-9

    def distance(self, point):
        """Signed distance of ``point``: its z coordinate (above the plane > 0).

        Parameters
        ----------
        point : (3,) array_like
            Point, plane frame.

        Returns
        -------
        float
        """
        return float(np.asarray(point, float)[2])


# Box faces: (outward axis index, sign) -> the face's in-plane axes (right-handed with the normal)
_BOX_FACES = {
    "+x": (0, 1.0, 1, 2), "-x": (0, -1.0, 2, 1),
    "+y": (1, 1.0, 2, 0), "-y": (1, -1.0, 0, 2),
    "+z": (2, 1.0, 0, 1), "-z": (2, -1.0, 1, 0),
}


@dataclass(frozen=True)
class BoxFace(Surface):
    """One face of an axis-aligned box with half extents ``half`` = (a, b, c) about the origin.

    ``face`` is one of +x, -x, +y, -y, +z, -z; u are the coordinates along the face's two in-plane axes
    (chosen so that (axis u1, axis u2, normal) is right-handed).
    """

    half: tuple
    face: str
    kind = "box"

    def _axes(self):
        k, sgn, i, j = _BOX_FACES[self.face]
        return k, sgn, i, j

    def point(self, u):
        """The point of the face at in-plane coordinates ``u``; its normal coordinate is +-half.

        Parameters
        ----------
        u : (2,) or (..., 2) array_like
            Coordinates along the face's first and second in-plane axes.

        Returns
        -------
        (..., 3) array
            Points in the box's frame.
        """
        k, sgn, i, j = self._axes()
        u = np.asarray(u, dtype=float)
        p = _vectors(u)
        p[..., k] = sgn * self.half[k]
        p[..., i], p[..., j] = u[..., 0], u[..., 1]
        return p

    def normal(self, u):
        """The face's outward axis (a signed unit vector of the box frame) at every ``u``.

        Parameters
        ----------
        u : (2,) or (..., 2) array_like
            Face coordinates; the normal does not depend on them.

        Returns
        -------
        (..., 3) array
        """
        k, sgn, _, _ = self._axes()
        n = _vectors(u)
        n[..., k] = sgn
        return n

    def jacobian_point(self, u):
        """dr/du, constant: unit columns along the face's two in-plane axes.

        Parameters
        ----------
        u : (2,) or (..., 2) array_like
            Face coordinates (batch shape only).

        Returns
        -------
        (..., 3, 2) array
            Column k is the unit vector of in-plane axis k.
        """
        _, _, i, j = self._axes()
        return _matrices(u, {(i, 0): 1.0, (j, 1): 1.0})

    def jacobian_normal(self, u):
        """dn/du = 0 on a flat face.

        Parameters
        ----------
        u : (2,) or (..., 2) array_like
            Face coordinates, read for their batch shape only.

        Returns
        -------
        (..., 3, 2) array
        """
        return _matrices(u, {})

    def parameters_of(self, point):
        """The in-plane coordinates of ``point``, i.e. of its projection onto the face's plane.

        Parameters
        ----------
        point : (3,) array_like
            A point given in coordinates of the box frame.

        Returns
        -------
        (2,) array
            (u1, u2).
        """
        _, _, i, j = self._axes()
        p = np.asarray(point, float)
        return np.array([p[i], p[j]])

    def in_domain(self, u):
        """Whether ``u`` lies within the face's half extents (1e-9 slack on each).

        Parameters
        ----------
        u : (2,) array_like
            Face coordinates (u1, u2) to test.

        Returns
        -------
        bool
        """
        _, _, i, j = self._axes()
        return abs(u[0]) <= self.half[i] + 1e-9 and abs(u[1]) <= self.half[j] + 1e-9

    def distance(self, point):
        """Signed distance from the face's plane along its outward normal: outside > 0 (the box's other faces are
        not considered).

        Parameters
        ----------
        point : (3,) array_like

        Returns
        -------
        float
        """
        k, sgn, _, _ = self._axes()
        return float(sgn * np.asarray(point, float)[k] - self.half[k])
