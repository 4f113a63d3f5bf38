"""Pictures of a MuJoCo check (``kdh-plan verify --plot DIR``): one per vertex, drift over time and the
planned against the simulated normal and tangential contact forces."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from kdh_kb.models.contact import split_components
from kdh_kb.viz.plots import require_matplotlib


def _safe(name):
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", str(name)).strip("._") or "task"


def plot_vertex(task, run, verdict, path):
    """Drift (translation and rotation) over time above, |f_z| and |f_t| per contact planned (dashed) and
    simulated (solid) below; the phases' ends as vertical lines."""
    plt = require_matplotlib()
    g, L, F = task.grasp, task.units.get("length", ""), task.units.get("force", "")
    fig, (ax_d, ax_n, ax_t) = plt.subplots(3, 1, figsize=(7.5, 8.0), sharex=True)
    ax_d.plot(run.t, run.drift, color="C0", label=f"translation [{L}]")
    ax_r = ax_d.twinx()
    ax_r.plot(run.t, run.rotation_deg, color="C3", label="rotation [deg]")
    ax_d.set_ylabel(f"drift [{L}]", color="C0")
    ax_r.set_ylabel("rotation [deg]", color="C3")
    ax_d.set_title(f"{task.name}, vertex {run.vertex}: {verdict.verdict}", fontsize=10)
    for i, (c, sl) in enumerate(zip(g.contacts, g.slices)):
        tp, zp, _ = split_components(c.model, run.f_plan_t[:, sl])
        ts, zs, _ = split_components(c.model, run.f_sim[:, sl])
        ax_n.plot(run.t, -zs, color=f"C{i}", label=f"{c.name} simulated")
        ax_n.plot(run.t, -zp, color=f"C{i}", ls="--", label=f"{c.name} planned")
        ax_t.plot(run.t, np.linalg.norm(ts, axis=-1), color=f"C{i}")
        ax_t.plot(run.t, np.linalg.norm(tp, axis=-1), color=f"C{i}", ls="--")
        ax_t.plot(run.t, c.mu_t * np.maximum(-zs, 0.0), color=f"C{i}", ls=":", lw=0.8)
    ax_n.set_ylabel(f"normal force |f_z| [{F}]")
    ax_t.set_ylabel(f"tangential |f_t| [{F}]\n(dotted: mu_t |f_z| simulated)")
    ax_t.set_xlabel("time [s]")
    ax_n.legend(fontsize=7, ncol=len(g.contacts))
    for ax in (ax_d, ax_n, ax_t):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot_check(task, check, outdir):
    """One PNG per checked vertex in ``outdir``; returns the paths."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    return [plot_vertex(task, run, v, out / f"{_safe(task.name)}_verify_vertex{run.vertex}.png")
            for run, v in zip(check.runs, check.verdicts)]
