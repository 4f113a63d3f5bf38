"""The stream and the dispatch give one answer: MarginStream's lambda is optimize()'s (the lexicographic
max-min point) on every bundled task and along a motion, from HiGHS and from the warm active sets alike,
with the same binding rows and words; the lexicographic point is checked against random other points, a
stale active set is never taken, and the stream's own check of the forces rejects what check_forces does."""
import dataclasses
import pickle

import numpy as np
import pytest
from conftest import PEG, TASKS

from kdh_kb.bench.optimize import peg_stream
from kdh_kb.errors import KdhError
from kdh_kb.io.taskfile import load_task
from kdh_kb.motion.step_forces import ForceSolver
from kdh_kb.optimization.check import EQ_RTOL, check_forces, stacked_check
from kdh_kb.optimization.constraints import constraint_system, lambda_system, margins, robust_rhs, row_scales
from kdh_kb.optimization.lexicographic import MarginSolver, stage_kkt_point
from kdh_kb.optimization.optimize import BACKENDS, SOLVERS, checked_answer, optimize, register_solver
from kdh_kb.optimization.result import LazyOptResult
from kdh_kb.optimization.stream import MarginStream, force_wrench_rows
from tests.test_stream_kernel import KERNEL_PARAMS

TASK_FILES = sorted(p for p in TASKS.glob("*.yaml") if not p.name.startswith("sweep_"))


def rows_of(grasp, W):
    cs = constraint_system(grasp)
    A, B = lambda_system(grasp, W, cs)
    b, _ = robust_rhs(B)
    return A, b, row_scales(A, b, "geometric", cs.H)


def relative_gap(lam, ref):
    return float(np.abs(np.asarray(lam) - ref).max() / max(1.0, np.abs(ref).max()))


@pytest.mark.parametrize("kernel", KERNEL_PARAMS)
@pytest.mark.parametrize("path", TASK_FILES, ids=lambda p: p.stem)
def test_stream_gives_the_lambda_of_optimize_on_every_bundled_task(path, kernel):
    """Cold (HiGHS) and warm (the active sets of the first solve), with either kernel: the same lambda as
    optimize(), the same margin, the same verdict; and the held rows fix lambda, so it is the unique
    lexicographic point."""
    task = load_task(path)
    g, W = task.grasp, task.force_area.vertices
    ref = optimize(g, W)
    stream = MarginStream(g, kernel=kernel)
    cold, warm = stream.solve(g, W), stream.solve(g, W)
    assert not cold.details["warm"] and warm.details["warm"]
    assert stream.solver.last.pinned
    for r in (cold, warm):
        assert relative_gap(r.lam, ref.lam) < 1e-9
        assert r.value == pytest.approx(ref.value, rel=1e-9)
        assert (r.success, r.status) == (ref.success, ref.status)
        assert np.allclose(r.F, ref.F, rtol=0, atol=1e-9 * max(1.0, np.abs(ref.F).max()))
        assert np.allclose(r.tau, ref.tau, rtol=0, atol=1e-9 * max(1.0, np.abs(ref.tau).max(initial=0.0)))
        assert_same_words(r, ref)


def assert_same_words(r, ref):
    """The same binding rows (row, vertex, constraint; slack to rounding), message and reason as optimize()'s;
    a passing stream answer makes its rows and words only when they are read."""
    if isinstance(r, LazyOptResult):
        assert r.success and "binding" not in vars(r) and "message" not in vars(r)
    rows = [(e["row"], e["vertex"], e["contact"], e["constraint"]) for e in r.binding]
    assert rows == [(e["row"], e["vertex"], e["contact"], e["constraint"]) for e in ref.binding]
    scale = max(1.0, abs(ref.value)) * 1e-9
    for e, e_ref in zip(r.binding, ref.binding):
        assert e["slack"] == pytest.approx(e_ref["slack"], abs=scale * 1e3) and e["kind"] == e_ref["kind"]
    assert (r.message, r.reason) == (ref.message, ref.reason)


