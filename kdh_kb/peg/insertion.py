"""Quasi-static insertion of a compliantly held rigid peg into a chamfered hole (the force simulator).

A planar model in the x-z plane of the hole (rotation phi about y), after Whitney (1982) "Quasi-static
assembly of compliantly supported rigid parts" and Simunovic (1979); docs/force-simulator.md gives the
equations and what was re-derived here.

The hand holds the peg by a stiffness control law: a spring of stiffness ``K = diag(k_x, k_z, k_theta)`` at
the compliance centre C (a point on the peg axis) pulls the peg towards the commanded pose, which moves
down by the commanded depth ``s``.  At every step the peg's pose ``q = (x_C, z_C, theta)`` (hole frame)
satisfies the quasi-static balance

.. math::  K (q_{cmd} - q) + \\sum_i B_i N_i = 0,\\qquad g_i(q) \\ge 0,\\ N_i \\ge 0,\\ g_i N_i = 0

where ``g_i`` is the gap of contact candidate i (a peg corner on the chamfer, wall, top face or bottom, or
a hole edge on a peg side) and ``B_i = J_i^T (n_i + mu t_i)`` the generalised force of a unit normal force
with sliding friction (the peg moves into the hole, so friction on the peg points out of it).  When the
sliding solution would need the peg to move back out, the peg sticks: it keeps its pose and the contact
forces inside the friction cones carry the growing spring force (jamming; wedging when the line between
the two contact points lies inside both cones).

Sign conventions: hole frame x right, z up (the hole axis is z = 0 in x, its top face at z = 0, insertion
along -z); ``theta`` is a rotation about +y, so ``x' = cos(theta) x + sin(theta) z``.  The wrench returned
is the one the hole exerts on the peg, in the peg's object frame, about its centre of mass.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from kdh_kb import progress
from kdh_kb.errors import KdhError
from kdh_kb.peg.contacts import (  # also read from here: insertion is the model's front door
    contact_candidates,
    generalized_force,
    is_wedged,
    point_jacobian,
    rot2,
    wrench_about,
)

STATES = ("free", "chamfer", "one-point", "two-point", "bottom", "jammed", "wedged", "stuck", "missed")
NEWTON_TOL = 1e-9     # mm (and rad): convergence of the re-linearised contact solve
NEAR_GAP = 1.0       # mm: candidates this close are tried as active first (all of them only if that fails)
SWEEP_STEPS = (1.0, 1.0, np.deg2rad(1.0))   # mm, mm, rad: the lattice of x, z and phi samples
NEWTON_MAX = 300     # near jamming the fixed-point iteration converges slowly (geometric stiffness left out)


@dataclass
class PegHole:
    """Geometry, friction and stiffness of the insertion (all lengths mm, forces mN, angles rad).

    Attributes
    ----------
    r : peg radius.   R : hole radius (R > r; clearance R - r).
    chamfer_width, chamfer_angle : the lead-in at the hole entrance, width w in x, angle alpha between
        the chamfer face and the hole axis (depth h = w / tan(alpha)).
    hole_depth : depth of the hole's bottom below the top face (from the face, not from the chamfer).
    mu : Coulomb friction peg/hole.
    k_x, k_z, k_theta : stiffness of the compliant hand at the compliance centre (mN/mm, mN/mm,
        mN*mm/rad).
    z_tip : the tip's z coordinate in the object frame (negative: below the centre of mass).
    z_c : the compliance centre's z coordinate in the object frame (0: at the centre of mass).
    z_pivot : the z coordinate (object frame) of the point whose location the tolerances give: the
        angular error turns the peg about it (None: the tip).
    """

    r: float
    R: float
    chamfer_width: float
    chamfer_angle: float
    hole_depth: float
    mu: float
    k_x: float
    k_z: float
    k_theta: float
    z_tip: float
    z_c: float = 0.0
    z_pivot: float | None = None

    def __post_init__(self):
        checks = [("hole radius R", self.R > self.r, "must exceed the peg radius r"),
                  ("chamfer_width", self.chamfer_width >= 0, "must be >= 0"),
                  ("chamfer_angle", 0 < self.chamfer_angle < np.pi / 2, "must lie in (0, 90) deg"),
                  ("hole_depth", self.hole_depth > self.chamfer_depth, "must exceed the chamfer's depth"),
                  ("mu", self.mu >= 0, "must be >= 0"),
                  ("stiffness", min(self.k_x, self.k_z, self.k_theta) > 0, "must be > 0"),
                  ("z_tip", self.z_tip < self.z_c, "the tip must lie below the compliance centre")]
        for name, ok, why in checks:
            if not ok:
                raise KdhError(f"peg/hole model: {name} {why}")

    @property
    def chamfer_depth(self):
        """Depth h = w / tan(alpha) of the chamfer below the top face (mm)."""
        return self.chamfer_width / np.tan(self.chamfer_angle)

    @property
    def L(self):
        """Distance from the compliance centre down to the tip."""
        return self.z_c - self.z_tip

    @property
    def K(self):
        """The stiffness matrix diag(k_x, k_z, k_theta), (3, 3) on (x_C, z_C, theta)."""
        return np.diag([self.k_x, self.k_z, self.k_theta])   # (3, 3) on (x_C, z_C, theta)


@dataclass
class ContactForce:
    kind: str           # "corner-chamfer", "corner-wall", "corner-top", "corner-bottom", "edge-side"
    id: tuple           # ("corner" | "edge" | "bottom", side): the candidate, whatever face it is on
    side: int           # +1 right (x > 0), -1 left
    point: np.ndarray   # (2,) hole frame (x, z)
    normal: np.ndarray  # (2,) unit, the direction the hole pushes the peg
    force: np.ndarray   # (2,) the contact force on the peg (x, z), hole frame
    sliding: bool


@dataclass
class PegState:
    s: float                 # commanded tip depth below the top face (nominal, before the z error)
    q: np.ndarray            # (3,) pose of the compliance centre (x, z, theta) in the hole frame
    q_cmd: np.ndarray        # (3,) its commanded pose
    state: str
    contacts: list = field(default_factory=list)
    wrench_o: np.ndarray = field(default_factory=lambda: np.zeros(6))  # hole on peg, object frame, at CoM
    applied_tip: np.ndarray = field(default_factory=lambda: np.zeros(3))  # spring on peg at the tip (Fx, Fz_down, M)


def _solve_active(model, q_lin, q_cmd, cands, active, mu):
    """Linearised balance with the ``active`` candidates closed and sliding: returns (q, N) or None."""
    K = model.K
    k = len(active)
    M = np.zeros((3 + k, 3 + k))
    b = np.zeros(3 + k)
    M[:3, :3] = K
    b[:3] = K @ q_cmd
    for j, i in enumerate(active):
        c = cands[i]
        d = c["n"] + mu * c["t"]
        M[:3, 3 + j] = -generalized_force(c["p_rel"], d)
        gradg = c["n"] @ point_jacobian(c["p_rel"])
        M[3 + j, :3] = gradg
        b[3 + j] = gradg @ q_lin - c["gap"]
    try:
        sol = np.linalg.solve(M, b)
    except np.linalg.LinAlgError:
        return None
    return sol[:3], sol[3:]


def _consistent(model, q, q_cmd, cands, S, mu):
    """(q_new, N) if the active set S gives N >= 0 and keeps every other gap open (linearised), else None."""
    if any(i >= len(cands) for i in S) or len({cands[i]["id"] for i in S}) < len(S):
        return None                     # a candidate that is gone, or the same contact twice
    res = _solve_active(model, q, q_cmd, cands, S, mu)
    if res is None or np.any(res[1] < -1e-9):
        return None
    for i, c in enumerate(cands):
        if i not in S and c["gap"] + (c["n"] @ point_jacobian(c["p_rel"])) @ (res[0] - q) < -1e-9:
            return None
    return res


def solve_sliding(model, q_start, q_cmd, first_sets=()):
    """Quasi-static pose with every contact sliding into the hole (Newton on the re-linearised LCP).

    Active sets are tried in order (``first_sets``, the sets of up to three candidates nearer than
    ``NEAR_GAP``, all sets of up to three); of the consistent ones the one that moves the peg least is kept.

    Parameters
    ----------
    model : PegHole
    q_start, q_cmd : (3,) array_like
        First and commanded poses (x_C, z_C, theta).
    first_sets : sequence of tuple of int
        Active sets (candidate indices) to try first, e.g. the previous step's.

    Returns
    -------
    tuple of ((3,) array, list of dict, tuple of int, (k,) array) or None
        (q, cands, active, N): the pose, the candidates there, the active indices and their normal forces
        (mN); None when no active set is consistent or Newton does not converge in ``NEWTON_MAX`` steps.
    """
    mu = model.mu
    q = np.array(q_start, float)
    active_prev = None
    for _ in range(NEWTON_MAX):
        cands = contact_candidates(model, q)
        # the LCP may have several solutions: keep the previous active set while it stays consistent,
        # else take the consistent set that moves the peg least (continuity of the quasi-static path)
        near = [i for i, c in enumerate(cands) if c["gap"] < NEAR_GAP]
        near_sets = [s for n in range(0, 4) for s in itertools.combinations(near, n)]
        all_sets = [s for n in range(0, 4) for s in itertools.combinations(range(len(cands)), n)]
        found = None
        for group in ([tuple(s) for s in first_sets], near_sets, all_sets):
            best = None
            for S in group:
                res = _consistent(model, q, q_cmd, cands, S, mu)
                if res is not None:
                    dist = np.linalg.norm((res[0] - q) * [1.0, 1.0, model.L])
                    if best is None or dist < best[0]:
                        best = (dist, res[0], S, res[1])
            if best is not None:
                found = best[1:]
                break
        if found is None:
            return None
        q_new, S, N = found
        step = np.abs(q_new - q).max()
        q = q_new
        key = tuple(cands[i]["id"] for i in S)
        if step < NEWTON_TOL and key == active_prev:
            return q, cands, S, N
        active_prev = key
        first_sets = [S]
    return None


def _cone_feasible(model, cands, active, w_needed):
    """Contact forces inside the friction cones of ``active`` that give the generalised force ``w_needed``.

    LP: sum_i J_i^T (n_i N_i + t_i T_i) = w_needed, N_i >= 0, |T_i| <= mu N_i.  Returns (N, T) or None.
    """
    from scipy.optimize import linprog

    k = len(active)
    if k == 0:
        return None
    A_eq = np.zeros((3, 2 * k))
    for j, i in enumerate(active):
        c = cands[i]
        tan = np.array([-c["n"][1], c["n"][0]])
        A_eq[:, 2 * j] = generalized_force(c["p_rel"], c["n"])
        A_eq[:, 2 * j + 1] = generalized_force(c["p_rel"], tan)
    A_ub = np.zeros((2 * k, 2 * k))
    for j in range(k):
        A_ub[2 * j, [2 * j, 2 * j + 1]] = [-model.mu, 1.0]
        A_ub[2 * j + 1, [2 * j, 2 * j + 1]] = [-model.mu, -1.0]
    bounds = [(0, None), (None, None)] * k
    scale = max(1.0, np.abs(w_needed).max())
    # the unknowns in units of the largest needed component (keeps HiGHS's tolerances meaningful)
    res = linprog(np.tile([1.0, 0.0], k), A_ub=A_ub, b_ub=np.zeros(2 * k), A_eq=A_eq,
                  b_eq=w_needed / scale, bounds=bounds, method="highs")
    if res.status != 0:
        return None
    x = res.x * scale
    return x[0::2], x[1::2]


def _finish(model, s, q, q_cmd, cands, active, forces, sliding, state=None):
    contacts = []
    for i, f in zip(active, forces):
        c = cands[i]
        contacts.append(ContactForce(kind=c["kind"], id=c["id"], side=c["side"], point=c["point"].copy(),
                                     normal=c["n"].copy(), force=np.asarray(f, float), sliding=sliding))
    kinds = {c.kind for c in contacts}
    if state is None:
        if not contacts:
            state = "free"
        elif "corner-bottom" in kinds:
            state = "bottom"
        elif "corner-top" in kinds:
            state = "missed"
        elif len(contacts) >= 2:
            state = "two-point"
        elif kinds == {"corner-chamfer"}:
            state = "chamfer"
        else:
            state = "one-point"
    # the hole's wrench on the peg about the centre of mass, hole frame, then the peg's object frame
    A = rot2(q[2])
    com = q[:2] + A @ np.array([0.0, -model.z_c])
    pts = [c.point for c in contacts]
    fs = [c.force for c in contacts]
    fx, fz, my = wrench_about(pts, fs, com)
    f_o = A.T @ np.array([fx, fz])
    wrench_o = np.array([f_o[0], 0.0, f_o[1], 0.0, my, 0.0])
    # the spring's wrench on the peg, about the tip centre, Whitney's signs (F_z > 0 pushes into the hole)
    spring = model.K @ (q_cmd - q)
    tip = q[:2] + A @ np.array([0.0, -model.L])
    M_tip = spring[2] + (q[1] - tip[1]) * spring[0] - (q[0] - tip[0]) * spring[1]
    applied_tip = np.array([spring[0], -spring[1], M_tip])
    return PegState(s=s, q=q.copy(), q_cmd=q_cmd.copy(), state=state, contacts=contacts, wrench_o=wrench_o,
                    applied_tip=applied_tip)


def _stuck(model, s, q_prev, q_cmd, cands_prev, touching):
    """The peg keeps its pose and the cones of the ``touching`` candidates carry the spring force: the
    PegState (stuck, jammed, wedged, bottom or missed), or None when no forces inside the cones can."""
    need = -(model.K @ (q_cmd - q_prev))   # contacts must supply minus the spring's force
    cone = _cone_feasible(model, cands_prev, touching, need)
    if cone is None:
        return None
    Nn, Tt = cone
    forces = []
    for j, i in enumerate(touching):
        c = cands_prev[i]
        tan = np.array([-c["n"][1], c["n"][0]])
        forces.append(Nn[j] * c["n"] + Tt[j] * tan)
    keep = [j for j in range(len(touching)) if Nn[j] > 1e-9 * max(1.0, Nn.max())]
    act = [touching[j] for j in keep]
    forces = [forces[j] for j in keep]
    kinds = {cands_prev[i]["kind"] for i in act}
    if "corner-bottom" in kinds:
        state = "bottom"
    elif "corner-top" in kinds:
        state = "missed"
    elif len(act) >= 2:
        c1, c2 = cands_prev[act[0]], cands_prev[act[1]]
        state = "wedged" if is_wedged(model, c1["point"], c1["n"], c2["point"], c2["n"]) else "jammed"
    else:
        state = "stuck"
    return _finish(model, s, q_prev.copy(), q_cmd, cands_prev, act, forces, sliding=False, state=state)


def step(model, s, q_prev, q_cmd, prev_active_kinds=()):
    """One quasi-static step: slide if the sliding balance is consistent and moves the peg in, else stick; when
    neither holds, every combination of contacts and modes (:func:`kdh_kb.peg.modes.balance_any_combination`).

    Parameters
    ----------
    model : PegHole
    s : float
        Commanded tip depth (mm).
    q_prev, q_cmd : (3,) array
        Pose at the previous step and commanded pose at this one.
    prev_active_kinds : tuple
        Ids of the contacts that slid at the previous step (tried first).

    Returns
    -------
    PegState
        Pose, state (one of ``STATES``), contact forces and the hole's wrench on the peg.

    Raises
    ------
    NoBalanceError
        When no combination balances.
    """
    cands_cmd = contact_candidates(model, q_cmd)
    if min(c["gap"] for c in cands_cmd) > 0 and min(c["gap"] for c in contact_candidates(model, q_prev)) > 0:
        return _finish(model, s, q_cmd.copy(), q_cmd, cands_cmd, (), [], sliding=True)   # free: nothing touches
    cands_prev = contact_candidates(model, q_prev)
    first = []
    if prev_active_kinds:
        S = tuple(i for i, c in enumerate(cands_prev) if c["id"] in prev_active_kinds)
        if len(S) == len(prev_active_kinds):
            first.append(S)
    sol = solve_sliding(model, q_prev, q_cmd, first)
    touching = [i for i, c in enumerate(cands_prev) if c["gap"] < 1e-6]
    if sol is not None:
        q, cands, S, N = sol
        moves_in = all(cands[i]["t"] @ point_jacobian(cands[i]["p_rel"]) @ (q - q_prev) <= 1e-9 for i in S)
        if moves_in or not touching:
            forces = [N[j] * (cands[i]["n"] + model.mu * cands[i]["t"]) for j, i in enumerate(S)]
            return _finish(model, s, q, q_cmd, cands, S, forces, sliding=True)
    stuck = _stuck(model, s, q_prev, q_cmd, cands_prev, touching) if touching else None
    if stuck is not None:
        return stuck
    if sol is not None:
        q, cands, S, N = sol
        forces = [N[j] * (cands[i]["n"] + model.mu * cands[i]["t"]) for j, i in enumerate(S)]
        return _finish(model, s, q, q_cmd, cands, S, forces, sliding=True)
    # neither all-sliding nor all-stuck on the touching contacts: every combination and mode, including the
    # candidates the commanded motion can close (raises NoBalanceError, a verdict, when none balances)
    from kdh_kb.peg.modes import balance_any_combination

    q, cands, ids, forces, modes = balance_any_combination(model, s, q_prev, q_cmd)
    c_of = {c["id"]: i for i, c in enumerate(cands)}
    return _finish(model, s, q, q_cmd, cands, [c_of[i] for i in ids], forces,
                   sliding=all(m != "stick" for m in modes))


def commanded_pose(model, x_err, z_err, phi_err, s):
    """Commanded pose of the compliance centre for a peg whose object frame is off by (x, z, phi).

    Nominally the peg is centred and upright with its tip at depth ``s`` below the top face; the angular
    error turns it about the pivot (``z_pivot``, default the tip).

    Parameters
    ----------
    model : PegHole
    x_err, z_err, phi_err : float
        Position errors of the pivot (mm) and angular error about +y (rad).
    s : float
        Commanded tip depth (mm).

    Returns
    -------
    (3,) array
        (x_C, z_C, theta) in the hole frame.
    """
    A = rot2(phi_err)
    z_p = model.z_tip if model.z_pivot is None else model.z_pivot
    r_p = np.array([x_err, -s + (z_p - model.z_tip) + z_err])   # the pivot, off by the errors
    r_com = r_p - A @ np.array([0.0, z_p])                        # the object frame's origin (CoM)
    C = r_com + A @ np.array([0.0, model.z_c])
    return np.array([C[0], C[1], phi_err])


def insertion_run(model, x_err, z_err, phi_err, depths, stop_force=np.inf):
    """Simulate one insertion over the commanded depths (increasing).

    Parameters
    ----------
    model : PegHole
    x_err, z_err, phi_err : float
        The peg's errors (mm, mm, rad) of :func:`commanded_pose`.
    depths : (S,) array_like
        Commanded tip depths (mm).
    stop_force : float
        Axial spring force on the peg (mN) at which the controller stops pushing and the run ends (a
        jammed, wedged or bottomed peg would otherwise be pushed without end).

    Returns
    -------
    list of PegState
        One per depth reached (fewer than S when the run stops early).
    """
    depths = np.asarray(depths, float)
    q = commanded_pose(model, x_err, z_err, phi_err, depths[0])
    states = []
    kinds = ()
    for s in depths:
        q_cmd = commanded_pose(model, x_err, z_err, phi_err, s)
        st = step(model, s, q, q_cmd, kinds)
        states.append(st)
        if st.applied_tip[1] >= stop_force:
            break
        q = st.q
        kinds = tuple(c.id for c in st.contacts) if st.contacts and st.contacts[0].sliding else ()
    return states


# ------------------------------------------------------------------------------------------------
def tolerance_samples(lo, hi, step):
    """Samples of a tolerance interval: the lattice k*step inside [lo, hi] and both ends.

    Anchored at 0, so the samples of a lattice-aligned interval contain those of every lattice-aligned
    interval inside it (nested tolerances give nested sample sets, hence nested force areas).

    Parameters
    ----------
    lo, hi, step : float
        The interval's ends (either order) and the lattice spacing (<= 0: the two ends only).

    Returns
    -------
    (k,) array
        Sorted distinct samples (those of a lattice rounded to 12 decimals).
    """
    lo, hi = min(lo, hi), max(lo, hi)
    if step <= 0 or lo == hi:
        return np.unique([lo, hi])
    k = np.arange(np.ceil(lo / step - 1e-9), np.floor(hi / step + 1e-9) + 1)
    return np.unique(np.round(np.concatenate([[lo, hi], k * step]), 12))


@dataclass
class SweepResult:
    wrenches: np.ndarray       # (n, 6) every simulated contact wrench (object frame, at the CoM)
    runs: list                 # per run: dict(x, z, phi, states)
    depths: np.ndarray


def sweep(model, x_range, z_range, phi_range, depths, steps=SWEEP_STEPS, stop_force=np.inf):
    """Every combination of sampled tolerances (``tolerance_samples``), each simulated over ``depths``.

    Parameters
    ----------
    model : PegHole
    x_range, z_range, phi_range : tuple of float
        (lo, hi) of the errors in x and z (mm) and in phi (rad).
    depths : (S,) array_like
        Commanded tip depths of every run (mm).
    steps : tuple of float
        Lattice spacing of the x, z and phi samples (mm, mm, rad).
    stop_force : float
        Axial force that ends a run (:func:`insertion_run`).

    Returns
    -------
    SweepResult
        The wrench of every simulated state, (n, 6) in the object frame at the centre of mass, and every run.
    """
    xs = tolerance_samples(*x_range, steps[0])
    zs = tolerance_samples(*z_range, steps[1])
    ps = tolerance_samples(*phi_range, steps[2])
    runs, W = [], []
    for x, z, p in itertools.product(xs, zs, ps):
        states = insertion_run(model, x, z, p, depths, stop_force)
        runs.append({"x": x, "z": z, "phi": p, "states": states})
        progress.tick()
        W.extend(st.wrench_o for st in states)
    return SweepResult(wrenches=np.array(W), runs=runs, depths=np.asarray(depths, float))
