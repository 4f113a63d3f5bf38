"""Messages a user sees from the command line: each test provokes one mistake and checks what it says."""
import pytest
from conftest import PEG

from kdh_kb.cli.main import main
from kdh_kb.errors import TaskError
from kdh_kb.io.taskfile import load_task_text

PEG_TEXT = PEG.read_text()


def load_fails(text):
    with pytest.raises(TaskError) as err:
        load_task_text(text, "bad.yaml")
    return str(err.value)


def test_unknown_builtin_hand_is_named_not_reported_as_unknown_keys():
    # the schema's hand is one of: none, {builtin, tau_limit}, {name, fingers}; a typo in the builtin's
    # name used to be explained by the inline-hand branch ("'builtin', 'tau_limit' were unexpected")
    msg = load_fails(PEG_TEXT.replace("builtin: kdh", "builtin: kdx"))
    assert "bad.yaml:23" in msg and "'kdx' is not one of ['kdh']" in msg, msg
    assert "unexpected" not in msg, msg


def test_typo_in_builtin_hand_key_names_the_key():
    msg = load_fails(PEG_TEXT.replace("tau_limit: 1.5e6", "tau_limt: 1.5e6"))
    assert "unknown key(s) ['tau_limt']" in msg and "'tau_limit'" in msg, msg


def test_compare_offers_allow_rules_that_its_refusal_names(capsys):
    # the planner row refuses a task's rule files and says "--allow-rules": compare must accept that flag
    task = str(PEG.parent / "peg_extra_rule.yaml")
    assert main(["compare", task]) == 0
    out = capsys.readouterr().out
    planner_row = next(l for l in out.splitlines() if l.startswith("planner (section 5)"))
    assert "failed" in planner_row and "--allow-rules" in planner_row, out
    assert main(["compare", task, "--allow-rules"]) == 0
    out = capsys.readouterr().out
    planner_row = next(l for l in out.splitlines() if l.startswith("planner (section 5)"))
    assert planner_row.split()[3] == "yes", out


def test_plot_offers_allow_rules_that_its_skipped_plan_names(capsys, tmp_path):
    task = str(PEG.parent / "peg_extra_rule.yaml")
    assert main(["plot", task, "--out", str(tmp_path / "no"), "--only", "plan"]) == 0
    err = capsys.readouterr().err
    assert "plan: skipped" in err and "--allow-rules" in err, err
    assert not (tmp_path / "no" / "peg_extra_rule_plan_cones.png").exists()
    assert main(["plot", task, "--out", str(tmp_path / "yes"), "--only", "plan", "--allow-rules"]) == 0
    assert "skipped" not in capsys.readouterr().err
    assert (tmp_path / "yes" / "peg_extra_rule_plan_cones.png").stat().st_size > 0


def test_optimize_refuses_fewer_than_one_start_or_worker(capsys):
    # the task file's optimizer.hj.starts / workers must be >= 1; the flags were taken as 0 or -1 silently
    for flag, value in (("--starts", "0"), ("--workers", "0"), ("--workers", "-1")):
        assert main(["optimize", str(PEG), "--solver", "parallel-hooke-jeeves", flag, value]) == 2
        err = capsys.readouterr().err
        assert f"argument {flag}: must be at least 1, got {value}" in err, err


def _quick_forces_task(tmp_path):
    text = PEG_TEXT.replace("sampling: {x: 2.5, z: 3, phi_y: 3.5}", "sampling: {x: 10, z: 6, phi_y: 14}")
    text = text.replace("depth: {start: -1, end: 30, step: 0.25}", "depth: {start: -1, end: 30, step: 1}")
    p = tmp_path / "peg.yaml"
    p.write_text(text)
    return p


def test_forces_out_and_plot_into_unwritable_places_exit_2_with_the_path(tmp_path, capsys):
    task = str(_quick_forces_task(tmp_path))
    missing = tmp_path / "no_such_dir" / "peg_sim.yaml"
    assert main(["forces", task, "--out", str(missing)]) == 2
    err = capsys.readouterr().err
    assert f"--out: cannot write the task file {missing}: No such file or directory" in err, err
    assert "Traceback" not in err
    a_file = tmp_path / "peg.yaml"   # a file where a directory is wanted
    assert main(["forces", task, "--plot", str(a_file)]) == 2
    err = capsys.readouterr().err
    assert f"--plot: cannot write the pictures into {a_file}: File exists" in err, err


def test_simulate_csv_into_a_file_exits_2_with_the_path(tmp_path, capsys):
    head = PEG_TEXT[:PEG_TEXT.index("\nmotions:")]
    task = tmp_path / "short.yaml"
    task.write_text(head + "\nmotions:\n  - type: FREE_MOVE\n    motion_spec: {s_ges: -1, steps: 3}\n")
    assert main(["simulate", str(task), "--csv", str(task)]) == 2
    err = capsys.readouterr().err
    assert f"--csv: cannot write the CSV files into {task}: File exists" in err, err
    assert main(["simulate", str(task), "--csv", str(tmp_path / "csv")]) == 0
    assert (tmp_path / "csv" / "steps.csv").read_text().count("\n") == 1 + 4   # header, the start and 3 steps


def _with_joint_angles(mapping_text):
    return PEG_TEXT.replace("\ncontacts:", f"\njoint_angles: {mapping_text}\ncontacts:", 1)


