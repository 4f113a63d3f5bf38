"""Joint torques of a planned grip against the hand's limits (the planner's check of ``tau = D f``).

The section 5 criteria (Psi, Omega) see only the friction cones; a grip inside every cone can still ask a
finger joint for more torque than it has.  This check runs on the planned forces of every force-area
vertex and names the joint, the finger and the vertex of the worst excess.
"""
from __future__ import annotations

import numpy as np

TORQUE_RTOL = 1e-9   # relative to the largest torque or limit of the grasp: round-off, not a real excess


def joint_owners(grasp):
    """For every row j of D (every joint of the hand's fingers in contact): who owns it.

    Parameters
    ----------
    grasp : Grasp

    Returns
    -------
    list of (int, str, int)
        (contact index, finger name, joint number 1.. within its finger), one per row of D
    """
    out = []
    for i, (c, js) in enumerate(zip(grasp.contacts, grasp.joint_slices)):
        out.extend((i, c.finger, jj + 1) for jj in range(js.stop - js.start))
    return out


def joint_torque_check(grasp, tau):
    """Check ``tau_min <= tau[k, j] <= tau_max`` for every vertex k and joint j.

    Parameters
    ----------
    grasp : Grasp, with ``tau_min``, ``tau_max`` (n_joints,) and ``joint_slices``
    tau : array (K, n_joints) joint torques of the planned contact forces, one row per force-area vertex

    Returns
    -------
    dict
        ``status``: ``"within"`` (every finite limit holds), ``"exceeded"`` or ``"unlimited"`` (no joint
        or no finite limit: nothing to check); ``count`` (vertex, joint) pairs over a limit; ``ratio`` the
        largest ``|tau| / |limit|`` over finite non-zero limits; for ``exceeded`` also ``vertex`` (position
        in the force area), ``contact``, ``finger``, ``joint`` (1-based in its finger), ``tau``, ``limit``
        (``"tau_min"`` / ``"tau_max"``), ``bound`` and ``excess`` (> 0).
    """
    tau = np.atleast_2d(np.asarray(tau, float))
    lo, hi = np.asarray(grasp.tau_min, float), np.asarray(grasp.tau_max, float)
    finite = np.isfinite(lo) | np.isfinite(hi)
    if tau.shape[1] == 0 or not finite.any():
        return {"status": "unlimited", "count": 0, "ratio": 0.0}
    scale = max(1.0, float(np.abs(tau).max(initial=0.0)),
                float(np.abs(np.r_[lo[np.isfinite(lo)], hi[np.isfinite(hi)]]).max(initial=0.0)))
    over_max = np.where(np.isfinite(hi), tau - hi, -np.inf)               # (K, n_joints)
    under_min = np.where(np.isfinite(lo), lo - tau, -np.inf)
    excess = np.maximum(over_max, under_min)
    bad = excess > TORQUE_RTOL * scale
    out = {"status": "exceeded" if bad.any() else "within", "count": int(bad.sum()),
           "ratio": _largest_ratio(tau, lo, hi)}
    if bad.any():
        k, j = np.unravel_index(int(np.argmax(excess)), excess.shape)
        upper = over_max[k, j] >= under_min[k, j]
        i, finger, jj = joint_owners(grasp)[j]
        out.update({"vertex": int(k), "contact": grasp.contacts[i].name, "finger": finger, "joint": int(jj),
                    "row": int(j), "tau": float(tau[k, j]), "limit": "tau_max" if upper else "tau_min",
                    "bound": float(hi[j] if upper else lo[j]), "excess": float(excess[k, j])})
    return out


def _largest_ratio(tau, lo, hi):
    """max |tau| / |limit| over the finite, non-zero limits on the side each torque leans to."""
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(tau >= 0, tau / np.abs(hi), -tau / np.abs(lo))
    r = r[np.isfinite(r)]
    return float(r.max(initial=0.0))


def describe_torque_check(check, n_vertices):
    """One sentence for the explanation and the verdict.

    Parameters
    ----------
    check : dict, the result of ``joint_torque_check``
    n_vertices : int, the force-area vertices checked

    Returns
    -------
    str
    """
    if check["status"] == "unlimited":
        return "Joint torques: the grasp has no finite joint torque limit, nothing to check."
    if check["status"] == "within":
        return (f"Joint torques tau = D f: every joint keeps its limits at all {n_vertices} vertices "
                f"(largest |tau|/limit = {check['ratio']:.3g}).")
    return (f"the planned grip breaks a joint torque limit at {check['count']} (vertex, joint) pairs; worst: "
            f"vertex {check['vertex']}, contact {check['contact']} (finger {check['finger']}), joint "
            f"{check['joint']}: tau = {check['tau']:.6g} against {check['limit']} = {check['bound']:.6g} "
            f"(over by {check['excess']:.4g})")
