"""Each planner reading changes what docs/planner.md says it changes, on two fingers squeezing a sphere
where the answers are known in closed form (one squeeze parameter; contacts at +-R on x, load fz = w).

Per contact the normal force is n and the tangential force w/2, so at vertex w
Psi = min((mu n - w/2)/s, f_max - n, n) with s = sqrt(1 + mu^2).
"""
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import PEG, TWO_FINGERS

from kdh_kb.cli.readings import table_lines
from kdh_kb.documents.contract import dumps
from kdh_kb.documents.readings import readings_document
from kdh_kb.errors import KdhError
from kdh_kb.io.taskfile import load_task_text
from kdh_kb.knowledge.planner import plan_grasp, plan_task
from kdh_kb.knowledge.planner_section import PlannerSection
from kdh_kb.math.centroid import hull_centroid

MU, F_MAX, W = 0.5, 1000.0, 400.0
S = np.sqrt(1 + MU**2)
GRID_TOL = 1.5      # mN: a grid of 2001 squeezes over ~1414 mN, and the interval search's eps0


def sphere_task(vertices, **planner):
    rows = "\n".join(f"    - [0, 0, {w}, 0, 0, 0]" for w in vertices)
    extra = "".join(f", {k}: {v}" for k, v in planner.items())
    return load_task_text(f"""
task: squeeze
units: {{length: mm, force: mN, moment: mN*mm, angle: deg}}
object: {{shape: sphere, radius: 20, position: [0, 0, 0]}}
contacts:
  - {{model: PF, point: [20, 0, 0], mu_t: {MU}, f_max: {F_MAX}}}
  - {{model: PF, point: [-20, 0, 0], mu_t: {MU}, f_max: {F_MAX}}}
force_area:
  vertices:
{rows}
planner: {{grid: 2001, eps0: 0.01{extra}}}
""")


def normal(task, lam):
    """The squeeze n of f_h = N lambda (the same at both contacts)."""
    f_h = task.grasp.N @ np.atleast_1d(lam)
    n = -f_h[[2, 5]]
    assert n[0] == pytest.approx(n[1], abs=1e-9)
    return float(n[0])


def most_stable_normal(w):
    """argmax_n min((mu n - w/2)/s, f_max - n): where the side and the bottom margins meet."""
    return (F_MAX + w / (2 * S)) / (1 + MU / S)


def psi_at(n, w):
    return min((MU * n - w / 2) / S, F_MAX - n, n)


def test_hull_centroid_closed_forms():
    square = [[0, 0], [2, 0], [0, 2], [2, 2], [0.5, 0.5], [0.5, 0.5]]
    np.testing.assert_allclose(hull_centroid(square), [1, 1], atol=1e-12)   # the mean is (0.83, 0.83)
    tet = np.array([[0, 0, 0], [3, 0, 0], [0, 3, 0], [0, 0, 3], [3, 0, 0]], float)
    np.testing.assert_allclose(hull_centroid(tet), [0.75, 0.75, 0.75], atol=1e-12)
    np.testing.assert_allclose(hull_centroid([[1, 1, 0], [3, 1, 0], [2, 1, 0]]), [2, 1, 0], atol=1e-12)
    flat = [[0, 0, 5], [4, 0, 5], [0, 4, 5], [1, 1, 5]]                      # a triangle in a plane of R^3
    np.testing.assert_allclose(hull_centroid(flat), [4 / 3, 4 / 3, 5], atol=1e-12)


@pytest.mark.parametrize("how,expected", [
    ("mean", (2 * most_stable_normal(0) + most_stable_normal(W)) / 3),        # vertex 0 counts twice
    ("hull-centroid", (most_stable_normal(0) + most_stable_normal(W)) / 2),   # a hull is a set
])
def test_range_force_mean_or_hull_centroid(how, expected):
    task = sphere_task([0, 0, W], range_force=how)
    res = plan_task(task)
    first = res.extra["searches"][0]
    assert first["rule"] == "rule-4-most-stable-grasp-force"
    assert normal(task, first["lambda"]) == pytest.approx(expected, abs=GRID_TOL)


