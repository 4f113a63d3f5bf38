"""Verdicts a user can trust: feasibility decided per row in its own scale, answers checked outside the
solver, statuses that say what is known, Hooke-Jeeves independent of a torque limit that never binds."""
import re

import numpy as np
import pytest
from conftest import PEG, TASKS

from kdh_kb.errors import KdhError
from kdh_kb.io.taskfile import load_task
from kdh_kb.optimization import optimize as O
from kdh_kb.optimization.check import check_forces, lp_certificate
from kdh_kb.optimization.constraints import constraint_system
from kdh_kb.optimization.lexicographic import MarginSolver
from kdh_kb.optimization.stream import MarginStream

TAU_SWEEP = [1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15]
SOLVERS = ("lp", "socp", "hooke-jeeves")


def variant(tmp_path, src, name, tau=None, f_max=None, drop_f_max=False):
    text = src.read_text()
    if tau is not None:
        text = re.sub(r"tau_limit: *[0-9.e+]+", f"tau_limit: {tau:g}", text)
    if f_max is not None:
        text = text.replace("f_max: 10000", f"f_max: {f_max}")
    if drop_f_max:
        text = text.replace(", f_max: 10000", "")
    p = tmp_path / f"{name}.yaml"
    p.write_text(text)
    return load_task(p)


def run(task, **kw):
    return O.optimize(task.grasp, task.force_area.vertices, units=task.units.as_dict(), **kw)


@pytest.mark.parametrize("solver", SOLVERS)
def test_tau_limit_sweep_never_flips_the_verdict(tmp_path, solver):
    """1e3 .. 1e15 mN*mm: the slippery peg (f_max binds) is infeasible at every limit; the peg is feasible from
    its own limit on, with one value once the torques stop binding; the SOCP never calls it unbounded."""
    slippery, feasible = [], []
    for tau in TAU_SWEEP:
        r = run(variant(tmp_path, TASKS / "peg_slippery.yaml", "s", tau), solver=solver)
        assert not r.success and r.status in ("infeasible", "no feasible point found"), (tau, r.status, r.value)
        assert not r.message.startswith("optimal") and r.value < 0, (tau, r.message[:80])
        slippery.append(r.value)
        r = run(variant(tmp_path, PEG, "p", tau), solver=solver)
        feasible.append((r.success, r.value))
    assert [ok for ok, _ in feasible] == [tau >= 1e6 for tau in TAU_SWEEP]
    tail = [v for (ok, v), tau in zip(feasible, TAU_SWEEP) if tau >= 1e7]
    assert np.ptp(tail) <= 1e-6 * abs(tail[0])
    assert np.ptp(slippery[4:]) <= 1e-6 * abs(slippery[4])   # the torque rows stop binding above 1e6


def test_margin_just_below_zero_fails_whatever_the_torque_limit(tmp_path):
    """A peg about 0.5 mN short: the old tolerance (1e-9 max|b|) let it pass from tau about 6e8 on."""
    task = variant(tmp_path, TASKS / "peg_slippery.yaml", "x", 1e9)
    v0 = run(task).value
    # f_max that leaves the LP optimum at about -0.5 mN: shrink until the margin crosses
    lo, hi = 10000.0, 40000.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if run(variant(tmp_path, TASKS / "peg_slippery.yaml", "y", 1e9, f_max=mid)).value < -0.5:
            lo = mid
        else:
            hi = mid
    assert v0 < 0
    for tau in (1e9, 1e11, 1e13, 1e15):
        task = variant(tmp_path, TASKS / "peg_slippery.yaml", "z", tau, f_max=lo)
        for solver in ("lp", "hooke-jeeves"):     # the exact cone is larger than the pyramid: feasible there
            r = run(task, solver=solver)
            assert -1.0 < r.value < 0 and not r.success, (tau, solver, r.value, r.status)
        r = run(task, objective="min-max-normal")
        assert not r.success and "optimal" not in r.message.split(":")[0]


def test_without_f_max_the_torques_bound_the_margin_at_every_scale(tmp_path):
    """No f_max: the torque rows are the only bound; LP and SOCP agree on success, the value scales with tau."""
    values = []
    for tau in (1e3, 1e6, 1e9, 1e12, 1e15):
        task = variant(tmp_path, PEG, "n", tau, drop_f_max=True)
        lp, so = run(task), run(task, solver="socp")
        assert lp.success == so.success, tau
        values.append(lp.value / tau)
    assert np.ptp(values[3:]) <= 1e-6 * abs(values[-1])      # affine in tau: the fixed f_p fades


