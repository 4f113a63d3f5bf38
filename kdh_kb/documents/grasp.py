"""The grasp document (``kdh-plan grasp``): the statics of the grasp.
"""
from __future__ import annotations

import numpy as np

from kdh_kb.documents.contract import base_document, refuse_nan_success


def grasp_document(task):
    """The contract plus the statics of the grasp: manipulation forces f_p = -G* w_ext and their torques.
    ``success``: f_p balances every vertex of the force area (else no contact force can).

    Parameters
    ----------
    task : Task

    Returns
    -------
    dict
        The base document with ``command``, ``success``, ``reason``, ``rank``, ``manipulation_forces``
        (per vertex, per contact), ``manipulation_torques`` (K, n_joints), the largest
        ``equilibrium_residual`` and, for a mesh object, ``mesh_projection``.
    """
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


