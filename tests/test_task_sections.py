"""The typed Task: every section read once in io/, its fields the schema's keys, one reader per section."""
from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import PEG

from kdh_kb.errors import TaskError
from kdh_kb.io import schema
from kdh_kb.io.sections import (
    Fingertip,
    HookeJeevesSection,
    ObjectSection,
    OptimizerSection,
    PlannerSection,
    Tolerances,
    Units,
)
from kdh_kb.io.simulator import SimulatorSection
from kdh_kb.io.taskfile import load_task, load_task_text, with_contact_frames
from kdh_kb.math.rigid import rotation_between
from kdh_kb.motion.driven import FingerDrive
from kdh_kb.motion.sensors import Sensor, describe_sensor
from kdh_kb.peg.insertion import PegHole

PACKAGE = Path(__file__).resolve().parents[1] / "kdh_kb"
DERIVED = {"surfaces", "peg", "sweep"}      # what a section builds from its keys (not keys of the file)
PLACED = {"index", "finger", "joint_rate"}  # where an entry stands (its place, its key), or what a program gives


def _field_names(cls):
    return {f.name for f in dataclasses.fields(cls)} - DERIVED - (PLACED if cls in (Sensor, FingerDrive) else set())


@pytest.mark.parametrize("cls, section", [
    (Units, schema.TASK_SCHEMA["properties"]["units"]), (ObjectSection, schema.OBJECT),
    (PlannerSection, schema.PLANNER), (OptimizerSection, schema.OPTIMIZER),
    (HookeJeevesSection, schema.OPTIMIZER["properties"]["hj"]), (Tolerances, schema.TOLERANCES),
    (SimulatorSection, schema.SIMULATOR), (Fingertip, schema.FINGERTIP),
    (Sensor, {"properties": set(schema.SENSOR["properties"]) - {"finger"}}), (FingerDrive, schema.FINGER_DRIVE),
])
def test_every_key_of_a_section_is_a_field_and_every_field_a_key(cls, section):
    """A key added to the schema without a field would be dropped silently; a field without a key is dead."""
    assert _field_names(cls) == set(section["properties"])


def test_the_optimizer_section_is_read_once_into_the_keywords_of_optimize():
    text = PEG.read_text() + ("\noptimizer: {solver: parallel-hooke-jeeves, pyramid: circumscribed, lexicographic: "
                              "false, hj: {step: 50, starts: 4, seed: 3, start: [1, 2, 3], polish: true}}\n")
    opt = load_task_text(text).optimizer
    opts = opt.options()
    start = opts.pop("start")
    assert opts == {"solver": "parallel-hooke-jeeves", "pyramid": "circumscribed", "lexicographic": False,
                    "step": 50, "starts": 4, "seed": 3, "polish": True}
    assert isinstance(start, np.ndarray) and start.tolist() == [1.0, 2.0, 3.0]
    over = opt.options(solver="lp", seed=None, starts=8)          # None: not given on the command line
    assert over["solver"] == "lp" and over["seed"] == 3 and over["starts"] == 8
    assert load_task(PEG).optimizer.options() == {}


def test_simulate_and_optimize_take_the_same_optimizer_keywords(monkeypatch):
    """Both documents read the section through the one reader: the step solver gets what optimize gets."""
    from kdh_kb.documents import optimize as opt_doc
    from kdh_kb.documents import simulate as sim_doc

    text = PEG.read_text() + "\noptimizer: {pyramid: circumscribed, torque_limits: false, hj: {step: 20}}\n"
    task = load_task_text(text)
    seen = {}

    def capture(name):
        def fake(*args, **kwargs):
            seen[name] = kwargs
            raise RuntimeError("captured")
        return fake

    monkeypatch.setattr(opt_doc, "optimize", capture("optimize"))
    monkeypatch.setattr(sim_doc, "simulate", capture("simulate"))
    for run in (lambda: opt_doc.optimize_document(task), lambda: sim_doc.simulate_task(task)):
        with pytest.raises(RuntimeError, match="captured"):
            run()
    seen["optimize"].pop("units")
    assert seen["simulate"]["solver_options"] == seen["optimize"] == {"pyramid": "circumscribed",
                                                                      "torque_limits": False, "step": 20}
    assert seen["simulate"]["planner_settings"] is task.planner          # the typed section, handed down


def test_the_planner_section_gives_only_the_files_settings():
    p = load_task(PEG).planner
    assert p.settings() == {"eps0": 0.01, "omega0": 0, "grid": 41, "interval_when_unstable": True}
    assert p.eps0 == 0.01 and p.budget is None


