"""Failure paths of the library layers: each raises with a message
that says what is wrong."""
from dataclasses import replace

import numpy as np
import pytest
from conftest import PEG

from kdh_kb.errors import GraspError, KdhError
from kdh_kb.io.taskfile import load_task
from kdh_kb.math.rigid import frame_from_normal
from kdh_kb.math.surfaces import Cylinder
from kdh_kb.models.contact import friction_constraints
from kdh_kb.models.grasp import Contact, Grasp
from kdh_kb.models.kdh import kdh_finger, kdh_hand
from kdh_kb.models.kinematics import Hand
from kdh_kb.motion.rolling import RollingContact
from kdh_kb.motion.rolling_hand import RollingHand
from kdh_kb.motion.simulator import Simulator, simulate
from kdh_kb.motion.step_forces import ForceSolver
from kdh_kb.optimization.hooke_jeeves import hooke_jeeves
from kdh_kb.optimization.optimize import optimize
from kdh_kb.planning import grasp_planning as gp


def triangle_contacts():
    out = []
    for k in range(3):
        n = np.array([np.cos(2 * np.pi * k / 3), np.sin(2 * np.pi * k / 3), 0.0])
        out.append(Contact("PF", 10.0 * n, frame_from_normal(n), mu_t=0.5, f_max=100.0, name=f"c{k + 1}"))
    return out


def test_grasp_construction_errors():
    with pytest.raises(GraspError, match="at least one contact"):
        Grasp([])
    named = [Contact("PF", [10.0, 0, 0], np.eye(3), 0.5, 0, 100.0, finger="1")]
    with pytest.raises(GraspError, match="contacts name fingers but the grasp has no hand"):
        Grasp(named)
    with pytest.raises(GraspError, match="null_basis must be auto, triangle or svd, got 'qr'"):
        Grasp(triangle_contacts(), null_basis="qr")


def test_hand_names_and_lookups():
    f = kdh_finger("1", np.zeros(3), np.eye(3))
    with pytest.raises(ValueError, match="finger names must be unique"):
        Hand("h", [f, f])
    hand = kdh_hand()
    with pytest.raises(KeyError, match="fingers 1..3, not 4"):
        hand.finger(4)
    with pytest.raises(KeyError, match="no finger 'x'"):
        hand.finger("x")


def test_friction_and_search_arguments():
    with pytest.raises(ValueError, match="pyramid must be one of"):
        friction_constraints("PF", 0.5, 0.0, 10.0, "hexagonal")
    with pytest.raises(ValueError, match="rho must lie in"):
        hooke_jeeves(lambda x: 0.0, [0.0], rho=1.0)
    with pytest.raises(ValueError, match="initial step must be positive"):
        hooke_jeeves(lambda x: 0.0, [0.0], step=0.0)


def test_optimizer_refuses_non_finite_or_misshaped_wrenches():
    g = Grasp(triangle_contacts())
    for W in (np.full((1, 6), np.nan), np.zeros((2, 5))):
        with pytest.raises(KdhError, match="external wrenches must be finite 6-vectors"):
            optimize(g, W)


def test_planner_helpers_refuse_bad_input():
    g = Grasp(triangle_contacts())
    with pytest.raises(KdhError, match=r"needs 6-vectors \(fx..mz\), got shape \(1, 3\)"):
        gp.PlanningProblem(g, np.zeros((1, 3)))
    p = gp.PlanningProblem(g, np.zeros((1, 6)), {"grid": 5})
    p.map_forward()
    p.enumerate_applicable()
    with pytest.raises(KdhError, match="unknown search kind 'speed'"):
        p.single_search("speed", 0.0)


def test_motion_layer_refuses_bad_setups():
    task = load_task(PEG)
    g = task.grasp
    rcs = [RollingContact(g.hand.finger(c.finger), Cylinder(12.5, 120.0), c.name) for c in g.contacts]
    with pytest.raises(KdhError, match="no moves to simulate"):
        simulate(g, rcs, [])
    with pytest.raises(KdhError, match="kinematics must be rolling or ik, got 'euler'"):
        Simulator(g, rcs, [], kinematics="euler")
    with pytest.raises(KdhError, match="2 rolling contacts for a grasp of 3 contacts"):
        Simulator(g, rcs[:2], [])
    with pytest.raises(KdhError, match="force method must be optimizer, planner or none, got 'magic'"):
        ForceSolver("magic")
    with pytest.raises(KdhError, match="planner need its plan_grasp function"):
        ForceSolver("planner")
    bare = Grasp(triangle_contacts())
    with pytest.raises(KdhError, match="a motion needs a hand"):
        Simulator(bare, rcs, [])
    point_tip = RollingContact(replace(g.hand.finger("1"), tip_radius=0.0), Cylinder(12.5, 120.0))
    with pytest.raises(KdhError, match="same number of joints and spherical tips"):
        RollingHand([rcs[0], point_tip])


