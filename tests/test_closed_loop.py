"""The compliant insertion closed through the force simulator (kdh_kb/motion/compliance.py)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from kdh_kb.documents.simulate import simulate_document
from kdh_kb.errors import TaskError
from kdh_kb.io.taskfile import load_task
from kdh_kb.math.rigid import rot_y
from kdh_kb.motion.compliance import HoleFrame, so3_log
from kdh_kb.peg import insertion as peg
from kdh_kb.resources import find_task


@pytest.fixture(scope="module")
def inserted():
    task = load_task(find_task("peg_insert_closed"))
    return task, simulate_document(task)


@pytest.fixture(scope="module")
def wedged():
    task = load_task(find_task("peg_wedge_closed"))
    return task, simulate_document(task)


def _loop_model(task):
    """The simulator's model with the closed-loop move's stiffness, as the loop builds it."""
    move = task.motions[0]
    return move.hole.model


def test_the_peg_goes_in_and_the_document_says_where(inserted):
    _, doc = inserted
    (ins,) = doc["insertions"]
    assert ins["success"] and ins["outcome"] == "inserted" and ins["ended_by"] == "depth"
    assert ins["depth"] >= 15.0
    assert doc["moves"][0]["ended_by"] == "sensor"
    assert not [e for e in doc["events"] if e["stop"]]
    states = [s["hole"]["state"] for s in doc["steps"]]
    # free above the mouth, the chamfer, then in the hole
    assert states[0] == "free" and "chamfer" in states and states[-1] in ("one-point", "two-point", "free")
    depths = [s["hole"]["depth"] for s in doc["steps"]]
    assert depths[-1] > depths[0] + 15


def test_the_tilted_peg_wedges_and_the_stop_force_ends_the_move(wedged):
    task, doc = wedged
    (ins,) = doc["insertions"]
    assert not ins["success"] and ins["outcome"] == "wedged" and ins["state"] == "wedged"
    assert ins["ended_by"] == "hole_force" and ins["axial_force"] >= 500
    assert sorted(c["kind"] for c in ins["contacts"]) == ["corner-wall", "edge-side"]
    assert "wedged" in ins["message"] and "corner-wall" in ins["message"]
    # the peg stops while the command goes on: the spring takes the difference
    assert ins["depth_commanded"] - ins["depth"] > 1.0
    # Whitney's wedging geometry: the line between the contacts lies inside both friction cones
    p1, p2 = (np.asarray(c["point"])[[0, 2]] for c in ins["contacts"])
    n1, n2 = (np.asarray(c["normal"])[[0, 2]] for c in ins["contacts"])
    model = _loop_model(task)
    assert peg.is_wedged(model, p1, n1, p2, n2)


@pytest.mark.parametrize("fixture", ["inserted", "wedged"])
def test_hole_forces_in_the_loop_equal_the_force_simulators(fixture, request):
    """The loop's external wrench at every step equals insertion_run's for the same commanded poses."""
    task, doc = request.getfixturevalue(fixture)
    model = _loop_model(task)
    steps = doc["steps"]
    hole = np.asarray(task.simulator.hole_position, float)
    # the commanded start pose in the hole frame: the tip's offset and the tilt (tolerance pivot: the tip)
    A0 = np.asarray(steps[0]["object_pose"]["rotation"], float)
    r0 = np.asarray(steps[0]["object_pose"]["position"], float)
    tip0 = r0 + A0 @ np.array([0.0, 0.0, model.z_tip]) - hole
    phi = float(np.arctan2(A0[0, 2], A0[2, 2]))
    depths = [s["hole"]["depth_commanded"] for s in steps]
    assert abs(depths[0] + tip0[2]) < 1e-9
    states = peg.insertion_run(model, tip0[0], 0.0, phi, depths)
    assert len(states) >= len(steps)
    scale = max(1.0, max(np.abs(s["external_wrench"]).max() for s in steps))
    for rec, st in zip(steps, states):
        assert rec["hole"]["state"] == st.state
        assert np.abs(np.asarray(rec["external_wrench"]) - st.wrench_o).max() <= 1e-9 * scale
        # the executed pose is the simulator's pose of the compliance centre
        q = HoleFrame(model, hole).planar_pose(np.asarray(rec["object_pose"]["position"]),
                                               np.asarray(rec["object_pose"]["rotation"]))[0]
        assert np.abs(q - st.q).max() <= 1e-9


def test_the_wrench_is_turned_by_a_spin_about_the_peg_axis():
    """A_o_hole = R_y(theta) B: the planar peg frame's wrench is w_o = diag(B^T, B^T) w_peg, and the pose
    round trip holds."""
    model = peg.PegHole(r=12.5, R=12.6, chamfer_width=6, chamfer_angle=np.pi / 4, hole_depth=30, mu=0.2,
                        k_x=100, k_z=100, k_theta=3e5, z_tip=-60, z_c=10.0)
    hf = HoleFrame(model, np.array([1.0, 2.0, -3.0]))
    c, s = np.cos(0.7), np.sin(0.7)
    B = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    A = rot_y(0.05) @ B
    r = np.array([1.5, 2.0, 40.0])
    q, B2, y, tilt = hf.planar_pose(r, A)
    assert abs(y) < 1e-15 and abs(tilt) < 1e-15 and np.allclose(B2, B, atol=1e-15)
    r_back, A_back = hf.object_pose(q, B2, y)
    assert np.allclose(r_back, r, atol=1e-12) and np.allclose(A_back, A, atol=1e-15)
    st = peg.PegState(s=0.0, q=q, q_cmd=q, state="one-point", wrench_o=np.array([3.0, 0, -2.0, 0, 50.0, 0]))
    w = hf.object_wrench(st, B)
    # the same wrench in the peg frame R_y(theta) and in the object frame R_y(theta) B: equal in the hole frame
    R = rot_y(q[2])
    assert np.allclose(A @ w[:3], R @ st.wrench_o[:3]) and np.allclose(A @ w[3:], R @ st.wrench_o[3:])


def test_so3_log_is_exact_for_small_angles():
    for a in (1e-9, 1e-5, 0.3, 3.0):
        axis = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
        from kdh_kb.math.rigid import rotation_about_axis
        assert np.allclose(so3_log(rotation_about_axis(axis, a)), a * axis, rtol=1e-12, atol=1e-18)


def test_the_fingers_follow_the_executed_pose(inserted):
    """The rolling fingertips stay on the object along the executed (deflected) poses."""
    _, doc = inserted
    assert doc["summary"]["max_residual_position"] < 1e-6
    assert doc["summary"]["max_residual_normal"] < 1e-9
    # the pose really deviates from the command (the chamfer pushes the peg towards the hole's axis)
    assert max(abs(s["deflection"][0]) for s in doc["steps"]) > 0.5


def _with(task_name, tmp_path, old, new):
    text = find_task(task_name).read_text().replace(old, new)
    assert old in find_task(task_name).read_text()
    p = tmp_path / "t.yaml"
    p.write_text(text)
    return p


def test_a_loop_without_a_hole_position_is_refused_with_its_key(tmp_path):
    p = _with("peg_insert_closed", tmp_path, "  hole_position: [-2, 0, -236]", "")
    with pytest.raises(TaskError, match="hole_position"):
        load_task(p)


def test_hole_sensors_need_the_loop(tmp_path):
    p = _with("peg_insert_closed", tmp_path, "force_spec: {environment: simulator}", "force_spec: {}")
    with pytest.raises(TaskError, match="hole in the loop|stiffness_spec"):
        load_task(p)


def test_a_pose_outside_the_planar_model_stops_the_move(tmp_path):
    p = _with("peg_insert_closed", tmp_path, "  hole_position: [-2, 0, -236]", "  hole_position: [-2, 1, -236]")
    doc = simulate_document(load_task(p))
    ev = [e for e in doc["events"] if e["kind"] == "hole_model"]
    assert ev and ev[0]["stop"] and "x-z plane" in ev[0]["message"]
    (ins,) = doc["insertions"]
    assert ins["outcome"] == "interrupted" and not ins["success"]


def test_the_move_stiffness_is_the_loops(inserted):
    task, _ = inserted
    model = _loop_model(task)
    base = task.simulator.peg
    assert (model.k_x, model.k_z, model.k_theta) == (100.0, 100.0, 3.0e5)
    assert dataclasses.replace(base, k_x=100.0, k_z=100.0, k_theta=3.0e5) == model


def test_a_second_closed_loop_move_goes_on_from_where_the_first_left_the_peg(tmp_path):
    """The insertion split in two closed-loop moves: the second starts in contact (no 'touches the hole'
    stop) and the peg goes in; each move has its outcome."""
    text = find_task("peg_insert_closed").read_text()
    first = """    motion_spec: {axis_direction: [0, 0, 1], s_ges: -21, time_law: linear, duration: 8.4, steps: 1000}"""
    assert first in text
    head, move = text.split("motions:\n")
    half = move.replace(first, first.replace("-21", "-10.5").replace("8.4", "4.2").replace("1000", "500"))
    half = half.replace("      - {kind: depth, above: 15}          # the tip 15 mm below the top face: inserted\n", "")
    p = tmp_path / "t.yaml"
    p.write_text(head + "motions:\n" + half.replace("name: insert", "name: insert-1") +
                 move.replace(first, first.replace("-21", "-10.5").replace("8.4", "4.2").replace("1000", "500"))
                 .replace("name: insert", "name: insert-2"))
    doc = simulate_document(load_task(p))
    assert not [e for e in doc["events"] if e["stop"]]
    assert [i["move"] for i in doc["insertions"]] == ["insert-1", "insert-2"]
    first_end = doc["insertions"][0]
    assert first_end["state"] != "free" and first_end["success"]      # in contact when the first move ends
    assert doc["insertions"][1]["success"] and doc["insertions"][1]["depth"] > first_end["depth"] + 5


def test_a_compliant_move_closed_through_the_hole_runs_to_its_end_and_names_the_state(tmp_path):
    """A COMPLIANT_MOVE (no sensors) in the loop: the tilted peg wedges and stays wedged while the command
    goes on; the outcome says so (no success)."""
    text = find_task("peg_wedge_closed").read_text()
    sensors = text[text.index("    sensor_spec:"):]
    text = text.replace(sensors, "").replace("type: GUARDED_MOVE", "type: COMPLIANT_MOVE")
    text = text.replace("s_ges: -21, time_law: linear, duration: 8.4, steps: 1000",
                        "s_ges: -12, time_law: linear, duration: 4.8, steps: 240")
    p = tmp_path / "t.yaml"
    p.write_text(text)
    doc = simulate_document(load_task(p))
    (ins,) = doc["insertions"]
    assert doc["moves"][0]["ended_by"] == "completed" and doc["moves"][0]["type"] == "COMPLIANT_MOVE"
    assert ins["outcome"] == "wedged" and not ins["success"] and ins["ended_by"] == "completed"
