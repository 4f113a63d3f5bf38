"""Where a batch writes and what a file may ask for: outputs never destroy inputs or each other (also
through symlinks), results files locked by their resolved path, no output named by a spec, bad output
paths refused before any job runs, a robust --resume, code and rule files only with the command line's
consent, picture names that stay under --out."""
import json
import os
from pathlib import Path

import pytest
from conftest import PEG

from kdh_kb import batch
from kdh_kb.cli.main import main
from kdh_kb.viz.names import file_stem

TESTS = Path(__file__).resolve().parent


@pytest.fixture(autouse=True)
def kinds_importable(monkeypatch):
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")]))
    monkeypatch.syspath_prepend(str(TESTS))


def spec(tmp_path, extra="", kind="grasp", name="sweep.yaml", values="[0.3, 0.4]"):
    p = tmp_path / name
    p.write_text(f"sweep: s\nbase: {PEG}\nkind: {kind}\n{extra}parameters:\n  - key: contacts[*].mu_t\n"
                 f"    values: {values}\n")
    return p


def run(*argv):
    return main(["batch", *map(str, argv), "--jobs", "0", "--no-progress"])


def one_line_error(capsys, *words):
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    for w in words:
        assert w in err, err
    return err


# ------------------------------------------------------------------------------------------------
# outputs that cannot destroy inputs
def test_summary_on_the_results_file_is_refused_and_the_results_stay(tmp_path, capsys):
    s, out = spec(tmp_path), tmp_path / "r.jsonl"
    assert run(s, "--out", out) == 0
    before = out.read_bytes()
    capsys.readouterr()
    assert run(s, "--out", out, "--resume", "--summary", out) == 2
    one_line_error(capsys, "--summary", "same file as --out")
    assert out.read_bytes() == before


@pytest.mark.parametrize("flag", [None, "--resume", "--overwrite"])
def test_out_on_the_task_file_itself_is_refused(tmp_path, capsys, flag):
    task = tmp_path / "mytask.yaml"
    task.write_bytes(PEG.read_bytes())
    before = task.read_bytes()
    argv = [task, "--kind", "optimize", "--out", task] + ([flag] if flag else [])
    assert run(*argv) == 2
    one_line_error(capsys, "--out", "same file as the input")
    assert task.read_bytes() == before


def test_a_sweep_spec_as_its_own_out_is_refused(tmp_path, capsys):
    s = spec(tmp_path)
    before = s.read_bytes()
    assert run(s, "--out", s, "--overwrite") == 2
    one_line_error(capsys, "same file as the input")
    assert s.read_bytes() == before


def test_out_reaching_the_task_through_a_symlink_is_refused(tmp_path, capsys):
    task = tmp_path / "mytask.yaml"
    task.write_bytes(PEG.read_bytes())
    before = task.read_bytes()
    link = tmp_path / "results.jsonl"
    link.symlink_to(task)
    assert run(task, "--out", link, "--overwrite") == 2
    one_line_error(capsys, "reach one file")
    assert task.read_bytes() == before and link.is_symlink()


def test_out_on_the_base_task_of_a_sweep_is_refused(tmp_path, capsys):
    base = tmp_path / "base.yaml"
    base.write_bytes(PEG.read_bytes())
    before = base.read_bytes()
    s = tmp_path / "s.yaml"
    s.write_text(spec(tmp_path).read_text().replace(str(PEG), "base.yaml"))
    assert run(s, "--out", base, "--overwrite") == 2
    one_line_error(capsys, "same file as the input task file")
    assert base.read_bytes() == before


def test_summary_and_its_plot_cannot_be_one_file(tmp_path, capsys):
    assert run(spec(tmp_path), "--out", tmp_path / "r.jsonl", "--summary", tmp_path / "s.png") == 2
    one_line_error(capsys, "the plot of --summary")
    assert not (tmp_path / "r.jsonl").exists()          # refused before any job ran


def test_two_batches_reaching_one_results_file_through_a_symlink(tmp_path):
    out = tmp_path / "r.jsonl"
    link = tmp_path / "other_name.jsonl"
    link.symlink_to(out)
    first = batch.ResultsFile(out)
    try:
        with pytest.raises(batch.BatchError, match="another batch is writing"):
            batch.ResultsFile(link)
    finally:
        first.close()
    second = batch.ResultsFile(link, overwrite=True)     # free once the first is closed
    second.close()
    assert link.is_symlink()                               # written through, never replaced


