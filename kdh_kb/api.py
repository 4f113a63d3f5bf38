"""The public Python API: ``import kdh_kb as kb``.

Every function takes a :class:`~kdh_kb.io.taskfile.Task` or a task file's path or a bundled task's name
(``"peg_in_hole"`` works from any folder) and returns a typed result that holds the same JSON document
as the matching ``kdh-plan ... --json`` command (``result.document``, ``result.to_json()``).

>>> import kdh_kb as kb
>>> task = kb.load_task("peg_in_hole")
>>> plan = kb.plan(task)
>>> plan.success, len(plan.lam)
(True, 3)

Errors: a user's mistake raises :class:`~kdh_kb.errors.TaskError` (file, line, key path), every other
deliberate failure a subclass of :class:`~kdh_kb.errors.KdhError`; both are importable from ``kdh_kb``.
A method that ran and found no answer does not raise: its result has ``success`` False and a ``verdict``.
The work functions run with one BLAS thread (small matrices: :mod:`kdh_kb.threads`) unless the environment sets one.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from kdh_kb.documents.contract import dumps, jsonable
from kdh_kb.io.taskfile import Task
from kdh_kb.io.taskfile import load_task as _load_task_file
from kdh_kb.resources import bundled_tasks, find_task
from kdh_kb.threads import one_blas_thread

__all__ = [
    "BatchResult", "ForcesResult", "GraspResult", "OptimizeResult", "PlanResult", "Result", "SimulateResult",
    "batch", "compare", "forces", "grasp", "list_tasks", "load_task", "optimize", "plan", "plot", "simulate",
]


# ------------------------------------------------------------------------------------------------
# results
@dataclass
class Result:
    """A command's answer: its JSON document (``document``) and the task it was computed on.

    ``result["key"]`` reads the document; ``to_json()`` gives the exact text of ``kdh-plan ... --json``."""

    task: Task = field(repr=False)
    document: dict = field(repr=False)

    @property
    def success(self) -> bool:
        """True when the method found an answer that passed the checks made outside it."""
        return bool(self.document.get("success", True))

    def __getitem__(self, key):
        return self.document[key]

    def to_json(self) -> str:
        """The document as JSON text (inf and NaN written as null), as the command's ``--json`` prints it.

        Returns
        -------
        str
        """
        return dumps(self.document)

    def to_dict(self) -> dict:
        """The document as plain JSON types (lists, floats, None for inf).

        Returns
        -------
        dict
        """
        return jsonable(self.document)


class _Entry:
    """A read-only attribute of a result: ``convert(document[key])``; with ``optional``, a key the
    document leaves out reads as ``convert(None)``."""

    def __init__(self, key, convert=lambda value: value, optional=False):
        self.key, self.convert, self.optional = key, convert, optional

    def __get__(self, result, owner=None):
        if result is None:
            return self
        return self.convert(result.document.get(self.key) if self.optional else result.document[self.key])


def _floats(value):
    return np.asarray(value, float)


class GraspResult(Result):
    """``kb.grasp``: contacts, frames, joint angles, grip matrix G, null matrix N, ndim.

    Attributes
    ----------
    G : (6, m) array
        The grip matrix.
    N : (m, ndim) array
        The null matrix of G.
    ndim : int
        The dimension of the internal-force space.
    """

    G = _Entry("grip_matrix", _floats)
    N = _Entry("null_matrix", _floats)
    ndim = _Entry("ndim", int)


class PlanResult(GraspResult):
    """``kb.plan``: the section 5 rule-based planner's lambda, stability interval, Psi, Omega, verdict.

    Attributes
    ----------
    lam : (ndim,) array
        The planned internal force lambda, in the task's force unit.
    stability_interval : tuple of two floats
        (low, high) of the stability interval, force unit.
    psi : float
        Stability Psi: the smallest margin over the force-area vertices, force unit.
    verdict : str
        In words: why the plan holds, or which rule, vertex, contact and constraint fail.
    explanation : list of str
        The chain of decisions (only when planned with ``explain=True``).
    """

    lam = _Entry("lambda", _floats)
    stability_interval = _Entry("stability_interval", lambda v: (float(v[0]), float(v[1])))
    psi = _Entry("psi", float)
    verdict = _Entry("verdict", lambda v: v or "", optional=True)
    explanation = _Entry("explanation", lambda v: list(v or []), optional=True)


class OptimizeResult(GraspResult):
    """``kb.optimize``: the section 6 optimum (LP, SOCP, Hooke-Jeeves, parallel Hooke-Jeeves).

    Attributes
    ----------
    lam : (ndim,) or (K, ndim) array
        lambda (robust mode, or per vertex in per-vertex mode), force unit.
    value : float
        The objective's value at lambda.
    solver : str
        The solver that ran: lp, socp, hooke-jeeves or parallel-hooke-jeeves.
    verdict : str
        The solver's message: the optimum's certificate, or the constraints that cannot be met together.
    checks : dict
        Checks outside the solver: worst exact-cone margin, largest normal force, torque ratio, equilibrium.
    """

    lam = _Entry("lambda", _floats)
    value = _Entry("value", float)
    solver = _Entry("solver")
    verdict = _Entry("message", lambda v: v or "", optional=True)
    checks = _Entry("checks", dict)


class SimulateResult(GraspResult):
    """``kb.simulate``: the task's motions step by step (``steps``), ``events`` and ``moves``.

    Attributes
    ----------
    steps : list of dict
        One per motion step: time, move, object pose, joint angles, contact forces, margins.
    events : list of dict
        What happened along the way (a sensor stop, a slipping contact, a step without forces), in words.
    moves : list of dict
        One per move: name, type, steps run and what ended it.
    """

    steps = _Entry("steps")
    events = _Entry("events")
    moves = _Entry("moves")

    @property
    def success(self) -> bool:
        """True when no event stopped the motion and every step had its forces."""
        if "success" in self.document:
            return bool(self.document["success"])
        return not any(e["stop"] or e["kind"] == "no_forces" for e in self.events)


@dataclass
class ForcesResult(GraspResult):
    """``kb.forces``: the force area regenerated by the peg-in-hole simulator from the tolerances."""

    wrenches: np.ndarray = field(default=None, repr=False)
    mode: str = "hull"

    @property
    def vertices(self) -> np.ndarray:
        """The new force area's vertices, shape (K, 6): (fx, fy, fz, mx, my, mz) in the object frame."""
        return np.asarray(self.document["force_area"]["vertices"], float)

    def write_task(self, path) -> Path:
        """Write the task file with this force area (every other key and comment kept).

        Parameters
        ----------
        path : str or Path

        Returns
        -------
        Path
            The file written.
        """
        from kdh_kb.documents.forces import write_task

        return write_task(self.task, self.wrenches, self.mode, path)


