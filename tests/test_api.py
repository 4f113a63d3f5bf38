"""The public API ``import kdh_kb as kb``: cheap import, bundled names from anywhere, typed results that
hold exactly the commands' JSON documents, errors importable from the top."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import kdh_kb as kb
from kdh_kb import errors
from kdh_kb.cli.main import main


def test_import_kdh_kb_loads_no_numerics():
    code = "import sys, kdh_kb; print(sorted(m for m in ('numpy', 'clips', 'scipy', 'kdh_kb.api') if m in sys.modules))"
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert run.stdout.strip() == "[]"


def test_errors_import_from_the_top_and_are_the_ones_raised():
    for name in ("KdhError", "TaskError", "UnreachableError", "GraspError", "InfeasibleError", "RuleEngineError"):
        assert getattr(kb, name) is getattr(errors, name)
    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        kb.nonsense  # noqa: B018


def test_bundled_names_load_from_any_folder_and_a_typo_names_the_nearest(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    task = kb.load_task("peg_in_hole")
    assert task.name == "peg_in_hole" and len(task.force_area.vertices) == 64
    assert kb.load_task(task) is task
    with pytest.raises(kb.TaskError, match=r"did you mean peg_in_hole\b"):
        kb.load_task("peg_in_hol")
    assert "peg_in_hole" in kb.list_tasks()


def test_plan_result_holds_the_plan_commands_document(capsys):
    res = kb.plan("peg_in_hole")
    assert isinstance(res, kb.PlanResult) and res.success
    assert main(["plan", "peg_in_hole", "--json"]) == 0
    cli = json.loads(capsys.readouterr().out)
    ours = json.loads(res.to_json())
    for key in ("lambda", "stability_interval", "psi", "contact_forces", "grip_matrix", "success"):
        assert ours[key] == cli[key], key
    assert np.allclose(res.lam, cli["lambda"]) and res.stability_interval == tuple(cli["stability_interval"])
    assert res["psi"] == res.psi == cli["psi"]


def test_optimize_takes_the_solver_and_options_and_fails_with_a_verdict():
    socp = kb.optimize("peg_in_hole", solver="socp")
    assert socp.solver == "socp" and socp.success and socp.lam.shape == (3,)
    assert socp.checks["equilibrium_residual"] < 1e-6
    lp = kb.optimize("peg_in_hole", solver="lp", pyramid="inscribed")
    assert socp.checks["worst_cone_margin"] >= lp.checks["worst_cone_margin"] - 1e-6   # pyramid inside cone
    bad = kb.optimize("peg_slippery")
    assert not bad.success and bad.verdict
    with pytest.raises(kb.KdhError):
        kb.optimize("peg_in_hole", solver="simplex")


def test_simulate_and_plan_failures_do_not_raise():
    res = kb.plan("peg_slippery")
    assert not res.success and "Rule 2" in res.verdict
    sim = kb.simulate("peg_in_hole", forces=False)
    assert isinstance(sim, kb.SimulateResult) and len(sim.steps) == sim["summary"]["steps"]
    assert [m["name"] for m in sim.moves] == [m.name for m in kb.load_task("peg_in_hole").motions]


def test_kb_batch_stays_the_function_beside_the_batch_package(tmp_path):
    import kdh_kb.batch.jobs  # noqa: F401  (binds the subpackage on kdh_kb)

    from kdh_kb import batch

    assert callable(kb.batch) and callable(batch.load_jobs)          # the API's function and the package
    res = kb.batch("peg_in_hole", out=tmp_path / "r.jsonl", kind="grasp", jobs=0)
    assert res.success and res.counts["ok"] == 1 and res.records()[0]["status"] == "ok"


def test_the_lazy_names_are_the_apis():
    from kdh_kb import api

    assert set(kb._API) == set(api.__all__)
    assert {"plan", "optimize", "TaskError", "verify"} <= set(kb.__all__)
