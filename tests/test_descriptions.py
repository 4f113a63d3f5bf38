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
