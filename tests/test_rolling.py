"""Rolling fingertips (section 3.3) and the contact angle (3.4): M'_i, R'_i against finite differences,
closed-form rolling (a sphere on a plane, a sphere on a sphere), fourth-order convergence of RK4, the
simple IK method, and the torque chain of 4.2."""
import numpy as np
import pytest

from kdh_kb.math.planar_surfaces import BoxFace
from kdh_kb.math.screw import ScrewTrajectory
from kdh_kb.math.surfaces import Cylinder, Sphere
from kdh_kb.models.grasp import Contact, Grasp
from kdh_kb.models.kdh import kdh_finger, kdh_hand
from kdh_kb.models.kinematics import Hand
from kdh_kb.motion.rolling import (
    RollingContact,
    contact_angle_rotation,
    integrate,
    rk4_step,
)
from kdh_kb.motion.rolling_math import torque_matrix_paper

RHO = 10.0
Q0 = np.array([0.0, 0.388, -1.497])      # a KDH finger pose of the peg grasp


def planar_finger(tip_radius=RHO):
    """A KDH finger with its base at the hand origin (base frame = hand frame): with q1 = 0 it moves in the
    base x-z plane, its joints 2 and 3 turning about a = -y."""
    from dataclasses import replace

    f = kdh_finger("1", np.zeros(3), np.eye(3))
    return replace(f, tip_radius=tip_radius)


def tip_frame(finger, q):
    return finger.forward_hand(q)


def plane_setup(finger, q0, half=(200.0, 200.0, 5.0)):
    """A plane (box face +z) touching the tip at the front of the fingertip (eta = 0): object pose."""
    c, A_f = tip_frame(finger, q0)
    n = -A_f[:, 0]                                   # outward normal of the plane, towards the tip centre
    a = np.array([0.0, -1.0, 0.0])                   # joint axis of joints 2, 3
    t = np.cross(a, n)
    A_o_h = np.column_stack([t, np.cross(n, t), n])
    p_c = c - RHO * n
    r_o_h = p_c - half[2] * n
    return BoxFace(half, "+z"), r_o_h, A_o_h, p_c


def state_at(rc, q, p_c, r_o_h, A_o_h):
    return rc.initial_state(q, A_o_h.T @ (p_c - r_o_h), r_o_h, A_o_h)


def newton(res, x0, tol=1e-14, iters=50):
    x = np.array(x0, float)
    for _ in range(iters):
        r = res(x)
        J = np.column_stack([(res(x + h) - res(x - h)) / 2e-7 for h in np.eye(len(x)) * 1e-7])
        dx = np.linalg.lstsq(J, -r, rcond=None)[0]
        x += dx
        if np.linalg.norm(dx) < tol:
            break
    return x


# ------------------------------------------------------------------------------------------------
def test_rolling_matrices_against_finite_differences_of_the_three_constraints():
    """M' xdot - R' V equals [c1; c2 - c1; c3] with c1 the relative velocity of the material points,
    c2 the rate of the point gap, c3 the rate of n_t + n_o (all by central differences)."""
    rng = np.random.default_rng(1)
    finger = kdh_hand().finger("2")
    surf = Cylinder(12.5, 120.0)
    rc = RollingContact(finger, surf)
    x = np.concatenate([Q0 + [0.1, -0.05, 0.2], [-0.4, 0.3], [0.7, 4.0]])
    tr = ScrewTrajectory([1.0, -2.0, -170.0], np.eye(3), rng.normal(size=3), rng.normal(size=3) * 10,
                         0.8, 12.0, 1.0, "cubic")
    t = 0.4
    r_o_h, A_o_h = tr.pose(t)
    V = tr.twist(t)
    xdot = rng.normal(size=7)
    M, R = rc.rolling_matrices(x, r_o_h, A_o_h)
    assert M.shape == (9, 7) and R.shape == (9, 6)
    h = 1e-6

    def parts(e):
        xe = x + e * xdot
        re, Ae = tr.pose(t + e)
        q, eta, xi = rc.split(xe)
        r_f, A_f, _, _ = rc.kinematics(q)
        q0, eta0, xi0 = rc.split(x)
        tip_mat = r_f + A_f @ rc.tip_point_f(eta0)              # material point of the tip (eta frozen)
        obj_mat = re + Ae @ surf.point(xi0)                      # material point of the object (xi frozen)
        gap = r_f + A_f @ rc.tip_point_f(eta) - (re + Ae @ surf.point(xi))
        nsum = A_f @ rc.tip.normal(eta) + Ae @ surf.normal(xi)
        return tip_mat - obj_mat, gap, nsum

    p1, p2 = parts(h), parts(-h)
    c1, c2, c3 = [(a - b) / (2 * h) for a, b in zip(p1, p2)]
    lhs = M @ xdot - R @ V
    assert np.allclose(lhs[:3], c1, atol=1e-6)
    assert np.allclose(lhs[3:6], c2 - c1, atol=1e-6)
    assert np.allclose(lhs[6:], c3, atol=1e-8)


