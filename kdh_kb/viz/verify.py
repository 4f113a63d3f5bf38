"""Pictures of a MuJoCo check (``kdh-plan verify --plot DIR``): one per vertex, drift over time and the
planned against the simulated normal and tangential contact forces."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from kdh_kb.models.contact import split_components
from kdh_kb.viz.names import file_stem
from kdh_kb.viz.plots import require_matplotlib


def plot_vertex(task, run, verdict, path):
    """Drift (translation and rotation) over time above, |f_z| and |f_t| per contact planned (dashed) and
    simulated (solid) below; the phases' ends as vertical lines.

    Parameters
    ----------
    task : Task
    run : VertexRun
        One vertex's MuJoCo run (``kdh_kb.physics.simulate``).
    verdict : VertexVerdict
        Its verdict (``kdh_kb.physics.verify``).
    path : str or Path

    Returns
    -------
    Path
    """
    plt = require_matplotlib()
    g, L, F = task.grasp, task.units.length, task.units.force
    soft = [i for i, c in enumerate(g.contacts) if c.model == "SF"]
    fig, axes = plt.subplots(3 + bool(soft), 1, figsize=(7.5, 8.0 + 2.5 * bool(soft)), sharex=True)
    ax_d, ax_n, ax_t = axes[:3]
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
        if c.model == "SF":
            axes[3].plot(run.t, np.abs(run.f_sim[:, sl.start + 3]), color=f"C{i}", label=f"{c.name} simulated")
            axes[3].plot(run.t, np.abs(run.f_plan_t[:, sl.start + 3]), color=f"C{i}", ls="--",
                         label=f"{c.name} planned")
            axes[3].plot(run.t, c.mu_n * np.maximum(-zs, 0.0), color=f"C{i}", ls=":", lw=0.8)
    if soft:
        axes[3].set_ylabel(f"torsion |m_r| [{task.units.moment}]\n(dotted: mu_n |f_z| simulated)")
        axes[3].legend(fontsize=7)
    ax_n.set_ylabel(f"normal force |f_z| [{F}]")
    ax_t.set_ylabel(f"tangential |f_t| [{F}]\n(dotted: mu_t |f_z| simulated)")
    axes[-1].set_xlabel("time [s]")
    ax_n.legend(fontsize=7, ncol=len(g.contacts))
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot_check(task, check, outdir):
    """One PNG per checked vertex in ``outdir``.

    Parameters
    ----------
    task : Task
        The checked task: its grasp's contacts label the curves, its name the files.
    check : PhysicsCheck
        The result of the MuJoCo check (``kdh_kb.physics.verify``).
    outdir : str or Path
        Made if missing.

    Returns
    -------
    list of Path
        The PNGs written, ``<task>_verify_vertex<k>.png``, in the order of the checked vertices.
    """
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    return [plot_vertex(task, run, v, out / f"{file_stem(task.name)}_verify_vertex{run.vertex}.png")
            for run, v in zip(check.runs, check.verdicts)]
