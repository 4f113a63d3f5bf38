"""Move sequences (section 2) with forces at every step: kdh-plan simulate, events, the JSON contract."""
import copy
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import PEG, ROOT

from kdh_kb.cli.main import main
from kdh_kb.documents.contract import dumps
from kdh_kb.documents.simulate import simulate_document, simulate_task
from kdh_kb.errors import TaskError
from kdh_kb.io.taskfile import (
    build_task,
    load_task,
    load_task_text,
    load_yaml_with_lines,
)
from kdh_kb.math.screw import ScrewTrajectory
from kdh_kb.models.grasp import Contact, Grasp
from kdh_kb.motion.moves import ExecutedMotion, Move, so3_exp, so3_right_jacobian
from kdh_kb.optimization.constraints import (
    constraint_system,
    lambda_system,
    margin,
    robust_rhs,
    row_scales,
)
from kdh_kb.optimization.optimize import optimize

# the team's contract checker lives in shared/, beside the repository (also in CI's fresh clone)
CHECKER = next((p for p in (ROOT.parent / "shared" / "contract" / "check_contract.py",
                            Path("/work/shared/contract/check_contract.py")) if p.exists()), None)
RAW = load_yaml_with_lines(PEG.read_text())[0]


def peg_with(motions, **top):
    d = copy.deepcopy(RAW)
    d["motions"] = motions
    d.update(top)
    return build_task(d)


def down(s, steps=20, **extra):
    return [{"type": "FREE_MOVE", "name": "down",
             "motion_spec": {"axis_direction": [0, 0, 1], "s_ges": s, "steps": steps, "time_law": "linear"}, **extra}]


@pytest.fixture(scope="module")
def peg_doc():
    return simulate_document(load_task(PEG))


# ------------------------------------------------------------------------------------------------
def test_peg_motion_keeps_the_contract_and_the_contacts(peg_doc, tmp_path):
    text = dumps(peg_doc)                         # allow_nan=False: raises on any NaN
    assert "NaN" not in text
    path = tmp_path / "sim.json"
    path.write_text(text)
    if CHECKER is not None:   # the rest of this test holds without it
        out = subprocess.run([sys.executable, str(CHECKER), "--command", "simulate", str(path)], capture_output=True,
                             text=True)
        assert out.returncode == 0, out.stdout
    assert [m["type"] for m in peg_doc["moves"]] == ["FREE_MOVE", "GUARDED_MOVE", "COMPLIANT_MOVE"]
    steps = peg_doc["steps"]
    assert len(steps) > 900
    assert max(r["position"] for s in steps for r in s["residuals"]) < 1e-6
    assert max(r["normal"] for s in steps for r in s["residuals"]) < 1e-9
    assert all(s["forces_ok"] for s in steps)
    assert min(m for s in steps for m in s["margins"]) > 0
    ts = [s["t"] for s in steps]
    assert all(b > a for a, b in zip(ts, ts[1:]))  # one record per step, in time order


def test_guarded_move_stops_when_the_peg_tip_reaches_the_entrance_plane(peg_doc):
    stops = [e for e in peg_doc["events"] if e["kind"] == "guarded_stop"]
    assert len(stops) == 1 and stops[0]["move"] == "insert-guarded" and stops[0]["quantity"] == "plane"
    guarded = [s for s in peg_doc["steps"] if s["move"] == "insert-guarded"]
    tip_z = [np.asarray(s["object_pose"]["position"])[2] + (np.asarray(s["object_pose"]["rotation"]) @ [0, 0, -60])[2]
             for s in guarded]
    # 0.1 mm per step (20 mm in 200 linear steps): the move ends at the first step at or below -250
    assert tip_z[-1] <= -250 + 1e-9 and tip_z[-2] > -250
    assert peg_doc["moves"][1]["ended_by"] == "sensor"
    assert peg_doc["moves"][1]["steps"] == 50


