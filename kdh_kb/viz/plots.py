"""Pictures of grasps, plans, optimisations and motions (the paper's Fig. 8 and Fig. 9, and more).

Everything works from a command's JSON document (``grasp``, ``plan``, ``optimize``, ``simulate``), before
or after ``jsonable`` (an absent f_max may be ``inf`` or ``None``), plus the task for the geometry that the
document does not carry (the hand's links, the object's shape, the hole).  matplotlib is an optional extra:
``pip install "kdh_kb[plot]"``; the Agg backend is used, so nothing needs a display.

Pictures (each function returns the figure and a dict of the artists it added, so tests can count them;
every artist also carries a ``gid``):

- :func:`friction_cone_figure` -- Fig. 8: per contact the perpendicular projection of its friction cone onto
  the tangent plane (x_oi, y_oi): the outer circle of radius mu_t f_max (the cone's border at the height of the
  maximal contact force), the inner circle of radius mu_t |f_z| (the border at the height of the superposed
  force f = f_p + f_h), the tangential forces as arrows, and beside it a strip with the normal forces |f_z|
  against f_max.  One panel per search (stability and security side by side when the plan carries both).
- :func:`scene_figure` -- Fig. 9: a 3-D view of the hand (palm, links, joints, fingertip spheres), the object,
  the hole and the contact forces as arrows.
- :func:`motion_figure` -- time plots along a motion: joint angles, torques against their limits, contact-force
  margins, lambda.
- :func:`write_animation` -- a GIF of a simulated motion (PillowWriter).

:func:`plot_document` draws what a document holds and writes the files.
"""
from __future__ import annotations

import copy
import io
import math
from pathlib import Path

import numpy as np

from kdh_kb.errors import KdhError
from kdh_kb.models.contact import CMOD, in_cone, split_components
from kdh_kb.viz.names import display_name, file_stem

FORMATS = ("png", "svg")
ARROW_GID, OUTER_GID, INNER_GID, NORMAL_GID = "force-arrow", "cone-outer", "cone-inner", "normal-force"
SCENE_ARROW_GID = "scene-force"
ANIMATION_MAX_FRAMES = 40          # a GIF to hand on, not a film: subsample longer motions
DPI = 90


def write_plots(task, doc, outdir, command, stream=None):
    """The ``--plot DIR`` option of plan, optimize and simulate: draw the document, name each file on stderr."""
    import sys

    paths = plot_document(task, doc, outdir, command)
    for p in paths:
        print(f"wrote {p}", file=stream or sys.stderr)
    return paths


def require_matplotlib():
    """Import matplotlib with the headless Agg backend; a missing install becomes a KdhError."""
    try:
        import matplotlib
        matplotlib.use("Agg", force=True)
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise KdhError(f"pictures need matplotlib ({exc}); install it with: pip install \"kdh_kb[plot]\"") from None
    return plt


# ------------------------------------------------------------------------------------------------
# reading documents (numpy or jsonable form)
def _float(x, default=math.inf):
    """A number from a document; None (jsonable's inf) becomes ``default``."""
    return default if x is None else float(x)


def _array(x, dtype=float):
    return np.asarray([np.nan if v is None else v for v in np.ravel(np.asarray(x, dtype=object))],
                      dtype=dtype).reshape(np.shape(np.asarray(x, dtype=object)))


def contact_forces_of(doc):
    """(label, forces) of a document: forces a list over vertices of per-contact force arrays.

    plan / optimize documents carry ``contact_forces``; a grasp document only the manipulation forces f_p.
    """
    if doc.get("contact_forces") is not None:
        return "f = f_p + f_h", doc["contact_forces"]
    if doc.get("manipulation_forces") is not None:
        return "f_p (manipulation force, no grip force)", doc["manipulation_forces"]
    raise KdhError(f"the {doc.get('command', '?')} document has neither 'contact_forces' nor "
                   f"'manipulation_forces': nothing to draw in the friction cones")


def search_panels(doc):
    """The panels of Fig. 8: [(title, forces)], stability and security side by side when present.

    A plan document may carry ``searches``: a dict ``{name: {"contact_forces": ..., ...}}`` or a list of
    dicts with a ``name``; every search with contact forces becomes a panel (stability first).
    """
    searches = doc.get("searches")
    panels = []
    if isinstance(searches, dict):
        searches = [dict(v, name=v.get("name", k)) for k, v in searches.items() if isinstance(v, dict)]
    for s in searches or []:
        if s.get("contact_forces") is not None:
            panels.append((f"{s['name']} search", s["contact_forces"], s))
    panels.sort(key=lambda p: (0 if "stab" in p[0] else 1 if "secur" in p[0] else 2))
    if panels and doc.get("contact_forces") is not None:
        # the document's own answer gets a panel of its own unless one of the searches is that answer
        if not any(same_forces(p[1], doc["contact_forces"]) for p in panels):
            panels.append((f"{doc.get('command', 'plan')} result", doc["contact_forces"], doc))
    if not panels:
        label, F = contact_forces_of(doc)
        panels.append((f"{doc.get('command', 'grasp')}: {label}", F, doc))
    return panels


def same_forces(A, B, tol=1e-9):
    """Whether two lists (vertices) of per-contact forces are equal; contacts may differ in size (P/PF/SF)."""
    if len(A) != len(B):
        return False
    for a_k, b_k in zip(A, B):
        if len(a_k) != len(b_k):
            return False
        for a, b in zip(a_k, b_k):
            a, b = np.asarray(a, float), np.asarray(b, float)
            if a.shape != b.shape or not np.allclose(a, b, rtol=tol, atol=tol):
                return False
    return True


