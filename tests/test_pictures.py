"""Pictures that read at a glance: 150 dpi, Fig. 8 as a grid with the searches marked, one colour per
meaning (green inside the cone, red outside) in Fig. 8 and Fig. 9 alike, a view that keeps the fingers
apart, a force scale, explained legends, the interactive scene in one self-contained file."""
from __future__ import annotations

import re

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib", reason="pictures need the plot extra")
matplotlib.use("Agg", force=True)

import matplotlib.colors as mcolors  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402

import kdh_kb as kb  # noqa: E402
from kdh_kb.documents.collect import lambda_document  # noqa: E402
from kdh_kb.models.contact import in_cone  # noqa: E402
from kdh_kb.viz import plots  # noqa: E402
from kdh_kb.viz.common import INSIDE, OUTSIDE  # noqa: E402
from kdh_kb.viz.cones import search_verdict, tip_clusters  # noqa: E402


@pytest.fixture(scope="module")
def peg():
    return kb.load_task("peg_in_hole")


@pytest.fixture(scope="module")
def plan(peg):
    return kb.plan(peg).document


@pytest.fixture(scope="module")
def paper_lambda(peg):
    return lambda_document(peg, [5400.0, 6300.0, 5200.0])   # pushes contacts 2 and 3 past f_max


def test_saved_pictures_are_150_dpi_or_more(peg, plan, tmp_path):
    from PIL import Image

    for p in plots.plot_document(peg, plan, tmp_path, "plan"):
        if p.suffix == ".png":
            with Image.open(p) as im:
                assert min(im.info["dpi"]) >= 149.9 and min(im.size) >= 800, (p.name, im.size)


def test_fig8_is_a_grid_one_row_per_search_and_marks_which_search_the_plan_took(peg, plan):
    panels = plots.search_panels(plan)
    fig, h = plots.friction_cone_figure(plan["contacts"], panels, units=peg.units.as_dict(), doc=plan)
    try:
        n = len(plan["contacts"])
        rows = [{round(ax.get_position().y0, 3) for ax in h["axes"][p * n:(p + 1) * n]} for p in range(len(panels))]
        assert all(len(r) == 1 for r in rows) and len({next(iter(r)) for r in rows}) == len(panels)
        assert h["verdicts"][0].startswith("accepted")             # the plan's lambda is the most stable force
        assert h["verdicts"][1].startswith(("rejected", "not taken"))
        texts = " ".join(t.get_text() for t in fig.findobj(matplotlib.text.Text))
        assert "f_x [mN]" in texts and "[mN]" in texts and "inside its cone" in texts and "outside its cone" in texts
    finally:
        plt.close(fig)


def test_a_search_says_itself_whether_it_was_accepted():
    doc = {"lambda": [1.0, 2.0]}
    assert search_verdict({"name": "s", "lambda": [1.0, 2.0]}, doc).startswith("accepted")
    assert search_verdict({"name": "s", "lambda": [1.0, 2.5]}, doc).startswith("not taken")
    given = {"name": "s", "lambda": [1.0, 2.0], "accepted": False, "rule": "Rule 5", "psi": 87.5, "threshold": 810.0}
    assert search_verdict(given, doc) == "rejected by Rule 5 (Psi 87.5, threshold 810)"   # its keys decide
    assert search_verdict(dict(given, accepted=True, optimum=True), doc) == "accepted: the plan's answer f_h,opt"
    assert search_verdict(doc, doc) is None


def test_tip_clusters_count_every_vertex_once():
    f_t = np.array([[0.0, 0.0], [0.01, 0.0], [5.0, 5.0], [5.0, 5.02], [9.0, 0.0]])
    clusters = tip_clusters(f_t, 0.1)
    assert sorted(c for _, c in clusters) == [1, 2, 2] and sum(c for _, c in clusters) == len(f_t)


def _colour(artist):
    return mcolors.to_hex(np.ravel(artist.get_edgecolor() if hasattr(artist, "_segments3d") else
                                   artist.get_facecolor())[:3])


def test_green_means_inside_the_cone_and_red_outside_in_fig8_and_fig9(peg, paper_lambda):
    contacts = paper_lambda["contacts"]
    F = plots.per_contact(paper_lambda["contact_forces"], contacts)
    ok = np.concatenate([in_cone(c["model"], Fi, c["mu_t"], c["mu_n"], c["f_max"], tol=1e-9)
                         for c, Fi in zip(contacts, F)])
    assert ok.any() and not ok.all()                          # both kinds drawn
    want = [mcolors.to_hex(INSIDE if o else OUTSIDE) for o in ok]
    fig8, h8 = plots.friction_cone_figure(contacts, [("lambda", paper_lambda["contact_forces"])],
                                          units=peg.units.as_dict())
    fig9, h9 = plots.scene_figure(peg, paper_lambda)
    try:
        assert [mcolors.to_hex(a.get_facecolor()[:3]) for a in h8["arrows"]] == want
        assert [mcolors.to_hex(np.ravel(a.get_color())[:3]) for a in h9["arrows"]] == want
    finally:
        plt.close(fig8)
        plt.close(fig9)


