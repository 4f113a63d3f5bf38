"""optimize() and MarginStream: every answer checked independently (equilibrium, cones / pyramids, torque
limits, the value recomputed from the returned forces), objectives against linprog, infeasible verdicts,
the commands ``optimize`` and ``compare``."""
import json

import numpy as np
import pytest
from conftest import PEG, TASKS, contract_checker
from scipy.optimize import linprog

from kdh_kb.cli.main import main
from kdh_kb.documents.optimize import optimize_document, optimize_run
from kdh_kb.errors import GraspError, InfeasibleError, KdhError, TaskError
from kdh_kb.io.taskfile import load_task, load_task_text
from kdh_kb.models.contact import cone_margins, in_cone, in_pyramid
from kdh_kb.optimization.constraints import constraint_system
from kdh_kb.optimization.optimize import MarginStream, UnboundedError, optimize


@pytest.fixture(scope="module")
def peg():
    return load_task(PEG)


@pytest.fixture(scope="module")
def weak():
    """The peg with 0.3 N m motors: the moment my = -33 N mm cannot be held (infeasible)."""
    return load_task_text(PEG.read_text().replace("tau_limit: 1.5e6 ", "tau_limit: 3e5 "))


def check_answer(grasp, W, r, cone=False, pyramid="inscribed", tol=1e-6):
    """Equilibrium at every vertex, every contact force in its pyramid (or exact cone), torques in limits."""
    F = np.atleast_2d(r.F)
    assert F.shape == (len(W), grasp.m) and np.all(np.isfinite(F))
    assert np.abs(grasp.equilibrium_residual(F, W)).max() < 1e-8 * max(1.0, np.abs(F).max())
    scale = max(1.0, np.abs(F).max())
    for c, sl in zip(grasp.contacts, grasp.slices):
        if cone:
            assert np.all(in_cone(c.model, F[:, sl], c.mu_t, c.mu_n, c.f_max, tol=tol * scale)), c.name
        else:
            assert np.all(in_pyramid(c.model, F[:, sl], c.mu_t, c.mu_n, c.f_max, pyramid, tol=tol * scale)), c.name
    tau = grasp.joint_torques(F)
    assert np.allclose(tau, r.tau)
    if tau.size:
        assert np.all(tau <= grasp.tau_max + tol * 1e6) and np.all(tau >= grasp.tau_min - tol * 1e6)


def geometric_value(grasp, W, lam, pyramid="inscribed"):
    """min over vertices and rows of (H f_k - g)_j / ||(H N)_j||, straight from the forces."""
    cs = constraint_system(grasp, pyramid)
    F = grasp.contact_force(W, lam)
    R = F @ cs.H.T - cs.g
    return float((R / np.linalg.norm(cs.H @ grasp.N, axis=1)).min())


@pytest.mark.parametrize("solver", ["lp", "hooke-jeeves", "parallel-hooke-jeeves", "socp"])
def test_every_solver_returns_balanced_forces_inside_the_constraints(peg, solver):
    g, W = peg.grasp, peg.force_area.vertices
    r = optimize(g, W, solver=solver, workers=1, starts=4)
    # exact solvers carry a certificate; a direct search has none, it converged to the exact LP optimum
    expected = "optimal" if solver in ("lp", "socp") else "converged"
    assert r.success and r.status == expected and r.value > 0 and r.lam.shape == (3,)
    check_answer(g, W, r, cone=solver == "socp")
    if solver != "socp":
        assert r.value == pytest.approx(geometric_value(g, W, r.lam), rel=1e-9)
    else:     # the SOCP's value is the smallest force-space margin, cone sides measured exactly
        sides = min(float(cone_margins(c.model, r.F[:, sl], c.mu_t, c.mu_n, c.f_max)["side"].min())
                    for c, sl in zip(g.contacts, g.slices))
        assert r.value <= sides + 1e-6 * r.value
        cs = constraint_system(g)        # the linear rows (all but the pyramid sides), force-space distance
        lin = [j for j, lab in enumerate(cs.labels) if not lab["constraint"].startswith("friction ")]
        R = (r.F @ cs.H[lin].T - cs.g[lin]) / np.linalg.norm(cs.H[lin], axis=1)
        assert r.value == pytest.approx(min(sides, float(R.min())), rel=1e-6)
        assert r.distance == "force" and "not a second-order cone" in r.details["note"]
    assert r.binding and all({"vertex", "contact", "constraint", "slack"} <= set(e) for e in r.binding)


