"""The robust margin LP re-solved along a motion: the dispatch's margin path with a memory of its active sets.

The structure (contacts, models, friction coefficients, fingers, joints, the rows kept) is fixed at
construction; each ``solve(grasp, W)`` takes a grasp of the same structure (new G, N, D from a motion
step) and the wrenches W (K, 6), rebuilds ``A = H N`` and ``b = max_k (g - H f_p(w_k))`` with a few numpy
products and hands them to the same :class:`~kdh_kb.optimization.lexicographic.MarginSolver` and the same
certificate (``solved_margin``) as ``optimize()``.  The solver keeps the active set of every lexicographic
stage, so a step whose stages keep their active sets is solved without HiGHS, exactly (each stage's KKT
conditions are checked); the answer is the lexicographic max-min point either way, the same lambda
``optimize()`` gives for that grasp.

The forces of every vertex are then checked outside the solver from one product with the stacked rows
``[G; H; u; D]`` (:func:`~kdh_kb.optimization.check.stacked_check`: every row at its worst vertex, the
margin recomputed, every vertex balanced; the torques are the product's last columns).  A passing answer
is a :class:`~kdh_kb.optimization.result.LazyOptResult` whose binding rows and message are made when first
read; anything else goes through ``checked_answer``, as in ``optimize()``, for its words.

Use it for the motion simulator::

    stream = MarginStream(task.grasp)
    for grasp_t, W_t in steps:
        r = stream.solve(grasp_t, W_t)      # r.lam, r.F (K, m), r.tau, r.value, r.success

``stream.warm_hits`` / ``stream.solves`` count the steps solved without HiGHS; ``warm=False`` always calls
HiGHS.  Only the margin objective with the LP.
"""
from __future__ import annotations

import time

import numpy as np

from kdh_kb.errors import GraspError
from kdh_kb.models.contact import normal_columns
from kdh_kb.optimization.check import stacked_check
from kdh_kb.optimization.constraints import DISTANCES, constraint_system, row_scales, unbalanced_wrenches
from kdh_kb.optimization.lexicographic import MarginSolver
from kdh_kb.optimization.margin_answer import solved_margin
from kdh_kb.optimization.result import (
    CHECKED,
    VALUE_RTOL,
    LazyOptResult,
    OptResult,
    check_choice,
    checked_answer,
    message_units,
)


