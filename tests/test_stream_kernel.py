"""The stream's two kernels make and check the forces alike: the compiled one (numba, the fast extra) gives the
numpy path's answers, its forces to round-off and every vertex's bit for bit its distinct wrench's, decides as
the stacked check on every force, and rejects what check_forces rejects (an unbalanced vertex, one row broken
at one vertex only, a margin off the solver's, NaN); without numba the numpy path runs and "numba" is refused
in words."""
import importlib.util

import numpy as np
import pytest
from conftest import PEG, TASKS

from kdh_kb.bench.optimize import peg_stream
from kdh_kb.errors import KdhError
from kdh_kb.io.taskfile import load_task
from kdh_kb.optimization.check import EQ_RTOL, check_forces, stacked_check
from kdh_kb.optimization.optimize import optimize
from kdh_kb.optimization.result import VALUE_RTOL, LazyOptResult
from kdh_kb.optimization.stream import MarginStream, force_wrench_rows

HAS_NUMBA = importlib.util.find_spec("numba") is not None
needs_numba = pytest.mark.skipif(not HAS_NUMBA, reason="the compiled stream kernel is in the fast extra (numba)")
KERNEL_PARAMS = ["numpy", pytest.param("numba", marks=needs_numba)]
TASK_FILES = sorted(p for p in TASKS.glob("*.yaml") if not p.name.startswith("sweep_"))
EPS = np.finfo(float).eps


def round_off(*terms):
    """Eight ulps of the size of a sum's terms: what two summation orders of the same sum may differ by."""
    return 8 * EPS * sum(terms)


def test_an_unknown_kernel_or_a_missing_numba_is_said_in_words(monkeypatch):
    """An unknown kernel is refused naming the choices; without numba, "numba" says what to install and "auto"
    runs the numpy path (and says so in the answer's details), as the default does."""
    task = load_task(PEG)
    g, W = task.grasp, task.force_area.vertices
    with pytest.raises(KdhError, match="kernel must be one of auto, numpy, numba; got 'c'"):
        MarginStream(g, kernel="c")
    find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "numba" else find_spec(name, *a))
    with pytest.raises(KdhError, match=r'needs numba: pip install "kdh_kb\[fast\]"'):
        MarginStream(g, kernel="numba")
    stream = MarginStream(g, kernel="auto")
    r = stream.solve(g, W)
    assert stream.kernel == "numpy" and r.details["kernel"] == "numpy" and r.success
    assert MarginStream(g).checked is None


@needs_numba
def test_auto_runs_the_compiled_kernel_where_numba_is_installed_and_numpy_is_the_default():
    g = load_task(PEG).grasp
    assert MarginStream(g, kernel="auto").kernel == MarginStream(g, kernel="numba").kernel == "numba"
    assert MarginStream(g).kernel == "numpy"


@needs_numba
@pytest.mark.parametrize("path", TASK_FILES, ids=lambda p: p.stem)
def test_the_compiled_kernel_gives_the_numpy_path_s_answers_along_a_motion(path):
    """Every bundled task moved through the peg's tolerance box: the same lambda, margin, verdict, binding rows
    and words from both kernels; forces and torques to round-off; every vertex's forces and torques bit for
    bit its distinct wrench's; the forces reported are those check_forces passes, the torques D f."""
    task = load_task(path)
    W = task.force_area.vertices
    fast, slow = MarginStream(task.grasp, kernel="numba"), MarginStream(task.grasp, kernel="numpy")
    for g in [task.grasp] + peg_stream(task, 6):
        a, b = fast.solve(g, W), slow.solve(g, W)
        assert (a.details["kernel"], b.details["kernel"]) == ("numba", "numpy")
        assert np.array_equal(a.lam, b.lam) and a.value == b.value        # the same rows, the same solver
        assert (a.success, a.status, isinstance(a, LazyOptResult)) == (b.success, b.status,
                                                                      isinstance(b, LazyOptResult))
        size_F = np.abs(g.N) @ np.abs(a.lam) + np.abs(W @ g.G_pinv.T)
        assert (np.abs(a.F - b.F) <= round_off(size_F)).all()
        assert (np.abs(a.tau - b.tau) <= round_off(np.abs(b.F) @ np.abs(g.D.T), size_F @ np.abs(g.D.T))).all()
        assert (np.abs(a.tau - a.F @ g.D.T) <= round_off(np.abs(a.F) @ np.abs(g.D.T))).all()
        first, inv = fast.wrenches.first, fast.wrenches.inv
        assert np.array_equal(a.F, a.F[first][inv]) and np.array_equal(a.tau, a.tau[first][inv])
        assert check_forces(g, W, a.F, fast.cs, H=fast.H).ok == a.success
        rows = [(e["row"], e["vertex"], e["constraint"]) for e in a.binding]
        assert rows == [(e["row"], e["vertex"], e["constraint"]) for e in b.binding] and a.message == b.message