def test_rolling_rate_solves_the_nine_equations_exactly_on_the_contact_manifold():
    finger = kdh_hand().finger("1")
    surf = Cylinder(12.5, 120.0)
    rc = RollingContact(finger, surf)
    task_hand = kdh_hand()
    r_o_h, A_o_h = np.array([0.0, 0.0, -175.0]), np.eye(3)
    p_obj = surf.point([np.pi / 2, 0.0])
    q = task_hand.finger("1").inverse(r_o_h + p_obj + RHO * surf.normal([np.pi / 2, 0.0]))
    x = rc.initial_state(q, p_obj, r_o_h, A_o_h)
    assert max(rc.residuals(x, r_o_h, A_o_h)) < 1e-12
    M, R = rc.rolling_matrices(x, r_o_h, A_o_h)
    assert np.linalg.matrix_rank(M) == 7
    V = np.array([1.0, -0.5, 3.0, 0.02, -0.01, 0.05])
    xdot = rc.rate(x, r_o_h, A_o_h, V)
    assert np.linalg.norm(M @ xdot - R @ V) < 1e-10 * np.linalg.norm(R @ V)


def plane_closed_form(finger, q0, p_c, r_o_h0, A_o_h, surf, s):
    """The sphere-on-plane closed form: c(q) - rho (theta - theta0) (a x n) = c0 + s t, q1 = 0."""
    n, t_dir, a = A_o_h[:, 2], A_o_h[:, 0], np.array([0.0, -1.0, 0.0])
    c0 = finger.forward_hand(q0)[0]
    th0 = q0[1] + q0[2]

    def res(u):
        q = np.array([0.0, u[0], u[1]])
        c = finger.forward_hand(q)[0]
        return c - RHO * (u[0] + u[1] - th0) * np.cross(a, n) - c0 - s * t_dir

    u = newton(res, q0[1:])
    q = np.array([0.0, *u])
    c, A_f = finger.forward_hand(q)
    r_o_h = r_o_h0 + s * t_dir
    xi = surf.parameters_of(A_o_h.T @ (c - RHO * n - r_o_h))
    eta = Sphere(RHO).parameters_of(A_f.T @ (-RHO * n))
    return np.concatenate([q, eta, xi])


def run_plane(steps, s_ges=15.0, law="linear"):
    finger = planar_finger()
    surf, r_o_h, A_o_h, p_c = plane_setup(finger, Q0)
    rc = RollingContact(finger, surf)
    x0 = state_at(rc, Q0, p_c, r_o_h, A_o_h)
    tr = ScrewTrajectory(r_o_h, A_o_h, [1.0, 0.0, 0.0], [0, 0, 0], 0.0, s_ges, 1.0, law)
    out = integrate([rc], [x0], tr.pose_twist, 0.0, 1.0, steps)
    exact = plane_closed_form(finger, Q0, p_c, r_o_h, A_o_h, surf, s_ges)
    return rc, tr, out, exact


def test_sphere_rolling_on_a_plane_matches_the_closed_form():
    rc, tr, out, exact = run_plane(200)
    x = out[-1][0]
    assert np.abs(x - exact).max() < 1e-9
    # rolling really happened: the contact moved on the tip (eta) and on the plane (xi) by equal arcs
    x0 = out[0][0]
    arc_tip = RHO * abs(x[3] - x0[3])
    arc_plane = np.linalg.norm(x[5:7] - x0[5:7] - np.array([0.0, 0.0]))
    assert arc_tip > 1.0
    # on the plane the material point under the tip moves by c-motion minus the plane's own motion
    assert arc_plane == pytest.approx(arc_tip, rel=1e-9)


def test_rk4_converges_at_fourth_order():
    errors = []
    for steps in (5, 10, 20):
        _, _, out, exact = run_plane(steps, s_ges=25.0)
        errors.append(np.abs(out[-1][0] - exact).max())
    r1, r2 = errors[0] / errors[1], errors[1] / errors[2]
    assert errors[2] > 1e-12                    # still well above round-off
    assert 13.0 < r1 < 19.0 and 13.0 < r2 < 19.0, (errors, r1, r2)


