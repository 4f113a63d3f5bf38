"""JSON Schema (draft 2020-12) of task files.  docs/task-files.md explains every key.

Each later capability owns its section here (``planner``, ``optimizer``, ``motions``, ``rules``,
``tolerances``); unknown keys are refused everywhere so that a typo is an error, not a silent default.

Numbers: ``minimum`` / ``exclusiveMinimum`` let NaN through (every comparison with NaN is false), and
``type: number`` takes infinities, so no field here refuses them: ``yaml_lines.check_numbers`` (run by
``taskfile.validate`` before this schema) refuses NaN, infinities and out-of-range numbers in every field,
including sections added later.  Cross-key work limits (steps, eps0) are in ``taskfile.check_workload``.
"""
from __future__ import annotations

from kdh_kb.io.limits import MAX_HJ_STARTS, MAX_SEED

NUMBER = {"type": "number"}
VEC3 = {"type": "array", "items": NUMBER, "minItems": 3, "maxItems": 3}
VEC6 = {"type": "array", "items": NUMBER, "minItems": 6, "maxItems": 6}
MAT3 = {"type": "array", "items": VEC3, "minItems": 3, "maxItems": 3}
RANGE = {"type": "array", "items": NUMBER, "minItems": 2, "maxItems": 2}
NAME = {"type": ["string", "integer"]}

ROTATION = {
    "description": "a 3x3 matrix (columns = the frame's axes) or {rpy: [roll, pitch, yaw]} (task angle units)",
    "oneOf": [
        MAT3,
        {"type": "object", "additionalProperties": False, "required": ["rpy"], "properties": {"rpy": VEC3}},
    ],
}

POSE = {
    "type": "object",
    "additionalProperties": False,
    "required": ["position"],
    "properties": {"position": VEC3, "rotation": ROTATION},
}

JOINT = {
    "type": "object",
    "additionalProperties": False,
    "required": ["a", "alpha"],
    "properties": {
        "a": NUMBER, "alpha": NUMBER, "d": NUMBER, "offset": NUMBER,
        "q_min": NUMBER, "q_max": NUMBER, "tau_min": NUMBER, "tau_max": NUMBER,
    },
}

FINGER = {
    "type": "object",
    "additionalProperties": False,
    "required": ["name", "base", "joints"],
    "properties": {
        "name": NAME,
        "base": POSE,
        "joints": {"type": "array", "items": JOINT, "minItems": 1},
        "tip_radius": {"type": "number", "minimum": 0},
        "elbow": {"enum": [-1, 1]},
    },
}

DESCRIBED_FINGER = {
    "type": "object",
    "additionalProperties": False,
    "required": ["name", "tip"],
    "properties": {
        "name": NAME,
        "tip": {"type": "string", "description": "the chain's tip link (URDF) or body (MJCF)"},
        "base": {"type": "string", "description": "the link/body the finger starts at (default: the palm)"},
        "tip_radius": {"type": "number", "minimum": 0},
        "tip_center": VEC3,
        "elbow": {"enum": [-1, 1]},
        "tau_limit": {"anyOf": [{"type": "number", "exclusiveMinimum": 0},
                                {"type": "array", "items": {"type": "number", "exclusiveMinimum": 0}}]},
    },
}

DESCRIBED_HAND = {
    "type": "object",
    "additionalProperties": False,
    "required": ["fingers"],
    "properties": {
        "urdf": {"type": "string"}, "mjcf": {"type": "string"},
        "name": {"type": "string"},
        "palm": {"type": "string", "description": "the link/body whose frame is the hand frame (default: the root)"},
        "fingers": {"type": "array", "items": DESCRIBED_FINGER, "minItems": 1},
        "tau_limit": {"type": "number", "exclusiveMinimum": 0},
        "length_scale": {"type": "number", "exclusiveMinimum": 0,
                         "description": "task length units per metre (default from units.length)"},
        "force_scale": {"type": "number", "exclusiveMinimum": 0,
                        "description": "task force units per newton (default from units.force)"},
    },
    "oneOf": [{"required": ["urdf"]}, {"required": ["mjcf"]}],
}

HAND = {
    "oneOf": [
        DESCRIBED_HAND,
        {"const": "none"},
        {
            "type": "object",
            "additionalProperties": False,
            "required": ["builtin"],
            "properties": {
                "builtin": {"enum": ["kdh"]},
                "tau_limit": {"type": "number", "exclusiveMinimum": 0},
            },
        },
        {
            "type": "object",
            "additionalProperties": False,
            "required": ["name", "fingers"],
            "properties": {"name": {"type": "string"}, "fingers": {"type": "array", "items": FINGER, "minItems": 1}},
        },
    ]
}

