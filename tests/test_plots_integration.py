"""The pictures of the real plan / optimize / simulate documents (every command exists now: a missing one fails)."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from kdh_kb.documents.collect import COMMANDS, document_function  # noqa: E402
from kdh_kb.io.taskfile import load_task  # noqa: E402
from kdh_kb.resources import find_task  # noqa: E402
from kdh_kb.viz import plots  # noqa: E402

plt = plots.require_matplotlib()


def real_document(command, task):
    _, module, func = next(c for c in COMMANDS if c[0] == command)
    make = document_function(module, func)
    if command == "simulate" and not task.motions:
        pytest.fail("the peg task has no motions")
    doc = make(task)
    return doc[0] if isinstance(doc, tuple) else doc


@pytest.fixture(scope="module")
def task():
    return load_task(find_task("peg_in_hole"))


@pytest.mark.parametrize("command", ["plan", "optimize"])
def test_real_document_cones_and_scene_show_every_force(task, command):
    doc = real_document(command, task)
    n, K = len(doc["contacts"]), len(doc["force_area"]["vertices"])
    panels = plots.search_panels(doc)
    fig, h = plots.friction_cone_figure(doc["contacts"], panels)
    try:
        assert len(h["outer"]) == len(h["inner"]) == n * len(panels)
        assert len(h["arrows"]) == n * K * len(panels)
        F = np.array([np.concatenate(fk) for fk in doc["contact_forces"]])
        g = task.grasp
        # the last panel of a plan is its security search; the document's forces are drawn there
        last = len(panels) - 1
        for i, sl in enumerate(g.slices):
            arrows = h["arrows"][(last * n + i) * K:(last * n + i + 1) * K]
            if command == "optimize" or panels[-1][0] == "plan: f = f_p + f_h":
                tips = np.array([a._posA_posB[1] for a in arrows])
                assert np.allclose(tips, F[:, sl][:, :2])
    finally:
        plt.close(fig)
    if command == "plan":
        assert [p[0] for p in panels] == ["stability search", "security search"]
        # the paper's reading of Fig. 8: the stability search's forces are the longer ones, so its inner
        # circles lie closer to the outer ones than the security search's
        for i in range(n):
            assert h["inner"][i].get_radius() > h["inner"][n + i].get_radius()


def test_real_simulate_document_plots_and_animation(task, tmp_path):
    from test_plots_helpers import simulate_like_document

    doc = real_document("simulate", task)
    # the synthetic document of the picture tests has the real one's shape where the pictures read it
    like = simulate_like_document(task, n_steps=2)
    read = set(plots.STEP_KEYS.values())
    assert read <= set(doc["steps"][0]) and read <= set(like["steps"][0])
    for key in ("joint_angles", "joint_torques", "contact_forces", "contact_points", "margins"):
        assert [np.shape(x) for x in doc["steps"][0][key]] == [np.shape(x) for x in like["steps"][0][key]], key
    assert set(doc["steps"][0]["object_pose"]) == set(like["steps"][0]["object_pose"])
    assert set(like["moves"][0]) <= set(doc["moves"][0]) and set(like["events"][0]) <= set(doc["events"][0])
    fig, h = plots.motion_figure(doc)
    try:
        assert len(h["q"]) == sum(len(np.ravel(c["joint_angles"])) for c in doc["contacts"])
    finally:
        plt.close(fig)
    path, frames = plots.write_animation(task, doc, tmp_path / "m.gif", max_frames=4)
    assert path.exists() and frames == min(4, len(plots.steps_of(doc)))
