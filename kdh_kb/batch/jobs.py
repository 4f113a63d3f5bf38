"""Batch jobs: content hashes, job kinds, sweep expansion, job loading (key paths: ``keys.py``).

A *job* is one task (a base task file with some keys changed) and one document function (its *kind*:
grasp, plan, optimize, simulate or ``module:function``).  Jobs are plain dicts so that they pickle and
travel as JSON::

    {"index", "hash", "kind", "options", "data" (the task data), "path" (base task file),
     "params" ({key path: value}), "source" (the spec or task file given)}
"""
from __future__ import annotations

import copy
import hashlib
import importlib
import inspect
import itertools
import json
from pathlib import Path

import numpy as np

from kdh_kb import __version__
from kdh_kb.batch.base import (  # noqa: F401  (part of this module's interface)
    KIND_FUNCTIONS,
    BatchError,
    BatchInterrupted,
    time_limit,
)
from kdh_kb.batch.checked import check_task_data
from kdh_kb.batch.keys import get_key, non_finite, set_key  # noqa: F401  (part of this module's interface)
from kdh_kb.documents.contract import jsonable
from kdh_kb.errors import TaskError
from kdh_kb.io.sweep import is_sweep_data, parse_key_path, sweep_from_data
from kdh_kb.io.taskfile import (
    load_task_text,
    load_yaml_with_lines,
    read_source,
    validate,
)
from kdh_kb.resources import find_task

# ------------------------------------------------------------------------------------------------
# what a file may ask for: finite numbers, no code and no output files without the command line's consent
OUTPUT_OPTIONS = ("trace",)        # options that name a file to write: the command line's, never a file's


def check_consent(kind, options, fail, *, allow_code=False, allow_rules=False):
    """Refuse what a spec may not decide alone: code it names (``module:function`` kinds, without
    ``--allow-code``), rule files (``allow_rules``, without ``--allow-rules``), files to write
    (``trace``), non-finite numbers in the options.  Runs before the kind's module is imported.

    Parameters
    ----------
    kind : str
    options : dict
    fail : callable
        ``fail(message, key_path)`` raises.
    allow_code, allow_rules : bool
        The command line's consent.
    """
    if kind not in KIND_FUNCTIONS and not allow_code:
        fail(f"the job kind {kind!r} imports and runs Python code that the file names; pass --allow-code "
             f"on the command line to allow it", ("kind",))
    if options.get("allow_rules") and not allow_rules:
        fail("'allow_rules' would load the tasks' rule files (CLIPS rules can run system commands); rule "
             "files load only with the command line's --allow-rules", ("options", "allow_rules"))
    for name in OUTPUT_OPTIONS:
        if name in options:
            fail(f"the option {name!r} names a file to write; files are written only where the command line "
                 f"says (e.g. kdh-plan plan TASK --trace FILE)", ("options", name))
    where = non_finite(options)
    if where is not None:
        fail("a number in the options is not finite (NaN or infinity)", ("options", *where))


# ------------------------------------------------------------------------------------------------
# jobs and their hashes
def canonical_json(x):
    """Compact JSON with sorted keys (the text hashes and groupings compare).

    Parameters
    ----------
    x : object

    Returns
    -------
    str
    """
    return json.dumps(jsonable(x), sort_keys=True, separators=(",", ":"), allow_nan=False)


def job_hash(kind, options, data):
    """SHA-256 of everything that decides a job's result: kind, options, the task data, the code version.

    The base file's path is left out on purpose: the same task content is the same job wherever the
    file lives (so results move between machines).

    Parameters
    ----------
    kind : str
    options : dict
    data : dict

    Returns
    -------
    str
        64 hex digits.
    """
    payload = canonical_json({"kind": kind, "options": options, "task": data, "kdh_kb": __version__})
    return hashlib.sha256(payload.encode()).hexdigest()


def resolve_kind(kind):
    """The document function of a job kind (imported lazily: the plan/optimize/simulate modules are
    optional here).

    Parameters
    ----------
    kind : str
        grasp, plan, optimize, simulate or ``module:function``.

    Returns
    -------
    callable

    Raises
    ------
    BatchError
        An unknown kind, a module that cannot be imported, no such function.
    """
    if kind in KIND_FUNCTIONS:
        module, name = KIND_FUNCTIONS[kind]
    elif ":" in kind:
        module, name = kind.split(":", 1)
    else:
        raise BatchError(f"unknown job kind {kind!r}: one of {list(KIND_FUNCTIONS)} or 'module:function'")
    try:
        mod = importlib.import_module(module)
    except ImportError as exc:
        raise BatchError(f"job kind {kind!r} needs the module {module}, which cannot be imported ({exc})") from None
    fn = getattr(mod, name, None)
    if not callable(fn):
        raise BatchError(f"job kind {kind!r}: the module {module} has no function {name}()")
    return fn


