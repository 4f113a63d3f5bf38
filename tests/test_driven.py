"""Finger-driven motion (kdh_kb/motion/driven.py): the fingertip's motion prescribed, the contacts follow."""
import numpy as np
import pytest

from kdh_kb.documents.simulate import simulate_document
from kdh_kb.errors import TaskError
from kdh_kb.io.taskfile import load_task
from kdh_kb.math.surfaces import Sphere
from kdh_kb.models.kinematics import Finger, Joint
from kdh_kb.motion.contact_kinematics import relative_spin, slip_velocity
from kdh_kb.motion.driven import DrivenFingers, FingerDrive
from kdh_kb.motion.moves import Move
from kdh_kb.motion.rolling import RollingContact
from kdh_kb.resources import find_task

RHO_F, RHO_O = 8.0, 25.0


def six_joint_finger():
    """An arm-like finger with a spherical wrist: six joints, so any fingertip twist is reachable."""
    P = np.pi / 2
    joints = [Joint(a=0, alpha=P), Joint(a=60, alpha=0), Joint(a=0, alpha=P), Joint(a=0, alpha=-P, d=50),
              Joint(a=0, alpha=P), Joint(a=0, alpha=0, d=20)]
    return Finger("6", np.zeros(3), np.eye(3), joints, tip_radius=RHO_F)


def angle_between(u, v):
    return float(np.arctan2(np.linalg.norm(np.cross(u, v)), u @ v))


def roll(relative_rotation, steps=100, law="quintic"):
    f = six_joint_finger()
    q = np.array([0.3, 0.5, 0.4, 0.6, 0.7, 0.2])
    rc = RollingContact(f, Sphere(RHO_O), tip_cos_min=-1.0)
    r_f_h, A_f_h = f.forward_hand(q)
    d_h = A_f_h @ (np.array([1.0, 0.2, 0.1]) / np.linalg.norm([1.0, 0.2, 0.1]))
    r_o_h, A_o_h = r_f_h + (RHO_F + RHO_O) * d_h, np.eye(3)      # the fixed object sphere touching the tip
    x0 = rc.initial_state(q, r_f_h + RHO_F * d_h - r_o_h, r_o_h, A_o_h)
    move = Move(kind="FREE_MOVE", name="roll", direction=np.array([0, 0, 1.0]), point=np.zeros(3), phi_ges=0.0,
                s_ges=0.0, law=law, duration=1.0, steps=steps,
                drives=(FingerDrive("6", relative_rotation=tuple(relative_rotation)),))
    drive = DrivenFingers([rc], move, [x0])
    def pose(t):
        return r_o_h, A_o_h, np.zeros(6)

    X = [x0]
    for k in range(steps):
        X = drive.step(X, pose, k / steps, 1.0 / steps)
        r, A, V = pose(0)
        xd = drive.rates(X, r, A, V, (k + 1) / steps)[0]
        assert np.linalg.norm(slip_velocity(rc, X[0], r, A, V, xd)) < 1e-9
    return rc, x0, X[0], r_o_h, A_o_h


@pytest.mark.parametrize("omega", [0.6, 1.5])
def test_finger_driven_rolling_over_a_fixed_sphere_is_two_rolling_spheres(omega):
    """Rolling by |omega_t| about a tangent axis: the contact moves rho_f rho_o / (rho_f + rho_o) |omega_t| on
    each body (great circles: the angles on the object and on the tip are rho_f omega / (rho_f + rho_o) and
    rho_o omega / (rho_f + rho_o)); the contact holds and the tip does not spin about the normal."""
    rc, x0, x1, r_o_h, A_o_h = roll(np.array([omega, 0.0, 0.0]))
    j = rc.jno
    arc = RHO_F * RHO_O / (RHO_F + RHO_O) * omega
    on_object = RHO_O * angle_between(rc.surface.normal(x0[j + 2:]), rc.surface.normal(x1[j + 2:]))
    on_tip = RHO_F * angle_between(rc.tip.normal(x0[j:j + 2]), rc.tip.normal(x1[j:j + 2]))
    assert abs(on_object - arc) < 1e-7 and abs(on_tip - arc) < 1e-7
    assert max(rc.residuals(x1, r_o_h, A_o_h)) < 1e-7
    # the contact went along minus the contact frame's y axis (omega_t along x: omega x n = -y)
    y0 = A_o_h @ rc.object_contact_frame(x0[j + 2:])[:, 1]
    step = rc.surface.point(x1[j + 2:]) - rc.surface.point(x0[j + 2:])
    assert step @ y0 < -0.9 * np.linalg.norm(step)