def peg_case():
    """The peg's optimum: its grasp, wrenches, answer, a numpy stream with the step's rows, and the scales."""
    task = load_task(PEG)
    g, W = task.grasp, task.force_area.vertices
    ref = optimize(g, W)
    stream = MarginStream(g, kernel="numpy")
    _, _, s, _ = stream.rows(g, W)
    return g, W, ref, stream, s


def compiled_check(stream, g, F, W, s, lam, value):
    """The compiled test on forces F (K, m) against W (K, 6) (each vertex its own wrench): (res, d) or None."""
    from kdh_kb.optimization.stream_numba import forces_pass

    res, d = np.empty(len(s)), np.empty(len(s))
    ok = forces_pass(np.ascontiguousarray(F), np.ascontiguousarray(W), g.G, stream.H, stream.g, stream.u, s,
                     np.asarray(lam, float), float(value), VALUE_RTOL, EQ_RTOL, res, d)
    return (res, d) if ok else None


def numpy_check(stream, g, F, W, s, lam, value):
    """The numpy path's test (the stacked product, then ``stacked_check``) with the stream's tolerance."""
    tol = VALUE_RTOL * max([abs(value), *map(abs, np.asarray(lam).tolist())])
    return stacked_check(stream.stacked_product(g, force_wrench_rows(F, W)), s, value, tol)


@needs_numba
def test_the_compiled_check_decides_as_the_stacked_check_on_every_force():
    """The peg's optimal forces, one vertex's force moved along 300 random directions by 1e-15 to 1e-3 of its
    size (across the equilibrium tolerance): the two kernels decide alike every time, their rows' residuals
    agree to round-off, and whatever passes, check_forces passes."""
    g, W, ref, stream, s = peg_case()
    rng = np.random.default_rng(11)
    decided = {True: 0, False: 0}
    for size in np.logspace(-15, -3, 300):
        F = ref.F.copy()
        k = rng.integers(len(W))
        F[k] += size * np.abs(F[k]).max() * rng.standard_normal(g.m)
        value = float((((stream.H @ F.T).min(axis=1) - stream.g) / s).min())      # the margin of these forces
        fast, slow = compiled_check(stream, g, F, W, s, ref.lam, value), numpy_check(stream, g, F, W, s, ref.lam, value)
        assert (fast is None) == (slow is None)
        decided[fast is not None] += 1
        if fast is not None:
            assert check_forces(g, W, F, stream.cs, H=stream.H).ok
            size_rows = np.abs(stream.H) @ np.abs(F).max(axis=0) + np.abs(stream.g)
            assert (np.abs(fast[0] - slow[0]) <= round_off(size_rows)).all()
            assert (np.abs(fast[1] - slow[1]) <= round_off(size_rows) / s + 4 * EPS * np.abs(slow[1])).all()
        if np.abs(F @ g.G.T + W).max() > EQ_RTOL * np.abs(F).max():
            assert fast is None
    assert decided[True] > 50 and decided[False] > 50


