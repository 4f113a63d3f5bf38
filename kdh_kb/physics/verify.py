"""The MuJoCo check of planned contact forces: which vertices, one run each, a verdict per vertex.

Verdicts (thresholds in :class:`~kdh_kb.physics.simulate.Tolerances`):

- ``lost contact``: a fingertip separated from the object after the squeeze (no active MuJoCo contact,
  or its normal force fell below ``separation`` times the planned one at that instant) before any contact
  slid past its tolerance;
- ``slipped``: a contact slid more than ``slide`` (the relative tangential motion of the two surfaces)
  first, or the object drifted more than ``drift`` (length) or ``rotation_deg`` from its start pose;
- ``held by stiffness``: neither of the above, but the joint stiffness about the planned angles
  contributed more than ``stiffness_share`` of a finger's planned torque: the plan's torques alone did
  not hold the object, so this is no success either;
- ``held``: none of these.

The contact named as the one that let go: the first to separate or to slide past its tolerance; when
only the object's drift passed its tolerance, the one that slid farthest.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from kdh_kb.errors import KdhError, MissingExtraError
from kdh_kb.math.hull import unique_row_indices
from kdh_kb.models.contact import split_components

START_TOUCH_RTOL = 1e-3        # a tip may start this far (relative to its radius) off the object's surface
START_GAP_RTOL = 1e-2          # a start gap up to this (relative to the tip radius) is bridged by the margin
INSTALL_HINT = "pip install 'kdh_kb[physics]' (or: pip install mujoco)"


def require_mujoco():
    """Import mujoco or say in one line how to install it."""
    try:
        import mujoco
    except ImportError:
        raise MissingExtraError("the MuJoCo check needs the 'physics' extra, which is not installed: "
                                f"{INSTALL_HINT}") from None
    return mujoco


@dataclass(frozen=True)
class Timing:
    """Phases of a vertex check in seconds: squeeze ramp, wrench ramp, total duration; record interval."""

    squeeze: float = 0.05
    ramp: float = 0.1
    duration: float = 0.4
    record: float = 1e-3


@dataclass(frozen=True)
class Tolerances:
    """Verdict thresholds: object drift (length units, deg), sliding per contact (length units), and the
    normal force below which a contact counts as separated (fraction of its planned normal force); the
    largest share of a finger's planned torque the joint stiffness may give in a grip that held."""

    drift: float = 1.0
    rotation_deg: float = 1.0
    slide: float = 0.5
    separation: float = 0.02
    stiffness_share: float = 0.05




def critical_order(grasp, W, F, candidates):
    """``candidates`` sorted by the planned force's smallest exact-cone side margin (most critical first)."""
    from kdh_kb.models.contact import cone_margins

    def worst(k):
        return min(float(np.min(cone_margins(c.model, F[k][sl], c.mu_t, c.mu_n, c.f_max)["side"]))
                   for c, sl in zip(grasp.contacts, grasp.slices))
    return sorted(candidates, key=worst)


def choose_vertices(spec, grasp, W, F):
    """Vertex indices for ``spec``: 'all' (every distinct vertex), 'K' (the K most critical distinct
    vertices) or 'i,j,...' (these indices of the force area, 0-based)."""
    spec = str(spec).strip()
    distinct = unique_row_indices(W).tolist()        # the planner's and the LP's distinct rows
    if spec == "all":
        return distinct
    if "," in spec:
        try:
            idx = [int(s) for s in spec.split(",") if s.strip()]
        except ValueError:
            raise KdhError(f"--vertices {spec!r}: give 'all', a count K, or indices such as 0,5,17") from None
        bad = [i for i in idx if not 0 <= i < len(W)]
        if bad or not idx:
            raise KdhError(f"--vertices {spec!r}: the force area has vertices 0..{len(W) - 1}, not {bad}")
        return idx
    try:
        K = int(spec)
    except ValueError:
        raise KdhError(f"--vertices {spec!r}: give 'all', a count K, or indices such as 0,5,17") from None
    if K < 1:
        raise KdhError(f"--vertices {spec!r}: a count of vertices is at least 1")
    return sorted(critical_order(grasp, W, F, distinct)[:K])


@dataclass
class VertexVerdict:
    vertex: int
    verdict: str
    culprit: str | None
    reason: str
    held: bool


