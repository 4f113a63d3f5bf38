"""The quasi-static peg-in-hole model (kdh_kb/peg/insertion.py): equilibrium in every contact state,
the jamming diagram against an independent LP, wedging, chamfer crossing, nested tolerances."""
from __future__ import annotations

import itertools

import numpy as np
import pytest

from kdh_kb.errors import KdhError
from kdh_kb.math.rigid import rot_y, wrench_transform
from kdh_kb.peg import insertion as P
from kdh_kb.peg.jamming import jamming_lines

DEG = np.pi / 180


def peg_model(**kw):
    """The peg task's assumed values (tasks/peg_in_hole.yaml, simulator section)."""
    args = dict(r=12.5, R=12.6, chamfer_width=6, chamfer_angle=45 * DEG, hole_depth=30, mu=0.2,
                k_x=100, k_z=100, k_theta=3e5, z_tip=-60, z_c=0)
    args.update(kw)
    return P.PegHole(**args)


DEPTHS = np.arange(-1, 30, 0.25)


@pytest.fixture(scope="module")
def runs():
    """A handful of insertions that between them visit every contact state."""
    m = peg_model()
    out = []
    for x, z, phi in [(5, 0, 0), (2.5, -3, 0), (0, -3, 7), (5, 0, 7), (-5, 3, -7), (0, -3, 1)]:
        out.append(((x, z, phi), P.insertion_run(m, x, z, phi * DEG, DEPTHS, stop_force=500)))
    return m, out


def test_tip_force_gives_the_papers_moment():
    """A lateral 550 mN at the peg's tip, 60 mm below the centre of mass, is my = -33000 mN*mm (paper)."""
    fx, fz, my = P.wrench_about([np.array([0.0, -60.0])], [np.array([550.0, 0.0])], np.zeros(2))
    assert (fx, fz, my) == (550.0, 0.0, -33000.0)
    # the same with the foundation's 3-D wrench transform (a point force at the tip, moved to the CoM)
    w = wrench_transform(np.eye(3), [0, 0, -60]) @ [550, 0, 0, 0, 0, 0]
    assert np.allclose(w, [550, 0, 0, 0, -33000, 0])


def test_every_contact_state_is_visited(runs):
    _, out = runs
    seen = {st.state for _, states in out for st in states}
    assert {"free", "chamfer", "one-point", "two-point", "bottom", "wedged", "jammed"} <= seen


def test_equilibrium_cones_and_gaps_in_every_state(runs):
    """Spring force + contact forces = 0 about the compliance centre; sliding forces on the cone's edge
    (|T| = mu N), sticking ones inside (|T| <= mu N); touching gaps zero, the others open."""
    m, out = runs
    for _, states in out:
        for st in states:
            spring = m.K @ (st.q_cmd - st.q)
            contact = sum((P.generalized_force(c.point - st.q[:2], c.force) for c in st.contacts), np.zeros(3))
            scale = max(1.0, np.abs(spring).max())
            assert np.abs(spring + contact).max() <= 1e-7 * scale, (st.state, st.s)
            cands = {c["id"]: c for c in P.contact_candidates(m, st.q)}
            for c in st.contacts:
                N = c.force @ c.normal
                T = c.force @ np.array([-c.normal[1], c.normal[0]])
                assert N >= -1e-9
                if c.sliding and c.kind != "corner-bottom":
                    assert abs(abs(T) - m.mu * N) <= 1e-9 * max(1.0, N)
                else:
                    assert abs(T) <= m.mu * N * (1 + 1e-9) + 1e-9
                assert abs(cands[c.id]["gap"]) <= 1e-5, (st.state, c.kind, cands[c.id]["gap"])
            touching = {c.id for c in st.contacts}
            for cid, cand in cands.items():
                if cid not in touching:
                    assert cand["gap"] >= -1e-5, (st.state, st.s, cid, cand["gap"])


def test_object_frame_wrench_is_the_contact_wrench_at_the_centre_of_mass(runs):
    """The reported wrench equals the contact forces moved to the CoM with the 3-D wrench transform."""
    m, out = runs
    for _, states in out:
        for st in states[::7]:
            A_o_w = rot_y(st.q[2])                      # the peg's frame in the hole frame (x-z rotation)
            r_com_w = np.array([st.q[0], 0.0, st.q[1]]) + A_o_w @ [0, 0, -m.z_c]
            w_o = np.zeros(6)
            for c in st.contacts:
                f_w = np.array([c.force[0], 0.0, c.force[1]])
                p_o = A_o_w.T @ (np.array([c.point[0], 0.0, c.point[1]]) - r_com_w)
                w_o += wrench_transform(np.eye(3), p_o) @ np.concatenate([A_o_w.T @ f_w, np.zeros(3)])
            assert np.allclose(st.wrench_o, w_o, atol=1e-8 * max(1.0, np.abs(w_o).max()))


