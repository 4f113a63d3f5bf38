import numpy as np
import pytest
from conftest import PEG, TASKS

from kdh_kb.errors import GraspError
from kdh_kb.io.taskfile import load_task
from kdh_kb.math.rigid import frame_from_normal
from kdh_kb.models.grasp import Contact, Grasp

rng = np.random.default_rng(3)


def sphere_contacts(models, n=None, radius=20.0):
    n = n or len(models)
    out = []
    for i, model in enumerate(models):
        theta = 2 * np.pi * i / n
        normal = np.array([np.cos(theta), np.sin(theta), 0.3 * (-1) ** i])
        normal /= np.linalg.norm(normal)
        out.append(Contact(model, radius * normal, frame_from_normal(normal), mu_t=0.5, mu_n=1.0, f_max=100.0,
                           name=f"c{i}"))
    return out


@pytest.fixture(scope="module")
def peg():
    return load_task(PEG)


def test_identities_of_the_peg_grasp(peg):
    g = peg.grasp
    assert g.G.shape == (6, 9) and g.ndim == 3 and g.null_kind == "triangle"
    assert np.allclose(g.G @ g.N, 0, atol=1e-10)                 # G N = 0
    assert np.allclose(g.G @ g.G_pinv, np.eye(6), atol=1e-10)     # G G* = I
    assert np.allclose(g.N_pinv @ g.N, np.eye(3), atol=1e-12)     # N* N = I


def test_triangle_basis_columns_are_unit_squeezes_along_the_edges(peg):
    g = peg.grasp
    for j, (a, b) in enumerate([(0, 1), (1, 2), (2, 0)]):
        col = g.N[:, j]
        ca, cb = g.contacts[a], g.contacts[b]
        u = cb.r_oi_o - ca.r_oi_o
        u /= np.linalg.norm(u)
        assert np.allclose(ca.A_oi_o @ col[g.slices[a]], u)
        assert np.allclose(cb.A_oi_o @ col[g.slices[b]], -u)
        others = [k for k in range(3) if k not in (a, b)]
        assert np.allclose(col[g.slices[others[0]]], 0)
        # a squeeze pushes into the object: negative normal components
        assert col[g.slices[a]][2] < 0 and col[g.slices[b]][2] < 0


def test_equilibrium_of_f_p_plus_any_internal_force(peg):
    g, W = peg.grasp, peg.force_area.vertices
    lam = rng.normal(size=(len(W), 3)) * 1000
    F = g.contact_force(W, lam)
    assert np.abs(g.equilibrium_residual(F, W)).max() < 1e-8


def test_mixed_models_identities_and_dimensions():
    contacts = sphere_contacts(["P", "PF", "SF", "PF"])
    g = Grasp(contacts)
    assert g.m == 1 + 3 + 4 + 3 and g.G.shape == (6, 11)
    assert g.rank == 6 and g.ndim == 11 - 6 and g.null_kind == "svd"
    assert np.allclose(g.G @ g.N, 0, atol=1e-10)
    assert np.allclose(g.N.T @ g.N, np.eye(g.ndim), atol=1e-10)   # orthonormal SVD basis
    assert np.allclose(g.G @ g.G_pinv, np.eye(6), atol=1e-10)
    w = rng.normal(size=6)
    f = g.contact_force(w, rng.normal(size=g.ndim))
    assert np.allclose(g.equilibrium_residual(f, w), 0, atol=1e-9)


def test_grip_submatrix_is_the_wrench_of_a_force_at_the_contact():
    c = sphere_contacts(["PF"])[0]
    g = Grasp(sphere_contacts(["PF", "PF", "PF"]))
    f = rng.normal(size=3)
    w = g.grip_submatrix(c) @ f
    f_o = c.A_oi_o @ f
    assert np.allclose(w[:3], f_o) and np.allclose(w[3:], np.cross(c.r_oi_o, f_o))
    sf = Contact("SF", c.r_oi_o, c.A_oi_o, 0.5, 1.0, 10.0)
    w = g.grip_submatrix(sf) @ [0, 0, 0, 2.0]
    assert np.allclose(w[:3], 0) and np.allclose(w[3:], 2.0 * c.normal_o)   # torsion about the normal


def test_collinear_contacts_drop_the_rank():
    """Three PF contacts on one line cannot resist a moment about it: rank 5, ndim 4, no triangle basis."""
    contacts = []
    for x in (-10.0, 0.0, 10.0):
        n = np.array([0.0, 1.0 if x != 0 else -1.0, 0.0])
        contacts.append(Contact("PF", [x, 0.0, 0.0], frame_from_normal(n), 0.5, 0, 100))  # a thin plate
    g = Grasp(contacts)
    assert g.rank == 5 and g.ndim == 4 and g.null_kind == "svd"
    assert np.allclose(g.G @ g.N, 0, atol=1e-10)
    with pytest.raises(GraspError, match="non-collinear"):
        Grasp(contacts, null_basis="triangle")
    # a moment about the contact line cannot be balanced
    w = np.array([0, 0, 0, 1.0, 0, 0])
    assert np.abs(g.equilibrium_residual(g.manipulation_force(w), w)).max() > 0.5