@dataclass
class BatchResult:
    """``kb.batch``: the job counts and the results file (JSON lines, one record per job)."""

    out: Path
    counts: dict

    @property
    def success(self) -> bool:
        """True when every job ran without error or time-out."""
        return self.counts.get("error", 0) == 0 and self.counts.get("timeout", 0) == 0

    def records(self) -> list:
        """Every record of the results file.

        Returns
        -------
        list of dict
            One per job: params, hash, status, time, document.
        """
        from kdh_kb.batch.results import read_records

        return read_records(self.out)

    def to_json(self) -> str:
        """The results file's path and the job counts as JSON text.

        Returns
        -------
        str
        """
        return dumps({"out": str(self.out), "counts": self.counts})


# ------------------------------------------------------------------------------------------------
# functions
def load_task(name_or_path) -> Task:
    """Read, validate and build a task file, or a bundled task by name (``"peg_in_hole"``) from any folder.

    Parameters
    ----------
    name_or_path : Task, str or Path
        A task (returned as it is), a task file or a bundled task's name.

    Returns
    -------
    Task

    Raises
    ------
    TaskError
        The file cannot be read or is not a valid task (names the file, the line and the key path); an
        unknown bundled name lists the nearest ones.
    """
    if isinstance(name_or_path, Task):
        return name_or_path
    return _load_task_file(find_task(name_or_path))


