"""Each solver against an independent optimum: closed-form Chebyshev centres, scipy's linprog, polygonal
LPs around the exact cone, and Hooke-Jeeves against the exact LP (its gap measured, never hidden)."""
import numpy as np
import pytest
from conftest import PEG, TASKS
from scipy.optimize import linprog

from kdh_kb.io.taskfile import load_task
from kdh_kb.optimization.constraints import (
    constraint_system,
    lambda_system,
    margin,
    robust_rhs,
    row_scales,
)
from kdh_kb.optimization.hooke_jeeves import exploratory_move, hooke_jeeves
from kdh_kb.optimization.lp import HighsLP, margin_lp
from kdh_kb.optimization.optimize import optimize
from kdh_kb.optimization.parallel_search import parallel_hooke_jeeves, regions

RNG = np.random.default_rng(11)


def chebyshev_lp(A, b):
    s = np.linalg.norm(A, axis=1)
    status, x, y, it = margin_lp(A, b, s).solve()
    assert status == "optimal"
    return x[:-1], x[-1]


def test_chebyshev_centre_of_a_box_and_of_a_3_4_5_triangle():
    # box [2, 8] x [-1, 3]: the largest ball has radius 2 (the short side / 2), centre x anywhere in [4, 6]
    A = np.array([[1.0, 0], [-1, 0], [0, 1], [0, -1]])
    b = np.array([2.0, -8, -1, -3])
    lam, r = chebyshev_lp(A, b)
    assert r == pytest.approx(2.0, abs=1e-9) and lam[1] == pytest.approx(1.0, abs=1e-9)
    assert 4 - 1e-9 <= lam[0] <= 6 + 1e-9
    # right triangle with legs 3 and 4 at the origin: incentre (1, 1), inradius (3 + 4 - 5) / 2 = 1
    A = np.array([[1.0, 0], [0, 1], [-4, -3]])        # x >= 0, y >= 0, 4x + 3y <= 12
    b = np.array([0.0, 0, -12])
    lam, r = chebyshev_lp(A, b)
    assert r == pytest.approx(1.0, abs=1e-9) and np.allclose(lam, [1.0, 1.0], atol=1e-9)
    # scaled rows do not change the geometric answer, they do change the literal one
    A2, b2 = A * np.array([[10.0], [1.0], [0.1]]), b * np.array([10.0, 1.0, 0.1])
    lam2, r2 = chebyshev_lp(A2, b2)
    assert r2 == pytest.approx(1.0, abs=1e-9)
    _, x, _, _ = margin_lp(A2, b2, np.ones(3)).solve()
    assert x[-1] != pytest.approx(1.0, abs=1e-3)


def test_margin_lp_matches_linprog_on_random_problems():
    for _ in range(30):
        n, r = RNG.integers(1, 6), RNG.integers(8, 40)
        A = RNG.normal(size=(r, n))
        b = RNG.normal(size=r) - 1.0
        s = np.abs(RNG.normal(size=r)) + 0.1
        M = np.hstack([A, -s[:, None]])
        c = np.r_[np.zeros(n), -1.0]
        ref = linprog(c, A_ub=-M, b_ub=-b, bounds=(None, None), method="highs")
        status, x, y, it = margin_lp(A, b, s).solve()
        if ref.status == 3:
            assert status == "unbounded"
            continue
        assert ref.status == 0 and status == "optimal"
        assert x[-1] == pytest.approx(-ref.fun, rel=1e-9, abs=1e-9)
        assert np.all(M @ x >= b - 1e-9)


def test_highs_resolves_equal_fresh_solves():
    """set_rhs and set_matrix (warm basis) give the same optimum as a model built from scratch."""
    n, r = 3, 30
    A = RNG.normal(size=(r, n))
    s = np.linalg.norm(A, axis=1)
    lp = margin_lp(A, -np.abs(RNG.normal(size=r)), s)
    lp.solve()
    for _ in range(20):
        b = -np.abs(RNG.normal(size=r)) + 0.1 * RNG.normal(size=r)
        lp.set_rhs(b)                               # the model's matrix is A (it is reset below)
        got = lp.solve()[1][-1]
        assert got == pytest.approx(margin_lp(A, b, s).solve()[1][-1], abs=1e-10)
        A2 = A + 0.05 * RNG.normal(size=A.shape)
        M2 = np.hstack([A2, -np.linalg.norm(A2, axis=1)[:, None]])
        lp.set_matrix(M2, b)
        got = lp.solve()[1][-1]
        assert got == pytest.approx(margin_lp(A2, b, np.linalg.norm(A2, axis=1)).solve()[1][-1], abs=1e-10)
        lp.set_matrix(np.hstack([A, -s[:, None]]))


