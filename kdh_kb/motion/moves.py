"""Move sequences of section 2 and the motion computation of section 3, with forces at every step.

A task's ``motions`` is a list of moves::

    FREE_MOVE      ::= motion_spec force_spec
    GUARDED_MOVE   ::= motion_spec force_spec sensor_spec
    COMPLIANT_MOVE ::= motion_spec force_spec stiffness_spec

- motion_spec: a screw (axis direction and point in the object frame at the start of the move, the total
  angle phi_ges and length s_ges), a time law, the duration and the number of steps
  (:mod:`kdh_kb.math.screw`).
- force_spec: the external wrench on the object along the move (object frame): ``wrench`` (reached at the
  end; ``wrench_start`` at the start, default the same, linear in the time law in between) and/or
  ``force_area: task`` (the grasp forces must then hold every vertex of the task's force area).
- sensor_spec (guarded moves): termination conditions on simulated quantities, checked after every step;
  the first that holds ends the move (an event) and the next move starts from there.
- stiffness_spec (compliant moves): a diagonal Cartesian stiffness (translational, rotational) in the
  object frame.  The object deflects quasi-statically from its commanded pose by
  ``delta = K^{-1} (w(t) - w(0))`` (measured from the start of the move so that the pose is continuous),
  ``A = A_cmd exp(S(delta_rot))``, ``r = r_cmd + A_cmd delta_trans``; the twist of that pose is exact
  (right Jacobian of SO(3)), so the rolling constraints hold along the executed motion.

At every step: the rolling state of every finger (RK4 of M'_i, R'_i, :mod:`kdh_kb.motion.rolling`,
or the simple IK method for comparison), the step's contacts and a :class:`Grasp` with the integrated
joint angles (so G, N, D follow the motion - the paper's D_i updated at every motion step), the grasp
forces (section 6 optimiser by default, section 5 planner on request), joint torques, and the checks:
joint limits, torque limits, loss of reach (the contact leaves the object surface or the tip's half
sphere, or the contact residual grows), singular configurations (condition number of the contact
Jacobian) and friction-cone violations, each an event with step, finger and quantity.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from kdh_kb.errors import GraspError, KdhError, UnreachableError
from kdh_kb.math.rigid import (
    rotation_about_axis,
    rotation_angle_axis,
    skew,
)
from kdh_kb.math.screw import ScrewTrajectory, step_times, time_law
from kdh_kb.models.contact import cone_margins
from kdh_kb.motion.compliance import ClosedLoopMotion, hole_record, insertion_outcome
from kdh_kb.motion.contact_kinematics import has_spin_row, relative_spin, slip_velocity
from kdh_kb.motion.driven import DrivenFingers, FreeObjectMotion
from kdh_kb.motion.rolling import RollingHand, batchable, rk4_step
from kdh_kb.motion.step_forces import ForceSolver, StepGrasp, moved_contact  # noqa: F401 (also imported from here)

COND_MAX = 1e3            # condition number of the contact Jacobian above which a finger is "singular"
RESIDUAL_DRIFT = 1e-3     # contact residual / tip radius above which the steps are too coarse (a warning)
RESIDUAL_MAX = 0.1        # contact residual / tip radius above which the contact counts as lost (a stop)
CONE_TOL = 1e-6           # relative tolerance of the friction-cone test (times f_max or the force size)
SPIN_TOL = 1e-9           # rad per time unit: an SF contact spinning faster than this is reported


# ------------------------------------------------------------------------------------------------
# move specifications
@dataclass
class Move:
    """One move of a sequence (angles in radians, wrenches in the object frame)."""

    kind: str
    name: str
    direction: np.ndarray
    point: np.ndarray
    phi_ges: float
    s_ges: float
    law: str
    duration: float
    steps: int
    wrench_start: np.ndarray = field(default_factory=lambda: np.zeros(6))
    wrench_end: np.ndarray = field(default_factory=lambda: np.zeros(6))
    use_force_area: bool = False
    sensors: list = field(default_factory=list)
    stiffness: np.ndarray | None = None     # (6,) diagonal: translational then rotational
    index: int = 0
    hole: object = None                     # a compliance.HoleFrame: the wrench comes from the force simulator
    drives: dict = field(default_factory=dict)   # finger name -> {joint_end | relative_rotation} (motion.driven)
    object_free: bool = False               # the driven fingers move the object (no screw)

    def wrench(self, t):
        """External wrench at time t of the move and its time derivative, both (6,)."""
        sig, dsig = time_law(self.law, t / self.duration)
        dw = self.wrench_end - self.wrench_start
        return self.wrench_start + sig * dw, dsig / self.duration * dw


# ------------------------------------------------------------------------------------------------
# executed object motion (commanded screw plus the compliant deflection)
def so3_right_jacobian(theta):
    """J_r(theta) with d/dt exp(S(theta)) = exp(S(theta)) S(J_r(theta) theta'), shape (3, 3)."""
    a = float(np.linalg.norm(theta))
    S = skew(theta)
    if a < 1e-8:
        return np.eye(3) - 0.5 * S + S @ S / 6.0
    return np.eye(3) - (1 - np.cos(a)) / a**2 * S + (a - np.sin(a)) / a**3 * S @ S


def so3_exp(theta):
    a = float(np.linalg.norm(theta))
    return np.eye(3) if a < 1e-15 else rotation_about_axis(np.asarray(theta) / a, a)


@dataclass
class ExecutedMotion:
    """Pose and twist of the object along one move: the screw, deflected when a stiffness is given."""

    trajectory: ScrewTrajectory
    move: Move
    _cache: dict = field(default_factory=dict, repr=False)

    def deflection(self, t):
        """(delta (6,), delta' (6,)) in the object frame: K^{-1} (w(t) - w(0)), zero without stiffness."""
        if self.move.stiffness is None:
            return np.zeros(6), np.zeros(6)
        w, dw = self.move.wrench(t)
        return (w - self.move.wrench_start) / self.move.stiffness, dw / self.move.stiffness

    def __call__(self, t):
        """(r_o_h, A_o_h, twist (6,)) at time t of the move (read-only arrays: they are cached, since
        RK4 asks for t + h/2 twice and the step's record for t + h again)."""
        hit = self._cache.get(t)
        if hit is None:
            if len(self._cache) > 8:
                self._cache.clear()
            hit = self._cache[t] = self._evaluate(t)
        return hit

    def _evaluate(self, t):
        r_c, A_c, V = self.trajectory.pose_twist(t)
        if self.move.stiffness is None:
            return r_c, A_c, V
        d, dd = self.deflection(t)
        E = so3_exp(d[3:])
        A = A_c @ E
        r = r_c + A_c @ d[:3]
        w = V[3:] + A @ (so3_right_jacobian(d[3:]) @ dd[3:])
        v = V[:3] + skew(V[3:]) @ (A_c @ d[:3]) + A_c @ dd[:3]
        return r, A, np.concatenate([v, w])


# ------------------------------------------------------------------------------------------------
@dataclass
class SimResult:
    steps: list
    events: list
    moves: list
    time_total: float = 0.0
    time_forces: float = 0.0
    n_steps: int = 0
    kinematics: str = "rolling"
    force_method: str = "optimizer"
    insertions: list = field(default_factory=list)   # closed-loop moves: what each achieved


class Simulator:
    """Runs a task's move sequence; see :func:`simulate`."""

    def __init__(self, grasp, contacts, moves, W_area=None, *, kinematics="rolling", forces="optimizer",
                 solver_options=None, planner_settings=None, plan_grasp=None, cond_max=COND_MAX,
                 residual_max=RESIDUAL_MAX, residual_drift=RESIDUAL_DRIFT):
        if kinematics not in ("rolling", "ik"):
            raise KdhError(f"kinematics must be rolling or ik, got {kinematics!r}")
        if grasp.hand is None:
            raise KdhError("a motion needs a hand: the grasp has contacts without fingers")
        if len(contacts) != len(grasp.contacts):
            raise KdhError(f"{len(contacts)} rolling contacts for a grasp of {len(grasp.contacts)} contacts")
        self.grasp0 = grasp
        self.kinematics = kinematics
        self.rcs = list(contacts)
        self.hand = RollingHand(self.rcs) if batchable(self.rcs) else None   # all fingers in one evaluation
        self.moves = list(moves)
        self.W_area = np.zeros((0, 6)) if W_area is None else np.atleast_2d(np.asarray(W_area, float))
        self.forces = ForceSolver(forces, solver_options, planner_settings, plan_grasp)
        self.cond_max, self.residual_max, self.residual_drift = cond_max, residual_max, residual_drift
        self.events = []
        self.insertions = []    # closed-loop moves: the outcome of each
        self._driven, self._t_move0, self._motion = None, 0.0, None   # the running move's drives and motion
        self._seen = set()      # keys of events reported once per move (a limit met stays met)
        self._det = {}          # det J_c of every finger at the last step (singularity crossings)
        self._failure = {}      # finger -> why its state could not be computed (IK method)
        self._tau_limits = {rc.finger.name: (rc.finger.tau_min, rc.finger.tau_max) for rc in self.rcs}
        lo = np.concatenate([self._tau_limits[c.finger][0] for c in grasp.contacts if c.finger is not None])
        hi = np.concatenate([self._tau_limits[c.finger][1] for c in grasp.contacts if c.finger is not None])
        self._tau_lo, self._tau_hi = lo - 1e-9 * np.abs(lo), hi + 1e-9 * np.abs(hi)   # with the test's slack
        self._q_limits = {rc.finger.name: (rc.finger.q_min, rc.finger.q_max) for rc in self.rcs}

    # ---------------------------------------------------------------------------------------------
    def step_grasp(self, X, r_o_h, A_o_h, jacobians=None, frames=None, points=None):
        """The step's contacts (contact points from xi, frames from the surface) and its Grasp.

        ``jacobians``: finger name -> (6, jno) Jacobian of the finger point at the contact (hand frame),
        ``frames``: the contacts' A_oi_o and ``points`` their r_oi_o, when the caller has them already."""
        contacts = []
        for i, (rc, c, x) in enumerate(zip(self.rcs, self.grasp0.contacts, X)):
            _, _, xi = rc.split(x)
            A_oi_o = rc.object_contact_frame(xi) if frames is None else frames[i]
            r_oi_o = rc.surface.point(xi) if points is None else points[i]
            contacts.append(moved_contact(c, r_oi_o, A_oi_o))
        q = {c.finger: rc.split(x)[0].copy() for rc, c, x in zip(self.rcs, self.grasp0.contacts, X)}
        return StepGrasp(contacts, self.grasp0.hand, r_o_h, A_o_h, joint_angles=q, null_basis=self.grasp0.null_basis,
                         jacobians=jacobians, start=self.grasp0)

    def event(self, kind, step, t, move, message, finger=None, quantity=None, value=None, limit=None,
              once_key=None, stop=False):
        if once_key is not None:
            if once_key in self._seen:
                return
            self._seen.add(once_key)
        self.events.append({"kind": kind, "step": step, "t": t, "move": move.name, "finger": finger,
                            "quantity": quantity, "value": value, "limit": limit, "message": message,
                            "stop": stop})

    # ---------------------------------------------------------------------------------------------
    def run(self, record=True):
        t_start = time.perf_counter()
        g0 = self.grasp0
        r_o_h, A_o_h = g0.r_o_h.copy(), g0.A_o_h.copy()
        X = [rc.initial_state(g0.joint_angles[c.finger], c.r_oi_o, r_o_h, A_o_h)
             for rc, c in zip(self.rcs, g0.contacts)]
        steps, t_global, k_global, t_forces = [], 0.0, 0, 0.0
        stopped = False
        summaries = []
        for move in self.moves:
            traj = ScrewTrajectory(r_o_h, A_o_h, move.direction, move.point, move.phi_ges, move.s_ges,
                                   move.duration, move.law)
            loop = move.hole is not None
            motion = ClosedLoopMotion(traj, move.hole) if loop else FreeObjectMotion(r_o_h, A_o_h) \
                if move.object_free else ExecutedMotion(traj, move)
            if loop and isinstance(self._motion, ClosedLoopMotion) and self._motion.steps:
                motion.continue_from(self._motion)      # the peg stays where the last loop left it
            self._motion = motion
            times = step_times(move.duration, move.steps)
            W_area = self.W_area
            ended_by, k_move, sensor_kind = "completed", 0, None
            self._driven = DrivenFingers(self.rcs, move, X) if move.drives else None
            self._t_move0 = t_global
            for k, t in enumerate(times):
                if loop:   # the executed pose and the hole's wrench at t, before the fingers follow
                    hs = self.hole_step(motion, k, t, k_global, t_global + t, move)
                    if hs is None:
                        stopped, ended_by = True, "stopped"
                        break
                if k > 0:
                    X = self.advance(X, motion, times[k - 1], t)
                elif move is not self.moves[0]:
                    continue   # the previous move's last step is this move's first: recorded once
                r_o_h, A_o_h, _ = motion(t)
                bad = [] if np.isfinite(np.concatenate(X)).all() else \
                    [i for i, x in enumerate(X) if not np.all(np.isfinite(x))]
                if bad:
                    for i in bad:
                        name = self.rcs[i].finger.name
                        why = self._failure.pop(name, "the integrated state is not finite (a singular M'_i)")
                        self.event("loss_of_reach" if self.kinematics == "ik" else "integration_failed", k_global,
                                   t_global + t, move, f"finger {name}: {why}", stop=True, finger=name)
                    stopped, ended_by = True, "stopped"
                    break
                w_nom = hs.wrench if loop else move.wrench(t)[0]
                W = np.vstack([W_area, w_nom[None]]) if move.use_force_area else w_nom[None]
                t0 = time.perf_counter()
                rec, stop = self.evaluate(k_global, t_global + t, move, X, r_o_h, A_o_h, W, motion.deflection(t)[0],
                                          twist=motion(t)[2])
                t_forces += time.perf_counter() - t0
                if loop:
                    rec["hole"] = hole_record(hs)
                if record:
                    steps.append(rec)
                k_global += 1
                k_move = k
                if stop:
                    stopped = True
                    ended_by = "stopped"
                    break
                if move.kind == "GUARDED_MOVE" and k > 0:
                    hit = self.sensor_hit(move, rec, r_o_h, A_o_h, w_nom)
                    if hit is not None:
                        s, value = hit
                        self.event("guarded_stop", k_global - 1, t_global + t, move,
                                   f"{move.name}: sensor condition {s['index'] + 1} ({s['kind']}) met, "
                                   f"{describe_sensor(s)}; value {value:.6g}", quantity=s["kind"], value=value)
                        ended_by, sensor_kind = "sensor", s["kind"]
                        break
            if loop:
                self.insertions.append(insertion_outcome(motion, ended_by, move.name, sensor_kind))
            summaries.append({"name": move.name, "type": move.kind, "steps": k_move, "ended_by": ended_by,
                              "t_start": t_global, "t_end": t_global + times[k_move]})
            t_global += times[k_move]
            # the next move starts from the executed pose, recomputed exactly (no drift from the trajectory)
            r_o_h, A_o_h, _ = motion(times[k_move])
            if stopped:
                break
        res = SimResult(steps=steps, events=self.events, moves=summaries,
                        time_total=time.perf_counter() - t_start, time_forces=t_forces, n_steps=k_global,
                        kinematics=self.kinematics, force_method=self.forces.method,
                        insertions=[i for i in self.insertions if i is not None])
        return res

    def hole_step(self, motion, k, t_move, k_global, t, move):
        """The closed loop's step at the move's k-th time t_move (a HoleStep), or None after a stop event
        (``k_global`` and ``t`` place the event in the whole motion)."""
        if k == 0 and motion.steps:          # continued from the previous closed-loop move
            return motion.steps[-1]
        try:
            hs = motion.solve(t_move)
        except KdhError as exc:
            self.event("hole_model", k_global, t, move, f"{move.name}: the force simulator stops the move: {exc}",
                       quantity="hole", stop=True)
            return None
        if k == 0 and hs.state.contacts:
            self.event("hole_model", k_global, t, move, f"{move.name}: the peg touches the hole at the start of "
                       f"the move ({hs.state.state}); the closed loop starts from a peg free of the hole",
                       quantity="hole", stop=True)
            return None
        return hs

    def advance(self, X, motion, t0, t1):
        """States at t1 from states at t0: one RK4 step of the rolling equations, or the IK method."""
        if self._driven is not None:
            if isinstance(motion, FreeObjectMotion):
                return self._driven.step_free(X, motion, t0, t1 - t0)
            return self._driven.step(X, motion, t0, t1 - t0)
        if self.kinematics == "rolling":
            return rk4_step(self.hand if self.hand is not None else self.rcs, X, motion, t0, t1 - t0)
        r, A, _ = motion(t1)
        out = []
        for rc, x in zip(self.rcs, X):
            q, _, xi = rc.split(x)
            try:
                q_new = rc.ik_joint_angles(xi, r, A, q0=q)
            except UnreachableError as exc:
                q_new = np.full_like(q, np.nan)   # reported as a loss of reach just after
                self._failure[rc.finger.name] = f"the simple IK method found no joint angles: {exc}"
            out.append(np.concatenate([q_new, rc.split(rc.initial_state(q_new, rc.surface.point(xi), r, A))[1]
                                       if np.all(np.isfinite(q_new)) else [np.nan, np.nan], xi]))
        return out

    # ---------------------------------------------------------------------------------------------
    def evaluate(self, k, t, move, X, r_o_h, A_o_h, W, deflection, twist=None):
        """Everything of one step (a record for the JSON document) and whether the run must stop."""
        stop = False
        per = {key: [] for key in ("joint_angles", "eta", "xi", "gamma", "contact_points", "residuals",
                                   "condition")}
        jacobians, frames, points = {}, [], []
        if self.hand is not None:
            states = self.hand.contact_states(X, r_o_h, A_o_h)
        else:
            states = [rc.contact_state(x, r_o_h, A_o_h) for rc, x in zip(self.rcs, X)]
        for rc, g in zip(self.rcs, states):
            name = rc.finger.name
            jacobians[name] = g["J"]
            pos, nrm, gamma, cond = g["pos"], g["nrm"], g["gamma"], g["cond"]
            frames.append(g["A_oi_o"])
            points.append(rc.surface.point(g["xi"]))
            per["joint_angles"].append(g["q"].copy())
            per["eta"].append(g["eta"].copy())
            per["xi"].append(g["xi"].copy())
            per["gamma"].append(gamma)
            per["contact_points"].append(g["p_obj_h"])
            per["residuals"].append({"position": pos, "normal": nrm})
            per["condition"].append(cond if np.isfinite(cond) else None)
            q_min, q_max = self._q_limits[name]
            beyond = (g["q"] < q_min) | (g["q"] > q_max)
            for j in (np.flatnonzero(beyond).tolist() if beyond.any() else ()):
                qj = g["q"][j]
                lim = q_min[j] if qj < q_min[j] else q_max[j]
                self.event("joint_limit", k, t, move, f"finger {name} joint {j + 1}: q = {np.rad2deg(qj):.4g} deg "
                           f"beyond its limit {np.rad2deg(lim):.4g} deg", finger=name,
                           quantity=f"q{j + 1}", value=qj, limit=lim, once_key=(move.index, "joint_limit", name, j))
            if not rc.surface.in_domain(g["xi"]):
                self.event("loss_of_reach", k, t, move, f"finger {name}: the contact left the object surface "
                           f"(xi = {np.round(g['xi'], 4).tolist()})", finger=name, quantity="xi", stop=True)
                stop = True
            if not rc.on_hemisphere(g["eta"]):
                part = "half sphere" if rc.tip_cos_min == 0.0 and rc.tip_axis == (1.0, 0.0, 0.0) else \
                    f"usable cap ({np.rad2deg(np.arccos(rc.tip_cos_min)):.4g} deg about {list(rc.tip_axis)})"
                self.event("loss_of_reach", k, t, move, f"finger {name}: the contact left the fingertip's {part} "
                           f"(eta = {np.round(g['eta'], 4).tolist()})", finger=name, quantity="eta", stop=True)
                stop = True
            # residuals in tip radii (points) and radians (normals)
            scale = rc.finger.tip_radius if rc.finger.tip_radius > 0 else 1.0
            worst = max(pos / scale, nrm)
            if worst > self.residual_max:
                self.event("loss_of_reach", k, t, move, f"finger {name}: contact lost: residual {pos:.3g} (points), "
                           f"{nrm:.3g} (normals) exceeds {self.residual_max:g} tip radii", finger=name,
                           quantity="residual", value=worst, limit=self.residual_max, stop=True)
                stop = True
            elif worst > self.residual_drift:
                self.event("contact_drift", k, t, move, f"finger {name}: contact residual {pos:.3g} (points), "
                           f"{nrm:.3g} (normals) exceeds {self.residual_drift:g} tip radii: the steps are too "
                           f"coarse for the motion (give the move more steps)", finger=name, quantity="residual",
                           value=worst, limit=self.residual_drift, once_key=(move.index, "drift", name))
            if not cond < self.cond_max:
                self.event("singular", k, t, move, f"finger {name}: contact Jacobian condition number "
                           f"{cond:.4g} above {self.cond_max:g}", finger=name, quantity="condition",
                           value=cond, limit=self.cond_max, once_key=(move.index, "singular", name))
            if g["det"] is not None:
                # a sign change of det J_c between two steps: the finger passed through a singular
                # configuration (e.g. stretched straight) that the discrete steps may not sample
                det = g["det"]
                prev = self._det.get(name)
                self._det[name] = det
                if prev is not None and det * prev < 0:
                    self.event("singular", k, t, move, f"finger {name}: passed through a singular configuration "
                               f"(det of the contact Jacobian changed sign; condition number now {cond:.4g}): "
                               f"the object left the finger's reach", finger=name, quantity="det J_c", value=det,
                               stop=True)
                    stop = True
        rec = {"step": k, "t": t, "move": move.name,
               "object_pose": {"position": r_o_h.copy(), "rotation": A_o_h.copy()},
               "deflection": deflection, **per,
               "contact_frames": [{"position": p, "rotation": A} for p, A in zip(points, frames)],
               "external_wrench": W[-1].copy(),
               "lambda": None, "objective": None, "contact_forces": None, "joint_torques": None, "margins": None,
               "forces_ok": None}
        if twist is not None and (move.drives or any(rc.model != "PF" for rc in self.rcs)):
            stop = self.model_motion(rec, k, t, move, X, r_o_h, A_o_h, twist) or stop
        if stop or self.forces.method == "none":
            return rec, stop
        try:
            grasp = self.step_grasp(X, r_o_h, A_o_h, jacobians, frames, points)
        except GraspError as exc:
            self.event("grasp_lost", k, t, move, f"the step's grasp is unusable: {exc}", stop=True)
            return rec, True
        ok, lam, F, tau, msg = self.forces.solve(grasp, W)
        rec["forces_ok"] = ok
        if F is None or not np.all(np.isfinite(F)):
            self.event("no_forces", k, t, move, f"no grasp forces at this step: {msg}",
                       once_key=(move.index, "no_forces"))
            return rec, stop
        if not ok:
            self.event("no_forces", k, t, move, f"the force computation failed: {msg}",
                       once_key=(move.index, "no_forces"))
        if tau is None or not np.all(np.isfinite(tau)):
            tau = grasp.joint_torques(F)
        rec["lambda"] = lam
        rec["objective"] = self.forces.value
        nominal = len(W) - 1                    # the move's own wrench is the last row of W
        rec["contact_forces"] = [F[nominal, sl] for sl in grasp.slices]
        rec["joint_torques"] = [tau[nominal, js] for js in grasp.joint_slices]
        worst_all = self.worst_cone_margins(grasp, F)
        margins = worst_all.min(axis=0).tolist()
        # torque limits of all joints at once (the per-finger limits, in the grasp's joint order)
        over_all = (tau > self._tau_hi) | (tau < self._tau_lo)
        for i, (c, sl, js) in enumerate(zip(grasp.contacts, grasp.slices, grasp.joint_slices)):
            worst = worst_all[:, i]
            scale = c.f_max if np.isfinite(c.f_max) else max(1.0, float(np.abs(F[:, sl]).max()))
            if margins[i] < -CONE_TOL * scale:    # = models.contact.in_cone with that tolerance
                v = int(np.argmin(worst))
                self.event("friction_cone", k, t, move, f"finger {c.finger}: the contact force of vertex {v} "
                           f"leaves the friction cone (margin {worst[v]:.4g})", finger=c.finger,
                           quantity="margin", value=float(worst[v]), limit=0.0,
                           once_key=(move.index, "friction_cone", c.finger))
            T = tau[:, js]
            tau_min, tau_max = self._tau_limits[c.finger]
            over = over_all[:, js]
            if over.any():
                v, j = map(int, np.argwhere(over)[0])
                lim = tau_max[j] if T[v, j] > 0 else tau_min[j]
                self.event("torque_limit", k, t, move, f"finger {c.finger} joint {j + 1}: torque {T[v, j]:.6g} of "
                           f"vertex {v} beyond its limit {lim:.6g}", finger=c.finger, quantity=f"tau{j + 1}",
                           value=float(T[v, j]), limit=float(lim), once_key=(move.index, "torque_limit", c.finger))
        rec["margins"] = margins
        return rec, stop

    def model_motion(self, rec, k, t, move, X, r_o_h, A_o_h, twist):
        """The relative motion the contact models allow, per finger: ``spin`` (SF: the relative spin about the
        normal) and ``slip`` (P: the speed of the tip's material point over the object); None for the others.
        An SF contact that has to spin (a finger of three joints: no room for the no-spin row) is reported."""
        spins, slips = [], []
        stop = bool(move.drives) and self.driven_slip(k, t, move, X, r_o_h, A_o_h, twist)
        for rc, x in zip(self.rcs, X):
            if rc.model == "SF" and not rc.point_tip:
                w = relative_spin(rc, x, r_o_h, A_o_h, twist)
                spins.append(w)
                if not has_spin_row(rc) and abs(w) > SPIN_TOL:
                    self.event("spin", k, t, move, f"finger {rc.finger.name}: the SF contact spins about its normal "
                               f"at {w:.3g} rad per time unit: a finger of {rc.jno} joints cannot follow this "
                               f"object motion without torsional slip (its rolling is the PF one)",
                               finger=rc.finger.name, quantity="spin", value=w, limit=SPIN_TOL,
                               once_key=(move.index, "spin", rc.finger.name))
            else:
                spins.append(None)
            slips.append(float(np.linalg.norm(slip_velocity(rc, x, r_o_h, A_o_h, twist)))
                         if rc.model == "P" and not rc.point_tip else None)
        rec["spin"], rec["slip"] = spins, slips
        return stop

    def driven_slip(self, k, t, move, X, r_o_h, A_o_h, twist):
        """A driven finger whose PF or SF contact has to slip (or separate) for its prescribed motion; for a
        free object, driven fingers that disagree on its motion (strain) or leave it undetermined (a stop)."""
        m = self._motion
        if isinstance(m, FreeObjectMotion):
            if m.rank < 6:
                self.event("undetermined", k, t, move, f"{move.name}: the driven fingers fix only {m.rank} of the "
                           f"free object's 6 motion directions", quantity="rank", value=m.rank, limit=6, stop=True)
                return True
            if m.residual > 1e-9:
                self.event("strain", k, t, move, f"{move.name}: the driven fingers' motions do not agree on one "
                           f"rigid motion of the object (relative residual {m.residual:.3g}): their contacts slip",
                           quantity="residual", value=m.residual, limit=1e-9, once_key=(move.index, "strain"))
        rates = self._driven.rates(X, r_o_h, A_o_h, twist, t - self._t_move0)
        for rc, x, xd in zip(self.rcs, X, rates):
            if rc.finger.name not in move.drives or rc.model == "P":
                continue
            v = float(np.linalg.norm(slip_velocity(rc, x, r_o_h, A_o_h, twist, xd)))
            scale = max(1.0, rc.finger.tip_radius) * 1e-9
            if v > scale:
                self.event("slip", k, t, move, f"finger {rc.finger.name}: its prescribed motion makes the {rc.model} "
                           f"contact slip at {v:.3g} length units per time unit (no-slip contact)",
                           finger=rc.finger.name, quantity="slip", value=v, limit=scale,
                           once_key=(move.index, "slip", rc.finger.name))
        return False

    @staticmethod
    def worst_cone_margins(grasp, F):
        """The smallest exact-cone margin (:func:`cone_margins`) of every vertex and contact, (K, n).

        One call for all contacts when they share the model and its parameters (the same elementwise
        formulas on an (K, n, cmod) view), contact by contact otherwise."""
        cs = grasp.contacts
        c0 = cs[0]
        if all((c.model, c.mu_t, c.mu_n, c.f_max) == (c0.model, c0.mu_t, c0.mu_n, c0.f_max) for c in cs):
            m = cone_margins(c0.model, F.reshape(len(F), len(cs), c0.cmod), c0.mu_t, c0.mu_n, c0.f_max)
            return np.minimum.reduce([np.asarray(v, float) for v in m.values()])
        out = np.empty((len(F), len(cs)))
        for i, (c, sl) in enumerate(zip(cs, grasp.slices)):
            m = cone_margins(c.model, F[:, sl], c.mu_t, c.mu_n, c.f_max)
            out[:, i] = np.minimum.reduce([np.asarray(v, float) for v in m.values()])
        return out

    # ---------------------------------------------------------------------------------------------
    def _sensor_without_forces(self, move, s, rec):
        self.event("sensor_unavailable", rec["step"], rec["t"], move,
                   f"{move.name}: sensor condition {s['index'] + 1} ({s['kind']}) needs the contact forces, which "
                   f"this step does not have (forces off or not found): it cannot end the move",
                   quantity=s["kind"], once_key=(move.index, "sensor", s["index"]))

    def sensor_hit(self, move, rec, r_o_h, A_o_h, w_nom):
        """The first sensor condition of a guarded move that holds at this step, with its value."""
        for s in move.sensors:
            kind = s["kind"]
            value = None
            if kind == "plane":
                p_h = r_o_h + A_o_h @ np.asarray(s.get("point", [0, 0, 0]), float)
                n = np.asarray(s["normal"], float)
                value = float(n @ p_h / np.linalg.norm(n) - s["offset"])
                hit = value <= 0.0
            elif kind == "target":
                value = float(np.linalg.norm(r_o_h - np.asarray(s["position"], float)))
                hit = value <= s.get("tol", 1e-3)
            elif kind == "margin":
                if rec["margins"] is None:
                    self._sensor_without_forces(move, s, rec)
                    continue
                value = float(min(rec["margins"]))
                hit = value < s["below"]
            elif kind == "joint_limit":
                within = s.get("within", 0.0)
                gaps = []
                for rc, q in zip(self.rcs, rec["joint_angles"]):
                    gaps.append(np.min(np.minimum(q - rc.finger.q_min, rc.finger.q_max - q)))
                value = float(min(gaps))
                hit = value <= within
            elif kind == "torque_limit":
                if rec["joint_torques"] is None:
                    self._sensor_without_forces(move, s, rec)
                    continue
                frac = s.get("fraction", 1.0)
                ratios = []
                for rc, tau in zip(self.rcs, rec["joint_torques"]):
                    lim = np.where(tau >= 0, rc.finger.tau_max, -rc.finger.tau_min)
                    ratios.append(np.max(np.abs(tau) / lim))
                value = float(max(ratios))
                hit = value >= frac
            elif kind == "force":
                if rec["contact_forces"] is None:
                    self._sensor_without_forces(move, s, rec)
                    continue
                vals = [abs(float(f[-1 if c.model == "P" else 2])) for f, c in
                        zip(rec["contact_forces"], self.grasp0.contacts)
                        if s.get("finger") is None or str(s.get("finger")) == c.finger]
                value = max(vals) if vals else 0.0
                hit = value >= s["above"]
            elif kind in ("hole_force", "depth"):    # the closed loop's sensed axial force or tip depth
                value = float(rec["hole"]["axial_force" if kind == "hole_force" else "depth"])
                hit = value >= s["above"]
            else:  # external_force
                value = float(np.linalg.norm(w_nom[:3]))
                hit = value >= s["above"]
            if hit:
                return s, value
        return None


def describe_sensor(s):
    kind = s["kind"]
    if kind == "plane":
        return f"object point {s.get('point', [0, 0, 0])} reached the plane n = {s['normal']}, offset {s['offset']}"
    if kind == "target":
        return f"object within {s.get('tol', 1e-3)} of {s['position']}"
    if kind == "margin":
        return f"smallest cone margin below {s['below']}"
    if kind == "joint_limit":
        return f"a joint within {np.rad2deg(s.get('within', 0.0)):.4g} deg of its limit"
    if kind == "torque_limit":
        return f"a joint torque at {s.get('fraction', 1.0):g} of its limit"
    if kind == "force":
        where = f" on finger {s['finger']}" if s.get("finger") else ""
        return f"a normal contact force of at least {s['above']}{where}"
    if kind == "hole_force":
        return f"the axial force pushing the peg into the hole reached {s['above']}"
    if kind == "depth":
        return f"the peg's tip reached the depth {s['above']} below the hole's top face"
    return f"external force of at least {s['above']}"


def simulate(grasp, contacts, moves, W_area=None, *, kinematics="rolling", forces="optimizer", record=True,
             **options):
    """Run a move sequence from a grasp.

    Parameters
    ----------
    grasp : Grasp, the start (contacts, joint angles, object pose)
    contacts : list of RollingContact, one per grasp contact (same order)
    moves : list of Move
    W_area : (K, 6) external wrenches of the force area (object frame), used by moves with
        ``use_force_area``
    kinematics : "rolling" (RK4 of section 3.3, default) or "ik" (the simple method of 3.2: contact points
        fixed on the object, no rolling)
    forces : "optimizer" (section 6, default), "planner" (section 5, give ``plan_grasp=``) or "none"
        (kinematics only)
    record : keep every step's record (False for benchmarks)

    Returns a :class:`SimResult`.
    """
    if not moves:
        raise KdhError("no moves to simulate")
    sim = Simulator(grasp, contacts, moves, W_area, kinematics=kinematics, forces=forces, **options)
    return sim.run(record=record)


def rotation_vector(A):
    """Rotation vector (axis * angle, (3,)) of a rotation matrix (for the CSV time series)."""
    angle, axis = rotation_angle_axis(A)
    return angle * axis