def check_options(kind, options, fail):
    """Refuse options the kind's document function does not take (a typo would fail every job).

    Parameters
    ----------
    kind : str
    options : dict
    fail : callable
        ``fail(message)`` raises.
    """
    fn = resolve_kind(kind)
    params = inspect.signature(fn).parameters.values()
    if any(p.kind == p.VAR_KEYWORD for p in params):
        return
    allowed = [p.name for p in params if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)][1:]
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        fail(f"job kind {kind!r} takes no option(s) {unknown}; its options are {allowed}")


def read_yaml(path):
    """A YAML file read with the line of every key.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    text : str
    data : object
    lines : dict
        Key path -> line number.
    """
    text = read_source(path, "file")
    data, lines = load_yaml_with_lines(text, str(path))
    return text, data, lines


def _base_path(spec, base):
    """A base task named in a spec: relative to the spec's folder, else a bundled task by name."""
    p = Path(base)
    if not p.is_absolute() and spec.path is not None and (spec.path.parent / p).exists():
        return spec.path.parent / p
    return find_task(base)


def parameter_axes(spec):
    """The values of each parameter of a grid sweep (``values`` or ``linspace``), in spec order.

    Parameters
    ----------
    spec : SweepSpec

    Returns
    -------
    list of list
    """
    axes = []
    for p in spec.parameters:
        if "values" in p:
            axes.append(list(p["values"]))
        else:
            lo, hi, num = p["linspace"]
            axes.append([float(f"{v:.12g}") for v in np.linspace(lo, hi, num)])   # 0.04, not 0.039999999999999994
    return axes


def random_points(spec):
    """``samples`` parameter points drawn with ``numpy.random.default_rng(seed)``: reproducible anywhere.

    Parameters
    ----------
    spec : SweepSpec

    Returns
    -------
    list of tuple
        One value per parameter, in spec order.
    """
    rng = np.random.default_rng(spec.seed)
    cols = []
    for p in spec.parameters:
        if "uniform" in p:
            cols.append([float(v) for v in rng.uniform(p["uniform"][0], p["uniform"][1], spec.samples)])
        elif "integers" in p:
            cols.append([int(v) for v in rng.integers(p["integers"][0], p["integers"][1], spec.samples,
                                                       endpoint=True)])
        else:
            vals = p["values"]
            cols.append([copy.deepcopy(vals[int(k)]) for k in rng.integers(0, len(vals), spec.samples)])
    return [tuple(c[s] for c in cols) for s in range(spec.samples)]


def expand_sweep(spec, kind=None, options=None, *, allow_code=False, allow_rules=False):
    """The jobs of a sweep spec: every base task x every parameter point (grid or random sample).

    Each (parameter, value) is checked against the task schema so that a bad value is reported at its
    spec line, before any job runs: each distinct value alone on the base task, or, when that would be
    more checks than jobs (a random sample), each job's task whole and only a failing job's values
    alone.  Geometry (an unreachable contact) is left to the job.  What the spec may not decide alone
    (``check_consent``) and non-finite numbers are refused first.

    Parameters
    ----------
    spec : SweepSpec
    kind : str or None
        Overrides the spec's kind (default plan); ``options`` (dict or None) its options.
    options : dict or None
    allow_code, allow_rules : bool

    Returns
    -------
    list of dict
        Jobs without ``index`` and ``hash`` (``load_jobs`` adds them).
    """
    kind = kind or spec.kind or "plan"
    options = spec.options if options is None else options
    check_consent(kind, options, spec.fail, allow_code=allow_code, allow_rules=allow_rules)
    check_options(kind, options, lambda msg: spec.fail(msg, ("options",) if "options" in spec.raw else ("kind",)))
    keys = [p["key"] for p in spec.parameters]
    tokens = [parse_key_path(k) for k in keys]
    points = list(itertools.product(*parameter_axes(spec))) if spec.sample == "grid" else random_points(spec)
    jobs = []
    for b, base in enumerate(spec.bases):
        path = _base_path(spec, base)
        where_base = ("base", b) if isinstance(spec.raw["base"], list) else ("base",)
        try:
            text, data0, lines0 = read_yaml(path)
            load_task_text(text, path)          # the base itself must be a valid task
        except TaskError as exc:
            spec.fail(f"base task {base!r} cannot be used: {exc}", where_base)
        per_value = _distinct_values(points) <= len(points)
        checked = set()
        for point in points:
            data = copy.deepcopy(data0)
            for i, (tok, value) in enumerate(zip(tokens, point)):
                try:
                    set_key(data, tok, value)
                except KeyError as exc:
                    spec.fail(f"key {keys[i]!r} does not fit the base task {base!r}: {exc.args[0]}",
                              ("parameters", i, "key"))
            if per_value:
                _check_each_value(spec, data0, path, tokens, point, checked)
            else:
                _check_job(spec, data0, data, path, tokens, point)
            job = {"kind": kind, "options": options, "data": data, "path": str(path),
                   "params": dict(zip(keys, point)), "source": str(spec.path or "<sweep>")}
            if spec.timeout is not None:
                job["timeout"] = spec.timeout
            jobs.append(job)
    return jobs