def thin_plate():
    """Three PF contacts on one line: rank G = 5, a moment about the line cannot be balanced."""
    contacts = []
    for x in (-10.0, 0.0, 10.0):
        n = np.array([0.0, 1.0 if x != 0 else -1.0, 0.0])
        contacts.append(Contact("PF", [x, 0.0, 0.0], frame_from_normal(n), 0.5, 0, 100.0, name=f"c{x:g}"))
    return Grasp(contacts)


def test_a_wrench_outside_the_range_of_G_is_infeasible_for_every_method():
    """G f + w_ext = G f_p + w_ext whatever lambda is: the solvers' margins cannot see it, equilibrium can."""
    from kdh_kb.knowledge.planner import plan_grasp
    from kdh_kb.knowledge.planner_section import PlannerSection
    from kdh_kb.optimization.optimize import MarginStream

    g = thin_plate()
    assert g.rank == 5
    W = np.array([[0.0, 0, 0, 0, 0, 0], [0.0, 0, 0, 1.0, 0, 0]])       # vertex 1: a moment about the line
    expect = r"cannot balance the external wrench at 1 of 2 vertices \(rank G = 5 < 6\); vertex 1: .*\(mx=1\)"
    results = [optimize(g, W, **kw) for kw in ({}, {"solver": "socp"}, {"solver": "hooke-jeeves"},
                                                 {"mode": "per-vertex"})]
    results.append(MarginStream(g).solve(g, W))
    for r in results:
        assert not r.success and r.status == "infeasible"
        assert np.abs(g.equilibrium_residual(r.F, W)).max() == pytest.approx(1.0)   # the miss is real
        with pytest.raises(KdhError, match=expect):
            r.raise_if_infeasible()
    plan = plan_grasp(g, W, PlannerSection(grid=11))
    assert not plan.success and plan.failed_rule == "equilibrium" and plan.failure["vertex"] == 1
    assert "vertex 1" in plan.verdict and "rank G = 5" in plan.explanation[-1]
    # a wrench inside range(G) on the same grasp is still solved and balanced
    w_in = np.array([[0.0, 1.0, 0.0, 0.0, 0.0, 2.0]])                   # fy and mz lie in range(G)
    ok = optimize(g, w_in)
    assert ok.success and np.abs(g.equilibrium_residual(ok.F, w_in)).max() < 1e-9


def test_a_determinate_grasp_ndim_0_is_solved_not_called_unbounded():
    """Six P contacts of a 3-2-1 fixture: rank 6, ndim 0, f = f_p is fixed.  Closed form: f_p below, so the
    margin is the smallest push 0.5 (every limit f_max - |f_z| is larger) whatever the distance or solver."""
    from kdh_kb.optimization.result import unbounded_message

    fixture = [([5, 0, -5], [0, 0, -1]), ([-5, 4, -5], [0, 0, -1]), ([-5, -4, -5], [0, 0, -1]),
               ([-5, 3, 0], [-1, 0, 0]), ([-5, -3, 0], [-1, 0, 0]), ([0, -5, 0], [0, -1, 0])]
    g = Grasp([Contact("P", np.array(p, float), frame_from_normal(np.array(n, float)), f_max=100.0, name=f"c{i}")
               for i, (p, n) in enumerate(fixture)])
    assert (g.rank, g.ndim) == (6, 0)
    w = np.array([[-1.0, -1.0, -3.0, 0.0, 0.0, 0.0]])
    # by hand: z pushes F0 + F1 + F2 = 3 with m_x: 4 F1 = 4 F2 and m_y: 5 F0 = 5 (F1 + F2); x pushes F3 + F4 = 1
    # with m_z: 3 F3 = 3 F4; y push F5 = 1 (each f_z = -F: the pushes point against the outward normals)
    f_p = np.array([-1.5, -0.75, -0.75, -0.5, -0.5, -1.0])
    np.testing.assert_allclose(g.manipulation_force(w)[0], f_p, atol=1e-12)
    for kw in ({}, {"distance": "force"}, {"distance": "literal"}, {"solver": "socp"}, {"solver": "hooke-jeeves"}):
        r = optimize(g, w, **kw)
        assert r.success and r.value == pytest.approx(0.5, abs=1e-8), kw
    assert optimize(g, w, objective="min-max-normal").value == pytest.approx(1.5)
    # the unbounded message reads well when every contact has f_max
    msg = unbounded_message(g, torque_limits=False)
    assert "(," not in msg and msg.endswith("(no joint torque limits apply); give f_max or torque limits")
