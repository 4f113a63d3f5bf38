"""A task file's check against the task-file schema: a plain-Python yes for a file that conforms
(``io/schema_check.py``), jsonschema's errors, each with its line, for one that does not."""
from __future__ import annotations

from functools import cache

from kdh_kb.errors import TaskError
from kdh_kb.io.schema import TASK_SCHEMA
from kdh_kb.io.schema_check import Unsupported, conforms
from kdh_kb.io.yaml_lines import check_numbers, key_path_str, line_of


def task_conforms(data):
    """Does parsed task-file data conform to the task-file schema, by the fast check (``io/schema_check.py``)?

    Parameters
    ----------
    data : dict
        The parsed file.

    Returns
    -------
    bool
        False also where the fast check cannot answer (a keyword it does not read): jsonschema then decides.
    """
    try:
        return conforms(TASK_SCHEMA, data)
    except Unsupported:
        return False


@cache
def task_validator():
    """The task-file schema's validator, built on first use (jsonschema is imported where it is needed).

    Returns
    -------
    jsonschema.Draft202012Validator
    """
    import jsonschema

    return jsonschema.Draft202012Validator(TASK_SCHEMA)


def validate(data, source, lines, validator=None, explain=None):
    """Schema validation; raises one TaskError listing every breach, one line per key path with its line.

    A task file that conforms by the fast check (``task_conforms``) is not handed to jsonschema at all;
    every other document is, and its errors make the message.

    Parameters
    ----------
    data : dict
        The parsed document.
    source : str
        Its file name, for the messages.
    lines : dict
        Key path (tuple) to line number, from ``load_yaml_with_lines``.
    validator : jsonschema validator, optional
        Default: the task-file schema's (sweep specs pass theirs).
    explain : callable, optional
        ``explain(error) -> str``, the words of one breach; default: the task-file schema's.
    """
    check_numbers(data, source, lines)
    if validator is None and task_conforms(data):
        return                                         # no breach, no message: jsonschema is not needed
    validator, explain = validator or task_validator(), explain or _explain
    errors = sorted(validator.iter_errors(data), key=lambda e: (list(map(str, e.absolute_path)), e.message))
    if not errors:
        return
    by_path = {}                                       # one line per key path: a value may break several rules
    for e in errors:
        words = by_path.setdefault(tuple(e.absolute_path), [])
        if explain(e) not in words:
            words.append(explain(e))
    msgs = []
    for path, words in list(by_path.items())[:20]:
        line = line_of(lines, path)
        where = f"{source}:{line}" if line else str(source)
        msgs.append(f"{where}: at '{key_path_str(path) or '<top>'}': {'; '.join(words)}")
    extra = f"\n(and {len(by_path) - 20} more)" if len(by_path) > 20 else ""
    first = errors[0]
    err = TaskError("\n".join(msgs) + extra)
    err.path, err.key_path = source, key_path_str(tuple(first.absolute_path))
    err.line = line_of(lines, tuple(first.absolute_path))
    raise err


def _explain(e):
    from jsonschema.exceptions import best_match

    if e.validator == "additionalProperties":
        allowed = sorted(e.schema.get("properties", {}))
        extra = sorted(set(e.instance) - set(allowed), key=str)
        return f"unknown key(s) {extra}; allowed keys are {allowed}"
    if e.validator == "oneOf" and all(set(sub) == {"required"} for sub in e.validator_value):
        keys = [k for sub in e.validator_value for k in sub["required"]]
        return f"give exactly one of {keys}"
    if e.validator in ("oneOf", "anyOf") and e.context:
        # a mapping that has every required key of one branch (hand: {builtin: ...}) meant that branch:
        # its own errors say what is wrong (an unknown builtin), not the other branches' unknown keys
        if isinstance(e.instance, dict):
            meant = {i for i, sub in enumerate(e.validator_value)
                     if isinstance(sub, dict) and sub.get("required") and set(sub["required"]) <= set(e.instance)}
            if len(meant) == 1:
                own = [c for c in e.context if c.relative_schema_path and c.relative_schema_path[0] in meant]
                if own:
                    return _explain(best_match(own))
        # the most specific sub-error is the most helpful: skip branches refused only for their type
        specific = [c for c in e.context if c.validator not in ("const", "type", "enum")] or list(e.context)
        best = best_match(specific)
        return best.message
    return e.message
