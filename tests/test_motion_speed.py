"""The motion simulator's fast paths give the plain paths' numbers.

Fast paths: all fingers in one stacked evaluation (RollingHand: homogeneous DH chain, the last states'
geometry kept), the step Grasp built from the start grasp's structure (Grasp.moved), the
contacts moved without re-checking their frames, the cone and limit checks of all fingers at once.
The plain paths: finger by finger (RollingContact.rate / contact_state) and a plain Grasp of validated
Contacts whose D comes from the finger kinematics.
"""
import copy

import numpy as np
import pytest
from conftest import PEG

from kdh_kb.io.taskfile import build_task, load_task, load_yaml_with_lines
from kdh_kb.math.screw import ScrewTrajectory
from kdh_kb.math.surfaces import Cylinder
from kdh_kb.models.contact import cone_margins
from kdh_kb.models.grasp import Contact, Grasp
from kdh_kb.models.kdh import kdh_hand
from kdh_kb.motion.moves import ExecutedMotion
from kdh_kb.motion.rolling import RollingContact, integrate
from kdh_kb.motion.rolling_hand import RollingHand
from kdh_kb.motion.simulator import Simulator
from kdh_kb.motion.step_checks import worst_cone_margins

RTOL = 1e-9


class PlainSimulator(Simulator):
    """The simulator without its fast paths: finger by finger, plain validated Grasps."""

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        self.hand = None                          # rk4_step and the checks finger by finger

    def step_grasp(self, X, r_o_h, A_o_h, jacobians=None, frames=None, points=None):
        contacts = []
        for rc, c, x in zip(self.rcs, self.grasp0.contacts, X):
            _, _, xi = rc.split(x)
            contacts.append(Contact(model=c.model, r_oi_o=rc.surface.point(xi), A_oi_o=rc.object_contact_frame(xi),
                                    mu_t=c.mu_t, mu_n=c.mu_n, f_max=c.f_max, finger=c.finger, name=c.name))
        q = {c.finger: rc.split(x)[0].copy() for rc, c, x in zip(self.rcs, self.grasp0.contacts, X)}
        return Grasp(contacts, self.grasp0.hand, r_o_h, A_o_h, joint_angles=q, null_basis=self.grasp0.null_basis)


def assert_same(a, b, path="", normwise=False):
    """Recursive comparison: strings, bools and None equal, numbers within RTOL * max(1, |a_i|) element by
    element, or within RTOL * max(1, max |a|) per array with ``normwise``."""
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for k in a:
            assert_same(a[k], b[k], f"{path}/{k}", normwise)
    elif isinstance(a, (list, tuple)) and not (a and isinstance(a[0], (float, np.floating))):
        assert len(a) == len(b), path
        for i, (u, v) in enumerate(zip(a, b)):
            assert_same(u, v, f"{path}[{i}]", normwise)
    elif a is None or isinstance(a, (str, bool)):
        assert a == b, (path, a, b)
    else:
        a, b = np.asarray(a, float), np.asarray(b, float)
        assert a.shape == b.shape, path
        scale = max(1.0, float(np.abs(a).max(initial=0.0))) if normwise else np.maximum(1.0, np.abs(a))
        err = np.abs(a - b) / scale
        assert np.all(err <= RTOL), (path, float(err.max()))


@pytest.fixture(scope="module")
def peg():
    return load_task(PEG)


def run(cls, task, **kw):
    sim = cls(task.grasp, list(task.rolling_contacts), list(task.motions), task.force_area.vertices, **kw)
    return sim.run(record=True)


def test_peg_insertion_fast_path_equals_the_plain_path(peg):
    fast, plain = run(Simulator, peg), run(PlainSimulator, peg)
    assert fast.n_steps == plain.n_steps == 1001
    assert [(e["kind"], e["step"], e["finger"], e["quantity"], e["stop"]) for e in fast.events] == \
        [(e["kind"], e["step"], e["finger"], e["quantity"], e["stop"]) for e in plain.events]
    assert [(m["name"], m["steps"], m["ended_by"]) for m in fast.moves] == \
        [(m["name"], m["steps"], m["ended_by"]) for m in plain.moves]
    # lambda and the geometry element by element; the contact forces and torques norm-wise: they are sums of
    # large terms, so the lambda's 1e-11 round-off between the two step grasps shows up element-wise at 1.2e-9
    # in a near-zero torque (from step 151, where the lexicographic stages begin to decide lambda)
    forces = ("joint_torques", "contact_forces")
    assert_same([{k: v for k, v in s.items() if k not in forces} for s in fast.steps],
                [{k: v for k, v in s.items() if k not in forces} for s in plain.steps], "steps")
    assert_same(fast.steps, plain.steps, "steps", normwise=True)
    assert all(s["lambda"] is not None for s in fast.steps)      # forces at every step, compared too