def test_hooke_jeeves_ignores_an_inactive_torque_limit(tmp_path):
    """Scaling a torque limit that never binds by 10^k leaves the answer unchanged to 1e-9."""
    ref = run(variant(tmp_path, PEG, "h", 1.5e7), solver="hooke-jeeves")
    assert ref.success and ref.status == "converged"
    for k in range(1, 8):
        r = run(variant(tmp_path, PEG, "h", 1.5e7 * 10 ** k), solver="hooke-jeeves")
        assert np.allclose(r.lam, ref.lam, rtol=1e-9, atol=0) and abs(r.value - ref.value) <= 1e-9 * abs(ref.value), k


def test_hooke_jeeves_is_never_optimal_and_reports_its_gap():
    task = load_task(TASKS / "four_finger_box.yaml")
    lp, hj = run(task), run(task, solver="hooke-jeeves")
    assert lp.status == "optimal" and hj.status in ("converged", "stalled")
    assert hj.details["lp_value"] == pytest.approx(lp.value, rel=1e-9)
    assert hj.details["gap"] == pytest.approx(lp.value - hj.value, abs=1e-9 * abs(lp.value))
    assert "optimal" not in hj.message.split(":")[0] and "exact LP optimum" in hj.message


def test_the_check_not_the_solver_decides_success(monkeypatch):
    """A solver that hands back a wrong lambda with status optimal is caught by the check of the forces."""
    task = load_task(PEG)
    good = run(task)
    real = MarginSolver.solve

    def lying(self, A, b, s):
        ans = real(self, A, b, s)
        ans.x = ans.x.copy()
        ans.x[:-1] += 1e5                   # far outside the force limits; the value still says feasible
        ans.lam = ans.x[:-1]
        return ans

    monkeypatch.setattr(MarginSolver, "solve", lying)
    for lexicographic in (False, True):
        r = run(task, lexicographic=lexicographic)
        assert good.success and not r.success and r.status == "failed check"
        assert "fails the check" in r.message and "force limit" in r.reason
    stream = MarginStream(task.grasp).solve(task.grasp, task.force_area.vertices)
    assert not stream.success and stream.status == "failed check"


def test_check_forces_finds_each_kind_of_failure():
    task = load_task(PEG)
    g, W = task.grasp, task.force_area.vertices
    cs = constraint_system(g)
    F = run(task).F
    assert check_forces(g, W, F, cs).ok and check_forces(g, W, F, cs, exact_cone=True).ok
    bad = F.copy()
    bad[3, 0] += 1.0                        # 1 mN more tangential force at one vertex: out of balance
    chk = check_forces(g, W, bad, cs, units=task.units.as_dict())
    assert not chk.ok and "do not balance vertex 3" in chk.reason and "mN" in chk.reason
    low = load_task(PEG)
    low.grasp.tau_max[:] = 1.0              # every torque beyond its limit
    chk = check_forces(low.grasp, W, F, constraint_system(low.grasp), units=task.units.as_dict())
    assert not chk.ok and "tau_max" in chk.reason and "mN*mm" in chk.reason


def test_check_forces_reports_forces_that_are_not_numbers_in_words():
    t = load_task(PEG)
    g, W = t.grasp, t.force_area.vertices
    F = O.optimize(g, W).F.copy()
    F[3, 0] = np.nan
    out = check_forces(g, W, F, constraint_system(g))
    assert not out.ok and "not all finite numbers" in out.reason


@pytest.mark.parametrize("kernel", ["numpy", "numba"])
def test_a_row_that_holds_an_infinity_fails_the_check_in_words_whatever_its_tolerance(kernel):
    """A torque row of D holding +inf makes that joint's torque infinite: the row's tolerance (its size times
    FEAS_RTOL) is infinite too and once let -inf pass.  check_forces and the stream (either kernel) fail it,
    naming the row, with finite forces."""
    if kernel == "numba":
        pytest.importorskip("numba")
    t = load_task(PEG)
    g, W = t.grasp, t.force_area.vertices
    stream = MarginStream(g, kernel=kernel)
    F = stream.solve(g, W).F
    torque = next(j for j, lab in enumerate(stream.cs.labels) if lab["constraint"].endswith("tau_min"))
    joint = int(stream.cs.torque_joint[torque])
    bad = load_task(PEG).grasp
    bad.D = bad.D.copy()
    bad.D[joint, np.flatnonzero(bad.D[joint])[0]] = np.inf
    H = stream.cs.H.copy()
    H[stream.cs.torque_joint == joint] = stream.cs.torque_sign[stream.cs.torque_joint == joint, None] * bad.D[joint]
    out = check_forces(bad, W, F, stream.cs, H=H)
    assert not out.ok and "is -inf (its row or bound is not finite" in out.reason
    r = stream.solve(bad, W)
    assert not r.success and np.isfinite(r.F).all() and "not finite" in r.message
    with pytest.raises(KdhError, match=f"torque matrix D holds inf at row {joint}, column .* \\(joint {joint}, a "
                                       f"force component of contact c"):
        O.optimize(bad, W)                  # refused up front, in words (HiGHS once stopped with "Empty")


