"""Fig. 9 of the paper: the hand holding the object over its hole, with the contact forces as arrows.

The arrows end at the contact points (the finger pushes on the object), coloured as in every picture:
green a force inside its exact friction cone, red outside.  A scale arrow gives the force per length.
The 3-D view is turned so that the fingers do not hide each other, and a second view looks down the
hand's z axis.  One step of a motion and the GIF of a whole motion: :mod:`kdh_kb.viz.motion_scene`.
"""
from __future__ import annotations

import numpy as np

from kdh_kb.errors import KdhError
from kdh_kb.models.contact import in_cone, split_components
from kdh_kb.viz.common import (
    DPI,
    HAND,
    HOLE,
    INSIDE,
    JOINT,
    LIMIT,
    OBJECT,
    OUTSIDE,
    _float,
    contact_forces_of,
    per_contact,
    require_matplotlib,
)

SCENE_ARROW_GID = "scene-force"


def _transform(points_o, r_o_h, A_o_h):
    return points_o @ np.asarray(A_o_h).T + np.asarray(r_o_h)


def object_mesh(obj, n=24):
    """Surface meshes in the object frame for a task's object section: a cylinder's side and caps, a sphere or
    ellipsoid, else the six faces of a box.

    Parameters
    ----------
    obj : object section
        ``shape`` and its sizes.
    n : int
        Samples around (and, halved, along the latitude of) curved surfaces.

    Returns
    -------
    list of tuple of three (a, b) array
        (X, Y, Z) grids, one per surface patch, as ``plot_surface`` takes them.
    """
    if obj.shape == "cylinder":
        R, L = float(obj.radius), float(obj.length)
        th, z = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(-L / 2, L / 2, 2))
        side = (R * np.cos(th), R * np.sin(th), z)
        rr, th2 = np.meshgrid([0.0, R], np.linspace(0, 2 * np.pi, n))
        caps = [(rr * np.cos(th2), rr * np.sin(th2), np.full_like(rr, s * L / 2)) for s in (-1, 1)]
        return [side] + caps
    if obj.shape in ("sphere", "ellipsoid"):
        a = np.broadcast_to(np.asarray(obj.semi_axes or [obj.radius or 1.0] * 3, float), (3,))
        u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, np.pi, n // 2))
        return [(a[0] * np.cos(u) * np.sin(v), a[1] * np.sin(u) * np.sin(v), a[2] * np.cos(v))]
    h = np.asarray(obj.size, float) / 2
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

    Read from the task's ``simulator`` section: ``hole_radius``, ``hole_depth``, the chamfer and an optional
    ``hole_position`` (the centre of the hole's mouth, hand frame).  Without a position the mouth lies on the
    peg's initial axis: where that axis meets the plane of the first GUARDED_MOVE plane sensor (the entrance
    the insertion is guarded against), else 5 length units below the peg's lower end.

    Parameters
    ----------
    task : Task
        Its ``simulator``, ``object.length``, grasp pose and motions are read.

    Returns
    -------
    dict or None
        ``centre`` (3,), ``axis`` (3,) unit, pointing out of the hole (the peg's initial z axis; the hand's z
        axis for a ``hole_position``),
        ``radius``, ``depth``, ``chamfer_width``, ``chamfer_depth``, ``source`` (how the centre was found);
        None for a task without a simulator section.
    """
    sim = task.simulator
    if sim is None:
        return None
    L = float(task.object.length or 0.0)
    r_o_h, axis = task.grasp.r_o_h, task.grasp.A_o_h[:, 2]
    if sim.hole_position is not None:   # a hole placed in the hand frame has the hand's axes (as the closed loop)
        centre, source, axis = np.asarray(sim.hole_position, float), "hole_position", np.array([0.0, 0.0, 1.0])
    else:
        centre, source = entrance_on_axis(task.motions, r_o_h, axis, L)
    return {"centre": centre, "axis": axis, "radius": float(sim.hole_radius), "depth": float(sim.hole_depth),
            "chamfer_width": sim.chamfer.width, "chamfer_depth": sim.chamfer.depth, "source": source}


def entrance_on_axis(moves, r_o_h, axis, L):
    """Centre of a hole on the peg's axis: where the axis meets the plane of the first GUARDED_MOVE's plane
    sensor, else 5 length units below the peg's lower end.

    Parameters
    ----------
    moves : list of Move
    r_o_h : (3,) array
        The peg's initial origin (its centre), hand frame.
    axis : (3,) array
        Its initial z axis, hand frame.
    L : float
        Its length.

    Returns
    -------
    centre : (3,) array
    source : str
        How the centre was found.
    """
    for m in moves:
        plane = next((x for x in m.sensors if x.kind == "plane"), None)
        if m.kind == "GUARDED_MOVE" and plane is not None:
            n = np.asarray(plane.normal, float)
            n = n / np.linalg.norm(n)
            if abs(n @ axis) > 1e-6:    # the entrance plane n . p = offset met by the peg's axis
                s_hit = (float(plane.offset) - n @ r_o_h) / (n @ axis)
                return r_o_h + s_hit * axis, f"plane sensor of move {m.name}"
            break
    return r_o_h - axis * (L / 2 + 5.0), "below the peg"


def _frame_from_axis(z):
    z = np.asarray(z, float) / np.linalg.norm(z)
    x = np.cross([0.0, 1.0, 0.0], z) if abs(z[1]) < 0.9 else np.cross([1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])



def mesh_of(task, r_o_h, A_o_h):
    """A mesh object's vertices and faces, placed in the hand frame.

    Parameters
    ----------
    task : Task
        With a mesh object (its ``surface``).
    r_o_h, A_o_h : (3,) array, (3, 3) array
        Object pose.

    Returns
    -------
    vertices : (V, 3) array
        Hand frame.
    faces : (F, 3) int array
    """
    surf = task.object.surfaces["surface"]
    return _transform(surf.vertices, r_o_h, A_o_h), surf.faces


def _round_force(f):
    """A round force near ``f`` for the scale arrow (1, 2 or 5 times a power of ten)."""
    if not f > 0:
        return 1.0
    e = 10.0 ** np.floor(np.log10(f))
    return float(max(m * e for m in (1, 2, 5) if m * e <= f))


def _draw_hand(ax, hand, joint_angles, h, pts, gid_suffix):
    """Palm, links, joints and fingertip spheres of a hand at ``joint_angles``."""
    bases = np.array([f.r_b_h for f in hand.fingers])
    centre, normal = bases.mean(0), np.array([0.0, 0.0, 1.0])
    if len(bases) >= 3:
        # the palm polygon: bases in angular order about their centroid, in their best-fit plane
        d = bases - bases.mean(0)
        e = np.linalg.svd(d)[2]
        normal = e[2]
        bases = bases[np.argsort(np.arctan2(d @ e[1], d @ e[0]))]
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection
        palm = Poly3DCollection([bases], facecolor="0.8", edgecolor="0.45", alpha=0.5 if not gid_suffix else 0.15,
                                gid="palm" + gid_suffix)
        ax.add_collection3d(palm)
        h["palm"].append(palm)
    for f in hand.fingers:
        if f.name not in joint_angles:
            continue
        q = np.asarray(joint_angles[f.name], float)
        _, rs = f.joint_frames(q)
        r_j_h = np.array([f.r_b_h + f.A_b_h @ r for r in rs])
        (ln,) = ax.plot(*r_j_h.T, "-", color=HAND, lw=3.2, gid="finger-link" + gid_suffix)
        h["links"].append(ln)
        h["joints"].append(ax.scatter(*r_j_h[:-1].T, s=22, color=JOINT, depthshade=False,
                                      gid="finger-joint" + gid_suffix))
        c = f.tip_center_hand(q)
        u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 12), np.linspace(0, np.pi, 7))
        R = f.tip_radius or 1.0
        tip = ax.plot_wireframe(c[0] + R * np.cos(u) * np.sin(v), c[1] + R * np.sin(u) * np.sin(v),
                                c[2] + R * np.cos(v), color=JOINT, lw=0.5, gid="fingertip" + gid_suffix)
        h["tips"].append(tip)
        r_label_h = _label_point(r_j_h, centre, normal, 2.0 * R)
        ax.text(*r_label_h, f"finger {f.name}", fontsize=9, color="0.2", ha="center", va="center")
        pts.append(np.vstack([r_j_h, r_label_h]))       # the view's bounds hold the name too


def _label_point(r_j_h, centre, normal, gap):
    """Where a finger's name goes: beside its joint farthest from the hand's axis (the line through the bases'
    centre along the palm normal), pushed outwards by ``gap``, so that the names of fingers whose tips meet
    at the object stay apart.

    Parameters
    ----------
    r_j_h : (J, 3) array
        The finger's joints and tip, hand frame.
    centre, normal : (3,) array
        The bases' centre and the palm's unit normal (hand frame).
    gap : float
        How far outwards, in the drawing's length unit.

    Returns
    -------
    (3,) array
    """
    d = r_j_h - centre
    out = d - np.outer(d @ normal, normal)                # components across the hand's axis
    k = int(np.argmax(np.linalg.norm(out, axis=1)))
    n = np.linalg.norm(out[k])
    return r_j_h[k] + (gap * out[k] / n if n > 0 else 0.0)


def _draw_hole(ax, hole, h, pts, gid_suffix):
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
        h["hole"].append(ax.plot_surface(P[..., 0], P[..., 1], P[..., 2], color=HOLE, alpha=alpha, linewidth=0,
                                         gid="hole" + gid_suffix))
        pts.append(P.reshape(-1, 3))


def force_vectors_h(contacts, forces, A_o_h):
    """Per contact: the forces of the finger on the object in the hand frame, and which lie inside their
    exact cones (1e-9 slack).

    Parameters
    ----------
    contacts : list of dict
        The document's contact entries (``model``, ``rotation`` A_oi_o, ``mu_t``, ``mu_n``, ``f_max``).
    forces : list
        Per vertex the stacked contact forces (contact frames), as :func:`per_contact` reads them.
    A_o_h : (3, 3) array
        Object rotation.

    Returns
    -------
    vecs : list of (K, 3) array
        One per contact, one row per vertex.
    inside : list of (K,) bool array
    """
    vecs, inside = [], []
    for c, Fi in zip(contacts, per_contact(forces, contacts)):
        A_oi_h = A_o_h @ np.asarray(c["rotation"], float)
        f_t, f_z, _ = split_components(c["model"], Fi)
        vecs.append(np.column_stack([f_t, f_z]) @ A_oi_h.T)
        inside.append(in_cone(c["model"], Fi, float(c["mu_t"]), float(c.get("mu_n") or 0.0), _float(c.get("f_max")),
                              tol=1e-9))
    return vecs, inside


def draw_scene(ax, task, *, joint_angles=None, r_o_h=None, A_o_h=None, forces=None, contacts=None,
               contact_points_h=None, force_scale=None, bounds=None, gid_suffix=""):
    """Draw hand, object, hole and contact-force arrows into a 3-D axes; returns the handles.

    Parameters
    ----------
    ax : mpl_toolkits.mplot3d.Axes3D
    task : Task
    joint_angles : dict, optional
        finger -> (jno,) joint angles (default: the grasp's).
    r_o_h, A_o_h : (3,) array, (3, 3) array, optional
        The object pose in the hand frame (default: the grasp's).
    forces : list, optional
        Per vertex the per-contact forces (contact frames).
    contacts : list of dict, optional
        The document's contact entries (model, mu_t, f_max, rotation A_oi_o, position r_oi_o).
    contact_points_h : (n, 3) array, optional
        Contact points in the hand frame (default: r_o_h + A_o_h r_oi_o).
    force_scale : float, optional
        Length per force unit of the arrows (default: the largest force drawn is a third of the object's size).
    bounds : tuple of two (3,) array, optional
        The view box (lo, hi); default: everything drawn.
    gid_suffix : str
        Appended to every artist's gid (a second view of the same scene).

    Returns
    -------
    dict
        ``links`` (one Line per finger), ``joints``, ``tips`` (one per finger), ``object``, ``hole``, ``arrows``
        (one per contact and vertex), ``force_scale``, ``scale_force`` (the force the scale arrow stands for),
        ``bounds``.
    """
    g = task.grasp
    r_o_h = g.r_o_h if r_o_h is None else np.asarray(r_o_h, float)
    A_o_h = g.A_o_h if A_o_h is None else np.asarray(A_o_h, float)
    joint_angles = dict(g.joint_angles or {}) if joint_angles is None else joint_angles
    h = {"links": [], "joints": [], "tips": [], "object": [], "hole": [], "arrows": [], "palm": []}
    pts = [np.asarray(r_o_h)[None, :]]
    if g.hand is not None:
        _draw_hand(ax, g.hand, joint_angles, h, pts, gid_suffix)
    _draw_object(ax, task, r_o_h, A_o_h, h, pts, gid_suffix)
    hole = hole_geometry(task)
    if hole is not None:
        _draw_hole(ax, hole, h, pts, gid_suffix)
    if forces is not None and contacts is not None:
        if contact_points_h is None:
            contact_points_h = [r_o_h + A_o_h @ np.asarray(c["position"], float) for c in contacts]
        _draw_force_arrows(ax, contacts, forces, A_o_h, contact_points_h, force_scale, h, pts, gid_suffix)
    allp = np.concatenate(pts)
    h["bounds"] = (allp.min(0), allp.max(0))
    lo, hi = (allp.min(0), allp.max(0)) if bounds is None else bounds
    if "force_scale" in h:
        lo = np.minimum(lo, _draw_force_scale(ax, lo, hi, h, task.units.force, gid_suffix))
    _frame_view(ax, lo, hi, task.units.length)
    return h


def _draw_object(ax, task, r_o_h, A_o_h, h, pts, gid_suffix):
    """The object's surfaces (or its triangle mesh) at pose (r_o_h, A_o_h); their points join ``pts``."""
    if task.object.shape == "mesh":     # a triangle mesh object: its faces, in the hand frame
        V, faces = mesh_of(task, r_o_h, A_o_h)
        h["object"].append(ax.plot_trisurf(V[:, 0], V[:, 1], V[:, 2], triangles=faces, color=OBJECT, alpha=0.35,
                                           linewidth=0, gid="object" + gid_suffix))
        pts.append(V)
    for X, Y, Z in ([] if task.object.shape == "mesh" else object_mesh(task.object)):
        P = _transform(np.stack([X, Y, Z], -1).reshape(-1, 3), r_o_h, A_o_h).reshape(X.shape + (3,))
        h["object"].append(ax.plot_surface(P[..., 0], P[..., 1], P[..., 2], color=OBJECT, alpha=0.35, linewidth=0,
                                           gid="object" + gid_suffix))
        pts.append(P.reshape(-1, 3))


def _draw_force_arrows(ax, contacts, forces, A_o_h, contact_points_h, force_scale, h, pts, gid_suffix):
    """One arrow per contact and vertex, ending at the contact point (the finger pushes on the object),
    green inside its exact cone and red outside; sets ``h["force_scale"]`` and ``h["scale_force"]``."""
    vecs, inside = force_vectors_h(contacts, forces, A_o_h)
    fmax = max([np.linalg.norm(v, axis=1).max(initial=0.0) for v in vecs] + [1e-12])
    if force_scale is None:
        span = np.ptp(np.concatenate(pts[1:] or pts), axis=0).max()
        force_scale = 0.35 * span / fmax
    for p, v, ok in zip(contact_points_h, vecs, inside):
        pts.append(p - force_scale * v)       # the view holds the whole arrows
        for vk, okk in zip(v, ok):
            a = ax.quiver(*(p - force_scale * vk), *(force_scale * vk), color=INSIDE if okk else OUTSIDE,
                          lw=1.1, arrow_length_ratio=0.25, gid=SCENE_ARROW_GID + gid_suffix)
            h["arrows"].append(a)
    h["force_scale"] = force_scale
    h["scale_force"] = _round_force(0.6 * fmax)


def _draw_force_scale(ax, lo, hi, h, unit, gid_suffix):
    """The scale arrow along x_h, a little below the bottom front corner (lo) of what is drawn (so that its label
    stays clear of the finger names), labelled with its force; returns its start (3,)."""
    span = np.max(np.asarray(hi) - lo)
    start = np.array([lo[0], lo[1] - 0.12 * span, lo[2]], float)
    length = h["force_scale"] * h["scale_force"]
    ax.quiver(*start, length, 0, 0, color=LIMIT, lw=2.0, arrow_length_ratio=0.2, gid="force-scale" + gid_suffix)
    ax.text(*(start - np.array([0.02 * span, 0.0, 0.0])), f"scale: {h['scale_force']:g} {unit} ", ha="right",
            va="center", fontsize=9.5, color=LIMIT)
    return start


def _frame_view(ax, lo, hi, length):
    """A cube view around the box (lo, hi) with equal axes, labelled in the length unit."""
    centre, half = (np.asarray(hi) + lo) / 2, np.max(np.asarray(hi) - lo) / 2 * 1.12   # room for the names
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel(f"x_h [{length}]", fontsize=9)
    ax.set_ylabel(f"y_h [{length}]", fontsize=9)
    ax.set_zlabel(f"z_h [{length}]", fontsize=9)
    ax.tick_params(labelsize=8)


def separating_azimuth(task, elev=22.0, joint_angles=None):
    """The view azimuth (deg, in 5 deg steps) at which the fingertips and middle joints lie farthest apart on
    the picture: the fingers then do not hide each other.

    Parameters
    ----------
    task : Task
    elev : float
        The view's elevation (deg).
    joint_angles : dict, optional
        finger -> joint angles (default: the grasp's).

    Returns
    -------
    float
        -60 when fewer than two fingers are drawn.
    """
    g = task.grasp
    if g.hand is None:
        return -60.0
    joint_angles = dict(g.joint_angles or {}) if joint_angles is None else joint_angles
    P = []
    for f in g.hand.fingers:
        if f.name in joint_angles:
            q = np.asarray(joint_angles[f.name], float)
            _, rs = f.joint_frames(q)
            P.append([f.r_b_h + f.A_b_h @ rs[len(rs) // 2], f.tip_center_hand(q)])
    if len(P) < 2:
        return -60.0
    P = np.asarray(P)                                # (fingers, 2, 3)
    el = np.deg2rad(elev)
    best, best_az = -1.0, -60.0
    for az in np.arange(-180.0, 180.0, 5.0):
        a = np.deg2rad(az)
        right = np.array([-np.sin(a), np.cos(a), 0.0])
        up = np.array([-np.cos(a) * np.sin(el), -np.sin(a) * np.sin(el), np.cos(el)])
        uv = np.stack([P @ right, P @ up], -1)        # (fingers, 2, 2) on the picture plane
        d = min(np.linalg.norm(uv[i] - uv[j], axis=-1).min() for i in range(len(P)) for j in range(i + 1, len(P)))
        if d > best + 1e-9:
            best, best_az = d, az
    return float(best_az)


def scene_figure(task, doc=None, *, vertex=None, title=None, elev=22, azim=None):
    """Fig. 9: the hand holding the object (and the hole) with the document's contact forces, in a 3-D view
    that separates the fingers and a view from above.

    Parameters
    ----------
    task : Task
    doc : dict, optional
        A document with ``contacts`` and contact forces (none: no arrows).
    vertex : int, optional
        Only this vertex's forces (None: one arrow per contact and vertex).
    title : str, optional
    elev, azim : float
        3-D view angles (deg); ``azim`` None: :func:`separating_azimuth`.

    Returns
    -------
    fig : matplotlib.figure.Figure
    h : dict
        :func:`draw_scene`'s handles of the 3-D view (the view from above has the same artists with gids
        ending in ``-top``).

    Raises
    ------
    KdhError
        For a vertex the force area does not have.
    """
    plt = require_matplotlib()
    fig = plt.figure(figsize=(11.5, 6.2), dpi=DPI)
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    top = fig.add_subplot(1, 2, 2, projection="3d")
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
    ax.view_init(elev=elev, azim=separating_azimuth(task, elev) if azim is None else azim)
    draw_scene(top, task, forces=forces, contacts=contacts, force_scale=h.get("force_scale"), gid_suffix="-top")
    top.view_init(elev=89.9, azim=-90)
    top.set_zticks([])
    top.set_zlabel("")
    ax.set_title("3-D view", fontsize=11)
    top.set_title("from above (looking down z_h)", fontsize=11)
    which = "all vertices" if vertex is None else f"vertex {vertex}"
    fig.suptitle(title or f"{task.name}: hand, object and contact forces {label} ({which})", fontsize=13)
    fig.text(0.5, 0.02, "arrows: the finger's force on the object, ending at the contact; green inside the "
             "friction cone, red outside; the grey arrow is the force scale", ha="center", fontsize=10, color="0.3")
    fig.subplots_adjust(left=0.0, right=0.98, bottom=0.06, top=0.9, wspace=0.02)
    return fig, h