def test_a_pure_spin_keeps_the_contact_points():
    """Spinning about the normal moves neither contact point (up to RK4's truncation, h^4: 100 steps)."""
    rc, x0, x1, _, _ = roll(np.array([0.0, 0.0, 0.8]), steps=100)
    j = rc.jno
    assert np.abs(x1[j:] - x0[j:]).max() < 1e-8
    assert np.abs(x1[:j] - x0[:j]).max() > 1e-2           # the finger did turn


def _peg_with_move(tmp_path, move_yaml):
    text = find_task("peg_in_hole").read_text().split("\nmotions:")[0] + "\nmotions:\n" + move_yaml
    p = tmp_path / "t.yaml"
    p.write_text(text)
    return load_task(p)


def test_a_three_joint_finger_cannot_roll_over_a_fixed_object_and_says_so(tmp_path):
    """The KDH finger's joints driven with the peg held fixed: no-slip rolling would need J_c q' = 0, so the
    contact slips, and the simulator says so (a slip event for finger 1 only)."""
    q1 = np.rad2deg(load_task(find_task("peg_in_hole")).grasp.joint_angles["1"])
    q_end = [float(v) for v in q1 + [0.2, 0.1, -0.1]]   # a small wiggle: the tip stays within reach of the peg
    task = _peg_with_move(tmp_path, f"""  - type: FREE_MOVE
    name: wiggle
    motion_spec: {{duration: 1.0, steps: 20, time_law: cubic}}
    finger_spec:
      "1": {{joint_end: [{q_end[0]!r}, {q_end[1]!r}, {q_end[2]!r}]}}
""")
    doc = simulate_document(task)
    slips = [e for e in doc["events"] if e["kind"] == "slip"]
    assert [e["finger"] for e in slips] == ["1"] and "slip" in slips[0]["message"]
    assert np.allclose(np.rad2deg(doc["steps"][-1]["joint_angles"][0]), q_end, atol=1e-9)
    # the undriven fingers keep still on the fixed peg
    assert np.allclose(doc["steps"][-1]["joint_angles"][1], task.grasp.joint_angles["2"], atol=1e-12)


def test_a_drive_for_a_wrong_finger_or_joint_count_is_refused(tmp_path):
    with pytest.raises(TaskError, match="3 joints"):
        _peg_with_move(tmp_path, """  - type: FREE_MOVE
    motion_spec: {duration: 1.0, steps: 20}
    finger_spec:
      "1": {joint_end: [5, 25]}
""")
    with pytest.raises(TaskError, match="finger '7'"):
        _peg_with_move(tmp_path, """  - type: FREE_MOVE
    motion_spec: {duration: 1.0, steps: 20}
    finger_spec:
      "7": {relative_rotation: [0, 0, 10]}
""")


def test_spin_of_a_driven_sf_contact_is_what_was_asked():
    rc, x0, x1, r_o_h, A_o_h = roll(np.array([0.0, 0.0, 0.8]), steps=10, law="linear")
    drive_rate = 0.8                                       # rad per time unit over the unit duration
    move = Move(kind="FREE_MOVE", name="s", direction=np.array([0, 0, 1.0]), point=np.zeros(3), phi_ges=0.0,
                s_ges=0.0, law="linear", duration=1.0, steps=10,
                drives=(FingerDrive("6", relative_rotation=(0, 0, 0.8)),))
    xd = DrivenFingers([rc], move, [x0]).rates([x1], r_o_h, A_o_h, np.zeros(6), 0.5)[0]
    # the object normal points from the object to the tip: the tip spins about -n_oi's opposite sense
    assert abs(relative_spin(rc, x1, r_o_h, A_o_h, np.zeros(6), xd) - drive_rate) < 1e-9


# ------------------------------------------------------------------------------------------------
# a free object moved by its fingers
def _peg_state():
    task = load_task(find_task("peg_in_hole"))
    g = task.grasp
    rcs = list(task.rolling_contacts)
    X = [rc.initial_state(g.joint_angles[c.finger], c.r_oi_o, g.r_o_h, g.A_o_h) for rc, c in zip(rcs, g.contacts)]
    return task, rcs, X