def test_plan_grasp_takes_the_typed_planner_section_and_refuses_a_mapping():
    """The section is what the planner reads: a key it leaves out is the planner's default, and a plain
    mapping (whose misspelt key would be dropped silently) is refused."""
    from kdh_kb.knowledge.planner import plan_grasp, plan_task

    task = load_task(PEG)
    res = plan_grasp(task.grasp, task.force_area.vertices, task.planner)
    assert res.settings["grid"] == 41 and res.settings["budget"] == 400_000          # the file's; the default
    assert np.array_equal(res.lam, plan_task(task).lam)
    with pytest.raises(TypeError, match="PlannerSection"):
        plan_grasp(task.grasp, task.force_area.vertices, {"grid": 41})
    with pytest.raises(TypeError, match="grdi"):
        PlannerSection(grdi=41)


def test_the_simulator_section_makes_the_peg_model_of_its_keys():
    """The peg file's numbers (deg in the file) against a PegHole written out by hand."""
    task = load_task(PEG)
    sim = task.simulator
    expect = PegHole(r=12.5, R=12.6, chamfer_width=6.0, chamfer_angle=np.pi / 4, hole_depth=30.0, mu=0.2,
                     k_x=100.0, k_z=100.0, k_theta=3.0e5, z_tip=-60.0, z_c=0.0, z_pivot=-60.0)
    assert sim.peg == expect
    assert sim.chamfer.angle == pytest.approx(np.pi / 4) and sim.chamfer.depth == pytest.approx(6.0)
    assert sim.sweep.phi == pytest.approx(tuple(np.deg2rad(task.tolerances.phi_y)))
    assert sim.sweep.steps == pytest.approx((2.5, 3.0, np.deg2rad(3.5)))
    assert sim.sweep.depths[0] == -1 and sim.sweep.depths[-1] == pytest.approx(30.0)
    assert len(sim.sweep.depths) == 125


def test_moves_are_read_in_radians_with_their_sensors():
    task = load_task(PEG)
    data = task._data["motions"]
    for move, spec in zip(task.motions, data):
        ms = spec["motion_spec"]
        assert move.kind == spec["type"] and move.steps == ms.get("steps", 100)
        assert move.phi_ges == pytest.approx(np.deg2rad(ms.get("phi_ges", 0.0)))
        assert [s.index for s in move.sensors] == list(range(len(spec.get("sensor_spec", []))))
    assert len(task.rolling_contacts) == len(task.grasp.contacts)
    for rc, c, sec in zip(task.rolling_contacts, task.grasp.contacts, task.contacts):
        assert rc.surface is task.object.surfaces[sec.surface] and rc.finger.name == c.finger


GUARDED = """  - type: GUARDED_MOVE
    name: guarded
    motion_spec: {axis_direction: [0, 0, 1], s_ges: -5, duration: 1.0, steps: 10}
    sensor_spec:
      - {kind: joint_limit, within: 2}
      - {kind: force, above: 900, finger: 1}
      - {kind: target, position: [0, 0, -255]}
  - type: FREE_MOVE
    name: driven
    motion_spec: {duration: 1.0, steps: 10}
    finger_spec:
      "1": {joint_end: [10, 20, 30]}
      "2": {relative_rotation: [0, 90, 0]}
"""


def _peg_with_moves(text):
    """The peg task with its motions (the file's last section) replaced by ``text``."""
    body = PEG.read_text()
    return load_task_text(body[:body.index("\nmotions:")] + "\nmotions:\n" + text)


def test_sensors_and_drives_are_read_into_typed_entries_in_radians():
    """The file's degrees become radians once, in io; a finger named by a number is its name as text."""
    guarded, driven = _peg_with_moves(GUARDED).motions
    limit, force, target = guarded.sensors
    assert all(isinstance(s, Sensor) for s in guarded.sensors) and [s.index for s in guarded.sensors] == [0, 1, 2]
    assert limit == Sensor("joint_limit", index=0, within=pytest.approx(np.deg2rad(2.0)))
    assert force.finger == "1" and force.above == 900 and force.kind == "force"
    assert target.position == (0, 0, -255) and target.tol == 1e-3             # the documented default
    assert describe_sensor(limit) == "a joint within 2 deg of its limit"
    assert describe_sensor(target) == "object within 0.001 of [0, 0, -255]"
    assert driven.drive_of("1") == FingerDrive("1", joint_end=pytest.approx(tuple(np.deg2rad([10, 20, 30]))))
    assert driven.drive_of("2").relative_rotation == pytest.approx((0.0, np.pi / 2, 0.0))
    assert driven.drive_of("2").joint_end is None and driven.drive_of("3") is None
    assert guarded.drives == () and driven.sensors == ()


