"""The fast schema check (kdh_kb.io.schema_check) says yes exactly where jsonschema finds no error: on every
bundled task and on thousands of broken copies of them (every value replaced, every key removed, keys added)."""
from __future__ import annotations

import copy

import jsonschema
import numpy as np
import pytest

from kdh_kb.io.schema import TASK_SCHEMA
from kdh_kb.io.schema_check import ANNOTATIONS, KEYWORDS, Unsupported, conforms, json_equal
from kdh_kb.io.taskfile import load_yaml_with_lines
from kdh_kb.io.validation import task_conforms
from kdh_kb.resources import bundled_tasks, find_task

VALIDATOR = jsonschema.Draft202012Validator(TASK_SCHEMA)
PROBES = (None, True, False, 0, 1, -1, 2.5, -0.5, 1e9, "x", "", [], [1.0], [1, 2, 3], [[0, 0, 1]], {}, {"zz": 1})


def bundled_data():
    """``{name: parsed data}`` of every bundled task file (sweep specs left out)."""
    return {name: load_yaml_with_lines(find_task(name).read_text(), name)[0]
            for name, about in bundled_tasks().items() if not about.startswith("[sweep spec")}


def key_paths(x, path=()):
    """Every path into x (dict keys and list indices), the root first."""
    yield path
    items = x.items() if isinstance(x, dict) else enumerate(x) if isinstance(x, list) else ()
    for k, v in items:
        yield from key_paths(v, path + (k,))


def at(x, path):
    for k in path:
        x = x[k]
    return x


def broken_copies(data, rng, per_path):
    """Copies of data with one change each: a value replaced by ``per_path`` probes, a key or item removed,
    an unknown key added."""
    for path in list(key_paths(data))[1:]:
        parent, key = at(data, path[:-1]), path[-1]
        for i in rng.choice(len(PROBES), size=per_path, replace=False):
            out = copy.deepcopy(data)
            at(out, path[:-1])[key] = copy.deepcopy(PROBES[i])
            yield out
        out = copy.deepcopy(data)
        del at(out, path[:-1])[key]
        yield out
        if isinstance(parent, dict):
            out = copy.deepcopy(data)
            at(out, path[:-1])["no_such_key"] = 1
            yield out


def test_every_bundled_task_conforms_by_both_checks():
    data = bundled_data()
    assert len(data) >= 10
    for name, d in data.items():
        assert task_conforms(d) and VALIDATOR.is_valid(d), name


@pytest.mark.parametrize("name", ["peg_in_hole", "four_finger_box", "peg_mixed_contacts", "bare_box_mixed"])
def test_broken_copies_are_refused_exactly_where_jsonschema_refuses_them(name):
    data = bundled_data()[name]
    rng = np.random.default_rng(len(name))
    refused = accepted = 0
    for d in broken_copies(data, rng, per_path=3):
        expected = VALIDATOR.is_valid(d)
        assert conforms(TASK_SCHEMA, d) == expected, [e.message for e in VALIDATOR.iter_errors(d)][:3]
        refused, accepted = refused + (not expected), accepted + expected
    assert refused > 100 and accepted > 10          # both answers were exercised


def test_the_fast_check_reads_every_keyword_of_the_task_schema():
    """So a conforming task never needs jsonschema (an unread keyword would send every task there)."""
    seen = set()

    def walk(s):
        if isinstance(s, dict):
            seen.update(s)
            for k, v in s.items():
                if k == "properties":
                    for sub in v.values():
                        walk(sub)
                elif k not in ("enum", "const", "required"):
                    walk(v)
        elif isinstance(s, list):
            for sub in s:
                walk(sub)

    walk(TASK_SCHEMA)
    assert seen - KEYWORDS.keys() - ANNOTATIONS == set()


def test_an_unread_keyword_is_left_to_jsonschema():
    with pytest.raises(Unsupported, match="patternProperties"):
        conforms({"patternProperties": {"^a": {"type": "integer"}}}, {"a": "x"})
    with pytest.raises(Unsupported, match="set"):
        conforms({"type": "array"}, {1, 2})


def test_json_equality_tells_booleans_from_numbers():
    assert json_equal(1, 1.0) and json_equal([1, [2]], [1.0, [2.0]]) and json_equal(None, None)
    assert not json_equal(True, 1) and not json_equal(0, False) and not json_equal([True], [1])
    assert not json_equal({"a": 1}, {"a": 1, "b": 2}) and not json_equal("1", 1)
    schema = {"enum": [1, "a"], "type": ["integer", "string"]}
    for x in (1, "a", True, 1.0, "b", None):
        assert conforms(schema, x) == jsonschema.Draft202012Validator(schema).is_valid(x), x