def _free_run(n):
    """The peg moved as a free object by fingers driven with the joint rates that follow a screw
    (J_c q' = v + w x r_i at each finger's own state), n steps; and the object-driven rolling run."""
    from kdh_kb.math.screw import ScrewTrajectory
    from kdh_kb.motion.driven import FreeObjectMotion
    from kdh_kb.motion.rolling import rk4_step

    task, rcs, X0 = _peg_state()
    g = task.grasp
    traj = ScrewTrajectory(g.r_o_h, g.A_o_h, np.array([1.0, 0.3, 0.5]), np.array([0.0, 0.0, 10.0]), 0.15, -3.0, 1.0,
                           "quintic")

    def follow(rc, x, r_o_h, A_o_h, t):
        V = traj.pose_twist(t)[2]
        st = rc.geometry(x, r_o_h, A_o_h)
        return np.linalg.solve(st["J_c"], V[:3] + np.cross(V[3:], A_o_h @ st["r_oi_o"]))

    move = Move(kind="FREE_MOVE", name="free", direction=np.array([0, 0, 1.0]), point=np.zeros(3), phi_ges=0.0,
                s_ges=0.0, law="quintic", duration=1.0, steps=n, object_free=True,
                drives=tuple(FingerDrive(rc.finger.name, joint_rate=follow) for rc in rcs))
    drive = DrivenFingers(rcs, move, X0)
    motion = FreeObjectMotion(g.r_o_h, g.A_o_h)
    X, Y = list(X0), list(X0)
    for k in range(n):
        X = drive.step_free(X, motion, k / n, 1.0 / n)
        Y = rk4_step(rcs, Y, traj.pose_twist, k / n, 1.0 / n)
        assert motion.residual < 1e-9 and motion.rank == 6
    return traj, rcs, motion, X, Y, follow


def test_fingers_driven_by_a_rigid_motions_joint_rates_move_the_free_object_along_it():
    """The free object's twist from the fingers is the screw's (to round-off), and the integrated pose
    (Runge-Kutta-Munthe-Kaas) converges to the screw's at fourth order (error ratio 16 per halving), the
    finger states to the object-driven rolling run's."""
    from kdh_kb.motion.driven import object_twist

    errors = []
    for n in (50, 100):
        traj, rcs, motion, X, Y, follow = _free_run(n)
        r1, A1, V1 = traj.pose_twist(1.0)
        errors.append(np.abs(motion.r_o_h - r1).max())
        assert np.abs(motion.A_o_h - A1).max() < 1e-8
    assert errors[1] < 1e-8 and 14 < errors[0] / errors[1] < 18
    assert max(np.abs(x - y).max() for x, y in zip(X, Y)) < 1e-8
    V, res, rank = object_twist(rcs, Y, r1, A1, [follow(rc, y, r1, A1, 1.0) for rc, y in zip(rcs, Y)])
    assert rank == 6 and res < 1e-12 and np.allclose(V, V1, atol=1e-12)


def test_a_free_object_moved_by_disagreeing_or_too_few_fingers_is_reported(tmp_path):
    _, rcs, X0 = _peg_state()
    q = {rc.finger.name: np.rad2deg(x[:3]) for rc, x in zip(rcs, X0)}

    def move_yaml(fingers):
        lines = "".join(f'      "{n}": {{joint_end: [{", ".join(repr(float(v)) for v in q[n] + d)}]}}\n'
                        for n, d in fingers.items())
        return ("  - type: FREE_MOVE\n    name: free\n    object: free\n"
                "    motion_spec: {duration: 1.0, steps: 10}\n    finger_spec:\n" + lines)

    # all three fingers squeeze in a little: no rigid motion of the peg does that
    doc = simulate_document(_peg_with_move(tmp_path, move_yaml({n: np.array([0.0, 0.1, 0.1]) for n in q})))
    assert [e["kind"] for e in doc["events"]].count("strain") == 1
    # one finger alone leaves the free peg's motion undetermined: a stop
    doc = simulate_document(_peg_with_move(tmp_path, move_yaml({"1": np.array([0.0, 0.1, 0.1])})))
    ev = [e for e in doc["events"] if e["kind"] == "undetermined"]
    assert ev and ev[0]["stop"] and doc["moves"][0]["ended_by"] == "stopped"
