"""The MuJoCo check (kdh-plan verify): the scene against the kinematics, and that it discriminates in both
directions on the peg (planned grips hold; weaker squeezes, slipperier surfaces, larger loads do not)."""
import json
import subprocess
import sys

import numpy as np
import pytest

from kdh_kb.cli.main import main
from kdh_kb.documents.verify import planned_forces, verify
from kdh_kb.errors import KdhError
from kdh_kb.io.taskfile import load_task
from kdh_kb.optimization.optimize import optimize
from kdh_kb.physics.scene import CONDIM, build_mjcf
from kdh_kb.physics.verify import Timing, check_grasp
from kdh_kb.resources import find_task

mujoco = pytest.importorskip("mujoco")

FAST = Timing(squeeze=0.05, ramp=0.08, duration=0.25)


@pytest.fixture(scope="module")
def peg():
    return load_task(find_task("peg_in_hole"))


def test_scene_module_imports_without_mujoco():
    code = ("import sys; sys.modules['mujoco'] = None; from kdh_kb.io.taskfile import load_task; "
            "from kdh_kb.resources import find_task; from kdh_kb.physics.scene import build_mjcf; "
            "print(len(build_mjcf(load_task(find_task('peg_in_hole')))) > 0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True"


@pytest.mark.parametrize("name", ["peg_in_hole", "four_finger_box", "peg_mixed_contacts"])
def test_scene_matches_the_kinematics(name):
    """Tip centres, joint values, torque ranges and condims of the compiled model are the task's."""
    task = load_task(find_task(name))
    g = task.grasp
    m = mujoco.MjModel.from_xml_string(build_mjcf(task))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    for c in g.contacts:
        f = g.hand.finger(c.finger)
        q = g.joint_angles[c.finger]
        sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"tip_{c.finger}")
        np.testing.assert_allclose(d.site_xpos[sid], f.tip_center_hand(q), atol=1e-7)
        for j in range(f.jno):
            jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"q_{c.finger}_{j + 1}")
            assert d.qpos[m.jnt_qposadr[jid]] == pytest.approx(q[j], abs=1e-12)
            aid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"tau_{c.finger}_{j + 1}")
            np.testing.assert_allclose(m.actuator_forcerange[aid], [f.tau_min[j], f.tau_max[j]])
        pid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_PAIR, c.name)
        assert m.pair_dim[pid] == CONDIM[c.model]
        assert m.pair_friction[pid][0] == pytest.approx(c.mu_t)
        if c.model == "SF":
            assert m.pair_friction[pid][2] == pytest.approx(c.mu_n)
    # the tips start touching: signed distances within a micrometre
    for c in g.contacts:
        gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"tip_{c.finger}")
        assert abs(mujoco.mj_geomDistance(m, d, m.geom("object").id, gid, 1.0, None)) < 1e-6


def test_stiffness_term_is_zero_at_the_grasp(peg):
    """The motors give exactly ctrl in the planned configuration: the plan's tau, nothing added."""
    m = mujoco.MjModel.from_xml_string(build_mjcf(peg))
    d = mujoco.MjData(m)
    d.ctrl[:] = np.arange(1, m.nu + 1) * 1000.0
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.actuator_force, d.ctrl, atol=1e-6)


@pytest.mark.parametrize("method", ["plan", "optimize"])
def test_planned_grip_holds(peg, method):
    doc, check = verify(peg, method=method, vertices="3", timing=FAST)
    assert doc["success"] and check.success, doc["reason"]
    for e in doc["vertices"]:
        assert e["verdict"] == "held"
        assert e["drift_peak"] < 0.1 and e["rotation_peak_deg"] < 0.1
        for r in e["contacts"]:
            assert r["relative_error"] < 0.01          # the simulated forces are the planned ones
            assert r["separated_at"] is None


def _fails_clearly(doc):
    assert not doc["success"]
    bad = [e for e in doc["vertices"] if not e["held"]]
    assert bad and all(e["verdict"] in ("slipped", "lost contact") for e in bad)
    assert max(e["drift_peak"] for e in bad) > 1.0 or max(e["rotation_peak_deg"] for e in bad) > 5.0
    return bad


def test_a_fifth_of_the_squeeze_slips(peg):
    _, lam, _ok, _ = planned_forces(peg, "optimize")
    doc, _ = verify(peg, lam=0.2 * lam, vertices="2", timing=FAST)
    _fails_clearly(doc)


def test_half_the_friction_slips(peg):
    doc, _ = verify(peg, method="optimize", vertices="2", timing=FAST, friction_scale=0.5)
    _fails_clearly(doc)