def test_fig9_has_a_force_scale_and_a_view_that_keeps_the_fingers_apart(peg, plan):
    fig, h = plots.scene_figure(peg, plan)
    try:
        texts = [t.get_text() for t in fig.findobj(matplotlib.text.Text)]
        scale = next(t for t in texts if t.startswith("scale: ")).strip()
        assert re.fullmatch(r"scale: [125]0* mN", scale) and h["scale_force"] > 0
        assert len(fig.findobj(lambda a: a.get_gid() == "force-scale")) == 1
    finally:
        plt.close(fig)

    def spread(az, el=22.0):        # the smallest distance between two fingertips on the picture
        a, e = np.deg2rad(az), np.deg2rad(el)
        right = np.array([-np.sin(a), np.cos(a), 0.0])
        up = np.array([-np.cos(a) * np.sin(e), -np.sin(a) * np.sin(e), np.cos(e)])
        tips = [f.tip_center_hand(peg.grasp.joint_angles[f.name]) for f in peg.grasp.hand.fingers]
        uv = [np.array([t @ right, t @ up]) for t in tips]
        return min(np.linalg.norm(uv[i] - uv[j]) for i in range(3) for j in range(i + 1, 3))

    assert spread(plots.separating_azimuth(peg)) >= spread(-60.0)
    assert spread(plots.separating_azimuth(peg)) > 20.0        # mm on the picture plane: apart


def _screen_box(ax, text, renderer):
    """Where a 3-D axis's text lands on the canvas, with half a line's height around it: its size, centred on its
    projected anchor (a Text3D keeps its data coordinates between draws, so its own window extent does not say
    where it was drawn)."""
    from matplotlib.transforms import Bbox
    from mpl_toolkits.mplot3d import proj3d

    x, y, _ = proj3d.proj_transform(*text.get_position_3d(), ax.get_proj())
    cx, cy = ax.transData.transform((x, y))
    size = text.get_window_extent(renderer)
    pad = size.height / 2          # two names closer than a line's height read as one
    return Bbox.from_bounds(cx - size.width / 2 - pad, cy - size.height / 2 - pad, size.width + 2 * pad,
                            size.height + 2 * pad)


def test_fig9_finger_names_stay_clear_of_each_other_and_of_the_scale(peg, plan):
    fig, _ = plots.scene_figure(peg, plan)
    try:
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        for ax in fig.axes:
            names = [t for t in ax.texts if t.get_text().startswith("finger ")]
            others = [_screen_box(ax, t, renderer) for t in ax.texts if t not in names]
            boxes = [_screen_box(ax, t, renderer) for t in names]
            assert len(boxes) == 3 and others        # the force scale's label is the other text
            assert not any(boxes[i].overlaps(boxes[j]) for i in range(3) for j in range(i + 1, 3))
            assert not any(b.overlaps(o) for b in boxes for o in others)
    finally:
        plt.close(fig)


def test_motion_legends_say_finger_joint_and_lambdas_edge():
    doc = kb.simulate("peg_in_hole", forces=True).document
    fig, h = plots.motion_figure(doc)
    try:
        assert h["q"][0].get_label() == "finger 1, joint 1"
        assert h["lam"][1].get_label() == "lambda_2: squeeze along edge 2-3"
        texts = " ".join(t.get_text() for t in fig.findobj(matplotlib.text.Text))
        assert "joint torque limit 1.5e+06 mN*mm" in texts and "insert-guarded" in texts and "t [s]" in texts
    finally:
        plt.close(fig)


def test_the_interactive_scene_is_one_self_contained_html_file(peg, plan, tmp_path):
    pytest.importorskip("plotly", reason="the interactive scene needs plotly (plot extra)")
    from kdh_kb.viz.scene3d import scene_html

    text = scene_html(peg, plan, tmp_path / "scene.html").read_text()
    assert "Plotly.newPlot" in text and len(text) > 1_000_000              # plotly.js is inside
    assert not re.search(r"<script[^>]+src=", text)                        # nothing fetched
    assert "finger 1" in text and "c2: forces inside the cone" in text
