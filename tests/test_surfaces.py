import numpy as np
import pytest

from kdh_kb.math.planar_surfaces import BoxFace, Plane
from kdh_kb.math.surfaces import Cylinder, Ellipsoid, Sphere

SURFACES = [
    (Sphere(7.0), [0.4, 0.3]),
    (Cylinder(5.0, 40.0), [1.2, 3.0]),
    (Plane(), [1.5, -2.0]),
    (BoxFace((3.0, 4.0, 5.0), "+x"), [1.0, 2.0]),
    (BoxFace((3.0, 4.0, 5.0), "-y"), [1.0, -2.0]),
    (BoxFace((3.0, 4.0, 5.0), "-z"), [0.5, 0.5]),
    (Ellipsoid((3.0, 5.0, 8.0)), [0.7, -0.4]),
]


def central_difference(fn, u, h=1e-6):
    u = np.asarray(u, float)
    cols = []
    for k in range(2):
        du = np.zeros(2)
        du[k] = h
        cols.append((fn(u + du) - fn(u - du)) / (2 * h))
    return np.column_stack(cols)


@pytest.mark.parametrize("surf,u", SURFACES, ids=lambda s: getattr(s, "kind", ""))
def test_jacobians_match_finite_differences(surf, u):
    assert np.allclose(surf.jacobian_point(u), central_difference(surf.point, u), atol=1e-7)
    assert np.allclose(surf.jacobian_normal(u), central_difference(surf.normal, u), atol=1e-7)


@pytest.mark.parametrize("surf,u", SURFACES, ids=lambda s: getattr(s, "kind", ""))
def test_normal_is_unit_and_perpendicular_to_the_tangents(surf, u):
    n = surf.normal(u)
    assert np.isclose(np.linalg.norm(n), 1.0)
    assert np.allclose(n @ surf.jacobian_point(u), 0.0, atol=1e-12)


@pytest.mark.parametrize("surf,u", SURFACES, ids=lambda s: getattr(s, "kind", ""))
def test_gauss_frame_is_right_handed_with_z_the_normal(surf, u):
    F = surf.frame(u)
    assert np.allclose(F.T @ F, np.eye(3)) and np.isclose(np.linalg.det(F), 1.0)
    assert np.allclose(F[:, 2], surf.normal(u))


@pytest.mark.parametrize("surf,u", SURFACES, ids=lambda s: getattr(s, "kind", ""))
def test_parameters_of_inverts_point_and_distance_is_zero_on_the_surface(surf, u):
    p = surf.point(u)
    assert np.allclose(surf.point(surf.parameters_of(p)), p)
    assert abs(surf.distance(p)) < 1e-9
    outside = p + 0.5 * surf.normal(u)
    assert surf.distance(outside) > 0
    inside = p - 0.1 * surf.normal(u)
    assert surf.distance(inside) < 0


def test_outward_normals_point_away_from_the_centre():
    for surf, u in SURFACES:
        if surf.kind in ("sphere", "ellipsoid", "box"):
            assert surf.point(u) @ surf.normal(u) > 0
        elif surf.kind == "cylinder":   # outward from the axis (the z component of the point is the height)
            p = surf.point(u)
            assert np.array([p[0], p[1], 0.0]) @ surf.normal(u) > 0


def test_domain_limits():
    c = Cylinder(5.0, 40.0)
    assert c.in_domain([0.0, 20.0]) and not c.in_domain([0.0, 20.5])
    b = BoxFace((3.0, 4.0, 5.0), "+z")
    assert b.in_domain([3.0, -4.0]) and not b.in_domain([3.1, 0.0])


def _stacked_parameters(u, rng):
    """Five parameter pairs about u, shape (5, 2)."""
    return np.asarray(u, float) + 0.2 * rng.normal(size=(5, 2))


@pytest.mark.parametrize("surf,u", SURFACES, ids=lambda s: getattr(s, "kind", ""))
def test_stacked_parameters_give_the_stacked_values_and_their_jacobians_match_finite_differences(surf, u):
    U = _stacked_parameters(u, np.random.default_rng(5))
    for name, shape in (("point", (3,)), ("normal", (3,)), ("jacobian_point", (3, 2)), ("jacobian_normal", (3, 2)),
                        ("frame", (3, 3))):
        got = getattr(surf, name)(U)
        assert got.shape == (5,) + shape, name
        for k in range(5):
            assert np.array_equal(got[k], getattr(surf, name)(U[k])), (name, k)
    for k in range(5):       # each stacked row is the derivative of the stacked values (not just a copy)
        assert np.allclose(surf.jacobian_point(U)[k], central_difference(surf.point, U[k]), atol=1e-7)
        assert np.allclose(surf.jacobian_normal(U)[k], central_difference(surf.normal, U[k]), atol=1e-7)
    U3 = U[:4].reshape(2, 2, 2)      # any batch shape
    assert surf.point(U3).shape == (2, 2, 3) and np.array_equal(surf.point(U3)[1, 0], surf.point(U[2]))


def test_gauss_frame_at_a_pole_uses_the_second_parameter_line():
    s = Sphere(2.0)
    U = np.array([[0.3, np.pi / 2], [0.3, 0.2]])        # the north pole (dr/du1 = 0) and a regular point
    F = s.frame(U)
    assert np.all(np.isfinite(F))
    for A in F:
        assert np.allclose(A.T @ A, np.eye(3), atol=1e-12) and np.isclose(np.linalg.det(A), 1.0)
    # at the pole: y along the projected dr/du2 direction's turn, x = y x n, z the normal
    t2 = s.jacobian_point(U[0])[:, 1]
    assert np.allclose(F[0][:, 2], [0.0, 0.0, 1.0], atol=1e-12)
    assert np.allclose(np.cross(F[0][:, 2], F[0][:, 0]), F[0][:, 1]) and abs(F[0][:, 0] @ t2) < 1e-12