def test_sphere_rolling_on_a_rotating_sphere_matches_the_closed_form():
    """Object sphere of radius R turning by phi about its own centre, axis = the joint axes (planar):
    (R + rho) (beta - beta0) - rho (theta - theta0) = R phi and |c - O| = R + rho."""
    finger = planar_finger()
    R_obj = 30.0
    c0, A_f0 = finger.forward_hand(Q0)
    n0 = -A_f0[:, 0]
    O = c0 - (R_obj + RHO) * n0
    a = np.array([0.0, -1.0, 0.0])
    e1 = n0
    e2 = np.cross(a, e1)
    A_o_h = np.column_stack([e1, e2, a])           # object z along the rotation axis: contact on its equator
    surf = Sphere(R_obj)
    rc = RollingContact(finger, surf)
    x0 = rc.initial_state(Q0, A_o_h.T @ (c0 - RHO * n0 - O), O, A_o_h)
    assert max(rc.residuals(x0, O, A_o_h)) < 1e-12
    phi_ges = 0.6
    tr = ScrewTrajectory(O, A_o_h, [0, 0, 1], [0, 0, 0], phi_ges, 0.0, 1.0, "quintic")
    out = integrate([rc], [x0], tr.pose_twist, 0.0, 1.0, 400)
    th0 = Q0[1] + Q0[2]

    def beta(c):
        n = (c - O) / np.linalg.norm(c - O)
        return np.arctan2(n @ e2, n @ e1)

    def res(u):
        c = finger.forward_hand(np.array([0.0, *u]))[0]
        return np.array([np.linalg.norm(c - O) - (R_obj + RHO),
                         (R_obj + RHO) * beta(c) - RHO * (u[0] + u[1] - th0) - R_obj * phi_ges])

    u = newton(res, Q0[1:])
    x = out[-1][0]
    assert np.abs(x[:3] - [0.0, *u]).max() < 1e-9
    r_o_h, A = tr.pose(1.0)
    assert max(rc.residuals(x, r_o_h, A)) < 1e-9
    # the object's material contact point: at angle beta - phi on the object's equator
    c = finger.forward_hand(x[:3])[0]
    assert x[5] == pytest.approx(beta(c) - phi_ges, abs=1e-9) and abs(x[6]) < 1e-9


def test_contact_constraints_hold_along_a_long_screw_trajectory():
    hand = kdh_hand()
    surf = Cylinder(12.5, 120.0)
    r_o_h, A_o_h = np.array([0.0, 0.0, -175.0]), np.eye(3)
    rcs, X = [], []
    for name, ang in (("1", 90), ("2", 210), ("3", 330)):
        u = np.array([np.deg2rad(ang), 0.0])
        q = hand.finger(name).inverse(r_o_h + surf.point(u) + RHO * surf.normal(u))
        rc = RollingContact(hand.finger(name), surf)
        rcs.append(rc)
        X.append(rc.initial_state(q, surf.point(u), r_o_h, A_o_h))
    tr = ScrewTrajectory(r_o_h, A_o_h, [0.3, -0.2, 1.0], [2.0, 1.0, -10.0], np.deg2rad(25), -25.0, 10.0, "quintic")
    out = integrate(rcs, X, tr.pose_twist, 0.0, 10.0, 1000)
    worst = 0.0
    for k in range(0, 1001, 50):
        r, A = tr.pose(k * 0.01)
        for rc, x in zip(rcs, out[k]):
            worst = max(worst, *rc.residuals(x, r, A))
    assert worst < 1e-7
    moved = max(np.abs(out[-1][i][5:7] - X[i][5:7]).max() for i in range(3))
    assert moved > 1.0                       # the contacts really rolled over the peg


def test_point_fingertip_under_pure_translation_matches_the_ik_answer():
    """Without a tip radius there is no rolling: xi stays, and the integrated joint angles equal the IK
    joint angles of the simple method at every step."""
    hand = kdh_hand()
    from dataclasses import replace

    finger = replace(hand.finger("1"), tip_radius=0.0)
    surf = Cylinder(12.5, 120.0)
    r_o_h, A_o_h = np.array([0.0, 0.0, -175.0]), np.eye(3)
    u = np.array([np.pi / 2, 0.0])
    rc = RollingContact(finger, surf)
    q0 = finger.inverse(r_o_h + surf.point(u))
    x0 = rc.initial_state(q0, surf.point(u), r_o_h, A_o_h)
    tr = ScrewTrajectory(r_o_h, A_o_h, [0.2, 0.1, -1.0], [0, 0, 0], 0.0, 20.0, 1.0, "cubic")
    out = integrate([rc], [x0], tr.pose_twist, 0.0, 1.0, 100)
    q_prev = q0
    for k in (25, 50, 100):
        r, A = tr.pose(k / 100)
        x = out[k][0]
        q_ik = rc.ik_joint_angles(x[5:7], r, A, q0=q_prev)
        assert np.abs(x[:3] - q_ik).max() < 1e-9
        assert np.allclose(x[5:7], x0[5:7], atol=1e-14)


