"""Pictures render headless and show what they claim

Every picture is checked for: being written, not blank (pixel variance), and its content -- the number of
artists drawn (by the handles the functions return and, independently, by gid in the figure), and their
geometry against numbers computed here from the foundation (circle radii mu_t f_max and mu_t min|f_z|,
arrow tips at (f_x, f_y), scene arrows ending at the contact points along A_oi_h f).
"""
from __future__ import annotations

import json
import re

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
from PIL import Image  # noqa: E402
from test_plots_helpers import plan_like_document, simulate_like_document  # noqa: E402

from kdh_kb.documents.contract import jsonable  # noqa: E402
from kdh_kb.documents.grasp import grasp_document  # noqa: E402
from kdh_kb.errors import KdhError  # noqa: E402
from kdh_kb.io.taskfile import load_task, load_task_text  # noqa: E402
from kdh_kb.resources import find_task  # noqa: E402
from kdh_kb.viz import plots  # noqa: E402

plt = plots.require_matplotlib()


@pytest.fixture(scope="module")
def task():
    return load_task(find_task("peg_in_hole"))


@pytest.fixture(scope="module")
def plan_doc(task):
    return plan_like_document(task)


def by_gid(fig, gid):
    return fig.findobj(lambda a: a.get_gid() == gid)


def pixel_std(path_or_fig):
    if hasattr(path_or_fig, "savefig"):
        import io
        buf = io.BytesIO()
        path_or_fig.savefig(buf, format="png")
        buf.seek(0)
        img = Image.open(buf)
    else:
        img = Image.open(path_or_fig)
    return float(np.asarray(img.convert("L"), float).std())


# ------------------------------------------------------------------------------------------------ Fig. 8
def test_cones_of_a_grasp_document_one_panel(task):
    doc = grasp_document(task)
    n, K = len(task.grasp.contacts), len(task.force_area.vertices)
    fig, h = plots.friction_cone_figure(doc["contacts"], plots.search_panels(doc))
    try:
        assert len(h["outer"]) == len(h["inner"]) == n
        assert len(by_gid(fig, plots.OUTER_GID)) + len(by_gid(fig, plots.INNER_GID)) == 2 * n
        assert len(h["arrows"]) == len(by_gid(fig, plots.ARROW_GID)) == n * K
        assert pixel_std(fig) > 5.0
    finally:
        plt.close(fig)


def test_cones_radii_arrows_and_counts_follow_the_forces(task, plan_doc):
    """Outer radius mu_t f_max, inner mu_t min_k |f_z|, arrow tips (f_x, f_y), cone count |f_t| <= mu_t|f_z|."""
    g = task.grasp
    W = task.force_area.vertices
    F = g.contact_force(W, plan_doc["lambda"])          # recomputed here, not read from the document
    fig, h = plots.friction_cone_figure(plan_doc["contacts"], [("one", plan_doc["contact_forces"])])
    try:
        K = len(W)
        for i, (c, sl) in enumerate(zip(g.contacts, g.slices)):
            Fi = F[:, sl]
            assert h["outer"][i].get_radius() == pytest.approx(c.mu_t * c.f_max)
            assert h["inner"][i].get_radius() == pytest.approx(c.mu_t * np.abs(Fi[:, 2]).min())
            for k in range(K):
                (x0, y0), (x1, y1) = h["arrows"][i * K + k]._posA_posB
                assert (x0, y0) == (0, 0)
                assert (x1, y1) == pytest.approx(tuple(Fi[k, :2]), abs=1e-9)
            inside = int(np.sum((np.linalg.norm(Fi[:, :2], axis=1) <= c.mu_t * -Fi[:, 2] + 1e-9)
                                & (-Fi[:, 2] <= c.f_max + 1e-9) & (Fi[:, 2] <= 1e-9)))
            assert h["inside"][(0, i)] == inside
            assert np.allclose(h["normals"][i].get_ydata(), np.abs(Fi[:, 2]))
    finally:
        plt.close(fig)


