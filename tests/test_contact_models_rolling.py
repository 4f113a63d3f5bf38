"""Rolling per contact model (kdh_kb/motion/contact_kinematics.py): SF contacts roll without relative spin,
P contacts slide."""
from dataclasses import replace

import numpy as np

from kdh_kb.math.screw import ScrewTrajectory
from kdh_kb.math.surfaces import Sphere
from kdh_kb.models.kinematics import Finger, Joint
from kdh_kb.motion.contact_kinematics import relative_spin, slip_velocity
from kdh_kb.motion.rolling import RollingContact, integrate
from tests.test_rolling import RHO, planar_finger, plane_setup

Q0 = np.array([0.0, 0.388, -1.497])


def four_joint_finger():
    """The KDH finger with a fourth joint that turns the fingertip about the last link (a wrist roll)."""
    f = planar_finger()
    joints = list(f.joints[:2]) + [replace(f.joints[2], alpha=np.pi / 2), Joint(a=0.0, alpha=-np.pi / 2, d=0.0)]
    return Finger(name="w", r_b_h=f.r_b_h, A_b_h=f.A_b_h, joints=joints, tip_radius=RHO)


def sphere_touching(rc, q, rho_o, d_f):
    """An object sphere of radius rho_o touching the tip at its point along d_f (fingertip frame):
    the object pose (r_o_h, A_o_h), the contact in the object frame and the start state."""
    r_f_h, A_f_h = rc.finger.forward_hand(q)
    d_h = A_f_h @ (d_f / np.linalg.norm(d_f))
    p_c = r_f_h + RHO * d_h
    r_o_h, A_o_h = r_f_h + (RHO + rho_o) * d_h, np.eye(3)
    x0 = rc.initial_state(q, A_o_h.T @ (p_c - r_o_h), r_o_h, A_o_h)
    return r_o_h, A_o_h, x0


def run(rc, traj, x0, steps=40):
    return integrate([rc], [x0], traj.pose_twist, 0.0, traj.duration, steps)


def test_sf_contacts_roll_without_relative_spin():
    """A four-joint finger under a turning, sliding object sphere: with SF the spin about the normal stays
    below 1e-9 rad/s along the move and the contact holds; the same motion with PF rates does spin (the
    test is not vacuous)."""
    q = np.array([0.1, 0.388, -1.2, 0.2])
    f = four_joint_finger()
    rc_sf = RollingContact(f, Sphere(30.0), model="SF", tip_cos_min=-1.0)
    rc_pf = replace(rc_sf, model="PF")
    r_o_h, A_o_h, x0 = sphere_touching(rc_sf, q, 30.0, np.array([1.0, 0.3, 0.2]))
    traj = ScrewTrajectory(r_o_h, A_o_h, np.array([0.3, 1.0, 0.2]), np.array([0.0, 0.0, 5.0]), 0.25, 3.0, 1.0,
                           "quintic")
    worst_spin = 0.0
    states = run(rc_sf, traj, x0)
    for k, (x,) in enumerate(states):
        r, A, V = traj.pose_twist(k * traj.duration / 40)
        worst_spin = max(worst_spin, abs(relative_spin(rc_sf, x, r, A, V)))
        assert max(rc_sf.residuals(x, r, A)) < 1e-6
        assert np.linalg.norm(slip_velocity(rc_sf, x, r, A, V)) < 1e-9 * max(1.0, np.linalg.norm(V))
    assert worst_spin < 1e-9
    r, A, V = traj.pose_twist(0.5)
    assert abs(relative_spin(rc_pf, states[20][0], r, A, V)) > 1e-3


def test_sf_spin_row_is_the_tenth_row_and_consistent():
    q = np.array([0.1, 0.388, -1.2, 0.2])
    rc = RollingContact(four_joint_finger(), Sphere(30.0), model="SF", tip_cos_min=-1.0)
    r_o_h, A_o_h, x0 = sphere_touching(rc, q, 30.0, np.array([1.0, 0.3, 0.2]))
    M, R = rc.rolling_matrices(x0, r_o_h, A_o_h)
    assert M.shape == (10, 8) and np.linalg.matrix_rank(M) == 8
    V = np.array([0.5, -1.0, 0.3, 0.05, 0.02, -0.04])
    xd = rc.rate(x0, r_o_h, A_o_h, V)
    assert np.linalg.norm(M @ xd - R @ V) < 1e-10 * np.linalg.norm(R @ V)


def test_p_contacts_slide_the_contact_over_the_object_while_the_fingertip_stays():
    """A plane translating in its own plane under a P contact: the finger keeps its joints, the contact stays
    at the same point of the tip and in the hand, and moves over the object by minus the translation."""
    f = planar_finger()
    surf, r_o_h, A_o_h, p_c = plane_setup(f, Q0)
    rc = RollingContact(f, surf, model="P")
    x0 = rc.initial_state(Q0, A_o_h.T @ (p_c - r_o_h), r_o_h, A_o_h)
    t_dir = A_o_h[:, 0] + 0.5 * A_o_h[:, 1]
    s_ges = 6.0
    traj = ScrewTrajectory(r_o_h, A_o_h, A_o_h.T @ t_dir, np.zeros(3), 0.0, s_ges, 1.0, "cubic")
    states = run(rc, traj, x0, steps=20)
    for k, (x,) in enumerate(states):
        r, A, _ = traj.pose_twist(k / 20)
        assert np.abs(x[:3] - Q0).max() < 1e-12 and np.abs(x[3:5] - x0[3:5]).max() < 1e-12
        g = rc.geometry(x, r, A)
        assert np.linalg.norm(g["p_obj_h"] - p_c) < 1e-9 and np.linalg.norm(g["p_tip_h"] - p_c) < 1e-9
    _, A1, _ = traj.pose_twist(1.0)
    moved_o = surf.point(states[-1][0][5:]) - surf.point(x0[5:])
    assert np.allclose(A1 @ moved_o, -s_ges * t_dir / np.linalg.norm(t_dir), atol=1e-9)


def test_p_contact_follows_the_object_along_the_normal_only():
    """The P rule: the tip's material point moves with the object point's normal velocity, J_c q' = n n^T v."""
    f = planar_finger()
    surf, r_o_h, A_o_h, p_c = plane_setup(f, Q0)
    rc = RollingContact(f, surf, model="P")
    x0 = rc.initial_state(Q0, A_o_h.T @ (p_c - r_o_h), r_o_h, A_o_h)
    V = np.array([1.0, -2.0, 0.5, 0.01, 0.02, -0.03])
    xd = rc.rate(x0, r_o_h, A_o_h, V)
    g = rc.geometry(x0, r_o_h, A_o_h)
    n = A_o_h @ g["n_o"]
    v_obj = V[:3] + np.cross(V[3:], A_o_h @ g["r_oi_o"])
    assert np.allclose(g["J_c"] @ xd[:3], n * (n @ v_obj), atol=1e-10)
    M, R = rc.rolling_matrices(x0, r_o_h, A_o_h)
    assert np.linalg.norm(M @ xd - R @ V) < 1e-10 * np.linalg.norm(R @ V)
