"""An interactive 3-D scene (plotly): the hand, the object, the hole and the contact forces in one
self-contained HTML file (plotly.js inside) that a reader rotates, zooms and hovers in any browser.

The same geometry as Fig. 9 (:mod:`kdh_kb.viz.scene`) and the same colours: green a force inside its exact
friction cone, red outside.  plotly is in the ``plot`` extra.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from kdh_kb.errors import MissingExtraError
from kdh_kb.viz.common import contact_forces_of
from kdh_kb.viz.scene import _frame_from_axis, _transform, force_vectors_h, hole_geometry, mesh_of, object_mesh

GREEN, RED, GREY, ORANGE, CYAN, BROWN = "#2ca02c", "#d62728", "#4d4d4d", "#ff7f0e", "#17becf", "#8c564b"


def require_plotly():
    try:
        import plotly.graph_objects as go
    except ImportError as exc:
        raise MissingExtraError(f"the interactive 3-D scene needs plotly ({exc}); install it with: "
                                f"pip install \"kdh_kb[plot]\"") from None
    return go


def _surface(go, X, Y, Z, color, name, opacity):
    return go.Surface(x=X, y=Y, z=Z, colorscale=[[0, color], [1, color]], showscale=False, opacity=opacity,
                      name=name, hoverinfo="name", showlegend=False)


def _hand_traces(go, task):
    g = task.grasp
    traces = []
    for f in g.hand.fingers if g.hand is not None else []:
        if f.name not in (g.joint_angles or {}):
            continue
        q = np.asarray(g.joint_angles[f.name], float)
        _, rs = f.joint_frames(q)
        r_j_h = np.array([f.r_b_h + f.A_b_h @ r for r in rs])
        traces.append(go.Scatter3d(x=r_j_h[:, 0], y=r_j_h[:, 1], z=r_j_h[:, 2], mode="lines+markers",
                                   line={"color": GREY, "width": 8}, marker={"size": 4, "color": ORANGE},
                                   name=f"finger {f.name}", hovertext=[f"finger {f.name}, joint {j + 1}"
                                                                        for j in range(len(r_j_h))]))
        c, R = f.tip_center_hand(q), f.tip_radius or 1.0
        u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 16), np.linspace(0, np.pi, 9))
        traces.append(_surface(go, c[0] + R * np.cos(u) * np.sin(v), c[1] + R * np.sin(u) * np.sin(v),
                               c[2] + R * np.cos(v), ORANGE, f"fingertip {f.name}", 0.6))
    return traces


def _hole_traces(go, task):
    hole = hole_geometry(task)
    if hole is None:
        return []
    A = _frame_from_axis(hole["axis"])
    R, w, h_ch = hole["radius"], hole["chamfer_width"], hole["chamfer_depth"]
    th = np.linspace(0, 2 * np.pi, 40)
    out = []
    rings = (([R, R], [h_ch, hole["depth"]]), ([R + w, 2.5 * R + w], [0.0, 0.0]), ([R, R + w], [h_ch, 0.0]))
    for radii, depths in rings:          # the wall, the top face, the chamfer
        rr, tt = np.meshgrid(radii, th)
        dd = np.broadcast_to(np.asarray(depths, float), rr.shape)
        P = (hole["centre"] + (rr * np.cos(tt))[..., None] * A[:, 0] + (rr * np.sin(tt))[..., None] * A[:, 1]
             - dd[..., None] * A[:, 2])
        out.append(_surface(go, P[..., 0], P[..., 1], P[..., 2], BROWN, "hole", 0.35))
    return out


def _force_traces(go, task, doc, span):
    """One line per contact force, ending at its contact point, with a cone for its head; hover gives the
    vertex and the force in the contact frame."""
    g = task.grasp
    label, forces = contact_forces_of(doc)
    contacts = doc["contacts"]
    vecs, inside = force_vectors_h(contacts, forces, g.A_o_h)
    unit = task.units.force
    fmax = max([np.linalg.norm(v, axis=1).max(initial=0.0) for v in vecs] + [1e-12])
    scale = 0.35 * span / fmax          # the largest force a third of the scene, as in Fig. 9
    traces = []
    for c, v, ok in zip(contacts, vecs, inside):
        p = g.r_o_h + g.A_o_h @ np.asarray(c["position"], float)
        for good, color, word in ((True, GREEN, "inside"), (False, RED, "outside")):
            sel = np.flatnonzero(ok == good)
            if not len(sel):
                continue
            xs, ys, zs, text = [], [], [], []
            for k in sel:
                a = p - scale * v[k]
                xs += [a[0], p[0], None]
                ys += [a[1], p[1], None]
                zs += [a[2], p[2], None]
                text += [f"{c['name']}, vertex {k}: |f| = {np.linalg.norm(v[k]):.0f} {unit}"] * 3
            traces.append(go.Scatter3d(x=xs, y=ys, z=zs, mode="lines", line={"color": color, "width": 4},
                                       hovertext=text, hoverinfo="text",
                                       name=f"{c['name']}: forces {word} the cone ({len(sel)})"))
    return traces, scale, label


def scene_html(task, doc, path, *, title=None):
    """Write the interactive scene of a document (grasp, plan, optimize or a given lambda) to ``path``:
    one HTML file with plotly.js inside, nothing fetched from the network.  Returns the path."""
    go = require_plotly()
    g = task.grasp
    traces = _hand_traces(go, task)
    if task.object.shape == "mesh":
        V, faces = mesh_of(task, g.r_o_h, g.A_o_h)
        traces.append(go.Mesh3d(x=V[:, 0], y=V[:, 1], z=V[:, 2], i=faces[:, 0], j=faces[:, 1], k=faces[:, 2],
                                color=CYAN, opacity=0.45, name=task.object.label))
    for X, Y, Z in ([] if task.object.shape == "mesh" else object_mesh(task.object, n=32)):
        P = _transform(np.stack([X, Y, Z], -1).reshape(-1, 3), g.r_o_h, g.A_o_h).reshape(X.shape + (3,))
        traces.append(_surface(go, P[..., 0], P[..., 1], P[..., 2], CYAN, task.object.label, 0.45))
    traces += _hole_traces(go, task)
    pts = np.concatenate([np.column_stack([np.ravel(t.x), np.ravel(t.y), np.ravel(t.z)]) for t in traces]).astype(float)
    span = float(np.nanmax(np.ptp(pts[np.isfinite(pts).all(1)], axis=0)))
    label = ""
    if doc is not None and (doc.get("contact_forces") is not None or doc.get("manipulation_forces") is not None):
        force_traces, _, label = _force_traces(go, task, doc, span)
        traces += force_traces
    length = task.units.length
    fig = go.Figure(traces)
    fig.update_layout(
        title=title or f"{task.name}: hand, object and contact forces {label} (drag to rotate, scroll to zoom)",
        scene={"aspectmode": "data", "xaxis_title": f"x_h [{length}]", "yaxis_title": f"y_h [{length}]",
               "zaxis_title": f"z_h [{length}]"},
        legend={"itemsizing": "constant"}, margin={"l": 0, "r": 0, "t": 50, "b": 0}, height=800)
    path = Path(path)
    fig.write_html(path, include_plotlyjs=True, full_html=True)
    return path