def test_stability_and_security_side_by_side(task, plan_doc):
    panels = plots.search_panels(plan_doc)
    assert [p[0] for p in panels] == ["stability search", "security search"]
    n, K = len(task.grasp.contacts), len(task.force_area.vertices)
    fig, h = plots.friction_cone_figure(plan_doc["contacts"], panels)
    try:
        assert len(by_gid(fig, plots.OUTER_GID)) == len(by_gid(fig, plots.INNER_GID)) == 2 * n
        assert len(by_gid(fig, plots.ARROW_GID)) == 2 * n * K
        # the stability search squeezes harder: its inner circles are the larger ones (Fig. 8's reading)
        for i in range(n):
            assert h["inner"][i].get_radius() > h["inner"][n + i].get_radius()
    finally:
        plt.close(fig)


def test_the_plan_result_gets_its_own_panel_unless_a_search_is_it(task, plan_doc):
    import copy
    doc = copy.deepcopy(plan_doc)
    assert len(plots.search_panels(doc)) == 2                 # the security search is the result here
    doc["searches"] = {"stability": doc["searches"]["stability"]}
    titles = [p[0] for p in plots.search_panels(doc)]
    assert titles == ["stability search", "plan result"]


def test_single_vertex_inner_circle_is_at_its_height(task, plan_doc):
    k = 5
    fig, h = plots.friction_cone_figure(plan_doc["contacts"], [("v", plan_doc["contact_forces"])], vertex=k)
    try:
        assert len(h["arrows"]) == len(task.grasp.contacts)
        for i, c in enumerate(task.grasp.contacts):
            f = np.asarray(plan_doc["contact_forces"][k][i])
            assert h["inner"][i].get_radius() == pytest.approx(c.mu_t * abs(f[2]))
    finally:
        plt.close(fig)


def test_a_missing_vertex_is_refused_with_its_range(task, plan_doc):
    K = len(task.force_area.vertices)
    with pytest.raises(KdhError, match=rf"vertex {K} does not exist: the force area has vertices 0..{K - 1}"):
        plots.friction_cone_figure(plan_doc["contacts"], [("v", plan_doc["contact_forces"])], vertex=K)


def test_jsonable_document_draws_the_same_and_absent_f_max_is_handled(task, plan_doc):
    doc = json.loads(json.dumps(jsonable(plan_doc)))
    doc["contacts"][0]["f_max"] = None                  # jsonable's form of an infinite f_max
    fig, h = plots.friction_cone_figure(doc["contacts"], plots.search_panels(doc))
    try:
        n, K = len(doc["contacts"]), len(doc["force_area"]["vertices"])
        assert len(h["arrows"]) == 2 * n * K
        assert all(np.isfinite(c.get_radius()) for c in h["outer"])
        fz = max(abs(f[0][2]) for s in doc["searches"].values() for f in s["contact_forces"])
        assert h["outer"][0].get_radius() == pytest.approx(doc["contacts"][0]["mu_t"] * fz)
    finally:
        plt.close(fig)


def test_document_without_forces_is_refused():
    with pytest.raises(KdhError, match="neither 'contact_forces' nor 'manipulation_forces'"):
        plots.contact_forces_of({"command": "optimize"})


# ------------------------------------------------------------------------------------------------ Fig. 9
def test_scene_arrows_end_at_the_contacts_along_the_forces(task, plan_doc):
    g = task.grasp
    W = task.force_area.vertices
    n, K = len(g.contacts), len(W)
    fig, h = plots.scene_figure(task, plan_doc)
    try:
        assert len(h["arrows"]) == len(by_gid(fig, plots.SCENE_ARROW_GID)) == n * K
        assert len(h["links"]) == len(h["tips"]) == g.hand.fno
        F = g.contact_force(W, plan_doc["lambda"])
        s = h["force_scale"]
        for i, c in enumerate(g.contacts):
            p_h = g.contact_point_h(c)
            for k in range(K):
                f_h = g.A_oi_h(c) @ F[k, g.slices[i]]
                head, tail = np.asarray(h["arrows"][i * K + k]._segments3d)[0]   # the shaft (mpl order)
                assert np.allclose(head, p_h, atol=1e-9)
                assert np.allclose(head - tail, s * f_h, atol=1e-9)
        # links end at the fingertip frame origins, which sit one tip radius off the contact points
        for c in g.contacts:
            f = g.hand.finger(c.finger)
            ln = h["links"][[x.name for x in g.hand.fingers].index(f.name)]
            tip = np.array([a[-1] for a in ln.get_data_3d()])
            assert np.allclose(tip, f.forward_hand(g.joint_angles[f.name])[0])
            assert np.linalg.norm(tip - g.contact_point_h(c)) == pytest.approx(f.tip_radius, abs=1e-6)
        assert pixel_std(fig) > 5.0
    finally:
        plt.close(fig)


