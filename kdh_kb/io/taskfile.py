"""Declarative task files (YAML): safe loading with line numbers, schema validation, the Task object.

Every error names the file, the key path (``contacts[1].mu_t``) and the line.  Reading and parsing
(``read_source``, ``load_yaml_with_lines``: safe loading, duplicate keys refused, bounded) live in
yaml_lines.py; ``validate`` refuses non-finite numbers anywhere, then checks the schema.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import numpy as np

from kdh_kb.errors import GraspError, TaskError, UnreachableError
from kdh_kb.io.hands import described_hand, is_described
from kdh_kb.io.meshes import mesh_object_surfaces, resolve_mesh_path
from kdh_kb.io import limits
from kdh_kb.io.schema import TASK_SCHEMA, WRENCH_KEYS
from kdh_kb.io.yaml_lines import (  # noqa: F401  (read_source and the YAML helpers are imported from here)
    TaskLoader,
    check_numbers,
    key_path_str,
    line_of,
    load_yaml_with_lines,
    read_source,
)
from kdh_kb.math import surfaces
from kdh_kb.math.hull import extreme_rows, unique_rows  # noqa: F401  (the force area's keep: modes)
from kdh_kb.math.rigid import check_rotation, frame_from_normal, rot_x, rot_y, rot_z, rotation_between
from kdh_kb.models.grasp import Contact, Grasp
from kdh_kb.models.kdh import kdh_hand
from kdh_kb.models.kinematics import Finger, Hand, Joint

ON_SURFACE_RTOL = 1e-3   # a contact point may lie this far (relative to the object size) off its surface


@cache
def task_validator():
    """The task-file schema's validator, built on first use (jsonschema is imported where it is needed).

    Returns
    -------
    jsonschema.Draft202012Validator
    """
    import jsonschema

    return jsonschema.Draft202012Validator(TASK_SCHEMA)


# ------------------------------------------------------------------------------------------------
@dataclass
class ForceArea:
    """The task force area EA: external wrenches on the object (object frame), one row a vertex."""

    vertices: np.ndarray
    keep: str = "all"
    source: str = "vertices"


@dataclass
class Task:
    name: str
    path: Path | None
    units: dict
    grasp: Grasp
    force_area: ForceArea
    object: dict
    hand_spec: object
    planner: dict = field(default_factory=dict)
    optimizer: dict = field(default_factory=dict)
    motions: list = field(default_factory=list)
    rules: list = field(default_factory=list)
    tolerances: dict = field(default_factory=dict)
    simulator: dict = field(default_factory=dict)
    raw: dict = field(default_factory=dict)
    lines: dict = field(default_factory=dict)
    contact_offsets: dict = field(default_factory=dict)   # mesh objects: signed distance of each given point

    @property
    def base_dir(self):
        return self.path.parent if self.path else Path.cwd()


class _Ctx:
    """Error helper bound to one file: ``ctx.fail(message, path)`` raises a located TaskError."""

    def __init__(self, source, lines):
        self.source, self.lines = source, lines

    def fail(self, message, path=()):
        raise TaskError(message, self.source, key_path_str(path) or None, line_of(self.lines, path))


def validate(data, source, lines, validator=None, explain=None):
    """Schema validation; raises one TaskError listing every breach, each with its line.

    ``validator`` and ``explain`` default to the task-file schema and its messages (sweep specs pass theirs).
    """
    validator, explain = validator or task_validator(), explain or _explain
    check_numbers(data, source, lines)
    errors = sorted(validator.iter_errors(data), key=lambda e: (list(map(str, e.absolute_path)), e.message))
    if not errors:
        return
    msgs = []
    for e in errors[:20]:
        path = tuple(e.absolute_path)
        line = line_of(lines, path)
        where = f"{source}:{line}" if line else str(source)
        msgs.append(f"{where}: at '{key_path_str(path) or '<top>'}': {explain(e)}")
    extra = f"\n(and {len(errors) - 20} more)" if len(errors) > 20 else ""
    first = errors[0]
    err = TaskError("\n".join(msgs) + extra)
    err.path, err.key_path = source, key_path_str(tuple(first.absolute_path))
    err.line = line_of(lines, tuple(first.absolute_path))
    raise err


def _explain(e):
    from jsonschema.exceptions import best_match

    if e.validator == "additionalProperties":
        allowed = sorted(e.schema.get("properties", {}))
        extra = sorted(set(e.instance) - set(allowed), key=str)
        return f"unknown key(s) {extra}; allowed keys are {allowed}"
    if e.validator == "oneOf" and all(set(sub) == {"required"} for sub in e.validator_value):
        keys = [k for sub in e.validator_value for k in sub["required"]]
        return f"give exactly one of {keys}"
    if e.validator in ("oneOf", "anyOf") and e.context:
        # a mapping that has every required key of one branch (hand: {builtin: ...}) meant that branch:
        # its own errors say what is wrong (an unknown builtin), not the other branches' unknown keys
        if isinstance(e.instance, dict):
            meant = {i for i, sub in enumerate(e.validator_value)
                     if isinstance(sub, dict) and sub.get("required") and set(sub["required"]) <= set(e.instance)}
            if len(meant) == 1:
                own = [c for c in e.context if c.relative_schema_path and c.relative_schema_path[0] in meant]
                if own:
                    return _explain(best_match(own))
        # the most specific sub-error is the most helpful: skip branches refused only for their type
        specific = [c for c in e.context if c.validator not in ("const", "type", "enum")] or list(e.context)
        best = best_match(specific)
        return best.message
    return e.message


# ------------------------------------------------------------------------------------------------
def load_task(path):
    """Read, validate and build a task file.  Raises TaskError for every user mistake."""
    path = Path(path)
    return load_task_text(read_source(path), path)


def load_task_text(text, path=None):
    source = str(path) if path else "<string>"
    data, lines = load_yaml_with_lines(text, source)
    if not isinstance(data, dict):
        raise TaskError("a task file is a mapping of keys (task, object, contacts, force_area, ...)", source, None, 1)
    if "sweep" in data and "task" not in data:
        raise TaskError("this is a sweep spec (top-level 'sweep'), not a task file: run it with kdh-plan batch "
                        "(docs/batch.md)", source, "sweep", lines.get(("sweep",)))
    validate(data, source, lines)
    return build_task(data, Path(path) if path else None, lines)


def build_task(data, path=None, lines=None):
    """Build a Task from already-parsed data (batch sweeps use this on modified copies)."""
    lines = lines or {}
    source = str(path) if path else "<task>"
    ctx = _Ctx(source, lines)
    validate(data, source, lines)
    check_workload(data, ctx)
    units = {"length": "mm", "force": "mN", "moment": "mN*mm", "angle": "rad"} | data.get("units", {})
    ang = np.pi / 180.0 if units["angle"] == "deg" else 1.0
    hand_spec = data.get("hand", "none")
    if is_described(hand_spec):
        hand = described_hand(hand_spec, units, ang, ctx, path.parent if path else Path.cwd())
    else:
        hand = _build_hand(hand_spec, ang, ctx)
    obj = data["object"]
    if "mesh" in obj:   # the object section as every later reader sees it: shape "mesh", the resolved file
        obj = dict(obj, shape="mesh", mesh=str(resolve_mesh_path(obj["mesh"], path.parent if path else Path.cwd()).absolute()))
    shape_surfaces = _object_surfaces(obj, ctx)
    r_o_h = np.asarray(obj["position"], float)
    A_o_h = _rotation(obj.get("rotation"), ang, ctx, ("object", "rotation"))
    contacts = [_build_contact(i, c, shape_surfaces, obj, hand, ang, ctx) for i, c in enumerate(data["contacts"])]
    joint_angles = _joint_angles(data.get("joint_angles"), hand, contacts, ang, ctx)
    try:
        grasp = Grasp(contacts, hand, r_o_h, A_o_h, joint_angles=joint_angles,
                      null_basis=data.get("null_basis", "auto"))
    except UnreachableError as exc:
        idx = next(i for i, c in enumerate(contacts) if c.finger == exc.finger)
        ctx.fail(exc.describe((data.get("units") or {}).get("length")), ("contacts", idx))
    except GraspError as exc:
        ctx.fail(str(exc), ("contacts",))
    if hand is not None:
        for i, c in enumerate(contacts):
            if c.finger is not None:
                finger = hand.finger(c.finger)
                q = grasp.joint_angles[c.finger]
                if joint_angles and c.finger in joint_angles:
                    # given angles replace the IK: the fingertip must still touch its contact
                    r_f_h = finger.forward_hand(q)[0]
                    miss = float(np.linalg.norm(r_f_h - grasp.tip_center_target(c)))
                    if miss > ON_SURFACE_RTOL * _object_scale(obj):
                        ctx.fail(f"finger {c.finger}: with these joint angles the fingertip centre is {miss:.4g} "
                                 f"length units from where it touches contact {c.name} (at most "
                                 f"{ON_SURFACE_RTOL * _object_scale(obj):.3g}); leave joint_angles out to use the IK",
                                 ("joint_angles", _joint_angles_key(data["joint_angles"], c.finger)))
                if not finger.within_limits(q):
                    ctx.fail(f"finger {c.finger}: joint angles {np.round(np.rad2deg(q), 2).tolist()} deg break the "
                             f"joint limits", ("contacts", i))
    force_area = _build_force_area(data["force_area"], ctx)
    return Task(
        name=data["task"], path=path, units=units, grasp=grasp, force_area=force_area, object=obj,
        contact_offsets=_contact_offsets(data["contacts"], grasp, shape_surfaces) if obj["shape"] == "mesh" else {},
        hand_spec=data.get("hand", "none"), planner=data.get("planner", {}),
        optimizer=_capped(data.get("optimizer", {})),
        motions=data.get("motions", []), rules=data.get("rules", []), tolerances=data.get("tolerances", {}),
        simulator=data.get("simulator", {}), raw=data, lines=lines,
    )


def _contact_offsets(specs, grasp, shape_surfaces):
    """Signed distance (outside > 0) from each given contact point to the mesh it was projected onto."""
    surf = shape_surfaces["surface"]
    return {c.name: surf.distance(spec["point"]) for c, spec in zip(grasp.contacts, specs)}


def check_workload(data, ctx):
    """Refuse, before any work, what would take more steps than ``limits`` state: a force-simulator depth step
    or tolerance sampling too fine, motions with too many steps, a planner eps0 below float resolution."""
    sim = data.get("simulator")
    if sim:
        d = sim["depth"]
        n_depth = (d["end"] - d["start"]) / d["step"] + 1
        if n_depth > limits.MAX_DEPTH_STEPS:
            ctx.fail(f"the depth from {d['start']:g} to {d['end']:g} in steps of {d['step']:g} takes {n_depth:.4g} "
                     f"steps (at most {limits.MAX_DEPTH_STEPS})", ("simulator", "depth", "step"))
        tol, samp = data.get("tolerances", {}), sim.get("sampling", {})
        counts = {k: abs(tol[k][1] - tol[k][0]) / samp[k] + 3 if k in samp and k in tol else 3
                  for k in ("x", "z", "phi_y")}     # the lattice inside [lo, hi] and both ends
        n_sim = max(n_depth, 1) * float(np.prod(list(counts.values())))
        if n_sim > limits.MAX_SIMULATOR_STEPS:
            worst = max(counts, key=counts.get)
            ctx.fail(f"the tolerance sampling takes {n_sim:.4g} simulator steps ({n_depth:.4g} depths x the samples "
                     f"of x, z and phi_y; at most {limits.MAX_SIMULATOR_STEPS}): give a coarser step",
                     ("simulator", "sampling", worst))
    steps = [m["motion_spec"].get("steps", 100) for m in data.get("motions", [])]
    if sum(steps) > limits.MAX_MOTION_STEPS:
        ctx.fail(f"the motions take {sum(steps)} steps in all (at most {limits.MAX_MOTION_STEPS})",
                 ("motions", int(np.argmax(steps)), "motion_spec", "steps"))
    eps0 = data.get("planner", {}).get("eps0")
    f_max = [c["f_max"] for c in data["contacts"] if "f_max" in c]
    if eps0 is not None and len(f_max) == len(data["contacts"]) and eps0 < limits.EPS0_RTOL * min(f_max):
        ctx.fail(f"eps0 = {eps0:g} is below {limits.EPS0_RTOL:g} x the smallest f_max ({min(f_max):g}): the "
                 f"stability interval lies within [0, f_max] and cannot be bisected that finely in floating "
                 f"point; give eps0 >= {limits.EPS0_RTOL * min(f_max):g}", ("planner", "eps0"))


def _capped(optimizer):
    """The optimizer section with ``hj.workers`` capped by the machine's cores (a file cannot start more)."""
    hj = optimizer.get("hj", {})
    if hj.get("workers", 0) <= limits.max_workers():
        return optimizer
    return dict(optimizer, hj=dict(hj, workers=limits.max_workers()))


