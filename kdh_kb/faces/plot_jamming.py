"""The jamming / wedging diagram (Whitney 1982) with the simulated two-point states on it.

matplotlib is an optional extra (``pip install "kdh_kb[plot]"``); the headless Agg backend is used.
Works from the ``kdh-plan forces`` JSON document (before ``jsonable``): ``doc["jamming"]``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import KdhError
from ..methods.peg_insertion import jamming_lines

COLOURS = {"two-point": "tab:blue", "jammed": "tab:red", "wedged": "tab:purple"}


def require_matplotlib():
    try:
        import matplotlib
        matplotlib.use("Agg", force=True)
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise KdhError(f"pictures need matplotlib ({exc}); install it with: pip install \"kdh_kb[plot]\"") from None
    return plt


def jamming_figure(doc):
    """Figure of the diagram in the (F_x/F_z, M/(r F_z)) plane: the two-point lines for the median
    lambda of the simulated states and the states coloured by kind."""
    if "jamming" not in doc:
        raise KdhError("the document has no 'jamming' section: only a `kdh-plan forces` document holds one")
    plt = require_matplotlib()
    jam = doc["jamming"]
    mu, pts = float(jam["mu"]), jam["points"]
    fig, ax = plt.subplots(figsize=(7, 5.5))
    lams = [p["lam"] for p in pts if np.isfinite(p["lam"])]
    shown = [(float(np.median(lams)), "-"), (float(min(lams)), ":")] if lams else []
    for lam, style in shown:
        (a1, b), (a2, _) = jamming_lines(mu, lam)
        x = np.array([-1 / mu, 1 / mu])
        ax.plot(x, a1 + b * x, "k" + style, lw=1.2, label=f"two-point lines, lambda = {lam:.3g}")
        ax.plot(x, a2 + b * x, "k" + style, lw=1.2)
    ax.axvline(1 / mu, color="grey", lw=0.8, ls="--")
    ax.axvline(-1 / mu, color="grey", lw=0.8, ls="--", label="|F_x/F_z| = 1/mu")
    for state, colour in COLOURS.items():
        sel = [p for p in pts if p["state"] == state]
        if sel:
            ax.scatter([p["fx_fz"] for p in sel], [p["m_rfz"] for p in sel], s=9, color=colour,
                       label=f"{state} ({len(sel)})")
    ax.set_xlabel("F_x / F_z")
    ax.set_ylabel("M / (r F_z)")
    ax.set_title(f"Jamming diagram (Whitney 1982), mu = {mu:g}: simulated two-point states")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return fig


def plot_jamming(doc, outdir):
    """Write jamming.png and jamming.svg into ``outdir``; returns the paths."""
    fig = jamming_figure(doc)
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "jamming.png", out / "jamming.svg"]
    for p in paths:
        fig.savefig(p, dpi=120)
    require_matplotlib().close(fig)
    return paths