def test_joint_angles_of_the_wrong_length_or_finger_are_task_errors_with_their_line():
    # a wrong length used to escape as a ValueError traceback from the kinematics
    line = PEG_TEXT[:PEG_TEXT.index("\ncontacts:")].count("\n") + 2
    msg = load_fails(_with_joint_angles("{1: [0, 0]}"))
    assert f"bad.yaml:{line}" in msg and "joint_angles[1]" in msg and "finger 1 has 3 joints, got 2" in msg, msg
    msg = load_fails(_with_joint_angles("{9: [0, 0, 0]}"))
    assert "joint_angles[9]" in msg and "fingers 1..3, not 9" in msg, msg


def test_joint_angles_that_miss_the_contact_are_refused_with_the_distance():
    import numpy as np

    from kdh_kb.io.taskfile import load_task
    g = load_task(PEG).grasp
    q_deg = np.rad2deg(g.joint_angles["2"])
    # the IK's own angles (to 1e-6 deg) are accepted and kept
    t = load_task_text(_with_joint_angles("{2: %s}" % np.round(q_deg, 6).tolist()), "ok.yaml")
    assert np.allclose(t.grasp.joint_angles["2"], g.joint_angles["2"], atol=1e-7)
    # 5 deg off at the first joint: the tip centre moves by r * 5 deg, r its distance from the joint axis
    q_bad = q_deg + [5, 0, 0]
    msg = load_fails(_with_joint_angles("{2: %s}" % q_bad.tolist()))
    finger = g.hand.finger("2")
    miss = np.linalg.norm(finger.forward_hand(np.deg2rad(q_bad))[0] - g.tip_center_target(g.contacts[1]))
    assert miss > 1 and f"fingertip centre is {miss:.4g} length units from where it touches contact c2" in msg, msg


def test_a_point_off_a_sphere_names_the_distance_once():
    text = ("task: t\nobject: {shape: sphere, radius: 20, position: [0, 0, 0]}\n"
            "contacts:\n  - {model: PF, point: [0, 0, 25], mu_t: 0.5, f_max: 100}\n"
            "force_area:\n  vertices: [[0, 0, -1, 0, 0, 0]]\n")
    msg = load_fails(text)
    assert "bad.yaml:4" in msg and "contacts[0].point" in msg, msg
    assert "is 5 length units off the sphere's surface (or outside it)" in msg, msg


def test_a_sweep_spec_given_as_a_task_says_to_use_batch(capsys):
    assert main(["validate", "sweep_peg_friction"]) == 2
    err = capsys.readouterr().err
    assert "sweep_peg_friction.yaml:" in err and "a sweep spec" in err and "kdh-plan batch" in err, err
    assert "is a required property" not in err


def test_validate_also_checks_motions_simulator_and_rule_files(tmp_path, capsys):
    # these used to pass `validate` and fail only in `simulate` / `forces` / `plan --allow-rules`
    head = PEG_TEXT[:PEG_TEXT.index("\nmotions:")]
    bad_move = head + "\nmotions:\n  - type: FREE_MOVE\n    motion_spec: {s_ges: -1}\n    sensor_spec:\n" \
                      "      - {kind: margin, below: 0}\n"
    line = bad_move.count("\n") - 1    # the sensor_spec line
    cases = {
        "move.yaml": (bad_move, f"move.yaml:{line}", "only a GUARDED_MOVE takes a sensor_spec"),
        "hole.yaml": (PEG_TEXT.replace("hole_radius: 12.6 ", "hole_radius: 12.0 "), "at 'simulator'",
                      "hole radius R must exceed the peg radius r"),
        "tol.yaml": (PEG_TEXT.replace("  y: [0, 0]", "  y: [-1, 1]"), "at 'tolerances.y'",
                     "tolerances.y must be [0, 0]"),
        "rules.yaml": (PEG_TEXT + "\nrules: [missing.clp]\n", "at 'rules[0]'", "rule file missing.clp not found"),
    }
    for name, (text, where, what) in cases.items():
        p = tmp_path / name
        p.write_text(text)
        assert main(["validate", str(p)]) == 2, name
        err = capsys.readouterr().err
        assert where in err and what in err, err
    assert main(["validate", str(PEG)]) == 0
    assert "motions (3 moves) and simulator checked" in capsys.readouterr().out


def test_a_missing_task_path_is_not_replaced_by_the_bundled_file_of_that_name(tmp_path, monkeypatch, capsys):
    from kdh_kb.resources import find_task, tasks_dir
    monkeypatch.chdir(tmp_path)                      # outside the source tree
    assert find_task("peg_in_hole") == tasks_dir() / "peg_in_hole.yaml"
    assert find_task("tasks/peg_in_hole.yaml") == tasks_dir() / "peg_in_hole.yaml"   # as the docs write it
    typo = tmp_path / "my_tasks" / "peg_in_hole.yaml"
    assert find_task(str(typo)) == typo
    assert main(["plan", str(typo)]) == 2
    err = capsys.readouterr().err
    assert f"{typo}: cannot read the task file: No such file or directory" in err, err


def test_bench_list_prints_whole_first_sentences(capsys):
    # the first docstring line alone cut descriptions mid-sentence ("... vs a per-vertex")
    assert main(["bench", "--list"]) == 0
    out = capsys.readouterr().out
    statics = next(l for l in out.splitlines() if l.startswith("statics:"))
    assert statics.endswith("least-squares loop (the plain way), same run."), statics
