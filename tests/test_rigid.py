import numpy as np
import pytest

from kdh_kb.math.rigid import (
    check_rotation,
    frame_from_normal,
    rotation_about_axis,
    rotation_angle_axis,
    rotation_between,
    screw_pose_update,
    screw_translation,
    skew,
    so3_exp,
    so3_log,
    wrench_transform,
)

rng = np.random.default_rng(0)


def random_unit():
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def paper_t(r, p, phi):
    """The printed components of t(a, phi) (section 3.1), typed in as they stand."""
    rx, ry, rz = r
    px, py, pz = p
    s, v = np.sin(phi), 1 - np.cos(phi)
    return np.array([
        (rz * py - ry * pz) * s - (rx * rz * pz - rz**2 * px + rx * ry * py - ry**2 * px) * v,
        (rx * pz - rz * px) * s - (ry * rz * pz - rz**2 * py + rx * ry * px - rx**2 * py) * v,
        (rx * py - ry * px) * s - (-ry * rz * py + ry**2 * pz - rx * rz * px + rx**2 * pz) * v,
    ])


def test_skew_is_cross_product():
    a, b = rng.normal(size=3), rng.normal(size=3)
    assert np.allclose(skew(a) @ b, np.cross(a, b))
    assert np.allclose(skew(a).T, -skew(a))


def test_rotation_about_axis_is_exponential_of_skew():
    from scipy.linalg import expm
    for _ in range(10):
        r, phi = random_unit(), rng.uniform(-3, 3)
        R = rotation_about_axis(r, phi)
        assert np.allclose(R, expm(phi * skew(r)), atol=1e-12)
        assert np.allclose(R @ r, r)  # the axis is fixed
        check_rotation(R)


def test_so3_exp_is_the_matrix_exponential_and_so3_log_its_inverse_below_pi():
    from scipy.linalg import expm
    for scale in (3.0, 1.0, 1e-4, 1e-9):
        theta = random_unit() * rng.uniform(0.1, 1.0) * scale
        E = so3_exp(theta)
        assert np.allclose(E, expm(skew(theta)), rtol=0, atol=1e-13)
        assert np.allclose(so3_log(E), theta, rtol=1e-10, atol=1e-22)   # atan2: relative accuracy when small
    assert np.array_equal(so3_exp(np.zeros(3)), np.eye(3))
    assert np.array_equal(so3_log(np.eye(3)), np.zeros(3))


def test_screw_translation_matches_the_printed_formula():
    """x and y as printed.  The extracted z component has the opposite sign of the x and y pattern (a sign
    lost in the PDF extraction, see GUIDE 1); (I - R) p, which keeps the axis fixed (next test), is the
    reading we implement, and it is the printed z row with its sign restored."""
    for _ in range(10):
        r, p, phi = random_unit(), rng.normal(size=3) * 10, rng.uniform(-3, 3)
        t, t_paper = screw_translation(r, p, phi), paper_t(r, p, phi)
        assert np.allclose(t[:2], t_paper[:2], atol=1e-10)
        assert np.allclose(t[2], -t_paper[2], atol=1e-10)


def test_screw_pose_update_keeps_axis_points_fixed():
    """Points on the screw axis only translate along it by s: the defining property of a screw motion."""
    r_o_h, A_o_h = rng.normal(size=3), rotation_about_axis(random_unit(), 0.7)
    r, p, phi, s = random_unit(), rng.normal(size=3), 1.1, 2.5
    r_new, A_new = screw_pose_update(r_o_h, A_o_h, r, p, phi, s)
    for u in (-1.0, 0.0, 3.0):
        x_o = p + u * r  # a point of the axis, object coordinates
        before = r_o_h + A_o_h @ x_o
        after = r_new + A_new @ x_o
        assert np.allclose(after - before, s * (A_o_h @ r))
    # a point off the axis turns by phi about it
    x_o = p + np.cross(r, random_unit())
    after = r_new + A_new @ x_o - s * (A_o_h @ r)
    expected = r_o_h + A_o_h @ (p + rotation_about_axis(r, phi) @ (x_o - p))
    assert np.allclose(after, expected)


def test_wrench_transform_moves_the_reference_point():
    A, r = rotation_about_axis(random_unit(), 0.4), rng.normal(size=3)
    f, m = rng.normal(size=3), rng.normal(size=3)
    w_b = wrench_transform(A, r) @ np.concatenate([f, m])
    assert np.allclose(w_b[:3], A @ f)
    assert np.allclose(w_b[3:], A @ m + np.cross(r, A @ f))


def test_wrench_transform_composes():
    A1, r1 = rotation_about_axis(random_unit(), 0.3), rng.normal(size=3)
    A2, r2 = rotation_about_axis(random_unit(), 1.3), rng.normal(size=3)
    # frame a in b (A1, r1), b in c (A2, r2) -> a in c
    T_ac = wrench_transform(A2 @ A1, r2 + A2 @ r1)
    assert np.allclose(T_ac, wrench_transform(A2, r2) @ wrench_transform(A1, r1))


def test_rotation_between_and_frames():
    for _ in range(5):
        a, b = random_unit(), random_unit()
        R = rotation_between(a, b)
        assert np.allclose(R @ a, b)
        check_rotation(R)
    R = rotation_between([0, 0, 1], [0, 0, -1])
    assert np.allclose(R @ [0, 0, 1], [0, 0, -1])
    n = random_unit()
    F = frame_from_normal(n, x_hint=[1, 0, 0])
    check_rotation(F)
    assert np.allclose(F[:, 2], n)


def test_rotation_angle_axis_roundtrip():
    r, phi = random_unit(), 2.0
    angle, axis = rotation_angle_axis(rotation_about_axis(r, phi))
    assert np.isclose(angle, phi) and np.allclose(axis, r)


def test_check_rotation_says_what_is_wrong():
    with pytest.raises(ValueError, match="shape"):
        check_rotation(np.eye(2))
    with pytest.raises(ValueError, match="orthonormal"):
        check_rotation(2 * np.eye(3))
    with pytest.raises(ValueError, match="reflection"):
        check_rotation(np.diag([1.0, 1.0, -1.0]))
