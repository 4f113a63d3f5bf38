"""Every contact combination in every mode: the quasi-static balance of a step that neither the all-sliding
solve nor the stick test on the touching contacts finds.

A peg held by a spring (stiffness K, commanded pose q_cmd) meets the hole at up to three of its contact
candidates.  Each closed contact i pushes with ``f_i = N_i n_i + T_i t_i`` (``t_i`` the normal turned by
+90 deg) and is in one of three modes:

- ``stick``: its point does not move along the wall, ``t_i . J_i (q - q_prev) = 0``, and ``|T_i| <= mu N_i``;
- ``slide+`` / ``slide-``: ``T_i = +mu N_i`` / ``-mu N_i`` and the point moves against that friction
  (``sigma T_i * (t_i . J_i (q - q_prev)) <= 0``).

With the gaps of the closed contacts held at zero (linearised about the current pose) and the spring's
balance ``K (q_cmd - q) + sum J_i^T f_i = 0`` that is a square linear system in (q, N, T_stick); a
solution is a balance when every N_i >= 0, every mode's inequality holds and every other gap stays open.
Candidates that are not touching yet are tried as well (the commanded motion can close them within the
step).  Each consistent combination is refined by re-linearising (Newton), and the one that moves the
peg least is taken, as the sliding solve does.
"""
from __future__ import annotations

import itertools

import numpy as np

from kdh_kb.errors import KdhError
from kdh_kb.peg.contacts import contact_candidates, generalized_force, point_jacobian
from kdh_kb.peg.insertion import NEWTON_TOL

MODES = ("stick", "slide+", "slide-")
MAX_CONTACTS = 3
TOL = 1e-9
NEWTON_STEPS = 60


class NoBalanceError(KdhError):
    """The force simulator found no quasi-static balance at a step: a verdict on the model, not bad input."""

    def __init__(self, message, depth, pose, tried):
        self.depth, self.pose, self.tried = float(depth), np.asarray(pose, float), tried
        super().__init__(message)


def _tangent(n):
    """The unit tangent of a unit normal n (2,): n turned by +90 degrees in the (x, z) plane, (-n_z, n_x)."""
    return np.array([-n[1], n[0]])


def _by_id(cands):
    """The candidates keyed by their id."""
    return {c["id"]: c for c in cands}


def solve_combination(model, q_lin, q_prev, q_cmd, cands, ids, modes):
    """The linearised balance of contacts ``ids`` in ``modes`` at ``q_lin``: gaps closed to first order, a
    sticking contact's material point held where it was at ``q_prev`` (T unknown), a sliding one's T = +-mu N.

    Parameters
    ----------
    model : PegHole
    q_lin, q_prev, q_cmd : (3,) array
        Poses (x_C, z_C, theta): the linearisation point, the previous step's, the commanded one.
    cands : list of dict
        Candidates at ``q_lin`` (:func:`~kdh_kb.peg.contacts.contact_candidates`).
    ids, modes : tuple
        Closed contacts and their modes (``"stick"``, ``"slide+"``, ``"slide-"``: the sign of T / mu N).

    Returns
    -------
    tuple of ((3,) array, (k,) array, (k,) array) or None
        (q, N, T): pose, normal forces and tangential forces along ``_tangent(n)`` (mN); None when a
        contact is gone or the system is singular.
    """
    c_of = _by_id(cands)
    if any(i not in c_of for i in ids):
        return None
    k = len(ids)
    stick = [j for j, m in enumerate(modes) if m == "stick"]
    n_unk = 3 + k + len(stick)
    M = np.zeros((n_unk, n_unk))
    rhs = np.zeros(n_unk)
    M[:3, :3] = model.K
    rhs[:3] = model.K @ q_cmd
    for j, (i, mode) in enumerate(zip(ids, modes)):
        c = c_of[i]
        n, t = c["n"], _tangent(c["n"])
        J = point_jacobian(c["p_rel"])
        d = n if mode == "stick" else n + (1.0 if mode == "slide+" else -1.0) * model.mu * t
        M[:3, 3 + j] = -generalized_force(c["p_rel"], d)
        M[3 + j, :3] = n @ J
        rhs[3 + j] = n @ J @ q_lin - c["gap"]
    for s, j in enumerate(stick):
        c = c_of[ids[j]]
        J = point_jacobian(c["p_rel"])
        M[:3, 3 + k + s] = -generalized_force(c["p_rel"], _tangent(c["n"]))
        M[3 + k + s, :3] = _tangent(c["n"]) @ J
        rhs[3 + k + s] = _tangent(c["n"]) @ J @ q_prev
    try:
        x = np.linalg.solve(M, rhs)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(x)):
        return None
    T = np.zeros(k)
    for j, mode in enumerate(modes):
        T[j] = {"slide+": model.mu, "slide-": -model.mu}.get(mode, 0.0) * x[3 + j]
    for s, j in enumerate(stick):
        T[j] = x[3 + k + s]
    return x[:3], x[3:3 + k], T