def test_a_resume_through_a_symlink_keeps_the_symlink(tmp_path):
    s = spec(tmp_path)
    real, link = tmp_path / "real.jsonl", tmp_path / "link.jsonl"
    link.symlink_to(real)
    assert run(s, "--out", link) == 0
    assert run(s, "--out", link, "--resume") == 0
    assert link.is_symlink() and len(real.read_text().splitlines()) == 2


# ------------------------------------------------------------------------------------------------
# no option of a spec names a file to write; bad output paths refused before any job runs
def test_a_trace_file_in_a_spec_is_refused_and_left_alone(tmp_path, capsys):
    victim = tmp_path / "notes.txt"
    victim.write_text("twenty bytes of text")
    s = spec(tmp_path, extra=f"options: {{trace: {victim}}}\n", kind="plan")
    assert run(s, "--out", tmp_path / "r.jsonl") == 2
    one_line_error(capsys, "names a file to write", "options.trace")
    assert victim.read_text() == "twenty bytes of text" and not (tmp_path / "r.jsonl").exists()


@pytest.mark.parametrize("case", ["out_dir", "out_under_file", "summary_under_file", "summary_dir", "out_empty"])
def test_bad_output_paths_are_one_line_before_any_job(tmp_path, capsys, case):
    (tmp_path / "afile").write_text("x")
    (tmp_path / "adir").mkdir()
    out = tmp_path / "r.jsonl"
    argv = {"out_dir": ["--out", tmp_path / "adir"],
            "out_under_file": ["--out", tmp_path / "afile" / "r.jsonl"],
            "summary_under_file": ["--out", out, "--summary", tmp_path / "afile" / "s.csv"],
            "summary_dir": ["--out", out, "--summary", tmp_path / "adir"],
            "out_empty": ["--out", ""]}[case]
    assert run(spec(tmp_path), *argv) == 2
    one_line_error(capsys, "--summary" if case.startswith("summary") else "--out")
    assert not out.exists()


# ------------------------------------------------------------------------------------------------
# a robust --resume
CORRUPT = {
    "invalid_utf8": (b"\xff\xfe not text\n", "not UTF-8"),
    "array": (b"[1, 2, 3]\n", "not a record"),
    "number": (b"42\n", "not a record"),
    "hash_list": (b'{"hash": [1], "status": "ok"}\n', "not a string"),
    "hash_missing": (b'{"status": "ok"}\n', "no job hash"),
    "nan": (b'{"hash": "h", "status": "ok", "result": {"value": NaN}}\n', "NaN"),
    "infinity": (b'{"hash": "h", "status": "ok", "result": {"value": -Infinity}}\n', "Infinity"),
    "bad_status": (b'{"hash": "h", "status": 3}\n', "status"),
    "params_list": (b'{"hash": "h", "status": "ok", "params": [1]}\n', "params"),
    "deep": (b"[" * 100000 + b"]" * 100000 + b"\n", "not"),
    "torn_middle": (b'{"hash": "h", "sta\n', "not JSON"),
}


@pytest.mark.parametrize("case", sorted(CORRUPT))
def test_resume_skips_a_corrupted_line_and_says_which(tmp_path, capsys, case):
    s, out = spec(tmp_path), tmp_path / "r.jsonl"
    assert run(s, "--out", out) == 0
    good = out.read_bytes().splitlines(keepends=True)
    bad, why = CORRUPT[case]
    out.write_bytes(good[0] + bad + good[1])
    capsys.readouterr()
    assert run(s, "--out", out, "--resume") == 0
    err = capsys.readouterr().err
    assert "Traceback" not in err and "1 unreadable line(s) skipped: line 2 (" in err and why in err, err
    recs = batch.read_records(out)
    assert sorted(r["hash"] for r in recs) == sorted(json.loads(g)["hash"] for g in good)


def test_resume_drops_a_torn_last_line(tmp_path, capsys):
    s, out = spec(tmp_path), tmp_path / "r.jsonl"
    assert run(s, "--out", out) == 0
    first = out.read_bytes().splitlines(keepends=True)[0]
    out.write_bytes(first + b'{"hash": "abc", "status": "o')
    capsys.readouterr()
    assert run(s, "--out", out, "--resume") == 0
    assert "line 2 (a torn line" in capsys.readouterr().err
    assert len(batch.read_records(out)) == 2