def test_forces_at_a_step_are_the_optimisers_answer_for_that_steps_grasp(peg_doc):
    task = load_task(PEG)
    s = peg_doc["steps"][700]
    contacts = []
    for c, p in zip(task.grasp.contacts, s["contact_points"]):
        r = np.asarray(s["object_pose"]["position"])
        A = np.asarray(s["object_pose"]["rotation"])
        p_o = A.T @ (np.asarray(p) - r)
        n = np.array([p_o[0], p_o[1], 0.0]) / np.hypot(p_o[0], p_o[1])   # the cylinder's outward normal
        x = np.array([-n[1], n[0], 0.0])
        contacts.append(Contact("PF", p_o, np.column_stack([x, np.cross(n, x), n]), mu_t=c.mu_t, f_max=c.f_max,
                                finger=c.finger, name=c.name))
    q = {c.finger: np.asarray(qq) for c, qq in zip(task.grasp.contacts, s["joint_angles"])}
    g = Grasp(contacts, task.grasp.hand, r, A, joint_angles=q)
    deflection_w = np.asarray([550, 0, 320, 0, -33000, 0.0]) * (s["t"] - 1.5) / 8.5
    W = np.vstack([task.force_area.vertices, deflection_w])
    ref = optimize(g, W)
    # the max-min optimum is unique in value, not always in lambda (the warm-started stream may end on
    # another point of the optimal face): same margin, and the step's lambda reaches it
    assert s["objective"] == pytest.approx(ref.value, rel=1e-7)
    cs = constraint_system(g)
    A, B = lambda_system(g, W, cs)
    b, _ = robust_rhs(B)
    d = margin(A, b, row_scales(A, b, "geometric", cs.H), np.asarray(s["lambda"]))
    assert d == pytest.approx(ref.value, rel=1e-7)
    f = np.concatenate(s["contact_forces"])
    assert np.abs(g.G @ f + deflection_w).max() < 1e-6 * np.abs(f).max()          # equilibrium G f + w = 0
    assert np.allclose(np.concatenate(s["joint_torques"]), g.D @ f, rtol=1e-9, atol=1e-6)


def test_compliant_move_deflects_by_the_stiffness_and_its_twist_is_exact():
    assert np.allclose(so3_right_jacobian(np.zeros(3)), np.eye(3))
    th, dth, h = np.array([0.2, -0.5, 0.3]), np.array([0.7, 0.1, -0.4]), 1e-6
    E = so3_exp(th)
    dE = (so3_exp(th + h * dth) - so3_exp(th - h * dth)) / (2 * h)
    S = E.T @ dE
    assert np.allclose([S[2, 1], S[0, 2], S[1, 0]], so3_right_jacobian(th) @ dth, atol=1e-8)
    move = Move(kind="COMPLIANT_MOVE", name="c", direction=np.array([0, 0, 1.0]), point=np.zeros(3),
                phi_ges=0.3, s_ges=-10.0, law="cubic", duration=2.0, steps=10,
                wrench_start=np.zeros(6), wrench_end=np.array([550.0, 0, 320, 0, -33000, 0]),
                stiffness=np.array([500.0, 500, 500, 1e6, 1e6, 1e6]))
    tr = ScrewTrajectory([0, 0, -175.0], np.eye(3), [0, 0, 1], [0, 0, 0], 0.3, -10.0, 2.0, "cubic")
    ex = ExecutedMotion(tr, move)
    r_end, A_end, _ = ex(2.0)
    r_c, A_c = tr.pose(2.0)
    assert np.allclose(A_c.T @ (r_end - r_c), [1.1, 0.0, 0.64])                  # f / k
    assert np.allclose(A_c.T @ A_end, so3_exp([0, -0.033, 0]))                    # m / k
    for t in (0.5, 1.3):
        (r1, A1, _), (r2, A2, _), (_, A, V) = ex(t - h), ex(t + h), ex(t)
        W = (A2 - A1) / (2 * h) @ A.T
        assert np.allclose(V[:3], (r2 - r1) / (2 * h), atol=1e-6)
        assert np.allclose(V[3:], [W[2, 1], W[0, 2], W[1, 0]], atol=1e-8)


def test_ik_kinematics_keeps_the_object_contacts_and_rolling_moves_them():
    task = peg_with(down(-10, 10))
    ik = simulate_task(task, forces=False, kinematics="ik")
    roll = simulate_task(task, forces=False)
    xi0 = np.array(ik.steps[0]["xi"])
    assert np.allclose(np.array(ik.steps[-1]["xi"]), xi0)
    assert np.abs(np.array(roll.steps[-1]["xi"]) - xi0).max() > 0.5      # the tips rolled up the peg
    # both put the tip sphere on the peg: the residuals of the IK answer are small too
    assert max(r["position"] for r in ik.steps[-1]["residuals"]) < 1e-6


