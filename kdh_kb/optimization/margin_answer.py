"""The margin LP's answer (section 6.3) as the dispatch and the stream report it.

:class:`~kdh_kb.optimization.lexicographic.MarginSolver` solves the LP and its lexicographic stages; here its
status becomes an exception where there is no answer (unbounded: the words say what does not limit the
squeezing forces) and its answer is certified (a warm KKT point, or HiGHS's duals checked by
``lp_certificate``) and checked outside the solver (``checked_answer``).
"""
from __future__ import annotations

import numpy as np

from kdh_kb.errors import SolverError, UnboundedError
from kdh_kb.optimization.check import lp_certificate
from kdh_kb.optimization.constraints import margins
from kdh_kb.optimization.lexicographic import MarginSolver
from kdh_kb.optimization.result import BINDING_RTOL, checked_answer, unbounded_message


def solved_margin(problem, solver, b, s):
    """The margin LP solved by a :class:`MarginSolver`, its answer chosen and its status known.

    Parameters
    ----------
    problem : dict, the problem of the dispatch or the stream (``A`` (r, ndim), ``grasp``, ``torque_limits``)
    solver : MarginSolver
    b : (r,) array, the right-hand sides of ``A lambda - s t >= b``
    s : (r,) array, the row scales of the chosen distance

    Returns
    -------
    (MarginAnswer, lam (ndim,) array, value (the margin, float), status): ``status`` is "optimal" when the
    first stage is certified (a warm KKT point, or HiGHS's duals checked by ``lp_certificate``), else "feasible"

    Raises
    ------
    UnboundedError
        nothing limits the squeezing forces (the words say what is missing)
    SolverError
        HiGHS stopped without an answer
    """
    A = problem["A"]
    ans = solver.solve(A, b, s)
    if ans.status == "unbounded":
        raise UnboundedError(unbounded_message(problem["grasp"], problem["torque_limits"]))
    if ans.status != "optimal":
        raise SolverError(f"HiGHS stopped with status {ans.status} on the margin LP")
    value, lam = float(ans.x[-1]), ans.lam
    by_highs = ans.warm_stages < len(ans.levels)        # HiGHS's tolerances; warm stages are KKT-checked
    if by_highs and float(margins(A, b, s, lam).min()) < value - BINDING_RTOL * max(1.0, abs(value)):
        lam = ans.x[:-1]                   # the lexicographic stages lost margin (rounding): keep the vertex
    certified = ans.certified or lp_certificate(np.hstack([A, -s[:, None]]), b, -np.eye(len(ans.x))[-1],
                                                ans.x, ans.y)[0]
    return ans, lam, value, "optimal" if certified else "feasible"


def margin_answer(problem, solver, b, s, vertex, vertices=None):
    """The margin LP's answer by a :class:`MarginSolver`, checked outside the solver (``checked_answer``).

    Parameters
    ----------
    problem : dict, the dispatch's problem (``A`` (r, ndim), ``grasp``, ``W``, ``cs``, the choices)
    solver : MarginSolver
    b : (r,) array, the right-hand sides (the row-wise maximum over the vertices)
    s : (r,) array, the row scales
    vertex : (r,) int array, the vertex that gives each row its right-hand side
    vertices : (k,) int array, the vertices of the problem's W this answer is for (None: all)

    Returns
    -------
    dict, the answer of ``checked_answer`` (lam, F, value, binding, success, status, message, reason, ...)
    """
    ans, lam, value, status = solved_margin(problem, solver, b, s)
    details = {"duals": ans.y, "levels": ans.levels} if solver.lexicographic else {"duals": ans.y}
    return checked_answer(problem, problem["A"], b, s, vertex, lam, value, ans.iterations, details, ans.y,
                          vertices=vertices, status=status)


def exact_margin(A, b, s, ctx):
    """The margin LP's vertex optimum (the first stage only, HiGHS).

    Parameters
    ----------
    A : (r, ndim) array, the rows ``A lambda - s t >= b``
    b : (r,) array, their right-hand sides
    s : (r,) array, the row scales
    ctx : dict with the ``grasp`` and ``torque_limits`` (for the words when it is unbounded)

    Returns
    -------
    (x (ndim + 1,) array = (lambda, t), row duals (r,) array, simplex iterations)
    """
    ans = MarginSolver(lexicographic=False, warm=False).solve(A, b, s)
    if ans.status == "unbounded":
        raise UnboundedError(unbounded_message(ctx["grasp"], ctx["torque_limits"]))
    if ans.status != "optimal":
        raise SolverError(f"HiGHS stopped with status {ans.status} on the margin LP")
    return ans.x, ans.y, ans.iterations
