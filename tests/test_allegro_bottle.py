"""The 16-joint four-finger hand (URDF) holding a bottle (mesh): every command runs end to end."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from kdh_kb.cli.main import main
from kdh_kb.io.taskfile import load_task

pytest.importorskip("yourdfpy")
pytest.importorskip("trimesh")

TASK = Path(__file__).resolve().parents[1] / "tasks" / "hands" / "allegro_bottle.yaml"


@pytest.fixture(scope="module")
def task():
    return load_task(TASK)


def test_the_hand_has_sixteen_joints_with_the_published_limits(task):
    hand = task.grasp.hand
    assert [f.jno for f in hand.fingers] == [4, 4, 4, 4]
    index, thumb = hand.finger("index"), hand.finger("thumb")
    np.testing.assert_allclose(index.q_min, [-0.47, -0.196, -0.174, -0.227])
    np.testing.assert_allclose(thumb.q_max, [1.396, 1.163, 1.644, 1.719])
    np.testing.assert_allclose(index.tau_max, 7e5)                  # 0.7 N m in mN*mm
    # fully stretched, the middle finger reaches 0.7 + 16.4 + 54 + 38.4 + 26.7 mm along the palm's z
    np.testing.assert_allclose(hand.finger("middle").tip_center_hand(np.zeros(4)), [0, 0, 136.2], atol=1e-9)


def test_validate_grasp_plan_optimize(task, capsys):
    assert main(["validate", str(TASK)]) == 0
    assert "ndim = 6" in capsys.readouterr().out
    assert main(["grasp", str(TASK), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["ndim"] == 6 and max(abs(v) for v in doc["mesh_projection"].values()) < 0.05
    assert main(["plan", str(TASK), "--json"]) == 0
    plan = json.loads(capsys.readouterr().out)
    assert plan["success"] and plan["ndim"] == 6
    assert main(["optimize", str(TASK), "--json"]) == 0
    opt = json.loads(capsys.readouterr().out)
    assert opt["success"] and opt["value"] > 0
    assert opt["checks"]["equilibrium_residual"] < 1e-6


def test_plot_draws_the_mesh_scene(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    assert main(["plot", str(TASK), "--out", str(tmp_path), "--only", "grasp", "--no-animation"]) == 0
    assert (tmp_path / "allegro_bottle_grasp_scene.png").stat().st_size > 10000


def test_the_shipped_bottle_is_what_its_script_makes():
    import importlib.util

    import trimesh
    spec = importlib.util.spec_from_file_location("make_bottle", TASK.parent / "make_bottle.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    made, shipped = module.bottle_mesh(), trimesh.load(TASK.parent / "bottle.stl")
    assert shipped.is_watertight and len(shipped.faces) == len(made.faces)
    np.testing.assert_allclose(np.sort(shipped.vertices, axis=0), np.sort(made.vertices, axis=0), atol=1e-7)
    assert shipped.volume == pytest.approx(made.volume, rel=1e-6)


def test_bench_case_runs(capsys):
    assert main(["bench", "--case", "hands", "--quick", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["hands"]
    assert len(rows) == 2 and all(r["ratio"] > 0 and r["baseline"] > 0 for r in rows)