def _joint_angles_key(given, finger_name):
    """The key of ``joint_angles`` in the file that names ``finger_name`` (for the line of an error)."""
    return next((k for k in given if str(k) == finger_name), finger_name)


def _joint_angles(given, hand, contacts, ang, ctx):
    """``joint_angles: {finger: [q...]}`` checked against the hand: a finger that makes a contact, jno angles."""
    if given is None:
        return None
    if hand is None:
        ctx.fail("joint angles need a hand (the task has hand: none)", ("joint_angles",))
    used = {c.finger for c in contacts}
    out = {}
    for key, q in given.items():
        path = ("joint_angles", key)
        names = [f.name for f in hand.fingers]
        try:
            finger = hand.finger(int(key) if isinstance(key, int) and str(key) not in names else str(key))
        except KeyError as exc:
            ctx.fail(str(exc.args[0]), path)
        if finger.name not in used:
            ctx.fail(f"finger {finger.name} makes no contact in this task, so it has no joint angles to give", path)
        if len(q) != finger.jno:
            ctx.fail(f"finger {finger.name} has {finger.jno} joints, got {len(q)} joint angle(s)", path)
        out[finger.name] = np.asarray(q, float) * ang
    return out


def _rotation(spec, ang, ctx, path):
    if spec is None:
        return np.eye(3)
    if isinstance(spec, dict):
        r, p, y = np.asarray(spec["rpy"], float) * ang
        return rot_z(y) @ rot_y(p) @ rot_x(r)
    try:
        return check_rotation(spec, "rotation")
    except ValueError as exc:
        ctx.fail(str(exc), path)