def per_contact(forces, contacts):
    """A list over vertices of per-contact forces -> a list over contacts of (K, cmod) arrays."""
    K = len(forces)
    out = []
    for i, c in enumerate(contacts):
        cmod = CMOD[c["model"]]
        Fi = np.asarray([np.asarray(forces[k][i], float) for k in range(K)], float).reshape(K, cmod)
        out.append(Fi)
    return out


# ------------------------------------------------------------------------------------------------
# Fig. 8
def _outer_radius(c, Fi_all):
    """mu_t f_max; without an f_max, the largest |f_z| drawn (said so in the legend)."""
    f_max = _float(c.get("f_max"))
    if math.isfinite(f_max):
        return c["mu_t"] * f_max, f_max, "f_max"
    fz = max([np.abs(F[:, -1 if c["model"] == "P" else 2]).max(initial=0.0) for F in Fi_all] + [1.0])
    return c["mu_t"] * fz, fz, "max |f_z| (no f_max)"


def friction_cone_figure(contacts, panels, *, vertex=None, units=None, title=None):
    """Fig. 8: the friction cones of every contact projected onto their tangent planes.

    Parameters
    ----------
    contacts : list of dict
        The document's ``contacts`` entries (model, mu_t, mu_n, f_max, name).
    panels : list of (str, forces[, dict])
        One panel per search; ``forces`` is a list over the K force-area vertices of per-contact forces
        (each of the contact's cmod components, in its contact frame oi, pushing f_z < 0).
    vertex : int or None
        Draw only this vertex (the inner circle is then exactly at its height); by default all K
        vertices, with the inner circle at the smallest |f_z| over the vertices (the tightest cone: a
        tangential arrow inside it is inside its own cone).
    units : dict, optional
        The task's units (for the axis labels).

    Returns
    -------
    fig : matplotlib Figure
    handles : dict
        ``outer``, ``inner`` (one circle per contact and panel), ``arrows`` (one per contact, vertex and
        panel), ``normals`` (one Line2D per contact and panel, K points), ``inside`` (panel, contact) ->
        number of vertices whose force lies in its exact cone.
    """
    plt = require_matplotlib()
    from matplotlib.patches import Circle, FancyArrowPatch

    force_unit = (units or {}).get("force", "")
    n = len(contacts)
    P = len(panels)
    per_panel = [per_contact(p[1], contacts) for p in panels]
    if vertex is not None:
        K = len(panels[0][1])
        if not 0 <= vertex < K:
            raise KdhError(f"vertex {vertex} does not exist: the force area has vertices 0..{K - 1}")
        per_panel = [[Fi[vertex:vertex + 1] for Fi in pp] for pp in per_panel]
    fig = plt.figure(figsize=(3.3 * n * P + 0.4, 4.0), dpi=DPI)
    outer_gs = fig.add_gridspec(1, P, wspace=0.25)
    handles = {"outer": [], "inner": [], "arrows": [], "normals": [], "inside": {}, "axes": []}
    for p, ((ptitle, *_), Fs) in enumerate(zip(panels, per_panel)):
        gs = outer_gs[p].subgridspec(1, 2 * n, width_ratios=[5, 1] * n, wspace=0.45)
        for i, (c, Fi) in enumerate(zip(contacts, Fs)):
            ax = fig.add_subplot(gs[0, 2 * i])
            axn = fig.add_subplot(gs[0, 2 * i + 1])
            handles["axes"].append(ax)
            mu_t = float(c["mu_t"])
            R_out, f_ref, ref_name = _outer_radius(c, [F[i] for F in per_panel])
            f_t, f_z, _ = split_components(c["model"], Fi)
            fz_abs = np.abs(f_z)
            R_in = mu_t * fz_abs.min(initial=np.inf) if len(fz_abs) else 0.0
            ok = in_cone(c["model"], Fi, mu_t, float(c.get("mu_n") or 0.0), _float(c.get("f_max")), tol=1e-9)
            handles["inside"][(p, i)] = int(ok.sum())
            outer = Circle((0, 0), R_out, fill=False, lw=1.6, color="0.15", gid=OUTER_GID,
                           label=f"cone at {ref_name}")
            inner = Circle((0, 0), R_in, fill=False, lw=1.2, ls="--", color="tab:blue", gid=INNER_GID,
                           label="cone at " + ("|f_z|" if len(fz_abs) == 1 else "min |f_z|"))
            ax.add_patch(outer)
            ax.add_patch(inner)
            handles["outer"].append(outer)
            handles["inner"].append(inner)
            for k in range(len(Fi)):
                color = "tab:green" if ok[k] else "tab:red"
                a = FancyArrowPatch((0, 0), tuple(f_t[k]), arrowstyle="-|>", mutation_scale=7, lw=0.8, shrinkA=0, shrinkB=0,
                                    color=color, alpha=0.8, gid=ARROW_GID)
                ax.add_artist(a)   # not add_patch: the limits are set below, skip the per-patch update
                handles["arrows"].append(a)
            # a P contact (or mu_t = 0) has no tangential extent: keep a readable square around the point
            lim = 1.12 * max(R_out, np.abs(f_t).max(initial=0.0), 0.1 * f_ref, 1e-9)
            if c["model"] == "P" or mu_t == 0.0:
                ax.text(0.5, 0.75, "no tangential force\n(" + ("P contact" if c["model"] == "P" else "mu_t = 0")
                        + ")", transform=ax.transAxes, ha="center", fontsize=7, color="0.4")
            if c["model"] == "SF":   # the torsion against its limit mu_n |f_z|, worst vertex
                _, _, m_r = split_components("SF", Fi)
                mu_n = float(c.get("mu_n") or 0.0)
                ratio = np.abs(m_r) / np.maximum(mu_n * fz_abs, 1e-300)
                ax.text(0.98, 0.96, f"max |m_r|/(mu_n|f_z|) = {ratio.max(initial=0.0):.2f}", transform=ax.transAxes,
                        ha="right", va="top", fontsize=6, color="tab:green" if ratio.max(initial=0.0) <= 1 else "tab:red")
            ax.set_xlim(-lim, lim)
            ax.set_ylim(-lim, lim)
            ax.set_aspect("equal")
            ax.axhline(0, color="0.8", lw=0.5, zorder=0)
            ax.axvline(0, color="0.8", lw=0.5, zorder=0)
            ax.set_title(f"{c.get('name') or 'c%d' % (i + 1)} ({c['model']}, mu_t={mu_t:g})", fontsize=8)
            ax.set_xlabel(f"f_x [{force_unit}]", fontsize=7)
            if i == 0:   # the neighbours share it; their labels would fall on the normal-force strips
                ax.set_ylabel(f"f_y [{force_unit}]", fontsize=7)
            ax.tick_params(labelsize=6)
            ax.text(0.02, 0.02, f"in cone {int(ok.sum())}/{len(Fi)}", transform=ax.transAxes, fontsize=7,
                    color="tab:green" if ok.all() else "tab:red")
            # the normal force along the cone axis: |f_z| of every vertex against f_max
            xs = np.linspace(-0.3, 0.3, len(fz_abs)) if len(fz_abs) > 1 else np.zeros(1)
            (ln,) = axn.plot(xs, fz_abs, "_", ms=8, color="tab:blue", gid=NORMAL_GID, label="|f_z|")
            handles["normals"].append(ln)
            axn.axhline(f_ref, color="0.15", lw=1.6, label=ref_name)
            axn.set_ylim(0, 1.08 * max(f_ref, fz_abs.max(initial=0.0), 1e-9))
            axn.set_xlim(-0.5, 0.5)
            axn.set_xticks([])
            axn.tick_params(labelsize=6)
            axn.set_title("|f_z|", fontsize=7)
            if i == 0:
                ax.legend(handles=[outer, inner], fontsize=6, loc="upper left", framealpha=0.6)
        fig.text((p + 0.5) / P, 0.885, ptitle, ha="center", va="bottom", fontsize=9, weight="bold")
    if title:
        fig.suptitle(title, y=0.995, fontsize=10)
    fig.subplots_adjust(left=0.05, right=0.98, bottom=0.13, top=0.76)
    return fig, handles


