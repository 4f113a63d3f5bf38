"""The constraint system of sections 6.1-6.2: H, g, labels, A = H N, B, distances (methods.constraints)."""
import numpy as np
import pytest
from conftest import PEG, TASKS

from kdh_kb.io.taskfile import load_task
from kdh_kb.models.contact import in_pyramid
from kdh_kb.optimization.constraints import (
    constraint_system,
    lambda_system,
    margin,
    margins,
    robust_rhs,
    row_scales,
)

RNG = np.random.default_rng(4)


@pytest.fixture(scope="module")
def peg():
    return load_task(PEG)


@pytest.fixture(scope="module")
def bare():
    return load_task(TASKS / "bare_box_mixed.yaml")


def test_peg_rows_and_labels(peg):
    cs = constraint_system(peg.grasp)
    # 3 PF contacts x 6 friction rows + 3 fingers x 3 joints x (tau_min, tau_max)
    assert cs.H.shape == (36, 9) and cs.g.shape == (36,)
    names = [lab["constraint"] for lab in cs.labels]
    assert names[:6] == ["push (f_z <= 0)", "friction +x", "friction -x", "friction +y", "friction -y",
                         "force limit (|f_z| <= f_max)"]
    assert names.count("joint 2 tau_max") == 3 and names.count("joint 3 tau_min") == 3
    assert {lab["finger"] for lab in cs.labels} == {"1", "2", "3"}
    no_tau = constraint_system(peg.grasp, torque_limits=False)
    assert no_tau.H.shape == (18, 9)


def test_torque_rows_are_the_joint_limits(peg):
    """H f >= g on the torque rows  <=>  tau_min <= D f <= tau_max, checked on random forces."""
    g = peg.grasp
    cs = constraint_system(g)
    t = cs.torque_joint >= 0
    for _ in range(200):
        f = RNG.normal(scale=3e4, size=g.m)
        tau = g.D @ f
        ok_rows = np.all(cs.H[t] @ f >= cs.g[t])
        assert ok_rows == bool(np.all((tau >= g.tau_min) & (tau <= g.tau_max)))


def test_friction_rows_are_the_pyramids_of_each_contact(bare):
    """Mixed P / PF / SF bare contacts: H f >= g  <=>  every contact force in its pyramid (models.contact)."""
    g = bare.grasp
    cs = constraint_system(g)
    assert cs.H.shape == (8 + 8 + 6 + 2, g.m)            # no hand: no torque rows
    assert not any(lab["kind"] == "torque" for lab in cs.labels)
    hits = 0
    for _ in range(400):
        f = RNG.normal(size=g.m) * 3000 + np.concatenate(
            [[0, 0, -6000, 0], [0, 0, -6000, 0], [0, 0, -5000], [-4000]])
        ours = bool(np.all(cs.H @ f >= cs.g))
        ref = all(in_pyramid(c.model, f[sl], c.mu_t, c.mu_n, c.f_max) for c, sl in zip(g.contacts, g.slices))
        assert ours == ref
        hits += ref
    assert 0 < hits < 400                                # both answers occur


def test_lambda_system_is_the_constraints_on_f(peg):
    """A lambda >= B[k]  <=>  H (f_p(w_k) + N lambda) >= g, and the robust max gives the same answer."""
    g, W = peg.grasp, peg.force_area.vertices
    cs = constraint_system(g)
    A, B = lambda_system(g, W, cs)
    b, vertex = robust_rhs(B)
    assert A.shape == (36, 3) and B.shape == (64, 36)
    assert np.allclose(b, B.max(axis=0)) and np.all(B[vertex, np.arange(36)] == b)
    for _ in range(100):
        lam = RNG.uniform(0, 12000, size=3)
        F = g.contact_force(W, lam)
        per_vertex = np.all(F @ cs.H.T - cs.g >= 0, axis=1)
        assert np.allclose(F @ cs.H.T - cs.g, lam @ A.T - B)
        assert bool(np.all(A @ lam >= b)) == bool(per_vertex.all())


def test_geometric_distance_is_the_euclidean_distance_to_the_row_plane(peg):
    g, W = peg.grasp, peg.force_area.vertices
    cs = constraint_system(g)
    A, B = lambda_system(g, W, cs)
    b, _ = robust_rhs(B)
    s = row_scales(A, b, "geometric")
    for _ in range(20):
        lam = RNG.uniform(0, 12000, size=3)
        d = margins(A, b, s, lam)
        foot = lam[None, :] - d[:, None] * A / np.linalg.norm(A, axis=1)[:, None]   # step d back along the normal
        assert np.allclose(np.einsum("ij,ij->i", A, foot), b, atol=1e-6 * np.abs(b).max())
        assert margin(A, b, s, lam) == pytest.approx(d.min())
    lit = row_scales(A, b, "literal")
    assert np.all(lit == 1.0)
    force = row_scales(A, b, "force", cs.H)
    assert np.allclose(force, np.linalg.norm(cs.H, axis=1))


def test_rows_that_lambda_cannot_move():
    """A zero row of A: always true (scale 0, never limits the margin) or never true (scale 1, shows its miss)."""
    A = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    b = np.array([0.0, -5.0, 2.0])
    s = row_scales(A, b, "geometric")
    assert s.tolist() == [1.0, 0.0, 1.0]
    d = margins(A, b, s, np.array([3.0, 1.0]))
    assert d[0] == 3.0 and d[1] == np.inf and d[2] == -2.0


def test_infinite_bounds_leave_rows_out(peg):
    """No f_max and no torque limits: those rows constrain nothing and are not in H."""
    from kdh_kb.io.taskfile import load_task_text
    text = PEG.read_text().replace(", f_max: 10000", "").replace("tau_limit: 1.5e6", "tau_limit: 1e30")
    t = load_task_text(text)
    cs = constraint_system(t.grasp)
    assert not any("force limit" in lab["constraint"] for lab in cs.labels)
    assert cs.H.shape[0] == 3 * 5 + 18          # tau_limit 1e30 is finite: kept
    with pytest.raises(ValueError, match="distance must be one of"):
        row_scales(np.ones((1, 1)), np.ones(1), "euclid")