# ------------------------------------------------------------------------------------------------
def test_an_infeasible_wrench_reports_no_forces_and_friction_cone_violations_with_finger_and_vertex():
    task = peg_with([{"type": "FREE_MOVE", "name": "heavy", "motion_spec": {"s_ges": -2, "steps": 2},
                      "force_spec": {"wrench": [0, 0, 20000, 0, 0, 0]}}])
    res = simulate_task(task)
    kinds = {e["kind"] for e in res.events}
    assert {"no_forces", "friction_cone"} <= kinds
    cone = [e for e in res.events if e["kind"] == "friction_cone"]
    assert {e["finger"] for e in cone} == {"1", "2", "3"}
    assert all("vertex 0 leaves the friction cone" in e["message"] and e["value"] < 0 for e in cone)
    json.loads(dumps({"events": res.events, "steps": res.steps}))       # still no NaN


def test_torque_limits_met_along_the_motion_are_reported_with_finger_joint_and_value():
    task = peg_with(down(-2, 2), hand={"builtin": "kdh", "tau_limit": 2e4}, optimizer={"torque_limits": False})
    res = simulate_task(task)
    tl = [e for e in res.events if e["kind"] == "torque_limit"]
    assert tl and all(abs(e["value"]) > 2e4 and abs(e["limit"]) == 2e4 for e in tl)
    assert "joint" in tl[0]["message"] and "beyond its limit" in tl[0]["message"]


def test_joint_limits_met_along_the_motion_are_reported():
    hand = {"name": "narrow", "fingers": []}
    # the KDH fingers written out, with q3 limited to [-90, -80] deg: lifting the peg stretches q3 past -80
    from kdh_kb.models.kdh import BASES
    for name, (r, A) in BASES.items():
        hand["fingers"].append({"name": name, "tip_radius": 10.0,
                                "base": {"position": r.tolist(), "rotation": A.T.T.tolist()},
                                "joints": [{"a": 20, "alpha": 90, "q_min": -90, "q_max": 90},
                                           {"a": 55, "alpha": 0, "q_min": -120, "q_max": 120},
                                           {"a": 54, "alpha": 0, "q_min": -90, "q_max": -80}]})
    task = peg_with(down(-10, 10), hand=hand)
    res = simulate_task(task, forces=False)
    jl = [e for e in res.events if e["kind"] == "joint_limit"]
    assert {e["finger"] for e in jl} == {"1", "2", "3"} and all(e["quantity"] == "q3" for e in jl)
    assert all(np.rad2deg(e["limit"]) == pytest.approx(-80.0) for e in jl)


def test_moving_the_peg_out_of_reach_stops_with_a_loss_of_reach_event():
    res = simulate_task(peg_with(down(-150, 100)), forces=False)
    lost = [e for e in res.events if e["stop"]]
    assert lost and lost[0]["kind"] in ("loss_of_reach", "singular") and lost[0]["finger"] in ("1", "2", "3")
    assert res.n_steps < 101
    ik = simulate_task(peg_with(down(-150, 100)), forces=False, kinematics="ik")
    assert any(e["kind"] == "loss_of_reach" and e["stop"] and "cannot reach its contact" in e["message"]
               for e in ik.events)
    assert all(np.all(np.isfinite(np.concatenate(s["joint_angles"]))) for s in ik.steps)