def test_scene_draws_the_hole_when_the_task_has_one(task):
    from dataclasses import replace

    from kdh_kb.io.simulator import Chamfer
    t2 = replace(task, simulator=replace(task.simulator, hole_radius=13.0, hole_depth=40.0, chamfer=Chamfer(0.0, 0.0)),
                 motions=())
    fig, h = plots.scene_figure(t2)
    try:
        assert len(h["hole"]) == 2 and len(by_gid(fig, "hole")) == 2      # wall and top face, no chamfer
        hole = plots.hole_geometry(t2)
        assert hole["radius"] == 13.0 and hole["depth"] == 40
        assert hole["axis"] @ (t2.grasp.r_o_h - hole["centre"]) == pytest.approx(task.object.length / 2 + 5)
    finally:
        plt.close(fig)
    t2 = replace(task, simulator=None)
    fig, h = plots.scene_figure(t2)
    try:
        assert h["hole"] == [] and plots.hole_geometry(t2) is None
    finally:
        plt.close(fig)


def test_hole_mouth_on_the_guarded_moves_entrance_plane(task):
    """The entrance plane n . p = offset of a guarded move meets the peg's axis at the hole's mouth."""
    from dataclasses import replace

    from kdh_kb.io.simulator import Chamfer
    from kdh_kb.motion.sensors import Sensor
    plane = Sensor("plane", point=(0, 0, -60), normal=(0, 0, 2), offset=-250)
    move = replace(task.motions[0], kind="GUARDED_MOVE", name="g", sensors=(plane,))
    t2 = replace(task, motions=(move,), simulator=replace(task.simulator, hole_radius=13.0, hole_depth=30.0,
                                                          chamfer=Chamfer(2.0, np.pi / 4)))
    hole = plots.hole_geometry(t2)
    assert hole["centre"] == pytest.approx([0.0, 0.0, -250.0])
    assert hole["chamfer_depth"] == pytest.approx(2.0)                     # w / tan(45 deg)
    assert hole["source"] == "plane sensor of move g"
    fig, h = plots.scene_figure(t2)
    try:
        assert len(h["hole"]) == 3                                          # wall, top face, chamfer
        wall, top, chamfer = h["hole_meshes"]
        assert wall[..., 2].min() == pytest.approx(-280.0) and wall[..., 2].max() == pytest.approx(-252.0)
        assert np.allclose(np.hypot(wall[..., 0], wall[..., 1]), 13.0)
        assert np.allclose(top[..., 2], -250.0)
        assert np.hypot(chamfer[..., 0], chamfer[..., 1]).max() == pytest.approx(15.0)
    finally:
        plt.close(fig)


# ------------------------------------------------------------------------------------------------ motion
def test_motion_plots_show_every_joint_torque_limit_margin_and_lambda(task):
    doc = simulate_like_document(task, n_steps=7)
    fig, h = plots.motion_figure(doc)
    try:
        n_joints = sum(f.jno for f in task.grasp.hand.fingers)
        assert len(h["q"]) == len(h["tau"]) == n_joints
        assert len(h["limits"]) == 2 * n_joints                  # every joint has finite limits here
        assert len(h["margin"]) == len(task.grasp.contacts)
        assert len(h["lam"]) == task.grasp.ndim
        q_11 = [np.rad2deg(s["joint_angles"][0][0]) for s in doc["steps"]]          # finger 1, joint 1
        assert np.allclose(h["q"][0].get_ydata(), q_11)
        assert np.allclose(h["lam"][1].get_ydata(), [s["lambda"][1] for s in doc["steps"]])
        assert np.allclose(h["q"][0].get_xdata(), [s["t"] for s in doc["steps"]])
        assert pixel_std(fig) > 5.0
    finally:
        plt.close(fig)


def test_motion_plots_mark_the_events_and_read_the_steps_pose(task):
    doc = simulate_like_document(task, n_steps=5)
    fig, h = plots.motion_figure(doc)
    try:
        assert len(h["events"]) == 4                              # one event, marked on the four plots
        assert h["events"][0].get_xdata()[0] == pytest.approx(doc["steps"][-1]["t"])
        assert plots.step_value(doc["steps"][2], "r_o_h") is doc["steps"][2]["object_pose"]["position"]
        assert plots.step_value(doc["steps"][2], "A_o_h") is doc["steps"][2]["object_pose"]["rotation"]
    finally:
        plt.close(fig)