def _build_hand(spec, ang, ctx):
    if spec == "none":
        return None
    if "builtin" in spec:
        kw = {"tau_limit": spec["tau_limit"]} if "tau_limit" in spec else {}
        return kdh_hand(**kw)
    fingers = []
    for i, f in enumerate(spec["fingers"]):
        joints = []
        for j, js in enumerate(f["joints"]):
            q_min, q_max = js.get("q_min", -np.pi / ang), js.get("q_max", np.pi / ang)  # default: a full turn
            if q_min > q_max:
                ctx.fail("q_min is larger than q_max", ("hand", "fingers", i, "joints", j))
            t_min, t_max = js.get("tau_min", -np.inf), js.get("tau_max", np.inf)
            if t_min > t_max:
                ctx.fail("tau_min is larger than tau_max", ("hand", "fingers", i, "joints", j))
            joints.append(Joint(a=js["a"], alpha=js["alpha"] * ang, d=js.get("d", 0.0),
                                offset=js.get("offset", 0.0) * ang, q_min=q_min * ang, q_max=q_max * ang,
                                tau_min=t_min, tau_max=t_max))
        A_b_h = _rotation(f["base"].get("rotation"), ang, ctx, ("hand", "fingers", i, "base", "rotation"))
        fingers.append(Finger(name=str(f["name"]), r_b_h=f["base"]["position"], A_b_h=A_b_h, joints=joints,
                              tip_radius=f.get("tip_radius", 0.0), elbow=f.get("elbow", -1)))
    try:
        return Hand(spec["name"], fingers)
    except ValueError as exc:
        ctx.fail(str(exc), ("hand", "fingers"))