@pytest.mark.parametrize("how", ["min-over-vertices", "grasp-force-alone"])
def test_psi_max_readings(how):
    task = sphere_task([0, W], psi_max=how)
    res = plan_task(task)
    n_bar = (most_stable_normal(0) + most_stable_normal(W)) / 2
    expected = (min(psi_at(n_bar, 0), psi_at(n_bar, W)) if how == "min-over-vertices"
                else min(MU * n_bar / S, F_MAX - n_bar))                     # f_h alone: no tangential load
    assert res.stability_interval[1] == pytest.approx(expected, abs=GRID_TOL)


def test_printed_security_test_never_accepts_the_mean():
    # each per-vertex answer is the least squeeze with Psi_k > psi0; the mean of them keeps
    # Psi_W = psi0 - W / (4 s) < psi0 at the loaded vertex, whatever psi0
    task = sphere_task([0, W], security_success="printed")
    res = plan_task(task)
    log = res.extra["searches"]
    assert res.success and res.bisection_steps > 5
    assert not any(s["accepted"] for s in log if s["kind"] == "security")
    for s in log[1:]:
        assert s["psi"] == pytest.approx(max(s["threshold"] - W / (4 * S), 0.0), abs=GRID_TOL)
    assert res.extra["optimum_id"] == res.extra["most_stable_id"]


def test_positive_security_test_ends_on_the_edge_of_slipping():
    # Psi_W(mean) = psi0 - W / (4 s) > 0 from psi0* = W / (4 s) on: the bisection closes on psi0*, where
    # the mean squeeze is n = W / (2 mu), the least that holds the loaded vertex
    task = sphere_task([0, W], security_success="positive")
    res = plan_task(task)
    assert res.success and res.extra["optimum_id"] != res.extra["most_stable_id"]
    lo, hi = res.final_interval
    assert lo - GRID_TOL <= W / (4 * S) <= hi + GRID_TOL
    assert normal(task, res.lam) == pytest.approx(W / (2 * MU), abs=2 * GRID_TOL)
    assert 0 < res.psi < 2 * GRID_TOL


def test_unknown_reading_is_refused():
    task = sphere_task([0, W])
    with pytest.raises(KdhError, match="planner.psi_max must be one of"):
        plan_grasp(task.grasp, task.force_area.vertices, PlannerSection(psi_max="largest"))


def test_the_readings_tables_in_the_docs_are_the_commands_output():
    doc = json.loads(dumps(readings_document(load_task_text(PEG.read_text()))))
    lines = table_lines(doc, "mN")
    root = Path(__file__).resolve().parents[1]
    planner_md = (root / "docs" / "planner.md").read_text()
    assert "\n".join(lines) in planner_md                       # the whole table
    readme = (root / "README.md").read_text()
    block = readme.split("kdh-plan readings peg_in_hole` plans once per combination")[1].split("```")[1]
    shown = [line for line in block.splitlines() if line.strip()]
    assert len(shown) == 8 and all(line in lines for line in shown)
    assert doc["rows"][0]["readings"]["psi_max"] == "min-over-vertices"
    np.testing.assert_allclose(doc["rows"][0]["lambda"], [4606.088913, 4798.009285, 4761.648219], rtol=1e-9)


def test_readings_add_the_fails_switch_only_where_the_most_stable_force_fails():
    # a 900 mN push along the squeeze axis: the mean of the two most stable squeezes breaks a cone at one
    # vertex (docs/planner.md), so the most stable force fails and "fails" is read both ways there
    held = readings_document(sphere_task([0, W]))
    assert all(r["readings"]["interval_when_unstable"] == "either" for r in held["rows"])
    assert len(held["rows"]) == 16
    task = load_task_text(TWO_FINGERS)
    doc = readings_document(task)
    both = [r for r in doc["rows"] if r["readings"]["interval_when_unstable"] != "either"]
    assert both and len(doc["rows"]) == 16 + len(both) // 2
    for r in both:
        if r["readings"]["interval_when_unstable"] is False:
            assert not r["success"] and r["failed_rule"] == "rule-4-most-stable-grasp-force"
        else:
            assert r["bisection_steps"] > 0


