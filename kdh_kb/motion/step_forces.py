"""The grasp forces of one motion step (section 6.2: "D_i actualised in each motion step").

:class:`ForceSolver` computes them for the step's grasp (:meth:`kdh_kb.models.grasp.Grasp.moved`) with the
section 6 optimiser (the warm-started margin LP by default) or the section 5 planner.
"""
from __future__ import annotations

import numpy as np

from kdh_kb.errors import KdhError

# the optimizer options the margin stream serves (the robust margin LP with any of its own choices)
STREAM_OPTIONS = {"solver", "objective", "distance", "pyramid", "torque_limits", "mode", "lexicographic"}


class ForceSolver:
    """Grasp forces for a step's grasp: the section 6 optimiser (default) or the section 5 planner."""

    def __init__(self, method="optimizer", options=None, planner_settings=None, plan_grasp=None):
        self.method = method
        self.options = dict(options or {})
        self.planner_settings = planner_settings     # handed to plan_grasp as it is (the planner section)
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
        """The grasp forces of one step; the objective value (the optimiser's margin, or the planner's psi) is
        kept in ``self.value``.

        Parameters
        ----------
        grasp : models.grasp.Grasp, the step's grasp
        W : (K, 6) array, the external wrenches (the force area's vertices, the move's own wrench last)

        Returns
        -------
        (success, lam (ndim,) array or None, F (K, m) array or None, tau (K, n_joints) array or None, message)
            message: the solver's words when it failed, "" when it succeeded (a passing step's words are
            not made)
        """
        self.value = None
        if self.method == "none":
            return True, None, None, None, ""
        if self.method == "planner":
            res = self.plan_grasp(grasp, W, self.planner_settings)
            lam = np.asarray(res.lam, float)
            self.value = float(res.psi) if res.psi is not None else None
            return bool(res.success), lam, np.asarray(res.F, float), np.asarray(res.tau, float), res.verdict
        try:
            res = self.stream_solve(grasp, W) if self.streamed else self.opt.optimize(grasp, W, **self.options)
        except KdhError as exc:
            return False, None, None, None, str(exc)
        lam = np.asarray(res.lam, float) if res.lam is not None else None
        self.value = float(res.value) if res.value is not None and np.isfinite(res.value) else None
        if lam is not None and lam.ndim == 2:  # per-vertex mode: report the mean (forces stay per vertex)
            lam = lam.mean(axis=0)
        F = np.asarray(res.F, float) if res.F is not None else None
        tau = np.asarray(res.tau, float) if res.tau is not None else None
        return bool(res.success), lam, F, tau, "" if res.success else str(res.message)

    @property
    def streamed(self):
        """Whether the steps go to a margin stream (the robust margin LP, whatever its options) rather than to
        a fresh ``optimize()`` each: both give the same lambda for the same grasp."""
        opts = self.options
        return (self.method == "optimizer" and set(opts) <= STREAM_OPTIONS and opts.get("solver", "lp") == "lp"
                and opts.get("objective", "margin") == "margin" and opts.get("mode", "robust") == "robust")

    def stream_solve(self, grasp, W):
        """The step by the margin stream, built at the first step.

        Parameters
        ----------
        grasp : models.grasp.Grasp, the step's grasp
        W : (K, 6) array, the external wrenches

        Returns
        -------
        optimization.result.OptResult
        """
        if self.stream is None:
            kw = {k: v for k, v in self.options.items() if k in ("distance", "pyramid", "torque_limits")}
            lexicographic = bool(self.options.get("lexicographic", True))
            # the first stage's vertex depends on where the simplex starts: a fresh solver each step gives
            # optimize()'s; the lexicographic point is unique and is solved warm
            self.stream = self.opt.MarginStream(grasp, lexicographic=lexicographic, fresh=not lexicographic, **kw)
        return self.stream.solve(grasp, W)