def one_row_broken_at_one_vertex(g, stream, F, k):
    """F with vertex k's force moved along an internal force (still balanced) just far enough to break the row
    that breaks first, by 1e-6 of its slack: (forces, the row); every other row and vertex still holds."""
    n = g.N[:, 0]
    Hn, slack = stream.H @ n, stream.H @ F[k] - stream.g
    t = np.where(Hn < 0, slack / np.where(Hn < 0, -Hn, 1.0), np.inf)
    j = int(np.argmin(t))
    out = F.copy()
    out[k] += t[j] * (1 + 1e-6) * n
    return out, j


@needs_numba
def test_the_compiled_check_rejects_what_check_forces_rejects():
    """Each of these fails the compiled test, the numpy path's test and, where it is a fault of the forces,
    check_forces: a vertex that does not balance by 1e-6 of its force, one row broken at one vertex only by
    1e-6 of its slack, a margin 1e-5 off the solver's, a NaN force, a NaN margin, a scale of 0."""
    g, W, ref, stream, s = peg_case()
    assert compiled_check(stream, g, ref.F, W, s, ref.lam, ref.value) is not None
    assert numpy_check(stream, g, ref.F, W, s, ref.lam, ref.value) is not None
    unbalanced = ref.F.copy()
    unbalanced[7] += 1e-6 * np.abs(ref.F[7]).max() * g.G[0]          # G G[0] != 0: a net force along x
    broken, j = one_row_broken_at_one_vertex(g, stream, ref.F, 5)
    R = stream.H @ broken.T - stream.g[:, None]
    assert R[j, 5] < 0 and np.delete(R, 5, axis=1).min() >= 0 and np.delete(R[:, 5], j).min() >= 0
    nan = ref.F.copy()
    nan[3, 4] = np.nan
    faults = {"do not balance vertex 7": unbalanced, "the worst: vertex 5": broken, "not all finite": nan}
    for words, F in faults.items():
        full = check_forces(g, W, F, stream.cs, H=stream.H)
        assert not full.ok and words in full.reason
        assert compiled_check(stream, g, F, W, s, ref.lam, ref.value) is None
        assert numpy_check(stream, g, F, W, s, ref.lam, ref.value) is None
    s_zero = s.copy()
    s_zero[2] = 0.0
    for F, scales, value in ((ref.F, s, ref.value * (1 + 1e-5)), (ref.F, s, np.nan), (ref.F, s_zero, ref.value)):
        assert compiled_check(stream, g, F, W, scales, ref.lam, value) is None
        assert numpy_check(stream, g, F, W, scales, ref.lam, value) is None


@pytest.mark.parametrize("kernel", KERNEL_PARAMS)
def test_a_solver_that_answers_nan_never_passes(kernel):
    """A solver whose lambda is NaN (its margin as it was): the forces are NaN, neither kernel passes them, and
    the answer fails the check in words."""
    import dataclasses

    task = load_task(PEG)
    g, W = task.grasp, task.force_area.vertices
    stream = MarginStream(g, kernel=kernel)
    solve = stream.solver.solve
    stream.solver.solve = lambda A, b, s: dataclasses.replace(solve(A, b, s), lam=np.full(g.ndim, np.nan))
    r = stream.solve(g, W)
    assert not isinstance(r, LazyOptResult) and not r.success and r.status == "failed check"
    assert np.isnan(r.F).all() and "the contact forces are not all finite numbers" in r.message


def test_the_bench_says_which_kernel_ran_and_times_both_where_numba_is_installed():
    """The bench's stream is kernel="auto"; where that is numba, the numpy kernel is timed in the same rounds,
    and every stream row names its kernel, the numpy row against the same bare solve."""
    from kdh_kb.bench.optimize import stream_rows, stream_steps

    task = load_task(PEG)
    steps, stream = stream_steps(task, peg_stream(task, 2), True)
    assert stream.kernel == ("numba" if HAS_NUMBA else "numpy")
    assert ("stream numpy" in steps) == HAS_NUMBA and {"stream", "bare", "highs", "words"} <= set(steps)
    t = {f"{kind} {name}": 1e-6 * (i + 1) for kind in ("lex", "vertex")
         for i, name in enumerate(("bare", "stream", "highs", "stream numpy"))}
    t["lex words"] = 5e-6
    rows = stream_rows(t, "numba")
    numpy_rows = [r for r in rows if "numpy kernel" in r["what"]]
    assert len(numpy_rows) == 2 and all(r["ratio"] == 4.0 for r in numpy_rows)
    assert all("numba kernel" in r["what"] for r in rows if "MarginStream.solve," in r["what"] and r not in numpy_rows)
    del t["lex stream numpy"], t["vertex stream numpy"]
    rows = stream_rows(t, "numpy")
    assert not [r for r in rows if "numba" in r["what"]] and sum("numpy kernel" in r["what"] for r in rows) == 4