def list_tasks() -> dict:
    """``{name: one-line description}`` of the bundled tasks and sweep specs (as ``kdh-plan tasks``).

    Returns
    -------
    dict of str to str
    """
    return bundled_tasks()


def _result(command, result_type, task, **options):
    """``result_type`` holding the document of ``command`` (documents.collect.COMMANDS) for ``task``."""
    from kdh_kb.documents.collect import COMMANDS, document_function

    _, module, func = next(c for c in COMMANDS if c[0] == command)
    task = load_task(task)
    return result_type(task, document_function(module, func)(task, **options))


def grasp(task) -> GraspResult:
    """Contacts and frames, joint angles by inverse kinematics, G, N, ndim, f_p and its torques.

    Parameters
    ----------
    task : Task, str or Path
        A task, a task file or a bundled task's name.

    Returns
    -------
    GraspResult
    """
    return _result("grasp", GraspResult, task)


@one_blas_thread()
def plan(task, *, explain=False, trace=None, allow_rules=False) -> PlanResult:
    """The section 5 rule-based planner (Rules 1-5 in CLIPS) on the task's force area.

    Parameters
    ----------
    task : Task, str or Path
        A task, a task file or a bundled task's name.
    explain : bool
        Record the chain of decisions (``result.explanation``).
    trace : str or Path, optional
        Write the rule firings and fact changes to this file.
    allow_rules : bool
        Load the task's own rule files (key ``rules``; CLIPS can run system commands).

    Returns
    -------
    PlanResult
    """
    return _result("plan", PlanResult, task, explain=explain, trace=trace, allow_rules=allow_rules)


@one_blas_thread()
def optimize(task, solver=None, **options) -> OptimizeResult:
    """The section 6 grasp force optimisation.

    Parameters
    ----------
    task : Task, str or Path
        A task, a task file or a bundled task's name.
    solver : {"lp", "socp", "hooke-jeeves", "parallel-hooke-jeeves"}, optional
        Default the task's ``optimizer.solver``, else ``lp``.
    **options
        The task's ``optimizer`` keys, overriding it: ``objective`` ("margin", "min-max-normal",
        "min-sum-normal"), ``distance`` ("geometric", "literal", "force"), ``pyramid`` ("inscribed",
        "circumscribed"), ``mode`` ("robust", "per-vertex"), ``torque_limits``, ``lexicographic``,
        Hooke-Jeeves' ``step``, ``tol``, ``max_iter``, ``starts``, ``workers``, ``seed``, ``start``.

    Returns
    -------
    OptimizeResult
    """
    from kdh_kb.documents.optimize import optimize_run

    task = load_task(task)
    doc, _ = optimize_run(task, solver=solver, **options)
    return OptimizeResult(task, doc)


@one_blas_thread()
def compare(task, *, allow_rules=False) -> list:
    """One row (a dict) per method on the same task: the section 5 planner, Hooke-Jeeves, LP, SOCP.

    Parameters
    ----------
    task : Task, str or Path
        A task, a task file or a bundled task's name.
    allow_rules : bool
        Let the planner load the task's own rule files.

    Returns
    -------
    list of dict
        Method, success, lambda, quality figures, time, note.
    """
    from kdh_kb.documents.optimize import compare_rows

    return compare_rows(load_task(task), allow_rules=allow_rules)


@one_blas_thread()
def simulate(task, *, planner="optimizer", forces=True, kinematics="rolling") -> SimulateResult:
    """The task's ``motions`` with rolling fingertips (section 3) and the grasp forces at every step.

    Parameters
    ----------
    task : Task, str or Path
        A task, a task file or a bundled task's name.
    planner : {"optimizer", "rules"}
        The section 6 optimiser or the section 5 planner at every step.
    forces : bool
        False for kinematics only.
    kinematics : {"rolling", "ik"}
        RK4 of section 3.3, or the simple method without rolling.

    Returns
    -------
    SimulateResult
    """
    return _result("simulate", SimulateResult, task, planner=planner, forces=forces, kinematics=kinematics)


