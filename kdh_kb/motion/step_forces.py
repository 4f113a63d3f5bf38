"""The grasp forces of one motion step (section 6.2: "D_i actualised in each motion step").

:class:`ForceSolver` computes them with the section 6 optimiser (the warm-started margin LP by default) or
the section 5 planner; :class:`StepGrasp` is the step's :class:`Grasp`, built from the start grasp's
structure and the contact Jacobians the step's checks computed; :func:`moved_contact` puts a start contact
at its new point and frame.
"""
from __future__ import annotations

import numpy as np

from kdh_kb.errors import KdhError
from kdh_kb.math.rigid import skew, wrench_transform
from kdh_kb.models.contact import contact_matrix
from kdh_kb.models.grasp import RANK_RTOL, Contact, Grasp

_Q = {model: contact_matrix(model) for model in ("P", "PF", "SF")}     # Q_i per model, built once
for _q in _Q.values():
    _q.flags.writeable = False


class ForceSolver:
    """Grasp forces for a step's grasp: the section 6 optimiser (default) or the section 5 planner."""

    def __init__(self, method="optimizer", options=None, planner_settings=None, plan_grasp=None):
        self.method = method
        self.options = dict(options or {})
        self.settings = dict(planner_settings or {})
        self.stream = None
        if method == "optimizer":
            from kdh_kb.optimization import optimize as opt_mod

            self.opt = opt_mod
        elif method == "planner":
            # the planner lives in the knowledge layer above this one: the caller hands it down
            if plan_grasp is None:
                raise KdhError("forces by the section 5 planner need its plan_grasp function "
                               "(kdh_kb.knowledge.planner.plan_grasp) passed as plan_grasp=")
            self.plan_grasp = plan_grasp
        elif method != "none":
            raise KdhError(f"force method must be optimizer, planner or none, got {method!r}")

    def solve(self, grasp, W):
        """(success, lam (ndim,) or None, F (K, m) or None, tau (K, n) or None, message); the objective
        value (the optimiser's margin, or the planner's psi) is kept in ``self.value``."""
        self.value = None
        if self.method == "none":
            return True, None, None, None, ""
        if self.method == "planner":
            res = self.plan_grasp(grasp, W, self.settings or None)
            lam = np.asarray(res.lam, float)
            self.value = float(res.psi) if res.psi is not None else None
            return bool(res.success), lam, np.asarray(res.F, float), np.asarray(res.tau, float), res.verdict
        plain = set(self.options) <= {"solver", "objective", "distance", "pyramid", "torque_limits", "mode"} and \
            self.options.get("solver", "lp") == "lp" and self.options.get("objective", "margin") == "margin" \
            and self.options.get("mode", "robust") == "robust"
        if plain and hasattr(self.opt, "MarginStream"):
            if self.stream is None:
                kw = {k: v for k, v in self.options.items() if k in ("distance", "pyramid", "torque_limits")}
                self.stream = self.opt.MarginStream(grasp, **kw)
            try:
                res = self.stream.solve(grasp, W)
            except KdhError as exc:
                return False, None, None, None, str(exc)
        else:
            try:
                res = self.opt.optimize(grasp, W, **self.options)
            except KdhError as exc:
                return False, None, None, None, str(exc)
        lam = np.asarray(res.lam, float) if res.lam is not None else None
        self.value = float(res.value) if res.value is not None and np.isfinite(res.value) else None
        if lam is not None and lam.ndim == 2:  # per-vertex mode: report the mean (forces stay per vertex)
            lam = lam.mean(axis=0)
        F = np.asarray(res.F, float) if res.F is not None else None
        tau = np.asarray(res.tau, float) if res.tau is not None else None
        return bool(res.success), lam, F, tau, str(res.message)


class StepGrasp(Grasp):
    """A :class:`Grasp` whose D_i uses the contact Jacobians already computed for the step (same formula as
    :meth:`Grasp.finger_torque_submatrix`: ``D_i = J_c^T diag(A_oi_h, A_oi_h) Q_i``, J_c the geometric
    Jacobian of the finger point at the contact), instead of recomputing the finger kinematics.

    For the paper's triangle basis (three PF contacts, rank 6) one SVD of G gives both the rank and
    ``G* = V_6 S^{-1} U^T`` (``np.linalg.pinv`` would take a second SVD; the rank tolerance
    ``s > RANK_RTOL s_max`` is the same), and ``N* = (N^T N)^{-1} N^T`` (N has full column rank); every
    other case is the plain Grasp's.  The same numbers to round-off (tests hold the two together)."""

    def __init__(self, *args, jacobians=None, start=None, **kw):
        self._jacobians = jacobians or {}
        self._start = start
        super().__init__(*args, **kw)

    def __post_init__(self):
        """With ``start`` (the grasp the motion began from, the same contacts moved on the object and the same
        fingers): its structure (slices, fingers, torque limits, joint slices) is kept and only G, the null
        space and D are computed; otherwise the plain Grasp's construction."""
        g0 = self._start
        if g0 is None:
            return super().__post_init__()
        self.slices, self.m, self.joint_slices = g0.slices, g0.m, g0.joint_slices
        self.tau_min, self.tau_max = g0.tau_min, g0.tau_max
        self.G = self.grip_matrix()
        self._null_space()
        self.D = np.zeros((len(self.tau_min), self.m))
        for c, sl, js in zip(self.contacts, self.slices, self.joint_slices):
            if c.finger is not None:
                self.D[js, sl] = self.finger_torque_submatrix(c, self.hand.finger(c.finger),
                                                              self.joint_angles[c.finger])

    def grip_submatrix(self, c):
        if c.model == "PF":      # T_oi,o Q_i for Q_i = [I; 0]: the force columns of T_oi,o
            G_i = np.empty((6, 3))
            G_i[:3] = c.A_oi_o
            G_i[3:] = skew(c.r_oi_o) @ c.A_oi_o
            return G_i
        return wrench_transform(c.A_oi_o, c.r_oi_o) @ _Q[c.model]

    def _null_space(self):
        U, s, Vt = np.linalg.svd(self.G)
        rank = int(np.sum(s > RANK_RTOL * s[0]))
        triangle = (self.null_basis in ("auto", "triangle") and rank == 6 and len(self.contacts) == 3
                    and all(c.model == "PF" for c in self.contacts))
        if not triangle:
            return super()._null_space()
        self.rank, self.singular_values = rank, s
        self.G_pinv = Vt[:6].T @ (U.T / s[:, None])
        self.N = N = self.triangle_basis()
        self.null_kind, self.ndim = "triangle", 3
        self.N_pinv = np.linalg.solve(N.T @ N, N.T)

    def finger_torque_submatrix(self, c, finger, q):
        J = self._jacobians.get(c.finger)
        if J is None:
            return super().finger_torque_submatrix(c, finger, q)
        A = self.A_oi_h(c)
        Q = _Q[c.model]
        return J[:3].T @ (A @ Q[:3]) + J[3:].T @ (A @ Q[3:])


def moved_contact(c, r_oi_o, A_oi_o):
    """Contact ``c`` at a new point and frame (object frame), without :class:`Contact`'s checks: the
    simulator's frames are Gauss frames of the surface, orthonormal by construction, and ``check_rotation``
    at every step cost a tenth of the step's forces."""
    moved = object.__new__(Contact)
    moved.__dict__.update(c.__dict__, r_oi_o=r_oi_o, A_oi_o=A_oi_o)
    return moved
