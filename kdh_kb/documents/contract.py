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
    """Plain JSON types; inf and nan become None.

    Parameters
    ----------
    x : object
        Dicts (keys made strings), lists, tuples, numpy arrays and scalars, anything else as it is.

    Returns
    -------
    object
        The same structure with lists for arrays and tuples and Python numbers for numpy ones.
    """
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
    """One contact as the contract writes it: model, friction, limits, frame, joint angles, finger torques.

    Parameters
    ----------
    grasp : Grasp
    c : Contact
        One of the grasp's contacts.
    index : int
        Its position in the grasp (not read).

    Returns
    -------
    dict
        ``position`` (3,) and ``rotation`` (3, 3) are r_oi_o and A_oi_o; ``tau_min``/``tau_max`` are
        the finger's joint torque limits, empty arrays without a hand or finger.
    """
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
    (joint angles, rotations, surface angles), whatever unit the task file writes its angles in.

    Parameters
    ----------
    task : Task

    Returns
    -------
    dict
        The task's units with ``angle`` set to ``rad``.
    """
    return dict(task.units.as_dict(), angle=DOCUMENT_ANGLE_UNIT)


def base_document(task):
    """The contract's keys for a task (a dict of numpy-free values after ``jsonable``).

    ``units`` names the unit of every number in the document (angles: radians); ``task_units`` are the
    units the task file was written in.

    Parameters
    ----------
    task : Task

    Returns
    -------
    dict
        ``task``, ``units``, ``task_units``, ``contacts``, ``grip_matrix`` G (6, m), ``null_matrix`` N
        (m, ndim), ``ndim``, ``null_basis`` and ``force_area`` (vertices (K, 6), keep, source).
    """
    g = task.grasp
    return {
        "task": task.name,
        "units": document_units(task),
        "task_units": task.units.as_dict(),
        "contacts": [contact_entry(g, c, i) for i, c in enumerate(g.contacts)],
        "grip_matrix": g.G,
        "null_matrix": g.N,
        "ndim": g.ndim,
        "null_basis": g.null_kind,
        "force_area": {"vertices": task.force_area.vertices, "keep": task.force_area.keep,
                       "source": task.force_area.source},
    }


def per_vertex_contact_forces(grasp, F):
    """(K, m) stacked forces -> K lists of per-contact force lists (the contract's contact_forces).

    Parameters
    ----------
    grasp : Grasp
        Its ``slices`` cut a contact-space vector into the contacts' forces.
    F : (K, m) or (m,) array
        Contact forces per vertex (one vertex when 1-d).

    Returns
    -------
    list of list of (m_i,) array
        ``out[k][i]``: the force of contact i (m_i components) at vertex k, in its contact frame.
    """
    return [[fk[sl] for sl in grasp.slices] for fk in np.atleast_2d(F)]


def nan_paths(x, path="", limit=5):
    """Key paths (``steps[3].margins[1]``) of the NaN numbers in a document, at most ``limit`` of them.

    An infinity stands for an absent limit and is written as null; a NaN is always a computation gone wrong.

    Parameters
    ----------
    x : object
        A document or part of one (dicts, lists, tuples, numpy arrays, numbers).
    path : str
        The key path of ``x`` itself.
    limit : int
        Stop after this many.

    Returns
    -------
    list of str
        In document order; an array with NaNs gives one path, at its first NaN.
    """
    out = []

    def walk(v, where):
        if len(out) >= limit:
            return
        if isinstance(v, dict):
            for k, w in v.items():
                walk(w, f"{where}.{k}" if where else str(k))
        elif isinstance(v, (list, tuple)):
            for i, w in enumerate(v):
                walk(w, f"{where}[{i}]")
        elif isinstance(v, np.ndarray):
            if v.dtype.kind == "f" and np.isnan(v).any():
                out.append(f"{where}[{', '.join(map(str, np.argwhere(np.isnan(v))[0]))}]")
            elif v.dtype == object:
                walk(v.tolist(), where)
        elif isinstance(v, (float, np.floating)) and math.isnan(v):
            out.append(where)

    walk(x, path)
    return out


def refuse_nan_success(doc, find_nans=nan_paths):
    """A document that claims success while holding a NaN number claims what was not computed: it becomes a
    failure naming where the NaN is (``success`` False, ``reason``, ``nan_at``).  ``find_nans(doc)``: the NaN
    places, looked for only in a document that claims success (:func:`nan_paths`; a document whose steps are
    not in memory passes its own finder).

    Parameters
    ----------
    doc : dict
        Changed in place.
    find_nans : callable
        ``find_nans(doc) -> list of str``.

    Returns
    -------
    dict
        ``doc``.
    """
    if isinstance(doc, dict) and doc.get("success") is True:
        where = find_nans(doc)
        if where:
            doc["success"] = False
            doc["reason"] = (f"the computation produced a non-finite number (NaN) at {', '.join(where)}: the answer "
                             f"cannot be trusted")
            doc["nan_at"] = where
    return doc


def dumps(doc):
    """The document as JSON (inf -> null); a success holding a NaN is turned into a failure first.

    Parameters
    ----------
    doc : dict

    Returns
    -------
    str
        Indented by one space.
    """
    return json.dumps(jsonable(refuse_nan_success(doc)), indent=1, allow_nan=False)
