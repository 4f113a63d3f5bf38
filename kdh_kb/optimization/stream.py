"""The robust margin LP re-solved along a motion: the dispatch's margin path with a memory of its active sets.

The structure (contacts, models, friction coefficients, fingers, joints, the rows kept) is fixed at
construction; each ``solve(grasp, W)`` takes a grasp of the same structure (new G, N, D from a motion
step) and the wrenches W (K, 6), rebuilds ``A = H N`` and ``b = max_k (g - H f_p(w_k))`` with a few numpy
products and hands them to the same :class:`~kdh_kb.optimization.lexicographic.MarginSolver` and the same
certificate (``solved_margin``) as ``optimize()``.  The solver keeps the active set of every lexicographic
stage, so a step whose stages keep their active sets is solved without HiGHS, exactly (each stage's KKT
conditions are checked); the answer is the lexicographic max-min point either way, the same lambda
``optimize()`` gives for that grasp.

A force area's vertices often repeat a wrench (the peg's 64 vertices hold 8 distinct ones): the stream
works on the bitwise-distinct wrenches (:class:`DistinctRows`: W's bytes are compared with the last W's
at every step; only the rows after the first that changed are placed anew).  Every vertex's wrench is
bit for bit its distinct row's, so its right-hand sides, forces and residuals are those of its distinct
row: a check of the distinct rows is a check of every vertex, and the forces F (K, m) of all vertices
are one index from the distinct ones.

The forces are checked outside the solver from one product of ``[f_k, w_k, 1]`` with the stacked rows
``[G I 0; H 0 -g; u 0 0; D 0 0; I 0 0]`` (:func:`~kdh_kb.optimization.check.stacked_check`: every row at
its worst vertex, the margin recomputed, every vertex balanced); the product's last columns are the
torques and the forces themselves (times 1 plus zeros: the same bits), so one index of its rows gives
every vertex's forces and torques.  With ``kernel="numba"`` (the ``fast`` extra) one compiled call,
:func:`~kdh_kb.optimization.stream_numba.checked_forces`, makes the forces, their torques and every
vertex's copies and runs the same test on those forces, each scale tested again (numpy is the default:
numba's import costs more than it saves on a motion of a thousand steps).
A passing answer is a :class:`~kdh_kb.optimization.result.LazyOptResult` whose binding rows and message
are made when first read; anything else goes through ``checked_answer``, as in ``optimize()``, for its words.

Use it for the motion simulator::

    stream = MarginStream(task.grasp)
    for grasp_t, W_t in steps:
        r = stream.solve(grasp_t, W_t)      # r.lam, r.F (K, m), r.tau, r.value, r.success

``stream.warm_hits`` / ``stream.solves`` count the steps solved without HiGHS; ``warm=False`` always calls
HiGHS.  Only the margin objective with the LP.
"""
from __future__ import annotations

import time
from bisect import bisect_left

import numpy as np

from kdh_kb.errors import GraspError, KdhError
from kdh_kb.models.contact import normal_columns
from kdh_kb.optimization.check import EQ_RTOL, stacked_check
from kdh_kb.optimization.constraints import (
    DISTANCES,
    constraint_system,
    refuse_bad_wrenches,
    signed_row_scales,
    unbalanced_wrenches,
)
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


def common_rows(a, b, row_bytes):
    """How many leading rows of ``row_bytes`` bytes each two byte strings have in common.

    Parameters
    ----------
    a, b : bytes, the data of two matrices of the same row length, row after row
    row_bytes : int, the bytes of one row (> 0)

    Returns
    -------
    int

    Examples
    --------
    >>> common_rows(b"aabbcc", b"aabbxc", 2), common_rows(b"aabb", b"aabb", 2), common_rows(b"ab", b"", 2)
    (2, 2, 0)
    """
    lo, hi = 0, min(len(a), len(b)) // row_bytes
    if a[:hi * row_bytes] == b[:hi * row_bytes]:
        return hi
    if hi > 1 and a[:(hi - 1) * row_bytes] == b[:(hi - 1) * row_bytes]:
        return hi - 1                    # the last row alone differs (a motion's own wrench): no search
    while hi - lo > 1:                   # the first lo rows agree, the first hi do not
        mid = (lo + hi) // 2
        if a[:mid * row_bytes] == b[:mid * row_bytes]:
            lo = mid
        else:
            hi = mid
    return lo