def contact_frame(n_o, A_gauss, kind):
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
                "top": surfaces.BoxFace((R, R, L / 2), "+z"), "bottom": surfaces.BoxFace((R, R, L / 2), "-z")}
    size = np.asarray(_need(obj, "size", shape, ctx), float) / 2
    return {face: surfaces.BoxFace(tuple(size), face) for face in ("+x", "-x", "+y", "-y", "+z", "-z")}


def _object_scale(obj):
    if obj["shape"] == "mesh":
        return mesh_object_surfaces(obj, Path.cwd(), None)["surface"].size
    for k in ("radius", "length"):
        if k in obj:
            return float(obj[k])
    return float(max(obj.get("size", obj.get("semi_axes", [1.0]))))


def _contact_tolerance(obj):
    """How far a contact point may lie from the object's surface (length units)."""
    return float(obj.get("contact_tolerance", ON_SURFACE_RTOL * _object_scale(obj)))


def _build_contact(i, c, shape_surfaces, obj, hand, ang, ctx):
    path = ("contacts", i)
    names = list(shape_surfaces)
    if "surface" in c and c["surface"] not in shape_surfaces:
        ctx.fail(f"a {obj['shape']} has surfaces {names}, not {c['surface']!r}", path + ("surface",))
    if "u" in c and obj["shape"] == "mesh":
        ctx.fail("a mesh has no surface parameters u: give the contact's point (it is projected onto the mesh)",
                 path + ("u",))
    if "u" in c:
        sname = c.get("surface", names[0])
        surf = shape_surfaces[sname]
        u = np.asarray(c["u"], float)
        if surf.kind in ("sphere", "ellipsoid"):
            u = u * ang
        elif surf.kind == "cylinder":
            u = np.array([u[0] * ang, u[1]])
        if not surf.in_domain(u):
            ctx.fail(f"surface parameters {c['u']} lie outside the {sname} surface", path + ("u",))
        point = surf.point(u)
    else:
        point = np.asarray(c["point"], float)
        if "surface" in c:
            sname = c["surface"]
        else:  # the nearest surface
            sname = min(names, key=lambda n: shape_surfaces[n].on_surface_error(point))
        surf = shape_surfaces[sname]
        u = surf.parameters_of(point)
        off = surf.on_surface_error(point)
        if off > _contact_tolerance(obj) or not surf.in_domain(u):
            where = "surface" if sname == "surface" else f"{sname} surface"
            ctx.fail(f"the contact point {c['point']} is {off:.4g} length units off the {obj['shape']}'s "
                     f"{where} (or outside it); at most {_contact_tolerance(obj):.3g} is allowed", path + ("point",))
        point = surf.point(u)
    A_oi_o = contact_frame(surf.frame(u)[:, 2], surf.frame(u), c.get("frame", obj.get("contact_frames", "gauss")))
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
    mu_t = float(c.get("mu_t", 0.0))
    if model in ("PF", "SF") and "mu_t" not in c:
        ctx.fail(f"a {model} contact needs 'mu_t'", path)
    if model == "SF" and "mu_n" not in c:
        ctx.fail("an SF contact needs 'mu_n'", path)
    return Contact(model=model, r_oi_o=point, A_oi_o=A_oi_o, mu_t=mu_t, mu_n=float(c.get("mu_n", 0.0)),
                   f_max=float(c.get("f_max", np.inf)), finger=finger,
                   name=str(c.get("name", f"c{i + 1}")))


