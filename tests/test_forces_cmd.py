"""``kdh-plan forces``: the written task loads, its force area contains every simulated wrench, the rest
of the file is kept, the bundled simulated task is up to date, and every failure says where."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import contract_checker

from kdh_kb.cli.forces import write_task
from kdh_kb.cli.main import main
from kdh_kb.documents import forces as F
from kdh_kb.errors import KdhError, TaskError
from kdh_kb.io.taskfile import load_task
from kdh_kb.math.hull import extreme_rows

ROOT = Path(__file__).resolve().parents[1]
PEG = ROOT / "tasks" / "peg_in_hole.yaml"
PEG_SIM = ROOT / "tasks" / "peg_in_hole_simulated.yaml"


def coarse_copy(tmp_path, name="peg.yaml", **subs):
    """The peg task with a coarser sweep (3 x 2 x 3 runs, 0.5 mm depth steps), text edits in ``subs``."""
    text = PEG.read_text()
    text = text.replace("sampling: {x: 2.5, z: 3, phi_y: 3.5}", "sampling: {x: 5, z: 6, phi_y: 7}")
    text = text.replace("depth: {start: -1, end: 30, step: 0.25}", "depth: {start: -1, end: 30, step: 0.5}")
    for old, new in subs.items():
        assert old in text, old
        text = text.replace(old, new)
    p = tmp_path / name
    p.write_text(text)
    return p


def facets_contain(V, W, rtol=1e-9):
    """Rows of W inside conv(V): the facet inequalities of qhull's hull of V (not of W) in V's affine
    subspace, and W in that subspace."""
    from scipy.spatial import ConvexHull

    c, B = F.affine_basis(V)
    scale = np.abs(V).max()
    off = (W - c) - ((W - c) @ B.T) @ B
    eq = ConvexHull((V - c) @ B.T).equations
    Y = (W - c) @ B.T
    return (np.abs(off).max(axis=1) <= rtol * scale) & np.all(Y @ eq[:, :-1].T + eq[:, -1] <= rtol * scale, axis=1)


@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("forces")
    src = coarse_copy(tmp)
    doc, W = F.forces_document(load_task(src), "hull")
    return tmp, src, doc, W


def test_hull_output_loads_and_contains_every_simulated_wrench(coarse, capsys):
    tmp, src, doc, W = coarse
    out = tmp / "hull.yaml"
    assert main(["forces", str(src), "--out", str(out)]) == 0
    assert "force area:" in capsys.readouterr().out
    task = load_task(out)
    V = task.force_area.vertices
    assert task.force_area.source == "simulator-hull"
    assert V.shape[1] == 6 and 4 <= len(V) < len(W)
    assert np.all(facets_contain(V, W))
    rng = np.random.default_rng(0)
    assert np.all(F.in_hull(V, W[rng.choice(len(W), 60, replace=False)]))   # the LP agrees on a sample
    # a wrench clearly outside the simulated ranges is outside the hull (the test can fail)
    assert not F.in_hull(V, W.max(axis=0) * 1.5 + 1.0)[0]


def test_the_rest_of_the_file_is_kept(coarse):
    tmp, src, doc, W = coarse
    out = tmp / "kept.yaml"
    task = load_task(src)
    write_task(task, W, "hull", out)
    old, new = src.read_text().splitlines(), out.read_text().splitlines()
    start = old.index("force_area:")
    while old[start - 1].startswith("#"):
        start -= 1
    end = next(i for i in range(start, len(old)) if old[i].startswith("tolerances:")) - 2   # its comment
    assert new[:start] == old[:start]
    tail = old[end:]
    assert new[-len(tail):] == tail
    assert "# Tolerances of the peg location (paper, section 7): positions in mm, angles in deg." in new
    assert not any("expanded to the paper's 2^6 = 64 vertices" in ln for ln in new)   # the old block's comment
    assert load_task(out).simulator == task.simulator


def test_box_output_is_the_papers_64_vertices(coarse):
    tmp, src, doc, W = coarse
    out = tmp / "box.yaml"
    assert main(["forces", str(src), "--out", str(out), "--vertices", "box"]) == 0
    task = load_task(out)
    V = task.force_area.vertices
    assert V.shape == (64, 6)
    assert len(np.unique(V, axis=0)) == 8           # fx, fz, my vary; fy, mx, mz are zero
    lo, hi = W.min(axis=0), W.max(axis=0)
    tol = 1e-9 * np.abs(W).max()
    assert np.all(W >= V.min(axis=0) - tol) and np.all(W <= V.max(axis=0) + tol)
    assert np.allclose(V.min(axis=0), lo, atol=tol) and np.allclose(V.max(axis=0), hi, atol=tol)
    assert np.all(V[:, [1, 3, 5]] == 0)


def test_json_document_keeps_the_contract(coarse, tmp_path, capsys):
    tmp, src, doc, W = coarse
    assert main(["forces", str(src), "--json"]) == 0
    text = capsys.readouterr().out
    data = json.loads(text)
    assert data["command"] == "forces"
    assert len(data["force_area"]["vertices"]) == len(extreme_rows(W))
    assert "NaN" not in text and "Infinity" not in text
    assert contract_checker().check(data) == []


def test_plan_and_optimize_read_the_written_file(coarse):
    tmp, src, doc, W = coarse
    out = tmp / "for_plan.yaml"
    write_task(load_task(src), W, "box", out)
    assert main(["grasp", str(out), "--json"]) == 0
    for cmd in ("optimize", "plan"):
        assert main([cmd, str(out)]) in (0, 1)   # 1: ran, no answer; never a bad-input 2


def test_bundled_simulated_task_is_up_to_date():
    """tasks/peg_in_hole_simulated.yaml is what `kdh-plan forces peg_in_hole --vertices box` writes now."""
    doc, W = F.forces_document(load_task(PEG), "box")
    V = load_task(PEG_SIM).force_area.vertices
    assert np.allclose(V, doc["force_area"]["vertices"], rtol=1e-8, atol=1e-6)
    assert np.allclose(V.max(axis=0), W.max(axis=0), rtol=1e-8, atol=1e-6)
    text = PEG_SIM.read_text()
    assert "generated by `kdh-plan forces --vertices box`" in text


def test_jamming_picture(coarse, tmp_path):
    tmp, src, doc, W = coarse
    from kdh_kb.viz.jamming import plot_jamming

    paths = plot_jamming(doc, tmp_path / "pics")
    assert [p.name for p in paths] == ["jamming.png", "jamming.svg"]
    assert all(p.stat().st_size > 1000 for p in paths)
    assert paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_jamming_picture_without_matplotlib_says_how_to_install(coarse, monkeypatch):
    from kdh_kb.viz import jamming as plot_jamming

    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(KdhError, match=r'pip install "kdh_kb\[plot\]"'):
        plot_jamming.jamming_figure(coarse[2])


def test_jamming_picture_needs_a_forces_document():
    from kdh_kb.viz.jamming import jamming_figure

    with pytest.raises(KdhError, match="only a `kdh-plan forces` document"):
        jamming_figure({"command": "plan"})


# ------------------------------------------------------------------------------------------------
def test_unsupported_tolerance_names_its_key_and_line(tmp_path, capsys):
    p = coarse_copy(tmp_path, **{"  y: [0, 0]": "  y: [-1, 1]"})
    line = next(i + 1 for i, ln in enumerate(p.read_text().splitlines()) if ln.startswith("  y: [-1, 1]"))
    assert main(["forces", str(p)]) == 2
    err = capsys.readouterr().err
    assert f"{p}:{line}" in err and "tolerances.y" in err and "x, z and phi_y only" in err


def test_a_tip_that_misses_the_chamfer_is_reported(tmp_path, capsys):
    p = coarse_copy(tmp_path, **{"chamfer: {width: 6, angle: 45}": "chamfer: {width: 1, angle: 45}"})
    assert main(["forces", str(p)]) == 0
    err = capsys.readouterr().err
    assert "warning: in " in err and "landed on the hole's top face beyond the chamfer" in err
    assert "simulator.chamfer.width" in err


def test_no_warning_for_the_peg_task(coarse):
    assert coarse[2]["warnings"] == []


def test_plot_option_of_the_command(tmp_path, capsys):
    p = coarse_copy(tmp_path, **{"sampling: {x: 5, z: 6, phi_y: 7}": "sampling: {x: 10, z: 6, phi_y: 7}"})
    assert main(["forces", str(p), "--plot", str(tmp_path / "pics")]) == 0
    assert (tmp_path / "pics" / "jamming.png").stat().st_size > 1000
    assert (tmp_path / "pics" / "jamming.svg").read_text().lstrip().startswith("<?xml")


def test_a_box_object_needs_the_peg_geometry():
    from kdh_kb.io.sections import ObjectSection
    from kdh_kb.io.simulator import simulator_section
    from kdh_kb.io.taskfile import _Ctx

    peg = load_task(PEG)
    box = ObjectSection("box", (0.0, 0.0, -175.0), size=(25.0, 25.0, 120.0))
    sim = peg._data["simulator"]
    with pytest.raises(TaskError, match=r"needs a cylinder object \(got 'box'\) or both simulator.peg_radius"):
        simulator_section(sim, box, peg.tolerances, peg.units.per_angle, _Ctx(str(PEG), peg.lines))
    section = simulator_section(dict(sim, peg_radius=12.5, tip=-60), box, peg.tolerances, peg.units.per_angle,
                                _Ctx(str(PEG), peg.lines))
    assert (section.peg.r, section.peg.z_tip) == (12.5, -60)


def test_missing_simulator_section(tmp_path):
    text = PEG.read_text()
    start = text.index("# The force simulator of")
    end = text.index("planner:")
    p = tmp_path / "nosim.yaml"
    p.write_text(text[:start] + text[end:])
    with pytest.raises(TaskError, match="no 'simulator' section"):
        F.sweep_of(load_task(p))


def test_unknown_simulator_key_is_refused_with_the_allowed_keys(tmp_path):
    p = coarse_copy(tmp_path, **{"  mu: 0.2 ": "  mu_peg: 0.2 "})
    with pytest.raises(TaskError) as exc:
        load_task(p)
    msg = str(exc.value)
    assert "simulator" in msg and "mu_peg" in msg and "'hole_radius'" in msg


def test_bad_depth_range_and_bad_geometry_say_where(tmp_path):
    p = coarse_copy(tmp_path, **{"depth: {start: -1, end: 30, step: 0.5}": "depth: {start: 5, end: 1, step: 0.5}"})
    with pytest.raises(TaskError, match=r"simulator\.depth.*depth\.end \(1\) must exceed depth\.start \(5\)"):
        load_task(p)
    p = coarse_copy(tmp_path, "g.yaml", **{"hole_radius: 12.6 ": "hole_radius: 12.0 "})
    with pytest.raises(TaskError, match="at 'simulator'.*hole radius R must exceed the peg radius"):
        load_task(p)


def test_replace_top_level_block_keeps_everything_else():
    text = "# header\n\na: 1\n# about b\nb:\n  x: 1\n  y: [1,\n     2]\n\n# about c\nc: 3\n"
    new = F.replace_top_level_block(text, "b", "# new b\nb: 2\n")
    assert new == "# header\n\na: 1\n# new b\nb: 2\n\n# about c\nc: 3\n"
    with pytest.raises(KdhError, match="no top-level 'd:'"):
        F.replace_top_level_block(text, "d", "d: 1\n")


def test_extreme_rows_are_the_extreme_points_and_hold_the_whole_cloud(coarse):
    """One extreme-point method: every wrench of the cloud lies in the hull of the vertices, and no vertex lies
    in the hull of the others."""
    from kdh_kb.math.hull import l1_distance_to_hull, unique_rows

    W = unique_rows(coarse[3])
    H = extreme_rows(W)
    assert np.all(F.in_hull(H, W, tol=1e-9))
    scale = np.abs(H).max(axis=0)
    scale[scale == 0] = 1.0
    for k in range(len(H)):
        assert l1_distance_to_hull(np.delete(H, k, axis=0) / scale, H[k] / scale) > 1e-9


def test_hull_of_flat_and_degenerate_clouds():
    """Hull vertices in the cloud's own affine subspace: a square in 6-D, a segment, a point."""
    sq = np.array([[0, 0, 0, 0, 0, 0], [1, 0, 0, 0, 0, 0], [0, 0, 1, 0, 0, 0], [1, 0, 1, 0, 0, 0],
                   [0.5, 0, 0.5, 0, 0, 0]], float)
    assert len(extreme_rows(sq)) == 4
    seg = np.outer(np.linspace(0, 1, 5), [1, 0, 2, 0, -3, 0])
    assert np.allclose(sorted(extreme_rows(seg)[:, 0]), [0, 1])
    assert len(extreme_rows(np.zeros((3, 6)))) == 1