class DistinctRows:
    """The bitwise-distinct rows of the last array seen, in the order of their first occurrence.

    Two rows are one only when their bytes are the same (0.0 and -0.0, or two values one ulp apart, make
    two rows), so every row of W is bit for bit its distinct row, and whatever is computed from the
    distinct row is what the same computation gives for the row itself.  :meth:`update` compares a new W
    with the last by its bytes: the same bytes keep everything; otherwise the distinct rows first met in
    the rows the two have in common are kept (their order and rows are the same) and the rows after are
    placed anew, so a motion that changes only W's last row places one row a step.

    Attributes
    ----------
    W_d : (k, n) float array, the distinct rows (``W_d = W[first]``)
    first : (k,) int array, the first row of W equal to each distinct row (increasing)
    inv : (K,) int array, the distinct row of each row of W (``W_d[inv]`` is W bit for bit)
    """

    def __init__(self):
        self.key, self.data = None, b""
        self.keys, self.first_rows, self.index = [], [], {}      # each distinct row's bytes, first row; bytes -> row
        self.W_d, self.first, self.inv = np.zeros((0, 0)), np.zeros(0, int), np.zeros(0, int)

    def update(self, W):
        """Make the distinct rows those of W.

        Parameters
        ----------
        W : (K, n) array
            The step's wrenches, compared with the last W by their bytes.

        Returns
        -------
        int
            how many of the distinct rows (the first ones) are those of the last W (k: none changed)
        """
        data, key = W.tobytes(), (W.shape, W.dtype.str)
        K, n = W.shape
        row_bytes = W.dtype.itemsize * n
        if key == self.key:
            if data == self.data:
                return len(self.keys)
            i0 = common_rows(data, self.data, row_bytes) if row_bytes else 0
        else:
            i0, self.inv = 0, np.empty(K, int)
        n0 = bisect_left(self.first_rows, i0)             # the distinct rows first met before row i0 stay
        keys, first_rows, index = self.keys, self.first_rows, self.index
        for gone in keys[n0:]:
            del index[gone]
        del keys[n0:], first_rows[n0:]
        tail = []
        for j in range(i0, K):
            row = data[j * row_bytes:(j + 1) * row_bytes]
            i = index.get(row)
            if i is None:
                i = index[row] = len(keys)
                keys.append(row)
                first_rows.append(j)
            tail.append(i)
        self.inv[i0:] = tail
        self.first = np.array(first_rows, int)
        self.W_d = np.frombuffer(b"".join(keys), W.dtype).reshape(len(keys), n).astype(float, copy=False)
        self.key, self.data = key, data                # last: a W that fails above is never taken as seen
        return n0


def distinct_rows(W):
    """The bitwise-distinct rows of W in the order of their first occurrence, and the distinct row of each.

    A fresh :class:`DistinctRows` made for W alone (a stream keeps one and updates it step by step).

    Parameters
    ----------
    W : (K, n) array

    Returns
    -------
    W_d : (k, n) float array, the distinct rows (:class:`DistinctRows`: bit for bit, ``W_d = W[first]``)
    first : (k,) int array, the first row of W equal to each distinct row
    inv : (K,) int array, the distinct row of each row of W (``W_d[inv]`` is W bit for bit)

    Examples
    --------
    >>> W_d, first, inv = distinct_rows(np.array([[1.0, 2.0], [0.0, 1.0], [1.0, 2.0], [-0.0, 1.0]]))
    >>> first.tolist(), inv.tolist()
    ([0, 1, 3], [0, 1, 0, 2])
    """
    rows = DistinctRows()
    rows.update(W)
    return rows.W_d, rows.first, rows.inv


def limits_of(grasp):
    """What the stream's rows and bounds are built from besides the geometry: each contact's model, friction
    coefficients and force limit, and the joints' torque limits (a step's grasp must keep them).

    Parameters
    ----------
    grasp : models.grasp.Grasp

    Returns
    -------
    tuple
        ``([(model, mu_t, mu_n, f_max) per contact], tau_min bytes, tau_max bytes)``, compared with ``==``
    """
    return ([(c.model, c.mu_t, c.mu_n, c.f_max) for c in grasp.contacts], np.asarray(grasp.tau_min).tobytes(),
            np.asarray(grasp.tau_max).tobytes())


