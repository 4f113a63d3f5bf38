"""``kdh-plan forces TASK [--out TASK_OUT] [--vertices hull|box] [--json] [--plot DIR]``.

Sweeps the task's ``tolerances`` with the quasi-static peg-in-hole simulator (kdh_kb/peg/insertion.py)
over the insertion depth, collects the hole's wrenches on the peg (object frame, at the centre of mass) and
turns them into the task force area: the vertices of their convex hull, or their bounding box (the paper's
2^6 = 64 vertices, 8 distinct).  ``--out`` writes a copy of the task file with only the ``force_area``
block (and the comment right above it) replaced, so every other key and comment stays as it was.
"""
from __future__ import annotations

import re
from collections import Counter
from pathlib import Path

import numpy as np

from kdh_kb import progress
from kdh_kb.documents.contract import base_document
from kdh_kb.errors import KdhError, TaskError
from kdh_kb.io.schema import WRENCH_KEYS
from kdh_kb.io.taskfile import box_vertices, line_of, load_task
from kdh_kb.math.hull import affine_basis, extreme_rows, in_hull  # noqa: F401  (tests and bench read them here)
from kdh_kb.peg import insertion as peg



def _fail(task, message, key_path):
    raise TaskError(message, task.path, ".".join(key_path), line_of(task.lines, key_path))


def model_from_task(task):
    """The PegHole model, the tolerance ranges (x, z in length units, phi in rad) and the sweep settings."""
    sim, tol, obj = task.simulator, task.tolerances, task.object
    if not sim:
        raise TaskError("the task has no 'simulator' section (see docs/force-simulator.md)", task.path)
    if not tol:
        raise TaskError("the task has no 'tolerances' section to sweep", task.path)
    ang = np.pi / 180.0 if task.units.get("angle") == "deg" else 1.0
    if obj.get("shape") != "cylinder" and ("peg_radius" not in sim or "tip" not in sim):
        _fail(task, f"the peg simulator needs a cylinder object (got {obj.get('shape')!r}) or both "
                    f"simulator.peg_radius and simulator.tip", ("object", "shape"))
    for k in ("y", "phi_x"):
        lo, hi = tol.get(k, [0, 0])
        if lo != 0 or hi != 0:
            _fail(task, f"the planar (x-z) peg model sweeps x, z and phi_y only; tolerances.{k} must be [0, 0] "
                        f"(got [{lo}, {hi}])", ("tolerances", k))
    r = float(sim.get("peg_radius", obj.get("radius", 0.0)))
    z_tip = float(sim.get("tip", -obj.get("length", 0.0) / 2))
    pivot = sim.get("tolerance_pivot", "tip")
    z_pivot = z_tip if pivot == "tip" else 0.0 if pivot == "com" else float(pivot)
    k = sim["stiffness"]
    try:
        model = peg.PegHole(r=r, R=float(sim["hole_radius"]), chamfer_width=float(sim["chamfer"]["width"]),
                            chamfer_angle=float(sim["chamfer"]["angle"]) * ang, hole_depth=float(sim["hole_depth"]),
                            mu=float(sim["mu"]), k_x=float(k["x"]), k_z=float(k["z"]), k_theta=float(k["phi"]),
                            z_tip=z_tip, z_c=float(sim.get("compliance_centre", 0.0)), z_pivot=z_pivot)
    except KdhError as exc:
        raise TaskError(str(exc), task.path, "simulator", line_of(task.lines, ("simulator",))) from None
    d = sim["depth"]
    if d["end"] <= d["start"]:
        _fail(task, f"depth.end ({d['end']}) must exceed depth.start ({d['start']})", ("simulator", "depth"))
    depths = np.arange(d["start"], d["end"] + 1e-9 * d["step"], d["step"])
    ranges = {key: tuple(float(v) for v in tol.get(key, [0, 0])) for key in ("x", "z", "phi_y")}
    samp = sim.get("sampling", {})

    def step_of(key, scale=1.0):
        lo, hi = ranges[key]
        return float(samp[key]) * scale if key in samp else max(abs(hi - lo) / 2, 0.0) * scale

    settings = {
        "x": ranges["x"], "z": ranges["z"], "phi": (ranges["phi_y"][0] * ang, ranges["phi_y"][1] * ang),
        "steps": (step_of("x"), step_of("z"), step_of("phi_y", ang)),
        "depths": depths, "stop_force": float(sim.get("stop_force", np.inf)), "angle_unit": ang,
    }
    return model, settings


