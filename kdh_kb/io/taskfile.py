"""Declarative task files (YAML): safe loading with line numbers, schema validation, the typed Task.

Every error names the file, the key path (``contacts[1].mu_t``) and the line.  Reading and parsing
(``read_source``, ``load_yaml_with_lines``: safe loading, duplicate keys refused, bounded) live in
yaml_lines.py; ``validate`` refuses non-finite numbers anywhere, then checks the schema.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from kdh_kb.errors import GraspError, TaskError, UnreachableError
from kdh_kb.io import limits
from kdh_kb.io.contacts import ON_SURFACE_RTOL, object_scale, read_contact, read_object
from kdh_kb.io.hands import described_hand, inline_hand, is_described
from kdh_kb.io.motions import read_moves, rolling_contacts
from kdh_kb.io.sections import (
    ContactSection,
    Fingertip,
    ForceArea,
    ObjectSection,
    OptimizerSection,
    PlannerSection,
    Tolerances,
    Units,
    fingertip_section,
    force_area_section,
    optimizer_section,
    planner_section,
    tolerances_section,
    units_section,
)
from kdh_kb.io.simulator import SimulatorSection, simulator_section, with_sweep
from kdh_kb.io.validation import task_validator, validate  # noqa: F401  (imported from here)
from kdh_kb.io.yaml_lines import (  # noqa: F401  (read_source and the YAML helpers are imported from here)
    TaskLoader,
    check_numbers,
    key_path_str,
    line_of,
    load_yaml_with_lines,
    located_error,
    read_source,
)
from kdh_kb.models.grasp import Grasp
from kdh_kb.motion.moves import Move
from kdh_kb.motion.rolling import RollingContact


# ------------------------------------------------------------------------------------------------
@dataclass
class Task:
    """A task file read once: the grasp, the force area and every section typed and checked (sections.py).

    ``motions`` are the moves (radians, object frame) and ``rolling_contacts`` the rolling geometry of
    every contact (both empty without motions); ``simulator`` is None without that section; ``rule_files``
    are the task's own rule files, found; ``input_files`` every file the task was read from.
    """

    name: str
    path: Path | None
    units: Units
    grasp: Grasp
    force_area: ForceArea
    object: ObjectSection
    contacts: tuple[ContactSection, ...] = ()
    planner: PlannerSection = field(default_factory=PlannerSection)
    optimizer: OptimizerSection = field(default_factory=OptimizerSection)
    motions: tuple[Move, ...] = ()
    rolling_contacts: tuple[RollingContact, ...] = ()
    tolerances: Tolerances = field(default_factory=Tolerances)
    simulator: SimulatorSection | None = None
    fingertip: Fingertip = field(default_factory=Fingertip)
    rules: tuple[str, ...] = ()
    rule_files: tuple[Path, ...] = ()
    input_files: tuple[Path, ...] = ()
    lines: dict = field(default_factory=dict, repr=False)
    _data: dict = field(default_factory=dict, repr=False)

    @property
    def base_dir(self):
        """The folder the task's relative file names are read against: the file's, else the working folder."""
        return self.path.parent if self.path else Path.cwd()

    @property
    def contact_offsets(self):
        """Mesh objects: contact name -> signed distance (outside > 0) of its given point from the mesh."""
        return {c.name: s.offset for c, s in zip(self.grasp.contacts, self.contacts) if s.offset is not None}

    def error(self, message, key_path=()):
        """A TaskError at ``key_path`` of this task's file (with its line where the file was read).

        Parameters
        ----------
        message : str
            What is wrong, in words.
        key_path : tuple
            The key path, e.g. ``("contacts", 1, "mu_t")``; empty: the file as a whole.

        Returns
        -------
        TaskError
            To raise.
        """
        return located_error(message, self.path, self.lines, key_path)


class _Ctx:
    """Error helper bound to one file: ``ctx.fail(message, path)`` raises a located TaskError."""

    def __init__(self, source, lines):
        self.source, self.lines = source, lines

    def fail(self, message, path=()):
        raise located_error(message, self.source, self.lines, path)


# ------------------------------------------------------------------------------------------------
def load_task(path):
    """Read, validate and build a task file.  Raises TaskError for every user mistake.

    Parameters
    ----------
    path : str or Path
        The task file.

    Returns
    -------
    Task
    """
    path = Path(path)
    return load_task_text(read_source(path), path)


def load_task_text(text, path=None):
    """Validate and build a task from the text of a task file.

    Parameters
    ----------
    text : str
        The YAML text.
    path : str or Path, optional
        The file it came from (messages, relative paths); None: ``<string>``.

    Returns
    -------
    Task
    """
    source = str(path) if path else "<string>"
    data, lines = load_yaml_with_lines(text, source)
    if not isinstance(data, dict):
        raise TaskError("a task file is a mapping of keys (task, object, contacts, force_area, ...)", source, None, 1)
    if "sweep" in data and "task" not in data:
        raise TaskError("this is a sweep spec (top-level 'sweep'), not a task file: run it with kdh-plan batch "
                        "(docs/batch.md)", source, "sweep", lines.get(("sweep",)))
    validate(data, source, lines)
    return build_task(data, Path(path) if path else None, lines)


def build_task(data, path=None, lines=None, checked=False):
    """Build a Task from already-parsed data (batch sweeps use this on modified copies).

    Parameters
    ----------
    data : dict
        The parsed task file (validated here unless ``checked``).
    path : str or Path, optional
        The task file it came from.
    lines : dict, optional
        Key path (tuple) -> 1-based line, for the located errors.
    checked : bool
        ``data`` has passed ``validate`` already (the batch helpers check each section once by content).

    Returns
    -------
    Task
    """
    path = Path(path) if path else None
    lines = lines or {}
    source = str(path) if path else "<task>"
    ctx = _Ctx(source, lines)
    if not checked:
        validate(data, source, lines)
    units = units_section(data.get("units"))
    ang = units.per_angle
    base_dir = path.parent if path else Path.cwd()
    hand_spec = data.get("hand", "none")
    if is_described(hand_spec):
        hand = described_hand(hand_spec, units.as_dict(), ang, ctx, base_dir)
    else:
        hand = inline_hand(hand_spec, ang, ctx)
    obj = read_object(data["object"], base_dir, ang, ctx)
    built = [read_contact(i, c, obj, hand, ang, ctx) for i, c in enumerate(data["contacts"])]
    contacts = [c for c, _ in built]
    grasp = _build_grasp(data, contacts, hand, obj, ang, ctx)
    tolerances = tolerances_section(data.get("tolerances"))
    simulator = (simulator_section(data["simulator"], obj, tolerances, ang, ctx) if data.get("simulator") else None)
    fingertip = fingertip_section(data.get("fingertip"), ang, ctx)
    sections = tuple(s for _, s in built)
    motions = read_moves(data.get("motions", []), grasp, simulator, ang, ctx)
    planner = planner_section(data.get("planner"))
    check_workload(simulator, tolerances, motions, planner, grasp, ctx)
    simulator = None if simulator is None else with_sweep(simulator, tolerances, ang)
    rules = tuple(data.get("rules", []))
    return Task(
        name=data["task"], path=path, units=units, grasp=grasp, force_area=force_area_section(data["force_area"], ctx),
        object=obj, contacts=sections, planner=planner,
        optimizer=optimizer_section(data.get("optimizer")), motions=motions,
        rolling_contacts=rolling_contacts(grasp, obj, sections, fingertip, ctx) if motions else (),
        tolerances=tolerances, simulator=simulator, fingertip=fingertip, rules=rules,
        rule_files=_rule_files(rules, base_dir, ctx), input_files=_input_files(path, hand_spec, obj, base_dir),
        lines=lines, _data=data,
    )


def with_contact_frames(task, frames):
    """The task rebuilt with every contact frame of the given kind (``object.contact_frames``).

    Parameters
    ----------
    task : Task
        A loaded task (it is not changed).
    frames : {"gauss", "paper"}
        The kind of every contact frame.

    Returns
    -------
    Task
    """
    data = copy.deepcopy(task._data)
    data["object"]["contact_frames"] = frames
    for c in data["contacts"]:
        c.pop("frame", None)
    return build_task(data, task.path, task.lines)


def _build_grasp(data, contacts, hand, obj, ang, ctx):
    """The Grasp of the contacts at the object's pose, its joint angles (the IK or the given ones) checked."""
    joint_angles = _joint_angles(data.get("joint_angles"), hand, contacts, ang, ctx)
    try:
        grasp = Grasp(contacts, hand, np.asarray(obj.position, float), obj.rotation, joint_angles=joint_angles,
                      null_basis=data.get("null_basis", "auto"))
    except UnreachableError as exc:
        idx = next(i for i, c in enumerate(contacts) if c.finger == exc.finger)
        ctx.fail(exc.describe((data.get("units") or {}).get("length")), ("contacts", idx))
    except GraspError as exc:
        ctx.fail(str(exc), ("contacts",))
    if hand is None:
        return grasp
    for i, c in enumerate(contacts):
        if c.finger is None:
            continue
        finger = hand.finger(c.finger)
        q = grasp.joint_angles[c.finger]
        if joint_angles and c.finger in joint_angles:
            # given angles replace the IK: the fingertip must still touch its contact
            miss = float(np.linalg.norm(finger.forward_hand(q)[0] - grasp.tip_center_target(c)))
            if miss > ON_SURFACE_RTOL * object_scale(obj):
                ctx.fail(f"finger {c.finger}: with these joint angles the fingertip centre is {miss:.4g} "
                         f"length units from where it touches contact {c.name} (at most "
                         f"{ON_SURFACE_RTOL * object_scale(obj):.3g}); leave joint_angles out to use the IK",
                         ("joint_angles", _joint_angles_key(data["joint_angles"], c.finger)))
        if not finger.within_limits(q):
            ctx.fail(f"finger {c.finger}: joint angles {np.round(np.rad2deg(q), 2).tolist()} deg break the "
                     f"joint limits", ("contacts", i))
    return grasp


