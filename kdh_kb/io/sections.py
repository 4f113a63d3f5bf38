"""The typed sections of a task: what every later reader sees of a task file, checked and converted once.

Each section is a frozen dataclass whose fields are the section's keys in the schema (``schema.py``; a test
holds the two equal), in the task's units unless a field says radians.  A key the file leaves out is
``None`` (or the documented default), so a reader never guesses at a default of its own.  The readers
(``*_section``) take the schema-validated mapping; the cross-key checks live with the reader that needs
them (``taskfile``, ``motions``, ``simulator``).
"""
from __future__ import annotations

import itertools
from dataclasses import asdict, dataclass, field

import numpy as np

from kdh_kb.io import limits
from kdh_kb.io.schema import WRENCH_KEYS
from kdh_kb.knowledge.planner_section import PlannerSection
from kdh_kb.math.hull import extreme_rows, unique_rows
from kdh_kb.optional import given_keys, optional_keys

DEFAULT_UNITS = {"length": "mm", "force": "mN", "moment": "mN*mm", "angle": "rad"}


def _vec(value):
    """A list of numbers as a tuple of floats (None stays None): hashable, comparable sections."""
    return None if value is None else tuple(float(x) for x in value)


def _range(value):
    return None if value is None else (float(value[0]), float(value[1]))


# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Units:
    """The units the task file is written in (``units``); the library computes in them unchanged."""

    length: str = "mm"
    force: str = "mN"
    moment: str = "mN*mm"
    angle: str = "rad"

    @property
    def per_angle(self) -> float:
        """Radians per task angle unit (pi / 180 for ``deg``, else 1)."""
        return np.pi / 180.0 if self.angle == "deg" else 1.0

    def as_dict(self) -> dict:
        """The four units by name (the documents' ``task_units``).

        Returns
        -------
        dict
            ``{length, force, moment, angle}`` -> the unit's name.
        """
        return asdict(self)


def units_section(data: dict | None) -> Units:
    """The ``units`` mapping, the library's defaults (mm, mN, mN*mm, rad) where it gives none.

    Parameters
    ----------
    data : dict or None
        The file's ``units``, if it has them.

    Returns
    -------
    Units
        Each unit the file names, the others the defaults.
    """
    return Units(**(DEFAULT_UNITS | dict(data or {})))


@dataclass
class ForceArea:
    """The task force area EA: external wrenches on the object (object frame), one row a vertex, (K, 6)."""

    vertices: np.ndarray
    keep: str = "all"
    source: str = "vertices"


@dataclass(frozen=True)
class ObjectSection:
    """The object (``object``): its shape and size, pose and the settings of its contacts.

    ``mesh`` is the resolved file of a mesh object (whose ``shape`` is then ``"mesh"``); ``rotation`` is
    A_o_h (3, 3); ``surfaces`` the named surfaces (object frame) the contacts lie on, built once.
    """

    shape: str
    position: tuple
    rotation: np.ndarray | None = None
    name: str | None = None
    mesh: str | None = None
    scale: float = 1.0
    radius: float | None = None             # the shape's size: the keys its shape takes are given
    length: float | None = None
    size: tuple | None = None
    semi_axes: tuple | None = None
    mass: float | None = None
    crease_deg: float = 30.0                # how its contacts are placed and framed
    contact_tolerance: float | None = None
    contact_frames: str = "gauss"
    surfaces: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def label(self) -> str:
        """The object's name for pictures and messages (``object`` when the file gives none)."""
        return self.name or "object"


