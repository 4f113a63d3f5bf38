"""The numeric helpers of the section 5 planner against independent formulations (no CLIPS here)."""
from dataclasses import replace

import numpy as np
import pytest
from conftest import PEG, TASKS
from scipy.optimize import minimize_scalar

from kdh_kb.errors import BudgetError, KdhError
from kdh_kb.io.taskfile import load_task
from kdh_kb.models.contact import in_cone
from kdh_kb.models.grasp import Contact, Grasp
from kdh_kb.planning import grasp_planning as gp

RNG = np.random.default_rng(7)


def bare_contact(model, mu_t=0.4, mu_n=2.0, f_max=100.0):
    return Contact(model=model, r_oi_o=np.zeros(3), A_oi_o=np.eye(3), mu_t=mu_t, mu_n=mu_n, f_max=f_max, name="c")


def distance_to_cone_side(f, mu, f_max):
    """Euclidean distance of f to the lateral surface of the truncated cone |f_t| <= mu (-f_z), |f_z| <= f_max,
    by minimising over the surface's generator in f's azimuth (independent of the closed form in the code)."""
    ft = np.asarray(f[:2])
    phi = np.arctan2(ft[1], ft[0]) if np.linalg.norm(ft) > 0 else 0.0
    gen = np.array([mu * np.cos(phi), mu * np.sin(phi), -1.0])   # the nearest generator lies in f's azimuth
    best = minimize_scalar(lambda s: np.linalg.norm(f - s * gen), bounds=(0, f_max), method="bounded",
                           options={"xatol": 1e-10})
    return best.fun


@pytest.mark.parametrize("trial", range(20))
def test_psi_is_the_distance_to_side_and_bottom_of_the_truncated_cone(trial):
    c = bare_contact("PF", mu_t=0.3 + 0.5 * RNG.random(), f_max=100.0)
    fz = -RNG.uniform(1, 99)
    ft = RNG.normal(size=2)
    ft *= RNG.uniform(0, 1.2) * c.mu_t * -fz / np.linalg.norm(ft)
    f = np.array([ft[0], ft[1], fz])
    g = Grasp([c])
    got = gp.psi(g, f)
    if in_cone("PF", f, c.mu_t, 0.0, c.f_max):
        expect = min(distance_to_cone_side(f, c.mu_t, c.f_max), c.f_max - abs(fz))
        assert got == pytest.approx(expect, rel=1e-6, abs=1e-7)
    else:
        assert got == 0.0


def test_psi_of_p_and_sf_contacts():
    g = Grasp([bare_contact("P", f_max=50.0)])
    assert gp.psi(g, [-20.0]) == pytest.approx(20.0)      # nearer the push plane f_z = 0
    assert gp.psi(g, [-40.0]) == pytest.approx(10.0)      # nearer the bottom face f_max
    assert gp.psi(g, [+1.0]) == 0.0                        # pulling
    sf = Grasp([bare_contact("SF", mu_t=0.5, mu_n=2.0, f_max=100.0)])
    # pure normal push of 30: side 0.5 * 30 / sqrt(1.25), bottom 70, torsion 2 * 30 / sqrt(5)
    f = np.array([0.0, 0.0, -30.0, 0.0])
    assert gp.psi(sf, f) == pytest.approx(min(0.5 * 30 / np.sqrt(1.25), 70.0, 60.0 / np.sqrt(5.0)))
    # a twist at the torsion limit: Psi = 0 (on the boundary) and beyond it 0 as well
    assert gp.psi(sf, [0.0, 0.0, -30.0, 60.0]) == pytest.approx(0.0, abs=1e-12)
    assert gp.psi(sf, [0.0, 0.0, -30.0, 61.0]) == 0.0


def test_fast_psi_equals_the_margins_of_the_explanations():
    task = load_task(TASKS / "peg_mixed_contacts.yaml")
    g = task.grasp
    F = RNG.normal(size=(500, g.m)) * 3000 + g.N @ np.array([-8000, 0, 9000, -9000])
    psi_i, _ = gp.contact_psi(g, F)
    np.testing.assert_allclose(gp.psi(g, F), psi_i.min(axis=-1), atol=1e-9)


def test_omega_closed_form():
    task = load_task(PEG)
    g = task.grasp
    om_max = 3 * np.hypot(0.3 * 10000, 10000)
    assert gp.omega_max(g) == pytest.approx(om_max)
    lam = np.array([1000.0, 2000.0, 500.0])
    f_h = g.N @ lam
    lengths = sum(np.linalg.norm(f_h[sl]) for sl in g.slices)
    assert gp.omega(g, f_h) == pytest.approx(om_max - lengths)
    # triangle basis: contact 1 takes edges 1 (1-2) and 3 (3-1), 60 deg apart: |f| = sqrt(a^2 + b^2 + ab)
    assert np.linalg.norm(f_h[g.slices[0]]) == pytest.approx(np.sqrt(1000**2 + 500**2 + 1000 * 500))


@pytest.mark.parametrize("model", ["P", "PF", "SF"])
def test_line_cone_interval_against_sampling(model):
    c = bare_contact(model, mu_t=0.5, mu_n=2.0, f_max=100.0)
    cmod = c.cmod
    for _ in range(200):
        a = RNG.normal(size=cmod) * 40
        a[cmod - 1 if model != "SF" else 2] -= 40
        b = RNG.normal(size=cmod)
        lo, hi = gp.line_cone_interval(c, a[None], b)
        t = np.linspace(-400, 400, 8001)
        inside = in_cone(model, a[None] + t[:, None] * b[None], c.mu_t, c.mu_n, c.f_max)
        if hi[0] < lo[0]:
            assert not inside.any()
            continue
        # every sample inside lies in [lo, hi] and every sample well inside [lo, hi] is inside
        assert np.all((t[inside] >= lo[0] - 0.1) & (t[inside] <= hi[0] + 0.1))
        mid = (t > lo[0] + 1e-6) & (t < hi[0] - 1e-6)
        assert inside[mid].all()