def test_force_area_beyond_the_optimizers_capacity_slips(peg):
    """Bisection on the force area's scale for the largest one optimize can hold; 1.6x that fails."""
    g, W = peg.grasp, peg.force_area.vertices
    lo, hi = 1.0, 8.0
    assert optimize(g, W).success and not optimize(g, hi * W).success
    for _ in range(20):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if optimize(g, mid * W).success else (lo, mid)
    lam = optimize(g, lo * W).lam
    peg_big = load_task(find_task("peg_in_hole"))
    peg_big.force_area.vertices = 1.6 * lo * W
    doc, _ = verify(peg_big, lam=lam, vertices="2", timing=FAST)
    _fails_clearly(doc)
    # the same lambda at the capacity itself still holds: the check is not merely strict
    peg_cap = load_task(find_task("peg_in_hole"))
    peg_cap.force_area.vertices = lo * W
    doc, _ = verify(peg_cap, lam=lam, vertices="2", timing=FAST)
    assert doc["success"], doc["reason"]


@pytest.mark.parametrize("name", ["peg_mixed_contacts", "four_finger_box"])
def test_other_tasks_hold(name):
    task = load_task(find_task(name))
    doc, _ = verify(task, method="optimize", vertices="2", timing=FAST)
    assert doc["success"], doc["reason"]
    for e in doc["vertices"]:
        for r in e["contacts"]:
            assert r["relative_error"] < 0.01
            if r["model"] == "SF":
                assert r["torsion_error"] < 0.01 and abs(r["torsion_planned"]) > 1000


def _pulled_back(peg, finger, gap):
    """Joint angles that move a finger's tip centre ``gap`` out along its contact normal (by the IK)."""
    g = peg.grasp
    c = next(c for c in g.contacts if c.finger == finger)
    f = g.hand.finger(finger)
    return {finger: f.inverse(g.tip_center_target(c) + gap * g.A_oi_h(c)[:, 2], q0=g.joint_angles[finger])}


def test_start_configuration_off_the_object_is_refused(peg):
    F, _, _, _ = planned_forces(peg, "optimize")
    for gap, words in ((0.5, "stays away from the object by 0.5"), (-0.05, "penetrates the object by 0.05")):
        with pytest.raises(KdhError, match=f"unreachable start configuration: finger 2's tip {words}"):
            check_grasp(peg, F, [0], timing=FAST, q=_pulled_back(peg, "2", gap))


def test_small_start_gap_is_bridged_by_the_margin(peg):
    """A tip 0.05 mm off (as on a faceted mesh) acts as touching: the pair's margin takes the gap, the grip
    holds and the forces are the planned ones."""
    F, _, _, _ = planned_forces(peg, "optimize")
    check = check_grasp(peg, F, [40], timing=FAST, q=_pulled_back(peg, "2", 0.05))
    assert check.extra["start_gaps"] == {"c2": pytest.approx(0.05, abs=1e-6)}
    assert "margin=\"0.0501" in check.xml
    assert check.success
    run = check.runs[0]
    assert np.linalg.norm(run.f_sim[-1] - run.f_plan) < 0.01 * np.linalg.norm(run.f_plan)


def test_cli_slip_exit_1_names_vertex_and_contact(capsys):
    rc = main(["verify", "peg_in_hole", "--lambda", "900", "1000", "1000", "--vertices", "0,", "--duration", "0.25"])
    out = capsys.readouterr().out
    assert rc == 1
    verdict = out.strip().splitlines()[-1]
    assert "vertex 0" in verdict and "contact c" in verdict


def test_cli_json_and_model_file(tmp_path, capsys):
    model = tmp_path / "peg.xml"
    rc = main(["verify", "peg_in_hole", "--vertices", "1", "--duration", "0.2", "--json", "--save-model", str(model)])
    doc = json.loads(capsys.readouterr().out)
    assert rc == 0 and doc["success"] and doc["summary"]["checked"] == 1
    m = mujoco.MjModel.from_xml_path(str(model))
    assert m.nu == 9 and m.npair == 3