KERNELS = ("auto", "numpy", "numba")


def stream_kernel(kernel):
    """The kernel that makes and checks the stream's forces, by name (:class:`MarginStream`'s ``kernel``).

    Parameters
    ----------
    kernel : str, one of :data:`KERNELS` (``"auto"``: numba where it is installed, else numpy)

    Returns
    -------
    (str, callable or None)
        the kernel that runs (``"numpy"`` or ``"numba"``) and the compiled
        :func:`~kdh_kb.optimization.stream_numba.checked_forces` (None for numpy)

    Raises
    ------
    KdhError
        an unknown kernel, or ``"numba"`` without numba installed (what to install is said)
    """
    from importlib.util import find_spec

    check_choice("kernel", kernel, KERNELS)
    if kernel == "numpy" or (kernel == "auto" and find_spec("numba") is None):
        return "numpy", None
    if find_spec("numba") is None:
        raise KdhError('the compiled stream kernel needs numba: pip install "kdh_kb[fast]" (or kernel="numpy": '
                       'the same check)')
    try:
        from kdh_kb.optimization.stream_numba import checked_forces
    except Exception as exc:  # noqa: BLE001 (numba there but unusable: no writable cache location, say)
        if kernel == "auto":
            return "numpy", None
        raise KdhError(f"the compiled stream kernel could not be loaded ({type(exc).__name__}: {exc}); set "
                       f"NUMBA_CACHE_DIR to a writable folder, or use kernel=\"numpy\" (the same check)") from exc
    return "numba", checked_forces