@pytest.mark.parametrize("name", ["peg_in_hole", "four_finger_box", "peg_mixed_contacts", "bare_box_mixed"])
def test_stream_follows_optimize_along_a_motion(name):
    """The object moved through the peg's tolerance box: every step's lambda equals a fresh optimize() of that
    grasp, most steps without HiGHS (1 to 7 lexicographic stages, hands and bare contacts, P / PF / SF)."""
    task = load_task(TASKS / f"{name}.yaml")
    W = task.force_area.vertices
    warm, highs = MarginStream(task.grasp), MarginStream(task.grasp, warm=False)
    for g in peg_stream(task, 12):
        ref = optimize(g, W)
        for st in (warm, highs):
            r = st.solve(g, W)
            assert relative_gap(r.lam, ref.lam) < 1e-9 and r.success == ref.success
    assert warm.warm_hits >= 8 and highs.warm_hits == 0 and warm.solves == highs.solves == 12


def sorted_margins_below(d_other, d_best, tol):
    """True when the sorted distances d_other are lexicographically at most d_best's (to tol)."""
    for x, y in zip(np.sort(d_other), np.sort(d_best)):
        if x < y - tol:
            return True
        if x > y + tol:
            return False
    return True


def test_the_answer_is_the_lexicographic_max_min_point():
    """No other lambda (random points near it and far away, and the simplex's own vertex of the optimal face,
    whose margin is the same 879.05) has a lexicographically larger vector of sorted row distances."""
    task = load_task(PEG)
    g, W = task.grasp, task.force_area.vertices
    A, b, s = rows_of(g, W)
    lam = optimize(g, W).lam
    vertex = optimize(g, W, lexicographic=False).lam
    d_best = margins(A, b, s, lam)
    tol = 1e-9 * np.abs(lam).max()
    assert margins(A, b, s, vertex).min() == pytest.approx(d_best.min(), rel=1e-9)
    assert relative_gap(vertex, lam) > 1e-2          # the optimal face is more than a point on the peg
    rng = np.random.default_rng(3)
    others = [vertex, (vertex + lam) / 2]
    for scale in (1e-3, 1.0, 1e2, 1e3):
        others += list(lam + scale * rng.standard_normal((50, g.ndim)))
    for other in others:
        assert sorted_margins_below(margins(A, b, s, other), d_best, tol)


def test_a_stale_active_set_is_never_taken():
    """Box [2, 8] x [-1, 3] (the y rows bind first), then [2, 4] x [-1, 9] (the x rows do): the first box's
    active sets are no KKT point of the second, HiGHS solves it, and the answer is the new centre; a moved
    box keeps its active sets and is solved warm."""
    A = np.array([[1.0, 0], [-1, 0], [0, 1], [0, -1]])
    solver = MarginSolver()
    first = solver.solve(A, np.array([2.0, -8, -1, -3]), np.ones(4))
    assert np.allclose(first.lam, [5.0, 1.0])
    tall = solver.solve(A, np.array([2.0, -4, -1, -9]), np.ones(4))
    assert tall.warm_stages == 0 and tall.iterations > 0
    assert np.allclose(tall.lam, [3.0, 4.0], atol=1e-9) and np.allclose(tall.levels, [1.0, 5.0])
    moved = solver.solve(A, np.array([12.0, -14, -1, -9]), np.ones(4))   # [12, 14] x [-1, 9]
    assert moved.warm_stages == 2 and np.allclose(moved.lam, [13.0, 4.0], atol=1e-9)


def test_stage_kkt_point_accepts_only_an_optimum():
    """min -t s.t. x - t >= 0, -x - t >= -2 (t <= x <= 2 - t): optimum x = t = 1 on rows {0, 1}; rows {0, 2}
    (a row that bounds nothing useful) give a point with a negative multiplier or an infeasible row."""
    M = np.array([[1.0, -1.0], [-1.0, -1.0], [0.0, -1.0]])
    lo = np.array([0.0, -2.0, -5.0])
    c = np.array([0.0, -1.0])
    x, y = stage_kkt_point(M, lo, c, np.array([0, 1]))
    assert np.allclose(x, [1.0, 1.0]) and np.allclose(M.T @ y, c) and y.min() >= 0
    assert stage_kkt_point(M, lo, c, np.array([0, 2])) is None


