"""Parametric surfaces r(u1, u2) with outward normal n(u), Jacobians J_r = dr/du and J_n = dn/du.

Fingertips and objects both use them (section 3.3: the contact parameters eta_i on the fingertip and
xi_i on the object).  Every surface is given in its own frame; callers place it with a pose.

Each surface offers (u of shape (2,), or (..., 2) for many parameters at once: one coding for both):

- ``point(u)`` r(u), shape (..., 3)
- ``normal(u)`` unit outward normal, shape (..., 3)
- ``jacobian_point(u)`` J_r, shape (..., 3, 2)
- ``jacobian_normal(u)`` J_n, shape (..., 3, 2)
- ``evaluate(u)`` all four at once (the sphere and the cylinder compute them together)
- ``frame(u)`` Gauss frame: columns x = normalised dr/du1, y = z cross x, z = n (right-handed)
- ``parameters_of(point)`` inverse map, and ``distance(point)`` signed distance (outside > 0)
- ``in_domain(u)``

The plane and the box faces are in :mod:`kdh_kb.math.planar_surfaces`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _angles(u):
    """(u (..., 2) as floats, cos u1, sin u1, cos u2, sin u2), each of the batch shape."""
    u = np.asarray(u, dtype=float)
    c, s = np.cos(u), np.sin(u)
    return u, c[..., 0], s[..., 0], c[..., 1], s[..., 1]


class _FromEvaluate:
    """point, normal and the Jacobians as parts of ``evaluate`` (surfaces whose four share their sines and
    cosines)."""

    def point(self, u):
        return self.evaluate(u)[0]

    def normal(self, u):
        return self.evaluate(u)[1]

    def jacobian_point(self, u):
        return self.evaluate(u)[2]

    def jacobian_normal(self, u):
        return self.evaluate(u)[3]


def _vectors(u, *components):
    """Vectors (batch + (3,)) from their three components; a component None is 0."""
    out = np.zeros((u.shape if isinstance(u, np.ndarray) else np.shape(u))[:-1] + (3,))
    for k, c in enumerate(components):
        if c is not None:
            out[..., k] = c
    return out


def _matrices(u, entries):
    """(3, 2) matrices (batch + (3, 2)) from {(row, column): entry}; the other entries 0."""
    out = np.zeros((u.shape if isinstance(u, np.ndarray) else np.shape(u))[:-1] + (3, 2))
    for (i, j), c in entries.items():
        out[..., i, j] = c
    return out


def _cross(a, b):
    """a x b along the last axis of (..., 3) arrays."""
    return _vectors(a[..., :2], a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                    a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2], a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0])


def _tangent(t, n):
    """t projected into the tangent plane of the unit normal n (both (..., 3))."""
    return t - (t * n).sum(axis=-1)[..., None] * n


def gauss_x(n, J_r):
    """The x axes of the Gauss frames of :func:`gauss_frames`.

    Parameters
    ----------
    n : (..., 3) array_like
        Unit outward normals.
    J_r : (..., 3, 2) array
        Point Jacobians dr/du, whose first column gives x.

    Returns
    -------
    (..., 3) array
        Unit x axes: dr/du1 projected into the tangent plane, or (dr/du2 projected) x n at a pole.
    """
    n = np.asarray(n, dtype=float)
    t = J_r[..., :, 0]
    x = t - (t * n).sum(axis=-1)[..., None] * n
    xx = (x * x).sum(axis=-1)
    pole = xx < 1e-24
    if pole.any():
        x = np.where(pole[..., None], _cross(_tangent(J_r[..., :, 1], n), n), x)
        xx = (x * x).sum(axis=-1)
    return x / np.sqrt(xx)[..., None]


def gauss_frames(n, J_r):
    """Gauss frames: x = dr/du1 projected into the tangent plane and normalised, y = n x x, z = n; where the
    first parameter line degenerates (a pole) x = (dr/du2 projected) x n.

    Parameters
    ----------
    n : (..., 3) array_like
        The z axes.
    J_r : (..., 3, 2) array
        dr/du at the same points.

    Returns
    -------
    (..., 3, 3) array
        Columns x, y, z of each frame, in the surface's frame.
    """
    n = np.asarray(n, dtype=float)
    x = gauss_x(n, J_r)
    A = np.empty(n.shape + (3,))
    A[..., :, 0], A[..., :, 1], A[..., :, 2] = x, _cross(n, x), n
    return A


class Surface:
    """Base class: subclasses define point, normal, the Jacobians and parameters_of."""

    kind = "surface"

    def evaluate(self, u):
        """Point, normal and both Jacobians at ``u``.

        Parameters
        ----------
        u : (2,) or (..., 2) array_like
            Surface parameters, one pair or a batch of them.

        Returns
        -------
        r : (..., 3) array
            Point r(u).
        n : (..., 3) array
            Unit outward normal.
        J_r, J_n : (..., 3, 2) array
            dr/du and dn/du.
        """
        return self.point(u), self.normal(u), self.jacobian_point(u), self.jacobian_normal(u)

    def frame(self, u):
        """Gauss frame(s) at ``u``: x along dr/du1 in the tangent plane, z the outward normal (:func:`gauss_frames`).

        Parameters
        ----------
        u : (2,) or (..., 2) array_like
            Surface parameters, one pair or a batch.

        Returns
        -------
        (..., 3, 3) array
            Columns x, y, z of each frame.
        """
        return gauss_frames(self.normal(u), self.jacobian_point(u))

    def in_domain(self, u):
        """Whether the parameters ``u`` lie in the surface's domain (always, unless a subclass bounds it).

        Parameters
        ----------
        u : (2,) array_like
            Surface parameters of one point.

        Returns
        -------
        bool
        """
        return True

    def distance(self, point):
        """Signed distance of ``point`` from the surface (outside > 0), along the normal at its parameters.

        Parameters
        ----------
        point : (3,) array_like
            Point in the surface's frame.

        Returns
        -------
        float
            (point - r(u)) . n(u) with u = ``parameters_of(point)`` (length units).
        """
        u = self.parameters_of(point)
        return float((np.asarray(point, float) - self.point(u)) @ self.normal(u))

    def on_surface_error(self, point):
        """Distance of ``point`` from the surface (0 on it).

        Parameters
        ----------
        point : (3,) array_like
            Where to measure, in the surface's frame.

        Returns
        -------
        float
            ``abs(distance(point))``, length units.
        """
        return abs(self.distance(point))


@dataclass(frozen=True)
class Sphere(_FromEvaluate, Surface):
    """Sphere of ``radius`` about the origin. u = (longitude u1, latitude u2) in radians.

    r = R (cos u2 cos u1, cos u2 sin u1, sin u2).  Poles (u2 = +-pi/2) are singular for J_r.
    """

    radius: float
    kind = "sphere"

    def evaluate(self, u):
        """Point, normal and both Jacobians at ``u`` = (longitude, latitude), computed from one set of sines.

        The poles (u2 = +-pi/2) are singular for J_r.

        Parameters
        ----------
        u : (2,) or (..., 2) array_like
            Longitude u1 and latitude u2 (rad).

        Returns
        -------
        r : (..., 3) array
            R n.
        n : (..., 3) array
            (cos u2 cos u1, cos u2 sin u1, sin u2).
        J_r : (..., 3, 2) array
            R J_n.
        J_n : (..., 3, 2) array
            dn/du.
        """
        u, c1, s1, c2, s2 = _angles(u)
        n = np.empty(u.shape[:-1] + (3,))
        n[..., 0], n[..., 1], n[..., 2] = c2 * c1, c2 * s1, s2
        J_n = np.empty(u.shape[:-1] + (3, 2))
        J_n[..., 0, 0], J_n[..., 0, 1], J_n[..., 1, 0] = -n[..., 1], -s2 * c1, n[..., 0]
        J_n[..., 1, 1], J_n[..., 2, 0], J_n[..., 2, 1] = -s2 * s1, 0.0, c2
        return self.radius * n, n, self.radius * J_n, J_n

    def parameters_of(self, point):
        """Longitude and latitude of the direction of ``point``.

        Parameters
        ----------
        point : (3,) array_like
            Any point but the centre, sphere frame (it need not lie on the sphere).

        Returns
        -------
        (2,) array
            (u1, u2) in radians.
        """
        x, y, z = np.asarray(point, float)
        return np.array([np.arctan2(y, x), np.arctan2(z, np.hypot(x, y))])

    def distance(self, point):
        """Signed distance |point| - R (outside > 0).

        Parameters
        ----------
        point : (3,) array_like
            A point in the sphere's frame.

        Returns
        -------
        float
        """
        return float(np.linalg.norm(point) - self.radius)


@dataclass(frozen=True)
class Cylinder(_FromEvaluate, Surface):
    """Lateral surface of a cylinder of ``radius`` about the z axis, |z| <= length/2.

    u = (angle u1, height u2): r = (R cos u1, R sin u1, u2).
    """

    radius: float
    length: float
    kind = "cylinder"

    def evaluate(self, u):
        """Point, normal and both Jacobians at ``u`` = (angle, height).

        Any height is evaluated here; :meth:`in_domain` says whether it lies on the cylinder.

        Parameters
        ----------
        u : (2,) or (..., 2) array_like
            Angle u1 (rad) about z and height u2 (length units).

        Returns
        -------
        r : (..., 3) array
            (R cos u1, R sin u1, u2).
        n : (..., 3) array
            (cos u1, sin u1, 0).
        J_r, J_n : (..., 3, 2) array
            dr/du and dn/du (J_n's second column is 0).
        """
        u = np.asarray(u, dtype=float)
        n = np.zeros(u.shape[:-1] + (3,))
        n[..., 0], n[..., 1] = np.cos(u[..., 0]), np.sin(u[..., 0])
        J_n = np.zeros(u.shape[:-1] + (3, 2))
        J_n[..., 0, 0], J_n[..., 1, 0] = -n[..., 1], n[..., 0]
        p, J_r = self.radius * n, self.radius * J_n
        p[..., 2], J_r[..., 2, 1] = u[..., 1], 1.0
        return p, n, J_r, J_n

    def parameters_of(self, point):
        """Angle about z and height of ``point``.

        Parameters
        ----------
        point : (3,) array_like
            In the cylinder's frame.

        Returns
        -------
        (2,) array
            (atan2(y, x), z).
        """
        x, y, z = np.asarray(point, float)
        return np.array([np.arctan2(y, x), z])

    def in_domain(self, u):
        """Whether the height ``u[1]`` lies within |z| <= length/2 (1e-9 slack).

        Parameters
        ----------
        u : (2,) array_like
            (angle, height).

        Returns
        -------
        bool
        """
        return abs(u[1]) <= self.length / 2 + 1e-9

    def distance(self, point):
        """Signed radial distance hypot(x, y) - R (outside > 0); the end caps are not part of the surface.

        Parameters
        ----------
        point : (3,) array_like
            A point in the cylinder's frame; z is ignored.

        Returns
        -------
        float
        """
        x, y, _ = np.asarray(point, float)
        return float(np.hypot(x, y) - self.radius)


@dataclass(frozen=True)
class Ellipsoid(Surface):
    """Ellipsoid with semi-axes (a, b, c): r = (a cos u2 cos u1, b cos u2 sin u1, c sin u2)."""

    semi_axes: tuple
    kind = "ellipsoid"

    def point(self, u):
        """r(u) = (a cos u2 cos u1, b cos u2 sin u1, c sin u2).

        Parameters
        ----------
        u : (2,) or (..., 2) array_like
            Longitude u1 and parametric latitude u2 (rad).

        Returns
        -------
        (..., 3) array
        """
        return np.asarray(self.semi_axes, float) * Sphere(1.0).normal(u)

    def _grad(self, u):
        return self.point(u) / np.asarray(self.semi_axes, float) ** 2

    def normal(self, u):
        """Unit outward normal: the gradient (x/a^2, y/b^2, z/c^2) of the level function, normalised.

        Parameters
        ----------
        u : (2,) or (..., 2) array_like
            The parameters of :meth:`point`.

        Returns
        -------
        (..., 3) array
            Unit vectors.
        """
        g = self._grad(u)
        return g / np.linalg.norm(g, axis=-1, keepdims=True)

    def jacobian_point(self, u):
        """dr/du: the unit sphere's dn/du scaled row-wise by (a, b, c).

        Parameters
        ----------
        u : (2,) or (..., 2) array_like
            Parameters.

        Returns
        -------
        (..., 3, 2) array
        """
        return np.asarray(self.semi_axes, float)[:, None] * Sphere(1.0).jacobian_normal(u)

    def jacobian_normal(self, u):
        # n = g/|g| with g = W r, W = diag(1/a^2, 1/b^2, 1/c^2): dn = (I - n n^T) W dr / |g|
        """dn/du = (I - n n^T) W dr/du / |g| with g = W r, W = diag(1/a^2, 1/b^2, 1/c^2).

        Parameters
        ----------
        u : (2,) or (..., 2) array_like
            Parameters of the points where the normal turns.

        Returns
        -------
        (..., 3, 2) array
            Tangent to the surface (n^T dn/du = 0).
        """
        g = self._grad(u)
        ng = np.linalg.norm(g, axis=-1, keepdims=True)
        n = g / ng
        WJ = self.jacobian_point(u) / np.asarray(self.semi_axes, float)[:, None] ** 2
        return (WJ - n[..., :, None] * np.einsum("...i,...ij->...j", n, WJ)[..., None, :]) / ng[..., None]

    def parameters_of(self, point):
        """Parameters of ``point`` after scaling it onto the unit sphere (exact for a point on the surface).

        Parameters
        ----------
        point : (3,) array_like
            Point in the ellipsoid's frame, not its centre.

        Returns
        -------
        (2,) array
            (u1, u2) in radians.
        """
        a, b, c = self.semi_axes
        x, y, z = np.asarray(point, float) / np.array([a, b, c])
        return np.array([np.arctan2(y, x), np.arctan2(z, np.hypot(x, y))])

    def distance(self, point):
        # exact distance needs a root find; the algebraic level gives the sign and is 0 on the surface,
        # scaled by the smallest semi-axis so that it reads as a length near the surface
        """Signed algebraic distance (outside > 0): (level - 1) times the smallest semi-axis, with level =
        |(x/a, y/b, z/c)|; 0 on the surface and a length near it, not the exact Euclidean distance.

        Parameters
        ----------
        point : (3,) array_like
            Ellipsoid frame.

        Returns
        -------
        float
        """
        a, b, c = self.semi_axes
        p = np.asarray(point, float)
        level = np.sqrt((p[0] / a) ** 2 + (p[1] / b) ** 2 + (p[2] / c) ** 2)
        return float((level - 1.0) * min(a, b, c))


def __getattr__(name):
    """The flat surfaces, still found here: they live in :mod:`kdh_kb.math.planar_surfaces`, which imports this
    module (PEP 562, so that ``from kdh_kb.math.surfaces import BoxFace`` keeps working without a cycle)."""
    if name in ("Plane", "BoxFace"):
        from kdh_kb.math import planar_surfaces

        return getattr(planar_surfaces, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