def force_wrench_rows(F, W):
    """``X = [F, W, 1]``: each vertex's forces, its wrench and a one, the left factor of the stacked product.

    Parameters
    ----------
    F : (K, m) array, the contact forces of the K vertices
    W : (K, 6) array, their external wrenches

    Returns
    -------
    (K, m + 7) array
    """
    X = np.empty((len(F), F.shape[1] + 7))
    X[:, :-7], X[:, -7:-1], X[:, -1] = F, W, 1.0
    return X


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
    kernel : how the forces are made and checked after the solve (:data:`KERNELS`): ``"numpy"`` the stacked
        product and :func:`~kdh_kb.optimization.check.stacked_check`, ``"numba"`` one compiled call
        (:func:`~kdh_kb.optimization.stream_numba.checked_forces`, the ``fast`` extra), ``"auto"`` numba where
        it is installed and loads (numpy where it cannot: no writable cache location, say); the same test
        either way (the compiled one tests every scale again), the forces equal to round-off.  numba saves some 10 us a
        step and costs some 0.5 s once in a process (its import and the kernel's load from its cache): it
        pays after tens of thousands of steps, not on one simulated task (about 1000)
    """

    def __init__(self, grasp, *, distance="geometric", pyramid="inscribed", torque_limits=True, units=None,
                 warm=True, lexicographic=True, fresh=False, kernel="numpy"):
        check_choice("distance", distance, DISTANCES)
        self.distance, self.pyramid, self.torque_limits = distance, pyramid, torque_limits
        self.cs = constraint_system(grasp, pyramid, torque_limits)
        nf, r, m = len(self.cs.friction_rows), self.cs.rows, grasp.m
        self.t_joint, self.t_sign = self.cs.torque_joint[nf:], self.cs.torque_sign[nf:, None]
        self.signature = (grasp.m, grasp.ndim, grasp.D.shape)
        self.limits = limits_of(grasp)
        self.problem = {"cs": self.cs, "objective": "margin", "units": message_units({"units": units}),
                        "pyramid": pyramid, "torque_limits": torque_limits, "opts": {},
                        "distance": "force" if grasp.ndim == 0 and distance == "geometric" else distance}
        # S = [G I 0; H 0 -g; u 0 0; D 0 0; I 0 0]: times [f_k, w_k, 1] it gives G f_k + w_k, H f_k - g,
        # u . f_k, D f_k and f_k itself (each f_k times 1 plus zeros: bit for bit)
        nD = grasp.D.shape[0]
        S = self.stacked = np.zeros((7 + r + nD + m, m + 7))
        S[:6, m:m + 6] = np.eye(6)
        S[6:6 + r, :m], S[6:6 + r, -1] = self.cs.H, -self.cs.g
        z = normal_columns(grasp.contacts, grasp.slices)
        S[6 + r, z] = -1.0 / len(z)                    # u: the mean push -f_z (|u|_1 = 1), a scale of |f_k|
        self.u = S[6 + r, :m]
        S[7 + r + nD:, :m] = np.eye(m)
        self.H = S[6:6 + r, :m]                        # a view: the LP's rows and the check's are one array
        self.H_torque = self.H[nf:]                    # a view: the torque rows, rewritten every step
        self.G_block, self.D_block = S[:6, :m], S[7 + r:7 + r + nD, :m]
        self.tau_columns = slice(7 + r, 7 + r + nD)    # the columns D f_k of the product ...
        self.F_columns = slice(7 + r + nD, None)       # ... and f_k
        self.row_index = np.arange(r)
        self.reason = CHECKED.format(cone=f"{pyramid} pyramid")
        self.g, self.labels, self.m = self.cs.g, self.cs.labels, m
        self.solver = MarginSolver(lexicographic=lexicographic, warm=warm and not fresh)
        self.fresh = fresh
        self.kernel, self.checked = stream_kernel(kernel)
        self.solves = self.warm_hits = 0
        self.wrenches = DistinctRows()
        self.X = np.zeros((0, m + 7))                  # [f_k, w_k, 1] of the distinct wrenches (distinct())
        self.F_d = self.X[:, :m]

    def distinct(self, W):
        """The distinct wrenches of W (:class:`DistinctRows`, kept from the last W), and ``X = [f_k, w_k, 1]``.

        ``self.X`` (k, m + 7) holds the k distinct wrenches and a one after m columns for their forces
        (``self.F_d``, a view of them, written at every step).

        Parameters
        ----------
        W : (K, 6) array, the external wrenches

        Returns
        -------
        DistinctRows
        """
        wrenches = self.wrenches
        kept = wrenches.update(W)
        k = len(wrenches.first)
        if self.X.shape[0] != k:
            self.X = force_wrench_rows(np.zeros((k, self.m)), wrenches.W_d)
            self.F_d = self.X[:, :self.m]
        elif kept < k:
            self.X[kept:, self.m:self.m + 6] = wrenches.W_d[kept:]
        return wrenches

    def rows(self, grasp, W):
        """The problem of one step: the LP's rows for the grasp and the wrenches.

        Parameters
        ----------
        grasp : models.grasp.Grasp of the stream's structure
        W : (K, 6) array, the external wrenches (the force area's vertices)

        Returns
        -------
        (problem dict (with ``A`` (r, ndim), ``H`` (r, m), ``G_pinv_W`` (k, m) ``G* w`` of the k distinct
        wrenches, ``s_positive``: the scales' own test found every one positive), b (r,) array, s (r,)
        array the row scales, the vertex of each row (r,) int array: the first vertex whose wrench gives the
        row its right-hand side)
        """
        if (grasp.m, grasp.ndim, grasp.D.shape) != self.signature or limits_of(grasp) != self.limits:
            raise GraspError("MarginStream: the grasp's structure or limits changed (contact models, friction "
                             "coefficients, force or torque limits, ndim or joints): build a new stream")
        wrenches = self.distinct(W)
        H = self.H
        if len(self.t_joint):
            np.multiply(self.t_sign, grasp.D[self.t_joint], out=self.H_torque)
        A = H @ grasp.N
        GW = wrenches.W_d @ grasp.G_pinv.T                 # G* w_k of every distinct wrench (= -f_p(w_k)), ...
        B = GW @ H.T                                       # ... so B = g + H G* w_k = g - H f_p(w_k)
        B += self.cs.g
        which = B.argmax(axis=0)                           # the first distinct wrench: the first vertex
        b = B[which, self.row_index]
        s, positive = signed_row_scales(A, b, self.problem["distance"], H)
        problem = dict(self.problem, grasp=grasp, W=W, A=A, H=H, G_pinv_W=GW, s_positive=positive)
        return problem, b, s, wrenches.first[which]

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
        W = np.asarray(W, dtype=float)                 # a complex or object W is refused before any state changes
        W = W if W.ndim == 2 else np.atleast_2d(W)
        try:
            problem, b, s, which = self.rows(grasp, W)
            if self.fresh:
                self.solver = MarginSolver(lexicographic=self.solver.lexicographic, warm=False)
            ans, lam, value, status = solved_margin(problem, self.solver, b, s)
        except Exception:
            refuse_bad_wrenches(W)          # the words for what made the solve fail, when W did
            raise
        warm = ans.warm_stages == len(ans.levels)
        self.solves += 1
        self.warm_hits += warm
        F, tau, words = self.checked_forces(grasp, problem.pop("G_pinv_W"), lam, value, s, problem["s_positive"])
        details = {"warm": warm, "levels": ans.levels, "kernel": self.kernel}
        if words is not None and grasp.rank == 6:  # passed: the binding rows and words wait to be read
            return LazyOptResult((self.labels, which, *words), {
                "success": True, "status": status, "reason": self.reason, "lam": lam, "value": value, "F": F,
                "tau": tau, "iterations": ans.iterations, "time": time.perf_counter() - t0,
                "solver": "lp", "objective": "margin", "distance": self.distance, "pyramid": self.pyramid,
                "mode": "robust", "details": details})
        refuse_bad_wrenches(W)              # a NaN wrench fails the check: it is bad input, not an infeasible grasp
        r = checked_answer(problem, problem["A"], b, s, which, lam, value, ans.iterations, {}, ans.y, status=status)
        why = None if grasp.rank == 6 else unbalanced_wrenches(grasp, W)[1]
        if why:
            r.update(success=False, status="infeasible", message=why, reason=why)
        return OptResult(success=r["success"], status=r["status"], message=r["message"], reason=r["reason"],
                         lam=lam, value=value, F=F, tau=tau, binding=r["binding"],
                         iterations=ans.iterations, time=time.perf_counter() - t0, solver="lp", objective="margin",
                         distance=self.distance, pyramid=self.pyramid, mode="robust", details=details)

    def checked_forces(self, grasp, GW, lam, value, s, s_positive):
        """Every vertex's forces and torques, and the test of :func:`~kdh_kb.optimization.check.stacked_check`.

        Parameters
        ----------
        grasp : models.grasp.Grasp of the step (its H rows are already in place: :meth:`rows`)
        GW : (k, m) array, ``G* w_q`` of the k distinct wrenches
        lam : (ndim,) array, the solver's lambda
        value : float, the solver's margin
        s : (r,) array, the rows' scales
        s_positive : bool, every scale is known to be positive

        Returns
        -------
        (F (K, m) array, tau (K, n_joints) array, (res (r,) array, d (r,) array) or None)
            the forces and torques of every vertex, and each row's residual at its worst vertex and its
            distance when the forces pass (None: for ``check_forces`` to decide and word)
        """
        inv = self.wrenches.inv
        if self.checked is not None:
            F, tau = np.empty((len(inv), self.m)), np.empty((len(inv), grasp.D.shape[0]))
            res, d = np.empty(len(s)), np.empty(len(s))
            ok = self.checked(grasp.N, lam, GW, self.wrenches.W_d, grasp.G, grasp.D, self.H, self.g, self.u, s,
                              inv, value, VALUE_RTOL, EQ_RTOL, F, tau, res, d)
            return F, tau, (res, d) if ok else None
        np.subtract(np.dot(grasp.N, lam), GW, self.F_d)   # f_k = N lambda - G* w_k
        P = self.stacked_product(grasp, self.X)
        P_K = P.take(inv, axis=0)                          # every vertex's row: its distinct wrench's
        words = stacked_check(P, s, value, VALUE_RTOL * max([abs(value), *map(abs, lam.tolist())]), s_positive)
        return P_K[:, self.F_columns], P_K[:, self.tau_columns], words

    def stacked_product(self, grasp, X):
        """``X S^T`` with ``S = [G I 0; H 0 -g; u 0 0; D 0 0; I 0 0]`` for the step's grasp.

        Parameters
        ----------
        grasp : models.grasp.Grasp of the step (its H rows are already in place: :meth:`rows`)
        X : (k, m + 7) array, ``[f_k, w_k, 1]`` of k vertices (:func:`force_wrench_rows`)

        Returns
        -------
        (k, 7 + r + n_joints + m) array
            per vertex: ``G f_k + w_k``, ``H f_k - g``, ``u . f_k``, ``D f_k`` and ``f_k``
        """
        self.G_block[...] = grasp.G
        self.D_block[...] = grasp.D
        return X @ self.stacked.T