def simulate_task(task):
    model, st = model_from_task(task)
    runs = np.prod([len(peg.tolerance_samples(*st[k], st["steps"][i])) for i, k in enumerate(("x", "z", "phi"))])
    with progress.bar(total=int(runs), desc="forces: insertion runs", unit="run"):
        res = peg.sweep(model, st["x"], st["z"], st["phi"], st["depths"], st["steps"], st["stop_force"])
    return model, st, res


# ------------------------------------------------------------------------------------------------
def hull_vertices(W):
    """Rows of W that are vertices of its convex hull (the one extreme-point method, :mod:`kdh_kb.math.hull`)."""
    return extreme_rows(W)


def box_ranges(W):
    lo, hi = W.min(axis=0), W.max(axis=0)
    return [(float(a), float(b)) for a, b in zip(lo, hi)]


# ------------------------------------------------------------------------------------------------
def _num(x):
    x = float(x)
    if x == 0:
        return "0"
    return f"{x:.10g}"


def force_area_yaml(W, mode, summary):
    """The YAML text of a ``force_area`` block (with a comment saying where it came from)."""
    lines = [f"# Task force area EA, generated by `kdh-plan forces --vertices {mode}` from the tolerances and",
             "# the simulator section (external wrench of the hole on the peg, object frame, at the CoM):",
             f"# {summary}"]
    if mode == "box":
        lines.append("force_area:")
        lines.append("  box:")
        for key, (lo, hi) in zip(WRENCH_KEYS, box_ranges(W)):
            lines.append(f"    {key}: [{_num(lo)}, {_num(hi)}]")
        lines.append("  keep: all")
        lines.append("  source: simulator-box")
    else:
        lines.append("force_area:")
        lines.append("  vertices:")
        for v in hull_vertices(W):
            lines.append("    - [" + ", ".join(_num(x) for x in v) + "]")
        lines.append("  keep: all")
        lines.append("  source: simulator-hull")
    return "\n".join(lines) + "\n"


_TOP_KEY = re.compile(r"^([A-Za-z_][\w-]*)\s*:")


def replace_top_level_block(text, key, block):
    """Replace the top-level ``key:`` block of a YAML text (and the comment lines right above it) by
    ``block``; the rest of the text, comments included, is kept byte for byte."""
    lines = text.splitlines(keepends=True)
    starts = [i for i, ln in enumerate(lines) if _TOP_KEY.match(ln)]
    mine = [i for i in starts if _TOP_KEY.match(lines[i]).group(1) == key]
    if not mine:
        raise KdhError(f"the task text has no top-level '{key}:' key to replace")
    i0 = mine[0]
    nxt = [i for i in starts if i > i0]
    i1 = nxt[0] if nxt else len(lines)
    while i1 > i0 + 1 and (lines[i1 - 1].startswith("#") or not lines[i1 - 1].strip()):
        i1 -= 1   # comments and blank lines before the next key belong to the next key
    c0 = i0
    while c0 > 0 and lines[c0 - 1].startswith("#"):
        c0 -= 1   # the comment right above the key describes the old block
    if c0 == 0:
        c0 = i0   # never swallow the file's header comment
    return "".join(lines[:c0]) + block + "".join(lines[i1:])


# ------------------------------------------------------------------------------------------------
def jamming_points(model, res):
    """Whitney diagram coordinates of every two-point state: F_x/F_z, M/(r F_z) (support on peg, about the
    tip centre), lambda = l / (2 r mu) with l the axial distance between the contacts, and the state."""
    pts = []
    for run in res.runs:
        for st in run["states"]:
            kinds = sorted(c.kind for c in st.contacts)
            if len(st.contacts) != 2 or "edge-side" not in kinds or "corner-wall" not in kinds:
                continue
            Fx, Fz, M = st.applied_tip
            if Fz <= 0:
                continue
            A = peg.rot2(st.q[2])
            axis = A @ np.array([0.0, 1.0])
            p1, p2 = (c.point for c in st.contacts)
            l_ax = abs(axis @ (p2 - p1))
            corner = next(c for c in st.contacts if c.kind == "corner-wall")
            pts.append({"state": st.state, "fx_fz": Fx / Fz, "m_rfz": M / (model.r * Fz),
                        "lam": l_ax / (2 * model.r * model.mu) if model.mu > 0 else np.inf,
                        "corner_side": corner.side, "s": st.s, "x": run["x"], "z": run["z"], "phi": run["phi"]})
    return pts


