"""Hands from URDF and MJCF: the same kinematics, torque map and documents as the DH model they describe."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from kdh_kb.documents.contract import jsonable
from kdh_kb.documents.optimize import optimize_document
from kdh_kb.documents.plan import plan_document
from kdh_kb.io.taskfile import load_task

TASKS = Path(__file__).resolve().parents[1] / "tasks"
PEG = TASKS / "peg_in_hole.yaml"
LOADED = {"urdf": TASKS / "hands" / "peg_in_hole_urdf.yaml", "mjcf": TASKS / "hands" / "peg_in_hole_mjcf.yaml"}


@pytest.fixture(scope="module")
def builtin():
    return load_task(PEG)


def _available(kind):
    return pytest.importorskip("yourdfpy" if kind == "urdf" else "mujoco")


@pytest.mark.parametrize("kind", ["urdf", "mjcf"])
def test_loaded_kdh_kinematics_equal_dh(builtin, kind):
    """FK, geometric Jacobians (tip centre) and the torque map D: equal to 1e-9 at 200 random configurations."""
    _available(kind)
    loaded = load_task(LOADED[kind])
    rng = np.random.default_rng(7)
    for fa, fb in zip(builtin.grasp.hand.fingers, loaded.grasp.hand.fingers):
        assert fa.name == fb.name
        assert not fb.is_dh and fa.is_dh
        np.testing.assert_allclose(fb.q_min, fa.q_min, atol=1e-12)
        np.testing.assert_allclose(fb.q_max, fa.q_max, atol=1e-12)
        np.testing.assert_allclose(fb.tau_max, fa.tau_max, rtol=1e-12)
        for _ in range(200):
            q = rng.uniform(fa.q_min, fa.q_max)
            ra, Aa = fa.forward_hand(q)
            rb, Ab = fb.forward_hand(q)
            np.testing.assert_allclose(rb, ra, rtol=0, atol=1e-9)
            np.testing.assert_allclose(Ab, Aa, rtol=0, atol=1e-9)
            np.testing.assert_allclose(fb.jacobian(q, fb.tip_center), fa.jacobian(q, fa.tip_center), rtol=0, atol=1e-9)
    ga, gb = builtin.grasp, loaded.grasp
    for name in ga.joint_angles:
        np.testing.assert_allclose(gb.joint_angles[name], ga.joint_angles[name], rtol=0, atol=1e-9)
    np.testing.assert_allclose(gb.D, ga.D, rtol=0, atol=1e-9 * np.abs(ga.D).max())


def _assert_documents_close(a, b, path="doc"):
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for k in a:
            if k in ("task", "time", "iterations"):    # the name, wall times, the solver's pivot count
                continue
            _assert_documents_close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_documents_close(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert abs(a - b) <= 1e-9 * max(1.0, abs(a)), (path, a, b)
    else:
        assert a == b, (path, a, b)


@pytest.mark.parametrize("kind", ["urdf", "mjcf"])
@pytest.mark.parametrize("which", ["plan", "optimize"])
def test_loaded_kdh_documents_equal_builtin(builtin, kind, which):
    """The peg's plan and optimize documents (to 1e-9, relative above 1) from the loaded hand."""
    _available(kind)
    loaded = load_task(LOADED[kind])
    make = plan_document if which == "plan" else optimize_document
    a = json.loads(json.dumps(jsonable(make(builtin))))
    b = json.loads(json.dumps(jsonable(make(loaded))))
    _assert_documents_close(a, b)


GRIPPER_URDF = """<?xml version="1.0"?>
<robot name="gripper">
  <link name="world"/>
  <link name="palm"/>
  <joint name="mount" type="fixed"><parent link="world"/><child link="palm"/>
    <origin xyz="0.01 -0.02 0.03" rpy="0.2 -0.4 0.9"/></joint>
  <link name="slider"/>
  <joint name="slide" type="prismatic"><parent link="palm"/><child link="slider"/>
    <origin xyz="0 0.02 0" rpy="0 0.3 0"/><axis xyz="0.6 0.8 0"/>
    <limit lower="-0.01" upper="0.04" effort="20" velocity="1"/></joint>
  <link name="bracket"/>
  <joint name="bolt" type="fixed"><parent link="slider"/><child link="bracket"/>
    <origin xyz="0.005 0 0.01" rpy="0.5 0 -0.2"/></joint>
  <link name="prox"/>
  <joint name="knuckle" type="revolute"><parent link="bracket"/><child link="prox"/>
    <origin xyz="0 0 0.015" rpy="0 0 0.7"/><axis xyz="0 1 0.5"/>
    <limit lower="-1.2" upper="1.4" effort="0.6" velocity="1"/></joint>
  <link name="dist"/>
  <joint name="tip_joint" type="continuous"><parent link="prox"/><child link="dist"/>
    <origin xyz="0.04 0 0" rpy="0.1 0.2 0.3"/><axis xyz="0 0 1"/></joint>
  <link name="tip"/>
  <joint name="pad" type="fixed"><parent link="dist"/><child link="tip"/>
    <origin xyz="0.03 0.002 0" rpy="0 0 0"/></joint>
</robot>
"""