@pytest.mark.parametrize("kernel", KERNEL_PARAMS)
def test_a_wrench_that_is_not_a_finite_six_vector_is_refused_in_words_and_the_stream_goes_on(kernel):
    """A NaN or infinite wrench is bad input, as optimize() says, not an infeasible grasp: the stream names the
    first bad vertex (it looks only when a step fails, and a NaN fails every step); the next good W is solved."""
    task = load_task(PEG)
    g, W = task.grasp, task.force_area.vertices
    stream = MarginStream(g, kernel=kernel)
    ref = optimize(g, W)
    for bad, words in ((np.nan, "vertex 3 is \\[0.0, 0.0, nan"), (np.inf, "vertex 3 is \\[0.0, 0.0, inf")):
        W_bad = W.copy()
        W_bad[3, 2] = bad
        with pytest.raises(KdhError, match=f"external wrenches must be finite 6-vectors: {words}"):
            stream.solve(g, W_bad)
        with pytest.raises(KdhError, match="external wrenches must be finite 6-vectors"):
            optimize(g, W_bad)
    with pytest.raises(KdhError, match=r"finite 6-vectors, got shape \(3, 5\)"):
        stream.solve(g, np.zeros((3, 5)))
    again = stream.solve(g, W)              # optimize()'s lambda, to the stream tests' round-off
    assert again.success and np.abs(again.lam - ref.lam).max() < 1e-9 * np.abs(ref.lam).max()


@needs_numba
def test_the_compiled_check_fails_an_infinite_distance_and_no_vertices_at_all():
    """A row whose residual and scale are both infinite has a NaN distance (inf / inf), which min() would drop:
    it fails, as in the stacked check; so does a check of no vertices."""
    from kdh_kb.optimization.stream_numba import forces_pass

    task = load_task(PEG)
    g, W = task.grasp, task.force_area.vertices
    stream = MarginStream(g, kernel="numba")
    ref = stream.solve(g, W)
    F, s = ref.F, stream.rows(g, W)[2]
    assert compiled_check(stream, g, F, W, s, ref.lam, ref.value) is not None
    H_saved = stream.H.copy()
    try:
        stream.H[0, np.flatnonzero(stream.H[0])[0]] = np.inf * np.sign(F[0, np.flatnonzero(stream.H[0])[0]])
        s_inf = s.copy()
        s_inf[0] = np.inf
        assert compiled_check(stream, g, F, W, s_inf, ref.lam, ref.value) is None
    finally:
        stream.H[...] = H_saved
    res, d = np.empty(len(s)), np.empty(len(s))
    empty = np.zeros((0, F.shape[1]))
    assert not forces_pass(empty, np.zeros((0, 6)), g.G, stream.H, stream.g, stream.u, s, ref.lam, ref.value,
                           VALUE_RTOL, EQ_RTOL, res, d)


@needs_numba
def test_auto_falls_back_to_numpy_when_numba_cannot_load_the_kernel(monkeypatch):
    """numba installed but unusable (no writable cache location raises at import): "auto" runs the numpy path,
    "numba" says what to do."""
    import sys

    import kdh_kb.optimization.stream as stream_module

    monkeypatch.setitem(sys.modules, "kdh_kb.optimization.stream_numba", None)      # the import fails
    assert stream_module.stream_kernel("auto") == ("numpy", None)
    with pytest.raises(KdhError, match="could not be loaded .*NUMBA_CACHE_DIR"):
        stream_module.stream_kernel("numba")
