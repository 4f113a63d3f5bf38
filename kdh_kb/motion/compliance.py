"""The compliant insertion closed through the force simulator (sections 2 and 7).

In a move whose ``force_spec`` says ``environment: simulator`` the external wrench is not prescribed: at
every motion step the commanded object pose (the move's screw) is mapped into the hole frame, the force
simulator's quasi-static step (:func:`kdh_kb.peg.insertion.step`: chamfer, one- and two-point contact,
friction, sticking, jamming and wedging) finds the pose the stiffness law about the compliance centre
settles at, and the hole's wrench on the peg at that pose, turned into the object frame, becomes the
step's external wrench for the grasp forces.  The fingers roll along the executed poses.

Frames: the hole frame has its origin at the centre of the hole's mouth (``simulator.hole_position``, hand
frame) and the hand's axes (z out of the hole).  The force simulator is planar (x-z plane of the hole,
tilt about y): a pose of the peg outside that plane (a y offset of its axis or a tilt about x) cannot be
represented and stops the move.  A spin B of the peg about its own axis is carried along unchanged (a
round peg: it changes nothing in the contact), ``A_o_hole = R_y(theta) B``.

Between two motion steps the executed pose is interpolated with a constant twist (translation linear in
time, rotation ``A_0 exp(S(tau theta))``), whose exact twist drives the rolling equations, so the
fingertips stay on the object along the executed path.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from kdh_kb.errors import KdhError
from kdh_kb.math.rigid import rot_y, so3_exp, so3_log  # noqa: F401  (so3_log: also imported from here)
from kdh_kb.peg import insertion as peg

PLANE_TOL = 1e-6       # length units / rad: how far the peg may leave the hole's x-z plane
STUCK_STATES = ("jammed", "wedged", "stuck", "missed")


@dataclass
class HoleFrame:
    """The planar model's view of an object pose: the hole frame in the hand frame (axes = hand axes)."""

    model: peg.PegHole
    r_hole_h: np.ndarray

    def planar_pose(self, r_o_h, A_o_h):
        """The planar simulator's view of an object pose, and what it cannot represent.

        Parameters
        ----------
        r_o_h : (3,) array_like
            Object origin in the hand frame.
        A_o_h : (3, 3) array_like
            Object rotation in the hand frame (its z axis the peg axis).

        Returns
        -------
        q : (3,) array
            (x_C, z_C, theta) of the compliance centre in the hole frame.
        B : (3, 3) array
            The spin about the peg axis, A_o_h = R_y(theta) B.
        y : float
            Offset of the object origin out of the hole's x-z plane.
        tilt_x : float
            y component of the peg axis (its tilt about x).
        """
        A = np.asarray(A_o_h, float)
        axis = A[:, 2]
        theta = float(np.arctan2(axis[0], axis[2]))
        B = rot_y(theta).T @ A
        r = np.asarray(r_o_h, float) - self.r_hole_h
        C = r[[0, 2]] + peg.rot2(theta) @ np.array([0.0, self.model.z_c])
        return np.array([C[0], C[1], theta]), B, float(r[1]), float(axis[1])

    def object_pose(self, q, B, y):
        """The inverse of :meth:`planar_pose`.

        Parameters
        ----------
        q : (3,) array
            Planar pose (x_C, z_C, theta).
        B : (3, 3) array
            Spin about the peg axis.
        y : float
            Out-of-plane offset to restore.

        Returns
        -------
        r_o_h : (3,) array
        A_o_h : (3, 3) array
        """
        com = q[:2] - peg.rot2(q[2]) @ np.array([0.0, self.model.z_c])
        return self.r_hole_h + np.array([com[0], y, com[1]]), rot_y(q[2]) @ B

    def tip_depth(self, q):
        """Depth of the tip centre below the hole's top face at the planar pose q.

        Parameters
        ----------
        q : (3,) array
            (x_C, z_C, theta).

        Returns
        -------
        float
            Length units, > 0 below the face.
        """
        tip = q[:2] + peg.rot2(q[2]) @ np.array([0.0, self.model.z_tip - self.model.z_c])
        return float(-tip[1])

    @staticmethod
    def object_wrench(state, B):
        """The hole's wrench on the peg in the task's object frame: the simulator's peg frame R_y(theta)
        turned by the spin B (A_o_hole = R_y(theta) B, so w_o = diag(B^T, B^T) w_peg).

        Parameters
        ----------
        state : PegState
            Its ``wrench_o`` (6,) is in the simulator's peg frame.
        B : (3, 3) array
            The spin.

        Returns
        -------
        (6,) array
            (force, moment) about the object origin.
        """
        w = state.wrench_o
        return np.concatenate([B.T @ w[:3], B.T @ w[3:]])


