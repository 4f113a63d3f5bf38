"""kdh-plan export: URDF and MJCF that robotics tools read, and that read back to the same kinematics."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kdh_kb.cli.main import main
from kdh_kb.export.frames import quat_of, rpy_of
from kdh_kb.export.mjcf import hand_mjcf
from kdh_kb.export.urdf import scene_urdf
from kdh_kb.io.taskfile import load_task
from kdh_kb.math.rigid import rot_x, rot_y, rot_z

TASKS = Path(__file__).resolve().parents[1] / "tasks"
PEG = TASKS / "peg_in_hole.yaml"

DH_TASK = """task: dh_offsets
units: {length: mm, force: mN, moment: mN*mm, angle: deg}
hand:
  name: odd
  fingers:
    - name: a
      base: {position: [5, -7, -60], rotation: {rpy: [20, -35, 110]}}
      joints:
        - {a: 15, alpha: 80, d: 4, offset: 25, q_min: -80, q_max: 70, tau_min: -2e6, tau_max: 2e6}
        - {a: 40, alpha: -30, d: -3, offset: -40, q_min: -100, q_max: 110}
        - {a: 35, alpha: 0, offset: 10, tau_min: -1e6, tau_max: 1e6}
      tip_radius: 8
object: {shape: sphere, radius: 20, position: OBJECT}
contacts:
  - {finger: a, model: P, u: [0, 90]}
force_area: {box: {fx: [0, 1], fy: [0, 0], fz: [0, 0], mx: [0, 0], my: [0, 0], mz: [0, 0]}}
joint_angles: {a: [10, 20, -30]}
"""


def _dh_task_text():
    """DH_TASK with the sphere placed under the fingertip at the given joint angles (its top touches it)."""
    import yaml

    from kdh_kb.io.hands import inline_hand
    from kdh_kb.io.taskfile import _Ctx
    hand = inline_hand(yaml.safe_load(DH_TASK.replace("OBJECT", "[0, 0, 0]"))["hand"], np.pi / 180, _Ctx("t", {}))
    tip = hand.fingers[0].tip_center_hand(np.deg2rad([10, 20, -30]))
    return DH_TASK.replace("OBJECT", str((tip - [0, 0, 28]).tolist()))


def test_rpy_and_quaternion_read_back():
    rng = np.random.default_rng(4)
    for r, p, y in list(rng.uniform(-3, 3, size=(50, 3))) + [(0.3, np.pi / 2, 0.0), (0.0, -np.pi / 2, 1.0)]:
        A = rot_z(y) @ rot_y(p) @ rot_x(r)
        rr, pp, yy = rpy_of(A)
        np.testing.assert_allclose(rot_z(yy) @ rot_y(pp) @ rot_x(rr), A, atol=1e-12)
        w, x, yq, z = quat_of(A)
        B = np.array([[1 - 2 * (yq * yq + z * z), 2 * (x * yq - w * z), 2 * (x * z + w * yq)],
                      [2 * (x * yq + w * z), 1 - 2 * (x * x + z * z), 2 * (yq * z - w * x)],
                      [2 * (x * z - w * yq), 2 * (yq * z + w * x), 1 - 2 * (x * x + yq * yq)]])
        np.testing.assert_allclose(B, A, atol=1e-12)


def test_bundled_kdh_files_are_what_the_exporter_writes():
    task = load_task(PEG)
    assert (TASKS / "hands" / "kdh.urdf").read_text() == scene_urdf(task, hand_only=True)
    assert (TASKS / "hands" / "kdh.xml").read_text() == hand_mjcf(task)


@pytest.mark.parametrize("kind", ["urdf", "mjcf"])
def test_dh_offsets_and_d_read_back_through_either_format(tmp_path, kind):
    pytest.importorskip("yourdfpy" if kind == "urdf" else "mujoco")
    (tmp_path / "dh.yaml").write_text(_dh_task_text())
    dh = load_task(tmp_path / "dh.yaml")
    out = tmp_path / f"odd.{kind}"
    assert main(["export", str(tmp_path / "dh.yaml"), f"--{kind}", str(out), "--hand-only"]) == 0
    text = _dh_task_text().replace("""  name: odd
  fingers:
    - name: a
      base: {position: [5, -7, -60], rotation: {rpy: [20, -35, 110]}}
      joints:
        - {a: 15, alpha: 80, d: 4, offset: 25, q_min: -80, q_max: 70, tau_min: -2e6, tau_max: 2e6}
        - {a: 40, alpha: -30, d: -3, offset: -40, q_min: -100, q_max: 110}
        - {a: 35, alpha: 0, offset: 10, tau_min: -1e6, tau_max: 1e6}
      tip_radius: 8""", f"""  {kind}: odd.{kind}
  fingers: [{{name: a, tip: finger_a_tip, tip_radius: 8}}]""")
    (tmp_path / "loaded.yaml").write_text(text)
    fa, fb = dh.grasp.hand.fingers[0], load_task(tmp_path / "loaded.yaml").grasp.hand.fingers[0]
    np.testing.assert_allclose(fb.q_min, fa.q_min, atol=1e-12)
    np.testing.assert_allclose(fb.tau_max, fa.tau_max, rtol=1e-12)
    for q in np.random.default_rng(5).uniform(fa.q_min, np.minimum(fa.q_max, 3), size=(50, 3)):
        np.testing.assert_allclose(fb.forward_hand(q)[0], fa.forward_hand(q)[0], atol=1e-9)
        np.testing.assert_allclose(fb.forward_hand(q)[1], fa.forward_hand(q)[1], atol=1e-12)
        np.testing.assert_allclose(fb.jacobian(q, fb.tip_center), fa.jacobian(q, fa.tip_center), atol=1e-9)


def _tips_on_contacts(task, out, atol_tip):
    """MuJoCo at qpos0 (the planned configuration): every contact site at its contact point, every tip
    sphere one radius out along the contact's normal (task units)."""
    mujoco = pytest.importorskip("mujoco")
    m = mujoco.MjModel.from_xml_path(str(out))
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    g = task.grasp
    for c in g.contacts:
        r_oi_h = g.r_o_h + g.A_o_h @ c.r_oi_o
        np.testing.assert_allclose(d.site_xpos[m.site(c.name).id], r_oi_h, atol=1e-6)
        np.testing.assert_allclose(d.site_xmat[m.site(c.name).id].reshape(3, 3), g.A_o_h @ c.A_oi_o, atol=1e-6)
        radius = g.hand.finger(c.finger).tip_radius
        np.testing.assert_allclose(d.geom_xpos[m.geom(f"tip_{c.finger}").id], r_oi_h + radius * (g.A_o_h @ c.normal_o),
                                   atol=atol_tip)
    return m


