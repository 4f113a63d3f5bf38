"""Hands from robot descriptions in task files: ``hand: {urdf: path}`` or ``hand: {mjcf: path}``.

The path is relative to the task file.  Lengths in the description are metres and efforts N or N*m
(as URDF and MJCF are written); they are scaled to the task's units (``units.length`` m, cm or mm,
``units.force`` N or mN), or by ``length_scale`` / ``force_scale`` when the task uses other units.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from kdh_kb.errors import DescriptionError
from kdh_kb.models.descriptions import (
    FORCE_PER_NEWTON,
    LENGTH_PER_METRE,
    FingerSpec,
    load_hand,
)


def is_described(spec):
    return isinstance(spec, dict) and ("urdf" in spec or "mjcf" in spec)


def _scale(spec, key, table, unit, ctx):
    if key in spec:
        return float(spec[key])
    if unit not in table:
        ctx.fail(f"units {unit!r} have no known factor from the description's SI units "
                 f"(known: {sorted(table)}); give hand.{key}", ("hand",))
    return table[unit]


def described_hand(spec, units, ang, ctx, base_dir):
    """The Hand of a ``hand: {urdf|mjcf: ...}`` section; every failure is a located TaskError."""
    kind = "urdf" if "urdf" in spec else "mjcf"
    path = Path(spec[kind])
    if not path.is_absolute():
        path = Path(base_dir) / path
    ls = _scale(spec, "length_scale", LENGTH_PER_METRE, units.get("length"), ctx)
    fs = _scale(spec, "force_scale", FORCE_PER_NEWTON, units.get("force"), ctx)
    specs = []
    for f in spec["fingers"]:
        tau = f.get("tau_limit", spec.get("tau_limit"))
        centre = np.asarray(f["tip_center"], float) if "tip_center" in f else None
        specs.append(FingerSpec(name=str(f["name"]), tip=f["tip"], base=f.get("base"),
                                tip_radius=f.get("tip_radius"), tip_center=centre,
                                elbow=f.get("elbow", -1), tau_limit=tau))
    name = spec.get("name", path.stem)
    try:
        return load_hand(path, kind, name, specs, spec.get("palm"), ls, fs)
    except DescriptionError as exc:   # at the finger's key when the error is about one finger
        where = ("hand", kind)
        if exc.finger is not None:
            i = next(i for i, s in enumerate(specs) if s.name == exc.finger)
            where = ("hand", "fingers", i, exc.key) if exc.key else ("hand", "fingers", i)
        elif exc.key == "palm":
            where = ("hand", "palm")
        ctx.fail(str(exc), where)
    except ValueError as exc:   # duplicate finger names, a degenerate axis
        ctx.fail(str(exc), ("hand", "fingers"))
