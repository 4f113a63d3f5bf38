"""What every job of a batch would repeat, done once: the schema check of each task-file section by its
content, and the JSON text of a document written without building a plain copy first.

A sweep changes a few keys of one base task, so nearly every section of a job's task (hand, object,
force area, tolerances, motions...) is one the helper has checked before.  The task-file schema splits
by section: its top level only names the sections (``type``, ``required``, ``additionalProperties``,
``properties``), so a task is valid exactly when its keys are allowed and present and every section is
valid under its own subschema -- and the number check (``check_numbers``) looks at each value alone.
``check_task_data`` therefore checks each section whose content it has not seen pass, and nothing else;
anything that fails, and any schema that does not split so, goes through the whole ``validate``, which
words the error exactly as before.
"""
from __future__ import annotations

import hashlib
import json
import pickle
import threading

import numpy as np

from kdh_kb.documents.contract import jsonable
from kdh_kb.errors import TaskError
from kdh_kb.io.schema import TASK_SCHEMA
from kdh_kb.io.schema_check import Unsupported, conforms
from kdh_kb.io.taskfile import task_validator, validate
from kdh_kb.io.yaml_lines import check_numbers

TOP_KEYWORDS = {"$schema", "$id", "$comment", "title", "description", "type", "required", "additionalProperties",
                "properties"}      # a top level of only these splits by section
MAX_SEEN = 100_000                 # section digests kept (a few MB); the set starts again when full
_SEEN = set()                      # (section key, digest) of the sections that passed
_LOCK = threading.Lock()


def splits_by_section(schema):
    """Does ``schema`` accept a mapping exactly when its keys are allowed and present and each value
    passes its own property subschema?

    Parameters
    ----------
    schema : dict
        A JSON schema.

    Returns
    -------
    bool
    """
    return (set(schema) <= TOP_KEYWORDS and schema.get("type") == "object"
            and schema.get("additionalProperties") is False and isinstance(schema.get("properties"), dict))


def section_digest(key, section):
    """A digest of one section's content that tells apart what the schema tells apart (a list from a
    tuple, 1 from 1.0 and True), or None when the content cannot be pickled.

    Parameters
    ----------
    key : str
        The section's key in the task data.
    section : object
        Its value (parsed YAML: mappings, lists, text, numbers).

    Returns
    -------
    tuple or None
        ``(key, 16-byte digest)``.
    """
    try:
        blob = pickle.dumps(section, protocol=5)
    except Exception:  # noqa: BLE001 (an object pickle refuses is simply not remembered)
        return None
    return key, hashlib.blake2b(blob, digest_size=16).digest()


def check_task_data(data, source):
    """``validate(data, source, {})`` with each section checked once per content in this process.

    Parameters
    ----------
    data : dict
        Parsed task data (a job's task).
    source : str
        The file named in an error message.

    Raises
    ------
    TaskError
        Exactly as ``validate`` raises it, for a task it refuses.
    """
    schema = TASK_SCHEMA
    if not (splits_by_section(schema) and isinstance(data, dict) and set(data) <= set(schema["properties"])
            and set(schema.get("required", ())) <= set(data)):
        validate(data, source, {})
        return
    new = [(key, section, section_digest(key, section)) for key, section in data.items()]
    new = [item for item in new if item[2] is None or item[2] not in _SEEN]
    for key, section, _ in new:
        if not _section_passes(key, section, source):
            validate(data, source, {})      # raises with the usual message (it passes only if this one erred)
            return
    with _LOCK:
        if len(_SEEN) + len(new) > MAX_SEEN:
            _SEEN.clear()
        _SEEN.update(digest for _, _, digest in new if digest is not None)


def _section_passes(key, section, source):
    """The number check and the schema check of one section alone."""
    try:
        check_numbers(section, source, {})
    except TaskError:
        return False
    schema = TASK_SCHEMA["properties"][key]
    try:
        return conforms(schema, section)            # the plain-Python yes validate() gives a whole task
    except Unsupported:
        return task_validator().evolve(schema=schema).is_valid(section)


def forget_sections():
    """Forget every section seen to pass (tests; a process that changed the schema)."""
    with _LOCK:
        _SEEN.clear()


def _plain(x):
    """``json.dumps``'s ``default``: numpy arrays and scalars as the plain values ``jsonable`` gives."""
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.floating):
        return float(x)
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    raise TypeError(f"Object of type {type(x).__name__} is not JSON serializable")


def document_json(doc):
    """The JSON text ``json.dumps(jsonable(doc), allow_nan=False)`` gives, in one pass of the encoder.

    Numpy values are converted as the encoder meets them; a NaN or infinity (the contract writes
    null for them) or a value JSON does not know sends the document through ``jsonable`` after all, so
    the text and the errors are the same either way.  (Mapping keys are the one thing the encoder
    spells itself: a key True, False or None would read ``true``/``false``/``null`` here and
    ``True``/``False``/``None`` through ``jsonable``; documents key their mappings by text.)

    Parameters
    ----------
    doc : object
        A document: mappings, lists, numbers, text, numpy arrays and scalars.

    Returns
    -------
    str

    Raises
    ------
    TypeError, ValueError
        As ``json.dumps(jsonable(doc), allow_nan=False)`` raises them.
    """
    try:
        return json.dumps(doc, default=_plain, allow_nan=False)
    except (ValueError, TypeError):
        return json.dumps(jsonable(doc), allow_nan=False)


def top_scalars(doc):
    """The top-level values of a document that are neither mappings nor lists, exactly as its JSON text
    (``document_json``) decodes to (what a batch summary reads of each result), from the document itself:
    only those values are encoded and decoded, not the whole document.

    Parameters
    ----------
    doc : object
        A document.

    Returns
    -------
    dict or None
        None for a document that is not a mapping.

    Raises
    ------
    TypeError, ValueError
        As ``document_json`` raises them.
    """
    if not isinstance(doc, dict):
        return None
    small = {k: v for k, v in doc.items() if not isinstance(v, (dict, list, tuple, np.ndarray))}
    decoded = json.loads(document_json(small))
    return {k: v for k, v in decoded.items() if not isinstance(v, (dict, list))}