@dataclass
class HoleStep:
    """One step of the closed loop: the simulator's state and what the motion uses of it."""

    state: peg.PegState
    r_o_h: np.ndarray
    A_o_h: np.ndarray
    wrench: np.ndarray          # (6,) external wrench on the object, object frame, about its origin
    depth: float                # the tip's depth below the top face (executed pose)
    depth_commanded: float


@dataclass
class ClosedLoopMotion:
    """Pose and twist of the object along a closed-loop move (the callable the rolling integrator asks).

    :meth:`solve` computes the executed pose at the next step from the commanded one; between the last two
    solved steps (``steps``: only those two are kept) the pose is interpolated with a constant twist.
    """

    trajectory: object            # ScrewTrajectory: the commanded pose
    frame: HoleFrame
    steps: list = field(default_factory=list)
    _seg: tuple | None = None
    _kinds: tuple = ()

    def continue_from(self, previous):
        """Start where the previous closed-loop move ended: its last step is this move's first (time 0), with
        its contacts (the command starts at the executed pose, so the spring starts relaxed).

        Parameters
        ----------
        previous : ClosedLoopMotion
            The move before, with at least one solved step.
        """
        self.steps = [previous.steps[-1]]
        self._kinds, self._t_last = previous._kinds, 0.0

    def commanded(self, t):
        """The commanded object pose at time t (the move's screw).

        Parameters
        ----------
        t : float
            Time within the move.

        Returns
        -------
        r_c : (3,) array
            Commanded object origin, hand frame.
        A_c : (3, 3) array
            Commanded object rotation.
        """
        r_c, A_c, _ = self.trajectory.pose_twist(t)
        return r_c, A_c

    def solve(self, t):
        """The step at time t: the simulator's step from the last solved one; the segment from that one to this is
        what :meth:`__call__` interpolates afterwards.

        Parameters
        ----------
        t : float
            Time of the motion step.

        Returns
        -------
        HoleStep

        Raises
        ------
        KdhError
            When the commanded pose leaves the hole's x-z plane.
        """
        r_c, A_c = self.commanded(t)
        q_cmd, B, y, tilt_x = self.frame.planar_pose(r_c, A_c)
        if abs(y) > PLANE_TOL or abs(tilt_x) > PLANE_TOL:
            raise KdhError(f"the commanded pose leaves the hole's x-z plane (y offset {y:.3g}, axis tilt about x "
                           f"{tilt_x:.3g}): the planar force simulator cannot represent it")
        q_prev = self.steps[-1].state.q if self.steps else q_cmd
        s_cmd = self.frame.tip_depth(q_cmd)
        st = peg.step(self.frame.model, s_cmd, q_prev, q_cmd, self._kinds)
        # the same continuation of the sliding contacts as insertion_run
        self._kinds = tuple(c.id for c in st.contacts) if st.contacts and st.contacts[0].sliding else ()
        r, A = self.frame.object_pose(st.q, B, y)
        hs = HoleStep(st, r, A, self.frame.object_wrench(st, B), self.frame.tip_depth(st.q), s_cmd)
        if self.steps:
            prev = self.steps[-1]
            self._seg = (self._t_last, t, prev.r_o_h, prev.A_o_h, r - prev.r_o_h, so3_log(prev.A_o_h.T @ A))
        self._t_last = t
        self.steps.append(hs)
        del self.steps[:-2]      # the last two steps are all the loop needs: memory flat in the steps
        return hs

    def __call__(self, t):
        """(r_o_h, A_o_h, twist (6,)) at t, on the segment between the last two solved steps."""
        if self._seg is None:     # before the second step: at rest (the commanded start if nothing was solved)
            r, A = (self.steps[-1].r_o_h, self.steps[-1].A_o_h) if self.steps else self.commanded(0.0)
            return r, A, np.zeros(6)
        t0, t1, r0, A0, dr, theta = self._seg
        h = t1 - t0
        tau = (t - t0) / h
        A = A0 @ so3_exp(theta * tau)
        return r0 + tau * dr, A, np.concatenate([dr / h, A0 @ theta / h])

    def deflection(self, t):
        """The executed pose relative to the commanded one, in the object frame of the commanded pose.

        Parameters
        ----------
        t : float
            Time on the current segment.

        Returns
        -------
        delta : (6,) array
            (translation, rotation vector).
        None
            No wrench goes with it here.
        """
        r_c, A_c = self.commanded(t)
        r, A, _ = self(t)
        return np.concatenate([A_c.T @ (r - r_c), so3_log(A_c.T @ A)]), None


