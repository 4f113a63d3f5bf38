"""What batch jobs no longer repeat: each task section is schema-checked once per content (and a task is
refused exactly as the whole check refuses it), and a document's JSON text is written in one pass
(the same text as through ``jsonable``)."""
import copy
import json
import math

import numpy as np
import pytest
from conftest import PEG, TASKS

from kdh_kb import batch
from kdh_kb.batch import checked
from kdh_kb.documents.contract import jsonable
from kdh_kb.errors import TaskError
from kdh_kb.io.schema import TASK_SCHEMA
from kdh_kb.io.taskfile import validate

BUNDLED = sorted(p for p in TASKS.glob("*.yaml") if not p.name.startswith("sweep_"))


@pytest.fixture(autouse=True)
def fresh_cache():
    checked.forget_sections()
    yield
    checked.forget_sections()


def refusal(fn, data):
    """The message a check gives ``data``, or None when it passes."""
    try:
        fn(copy.deepcopy(data), "t.yaml")
    except TaskError as exc:
        return str(exc)
    return None


def whole(data, source):
    validate(data, source, {})


def test_the_task_schema_splits_by_section():
    """The premise of the per-section check: without it every task goes through the whole check."""
    assert checked.splits_by_section(TASK_SCHEMA)
    assert not checked.splits_by_section({**TASK_SCHEMA, "allOf": [{"required": ["task"]}]})
    assert not checked.splits_by_section({**TASK_SCHEMA, "additionalProperties": True})


def broken_copies(data):
    """Tasks that break the schema or the number check in one place each: a section of the wrong type,
    a NaN deep inside, a leaf of the wrong type, a required key gone, an unknown key."""
    out = []
    for key in data:
        for bad in ("not a section", None, [1, 2], {"no_such_key": 1}):
            if data[key] != bad:
                out.append(dict(data, **{key: bad}))
    nan = copy.deepcopy(data)
    nan["contacts"][0]["mu_t"] = math.nan
    leaf = copy.deepcopy(data)
    leaf["contacts"][1]["mu_t"] = "0.3"
    gone = {k: v for k, v in data.items() if k != "contacts"}
    return out + [nan, leaf, gone, dict(data, extra_section=1)]


@pytest.mark.parametrize("path", BUNDLED, ids=lambda p: p.stem)
def test_sections_refuse_exactly_what_the_whole_check_refuses(path):
    """Cold and with every section of the valid task already seen: the same verdict and the same words."""
    data = batch.read_yaml(path)[1]
    assert refusal(checked.check_task_data, data) is None and refusal(whole, data) is None
    copies = broken_copies(data)
    refused = 0
    for bad in copies:
        expected = refusal(whole, bad)                 # some are valid (a text where text is allowed)
        refused += expected is not None
        assert refusal(checked.check_task_data, bad) == expected      # the valid sections are cached now
        checked.forget_sections()
        assert refusal(checked.check_task_data, bad) == expected
        checked.check_task_data(copy.deepcopy(data), "t.yaml")
    assert refused > len(copies) / 2


def test_a_sweep_checks_only_the_changed_section(monkeypatch):
    """Ten friction values: the first job checks every section, the others only their contacts, and the
    whole check never runs (the old helper ran it for every job)."""
    calls, seen = [], []
    monkeypatch.setattr(checked, "validate", lambda *a, **k: calls.append(1) or validate(*a, **k))
    real = checked._section_passes
    monkeypatch.setattr(checked, "_section_passes", lambda key, *a: seen.append(key) or real(key, *a))
    data = batch.read_yaml(PEG)[1]
    jobs = [{"kind": "grasp", "options": {}, "path": str(PEG), "hash": str(i),
             "data": batch.set_key(copy.deepcopy(data), ["contacts", "*", "mu_t"], 0.2 + 0.05 * i)}
            for i in range(10)]
    parts = [batch.execute_job(j) for j in jobs]
    assert [p["status"] for p in parts] == ["ok"] * 10
    assert [json.loads(p["result_json"])["contacts"][0]["mu_t"] for p in parts] == [0.2 + 0.05 * i for i in range(10)]
    assert calls == []
    assert sorted(seen[:len(data)]) == sorted(data) and seen[len(data):] == ["contacts"] * 9


def test_a_job_refused_by_the_schema_says_what_validate_says():
    data = batch.read_yaml(PEG)[1]
    batch.execute_job({"kind": "grasp", "options": {}, "path": str(PEG), "hash": "a", "data": data})
    bad = batch.set_key(copy.deepcopy(data), ["contacts", 0, "mu_t"], "high")
    part = batch.execute_job({"kind": "grasp", "options": {}, "path": str(PEG), "hash": "b", "data": bad})
    assert part["status"] == "error"
    assert part["error"] == f"TaskError: {refusal(lambda d, s: validate(d, str(PEG), {}), bad)}"


@pytest.mark.parametrize("kind", ["grasp", "optimize", "plan"])
def test_document_text_is_the_text_through_jsonable(kind):
    from kdh_kb.io.taskfile import load_task

    fn = batch.resolve_kind(kind)
    for path in (PEG, TASKS / "four_finger_box.yaml", TASKS / "bare_sphere_4pf.yaml"):
        doc = fn(load_task(path))
        doc = doc[0] if isinstance(doc, tuple) else doc
        assert checked.document_json(doc) == json.dumps(jsonable(doc), allow_nan=False)


def test_document_text_of_numpy_values_nan_and_strange_types():
    doc = {"a": np.arange(3, dtype=np.int64), "b": np.float32(0.1), "c": [np.float64(1 / 3), (1, 2)],
           "d": np.bool_(True), "e": np.array(2.5), "f": {"g": np.eye(2, dtype=np.float32)}, "h": np.int8(-3)}
    text = checked.document_json(doc)
    assert text == json.dumps(jsonable(doc), allow_nan=False)
    assert json.loads(text)["b"] == float(np.float32(0.1))
    for special in (math.nan, np.inf, np.array([1.0, np.nan]), np.float32(-np.inf)):
        with_nan = dict(doc, x=special)
        assert checked.document_json(with_nan) == json.dumps(jsonable(with_nan), allow_nan=False)
        assert "NaN" not in checked.document_json(with_nan)
    with pytest.raises(TypeError, match="set is not JSON serializable"):
        checked.document_json({"s": {1, 2}})