def consistent(model, q_lin, q_prev, cands, ids, modes, sol):
    """Whether a solution of :func:`solve_combination` keeps every inequality of its modes and every other gap
    open (linearised about ``q_lin``): N >= 0, |T| <= mu N where sticking, friction opposing the slip where
    sliding.

    Parameters
    ----------
    model : PegHole
    q_lin : (3,) array
        Pose the gaps were linearised about.
    q_prev : (3,) array
        Previous pose (the slip is measured from it).
    cands : list of dict
        Candidates at ``q_lin``.
    ids, modes : tuple
        The closed contacts and their modes.
    sol : tuple of (3,) array, (k,) array, (k,) array
        (q, N, T) from :func:`solve_combination`.

    Returns
    -------
    bool
    """
    q, N, T = sol
    scale = max(1.0, float(np.abs(N).max(initial=0.0)))
    if np.any(N < -TOL * scale):
        return False
    c_of = _by_id(cands)
    for i, mode, Ni, Ti in zip(ids, modes, N, T):
        c = c_of[i]
        v = _tangent(c["n"]) @ point_jacobian(c["p_rel"]) @ (q - q_prev)
        if mode == "stick" and abs(Ti) > model.mu * Ni + TOL * scale:
            return False
        if mode != "stick" and Ti * v > TOL * scale * max(1.0, abs(v)):
            return False
    for c in cands:
        if c["id"] not in ids and c["gap"] + (c["n"] @ point_jacobian(c["p_rel"])) @ (q - q_lin) < -1e-9:
            return False
    return True


def refine(model, q0, q_prev, q_cmd, ids, modes):
    """Newton on one combination from ``q0``: re-linearise the candidates at each pose until it moves less than
    ``NEWTON_TOL`` (at most ``NEWTON_STEPS`` times), keeping the combination consistent all the way.

    Parameters
    ----------
    model : PegHole
    q0 : (3,) array_like
        Starting pose.
    q_prev, q_cmd : (3,) array
        Previous and commanded poses.
    ids, modes : tuple
        The closed contacts and their modes.

    Returns
    -------
    tuple of ((3,) array, (k,) array, (k,) array, list of dict) or None
        (q, N, T, cands at q) once converged, None when it turns inconsistent or does not converge.
    """
    q = np.array(q0, float)
    for _ in range(NEWTON_STEPS):
        cands = contact_candidates(model, q)
        sol = solve_combination(model, q, q_prev, q_cmd, cands, ids, modes)
        if sol is None or not consistent(model, q, q_prev, cands, ids, modes, sol):
            return None
        step = np.abs(sol[0] - q).max()
        q = sol[0]
        if step < NEWTON_TOL:
            cands = contact_candidates(model, q)
            return q, sol[1], sol[2], cands
    return None


def balance_any_combination(model, s, q_prev, q_cmd):
    """The balance of the step over every combination of up to three candidates in every mode: the fewest
    contacts first, and of the balanced combinations the one that moves the peg least (x, z and L theta).

    Parameters
    ----------
    model : PegHole
    s : float
        Commanded depth (mm), for the message.
    q_prev, q_cmd : (3,) array
        Pose at the previous step and commanded pose.

    Returns
    -------
    q : (3,) array
        The balanced pose.
    cands : list of dict
        Candidates at ``q``.
    ids : tuple
        The contacts that carry force.
    forces : list of (2,) array
        Force of each on the peg (x, z), hole frame (mN).
    modes : tuple of str

    Raises
    ------
    NoBalanceError
        When no combination balances (the message names the pose, the candidates and what was tried).
    """
    cands0 = contact_candidates(model, q_prev)
    ids_all = [c["id"] for c in cands0]
    best, tried = None, 0
    for k in range(1, MAX_CONTACTS + 1):
        for ids in itertools.combinations(ids_all, k):
            for modes in itertools.product(MODES, repeat=k):
                tried += 1
                sol = solve_combination(model, q_prev, q_prev, q_cmd, cands0, ids, modes)
                if sol is None or not consistent(model, q_prev, q_prev, cands0, ids, modes, sol):
                    continue
                out = refine(model, sol[0], q_prev, q_cmd, ids, modes)
                if out is None:
                    continue
                dist = float(np.linalg.norm((out[0] - q_prev) * [1.0, 1.0, model.L]))
                if best is None or dist < best[0]:
                    best = (dist, ids, modes, out)
        if best is not None:
            break
    if best is None:
        gaps = ", ".join(f"{c['kind']} {c['side']:+d} gap {c['gap']:.3g}" for c in cands0)
        raise NoBalanceError(
            f"no quasi-static balance at commanded depth {s:.4g} mm (pose x={q_prev[0]:.4g} mm, z={q_prev[1]:.4g} mm, "
            f"phi={np.rad2deg(q_prev[2]):.4g} deg; candidates: {gaps}): tried sliding on every set of up to three "
            f"contacts, sticking on the touching ones, and all {tried} combinations of up to three candidates "
            f"in stick, slide+ and slide- modes; none balances the spring with forces inside the friction cones",
            s, q_prev, tried)
    _, ids, modes, (q, N, T, cands) = best
    c_of = _by_id(cands)
    forces = [Ni * c_of[i]["n"] + Ti * _tangent(c_of[i]["n"]) for i, Ni, Ti in zip(ids, N, T)]
    return q, cands, ids, forces, modes
