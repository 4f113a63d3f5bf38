"""A random sweep's drawn ranges are refused at their key and line when low > high."""
from __future__ import annotations

import pytest
from conftest import PEG

from kdh_kb.errors import TaskError
from kdh_kb.io.sweep import load_sweep_text

RANDOM = f"""sweep: r
base: {PEG}
kind: grasp
sample: random
samples: 4
parameters:
  - key: contacts[*].mu_t
    uniform: [0.2, 0.6]
  - key: contacts[0].f_max
    integers: [1000, 3000]
"""


def test_ordered_ranges_are_taken():
    spec = load_sweep_text(RANDOM, "r.yaml")
    assert [p["key"] for p in spec.parameters] == ["contacts[*].mu_t", "contacts[0].f_max"]


@pytest.mark.parametrize("change, line, key", [
    (("[0.2, 0.6]", "[0.6, 0.2]"), 8, "parameters[0].uniform"),
    (("[1000, 3000]", "[3000, 1000]"), 10, "parameters[1].integers"),
])
def test_a_range_with_low_above_high_is_refused_at_its_key_and_line(change, line, key):
    with pytest.raises(TaskError) as exc:
        load_sweep_text(RANDOM.replace(*change), "r.yaml")
    text = str(exc.value)
    name = key.rsplit(".", 1)[1]
    assert f"r.yaml:{line}: at '{key}'" in text, text
    assert f"{name} [low, high] needs low <= high" in text, text