def test_every_backend_is_in_the_one_registry(monkeypatch):
    """The four solvers are the registry's; a back-end added to it is dispatched to, and its answer is checked
    outside it like every other (lambda = 0 on the peg: the manipulation force alone breaks the pyramids)."""
    assert SOLVERS == tuple(BACKENDS) == ("lp", "socp", "hooke-jeeves", "parallel-hooke-jeeves")
    assert BACKENDS["hooke-jeeves"].objectives == ("margin",)
    assert set(BACKENDS["lp"].objectives) == {"margin", "min-max-normal", "min-sum-normal"}
    monkeypatch.setitem(BACKENDS, "zero", BACKENDS["lp"])
    register_solver("zero", ("margin",))(
        lambda problem, B, b, s, vertex, vertices: checked_answer(
            problem, problem["A"], b, s, vertex, np.zeros(problem["A"].shape[1]), 1.0, 0, {}, vertices=vertices))
    task = load_task(PEG)
    r = optimize(task.grasp, task.force_area.vertices, solver="zero")
    assert r.solver == "zero" and not r.success and r.status == "failed check" and np.all(r.lam == 0)
    with pytest.raises(KdhError, match="zero maximises the paper's margin"):
        optimize(task.grasp, task.force_area.vertices, solver="zero", objective="min-sum-normal")


def distinct(levels):
    """The stages' levels without repeats (a solver whose dual holds fewer rows repeats a level)."""
    return [t for k, t in enumerate(levels) if k == 0 or t > levels[k - 1] + 1e-9 * max(1.0, abs(t))]


def test_warm_stages_equal_fresh_solves_on_degenerate_problems():
    """240 problems whose rows are the 18 directions +-e_i and +-e_i +- e_j (so optimal faces are flats and
    the lexicographic point takes 1 to 4 stages), changed a little (the structure stays) or a lot (it
    changes): the solver that remembers its active sets ends where a fresh HiGHS solve does, every time."""
    import itertools

    dirs = [sign * np.eye(3)[i] for i in range(3) for sign in (1.0, -1.0)]
    dirs += [si * np.eye(3)[i] + sj * np.eye(3)[j] for i, j in itertools.combinations(range(3), 2)
             for si, sj in itertools.product((1.0, -1.0), repeat=2)]
    dirs = np.array(dirs)
    rng = np.random.default_rng(5)
    stages, warm_solves = [], 0
    for _ in range(40):
        A = dirs[rng.choice(len(dirs), 12, replace=False)]
        b = -rng.integers(1, 6, size=12).astype(float)
        s = np.linalg.norm(A, axis=1)
        solver = MarginSolver()
        for step in range(6):
            b_step = b + (rng.normal(scale=1e-3, size=12) if step % 3 else rng.integers(0, 2, size=12))
            warm, fresh = solver.solve(A, b_step, s), MarginSolver(warm=False).solve(A, b_step, s)
            assert warm.status == fresh.status == "optimal" and fresh.pinned
            assert relative_gap(warm.lam, fresh.lam) < 1e-9
            assert distinct(warm.levels) == pytest.approx(distinct(fresh.levels), rel=1e-9, abs=1e-9)
            stages.append(len(fresh.levels))
            warm_solves += warm.warm_stages == len(warm.levels)
    assert set(stages) == {1, 2, 3, 4} and warm_solves > 50


def peg_answer():
    task = load_task(PEG)
    return task.grasp, task.force_area.vertices, optimize(task.grasp, task.force_area.vertices)


def test_the_lazy_answer_reads_pickles_and_prints_as_a_plain_one():
    """The binding rows and message of a passing stream answer are made once, on first reading, kept, and
    survive pickling (batch results cross processes) and dataclass printing."""
    g, W, ref = peg_answer()
    r = MarginStream(g).solve(g, W)
    assert isinstance(r, LazyOptResult) and "binding" not in vars(r)
    back = pickle.loads(pickle.dumps(r))
    assert back.binding == r.binding and back.message == ref.message and "binding" in vars(r)
    assert "margin 879.051" in repr(r) and dataclasses.asdict(r)["message"] == ref.message