# ------------------------------------------------------------------------------------------------
# Fig. 9
def _transform(points_o, r_o_h, A_o_h):
    return points_o @ np.asarray(A_o_h).T + np.asarray(r_o_h)


def object_mesh(obj, n=24):
    """Surface meshes (X, Y, Z) in the object frame for a task's object section (cylinder, box, sphere)."""
    shape = obj["shape"]
    if shape == "cylinder":
        R, L = float(obj["radius"]), float(obj["length"])
        th, z = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(-L / 2, L / 2, 2))
        side = (R * np.cos(th), R * np.sin(th), z)
        rr, th2 = np.meshgrid([0.0, R], np.linspace(0, 2 * np.pi, n))
        caps = [(rr * np.cos(th2), rr * np.sin(th2), np.full_like(rr, s * L / 2)) for s in (-1, 1)]
        return [side] + caps
    if shape in ("sphere", "ellipsoid"):
        a = np.broadcast_to(np.asarray(obj.get("semi_axes", [obj.get("radius", 1.0)] * 3), float), (3,))
        u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, np.pi, n // 2))
        return [(a[0] * np.cos(u) * np.sin(v), a[1] * np.sin(u) * np.sin(v), a[2] * np.cos(v))]
    h = np.asarray(obj["size"], float) / 2
    meshes = []
    for k in range(3):
        i, j = [a for a in range(3) if a != k]
        for s in (-1, 1):
            g1, g2 = np.meshgrid([-h[i], h[i]], [-h[j], h[j]])
            P = [None] * 3
            P[i], P[j], P[k] = g1, g2, np.full_like(g1, s * h[k])
            meshes.append(tuple(P))
    return meshes


