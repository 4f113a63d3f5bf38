"""The checks of one motion step, each reported as an event (:mod:`kdh_kb.motion.events`).

Per finger: joint limits, loss of reach (the contact leaves the object surface or the tip's usable cap, or
the contact residual grows past ``residual_max`` tip radii), drift (residual past ``residual_drift``: the
steps are too coarse), singular configurations (condition number of the contact Jacobian above
``cond_max``, or a sign change of its determinant between two steps).  Per contact, once the step has its
forces: the exact friction cone and the joint torque limits.
"""
from __future__ import annotations

import numpy as np

from kdh_kb.models.contact import cone_margins

COND_MAX = 1e3            # condition number of the contact Jacobian above which a finger is "singular"
RESIDUAL_DRIFT = 1e-3     # contact residual / tip radius above which the steps are too coarse (a warning)
RESIDUAL_MAX = 0.1        # contact residual / tip radius above which the contact counts as lost (a stop)
CONE_TOL = 1e-6           # relative tolerance of the friction-cone test (times f_max or the force size)


def worst_cone_margins(grasp, F):
    """The smallest exact-cone margin (:func:`cone_margins`) of every vertex and contact.

    One call for all contacts when they share the model and its parameters (the same elementwise
    formulas on an (K, n, cmod) view), contact by contact otherwise.

    Parameters
    ----------
    grasp : Grasp
    F : (K, m) contact forces of K wrenches

    Returns
    -------
    (K, n) margins, n the number of contacts
    """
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


