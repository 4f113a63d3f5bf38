"""Every step of ``simulate --json`` and every state of ``forces --json`` rechecked from the document alone."""
from __future__ import annotations

import json

import numpy as np
import pytest

from kdh_kb.documents.contract import dumps
from kdh_kb.documents.forces import forces_document
from kdh_kb.documents.simulate import simulate_document
from kdh_kb.io.taskfile import load_task, load_task_text
from kdh_kb.resources import find_task


def _skew(r):
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


def grip_columns(model, r, A):
    """The contact's columns of G from its reported frame alone: force along the frame's axes at r, plus the
    torsion about the normal for SF; P transmits only the normal force."""
    F = A if model != "P" else A[:, 2:3]
    cols = np.vstack([F, _skew(r) @ F])
    if model == "SF":
        cols = np.hstack([cols, np.concatenate([np.zeros(3), A[:, 2]])[:, None]])
    return cols


def recheck_steps(doc):
    """(number of steps checked, worst relative equilibrium residual, worst cone excess) from the JSON only."""
    contacts = doc["contacts"]
    worst_eq, worst_cone, n = 0.0, -np.inf, 0
    for s in doc["steps"]:
        if s["contact_forces"] is None or not s["forces_ok"]:
            continue
        n += 1
        w = np.asarray(s["external_wrench"], float)
        total = np.zeros(6)
        scale = max(1.0, np.abs(w).max())
        for c, fr, f in zip(contacts, s["contact_frames"], s["contact_forces"]):
            A, r, f = np.asarray(fr["rotation"], float), np.asarray(fr["position"], float), np.asarray(f, float)
            assert np.abs(A.T @ A - np.eye(3)).max() < 1e-9 and np.linalg.det(A) > 0
            total += grip_columns(c["model"], r, A) @ f
            fz = f[-1] if c["model"] == "P" else f[2]
            scale = max(scale, abs(fz))
            excess = [fz]                                         # pushing: f_z <= 0
            if c["model"] != "P":
                excess.append(np.hypot(f[0], f[1]) - c["mu_t"] * -fz)   # inside the friction cone
            if c["model"] == "SF":
                excess.append(abs(f[3]) - c["mu_n"] * -fz)
            if c["f_max"] is not None:
                excess.append(abs(fz) - c["f_max"])
            worst_cone = max(worst_cone, max(excess) / scale)
        worst_eq = max(worst_eq, float(np.abs(total + w).max()) / scale)
    return n, worst_eq, worst_cone


@pytest.fixture(scope="module")
def closed_doc():
    """The closed-loop insertion's simulate document, as a reader gets it (through JSON)."""
    return json.loads(dumps(simulate_document(load_task(find_task("peg_insert_closed")))))


def test_every_step_of_the_closed_loop_document_rechecks(closed_doc):
    n, eq, cone = recheck_steps(closed_doc)
    assert n >= 10 and eq < 1e-9 and cone < 1e-6


def test_every_step_of_a_mixed_contacts_document_rechecks(tmp_path):
    """SF and PF columns: the peg with an SF contact (a task without motions) given the peg's moves, shortened."""
    task_path = find_task("peg_mixed_contacts")
    assert not load_task(task_path).motions
    moves = find_task("peg_in_hole").read_text().split("\nmotions:", 1)[1]
    for many, few in (("steps: 850", "steps: 85"), ("steps: 200", "steps: 20"), ("steps: 100", "steps: 10")):
        moves = moves.replace(many, few)
    p = tmp_path / "t.yaml"
    p.write_text(task_path.read_text() + "\nmotions:" + moves)
    doc = json.loads(dumps(simulate_document(load_task(p))))
    n, eq, cone = recheck_steps(doc)
    assert n >= 10 and eq < 1e-9 and cone < 1e-6
    assert any(c["model"] == "SF" for c in doc["contacts"])


def test_the_recheck_catches_a_wrong_frame(closed_doc):
    """The check is not vacuous: one frame tilted by 0.01 rad breaks the equilibrium."""
    doc = dict(closed_doc)
    s = json.loads(json.dumps(next(s for s in doc["steps"] if s["contact_forces"] is not None)))
    A = np.asarray(s["contact_frames"][0]["rotation"])
    c, si = np.cos(0.01), np.sin(0.01)
    s["contact_frames"][0]["rotation"] = (A @ np.array([[1.0, 0, 0], [0, c, -si], [0, si, c]])).tolist()
    doc["steps"] = [s]
    assert recheck_steps(doc)[1] > 1e-6


def test_the_forces_document_carries_the_cloud_and_every_states_contacts():
    text = find_task("peg_in_hole").read_text()
    text = text.replace("sampling: {x: 2.5, z: 3, phi_y: 3.5}", "sampling: {x: 5, z: 3, phi_y: 7}")
    text = text.replace("depth: {start: -1, end: 30, step: 0.25}", "depth: {start: -1, end: 30, step: 1.0}")
    task = load_task_text(text)
    assert task.simulator.sweep.steps[0] == 5 and task.simulator.sweep.depths[1] - task.simulator.sweep.depths[0] == 1
    doc, _ = forces_document(task)
    doc = json.loads(dumps(doc))
    cloud = np.asarray(doc["simulated"]["wrenches"], float)
    assert cloud.shape == (doc["simulated"]["states"], 6)
    states = [st for run in doc["simulated"]["per_run"] for st in run["states"]]
    assert len(states) == len(cloud)
    kinds = set()
    for st, w in zip(states, cloud):
        assert np.array_equal(np.asarray(st["wrench"]), w)
        # the wrench from the contacts alone: forces summed, moment about the CoM, turned into the peg frame
        com = np.asarray(st["com"])[[0, 2]]
        F, m = np.zeros(2), 0.0
        for c in st["contacts"]:
            p, f = np.asarray(c["point"])[[0, 2]], np.asarray(c["force"])[[0, 2]]
            F += f
            m += (p[1] - com[1]) * f[0] - (p[0] - com[0]) * f[1]
            kinds.add(c["kind"])
            assert abs(np.linalg.norm(c["normal"]) - 1) < 1e-12
            assert np.asarray(c["normal"]) @ np.asarray(c["force"]) >= -1e-9   # the hole pushes
        th = st["theta"]
        f_o = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]]) @ F
        scale = max(1.0, np.abs(w).max())
        assert np.abs(np.array([f_o[0], 0, f_o[1], 0, m, 0]) - w).max() <= 1e-9 * scale
    assert {"corner-chamfer", "corner-wall", "edge-side"} <= kinds