def test_exported_mjcf_is_the_physics_scene_with_the_fingertips_on_the_contacts(tmp_path):
    pytest.importorskip("mujoco")
    out = tmp_path / "peg.xml"
    assert main(["export", str(PEG), "--mjcf", str(out)]) == 0
    m = _tips_on_contacts(load_task(PEG), out, atol_tip=1e-6)
    assert m.nu == 9 and m.npair == 3        # a motor per joint, a contact pair per contact


def test_exported_urdf_contact_frames_in_the_palm(tmp_path):
    yourdfpy = pytest.importorskip("yourdfpy")
    out = tmp_path / "peg.urdf"
    assert main(["export", str(PEG), "--urdf", str(out)]) == 0
    task = load_task(PEG)
    robot = yourdfpy.URDF.load(str(out), load_meshes=False)
    for c in task.grasp.contacts:
        X = robot.get_transform(c.name, "palm")
        np.testing.assert_allclose(X[:3, 3] * 1000, task.grasp.r_o_h + task.grasp.A_o_h @ c.r_oi_o, atol=1e-9)
        np.testing.assert_allclose(X[:3, :3], task.grasp.A_o_h @ c.A_oi_o, atol=1e-12)


def test_export_refuses_to_overwrite_its_input(tmp_path, capsys):
    task = tmp_path / "dh.yaml"
    text = _dh_task_text()
    task.write_text(text)
    assert main(["export", str(task), "--urdf", str(task)]) == 2
    assert "is one of the task's input files" in capsys.readouterr().err
    assert task.read_text() == text
    assert main(["export", str(task)]) == 2
    assert main(["export", str(task), "--urdf", str(tmp_path / "no" / "x.urdf")]) == 2


def test_exported_mesh_task_opens_in_mujoco_with_the_tips_on_the_mesh(tmp_path):
    """The 16-joint hand from URDF and the bottle mesh: MuJoCo compiles the exported scene (mesh asset
    included) and every tip sphere sits on its contact, one radius out along the normal."""
    mujoco = pytest.importorskip("mujoco")
    pytest.importorskip("trimesh")
    task_path = TASKS / "hands" / "allegro_bottle.yaml"
    out = tmp_path / "bottle.xml"
    assert main(["export", str(task_path), "--mjcf", str(out), "--urdf", str(tmp_path / "bottle.urdf")]) == 0
    m = _tips_on_contacts(load_task(task_path), out, atol_tip=0.2)    # given joint angles: the task's 1e-3 x size
    assert m.nmesh == 1 and m.nu == 16
    assert mujoco.MjModel.from_xml_path(str(tmp_path / "bottle.urdf")).nq == 16
    assert 'filename="/' in (tmp_path / "bottle.urdf").read_text()   # the mesh outside the output folder


@pytest.mark.parametrize("kind", ["urdf", "mjcf"])
def test_a_loaded_hand_exports_and_reads_back(tmp_path, kind):
    """The 16-joint hand read from its URDF, written again (axis joints, fixed parts) and read back."""
    pytest.importorskip("yourdfpy")
    pytest.importorskip("mujoco" if kind == "mjcf" else "yourdfpy")
    pytest.importorskip("trimesh")
    src = TASKS / "hands" / "allegro_bottle.yaml"
    out = tmp_path / f"hand.{kind}"
    assert main(["export", str(src), f"--{kind}", str(out), "--hand-only"]) == 0
    a = load_task(src).grasp.hand
    fingers = "\n".join(f"    - {{name: {f.name}, tip: finger_{f.name}_tip, tip_radius: 12}}" for f in a.fingers)
    text = src.read_text().replace("  urdf: allegro_like.urdf\n", f"  {kind}: {out}\n")
    start, end = text.index("  fingers:\n"), text.index("\nobject:")
    text = text[:start] + "  fingers:\n" + fingers + "\n" + text[end:]
    text = text.replace("mesh: bottle.stl", f"mesh: {TASKS / 'hands' / 'bottle.stl'}")
    (tmp_path / "t.yaml").write_text(text)
    b = load_task(tmp_path / "t.yaml").grasp.hand
    rng = np.random.default_rng(6)
    for fa, fb in zip(a.fingers, b.fingers):
        np.testing.assert_allclose(fb.q_min, fa.q_min, atol=1e-12)
        np.testing.assert_allclose(fb.tau_max, fa.tau_max, rtol=1e-12)
        for q in rng.uniform(fa.q_min, fa.q_max, size=(50, 4)):
            np.testing.assert_allclose(fb.forward_hand(q)[0], fa.forward_hand(q)[0], atol=1e-9)
            np.testing.assert_allclose(fb.jacobian(q, fb.tip_center), fa.jacobian(q, fa.tip_center), atol=1e-9)