def object_section(obj: dict, mesh_path=None, A_o_h=None, shape_surfaces=None) -> ObjectSection:
    """The ``object`` mapping as an ObjectSection.

    Parameters
    ----------
    obj : dict
        The schema-validated ``object`` mapping.
    mesh_path : Path, optional
        The mesh file resolved against the task's folder (a mesh object).
    A_o_h : (3, 3) array, optional
        The object's rotation in the hand frame, read from the mapping's rotation keys.
    shape_surfaces : dict, optional
        The object's named surfaces (object frame), built by the task reader.

    Returns
    -------
    ObjectSection
    """
    return ObjectSection(
        shape="mesh" if mesh_path is not None else obj["shape"], position=_vec(obj["position"]),
        rotation=A_o_h, name=obj.get("name"), mesh=None if mesh_path is None else str(mesh_path),
        scale=float(obj.get("scale", 1.0)), crease_deg=float(obj.get("crease_deg", 30.0)),
        contact_tolerance=obj.get("contact_tolerance"), radius=obj.get("radius"), length=obj.get("length"),
        size=_vec(obj.get("size")), semi_axes=_vec(obj.get("semi_axes")), mass=obj.get("mass"),
        contact_frames=obj.get("contact_frames", "gauss"), surfaces=dict(shape_surfaces or {}))


@dataclass(frozen=True)
class ContactSection:
    """What a task says of one contact beyond its :class:`~kdh_kb.models.grasp.Contact`: the object surface
    it lies on (the given one or the nearest), the kind of its frame and, on a mesh, the signed distance
    (outside > 0) of the given point from the mesh it was projected onto."""

    surface: str
    frame: str
    offset: float | None = None


# ------------------------------------------------------------------------------------------------
@optional_keys(step=float, tol=float, max_iter=int, starts=int, workers=int, seed=int, start=tuple, restarts=int,
               polish=bool)
class HookeJeevesSection:
    """Hooke-Jeeves and parallel search settings (``optimizer.hj``); ``workers`` capped by the cores."""


@optional_keys(solver=str, objective=str, distance=str, pyramid=str, mode=str, torque_limits=bool,
               lexicographic=bool)
class OptimizerSection:
    """The section 6 optimiser's choices (``optimizer``).  None: ``optimize``'s default."""

    hj: HookeJeevesSection = field(default_factory=HookeJeevesSection)

    def options(self, **overrides) -> dict:
        """The keywords of ``optimize()`` the file gives (the search's flattened in), overridden.

        Parameters
        ----------
        **overrides
            Keywords of ``optimize()`` (command-line options); a None one leaves the file's value.

        Returns
        -------
        dict
            Keyword -> value; ``start`` as a float array (ndim,).
        """
        opts = {k: v for k, v in given_keys(self).items() if k != "hj"}
        opts.update({k: (np.asarray(v, float) if k == "start" else v) for k, v in given_keys(self.hj).items()})
        opts.update({k: v for k, v in overrides.items() if v is not None})
        return opts


def planner_section(data: dict | None) -> PlannerSection:
    """The ``planner`` mapping as the planner's typed settings.

    Parameters
    ----------
    data : dict or None
        What the file's ``planner`` says; None, or a key it leaves out: the planner's default.

    Returns
    -------
    PlannerSection
    """
    return PlannerSection(**(data or {}))


def optimizer_section(data: dict | None) -> OptimizerSection:
    """The optimizer mapping as a section; a file cannot start more search processes than the machine has
    cores (``hj.workers`` is capped).

    Parameters
    ----------
    data : dict or None
        The file's choices of solver, objective, ... and of the search (``hj``), if any.

    Returns
    -------
    OptimizerSection
        None for each key the file leaves to ``optimize()``.
    """
    data = dict(data or {})
    hj = dict(data.pop("hj", {}))
    if hj.get("workers", 0) > limits.max_workers():
        hj["workers"] = limits.max_workers()
    if "start" in hj:
        hj["start"] = _vec(hj["start"])
    return OptimizerSection(**data, hj=HookeJeevesSection(**hj))


# ------------------------------------------------------------------------------------------------
TOLERANCE_KEYS = ("x", "y", "z", "phi_x", "phi_y", "phi_z")


@optional_keys(**dict.fromkeys(TOLERANCE_KEYS, tuple))
class Tolerances:
    """Ranges [lo, hi] of the object's location (``tolerances``): lengths (x, y, z), angles in task angle
    units (phi_x, phi_y, phi_z)."""

    @property
    def given(self) -> bool:
        """Whether the task gives any tolerance."""
        return bool(given_keys(self))

    def range_of(self, key: str) -> tuple:
        """The range of one coordinate, (0, 0) when the file gives none.

        Parameters
        ----------
        key : str
            One of ``TOLERANCE_KEYS``.

        Returns
        -------
        tuple of two floats
            (lo, hi) in task units.
        """
        value = getattr(self, key)
        return (0.0, 0.0) if value is None else value