class StepChecks:
    """The limits of a run and what the checks remember from step to step (the last det J_c per finger).

    Parameters
    ----------
    log : EventLog
    rcs : list of RollingContact
    contacts : list of Contact, the start grasp's (their order is the grasp's joint order)
    cond_max, residual_max, residual_drift : float
    """

    def __init__(self, log, rcs, contacts, cond_max=COND_MAX, residual_max=RESIDUAL_MAX,
                 residual_drift=RESIDUAL_DRIFT):
        self.log = log
        self.cond_max, self.residual_max, self.residual_drift = cond_max, residual_max, residual_drift
        self._det = {}          # det J_c of every finger at the last step (singularity crossings)
        self.tau_limits = {rc.finger.name: (rc.finger.tau_min, rc.finger.tau_max) for rc in rcs}
        lo = np.concatenate([self.tau_limits[c.finger][0] for c in contacts if c.finger is not None])
        hi = np.concatenate([self.tau_limits[c.finger][1] for c in contacts if c.finger is not None])
        self._tau_lo, self._tau_hi = lo - 1e-9 * np.abs(lo), hi + 1e-9 * np.abs(hi)   # with the test's slack
        self.q_limits = {rc.finger.name: (rc.finger.q_min, rc.finger.q_max) for rc in rcs}

    # ---------------------------------------------------------------------------------------------
    def finger(self, k, t, move, rc, g):
        """Every check of one finger's contact state ``g`` (:meth:`RollingContact.contact_state`): joint limits,
        reach, residuals, singularity.

        Parameters
        ----------
        k, t, move : int, float, Move
            The step's index and time and the move it belongs to (for the events).
        rc : RollingContact
        g : dict
            The finger's contact state at the step.

        Returns
        -------
        bool
            True when the run must stop.
        """
        self.joint_limits(k, t, move, rc.finger.name, g["q"])
        stop = self.reach(k, t, move, rc, g)
        stop = self.residual(k, t, move, rc, g["pos"], g["nrm"]) or stop
        return self.singular(k, t, move, rc.finger.name, g["cond"], g["det"]) or stop

    def joint_limits(self, k, t, move, name, q):
        """An event for every joint beyond its limits (once per move, joint and finger).

        Parameters
        ----------
        k, t, move : int, float, Move
            Where in the run the events are logged.
        name : str
            The finger.
        q : (jno,) array
            Its joint values (rad).
        """
        q_min, q_max = self.q_limits[name]
        beyond = (q < q_min) | (q > q_max)
        for j in (np.flatnonzero(beyond).tolist() if beyond.any() else ()):
            lim = q_min[j] if q[j] < q_min[j] else q_max[j]
            self.log.event("joint_limit", k, t, move, f"finger {name} joint {j + 1}: q = {np.rad2deg(q[j]):.4g} deg "
                           f"beyond its limit {np.rad2deg(lim):.4g} deg", finger=name,
                           quantity=f"q{j + 1}", value=q[j], limit=lim, once_key=(move.index, "joint_limit", name, j))

    def reach(self, k, t, move, rc, g):
        """The contact left the object surface or the tip's usable cap (a stop).

        Parameters
        ----------
        k, t, move : int, float, Move
            Step index, time, move.
        rc : RollingContact
        g : dict
            Contact state with ``xi`` and ``eta``.

        Returns
        -------
        bool
            True when the contact was lost.
        """
        name, stop = rc.finger.name, False
        if not rc.surface.in_domain(g["xi"]):
            self.log.event("loss_of_reach", k, t, move, f"finger {name}: the contact left the object surface "
                           f"(xi = {np.round(g['xi'], 4).tolist()})", finger=name, quantity="xi", stop=True)
            stop = True
        if not rc.on_hemisphere(g["eta"]):
            part = "half sphere" if rc.tip_cos_min == 0.0 and rc.tip_axis == (1.0, 0.0, 0.0) else \
                f"usable cap ({np.rad2deg(np.arccos(rc.tip_cos_min)):.4g} deg about {list(rc.tip_axis)})"
            self.log.event("loss_of_reach", k, t, move, f"finger {name}: the contact left the fingertip's {part} "
                           f"(eta = {np.round(g['eta'], 4).tolist()})", finger=name, quantity="eta", stop=True)
            stop = True
        return stop

    def residual(self, k, t, move, rc, pos, nrm):
        """Residuals in tip radii (points) and radians (normals): a lost contact (a stop) or drift (a warning).

        Parameters
        ----------
        k, t, move : int, float, Move
            The step these residuals belong to.
        rc : RollingContact
        pos : float
            |p_tip - p_obj| (length units).
        nrm : float
            |n_t + n_o|.

        Returns
        -------
        bool
            True when the residual exceeds ``residual_max``.
        """
        name = rc.finger.name
        scale = rc.finger.tip_radius if rc.finger.tip_radius > 0 else 1.0
        worst = max(pos / scale, nrm)
        if worst > self.residual_max:
            self.log.event("loss_of_reach", k, t, move, f"finger {name}: contact lost: residual {pos:.3g} (points), "
                           f"{nrm:.3g} (normals) exceeds {self.residual_max:g} tip radii", finger=name,
                           quantity="residual", value=worst, limit=self.residual_max, stop=True)
            return True
        if worst > self.residual_drift:
            self.log.event("contact_drift", k, t, move, f"finger {name}: contact residual {pos:.3g} (points), "
                           f"{nrm:.3g} (normals) exceeds {self.residual_drift:g} tip radii: the steps are too "
                           f"coarse for the motion (give the move more steps)", finger=name, quantity="residual",
                           value=worst, limit=self.residual_drift, once_key=(move.index, "drift", name))
        return False

    def singular(self, k, t, move, name, cond, det):
        """Condition number above ``cond_max``; a sign change of det J_c between two steps (a stop): the finger
        passed through a singular configuration (e.g. stretched straight) that the discrete steps may miss.

        Parameters
        ----------
        k, t, move : int, float, Move
            Step, time and move of the event.
        name : str
            The finger.
        cond : float
            Condition number of its contact Jacobian.
        det : float or None
            Its determinant (None: not square, no crossing test).

        Returns
        -------
        bool
            True on a sign change.
        """
        if not cond < self.cond_max:
            self.log.event("singular", k, t, move, f"finger {name}: contact Jacobian condition number "
                           f"{cond:.4g} above {self.cond_max:g}", finger=name, quantity="condition",
                           value=cond, limit=self.cond_max, once_key=(move.index, "singular", name))
        if det is None:
            return False
        prev = self._det.get(name)
        self._det[name] = det
        if prev is not None and det * prev < 0:
            self.log.event("singular", k, t, move, f"finger {name}: passed through a singular configuration "
                           f"(det of the contact Jacobian changed sign; condition number now {cond:.4g}): "
                           f"the object left the finger's reach", finger=name, quantity="det J_c", value=det,
                           stop=True)
            return True
        return False

    # ---------------------------------------------------------------------------------------------
    def forces(self, k, t, move, grasp, F, tau):
        """The exact cone and the torque limits of every contact and vertex (events, once per move and finger).

        Parameters
        ----------
        k, t, move : int, float, Move
            Step index and time, and the move (for the events and their once-keys).
        grasp : Grasp
        F : (K, m) array
            Contact forces of the K vertices.
        tau : (K, sum jno) array
            Their joint torques, in the grasp's joint order.

        Returns
        -------
        list of float
            The smallest exact-cone margin of every contact over the vertices (n values).
        """
        worst_all = worst_cone_margins(grasp, F)
        margins = worst_all.min(axis=0).tolist()
        over_all = (tau > self._tau_hi) | (tau < self._tau_lo)     # all joints at once, the grasp's order
        for i, (c, sl, js) in enumerate(zip(grasp.contacts, grasp.slices, grasp.joint_slices)):
            worst = worst_all[:, i]
            scale = c.f_max if np.isfinite(c.f_max) else max(1.0, float(np.abs(F[:, sl]).max()))
            if margins[i] < -CONE_TOL * scale:    # = models.contact.in_cone with that tolerance
                v = int(np.argmin(worst))
                self.log.event("friction_cone", k, t, move, f"finger {c.finger}: the contact force of vertex {v} "
                               f"leaves the friction cone (margin {worst[v]:.4g})", finger=c.finger,
                               quantity="margin", value=float(worst[v]), limit=0.0,
                               once_key=(move.index, "friction_cone", c.finger))
            over = over_all[:, js]
            if over.any():
                T = tau[:, js]
                tau_min, tau_max = self.tau_limits[c.finger]
                v, j = map(int, np.argwhere(over)[0])
                lim = tau_max[j] if T[v, j] > 0 else tau_min[j]
                self.log.event("torque_limit", k, t, move, f"finger {c.finger} joint {j + 1}: torque {T[v, j]:.6g} "
                               f"of vertex {v} beyond its limit {lim:.6g}", finger=c.finger, quantity=f"tau{j + 1}",
                               value=float(T[v, j]), limit=float(lim), once_key=(move.index, "torque_limit", c.finger))
        return margins
