"""The robust margin LP re-solved along a motion: the dispatch's margin path with a memory of its active sets.

The structure (contacts, models, friction coefficients, fingers, joints, the rows kept) is fixed at
construction; each ``solve(grasp, W)`` takes a grasp of the same structure (new G, N, D from a motion
step) and the wrenches W (K, 6), rebuilds ``A = H N`` and ``b = max_k (g - H f_p(w_k))`` with a few numpy
products and hands them to the same :class:`~kdh_kb.optimization.lexicographic.MarginSolver` and the same
answer (``margin_answer``: certificate, check outside the solver, binding rows, words) as ``optimize()``.
The solver keeps the active set of every lexicographic stage, so a step whose stages keep their active
sets is solved without HiGHS, exactly (each stage's KKT conditions are checked); the answer is the
lexicographic max-min point either way, the same lambda ``optimize()`` gives for that grasp.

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
from kdh_kb.optimization.constraints import DISTANCES, constraint_system, row_scales, unbalanced_wrenches
from kdh_kb.optimization.lexicographic import MarginSolver
from kdh_kb.optimization.margin_answer import margin_answer
from kdh_kb.optimization.result import OptResult, check_choice, message_units


class MarginStream:
    """The robust margin LP built once for a grasp's structure, re-solved fast for changing grasps.

    Parameters
    ----------
    grasp : models.grasp.Grasp, the structure every later grasp must share
    distance, pyramid, torque_limits : as for ``optimize()``
    units : the task's units (force, moment), for the words
    warm : start each stage from its last active set (False: HiGHS every time)
    lexicographic : the lexicographic max-min point (True, as ``optimize()``) or the first stage's vertex
    """

    def __init__(self, grasp, *, distance="geometric", pyramid="inscribed", torque_limits=True, units=None,
                 warm=True, lexicographic=True):
        check_choice("distance", distance, DISTANCES)
        self.distance, self.pyramid, self.torque_limits = distance, pyramid, torque_limits
        self.cs = constraint_system(grasp, pyramid, torque_limits)
        nf = len(self.cs.friction_rows)
        self.t_joint, self.t_sign = self.cs.torque_joint[nf:], self.cs.torque_sign[nf:, None]
        self.signature = (grasp.m, grasp.ndim, grasp.D.shape)
        self.problem = {"cs": self.cs, "objective": "margin", "units": message_units({"units": units}),
                        "pyramid": pyramid, "torque_limits": torque_limits, "opts": {},
                        "distance": "force" if grasp.ndim == 0 and distance == "geometric" else distance}
        self.H = self.cs.H.copy()
        self.H_torque = self.H[nf:]                        # a view: the torque rows, rewritten every step
        self.solver = MarginSolver(lexicographic=lexicographic, warm=warm)
        self.solves = self.warm_hits = 0

    def rows(self, grasp, W):
        """The problem of one step: (problem dict, b (r,), s (r,), the vertex of each row (r,))."""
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
        """Re-solve for a grasp of the same structure; returns OptResult (robust mode)."""
        t0 = time.perf_counter()
        W = W if W.ndim == 2 else np.atleast_2d(W)
        problem, b, s, which = self.rows(grasp, W)
        r = margin_answer(problem, self.solver, b, s, which)
        last = self.solver.last
        warm = last.warm_stages == len(last.levels)
        self.solves += 1
        self.warm_hits += warm
        why = None if grasp.rank == 6 else unbalanced_wrenches(grasp, W)[1]
        if why:
            r.update(success=False, status="infeasible", message=why, reason=why)
        F = r["F"]
        return OptResult(success=r["success"], status=r["status"], message=r["message"], reason=r["reason"],
                         lam=r["lam"], value=r["value"], F=F, tau=F @ grasp.D.T, binding=r["binding"],
                         iterations=r["iterations"], time=time.perf_counter() - t0, solver="lp", objective="margin",
                         distance=self.distance, pyramid=self.pyramid, mode="robust",
                         details={"warm": warm, "levels": last.levels})