def insertion_outcome(loop, ended_by, move_name, sensor_kind=None):
    """What the closed loop's move achieved.

    ``inserted`` (the move reached its end or a depth sensor with the peg sliding or free) and ``bottom``
    (the tip rests on the bottom) are successes; ``jammed``, ``wedged``, ``stuck`` and ``missed`` name the
    stuck state the peg was in when the move stopped; ``interrupted`` a stop by anything else.

    Parameters
    ----------
    loop : ClosedLoopMotion
    ended_by : str
        How the move ended (``"stopped"`` when something else stopped it).
    move_name : str
    sensor_kind : str, optional
        The sensor that ended it, named in the message instead of ``ended_by``.

    Returns
    -------
    dict
        ``move``, ``outcome``, ``success``, ``state``, ``depth``, ``depth_commanded``, ``axial_force``,
        ``contacts`` (hole frame, y = 0), ``ended_by`` and a one-line ``message``.
    """
    if not loop.steps:
        return {"move": move_name, "outcome": "interrupted", "success": False, "state": None, "depth": None,
                "depth_commanded": None, "axial_force": None, "contacts": [], "ended_by": ended_by,
                "message": f"{move_name}: the closed loop stopped before its first step (see the events)"}
    last = loop.steps[-1]
    st = last.state
    if st.state == "bottom":
        outcome = "bottom"
    elif st.state in STUCK_STATES:
        outcome = st.state
    elif ended_by == "stopped":
        outcome = "interrupted"
    else:
        outcome = "inserted"
    contacts = [{"kind": c.kind, "side": "right" if c.side > 0 else "left",
                 "point": [float(c.point[0]), 0.0, float(c.point[1])],
                 "normal": [float(c.normal[0]), 0.0, float(c.normal[1])],
                 "force": [float(c.force[0]), 0.0, float(c.force[1])]} for c in st.contacts]
    where = "; ".join(f"{c['kind']} ({c['side']}) at x = {c['point'][0]:.4g}, z = {c['point'][2]:.4g}"
                      for c in contacts) or "no contact"
    success = outcome in ("inserted", "bottom")
    verb = {"inserted": "inserted", "bottom": "inserted to the bottom"}.get(outcome, outcome)
    message = (f"{move_name}: the peg {verb} at tip depth {last.depth:.4g} (commanded {last.depth_commanded:.4g}), "
               f"ended by {sensor_kind or ended_by}; hole contacts (hole frame): {where}")
    return {"move": move_name, "outcome": outcome, "success": success, "state": st.state, "depth": last.depth,
            "depth_commanded": last.depth_commanded, "axial_force": float(st.applied_tip[1]),
            "contacts": contacts, "ended_by": sensor_kind or ended_by, "message": message}


def hole_record(hs):
    """The per-step ``hole`` record of a closed-loop step (hole frame points, normals and forces).

    Parameters
    ----------
    hs : HoleStep

    Returns
    -------
    dict
        ``state``, ``depth``, ``depth_commanded``, ``pose`` and ``pose_commanded`` (3,), ``axial_force``,
        and ``contacts`` with 3-vectors (y = 0) and ``sliding``.
    """
    st = hs.state
    return {"state": st.state, "depth": hs.depth, "depth_commanded": hs.depth_commanded,
            "pose": st.q.copy(), "pose_commanded": st.q_cmd.copy(), "axial_force": float(st.applied_tip[1]),
            "contacts": [{"kind": c.kind, "point": [float(c.point[0]), 0.0, float(c.point[1])],
                          "normal": [float(c.normal[0]), 0.0, float(c.normal[1])],
                          "force": [float(c.force[0]), 0.0, float(c.force[1])], "sliding": bool(c.sliding)}
                         for c in st.contacts]}
