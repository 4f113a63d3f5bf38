"""Mesh objects: projection onto the surface, smooth normals, statics and optimisation against primitives."""
from __future__ import annotations

import numpy as np
import pytest

from kdh_kb.documents.optimize import optimize_document
from kdh_kb.io.taskfile import load_task
from kdh_kb.math.mesh import MeshSurface, closest_points_on_triangles

trimesh = pytest.importorskip("trimesh")

R = 30.0
POINTS = [[R, 0, 0], [-R / 2, R * np.sqrt(3) / 2, 0], [-R / 2, -R * np.sqrt(3) / 2, 0]]


def _sphere_task(tmp_path, object_lines, points=POINTS, name="t.yaml"):
    contacts = "\n".join(f"  - {{model: PF, point: {list(map(float, p))}, mu_t: 0.4, f_max: 20000}}" for p in points)
    text = f"""task: ball
units: {{length: mm, force: mN, moment: mN*mm, angle: deg}}
hand: none
object:
{object_lines}
  position: [0, 0, 0]
contacts:
{contacts}
force_area:
  box: {{fx: [-300, 300], fy: [0, 200], fz: [-500, 500], mx: [0, 0], my: [-2000, 0], mz: [0, 1000]}}
  keep: distinct
optimizer: {{solver: lp}}
"""
    (tmp_path / name).write_text(text)
    return tmp_path / name


@pytest.fixture(scope="module")
def icosphere_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("mesh") / "ico.stl"
    trimesh.creation.icosphere(subdivisions=5, radius=R).export(path)
    return path


def test_icosphere_normals_within_1e3_rad_of_the_sphere(icosphere_file):
    mesh = trimesh.load(icosphere_file)
    surf = MeshSurface(mesh.vertices, mesh.faces)
    u = np.random.default_rng(1).normal(size=(300, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    for n_true in u:
        n = surf.normal(surf.parameters_of(R * n_true))
        assert np.arccos(min(1.0, n @ n_true)) < 1e-3
        assert abs(surf.distance(R * n_true)) < 1e-3 * R        # the chord error of the mesh, outside > 0
        assert surf.distance(0.9 * R * n_true) < 0 < surf.distance(1.1 * R * n_true)


@pytest.mark.parametrize("solver", ["lp", "socp"])
def test_icosphere_optimised_lambda_within_half_percent_of_the_sphere(tmp_path, icosphere_file, solver):
    exact = load_task(_sphere_task(tmp_path, f"  shape: sphere\n  radius: {R}", name="s.yaml"))
    meshed = load_task(_sphere_task(tmp_path, f"  mesh: {icosphere_file}", name="m.yaml"))
    for c, d in zip(exact.grasp.contacts, meshed.grasp.contacts):
        assert np.arccos(min(1.0, c.normal_o @ d.normal_o)) < 1e-3
        assert abs(meshed.contact_offsets[d.name]) < 1e-3 * R
    for c, d in zip(exact.grasp.contacts, meshed.grasp.contacts):   # the same tangent axes (pyramid sides)
        np.testing.assert_allclose(d.A_oi_o, c.A_oi_o, atol=1e-3)
    a, b = optimize_document(exact, solver=solver), optimize_document(meshed, solver=solver)
    lam_a, lam_b = np.asarray(a["lambda"], float), np.asarray(b["lambda"], float)
    assert a["success"] and b["success"]
    assert np.linalg.norm(lam_a) > 100.0                       # a real squeeze, not a zero vector
    np.testing.assert_allclose(lam_b, lam_a, rtol=5e-3)
    assert abs(b["value"] - a["value"]) <= 5e-3 * abs(a["value"])


def test_closest_points_against_a_dense_sampling():
    """The closest point of each Voronoi region (face, edges, vertices) is no farther than any sampled point."""
    rng = np.random.default_rng(2)
    tri = rng.normal(size=(50, 3, 3))
    s, t = np.meshgrid(np.linspace(0, 1, 60), np.linspace(0, 1, 60))
    keep = (s + t) <= 1
    s, t = s[keep], t[keep]
    for _ in range(10):
        p = 2 * rng.normal(size=3)
        c = closest_points_on_triangles(tri, p)
        d = np.linalg.norm(c - p, axis=1)
        samples = tri[:, None, 0] + s[None, :, None] * (tri[:, None, 1] - tri[:, None, 0]) + \
            t[None, :, None] * (tri[:, None, 2] - tri[:, None, 0])
        d_sampled = np.linalg.norm(samples - p, axis=2).min(axis=1)
        assert np.all(d <= d_sampled + 1e-12)
        assert np.all(d >= d_sampled - 0.05)          # and close to it (the grid's spacing)


def test_box_mesh_keeps_face_normals_at_the_edges():
    box = trimesh.creation.box((10.0, 20.0, 30.0))
    surf = MeshSurface(box.vertices, box.faces)
    np.testing.assert_allclose(surf.normal(surf.parameters_of([4.99, 9.99, 2.0])), [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(surf.normal(surf.parameters_of([5.0, 3.0, -14.0])), [1, 0, 0], atol=1e-12)