def test_lp_is_the_optimum_other_solvers_do_not_beat_it(peg):
    g, W = peg.grasp, peg.force_area.vertices
    lp = optimize(g, W)
    for solver in ("hooke-jeeves", "parallel-hooke-jeeves"):
        assert optimize(g, W, solver=solver, workers=1, starts=4).value <= lp.value * (1 + 1e-12)
    # literal distance: the paper's raw residual, again the same LP vs linprog on stacked rows
    lit = optimize(g, W, distance="literal")
    cs = constraint_system(g)
    A = cs.H @ g.N
    B = cs.g[None, :] - g.manipulation_force(W) @ cs.H.T
    K = len(W)
    M = np.hstack([np.tile(A, (K, 1)), -np.ones((K * len(A), 1))])
    ref = linprog(np.r_[0, 0, 0, -1.0], A_ub=-M, b_ub=-B.ravel(), bounds=(None, None), method="highs")
    assert lit.value == pytest.approx(-ref.fun, rel=1e-9)


def test_per_vertex_mode_is_never_worse_than_robust(peg):
    g, W = peg.grasp, peg.force_area.vertices
    robust = optimize(g, W)
    pv = optimize(g, W, mode="per-vertex")
    assert pv.lam.shape == (64, 3) and pv.vertex_values.shape == (64,) and pv.success
    assert np.all(pv.vertex_values >= robust.value - 1e-9 * robust.value)
    assert pv.value == pytest.approx(pv.vertex_values.min())
    F = np.array([g.contact_force(W[k], pv.lam[k]) for k in range(64)])
    assert np.allclose(F, pv.F)
    check_answer(g, W, pv)


@pytest.mark.parametrize("objective", ["min-max-normal", "min-sum-normal"])
def test_normal_force_objectives_against_linprog(peg, objective):
    g, W = peg.grasp, peg.force_area.vertices
    r = optimize(g, W, objective=objective)
    check_answer(g, W, r)
    z = [sl.start + 2 for sl in g.slices]
    pushing = -r.F[:, z]
    got = pushing.max() if objective == "min-max-normal" else pushing.sum(axis=1).max()
    assert r.value == pytest.approx(got, rel=1e-9)
    # independent LP: stacked vertices, variables (lambda, t), written out here
    cs = constraint_system(g)
    A, Fp = cs.H @ g.N, g.manipulation_force(W)
    rows, rhs = [], []
    for k in range(len(W)):
        rows.append(np.hstack([A, np.zeros((len(A), 1))]))
        rhs.append(cs.g - cs.H @ Fp[k])
        Nz = g.N[z]
        if objective == "min-max-normal":
            rows.append(np.hstack([Nz, np.ones((3, 1))]))
            rhs.append(-Fp[k, z])
        else:
            rows.append(np.hstack([Nz.sum(axis=0, keepdims=True), [[1.0]]]))
            rhs.append([-Fp[k, z].sum()])
    M, lo = np.vstack(rows), np.concatenate(rhs)
    ref = linprog(np.r_[0, 0, 0, 1.0], A_ub=-M, b_ub=-lo, bounds=(None, None), method="highs")
    assert r.value == pytest.approx(ref.fun, rel=1e-8)
    margin_answer = optimize(g, W)                     # feasible for the same rows: never below the minimum
    pushing_margin = -margin_answer.F[:, z]
    assert r.value <= (pushing_margin.max() if objective == "min-max-normal" else pushing_margin.sum(axis=1).max())
    cone = optimize(g, W, objective=objective, solver="socp")   # exact cones allow more: smaller forces
    check_answer(g, W, cone, cone=True)
    assert cone.value <= r.value * (1 + 1e-6)