def test_fast_path_reports_the_same_limit_and_cone_events(peg):
    # tight torque limits and low friction: torque_limit, friction_cone and no_forces events
    raw = copy.deepcopy(load_yaml_with_lines(PEG.read_text())[0])
    for c in raw["contacts"]:
        c["mu_t"] = 0.1
    raw["hand"]["tau_limit"] = 4e5
    task = build_task(raw)
    fast, plain = run(Simulator, task), run(PlainSimulator, task)
    assert {"torque_limit", "friction_cone", "no_forces"} <= {e["kind"] for e in fast.events}
    assert [(e["kind"], e["step"], e["finger"], e["quantity"], e["message"]) for e in fast.events] == \
        [(e["kind"], e["step"], e["finger"], e["quantity"], e["message"]) for e in plain.events]
    # norm-wise here: with infeasible steps (least-violated forces) the two integrations' round-off shows up
    # element-wise at 1.1e-9 in a small force component (measured on the code before the fast paths too)
    assert_same(fast.steps, plain.steps, "steps", normwise=True)


def _step_grasps(task):
    """The fast and the plain step Grasp after 30 rolling steps of the insertion (contacts rolled)."""
    sim = Simulator(task.grasp, list(task.rolling_contacts), list(task.motions), task.force_area.vertices)
    g0 = task.grasp
    X = [rc.initial_state(g0.joint_angles[c.finger], c.r_oi_o, g0.r_o_h, g0.A_o_h)
         for rc, c in zip(sim.rcs, g0.contacts)]
    m = sim.moves[-1]
    motion = ExecutedMotion(ScrewTrajectory(g0.r_o_h, g0.A_o_h, m.direction, m.point, m.phi_ges, m.s_ges,
                                            m.duration, m.law), m)
    X = np.array(integrate(sim.hand, X, motion, 0.0, 0.3 * m.duration, 30)[-1])
    r_o_h, A_o_h, _ = motion(0.3 * m.duration)
    assert np.abs(X[:, 5:] - np.array([[np.pi / 2, 0], [7 * np.pi / 6, 0], [11 * np.pi / 6, 0]])).max() > 1e-3
    states = sim.hand.contact_states(X, r_o_h, A_o_h)
    jac = {rc.finger.name: st["J"] for rc, st in zip(sim.rcs, states)}
    fast = sim.step_grasp(list(X), r_o_h, A_o_h, jac, [st["A_oi_o"] for st in states])
    plain = PlainSimulator.step_grasp(sim, list(X), r_o_h, A_o_h)
    return fast, plain


def test_step_grasp_has_every_attribute_of_a_plain_grasp_with_the_same_values(peg):
    fast, plain = _step_grasps(peg)
    assert type(fast) is Grasp and fast.null_kind == plain.null_kind == "triangle"
    assert set(vars(fast)) == set(vars(plain))
    for key in ("G", "G_pinv", "N", "N_pinv", "D", "singular_values", "tau_min", "tau_max"):
        scale = np.abs(getattr(plain, key)).max()
        assert np.allclose(getattr(fast, key), getattr(plain, key), rtol=0, atol=RTOL * scale), key
    assert (fast.rank, fast.ndim, fast.m, fast.slices, fast.joint_slices) == \
        (plain.rank, plain.ndim, plain.m, plain.slices, plain.joint_slices)
    # identities the one-SVD G* and the solved N* must keep
    assert np.allclose(fast.G @ fast.G_pinv, np.eye(6), atol=1e-12)
    assert np.allclose(fast.N_pinv @ fast.N, np.eye(3), atol=1e-12)
    assert np.allclose(fast.G @ fast.N, 0.0, atol=1e-9)