def test_steps_of_another_shape_are_refused_in_words(task):
    """Only the simulate document's steps are drawn: a dict of columns, or steps that lack a key the
    pictures read, is refused with what it lacks (not drawn as empty plots)."""
    doc = simulate_like_document(task, n_steps=3)
    columns = {k: [s[k] for s in doc["steps"]] for k in doc["steps"][0]}
    with pytest.raises(KdhError, match="not a list of step records"):
        plots.motion_figure(dict(doc, steps=columns))
    old = [{("object_position" if k == "object_pose" else k): v for k, v in s.items()} for s in doc["steps"]]
    with pytest.raises(KdhError, match=re.escape("lack ['object_pose']")):
        plots.motion_figure(dict(doc, steps=old))


def test_motion_plots_of_a_json_document_equal_those_of_the_numpy_one(task):
    doc = simulate_like_document(task, n_steps=4)
    doc["steps"][1]["contact_forces"] = doc["steps"][1]["margins"] = None     # a step without forces
    back = json.loads(json.dumps(jsonable(doc)))
    fig, h = plots.motion_figure(doc)
    fig2, h2 = plots.motion_figure(back)
    try:
        for key in ("q", "tau", "margin", "lam"):
            for a, b in zip(h[key], h2[key]):
                assert np.allclose(a.get_ydata(), b.get_ydata(), equal_nan=True)
        assert np.isnan(h["margin"][0].get_ydata()[1]) and np.isfinite(h["margin"][0].get_ydata()[[0, 2, 3]]).all()
    finally:
        plt.close(fig)
        plt.close(fig2)


def test_document_without_steps_is_refused():
    with pytest.raises(KdhError, match="no 'steps'"):
        plots.steps_of({})
    with pytest.raises(KdhError, match="no steps"):
        plots.steps_of({"steps": []})


def test_animation_is_a_gif_with_one_frame_per_step(task, tmp_path):
    doc = simulate_like_document(task, n_steps=5)
    path, frames = plots.write_animation(task, doc, tmp_path / "m.gif")
    img = Image.open(path)
    assert img.format == "GIF" and frames == 5 and img.n_frames == 5
    stds = []
    for k in (0, 4):
        img.seek(k)
        stds.append(float(np.asarray(img.convert("L"), float).std()))
    assert min(stds) > 5.0
    # frames differ: the object moved
    img.seek(0)
    a = np.asarray(img.convert("L"), float)
    img.seek(4)
    assert np.abs(a - np.asarray(img.convert("L"), float)).mean() > 0.1


def test_motion_scene_draws_the_step_with_its_forces_at_its_pose(task):
    doc = simulate_like_document(task, n_steps=4)
    g = task.grasp
    fig, h = plots.motion_scene_figure(task, doc, -1)
    try:
        last = doc["steps"][-1]
        assert len(h["arrows"]) == len(g.contacts)
        A_o_h, r_o_h = last["object_pose"]["rotation"], last["object_pose"]["position"]
        for i, c in enumerate(g.contacts):
            head, tail = np.asarray(h["arrows"][i]._segments3d)[0]
            assert np.allclose(head, r_o_h + A_o_h @ c.r_oi_o)
            assert np.allclose(head - tail, h["force_scale"] * (A_o_h @ c.A_oi_o @ last["contact_forces"][i]))
        tip = np.array([a[-1] for a in h["links"][0].get_data_3d()])
        assert np.allclose(tip, g.hand.finger("1").forward_hand(last["joint_angles"][0])[0])
    finally:
        plt.close(fig)


def test_animation_subsamples_long_motions(task, tmp_path):
    doc = simulate_like_document(task, n_steps=plots.ANIMATION_MAX_FRAMES + 9)
    _, frames = plots.write_animation(task, doc, tmp_path / "m.gif", max_frames=6)
    assert frames == 6 and Image.open(tmp_path / "m.gif").n_frames == 6


