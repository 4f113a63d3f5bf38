"""A closed triangle mesh as an object surface: closest points, signed distances and smooth normals.

Normals: at a point of a triangle, the barycentric interpolation of the triangle's three *corner normals*
(Phong normals, smoothed vertex normals).  A corner normal is the mean of the face normals around that
vertex with Max's weights ``|e1 x e2| / (|e1|^2 |e2|^2)`` (N. Max, J. Graphics Tools 4(2), 1999: exact
for a mesh whose vertices lie on a sphere, second order in general), taken only over faces within
``crease_deg`` of the triangle's own face normal, so a smooth surface (a sphere, a bottle's side) gets
normals that vary continuously while a sharp edge (a bottle's base rim, a box) keeps the face normals on
each side.

Parameters of a mesh surface: a point on the mesh is its own parameter (u = the 3-vector of the point),
so :meth:`MeshSurface.parameters_of` projects onto the mesh and :meth:`MeshSurface.point` is the identity.
A mesh has no second-order geometry here: :meth:`jacobian_point` and :meth:`jacobian_normal` raise, and
rolling on a mesh is refused by the callers.
"""
from __future__ import annotations

import numpy as np

from kdh_kb.math.rigid import frame_from_normal
from kdh_kb.math.surfaces import Surface


class MeshCurvatureError(ValueError):
    """A mesh surface asked for its curvature (rolling needs it, a mesh does not give it)."""


def _unit_rows(X):
    n = np.linalg.norm(X, axis=-1, keepdims=True)
    return X / np.where(n > 0, n, 1.0)


def closest_points_on_triangles(tri, p):
    """Closest point of every triangle to one point (Ericson, Real-Time Collision Detection, 5.1.5).

    Parameters
    ----------
    tri : (F, 3, 3) array
        Triangles, one row of three corner points each (length units).
    p : (3,) array
        The query point, in the triangles' frame.

    Returns
    -------
    (F, 3) array
        The closest point of each triangle (in its face, on an edge or at a corner); a degenerate triangle
        may give nan in its row.
    """
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp, cp = p - b, p - c
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v, w = vb / denom, vc / denom
        out = a + ab * v[:, None] + ac * w[:, None]                       # inside the face
        t_ab, t_ac = d1 / (d1 - d3), d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    region = [
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + ab * t_ab[:, None]),       # edge ab
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + ac * t_ac[:, None]),       # edge ac
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), b + (c - b) * t_bc[:, None]),  # edge bc
        ((d6 >= 0) & (d5 <= d6), c), ((d3 >= 0) & (d4 <= d3), b), ((d1 <= 0) & (d2 <= 0), a),   # vertices
    ]
    for mask, value in region:
        out = np.where(mask[:, None], value, out)
    return out


def corner_normals(vertices, faces, crease_deg=30.0):
    """Per-face corner normals: Max-weighted face normals around each corner, within the crease angle.

    Parameters
    ----------
    vertices : (V, 3) array
        Mesh vertices.
    faces : (F, 3) int array
        Vertex indices of each triangle, counter-clockwise seen from outside.
    crease_deg : float
        Faces whose normal differs from the triangle's own by more than this angle (degrees) are left out of
        its corner normals, so sharp edges keep their face normals.

    Returns
    -------
    corner : (F, 3, 3) array
        Unit corner normal of each face's three corners (row k: corner k).
    n_face : (F, 3) array
        Unit face normals.
    """
    tri = vertices[faces]
    n_face = _unit_rows(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]))
    weights = np.empty((len(faces), 3))      # Max's weights |e1 x e2| / (|e1|^2 |e2|^2) at each corner
    for k in range(3):
        e1, e2 = tri[:, (k + 1) % 3] - tri[:, k], tri[:, (k + 2) % 3] - tri[:, k]
        l1, l2 = np.einsum("ij,ij->i", e1, e1), np.einsum("ij,ij->i", e2, e2)
        with np.errstate(divide="ignore", invalid="ignore"):
            weights[:, k] = np.nan_to_num(np.linalg.norm(np.cross(e1, e2), axis=1) / (l1 * l2))
    # faces around each vertex, as a padded table (V, deg) with -1
    order = np.argsort(faces.ravel(), kind="stable")
    v_sorted = faces.ravel()[order]
    counts = np.bincount(v_sorted, minlength=len(vertices))
    deg = int(counts.max())
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    slot = np.arange(len(order)) - starts[v_sorted]
    ring_face = -np.ones((len(vertices), deg), int)
    ring_corner = np.zeros((len(vertices), deg), int)
    ring_face[v_sorted, slot], ring_corner[v_sorted, slot] = order // 3, order % 3
    cos_crease = np.cos(np.deg2rad(crease_deg))
    out = np.empty((len(faces), 3, 3))
    for k in range(3):
        rf, rc = ring_face[faces[:, k]], ring_corner[faces[:, k]]          # (F, deg)
        n_ring = n_face[rf]                                                # (F, deg, 3)
        keep = (rf >= 0) & (np.einsum("fdi,fi->fd", n_ring, n_face) >= cos_crease)
        w = np.where(keep, weights[rf, rc], 0.0)
        out[:, k] = _unit_rows(np.einsum("fd,fdi->fi", w, n_ring))
    return out, n_face


