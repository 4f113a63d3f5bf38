"""The summary of a batch from the slim records kept as its jobs finished: the same records as decoding
every line of the results file, without decoding the lines of the jobs it kept."""
import json
import os
from pathlib import Path

import numpy as np
import pytest
from conftest import PEG

from kdh_kb import batch
from kdh_kb.batch import results
from kdh_kb.batch.checked import document_json, top_scalars

TESTS = Path(__file__).resolve().parent


@pytest.fixture(autouse=True)
def kinds_importable(monkeypatch):
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")]))
    monkeypatch.syspath_prepend(str(TESTS))


def job(mu, kind):
    data = batch.set_key(batch.read_yaml(PEG)[1], ["contacts", "*", "mu_t"], mu)
    return {"kind": kind, "options": {}, "data": data, "path": str(PEG), "params": {"mu": mu, "u": [90, 0]},
            "source": "t", "index": 0, "hash": batch.job_hash(kind, {}, data)}


def test_top_scalars_are_what_the_documents_json_decodes_to():
    doc = {"a": np.float64(1.5), "b": np.int64(3), "c": np.bool_(True), "d": None, "e": "x", "f": np.arange(3),
           "g": (1, 2), "h": {"i": 1}, "j": [1.0], "k": float("nan")}
    decoded = json.loads(document_json(doc))                   # NaN: null, as the contract writes it
    assert top_scalars(doc) == {k: v for k, v in decoded.items() if not isinstance(v, (dict, list))}
    assert top_scalars(doc) == {"a": 1.5, "b": 3, "c": True, "d": None, "e": "x", "k": None}
    assert top_scalars([1, 2]) is None


@pytest.mark.parametrize("workers", [0, 1])
@pytest.mark.parametrize("figures", [None, ["value"], ["psi", "stability_interval[1]"], ["lambda"]])
def test_the_summary_records_are_the_same_kept_or_decoded(tmp_path, monkeypatch, workers, figures):
    jobs = [job(0.2, "grasp"), job(0.5, "test_batch_kinds:mixed_document"), job(0.3, "optimize"),
            job(0.4, "plan"), job(0.6, "grasp")]
    for i, j in enumerate(jobs):
        j["index"] = i
    out, kept = tmp_path / "r.jsonl", {}
    counts = batch.run_batch(jobs, out, workers=workers, progress=False, summaries=kept)
    assert counts["ok"] == 4 and counts["error"] == 1
    assert set(kept) == {j["hash"] for j in jobs} - {jobs[1]["hash"]}      # every ok job kept, the error not
    hashes = {j["hash"] for j in jobs[1:]}                                  # one job left out of this summary
    decoded = [batch.slim_record(r, figures) for r in batch.iter_records(out) if r["hash"] in hashes]
    parsed = []
    real = results.parse_record
    monkeypatch.setattr(results, "parse_record", lambda raw: parsed.append(1) or real(raw))
    assert list(batch.summary_records(out, hashes, figures, kept)) == decoded
    if figures != ["lambda"]:                               # a list in some documents: those are decoded
        nested = figures is not None and "stability_interval[1]" in figures
        assert len(parsed) == (5 if nested else 1), parsed  # every line, or only the error's
