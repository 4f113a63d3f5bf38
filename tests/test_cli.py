import json
import subprocess
import sys

import numpy as np
from conftest import PEG, contract_checker

from kdh_kb.cli.main import main


def test_validate_and_grasp(capsys):
    assert main(["validate", str(PEG)]) == 0
    assert "valid" in capsys.readouterr().out
    assert main(["grasp", "peg_in_hole"]) == 0   # a bundled task by name
    out = capsys.readouterr().out
    assert "ndim = 3" in out and "triangle" in out


def test_grasp_json_keeps_the_contract(capsys, tmp_path):
    assert main(["grasp", str(PEG), "--json"]) == 0
    text = capsys.readouterr().out
    doc = json.loads(text)
    for key in ("task", "units", "contacts", "grip_matrix", "null_matrix", "ndim", "force_area"):
        assert key in doc
    assert np.array(doc["grip_matrix"]).shape == (6, 9)
    assert len(doc["force_area"]["vertices"]) == 64
    assert doc["equilibrium_residual"] < 1e-8
    c = doc["contacts"][0]
    assert c["cmod"] == 3 and len(c["joint_angles"]) == 3 and c["tau_max"] == [1.5e6] * 3
    assert contract_checker().check(doc) == []


def test_bad_input_exits_2_with_message_and_no_traceback(capsys, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(PEG.read_text().replace("mu_t: 0.3, f_max: 10000}\n  - {finger: 2",
                                           "mu_t: 0.3, f_max: -1}\n  - {finger: 2"))
    assert main(["grasp", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.yaml:" in err and "contacts[0].f_max" in err and "Traceback" not in err
    assert main(["grasp", str(tmp_path / "missing.yaml")]) == 2
    assert "cannot read" in capsys.readouterr().err
    assert main(["no-such-command"]) == 2


def test_console_entry_point_runs_as_module():
    r = subprocess.run([sys.executable, "-m", "kdh_kb", "validate", str(PEG)], capture_output=True, text=True)
    assert r.returncode == 0 and "valid" in r.stdout


def test_bench_lists_and_runs_statics(capsys):
    assert main(["bench", "--list"]) == 0
    assert "statics" in capsys.readouterr().out
    assert main(["bench", "--case", "statics", "--quick", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["statics"]
    assert rows[0]["ratio"] > 0 and rows[0]["baseline"] > 0
    assert main(["bench", "--case", "nope"]) == 2
