"""The ``simulator`` section: the quasi-static peg-in-hole force simulator of a task, read and checked once.

:func:`simulator_section` turns the schema-validated mapping, the object and the tolerances into a
:class:`SimulatorSection`: the section's keys (task units) and what they make, the
:class:`~kdh_kb.peg.insertion.PegHole` model and the sweep of the tolerances (docs/force-simulator.md).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from kdh_kb.errors import KdhError
from kdh_kb.peg import insertion as peg

SAMPLED = ("x", "z", "phi_y")      # the planar model's coordinates: the tolerances it sweeps


@dataclass(frozen=True)
class Sweep:
    """The insertions of ``kdh-plan forces``: tolerance ranges x, z (length units) and phi (rad), the
    sampling steps of the three, the commanded depths (D,) and the force that stops a run."""

    x: tuple
    z: tuple
    phi: tuple
    steps: tuple
    depths: np.ndarray
    stop_force: float


@dataclass(frozen=True)
class Chamfer:
    """The hole's chamfer: its radial ``width`` (length units) and ``angle`` from the hole axis (rad)."""

    width: float
    angle: float

    @property
    def depth(self) -> float:
        """Axial depth of the chamfer (length units): width / tan(angle), 0 without a chamfer."""
        return self.width / np.tan(self.angle) if self.width > 0 and self.angle else 0.0


@dataclass(frozen=True)
class Stiffness:
    """The compliance's stiffness: ``x``, ``z`` (force/length) and ``phi`` (moment/rad)."""

    x: float
    z: float
    phi: float


@dataclass(frozen=True)
class DepthRange:
    """The commanded tip depths below the hole's top face: ``start`` to ``end`` in steps of ``step``."""

    start: float
    end: float
    step: float


@dataclass(frozen=True)
class SimulatorSection:
    """The ``simulator`` keys (task units, the chamfer's angle in radians; None: not given) with the model
    they make (``peg``) and the sweep of the task's tolerances (``sweep``)."""

    hole_radius: float
    chamfer: Chamfer
    hole_depth: float
    mu: float
    stiffness: Stiffness
    depth: DepthRange
    model: str = "peg_in_hole"
    peg_radius: float | None = None
    tip: float | None = None
    compliance_centre: float | None = None
    tolerance_pivot: str | float | None = None
    stop_force: float | None = None
    sampling: dict = field(default_factory=dict)
    hole_position: tuple | None = None
    peg: peg.PegHole | None = field(default=None, compare=False, repr=False)
    sweep: Sweep | None = field(default=None, compare=False, repr=False)


def simulator_section(sim, obj, tolerances, per_angle, ctx):
    """The section with its PegHole, not yet its sweep (:func:`with_sweep`, once the workload is known to be
    within the limits); every breach a located TaskError (``ctx.fail``).

    Parameters
    ----------
    sim : dict
        The schema-validated ``simulator`` mapping.
    obj : ObjectSection
        The object (a cylinder gives the peg's radius and tip).
    tolerances : Tolerances
        The tolerances (only x, z and phi_y may be non-zero: the model is planar).
    per_angle : float
        Radians per task angle unit.
    ctx : object
        The file's error helper: ``ctx.fail(message, key_path)`` raises a located TaskError.

    Returns
    -------
    SimulatorSection
        With ``peg`` and without ``sweep``.
    """
    if obj.shape != "cylinder" and ("peg_radius" not in sim or "tip" not in sim):
        ctx.fail(f"the peg simulator needs a cylinder object (got {obj.shape!r}) or both "
                 f"simulator.peg_radius and simulator.tip", ("object", "shape"))
    for k in ("y", "phi_x"):
        lo, hi = tolerances.range_of(k)
        if lo != 0 or hi != 0:
            ctx.fail(f"the planar (x-z) peg model sweeps x, z and phi_y only; tolerances.{k} must be [0, 0] "
                     f"(got [{lo:g}, {hi:g}])", ("tolerances", k))
    model = peg_model(sim, obj, per_angle, ctx)
    d = sim["depth"]
    if d["end"] <= d["start"]:
        ctx.fail(f"depth.end ({d['end']}) must exceed depth.start ({d['start']})", ("simulator", "depth"))
    given = dict(sim, chamfer=Chamfer(float(sim["chamfer"]["width"]), float(sim["chamfer"]["angle"]) * per_angle),
                 stiffness=Stiffness(**{k: float(v) for k, v in sim["stiffness"].items()}),
                 depth=DepthRange(**{k: float(v) for k, v in d.items()}), sampling=dict(sim.get("sampling", {})))
    if "hole_position" in sim:
        given["hole_position"] = tuple(float(v) for v in sim["hole_position"])
    return SimulatorSection(**given, peg=model)