@dataclass
class PhysicsCheck:
    """Every vertex's run and verdict, and the settings they were made with."""

    runs: list
    verdicts: list
    settings: object
    timing: object
    tolerances: object
    xml: str
    time: float
    start_distances: np.ndarray
    extra: dict = field(default_factory=dict)

    @property
    def success(self):
        return bool(self.verdicts) and all(v.held for v in self.verdicts)


def judge(run, grasp, tol, unit="length units"):
    """The verdict of one VertexRun against the tolerances (see the module docstring): the earliest event
    decides between 'lost contact' (a separation) and 'slipped' (a contact sliding past its tolerance, or
    the object drifting past its own)."""
    names = [c.name for c in grasp.contacts]
    events = sorted([(t, 0, i) for i, t in enumerate(run.separated_at) if t is not None]
                    + [(t, 1, i) for i, t in enumerate(run.slid_at) if t is not None])
    peak, rot = float(run.drift.max()), float(run.rotation_deg.max())
    moved = (f"the object drifted up to {peak:.3g} {unit} and {rot:.3g} deg (tolerances "
             f"{tol.drift:g} {unit}, {tol.rotation_deg:g} deg)")
    if events:
        t, kind, i = events[0]
        c = grasp.contacts[i]
        if kind == 0:
            return VertexVerdict(run.vertex, "lost contact", c.name, f"contact {c.name} (finger {c.finger}) "
                                 f"separated first, at t = {t:.3f} s; {moved}", False)
        return VertexVerdict(run.vertex, "slipped", c.name,
                             f"contact {c.name} (finger {c.finger}) slid past {tol.slide:g} {unit} first, at "
                             f"t = {t:.3f} s ({run.slide[i]:.3g} {unit} in all); {moved}", False)
    if run.drifted_at is not None:
        i = int(np.argmax(run.slide))
        c = grasp.contacts[i]
        return VertexVerdict(run.vertex, "slipped", c.name,
                             f"{moved}, from t = {run.drifted_at:.3f} s; contact {c.name} (finger {c.finger}) slid "
                             f"the most ({run.slide[i]:.3g})", False)
    share = stiffness_share(run, grasp)
    j = int(np.argmax(share))
    if share[j] > tol.stiffness_share:
        return VertexVerdict(run.vertex, "held by stiffness", names[j],
                             f"the joint stiffness gave {share[j]:.0%} of finger {grasp.contacts[j].finger}'s "
                             f"planned torque (at most {tol.stiffness_share:.0%}): the plan alone did not hold", False)
    return VertexVerdict(run.vertex, "held", None,
                         f"drift {peak:.3g} {unit}, {rot:.3g} deg; largest slide {run.slide.max():.3g} {unit}", True)


def stiffness_share(run, grasp):
    """(ncontacts,) the largest stiffness torque of each finger over its largest planned |tau|."""
    stiff = run.extra["stiffness_torque"]
    out = np.zeros(len(grasp.contacts))
    for i, js in enumerate(grasp.joint_slices):
        if js.stop > js.start:
            out[i] = float(np.max(stiff[js])) / max(float(np.max(np.abs(run.tau[js]))), 1e-12)
    return out


def force_table(run, grasp, tail=0.1):
    """Per contact: planned and simulated contact force at the end (mean over the last ``tail`` of the
    records), normal and tangential parts, torsion, and the relative error |f_sim - f_plan| / |f_plan| of the
    force (f_x, f_y, f_z); for SF the torsion's own relative error."""
    n = max(1, round(tail * len(run.t)))
    f_sim = run.f_sim[-n:].mean(axis=0)
    rows = []
    for c, sl in zip(grasp.contacts, grasp.slices):
        fp, fs = run.f_plan[sl], f_sim[sl]
        (tp, zp, mp), (ts, zs, ms) = split_components(c.model, fp), split_components(c.model, fs)
        rows.append({"contact": c.name, "finger": c.finger, "model": c.model, "planned": fp, "simulated": fs,
                     "normal_planned": float(-zp), "normal_simulated": float(-zs),
                     "tangential_planned": float(np.linalg.norm(tp)),
                     "tangential_simulated": float(np.linalg.norm(ts)),
                     "torsion_planned": float(mp), "torsion_simulated": float(ms),
                     "cone_use_planned": elliptic_cone_use(c, fp), "cone_use_simulated": elliptic_cone_use(c, fs),
                     "relative_error": _relative(fs[:3] if c.model != "P" else fs, fp[:3] if c.model != "P" else fp),
                     "torsion_error": _relative(ms, mp) if c.model == "SF" else None})
    return rows