def test_chamfer_crossing_force_ratio():
    """On a chamfer at angle alpha from the axis, sliding down: F_z / F_x = (sin a + mu cos a) / (cos a - mu sin a)."""
    for alpha, mu in [(45, 0.2), (30, 0.1), (60, 0.3)]:
        m = peg_model(chamfer_angle=alpha * DEG, mu=mu, chamfer_width=6)
        states = P.insertion_run(m, 4.0, 0, 0, np.arange(-1, 8, 0.25))
        ch = [st for st in states if st.state == "chamfer"]
        assert ch, alpha
        a = alpha * DEG
        expect = (np.sin(a) + mu * np.cos(a)) / (np.cos(a) - mu * np.sin(a))
        for st in ch:
            f = st.contacts[0].force
            assert abs(f[1] / abs(f[0]) - expect) <= 1e-9 * expect
            assert f[0] < 0   # a peg off to +x is pushed back towards the axis


def ideal_two_point(r, l, mu):
    """Whitney's small-angle two-point contact about the tip centre: the tip corner on the right wall,
    the hole's left edge on the peg's side at height l."""
    return [dict(id=("corner", 1), kind="corner-wall", p_rel=np.array([r, 0.0]), n=np.array([-1.0, 0.0]),
                 t=np.array([0.0, 1.0])),
            dict(id=("edge", -1), kind="edge-side", p_rel=np.array([-r, l]), n=np.array([1.0, 0.0]),
                 t=np.array([0.0, 1.0]))]


def test_jamming_line_against_an_independent_lp():
    """Below the two-point line the friction cones can hold the applied wrench (jammed), above it they
    cannot (the peg slides in): an LP decides each random point, the closed form must agree.
    (lambda > 1: no wedging; below, see the next test.)"""
    rng = np.random.default_rng(3)
    for r, l, mu in [(12.5, 10.0, 0.2), (5.0, 6.0, 0.5), (12.5, 40.0, 0.1)]:
        model = peg_model(mu=mu)
        cands = ideal_two_point(r, l, mu)
        lam = l / (2 * r * mu)
        (a1, b), _ = jamming_lines(mu, lam)
        n_jam = n_slide = 0
        for _ in range(300):
            x = rng.uniform(-0.98, 0.98) / mu
            y = a1 + b * x + rng.uniform(-3, 3) * (1 + lam)
            if abs(y - (a1 + b * x)) < 1e-3:
                continue
            Fz = 1000.0
            applied = np.array([x * Fz, -Fz, y * r * Fz])       # (F_x, F_z up, M) of the support on the peg
            held = P._cone_feasible(model, cands, [0, 1], -applied) is not None
            assert held == (y < a1 + b * x), (r, l, mu, x, y)
            n_jam += held
            n_slide += not held
        assert n_jam > 50 and n_slide > 50


def test_wedging_geometry_holds_above_the_line_too():
    """lambda < 1 (l < 2 r mu): the contact pair can hold an internal squeeze, so applied wrenches above
    the two-point line are held as well (wedging), unlike lambda > 1."""
    r, l, mu = 5.0, 2.0, 0.5
    lam = l / (2 * r * mu)
    assert lam < 1
    (a1, b), _ = jamming_lines(mu, lam)
    model = peg_model(mu=mu)
    cands = ideal_two_point(r, l, mu)
    Fz = 1000.0
    for x in (-1.0, 0.0, 1.0):
        y = a1 + b * x + 0.5
        applied = np.array([x * Fz, -Fz, y * r * Fz])
        assert P._cone_feasible(model, cands, [0, 1], -applied) is not None


def test_jamming_line_vertices_are_the_one_point_contacts():
    """The line's ends (|F_x/F_z| = 1/mu) are the wrenches of each contact alone, sliding."""
    mu, r, l = 0.25, 10.0, 6.0
    lam = l / (2 * r * mu)
    (a1, b), _ = jamming_lines(mu, lam)
    for c in ideal_two_point(r, l, mu):
        f = -(c["n"] + mu * c["t"])                      # the support balances the contact force
        Fx, Fz_up, M = -P.generalized_force(c["p_rel"], c["n"] + mu * c["t"])
        x, y = Fx / -Fz_up, M / (r * -Fz_up)
        assert abs(abs(x) - 1 / mu) < 1e-12 and abs(y - (a1 + b * x)) < 1e-12, f


def test_simulated_two_point_states_converge_to_whitneys_line():
    """Sliding two-point states lie on their own lambda's line up to the small-angle error: halving the
    clearance and the tilt halves the distance to the line."""
    from kdh_kb.documents.forces import jamming_points

    devs, tilts = [], []
    for R, phi in [(12.51, 0.3), (12.505, 0.15)]:
        m = peg_model(R=R, chamfer_width=2, mu=0.5, k_theta=1e6)
        res = P.sweep(m, (0, 0), (0, 0), (phi * DEG, phi * DEG), np.arange(-1, 30, 0.1), stop_force=5000)
        pts = [p for p in jamming_points(m, res) if p["state"] == "two-point"]
        assert len(pts) > 100
        d = [(p["m_rfz"] * p["corner_side"] + p["lam"]) / (1 + p["lam"]) - m.mu * p["fx_fz"] * p["corner_side"]
             for p in pts]
        devs.append(np.max(np.abs(d)))
        tilts.append(max(abs(st.q[2]) for run in res.runs for st in run["states"] if st.state == "two-point"))
    assert devs[0] < tilts[0] / m.mu     # O(theta / mu): the normals are off by theta
    assert 0.45 < devs[1] / devs[0] < 0.55
    assert 0.45 < tilts[1] / tilts[0] < 0.55