def forces_document(task, vertices="hull"):
    """The JSON document of ``kdh-plan forces`` (the contract, with the simulated force area); W is None
    when the simulator found no balance at some step (``success`` false, the reason names the state)."""
    from kdh_kb.peg.modes import NoBalanceError

    try:
        model, st, res = simulate_task(task)
    except NoBalanceError as exc:
        doc = base_document(task)
        doc.update({"command": "forces", "success": False, "reason": f"the force simulator: {exc}", "warnings": [],
                    "failure": {"depth": exc.depth, "pose": exc.pose, "combinations_tried": exc.tried}})
        return doc, None
    W = res.wrenches
    if not np.all(np.isfinite(W)):
        raise KdhError("the simulator produced non-finite wrenches")
    V = hull_vertices(W) if vertices == "hull" else box_vertices(box_ranges(W), "all")
    doc = base_document(task)
    ang = st["angle_unit"]
    states = Counter(s.state for run in res.runs for s in run["states"])
    finals = Counter(run["states"][-1].state for run in res.runs)
    warnings = []
    missed = [r for r in res.runs if any(s.state == "missed" for s in r["states"])]
    if missed:
        r = missed[0]
        warnings.append(f"in {len(missed)} of {len(res.runs)} runs the tip landed on the hole's top face beyond "
                        f"the chamfer (first: x = {r['x']:g}, z = {r['z']:g}, phi_y = {r['phi'] / ang:g} {task.units.get('angle', 'rad')}); widen "
                        f"simulator.chamfer.width or narrow the tolerances (their forces are in the area)")
    doc.update({
        "command": "forces",
        "success": True,
        "reason": f"a quasi-static balance at every step of all {len(res.runs)} insertion runs",
        "warnings": warnings,
        "force_area": {"vertices": V, "keep": "all", "source": f"simulator-{vertices}"},
        "simulated": {
            "runs": len(res.runs), "states": int(len(W)),
            "wrench_min": W.min(axis=0), "wrench_max": W.max(axis=0),
            "state_counts": dict(states), "final_states": dict(finals),
            "samples": {"x": sorted({r["x"] for r in res.runs}), "z": sorted({r["z"] for r in res.runs}),
                        "phi_y": sorted({r["phi"] for r in res.runs})},
            "per_run": [{"x": r["x"], "z": r["z"], "phi_y": r["phi"], "final_state": r["states"][-1].state,
                         "final_depth": r["states"][-1].s,
                         "wrench_min": np.min([s.wrench_o for s in r["states"]], axis=0),
                         "wrench_max": np.max([s.wrench_o for s in r["states"]], axis=0)} for r in res.runs],
        },
        "jamming": {"mu": model.mu, "r": model.r, "points": jamming_points(model, res)},
    })
    doc["simulated"]["wrenches"] = W          # the wrench cloud, one row per state (object frame, at the CoM)
    for run, out in zip(res.runs, doc["simulated"]["per_run"]):
        out["states"] = [state_record(model, st) for st in run["states"]]
    return doc, W


def summary_line(W):
    """The non-zero wrench components' ranges in one line, e.g. ``fx in [-315.6, 315.6], ...``."""
    lo, hi = W.min(axis=0), W.max(axis=0)
    return ", ".join(f"{k} in [{lo[i]:.4g}, {hi[i]:.4g}]" for i, k in enumerate(WRENCH_KEYS) if lo[i] or hi[i])


def write_task(task, W, mode, out):
    """A copy of the task file with its force_area block replaced by ``W`` (hull or box); checked to load."""
    text = Path(task.path).read_text()
    new = replace_top_level_block(text, "force_area", force_area_yaml(W, mode, summary_line(W)))
    out = Path(out)
    try:
        out.write_text(new)
    except OSError as exc:
        raise KdhError(f"--out: cannot write the task file {out}: {exc.strerror}") from None
    load_task(out)   # what we write must load (it raises with the line if not)
    return out


def state_record(model, st):
    """One simulated state for the document: the commanded depth, the state, the peg's pose (its centre of
    mass and its tilt theta about y), the wrench (object frame, about the CoM) and every contact's point,
    normal (the direction the hole pushes) and force on the peg, hole frame (y = 0)."""
    def xyz(v):
        return [float(v[0]), 0.0, float(v[1])]

    com = st.q[:2] + peg.rot2(st.q[2]) @ np.array([0.0, -model.z_c])
    return {"depth": float(st.s), "state": st.state, "com": xyz(com), "theta": float(st.q[2]), "wrench": st.wrench_o,
            "contacts": [{"kind": c.kind, "point": xyz(c.point), "normal": xyz(c.normal), "force": xyz(c.force)}
                         for c in st.contacts]}


