"""One force-area vertex held in MuJoCo: squeeze, ramp in the wrench, hold, measure (needs ``mujoco``).

The run of one vertex k with planned contact forces f_k (the paper's f = f_p + N lambda) and external
wrench w_k (object frame, about the object frame's origin):

1. squeeze (``Timing.squeeze`` s): the joint torques ramp from 0 to tau = D f_0, f_0 = f_k + G* w_k the
   internal part of f_k (in equilibrium with no external wrench), the wrench stays 0;
2. load (``Timing.ramp`` s): the wrench ramps from 0 to w_k and the torques from D f_0 to D f_k together,
   tau(s) = D (f_0 - G* s w_k), so that at every instant the torques are the plan's for the wrench applied;
3. hold until ``Timing.duration``: both constant.

Ramps are smooth (3 s^2 - 2 s^3).  The wrench is applied through ``xfrc_applied`` in the object's current
frame (the force area is given in the object frame).  Measured: the object's drift from its start pose
(translation, rotation) at every recorded instant; the contact forces from ``mj_contactForce`` turned
into the planned contact frames oi (the force the finger exerts on the object, pushing f_z < 0, and for
SF the torsion about the normal); the sliding distance of each contact (the relative tangential velocity
of the two material points integrated); whether a contact separated (no active MuJoCo contact).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from kdh_kb.errors import KdhError
from kdh_kb.math.rigid import cross3
from kdh_kb.models.contact import normal_columns
from kdh_kb.physics.scene import SceneSettings, build_mjcf
from kdh_kb.physics.verify import Timing, Tolerances


@dataclass
class VertexRun:
    """What one vertex check measured.  Arrays over recorded instants t (n,) unless stated."""

    vertex: int
    wrench: np.ndarray
    t: np.ndarray
    drift: np.ndarray            # (n,) translation of the object from its start, length units
    rotation_deg: np.ndarray     # (n,) rotation angle from its start
    f_sim: np.ndarray            # (n, m) simulated contact forces in the contact frames oi
    f_plan: np.ndarray           # (m,) planned contact forces at the vertex
    f_plan_t: np.ndarray         # (n, m) planned contact forces for the wrench applied at t
    slide: np.ndarray            # (ncontacts,) sliding distance of each contact
    separated_at: list           # per contact: first time it separated after the squeeze, or None
    slid_at: list                # per contact: first time its sliding passed the tolerance, or None
    drifted_at: float | None     # first time the object's drift or rotation passed its tolerance, or None
    tau: np.ndarray              # (sum jno,) commanded torques at the vertex
    tau_clipped: list            # actuator names whose commanded torque passed the ctrlrange
    verdict: str = ""
    culprit: str | None = None
    reason: str = ""
    extra: dict = field(default_factory=dict)


def smoothstep(s):
    """The smooth ramp 3 s^2 - 2 s^3 of s clipped to [0, 1].

    Parameters
    ----------
    s : float or (...) array_like
        Ramp fraction (time over the ramp's length).

    Returns
    -------
    float or (...) array
        0 at s <= 0, 1 at s >= 1, with zero slope at both ends.
    """
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def quat_angle_deg(q_a, q_b):
    """Rotation angle (deg) between two unit quaternions (w, x, y, z).

    Parameters
    ----------
    q_a, q_b : (4,) array_like
        Unit quaternions; q and -q give the same rotation.

    Returns
    -------
    float
        In [0, 180].

    Examples
    --------
    >>> round(quat_angle_deg([1, 0, 0, 0], [np.cos(np.pi / 8), 0, 0, np.sin(np.pi / 8)]), 9)
    45.0
    """
    c = abs(float(np.dot(q_a, q_b)))
    return float(np.rad2deg(2.0 * np.arccos(min(1.0, c))))


class GraspModel:
    """The compiled MuJoCo model of a task's grasp with the ids a vertex check needs."""

    def __init__(self, task, settings=None, q=None, gaps=None):
        self.task, self.grasp = task, task.grasp
        self.settings, self.gaps = settings or SceneSettings(), dict(gaps or {})
        self.xml = build_mjcf(task, q=q, settings=self.settings, gaps=self.gaps)
        try:
            self.model = mujoco.MjModel.from_xml_string(self.xml)
        except ValueError as exc:
            raise KdhError(f"MuJoCo cannot compile the task's scene: {str(exc).splitlines()[0]}") from None
        self.data = mujoco.MjData(self.model)
        m, g = self.model, self.grasp
        self.body_object = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "object")
        self.geom_object = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "object")
        self.geom_tip = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"tip_{c.finger}") for c in g.contacts]
        self.site_tip = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"tip_{c.finger}") for c in g.contacts]
        self.site_object = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "object")
        self.pair_of_geoms = {frozenset((self.geom_object, gt)): i for i, gt in enumerate(self.geom_tip)}
        self.actuators = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu)]
        if m.nu != g.D.shape[0]:
            raise KdhError(f"the scene has {m.nu} motors but the grasp {g.D.shape[0]} joint torques")

    def reset(self):
        """Back to the start configuration (MuJoCo's qpos0 is the planned grasp), with the derived quantities
        computed (mj_forward).
        """
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)

    def start_distances(self):
        """Signed tip-object distance of every contact in the start configuration, less the gap its pair's
        margin bridges (resets the simulation).

        Returns
        -------
        (ncontacts,) array
            Length units; <= 0 where a tip touches or penetrates; a tip farther than ten margins (at least
            10 length units) reads as that cap.
        """
        self.reset()
        out = np.full(len(self.geom_tip), np.inf)
        for i, gt in enumerate(self.geom_tip):
            out[i] = mujoco.mj_geomDistance(self.model, self.data, self.geom_object, gt,
                                            10.0 * max(self.settings.margin, 1.0), None)
            out[i] -= max(0.0, self.gaps.get(self.grasp.contacts[i].name, 0.0))
        return out

    # --------------------------------------------------------------------------------------------
    def object_pose(self):
        """The object body's current pose in the hand (world) frame.

        Returns
        -------
        r_o_h : (3,) array
            Origin of the object frame.
        A_o_h : (3, 3) array
            Its rotation.
        quat : (4,) array
            The same rotation as a quaternion (w, x, y, z).
        """
        d, b = self.data, self.body_object
        return d.xpos[b].copy(), d.xmat[b].reshape(3, 3).copy(), d.xquat[b].copy()

    def apply_wrench(self, w_o):
        """Set ``xfrc_applied`` to a wrench given in the object's current frame about its frame origin (MuJoCo
        applies it at the centre of mass: the moment is shifted there).

        Parameters
        ----------
        w_o : (6,) array
            (force, moment) in the object frame o.
        """
        d, b = self.data, self.body_object
        A_o_h = d.xmat[b].reshape(3, 3)
        f_h, m_h = A_o_h @ w_o[:3], A_o_h @ w_o[3:]
        m_com = m_h + cross3(d.xpos[b] - d.xipos[b], f_h)     # moment about the centre of mass
        d.xfrc_applied[b, :3] = f_h
        d.xfrc_applied[b, 3:] = m_com

    def contact_forces(self):
        """The simulated forces of the fingers on the object in the planned contact frames oi (moved with the
        object), and which contacts MuJoCo has active.

        Returns
        -------
        f : (m,) array
            Stacked contact force components in the grasp's order (f_z < 0 pushing; SF: the torsion about z).
        active : (ncontacts,) bool array
            Whether MuJoCo has an active contact with a positive normal force on that pair.
        """
        m, d, g = self.model, self.data, self.grasp
        f = np.zeros(g.m)
        active = np.zeros(len(g.contacts), bool)
        A_o_h = d.xmat[self.body_object].reshape(3, 3)
        res = np.zeros(6)
        for k in range(d.ncon):
            con = d.contact[k]
            i = self.pair_of_geoms.get(frozenset((con.geom1, con.geom2)))
            if i is None or con.exclude != 0 or con.efc_address < 0:
                continue
            mujoco.mj_contactForce(m, d, k, res)
            frame = con.frame.reshape(3, 3)            # rows: normal (geom1 -> geom2), tangents, world axes
            sign = 1.0 if con.geom2 == self.geom_object else -1.0   # force on geom2 is +res
            F_h, M_h = sign * frame.T @ res[:3], sign * frame.T @ res[3:]
            c = g.contacts[i]
            A_oi_h = A_o_h @ c.A_oi_o
            F_oi, M_oi = A_oi_h.T @ F_h, A_oi_h.T @ M_h
            sl = g.slices[i]
            if c.model == "P":
                f[sl] += F_oi[2]
            else:
                f[sl.start:sl.start + 3] += F_oi
                if c.model == "SF":
                    f[sl.start + 3] += M_oi[2]
            active[i] = active[i] or res[0] > 0.0
        return f, active

    def sliding_speeds(self):
        """Tangential speed of the tip's material point relative to the object's at each contact point.

        Returns
        -------
        (ncontacts,) array
            Length units per second; 0 for a contact MuJoCo does not have.
        """
        m, d = self.model, self.data
        out = np.zeros(len(self.geom_tip))
        v_o = np.zeros(6)
        v_t = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, self.site_object, v_o, 0)
        x_o = d.site_xpos[self.site_object]
        for k in range(d.ncon):
            con = d.contact[k]
            i = self.pair_of_geoms.get(frozenset((con.geom1, con.geom2)))
            if i is None or con.exclude != 0:
                continue
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, self.site_tip[i], v_t, 0)
            p = con.pos
            v_rel = (v_t[3:] + cross3(v_t[:3], p - d.site_xpos[self.site_tip[i]])
                     - v_o[3:] - cross3(v_o[:3], p - x_o))
            n = con.frame[:3]
            out[i] = np.linalg.norm(v_rel - (v_rel @ n) * n)
        return out