OBJECT = {
    "type": "object",
    "additionalProperties": False,
    "required": ["position"],
    "oneOf": [{"required": ["shape"]}, {"required": ["mesh"]}],
    "properties": {
        "name": {"type": "string"},
        "mesh": {"type": "string", "description": "a closed triangle mesh (.stl, .obj, .ply), relative to the task file"},
        "scale": {"type": "number", "exclusiveMinimum": 0, "description": "task length units per mesh unit"},
        "crease_deg": {"type": "number", "minimum": 0, "maximum": 180,
                       "description": "faces meeting at a larger angle keep their own normals (sharp edge)"},
        "contact_tolerance": {"type": "number", "minimum": 0,
                              "description": "largest distance of a contact point from the mesh (length units)"},
        "shape": {"enum": ["sphere", "cylinder", "box", "ellipsoid"]},
        "radius": {"type": "number", "exclusiveMinimum": 0},
        "length": {"type": "number", "exclusiveMinimum": 0},
        "size": {"type": "array", "items": {"type": "number", "exclusiveMinimum": 0}, "minItems": 3, "maxItems": 3},
        "semi_axes": {"type": "array", "items": {"type": "number", "exclusiveMinimum": 0},
                      "minItems": 3, "maxItems": 3},
        "position": VEC3,
        "rotation": ROTATION,
        "mass": {"type": "number", "minimum": 0},
        "contact_frames": {"enum": ["gauss", "paper"],
                           "description": "contact frames: the surface's Gauss frame (default) or the paper's "
                                          "R(d, delta) of section 3.3 (docs/planner.md)"},
    },
}

CONTACT = {
    "type": "object",
    "additionalProperties": False,
    "required": ["model"],
    "properties": {
        "finger": {"anyOf": [NAME, {"type": "null"}]},
        "name": {"type": "string"},
        "model": {"enum": ["P", "PF", "SF"]},
        "surface": {"type": "string"},
        "u": {"type": "array", "items": NUMBER, "minItems": 2, "maxItems": 2},
        "point": VEC3,
        "mu_t": {"type": "number", "minimum": 0},
        "mu_n": {"type": "number", "minimum": 0},
        "f_max": {"type": "number", "exclusiveMinimum": 0},
        "x_axis": VEC3,
        "frame": {"enum": ["gauss", "paper"], "description": "this contact's frame (overrides object.contact_frames)"},
    },
    "oneOf": [{"required": ["u"]}, {"required": ["point"]}],
}

WRENCH_KEYS = ["fx", "fy", "fz", "mx", "my", "mz"]

FORCE_AREA = {
    "type": "object",
    "additionalProperties": False,
    "properties": {
        "box": {
            "type": "object",
            "additionalProperties": False,
            "required": WRENCH_KEYS,
            "properties": {k: RANGE for k in WRENCH_KEYS},
        },
        "vertices": {"type": "array", "items": VEC6, "minItems": 1},
        "keep": {"enum": ["all", "distinct", "extreme"]},
        "scale": {"type": "number", "minimum": 0},
        "source": {"type": "string"},
    },
    "oneOf": [{"required": ["box"]}, {"required": ["vertices"]}],
}

PLANNER = {
    "type": "object",
    "additionalProperties": False,
    "description": "the rule-based planner of section 5 (docs/planner.md); Psi uses the exact truncated cones",
    "properties": {
        "eps0": {"type": "number", "exclusiveMinimum": 0,
                 "description": "accuracy of the interval search (width of the final stability interval)"},
        "omega0": {"type": "number", "minimum": 0,
                   "description": "minimum security of the first (most stable) search"},
        "grid": {"type": "integer", "minimum": 2, "maximum": 10000,
                 "description": "points per axis of the applicable-grasp-force enumeration"},
        "budget": {"type": "integer", "minimum": 1, "maximum": 10_000_000,
                   "description": "largest number of outer points or candidates Rule 1 may examine (BudgetError)"},
        "memory_mb": {"type": "number", "exclusiveMinimum": 0,
                      "description": "memory cap of the Psi matrix and its temporaries (default 256 MB)"},
        "rule1": {"enum": ["nested", "grid", "exact"],
                  "description": "Rule 1: nested intervals (default), the full outer grid (reference) or exact "
                                 "(no enumeration: each vertex's best grasp force by a convex program)"},
        "refine": {"type": "integer", "minimum": 0, "maximum": 30,
                   "description": "local refinements (grid step halved each time) of every per-vertex answer"},
        "interval_when_unstable": {"type": "boolean",
                                   "description": "run the interval search when the most stable force fails "
                                                  "(section 7; false: section 5)"},
        "max_bisection_steps": {"type": "integer", "minimum": 1, "maximum": 10000,
                                "description": "cap on the interval search's bisection steps (default 200)"},
        "security_success": {"enum": ["printed", "positive"],
                             "description": "Rule 5's success test: Psi > psi0 at every vertex (printed) or "
                                            "Psi > 0 (positive); docs/planner.md"},
        "psi_max": {"enum": ["min-over-vertices", "grasp-force-alone"],
                    "description": "upper end of the stability interval: min_k Psi(f_p^k + f_h,best) or "
                                   "Psi(f_h,best) of the grasp force alone"},
        "range_force": {"enum": ["mean", "hull-centroid"],
                        "description": "Rule 3's range force: mean of the per-vertex answers or the centre of "
                                       "gravity of their convex hull"},
    },
}