def test_highs_lp_general_form_against_linprog():
    """HighsLP itself: min c x, M x >= lo, bounded columns."""
    M = RNG.normal(size=(12, 4))
    lo = -np.abs(RNG.normal(size=12))
    c = RNG.normal(size=4)
    status, x, y, it = HighsLP(M, lo, c, x_lower=-np.ones(4), x_upper=np.ones(4)).solve()
    ref = linprog(c, A_ub=-M, b_ub=-lo, bounds=[(-1, 1)] * 4, method="highs")
    assert status == "optimal" and c @ x == pytest.approx(ref.fun, abs=1e-9)


# ---------------------------------------------------------------------------------------------------
def test_hooke_jeeves_finds_a_smooth_maximum_from_far_away():
    f = lambda x: -((x[0] - 3.0) ** 2 + 10 * (x[1] + 1.0) ** 2 + (x[2] - 0.5) ** 2)  # noqa: E731
    r = hooke_jeeves(f, [40.0, -30.0, 12.0], step=2.0, tol=1e-10)
    assert np.allclose(r.x, [3.0, -1.0, 0.5], atol=1e-6) and r.reason == "step below tolerance"


def test_exploratory_move_is_coordinate_wise_and_keeps_only_improvements():
    f = lambda x: -abs(x[0] - 1.0) - abs(x[1] + 1.0)  # noqa: E731
    x, fx, n = exploratory_move(f, np.zeros(2), f(np.zeros(2)), 1.0)
    assert np.allclose(x, [1.0, -1.0]) and n == 3       # +x improves (1 evaluation); +y fails, -y improves
    x, fx2, n = exploratory_move(f, x, fx, 0.5)
    assert np.allclose(x, [1.0, -1.0]) and n == 4 and fx2 == fx   # nothing improves: all four tried


def test_hooke_jeeves_pattern_moves_accelerate():
    """On a linear ramp the pattern move doubles the stride: far fewer exploratory moves than plain steps."""
    f = lambda x: min(x[0] + x[1], 1000.0)  # noqa: E731
    r = hooke_jeeves(f, [0.0, 0.0], step=1.0, tol=1e-3)
    assert r.value == pytest.approx(1000.0) and r.iterations < 60    # coordinate steps of 1 would need 500+


def test_hooke_jeeves_from_an_infeasible_start_against_the_lp_on_the_peg():
    """The paper's method reaches the exact optimum's neighbourhood; the gap to the LP is measured and bounded
    by the LP (the LP is the optimum: Hooke-Jeeves can never beat it)."""
    t = load_task(PEG)
    g, W = t.grasp, t.force_area.vertices
    cs = constraint_system(g)
    A, B = lambda_system(g, W, cs)
    b, _ = robust_rhs(B)
    s = row_scales(A, b)
    assert margin(A, b, s, np.zeros(3)) < 0          # lambda = 0: the start is infeasible
    exact = optimize(g, W, solver="lp")
    hj = optimize(g, W, solver="hooke-jeeves")
    assert hj.value <= exact.value + 1e-9 * exact.value
    assert hj.value == pytest.approx(float(margin(A, b, s, hj.lam)), rel=1e-12)   # the value is the lambda's
    gap = exact.value - hj.value
    print(f"peg: LP margin {exact.value:.6f}, Hooke-Jeeves {hj.value:.6f}, gap {gap:.3g} mN")
    assert hj.success


def test_hooke_jeeves_gap_on_random_max_min_problems_is_measured():
    """100 starts on random Chebyshev problems: Hooke-Jeeves never beats the LP and its value is its lambda's;
    the fraction that stalls on a kink more than 1e-3 below it is measured and printed, not asserted
    (`kdh-plan bench --case hooke-jeeves-gap` reports it with the default budget)."""
    stalled, budget, n = 0, 0, 0
    for _ in range(5):
        A = RNG.normal(size=(14, 3))
        b = RNG.normal(size=14) - 2.0
        s = np.linalg.norm(A, axis=1)
        status, x, _, _ = margin_lp(A, b, s).solve()
        if status != "optimal":
            continue
        for x0 in RNG.normal(scale=5.0, size=(20, 3)):
            r = hooke_jeeves(lambda lam, A=A, b=b, s=s: float(margin(A, b, s, lam)), x0,
                             step=1.0, tol=1e-9, max_iter=1000)
            assert r.value <= x[-1] + 1e-9
            assert r.value == float(margin(A, b, s, r.x))
            stalled += r.value < x[-1] - 1e-3
            budget += r.reason == "iteration budget spent"
            n += 1
    print(f"Hooke-Jeeves ended more than 1e-3 below the LP in {stalled} of {n} starts "
          f"({budget} spent their budget of 1000 moves creeping along a kink)")
    assert n >= 60