def test_step_grasp_outside_the_triangle_case_is_the_plain_grasp(peg):
    # SVD null basis requested: the same numbers as the plain grasp's
    raw = copy.deepcopy(load_yaml_with_lines(PEG.read_text())[0])
    raw["null_basis"] = "svd"
    task = build_task(raw)
    fast, plain = _step_grasps(task)
    assert fast.null_kind == plain.null_kind == "svd"
    for key in ("G", "G_pinv", "N", "N_pinv", "D"):
        assert np.allclose(getattr(fast, key), getattr(plain, key), rtol=0,
                           atol=RTOL * np.abs(getattr(plain, key)).max()), key


def test_moved_contact_copies_the_template_and_leaves_it_alone(peg):
    c = peg.grasp.contacts[0]
    r0, A0 = c.r_oi_o.copy(), c.A_oi_o.copy()
    A = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    m = c.moved(np.array([1.0, 2.0, 3.0]), A)
    assert isinstance(m, Contact) and m is not c
    assert (m.model, m.mu_t, m.mu_n, m.f_max, m.finger, m.name) == (c.model, c.mu_t, c.mu_n, c.f_max, c.finger, c.name)
    assert np.array_equal(m.r_oi_o, [1.0, 2.0, 3.0]) and m.A_oi_o is A
    assert np.array_equal(c.r_oi_o, r0) and np.array_equal(c.A_oi_o, A0)


@pytest.mark.parametrize("mixed", [False, True])
def test_worst_cone_margins_of_all_contacts_equal_the_per_contact_margins(peg, mixed):
    g = peg.grasp
    if mixed:      # different friction per contact: the contact-by-contact branch
        g = copy.copy(g)
        g.contacts = [copy.copy(c) for c in g.contacts]
        g.contacts[1].mu_t = 0.2
    rng = np.random.default_rng(3)
    F = rng.normal(size=(17, g.m)) * 300.0
    F[:, 2::3] -= 500.0
    got = worst_cone_margins(g, F)
    for i, (c, sl) in enumerate(zip(g.contacts, g.slices)):
        m = cone_margins(c.model, F[:, sl], c.mu_t, c.mu_n, c.f_max)
        assert np.array_equal(got[:, i], np.minimum.reduce([np.asarray(v, float) for v in m.values()]))


def test_homogeneous_chain_equals_the_finger_kinematics_and_the_memo_is_not_stale():
    hand = kdh_hand()
    surf = Cylinder(12.5, 120.0)
    rcs = [RollingContact(hand.finger(n), surf) for n in ("1", "2", "3")]
    rh = RollingHand(rcs)
    rng = np.random.default_rng(11)
    r_o_h, A_o_h, V = np.array([0.0, 0.0, -170.0]), np.eye(3), np.array([0.1, -0.2, 1.0, 0.01, 0.02, -0.03])
    for _ in range(5):
        X = np.concatenate([rng.uniform(-1, 1, (3, 3)), rng.normal(size=(3, 2)) * 0.4, rng.normal(size=(3, 2))], axis=1)
        A, r, Z, P = rh._chain(X)[:4]
        for i, rc in enumerate(rcs):
            r_f, A_f, Jv, Jw = rc.kinematics(X[i, :3])
            assert np.allclose(A[i], A_f, atol=1e-14) and np.allclose(r[i], r_f, atol=1e-12)
            assert np.allclose(Z[i], Jw, atol=1e-14)
        # rates after other states (memo filled for them) equal a fresh hand's, and the per-finger rate
        rh.rates(X + 0.1, r_o_h, A_o_h, V)
        got = rh.rates(X, r_o_h, A_o_h, V)
        assert np.array_equal(got, RollingHand(rcs).rates(X, r_o_h, A_o_h, V))
        for i, rc in enumerate(rcs):
            assert np.allclose(got[i], rc.rate(X[i], r_o_h, A_o_h, V), rtol=1e-10, atol=1e-10)
        states = rh.contact_states(X, r_o_h, A_o_h)
        for a, rc, x in zip(states, rcs, X):
            b = rc.contact_state(x, r_o_h, A_o_h)
            for key in a:
                assert np.allclose(a[key], b[key], rtol=1e-10, atol=1e-10), key
