"""simulate --json and --csv write the steps as they are made: the same text and the same files as the
whole document built in memory, the NaN refusal kept, and no step held by the command."""
import io
import json
import re

import numpy as np
import pytest
from conftest import PEG

from kdh_kb.cli import simulate as cli_simulate
from kdh_kb.cli.main import main
from kdh_kb.cli.simulate import write_csv
from kdh_kb.documents.contract import dumps
from kdh_kb.documents.simulate import simulate_document
from kdh_kb.documents.steps import NoSteps, StepSpool, write_document
from kdh_kb.io.taskfile import load_task

TIMES = ("time_total", "time_per_step")


@pytest.fixture(scope="module")
def short_peg(tmp_path_factory):
    """The peg task with a tenth of its steps (its moves and sensors as they are)."""
    path = tmp_path_factory.mktemp("stream") / "peg_short.yaml"
    path.write_text(re.sub(r"steps: (\d+)", lambda m: f"steps: {int(m[1]) // 10}", PEG.read_text()))
    return path


@pytest.fixture(scope="module")
def doc(short_peg):
    return simulate_document(load_task(short_peg))


def spooled(doc):
    """The document with its steps moved into a StepSpool (the same records)."""
    spool = StepSpool()
    for s in doc["steps"]:
        spool.append(s)
    return dict(doc, steps=spool)


def test_a_spooled_document_is_written_as_the_same_text(doc):
    assert len(doc["steps"]) > 50 and doc["success"]
    out = io.StringIO()
    write_document(spooled(doc), out)
    assert out.getvalue() == dumps(doc)


def test_a_nan_in_a_spooled_step_still_turns_the_success_into_a_named_failure(doc):
    bad = json.loads(dumps(doc))        # a copy to spoil
    bad["steps"][7]["margins"][1] = float("nan")
    assert bad["success"] is True
    out = io.StringIO()
    write_document(spooled(bad), out)
    streamed = json.loads(out.getvalue())
    assert streamed["success"] is False and streamed["nan_at"] == ["steps[7].margins[1]"]
    assert "steps[7].margins[1]" in streamed["reason"]
    assert streamed == json.loads(dumps(bad))


def test_the_command_streams_json_and_csv_equal_to_the_in_memory_document(short_peg, doc, tmp_path, capsys,
                                                                          monkeypatch):
    seen = []
    real = cli_simulate.simulate_document

    def spy(task, **kw):
        seen.append((type(kw["steps"]), [type(w) for w in kw["writers"]]))
        return real(task, **kw)

    monkeypatch.setattr(cli_simulate, "simulate_document", spy)
    assert main(["simulate", str(short_peg), "--json", "--csv", str(tmp_path / "streamed")]) == 0
    assert seen == [(StepSpool, [cli_simulate.CsvSteps])]          # no step kept by the command
    streamed = json.loads(capsys.readouterr().out)
    whole = json.loads(dumps(doc))
    for d in (streamed, whole):
        for key in TIMES:
            d["summary"].pop(key)
    assert streamed == whole and list(streamed) == list(whole)
    write_csv(doc, tmp_path / "whole")
    for name in ("steps.csv", "events.csv"):
        assert (tmp_path / "streamed" / name).read_text() == (tmp_path / "whole" / name).read_text()
    assert main(["simulate", str(short_peg)]) == 0               # the report alone keeps no step either
    assert seen[-1] == (NoSteps, [])
    assert f"{doc['summary']['steps']} steps" in capsys.readouterr().out


def test_the_summary_figures_are_those_of_the_steps(doc):
    s = doc["summary"]
    assert s["max_residual_position"] == max(r["position"] for st in doc["steps"] for r in st["residuals"])
    assert s["max_residual_normal"] == max(r["normal"] for st in doc["steps"] for r in st["residuals"])
    assert s["min_margin"] == min(m for st in doc["steps"] if st["margins"] for m in st["margins"])
    assert np.isfinite(s["min_margin"])


def test_a_task_refused_before_its_run_leaves_no_csv_files(tmp_path, capsys):
    text = PEG.read_text()
    no_motion = tmp_path / "none.yaml"
    no_motion.write_text(text[:text.index("motions:")])
    assert main(["simulate", str(no_motion), "--csv", str(tmp_path / "out")]) == 2
    assert "no motions" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
