"""The jamming diagram draws a frictionless hole (mu = 0, a valid simulator setting) instead of dividing by zero."""
from __future__ import annotations

import pytest

pytest.importorskip("matplotlib", reason="pictures need the plot extra")


def test_a_frictionless_hole_is_drawn(tmp_path):
    from kdh_kb.viz.jamming import plot_jamming

    points = [{"corner_side": 1, "lam": 2.0, "fx_fz": 0.4, "m_rfz": -1.5, "state": "two-point"},
              {"corner_side": -1, "lam": 2.5, "fx_fz": -0.8, "m_rfz": 2.0, "state": "wedged"}]
    paths = plot_jamming({"jamming": {"mu": 0.0, "points": points}}, tmp_path)
    assert all(p.exists() and p.stat().st_size > 1000 for p in paths)