class MeshSurface(Surface):
    """A closed, outward-oriented triangle mesh in the object frame (vertices (V, 3), faces (F, 3))."""

    kind = "mesh"

    def __init__(self, vertices, faces, crease_deg=30.0, name="mesh"):
        self.vertices = np.asarray(vertices, float)
        self.faces = np.asarray(faces, int)
        self.name = name
        self.crease_deg = float(crease_deg)
        self._tri = self.vertices[self.faces]
        self._corner_n, self.face_normals = corner_normals(self.vertices, self.faces, crease_deg)

    @property
    def size(self):
        """Largest extent of the bounding box (length units)."""
        return float(np.ptp(self.vertices, axis=0).max())

    def closest(self, point):
        """Closest point of the mesh to ``point``.

        Parameters
        ----------
        point : (3,) array_like
            Query point in the object frame.

        Returns
        -------
        c : (3,) array
            Closest point on the mesh.
        face : int
            Index of the triangle it lies on.
        bary : (3,) array
            Its barycentric coordinates in that triangle (non-negative, summing to 1).
        """
        p = np.asarray(point, float)
        c = closest_points_on_triangles(self._tri, p)
        d2 = np.einsum("ij,ij->i", c - p, c - p)
        f = int(np.argmin(np.where(np.isfinite(d2), d2, np.inf)))    # a degenerate face gives nan
        a, b, cc = self._tri[f]
        T = np.column_stack([b - a, cc - a])
        vw = np.linalg.lstsq(T, c[f] - a, rcond=None)[0]
        bary = np.clip(np.array([1.0 - vw.sum(), vw[0], vw[1]]), 0.0, 1.0)
        return c[f], f, bary / bary.sum()

    def normal_at(self, face, bary):
        """Phong normal: the barycentric mix of the face's corner normals, normalised.

        Parameters
        ----------
        face : int
            Triangle index.
        bary : (3,) array
            Barycentric coordinates in that triangle.

        Returns
        -------
        (3,) array
            Unit outward normal in the object frame.
        """
        n = bary @ self._corner_n[face]
        return n / np.linalg.norm(n)

    # the Surface protocol (u = a point of the mesh)
    def parameters_of(self, point):
        """Parameters of the mesh point closest to ``point`` (a mesh point is its own parameter).

        Parameters
        ----------
        point : (3,) array_like
            Any point, in the object frame.

        Returns
        -------
        (3,) array
            The closest point on the mesh.
        """
        return self.closest(point)[0]

    def point(self, u):
        """The point of parameter ``u`` (the identity: u is the point).

        Parameters
        ----------
        u : (3,) array_like
            A point of the mesh, which is its own parameter.

        Returns
        -------
        (3,) array
            ``u`` as floats.
        """
        return np.asarray(u, float)

    def normal(self, u):
        """Phong normal at the mesh point closest to ``u``.

        Parameters
        ----------
        u : (3,) array_like
            A point of the mesh (or near it).

        Returns
        -------
        (3,) array
            Unit outward normal (:meth:`normal_at` of the closest face).
        """
        _, f, bary = self.closest(u)
        return self.normal_at(f, bary)

    def frame(self, u):
        """Contact frame at ``u``: z the normal, x along e_z x n (as the Gauss frames of spheres and cylinders about
        z, so friction pyramids line up with the primitive's), x along e_x where n is parallel to e_z.

        Parameters
        ----------
        u : (3,) array_like
            Where on the mesh.

        Returns
        -------
        (3, 3) array
            Columns x, y, z of the frame in the object frame.
        """
        n = self.normal(u)
        x = np.cross([0.0, 0.0, 1.0], n)
        return frame_from_normal(n, x if np.linalg.norm(x) > 1e-9 else [1.0, 0.0, 0.0])

    def distance(self, point):
        """Signed distance (outside > 0): the offset from the closest point, signed by the side of its face normal.

        Parameters
        ----------
        point : (3,) array_like
            The point to measure from (object frame).

        Returns
        -------
        float
            Distance in length units.
        """
        p = np.asarray(point, float)
        c, f, _ = self.closest(p)
        d = float(np.linalg.norm(p - c))
        return d if (p - c) @ self.face_normals[f] >= 0 else -d

    def jacobian_point(self, u):
        """A mesh has no point Jacobian (no second-order geometry); ``jacobian_normal`` is the same method.

        Parameters
        ----------
        u : (3,) array_like
            A point of the mesh (unused).

        Raises
        ------
        MeshCurvatureError
            Always: rolling on a mesh is not supported.
        """
        raise MeshCurvatureError("a mesh surface has no curvature: rolling on a mesh is not supported")

    jacobian_normal = jacobian_point