OPTIMIZER = {
    "type": "object",
    "additionalProperties": False,
    "properties": {
        "solver": {"enum": ["lp", "socp", "hooke-jeeves", "parallel-hooke-jeeves"]},
        "objective": {"enum": ["margin", "min-max-normal", "min-sum-normal"]},
        "distance": {"enum": ["geometric", "literal", "force"]},
        "pyramid": {"enum": ["inscribed", "circumscribed"]},
        "mode": {"enum": ["robust", "per-vertex"]},
        "torque_limits": {"type": "boolean"},
        "lexicographic": {"type": "boolean"},
        "hj": {
            "type": "object",
            "additionalProperties": False,
            "properties": {
                "step": {"type": "number", "exclusiveMinimum": 0},
                "tol": {"type": "number", "exclusiveMinimum": 0},
                "max_iter": {"type": "integer", "minimum": 1, "maximum": 10_000_000},
                "starts": {"type": "integer", "minimum": 1, "maximum": MAX_HJ_STARTS},
                "workers": {"type": "integer", "minimum": 1, "description": "capped by the machine's cores"},
                "seed": {"type": "integer", "minimum": 0, "maximum": MAX_SEED},
                "start": {"type": "array", "items": NUMBER},
                "restarts": {"type": "integer", "minimum": 0, "maximum": 1000},
                "polish": {"type": "boolean"},
            },
        },
    },
}

MOTION_SPEC = {
    "description": "screw motion (section 3.1): axis in the object frame at the start of the move",
    "type": "object",
    "additionalProperties": False,
    "properties": {
        "axis_direction": VEC3, "axis_point": VEC3,
        "phi_ges": NUMBER, "s_ges": NUMBER,
        "time_law": {"enum": ["linear", "cubic", "quintic"]},
        "duration": {"type": "number", "exclusiveMinimum": 0},
        "steps": {"type": "integer", "minimum": 1},
    },
}

FORCE_SPEC = {
    "description": "external wrench on the object (object frame) along the move",
    "type": "object",
    "additionalProperties": False,
    "properties": {"wrench": VEC6, "wrench_start": VEC6, "force_area": {"enum": ["task", "none"]},
                   "environment": {"enum": ["simulator", "none"]}},   # simulator: the hole's wrench, closed loop
}

SENSOR = {
    "type": "object",
    "additionalProperties": False,
    "required": ["kind"],
    "properties": {
        "kind": {"enum": ["plane", "target", "margin", "joint_limit", "torque_limit", "force", "external_force",
                          "hole_force", "depth"]},
        "point": VEC3, "normal": VEC3, "offset": NUMBER,            # plane: n . (object point in h) <= offset
        "position": VEC3, "tol": {"type": "number", "exclusiveMinimum": 0},   # target
        "below": NUMBER,                                          # margin
        "within": {"type": "number", "minimum": 0},               # joint_limit (task angle units)
        "fraction": {"type": "number", "exclusiveMinimum": 0},    # torque_limit
        "above": NUMBER, "finger": NAME,                          # force, external_force
    },
    "allOf": [
        {"if": {"properties": {"kind": {"const": "plane"}}}, "then": {"required": ["normal", "offset"]}},
        {"if": {"properties": {"kind": {"const": "target"}}}, "then": {"required": ["position"]}},
        {"if": {"properties": {"kind": {"const": "margin"}}}, "then": {"required": ["below"]}},
        {"if": {"properties": {"kind": {"enum": ["force", "external_force", "hole_force", "depth"]}}},
         "then": {"required": ["above"]}},
    ],
}

STIFFNESS_SPEC = {
    "description": "diagonal Cartesian stiffness in the object frame (force/length, moment/rad)",
    "type": "object",
    "additionalProperties": False,
    "required": ["translational", "rotational"],
    "properties": {
        "translational": {"oneOf": [{"type": "number", "exclusiveMinimum": 0},
                                    {"type": "array", "items": {"type": "number", "exclusiveMinimum": 0},
                                     "minItems": 3, "maxItems": 3}]},
        "rotational": {"oneOf": [{"type": "number", "exclusiveMinimum": 0},
                                 {"type": "array", "items": {"type": "number", "exclusiveMinimum": 0},
                                  "minItems": 3, "maxItems": 3}]},
    },
}

