"""Hole forces over the insertion depth of closed-loop simulate documents (``insertions`` present).

``python -m kdh_kb.viz.hole_forces OUT.png SIM.json [SIM.json ...]`` draws one column per document: the
hole's wrench on the peg (object frame: f_x, f_z and m_y / 10 mm, so all three read in mN), the axial
force the hand pushes with and the depth the tip reached, over the commanded tip depth below the hole's top
face, with the peg simulator's state as background bands.  matplotlib is an optional extra
(``pip install "kdh_kb[plot]"``).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from kdh_kb.viz.plots import require_matplotlib

STATE_COLOURS = {"free": "white", "chamfer": "#cde", "one-point": "#dfd", "two-point": "#bdb",
                 "jammed": "#fcb", "wedged": "#f99", "stuck": "#fdb", "bottom": "#ddd", "missed": "#fbf"}


def hole_forces_figure(docs):
    """A figure (one column per document) of the hole's wrench over the tip depth.

    Parameters
    ----------
    docs : list of dict
        Closed-loop simulate documents (with ``insertions``).

    Returns
    -------
    matplotlib Figure
    """
    plt = require_matplotlib()
    fig, axes = plt.subplots(1, len(docs), figsize=(6.5 * len(docs), 4.6), squeeze=False)
    for ax, doc in zip(axes[0], docs):
        steps = [s for s in doc["steps"] if s.get("hole")]
        depth = np.array([s["hole"]["depth_commanded"] for s in steps])   # the command goes on when stuck
        reached = np.array([s["hole"]["depth"] for s in steps])
        W = np.array([s["external_wrench"] for s in steps])
        axial = np.array([s["hole"]["axial_force"] for s in steps])
        states = [s["hole"]["state"] for s in steps]
        start = 0
        for i in range(1, len(states) + 1):      # the simulator's state as background bands
            if i == len(states) or states[i] != states[start]:
                ax.axvspan(depth[start], depth[min(i, len(depth) - 1)], color=STATE_COLOURS.get(states[start], "w"),
                           alpha=0.6, lw=0)
                start = i
        ax.plot(depth, W[:, 0], label="f_x (hole on peg)")
        ax.plot(depth, W[:, 2], label="f_z (hole on peg)")
        ax.plot(depth, W[:, 4] / 10.0, label="m_y / 10 mm")
        ax.plot(depth, axial, "k--", lw=1, label="axial push of the hand")
        ax2 = ax.twinx()
        ax2.plot(depth, reached, color="grey", lw=1, ls=":", label="tip depth reached [mm]")
        ax2.set_ylabel("tip depth reached [mm] (dotted)", color="grey")
        ins = doc["insertions"][0]
        ax.set_title(f"{doc['task']}: {ins['outcome']} at depth {ins['depth']:.3g} mm\n"
                     f"states: " + ", ".join(dict.fromkeys(states)), fontsize=9)
        ax.set_xlabel("commanded tip depth below the hole's top face [mm]")
        ax.set_ylabel("force [mN]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.suptitle("Peg insertion closed through the force simulator: the hole's wrench along the depth")
    fig.tight_layout()
    return fig


def plot_hole_forces(docs, path):
    """Write :func:`hole_forces_figure` of ``docs`` to ``path`` (its folder created if missing).

    Parameters
    ----------
    docs : list of dict
    path : str or Path

    Returns
    -------
    Path
    """
    fig = hole_forces_figure(docs)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    require_matplotlib().close(fig)
    return Path(path)


if __name__ == "__main__":  # pragma: no cover - draws the picture of docs/motion.md
    out, *files = sys.argv[1:]
    plot_hole_forces([json.loads(Path(f).read_text()) for f in files], out)