def test_joint_torques_by_virtual_work(peg):
    """tau = D f equals J_c^T of the contact force; and tau . dq = f . (contact displacement)."""
    g = peg.grasp
    h = 1e-6
    f = g.contact_force(peg.force_area.vertices[5], [3000.0, 2500.0, 4000.0])
    tau = g.joint_torques(f)
    for c, sl, js in zip(g.contacts, g.slices, g.joint_slices):
        finger = g.hand.finger(c.finger)
        q = g.joint_angles[c.finger]
        r_f_h, A_f_h = finger.forward_hand(q)
        p_f = A_f_h.T @ (g.contact_point_h(c) - r_f_h)  # the contact point on the fingertip
        F_h = g.A_oi_h(c) @ f[sl]                         # force on the object, hand frame
        for j in range(finger.jno):
            dq = np.zeros(3)
            dq[j] = h
            rp, Ap = finger.forward_hand(q + dq)
            rm, Am = finger.forward_hand(q - dq)
            v = ((rp + Ap @ p_f) - (rm + Am @ p_f)) / (2 * h)
            assert np.isclose(tau[js][j], F_h @ v, rtol=1e-6, atol=1e-3)


def test_ik_puts_fingertips_on_the_contacts(peg):
    g = peg.grasp
    for c in g.contacts:
        finger = g.hand.finger(c.finger)
        centre = finger.tip_center_hand(g.joint_angles[c.finger])
        p = g.contact_point_h(c)
        n = g.A_oi_h(c)[:, 2]
        assert np.isclose(np.linalg.norm(centre - p), finger.tip_radius)
        assert np.allclose((centre - p) / finger.tip_radius, n)   # tip normal opposite to object normal


def test_finger_used_twice_is_refused(peg):
    c = peg.grasp.contacts
    dup = [Contact(c[0].model, c[0].r_oi_o, c[0].A_oi_o, 0.3, 0, 1e4, finger="1"),
           Contact(c[1].model, c[1].r_oi_o, c[1].A_oi_o, 0.3, 0, 1e4, finger="1")]
    with pytest.raises(GraspError, match="at most one contact"):
        Grasp(dup, peg.grasp.hand, peg.grasp.r_o_h, peg.grasp.A_o_h)


def test_pseudo_inverses_are_the_moore_penrose_ones(peg):
    """G* and N* satisfy the four Penrose conditions, for full rank and rank-deficient grasps alike."""
    plate = [Contact("PF", [x, 0.0, 0.0], frame_from_normal(np.array([0.0, 1.0 if x else -1.0, 0.0])), 0.5, 0, 100)
             for x in (-10.0, 0.0, 10.0)]
    for g in (peg.grasp, Grasp(sphere_contacts(["PF", "SF", "P", "PF"])), Grasp(plate)):
        for M, Mp in ((g.G, g.G_pinv), (g.N, g.N_pinv)):
            tol = 1e-12 * max(1.0, np.abs(M).max()) * max(1.0, np.abs(Mp).max())
            assert np.allclose(M @ Mp @ M, M, rtol=0, atol=tol * np.abs(M).max())
            assert np.allclose(Mp @ M @ Mp, Mp, rtol=0, atol=tol * np.abs(Mp).max())
            assert np.allclose(M @ Mp, (M @ Mp).T, rtol=0, atol=tol)
            assert np.allclose(Mp @ M, (Mp @ M).T, rtol=0, atol=tol)
    assert Grasp(plate).rank == 5


@pytest.mark.parametrize("with_jacobians", [False, True])
def test_a_moved_grasp_equals_the_grasp_built_from_checked_contacts(with_jacobians):
    """Grasp.moved (contacts moved, the start's structure kept, D_i from given Jacobians or the kinematics)
    gives the numbers of a Grasp built from scratch, for mixed contact models."""
    task = load_task(TASKS / "peg_mixed_contacts.yaml")
    g0 = task.grasp
    turn = np.array([[np.cos(0.1), -np.sin(0.1), 0.0], [np.sin(0.1), np.cos(0.1), 0.0], [0.0, 0.0, 1.0]])
    points = [turn @ c.r_oi_o for c in g0.contacts]
    frames = [turn @ c.A_oi_o for c in g0.contacts]
    r_o_h, A_o_h = g0.r_o_h + [1.0, -0.5, 2.0], g0.A_o_h
    q = {c.finger: np.asarray(g0.joint_angles[c.finger]) + 0.05 for c in g0.contacts}
    ref = Grasp([Contact(c.model, p, A, c.mu_t, c.mu_n, c.f_max, c.finger, c.name)
                 for c, p, A in zip(g0.contacts, points, frames)], g0.hand, r_o_h, A_o_h, joint_angles=q)
    jac = None
    if with_jacobians:
        jac = {}
        for c in ref.contacts:
            f = g0.hand.finger(c.finger)
            r_f_h, A_f_h = f.forward_hand(q[c.finger])
            jac[c.finger] = f.jacobian(q[c.finger], A_f_h.T @ (ref.contact_point_h(c) - r_f_h))
    moved = Grasp.moved(g0, points, frames, r_o_h, A_o_h, q, jac)
    assert [c.model for c in moved.contacts] == ["SF", "PF", "PF"]
    for key in ("G", "G_pinv", "N", "N_pinv", "D", "tau_min", "tau_max"):
        a, b = getattr(moved, key), getattr(ref, key)
        assert np.allclose(a, b, rtol=0, atol=1e-12 * max(1.0, np.abs(b).max())), key
    assert (moved.rank, moved.ndim, moved.null_kind, moved.slices, moved.joint_slices) == \
        (ref.rank, ref.ndim, ref.null_kind, ref.slices, ref.joint_slices)
    assert g0.contacts[0].r_oi_o is not moved.contacts[0].r_oi_o     # the start grasp is left alone