@one_blas_thread()
def forces(task, *, vertices="hull") -> ForcesResult:
    """The task force area from the tolerances by the peg-in-hole force simulator (section 7).

    ``result.write_task(path)`` writes a task file with it.

    Parameters
    ----------
    task : Task, str or Path
        A task with ``tolerances`` and ``simulator`` sections.
    vertices : {"hull", "box"}
        The simulated wrenches' convex hull, or their bounding box (64 vertices).

    Returns
    -------
    ForcesResult
    """
    from kdh_kb.documents.forces import forces_document

    task = load_task(task)
    doc, W = forces_document(task, vertices)
    return ForcesResult(task, doc, wrenches=W, mode=vertices)


def plot(task, result=None, out="out/pictures", *, report=False, fmt="png", animate=True) -> list:
    """Draw pictures into ``out``; returns the files written.

    With a ``result`` (of plan, optimize, simulate, forces or grasp), its pictures; without one, every
    command's pictures as ``kdh-plan plot`` makes them, and with ``report=True`` one self-contained HTML
    report as well.  Needs the ``plot`` extra (``pip install "kdh_kb[plot]"``).

    Parameters
    ----------
    task : Task, str or Path
        A task, a task file or a bundled task's name.
    result : Result, optional
        Draw only this result's pictures.
    out : str or Path
        The folder.
    report : bool
        Also write one self-contained HTML report.
    fmt : {"png", "svg"}
        Picture format.
    animate : bool
        Also write the motion's GIF (simulate).

    Returns
    -------
    list of Path
    """
    from kdh_kb.documents.collect import collect_documents
    from kdh_kb.viz.plots import plot_document, require_matplotlib
    from kdh_kb.viz.report import write_report

    require_matplotlib()
    task = load_task(task)
    if result is not None:
        command = result.document.get("command") or "grasp"
        docs, notes = [(command, result.document)], []
    else:
        docs, notes = collect_documents(task)
    paths, sections = [], []
    for command, doc in docs:
        pictures = []
        paths += plot_document(task, doc, out, command, fmt=fmt, animate=animate, collect=pictures)
        sections.append({"command": command, "doc": doc, "pictures": pictures})
    if report:
        from kdh_kb.documents.optimize import compare_rows

        paths.append(write_report(Path(out) / f"{task.name}_report.html", task.name, sections, notes=notes,
                                  compare=compare_rows(task)))
    return paths


@one_blas_thread()
def batch(inputs, out, *, kind=None, jobs=None, resume=False, overwrite=False, progress=False) -> BatchResult:
    """Run sweep specs and task files as jobs (``kdh-plan batch``); records go to ``out`` (JSON lines).

    Parameters
    ----------
    inputs : str, Path or list of them
        Sweep specs (top-level ``sweep``) and task files.
    out : str or Path
        The results file.
    kind : {"grasp", "plan", "optimize", "simulate"}, optional
        Default the spec's kind, else plan.
    jobs : int, optional
        Worker processes (default the number of CPUs; 0 runs in this process).
    resume, overwrite : bool
        Skip the jobs already recorded ok, or start ``out`` afresh.
    progress : bool
        A progress bar (or lines) on stderr.

    Returns
    -------
    BatchResult
    """
    from kdh_kb.batch.jobs import load_jobs
    from kdh_kb.batch.run import run_batch

    inputs = [inputs] if isinstance(inputs, (str, Path)) else list(inputs)
    job_list, _ = load_jobs([str(find_task(p)) for p in inputs], kind=kind)
    counts = run_batch(job_list, out, workers=jobs, resume=resume, overwrite=overwrite, progress=progress)
    return BatchResult(Path(out), counts)