def _distinct_values(points):
    return len({(i, canonical_json(v)) for point in points for i, v in enumerate(point)})


def _check_each_value(spec, data0, path, tokens, point, checked=None):
    """The schema check of each value of ``point`` alone on the base task (each (parameter, value) once
    when ``checked`` is a set): a value that makes an invalid task is refused at its spec line."""
    for i, (tok, value) in enumerate(zip(tokens, point)):
        marker = (i, canonical_json(value))
        if checked is not None:
            if marker in checked:
                continue
            checked.add(marker)
        try:
            validate(set_key(copy.deepcopy(data0), tok, value), str(path), {})
        except TaskError as exc:
            p = spec.parameters[i]
            source = next(k for k in ("values", "linspace", "uniform", "integers") if k in p)
            spec.fail(f"the value {value!r} for {p['key']!r} makes an invalid task: {exc}",
                      ("parameters", i, source))


def _check_job(spec, data0, data, path, tokens, point):
    """The schema check of one job's task whole (fewer checks than one per value when nearly every value
    is new, as in a random sample); only if it fails are its values checked alone, to name the one at
    fault.  A job whose values are each valid alone is left to fail by itself, as with ``_check_each_value``."""
    try:
        check_task_data(data, str(path))            # the sections the base shares checked once
    except TaskError:
        _check_each_value(spec, data0, path, tokens, point)


def task_job(path, kind="plan", options=None):
    """The job of one plain task file (no sweep).

    Parameters
    ----------
    path : str or Path
    kind : str
    options : dict or None

    Returns
    -------
    dict
    """
    text, data, lines = read_yaml(path)
    load_task_text(text, path)
    return {"kind": kind, "options": options or {}, "data": data, "path": str(path), "params": {},
            "source": str(path)}


def load_jobs(inputs, kind=None, options=None, *, allow_code=False, allow_rules=False):
    """Jobs from sweep specs and task files (a file with a top-level ``sweep`` key is a spec).

    Parameters
    ----------
    inputs : list of str or Path
        Files, or bundled task names.
    kind : str or None
        The job kind for every input (None: a spec's own, else plan).
    options : dict or None
        Options for every job (None: a spec's own).
    allow_code : bool
        ``module:function`` kinds may run (the command line's ``--allow-code``).
    allow_rules : bool
        Plan jobs load their tasks' rule files (``--allow-rules``), whatever a spec says.

    Returns
    -------
    jobs : list of dict
        With their ``index`` (order of expansion) and ``hash``; a job that appears twice is kept once.
    specs : list of SweepSpec
    """
    jobs, specs = [], []
    for item in inputs:
        path = find_task(item)
        text, data, lines = read_yaml(path)
        if is_sweep_data(data):
            spec = sweep_from_data(data, Path(path), lines)
            specs.append(spec)
            jobs.extend(expand_sweep(spec, kind, options, allow_code=allow_code, allow_rules=allow_rules))
        else:
            k = kind or "plan"

            def fail(msg, key_path=None):
                raise BatchError(f"{msg} (job kind and options from the command line or the caller)")
            check_consent(k, options or {}, fail, allow_code=allow_code, allow_rules=allow_rules)
            check_options(k, options or {}, fail)
            jobs.append(task_job(path, k, options))
    if allow_rules:
        for job in jobs:
            if "allow_rules" in inspect.signature(resolve_kind(job["kind"])).parameters:
                job["options"] = {**job["options"], "allow_rules": True}
    seen, out = set(), []
    for job in jobs:
        job["hash"] = job_hash(job["kind"], job["options"], job["data"])
        if job["hash"] not in seen:
            seen.add(job["hash"])
            job["index"] = len(out)
            out.append(job)
    return out, specs