def hole_geometry(task):
    """The hole of a peg task in the hand frame (fixed: it does not follow the peg), or None.

    Read from the task's ``simulator`` section: ``hole_radius`` (or ``hole: {radius | diameter |
    clearance}``), ``hole_depth``, ``chamfer: {width, angle (task angle units, from the hole axis)}`` and
    an optional ``hole_position`` (the centre of the hole's mouth, hand frame).  Without a position the
    mouth lies on the peg's initial axis: where that axis meets the plane of the first GUARDED_MOVE plane
    sensor (the entrance the insertion is guarded against), else 5 length units below the peg's lower end.

    Returns
    -------
    dict or None
        ``centre`` (3,), ``axis`` (3,) unit, pointing out of the hole (the peg's initial z axis; the hand's z
        axis for a ``hole_position``),
        ``radius``, ``depth``, ``chamfer_width``, ``chamfer_depth``, ``source`` (how the centre was found).
    """
    sim = task.simulator or {}
    hole = sim.get("hole") if isinstance(sim.get("hole"), dict) else {}
    radius = sim.get("hole_radius", hole.get("radius"))
    if radius is None and "diameter" in hole:
        radius = float(hole["diameter"]) / 2
    obj = task.object
    peg_R = float(obj.get("radius", 0.0))
    if radius is None and ("clearance" in hole or "clearance" in sim):
        radius = peg_R + float(hole.get("clearance", sim.get("clearance")))
    if radius is None:
        return None
    L = float(obj.get("length", 0.0))
    depth = float(sim.get("hole_depth", hole.get("depth", L or 4 * float(radius))))
    ang = np.pi / 180.0 if (task.units or {}).get("angle") == "deg" else 1.0
    ch = sim.get("chamfer", hole.get("chamfer")) or {}
    w = float(ch.get("width", 0.0))
    h_ch = w / np.tan(float(ch["angle"]) * ang) if w > 0 and ch.get("angle") else 0.0
    r_o_h, A_o_h = task.grasp.r_o_h, task.grasp.A_o_h
    axis = A_o_h[:, 2]
    position = sim.get("hole_position", hole.get("position"))
    if position is not None:   # a hole placed in the hand frame has the hand's axes (as the closed loop reads it)
        centre, source, axis = np.asarray(position, float), "hole_position", np.array([0.0, 0.0, 1.0])
    else:
        centre, source = r_o_h - axis * (L / 2 + 5.0), "below the peg"
        for m in task.motions or []:
            plane = next((x for x in m.get("sensor_spec", []) if x.get("kind") == "plane"), None)
            if m.get("type") == "GUARDED_MOVE" and plane is not None:
                n = np.asarray(plane["normal"], float)
                n = n / np.linalg.norm(n)
                if abs(n @ axis) > 1e-6:    # the entrance plane n . p = offset met by the peg's axis
                    s_hit = (float(plane["offset"]) - n @ r_o_h) / (n @ axis)
                    centre, source = r_o_h + s_hit * axis, f"plane sensor of move {m.get('name', '?')}"
                break
    return {"centre": centre, "axis": axis, "radius": float(radius), "depth": depth, "chamfer_width": w,
            "chamfer_depth": h_ch, "source": source}


