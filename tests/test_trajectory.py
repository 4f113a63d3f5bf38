"""Object trajectories of section 3.1: the paper's t(a, phi), R(a, phi), time laws and the twist."""
import numpy as np
import pytest

from kdh_kb.math.rigid import rotation_about_axis, screw_pose_update, skew
from kdh_kb.math.screw import TIME_LAWS, ScrewTrajectory, step_times, time_law

RNG = np.random.default_rng(5)


def random_rotation():
    q = RNG.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def printed_t(r, p, phi):
    """The components of t(a, phi) as printed in section 3.1 (rows x and y; row z from the same
    derivation: its leading sign is lost in the text extraction)."""
    rx, ry, rz = r
    px, py, pz = p
    s, v = np.sin(phi), 1 - np.cos(phi)
    return np.array([
        (rz * py - ry * pz) * s - (rx * rz * pz - rz**2 * px + rx * ry * py - ry**2 * px) * v,
        (rx * pz - rz * px) * s - (ry * rz * pz - rz**2 * py + rx * ry * px - rx**2 * py) * v,
        (ry * px - rx * py) * s + ((rx**2 + ry**2) * pz - rx * rz * px - ry * rz * py) * v,
    ])


def random_trajectory(law="quintic"):
    r = RNG.normal(size=3)
    return ScrewTrajectory(RNG.normal(size=3) * 50, random_rotation(), r, RNG.normal(size=3) * 20,
                           phi_ges=1.3, s_ges=-17.0, duration=2.5, law=law)


def test_time_laws_start_at_0_end_at_1_and_derivative_matches_finite_differences():
    for name in TIME_LAWS:
        assert time_law(name, 0.0)[0] == 0.0 and time_law(name, 1.0)[0] == pytest.approx(1.0, abs=1e-15)
        for tau in np.linspace(0.05, 0.95, 7):
            h = 1e-6
            fd = (time_law(name, tau + h)[0] - time_law(name, tau - h)[0]) / (2 * h)
            assert time_law(name, tau)[1] == pytest.approx(fd, abs=1e-8)
    for name in ("cubic", "quintic"):   # smooth laws start and stop at rest
        assert time_law(name, 0.0)[1] == 0.0 and time_law(name, 1.0)[1] == pytest.approx(0.0, abs=1e-12)


def test_pose_is_the_papers_formula_and_the_foundation_screw_update():
    tr = random_trajectory()
    for t in (0.0, 0.7, 1.9, 2.5):
        phi, s, _, _ = tr.phi_s(t)
        r_ref, A_ref = screw_pose_update(tr.r0_o_h, tr.A0_o_h, tr.direction, tr.point, phi, s)
        r, A = tr.pose(t)
        assert np.allclose(r, r_ref, atol=1e-12) and np.allclose(A, A_ref, atol=1e-14)
        # written out with the printed components of t(a, phi)
        r_printed = tr.r0_o_h + tr.A0_o_h @ printed_t(tr.direction, tr.point, phi) + tr.A0_o_h @ (s * tr.direction)
        assert np.allclose(r, r_printed, atol=1e-11)
    assert np.allclose(tr.pose(0.0)[0], tr.r0_o_h) and np.allclose(tr.pose(0.0)[1], tr.A0_o_h)


def test_screw_axis_is_invariant_points_on_it_only_slide():
    tr = random_trajectory()
    r, A = tr.pose(tr.duration)
    for u in (-3.0, 0.0, 5.0):
        x_o = tr.point + u * tr.direction                       # a point of the axis, object frame
        x_before = tr.r0_o_h + tr.A0_o_h @ x_o
        x_after = r + A @ x_o
        assert np.allclose(x_after - x_before, tr.s_ges * tr.A0_o_h @ tr.direction, atol=1e-10)
    angle = np.arccos(np.clip((np.trace(tr.A0_o_h.T @ A) - 1) / 2, -1, 1))
    assert angle == pytest.approx(abs(tr.phi_ges), abs=1e-12)


@pytest.mark.parametrize("law", sorted(TIME_LAWS))
def test_twist_against_central_finite_differences_of_the_pose(law):
    tr = random_trajectory(law)
    h = 1e-6
    for t in (0.3, 1.25, 2.2):
        (r1, A1), (r2, A2) = tr.pose(t - h), tr.pose(t + h)
        v_fd = (r2 - r1) / (2 * h)
        dA = (A2 - A1) / (2 * h)
        W = dA @ tr.pose(t)[1].T                               # = S(w)
        w_fd = np.array([W[2, 1], W[0, 2], W[1, 0]])
        V = tr.twist(t)
        assert np.allclose(V[:3], v_fd, atol=1e-6 * max(1.0, np.abs(v_fd).max()))
        assert np.allclose(V[3:], w_fd, atol=1e-7)
        assert np.allclose(skew(V[3:]), W, atol=1e-7)


def test_pure_rotation_about_an_axis_through_the_origin_keeps_the_origin():
    tr = ScrewTrajectory(np.zeros(3), np.eye(3), [0, 0, 1], [0, 0, 0], np.pi / 2, 0.0, 1.0, "linear")
    r, A = tr.pose(1.0)
    assert np.allclose(r, 0) and np.allclose(A, rotation_about_axis([0, 0, 1], np.pi / 2))


def test_bad_specifications_say_what_is_wrong():
    with pytest.raises(ValueError, match="zero vector"):
        ScrewTrajectory(np.zeros(3), np.eye(3), [0, 0, 0], [0, 0, 0], 0.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="duration must be positive"):
        ScrewTrajectory(np.zeros(3), np.eye(3), [0, 0, 1], [0, 0, 0], 0.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="time law must be one of"):
        ScrewTrajectory(np.zeros(3), np.eye(3), [0, 0, 1], [0, 0, 0], 0.0, 1.0, 1.0, law="septic")
    with pytest.raises(ValueError, match="at least one step"):
        step_times(1.0, 0)
    assert np.allclose(step_times(2.0, 4), [0, 0.5, 1, 1.5, 2])
