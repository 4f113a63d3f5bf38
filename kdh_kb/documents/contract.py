"""The shared JSON contract: the document every ``--json`` output starts from.

Keys (nobody renames them; later commands extend the document): task, units (the unit of every number in
the document; angles in radians), task_units (the task file's), contacts (finger, model,
cmod, mu_t, mu_n, f_max, position, rotation, joint_angles, tau_min, tau_max), grip_matrix, null_matrix,
ndim, force_area.vertices.  Contact forces anywhere are per contact, in its contact frame, pushing f_z < 0.
Non-finite numbers (an absent f_max or torque limit) are written as null: JSON has no inf and we never
write NaN.
"""
from __future__ import annotations

import json
import math

import numpy as np


def jsonable(x):
    """Plain JSON types; inf and nan become None."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        x = float(x)
        return x if math.isfinite(x) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def contact_entry(grasp, c, index):
    if grasp.hand is not None and c.finger is not None:
        f = grasp.hand.finger(c.finger)
        tau_min, tau_max = f.tau_min, f.tau_max
    else:
        tau_min = tau_max = np.zeros(0)
    return {
        "name": c.name,
        "finger": c.finger,
        "model": c.model,
        "cmod": c.cmod,
        "mu_t": c.mu_t,
        "mu_n": c.mu_n,
        "f_max": c.f_max,
        "position": c.r_oi_o,
        "rotation": c.A_oi_o,
        "joint_angles": grasp.joint_angles_of(c),
        "tau_min": tau_min,
        "tau_max": tau_max,
    }


DOCUMENT_ANGLE_UNIT = "rad"


def document_units(task):
    """The units of a document's numbers: the task's lengths, forces and moments; angles always in radians
    (joint angles, rotations, surface angles), whatever unit the task file writes its angles in."""
    return dict(task.units, angle=DOCUMENT_ANGLE_UNIT)


def base_document(task):
    """The contract's keys for a task (a dict of numpy-free values after ``jsonable``).

    ``units`` names the unit of every number in the document (angles: radians); ``task_units`` are the
    units the task file was written in."""
    g = task.grasp
    return {
        "task": task.name,
        "units": document_units(task),
        "task_units": task.units,
        "contacts": [contact_entry(g, c, i) for i, c in enumerate(g.contacts)],
        "grip_matrix": g.G,
        "null_matrix": g.N,
        "ndim": g.ndim,
        "null_basis": g.null_kind,
        "force_area": {"vertices": task.force_area.vertices, "keep": task.force_area.keep,
                       "source": task.force_area.source},
    }


def per_vertex_contact_forces(grasp, F):
    """(K, m) stacked forces -> K lists of per-contact force lists (the contract's contact_forces)."""
    return [[fk[sl] for sl in grasp.slices] for fk in np.atleast_2d(F)]


def dumps(doc):
    return json.dumps(jsonable(doc), indent=1, allow_nan=False)