def test_parallel_search_regions_and_processes():
    cells = regions(np.zeros(3), 2.0, 3)
    assert len(cells) == 8
    lo = np.array([c[0] for c in cells])
    hi = np.array([c[1] for c in cells])
    assert np.all(hi - lo == 2.0)                  # each axis halved
    assert np.prod(hi - lo, axis=1).sum() == pytest.approx(4.0 ** 3)   # the cells tile the box
    A = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    b = np.array([-1.0, -1, -2, -2, -3, -3])         # box [-1,1] x [-2,2] x [-3,3]: radius 1
    s = np.ones(6)
    one = parallel_hooke_jeeves(A, b, s, center=np.zeros(3), half_width=10.0, starts=8, workers=1, seed=3)
    two = parallel_hooke_jeeves(A, b, s, center=np.zeros(3), half_width=10.0, starts=8, workers=2, seed=3)
    assert one["value"] == two["value"] and np.array_equal(one["x"], two["x"])   # same seeds, same answer
    assert one["value"] == pytest.approx(1.0, abs=1e-6) and one["regions"] == 8 and two["workers"] == 2


# ---------------------------------------------------------------------------------------------------
def polygon_lp(grasp, W, sides, inscribed, torque_limits=True):
    """Independent force-distance LP with an n-gon for every friction cone (scipy linprog, not our rows):
    inscribed n-gon (mu cos(pi/n)) inside the cone, circumscribed n-gon (mu) around it."""
    cs = constraint_system(grasp, torque_limits=torque_limits)
    keep = [i for i, lab in enumerate(cs.labels) if not lab["constraint"].startswith("friction ")]
    rows, rhs = [cs.H[keep]], [cs.g[keep]]
    for c, sl in zip(grasp.contacts, grasp.slices):
        if c.model == "P":
            continue
        mu = c.mu_t * (np.cos(np.pi / sides) if inscribed else 1.0)
        for th in np.arange(sides) * 2 * np.pi / sides:
            row = np.zeros(grasp.m)                 # mu (-f_z) - (cos, sin) . f_t >= 0
            row[sl.start:sl.start + 3] = [-np.cos(th), -np.sin(th), -mu]
            rows.append(row[None, :])
            rhs.append([0.0])
    H, g = np.vstack(rows), np.concatenate(rhs)
    A = H @ grasp.N
    B = g[None, :] - grasp.manipulation_force(W) @ H.T
    b = B.max(axis=0)
    s = np.linalg.norm(H, axis=1)
    M = np.hstack([A, -s[:, None]])
    c = np.r_[np.zeros(grasp.ndim), -1.0]
    res = linprog(c, A_ub=-M, b_ub=-b, bounds=(None, None), method="highs")
    assert res.status == 0
    return -res.fun


@pytest.mark.parametrize("name", ["peg_in_hole.yaml", "bare_box_mixed.yaml", "four_finger_box.yaml"])
def test_socp_between_the_pyramids_and_between_fine_polygons(name):
    t = load_task(TASKS / name)
    g, W = t.grasp, t.force_area.vertices
    ins = optimize(g, W, solver="lp", distance="force", pyramid="inscribed").value
    circ = optimize(g, W, solver="lp", distance="force", pyramid="circumscribed").value
    cone = optimize(g, W, solver="socp", distance="force")
    assert ins <= cone.value + 1e-6 * abs(cone.value) and cone.value <= circ + 1e-6 * abs(circ)
    lo, hi = polygon_lp(g, W, 256, True), polygon_lp(g, W, 256, False)
    assert lo - 1e-6 * abs(lo) <= cone.value <= hi + 1e-6 * abs(hi)
    assert hi - lo < 1e-3 * abs(hi) + 1e-6          # the sandwich is tight: the SOCP value is pinned down
    lit_ins = optimize(g, W, solver="lp", distance="literal").value
    lit_circ = optimize(g, W, solver="lp", distance="literal", pyramid="circumscribed").value
    lit_cone = optimize(g, W, solver="socp", distance="literal").value
    assert lit_ins <= lit_cone + 1e-6 * abs(lit_cone) <= lit_circ + 2e-6 * abs(lit_circ)