def load_fractions(t, timing):
    """The squeeze and wrench ramp fractions at time t: the squeeze ramp, then the wrench ramp (smooth).

    Parameters
    ----------
    t : float
        Simulated time (s).
    timing : Timing
        The squeeze and ramp durations (s); a zero duration is a step.

    Returns
    -------
    s_squeeze, s_wrench : float
        Both in [0, 1].
    """
    s_sq = smoothstep(t / timing.squeeze) if timing.squeeze > 0 else 1.0
    s_w = smoothstep((t - timing.squeeze) / timing.ramp) if timing.ramp > 0 else float(t >= timing.squeeze)
    return s_sq, s_w


def clipped_motors(gm, tau):
    """Names of the motors whose commanded torque lies outside their torque limits (MuJoCo clips it).

    Parameters
    ----------
    gm : GraspModel
    tau : (nu,) array
        Commanded torques, one per motor in the model's order.

    Returns
    -------
    list of str
    """
    m = gm.model
    lo, hi = m.actuator_forcerange[:, 0], m.actuator_forcerange[:, 1]
    limited = m.actuator_forcelimited.astype(bool)
    return [gm.actuators[j] for j in range(m.nu) if limited[j] and not lo[j] <= tau[j] <= hi[j]]


def stiffness_torques(gm):
    """The joint-stiffness part of every motor's torque, k_j (q_grasp - q), before clipping.

    Parameters
    ----------
    gm : GraspModel
        At its current state.

    Returns
    -------
    (nu,) array
        Moment units (force units for a slide joint).
    """
    m, d = gm.model, gm.data
    q = d.qpos[m.jnt_qposadr[m.actuator_trnid[:, 0]]]
    return m.actuator_biasprm[:, 0] + m.actuator_biasprm[:, 1] * q


