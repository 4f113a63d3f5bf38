"""Sweep specs (YAML): the schema and the loader, with file/key/line errors like task files.

A sweep names one or more base task files and the task keys to vary, as dotted key paths into the task
data (``contacts[*].mu_t``, ``contacts[0].f_max``, ``force_area.scale``, ``optimizer.solver``,
``contacts[1].u``), expanded as a grid or as a seeded random sample.  docs/batch.md explains every key.

Example::

    sweep: peg_friction
    base: peg_in_hole.yaml
    kind: optimize
    parameters:
      - key: contacts[*].mu_t
        linspace: [0.05, 0.5, 10]
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

from kdh_kb.errors import TaskError
from kdh_kb.io import limits
from kdh_kb.io.schema import OPTIMIZER
from kdh_kb.io.taskfile import (
    load_yaml_with_lines,
    located_error,
    validate,
)

KINDS = ("grasp", "plan", "optimize", "simulate")
# a key path: names and [index] / [*] selectors, e.g. contacts[*].mu_t or force_area.box.fx[1]
KEY_PATH_RE = r"^[A-Za-z_]\w*(\[(\d+|\*)\])*(\.[A-Za-z_]\w*(\[(\d+|\*)\])*)*$"
KIND_RE = r"^(grasp|plan|optimize|simulate|[A-Za-z_][\w.]*:[A-Za-z_]\w*)$"

PARAMETER = {
    "type": "object",
    "additionalProperties": False,
    "required": ["key"],
    "properties": {
        "key": {"type": "string", "pattern": KEY_PATH_RE},
        "values": {"type": "array", "minItems": 1},
        "linspace": {"type": "array", "prefixItems": [{"type": "number"}, {"type": "number"},
                                                      {"type": "integer", "minimum": 1}],
                     "minItems": 3, "maxItems": 3},
        "uniform": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2},
        "integers": {"type": "array", "items": {"type": "integer"}, "minItems": 2, "maxItems": 2},
    },
    "oneOf": [{"required": ["values"]}, {"required": ["linspace"]}, {"required": ["uniform"]},
              {"required": ["integers"]}],
}

SWEEP_SCHEMA = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "kdh_kb sweep spec",
    "type": "object",
    "additionalProperties": False,
    "required": ["sweep", "base"],
    "properties": {
        "sweep": {"type": "string", "minLength": 1},
        "description": {"type": "string"},
        "base": {"oneOf": [{"type": "string", "minLength": 1},
                           {"type": "array", "items": {"type": "string", "minLength": 1}, "minItems": 1}]},
        "kind": {"type": "string", "pattern": KIND_RE},
        "options": {"type": "object"},
        "sample": {"enum": ["grid", "random"]},
        "samples": {"type": "integer", "minimum": 1},
        "seed": {"type": "integer", "minimum": 0, "maximum": limits.MAX_SEED},
        "timeout": {"type": "number", "exclusiveMinimum": 0, "maximum": limits.MAX_TIMEOUT},
        "parameters": {"type": "array", "items": PARAMETER},
        "summary": {
            "type": "object",
            "additionalProperties": False,
            "properties": {
                "figures": {"type": "array", "items": {"type": "string", "pattern": KEY_PATH_RE}},
                "threshold": {"type": "string", "pattern": KEY_PATH_RE},
            },
        },
    },
}

# the options of kind optimize: the task file's optimizer keys with the hj keys flat, as optimize takes them
OPTIMIZE_OPTIONS = {
    "type": "object",
    "additionalProperties": False,
    "properties": {k: v for k, v in OPTIMIZER["properties"].items() if k != "hj"}
    | OPTIMIZER["properties"]["hj"]["properties"],
}


@cache
def sweep_validators():
    """The validators of a sweep spec and of its optimize options, built on first use.

    Returns
    -------
    spec, options : jsonschema.Draft202012Validator
    """
    import jsonschema

    return (jsonschema.Draft202012Validator(SWEEP_SCHEMA),
            jsonschema.Draft202012Validator({"properties": {"options": OPTIMIZE_OPTIONS}}))


@dataclass
class SweepSpec:
    """A loaded sweep spec; ``lines`` maps key-path tuples of the spec to 1-based lines."""

    name: str
    path: Path | None
    bases: list
    kind: str | None
    options: dict
    sample: str
    samples: int | None
    seed: int
    timeout: float | None
    parameters: list
    figures: list | None
    threshold: str | None
    raw: dict = field(default_factory=dict)
    lines: dict = field(default_factory=dict)

    def fail(self, message, key_path=()):
        """Raise a TaskError located at ``key_path`` of this spec.

        Parameters
        ----------
        message : str
        key_path : tuple of str and int
            Keys and list indices from the spec's top, e.g. ``("parameters", 0, "key")``; its line is
            looked up in ``lines``.

        Raises
        ------
        TaskError
            Always.
        """
        raise located_error(message, self.path or "<sweep>", self.lines, key_path)


def is_sweep_data(data):
    """A parsed YAML document is a sweep spec (not a task file) when it has a top-level ``sweep`` key.

    Parameters
    ----------
    data : object
        The parsed document.

    Returns
    -------
    bool
    """
    return isinstance(data, dict) and "sweep" in data


def _explain(e):
    if e.validator == "additionalProperties":
        allowed = sorted(e.schema.get("properties", {}))
        extra = sorted(set(e.instance) - set(allowed), key=str)
        return f"unknown key(s) {extra}; allowed keys are {allowed}"
    if e.validator == "oneOf" and all(list(sub) == ["required"] for sub in e.validator_value):
        keys = [sub["required"][0] for sub in e.validator_value]
        return f"give exactly one of {keys}"
    if e.validator == "pattern" and e.schema.get("pattern") == KEY_PATH_RE:
        return (f"{e.instance!r} is not a key path (names joined by '.', list items as [0] or [*], "
                f"e.g. contacts[*].mu_t)")
    if e.validator == "pattern" and e.schema.get("pattern") == KIND_RE:
        return f"{e.instance!r} is not a job kind: one of {list(KINDS)} or 'module:function'"
    if e.validator in ("oneOf", "anyOf") and e.context:
        from jsonschema.exceptions import best_match

        return best_match(e.context).message
    return e.message


def validate_sweep(data, source, lines):
    """Schema validation of a sweep spec; one TaskError listing every breach with its line.  The options of
    kind optimize are checked against the task file's optimizer keys (a typo or an unknown solver is refused
    here, not in every job).

    Parameters
    ----------
    data : dict
        The parsed spec; its ``options`` are checked too when ``kind`` is optimize.
    source : str
        The spec's file name, at the head of the error.
    lines : dict
        Key-path tuples to 1-based lines: each breach is listed at the line of its key.

    Raises
    ------
    TaskError
        Listing every breach.
    """
    spec_validator, options_validator = sweep_validators()
    validate(data, source, lines, spec_validator, _explain)
    if data.get("kind") == "optimize":
        validate(data, source, lines, options_validator, _explain)


def load_sweep_text(text, path=None):
    """Parse and validate a sweep spec; the cross-key checks (random needs samples, ...) too.

    Parameters
    ----------
    text : str
        The spec's YAML.
    path : str or Path or None
        Where it was read from (None: ``<sweep>`` in the messages).

    Returns
    -------
    SweepSpec
        The whole spec checked, its jobs not yet expanded.

    Raises
    ------
    TaskError
        When the text is not YAML or not a mapping, listing every schema breach with its line, or at the
        key and line of the first cross-key breach.
    """
    source = str(path) if path else "<sweep>"
    data, lines = load_yaml_with_lines(text, source)
    if not isinstance(data, dict):
        raise TaskError("a sweep spec is a mapping of keys (sweep, base, parameters, ...)", source, None, 1)
    return sweep_from_data(data, Path(path) if path else None, lines)


def sweep_from_data(data, path, lines):
    """A SweepSpec from a parsed spec: schema, cross-key checks, the size limit, the counted options.

    Parameters
    ----------
    data : dict
        The parsed spec, not yet validated.
    path : Path or None
        Where it was read from, kept in the SweepSpec (None: ``<sweep>`` in the messages).
    lines : dict
        Key-path tuples to 1-based lines, kept in the SweepSpec so that later breaches name their line too.

    Returns
    -------
    SweepSpec
        Its ``options`` with ``workers`` capped by the machine's cores (:func:`counted_options`).

    Raises
    ------
    TaskError
        On a schema breach, a key swept twice, grid and random keys mixed, random without ``samples``, a
        range with low > high, too many jobs, or a ``summary.threshold`` that is not a swept key.
    """
    validate_sweep(data, str(path) if path else "<sweep>", lines)
    bases = data["base"] if isinstance(data["base"], list) else [data["base"]]
    spec = SweepSpec(
        name=data["sweep"], path=path, bases=bases, kind=data.get("kind"), options=data.get("options", {}),
        sample=data.get("sample", "grid"), samples=data.get("samples"), seed=data.get("seed", 0),
        timeout=data.get("timeout"), parameters=data.get("parameters", []),
        figures=data.get("summary", {}).get("figures"), threshold=data.get("summary", {}).get("threshold"),
        raw=data, lines=lines,
    )
    keys = [p["key"] for p in spec.parameters]
    for i, k in enumerate(keys):
        if k in keys[:i]:
            spec.fail(f"the key {k!r} is swept twice (first as parameters[{keys.index(k)}])", ("parameters", i, "key"))
    if spec.sample == "grid":
        if "samples" in data:
            spec.fail("'samples' belongs to sample: random; a grid runs every combination", ("samples",))
        for i, p in enumerate(spec.parameters):
            for k in ("uniform", "integers"):
                if k in p:
                    spec.fail(f"'{k}' draws random values: use it with sample: random, or give 'values' / "
                              f"'linspace' for a grid", ("parameters", i, k))
    else:
        if spec.samples is None:
            spec.fail("sample: random needs 'samples' (how many jobs to draw)", ("sample",))
        for i, p in enumerate(spec.parameters):
            if "linspace" in p:
                spec.fail("'linspace' is a grid axis: with sample: random give 'uniform', 'integers' or 'values' "
                          "(drawn from)", ("parameters", i, "linspace"))
    for i, p in enumerate(spec.parameters):
        for k in ("uniform", "integers"):
            if k in p and p[k][0] > p[k][1]:
                spec.fail(f"{k} [low, high] needs low <= high, got {p[k]}", ("parameters", i, k))
    check_size(spec)
    spec.options = counted_options(spec)
    if spec.threshold is not None and spec.threshold not in keys:
        spec.fail(f"summary.threshold {spec.threshold!r} is not one of the swept keys {keys}", ("summary", "threshold"))
    return spec


def check_size(spec):
    """Refuse, before it is expanded, a sweep of more than ``limits.MAX_SWEEP_JOBS`` jobs (its size stated).

    Parameters
    ----------
    spec : SweepSpec
        Bases times the grid axes' lengths (grid) or times ``samples`` (random) is its size.

    Raises
    ------
    TaskError
        Located at the longest axis (grid) or at ``samples``.
    """
    if spec.sample == "grid":
        axes = [len(p["values"]) if "values" in p else p["linspace"][2] for p in spec.parameters]
        where = ("parameters", max(range(len(axes)), key=axes.__getitem__)) if axes else ("base",)
    else:
        axes, where = [spec.samples], ("samples",)
    size = len(spec.bases) * math.prod(axes)
    if size > limits.MAX_SWEEP_JOBS:
        parts = " x ".join(str(a) for a in [len(spec.bases)] + axes)
        axes_are = "grid axes" if spec.sample == "grid" else "samples"
        spec.fail(f"the sweep expands to {size} jobs ({parts}: bases x {axes_are}); "
                  f"at most {limits.MAX_SWEEP_JOBS} jobs in one sweep", where)


def counted_options(spec):
    """The spec's options with ``workers`` capped by the machine's cores (as the task file's ``optimizer.hj``).

    Parameters
    ----------
    spec : SweepSpec

    Returns
    -------
    dict
        A copy of ``spec.options``.
    """
    out = dict(spec.options)
    workers = out.get("workers")
    if isinstance(workers, int) and not isinstance(workers, bool) and workers > limits.max_workers():
        out["workers"] = limits.max_workers()
    return out


KEY_TOKEN_RE = re.compile(r"\.?([A-Za-z_]\w*)|\[(\d+|\*)\]")


def parse_key_path(key):
    """``'contacts[*].mu_t'`` -> ``['contacts', '*', 'mu_t']`` (ints for list indices).

    Parameters
    ----------
    key : str
        A dotted key path with ``[i]`` or ``[*]`` selectors.

    Returns
    -------
    list of str and int

    Raises
    ------
    ValueError
        When ``key`` is not a key path.
    """
    out, pos = [], 0
    for m in KEY_TOKEN_RE.finditer(key):
        if m.start() != pos:
            raise ValueError(f"{key!r} is not a key path")
        name, index = m.groups()
        out.append(name if name is not None else ("*" if index == "*" else int(index)))
        pos = m.end()
    if pos != len(key) or not out:
        raise ValueError(f"{key!r} is not a key path")
    return out
