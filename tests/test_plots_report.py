"""The HTML report and ``kdh-plan plot``: one self-contained file, every picture in place"""
from __future__ import annotations

import base64
import io
import re
from html.parser import HTMLParser

import numpy as np
import pytest

pytest.importorskip("matplotlib")
from PIL import Image  # noqa: E402
from test_plots_helpers import plan_like_document, simulate_like_document  # noqa: E402

from kdh_kb.cli.main import main  # noqa: E402
from kdh_kb.documents import collect as cmd_plot  # noqa: E402
from kdh_kb.documents.grasp import grasp_document  # noqa: E402
from kdh_kb.errors import KdhError  # noqa: E402
from kdh_kb.io.taskfile import load_task  # noqa: E402
from kdh_kb.resources import find_task  # noqa: E402
from kdh_kb.viz import (
    plots,  # noqa: E402
    report,  # noqa: E402
)


class Tags(HTMLParser):
    """Collects every tag with its attributes (to count pictures and find any external reference)."""

    def __init__(self):
        super().__init__()
        self.tags = []
        self.text = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))

    def handle_data(self, data):
        self.text.append(data)


def parse(text):
    p = Tags()
    p.feed(text)
    return p


def embedded(p, mime):
    prefix = f"data:{mime};base64,"
    return [base64.b64decode(a["src"][len(prefix):]) for t, a in p.tags
            if t == "img" and a.get("src", "").startswith(prefix)]


@pytest.fixture(scope="module")
def task():
    return load_task(find_task("peg_in_hole"))


def test_report_embeds_every_picture_and_the_numbers(task, tmp_path):
    sections = []
    n_png = n_gif = 0
    for command, doc in [("grasp", grasp_document(task)), ("plan", plan_like_document(task)),
                         ("simulate", simulate_like_document(task, n_steps=4))]:
        pics = []
        paths = plots.plot_document(task, doc, tmp_path, command, collect=pics)
        n_png += sum(p.suffix == ".png" for p in paths)
        n_gif += sum(p.suffix == ".gif" for p in paths)
        sections.append({"command": command, "doc": doc, "pictures": pics})
    path = report.write_report(tmp_path / "r.html", task.name, sections, notes=["optimize: not available"])
    text = path.read_text()
    p = parse(text)
    pngs, gifs = embedded(p, "image/png"), embedded(p, "image/gif")
    assert len(pngs) == n_png == 6 and len(gifs) == n_gif == 1
    for data in pngs:
        img = Image.open(io.BytesIO(data))
        img.verify()                                     # a valid PNG, not just a header
        assert Image.open(io.BytesIO(data)).format == "PNG"
    assert Image.open(io.BytesIO(gifs[0])).n_frames == 4
    # self-contained: no reference outside the file
    for tag, attrs in p.tags:
        for k in ("src", "href"):
            assert attrs.get(k, "data:").split(":")[0] not in ("http", "https", "file"), (tag, attrs)
        assert tag not in ("script", "link")
    body = "".join(p.text)
    assert "5400" in body and "6300" in body and "5200" in body          # lambda of the plan document
    assert "1100" in body                                                # its stability interval
    assert "optimize: not available" in body
    assert not re.search(r"\bnan\b", body, re.IGNORECASE)


def test_report_numbers_never_read_nan_and_infinity_reads_as_such():
    assert report._fmt(float("nan")) == "&ndash;"
    assert report._fmt(None) == "&ndash;"
    assert report._fmt(float("inf")) == "&infin;"
    assert report._fmt(np.array([1.0, np.inf])) == "(1, &infin;)"


def test_report_tables_show_round_off_as_zero_but_keep_small_real_values():
    assert report._fmt(report._clean([5.7e-14, 1524.2, -1e-3])) == "(0, 1524, -0.001)"


def test_report_refuses_a_picture_it_cannot_embed(tmp_path):
    with pytest.raises(KdhError, match="PNG and GIF pictures only"):
        report.img_tag(b"<svg/>", "x")


def test_report_escapes_text(task):
    doc = grasp_document(task)
    doc["explanation"] = ["<script>alert(1)</script>"]
    text = report.render_report("t", [{"command": "plan", "doc": doc, "pictures": []}])
    assert "<script>" not in text and "&lt;script&gt;" in text


# ------------------------------------------------------------------------------------------------ command
def test_plot_command_draws_everything_available_and_writes_the_report(tmp_path, capsys):
    assert main(["plot", "peg_in_hole", "--out", str(tmp_path), "--report", "--only", "grasp"]) == 0
    out = capsys.readouterr().out.split()
    assert str(tmp_path / "peg_in_hole_grasp_cones.png") in out
    assert str(tmp_path / "peg_in_hole_grasp_scene.png") in out
    html_path = tmp_path / "peg_in_hole_report.html"
    assert str(html_path) in out
    pngs = embedded(parse(html_path.read_text()), "image/png")
    assert len(pngs) == 2