def test_sphere_fingertip_ik_with_the_rolled_contacts_reproduces_the_integrated_joints():
    """The IK of the simple method, fed with the rolled object contact xi(t), gives the integrated q(t)
    (tip centre = contact + rho n); with the start contact held fixed it misses by the rolled distance."""
    hand = kdh_hand()
    surf = Cylinder(12.5, 120.0)
    r_o_h, A_o_h = np.array([0.0, 0.0, -175.0]), np.eye(3)
    u = np.array([np.pi / 2, 0.0])
    rc = RollingContact(hand.finger("1"), surf)
    q0 = hand.finger("1").inverse(r_o_h + surf.point(u) + RHO * surf.normal(u))
    x0 = rc.initial_state(q0, surf.point(u), r_o_h, A_o_h)
    tr = ScrewTrajectory(r_o_h, A_o_h, [0, 0, 1.0], [0, 0, 0], 0.0, -20.0, 1.0, "linear")
    out = integrate([rc], [x0], tr.pose_twist, 0.0, 1.0, 200)
    r, A = tr.pose(1.0)
    x = out[-1][0]
    assert np.abs(rc.ik_joint_angles(x[5:7], r, A, q0=x[:3]) - x[:3]).max() < 1e-8
    q_fixed = rc.ik_joint_angles(x0[5:7], r, A, q0=x[:3])
    tip_gap = np.linalg.norm(hand.finger("1").forward_hand(q_fixed)[0] - hand.finger("1").forward_hand(x[:3])[0])
    assert tip_gap == pytest.approx(abs(x[6] - x0[6]), rel=1e-6)   # the contact rolled up the peg's side


def test_contact_angle_rotation_is_the_relative_rotation_of_the_two_contact_frames():
    hand = kdh_hand()
    surf = Cylinder(12.5, 120.0)
    r_o_h, A_o_h = np.array([0.0, 0.0, -175.0]), np.eye(3)
    u = np.array([np.deg2rad(210), 3.0])
    finger = hand.finger("2")
    rc = RollingContact(finger, surf)
    q = finger.inverse(r_o_h + surf.point(u) + RHO * surf.normal(u))
    x = rc.initial_state(q, surf.point(u), r_o_h, A_o_h)
    gamma, A_oi_ti = rc.contact_angle(x, r_o_h, A_o_h)
    _, A_f_h, _, _ = rc.kinematics(q)
    A_ti_h = A_f_h @ rc.tip_contact_frame(x[3:5])
    A_oi_h = A_o_h @ rc.object_contact_frame(x[5:7])
    assert np.allclose(A_oi_ti, A_ti_h.T @ A_oi_h, atol=1e-12)
    assert np.allclose(contact_angle_rotation(0.3) @ contact_angle_rotation(0.3), np.eye(3))  # an involution
    assert np.arccos(np.clip(A_ti_h[:, 0] @ A_oi_h[:, 0], -1, 1)) == pytest.approx(abs(gamma), abs=1e-12)
    # the torques of 4.2 through T_ti,fi T_oi,ti agree with the hand-frame D_i of the grasp
    contact = Contact("PF", surf.point(u), surf.frame(u), mu_t=0.3, finger="2")
    grasp = Grasp([contact], Hand("h", [finger]), r_o_h, A_o_h, joint_angles={"2": q})
    assert np.allclose(torque_matrix_paper(rc, x, A_oi_ti), grasp.D, atol=1e-9 * np.abs(grasp.D).max())


def test_rk4_step_of_a_resting_object_leaves_the_state_unchanged():
    hand = kdh_hand()
    surf = Cylinder(12.5, 120.0)
    r_o_h, A_o_h = np.array([0.0, 0.0, -175.0]), np.eye(3)
    u = np.array([np.pi / 2, 0.0])
    rc = RollingContact(hand.finger("1"), surf)
    q = hand.finger("1").inverse(r_o_h + surf.point(u) + RHO * surf.normal(u))
    x = rc.initial_state(q, surf.point(u), r_o_h, A_o_h)
    (x1,) = rk4_step([rc], [x], lambda t: (r_o_h, A_o_h, np.zeros(6)), 0.0, 0.1)
    assert np.array_equal(x1, x)


