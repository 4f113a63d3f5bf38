import numpy as np
import pytest

from kdh_kb.errors import UnreachableError
from kdh_kb.math.rigid import check_rotation
from kdh_kb.models.kdh import BASES, kdh_closed_form, kdh_hand
from kdh_kb.models.kinematics import Finger, Joint

rng = np.random.default_rng(2)
HAND = kdh_hand()


def random_q(finger):
    return rng.uniform(finger.q_min * 0.9, finger.q_max * 0.9)


def test_kdh_forward_kinematics_equals_the_papers_closed_form():
    f = HAND.fingers[0]
    for _ in range(50):
        q = random_q(f)
        r, A = f.forward(q)
        r_paper, A_paper = kdh_closed_form(q)
        assert np.allclose(r, r_paper, atol=1e-10) and np.allclose(A, A_paper, atol=1e-12)


def test_kdh_bases_are_the_papers():
    c30, s30 = np.cos(np.pi / 6), np.sin(np.pi / 6)
    assert np.allclose(BASES["2"][0], [-50 * c30, -50 * s30, -80])
    for r, A in BASES.values():
        check_rotation(A)
        assert np.isclose(np.hypot(r[0], r[1]), 50.0) and r[2] == -80
        # joint 1 axis (base z) points radially outwards from the hand axis
        assert np.allclose(A[:, 2], np.array([r[0], r[1], 0]) / 50.0)
    f = HAND.finger("1")
    r_f_h, A_f_h = f.forward_hand(np.zeros(3))
    # stretched finger hangs straight down: 20 + 55 + 54 mm below its base
    assert np.allclose(r_f_h, [0, 50, -80 - 129])


def test_jacobian_matches_finite_differences():
    h = 1e-6
    for finger in HAND.fingers:
        q = random_q(finger)
        p_f = np.array([3.0, -2.0, 1.0])  # a point fixed to the fingertip
        J = finger.jacobian(q, p_f)
        for j in range(finger.jno):
            dq = np.zeros(finger.jno)
            dq[j] = h
            rp, Ap = finger.forward_hand(q + dq)
            rm, Am = finger.forward_hand(q - dq)
            v = ((rp + Ap @ p_f) - (rm + Am @ p_f)) / (2 * h)
            dA = (Ap - Am) / (2 * h)
            _, A = finger.forward_hand(q)
            W = dA @ A.T  # skew(omega)
            w = np.array([W[2, 1], W[0, 2], W[1, 0]])
            assert np.allclose(J[:3, j], v, atol=1e-6)
            assert np.allclose(J[3:, j], w, atol=1e-6)


def test_closed_form_ik_inverts_forward_kinematics():
    for finger in HAND.fingers:
        for _ in range(20):
            q = random_q(finger)
            if np.sign(q[2]) != finger.elbow:
                q[2] = -q[2]
            target = finger.tip_center_hand(q)
            q_ik = finger.inverse(target)
            assert np.allclose(finger.tip_center_hand(q_ik), target, atol=1e-9)
            assert finger.within_limits(q_ik)


def test_dls_ik_reaches_targets_of_a_general_chain():
    joints = [Joint(a=0.0, alpha=np.pi / 2, d=10.0), Joint(a=30.0, alpha=0.0), Joint(a=25.0, alpha=0.0),
              Joint(a=15.0, alpha=0.0)]
    f = Finger("four-link", np.zeros(3), np.eye(3), joints, tip_radius=5.0)
    for _ in range(10):
        q = rng.uniform(-1.5, 1.5, 4)
        target = f.tip_center_hand(q)
        q_ik = f.inverse(target)
        assert np.linalg.norm(f.tip_center_hand(q_ik) - target) < 1e-6


def test_unreachable_target_names_the_finger_and_the_distance():
    f = HAND.finger("2")
    far = f.r_b_h + np.array([0.0, 0.0, -400.0])
    with pytest.raises(UnreachableError) as err:
        f.inverse(far)
    assert err.value.finger == "2"
    # the best the finger can do is its full reach: 400 - 129 = 271 mm short (stretched down)
    assert err.value.distance == pytest.approx(271.0, abs=0.5)
    assert "finger 2" in str(err.value) and "271" in str(err.value)


def test_finger_lookup_errors():
    with pytest.raises(KeyError, match="fingers 1..3"):
        HAND.finger(4)
    with pytest.raises(KeyError, match="no finger 'thumb'"):
        HAND.finger("thumb")