def test_hooke_jeeves_only_maximises_the_margin(peg):
    with pytest.raises(KdhError, match="maximises the paper's margin d\\(lambda\\) only"):
        optimize(peg.grasp, peg.force_area.vertices, solver="hooke-jeeves", objective="min-max-normal")
    with pytest.raises(KdhError, match="solver must be one of"):
        optimize(peg.grasp, peg.force_area.vertices, solver="simplex")
    with pytest.raises(KdhError, match="ndim = 3 numbers"):
        optimize(peg.grasp, peg.force_area.vertices, solver="hooke-jeeves", start=[1.0, 2.0])


# ---------------------------------------------------------------------------------------------------
def test_infeasible_verdict_names_the_constraints_and_its_certificate_holds(weak):
    g, W = weak.grasp, weak.force_area.vertices
    r = optimize(g, W, units=weak.units.as_dict())
    assert not r.success and r.status == "infeasible" and r.value < 0
    assert r.message.startswith("infeasible: no internal force lambda meets these constraints together")
    assert "tau_min" in r.message and "finger 2" in r.message and "vertex 0" in r.message and "mN*mm" in r.message
    rows = r.details["certificate_rows"]
    assert rows
    with pytest.raises(InfeasibleError, match="short by"):
        r.raise_if_infeasible()
    # the named rows alone already have no solution (independent feasibility LP)
    cs = constraint_system(g)
    A = cs.H @ g.N
    B = cs.g[None, :] - g.manipulation_force(W) @ cs.H.T
    b = B.max(axis=0)
    ref = linprog(np.zeros(3), A_ub=-A[rows], b_ub=-b[rows], bounds=(None, None), method="highs")
    assert ref.status == 2                                  # infeasible
    named = {(e["contact"], e["constraint"]) for e in r.binding if e["row"] in rows}
    assert all(f"{cs.labels[j]['constraint']}" in r.message for j in rows) and named


def test_infeasible_other_objectives_and_modes_also_explain(weak):
    g, W = weak.grasp, weak.force_area.vertices
    for kw in (dict(objective="min-max-normal"), dict(mode="per-vertex"), dict(solver="socp")):
        r = optimize(g, W, **kw)
        assert not r.success and r.status == "infeasible" and "short by" in r.message, kw
        assert np.all(np.isfinite(r.F))
    hj = optimize(g, W, solver="hooke-jeeves")
    assert not hj.success and hj.status == "no feasible point found"
    assert "cannot prove infeasibility" in hj.message and "short by" in hj.message
    pv = optimize(g, W, mode="per-vertex")
    assert "infeasible at 32 of 64 vertices" in pv.message


def test_unbounded_margin_says_what_is_missing():
    text = (TASKS / "bare_box_mixed.yaml").read_text()
    for k in (", f_max: 20000", ", f_max: 15000", ", f_max: 10000"):
        text = text.replace(k, "")
    t = load_task_text(text)
    for solver in ("lp", "socp"):
        with pytest.raises(UnboundedError, match="grows without bound.*no f_max.*give f_max or torque limits"):
            optimize(t.grasp, t.force_area.vertices, solver=solver)


def test_bare_contacts_without_a_hand(tmp_path):
    t = load_task(TASKS / "bare_box_mixed.yaml")
    g, W = t.grasp, t.force_area.vertices
    assert g.hand is None and g.ndim == 6
    for solver in ("lp", "socp", "hooke-jeeves"):
        r = optimize(g, W, solver=solver)
        assert r.success and r.tau.shape == (len(W), 0)
        check_answer(g, W, r, cone=solver == "socp")


def test_other_hands_four_fingers_and_mixed_models():
    for name in ("four_finger_box.yaml", "peg_mixed_contacts.yaml"):
        t = load_task(TASKS / name)
        g, W = t.grasp, t.force_area.vertices
        r = optimize(g, W)
        assert r.success
        check_answer(g, W, r)
        assert r.value == pytest.approx(geometric_value(g, W, r.lam), rel=1e-9)


# ---------------------------------------------------------------------------------------------------
def test_margin_stream_refuses_another_structure(peg):
    st = MarginStream(peg.grasp)
    other = load_task(TASKS / "bare_box_mixed.yaml").grasp
    with pytest.raises(GraspError, match="structure or limits changed"):
        st.solve(other, peg.force_area.vertices)


