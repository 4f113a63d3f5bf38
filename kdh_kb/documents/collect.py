"""Every document of a task for ``kdh-plan plot`` and the HTML report.

Runs every command on the task -- grasp always; forces, plan, optimize and simulate when the task gives
them what they need -- and says why a command was skipped.
``lambda_document`` gives the forces of a given internal force (e.g. the paper's result on our peg).
"""
from __future__ import annotations

import importlib

from kdh_kb.errors import KdhError

# (command, module, document function), imported when a task's documents are collected
COMMANDS = [
    ("grasp", "kdh_kb.documents.grasp", "grasp_document"),
    ("forces", "kdh_kb.documents.forces", "forces_document"),
    ("plan", "kdh_kb.documents.plan", "plan_document"),
    ("optimize", "kdh_kb.documents.optimize", "optimize_document"),
    ("simulate", "kdh_kb.documents.simulate", "simulate_document"),
]


def document_function(module, func):
    """The document function of a command module.

    Parameters
    ----------
    module : str
        The module's dotted name (``kdh_kb.documents.plan``).
    func : str
        The function's name in it.

    Returns
    -------
    callable
        ``func(task, ...) -> dict`` (or a (dict, result) pair).
    """
    return getattr(importlib.import_module(module), func)


def lambda_document(task, lam):
    """The grasp document plus the contact forces f = f_p + N lambda of a given internal force, per vertex.

    Parameters
    ----------
    task : Task
    lam : (ndim,) array_like
        The internal force lambda, finite (the peg: mN along the triangle's edges).

    Returns
    -------
    dict
        The grasp document with ``command`` ``lambda``, ``lambda``, ``contact_forces`` (per vertex, per
        contact), ``joint_torques`` (K, n_joints) and the largest ``equilibrium_residual``.

    Raises
    ------
    KdhError
        When ``lam`` has not ndim numbers or is not finite.
    """
    import numpy as np

    from kdh_kb.documents.contract import per_vertex_contact_forces
    from kdh_kb.documents.grasp import grasp_document

    g = task.grasp
    lam = np.asarray(lam, float)
    if lam.shape != (g.ndim,):
        raise KdhError(f"--lambda needs ndim = {g.ndim} numbers for this grasp ({g.null_kind} null basis), "
                       f"got {lam.size}")
    if not np.all(np.isfinite(lam)):
        raise KdhError(f"--lambda must be finite numbers, got {lam.tolist()}")
    F = g.contact_force(task.force_area.vertices, lam)
    doc = grasp_document(task)
    doc.update({"command": "lambda", "lambda": lam, "contact_forces": per_vertex_contact_forces(g, F),
                "joint_torques": g.joint_torques(F),
                "equilibrium_residual": float(np.abs(g.equilibrium_residual(F, task.force_area.vertices)).max())})
    return doc


def collect_documents(task, only=None, allow_rules=False):
    """[(command, doc)] for every command the task can run, and the notes on those skipped.
    ``allow_rules``: the plan may load the task's own rule files (as ``kdh-plan plan --allow-rules``).

    Parameters
    ----------
    task : Task
    only : collection of str or None
        The commands to run (None or empty: all of ``COMMANDS``).
    allow_rules : bool

    Returns
    -------
    docs : list of (str, dict)
        (command, document), in the order of ``COMMANDS``.
    notes : list of str
        One line per command skipped (no simulator section, or the command's KdhError).

    Raises
    ------
    KdhError
        The grasp document's: a task without a grasp has nothing to show.
    """
    docs, notes = [], []
    for command, module, func in COMMANDS:
        if only and command not in only:
            continue
        make = document_function(module, func)
        if command == "forces" and not task.simulator:
            notes.append("forces: skipped, the task has no simulator section (no insertion to simulate)")
            continue
        try:
            doc = make(task, allow_rules=True) if command == "plan" and allow_rules else make(task)
            if isinstance(doc, tuple):   # a (doc, result) pair: the document is the dict in it
                doc = next(d for d in doc if isinstance(d, dict))
            docs.append((command, doc))
        except KdhError as exc:
            if command == "grasp":
                raise
            notes.append(f"{command}: skipped, {exc}")
    return docs, notes


