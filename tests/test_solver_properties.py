"""Property-based tests of the solvers (hypothesis, bounded): on random grasps and force areas the LP, the
SOCP and an independent scipy LP built here agree; scaling the units or an inactive limit leaves the verdict
(and the value, in its unit) unchanged."""
import re

import numpy as np
import pytest
from conftest import PEG
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from kdh_kb.io.taskfile import load_task
from kdh_kb.models.grasp import Contact, Grasp
from kdh_kb.optimization.optimize import UnboundedError, optimize

SETTINGS = settings(max_examples=25, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])


def frame_with_normal(n):
    """A right-handed contact frame whose z axis is the outward normal n."""
    n = n / np.linalg.norm(n)
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(a, n)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(n, x), n])


@st.composite
def grasps(draw):
    """3 or 4 PF contacts on a sphere of radius 30 (outward normals), random mu, f_max; 1..4 wrenches."""
    k = draw(st.integers(3, 4))
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    contacts = []
    for i in range(k):
        p = rng.normal(size=3)
        p *= 30.0 / np.linalg.norm(p)
        contacts.append(Contact("PF", p, frame_with_normal(p), mu_t=float(rng.uniform(0.2, 1.0)),
                                f_max=float(rng.uniform(1e3, 1e5)), name=f"c{i + 1}"))
    g = Grasp(contacts)
    W = np.zeros((draw(st.integers(1, 4)), 6))
    W[:, :3] = rng.normal(scale=draw(st.sampled_from([10.0, 1e3, 1e4])), size=(len(W), 3))
    W[:, 3:] = rng.normal(scale=30.0 * 1e3, size=(len(W), 3)) * draw(st.sampled_from([0.0, 0.01, 0.1]))
    return g, W


def polygon_margin(grasp, W, sides, mu_factor):
    """Independent force-distance margin LP (scipy linprog): push, force-limit and an n-gon for each cone
    (mu * mu_factor), every row scaled to unit norm in force space."""
    rows, rhs = [], []
    for c, sl in zip(grasp.contacts, grasp.slices):
        for r, b in ((np.array([0, 0, -1.0]), 0.0), (np.array([0, 0, 1.0]), -c.f_max)):
            row = np.zeros(grasp.m)
            row[sl] = r
            rows.append(row)
            rhs.append(b)
        for th in np.arange(sides) * 2 * np.pi / sides:
            row = np.zeros(grasp.m)
            row[sl] = [-np.cos(th), -np.sin(th), -c.mu_t * mu_factor]
            rows.append(row / np.linalg.norm(row))
            rhs.append(0.0)
    H, g = np.array(rows), np.array(rhs)
    A = H @ grasp.N
    b = (g[None, :] - grasp.manipulation_force(W) @ H.T).max(axis=0)
    M = np.hstack([A, -np.ones((len(b), 1))])
    res = linprog(np.r_[np.zeros(grasp.ndim), -1.0], A_ub=-M, b_ub=-b, bounds=(None, None), method="highs")
    assert res.status == 0
    return -res.fun


@SETTINGS
@given(grasps())
def test_lp_socp_and_an_independent_lp_agree(gw):
    g, W = gw
    lp = optimize(g, W, solver="lp", distance="force")
    ref = polygon_margin(g, W, 4, np.cos(np.pi / 4))          # the inscribed square pyramid, built here
    scale = max(1.0, float(np.abs(lp.F).max()))
    assert lp.value == pytest.approx(ref, abs=1e-7 * scale)
    if abs(ref) > 1e-6 * scale:
        assert lp.success == (ref > 0), (lp.status, ref)
    cone = optimize(g, W, solver="socp", distance="force")
    lo, hi = polygon_margin(g, W, 64, np.cos(np.pi / 64)), polygon_margin(g, W, 64, 1.0)
    if lo >= 0:          # below 0 margins are not distances to the sets and the order can break (socp.py)
        assert lo - 1e-6 * scale <= cone.value <= hi + 1e-6 * scale
    if lo > 1e-6 * scale:
        assert cone.success and cone.status == "optimal"
    if hi < -1e-6 * scale:
        assert not cone.success and cone.status == "infeasible"
    if lp.success:
        assert cone.success                                     # inscribed pyramid inside the cone


@SETTINGS
@given(grasps(), st.sampled_from([1e-3, 1e-1, 10.0, 1e3]), st.sampled_from([1e-2, 1.0, 1e2]))
def test_scaling_force_and_length_units_keeps_the_verdict(gw, c_force, a_length):
    """Forces x c and lengths x a (moments x c a): same verdict, margin x c, lambda x c."""
    g, W = gw
    r = optimize(g, W, solver="lp")
    contacts = [Contact("PF", ct.r_oi_o * a_length, ct.A_oi_o, mu_t=ct.mu_t, f_max=ct.f_max * c_force,
                        name=ct.name) for ct in g.contacts]
    W2 = np.hstack([W[:, :3] * c_force, W[:, 3:] * c_force * a_length])
    g2 = Grasp(contacts)
    for solver in ("lp", "socp"):
        r1 = r if solver == "lp" else optimize(g, W, solver=solver)
        r2 = optimize(g2, W2, solver=solver)
        scale = max(1.0, float(np.abs(r1.F).max()))
        if abs(r1.value) > 1e-6 * scale:
            assert r1.success == r2.success, (solver, r1.value, r2.value)
        assert r2.value == pytest.approx(r1.value * c_force, rel=1e-6, abs=1e-9 * scale * c_force)


@settings(max_examples=8, deadline=None, derandomize=True)
@given(st.floats(7.0, 15.0))
def test_an_inactive_torque_limit_never_changes_the_answer(tmp_path_factory, exponent):
    """The peg's torque rows do not bind from about 1e7 mN*mm on: any larger limit gives the same answer."""
    d = tmp_path_factory.mktemp("tau")
    ref = load_task(PEG)
    text = re.sub(r"tau_limit: *[0-9.e+]+", f"tau_limit: {10 ** exponent:.6g}", PEG.read_text())
    (d / "p.yaml").write_text(text)
    t = load_task(d / "p.yaml")
    big = re.sub(r"tau_limit: *[0-9.e+]+", "tau_limit: 1e16", PEG.read_text())
    (d / "q.yaml").write_text(big)
    t_big = load_task(d / "q.yaml")
    for solver in ("lp", "socp", "hooke-jeeves"):
        try:
            a = optimize(t.grasp, t.force_area.vertices, solver=solver)
            b = optimize(t_big.grasp, t_big.force_area.vertices, solver=solver)
        except UnboundedError:                                   # never with f_max given
            pytest.fail(f"{solver} called the bounded peg unbounded")
        assert a.success and b.success and a.status == b.status
        assert a.value == pytest.approx(b.value, rel=1e-9 if solver != "socp" else 1e-7)
    assert ref.grasp.ndim == 3