def _frame_from_axis(z):
    z = np.asarray(z, float) / np.linalg.norm(z)
    x = np.cross([0.0, 1.0, 0.0], z) if abs(z[1]) < 0.9 else np.cross([1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def draw_scene(ax, task, *, joint_angles=None, r_o_h=None, A_o_h=None, forces=None, contacts=None,
               contact_points_h=None, force_scale=None, bounds=None):
    """Draw hand, object, hole and contact-force arrows into a 3-D axes; returns the handles.

    Parameters
    ----------
    joint_angles : dict finger -> (jno,), optional (default: the grasp's)
    r_o_h, A_o_h : (3,), (3, 3), optional -- the object pose in the hand frame (default: the grasp's)
    forces : list over vertices of per-contact forces (contact frames), optional
    contacts : the document's contact entries (model, rotation A_oi_o, position r_oi_o)
    contact_points_h : (n, 3), optional -- contact points in the hand frame (default: r_o_h + A_o_h r_oi_o)
    force_scale : float, optional -- length per force unit of the arrows (default: the largest force
        drawn is a third of the object's size)
    bounds : ((3,), (3,)), optional -- the view box (lo, hi); default: everything drawn

    Returns
    -------
    dict with ``links`` (one Line per finger), ``joints``, ``tips`` (one per finger), ``object``,
    ``hole``, ``arrows`` (one per contact and vertex).
    """
    g = task.grasp
    r_o_h = g.r_o_h if r_o_h is None else np.asarray(r_o_h, float)
    A_o_h = g.A_o_h if A_o_h is None else np.asarray(A_o_h, float)
    joint_angles = dict(g.joint_angles or {}) if joint_angles is None else joint_angles
    h = {"links": [], "joints": [], "tips": [], "object": [], "hole": [], "arrows": [], "palm": []}
    pts = [np.asarray(r_o_h)[None, :]]
    hand = g.hand
    if hand is not None:
        bases = np.array([f.r_b_h for f in hand.fingers])
        if len(bases) >= 3:
            # the palm polygon: bases in angular order about their centroid, in their best-fit plane
            d = bases - bases.mean(0)
            e = np.linalg.svd(d)[2]
            bases = bases[np.argsort(np.arctan2(d @ e[1], d @ e[0]))]
            from mpl_toolkits.mplot3d.art3d import Poly3DCollection
            palm = Poly3DCollection([bases], facecolor="0.75", edgecolor="0.4", alpha=0.5, gid="palm")
            ax.add_collection3d(palm)
            h["palm"].append(palm)
        for f in hand.fingers:
            if f.name not in joint_angles:
                continue
            q = np.asarray(joint_angles[f.name], float)
            As, rs = f.joint_frames(q)
            r_j_h = np.array([f.r_b_h + f.A_b_h @ r for r in rs])
            (ln,) = ax.plot(*r_j_h.T, "-", color="0.25", lw=3, gid="finger-link")
            h["links"].append(ln)
            h["joints"].append(ax.scatter(*r_j_h[:-1].T, s=18, color="tab:orange", depthshade=False,
                                          gid="finger-joint"))
            c = f.tip_center_hand(q)
            u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 12), np.linspace(0, np.pi, 7))
            R = f.tip_radius or 1.0
            tip = ax.plot_wireframe(c[0] + R * np.cos(u) * np.sin(v), c[1] + R * np.sin(u) * np.sin(v),
                                    c[2] + R * np.cos(v), color="tab:orange", lw=0.5, gid="fingertip")
            h["tips"].append(tip)
            pts.append(r_j_h)
    if task.object.get("shape") == "mesh":     # a triangle mesh object: its faces, in the hand frame
        from kdh_kb.io.meshes import mesh_object_surfaces
        surf = mesh_object_surfaces(task.object, task.base_dir, None)["surface"]
        V = _transform(surf.vertices, r_o_h, A_o_h)
        h["object"].append(ax.plot_trisurf(V[:, 0], V[:, 1], V[:, 2], triangles=surf.faces, color="tab:cyan",
                                           alpha=0.35, linewidth=0, gid="object"))
        pts.append(V)
    for X, Y, Z in ([] if task.object.get("shape") == "mesh" else object_mesh(task.object)):
        P = _transform(np.stack([X, Y, Z], -1).reshape(-1, 3), r_o_h, A_o_h).reshape(X.shape + (3,))
        h["object"].append(ax.plot_surface(P[..., 0], P[..., 1], P[..., 2], color="tab:cyan", alpha=0.35,
                                           linewidth=0, gid="object"))
        pts.append(P.reshape(-1, 3))
    hole = hole_geometry(task)
    if hole is not None:
        A = _frame_from_axis(hole["axis"])
        R, w, h_ch = hole["radius"], hole["chamfer_width"], hole["chamfer_depth"]
        th = np.linspace(0, 2 * np.pi, 30)

        def ring(radii, depths):
            """A surface of revolution about the hole axis through (radius, depth below the mouth)."""
            rr, tt = np.meshgrid(radii, th)
            dd = np.broadcast_to(np.asarray(depths, float), rr.shape)
            return (hole["centre"] + (rr * np.cos(tt))[..., None] * A[:, 0] + (rr * np.sin(tt))[..., None] * A[:, 1]
                    - dd[..., None] * A[:, 2])

        parts = [ring([R, R], [h_ch, hole["depth"]]),                 # the wall
                 ring([R + w, 2.5 * R + w], [0.0, 0.0])]              # the top face
        if w > 0:
            parts.append(ring([R, R + w], [h_ch, 0.0]))               # the chamfer
        h["hole_meshes"] = parts
        for P, alpha in zip(parts, (0.3, 0.5, 0.4)):
            h["hole"].append(ax.plot_surface(P[..., 0], P[..., 1], P[..., 2], color="tab:brown", alpha=alpha,
                                             linewidth=0, gid="hole"))
            pts.append(P.reshape(-1, 3))
    if forces is not None and contacts is not None:
        if contact_points_h is None:
            contact_points_h = [r_o_h + A_o_h @ np.asarray(c["position"], float) for c in contacts]
        Fs = per_contact(forces, contacts)
        vecs = []
        for c, Fi in zip(contacts, Fs):
            A_oi_h = A_o_h @ np.asarray(c["rotation"], float)
            f_t, f_z, _ = split_components(c["model"], Fi)
            f_oi = np.column_stack([f_t, f_z])
            vecs.append(f_oi @ A_oi_h.T)   # force of the finger on the object, hand frame
        fmax = max([np.linalg.norm(v, axis=1).max(initial=0.0) for v in vecs] + [1e-12])
        if force_scale is None:
            span = np.ptp(np.concatenate(pts[1:] or pts), axis=0).max()
            force_scale = 0.35 * span / fmax
        for p, v in zip(contact_points_h, vecs):
            pts.append(p - force_scale * v)       # the view holds the whole arrows
            for vk in v:
                # the arrow ends at the contact point: the finger pushes on the object
                a = ax.quiver(*(p - force_scale * vk), *(force_scale * vk), color="tab:red", lw=1.0,
                              arrow_length_ratio=0.25, gid=SCENE_ARROW_GID)
                h["arrows"].append(a)
        h["force_scale"] = force_scale
    allp = np.concatenate(pts)
    h["bounds"] = (allp.min(0), allp.max(0))
    lo, hi = (allp.min(0), allp.max(0)) if bounds is None else bounds
    centre, half = (np.asarray(hi) + lo) / 2, np.max(np.asarray(hi) - lo) / 2 * 1.05
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    length = (task.units or {}).get("length", "")
    ax.set_xlabel(f"x_h [{length}]", fontsize=7)
    ax.set_ylabel(f"y_h [{length}]", fontsize=7)
    ax.set_zlabel(f"z_h [{length}]", fontsize=7)
    ax.tick_params(labelsize=6)
    return h


def scene_figure(task, doc=None, *, vertex=None, title=None, elev=18, azim=-60):
    """Fig. 9: the hand holding the object (and the hole), with the contact forces of the document.

    ``vertex`` None draws the forces of every vertex (one arrow per contact and vertex); an int only that
    vertex's.  Returns (fig, handles) as :func:`draw_scene`.
    """
    plt = require_matplotlib()
    fig = plt.figure(figsize=(6.0, 6.0), dpi=DPI)
    ax = fig.add_subplot(projection="3d")
    forces = contacts = None
    label = ""
    if doc is not None:
        contacts = doc["contacts"]
        label, forces = contact_forces_of(doc)
        if vertex is not None:
            if not 0 <= vertex < len(forces):
                raise KdhError(f"vertex {vertex} does not exist: the force area has vertices 0..{len(forces) - 1}")
            forces = forces[vertex:vertex + 1]
    h = draw_scene(ax, task, forces=forces, contacts=contacts)
    ax.view_init(elev=elev, azim=azim)
    which = "all vertices" if vertex is None else f"vertex {vertex}"
    ax.set_title(title or f"{task.name}: hand, object, contact forces {label} ({which})", fontsize=8)
    return fig, h