# ------------------------------------------------------------------------------------------------ files
@pytest.mark.parametrize("fmt", ["png", "svg"])
def test_plot_document_writes_each_picture(task, plan_doc, tmp_path, fmt):
    collected = []
    paths = plots.plot_document(task, plan_doc, tmp_path, "plan", fmt=fmt, collect=collected)
    html = [p for p in paths if p.suffix == ".html"]
    paths = [p for p in paths if p.suffix != ".html"]
    assert [p.name for p in paths] == [f"peg_in_hole_plan_cones.{fmt}", f"peg_in_hole_plan_scene.{fmt}"]
    assert [p.name for p in html] == ["peg_in_hole_plan_scene.html"] or pytest.importorskip("plotly") is None
    for p in paths:
        assert p.stat().st_size > 1000
        if fmt == "png":
            assert pixel_std(p) > 5.0
        else:
            assert p.read_text().lstrip().startswith("<?xml") and "<svg" in p.read_text()
    assert [c[2][:4] for c in collected] == [b"\x89PNG"] * 2        # the report always gets PNGs


def test_plot_document_refuses_an_unknown_format(task, plan_doc, tmp_path):
    with pytest.raises(KdhError, match=r"picture format must be one of \['png', 'svg'\], got 'jpg'"):
        plots.plot_document(task, plan_doc, tmp_path, "plan", fmt="jpg")


def test_missing_matplotlib_names_the_extra(monkeypatch):
    import sys
    monkeypatch.setitem(sys.modules, "matplotlib", None)      # import matplotlib -> ImportError
    with pytest.raises(KdhError, match=r'pip install "kdh_kb\[plot\]"'):
        plots.require_matplotlib()


def test_mixed_contact_models_draw_one_cone_pair_and_arrow_set_each(tmp_path):
    """P, PF and SF contacts in one grasp (forces of different sizes): counts, P/SF notes, the scene's view."""
    task = load_task_text(MIXED_TASK)
    g = task.grasp
    lam = np.ones(g.ndim) * 100.0
    doc = grasp_document(task)
    F = g.contact_force(task.force_area.vertices, lam)
    doc["contact_forces"] = [[fk[sl] for sl in g.slices] for fk in F]
    doc["searches"] = [{"name": "security", "contact_forces": doc["contact_forces"]}]
    panels = plots.search_panels(doc)
    assert [p[0] for p in panels] == ["security search"]          # the result is that search: no extra panel
    fig, h = plots.friction_cone_figure(doc["contacts"], panels)
    try:
        n, K = len(g.contacts), len(task.force_area.vertices)
        assert len(h["outer"]) == len(h["inner"]) == n and len(h["arrows"]) == n * K
        texts = [t.get_text() for t in fig.findobj(matplotlib.text.Text)]
        assert any("P contact" in t for t in texts)
        m_r = F[:, g.slices[0]][:, 3]
        ratio = np.abs(m_r) / (g.contacts[0].mu_n * np.abs(F[:, g.slices[0]][:, 2]))
        assert f"torsion |m_r| up to {ratio.max():.2f} of mu_n |f_z|" in texts
    finally:
        plt.close(fig)
    fig, h = plots.scene_figure(task, doc)
    try:
        assert len(h["arrows"]) == n * K and h["links"] == []     # no hand
        lo = np.array([fig.axes[0].get_xlim()[0], fig.axes[0].get_ylim()[0], fig.axes[0].get_zlim()[0]])
        hi = np.array([fig.axes[0].get_xlim()[1], fig.axes[0].get_ylim()[1], fig.axes[0].get_zlim()[1]])
        for a in h["arrows"]:                                       # every arrow inside the view
            for p in np.asarray(a._segments3d)[0]:
                assert np.all(p >= lo - 1e-9) and np.all(p <= hi + 1e-9)
    finally:
        plt.close(fig)


MIXED_TASK = """
task: mixed
object: {shape: box, size: [40, 40, 40], position: [0, 0, 0]}
contacts:
  - {model: SF, point: [-20, 0, 0], mu_t: 0.5, mu_n: 2.0, f_max: 20000}
  - {model: SF, point: [20, 0, 0], mu_t: 0.5, mu_n: 2.0, f_max: 20000}
  - {model: PF, point: [0, -20, 5], mu_t: 0.4, f_max: 15000}
  - {model: P, point: [0, 0, 20], f_max: 10000}
force_area:
  vertices: [[0, 0, -1000, 0, 0, 0], [100, 0, -1000, 0, 0, 0]]
"""
