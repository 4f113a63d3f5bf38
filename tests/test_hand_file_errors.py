"""Bad hand and mesh input: one line each (file, line, key), exit 2, never a traceback."""
from __future__ import annotations

import builtins
import shutil
from pathlib import Path

import numpy as np
import pytest

from kdh_kb.cli.main import main

TASKS = Path(__file__).resolve().parents[1] / "tasks"
HANDS = TASKS / "hands"

pytest.importorskip("yourdfpy")
pytest.importorskip("trimesh")


def _run(capsys, path, command="validate"):
    code = main([command, str(path)])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    return err


def _peg_urdf_task(tmp_path, urdf_text=None, fingers=None):
    text = (HANDS / "peg_in_hole_urdf.yaml").read_text()
    if fingers is not None:
        start = text.index("  fingers:\n")
        end = text.index("\nobject:")
        text = text[:start] + "  fingers:\n" + fingers + "\n" + text[end:]
    (tmp_path / "kdh.urdf").write_text(urdf_text if urdf_text is not None else (HANDS / "kdh.urdf").read_text())
    (tmp_path / "t.yaml").write_text(text)
    return tmp_path / "t.yaml"


def test_missing_urdf(tmp_path, capsys):
    task = _peg_urdf_task(tmp_path)
    (tmp_path / "kdh.urdf").unlink()
    err = _run(capsys, task)
    assert "t.yaml:" in err and "hand.urdf" in err and "kdh.urdf: the file does not exist" in err


def test_malformed_xml_names_the_parsers_line(tmp_path, capsys):
    text = (HANDS / "kdh.urdf").read_text().replace("</joint>", "</jont>", 1)
    line = next(i for i, s in enumerate(text.splitlines(), 1) if "</jont>" in s)
    err = _run(capsys, _peg_urdf_task(tmp_path, text))
    assert f"kdh.urdf:{line}: malformed XML" in err


def test_unknown_link_lists_the_links(tmp_path, capsys):
    fingers = '    - {name: "1", tip: finger_1_tpi, tip_radius: 10}'
    err = _run(capsys, _peg_urdf_task(tmp_path, fingers=fingers))
    assert "at 'hand.fingers[0].tip'" in err
    assert "no link named 'finger_1_tpi'" in err and "finger_1_tip" in err and "palm" in err


def test_tip_not_below_base(tmp_path, capsys):
    fingers = '    - {name: "1", tip: finger_1_tip, base: finger_2_base, tip_radius: 10}'
    err = _run(capsys, _peg_urdf_task(tmp_path, fingers=fingers))
    assert "at 'hand.fingers[0].tip'" in err
    assert "the tip link 'finger_1_tip' is not below 'finger_2_base'" in err
    assert "its ancestors: finger_1_link3, finger_1_link2" in err


def test_mjcf_unknown_body_and_compile_error(tmp_path, capsys):
    pytest.importorskip("mujoco")
    text = (HANDS / "peg_in_hole_mjcf.yaml").read_text().replace("tip: finger_2_tip", "tip: finger_9_tip")
    shutil.copy(HANDS / "kdh.xml", tmp_path / "kdh.xml")
    (tmp_path / "t.yaml").write_text(text)
    err = _run(capsys, tmp_path / "t.yaml")
    assert "no body named 'finger_9_tip'" in err and "finger_2_tip" in err
    (tmp_path / "kdh.xml").write_text((HANDS / "kdh.xml").read_text().replace('type="hinge"', 'type="hing"', 1))
    err = _run(capsys, tmp_path / "t.yaml")
    assert "MuJoCo cannot compile it" in err