def corrupted(stream, change):
    """The stream's solver with its answer changed by ``change(answer) -> answer`` (a solver that lies)."""
    solve = stream.solver.solve

    def lying(A, b, s):
        return change(solve(A, b, s))
    stream.solver.solve = lying
    return stream


@pytest.mark.parametrize("kernel", KERNEL_PARAMS)
def test_a_wrong_lambda_or_margin_fails_the_stream_s_check(kernel):
    """The check outside the solver decides: lambda = 0 claimed with the optimum's margin (the manipulation
    forces alone break the pyramids), and the right lambda with a margin 1 mN too high, both fail the check
    with words; the stream's fast check passes neither."""
    g, W, ref = peg_answer()
    zero = corrupted(MarginStream(g, kernel=kernel), lambda a: dataclasses.replace(a, lam=np.zeros_like(a.lam),
                                                                     x=np.r_[np.zeros_like(a.lam), a.x[-1]]))
    r = zero.solve(g, W)
    assert not isinstance(r, LazyOptResult) and not r.success and r.status == "failed check"
    assert "constraint(s) broken; the worst: vertex" in r.message and np.all(r.lam == 0)
    high = corrupted(MarginStream(g, kernel=kernel), lambda a: dataclasses.replace(a, x=a.x + np.eye(len(a.x))[-1]))
    r = high.solve(g, W)
    assert not r.success and r.status == "failed check"
    assert f"the solver's margin {ref.value + 1:.6g} disagrees with {ref.value:.6g} recomputed" in r.message


@pytest.mark.parametrize("kernel", KERNEL_PARAMS)
def test_forces_that_do_not_balance_fail_the_stream_s_check(kernel):
    """A grasp whose G* is off by 1e-6 (so f_p = -G* w does not balance w): the LP is solved on those rows,
    but the check of the forces finds the unbalanced vertex."""
    g, W, _ = peg_answer()
    stream = MarginStream(g, kernel=kernel)
    bad = object.__new__(type(g))
    bad.__dict__.update(vars(g), G_pinv=g.G_pinv * (1.0 + 1e-6))
    r = stream.solve(bad, W)
    assert not r.success and r.status == "failed check" and "do not balance vertex" in r.message


def test_the_stacked_check_passes_only_what_check_forces_passes():
    """The peg's optimal forces, then one vertex's force moved along each of 200 random directions by 1e-15
    to 1e-3 of its size (across the equilibrium tolerance): whatever the stacked check passes, check_forces
    passes; it rejects every force that breaks equilibrium by more than check_forces allows, and every broken
    row."""
    g, W, ref = peg_answer()
    stream = MarginStream(g)
    problem, b, s, _ = stream.rows(g, W)
    rng = np.random.default_rng(11)
    passed = rejected = 0
    for size in np.logspace(-15, -3, 200):
        F = ref.F.copy()
        k = rng.integers(len(W))
        F[k] += size * np.abs(F[k]).max() * rng.standard_normal(g.m)
        P = stream.stacked_product(g, force_wrench_rows(F, W))
        margin = float((P[:, 6:6 + len(s)].min(axis=0) / s).min())
        found = stacked_check(P, s, margin, 1e-9 * abs(margin))
        full = check_forces(g, W, F, stream.cs, H=stream.H)
        if found is not None:
            passed += 1
            assert full.ok and np.allclose(found[0], full.row_residual, rtol=0, atol=1e-9 * abs(ref.value))
        else:
            rejected += 1
        if full.equilibrium > EQ_RTOL * np.abs(F).max():
            assert found is None
    assert passed > 50 and rejected > 50
    broken = ref.F.copy()
    broken[5] += 100.0 * ref.value * g.N[:, 0]        # an internal force: still balanced, far out of the pyramids
    full = check_forces(g, W, broken, stream.cs, H=stream.H)
    assert not full.ok and "constraint(s) broken; the worst: vertex 5" in full.reason
    P = stream.stacked_product(g, force_wrench_rows(broken, W))
    assert stacked_check(P, s, ref.value, 1e-9 * ref.value) is None


