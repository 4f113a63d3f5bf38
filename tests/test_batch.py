"""Batch jobs without worker processes: sweep specs and their errors, expansion, hashes, results file,
summary and thresholds."""
import copy
import hashlib
import json
import re

import numpy as np
import pytest
import yaml
from conftest import PEG

from kdh_kb import __version__, batch
from kdh_kb.documents.contract import jsonable
from kdh_kb.documents.grasp import grasp_document
from kdh_kb.errors import TaskError
from kdh_kb.io.sweep import parse_key_path
from kdh_kb.io.taskfile import build_task, load_task


def spec_file(tmp_path, text, name="sweep.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


GRID = f"""sweep: grid
base: {PEG}
kind: grasp
parameters:
  - key: contacts[*].mu_t
    values: [0.1, 0.2, 0.3]
  - key: force_area.scale
    linspace: [0.5, 1.5, 3]
"""


# ------------------------------------------------------------------------------------------------
def test_key_paths_parse_and_set():
    assert parse_key_path("contacts[*].mu_t") == ["contacts", "*", "mu_t"]
    assert parse_key_path("force_area.box.fx[1]") == ["force_area", "box", "fx", 1]
    data = {"contacts": [{"mu_t": 0.3}, {"mu_t": 0.3}], "force_area": {}}
    batch.set_key(data, parse_key_path("contacts[*].mu_t"), 0.1)
    batch.set_key(data, parse_key_path("contacts[1].f_max"), 5.0)
    batch.set_key(data, parse_key_path("optimizer.solver"), "socp")    # a missing section is created
    assert data == {"contacts": [{"mu_t": 0.1}, {"mu_t": 0.1, "f_max": 5.0}], "force_area": {},
                    "optimizer": {"solver": "socp"}}
    with pytest.raises(KeyError, match=r"'contacts' has 2 items, so \[5\] is out of range"):
        batch.set_key(data, parse_key_path("contacts[5].mu_t"), 1.0)
    with pytest.raises(KeyError, match="'force_area' is not a list"):
        batch.set_key(data, parse_key_path("force_area[0]"), 1.0)


def test_grid_expansion_builds_the_modified_tasks(tmp_path):
    jobs, specs = batch.load_jobs([spec_file(tmp_path, GRID)])
    assert len(jobs) == 9 and [j["index"] for j in jobs] == list(range(9))
    assert [tuple(j["params"].values()) for j in jobs] == [(mu, s) for mu in (0.1, 0.2, 0.3) for s in (0.5, 1.0, 1.5)]
    base = load_task(PEG)
    for job in jobs:
        task = build_task(copy.deepcopy(job["data"]), PEG)
        mu, scale = job["params"].values()
        assert all(c.mu_t == mu for c in task.grasp.contacts)
        np.testing.assert_allclose(task.force_area.vertices, scale * base.force_area.vertices)
    # the base task's data is never modified
    assert yaml.safe_load(PEG.read_text())["contacts"][0]["mu_t"] == 0.3


def test_hash_is_sha256_of_the_canonical_inputs(tmp_path):
    jobs, _ = batch.load_jobs([spec_file(tmp_path, GRID)])
    j = jobs[4]
    payload = json.dumps({"kind": "grasp", "options": {}, "task": j["data"], "kdh_kb": __version__},
                         sort_keys=True, separators=(",", ":"))
    assert j["hash"] == hashlib.sha256(payload.encode()).hexdigest()
    assert len({j["hash"] for j in jobs}) == 9
    # key order does not matter, values do
    reordered = dict(reversed(list(j["data"].items())))
    assert batch.job_hash("grasp", {}, reordered) == j["hash"]
    assert batch.job_hash("plan", {}, j["data"]) != j["hash"]
    # a spec elsewhere naming the same task content gives the same hashes; a repeated value runs once
    other = tmp_path / "sub"
    other.mkdir()
    again, _ = batch.load_jobs([spec_file(other, GRID.replace("[0.1, 0.2, 0.3]", "[0.1, 0.2, 0.3, 0.2]"))])
    assert [a["hash"] for a in again] == [j["hash"] for j in jobs]


def test_random_sample_is_seeded_and_within_bounds(tmp_path):
    text = f"""sweep: r
base: {PEG}
kind: grasp
sample: random
samples: 12
seed: 7
parameters:
  - key: contacts[*].mu_t
    uniform: [0.2, 0.6]
  - key: contacts[0].f_max
    integers: [1000, 3000]
  - key: optimizer.solver
    values: [lp, socp]
"""
    a, _ = batch.load_jobs([spec_file(tmp_path, text)])
    b, _ = batch.load_jobs([spec_file(tmp_path, text, "copy.yaml")])
    c, _ = batch.load_jobs([spec_file(tmp_path, text.replace("seed: 7", "seed: 8"), "other.yaml")])
    assert [j["hash"] for j in a] == [j["hash"] for j in b]
    assert [j["hash"] for j in a] != [j["hash"] for j in c]
    rng = np.random.default_rng(7)           # the documented draw, rebuilt independently
    mus = rng.uniform(0.2, 0.6, 12)
    fmax = rng.integers(1000, 3000, 12, endpoint=True)
    solver = rng.integers(0, 2, 12)
    assert [j["params"]["contacts[*].mu_t"] for j in a] == pytest.approx(mus)
    assert [j["params"]["contacts[0].f_max"] for j in a] == fmax.tolist()
    assert [j["params"]["optimizer.solver"] for j in a] == [["lp", "socp"][k] for k in solver]


def test_plain_task_files_are_one_job_each(tmp_path):
    jobs, specs = batch.load_jobs([str(PEG), "peg_in_hole"], kind="grasp")
    assert len(jobs) == 1 and specs == []      # the same content twice is one job
    assert jobs[0]["params"] == {} and jobs[0]["kind"] == "grasp"


# ------------------------------------------------------------------------------------------------
# spec errors name the file, the key and the line
@pytest.mark.parametrize("change, where, message", [
    (("kind: grasp", "kind: grasp\nsampel: grid"), ":1: at '<top>'", r"unknown key\(s\) \['sampel'\]"),
    (("key: force_area.scale", "key: force_area..scale"), ":7: at 'parameters[1].key'", "is not a key path"),
    (("key: force_area.scale", "key: contacts[7].mu_t"), ":7: at 'parameters[1].key'",
     r"does not fit the base task .*'contacts' has 3 items, so \[7\] is out of range"),
    (("[0.1, 0.2, 0.3]", "[0.1, -0.2]"), ":6: at 'parameters[0].values'",
     r"the value -0.2 for 'contacts\[\*\].mu_t' makes an invalid task.*minimum of 0"),
    (("kind: grasp", "kind: grasp\noptions: {solver: lp}"), ":4: at 'options'",
     r"job kind 'grasp' takes no option\(s\) \['solver'\]"),
    (("kind: grasp", "kind: graps"), ":3: at 'kind'", "'graps' is not a job kind"),
    (("linspace: [0.5, 1.5, 3]", "linspace: [0.5, 1.5, 3]\n    values: [1]"), ":7: at 'parameters[1]'",
     r"give exactly one of \['values', 'linspace', 'uniform', 'integers'\]"),
    (("linspace: [0.5, 1.5, 3]", "uniform: [0.5, 1.5]"), ":8: at 'parameters[1].uniform'",
     "draws random values: use it with sample: random"),
    (("kind: grasp", "kind: grasp\nsample: random"), ":4: at 'sample'", "sample: random needs 'samples'"),
    (("key: force_area.scale", "key: contacts[*].mu_t"), ":7: at 'parameters[1].key'", "is swept twice"),
])
def test_bad_spec_says_file_key_line(tmp_path, change, where, message):
    p = spec_file(tmp_path, GRID.replace(*change))
    with pytest.raises(TaskError) as exc:
        batch.load_jobs([p])
    text = str(exc.value)
    assert f"{p}{where}" in text, text
    assert re.search(message, text), text


def test_bad_base_task_is_reported_at_the_base_key(tmp_path):
    p = spec_file(tmp_path, GRID.replace(str(PEG), "no_such_task.yaml"))
    with pytest.raises(TaskError, match=rf"{p}:2: at 'base': base task 'no_such_task.yaml' cannot be used: "
                                        r".*cannot read"):
        batch.load_jobs([p])


def test_missing_kind_module_is_a_clear_error(tmp_path):
    p = spec_file(tmp_path, GRID.replace("kind: grasp", "kind: no_such_module:doc"))
    with pytest.raises(batch.BatchError, match="needs the module no_such_module, which cannot be imported"):
        batch.load_jobs([p], allow_code=True)


# ------------------------------------------------------------------------------------------------
def test_serial_run_records_match_the_document_function(tmp_path):
    """Each ok record's result is the grasp document of the modified task, made JSON; a job whose
    contact leaves the surface fails with its own error and the others go on."""
    text = GRID.replace("linspace: [0.5, 1.5, 3]", "values: [1.0]").replace(
        "  - key: force_area.scale", "  - key: contacts[0].u\n    values: [[90, 0], [90, 300]]\n"
                                     "  - key: force_area.scale")
    jobs, _ = batch.load_jobs([spec_file(tmp_path, text)])
    out = tmp_path / "r.jsonl"
    counts = batch.run_batch(jobs, out, workers=0, progress=False)
    assert counts == {"total": 6, "skipped": 0, "ran": 6, "ok": 3, "error": 3, "timeout": 0}
    records = batch.read_records(out)
    assert sorted(r["index"] for r in records) == list(range(6))
    for r in records:
        job = jobs[r["index"]]
        assert r["hash"] == job["hash"] and r["params"] == job["params"]
        if job["params"]["contacts[0].u"] == [90, 300]:
            assert r["status"] == "error" and r["result"] is None
            assert "contacts[0].u" in r["error"] and "outside the side surface" in r["error"]
        else:
            expect = json.loads(json.dumps(jsonable(grasp_document(build_task(job["data"], PEG)))))
            assert r["status"] == "ok" and r["error"] is None and r["result"] == expect
    assert "NaN" not in out.read_text()


def test_results_file_refuses_to_mix_and_resume_keeps_one_line_per_job(tmp_path):
    out = tmp_path / "r.jsonl"
    recs = [{"hash": "a", "status": "ok"}, {"hash": "b", "status": "error"}, {"hash": "a", "status": "ok"},
            {"hash": "c", "status": "timeout"}]
    out.write_text("".join(json.dumps(r) + "\n" for r in recs) + '{"hash": "d", "sta')   # torn last line
    with pytest.raises(batch.BatchError, match=r"already holds 4 record\(s\): pass --resume"):
        batch.ResultsFile(out)
    rf = batch.ResultsFile(out, resume=True)
    rf.close()
    assert rf.done == {"a"}
    assert [json.loads(line) for line in out.read_text().splitlines()] == [{"hash": "a", "status": "ok"}]


def test_two_batches_cannot_write_one_results_file(tmp_path):
    out = tmp_path / "r.jsonl"
    first = batch.ResultsFile(out)
    with pytest.raises(batch.BatchError, match=rf"another batch is writing {out} \(it holds {out}.lock\)"):
        batch.ResultsFile(out, resume=True)
    first.append({"hash": "a", "status": "ok"})
    first.close()                 # the lock file stays (removing it could let two batches in); the lock is free
    again = batch.ResultsFile(out, resume=True)       # free again once the first is closed
    assert again.done == {"a"}
    again.close()


def test_summary_table_csv_and_threshold():
    """Success rate per point; the threshold is the smallest value whose jobs all succeed."""
    def rec(mu, s, ok, value=None, status="ok"):
        return {"params": {"mu": mu, "s": s}, "status": status,
                "result": None if status != "ok" else {"success": ok, "value": value}}
    records = [rec(0.1, 1, False, -2.0), rec(0.2, 1, True, 1.0), rec(0.3, 1, True, 3.0), rec(0.3, 1, True, 5.0),
               rec(0.1, 2, False, -1.0), rec(0.2, 2, False, None, "timeout"), rec(0.3, 2, True, 2.0)]
    rows, figures = batch.summarize(records, ["mu", "s"])
    assert figures == ["value"]
    by = {(r["mu"], r["s"]): r for r in rows}
    assert by[(0.3, 1)]["n"] == 2 and by[(0.3, 1)]["value"] == 4.0 and by[(0.3, 1)]["success_rate"] == 1.0
    assert by[(0.2, 2)]["timeout"] == 1 and by[(0.2, 2)]["value"] is None and by[(0.2, 2)]["success_rate"] == 0
    th = {t["others"]["s"]: t for t in batch.thresholds(rows, ["mu", "s"], "mu")}
    assert th[1]["smallest_success"] == 0.2 and th[1]["largest_failure"] == 0.1 and th[1]["monotone"]
    assert th[2]["smallest_success"] == 0.3 and th[2]["monotone"]
    table = batch.format_table(rows, ["mu", "s"], figures)
    assert table.splitlines()[0].split(" | ")[0].strip() == "mu" and len(table.splitlines()) == 2 + 6


def test_threshold_not_monotone_is_said():
    rows = [{"mu": 0.1, "success_rate": 1.0}, {"mu": 0.2, "success_rate": 0.0}, {"mu": 0.3, "success_rate": 1.0}]
    (t,) = batch.thresholds(rows, ["mu"], "mu")
    assert t["smallest_success"] == 0.1 and t["largest_failure"] == 0.2 and not t["monotone"]


def test_bundled_sweep_specs_expand():
    """Every tasks/sweep_*.yaml loads and expands (to grasp jobs when its own kind is not there yet)."""
    from kdh_kb.resources import tasks_dir
    specs = sorted(tasks_dir().glob("sweep_*.yaml"))
    assert specs
    for path in specs:
        kind = yaml.safe_load(path.read_text()).get("kind", "plan")
        try:
            batch.resolve_kind(kind)
        except batch.BatchError:
            kind = "grasp"
        jobs, (spec,) = batch.load_jobs([path], kind=kind)
        assert len(jobs) == (spec.samples or np.prod([len(a) for a in batch.parameter_axes(spec)]))


def test_binned_success_counts_by_hand():
    recs = [{"params": {"mu": mu}, "status": "ok", "result": {"success": ok}}
            for mu, ok in [(0.0, False), (0.1, False), (0.45, True), (0.5, False), (0.95, True), (1.0, True)]]
    b = batch.binned_success(recs, "mu", bins=2)           # [0, 0.5) and [0.5, 1]
    assert [(x["lo"], x["hi"], x["n"]) for x in b] == [(0.0, 0.5, 3), (0.5, 1.0, 3)]
    assert [x["success_rate"] for x in b] == pytest.approx([1 / 3, 2 / 3])


def test_summary_groups_by_kind_and_task_when_mixed():
    recs = [{"kind": k, "task": "peg", "params": {"mu": 0.3}, "status": "ok", "result": {"success": k == "plan"}}
            for k in ("plan", "optimize")]
    rows, _ = batch.summarize(recs, ["kind", "mu"])
    assert [(r["kind"], r["success_rate"]) for r in rows] == [("optimize", 0.0), ("plan", 1.0)]


def test_progress_lines_and_bar():
    import io
    s = io.StringIO()
    p = batch.Progress(20, stream=s, bar=False)
    for k in range(20):
        p.update("error" if k == 3 else "ok")
    lines = s.getvalue().splitlines()
    assert len(lines) == 10 and lines[-1].startswith("batch: 20/20 jobs (19 ok, 1 error), ")
    assert "jobs/s" in lines[0] and "ETA" in lines[0]
    s = io.StringIO()
    p = batch.Progress(4, initial=1, stream=s, bar=True)
    for _ in range(3):
        p.update("ok")
    p.close()
    assert "4/4" in s.getvalue() and "job/s" in s.getvalue()


def test_the_documented_grid_spec_is_valid(tmp_path):
    """docs/batch.md's example spec loads as written (480 = 30 x 2 x 2 x 2 x 2 jobs)."""
    from conftest import ROOT
    text = (ROOT / "docs" / "batch.md").read_text()
    block = re.search(r"```yaml\n(sweep: peg_grid.*?)```", text, re.DOTALL).group(1)
    jobs, (spec,) = batch.load_jobs([spec_file(tmp_path, block)])
    assert len(jobs) == 480 and spec.kind == "optimize"


def test_allow_rules_flag_lets_plan_jobs_load_their_rule_files(tmp_path, capsys):
    """A task with its own rule file fails in a batch without --allow-rules and plans with it."""
    import json

    from conftest import TASKS

    from kdh_kb.cli.main import main

    out = tmp_path / "r.jsonl"
    task = str(TASKS / "peg_extra_rule.yaml")
    assert main(["batch", task, "--kind", "plan", "--out", str(out), "--jobs", "0", "--no-progress"]) == 1
    refused = json.loads(out.read_text().splitlines()[-1])
    assert refused["status"] == "error" and "allow-rules" in refused["error"]
    out2 = tmp_path / "r2.jsonl"
    assert main(["batch", task, "--kind", "plan", "--out", str(out2), "--jobs", "0", "--no-progress",
                 "--allow-rules"]) == 0
    planned = json.loads(out2.read_text().splitlines()[-1])
    assert planned["status"] == "ok" and planned["result"]["success"] is True
    assert planned["hash"] != refused["hash"]      # the option is part of the job's inputs


def test_a_typo_in_plan_options_is_refused_before_any_job_runs(tmp_path):
    from kdh_kb.batch import BatchError, check_options

    errors = []
    check_options("plan", {"explian": True}, errors.append)
    assert errors and "takes no option(s) ['explian']" in errors[0] and "allow_rules" in errors[0]
    check_options("plan", {"explain": True, "allow_rules": True}, lambda msg: (_ for _ in ()).throw(BatchError(msg)))


def test_the_summary_table_says_what_its_columns_mean():
    words = batch.table_legend(["value"])
    assert "success_rate: the share of the jobs whose document says success" in words
    assert "ok / error / timeout: how the jobs ended" in words and "value: the mean over the ok jobs" in words