def test_wedging_criterion_geometry():
    """Two contacts across the hole (2R apart, l apart along the axis) wedge iff l < 2 R mu."""
    m = peg_model(mu=0.2)
    R = 12.6
    for l in [1.0, 4.0, 5.0, 5.1, 8.0]:
        wedged = P.is_wedged(m, np.array([R, -l]), np.array([-1.0, 0.0]), np.array([-R, 0.0]), np.array([1.0, 0.0]))
        assert wedged == (l < 2 * R * 0.2), l


def test_simulator_wedges_above_whitneys_angle_only():
    """Whitney: wedging needs an initial tilt theta_0 > c / mu (c the clearance ratio)."""
    m = peg_model()
    c = (m.R - m.r) / m.R
    theta_w = c / m.mu
    assert 2.0 * DEG < theta_w < 3.0 * DEG
    for phi in (1.0, 2.0, 5.0, 7.0):
        states = P.insertion_run(m, 0, -3, phi * DEG, DEPTHS, stop_force=500)
        wedged = any(st.state == "wedged" for st in states)
        assert wedged == (phi * DEG > theta_w), phi
        if not wedged:
            assert states[-1].state == "bottom"    # it went all the way in


def test_tolerance_samples_are_nested_for_lattice_intervals():
    for (lo, hi), (lo2, hi2), step in [((-5, 5), (-2.5, 2.5), 2.5), ((-7, 7), (-3.5, 0), 3.5), ((0, 3), (0, 0), 3)]:
        a, b = P.tolerance_samples(lo, hi, step), P.tolerance_samples(lo2, hi2, step)
        assert set(np.round(b, 9)) <= set(np.round(a, 9))
        assert a[0] == lo and a[-1] == hi


def test_nested_tolerances_never_shrink_the_force_area():
    """Wider tolerances, same lattice: the smaller sweep's wrenches lie in the larger sweep's box and hull."""
    from kdh_kb.math.hull import extreme_rows, in_hull

    m = peg_model()
    d = np.arange(-1, 30, 0.5)
    steps = (2.5, 3.0, 3.5 * DEG)
    small = P.sweep(m, (0, 2.5), (-3, 0), (0, 3.5 * DEG), d, steps, stop_force=500).wrenches
    large = P.sweep(m, (-2.5, 5), (-3, 3), (-3.5 * DEG, 7 * DEG), d, steps, stop_force=500).wrenches
    assert np.all(small.min(axis=0) >= large.min(axis=0)) and np.all(small.max(axis=0) <= large.max(axis=0))
    V = extreme_rows(large)
    assert np.all(in_hull(V, extreme_rows(small)))
    assert len(V) < len(large)


def test_bad_models_say_what_is_wrong():
    with pytest.raises(KdhError, match="hole radius R must exceed the peg radius"):
        peg_model(R=12.5)
    with pytest.raises(KdhError, match="chamfer_angle must lie in"):
        peg_model(chamfer_angle=95 * DEG)
    with pytest.raises(KdhError, match="stiffness must be > 0"):
        peg_model(k_z=0)


def test_no_nan_anywhere(runs):
    _, out = runs
    for _, states in out:
        for st in states:
            assert np.all(np.isfinite(st.wrench_o)) and np.all(np.isfinite(st.q))
            assert np.all(np.isfinite(st.applied_tip))


def test_every_tolerance_corner_completes(runs):
    """Smoke over the paper's tolerance corners: every run ends in a named state, none raises."""
    m = peg_model()
    for x, z, phi in itertools.product((-5, 5), (-3, 3), (-7, 7)):
        states = P.insertion_run(m, x, z, phi * DEG, DEPTHS, stop_force=500)
        assert states[-1].state in P.STATES


def test_a_narrow_chamfer_misses_and_the_stop_force_ends_the_run():
    """A 5 mm tip error on a 1 mm chamfer lands on the top face: a vertical push only, until the stop force."""
    m = peg_model(chamfer_width=1)
    states = P.insertion_run(m, 5, 0, 0, DEPTHS, stop_force=500)
    missed = [st for st in states if st.state == "missed"]
    assert missed and states[-1].state == "missed"
    for st in missed:
        assert all(c.kind == "corner-top" and c.force[0] == 0 and c.force[1] > 0 for c in st.contacts)
        # in the (slightly tilted) object frame the vertical push has fx = sin(theta) fz
        assert np.isclose(st.wrench_o[0], -np.sin(st.q[2]) * np.hypot(st.wrench_o[0], st.wrench_o[2]), rtol=1e-9)
    assert states[-1].applied_tip[1] >= 500 > states[-2].applied_tip[1]
    assert states[-1].s < DEPTHS[-1]
