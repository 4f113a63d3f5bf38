"""With the default readings the plan documents of the bundled tasks are the ones stored before the
readings became switches (every key they had, equal to 1e-9; the timing, the rule count and the wording
of the explanation excepted)."""
import json
from pathlib import Path

import pytest
from conftest import TASKS

from kdh_kb.documents.contract import dumps
from kdh_kb.documents.plan import plan_document
from kdh_kb.io.taskfile import load_task

STORED = json.loads((Path(__file__).parent / "data" / "plan_documents_default_readings.json").read_text())


def differences(old, new, path=""):
    if isinstance(old, dict):
        out = [f"{path}/{k} missing" for k in old if k not in new]
        return out + [d for k in old if k in new for d in differences(old[k], new[k], f"{path}/{k}")]
    if isinstance(old, list):
        if not isinstance(new, list) or len(old) != len(new):
            return [f"{path}: length"]
        return [d for i, (a, b) in enumerate(zip(old, new)) for d in differences(a, b, f"{path}[{i}]")]
    if isinstance(old, float) and isinstance(new, (int, float)) and not isinstance(new, bool):
        return [] if abs(old - new) <= 1e-9 * max(1.0, abs(old)) else [f"{path}: {old!r} -> {new!r}"]
    return [] if old == new else [f"{path}: {old!r} -> {new!r}"]


@pytest.mark.parametrize("name", sorted(STORED))
def test_default_readings_reproduce_the_stored_plan_document(name):
    doc = json.loads(dumps(plan_document(load_task(TASKS / f"{name}.yaml"), allow_rules=True)))
    assert doc["readings"] == {"security_success": "printed", "psi_max": "min-over-vertices", "range_force": "mean",
                               "interval_when_unstable": True, "contact_frames": "gauss"}
    assert differences(STORED[name], doc) == []