def motion_grasps(task, steps):
    return [task.grasp] + peg_stream(task, steps)


@pytest.mark.parametrize("path", TASK_FILES, ids=lambda p: p.stem)
def test_the_motion_s_stream_serves_lexicographic_false_with_optimize_s_vertex(path):
    """``lexicographic: false`` asks for the first stage's vertex, which is not unique (the peg's optimal face
    is more than a point) and depends on where the simplex starts: the motion's stream solves each step
    from scratch and gives optimize()'s vertex exactly, step after step; ``lexicographic: true`` is served
    warm and gives optimize()'s point."""
    task = load_task(path)
    W = task.force_area.vertices
    for lexicographic in (False, True):
        forces = ForceSolver("optimizer", {"lexicographic": lexicographic})
        assert forces.streamed
        for g in motion_grasps(task, 5):
            ok, lam, F, tau, msg = forces.solve(g, W)
            ref = optimize(g, W, lexicographic=lexicographic)
            assert ok == ref.success and (msg == "") == ref.success
            assert relative_gap(lam, ref.lam) <= (0.0 if not lexicographic else 1e-9)
            assert forces.value == pytest.approx(ref.value, rel=1e-12)
        assert forces.stream.fresh == (not lexicographic)


def test_a_simulated_motion_with_lexicographic_false_keeps_optimize_s_vertex(monkeypatch):
    """The peg's first two motions (the approach, the guarded insertion until its sensor stops it: some 150
    steps) simulated with ``lexicographic: false``: every 10th step's lambda equals a fresh optimize() of
    that step's grasp, and no step went to optimize()."""
    from kdh_kb.api import simulate

    task = load_task(PEG)
    task = dataclasses.replace(task, optimizer=dataclasses.replace(task.optimizer, lexicographic=False),
                               motions=task.motions[:2])
    seen = []
    stream_solve = ForceSolver.stream_solve

    def recorded(self, grasp, W):
        r = stream_solve(self, grasp, W)
        seen.append((grasp, W.copy(), r.lam.copy()))
        return r
    monkeypatch.setattr(ForceSolver, "stream_solve", recorded)
    monkeypatch.setattr("kdh_kb.optimization.optimize.optimize", lambda *a, **k: pytest.fail("optimize() called"))
    simulate(task)
    assert len(seen) > 100
    monkeypatch.undo()
    for grasp, W, lam in seen[::10]:
        assert np.array_equal(lam, optimize(grasp, W, lexicographic=False).lam)


def test_the_scales_are_said_positive_only_when_every_one_is():
    """signed_row_scales' flag: True for the peg's rows and for the literal distance; False with a zero row of A
    (its scale is 0 or 1 by its right-hand side) and with a NaN row; the scales are row_scales' own.  Without the
    flag the stacked check tests the scales itself: a scale of 0 sends the answer to check_forces."""
    from kdh_kb.optimization.constraints import signed_row_scales

    g, W, ref = peg_answer()
    A, b, s = rows_of(g, W)
    for distance in ("geometric", "literal"):
        scales, positive = signed_row_scales(A, b, distance)
        assert positive and scales.min() > 0 and np.array_equal(scales, row_scales(A, b, distance))
    for bad in (0.0, np.nan):
        A_bad = A.copy()
        A_bad[3] = bad
        scales, positive = signed_row_scales(A_bad, b)
        assert not positive and np.array_equal(scales, row_scales(A_bad, b), equal_nan=True)
    stream = MarginStream(g)
    problem, b, s, _ = stream.rows(g, W)
    assert problem["s_positive"]
    P = stream.stacked_product(g, force_wrench_rows(ref.F, W))
    assert stacked_check(P, s, ref.value, 1e-9 * ref.value, True) is not None
    s[3] = 0.0
    assert stacked_check(P, s, ref.value, 1e-9 * ref.value) is None
