"""Parametric surfaces r(u1, u2) with outward normal n(u), Jacobians J_r = dr/du and J_n = dn/du.

Fingertips and objects both use them (section 3.3: the contact parameters eta_i on the fingertip and
xi_i on the object).  Every surface is given in its own frame; callers place it with a pose.

Each surface offers:

- ``point(u)`` r(u), shape (3,)
- ``normal(u)`` unit outward normal, shape (3,)
- ``jacobian_point(u)`` J_r, shape (3, 2)
- ``jacobian_normal(u)`` J_n, shape (3, 2)
- ``frame(u)`` Gauss frame: columns x = normalised dr/du1, y = z cross x, z = n (right-handed)
- ``parameters_of(point)`` inverse map, and ``distance(point)`` signed distance (outside > 0)
- ``in_domain(u)``
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class Surface:
    """Base class: subclasses define point, normal, the Jacobians and parameters_of."""

    kind = "surface"

    def frame(self, u):
        """Gauss frame at u: x along dr/du1 in the tangent plane, z the outward normal."""
        n = self.normal(u)
        J = self.jacobian_point(u)
        x = J[:, 0] - (J[:, 0] @ n) * n
        if np.linalg.norm(x) < 1e-12:  # degenerate parameter line (pole): use the second one
            x = J[:, 1] - (J[:, 1] @ n) * n
            x = np.cross(x, n)
        x = x / np.linalg.norm(x)
        return np.column_stack([x, np.cross(n, x), n])

    def in_domain(self, u):
        return True

    def distance(self, point):
        u = self.parameters_of(point)
        return float((np.asarray(point, float) - self.point(u)) @ self.normal(u))

    def on_surface_error(self, point):
        """Distance of ``point`` from the surface (0 on it)."""
        return abs(self.distance(point))


@dataclass(frozen=True)
class Sphere(Surface):
    """Sphere of ``radius`` about the origin. u = (longitude u1, latitude u2) in radians.

    r = R (cos u2 cos u1, cos u2 sin u1, sin u2).  Poles (u2 = +-pi/2) are singular for J_r.
    """

    radius: float
    kind = "sphere"

    def point(self, u):
        u1, u2 = u
        return self.radius * np.array([np.cos(u2) * np.cos(u1), np.cos(u2) * np.sin(u1), np.sin(u2)])

    def normal(self, u):
        return self.point(u) / self.radius

    def jacobian_point(self, u):
        u1, u2 = u
        R = self.radius
        return R * np.array([
            [-np.cos(u2) * np.sin(u1), -np.sin(u2) * np.cos(u1)],
            [np.cos(u2) * np.cos(u1), -np.sin(u2) * np.sin(u1)],
            [0.0, np.cos(u2)],
        ])

    def jacobian_normal(self, u):
        return self.jacobian_point(u) / self.radius

    def parameters_of(self, point):
        x, y, z = np.asarray(point, float)
        return np.array([np.arctan2(y, x), np.arctan2(z, np.hypot(x, y))])

    def distance(self, point):
        return float(np.linalg.norm(point) - self.radius)


@dataclass(frozen=True)
class Cylinder(Surface):
    """Lateral surface of a cylinder of ``radius`` about the z axis, |z| <= length/2.

    u = (angle u1, height u2): r = (R cos u1, R sin u1, u2).
    """

    radius: float
    length: float
    kind = "cylinder"

    def point(self, u):
        u1, u2 = u
        return np.array([self.radius * np.cos(u1), self.radius * np.sin(u1), u2])

    def normal(self, u):
        u1, _ = u
        return np.array([np.cos(u1), np.sin(u1), 0.0])

    def jacobian_point(self, u):
        u1, _ = u
        return np.array([[-self.radius * np.sin(u1), 0.0], [self.radius * np.cos(u1), 0.0], [0.0, 1.0]])

    def jacobian_normal(self, u):
        u1, _ = u
        return np.array([[-np.sin(u1), 0.0], [np.cos(u1), 0.0], [0.0, 0.0]])

    def parameters_of(self, point):
        x, y, z = np.asarray(point, float)
        return np.array([np.arctan2(y, x), z])

    def in_domain(self, u):
        return abs(u[1]) <= self.length / 2 + 1e-9

    def distance(self, point):
        x, y, _ = np.asarray(point, float)
        return float(np.hypot(x, y) - self.radius)


@dataclass(frozen=True)
class Plane(Surface):
    """The plane z = 0 with normal +z; u = (x, y). ``half_size`` bounds the domain (box face)."""

    half_size: tuple = (np.inf, np.inf)
    kind = "plane"

    def point(self, u):
        return np.array([u[0], u[1], 0.0])

    def normal(self, u):
        return np.array([0.0, 0.0, 1.0])

    def jacobian_point(self, u):
        return np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])

    def jacobian_normal(self, u):
        return np.zeros((3, 2))

    def parameters_of(self, point):
        return np.asarray(point, float)[:2].copy()

    def in_domain(self, u):
        return abs(u[0]) <= self.half_size[0] + 1e-9 and abs(u[1]) <= self.half_size[1] + 1e-9

    def distance(self, point):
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
        k, sgn, i, j = self._axes()
        p = np.zeros(3)
        p[k] = sgn * self.half[k]
        p[i], p[j] = u
        return p

    def normal(self, u):
        k, sgn, _, _ = self._axes()
        n = np.zeros(3)
        n[k] = sgn
        return n

    def jacobian_point(self, u):
        _, _, i, j = self._axes()
        J = np.zeros((3, 2))
        J[i, 0] = 1.0
        J[j, 1] = 1.0
        return J

    def jacobian_normal(self, u):
        return np.zeros((3, 2))

    def parameters_of(self, point):
        _, _, i, j = self._axes()
        p = np.asarray(point, float)
        return np.array([p[i], p[j]])

    def in_domain(self, u):
        _, _, i, j = self._axes()
        return abs(u[0]) <= self.half[i] + 1e-9 and abs(u[1]) <= self.half[j] + 1e-9

    def distance(self, point):
        k, sgn, _, _ = self._axes()
        return float(sgn * np.asarray(point, float)[k] - self.half[k])


@dataclass(frozen=True)
class Ellipsoid(Surface):
    """Ellipsoid with semi-axes (a, b, c): r = (a cos u2 cos u1, b cos u2 sin u1, c sin u2)."""

    semi_axes: tuple
    kind = "ellipsoid"

    def point(self, u):
        a, b, c = self.semi_axes
        u1, u2 = u
        return np.array([a * np.cos(u2) * np.cos(u1), b * np.cos(u2) * np.sin(u1), c * np.sin(u2)])

    def _grad(self, u):
        a, b, c = self.semi_axes
        p = self.point(u)
        return p / np.array([a * a, b * b, c * c])

    def normal(self, u):
        g = self._grad(u)
        return g / np.linalg.norm(g)

    def jacobian_point(self, u):
        a, b, c = self.semi_axes
        u1, u2 = u
        return np.array([
            [-a * np.cos(u2) * np.sin(u1), -a * np.sin(u2) * np.cos(u1)],
            [b * np.cos(u2) * np.cos(u1), -b * np.sin(u2) * np.sin(u1)],
            [0.0, c * np.cos(u2)],
        ])

    def jacobian_normal(self, u):
        # n = g/|g| with g = W r, W = diag(1/a^2, 1/b^2, 1/c^2): dn = (I - n n^T) W dr / |g|
        a, b, c = self.semi_axes
        g = self._grad(u)
        ng = np.linalg.norm(g)
        n = g / ng
        W = np.diag([1 / a**2, 1 / b**2, 1 / c**2])
        return (np.eye(3) - np.outer(n, n)) @ W @ self.jacobian_point(u) / ng

    def parameters_of(self, point):
        a, b, c = self.semi_axes
        x, y, z = np.asarray(point, float) / np.array([a, b, c])
        return np.array([np.arctan2(y, x), np.arctan2(z, np.hypot(x, y))])

    def distance(self, point):
        # exact distance needs a root find; the algebraic level gives the sign and is 0 on the surface,
        # scaled by the smallest semi-axis so that it reads as a length near the surface
        a, b, c = self.semi_axes
        p = np.asarray(point, float)
        level = np.sqrt((p[0] / a) ** 2 + (p[1] / b) ** 2 + (p[2] / c) ** 2)
        return float((level - 1.0) * min(a, b, c))