def test_a_sensor_of_a_finger_without_contact_is_refused_at_its_key():
    with pytest.raises(TaskError, match="no contact is made by finger 7") as err:
        _peg_with_moves(GUARDED.replace("finger: 1}", "finger: 7}"))
    assert err.value.key_path == "motions[0].sensor_spec[1].finger" and err.value.line is not None


def test_a_task_without_motions_has_no_moves_and_no_rolling_geometry():
    task = load_task(PEG.parent / "peg_slippery.yaml")
    assert task.motions == () and task.rolling_contacts == ()


def test_the_hole_key_the_schema_refuses_is_refused():
    text = PEG.read_text().replace("  hole_radius: 12.6", "  hole: {radius: 12.6}\n  hole_radius: 12.6")
    with pytest.raises(TaskError, match=r"unknown key\(s\) \['hole'\]"):
        load_task_text(text)


def test_a_missing_rule_file_is_refused_when_the_task_is_read(tmp_path):
    p = tmp_path / "t.yaml"
    p.write_text(PEG.read_text() + "\nrules: [nowhere.clp]\n")
    with pytest.raises(TaskError, match="rule file nowhere.clp not found") as exc:
        load_task(p)
    assert exc.value.key_path == "rules[0]" and exc.value.line == len(PEG.read_text().splitlines()) + 2


def test_contact_frames_rebuilt_as_the_papers():
    task = load_task(PEG)
    assert {c.frame for c in task.contacts} == {"gauss"}
    paper = with_contact_frames(task, "paper")
    assert {c.frame for c in paper.contacts} == {"paper"} and paper.object.contact_frames == "paper"
    for c in paper.grasp.contacts:
        assert np.allclose(c.A_oi_o, rotation_between([0.0, 0.0, 1.0], c.A_oi_o[:, 2]), atol=1e-12)
    assert task.object.contact_frames == "gauss"                  # the task itself is unchanged


def test_validate_imports_no_document_or_other_command_module():
    """validate reads the task (the planner's typed section included) and loads neither the documents nor
    the knowledge base (no CLIPS) nor another command."""
    code = ("import argparse, sys\nfrom kdh_kb.cli.grasp import run_validate\n"
            "rc = run_validate(argparse.Namespace(task='peg_in_hole'))\n"
            "print(rc, 'clips' in sys.modules, sorted(m for m in sys.modules if m.startswith(('kdh_kb.documents', "
            "'kdh_kb.knowledge.', 'kdh_kb.cli.'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "0 False ['kdh_kb.cli.grasp', 'kdh_kb.knowledge.planner_section']"


RAW_READS = re.compile(r"task\.(raw|hand_spec)\b|task\.(object|planner|optimizer|simulator|tolerances|units)"
                       r"(\[|\.get\(|\.items\(|\s*\|)")


def test_no_reader_outside_io_reads_a_raw_section():
    """Every reader outside io/ takes the typed sections (no ``task.raw``, no ``task.object[...]``)."""
    found = [f"{p.relative_to(PACKAGE)}:{i}: {line.strip()}"
             for p in PACKAGE.rglob("*.py") if "io" not in p.relative_to(PACKAGE).parts[:1]
             for i, line in enumerate(p.read_text().splitlines(), 1) if RAW_READS.search(line)]
    assert found == []


def test_the_read_moves_serve_any_number_of_runs():
    """A Task is read once and run many times: a run leaves its moves and rolling contacts as they were."""
    import json

    from kdh_kb.documents.contract import dumps
    from kdh_kb.documents.simulate import simulate_document
    from kdh_kb.resources import find_task

    task = load_task(find_task("peg_insert_closed"))
    task = dataclasses.replace(task, motions=(dataclasses.replace(task.motions[0], steps=40),))
    runs = [json.loads(dumps(simulate_document(task, forces=False))) for _ in range(2)]
    for doc in runs:
        for step in doc["steps"]:
            step.pop("time", None)
    assert runs[0]["steps"] == runs[1]["steps"] and runs[0]["events"] == runs[1]["events"]
    assert runs[0]["insertions"] == runs[1]["insertions"] and len(runs[0]["steps"]) > 1


def test_the_simulator_sections_parts_are_typed_in_the_files_numbers():
    sim = load_task(PEG).simulator
    assert (sim.stiffness.x, sim.stiffness.z, sim.stiffness.phi) == (100.0, 100.0, 3.0e5)
    assert (sim.depth.start, sim.depth.end, sim.depth.step) == (-1.0, 30.0, 0.25)
    assert sim.sampling == {"x": 2.5, "z": 3, "phi_y": 3.5} and sim.hole_position is None