def test_lp_certificate_accepts_duals_and_rejects_a_wrong_value():
    task = load_task(PEG)
    g, W = task.grasp, task.force_area.vertices
    from kdh_kb.optimization.constraints import lambda_system, robust_rhs, row_scales
    from kdh_kb.optimization.lp import margin_lp
    cs = constraint_system(g)
    A, B = lambda_system(g, W, cs)
    b, _ = robust_rhs(B)
    s = row_scales(A, b)
    _, x, y, _ = margin_lp(A, b, s).solve()
    M, c = np.hstack([A, -s[:, None]]), -np.eye(len(x))[-1]
    assert lp_certificate(M, b, c, x, y)[0]
    x_bad = x.copy()
    x_bad[-1] -= 1.0                         # 1 mN short of the optimum: the duality gap shows it
    ok, gap, _ = lp_certificate(M, b, c, x_bad, y)
    assert not ok and gap == pytest.approx(1.0, rel=1e-6)


def test_lp_certificate_reads_a_column_of_rounding_noise_as_zero():
    """A variable whose coefficients are rounding noise (1e-17, as a null basis column orthogonal to the
    binding rows gives) leaves the certificate; a column of real coefficients with a dual residual does not."""
    task = load_task(PEG)
    g, W = task.grasp, task.force_area.vertices
    from kdh_kb.optimization.constraints import lambda_system, robust_rhs, row_scales
    from kdh_kb.optimization.lp import margin_lp
    A, B = lambda_system(g, W, constraint_system(g))
    b, _ = robust_rhs(B)
    s = row_scales(A, b)
    _, x, y, _ = margin_lp(A, b, s).solve()
    noise = 1e-17 * np.random.default_rng(0).uniform(-1.0, 1.0, len(A))
    M, c = np.hstack([A, noise[:, None], -s[:, None]]), -np.eye(len(x) + 1)[-1]
    x2 = np.insert(x, len(x) - 1, 0.0)
    assert lp_certificate(M, b, c, x2, y)[0]
    M[:, -2] = 1e-3 * np.abs(noise) / np.abs(noise).max()        # real coefficients, M^T y - c off by their sum
    assert not lp_certificate(M, b, c, x2, y)[0]


def test_kink_stall_remedies_are_options_and_close_the_gap():
    """bare_box_mixed: the plain 1961 search stalls below the LP (in the canonical null basis, where peg_mixed_contacts
    converges); restarts along random directions never end lower, the exact
    polish reaches the LP optimum; the default path stays the plain search."""
    task = load_task(TASKS / "bare_box_mixed.yaml")
    plain = run(task, solver="hooke-jeeves")
    again = run(task, solver="hooke-jeeves", restarts=0, polish=False)
    restarted = run(task, solver="hooke-jeeves", restarts=3)
    polished = run(task, solver="hooke-jeeves", polish=True)
    lp = run(task)
    assert plain.status == "stalled" and plain.details["gap"] > 1.0 and "stalled" in plain.message
    assert np.array_equal(plain.lam, again.lam)
    assert restarted.value >= plain.value and restarted.details["restarts"] >= 1
    assert polished.status == "converged" and polished.details["polished"]
    assert polished.value == pytest.approx(lp.value, rel=1e-9) and "exact polish" in polished.message


def test_a_normal_force_answer_that_breaks_a_row_is_a_failed_check(monkeypatch):
    """min-max-normal: HiGHS says optimal, the forces say otherwise: failed check, never 'optimal'."""
    from kdh_kb.optimization import lp as L
    task = load_task(PEG)
    real = L.HighsLP.solve

    def shifted(self):
        status, x, y, it = real(self)
        return status, x + np.r_[3e4, np.zeros(len(x) - 1)], y, it

    monkeypatch.setattr(L.HighsLP, "solve", shifted)
    r = run(task, objective="min-max-normal")
    assert not r.success and r.status == "failed check" and not r.message.startswith("optimal")


def test_hooke_jeeves_per_vertex_finds_the_peg_feasible_at_every_vertex():
    """From the robust search's end point each vertex's search starts feasible (from lambda = 0 it stalled below
    0 at 16 of the 64 vertices although every one is feasible)."""
    from kdh_kb.optimization.optimize import optimize

    task = load_task(PEG)
    r = optimize(task.grasp, task.force_area.vertices, solver="hooke-jeeves", mode="per-vertex",
                 units=task.units.as_dict())
    assert r.success and r.vertex_values.min() > 0
    assert "at every vertex" in r.message
