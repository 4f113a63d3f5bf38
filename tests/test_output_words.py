"""Plain output: distances with their unit, counts in words instead of raw dicts, compare columns aligned
whatever ndim."""
from __future__ import annotations

from kdh_kb.cli.forces import counts_in_words
from kdh_kb.cli.main import main
from kdh_kb.errors import UnreachableError
from kdh_kb.resources import find_task


def test_an_unreachable_contact_says_its_distance_in_the_task_unit(tmp_path, capsys):
    assert "stays 193 mm away" in UnreachableError("2", 193.2).describe("mm")
    assert "stays 193 length units away" in str(UnreachableError("2", 193.2))
    text = find_task("peg_in_hole").read_text().replace("position: [0, 0, -175]", "position: [0, 0, -475]")
    bad = tmp_path / "far.yaml"
    bad.write_text(text)
    assert main(["validate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "cannot reach its contact" in err and " mm away from the target" in err


def test_counts_read_as_words_most_first():
    assert counts_in_words({"free": 2, "jammed": 6, "bottom": 2}) == "jammed 6, bottom 2, free 2"


def test_compare_columns_line_up_at_ndim_6(capsys):
    assert main(["compare", "four_finger_box"]) == 0
    lines = capsys.readouterr().out.splitlines()
    head, rows = lines[1], [ln for ln in lines[3:] if ln.split()[-1].replace(".", "").isdigit()]
    col = head.index("worst cone margin") + len("worst cone margin")
    assert len(rows) >= 4
    for ln in rows:                      # each margin ends under the end of its header
        assert ln[col - 1] != " " and ln[col] == " ", ln


def test_grid_values_carry_no_float_noise():
    from kdh_kb.batch import jobs as runner

    jobs, _ = runner.load_jobs([str(find_task("sweep_peg_friction"))])
    values = [j["params"]["contacts[*].mu_t"] for j in jobs]
    assert values[1] == 0.04 and all(repr(v) == f"{v:.12g}" or len(repr(v)) <= 6 for v in values)
