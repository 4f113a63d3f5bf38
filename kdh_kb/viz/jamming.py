"""The jamming / wedging diagram (Whitney 1982) with the simulated two-point states on it.

matplotlib is an optional extra (``pip install "kdh_kb[plot]"``); the headless Agg backend is used.
Works from the ``kdh-plan forces`` JSON document (before ``jsonable``): ``doc["jamming"]``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from kdh_kb.errors import KdhError
from kdh_kb.peg.jamming import jamming_lines
from kdh_kb.viz.plots import require_matplotlib

COLOURS = {"two-point": "tab:blue", "jammed": "tab:red", "wedged": "tab:purple"}




def normalised_point(p):
    """A state in the lambda-free diagram: x = s F_x/F_z, y = (s M/(r F_z) + lambda) / (1 + lambda), with
    s = +1 when the tip corner is on the +x wall (else the state is mirrored).  Every state's own
    two-point line becomes y = mu x: sliding states lie on it, jammed ones below, wedged ones anywhere.

    Parameters
    ----------
    p : dict
        A two-point state of a forces document (``fx_fz``, ``m_rfz``, ``lam``, ``corner_side``).

    Returns
    -------
    x, y : float
    """
    s, lam = p["corner_side"], p["lam"]
    return s * p["fx_fz"], (s * p["m_rfz"] + lam) / (1 + lam)


def jamming_figure(doc):
    """Two panels: the lambda-free jamming diagram with every simulated two-point state, and Whitney's
    parallelogram in the (F_x/F_z, M/(r F_z)) plane for the median lambda with the states near it.

    Parameters
    ----------
    doc : dict
        A forces document.

    Returns
    -------
    matplotlib Figure
    """
    if "jamming" not in doc:
        raise KdhError("the document has no 'jamming' section: only a `kdh-plan forces` document holds one")
    plt = require_matplotlib()
    jam = doc["jamming"]
    mu, pts = float(jam["mu"]), [p for p in jam["points"] if np.isfinite(p["lam"])]
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(12, 5.2))
    # |F_x/F_z| <= 1/mu bounds the diagram; frictionless (mu = 0) has no such bound: span the states instead
    reach = 1 / mu if mu > 0 else 1.2 * max([abs(p["fx_fz"]) for p in pts] + [1.0])
    x = np.array([-reach, reach])
    ax0.plot(x, mu * x, "k-", lw=1.2, label="two-point line y = mu x (slides above, jams below)")
    for state, colour in COLOURS.items():
        sel = [normalised_point(p) for p in pts if p["state"] == state]
        if sel:
            ax0.scatter(*np.array(sel).T, s=9, color=colour, label=f"{state} ({len(sel)})")
    ax0.set_xlabel("s F_x / F_z")
    ax0.set_ylabel("(s M / (r F_z) + lambda) / (1 + lambda)")
    ax0.set_title("every two-point state against its own lambda")
    if pts:
        lam = float(np.median([p["lam"] for p in pts]))
        (a1, b), (a2, _) = jamming_lines(mu, lam)
        ax1.plot(x, a1 + b * x, "k-", lw=1.2, label=f"two-point lines, lambda = {lam:.3g}")
        ax1.plot(x, a2 + b * x, "k-", lw=1.2)
        near = [p for p in pts if abs(p["lam"] - lam) <= 0.2 * lam]
        for state, colour in COLOURS.items():
            sel = [p for p in near if p["state"] == state]
            if sel:
                ax1.scatter([p["fx_fz"] for p in sel], [p["m_rfz"] for p in sel], s=9, color=colour,
                            label=f"{state}, lambda within 20 % ({len(sel)})")
    else:
        ax1.text(0.5, 0.5, "no two-point state with a finite lambda = l / (2 r mu)"
                 + (" (a frictionless hole)" if mu == 0 else ""), ha="center", va="center",
                 transform=ax1.transAxes, fontsize=9)
    ax1.set_xlabel("F_x / F_z")
    ax1.set_ylabel("M / (r F_z)")
    ax1.set_title("Whitney's parallelogram (support on the peg, about the tip)")
    for ax in (ax0, ax1):
        if mu > 0:
            ax.axvline(1 / mu, color="grey", lw=0.8, ls="--")
            ax.axvline(-1 / mu, color="grey", lw=0.8, ls="--")
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="best")
    fig.suptitle(f"Jamming diagram (Whitney 1982), mu = {mu:g}: simulated peg-in-hole states")
    fig.tight_layout()
    return fig


def plot_jamming(doc, outdir):
    """Write jamming.png and jamming.svg into ``outdir``.

    Parameters
    ----------
    doc : dict
        A forces document.
    outdir : str or Path

    Returns
    -------
    list of Path
    """
    fig = jamming_figure(doc)
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "jamming.png", out / "jamming.svg"]
    for p in paths:
        fig.savefig(p, dpi=120)
    require_matplotlib().close(fig)
    return paths