def test_sensor_conditions_on_margin_joint_limit_and_force():
    mk = lambda sensor: peg_with([{"type": "GUARDED_MOVE", "name": "g", "motion_spec": {"s_ges": -5, "steps": 10},
                                   "force_spec": {"wrench_start": [0, 0, 0, 0, 0, 0], "wrench": [0, 0, 300, 0, 0, 0]},
                                   "sensor_spec": [sensor]}])
    r = simulate_task(mk({"kind": "force", "above": 1.0}))
    assert r.moves[0]["ended_by"] == "sensor" and r.moves[0]["steps"] == 1
    r = simulate_task(mk({"kind": "external_force", "above": 150.0}))
    assert r.moves[0]["ended_by"] == "sensor" and r.moves[0]["steps"] == 5       # 300 * sigma(t) >= 150
    r = simulate_task(mk({"kind": "joint_limit", "within": 200}))
    assert r.moves[0]["ended_by"] == "sensor"
    r = simulate_task(mk({"kind": "margin", "below": -1.0}))
    assert r.moves[0]["ended_by"] == "completed"
    r = simulate_task(mk({"kind": "force", "above": 1.0}), forces=False)       # nothing to measure: said so
    assert r.moves[0]["ended_by"] == "completed"
    assert [e["kind"] for e in r.events] == ["sensor_unavailable"] and "needs the contact forces" in r.events[0]["message"]
    with pytest.raises(TaskError, match=r"sensor_spec\[0\].finger.*no contact is made by finger 7 "):
        simulate_task(mk({"kind": "force", "above": 1.0, "finger": 7}))


# ------------------------------------------------------------------------------------------------
def test_motion_spec_mistakes_are_reported_with_key_and_line():
    text = PEG.read_text()
    bad = text.replace("time_law: quintic, duration: 1.0, steps: 100}", "time_law: quintic, duration: 1.0, stepz: 100}")
    with pytest.raises(TaskError) as e:
        load_task_text(bad, "peg.yaml")
    assert "motions[0].motion_spec" in str(e.value) and "stepz" in str(e.value) and "peg.yaml:" in str(e.value)
    with pytest.raises(TaskError, match="needs a sensor_spec"):
        simulate_task(peg_with([{"type": "GUARDED_MOVE", "motion_spec": {"s_ges": 1}}]))
    with pytest.raises(TaskError, match="needs a stiffness_spec"):
        simulate_task(peg_with([{"type": "COMPLIANT_MOVE", "motion_spec": {"s_ges": 1}}]))
    with pytest.raises(TaskError, match="only a GUARDED_MOVE takes a sensor_spec"):
        simulate_task(peg_with([{"type": "FREE_MOVE", "motion_spec": {"s_ges": 1},
                                 "sensor_spec": [{"kind": "margin", "below": 0}]}]))
    with pytest.raises(TaskError, match=r"motions\[0\].motion_spec.axis_direction.*zero vector"):
        simulate_task(peg_with([{"type": "FREE_MOVE", "motion_spec": {"axis_direction": [0, 0, 0]}}]))
    with pytest.raises(TaskError, match="no motions"):
        simulate_task(peg_with([]))


def test_cli_simulate_json_and_csv(tmp_path, capsys):
    task = tmp_path / "short.yaml"
    text = PEG.read_text()
    text = text[:text.index("motions:")] + "motions:\n" + "\n".join("  " + line for line in """\
- type: FREE_MOVE
  motion_spec: {s_ges: -3, steps: 6}
- type: GUARDED_MOVE
  motion_spec: {s_ges: -3, steps: 6, time_law: linear}
  sensor_spec: [{kind: target, position: [0, 0, -179.5], tol: 0.01}]""".splitlines()) + "\n"
    task.write_text(text)
    assert main(["simulate", str(task), "--json", "--csv", str(tmp_path / "csv")]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["steps"]) == 7 + 3                   # 0.5 mm per guarded step: the target after 3
    assert [e["kind"] for e in doc["events"]] == ["guarded_stop"]
    rows = (tmp_path / "csv" / "steps.csv").read_text().splitlines()
    assert len(rows) == 1 + len(doc["steps"]) and "q1_1" in rows[0] and "lambda3" in rows[0]
    assert "nan" not in "".join(rows).lower()
    assert (tmp_path / "csv" / "events.csv").exists()
    no_motion = tmp_path / "none.yaml"
    no_motion.write_text(text[:text.index("motions:")])
    assert main(["simulate", str(no_motion)]) == 2
    assert "no motions" in capsys.readouterr().err


def test_coarse_steps_give_a_drift_warning_not_a_stop():
    tilt = lambda steps: [{"type": "FREE_MOVE", "motion_spec": {"axis_direction": [0, 1, 0], "phi_ges": 20,
                                                                "steps": steps}}]
    res = simulate_task(peg_with(tilt(3)), forces=False)     # 20 deg in 3 steps: RK4 error above 0.01 mm
    drift = [e for e in res.events if e["kind"] == "contact_drift"]
    assert drift and not any(e["stop"] for e in res.events) and "more steps" in drift[0]["message"]
    fine = simulate_task(peg_with(tilt(40)), forces=False)
    assert not [e for e in fine.events if e["kind"] == "contact_drift"]


