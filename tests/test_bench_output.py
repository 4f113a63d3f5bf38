"""kdh-plan bench: a case whose extra is missing is skipped with the reason and the rest runs; every time
is compared with its baseline in one direction (faster / slower)."""
from __future__ import annotations

from kdh_kb.bench.runner import against_baseline
from kdh_kb.cli.main import main
from kdh_kb.errors import MissingExtraError


def test_a_case_without_its_extra_is_skipped_and_the_rest_runs(monkeypatch, capsys):
    from kdh_kb.viz import plots

    def missing():
        raise MissingExtraError('pictures need matplotlib; install it with: pip install "kdh_kb[plot]"')

    monkeypatch.setattr(plots, "require_matplotlib", missing)
    assert main(["bench", "--quick", "--case", "plots", "--case", "statics"]) == 0
    out, err = capsys.readouterr()
    assert "skipped case plots: pictures need matplotlib" in err and "kdh_kb[plot]" in err
    assert "statics | f_p and tau for 64 vertices" in out


def test_times_and_rates_read_in_one_direction():
    fast = {"value": 2.0, "unit": "us", "baseline": 20.0}
    slow = {"value": 30.0, "unit": "ms", "baseline": 10.0}
    rate = {"value": 250.0, "unit": "jobs/s", "baseline": 125.0}
    other = {"value": 68.0, "unit": "%", "ratio": 0.5}
    assert against_baseline(fast) == "10x faster than the baseline"
    assert against_baseline(slow) == "3x slower than the baseline"
    assert against_baseline(rate) == "2x faster than the baseline"
    assert against_baseline(other) == "ratio 0.5"
    assert against_baseline({"value": 1.0, "unit": "s"}) == ""