def test_plot_command_svg(tmp_path):
    assert main(["plot", "peg_in_hole", "--out", str(tmp_path), "--format", "svg", "--only", "grasp",
                 "--vertex", "3"]) == 0
    assert "<svg" in (tmp_path / "peg_in_hole_grasp_cones.svg").read_text()


def test_plot_command_bad_vertex_exits_2_with_the_range(tmp_path, capsys):
    assert main(["plot", "peg_in_hole", "--out", str(tmp_path), "--only", "grasp", "--vertex", "64"]) == 2
    assert "vertex 64 does not exist: the force area has vertices 0..63" in capsys.readouterr().err


def test_plot_command_bad_task_exits_2(tmp_path, capsys):
    assert main(["plot", str(tmp_path / "none.yaml"), "--out", str(tmp_path)]) == 2
    assert "cannot read the task file" in capsys.readouterr().err


def test_failing_commands_are_skipped_with_their_reason(task, monkeypatch):
    from kdh_kb.errors import InfeasibleError

    def failing(task):
        raise InfeasibleError("no motions in the task")

    monkeypatch.setattr(cmd_plot, "COMMANDS", [
        ("grasp", "kdh_kb.documents.grasp", "grasp_document"),
        ("plan", "kdh_kb.documents.plan", "plan_document"),
    ])
    monkeypatch.setattr(cmd_plot, "document_function", lambda m, f: failing if "grasp" not in m else grasp_document)
    docs, notes = cmd_plot.collect_documents(task)
    assert notes == ["plan: skipped, no motions in the task"]


def test_plot_command_lambda_draws_f_p_plus_N_lambda(task, tmp_path):
    lam = [5400.0, 6300.0, 5200.0]
    doc = cmd_plot.lambda_document(task, lam)
    F = task.grasp.contact_force(task.force_area.vertices, lam)
    assert np.allclose([np.concatenate(fk) for fk in doc["contact_forces"]], F)
    assert doc["equilibrium_residual"] < 1e-6 * np.abs(task.force_area.vertices).max()
    assert main(["plot", "peg_in_hole", "--out", str(tmp_path), "--only", "grasp", "--lambda", *map(str, lam)]) == 0
    assert (tmp_path / "peg_in_hole_lambda_cones.png").exists()


def test_plot_command_lambda_of_the_wrong_size_exits_2(tmp_path, capsys):
    assert main(["plot", "peg_in_hole", "--out", str(tmp_path), "--only", "grasp", "--lambda", "1", "2"]) == 2
    assert "--lambda needs ndim = 3 numbers for this grasp (triangle null basis), got 2" in capsys.readouterr().err
    assert not (tmp_path / "peg_in_hole_grasp_cones.png").exists()     # refused before drawing anything


def test_plot_command_frames_below_one_exits_2(tmp_path, capsys):
    assert main(["plot", "peg_in_hole", "--out", str(tmp_path), "--only", "grasp", "--frames", "0"]) == 2
    assert "--frames must be at least 1, got 0" in capsys.readouterr().err


def test_forces_documents_get_the_jamming_diagram_and_need_a_simulator(task, monkeypatch):
    import copy

    from kdh_kb.viz import jamming as plot_jamming
    drawn = []

    def fake_jamming_figure(doc):
        drawn.append(doc)
        return plots.require_matplotlib().figure()

    monkeypatch.setattr(plot_jamming, "jamming_figure", fake_jamming_figure)
    doc = dict(grasp_document(task), command="forces", jamming={"mu": 0.2, "points": []})
    figs = plots.figures_for_document(task, doc, "forces")
    assert [f[0] for f in figs] == ["forces_jamming"] and drawn == [doc]
    for f in figs:
        plots.require_matplotlib().close(f[2])
    t2 = copy.copy(task)
    t2.simulator = None
    docs, notes = cmd_plot.collect_documents(t2, only=["forces"])
    assert docs == [] and notes == ["forces: skipped, the task has no simulator section (no insertion to simulate)"]


def test_report_event_names_its_move_once():
    import kdh_kb as kb

    events = kb.simulate("peg_in_hole").document["events"]
    sensor = next(e for e in events if e.get("move") and str(e.get("message", "")).startswith(f"{e['move']}: "))
    words = report.event_words(sensor)
    assert words.count(sensor["move"]) == 1 and "sensor condition 1 (plane) met" in words
