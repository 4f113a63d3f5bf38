"""The checks of ``kdh-plan validate`` and the grasp document (``kdh-plan grasp``).
"""
from __future__ import annotations

import numpy as np

from kdh_kb.documents.contract import base_document, refuse_nan_success


def check_sections(task):
    """The checks of the motions, simulator and rules sections that `simulate` / `forces` / `plan` would make
    before they run (cheap: no motion is integrated, no insertion simulated, no rule loaded); returns what was
    checked."""
    checked = []
    if task.motions:
        from kdh_kb.documents.simulate import moves_from_task, rolling_contacts
        moves_from_task(task)
        rolling_contacts(task)
        checked.append(f"motions ({len(task.motions)} moves)")
    if task.simulator and task.tolerances:
        from kdh_kb.documents.forces import model_from_task
        model_from_task(task)
        checked.append("simulator")
    if task.rules:
        from kdh_kb.knowledge.planner import task_rule_files
        task_rule_files(task, allow_rules=True)    # only that the files exist: nothing is loaded or run
        checked.append(f"rule files ({len(task.rules)}, found, not loaded)")
    return checked


def grasp_document(task):
    """The contract plus the statics of the grasp: manipulation forces f_p = -G* w_ext and their torques.
    ``success``: f_p balances every vertex of the force area (else no contact force can)."""
    from kdh_kb.optimization.constraints import unbalanced_wrenches

    g = task.grasp
    W = task.force_area.vertices
    F_p = g.manipulation_force(W)
    _, why = unbalanced_wrenches(g, W)
    doc = base_document(task)
    doc.update({
        "command": "grasp",
        "success": why is None,
        "reason": why or f"the manipulation forces balance every one of the {len(W)} force-area vertices",
        "rank": g.rank,
        "manipulation_forces": [[fk[sl] for sl in g.slices] for fk in F_p],
        "manipulation_torques": g.joint_torques(F_p),
        "equilibrium_residual": float(np.abs(g.equilibrium_residual(F_p, W)).max()),
    })
    if task.contact_offsets:   # a mesh object: how far each given point was moved onto the mesh (signed)
        doc["mesh_projection"] = dict(task.contact_offsets)
    return refuse_nan_success(doc)