def _bottle_task(tmp_path, mesh_path=None, point=None, motions=False):
    text = (HANDS / "allegro_bottle.yaml").read_text()
    shutil.copy(HANDS / "allegro_like.urdf", tmp_path / "allegro_like.urdf")
    if mesh_path is None:
        shutil.copy(HANDS / "bottle.stl", tmp_path / "bottle.stl")
    else:
        text = text.replace("mesh: bottle.stl", f"mesh: {mesh_path}")
    if point is not None:
        text = text.replace("point: [16, -27.7128, 0]", f"point: {point}")
    if motions:
        text += "\nmotions:\n  - {type: FREE_MOVE, motion_spec: {axis_direction: [0, 0, 1], s_ges: 1}}\n"
    (tmp_path / "t.yaml").write_text(text)
    return tmp_path / "t.yaml"


def test_mesh_not_watertight(tmp_path, capsys):
    import trimesh
    mesh = trimesh.load(HANDS / "bottle.stl")
    mesh.update_faces(np.arange(len(mesh.faces)) != 5)
    mesh.export(tmp_path / "open.stl")
    err = _run(capsys, _bottle_task(tmp_path, mesh_path="open.stl"))
    assert "object.mesh" in err and "is not watertight (3 open edges)" in err


def test_missing_mesh_and_wrong_suffix(tmp_path, capsys):
    err = _run(capsys, _bottle_task(tmp_path, mesh_path="none.stl"))
    assert "none.stl: the mesh file does not exist" in err
    (tmp_path / "b.step").write_text("solid")
    err = _run(capsys, _bottle_task(tmp_path, mesh_path="b.step"))
    assert "a mesh file ends in .stl, .obj, .ply" in err


def test_contact_too_far_from_the_mesh_says_how_far(tmp_path, capsys):
    err = _run(capsys, _bottle_task(tmp_path, point="[19, -32.909, 0]"))   # 6 mm outside the body
    assert "contacts[1].point" in err and "is 6.0" in err and "off the mesh's surface" in err


def test_rolling_on_a_mesh_is_refused(tmp_path, capsys):
    err = _run(capsys, _bottle_task(tmp_path, motions=True))
    assert "rolling on a mesh object is not supported" in err


def test_without_the_hands_extra_the_message_names_it(tmp_path, capsys, monkeypatch):
    real_import = builtins.__import__

    def no_parsers(name, *args, **kwargs):
        if name in ("yourdfpy", "trimesh") or name.startswith("trimesh."):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_parsers)
    err = _run(capsys, _peg_urdf_task(tmp_path))
    assert "reading URDF needs yourdfpy" in err and "kdh_kb[hands]" in err


def test_effort_limits_are_overridable_per_hand_and_per_finger(tmp_path):
    from kdh_kb.io.taskfile import load_task
    fingers = ('    - {name: "1", tip: finger_1_tip, tip_radius: 10, tau_limit: [1e6, 2e6, 3e6]}\n'
               '    - {name: "2", tip: finger_2_tip, tip_radius: 10}\n'
               '    - {name: "3", tip: finger_3_tip, tip_radius: 10}\n  tau_limit: 4e5')
    hand = load_task(_peg_urdf_task(tmp_path, fingers=fingers)).grasp.hand
    np.testing.assert_allclose(hand.finger("1").tau_max, [1e6, 2e6, 3e6])
    np.testing.assert_allclose(hand.finger("2").tau_min, [-4e5] * 3)


def test_a_base_below_moving_joints_is_refused(tmp_path, capsys):
    fingers = '    - {name: "1", tip: finger_1_tip, base: finger_1_link2, tip_radius: 10}'
    err = _run(capsys, _peg_urdf_task(tmp_path, fingers=fingers))
    assert "at 'hand.fingers[0].base'" in err
    assert "joints ['finger_1_joint1', 'finger_1_joint2'] lie between the palm 'palm' and the base" in err


def test_a_wrong_tau_limit_count_is_refused(tmp_path, capsys):
    fingers = '    - {name: "1", tip: finger_1_tip, tip_radius: 10, tau_limit: [1e6, 2e6]}'
    err = _run(capsys, _peg_urdf_task(tmp_path, fingers=fingers))
    assert "at 'hand.fingers[0].tau_limit'" in err and "tau_limit gives 2 values for 3 joints" in err