GRIPPER_MJCF = """<mujoco model="gripper">
  <compiler angle="degree"/>
  <worldbody>
    <body name="palm" pos="0.01 -0.02 0.03" euler="10 -20 50">
      <body name="slider" pos="0 0.02 0" quat="0.9 0.1 0.3 0.2">
        <joint name="slide" type="slide" axis="1 1 0" range="-0.01 0.04" ref="0.005"/>
        <geom type="sphere" size="0.005"/>
        <body name="prox" pos="0.005 0 0.025">
          <joint name="knuckle" type="hinge" axis="0 1 0.5" pos="0.003 0 0.002" range="-60 70" ref="10"
                 actuatorfrcrange="-0.6 0.6" actuatorfrclimited="true"/>
          <joint name="twist" type="hinge" axis="1 0 0" pos="0.01 0.001 0" range="-30 30"/>
          <geom type="capsule" size="0.004" fromto="0 0 0 0.04 0 0"/>
          <body name="tip" pos="0.04 0.002 0" euler="5 10 15">
            <geom type="sphere" size="0.006"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def _gripper_task(tmp_path, kind, base=None):
    (tmp_path / f"g.{kind}").write_text(GRIPPER_URDF if kind == "urdf" else GRIPPER_MJCF)
    base_line = f", base: {base}" if base else ""
    (tmp_path / "t.yaml").write_text(f"""task: gripper
units: {{length: mm, force: mN, moment: mN*mm, angle: deg}}
hand:
  {kind}: g.{kind}
  palm: palm
  fingers:
    - {{name: a, tip: tip, tip_radius: 6, tip_center: [1, 2, 3]{base_line}}}
object: {{shape: sphere, radius: 20, position: [0, 0, 200]}}
contacts:
  - {{model: P, u: [0, 0]}}
force_area: {{box: {{fx: [0, 1], fy: [0, 0], fz: [0, 0], mx: [0, 0], my: [0, 0], mz: [0, 0]}}}}
""")
    return tmp_path / "t.yaml"


def _finger(tmp_path, kind, base=None):
    import yaml

    from kdh_kb.io.hands import described_hand
    from kdh_kb.io.taskfile import _Ctx
    spec = yaml.safe_load(_gripper_task(tmp_path, kind, base).read_text())["hand"]
    units = {"length": "mm", "force": "mN"}
    return described_hand(spec, units, 1.0, _Ctx("t.yaml", {}), tmp_path).fingers[0]


def _fd_jacobian(finger, q, point_f, h=1e-6):
    """Central differences of the point's position and of the frame's rotation (axial vector)."""
    J = np.zeros((6, finger.jno))
    for k in range(finger.jno):
        dq = np.zeros(finger.jno)
        dq[k] = h
        (rp, Ap), (rm, Am) = finger.forward_hand(q + dq), finger.forward_hand(q - dq)
        J[:3, k] = (rp + Ap @ point_f - rm - Am @ point_f) / (2 * h)
        W = (Ap - Am) / (2 * h) @ finger.forward_hand(q)[1].T
        J[3:, k] = [W[2, 1], W[0, 2], W[1, 0]]
    return J


@pytest.mark.parametrize("kind", ["urdf", "mjcf"])
def test_prismatic_and_fixed_joints_jacobian_equals_finite_differences(tmp_path, kind):
    _available(kind)
    f = _finger(tmp_path, kind)
    assert [j.kind for j in f.joints] == (["prismatic", "revolute", "revolute"])
    rng = np.random.default_rng(3)
    lo, hi = np.maximum(f.q_min, -3), np.minimum(f.q_max, 3)
    for _ in range(20):
        q = rng.uniform(lo, hi)
        np.testing.assert_allclose(f.jacobian(q, f.tip_center), _fd_jacobian(f, q, f.tip_center), rtol=0, atol=1e-7)


def test_urdf_chain_matches_yourdfpy_forward_kinematics(tmp_path):
    """The folded chain against yourdfpy's own scene-graph FK (an independent composition)."""
    yourdfpy = _available("urdf")
    f = _finger(tmp_path, "urdf")
    robot = yourdfpy.URDF.load(str(tmp_path / "g.urdf"), load_meshes=False)
    X_palm_world = robot.get_transform("palm", "world")
    for q in ([0.0, 0.0, 0.0], [0.02, -0.7, 2.1], [-0.005, 1.1, -1.5]):
        robot.update_cfg(q)
        X = np.linalg.inv(X_palm_world) @ robot.get_transform("tip", "world")
        r_f_h, A_f_h = f.forward_hand(np.array(q) * [1000, 1, 1])   # slide in mm
        np.testing.assert_allclose(r_f_h, X[:3, 3] * 1000, atol=1e-9)
        np.testing.assert_allclose(A_f_h, X[:3, :3], atol=1e-12)
    assert f.tau_max[0] == pytest.approx(20 * 1000)          # N -> mN for the prismatic joint
    assert f.tau_max[1] == pytest.approx(0.6 * 1e6)          # N*m -> mN*mm
    assert np.isinf(f.tau_max[2]) and np.isinf(f.q_max[2])   # continuous, no effort given
    assert f.q_min[0] == pytest.approx(-10.0) and f.q_max[0] == pytest.approx(40.0)


