"""Synthetic plan / simulate documents that follow the contract's keys (shared by tests/test_plots*.py).

They are built from the foundation alone (f = f_p + N lambda; the object translated along a line with
the fingers following by inverse kinematics), so the picture tests do not wait for the planner, the
optimiser or the motion module, and they know every number the pictures must show.
"""
from __future__ import annotations

import numpy as np

from kdh_kb.documents.contract import per_vertex_contact_forces
from kdh_kb.documents.grasp import grasp_document
from kdh_kb.models.contact import cone_margins

PAPER_LAMBDA = np.array([5400.0, 6300.0, 5200.0])


def plan_like_document(task, lam_stability=PAPER_LAMBDA * 1.4, lam_security=PAPER_LAMBDA, searches=True):
    """A plan-shaped document: contact_forces = f_p + N lambda per vertex; optional two searches."""
    g = task.grasp
    W = task.force_area.vertices
    doc = grasp_document(task)
    F_sec = g.contact_force(W, lam_security)
    doc.update({"command": "plan", "method": "rules", "success": True, "lambda": lam_security,
                "f_h": g.N @ lam_security, "stability_interval": np.array([0.0, 1100.0]), "psi": 1.0,
                "omega": 2.0, "contact_forces": per_vertex_contact_forces(g, F_sec),
                "joint_torques": g.joint_torques(F_sec), "explanation": ["synthetic plan for the picture tests"]})
    if searches:
        F_stab = g.contact_force(W, lam_stability)
        doc["searches"] = {
            "security": {"lambda": lam_security, "contact_forces": per_vertex_contact_forces(g, F_sec)},
            "stability": {"lambda": lam_stability, "contact_forces": per_vertex_contact_forces(g, F_stab)},
        }
    return doc


def simulate_like_document(task, n_steps=12, dz=-20.0, lam=PAPER_LAMBDA):
    """A document of the simulate document's shape (its steps, moves and events; the keys the pictures read
    are checked against a real one in tests/test_plots_integration.py): the object moves dz along z_h, the
    fingers follow by IK, forces per step, one move and an event at its last step."""
    g = task.grasp
    w = task.force_area.vertices[-1]
    doc = grasp_document(task)
    steps = []
    for k in range(n_steps):
        s = k / max(n_steps - 1, 1)
        r_o_h = g.r_o_h + np.array([0.0, 0.0, dz * s])
        q, points = [], []
        for c in g.contacts:
            f = g.hand.finger(c.finger)
            points.append(r_o_h + g.A_o_h @ c.r_oi_o)
            q.append(f.inverse(points[-1] + f.tip_radius * (g.A_o_h @ c.A_oi_o[:, 2])))
        l_k = lam * (1.0 + 0.2 * s)
        f_all = g.contact_force(w, l_k)
        forces = g.split(f_all)
        margins = [min(v for v in cone_margins(c.model, fi, c.mu_t, c.mu_n, c.f_max).values())
                   for c, fi in zip(g.contacts, forces)]
        tau = g.joint_torques(f_all)
        steps.append({"step": k, "t": 0.1 * k, "move": "down", "object_pose": {"position": r_o_h, "rotation": g.A_o_h},
                      "joint_angles": q, "contact_points": points, "contact_forces": forces,
                      "joint_torques": np.split(tau, np.cumsum([len(x) for x in q])[:-1]), "margins": margins,
                      "lambda": l_k})
    t_end = 0.1 * (n_steps - 1)
    doc.update({"command": "simulate", "steps": steps,
                "moves": [{"name": "down", "type": "FREE_MOVE", "t_start": 0.0, "t_end": t_end}],
                "events": [{"kind": "guarded_stop", "step": n_steps - 1, "t": t_end, "move": "down"}]})
    return doc