def box_vertices(ranges, keep="all"):
    """The 2^6 corners of a box [lo, hi] per wrench component (rows fx..mz), paper order.

    ``keep``: "all" keeps the 64 (repeats where lo == hi), "distinct" drops repeats.
    For a box every distinct corner is extreme, so "extreme" equals "distinct" here.
    """
    corners = np.array(list(itertools.product(*[(lo, hi) for lo, hi in ranges])), float)
    return corners if keep == "all" else unique_rows(corners)


def _build_force_area(fa, ctx):
    keep = fa.get("keep", "all")
    if "box" in fa:
        ranges = []
        for k in WRENCH_KEYS:
            lo, hi = fa["box"][k]
            if lo > hi:
                lo, hi = hi, lo  # the paper writes [0, -33000]: a range, whichever end comes first
            ranges.append((lo, hi))
        V = box_vertices(ranges, keep)
        source = "box"
    else:
        V = np.asarray(fa["vertices"], float)
        source = fa.get("source", "vertices")
        if keep == "distinct":
            V = unique_rows(V)
        elif keep == "extreme":
            V = extreme_rows(V)
    V = V * fa.get("scale", 1.0)
    if not np.all(np.isfinite(V)):
        ctx.fail("force area vertices must be finite numbers", ("force_area",))
    return ForceArea(vertices=V, keep=keep, source=source)
