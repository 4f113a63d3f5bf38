"""The motion computation of section 3 along a move sequence, with forces at every step.

At every step: the rolling state of every finger (RK4 of M'_i, R'_i, :mod:`kdh_kb.motion.rolling`,
or the simple IK method for comparison), the step's contacts and a :class:`Grasp` with the integrated
joint angles (so G, N, D follow the motion - the paper's D_i updated at every motion step), the grasp
forces (section 6 optimiser by default, section 5 planner on request), joint torques, and the checks of
:mod:`kdh_kb.motion.step_checks` (joint and torque limits, loss of reach, singular configurations,
friction-cone violations), each an event with step, finger and quantity.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from kdh_kb.errors import GraspError, KdhError, UnreachableError
from kdh_kb.math.screw import ScrewTrajectory, step_times
from kdh_kb.models.grasp import Grasp
from kdh_kb.motion.compliance import ClosedLoopMotion, hole_record, insertion_outcome
from kdh_kb.motion.contact_kinematics import has_spin_row, relative_spin, slip_velocity
from kdh_kb.motion.driven import DrivenFingers, FreeObjectMotion
from kdh_kb.motion.events import EventLog
from kdh_kb.motion.moves import ExecutedMotion
from kdh_kb.motion.rolling import rk4_step
from kdh_kb.motion.rolling_hand import RollingHand, batchable
from kdh_kb.motion.sensors import describe_sensor, sensor_hit
from kdh_kb.motion.step_checks import COND_MAX, RESIDUAL_DRIFT, RESIDUAL_MAX, StepChecks
from kdh_kb.motion.step_forces import ForceSolver

SPIN_TOL = 1e-9           # rad per time unit: an SF contact spinning faster than this is reported
PER_FINGER = ("joint_angles", "eta", "xi", "gamma", "contact_points", "residuals", "condition")


@dataclass
class SimResult:
    """What a run gives: the step records (or the sink they went to), the events, how each move ended."""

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
        self.log = EventLog()
        self.checks = StepChecks(self.log, self.rcs, grasp.contacts, cond_max, residual_max, residual_drift)
        self.insertions = []    # closed-loop moves: the outcome of each
        self._driven, self._t_move0, self._motion = None, 0.0, None   # the running move's drives and motion
        self._failure = {}      # finger -> why its state could not be computed (IK method)

    @property
    def events(self):
        """The events of the run so far (dicts, :mod:`kdh_kb.motion.events`), in the order they happened."""
        return self.log.events

    # ---------------------------------------------------------------------------------------------
    def step_grasp(self, X, r_o_h, A_o_h, jacobians=None, frames=None, points=None):
        """The step's Grasp: the start grasp's contacts moved to the points xi of the states X (frames from
        the surface), the integrated joint angles, the object pose (r_o_h, A_o_h).

        Parameters
        ----------
        X : list of (n_i,) arrays
            Each finger's rolling state (joint angles, tip and object surface coordinates).
        r_o_h : (3,) array
            The object origin in the hand frame.
        A_o_h : (3, 3) array
            The object's rotation in the hand frame.
        jacobians : dict, optional
            Finger name -> (6, jno) Jacobian of the finger point at the contact (hand frame).
        frames : list of (3, 3) arrays, optional
            The contacts' A_oi_o, when the caller has them already.
        points : list of (3,) arrays, optional
            The contacts' r_oi_o, likewise.

        Returns
        -------
        Grasp
        """
        if frames is None or points is None:
            xis = [rc.split(x)[2] for rc, x in zip(self.rcs, X)]
            frames = [rc.object_contact_frame(xi) for rc, xi in zip(self.rcs, xis)] if frames is None else frames
            points = [rc.surface.point(xi) for rc, xi in zip(self.rcs, xis)] if points is None else points
        q = {c.finger: rc.split(x)[0].copy() for rc, c, x in zip(self.rcs, self.grasp0.contacts, X)}
        return Grasp.moved(self.grasp0, points, frames, r_o_h, A_o_h, q, jacobians)

    # ---------------------------------------------------------------------------------------------
    def run(self, record=True, steps=None):
        """Run the moves one after the other.

        Parameters
        ----------
        record : bool
            Keep every step's record (when ``steps`` is not given).
        steps : object with ``append``, optional
            Where the step records go (e.g. a writer that streams them out); by default a list when
            ``record``, nowhere otherwise.

        Returns
        -------
        SimResult
        """
        t_start = time.perf_counter()
        g0 = self.grasp0
        self._steps = steps if steps is not None else ([] if record else None)
        self._pose = g0.r_o_h.copy(), g0.A_o_h.copy()
        self._X = [rc.initial_state(g0.joint_angles[c.finger], c.r_oi_o, *self._pose)
                   for rc, c in zip(self.rcs, g0.contacts)]
        self._k, self._t, self._t_forces = 0, 0.0, 0.0
        summaries = []
        for move in self.moves:
            summary, stopped = self._run_move(move)
            summaries.append(summary)
            if stopped:
                break
        return SimResult(steps=[] if self._steps is None else self._steps, events=self.events, moves=summaries,
                         time_total=time.perf_counter() - t_start, time_forces=self._t_forces, n_steps=self._k,
                         kinematics=self.kinematics, force_method=self.forces.method,
                         insertions=[i for i in self.insertions if i is not None])

    def _move_motion(self, move):
        """The object's motion along ``move`` from the current pose: closed through the hole, driven by the
        fingers (a free object), or the screw (deflected for a compliant move)."""
        r_o_h, A_o_h = self._pose
        traj = ScrewTrajectory(r_o_h, A_o_h, move.direction, move.point, move.phi_ges, move.s_ges,
                               move.duration, move.law)
        if move.hole is not None:
            motion = ClosedLoopMotion(traj, move.hole)
            if isinstance(self._motion, ClosedLoopMotion) and self._motion.steps:
                motion.continue_from(self._motion)      # the peg stays where the last loop left it
        elif move.object_free:
            motion = FreeObjectMotion(r_o_h, A_o_h)
        else:
            motion = ExecutedMotion(traj, move)
        self._motion = motion
        return motion

    def _run_move(self, move):
        """One move, step by step; (the move's summary, whether the run stopped)."""
        motion = self._move_motion(move)
        times = step_times(move.duration, move.steps)
        ended_by, k_move, sensor_kind, stopped = "completed", 0, None, False
        self._driven = DrivenFingers(self.rcs, move, self._X) if move.drives else None
        self._t_move0 = self._t
        for k in range(len(times)):
            status, kind = self._move_step(move, motion, times, k)
            if status == "skip":
                continue
            if status != "lost":
                k_move = k
            if status in ("lost", "stop"):
                stopped, ended_by = True, "stopped"
                break
            if status == "sensor":
                ended_by, sensor_kind = "sensor", kind
                break
        if move.hole is not None:
            self.insertions.append(insertion_outcome(motion, ended_by, move.name, sensor_kind))
        summary = {"name": move.name, "type": move.kind, "steps": k_move, "ended_by": ended_by,
                   "t_start": self._t, "t_end": self._t + times[k_move]}
        self._t += times[k_move]
        # the next move starts from the executed pose, recomputed exactly (no drift from the trajectory)
        self._pose = motion(times[k_move])[:2]
        return summary, stopped

    def _move_step(self, move, motion, times, k):
        """Step k of a move: (status, sensor kind).  Status "skip" (the previous move's last step is this
        move's first: recorded once), "lost" (no state to record: the hole model or the integration
        stopped), "stop" (recorded, then a stop event), "sensor" (recorded, a sensor condition met) or
        "next"."""
        t = times[k]
        hs = None
        if move.hole is not None:   # the executed pose and the hole's wrench at t, before the fingers follow
            hs = self._hole_step(motion, k, t, self._k, self._t + t, move)
            if hs is None:
                return "lost", None
        if k > 0:
            self._X = self._advance(self._X, motion, times[k - 1], t)
        elif move is not self.moves[0]:
            return "skip", None
        r_o_h, A_o_h, _ = motion(t)
        if self._lost_states(move, t):
            return "lost", None
        w_nom = hs.wrench if hs is not None else move.wrench(t)[0]
        W = np.vstack([self.W_area, w_nom[None]]) if move.use_force_area else w_nom[None]
        t0 = time.perf_counter()
        rec, stop = self._evaluate(self._k, self._t + t, move, self._X, r_o_h, A_o_h, W, motion.deflection(t)[0],
                                  twist=motion(t)[2])
        self._t_forces += time.perf_counter() - t0
        if hs is not None:
            rec["hole"] = hole_record(hs)
        if self._steps is not None:
            self._steps.append(rec)
        self._k += 1
        if stop:
            return "stop", None
        if move.kind == "GUARDED_MOVE" and k > 0:
            hit = sensor_hit(move, rec, r_o_h, A_o_h, w_nom, self.rcs, self.grasp0.contacts, self.log)
            if hit is not None:
                s, value = hit
                self.log.event("guarded_stop", self._k - 1, self._t + t, move,
                               f"{move.name}: sensor condition {s.index + 1} ({s.kind}) met, "
                               f"{describe_sensor(s)}; value {value:.6g}", quantity=s.kind, value=value)
                return "sensor", s.kind
        return "next", None

    def _lost_states(self, move, t):
        """True (with a stop event per finger) when a finger's state is not finite."""
        X = self._X
        if np.isfinite(np.concatenate(X)).all():
            return False
        for i, x in enumerate(X):
            if not np.all(np.isfinite(x)):
                name = self.rcs[i].finger.name
                why = self._failure.pop(name, "the integrated state is not finite (a singular M'_i)")
                self.log.event("loss_of_reach" if self.kinematics == "ik" else "integration_failed", self._k,
                               self._t + t, move, f"finger {name}: {why}", stop=True, finger=name)
        return True

    def _hole_step(self, motion, k, t_move, k_global, t, move):
        """The closed loop's step at the move's k-th time t_move (a HoleStep), or None after a stop event
        (``k_global`` and ``t`` place the event in the whole motion)."""
        if k == 0 and motion.steps:          # continued from the previous closed-loop move
            return motion.steps[-1]
        try:
            hs = motion.solve(t_move)
        except KdhError as exc:
            self.log.event("hole_model", k_global, t, move, f"{move.name}: the force simulator stops the move: "
                           f"{exc}", quantity="hole", stop=True)
            return None
        if k == 0 and hs.state.contacts:
            self.log.event("hole_model", k_global, t, move, f"{move.name}: the peg touches the hole at the start "
                           f"of the move ({hs.state.state}); the closed loop starts from a peg free of the hole",
                           quantity="hole", stop=True)
            return None
        return hs

    def _advance(self, X, motion, t0, t1):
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
    def _evaluate(self, k, t, move, X, r_o_h, A_o_h, W, deflection, twist=None):
        """Everything of one step (a record for the JSON document) and whether the run must stop."""
        if self.hand is not None:
            states = self.hand.contact_states(X, r_o_h, A_o_h)
        else:
            states = [rc.contact_state(x, r_o_h, A_o_h) for rc, x in zip(self.rcs, X)]
        per, geometry, stop = self._finger_records(k, t, move, states)
        rec = {"step": k, "t": t, "move": move.name,
               "object_pose": {"position": r_o_h.copy(), "rotation": A_o_h.copy()},
               "deflection": deflection, **per,
               "contact_frames": [{"position": p, "rotation": A} for p, A in zip(geometry[2], geometry[1])],
               "external_wrench": W[-1].copy(),
               "lambda": None, "objective": None, "contact_forces": None, "joint_torques": None, "margins": None,
               "forces_ok": None}
        if twist is not None and (move.drives or any(rc.model != "PF" for rc in self.rcs)):
            stop = self._model_motion(rec, k, t, move, X, r_o_h, A_o_h, twist) or stop
        if stop or self.forces.method == "none":
            return rec, stop
        return rec, self._step_forces(rec, k, t, move, X, r_o_h, A_o_h, W, geometry)

    def _finger_records(self, k, t, move, states):
        """The per-finger entries of a step's record, the step's (Jacobians, frames, points) and whether a
        finger's check stops the run."""
        per = {key: [] for key in PER_FINGER}
        jacobians, frames, points = {}, [], []
        stop = False
        for rc, g in zip(self.rcs, states):
            jacobians[rc.finger.name] = g["J"]
            frames.append(g["A_oi_o"])
            points.append(g["r_oi_o"])
            per["joint_angles"].append(g["q"].copy())
            per["eta"].append(g["eta"].copy())
            per["xi"].append(g["xi"].copy())
            per["gamma"].append(g["gamma"])
            per["contact_points"].append(g["p_obj_h"])
            per["residuals"].append({"position": g["pos"], "normal": g["nrm"]})
            per["condition"].append(g["cond"] if np.isfinite(g["cond"]) else None)
            stop = self.checks.finger(k, t, move, rc, g) or stop
        return per, (jacobians, frames, points), stop

    def _step_forces(self, rec, k, t, move, X, r_o_h, A_o_h, W, geometry):
        """The step's grasp forces, torques and margins into ``rec``; True when the grasp is lost (a stop)."""
        try:
            grasp = self.step_grasp(X, r_o_h, A_o_h, *geometry)
        except GraspError as exc:
            self.log.event("grasp_lost", k, t, move, f"the step's grasp is unusable: {exc}", stop=True)
            return True
        ok, lam, F, tau, msg = self.forces.solve(grasp, W)
        rec["forces_ok"] = ok
        if F is None or not np.all(np.isfinite(F)):
            self.log.event("no_forces", k, t, move, f"no grasp forces at this step: {msg}",
                           once_key=(move.index, "no_forces"))
            return False
        if not ok:
            self.log.event("no_forces", k, t, move, f"the force computation failed: {msg}",
                           once_key=(move.index, "no_forces"))
        if tau is None or not np.all(np.isfinite(tau)):
            tau = grasp.joint_torques(F)
        rec["lambda"] = lam
        rec["objective"] = self.forces.value
        nominal = len(W) - 1                    # the move's own wrench is the last row of W
        rec["contact_forces"] = [F[nominal, sl] for sl in grasp.slices]
        rec["joint_torques"] = [tau[nominal, js] for js in grasp.joint_slices]
        rec["margins"] = self.checks.forces(k, t, move, grasp, F, tau)
        return False

    def _model_motion(self, rec, k, t, move, X, r_o_h, A_o_h, twist):
        """The relative motion the contact models allow, per finger: ``spin`` (SF: the relative spin about the
        normal) and ``slip`` (P: the speed of the tip's material point over the object); None for the others.
        An SF contact that has to spin (a finger of three joints: no room for the no-spin row) is reported."""
        spins, slips = [], []
        stop = bool(move.drives) and self._driven_slip(k, t, move, X, r_o_h, A_o_h, twist)
        for rc, x in zip(self.rcs, X):
            if rc.model == "SF" and not rc.point_tip:
                w = relative_spin(rc, x, r_o_h, A_o_h, twist)
                spins.append(w)
                if not has_spin_row(rc) and abs(w) > SPIN_TOL:
                    self.log.event("spin", k, t, move, f"finger {rc.finger.name}: the SF contact spins about its "
                                   f"normal at {w:.3g} rad per time unit: a finger of {rc.jno} joints cannot follow "
                                   f"this object motion without torsional slip (its rolling is the PF one)",
                                   finger=rc.finger.name, quantity="spin", value=w, limit=SPIN_TOL,
                                   once_key=(move.index, "spin", rc.finger.name))
            else:
                spins.append(None)
            slips.append(float(np.linalg.norm(slip_velocity(rc, x, r_o_h, A_o_h, twist)))
                         if rc.model == "P" and not rc.point_tip else None)
        rec["spin"], rec["slip"] = spins, slips
        return stop

    def _driven_slip(self, k, t, move, X, r_o_h, A_o_h, twist):
        """A driven finger whose PF or SF contact has to slip (or separate) for its prescribed motion; for a
        free object, driven fingers that disagree on its motion (strain) or leave it undetermined (a stop)."""
        m = self._motion
        if isinstance(m, FreeObjectMotion):
            if m.rank < 6:
                self.log.event("undetermined", k, t, move, f"{move.name}: the driven fingers fix only {m.rank} of "
                               f"the free object's 6 motion directions", quantity="rank", value=m.rank, limit=6,
                               stop=True)
                return True
            if m.residual > 1e-9:
                self.log.event("strain", k, t, move, f"{move.name}: the driven fingers' motions do not agree on one "
                               f"rigid motion of the object (relative residual {m.residual:.3g}): their contacts "
                               f"slip", quantity="residual", value=m.residual, limit=1e-9,
                               once_key=(move.index, "strain"))
        rates = self._driven.rates(X, r_o_h, A_o_h, twist, t - self._t_move0)
        for rc, x, xd in zip(self.rcs, X, rates):
            if move.drive_of(rc.finger.name) is None or rc.model == "P":
                continue
            v = float(np.linalg.norm(slip_velocity(rc, x, r_o_h, A_o_h, twist, xd)))
            scale = max(1.0, rc.finger.tip_radius) * 1e-9
            if v > scale:
                self.log.event("slip", k, t, move, f"finger {rc.finger.name}: its prescribed motion makes the "
                               f"{rc.model} contact slip at {v:.3g} length units per time unit (no-slip contact)",
                               finger=rc.finger.name, quantity="slip", value=v, limit=scale,
                               once_key=(move.index, "slip", rc.finger.name))
        return False


def simulate(grasp, contacts, moves, W_area=None, *, kinematics="rolling", forces="optimizer", record=True,
             steps=None, **options):
    """Run a move sequence from a grasp.

    Parameters
    ----------
    grasp : Grasp
        The start (contacts, joint angles, object pose).
    contacts : list of RollingContact
        One per grasp contact (same order).
    moves : list of Move
        The sequence.
    W_area : (K, 6) array, optional
        External wrenches of the force area (object frame), used by moves with ``use_force_area``.
    kinematics : {"rolling", "ik"}
        RK4 of section 3.3 (default), or the simple method of 3.2 (contact points fixed on the object, no
        rolling).
    forces : {"optimizer", "planner", "none"}
        Section 6 (default), section 5 (give ``plan_grasp=``), or kinematics only.
    record : bool
        Keep every step's record (False for benchmarks).
    steps : object with ``append``, optional
        Where the step records go as they are made, instead of a list.
    **options
        ``solver_options`` (keywords of ``optimize()``), ``planner_settings`` (the planner section, handed to
        ``plan_grasp``), ``plan_grasp``, and the limits ``cond_max``, ``residual_max``, ``residual_drift``.

    Returns
    -------
    SimResult
    """
    if not moves:
        raise KdhError("no moves to simulate")
    sim = Simulator(grasp, contacts, moves, W_area, kinematics=kinematics, forces=forces, **options)
    return sim.run(record=record, steps=steps)