@pytest.mark.parametrize("argv, words", [
    (["verify", "bare_box_mixed"], "has no hand"),
    (["verify", "peg_in_hole", "--lambda", "1", "2"], "ndim = 3"),
    (["verify", "peg_in_hole", "--vertices", "99,"], "vertices 0..63"),
    (["verify", "peg_in_hole", "--duration", "0.1"], "--duration"),
    (["verify", "peg_in_hole", "--vertices", "1", "--duration", "0.2", "--save-model", "/"], "--save-model /"),
    (["verify", "peg_in_hole", "--vertices", "1", "--duration", "0.2", "--plot", "/dev/null/x"], "--plot"),
])
def test_cli_bad_input_one_line_exit_2(argv, words, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err


def test_cli_missing_extra_exit_2(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "mujoco", None)
    assert main(["verify", "peg_in_hole"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pip install 'kdh_kb[physics]'" in err


def _friction_use(task, F):
    """(largest |f_t| / (mu_t |f_z|) over vertices and contacts, its vertex)."""
    from kdh_kb.models.contact import split_components
    g = task.grasp
    best = (0.0, 0)
    for k, fk in enumerate(F):
        for c, sl in zip(g.contacts, g.slices):
            f_t, f_z, _ = split_components(c.model, fk[sl])
            best = max(best, (float(np.linalg.norm(f_t) / (c.mu_t * -f_z)), k))
    return best


def test_slip_threshold_is_the_planned_friction_use(peg):
    """With exact (elliptic) cones the grip holds when the simulated friction is 10 % above what the plan
    uses at its most demanding contact, and slips 15 % below it."""
    F, _, _, _ = planned_forces(peg, "optimize")
    rho, k = _friction_use(peg, F)
    assert 0.3 < rho < 0.9
    held, _ = verify(peg, method="optimize", vertices=f"{k},", timing=FAST, friction_scale=1.1 * rho)
    slipped, _ = verify(peg, method="optimize", vertices=f"{k},", timing=FAST, friction_scale=0.85 * rho)
    assert held["success"], held["reason"]
    assert not slipped["success"] and slipped["vertices"][0]["verdict"] in ("slipped", "lost contact")


def test_simulated_forces_balance_the_wrench(peg):
    """G f_sim + w_ext = 0 from MuJoCo's own contact forces (independent of the plan's numbers)."""
    g = peg.grasp
    _, check = verify(peg, method="optimize", vertices="0,40", timing=FAST)
    for run in check.runs:
        f_sim = run.f_sim[-10:].mean(axis=0)
        residual = g.G @ f_sim + run.wrench
        scale = np.abs(g.G).max() * np.abs(f_sim).max()
        assert np.abs(residual[:3]).max() < 2e-3 * np.abs(f_sim).max()
        assert np.abs(residual).max() < 2e-3 * scale


def test_vertex_choice(peg):
    from kdh_kb.math.hull import unique_row_indices
    from kdh_kb.models.contact import cone_margins
    from kdh_kb.physics.verify import choose_vertices
    g, W = peg.grasp, peg.force_area.vertices
    F, _, _, _ = planned_forces(peg, "optimize")
    distinct = unique_row_indices(W).tolist()
    assert len(distinct) == 8 and len({tuple(W[i]) for i in distinct}) == 8
    assert choose_vertices("all", g, W, F) == distinct
    assert choose_vertices("5,17", g, W, F) == [5, 17]

    def side(k):
        return min(float(cone_margins(c.model, F[k][sl], c.mu_t, c.mu_n, c.f_max)["side"])
                   for c, sl in zip(g.contacts, g.slices))
    two = choose_vertices("2", g, W, F)
    assert max(side(k) for k in two) <= min(side(k) for k in distinct if k not in two) + 1e-9


def test_verdict_held_by_stiffness_is_no_success(peg):
    """A run whose drift is small but whose fingers' stiffness carried the load is not 'held'."""
    from kdh_kb.physics.simulate import VertexRun
    from kdh_kb.physics.verify import Tolerances, judge
    g = peg.grasp
    n, nu = 5, g.D.shape[0]
    run = VertexRun(vertex=3, wrench=np.zeros(6), t=np.arange(n) * 0.1, drift=np.full(n, 0.01),
                    rotation_deg=np.zeros(n), f_sim=np.zeros((n, g.m)), f_plan=np.zeros(g.m),
                    f_plan_t=np.zeros((n, g.m)), slide=np.zeros(3), separated_at=[None] * 3,
                    slid_at=[None] * 3, drifted_at=None,
                    tau=np.full(nu, 1000.0), tau_clipped=[], extra={"stiffness_torque": np.r_[np.zeros(nu - 1), 200.0]})
    v = judge(run, g, Tolerances())
    assert v.verdict == "held by stiffness" and not v.held and v.culprit == "c3"
    run.extra["stiffness_torque"] = np.full(nu, 10.0)
    assert judge(run, g, Tolerances()).held
    run.slide, run.drifted_at = np.array([0.0, 0.3, 0.1]), 0.15
    v = judge(run, g, Tolerances())
    assert v.verdict == "slipped" and v.culprit == "c2"          # only the drift passed: the largest slide
    run.slid_at = [None, 0.12, None]
    run.separated_at = [None, None, 0.2]
    v = judge(run, g, Tolerances())
    assert v.verdict == "slipped" and v.culprit == "c2"          # the slide came first
    run.separated_at = [None, None, 0.1]
    v = judge(run, g, Tolerances())
    assert v.verdict == "lost contact" and v.culprit == "c3"     # the separation came first


def test_cli_unreachable_grasp_exit_2(tmp_path, capsys):
    text = find_task("peg_in_hole").read_text().replace("position: [0, 0, -175]", "position: [0, 0, -400]")
    path = tmp_path / "far_peg.yaml"
    path.write_text(text)
    assert main(["verify", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "cannot reach" in err and "far_peg.yaml" in err


def test_python_api():
    import kdh_kb
    doc, check = kdh_kb.verify("peg_in_hole", method="optimize", vertices="1", duration=0.2)
    assert doc["success"] and check.success and doc["summary"]["checked"] == 1


def test_cli_plot_writes_one_picture_per_vertex(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    rc = main(["verify", "peg_in_hole", "--vertices", "0,40", "--duration", "0.2", "--plot", str(tmp_path)])
    assert rc == 0
    pngs = sorted(p.name for p in tmp_path.iterdir())
    assert pngs == ["peg_in_hole_verify_vertex0.png", "peg_in_hole_verify_vertex40.png"]
    assert all((tmp_path / p).stat().st_size > 10000 for p in pngs)


def test_cli_no_forces_to_check_exit_1(capsys):
    """A grasp the optimizer cannot hold has no forces to simulate: exit 1 with the method's verdict."""
    assert main(["verify", "peg_slippery", "--vertices", "1"]) == 1
    assert "found no contact forces" in capsys.readouterr().out


def test_elliptic_cone_use_of_pf_is_the_papers_ratio(peg):
    from kdh_kb.models.contact import split_components
    from kdh_kb.physics.verify import elliptic_cone_use
    F, _, _, _ = planned_forces(peg, "optimize")
    for c, sl in zip(peg.grasp.contacts, peg.grasp.slices):
        f_t, f_z, _ = split_components(c.model, F[5][sl])
        assert elliptic_cone_use(c, F[5][sl]) == pytest.approx(np.linalg.norm(f_t) / (c.mu_t * -f_z))


class _SlideJoint:
    """A prismatic joint along ``axis`` then a fixed offset (the kind a URDF or MJCF hand brings)."""

    kind, offset, q_min, q_max, tau_min, tau_max = "prismatic", 0.0, -50.0, 50.0, -1e4, 1e4

    def __init__(self, axis, r_post):
        self.axis, self.r_post = np.asarray(axis, float), np.asarray(r_post, float)

    def transform(self, q):
        return np.eye(3), q * self.axis + self.r_post


def test_scene_of_a_slide_and_hinge_chain_matches_its_kinematics(peg):
    """A finger of a prismatic joint and two DH hinges: MuJoCo's tip site is the chain's tip centre."""
    import dataclasses

    from kdh_kb.models.kinematics import Finger, Hand, Joint
    from kdh_kb.physics.scene import joint_parts

    f1 = peg.grasp.hand.finger("1")
    joints = [_SlideJoint([0.6, 0.0, 0.8], [5.0, 0.0, 0.0]), Joint(a=55.0, alpha=0.0), Joint(a=54.0, alpha=0.0)]
    finger = Finger("1", f1.r_b_h, f1.A_b_h, joints, tip_radius=10.0)
    q = np.array([7.0, 0.4, -0.9])
    kind, axis, A_m, r_m, A_post, r_post = joint_parts(joints[0], 7.0)
    assert kind == "prismatic" and np.allclose(r_m + A_m @ r_post, joints[0].transform(7.0)[1])
    hand = Hand("h", [finger] + list(peg.grasp.hand.fingers[1:]))
    task = dataclasses.replace(peg, grasp=dataclasses.replace(peg.grasp))
    task.grasp.hand = hand
    m = mujoco.MjModel.from_xml_string(build_mjcf(task, q={"1": q}))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert m.jnt_type[m.joint("q_1_1").id] == mujoco.mjtJoint.mjJNT_SLIDE
    np.testing.assert_allclose(d.site_xpos[m.site("tip_1").id], finger.tip_center_hand(q), atol=1e-9)
    d.qpos[m.jnt_qposadr[m.joint("q_1_1").id]] = 2.0     # moving the slide moves the tip along its axis
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.site_xpos[m.site("tip_1").id], finger.tip_center_hand([2.0, 0.4, -0.9]), atol=1e-9)