def test_tip_contact_off_the_half_sphere_is_detected():
    finger = kdh_hand().finger("1")
    rc = RollingContact(finger, Cylinder(12.5, 120.0))
    assert rc.on_hemisphere(np.array([0.0, 0.0]))          # the front of the tip (along link 3)
    assert not rc.on_hemisphere(np.array([np.pi, 0.0]))    # behind it: inside the finger


def test_fast_paths_equal_the_foundation_and_each_other():
    """kinematics = Finger.forward_hand / jacobian, the assembled rate =
    the left inverse of rolling_matrices, and the stacked RollingHand = finger by finger."""
    from kdh_kb.motion.rolling_hand import RollingHand
    from kdh_kb.motion.rolling_math import left_inverse_solve

    rng = np.random.default_rng(7)
    hand = kdh_hand()
    surf = Cylinder(12.5, 120.0)
    rcs = [RollingContact(hand.finger(n), surf) for n in ("1", "2", "3")]
    r_o_h, A_o_h = np.array([1.0, -2.0, -170.0]), ScrewTrajectory(np.zeros(3), np.eye(3), [1, 2, 3], [0, 0, 0],
                                                                    0.4, 0, 1, "linear").pose(1.0)[1]
    V = rng.normal(size=6)
    X = [np.concatenate([Q0 + rng.normal(size=3) * 0.2, rng.normal(size=2) * 0.4, rng.normal(size=2)]) for _ in rcs]
    for rc, x in zip(rcs, X):
        r_f, A_f, Jv, Jw = rc.kinematics(x[:3])
        r_ref, A_ref = rc.finger.forward_hand(x[:3])
        J_ref = rc.finger.jacobian(x[:3])
        assert np.allclose(r_f, r_ref, atol=1e-12) and np.allclose(A_f, A_ref, atol=1e-14)
        assert np.allclose(np.vstack([Jv, Jw]), J_ref, atol=1e-12)
        M, R = rc.rolling_matrices(x, r_o_h, A_o_h)
        assert np.allclose(rc.rate(x, r_o_h, A_o_h, V), left_inverse_solve(M, R @ V), atol=1e-10)
        assert np.allclose(rc.rate(x, r_o_h, A_o_h, V), np.linalg.lstsq(M, R @ V, rcond=None)[0], atol=1e-8)
    batch = RollingHand(rcs).rates(np.array(X), r_o_h, A_o_h, V)
    assert np.allclose(batch, np.stack([rc.rate(x, r_o_h, A_o_h, V) for rc, x in zip(rcs, X)]), atol=1e-10)


def test_stacked_contact_states_equal_the_finger_by_finger_ones():
    from kdh_kb.motion.rolling_hand import RollingHand

    rng = np.random.default_rng(11)
    hand = kdh_hand()
    surf = Cylinder(12.5, 120.0)
    rcs = [RollingContact(hand.finger(n), surf, x_offset=0.3 * i) for i, n in enumerate(("1", "2", "3"))]
    r_o_h = np.array([1.0, -2.0, -170.0])
    A_o_h = ScrewTrajectory(np.zeros(3), np.eye(3), [3, 1, 2], [0, 0, 0], 0.5, 0, 1, "linear").pose(1.0)[1]
    X = [np.concatenate([Q0 + rng.normal(size=3) * 0.2, rng.normal(size=2) * 0.4, rng.normal(size=2)]) for _ in rcs]
    for a, rc, x in zip(RollingHand(rcs).contact_states(np.array(X), r_o_h, A_o_h), rcs, X):
        b = rc.contact_state(x, r_o_h, A_o_h)
        assert set(a) == set(b)
        for key in a:
            assert np.allclose(a[key], b[key], rtol=1e-10, atol=1e-10), key
        assert b["pos"] > 1e-3 and b["nrm"] > 1e-3          # a state off the contact: residuals say so


@pytest.mark.parametrize("surf", [Cylinder(12.5, 120.0), Sphere(30.0), BoxFace((20, 30, 5), "-x"),
                                  __import__("kdh_kb.math.planar_surfaces", fromlist=["Plane"]).Plane()])
def test_stacked_surface_evaluation_equals_the_surface_methods(surf):
    from kdh_kb.motion.rolling_hand import surface_stack

    rng = np.random.default_rng(3)
    finger = kdh_hand().finger("1")
    rcs = [RollingContact(finger, surf) for _ in range(3)]
    U = rng.normal(size=(3, 2))
    p, n, Jr, Jn = surface_stack(rcs, U)
    for i, u in enumerate(U):
        assert np.allclose(p[i], surf.point(u)) and np.allclose(n[i], surf.normal(u))
        assert np.allclose(Jr[i], surf.jacobian_point(u)) and np.allclose(Jn[i], surf.jacobian_normal(u))
