"""The object and the contacts of a task: the object's surfaces, each contact's point on them, its frame,
finger and friction, read once and checked (every breach a located TaskError, ``ctx.fail``)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from kdh_kb.io.hands import rotation_of
from kdh_kb.io.meshes import mesh_object_surfaces, resolve_mesh_path
from kdh_kb.io.sections import ContactSection, object_section
from kdh_kb.math import surfaces
from kdh_kb.math.planar_surfaces import BoxFace
from kdh_kb.math.rigid import frame_from_normal, rotation_between
from kdh_kb.models.grasp import Contact

ON_SURFACE_RTOL = 1e-3   # a contact point may lie this far (relative to the object size) off its surface


def read_object(spec, base_dir, ang, ctx):
    """The object section with its surfaces (a mesh file resolved against the task's folder and read).

    Parameters
    ----------
    spec : dict
        The schema-validated ``object`` mapping.
    base_dir : Path
        The folder a relative mesh file name is read against.
    ang : float
        Radians per task angle unit (the object's rotation).
    ctx : object
        Raises, with ``ctx.fail(message, key_path)``, a shape without its sizes or a mesh that cannot be read.

    Returns
    -------
    ObjectSection
    """
    mesh_path = resolve_mesh_path(spec["mesh"], base_dir).absolute() if "mesh" in spec else None
    A_o_h = rotation_of(spec.get("rotation"), ang, ctx, ("object", "rotation"))
    if mesh_path is not None:
        spec = dict(spec, shape="mesh", mesh=str(mesh_path))
    return object_section(spec, mesh_path, A_o_h, _object_surfaces(spec, ctx))


def _contact_frame(n_o, A_gauss, kind):
    """The contact frame A_oi,o with z = the outward normal n_o (object frame).

    ``gauss``: the surface's Gauss frame (x along the first parameter's tangent); ``paper``: section 3.3's
    R(d, delta), the rotation about d = (0,0,1) x n / sin(delta) by delta = acos(z . n) that turns the
    object's z axis into n (at n = -z, where d is undefined, a half turn about an axis normal to z).
    """
    return rotation_between([0.0, 0.0, 1.0], n_o) if kind == "paper" else A_gauss


def _need(obj, key, shape, ctx):
    if key not in obj:
        ctx.fail(f"a {shape} object needs '{key}'", ("object",))
    return obj[key]


def _object_surfaces(obj, ctx):
    """Named surfaces of the object shape, each given in the object frame."""
    shape = obj["shape"]
    if shape == "mesh":
        return mesh_object_surfaces(obj, Path.cwd(), ctx)
    if shape == "sphere":
        return {"surface": surfaces.Sphere(_need(obj, "radius", shape, ctx))}
    if shape == "ellipsoid":
        return {"surface": surfaces.Ellipsoid(tuple(_need(obj, "semi_axes", shape, ctx)))}
    if shape == "cylinder":
        R, L = _need(obj, "radius", shape, ctx), _need(obj, "length", shape, ctx)
        return {"side": surfaces.Cylinder(R, L),
                "top": BoxFace((R, R, L / 2), "+z"), "bottom": BoxFace((R, R, L / 2), "-z")}
    size = np.asarray(_need(obj, "size", shape, ctx), float) / 2
    return {face: BoxFace(tuple(size), face) for face in ("+x", "-x", "+y", "-y", "+z", "-z")}


def object_scale(obj):
    """The object's size (length units): a mesh's, else its radius, length or largest extent.

    Parameters
    ----------
    obj : ObjectSection
        The object with its surfaces.

    Returns
    -------
    float
    """
    if obj.shape == "mesh":
        return obj.surfaces["surface"].size
    for value in (obj.radius, obj.length):
        if value is not None:
            return float(value)
    return float(max(obj.size or obj.semi_axes or (1.0,)))


def _contact_tolerance(obj):
    """How far a contact point may lie from the object's surface (length units)."""
    return float(obj.contact_tolerance if obj.contact_tolerance is not None else ON_SURFACE_RTOL * object_scale(obj))


def read_contact(i, c, obj, hand, ang, ctx):
    """(Contact, ContactSection) of ``contacts[i]``: its point on the object (from ``u`` or projected), its
    frame, finger and friction.

    Parameters
    ----------
    i : int
        The contact's place in ``contacts``.
    c : dict
        Its schema-validated mapping.
    obj : ObjectSection
        The object it lies on (its surfaces).
    hand : Hand or None
        The hand whose finger makes the contact.
    ang : float
        Radians per task angle unit (surface parameters u).
    ctx : object
        Its ``fail(message, key_path)`` raises the TaskError of a point off the surface, an unknown finger,
        a missing friction coefficient.

    Returns
    -------
    tuple
        The Contact (object frame) and its ContactSection.
    """
    path = ("contacts", i)
    sname, u = _surface_point(path, c, obj, ang, ctx)
    surf = obj.surfaces[sname]
    frame = c.get("frame", obj.contact_frames)
    A_oi_o = _contact_frame(surf.frame(u)[:, 2], surf.frame(u), frame)
    if "x_axis" in c:
        A_oi_o = frame_from_normal(A_oi_o[:, 2], c["x_axis"])
    finger = c.get("finger")
    if finger is not None:
        if hand is None:
            ctx.fail("the contact names a finger but the task has no hand", path + ("finger",))
        names = [f.name for f in hand.fingers]
        key = int(finger) if isinstance(finger, int) and str(finger) not in names else str(finger)
        try:
            finger = hand.finger(key).name  # by name, or by 1-based index
        except KeyError as exc:
            ctx.fail(str(exc.args[0]), path + ("finger",))
    elif hand is not None:
        ctx.fail("with a hand, every contact names its finger", path)
    model = c["model"]
    if model in ("PF", "SF") and "mu_t" not in c:
        ctx.fail(f"a {model} contact needs 'mu_t'", path)
    if model == "SF" and "mu_n" not in c:
        ctx.fail("an SF contact needs 'mu_n'", path)
    offset = surf.distance(c["point"]) if obj.shape == "mesh" else None
    contact = Contact(model=model, r_oi_o=surf.point(u), A_oi_o=A_oi_o, mu_t=float(c.get("mu_t", 0.0)),
                      mu_n=float(c.get("mu_n", 0.0)), f_max=float(c.get("f_max", np.inf)), finger=finger,
                      name=str(c.get("name", f"c{i + 1}")))
    return contact, ContactSection(surface=sname, frame=str(frame), offset=offset)


def _surface_point(path, c, obj, ang, ctx):
    """(surface name, parameters u) of a contact: from its ``u`` (task angle units) on the given or first
    surface, or its ``point`` projected onto the given or nearest surface (within the contact tolerance)."""
    names = list(obj.surfaces)
    if "surface" in c and c["surface"] not in obj.surfaces:
        ctx.fail(f"a {obj.shape} has surfaces {names}, not {c['surface']!r}", path + ("surface",))
    if "u" in c and obj.shape == "mesh":
        ctx.fail("a mesh has no surface parameters u: give the contact's point (it is projected onto the mesh)",
                 path + ("u",))
    if "u" in c:
        sname = c.get("surface", names[0])
        surf = obj.surfaces[sname]
        u = np.asarray(c["u"], float)
        if surf.kind in ("sphere", "ellipsoid"):
            u = u * ang
        elif surf.kind == "cylinder":
            u = np.array([u[0] * ang, u[1]])
        if not surf.in_domain(u):
            ctx.fail(f"surface parameters {c['u']} lie outside the {sname} surface", path + ("u",))
        return sname, u
    point = np.asarray(c["point"], float)
    sname = c["surface"] if "surface" in c else min(names, key=lambda n: obj.surfaces[n].on_surface_error(point))
    surf = obj.surfaces[sname]
    u = surf.parameters_of(point)
    off = surf.on_surface_error(point)
    if off > _contact_tolerance(obj) or not surf.in_domain(u):
        where = "surface" if sname == "surface" else f"{sname} surface"
        ctx.fail(f"the contact point {c['point']} is {off:.4g} length units off the {obj.shape}'s "
                 f"{where} (or outside it); at most {_contact_tolerance(obj):.3g} is allowed", path + ("point",))
    return sname, u