def test_applicable_grasp_forces_are_in_the_cones_and_bounds_are_valid():
    task = load_task(PEG)
    g = task.grasp
    Lam, info = gp.applicable_grasp_forces(g, grid=15, budget=10**6)
    assert len(Lam) > 100
    assert gp.applicable_mask(g, Lam, tol=1e-6).all()
    # brute force: random lambdas in a large box; every applicable one lies inside the LP bounds
    S = RNG.uniform(-2000, 12000, size=(20000, 3))
    ok = gp.applicable_mask(g, S)
    assert ok.sum() > 100
    b = info["bounds"]
    assert np.all(S[ok] >= b[:, 0] - 1e-6) and np.all(S[ok] <= b[:, 1] + 1e-6)
    # closed form of the bounds for the triangle basis: a lone edge force breaks the cones (30 deg > atan 0.3)
    assert b[:, 0] == pytest.approx(0.0, abs=1e-6)


def test_budget_error_names_grid_ndim_and_budget():
    task = load_task(TASKS / "four_finger_box.yaml")
    with pytest.raises(BudgetError) as exc:
        gp.applicable_grasp_forces(task.grasp, grid=20, budget=1000, method="grid")
    msg = str(exc.value)
    assert "20^6" in msg and "budget of 1000" in msg and "planner.grid" in msg
    with pytest.raises(BudgetError) as exc:        # nested: what it counts is admissible prefixes
        gp.applicable_grasp_forces(task.grasp, grid=20, budget=1000)
    msg = str(exc.value)
    assert "admissible values of (lambda_1..lambda_" in msg and "budget of 1000" in msg and "planner.grid" in msg


def test_distinct_vertices_and_weights():
    task = load_task(PEG)
    W = task.force_area.vertices
    p = gp.PlanningProblem(task.grasp, W)
    assert p.map_forward() == 8 and len(W) == 64 and p.weights.sum() == 64
    np.testing.assert_array_equal(p.W_d[p.index], W)


def test_vertices_inside_the_mapped_area_take_no_part():
    """The peg's box plus its centre, the centres of its faces and random points inside: the same 8 extreme
    points, weighted as before, so the same plan; Psi over all vertices (checked on every one) is the same."""
    from kdh_kb.knowledge.planner import plan_grasp

    task = load_task(PEG)
    W = task.force_area.vertices
    lo, hi = W.min(axis=0), W.max(axis=0)
    inside = np.vstack([(lo + hi) / 2, lo + RNG.uniform(size=(40, 6)) * (hi - lo)])
    W_more = np.vstack([inside[:20], W, inside[20:]])
    p = gp.PlanningProblem(task.grasp, W_more)
    assert p.map_forward() == 8 and p.weights.sum() == 64 and (p.index < 0).sum() == 41
    planner = replace(task.planner, grid=13)
    plain, more = plan_grasp(task.grasp, W, planner), plan_grasp(task.grasp, W_more, planner)
    assert plain.success and more.success
    np.testing.assert_array_equal(more.lam, plain.lam)
    assert more.psi == pytest.approx(plain.psi, rel=1e-12) and len(more.F) == len(W_more)
    assert any("8 distinct extreme points of the mapped area; 41 inside it cannot bind" in line
               for line in more.explanation)


def test_single_searches_against_brute_force():
    task = load_task(PEG)
    g = task.grasp
    p = gp.PlanningProblem(g, task.force_area.vertices, {"grid": 13})
    p.map_forward()
    p.enumerate_applicable()
    sid = p.single_search("stability", 0.0)
    s = p.searches[sid]
    for k in range(len(p.W_d)):
        # Psi of every candidate at this vertex, computed one by one
        vals = np.array([gp.psi(g, p.F_p[k] + g.N @ lam) for lam in p.Lam])
        oms = np.array([gp.omega(g, g.N @ lam) for lam in p.Lam])
        ok = (oms > 0) & (vals > 0)
        assert s.value_k[k] == pytest.approx(vals[ok].max())
    psi0 = 0.5 * s.value_k.min()
    s2 = p.searches[p.single_search("security", psi0)]
    for k in range(len(p.W_d)):
        vals = np.array([gp.psi(g, p.F_p[k] + g.N @ lam) for lam in p.Lam])
        oms = np.array([gp.omega(g, g.N @ lam) for lam in p.Lam])
        assert s2.value_k[k] == pytest.approx(oms[(vals > psi0) & (oms > 0)].max())


def test_range_force_is_the_mean_over_all_vertices():
    task = load_task(PEG)
    g = task.grasp
    p = gp.PlanningProblem(g, task.force_area.vertices, {"grid": 13})
    p.map_forward()
    p.enumerate_applicable()
    sid = p.single_search("stability", 0.0)
    assert p.range_force(sid, "mean")
    s = p.searches[sid]
    # the mean over the 64 (repeated) vertices equals the weighted mean over the 8 distinct ones
    np.testing.assert_allclose(s.lam, s.lam_k[p.index].mean(axis=0))
    F = g.contact_force(task.force_area.vertices, s.lam)
    assert s.psi == pytest.approx(gp.psi(g, F).min())


def test_infinite_f_max_is_refused_naming_the_contact():
    c = Contact(model="PF", r_oi_o=[0, 0, 1], A_oi_o=np.eye(3), mu_t=0.5, name="tip")
    with pytest.raises(KdhError, match="contact tip: the rule-based planner needs a finite f_max"):
        gp.PlanningProblem(Grasp([c]), np.zeros((1, 6)))
