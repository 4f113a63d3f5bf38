"""Every answer checked outside its solver: the check, not the solver's status, decides ``success``.

For contact forces F (K, m), one row per vertex of the task force area, the check recomputes from the
forces themselves (not from the solver's rows in lambda, nor from its status):

- equilibrium ``G f_k + w_k = 0`` per vertex;
- each contact force in its friction pyramid (the rows ``H f >= g`` of optimization.constraints with the
  pyramid the answer was computed for; LP and Hooke-Jeeves) or with its sides in the exact circular cone
  (``cone_margins``; SOCP answers): push, sides, torsion, force limit;
- each joint torque ``tau = D f_k`` within ``[tau_min, tau_max]`` (the torque rows, where they apply).

Each test is made in the scale of what it tests, never in the scale of an unrelated bound: a row
``h . f >= g`` holds when ``h . f - g >= -FEAS_RTOL * (|g| + sum|h| max|f|)``, the rounding error of that
row's own terms (a torque row in moment units against its own limit, a friction row in force units).
So a margin of -5 mN fails whatever the torque limits are (a tolerance built from ``max|b|`` over all
rows would grow with a torque limit of 1e13 mN*mm to 1e4 mN).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kdh_kb.models.contact import cone_margins

FEAS_RTOL = 1e-9        # a row may miss by this much of the size of its own terms (rounding, solver tolerance)
CERT_RTOL = 1e-7        # dual residual and duality gap of an optimality certificate, relative to their terms
EQ_RTOL = 1e-9          # |G f + w| relative to |G| |f| + |w|, per wrench component


@dataclass
class AnswerCheck:
    """The outcome of ``check_forces``.

    ok : every vertex balanced and every force and torque within its constraints (to its own tolerance)
    reason : "" when ok, else the first failure in words (vertex, contact, constraint, amount, unit)
    equilibrium : largest |G f + w| over the vertices and components (force and moment units)
    margin : the margin ``min_{k,j} (H_j f_k - g_j) / s_j`` recomputed from the forces (when row scales were
        given; rows of scale 0 left out), else None
    row_residual : (r,) ``min_k (H_j f_k - g_j)``, each row at its worst vertex (the rows checked)
    worst : the most violated constraint (vertex, contact, constraint, miss, relative miss)
    failures : number of (vertex, constraint) pairs that fail
    """

    ok: bool
    reason: str
    equilibrium: float
    margin: float | None = None
    worst: dict | None = None
    failures: int = 0
    row_residual: np.ndarray | None = None


def relative_misses(R, tol):
    """How many times its tolerance each residual of ``R >= -tol`` misses by (0 where it holds).

    Parameters
    ----------
    R : array (..., n)
        Residuals, each meant to be ``>= -tol`` (a row's ``h . f - g``, or ``-|G f + w|``).
    tol : array (..., n)
        The tolerance of each residual, in its own unit (broadcast against ``R``).

    Returns
    -------
    array (..., n)
        ``-R / tol`` where ``R < -tol``, else 0; ``inf`` where a residual misses with a tolerance of 0.

    Examples
    --------
    >>> relative_misses(np.array([1.0, -0.5, -3.0]), np.array([1.0, 1.0, 1.0])).tolist()
    [0.0, 0.0, 3.0]
    """
    miss = np.where(R >= -tol, 0.0, -R)
    return np.divide(miss, tol, out=np.where(miss > 0, np.inf, 0.0), where=tol > 0)


def cone_side_misses(grasp, F):
    """(vertex, contact, constraint, miss, relative miss) for every force outside its exact circular cone.

    The miss is ``models.contact.cone_margins``' ``side`` (force units, the Euclidean distance to the
    cone's side, negative outside); its tolerance is ``FEAS_RTOL`` times the size of the side's own terms,
    ``(mu |f_z| + |f_t|) / sqrt(1 + mu^2)``.  Point contacts (P) have no side and are skipped.

    Parameters
    ----------
    grasp : models.grasp.Grasp
    F : (K, m) array
        Contact forces, one row per vertex, each contact's components in its contact frame.

    Returns
    -------
    list of tuple
        ``(vertex k, contact name, "friction cone", side margin, relative miss)`` per miss, in contact order.
    """
    out = []
    for c, sl in zip(grasp.contacts, grasp.slices):
        if c.model == "P":
            continue
        f = F[:, sl]
        side = cone_margins(c.model, f, c.mu_t, c.mu_n, c.f_max)["side"]
        size = (c.mu_t * np.abs(f[:, 2]) + np.linalg.norm(f[:, :2], axis=1)) / np.sqrt(1 + c.mu_t ** 2)
        rel = relative_misses(side, FEAS_RTOL * size)
        out += [(int(k), c.name, "friction cone", float(side[k]), float(rel[k])) for k in np.flatnonzero(rel > 0)]
    return out


def check_forces(grasp, W, F, cs, *, exact_cone=False, units=None, s=None, H=None):
    """Check contact forces F (K, m) against the external wrenches W (K, 6) outside any solver.

    Parameters
    ----------
    grasp : models.grasp.Grasp
        Its grasp matrix ``G`` (6, m) gives the equilibrium ``G f_k + w_k`` in the object frame.
    W : (K, 6) array
        External wrenches (force, moment), object frame, one row per vertex (2-D).
    F : (K, m) array
        Contact forces, one row per vertex, each contact's components in its contact frame (2-D).
    cs : optimization.constraints.ConstraintSystem
        The rows ``H f >= g`` of the answer (its pyramid and its torque rows), checked at every vertex.
    exact_cone : bool
        The friction sides are the exact circular cones (SOCP answers): cs's "friction ..." rows are
        left out and ``cone_side_misses`` checks the sides instead.
    units : dict or None
        The task's units, keys ``force`` and ``moment`` (or ``friction`` and ``torque``), for the words.
    s : (r,) array or None
        Row scales of the margin to recompute from the forces (None: not recomputed).  Only with
        ``exact_cone=False``: with exact cones the friction side rows are dropped and an (r,) ``s`` no
        longer matches the rows left (numpy raises ``ValueError``).
    H : (r, m) array or None
        The rows to use instead of ``cs.H`` (same labels and bounds; a grasp that moved changes D).

    Returns
    -------
    AnswerCheck
        ``ok`` only when every vertex balances (``EQ_RTOL``) and every row (with ``exact_cone``, every cone
        side) holds (``FEAS_RTOL``), each to its own scale; ``row_residual`` (r,) (fewer rows with
        ``exact_cone``) in any case.
    """
    H, g = (cs.H if H is None else H), cs.g
    if exact_cone:
        keep = np.array([not lab["constraint"].startswith("friction ") for lab in cs.labels], bool)
        H, g = H[keep], g[keep]
    E = F @ grasp.G.T
    E += W
    HF = H @ F.T                                    # (r, K): rows first, so the reductions run along memory
    R_min = HF.min(axis=1) - g                      # (r,): every row at its worst vertex
    margin = None if s is None else float(np.min(R_min / np.where(s > 0, s, 1.0), where=s > 0, initial=np.inf))
    equilibrium = float(np.abs(E).max())
    size_f = np.abs(F).max(axis=1)[:, None]         # (K, 1): the rounding scale of each vertex's sums
    sides = cone_side_misses(grasp, F) if exact_cone else []
    if not sides and R_min.min() >= 0 and np.isfinite(R_min).all() and equilibrium <= EQ_RTOL * size_f.min():
        # the common case, without the per-entry sizes
        return AnswerCheck(True, "", equilibrium, margin, row_residual=R_min)
    eq_tol = EQ_RTOL * (size_f * np.abs(grasp.G).sum(axis=1) + np.abs(W))
    R = HF.T - g
    row_tol = FEAS_RTOL * (size_f * np.abs(H).sum(axis=1) + np.abs(g))
    # a row whose coefficients or bound hold an infinity has an infinite tolerance: it proves nothing
    if not sides and (np.abs(E) <= eq_tol).all() and (R >= -row_tol).all() and np.isfinite(R).all():
        return AnswerCheck(True, "", equilibrium, margin, row_residual=R_min)
    out = failed_check(grasp, cs, E, eq_tol, R, row_tol, sides, exact_cone, units, equilibrium, margin)
    out.row_residual = R_min
    return out


def stacked_check(P, s, value, value_tol, s_positive=False):
    """The common case of :func:`check_forces` from one product of the forces with the stacked rows.

    ``P = [F, W, 1] [G I 0; H 0 -g; u 0 0; ...]^T`` holds ``G f_k + w_k``, ``H f_k - g`` and ``u . f_k``
    of every vertex k (columns after those are not read), with u any vector of ``|u|_1 <= 1`` (the stream
    takes the mean pushing direction, ``-f_z`` averaged over the contacts), so that
    ``u . f_k <= max |f_k|`` (Hoelder).  The forces pass when every row holds at its worst vertex (its
    distance ``(min_k H_j f_k - g_j) / s_j`` is at least 0), the margin ``min_j`` of those distances is the
    solver's ``value`` to ``value_tol``, and every equilibrium residual ``|G f_k + w_k|`` is within
    ``EQ_RTOL`` of ``min_k u . f_k``: a lower bound of the per-vertex scale ``max |f_k|`` that
    ``check_forces`` tests against, so what passes here passes there.  Anything else is for
    ``check_forces`` to decide and word.  The stream's compiled kernel makes the same test on the forces
    themselves (:func:`~kdh_kb.optimization.stream_numba.forces_pass`).

    Parameters
    ----------
    P : (K, 6 + r + 1 + n) array, ``[f_k, w_k, 1]`` of the K vertices times the stacked rows
    s : (r,) array, the rows' scales (all positive: a row of scale 0 is for ``check_forces``)
    value : float, the solver's margin
    value_tol : float, how far the margin recomputed from the forces may be from ``value``
    s_positive : bool, every ``s_j > 0`` is known (``constraints.signed_row_scales``' own test): not tested again

    Returns
    -------
    (res (r,) array, d (r,) array) or None
        ``res_j = min_k (H_j f_k) - g_j``, each row at its worst vertex, and its distance
        ``d_j = res_j / s_j`` when the forces pass; None when they do not pass this test

    Examples
    --------
    One contact force f = (0, 0, -2) (a push) against w = (0, 0, 2, 0, 0, 0), the row ``-f_z >= 1``:

    >>> G = np.vstack([np.eye(3), np.zeros((3, 3))])              # a point contact at the origin
    >>> S = np.zeros((8, 10))
    >>> S[:6, :3], S[:6, 3:9], S[6:8, 2], S[6, 9] = G, np.eye(6), -1.0, -1.0
    >>> X = np.array([[0.0, 0, -2, 0, 0, 2, 0, 0, 0, 1]])        # [f, w, 1]
    >>> res, d = stacked_check(X @ S.T, np.array([1.0]), 1.0, 1e-9)
    >>> d
    array([1.])
    >>> X[0, 5] = 1.0                                             # w = (0, 0, 1, 0, 0, 0): unbalanced
    >>> stacked_check(X @ S.T, np.array([1.0]), 1.0, 1e-9) is None
    True
    """
    r = len(s)
    if not (s_positive or np.minimum.reduce(s, initial=1.0) > 0.0):
        return None
    worst = np.minimum.reduce(P[:, 6:7 + r], 0, initial=np.inf)    # each row and u at its worst vertex
    res = worst[:r]
    d = res / s
    margin = np.minimum.reduce(d, initial=np.inf)
    if not (margin >= 0.0 and abs(margin - value) <= value_tol):
        return None
    if not np.maximum.reduce(np.abs(P[:, :6]), None) <= EQ_RTOL * worst[r]:          # K >= 1
        return None
    return res, d


def not_finite_row(R, labels, equilibrium, margin):
    """The failed check of forces whose row residuals are not all finite numbers (a row or bound is not),
    in words naming the first such row.

    Parameters
    ----------
    R : (K, r) array, the row residuals ``H_j f_k - g_j``, at least one not finite
    labels : list of r dicts, the rows' labels (``contact``, ``constraint``)
    equilibrium : float, as :class:`AnswerCheck`'s
    margin : float or None, as :class:`AnswerCheck`'s

    Returns
    -------
    AnswerCheck
        not ok; ``failures`` the (vertex, row) pairs that are not finite
    """
    bad = np.argwhere(~np.isfinite(R))
    k, j = bad[0]
    return AnswerCheck(False, f"vertex {k}, contact {labels[j]['contact']}: {labels[j]['constraint']} is "
                              f"{R[k, j]} (its row or bound is not finite: the grasp's matrices hold NaN or "
                              f"infinity)", equilibrium, margin, failures=len(bad))


def failed_check(grasp, cs, E, eq_tol, R, row_tol, sides, exact_cone, units, equilibrium, margin):
    """The words of a failed check: the unbalanced vertex, or the worst broken constraint.

    An unbalanced vertex is reported first (the largest ``|G f + w|`` relative to its tolerance); else
    the constraint that misses by the most times its own tolerance, rows and cone sides together.

    Parameters
    ----------
    grasp : models.grasp.Grasp
    cs : optimization.constraints.ConstraintSystem
        The rows checked; their labels name the contact and constraint.
    E : (K, 6) array
        ``G f_k + w_k`` per vertex (force, moment units).
    eq_tol : (K, 6) array
        The tolerance of each entry of ``E``.
    R : (K, r') array
        Row residuals ``H_j f_k - g_j`` (r' rows: cs's rows, less the friction sides with ``exact_cone``).
    row_tol : (K, r') array
        The tolerance of each entry of ``R``.
    sides : list of tuple
        The cone side misses of ``cone_side_misses`` (empty unless ``exact_cone``).
    exact_cone : bool
        cs's "friction ..." rows were left out of ``R``.
    units : dict or None
        The task's units (``force``/``moment`` or ``friction``/``torque``) for the words.
    equilibrium : float
        Largest ``|G f + w|``, carried into the answer.
    margin : float or None
        The margin recomputed from the forces, carried into the answer.

    Returns
    -------
    AnswerCheck
        ``ok`` False, ``reason`` in words (vertex, contact, constraint, amount, unit), ``failures`` the
        number of failing (vertex, component or constraint) pairs, ``worst`` set for a broken constraint.
    """
    u = dict(units or {})
    u.setdefault("force", u.get("friction", "force units"))      # optimize's message units name them so
    u.setdefault("moment", u.get("torque", "moment units"))
    eq_rel = relative_misses(-np.abs(E), eq_tol)
    if (eq_rel > 0).any():
        k, j = np.unravel_index(int(np.argmax(eq_rel)), eq_rel.shape)
        comp = ("fx", "fy", "fz", "mx", "my", "mz")[j]
        unit = u["force"] if j < 3 else u["moment"]
        return AnswerCheck(False, f"the contact forces do not balance vertex {k}: (G f + w_ext).{comp} = "
                                  f"{E[k, j]:.4g} {unit}", equilibrium, margin, failures=int((eq_rel > 0).sum()))
    rows = [j for j, lab in enumerate(cs.labels) if not (exact_cone and lab["constraint"].startswith("friction "))]
    if np.isfinite(E).all() and not np.isfinite(R).all():        # finite forces, a row that is not
        return not_finite_row(R, [cs.labels[j] for j in rows], equilibrium, margin)
    rel = relative_misses(R, row_tol)
    misses = [(int(k), cs.labels[rows[j]]["contact"], cs.labels[rows[j]]["constraint"], float(R[k, j]),
               float(rel[k, j])) for k, j in np.argwhere(rel > 0)] + sides
    if not misses:                      # nothing measurably broken, yet not passed: NaN forces compare false
        return AnswerCheck(False, "the contact forces are not all finite numbers: no constraint can be checked",
                           equilibrium, margin)
    k, name, what, miss, r = max(misses, key=lambda e: e[4])
    unit = u["moment"] if what.startswith("joint") else u["force"]
    worst = {"vertex": k, "contact": name, "constraint": what, "miss": miss, "relative": r}
    return AnswerCheck(False, f"{len(misses)} constraint(s) broken; the worst: vertex {k}, contact {name}: "
                              f"{what} misses by {-miss:.4g} {unit}", equilibrium, margin, worst, len(misses))


def lp_certificate(M, lo, c, x, y):
    """Is x a proven optimum of the LP ``min c^T x s.t. M x >= lo``?  From the back-end's row duals y.

    Weak duality: any y >= 0 with ``M^T y = c`` bounds every feasible objective from below by ``lo^T y``.
    Certified when the duals have the right sign, their residual ``|M^T y - c|`` is rounding noise
    (relative to ``|M|^T y + |c|``, and to no less than 1e-8 of the size of the rows y combines: a
    column whose coefficients in those rows are all rounding noise, e.g. of a null basis, has a residual
    of the same noise) and the duality gap ``c^T x - lo^T y`` is within the rows' own
    rounding (``y . (|M| |x| + |lo|)``).  Both signs of y are tried (back-ends differ in their sign
    convention); the one with the smaller dual residual is reported when neither certifies.

    Parameters
    ----------
    M : (p, n) array
        The LP's constraint rows.
    lo : (p,) array
        Their lower bounds.
    c : (n,) array
        The objective (minimised).
    x : (n,) array
        The candidate optimum.
    y : (p,) array or None
        The back-end's row duals (None or empty: not certified).

    Returns
    -------
    certified : bool
    gap : float
        The duality gap ``c^T x - lo^T y`` (inf when nothing could be tried).
    dual_residual : float
        ``max |M^T y - c| / (|M|^T y + |c|)`` (inf when nothing could be tried).
    """
    if y is None or not len(y) or not np.all(np.isfinite(x)):
        return False, np.inf, np.inf
    M, lo, c, x, y = (np.asarray(v, float) for v in (M, lo, c, x, y))
    best = (False, np.inf, np.inf)
    for yy in (y, -y):                    # the back-end's sign convention
        if yy.min(initial=0.0) < -1e-9 * np.abs(yy).max(initial=0.0):
            continue
        yy = np.clip(yy, 0.0, None)
        rows = np.abs(M).max(axis=1) @ yy + np.abs(c).max(initial=0.0)     # the size of the rows y combines
        scale = np.maximum(np.abs(M).T @ yy + np.abs(c), 1e-8 * rows)      # a column of rounding noise only
        dual_res = float((np.abs(M.T @ yy - c) / np.maximum(scale, 1e-300)).max(initial=0.0))
        gap = float(c @ x - lo @ yy)
        size = float(yy @ (np.abs(M) @ np.abs(x) + np.abs(lo)))
        ok = dual_res <= CERT_RTOL and abs(gap) <= CERT_RTOL * max(size, 1e-300)
        if ok or dual_res < best[2]:
            best = (bool(ok), gap, dual_res)
        if ok:
            break
    return best
