"""Whether a document conforms to a JSON Schema, without jsonschema: the fast yes of a task file's check.

A task file that conforms needs no message, so the check answers yes or no in plain Python; only a file
that breaks the schema is handed to jsonschema, whose errors (every breach, with its path) make the
messages.  The keywords are those the task-file schema uses, with Draft 2020-12's meaning as jsonschema
implements it (``integer`` is an int or an integral float, not a bool; ``enum`` and ``const`` tell ``True``
from ``1``; a keyword about arrays ignores a non-array).  Any other keyword raises ``Unsupported``, and the caller then
asks jsonschema: the yes is never given for a schema this module does not fully read.
"""
from __future__ import annotations

import numbers
import re

ANNOTATIONS = frozenset({"$schema", "$id", "$comment", "title", "description", "default", "examples",
                         "deprecated", "readOnly", "writeOnly", "then", "else"})   # then/else: read by "if"


class Unsupported(Exception):
    """The schema uses a keyword this module does not implement."""


def is_type(x, name):
    """JSON Schema's type test as jsonschema makes it.

    Parameters
    ----------
    x : object
        A parsed value (dict, list, str, int, float, bool or None).
    name : str
        One of JSON Schema's seven type names.

    Returns
    -------
    bool

    >>> is_type(True, "integer"), is_type(2, "number"), is_type(2.0, "integer"), is_type(2.5, "integer")
    (False, True, True, False)
    """
    if name == "object":
        return isinstance(x, dict)
    if name == "array":
        return isinstance(x, list)
    if name == "string":
        return isinstance(x, str)
    if name == "boolean":
        return isinstance(x, bool)
    if name == "null":
        return x is None
    if name == "integer":                            # 2.0 is an integer from draft 6 on
        return (isinstance(x, int) and not isinstance(x, bool)) or (isinstance(x, float) and x.is_integer())
    if name == "number":
        return isinstance(x, numbers.Number) and not isinstance(x, bool)
    raise Unsupported(f"type {name!r}")


def json_equal(a, b):
    """Equality as JSON Schema's ``enum`` and ``const`` mean it: ``True`` is not ``1``, inside lists too.

    Parameters
    ----------
    a, b : object
        Parsed values.

    Returns
    -------
    bool

    >>> json_equal(True, 1), json_equal([1.0, "a"], [1, "a"]), json_equal({"k": False}, {"k": 0})
    (False, True, False)
    """
    if isinstance(a, str) or isinstance(b, str):
        return a == b
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(json_equal(x, y) for x, y in zip(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(json_equal(a[k], b[k]) for k in a)
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b
    return a == b


def _object_ok(schema, x):
    props = schema.get("properties", {})
    if any(k not in x for k in schema.get("required", ())):
        return False
    if not schema.get("minProperties", 0) <= len(x) <= schema.get("maxProperties", len(x)):
        return False
    extra = schema.get("additionalProperties", True)
    for key, value in x.items():
        if key in props:
            if not conforms(props[key], value):
                return False
        elif not conforms(extra, value):
            return False
    return True


def _array_ok(schema, x):
    if not schema.get("minItems", 0) <= len(x) <= schema.get("maxItems", len(x)):
        return False
    prefix = schema.get("prefixItems", [])
    if not all(conforms(s, v) for s, v in zip(prefix, x)):
        return False
    rest = schema.get("items", True)
    return all(conforms(rest, v) for v in x[len(prefix):])


def _number_ok(schema, x):
    return (("minimum" not in schema or x >= schema["minimum"])
            and ("maximum" not in schema or x <= schema["maximum"])
            and ("exclusiveMinimum" not in schema or x > schema["exclusiveMinimum"])
            and ("exclusiveMaximum" not in schema or x < schema["exclusiveMaximum"]))


def _string_ok(schema, x):
    return (schema.get("minLength", 0) <= len(x) <= schema.get("maxLength", len(x))
            and ("pattern" not in schema or re.search(schema["pattern"], x) is not None))


KEYWORDS = {  # keyword -> the kind of value it speaks of (None: any value)
    "type": None, "enum": None, "const": None, "oneOf": None, "anyOf": None, "allOf": None, "if": None,
    "properties": "object", "additionalProperties": "object", "required": "object", "minProperties": "object",
    "maxProperties": "object", "items": "array", "prefixItems": "array", "minItems": "array", "maxItems": "array",
    "minimum": "number", "maximum": "number", "exclusiveMinimum": "number", "exclusiveMaximum": "number",
    "minLength": "string", "maxLength": "string", "pattern": "string",
}
_CHECKS = {"object": _object_ok, "array": _array_ok, "number": _number_ok, "string": _string_ok}


def conforms(schema, x):
    """Does ``x`` conform to ``schema`` (Draft 2020-12, the keywords of ``KEYWORDS``)?

    Parameters
    ----------
    schema : dict or bool
        A JSON Schema (no ``$ref``).
    x : object
        A parsed document: dicts, lists, str, int, float, bool, None.

    Returns
    -------
    bool
        True exactly when jsonschema would report no error.  Raises ``Unsupported`` for a keyword outside
        ``KEYWORDS`` met on the way, or a value of another Python type.

    >>> schema = {"type": "object", "properties": {"n": {"type": "integer", "minimum": 1}},
    ...           "required": ["n"], "additionalProperties": False}
    >>> conforms(schema, {"n": 2}), conforms(schema, {"n": 0}), conforms(schema, {"n": 2, "m": 1})
    (True, False, False)
    """
    if schema is True or schema is False:
        return schema
    if not isinstance(x, (dict, list, str, numbers.Number, type(None))):
        raise Unsupported(f"a value of type {type(x).__name__}")
    unknown = schema.keys() - KEYWORDS.keys() - ANNOTATIONS
    if unknown:
        raise Unsupported(f"keyword(s) {sorted(unknown)}")
    if "type" in schema:
        names = schema["type"] if isinstance(schema["type"], list) else [schema["type"]]
        if not any(is_type(x, name) for name in names):
            return False
    if "enum" in schema and not any(json_equal(e, x) for e in schema["enum"]):
        return False
    if "const" in schema and not json_equal(schema["const"], x):
        return False
    if "allOf" in schema and not all(conforms(s, x) for s in schema["allOf"]):
        return False
    if "anyOf" in schema and not any(conforms(s, x) for s in schema["anyOf"]):
        return False
    if "oneOf" in schema and sum(conforms(s, x) for s in schema["oneOf"]) != 1:
        return False
    if "if" in schema:
        branch = schema.get("then", True) if conforms(schema["if"], x) else schema.get("else", True)
        if not conforms(branch, x):
            return False
    kind = next((k for k in _CHECKS if is_type(x, k)), None)
    return kind is None or _CHECKS[kind](schema, x)