class MarginStream:
    """The robust margin LP built once for a grasp's structure, re-solved fast for changing grasps.

    Parameters
    ----------
    grasp : models.grasp.Grasp, the structure every later grasp must share
    distance, pyramid, torque_limits : as for ``optimize()``
    units : the task's units (force, moment), for the words
    warm : start each stage from its last active set (False: HiGHS every time)
    lexicographic : the lexicographic max-min point (True, as ``optimize()``) or the first stage's vertex
    fresh : solve every step with a new solver, from no basis, as ``optimize()`` does.  The lexicographic
        point is unique, so it needs no such care; the first stage's vertex is not (the peg's optimal face
        is more than a point) and depends on where the simplex starts, so only a fresh solve gives
        ``optimize(..., lexicographic=False)``'s vertex
    """

    def __init__(self, grasp, *, distance="geometric", pyramid="inscribed", torque_limits=True, units=None,
                 warm=True, lexicographic=True, fresh=False):
        check_choice("distance", distance, DISTANCES)
        self.distance, self.pyramid, self.torque_limits = distance, pyramid, torque_limits
        self.cs = constraint_system(grasp, pyramid, torque_limits)
        nf = len(self.cs.friction_rows)
        self.t_joint, self.t_sign = self.cs.torque_joint[nf:], self.cs.torque_sign[nf:, None]
        self.signature = (grasp.m, grasp.ndim, grasp.D.shape)
        self.problem = {"cs": self.cs, "objective": "margin", "units": message_units({"units": units}),
                        "pyramid": pyramid, "torque_limits": torque_limits, "opts": {},
                        "distance": "force" if grasp.ndim == 0 and distance == "geometric" else distance}
        r = self.cs.rows
        # [G; H; u; D], the rows of the check and of the torques, for one product with the forces
        self.stacked = np.zeros((7 + r + grasp.D.shape[0], grasp.m))
        self.stacked[6:6 + r] = self.cs.H
        z = normal_columns(grasp.contacts, grasp.slices)
        self.stacked[6 + r, z] = -1.0 / len(z)            # u: the mean push -f_z (|u|_1 = 1), a scale of |f_k|
        self.H = self.stacked[6:6 + r]                     # a view: the LP's rows and the check's are one array
        self.H_torque = self.H[nf:]                        # a view: the torque rows, rewritten every step
        self.tau_columns = slice(7 + r, None)              # the columns D f_k of the product with the forces
        self.reason = CHECKED.format(cone=f"{pyramid} pyramid")
        self.g, self.labels = self.cs.g, self.cs.labels
        self.solver = MarginSolver(lexicographic=lexicographic, warm=warm and not fresh)
        self.fresh = fresh
        self.solves = self.warm_hits = 0

    def rows(self, grasp, W):
        """The problem of one step: the LP's rows for the grasp and the wrenches.

        Parameters
        ----------
        grasp : models.grasp.Grasp of the stream's structure
        W : (K, 6) array, the external wrenches (the force area's vertices)

        Returns
        -------
        (problem dict (with ``A`` (r, ndim), ``H`` (r, m), ``F_p`` (K, m) the manipulation forces),
        b (r,) array, s (r,) array the row scales, the vertex of each row (r,) int array)
        """
        if (grasp.m, grasp.ndim, grasp.D.shape) != self.signature:
            raise GraspError("MarginStream: the grasp's structure changed (contacts, models, ndim or joints); "
                             "build a new stream")
        H = self.H
        if len(self.t_joint):
            np.multiply(self.t_sign, grasp.D[self.t_joint], out=self.H_torque)
        A = H @ grasp.N
        F_p = W @ grasp.G_pinv.T                           # G* w_k of every vertex (= -f_p(w_k)), ...
        B = F_p @ H.T                                      # ... so B = g + H G* w_k = g - H f_p(w_k)
        B += self.cs.g
        F_p *= -1.0                                        # f_p(w_k)
        which = B.argmax(axis=0)
        b = B.max(axis=0)
        problem = dict(self.problem, grasp=grasp, W=W, A=A, H=H, F_p=F_p)
        return problem, b, row_scales(A, b, problem["distance"], H), which

    def solve(self, grasp, W):
        """Re-solve for a grasp of the same structure.

        Parameters
        ----------
        grasp : models.grasp.Grasp of the stream's structure (new G, N, D)
        W : (K, 6) or (6,) array, the external wrenches

        Returns
        -------
        OptResult
            robust mode, the forces F (K, m) and torques tau (K, n_joints) checked outside the solver; a
            passing answer makes its binding rows and message when they are first read
        """
        t0 = time.perf_counter()
        W = W if W.ndim == 2 else np.atleast_2d(W)
        problem, b, s, which = self.rows(grasp, W)
        if self.fresh:
            self.solver = MarginSolver(lexicographic=self.solver.lexicographic, warm=False)
        ans, lam, value, status = solved_margin(problem, self.solver, b, s)
        warm = ans.warm_stages == len(ans.levels)
        self.solves += 1
        self.warm_hits += warm
        F = problem.pop("F_p")                         # f_p(w_k) of this step, made by rows(): now the forces
        F += lam @ grasp.N.T
        P = self.stacked_product(grasp, F)
        details = {"warm": warm, "levels": ans.levels}
        if grasp.rank == 6:
            words = stacked_check(P, W, self.g, s, value, VALUE_RTOL * max([abs(value), *map(abs, lam.tolist())]))
            if words is not None:                      # passed: the binding rows and words wait to be read
                return LazyOptResult((self.labels, which, *words), {
                    "success": True, "status": status, "reason": self.reason, "lam": lam, "value": value, "F": F,
                    "tau": P[:, self.tau_columns], "iterations": ans.iterations, "time": time.perf_counter() - t0,
                    "solver": "lp", "objective": "margin", "distance": self.distance, "pyramid": self.pyramid,
                    "mode": "robust", "details": details})
        r = checked_answer(problem, problem["A"], b, s, which, lam, value, ans.iterations, {}, ans.y, status=status)
        why = None if grasp.rank == 6 else unbalanced_wrenches(grasp, W)[1]
        if why:
            r.update(success=False, status="infeasible", message=why, reason=why)
        return OptResult(success=r["success"], status=r["status"], message=r["message"], reason=r["reason"],
                         lam=lam, value=value, F=F, tau=P[:, self.tau_columns], binding=r["binding"],
                         iterations=ans.iterations, time=time.perf_counter() - t0, solver="lp", objective="margin",
                         distance=self.distance, pyramid=self.pyramid, mode="robust", details=details)

    def stacked_product(self, grasp, F):
        """``F [G; H; u; D]^T`` for the step's grasp: equilibrium, constraint rows, force scale and torques.

        Parameters
        ----------
        grasp : models.grasp.Grasp of the step (its H rows are already in place: :meth:`rows`)
        F : (K, m) array, the contact forces of the K vertices

        Returns
        -------
        (K, 6 + r + 1 + n_joints) array
        """
        stacked = self.stacked
        stacked[:6] = grasp.G
        stacked[self.tau_columns] = grasp.D
        return F @ stacked.T
