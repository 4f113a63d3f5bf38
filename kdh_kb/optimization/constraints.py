"""The constraint system of sections 6.1-6.2 for any hand, any contact models, any ndim.

Per contact i the friction rows ``F_i f_i >= c_i`` (models.contact.friction_constraints) and, where the
contact is made by a finger of a hand, the joint-torque rows ``D_i f_i >= tau_min`` and
``-D_i f_i >= -tau_max``:

.. math::  H_i = (F_i;\\ D_i;\\ -D_i),\\quad g_i = (c_i;\\ \\tau_{min};\\ -\\tau_{max}),\\quad
           H = diag(H_1, ..., H_{fno}),\\ g = (g_1, ..., g_{fno})

With ``f = f_p + N lambda`` and ``f_p = -G* w_ext`` this becomes ``H N lambda >= g - H f_p`` (6.2).
Rows whose bound is infinite (no ``f_max``, no torque limit) constrain nothing and are left out; so
are the torque rows of bare contacts (no hand).  Every row carries a label: contact name, finger and
the constraint's name ("friction +x", "joint 2 tau_max", ...).

Over a task force polytope with K vertices every vertex has the same matrix ``A = H N`` and its own
right-hand side ``B[k] = g - H f_p(w_k)``; one lambda satisfies all of them iff
``A lambda >= max_k B[k]`` (row-wise maximum), so the robust problem has as many rows as one vertex.

Distances (6.3).  ``d_j(lambda) = (A_j lambda - b_j) / s_j`` with the row scale ``s_j``:

- ``literal``: ``s_j = 1``, the paper's raw row residual (mixes mN rows and mN*mm torque rows);
- ``geometric``: ``s_j = ||A_j||``, the Euclidean distance in lambda-space to the row's hyperplane, so
  ``max_lambda min_j d_j`` is the radius of the largest ball inside the allowed region (the paper's
  picture).  Default: every row is measured in the same unit (lambda's, mN) whatever it constrains;
- ``force``: ``s_j = ||H_j||``, the distance in the contact's own force space (mN) to the row's
  hyperplane (what the exact-cone SOCP can also measure exactly).

A row with ``A_j = 0`` cannot be changed by lambda.  Geometric: with ``b_j <= 0`` it always holds and gets
scale 0 (it never limits the margin); with ``b_j > 0`` it can never hold and gets scale 1, so its
(negative) residual is the margin and the verdict names it.  Force and literal: its fixed distance
``-b_j / s_j`` counts like any other row's (for ndim = 0, a determinate grasp, that is every row).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kdh_kb.errors import KdhError
from kdh_kb.models.contact import FRICTION_ROW_NAMES, friction_constraints, normal_columns

DISTANCES = ("geometric", "literal", "force")
ZERO_ROW_RTOL = 1e-12   # a row of A this small (relative to the largest) is treated as zero


@dataclass
class ConstraintSystem:
    """``H f >= g`` for one grasp (all contacts stacked).

    Attributes
    ----------
    H : (r, m) array
    g : (r,) array
    labels : list of r dicts with ``contact`` (name), ``contact_index``, ``finger``, ``constraint``, ``kind``
        (``friction`` or ``torque``)
    contact_of_row : (r,) int array
    friction_rows : (r_f,) int array, indices of the friction rows (they come first, per contact)
    torque_joint : (r,) int array, the joint (row of D) of a torque row, -1 for friction rows
    torque_sign : (r,) array, +1 for tau_min rows, -1 for tau_max rows, 0 for friction rows
    """

    H: np.ndarray
    g: np.ndarray
    labels: list
    contact_of_row: np.ndarray
    friction_rows: np.ndarray
    torque_joint: np.ndarray
    torque_sign: np.ndarray

    @property
    def rows(self):
        """The number of rows r."""
        return len(self.g)


def friction_block(grasp, pyramid="inscribed"):
    """The friction rows of all contacts, stacked: ``F f >= c`` in the contact frames; rows with c = -inf dropped.

    Per contact, the rows of ``models.contact.friction_constraints`` in its order (push, pyramid sides,
    SF torsion, force limit) placed in the contact's columns; a row whose bound is not finite (no
    ``f_max``) is left out.

    Parameters
    ----------
    grasp : models.grasp.Grasp
    pyramid : str
        "inscribed" (mu' = mu / sqrt(2)) or "circumscribed" (mu' = mu) friction pyramid.

    Returns
    -------
    F : (r_f, m) array
    c : (r_f,) array
    labels : list of dict
        r_f labels (``contact``, ``contact_index``, ``finger``, ``constraint``, ``kind`` = "friction").
    owner : (r_f,) int array
        The contact index of each row.
    """
    F_rows, c_rows, labels, owner = [], [], [], []
    for i, (c, sl) in enumerate(zip(grasp.contacts, grasp.slices)):
        F_i, c_i = friction_constraints(c.model, c.mu_t, c.mu_n, c.f_max, pyramid)
        for j, name in enumerate(FRICTION_ROW_NAMES[c.model]):
            if not np.isfinite(c_i[j]):
                continue
            row = np.zeros(grasp.m)
            row[sl] = F_i[j]
            F_rows.append(row)
            c_rows.append(c_i[j])
            labels.append({"contact": c.name, "contact_index": i, "finger": c.finger,
                           "constraint": name, "kind": "friction"})
            owner.append(i)
    F = np.array(F_rows).reshape(-1, grasp.m)
    return F, np.array(c_rows, float), labels, np.array(owner, int)


def torque_rows(grasp):
    """Joint-torque rows of the hand: list of (joint row of D, sign, bound, label).

    Per joint j of a contact's finger, ``D_j f >= tau_min_j`` (sign +1, bound tau_min_j) and
    ``-D_j f >= -tau_max_j`` (sign -1, bound -tau_max_j), each only where its limit is finite.

    Parameters
    ----------
    grasp : models.grasp.Grasp
        Its ``D`` (n_joints, m) maps contact forces to joint torques (moment units).

    Returns
    -------
    list of tuple
        ``(j, sign, bound, label)``; empty for a grasp without a hand or without joints.
    """
    out = []
    if grasp.hand is None or grasp.D.shape[0] == 0:
        return out
    for i, (c, js) in enumerate(zip(grasp.contacts, grasp.joint_slices)):
        for jj, j in enumerate(range(js.start, js.stop)):
            for sign, bound, name in ((1.0, grasp.tau_min[j], "tau_min"), (-1.0, -grasp.tau_max[j], "tau_max")):
                if np.isfinite(bound):
                    out.append((j, sign, bound, {"contact": c.name, "contact_index": i, "finger": c.finger,
                                                 "constraint": f"joint {jj + 1} {name}", "kind": "torque"}))
    return out


def constraint_system(grasp, pyramid="inscribed", torque_limits=True):
    """H and g of section 6.2 for a grasp (torque rows only where the grasp has a hand).

    Parameters
    ----------
    grasp : models.grasp.Grasp
    pyramid : str
        "inscribed" or "circumscribed" friction pyramid (``friction_block``).
    torque_limits : bool
        Include the joint-torque rows (after the friction rows).

    Returns
    -------
    ConstraintSystem
        ``H`` (r, m) and ``g`` (r,): friction rows (force units) first, then torque rows (moment units).
    """
    F, c, labels, owner = friction_block(grasp, pyramid)
    t_rows = torque_rows(grasp) if torque_limits else []
    H = np.vstack([F] + [sign * grasp.D[j][None, :] for j, sign, _, _ in t_rows]) if t_rows else F
    g = np.concatenate([c, [b for _, _, b, _ in t_rows]])
    labels = labels + [lab for _, _, _, lab in t_rows]
    contact_of_row = np.concatenate([owner, [lab["contact_index"] for *_, lab in t_rows]]).astype(int)
    torque_joint = np.concatenate([np.full(len(c), -1), [j for j, *_ in t_rows]]).astype(int)
    torque_sign = np.concatenate([np.zeros(len(c)), [s for _, s, *_ in t_rows]])
    return ConstraintSystem(H=H.reshape(-1, grasp.m), g=g, labels=labels, contact_of_row=contact_of_row,
                            friction_rows=np.arange(len(c)), torque_joint=torque_joint, torque_sign=torque_sign)


def lambda_system(grasp, W, cs):
    """``A lambda >= B[k]`` for every vertex k: A = H N (r, ndim), B = g - H f_p(w_k) (K, r).

    Parameters
    ----------
    grasp : Grasp
    W : (K, 6) array
        External wrenches (force, moment), object frame; a single (6,) wrench counts as K = 1.
    cs : ConstraintSystem
        The rows ``H f >= g`` of the grasp.

    Returns
    -------
    A : (r, ndim) array
        ``H N``, the same for every vertex.
    B : (K, r) array
        ``g - H f_p(w_k)`` per vertex, with ``f_p = -G* w_k`` the manipulation force.
    """
    W = np.atleast_2d(np.asarray(W, float))
    F_p = grasp.manipulation_force(W)
    A = cs.H @ grasp.N
    B = cs.g[None, :] - F_p @ cs.H.T
    return A, B


def robust_rhs(B):
    """Row-wise maximum over the vertices and the vertex that attains it.

    Parameters
    ----------
    B : (K, r) array
        Per-vertex right-hand sides (``lambda_system``).

    Returns
    -------
    b : (r,) array
        ``max_k B[k, j]``: one lambda meets every vertex iff ``A lambda >= b``.
    vertex : (r,) int array
        The first vertex k attaining each maximum.
    """
    vertex = np.argmax(B, axis=0)
    return B[vertex, np.arange(B.shape[1])], vertex


def row_scales(A, b, distance="geometric", H=None):
    """Row scales s_j of the chosen distance (see the module docstring), shape (r,).

    Parameters
    ----------
    A : (r, ndim) array
        ``H N``.
    b : (r,) array
        Right-hand sides of ``A lambda >= b`` (decide the scale of a zero row of A).
    distance : str
        "geometric" (``||A_j||``), "literal" (1) or "force" (``||H_j||``).
    H : (r, m) array or None
        The rows in force space; required for "force".

    Returns
    -------
    (r,) array
        For "geometric" a zero row of A gets 1 when ``b_j > 0`` (it can never hold) and 0 otherwise (it
        never limits); for "force" a zero row of H gets the same.

    Raises
    ------
    ValueError
        ``distance`` is not one of ``DISTANCES``.
    """
    return signed_row_scales(A, b, distance, H)[0]


def signed_row_scales(A, b, distance="geometric", H=None):
    """:func:`row_scales` and whether every scale is known positive (no zero row, no NaN), from its own test.

    Parameters
    ----------
    A : (r, ndim) array, ``H N``
    b : (r,) array, the right-hand sides of ``A lambda >= b``
    distance : str, "geometric", "literal" or "force"
    H : (r, m) array or None, the rows in force space; required for "force"

    Returns
    -------
    (s (r,) array, positive: bool)
        ``positive`` is True only when every ``s_j > 0`` (the common case: no row is zero); False does not
        say that some scale is not positive

    Raises
    ------
    ValueError
        ``distance`` is not one of ``DISTANCES``.
    """
    if distance not in DISTANCES:
        raise ValueError(f"distance must be one of {DISTANCES}, got {distance!r}")
    if distance == "literal":
        return np.ones(len(b)), True
    X = A if distance == "geometric" else H
    norms = np.sqrt(np.einsum("ij,ij->i", X, X))
    if norms.min(initial=1.0) > ZERO_ROW_RTOL * norms.max(initial=1.0):
        return norms, True                              # no zero row: the common case
    # a row with A_j = 0 has no lambda-space distance (geometric: dropped when it holds); its force-space
    # distance (-b_j / ||H_j||) is fixed and counts like any other (ndim = 0: every row is such a row)
    zero = norms <= ZERO_ROW_RTOL * max(norms.max(initial=0.0), 1.0)
    return np.where(zero, np.where(b > 0, 1.0, 0.0), norms), False


def margins(A, b, s, lam):
    """Row distances d_j(lambda) = (A_j lambda - b_j) / s_j; rows of scale 0 give +inf.

    Parameters
    ----------
    A : (r, ndim) array
        The constraint rows in lambda; row j holds where A_j lambda >= b_j.
    b : (r,) array
    s : (r,) array
        Row scales (``row_scales``).
    lam : (..., ndim) array
        One internal force or a stack of them.

    Returns
    -------
    (..., r) array
        The distance of each row (units of the distance: lambda's, force or raw row units).
    """
    res = np.asarray(lam, float) @ A.T - b
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(s > 0, res / np.where(s > 0, s, 1.0), np.inf)


def margin(A, b, s, lam):
    """d(lambda) = min_j d_j(lambda) (6.3).

    Parameters
    ----------
    A : (r, ndim) array
    b : (r,) array
        With A, the system of :func:`margins`.
    s : (r,) array
        Row scales (``row_scales``); rows of scale 0 never limit d.
    lam : (..., ndim) array
        Internal forces, each measured alone.

    Returns
    -------
    float or (...,) array
        The smallest row distance (+inf when every row has scale 0).
    """
    return np.min(margins(A, b, s, lam), axis=-1)


def margin_function(A, b, s):
    """A fast d(lambda) for direct search: the rows pre-divided by their scales, rows of scale 0 dropped.

    Parameters
    ----------
    A : (r, ndim) array
    b : (r,) array
    s : (r,) array
        Row scales (``row_scales``).

    Returns
    -------
    callable
        ``d(lam)`` for one lam (ndim,) array, a float equal to ``margin(A, b, s, lam)`` up to rounding
        (+inf when every row has scale 0).

    >>> d = margin_function(np.eye(2), np.zeros(2), np.ones(2))
    >>> float(d(np.array([3.0, 1.0])))
    1.0
    """
    keep = s > 0
    A_s = np.ascontiguousarray(A[keep] / s[keep, None])
    b_s = b[keep] / s[keep]
    if not keep.any():
        return lambda lam: np.inf
    return lambda lam: float((A_s @ lam - b_s).min())


def normal_force_rows(grasp, F_p, objective):
    """Normal-force rows ``Nz lambda + t >= rhs`` (robust over the rows of F_p (K, m)).

    ``-f_z,i <= t`` for every contact i (``min-max-normal``), or ``-sum_i f_z,i <= t``
    (``min-sum-normal``), at every vertex: t bounds the normal forces from above.

    Parameters
    ----------
    grasp : models.grasp.Grasp
    F_p : (K, m) array
        Manipulation forces, one row per vertex.
    objective : str
        "min-sum-normal" gives one summed row; anything else one row per contact.

    Returns
    -------
    Nz : (q, ndim) array
        The rows of N of the contacts' normal components (q = number of contacts), or their sum (q = 1).
    rhs : (q,) array
        ``max_k -f_pz`` per row (force units).
    """
    z = normal_columns(grasp.contacts, grasp.slices)
    Nz = grasp.N[z]                    # f_z,i = f_pz,i + Nz_i lambda
    rhs = -F_p[:, z]                   # -f_z,i <= t  <=>  Nz_i lambda + t >= -f_pz,i
    if objective == "min-sum-normal":
        return Nz.sum(axis=0, keepdims=True), rhs.sum(axis=1, keepdims=True).max(axis=0)
    return Nz, rhs.max(axis=0)


EQUILIBRIUM_RTOL = 1e-9   # |G f + w_ext| above this (times the largest wrench entry) is not balanced


def refuse_bad_wrenches(W):
    """Refuse wrenches that are not finite 6-vectors, naming the first bad vertex (``optimize()`` tests them
    up front; the stream only when a step fails: its check fails on every NaN).

    Parameters
    ----------
    W : (K, n) float array, the step's wrenches

    Raises
    ------
    KdhError
        W is not (K, 6), or a wrench holds NaN or infinity
    """
    if W.shape[1:] != (6,):
        raise KdhError(f"external wrenches must be finite 6-vectors, got shape {W.shape}")
    bad = np.flatnonzero(~np.isfinite(W).all(axis=1))
    if len(bad):
        raise KdhError(f"external wrenches must be finite 6-vectors: vertex {bad[0]} is {W[bad[0]].tolist()}")


def unbalanced_wrenches(grasp, W, rtol=EQUILIBRIUM_RTOL):
    """Vertices whose external wrench no contact force balances: w_k outside range(G) (rank G < 6).

    ``G (f_p + N lambda) + w = G f_p + w`` for every lambda (G N = 0), so f_p = -G* w decides it.

    Parameters
    ----------
    grasp : models.grasp.Grasp
    W : (K, 6) array
        External wrenches (force, moment), object frame; a (6,) wrench counts as K = 1.
    rtol : float
        ``|G f_p + w|`` above ``rtol max(1, max|W|)`` (any component) is not balanced.

    Returns
    -------
    vertices : (n,) int array
        The unbalanced vertices (empty when rank G = 6: every wrench is balanced).
    message : str or None
        The verdict in words (the first such vertex and its residual components), None when all balance.
    """
    W = np.atleast_2d(np.asarray(W, float))
    if grasp.rank == 6:   # range(G) is all of R^6: G G* = I balances every wrench (skipped on the hot path)
        return np.zeros(0, int), None
    R = grasp.equilibrium_residual(grasp.manipulation_force(W), W)
    tol = rtol * max(1.0, float(np.abs(W).max(initial=0.0)))
    bad = np.flatnonzero(np.abs(R).max(axis=1) > tol)
    if not bad.size:
        return bad, None
    k = int(bad[0])
    miss = ", ".join(f"{n}={v:.4g}" for n, v in zip(("fx", "fy", "fz", "mx", "my", "mz"), R[k]) if abs(v) > tol)
    return bad, (f"infeasible: the contacts cannot balance the external wrench at {len(bad)} of {len(W)} vertices "
                 f"(rank G = {grasp.rank} < 6); vertex {k}: G f + w_ext = ({miss}) for every internal force")


def describe_row(label, vertex=None):
    """'vertex 3, contact c1 (finger 1): friction +x' for messages.

    Parameters
    ----------
    label : dict
        A row label of ``ConstraintSystem.labels`` (``contact``, ``finger``, ``constraint``).
    vertex : int or None
        The vertex to name first (None: no vertex).

    Returns
    -------
    str
    """
    who = f"contact {label['contact']}" + (f" (finger {label['finger']})" if label["finger"] is not None else "")
    return (f"vertex {vertex}, " if vertex is not None else "") + f"{who}: {label['constraint']}"
