"""The one chain coding (ChainStack): against the product of the joints' own transforms, finite
differences, and stacked = one chain at a time, for DH and axis joints (revolute and prismatic)."""
import numpy as np
import pytest

from kdh_kb.math.rigid import rotation_about_axis
from kdh_kb.models.chain import ChainStack
from kdh_kb.models.kdh import kdh_hand
from kdh_kb.models.kinematics import AxisJoint, Finger

rng = np.random.default_rng(21)


def axis_finger(name, prismatic_at=1):
    """A chain of three axis joints with tilted axes and fixed offsets, one of them prismatic."""
    joints = []
    for k in range(3):
        axis = rng.normal(size=3)
        A_post = rotation_about_axis(rng.normal(size=3) / np.sqrt(3), rng.uniform(-1, 1))
        joints.append(AxisJoint(axis, A_post, rng.normal(size=3) * 20.0,
                                kind="prismatic" if k == prismatic_at else "revolute", name=f"j{k}",
                                offset=rng.uniform(-0.3, 0.3)))
    A_b = rotation_about_axis(np.array([0.0, 0.6, 0.8]), 0.7)
    return Finger(name, rng.normal(size=3) * 30.0, A_b, tuple(joints), tip_radius=5.0)


def product_of_joint_transforms(finger, q):
    """T_f_h as the plain product of each joint's own (A_j_jm1, r_j_jm1)."""
    A, r = finger.A_b_h, finger.r_b_h
    for joint, qj in zip(finger.joints, q):
        A_j, r_j = joint.transform(qj)
        r = r + A @ r_j
        A = A @ A_j
    return r, A


@pytest.mark.parametrize("make", [lambda: kdh_hand().finger("2"), lambda: axis_finger("a", 0),
                                  lambda: axis_finger("b", 1)], ids=["dh", "axis-prismatic-first", "axis"])
def test_chain_pose_is_the_product_of_the_joint_transforms_and_its_jacobian_the_derivative(make):
    finger = make()
    h = 1e-6
    for _ in range(5):
        q = rng.uniform(-1.0, 1.0, finger.jno)
        r, A = finger.forward_hand(q)
        r_ref, A_ref = product_of_joint_transforms(finger, q)
        assert np.allclose(r, r_ref, atol=1e-10) and np.allclose(A, A_ref, atol=1e-13)
        p_f = np.array([1.0, -2.0, 3.0])
        J = finger.jacobian(q, p_f)
        for j in range(finger.jno):
            dq = np.zeros(finger.jno)
            dq[j] = h
            (rp, Ap), (rm, Am) = finger.forward_hand(q + dq), finger.forward_hand(q - dq)
            W = (Ap - Am) / (2 * h) @ A.T
            assert np.allclose(J[:3, j], ((rp + Ap @ p_f) - (rm + Am @ p_f)) / (2 * h), atol=1e-5)
            assert np.allclose(J[3:, j], [W[2, 1], W[0, 2], W[1, 0]], atol=1e-6)
        As, rs = finger.joint_frames(q)       # base frame: the hand frame's pose mapped back
        assert np.allclose(finger.r_b_h + finger.A_b_h @ rs[-1], r, atol=1e-10)
        assert np.allclose(finger.A_b_h @ As[-1], A, atol=1e-13)


@pytest.mark.parametrize("fingers", [lambda: list(kdh_hand().fingers),
                                     lambda: [axis_finger("a", 0), axis_finger("b", 2), axis_finger("c", 1)]],
                         ids=["dh", "axis"])
def test_stacked_chains_equal_each_chain_on_its_own(fingers):
    fs = fingers()
    stack = ChainStack(fs)
    Q = rng.uniform(-1.0, 1.0, (len(fs), 3))
    A, r, Z, P = stack.frames(Q)
    p_h = rng.normal(size=(len(fs), 3)) * 10.0
    J_v, J_w = stack.jacobian(Z, P, p_h)
    for i, f in enumerate(fs):
        A_i, r_i, Z_i, P_i = f.chain.frames(Q[i][None])
        assert np.array_equal(A[i], A_i[0]) and np.array_equal(r[i], r_i[0])
        assert np.array_equal(Z[i], Z_i[0]) and np.array_equal(P[i], P_i[0])
        J_vi, J_wi = f.chain.jacobian(Z_i, P_i, p_h[i][None])
        assert np.array_equal(J_v[i], J_vi[0]) and np.array_equal(J_w[i], J_wi[0])


def test_a_stack_of_chains_of_different_lengths_is_refused():
    f3 = kdh_hand().finger("1")
    f2 = Finger("short", np.zeros(3), np.eye(3), f3.joints[:2])
    with pytest.raises(ValueError, match="one length"):
        ChainStack([f3, f2])
