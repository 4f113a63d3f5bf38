"""What every solver of section 6 hands back: one result type, the check of the answer outside its solver,
the binding rows, the status and the words (success message or infeasibility verdict).

A back-end returns lambda and its value; :func:`checked_answer` recomputes the contact forces, checks them
outside the solver (optimization.check), names the binding rows and decides success, status and message.
The answers of the dispatch (optimization.optimize) and of the stream (optimization.stream) are made here.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from kdh_kb.errors import InfeasibleError, KdhError
from kdh_kb.optimization.check import check_forces
from kdh_kb.optimization.constraints import describe_row, margins

BINDING_RTOL = 1e-6       # a row is binding when its distance is within this (relative) of the optimum
VALUE_RTOL = 1e-6         # the solver's value and the one recomputed from the forces agree to this


@dataclass
class OptResult:
    """The answer of every solver.

    lam : (ndim,) robust or (K, ndim) per-vertex;  F : (K, m) contact forces per vertex;
    tau : (K, n_joints) joint torques per vertex;  binding : list of dicts (vertex, contact, finger,
    constraint, slack (row residual in its own units), distance (in the chosen distance));
    value : the objective (margin, largest normal force or sum of normal forces).
    success : the forces passed the check outside the solver (optimization.check), whatever the status;
    status : what is known: ``optimal`` (certified by LP duals or SOCP KKT residuals), ``feasible`` (checked,
    not certified), ``converged`` / ``stalled`` (Hooke-Jeeves, with its gap to the exact LP in details),
    ``infeasible``, ``no feasible point found``, ``failed check``;  reason : why success is what it is.
    """

    success: bool
    status: str
    message: str
    lam: np.ndarray
    value: float
    F: np.ndarray
    tau: np.ndarray
    binding: list
    iterations: int
    time: float
    solver: str
    objective: str
    distance: str = "geometric"
    pyramid: str = "inscribed"
    mode: str = "robust"
    vertex_values: np.ndarray | None = None
    details: dict = field(default_factory=dict)
    reason: str = ""

    def raise_if_infeasible(self):
        """This result, or InfeasibleError with its message when the answer failed.

        Returns
        -------
        OptResult
            self, when ``success``

        Raises
        ------
        InfeasibleError
            carrying the verdict (``message``) when not ``success``
        """
        if not self.success:
            raise InfeasibleError(self.message)
        return self


class LazyOptResult(OptResult):
    """A successful margin answer whose binding rows and success message are made when first read.

    A stream of steps reads the forces of every step and the words of few; the binding rows (one dict
    each) and the message cost more than the check of the forces.  They are made here from the checked
    rows' residuals, by the same ``margin_binding_rows``, ``binding_list`` and ``success_message`` as
    ``checked_answer`` makes them, and kept once made.

    Parameters
    ----------
    words : tuple (labels, vertex, res, d): the rows' labels (list of r dicts), the vertex of each row
        ((r,) int array), each row's residual at its worst vertex ((r,) array, from the checked forces,
        in the row's own units) and its distance ((r,) array, ``res / s``)
    fields : dict, every other field of :class:`OptResult` (all but ``binding`` and ``message``)
    """

    def __init__(self, words, fields):
        fields["_words"] = words
        self.__dict__ = fields                  # the fields as given (taken, not copied)

    @cached_property
    def binding(self):
        """The binding rows (list of dicts, as :func:`binding_list`), made when first read."""
        labels, vertex, res, d = self._words
        return binding_list(margin_binding_rows(d, self.value), labels, vertex, res, d)

    @cached_property
    def message(self):
        """The success message (str, as :func:`success_message`), made when first read."""
        return success_message(self.binding, self.value, self.objective, self.distance, self.status)


def margin_binding_rows(d, value):
    """The rows whose distance is the margin (to ``BINDING_RTOL``): the binding rows of a margin answer.

    Parameters
    ----------
    d : (r,) array, each row's distance (inf for rows of scale 0)
    value : float, the margin

    Returns
    -------
    (n,) int array, the binding rows' indices
    """
    return (d <= value + BINDING_RTOL * max(1.0, abs(value))).nonzero()[0]


def weakest_status(statuses):
    """The status of answers taken together: the least that is known of any of them.

    Parameters
    ----------
    statuses : iterable of str, the answers' statuses ("stalled" < "feasible" < "converged" < "optimal";
        any other status counts least)

    Returns
    -------
    str

    Examples
    --------
    >>> weakest_status(["optimal", "feasible", "optimal"])
    'feasible'
    """
    order = ("stalled", "feasible", "converged", "optimal")
    return min(statuses, key=lambda st: order.index(st) if st in order else -1)


def check_choice(name, value, allowed):
    """Refuse a choice that is not one of those allowed, naming them.

    Parameters
    ----------
    name : str, the option's name (for the words)
    value : the choice given
    allowed : tuple of str, the choices offered

    Raises
    ------
    KdhError
        ``value`` is not in ``allowed``
    """
    if value not in allowed:
        raise KdhError(f"{name} must be one of {', '.join(allowed)}; got {value!r}")


def unbounded_message(grasp, torque_limits):
    """The words of an unbounded margin LP: what does not limit the squeezing forces.

    Parameters
    ----------
    grasp : models.grasp.Grasp
    torque_limits : bool, the joint-torque rows were included

    Returns
    -------
    str
    """
    open_contacts = [c.name for c in grasp.contacts if not np.isfinite(c.f_max)]
    has_tau = torque_limits and grasp.D.shape[0] and np.isfinite(np.r_[grasp.tau_min, grasp.tau_max]).any()
    why = ([f"contacts {open_contacts} have no f_max"] if open_contacts else []) + (
        [] if has_tau else ["no joint torque limits apply"])
    return ("the margin grows without bound: nothing limits the squeezing forces"
            + (f" ({', and '.join(why)})" if why else "") + "; give f_max or torque limits")


def message_units(solver_options):
    """The units of the words, taken out of the solver options.

    Parameters
    ----------
    solver_options : dict, the options of ``optimize()``; its ``units`` entry (the task's units: force,
        moment) is removed

    Returns
    -------
    dict
        ``friction`` (the force unit) and ``torque`` (the moment unit), by the kind of row they word
    """
    u = solver_options.pop("units", None) or {}
    return {"friction": u.get("force", "force units"), "torque": u.get("moment", "moment units")}


def tight_rows(A, b, lam, rtol=BINDING_RTOL):
    """Rows with zero slack (relative to the row's own size) for the objectives without a margin.

    Parameters
    ----------
    A : (r, ndim) array, the rows of ``A lambda >= b``
    b : (r,) array, their right-hand sides
    lam : (ndim,) array, the answer
    rtol : float, the slack allowed, relative to ``max(1, |b_j|, |A_j| |lam|)``

    Returns
    -------
    (n,) int array, the tight rows' indices
    """
    size = np.maximum(1.0, np.maximum(np.abs(b), np.linalg.norm(A, axis=1) * np.linalg.norm(lam)))
    return np.flatnonzero(np.abs(A @ lam - b) <= rtol * size)


def binding_list(rows, labels, vertex, res, d):
    """Binding rows as dicts: vertex, contact, finger, constraint, kind, slack (raw residual), distance, row.

    Parameters
    ----------
    rows : (n,) int array, the binding rows' indices
    labels : list of r dicts, every row's label (ConstraintSystem.labels)
    vertex : (r,) int array, the vertex that gives each row its right-hand side
    res : (r,) array, each row's residual in its own units (force or moment)
    d : (r,) array, each row's distance (inf: a row of scale 0, given as None)

    Returns
    -------
    list of n dicts
    """
    out = []
    for j in rows:
        lab = labels[j]
        dj = d[j]
        out.append({"vertex": int(vertex[j]), "contact": lab["contact"], "finger": lab["finger"],
                    "constraint": lab["constraint"], "kind": lab["kind"], "slack": float(res[j]),
                    "distance": float(dj) if dj != np.inf else None, "row": int(j)})
    return out


def farkas_check(A, b, y, rtol=1e-7):
    """True if y >= 0 certifies that ``A lambda >= b`` has no solution: ``A^T y = 0`` and ``b^T y > 0``.

    Parameters
    ----------
    A : (r, ndim) array, the rows
    b : (r,) array, their right-hand sides
    y : (r,) array, the multipliers (their magnitudes are used: a back-end's duals of either sign)
    rtol : float, the rounding allowed in ``A^T y = 0`` and ``b^T y > 0``, relative to their terms

    Returns
    -------
    bool

    Examples
    --------
    ``x >= 1`` and ``-x >= 0`` together: their sum reads ``0 >= 1``.

    >>> farkas_check(np.array([[1.0], [-1.0]]), np.array([1.0, 0.0]), np.array([1.0, 1.0]))
    True
    """
    y = np.abs(y)
    if not y.any():
        return False
    scale = np.abs(A).max(initial=1.0) * y.sum()
    return bool(np.abs(A.T @ y).max(initial=0.0) <= rtol * scale
                and b @ y > rtol * np.abs(b).max(initial=1.0) * y.sum())


def verdict(binding, units, certificate_rows=None, vertex_note=""):
    """Words for an infeasible task: which constraints cannot be met together and by how much.

    Parameters
    ----------
    binding : list of dicts, the binding rows (:func:`binding_list`) at the least-violated lambda
    units : dict, the unit of each kind of row (``friction``, ``torque``)
    certificate_rows : set of int or None, the rows of an LP dual certificate (only those are named)
    vertex_note : str, words after "infeasible" (which vertex, in per-vertex mode)

    Returns
    -------
    str
    """
    rows = binding if certificate_rows is None else [e for e in binding if e["row"] in certificate_rows] or binding
    parts = [f"{describe_row(e, e['vertex'])} (short by {-e['slack']:.4g} {units[e['kind']]})" for e in rows]
    head = ("infeasible" + vertex_note + ": no internal force lambda meets these constraints together"
            + (" (an LP dual certificate: a non-negative combination of them reads 0 >= a positive number)"
               if certificate_rows is not None else "")
            + "; at the least-violated lambda they miss by: ")
    return head + "; ".join(parts)


STATUS_WORDS = {"optimal": "optimal (certified by the LP duals)", "feasible": "feasible (optimality not certified)",
                "converged": "converged", "stalled": "stalled"}
CHECKED = ("every vertex balanced, every force in its {cone} and every torque within its limit "
           "(checked outside the solver)")


def success_message(binding, value, objective, distance, status="optimal"):
    """The words of a passing answer: what is known, the objective's value and the first binding rows.

    Parameters
    ----------
    binding : list of dicts, the binding rows (:func:`binding_list`)
    value : float, the objective's value
    objective : str, "margin", "min-max-normal" or "min-sum-normal"
    distance : str, the margin's distance (for the words)
    status : str, what the solver knows ("optimal", "feasible", "converged", "stalled")

    Returns
    -------
    str
    """
    what = {"margin": f"margin {value:.6g} ({distance} distance)",
            "min-max-normal": f"largest normal force {value:.6g}",
            "min-sum-normal": f"sum of normal forces {value:.6g}"}[objective]
    tight = "; ".join(describe_row(e, e["vertex"]) for e in binding[:8])
    return (f"{STATUS_WORDS.get(status, status)}: {what}; binding: {tight}"
            + (f" (and {len(binding) - 8} more)" if len(binding) > 8 else ""))


def vertex_forces(ctx, vertices, lam):
    """Contact forces of the vertices for one lambda: ``f_k = f_p(w_k) + N lambda``.

    Parameters
    ----------
    ctx : dict, the problem (``grasp``, ``W`` (K, 6); ``F_p`` (K, m) the manipulation forces when the caller
        has them)
    vertices : (k,) int array or None, the vertices (None: every vertex)
    lam : (ndim,) array

    Returns
    -------
    (k, m) array
    """
    grasp, F_p = ctx["grasp"], ctx.get("F_p")
    if F_p is None:
        F_p = grasp.manipulation_force(ctx["W"] if vertices is None else ctx["W"][vertices])
    elif vertices is not None:
        F_p = F_p[vertices]
    return F_p + np.asarray(lam, float) @ grasp.N.T


def checked_answer(ctx, A, b, s, vertex, lam, value, iters, details, y=None, status="optimal", vertices=None,
                   exact_cone=False):
    """Binding rows, the check of the forces outside the solver, status and message of an answer lambda.

    ``status`` is what the solver knows when the answer passes the check ("optimal" with a certificate,
    "feasible", "converged", "stalled"); the check alone decides success.

    Parameters
    ----------
    ctx : dict, the problem (``grasp``, ``W`` (K, 6), ``cs``, ``objective``, ``distance``, ``pyramid``,
        ``units``; ``H`` and ``F_p`` where the caller has them)
    A, b : (r, ndim) and (r,) arrays, the rows ``A lambda >= b``
    s : (r,) array, the row scales (zeros for the objectives without a margin)
    vertex : (r,) int array, the vertex that gives each row its right-hand side
    lam : (ndim,) array, the answer
    value, iters : the solver's objective value (float) and iterations (int)
    details : dict, the solver's details (``check`` and ``margin_recomputed`` are added)
    y : (r,) array or None, the row duals (for a Farkas certificate when infeasible)
    status : str, what the solver knows when the answer passes
    vertices : (k,) int array or None, the vertices of W the answer is for (None: all)
    exact_cone : bool, check the friction sides against the exact cones (SOCP answers)

    Returns
    -------
    dict
        lam, F (k, m), value, binding, success, status, message, reason, iterations, details
    """
    F = vertex_forces(ctx, vertices, lam)
    margin_obj = ctx["objective"] == "margin" and not exact_cone
    W = ctx["W"] if vertices is None else ctx["W"][vertices]      # None: every vertex
    chk = check_forces(ctx["grasp"], W, F, ctx["cs"], exact_cone=exact_cone, units=ctx["units"], H=ctx.get("H"))
    # the rows' residuals at their worst vertex, from the checked forces (= A lambda - b up to rounding)
    if exact_cone:
        res, d = A @ lam - b, margins(A, b, s, lam)
    else:
        res = chk.row_residual
        d = res / s if s.min(initial=np.inf) > 0 else np.divide(res, s, out=np.full(len(s), np.inf), where=s > 0)
    if ctx["objective"] == "margin":
        rows = margin_binding_rows(d, value)
    else:
        rows = tight_rows(A, b, lam)
    binding = binding_list(rows, ctx["cs"].labels, vertex, res, d)
    reason = chk.reason
    if chk.ok and margin_obj:
        recomputed = details["margin_recomputed"] = float(d.min(initial=np.inf))   # from the checked forces
        size = max(abs(value), float(np.abs(lam).max(initial=0.0)))
        if np.isfinite(value) and abs(recomputed - value) > VALUE_RTOL * size:
            reason = f"the solver's margin {value:.6g} disagrees with {recomputed:.6g} recomputed from the forces"
    details["check"] = reason or "passed"
    if not reason:
        cone = "exact cone" if exact_cone else f"{ctx['pyramid']} pyramid"
        return dict(lam=lam, F=F, value=value, binding=binding, success=True, status=status,
                    message=success_message(binding, value, ctx["objective"], ctx["distance"], status),
                    reason=CHECKED.format(cone=cone), iterations=iters, details=details)
    if ctx["objective"] != "margin" or value >= 0:     # the solver claimed a feasible answer
        status, message = "failed check", f"the solver's answer fails the check outside it: {reason}"
    else:
        status, message = "infeasible", infeasible_verdict(A, b, y, rows, binding, ctx["units"], details)
    return dict(lam=lam, F=F, value=value, binding=binding, success=False, status=status, message=message,
                reason=message, iterations=iters, details=details)


def infeasible_verdict(A, b, y, rows, binding, units, details):
    """The verdict of an infeasible margin answer, naming the rows of an LP dual certificate where there is one.

    Parameters
    ----------
    A : (r, ndim) array, the rows ``A lambda >= b``
    b : (r,) array, their right-hand sides
    y : (r,) array or None, the row duals
    rows : (n,) int array, the binding rows at the least-violated lambda
    binding : list of n dicts, those rows (:func:`binding_list`)
    units : dict, the unit of each kind of row
    details : dict, the answer's details (``certificate_rows`` is added when there is a certificate)

    Returns
    -------
    str
    """
    cert = None
    if y is not None and farkas_check(A[rows], b[rows], y[rows]):
        cert = {int(j) for j in rows[np.abs(y[rows]) > 1e-9 * np.abs(y).max()]}
        details["certificate_rows"] = sorted(cert)
    return verdict(binding, units, cert)