def test_forces_by_the_section_5_planner_on_request():
    task = peg_with([{"type": "FREE_MOVE", "motion_spec": {"s_ges": -2, "steps": 2}, "force_spec": {"force_area": "task"}}])
    res = simulate_task(task, planner="rules")
    assert res.force_method == "planner" and len(res.steps) == 3
    for s in res.steps:
        assert s["forces_ok"] and len(s["lambda"]) == 3 and min(s["margins"]) > 0


def test_cli_exit_code_1_when_the_motion_stops(tmp_path, capsys):
    text = PEG.read_text()
    text = text[:text.index("motions:")] + "motions:\n  - {type: FREE_MOVE, motion_spec: {s_ges: -150, steps: 60}}\n"
    task = tmp_path / "far.yaml"
    task.write_text(text)
    assert main(["simulate", str(task), "--forces", "off"]) == 1
    out = capsys.readouterr().out
    assert "loss_of_reach" in out or "singular" in out
    assert main(["simulate", str(task), "--forces", "off", "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["moves"][0]["ended_by"] == "stopped"


def test_step_contact_frames_start_as_the_tasks_even_with_an_x_axis():
    d = copy.deepcopy(RAW)
    d["contacts"][0]["x_axis"] = [0, 0, 1]          # the peg's axis instead of the Gauss frame's tangent
    d["motions"] = down(-2, 2)
    task = build_task(d)
    from kdh_kb.motion.simulator import Simulator

    rcs = list(task.rolling_contacts)
    sim = Simulator(task.grasp, rcs, list(task.motions), task.force_area.vertices, forces="none")
    g0 = task.grasp
    X = [rc.initial_state(g0.joint_angles[c.finger], c.r_oi_o, g0.r_o_h, g0.A_o_h) for rc, c in zip(rcs, g0.contacts)]
    g = sim.step_grasp(X, g0.r_o_h, g0.A_o_h)
    for c, c0 in zip(g.contacts, g0.contacts):
        assert np.allclose(c.A_oi_o, c0.A_oi_o, atol=1e-12) and np.allclose(c.r_oi_o, c0.r_oi_o, atol=1e-12)
    assert np.allclose(g.D, g0.D, atol=1e-9 * np.abs(g0.D).max()) and np.allclose(g.G, g0.G, atol=1e-12)


def test_a_contact_rolling_off_the_object_surface_stops_the_motion():
    d = copy.deepcopy(RAW)
    d["object"]["length"] = 8.0          # a short peg: the tips roll up to its rim (xi2 = 4 mm)
    d["motions"] = down(-30, 60)
    res = simulate_task(build_task(d), forces=False)
    off = [e for e in res.events if e["kind"] == "loss_of_reach"]
    assert {e["finger"] for e in off} == {"1", "2", "3"} and all(e["stop"] and e["quantity"] == "xi" for e in off)
    assert "left the object surface" in off[0]["message"]
    assert res.moves[0]["ended_by"] == "stopped" and res.n_steps < 61
    assert all(abs(x[1]) <= 4.0 + 0.6 for s in res.steps for x in s["xi"])     # at most one step beyond


def test_a_low_condition_number_bound_reports_singular_fingers_and_infeasible_steps_say_why():
    from kdh_kb.motion.simulator import simulate

    task = peg_with(down(-2, 2))
    res = simulate(task.grasp, list(task.rolling_contacts), list(task.motions), forces="none", cond_max=2.0)
    sing = [e for e in res.events if e["kind"] == "singular"]
    assert {e["finger"] for e in sing} == {"1", "2", "3"}
    assert all(e["value"] > 2.0 and "condition number" in e["message"] for e in sing)
    heavy = peg_with([{"type": "FREE_MOVE", "name": "heavy", "motion_spec": {"s_ges": -2, "steps": 2},
                       "force_spec": {"wrench": [0, 0, 20000, 0, 0, 0]}}])
    no = [e for e in simulate_task(heavy).events if e["kind"] == "no_forces"]
    assert len(no) == 1 and "infeasible" in no[0]["message"] and no[0]["move"] == "heavy"