# ------------------------------------------------------------------------------------------------
# motions (simulate documents)
_STEP_KEYS = {
    "t": ("t", "time"),
    "q": ("joint_angles", "q"),
    "tau": ("joint_torques", "tau", "torques"),
    "margin": ("margins", "margin", "contact_margins"),
    "lam": ("lambda", "lam"),
    "r_o_h": ("object_position", "r_o_h", "position"),
    "A_o_h": ("object_rotation", "A_o_h", "rotation"),
    "F": ("contact_forces", "forces", "f"),
    "points": ("contact_points", "contact_points_h"),
}


_FINGER_KEYS = {
    "q": ("q", "joint_angles"),
    "tau": ("tau", "torque", "torques", "joint_torques"),
    "margin": ("margin", "margins"),
    "F": ("contact_force", "force", "f"),
    "points": ("contact_point", "contact_point_h", "point"),
}


def _get(step, what):
    """A quantity of one motion step, wherever the simulate document keeps it (None when absent).

    Accepted layouts: top-level keys (``joint_angles``, ``contact_forces``, ...), an ``object_pose`` /
    ``object`` dict for the pose, and per-finger entries under ``fingers`` (a list or a dict of dicts).
    """
    for k in _STEP_KEYS[what]:
        if k in step and step[k] is not None and not (what in ("r_o_h", "A_o_h") and isinstance(step[k], dict)):
            return step[k]
    for pk in ("object_pose", "pose", "object"):
        pose = step.get(pk)
        if isinstance(pose, dict) and what in ("r_o_h", "A_o_h"):
            for k in _STEP_KEYS[what]:
                if pose.get(k) is not None:
                    return pose[k]
    fingers = step.get("fingers")
    if what in _FINGER_KEYS and fingers:
        entries = list(fingers.items()) if isinstance(fingers, dict) else \
            [(f.get("finger", f.get("name", i + 1)), f) for i, f in enumerate(fingers)]
        vals = []
        for name, f in entries:
            v = next((f[k] for k in _FINGER_KEYS[what] if f.get(k) is not None), None)
            if v is None:
                return None
            vals.append((str(name), v))
        return dict(vals) if what == "q" else [v for _, v in vals]
    return None


def steps_of(doc):
    """The steps of a simulate document as a list of dicts (a dict of columns is accepted too)."""
    steps = doc.get("steps")
    if steps is None:
        raise KdhError("the document has no 'steps': only a simulate document holds a motion to draw")
    if isinstance(steps, dict):   # columns -> rows
        n = len(next(iter(steps.values())))
        steps = [{k: v[i] for k, v in steps.items()} for i in range(n)]
    if not steps:
        raise KdhError("the simulate document has no steps: the motion is empty")
    return steps


def _flat_series(steps, what):
    """(T, ...) array of a per-step quantity; per-finger dicts / per-contact lists are flattened in order."""
    rows = []
    for s in steps:
        v = _get(s, what)
        if v is None:   # e.g. a step without forces (kinematics only, or the run stopped): a gap
            rows.append(None)
            continue
        if isinstance(v, dict):
            v = [v[k] for k in v]
        if isinstance(v, (list, tuple)) and v and isinstance(v[0], dict):   # per contact dicts of margins
            v = [min(_float(x, math.inf) for x in d.values()) for d in v]
        rows.append(np.concatenate([np.atleast_1d(np.asarray(_array(x), float)).ravel() for x in v])
                    if isinstance(v, (list, tuple)) else np.atleast_1d(_array(v)).ravel())
    width = max((len(r) for r in rows if r is not None), default=None)
    if width is None:
        return None
    # gaps and ragged rows become NaN, which matplotlib leaves out of the lines (never written to a file)
    return np.array([np.full(width, np.nan) if r is None or len(r) != width else r for r in rows], float)