def run_vertex(gm, k, w_ext, f_plan, timing=None, tol=None):
    """Simulate vertex ``k``: squeeze, ramp in ``w_ext`` with tau = D f(t), hold.

    Parameters
    ----------
    gm : GraspModel
    k : int
        The vertex's index in the force area (for the report).
    w_ext : (6,) array_like
        External wrench on the object, object frame.
    f_plan : (m,) array_like
        Planned contact forces at the vertex.
    timing : Timing, optional
        Phase durations and recording interval (default ``Timing()``).
    tol : Tolerances, optional
        Slide, drift, rotation and separation tolerances (default ``Tolerances()``).

    Returns
    -------
    VertexRun
        Everything recorded, the verdict not yet set.
    """
    timing, tol = timing or Timing(), tol or Tolerances()
    g, m, d = gm.grasp, gm.model, gm.data
    w_ext, f_plan = np.asarray(w_ext, float), np.asarray(f_plan, float)
    f_p = g.manipulation_force(w_ext)
    f_0 = f_plan - f_p                        # the internal (squeezing) part, in equilibrium at w = 0
    gm.reset()
    r0, _, quat0 = gm.object_pose()
    chunk = max(1, round(timing.record / m.opt.timestep))
    h = chunk * m.opt.timestep
    n_rec, ncon = int(np.ceil(timing.duration / h)), len(g.contacts)
    run = VertexRun(vertex=k, wrench=w_ext, t=np.zeros(n_rec), drift=np.zeros(n_rec), rotation_deg=np.zeros(n_rec),
                    f_sim=np.zeros((n_rec, g.m)), f_plan=f_plan, f_plan_t=np.zeros((n_rec, g.m)),
                    slide=np.zeros(ncon), separated_at=[None] * ncon, slid_at=[None] * ncon, drifted_at=None,
                    tau=g.joint_torques(f_plan), tau_clipped=[], extra={"stiffness_torque": np.zeros(m.nu)})
    run.tau_clipped = clipped_motors(gm, run.tau)
    z_index = normal_columns(g.contacts, g.slices)
    speed_prev = np.zeros(ncon)
    for n in range(n_rec):
        s_sq, s_w = load_fractions(d.time + 0.5 * h, timing)
        f_t = s_sq * f_0 + s_w * f_p           # the plan's contact forces for the wrench applied now
        d.ctrl[:] = g.joint_torques(f_t)
        gm.apply_wrench(s_w * w_ext)
        mujoco.mj_step(m, d, nstep=chunk)
        r, _, quat = gm.object_pose()
        run.t[n], run.drift[n], run.rotation_deg[n] = d.time, np.linalg.norm(r - r0), quat_angle_deg(quat0, quat)
        run.f_sim[n], active = gm.contact_forces()
        run.f_plan_t[n] = f_t
        speed = gm.sliding_speeds()
        run.slide += 0.5 * (speed + speed_prev) * h
        speed_prev = speed
        stiff = run.extra["stiffness_torque"]
        np.maximum(stiff, np.abs(stiffness_torques(gm)), out=stiff)
        _note_events(run, n, active, z_index, d.time > timing.squeeze, tol)
    return run


def _note_events(run, n, active, z_index, squeezed, tol):
    """First times of a contact sliding past its tolerance, of the object's drift passing its own, and
    (after the squeeze) of a contact separating: inactive, or pushing less than ``separation`` of the plan."""
    t = float(run.t[n])
    for i in np.flatnonzero(run.slide > tol.slide):
        run.slid_at[i] = t if run.slid_at[i] is None else run.slid_at[i]
    if run.drifted_at is None and (run.drift[n] > tol.drift or run.rotation_deg[n] > tol.rotation_deg):
        run.drifted_at = t
    if squeezed:
        push_sim, push_plan = -run.f_sim[n][z_index], -run.f_plan_t[n][z_index]
        for i, on in enumerate(active):
            if run.separated_at[i] is None and (not on or push_sim[i] < tol.separation * push_plan[i]):
                run.separated_at[i] = t