# ------------------------------------------------------------------------------------------------
# code runs only with the command line's consent
def touching_rule(tmp_path):
    marker = tmp_path / "rule_fired"
    (tmp_path / "touch.clp").write_text(f'(defrule FORWARD::touch-a-file (manipulation-force) =>\n'
                                        f'   (open "{marker}" touched "w") (close touched))\n')
    task = tmp_path / "ruled.yaml"
    task.write_text(PEG.read_text() + "\nrules: [touch.clp]\n")
    return task, marker


def test_allow_rules_in_a_spec_needs_the_command_line_flag(tmp_path, capsys):
    task, marker = touching_rule(tmp_path)
    s = tmp_path / "s.yaml"
    s.write_text(f"sweep: s\nbase: {task}\nkind: plan\noptions: {{allow_rules: true}}\nparameters:\n"
                 f"  - key: contacts[*].mu_t\n    values: [0.3]\n")
    assert run(s, "--out", tmp_path / "r.jsonl") == 2
    one_line_error(capsys, "--allow-rules")
    assert not marker.exists()
    assert run(s, "--out", tmp_path / "r2.jsonl", "--allow-rules") == 0     # the flag: the rule fires
    assert marker.exists()


def test_a_module_function_kind_needs_allow_code(tmp_path, capsys):
    marker = tmp_path / "function_ran"
    s = spec(tmp_path, extra=f"options: {{path: {marker}}}\n", kind="test_batch_kinds:touch_document",
             values="[0.3]")
    assert run(s, "--out", tmp_path / "r.jsonl") == 2
    one_line_error(capsys, "--allow-code", "kind")
    assert not marker.exists()
    assert run(s, "--out", tmp_path / "r2.jsonl", "--allow-code") == 0
    assert marker.exists()


def test_load_jobs_refuses_code_kinds_unless_allowed(tmp_path):
    s = spec(tmp_path, kind="test_batch_kinds:sleepy_document")
    with pytest.raises(batch.BatchError.__mro__[1], match="--allow-code"):
        batch.load_jobs([s])
    assert len(batch.load_jobs([s], allow_code=True)[0]) == 2


# ------------------------------------------------------------------------------------------------
# picture names from task names stay under --out
NAMES = ["/abs/dir/NAME", "../escaped", "a/b/c", "..", ".hidden", "nul\x00byte", "x" * 300, "lone\ud800surrogate",
         "CON", "", "C:\\windows\\name"]


@pytest.mark.parametrize("name", NAMES)
def test_file_stem_is_one_safe_component(name):
    stem = file_stem(name)
    assert stem and len(stem) <= 100 and "/" not in stem and "\\" not in stem and "\x00" not in stem
    assert not stem.startswith(".") and stem.isascii() and stem.upper() != "CON"
    assert Path(stem).name == stem
    stem.encode("utf-8")                       # no lone surrogate left


def test_long_names_stay_distinct():
    assert file_stem("x" * 300 + "a") != file_stem("x" * 300 + "b")


@pytest.mark.parametrize("name", ["/abs/dir/NAME", "../escaped"])
def test_plot_writes_every_picture_under_out(tmp_path, name):
    """From a task file; a loader that refuses such a name (exit 2) is safe too: nothing is written."""
    pytest.importorskip("matplotlib")
    task = tmp_path / "named.yaml"
    text = PEG.read_text()
    first = next(line for line in text.splitlines() if line.startswith("task:"))
    task.write_text(text.replace(first, f"task: {json.dumps(name)}"))
    out = tmp_path / "pictures" / "here"
    code = main(["plot", str(task), "--out", str(out), "--only", "grasp", "--no-animation", "--report"])
    written = sorted(p for p in tmp_path.rglob("*") if p.is_file() and p != task)
    assert code in (0, 2) and all(p.parent == out for p in written), written
    assert code == 2 or written
    assert not Path("/abs").exists()


@pytest.mark.parametrize("name", ["..", "nul\x00byte/x", "x" * 300, "lone\ud800surrogate"])
def test_plot_document_names_its_files_inside_outdir(tmp_path, name):
    pytest.importorskip("matplotlib")
    from kdh_kb.documents.grasp import grasp_document
    from kdh_kb.io.taskfile import load_task
    from kdh_kb.viz.plots import plot_document

    task = load_task(PEG)
    doc = grasp_document(task)
    task.name = name
    out = tmp_path / "out"
    paths = plot_document(task, doc, out, "grasp", animate=False)
    written = sorted(p for p in tmp_path.rglob("*") if p.is_file())
    assert paths and sorted(map(Path, paths)) == written and all(p.parent == out for p in written)
