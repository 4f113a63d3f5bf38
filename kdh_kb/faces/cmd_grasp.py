"""``kdh-plan validate TASK`` and ``kdh-plan grasp TASK [--json]``."""
from __future__ import annotations

import sys

import numpy as np

from ..resources import find_task
from .contract import base_document, dumps
from .taskfile import load_task


def register(sub):
    p = sub.add_parser("validate", help="check a task file and report every problem with its line")
    p.add_argument("task", help="task file (or the name of a bundled task, e.g. peg_in_hole)")
    p.set_defaults(func=run_validate)
    p = sub.add_parser("grasp", help="contacts, frames, joint angles, G, N, ndim, f_p and its torques")
    p.add_argument("task", help="task file (or the name of a bundled task, e.g. peg_in_hole)")
    p.add_argument("--json", action="store_true", help="print the JSON contract document")
    p.set_defaults(func=run_grasp)


def check_sections(task):
    """The checks of the motions, simulator and rules sections that `simulate` / `forces` / `plan` would make
    before they run (cheap: no motion is integrated, no insertion simulated, no rule loaded); returns what was
    checked."""
    checked = []
    if task.motions:
        from .cmd_simulate import moves_from_task, rolling_contacts
        moves_from_task(task)
        rolling_contacts(task)
        checked.append(f"motions ({len(task.motions)} moves)")
    if task.simulator and task.tolerances:
        from .cmd_forces import model_from_task
        model_from_task(task)
        checked.append("simulator")
    if task.rules:
        from ..knowledge.planner import task_rule_files
        task_rule_files(task, allow_rules=True)    # only that the files exist: nothing is loaded or run
        checked.append(f"rule files ({len(task.rules)}, found, not loaded)")
    return checked


def run_validate(args):
    task = load_task(find_task(args.task))
    checked = check_sections(task)
    g = task.grasp
    print(f"{task.path}: valid. {len(g.contacts)} contacts ({', '.join(c.model for c in g.contacts)}), "
          f"ndim = {g.ndim}, rank G = {g.rank}, {len(task.force_area.vertices)} force-area vertices"
          + (f"; {' and '.join(checked)} checked" if checked else ""))
    return 0


def grasp_document(task):
    g = task.grasp
    W = task.force_area.vertices
    F_p = g.manipulation_force(W)
    doc = base_document(task)
    doc.update({
        "command": "grasp",
        "rank": g.rank,
        "manipulation_forces": [[fk[sl] for sl in g.slices] for fk in F_p],
        "manipulation_torques": g.joint_torques(F_p),
        "equilibrium_residual": float(np.abs(g.equilibrium_residual(F_p, W)).max()),
    })
    return doc


def run_grasp(args):
    task = load_task(find_task(args.task))
    doc = grasp_document(task)
    if args.json:
        print(dumps(doc))
        return 0
    g = task.grasp
    out = sys.stdout
    print(f"task {task.name}: {len(g.contacts)} contacts, rank G = {g.rank}, ndim = {g.ndim} "
          f"({g.null_kind} null basis)", file=out)
    for c in g.contacts:
        q = g.joint_angles_of(c)
        print(f"  contact {c.name} (finger {c.finger}, {c.model}, mu_t={c.mu_t:g}, f_max={c.f_max:g}): "
              f"at {np.round(c.r_oi_o, 3).tolist()}, normal {np.round(c.normal_o, 4).tolist()}, "
              f"q = {np.round(np.rad2deg(q), 2).tolist()} deg", file=out)
    np.set_printoptions(precision=4, suppress=True, linewidth=140)
    print("grip matrix G:\n" + str(g.G), file=out)
    print("null matrix N:\n" + str(g.N), file=out)
    print(f"equilibrium residual max |G f_p + w_ext| = {doc['equilibrium_residual']:.3g}", file=out)
    return 0