FINGER_DRIVE = {
    "description": "a finger's prescribed motion: its joint angles at the end of the move (task angle units), or "
                   "the fingertip's total rotation relative to the object in the contact frame (x, y: rolling, "
                   "z: spin; task angle units); the move's time law distributes either",
    "type": "object",
    "additionalProperties": False,
    "minProperties": 1,
    "maxProperties": 1,
    "properties": {"joint_end": {"type": "array", "items": NUMBER, "minItems": 1}, "relative_rotation": VEC3},
}

MOVE = {
    "type": "object",
    "additionalProperties": False,
    "required": ["type", "motion_spec"],
    "properties": {
        "type": {"enum": ["FREE_MOVE", "GUARDED_MOVE", "COMPLIANT_MOVE"]},
        "name": {"type": "string"},
        "motion_spec": MOTION_SPEC,
        "force_spec": FORCE_SPEC,
        "sensor_spec": {"type": "array", "items": SENSOR, "minItems": 1},
        "stiffness_spec": STIFFNESS_SPEC,
        "finger_spec": {"type": "object", "additionalProperties": FINGER_DRIVE, "minProperties": 1},
        "object": {"enum": ["screw", "free"]},     # free: the driven fingers move the object
    },
}

POSITIVE = {"type": "number", "exclusiveMinimum": 0}

TOLERANCES = {
    "description": "tolerances of the object's location (object frame origin): positions in length units, "
                   "angles in the task's angle units; each a range [lo, hi] (docs/force-simulator.md)",
    "type": "object",
    "additionalProperties": False,
    "properties": {k: RANGE for k in ("x", "y", "z", "phi_x", "phi_y", "phi_z")},
}

SIMULATOR = {
    "description": "the quasi-static peg-in-hole force simulator of `kdh-plan forces` (docs/force-simulator.md)",
    "type": "object",
    "additionalProperties": False,
    "required": ["hole_radius", "chamfer", "hole_depth", "mu", "stiffness", "depth"],
    "properties": {
        "model": {"enum": ["peg_in_hole"]},
        "peg_radius": POSITIVE,
        "tip": NUMBER,
        "hole_radius": POSITIVE,
        "chamfer": {
            "type": "object", "additionalProperties": False, "required": ["width", "angle"],
            "properties": {"width": {"type": "number", "minimum": 0}, "angle": POSITIVE},
        },
        "hole_depth": POSITIVE,
        "mu": {"type": "number", "minimum": 0},
        "stiffness": {
            "type": "object", "additionalProperties": False, "required": ["x", "z", "phi"],
            "properties": {"x": POSITIVE, "z": POSITIVE, "phi": POSITIVE},
        },
        "compliance_centre": NUMBER,
        "tolerance_pivot": {"anyOf": [{"enum": ["tip", "com"]}, NUMBER]},
        "depth": {
            "type": "object", "additionalProperties": False, "required": ["start", "end", "step"],
            "properties": {"start": NUMBER, "end": NUMBER, "step": POSITIVE},
        },
        "stop_force": POSITIVE,
        "sampling": {
            "type": "object", "additionalProperties": False,
            "properties": {k: POSITIVE for k in ("x", "y", "z", "phi_x", "phi_y", "phi_z")},
        },
        "hole_position": VEC3,
    },
}

FINGERTIP = {
    "description": "the usable part of the spherical fingertips: a cap of half-angle usable_angle (task angle "
                   "units) about the fingertip frame's axis (default x, along the last link); 90 deg is the "
                   "KDH's half sphere (the default), 180 deg the whole sphere",
    "type": "object",
    "additionalProperties": False,
    "properties": {"usable_angle": POSITIVE, "axis": VEC3},
}

TASK_SCHEMA = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "kdh_kb task file",
    "type": "object",
    "additionalProperties": False,
    "required": ["task", "object", "contacts", "force_area"],
    "properties": {
        "task": {"type": "string", "minLength": 1},
        "description": {"type": "string"},
        "units": {
            "type": "object",
            "additionalProperties": False,
            "properties": {
                "length": {"type": "string"},
                "force": {"type": "string"},
                "moment": {"type": "string"},
                "angle": {"enum": ["deg", "rad"]},
            },
        },
        "hand": HAND,
        "object": OBJECT,
        "contacts": {"type": "array", "items": CONTACT, "minItems": 1},
        "joint_angles": {"type": "object", "additionalProperties": {"type": "array", "items": NUMBER}},
        "null_basis": {"enum": ["auto", "triangle", "svd"]},
        "force_area": FORCE_AREA,
        "planner": PLANNER,
        "optimizer": OPTIMIZER,
        "rules": {"type": "array", "items": {"type": "string"}},
        "motions": {"type": "array", "items": MOVE},
        "tolerances": TOLERANCES,
        "simulator": SIMULATOR,
        "fingertip": FINGERTIP,
    },
}
