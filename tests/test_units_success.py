"""Units that are true (JSON and CSV angles against the text output), a success key in every document that
batch counts, and the force simulator's verdict on a balance it cannot find."""
import csv
import io
import json
import re
from contextlib import redirect_stdout

import numpy as np
from conftest import PEG, TASKS

from kdh_kb import batch
from kdh_kb.cli.main import main


def run_cli(argv):
    buf = io.StringIO()
    with redirect_stdout(buf):
        code = main(argv)
    return code, buf.getvalue()


def test_grasp_json_angles_are_in_the_unit_the_document_names():
    code, text = run_cli(["grasp", str(PEG)])
    _, js = run_cli(["grasp", str(PEG), "--json"])
    doc = json.loads(js)
    assert code == 0 and doc["success"] is True and doc["reason"]
    assert doc["units"]["angle"] == "rad" and doc["task_units"]["angle"] == "deg"
    q_text = [json.loads(m) for m in re.findall(r"q = (\[[^\]]*\]) deg", text)]
    q_json = [np.rad2deg(c["joint_angles"]) for c in doc["contacts"]]
    assert len(q_text) == 3 and all(np.allclose(a, b, atol=0.006) for a, b in zip(q_text, q_json))


def test_simulate_json_and_csv_angles_agree_with_the_grasp_text(tmp_path):
    _, text = run_cli(["grasp", str(PEG)])
    q_text = [json.loads(m) for m in re.findall(r"q = (\[[^\]]*\]) deg", text)]
    code, js = run_cli(["simulate", str(PEG), "--json", "--csv", str(tmp_path), "--forces", "off"])
    doc = json.loads(js)
    assert code == 0 and doc["units"]["angle"] == "rad" and doc["success"] is True
    first = doc["steps"][0]["joint_angles"]
    q0 = [first[c["finger"]] if isinstance(first, dict) else first[i] for i, c in enumerate(doc["contacts"])]
    assert all(np.allclose(np.rad2deg(a), b, atol=0.006) for a, b in zip(q0, q_text))
    with open(tmp_path / "steps.csv") as fh:
        rows = list(csv.reader(fh))
    head = rows[0]
    assert all(re.search(r"\[[^\]]+\]$", h) for h in head if h not in ("step", "move")), head
    col = head.index("q1_1 [rad]")
    assert float(rows[1][col]) == np.float64(q0[0][0])


def test_batch_counts_failing_simulations_as_failures(tmp_path):
    """mu_t 0.15 breaks the cones during the insertion (simulate exits 1); the batch must not call it a success."""
    spec = tmp_path / "sim.yaml"
    spec.write_text(f"""sweep: sim
base: {PEG}
kind: simulate
parameters:
  - key: contacts[*].mu_t
    values: [0.15, 0.3]
""")
    out = tmp_path / "r.jsonl"
    _, text = run_cli(["batch", str(spec), "--out", str(out), "--jobs", "1", "--no-progress"])
    recs = {r["params"]["contacts[*].mu_t"]: r for r in batch.read_records(out)}
    assert recs[0.15]["status"] == "ok" and recs[0.15]["result"]["success"] is False
    assert not batch.record_success(recs[0.15]) and batch.record_success(recs[0.3])
    assert "every job succeeds: 0.3" in text
    assert not batch.record_success({"status": "ok", "result": {"task": "no success key"}})


def test_every_document_carries_success_and_reason(tmp_path):
    for argv in (["grasp", str(PEG), "--json"], ["optimize", str(PEG), "--json"],
                 ["optimize", str(TASKS / "peg_slippery.yaml"), "--json"], ["plan", str(PEG), "--json"]):
        code, js = run_cli(argv)
        doc = json.loads(js)
        assert isinstance(doc["success"], bool) and isinstance(doc["reason"], str) and doc["reason"], argv
        assert code == (0 if doc["success"] else 1), argv
    code, js = run_cli(["compare", str(PEG), "--json"])
    assert all(isinstance(r["success"], bool) and r["reason"] for r in json.loads(js)["rows"])


def test_force_simulator_gives_a_verdict_never_bad_input(tmp_path):
    """mu 0.3, stiffness x 300, compliance centre -50, stop force 2000, x tolerance [3, 3]: exit 1 or 0, not 2."""
    text = (TASKS / "peg_in_hole_simulated.yaml").read_text()
    for old, new in (("mu: 0.2 ", "mu: 0.3 "), ("stiffness: {x: 100,", "stiffness: {x: 300,"),
                     ("compliance_centre: 0 ", "compliance_centre: -50 "), ("stop_force: 500 ", "stop_force: 2000 "),
                     ("  x: [-5, 5]\n", "  x: [3, 3]\n"), ("  z: [-3, 3]\n", "  z: [0, 0]\n"),
                     ("  phi_y: [-7, 7]\n", "  phi_y: [0, 0]\n")):
        assert old in text, old
        text = text.replace(old, new)
    p = tmp_path / "peg_jam.yaml"
    p.write_text(text)
    code, out = run_cli(["forces", str(p)])
    assert code in (0, 1)
    if code == 1:
        assert "VERDICT" in out and "commanded depth" in out and "combinations" in out
    code, js = run_cli(["forces", str(p), "--json"])
    doc = json.loads(js)
    assert doc["success"] is (code == 0) and doc["reason"]


def test_a_success_holding_a_nan_is_written_as_a_failure_naming_where(capsys, monkeypatch):
    """A NaN computed anywhere in a document (a margin, a position) never reaches the user as a success."""
    import kdh_kb.documents.grasp as grasp_doc
    from kdh_kb.cli.main import main
    from kdh_kb.documents.contract import dumps, nan_paths

    doc = {"success": True, "reason": "fine", "steps": [{"margins": [1.0, float("nan")]}], "f_max": float("inf")}
    out = json.loads(dumps(doc))
    assert out["success"] is False and out["nan_at"] == ["steps[0].margins[1]"] and "NaN" in out["reason"]
    assert nan_paths({"f_max": float("inf")}) == []                  # an absent limit is no NaN
    real = grasp_doc.grasp_document

    def with_nan(task):
        d = real(task)
        d["manipulation_torques"] = np.array(d["manipulation_torques"], float)
        d["manipulation_torques"][0, 0] = np.nan
        return d

    monkeypatch.setattr("kdh_kb.documents.grasp.grasp_document", with_nan)
    assert main(["grasp", "peg_in_hole", "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["nan_at"] == ["manipulation_torques[0, 0]"]