def peg_model(sim, obj, per_angle, ctx):
    """The PegHole of the section: the peg from the cylinder object (or ``peg_radius`` and ``tip``), the hole,
    its chamfer, friction and the compliance's stiffness and centre.

    Parameters
    ----------
    sim : dict
        The ``simulator`` mapping; ``tolerance_pivot`` ``tip`` (default), ``com`` (z = 0) or a height.
    obj : ObjectSection
        A cylinder's ``radius`` and ``length`` give the peg's radius and tip (z = -length/2) unless
        ``peg_radius`` and ``tip`` are given.
    per_angle : float
        Radians per task angle unit (the chamfer's angle).
    ctx : object
        Error helper: ``ctx.fail(message, key_path)``; the model's own refusal is located at ``simulator``.

    Returns
    -------
    PegHole
    """
    r = float(sim.get("peg_radius", obj.radius or 0.0))
    z_tip = float(sim.get("tip", -(obj.length or 0.0) / 2))
    pivot = sim.get("tolerance_pivot", "tip")
    z_pivot = z_tip if pivot == "tip" else 0.0 if pivot == "com" else float(pivot)
    k = sim["stiffness"]
    try:
        return peg.PegHole(r=r, R=float(sim["hole_radius"]), chamfer_width=float(sim["chamfer"]["width"]),
                           chamfer_angle=float(sim["chamfer"]["angle"]) * per_angle,
                           hole_depth=float(sim["hole_depth"]), mu=float(sim["mu"]), k_x=float(k["x"]),
                           k_z=float(k["z"]), k_theta=float(k["phi"]), z_tip=z_tip,
                           z_c=float(sim.get("compliance_centre", 0.0)), z_pivot=z_pivot)
    except KdhError as exc:
        ctx.fail(str(exc), ("simulator",))


def with_sweep(section, tolerances, per_angle):
    """The section with the sweep of its tolerances (``kdh-plan forces``): the ranges of x, z and phi_y, the
    sampling steps (``sampling``, else half the range) and the commanded depths.

    Parameters
    ----------
    section : SimulatorSection
        The section without its sweep.
    tolerances : Tolerances
        The task's tolerances (task units).
    per_angle : float
        Radians per task angle unit.

    Returns
    -------
    SimulatorSection
        The same keys, with ``sweep``.
    """
    return replace(section, sweep=_tolerance_sweep(section, tolerances, per_angle))


def _tolerance_sweep(section, tolerances, per_angle):
    """The Sweep: ranges of x, z, phi_y; sampling steps (``sampling``, else half the range); the depths."""
    d = section.depth
    depths = np.arange(d.start, d.end + 1e-9 * d.step, d.step)
    ranges = {key: tuple(float(v) for v in tolerances.range_of(key)) for key in SAMPLED}
    samp = section.sampling

    def step_of(key, scale=1.0):
        lo, hi = ranges[key]
        return float(samp[key]) * scale if key in samp else max(abs(hi - lo) / 2, 0.0) * scale

    stop_force = np.inf if section.stop_force is None else float(section.stop_force)
    return Sweep(x=ranges["x"], z=ranges["z"], phi=(ranges["phi_y"][0] * per_angle, ranges["phi_y"][1] * per_angle),
                 steps=(step_of("x"), step_of("z"), step_of("phi_y", per_angle)), depths=depths,
                 stop_force=stop_force)