def motion_figure(doc):
    """Time plots along a motion: joint angles, torques with their limits, contact-force margins, lambda.

    Returns (fig, handles); handles[name] lists the lines of each of the four plots (empty when the steps
    lack the quantity).
    """
    plt = require_matplotlib()
    steps = steps_of(doc)
    t = _flat_series(steps, "t")
    t = np.arange(len(steps), dtype=float) if t is None else t[:, 0]
    fig, axes = plt.subplots(4, 1, figsize=(7.0, 8.5), dpi=DPI, sharex=True)
    units = doc.get("units", {})
    handles = {"q": [], "tau": [], "margin": [], "lam": [], "limits": []}
    contacts = doc.get("contacts", [])
    tau_min = np.concatenate([_array(c.get("tau_min", [])).ravel() for c in contacts]) if contacts else np.zeros(0)
    tau_max = np.concatenate([_array(c.get("tau_max", [])).ravel() for c in contacts]) if contacts else np.zeros(0)
    names = [f"{c.get('finger', i + 1)}.{j + 1}" for i, c in enumerate(contacts)
             for j in range(len(np.ravel(c.get("joint_angles", []))))]
    spec = [("q", "joint angles [deg]", np.rad2deg), ("tau", f"joint torques [{units.get('moment', '')}]", None),
            ("margin", f"smallest cone margin [{units.get('force', '')}]", None),
            ("lam", f"lambda [{units.get('force', '')}]", None)]
    for ax, (key, ylabel, conv) in zip(axes, spec):
        Y = _flat_series(steps, key)
        ax.set_ylabel(ylabel, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        if Y is None or Y.size == 0:
            ax.text(0.5, 0.5, f"no '{key}' in the steps", ha="center", va="center", transform=ax.transAxes)
            continue
        Y = conv(Y) if conv else Y
        for j in range(Y.shape[1]):
            lab = names[j] if key in ("q", "tau") and j < len(names) else f"{key}[{j + 1}]"
            (ln,) = ax.plot(t, Y[:, j], lw=1.2, label=lab, gid=f"motion-{key}")
            handles[key].append(ln)
            if key == "tau" and j < len(tau_max):
                for lim in (tau_min[j], tau_max[j]):
                    if np.isfinite(lim):
                        handles["limits"].append(ax.axhline(lim, color=ln.get_color(), ls=":", lw=0.8,
                                                            gid="torque-limit"))
        if key == "margin":
            ax.axhline(0.0, color="tab:red", lw=1.0, ls="--")
        ax.legend(fontsize=6, ncol=min(Y.shape[1], 9), loc="best")
    for j, mv in enumerate(doc.get("moves") or []):   # the moves of the motion, shaded in turn
        if isinstance(mv, dict) and mv.get("t_start") is not None and mv.get("t_end") is not None:
            for ax in axes:
                if j % 2:
                    ax.axvspan(float(mv["t_start"]), float(mv["t_end"]), color="0.92", zorder=0)
            axes[-1].text((float(mv["t_start"]) + float(mv["t_end"])) / 2, 0.02, str(mv.get("name", "")),
                          transform=axes[-1].get_xaxis_transform(), ha="center", fontsize=6, color="0.4")
    marked = set()
    for ev in doc.get("events") or []:   # guarded-move terminations, limits met: a mark on every plot
        if not isinstance(ev, dict) or len(marked) >= 12:
            continue
        if ev.get("t") is not None:
            te = float(ev["t"])
        elif ev.get("step") is not None and 0 <= int(ev["step"]) < len(t):
            te = float(t[int(ev["step"])])
        else:
            continue
        if te in marked:
            continue
        marked.add(te)
        for ax in axes:
            handles.setdefault("events", []).append(ax.axvline(te, color="tab:purple", lw=0.8, ls="-.",
                                                               gid="motion-event"))
        what = ev.get("kind") or ev.get("type") or ev.get("event") or ev.get("message") or ""
        axes[0].annotate(str(what)[:30], (te, 1.0), xycoords=("data", "axes fraction"), fontsize=6,
                         rotation=90, va="top", ha="right", color="tab:purple")
    axes[-1].set_xlabel("t" + (" [s]" if _flat_series(steps, "t") is not None else " (step)"), fontsize=8)
    fig.suptitle(f"{doc.get('task', '')}: motion ({len(steps)} steps)", fontsize=10)
    fig.tight_layout()
    return fig, handles


def _step_joint_angles(step, task):
    q = _get(step, "q")
    if q is None:
        return None
    names = [f.name for f in task.grasp.hand.fingers] if task.grasp.hand is not None else []
    if isinstance(q, dict):
        return {str(k): np.asarray(v, float) for k, v in q.items()}
    fingers = [c.finger for c in task.grasp.contacts if c.finger is not None] or names
    return {f: np.asarray(v, float) for f, v in zip(fingers, q)}


def step_scene(ax, task, doc, index, *, bounds=None, force_scale=None):
    """Draw motion step ``index`` of a simulate document: hand, object at its pose, the step's forces."""
    steps = steps_of(doc)
    s = steps[index]
    F = _get(s, "F")
    pts = _get(s, "points")
    h = draw_scene(ax, task, joint_angles=_step_joint_angles(s, task), r_o_h=_get(s, "r_o_h"),
                   A_o_h=_get(s, "A_o_h"), forces=[F] if F is not None else None,
                   contacts=doc["contacts"] if F is not None else None,
                   contact_points_h=np.asarray(pts, float) if pts is not None else None,
                   force_scale=force_scale, bounds=bounds)
    t = _get(s, "t")
    ax.set_title(f"{task.name}: step {index}" + (f" (t = {float(t):.3g})" if t is not None else "")
                 + (f", {s['move']}" if s.get("move") else ""), fontsize=8)
    return h


def _motion_view(task, doc, idx):
    """One view box and one force scale for every frame (the picture must not jump between frames)."""
    plt = require_matplotlib()
    fig = plt.figure()
    ax = fig.add_subplot(projection="3d")
    lo, hi, fmax = np.full(3, np.inf), np.full(3, -np.inf), 0.0
    steps = steps_of(doc)
    for i in sorted({int(idx[0]), int(idx[len(idx) // 2]), int(idx[-1])}):
        h = step_scene(ax, task, doc, i)
        lo, hi = np.minimum(lo, h["bounds"][0]), np.maximum(hi, h["bounds"][1])
        ax.cla()
    for i in idx:
        F = _get(steps[i], "F")
        if F is not None:
            for c, Fi in zip(doc["contacts"], per_contact([F], doc["contacts"])):
                f_t, f_z, _ = split_components(c["model"], Fi)
                fmax = max(fmax, float(np.hypot(np.linalg.norm(f_t, axis=-1), f_z).max()))
    plt.close(fig)
    scale = 0.35 * np.max(hi - lo) / fmax if fmax > 0 else None
    return (lo, hi), scale


def write_animation(task, doc, path, *, max_frames=ANIMATION_MAX_FRAMES, fps=8, dpi=60):
    """A GIF of a simulated motion: the hand, the object at its pose and the contact forces at every step.

    At most ``max_frames`` frames (steps evenly subsampled, the first and last always in), one view box
    and one force scale for all.  Returns the path and the number of frames written.
    """
    plt = require_matplotlib()
    from matplotlib.animation import FuncAnimation, PillowWriter

    steps = steps_of(doc)
    idx = np.unique(np.linspace(0, len(steps) - 1, min(max_frames, len(steps))).round().astype(int))
    bounds, scale = _motion_view(task, doc, idx)
    fig = plt.figure(figsize=(5.0, 5.0), dpi=dpi)
    ax = fig.add_subplot(projection="3d")
    fig.subplots_adjust(left=0.0, right=0.95, bottom=0.02, top=0.97)   # the 3-D box fills the frame

    def frame(n):
        ax.cla()
        step_scene(ax, task, doc, int(idx[n]), bounds=bounds, force_scale=scale)
        ax.view_init(elev=18, azim=-60)
        return []

    anim = FuncAnimation(fig, frame, frames=len(idx), blit=False)
    path = Path(path)
    anim.save(path, writer=PillowWriter(fps=fps), dpi=dpi)
    plt.close(fig)
    return path, len(idx)


def motion_scene_figure(task, doc, index=-1):
    """Fig. 9 of a motion: one step (default the last) with its contact forces."""
    plt = require_matplotlib()
    steps = steps_of(doc)
    index = index % len(steps)
    fig = plt.figure(figsize=(6.0, 6.0), dpi=DPI)
    ax = fig.add_subplot(projection="3d")
    h = step_scene(ax, task, doc, index)
    ax.view_init(elev=18, azim=-60)
    return fig, h


# ------------------------------------------------------------------------------------------------
def figures_for_document(task, doc, command, *, vertex=None):
    """[(name, title, fig, handles)] for everything a document holds.  The caller closes the figures."""
    out = []
    name = command
    units = doc.get("units", task.units)
    if command in ("grasp", "plan", "optimize", "lambda") or doc.get("contact_forces") is not None:
        panels = search_panels(doc)
        fig, h = friction_cone_figure(doc["contacts"], panels, vertex=vertex, units=units,
                                      title=f"{task.name}: friction cones ({command})")
        out.append((f"{name}_cones", "Friction cones of every contact (Fig. 8)", fig, h))
        fig, h = scene_figure(task, doc, vertex=vertex)
        out.append((f"{name}_scene", "Hand, object and contact forces (Fig. 9)", fig, h))
    if doc.get("jamming") is not None:   # a `kdh-plan forces` document: the simulator's own picture
        from kdh_kb.viz.jamming import jamming_figure
        out.append((f"{name}_jamming", "Jamming diagram of the simulated insertion states", jamming_figure(doc), {}))
    if command == "simulate" or doc.get("steps") is not None:
        if doc.get("steps") is not None:
            fig, h = motion_figure(doc)
            out.append((f"{name}_motion", "Along the motion", fig, h))
        if doc.get("contact_forces") is None:
            fig, h = motion_scene_figure(task, doc, -1)
            out.append((f"{name}_scene", "Hand, object, hole and contact forces at the last step (Fig. 9)", fig, h))
    return out


def png_bytes(fig):
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=fig.dpi, bbox_inches="tight")
    return buf.getvalue()


def plot_document(task, doc, outdir, command, *, fmt="png", vertex=None, animate=True, collect=None, frames=None):
    """Draw what a command's document holds into ``outdir``; returns the files written.

    Parameters
    ----------
    task : Task
    doc : dict -- the command's document (before or after ``jsonable``)
    outdir : path -- created if missing
    command : "grasp", "plan", "optimize" or "simulate"
    fmt : "png" or "svg"
    vertex : int, optional -- draw only this force-area vertex
    animate : bool -- write a GIF of a simulate document's steps
    collect : list, optional -- receives (name, title, png bytes) of every picture (for the report)
    frames : int, optional -- at most this many GIF frames (default ANIMATION_MAX_FRAMES)
    """
    plt = require_matplotlib()
    task = copy.copy(task)                  # shown and named by a name any file system and font take
    task.name = display_name(task.name)
    if fmt not in FORMATS:
        raise KdhError(f"picture format must be one of {list(FORMATS)}, got {fmt!r}")
    outdir = Path(outdir)
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise KdhError(f"cannot create the picture directory {outdir}: {exc.strerror}") from None
    paths = []
    for name, title, fig, _ in figures_for_document(task, doc, command, vertex=vertex):
        try:
            p = outdir / f"{file_stem(task.name)}_{name}.{fmt}"
            fig.savefig(p, format=fmt, dpi=fig.dpi, bbox_inches="tight")
            paths.append(p)
            if collect is not None:
                collect.append((name, title, p.read_bytes() if fmt == "png" else png_bytes(fig)))
        finally:
            plt.close(fig)
    if animate and doc.get("steps") is not None:
        p, _ = write_animation(task, doc, outdir / f"{file_stem(task.name)}_{command}_motion.gif",
                               max_frames=frames or ANIMATION_MAX_FRAMES)
        paths.append(p)
        if collect is not None:
            collect.append((f"{command}_animation", "The simulated motion (animation)", p.read_bytes()))
    return paths