def test_lexicographic_margin_picks_the_middle_of_the_optimal_face():
    """Box [2, 8] x [-1, 3]: every centre (x, 1) with 4 <= x <= 6 has radius 2; lexicographic max-min is (5, 1)."""
    from kdh_kb.optimization.lexicographic import MarginSolver
    A = np.array([[1.0, 0], [-1, 0], [0, 1], [0, -1]])
    b = np.array([2.0, -8, -1, -3])
    for warm in (False, True):
        solver = MarginSolver(warm=warm)
        for _ in range(2):          # the second solve starts from the first one's active sets
            ans = solver.solve(A, b, np.ones(4))
            assert ans.status == "optimal" and np.allclose(ans.lam, [5.0, 1.0], atol=1e-9)
            assert np.allclose(ans.levels, [2.0, 3.0])
        assert ans.warm_stages == (2 if warm else 0)


def test_lexicographic_lambda_is_unique_on_the_peg():
    """The same LP with its rows shuffled: the simplex may end on another vertex of the optimal face, the
    lexicographic point is the same; its smallest margin is the LP optimum."""
    from kdh_kb.optimization.lexicographic import MarginSolver

    def lexicographic_margin(A, b, s):
        ans = MarginSolver(warm=False).solve(A, b, s)
        return ans.status, ans.lam, ans.levels, ans.iterations

    t = load_task(PEG)
    g, W = t.grasp, t.force_area.vertices
    cs = constraint_system(g)
    A, B = lambda_system(g, W, cs)
    b, _ = robust_rhs(B)
    s = row_scales(A, b)
    best = margin_lp(A, b, s).solve()[1][-1]
    _, lam, levels, _ = lexicographic_margin(A, b, s)
    assert margin(A, b, s, lam) == pytest.approx(best, rel=1e-9) and levels[0] == pytest.approx(best, rel=1e-9)
    for seed in range(3):
        p = np.random.default_rng(seed).permutation(len(b))
        _, lam_p, _, _ = lexicographic_margin(A[p], b[p], s[p])
        assert np.allclose(lam_p, lam, rtol=1e-6, atol=1e-6 * np.abs(lam).max())
    plain = optimize(g, W, lexicographic=False)
    lex = optimize(g, W)
    assert plain.value == pytest.approx(lex.value, rel=1e-9) and np.allclose(lex.lam, lam)


def test_a_failed_bounding_lp_is_a_solver_error_never_an_unbounded_verdict(monkeypatch):
    """Without the circumscribed-pyramid LP's bound, a cone solver's "unbounded" could not be told from a
    failure: a bounding LP that stops without an answer stops the exact-cone solve in words."""
    from kdh_kb.errors import SolverError, UnboundedError
    from kdh_kb.optimization import cone_answer
    from kdh_kb.optimization.lexicographic import MarginAnswer

    t = load_task(TASKS / "peg_in_hole.yaml")

    class Stopped:
        def __init__(self, **kw):
            pass

        def solve(self, A, b, s):
            return MarginAnswer("time limit reached", np.zeros(A.shape[1] + 1), np.zeros(len(b)), np.zeros(A.shape[1]))

    monkeypatch.setattr(cone_answer, "MarginSolver", Stopped)
    monkeypatch.setattr(cone_answer, "solve_socp", lambda *a, **k: ("unbounded", None, 0, 0.0, {}))
    with pytest.raises(SolverError, match="time limit reached on the circumscribed-pyramid LP") as info:
        optimize(t.grasp, t.force_area.vertices, solver="socp")
    assert not isinstance(info.value, UnboundedError)


@pytest.mark.parametrize("name", ["peg_in_hole.yaml", "bare_sphere_4pf.yaml"])
@pytest.mark.parametrize("distance", ["force", "literal"])
def test_socp_margin_cut_never_moves_the_optimum(name, distance, monkeypatch):
    """The cut t <= t_circ that keeps Clarabel off an unbounded problem is implied by the cones: the SOCP
    without it reaches the same margin, in either distance (a cut measured in the wrong distance once lowered
    the literal margin of the peg from 1016.5 to 983.2 and still reported it optimal)."""
    from kdh_kb.optimization import cone_answer

    t = load_task(TASKS / name)
    g, W = t.grasp, t.force_area.vertices
    cut = optimize(g, W, solver="socp", distance=distance)
    monkeypatch.setattr(cone_answer, "_margin_cut", lambda Acl, bcl, cones, t_circ: (Acl, bcl, cones))
    free = optimize(g, W, solver="socp", distance=distance)
    assert cut.success and free.success
    assert cut.value == pytest.approx(free.value, rel=1e-6)