def _rule_files(rules, base_dir, ctx):
    """The task's own rule files resolved against its folder; each must exist (nothing is loaded here)."""
    paths = []
    for i, name in enumerate(rules):
        p = Path(name)
        p = p if p.is_absolute() else base_dir / p
        if not p.is_file():
            ctx.fail(f"rule file {name} not found (looked for {p})", ("rules", i))
        paths.append(p)
    return tuple(paths)


def _input_files(path, hand_spec, obj, base_dir):
    """The files a task is read from: the task file, a hand description, a mesh (none may be overwritten)."""
    out = [path] if path else []
    if is_described(hand_spec):
        out += [base_dir / hand_spec[k] for k in ("urdf", "mjcf") if k in hand_spec]
    if obj.mesh is not None:
        out.append(Path(obj.mesh))
    return tuple(out)


def check_workload(simulator, tolerances, motions, planner, grasp, ctx):
    """Refuse, before any work, what would take more steps than ``limits`` state: a force-simulator depth step
    or tolerance sampling too fine, motions with too many steps, a planner eps0 below float resolution.

    Parameters
    ----------
    simulator : SimulatorSection or None
        The simulator section, read but without its sweep (whose depths the first check bounds).
    tolerances : Tolerances
        The tolerances the simulator samples.
    motions : tuple of Move
        The moves.
    planner : PlannerSection
        The planner section (its eps0).
    grasp : Grasp
        The grasp (its contacts' f_max).
    ctx : object
        The file's error helper: ``ctx.fail(message, key_path)`` raises a located TaskError.
    """
    if simulator is not None:
        d = simulator.depth
        n_depth = (d.end - d.start) / d.step + 1
        if n_depth > limits.MAX_DEPTH_STEPS:
            ctx.fail(f"the depth from {d.start:g} to {d.end:g} in steps of {d.step:g} takes {n_depth:.4g} "
                     f"steps (at most {limits.MAX_DEPTH_STEPS})", ("simulator", "depth", "step"))
        samp, counts = simulator.sampling, {}
        for k in ("x", "z", "phi_y"):              # the lattice inside [lo, hi] and both ends
            lo, hi = tolerances.range_of(k)
            counts[k] = abs(hi - lo) / samp[k] + 3 if k in samp and getattr(tolerances, k) is not None else 3
        n_sim = max(n_depth, 1) * float(np.prod(list(counts.values())))
        if n_sim > limits.MAX_SIMULATOR_STEPS:
            worst = max(counts, key=counts.get)
            ctx.fail(f"the tolerance sampling takes {n_sim:.4g} simulator steps ({n_depth:.4g} depths x the samples "
                     f"of x, z and phi_y; at most {limits.MAX_SIMULATOR_STEPS}): give a coarser step",
                     ("simulator", "sampling", worst))
    steps = [m.steps for m in motions]
    if sum(steps) > limits.MAX_MOTION_STEPS:
        ctx.fail(f"the motions take {sum(steps)} steps in all (at most {limits.MAX_MOTION_STEPS})",
                 ("motions", int(np.argmax(steps)), "motion_spec", "steps"))
    f_max = [c.f_max for c in grasp.contacts]       # inf where a contact gives none: then no bound applies
    if planner.eps0 is not None and np.isfinite(f_max).all() and planner.eps0 < limits.EPS0_RTOL * min(f_max):
        ctx.fail(f"eps0 = {planner.eps0:g} is below {limits.EPS0_RTOL:g} x the smallest f_max ({min(f_max):g}): "
                 f"the stability interval lies within [0, f_max] and cannot be bisected that finely in floating "
                 f"point; give eps0 >= {limits.EPS0_RTOL * min(f_max):g}", ("planner", "eps0"))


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