def test_margin_stream_verdict_when_infeasible(weak):
    r = MarginStream(weak.grasp).solve(weak.grasp, weak.force_area.vertices)
    assert not r.success and "tau_min" in r.message


# ---------------------------------------------------------------------------------------------------
def test_optimize_command_json_keeps_the_contract(peg, capsys):
    assert main(["optimize", str(PEG), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert contract_checker().check(doc, "optimize") == []
    assert doc["method"] == "optimization" and doc["solver"] == "lp" and doc["objective"] == "margin"
    assert len(doc["contact_forces"]) == 64 and len(doc["joint_torques"]) == 64
    assert doc["checks"]["equilibrium_residual"] < 1e-8


def test_optimize_command_text_and_verdict_exit_codes(weak, tmp_path, capsys):
    assert main(["optimize", str(PEG), "--solver", "socp", "--objective", "min-sum-normal"]) == 0
    out = capsys.readouterr().out
    assert "socp" in out and "sum of normal forces" in out
    path = tmp_path / "weak.yaml"
    path.write_text(PEG.read_text().replace("tau_limit: 1.5e6 ", "tau_limit: 3e5 "))
    assert main(["optimize", str(path)]) == 1
    assert "VERDICT: infeasible" in capsys.readouterr().out
    assert main(["optimize", str(path), "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["success"] is False and contract_checker().check(doc, "optimize") == []
    assert main(["optimize", str(PEG), "--solver", "newton"]) == 2


def test_task_optimizer_section_is_used_and_checked(tmp_path, capsys):
    text = PEG.read_text() + "\noptimizer:\n  solver: socp\n  distance: literal\n  hj: {step: 100}\n"
    t = load_task_text(text)
    doc, r = optimize_run(t)
    assert r.solver == "socp" and r.distance == "literal"
    doc = optimize_document(t, solver="lp")
    assert isinstance(doc, dict) and doc["solver"] == "lp" and doc["lambda"].shape == (3,)
    with pytest.raises(TaskError, match="optimizer.*unknown key"):
        load_task_text(PEG.read_text() + "\noptimizer:\n  solvr: lp\n")
    with pytest.raises(TaskError, match="optimizer.distance"):
        load_task_text(PEG.read_text() + "\noptimizer:\n  distance: euclid\n")


def test_compare_command_prints_one_table(capsys):
    assert main(["compare", str(TASKS / "bare_box_mixed.yaml")]) == 0
    out = capsys.readouterr().out
    for name in ("planner (section 5)", "hooke-jeeves", "lp (geometric)", "lp (literal)", "socp (exact cone)"):
        assert name in out
    assert "worst cone margin" in out and "max|tau|/lim" in out


def test_optimize_plot_option_draws_pictures(tmp_path, capsys):
    assert main(["optimize", str(PEG), "--plot", str(tmp_path / "pics")]) == 0
    files = sorted(p.name for p in (tmp_path / "pics").iterdir())
    assert files and all(f.startswith("peg_in_hole_optimize") for f in files)


def test_hooke_jeeves_failing_on_a_feasible_task_says_it_found_nothing(peg):
    """Per vertex from lambda = 0 the direct search ends below zero at some vertices although the LP shows
    every vertex feasible: those are reported as 'no feasible point found', never as 'infeasible'."""
    g, W = peg.grasp, peg.force_area.vertices
    lp = optimize(g, W, mode="per-vertex")
    hj = optimize(g, W, solver="hooke-jeeves", mode="per-vertex")
    assert lp.success and np.all(lp.vertex_values > 0)
    assert np.all(hj.vertex_values <= lp.vertex_values * (1 + 1e-12))
    stalled = np.flatnonzero(hj.vertex_values < 0)
    print(f"Hooke-Jeeves from lambda = 0 found no feasible point at {len(stalled)} of 64 feasible vertices")
    if len(stalled):
        assert hj.status == "no feasible point found" and "cannot prove infeasibility" in hj.message
    else:
        assert hj.success