def elliptic_cone_use(c, f):
    """How much of MuJoCo's elliptic friction cone a contact force uses (1 on its surface, 0 for a pure push):
    ``sqrt((|f_t| / mu_t)^2 + (m_r / mu_n)^2) / |f_z|``.  For PF this is the paper's |f_t| / (mu_t |f_z|);
    for SF MuJoCo couples the torsion with the tangential force, where the paper limits each on its own.

    >>> from kdh_kb.models.grasp import Contact
    >>> sf = Contact("SF", np.zeros(3), np.eye(3), mu_t=0.5, mu_n=2.0)
    >>> round(elliptic_cone_use(sf, np.array([3.0, 0.0, -10.0, 16.0])), 9)    # 0.6 and 0.8 of each limit
    1.0
    """
    if c.model == "P":
        return 0.0
    f_t, f_z, m_r = split_components(c.model, f)
    push = max(-float(f_z), 1e-12)
    u = (np.linalg.norm(f_t) / c.mu_t) ** 2 if c.mu_t > 0 else (np.inf if np.linalg.norm(f_t) > 0 else 0.0)
    if c.model == "SF":
        u += (float(m_r) / c.mu_n) ** 2 if c.mu_n > 0 else (np.inf if m_r != 0 else 0.0)
    return float(np.sqrt(u) / push)


def _relative(sim, plan):
    """|sim - plan| / |plan| (forces only: an SF torsion, in force*length, has its own)."""
    sim, plan = np.atleast_1d(sim), np.atleast_1d(plan)
    return float(np.linalg.norm(sim - plan) / max(np.linalg.norm(plan), 1e-12))


def start_gaps(gm, grasp):
    """contact name -> the start gap to bridge with the pair's margin; raise KdhError (one line, an
    unreachable start configuration) for a tip that penetrates the object or stays too far from it.

    A tip placed by the task's inverse kinematics touches an analytic shape to 1e-9; on a faceted mesh
    (MuJoCo collides with its convex hull) it may stay up to ``START_GAP_RTOL`` of its radius off."""
    gaps = {}
    for c, dd in zip(grasp.contacts, gm.start_distances()):
        r = grasp.hand.finger(c.finger).tip_radius
        if dd < -START_TOUCH_RTOL * r or dd > START_GAP_RTOL * r:
            state = "penetrates the object by" if dd < 0 else "stays away from the object by"
            limit = START_TOUCH_RTOL * r if dd < 0 else START_GAP_RTOL * r
            raise KdhError(f"unreachable start configuration: finger {c.finger}'s tip {state} "
                           f"{abs(dd):.4g} length units at contact {c.name} (at most {limit:.3g})")
        if dd > START_TOUCH_RTOL * r:
            gaps[c.name] = float(dd)
    return gaps


def check_grasp(task, F, vertices, settings=None, timing=None, tolerances=None, q=None):
    """Run and judge every chosen vertex of the task's force area in MuJoCo.

    Parameters
    ----------
    task : Task
    F : (K, m) planned contact forces, one row per vertex of ``task.force_area.vertices``.
    vertices : list of int, the vertices to check.
    settings, timing, tolerances : SceneSettings, Timing, Tolerances (defaults when None).
    q : dict, optional finger -> joint angles of the start configuration (default: the grasp's).
    """
    require_mujoco()
    from kdh_kb.physics.simulate import GraspModel, run_vertex

    timing, tolerances = timing or Timing(), tolerances or Tolerances()
    t0 = time.perf_counter()
    gm = GraspModel(task, settings, q=q)
    gaps = start_gaps(gm, task.grasp)
    if gaps:
        gm = GraspModel(task, settings, q=q, gaps=gaps)
    dist = gm.start_distances()
    W = task.force_area.vertices
    runs = [run_vertex(gm, k, W[k], F[k], timing, tolerances) for k in vertices]
    verdicts = [judge(r, task.grasp, tolerances, task.units.length) for r in runs]
    return PhysicsCheck(runs, verdicts, gm.settings, timing, tolerances, gm.xml, time.perf_counter() - t0, dist,
                        extra={"start_gaps": gaps})