def tolerances_section(data: dict | None) -> Tolerances:
    """The ``tolerances`` mapping as ranges of floats (task units).

    Parameters
    ----------
    data : dict or None
        Coordinate -> [lo, hi] (task units); None without the key.

    Returns
    -------
    Tolerances
        The ranges as pairs of floats.
    """
    return Tolerances(**{k: _range(v) for k, v in (data or {}).items()})


@dataclass(frozen=True)
class Fingertip:
    """The usable cap of the spherical fingertips (``fingertip``): half-angle ``usable_angle`` (rad) about
    the unit ``axis`` of the fingertip frame; None: the KDH's half sphere about x."""

    usable_angle: float | None = None
    axis: tuple | None = None

    def rolling_keywords(self) -> dict:
        """The ``RollingContact`` keywords ``tip_cos_min`` and ``tip_axis`` the section sets.

        Returns
        -------
        dict
            Only the keywords the file's keys set (none: the KDH's half sphere about x).
        """
        out = {}
        if self.usable_angle is not None:
            a = self.usable_angle
            out["tip_cos_min"] = -1.0 if a >= np.pi else float(np.cos(a))
        if self.axis is not None:
            out["tip_axis"] = self.axis
        return out


def fingertip_section(data: dict | None, per_angle: float, ctx) -> Fingertip:
    """The ``fingertip`` mapping (task angle units) as a Fingertip (radians, unit axis), checked.

    Parameters
    ----------
    data : dict or None
        The schema-validated mapping (None: the KDH's fingertips).
    per_angle : float
        Radians per task angle unit.
    ctx : object
        Raises, with ``ctx.fail(message, key_path)``, a cap over 180 deg or a zero axis at its key.

    Returns
    -------
    Fingertip
    """
    data = data or {}
    angle = axis = None
    if "usable_angle" in data:
        angle = float(data["usable_angle"]) * per_angle
        if angle > np.pi * (1 + 1e-12):
            ctx.fail(f"fingertip.usable_angle is the half-angle of a cap: at most 180 deg (got "
                     f"{np.rad2deg(angle):.6g} deg)", ("fingertip", "usable_angle"))
    if "axis" in data:
        a = np.asarray(data["axis"], float)
        n = float(np.linalg.norm(a))
        if n < 1e-12:
            ctx.fail("fingertip.axis must not be the zero vector", ("fingertip", "axis"))
        axis = tuple((a / n).tolist())
    return Fingertip(usable_angle=angle, axis=axis)


def box_vertices(ranges, keep="all"):
    """The 2^6 corners of a box [lo, hi] per wrench component (rows fx..mz), paper order.

    For a box every distinct corner is extreme, so "extreme" equals "distinct" here.

    Parameters
    ----------
    ranges : sequence of six (lo, hi) pairs
        The ranges of fx, fy, fz, mx, my, mz (object frame).
    keep : {"all", "distinct", "extreme"}
        "all" keeps the 64 (repeats where lo == hi), "distinct" (and "extreme") drops repeats.

    Returns
    -------
    (K, 6) array
        The corners, K = 64 with ``keep="all"``.
    """
    corners = np.array(list(itertools.product(*[(lo, hi) for lo, hi in ranges])), float)
    return corners if keep == "all" else unique_rows(corners)


def force_area_section(fa, ctx):
    """The ``force_area`` mapping (a box or vertices, kept all, distinct or extreme, scaled) as a ForceArea.

    Parameters
    ----------
    fa : dict
        The schema-validated ``force_area`` mapping.
    ctx : object
        Its ``fail(message, key_path)`` refuses vertices that are not finite once scaled.

    Returns
    -------
    ForceArea
        The vertices (K, 6) in the object frame, how they were kept and where they came from.
    """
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