def test_mjcf_chain_matches_mujoco_kinematics(tmp_path):
    """The folded chain (joint anchors, two hinges in one body, ref) against mj_kinematics."""
    mujoco = _available("mjcf")
    f = _finger(tmp_path, "mjcf")
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "g.mjcf"))
    d = mujoco.MjData(m)
    palm, tip = m.body("palm").id, m.body("tip").id
    for q in ([0.0, 0.0, 0.0], [0.02, -0.7, 0.4], [-0.005, 1.1, -0.5]):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        A_p, A_t = d.xmat[palm].reshape(3, 3), d.xmat[tip].reshape(3, 3)
        r_f_h, A_f_h = f.forward_hand(np.array(q) * [1000, 1, 1])
        np.testing.assert_allclose(r_f_h, A_p.T @ (d.xpos[tip] - d.xpos[palm]) * 1000, atol=1e-9)
        np.testing.assert_allclose(A_f_h, A_p.T @ A_t, atol=1e-12)
    assert f.tau_max[1] == pytest.approx(0.6 * 1e6)
    np.testing.assert_allclose(np.rad2deg([f.q_min[1], f.q_max[1]]), [-60, 70])


def test_rolling_kinematics_of_a_loaded_finger_equal_the_dh_rows(builtin):
    """Motions use the general chain for a loaded finger: pose and Jacobians equal the DH rows' to 1e-9."""
    pytest.importorskip("yourdfpy")
    from kdh_kb.math.surfaces import Sphere
    from kdh_kb.motion.rolling import RollingContact
    from kdh_kb.motion.rolling_hand import batchable

    loaded = load_task(LOADED["urdf"])
    rng = np.random.default_rng(8)
    for fa, fb in zip(builtin.grasp.hand.fingers, loaded.grasp.hand.fingers):
        ra, rb = RollingContact(fa, Sphere(20.0)), RollingContact(fb, Sphere(20.0))
        assert batchable([ra]) and not batchable([rb])       # the batched hand path stays DH-only
        for q in rng.uniform(fa.q_min, fa.q_max, size=(20, 3)):
            for xa, xb in zip(ra.kinematics(q), rb.kinematics(q)):
                np.testing.assert_allclose(xb, xa, rtol=0, atol=1e-9)


@pytest.mark.parametrize("kind", ["urdf", "mjcf"])
def test_the_fingertip_sphere_comes_from_the_file_when_the_task_gives_none(builtin, tmp_path, kind):
    _available(kind)
    text = LOADED[kind].read_text().replace(", tip_radius: 10}", "}")
    (tmp_path / "t.yaml").write_text(text)
    src = TASKS / "hands" / ("kdh.urdf" if kind == "urdf" else "kdh.xml")
    (tmp_path / src.name).write_text(src.read_text())
    hand = load_task(tmp_path / "t.yaml").grasp.hand
    for fa, fb in zip(builtin.grasp.hand.fingers, hand.fingers):
        assert fb.tip_radius == pytest.approx(fa.tip_radius, rel=1e-12)
        np.testing.assert_allclose(fb.tip_center, fa.tip_center, atol=1e-12)
