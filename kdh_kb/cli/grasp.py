"""``kdh-plan validate TASK`` and ``kdh-plan grasp TASK [--json]``."""
from __future__ import annotations

import sys

import numpy as np

from kdh_kb.io import options
from kdh_kb.io.taskfile import load_task
from kdh_kb.resources import find_task


def register(sub):
    """Add ``kdh-plan validate`` and ``kdh-plan grasp`` to the command parsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-parsers; ``validate`` adds ``task``; ``grasp`` adds ``task`` and ``--json``.
    """
    p = sub.add_parser("validate", help="check a task file and report every problem with its line")
    p.add_argument("task", help=options.TASK_HELP)
    p.set_defaults(func=run_validate)
    p = sub.add_parser("grasp", help="contacts, frames, joint angles, G, N, ndim, f_p and its torques")
    p.add_argument("task", help=options.TASK_HELP)
    p.add_argument("--json", action="store_true", help="print the JSON contract document")
    p.set_defaults(func=run_grasp)


def checked_sections(task):
    """What loading the task checked beyond the grasp (the loader makes every check; this only names them).

    Parameters
    ----------
    task : Task

    Returns
    -------
    list of str
        Motions, simulator, rule files: those the task has.
    """
    checked = []
    if task.motions:
        checked.append(f"motions ({len(task.motions)} moves)")
    if task.simulator is not None and task.tolerances.given:
        checked.append("simulator")
    if task.rules:
        checked.append(f"rule files ({len(task.rules)}, found, not loaded)")
    return checked


def run_validate(args):
    """``kdh-plan validate``: load the task (every check is the loader's) and print one line on it.

    Parameters
    ----------
    args : argparse.Namespace
        ``task``.

    Returns
    -------
    int
        0 (a task that does not load raises its TaskError).
    """
    task = load_task(find_task(args.task))
    checked = checked_sections(task)
    g = task.grasp
    print(f"{task.path}: valid. {len(g.contacts)} contacts ({', '.join(c.model for c in g.contacts)}), "
          f"ndim = {g.ndim}, rank G = {g.rank}, {len(task.force_area.vertices)} force-area vertices"
          + (f"; {' and '.join(checked)} checked" if checked else ""))
    return 0


def run_grasp(args):
    """``kdh-plan grasp``: contacts, frames, joint angles, G, N and the equilibrium residual (or the document).

    Parameters
    ----------
    args : argparse.Namespace
        ``task``, ``json``.

    Returns
    -------
    int
        0; with ``--json``, 1 when the manipulation forces do not balance every vertex.
    """
    from kdh_kb.documents.contract import dumps
    from kdh_kb.documents.grasp import grasp_document

    task = load_task(find_task(args.task))
    doc = grasp_document(task)
    if args.json:
        print(dumps(doc))
        return 0 if doc.get("success", True) else 1
    g = task.grasp
    out = sys.stdout
    print(f"task {task.name}: {len(g.contacts)} contacts, rank G = {g.rank}, ndim = {g.ndim} "
          f"({g.null_kind} null basis)", file=out)
    for c in g.contacts:
        q = g.joint_angles_of(c)
        print(f"  contact {c.name} (finger {c.finger}, {c.model}, mu_t={c.mu_t:g}, f_max={c.f_max:g}): "
              f"at {np.round(c.r_oi_o, 3).tolist()}, normal {np.round(c.normal_o, 4).tolist()}, "
              f"q = {np.round(np.rad2deg(q), 2).tolist()} deg", file=out)
        if c.name in task.contact_offsets:
            print(f"    projected onto the mesh: the given point was {task.contact_offsets[c.name]:+.4g} length "
                  "units from it (outside > 0)", file=out)
    np.set_printoptions(precision=4, suppress=True, linewidth=140)
    print("grip matrix G:\n" + str(g.G), file=out)
    print("null matrix N:\n" + str(g.N), file=out)
    print(f"equilibrium residual max |G f_p + w_ext| = {doc['equilibrium_residual']:.3g}", file=out)
    return 0
