"""Fig. 8 of the paper: the friction cones of every contact, projected onto their tangent planes.

One row per search (the plan's stability and security searches, or one row for an optimisation or a given
lambda), one column per contact.  Each cell: the cone at f_max (outer circle, radius mu_t f_max), the cone
at the height of the superposed force (inner dashed circle, radius mu_t |f_z|), the tangential force of
every force-area vertex as an arrow (green inside its exact cone, red outside), and beside it a strip with
the normal forces |f_z| against f_max.  Forces in the task's force unit.
"""
from __future__ import annotations

import math

import numpy as np

from kdh_kb.errors import KdhError
from kdh_kb.models.contact import NORMAL_INDEX, in_cone, split_components
from kdh_kb.viz.common import DPI, INSIDE, LIMIT, NORMAL, OUTSIDE, _float, per_contact, require_matplotlib

ARROW_GID, OUTER_GID, INNER_GID, NORMAL_GID = "force-arrow", "cone-outer", "cone-inner", "normal-force"
CELL_W, CELL_H = 3.8, 3.6          # inches per contact and search: the vertices' forces stay apart


def _outer_radius(c, Fi_all):
    """mu_t f_max; without an f_max, the largest |f_z| drawn (said so in the legend)."""
    f_max = _float(c.get("f_max"))
    if math.isfinite(f_max):
        return c["mu_t"] * f_max, f_max, "f_max"
    fz = max([np.abs(F[:, NORMAL_INDEX[c["model"]]]).max(initial=0.0) for F in Fi_all] + [1.0])
    return c["mu_t"] * fz, fz, "max |f_z| (no f_max)"


def search_verdict(search, doc):
    """In words, whether the plan took a search's force: from the search's own ``accepted`` (and ``optimum``,
    ``rule``, ``psi``, ``omega``, ``threshold``) when the plan document gives them, else by comparing its
    lambda with the document's.  None for a panel that is not a search (an optimisation, a given lambda)."""
    if not isinstance(search, dict) or search is doc or "name" not in search:
        return None
    if search.get("accepted") is not None:
        if search["accepted"]:
            return "accepted" + (": the plan's answer f_h,opt" if search.get("optimum") else "")
        numbers = ", ".join(f"{k} {search[k]:.4g}" for k in ("psi", "omega", "threshold")
                            if isinstance(search.get(k), (int, float)))
        by = f" by {search['rule']}" if search.get("rule") else ""
        return f"rejected{by}" + (f" ({numbers.replace('psi', 'Psi').replace('omega', 'Omega')})" if numbers else "")
    if search.get("lambda") is not None and doc.get("lambda") is not None:
        same = np.allclose(np.asarray(search["lambda"], float), np.asarray(doc["lambda"], float), rtol=1e-9)
        return "accepted: the plan's answer" if same else "not taken (the plan kept another force)"
    return None


def friction_cone_figure(contacts, panels, *, vertex=None, units=None, title=None, doc=None):
    """Fig. 8: a grid of the friction cones, one row per search and one column per contact.

    Parameters
    ----------
    contacts : list of dict
        The document's ``contacts`` entries (model, mu_t, mu_n, f_max, name, finger).
    panels : list of (str, forces[, dict])
        One row per search; ``forces`` is a list over the K force-area vertices of per-contact forces
        (each of the contact's cmod components, in its contact frame oi, pushing f_z < 0); the dict (a
        search of a plan document) says whether the plan took it.
    vertex : int or None
        Draw only this vertex; by default all K, with the inner circle at the smallest |f_z| over the
        vertices (the tightest cone: a tangential arrow inside it is inside its own cone).
    units : dict, optional -- the task's units (axis labels)
    doc : dict, optional -- the document the panels come from (for the accepted / not taken marks)

    Returns
    -------
    fig : matplotlib Figure
    handles : dict
        ``outer``, ``inner`` (one circle per contact and row), ``arrows`` (one per row, contact and vertex, in
        that order), ``normals`` (one Line2D per contact and row, K points), ``inside`` (row, contact) ->
        number of vertices whose force lies in its exact cone, ``axes``, ``verdicts`` (one per row).
    """
    plt = require_matplotlib()
    force_unit = (units or {}).get("force", "")
    n, P = len(contacts), len(panels)
    per_panel = [per_contact(p[1], contacts) for p in panels]
    if vertex is not None:
        K = len(panels[0][1])
        if not 0 <= vertex < K:
            raise KdhError(f"vertex {vertex} does not exist: the force area has vertices 0..{K - 1}")
        per_panel = [[Fi[vertex:vertex + 1] for Fi in pp] for pp in per_panel]
    height = CELL_H * P + 1.3
    fig = plt.figure(figsize=(CELL_W * n + 0.3, height), dpi=DPI)
    head, legend_h = 0.55 / height, 0.75 / height            # the figure title above, the legend below
    rows = fig.subfigures(P, 1, hspace=0.0)
    rows = [rows] if P == 1 else list(np.ravel(rows))
    handles = {"outer": [], "inner": [], "arrows": [], "normals": [], "inside": {}, "axes": [], "verdicts": []}
    for p, (panel, Fs, row) in enumerate(zip(panels, per_panel, rows)):
        verdict = search_verdict(panel[2] if len(panel) > 2 else None, doc or {})
        handles["verdicts"].append(verdict)
        top_p = 1 - (head * P if p == 0 else 0.0) - 0.55 / CELL_H
        bottom_p = (legend_h * P if p == P - 1 else 0.0) + 0.5 / CELL_H
        gs = row.add_gridspec(1, 2 * n, width_ratios=[6, 1] * n, wspace=0.55, left=0.06, right=0.985,
                              top=top_p, bottom=bottom_p)
        for i, (c, Fi) in enumerate(zip(contacts, Fs)):
            ax, axn = row.add_subplot(gs[0, 2 * i]), row.add_subplot(gs[0, 2 * i + 1])
            handles["axes"].append(ax)
            _cone_cell(ax, axn, c, Fi, [F[i] for F in per_panel], p, i, handles, force_unit)
        text = f"{panel[0]}" + (f" \u2014 {verdict}" if verdict else "")
        row.text(0.01, top_p + 0.42 / CELL_H, text, ha="left", va="bottom", fontsize=12.5, weight="bold",
                 color="0.1" if not verdict or verdict.startswith("accepted") else OUTSIDE)
    _legend(fig)
    if title:
        fig.suptitle(title, y=0.995, fontsize=13.5)
    return fig, handles


def _cone_cell(ax, axn, c, Fi, Fi_all_rows, p, i, handles, force_unit):
    """One contact of one search: the projected cone with the tangential forces, and the |f_z| strip."""
    from matplotlib.patches import Circle, FancyArrowPatch
    from matplotlib.ticker import MaxNLocator

    mu_t = float(c["mu_t"])
    R_out, f_ref, ref_name = _outer_radius(c, Fi_all_rows)
    f_t, f_z, _ = split_components(c["model"], Fi)
    fz_abs = np.abs(f_z)
    R_in = mu_t * fz_abs.min(initial=np.inf) if len(fz_abs) else 0.0
    ok = in_cone(c["model"], Fi, mu_t, float(c.get("mu_n") or 0.0), _float(c.get("f_max")), tol=1e-9)
    handles["inside"][(p, i)] = int(ok.sum())
    outer = Circle((0, 0), R_out, fill=False, lw=1.8, color=LIMIT, gid=OUTER_GID, label=f"cone at {ref_name}")
    inner = Circle((0, 0), R_in, fill=False, lw=1.4, ls="--", color=NORMAL, gid=INNER_GID,
                   label="cone at " + ("|f_z|" if len(fz_abs) == 1 else "min |f_z|"))
    ax.add_patch(outer)
    ax.add_patch(inner)
    handles["outer"].append(outer)
    handles["inner"].append(inner)
    for k in range(len(Fi)):
        a = FancyArrowPatch((0, 0), tuple(f_t[k]), arrowstyle="-|>", mutation_scale=11, lw=1.1, shrinkA=0,
                            shrinkB=0, color=INSIDE if ok[k] else OUTSIDE, alpha=0.85, gid=ARROW_GID)
        ax.add_artist(a)   # not add_patch: the limits are set below, skip the per-patch update
        handles["arrows"].append(a)
    lim = 1.1 * max(R_out, np.abs(f_t).max(initial=0.0), 0.1 * f_ref, 1e-9)
    if c["model"] == "P" or mu_t == 0.0:
        ax.text(0.5, 0.72, "no tangential force\n(" + ("P contact" if c["model"] == "P" else "mu_t = 0") + ")",
                transform=ax.transAxes, ha="center", fontsize=10, color="0.4")
    if c["model"] == "SF":   # the torsion against its limit mu_n |f_z|, worst vertex
        _, _, m_r = split_components("SF", Fi)
        worst = (np.abs(m_r) / np.maximum(float(c.get("mu_n") or 0.0) * fz_abs, 1e-300)).max(initial=0.0)
        ax.text(0.98, 0.97, f"torsion |m_r| up to {worst:.2f} of mu_n |f_z|", transform=ax.transAxes, ha="right",
                va="top", fontsize=9, color=INSIDE if worst <= 1 else OUTSIDE)
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    _mark_distinct_tips(ax, f_t, ok)
    _zoom(ax, f_t, ok, lim)
    ax.axhline(0, color="0.85", lw=0.6, zorder=0)
    ax.axvline(0, color="0.85", lw=0.6, zorder=0)
    finger = f", finger {c['finger']}" if c.get("finger") is not None else ""
    name = c.get("name") or f"c{i + 1}"
    ax.set_title(f"{name} ({c['model']}{finger}, mu_t = {mu_t:g})\n{int(ok.sum())} of {len(Fi)} vertices inside "
                 f"the cone", fontsize=10.5, color="0.1" if ok.all() else OUTSIDE)
    ax.set_xlabel(f"f_x [{force_unit}]", fontsize=10)
    if i == 0:   # the neighbours share it; their labels would fall on the normal-force strips
        ax.set_ylabel(f"f_y [{force_unit}]", fontsize=10, labelpad=1)
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_locator(MaxNLocator(4, symmetric=True))
    ax.tick_params(labelsize=9)
    xs = np.linspace(-0.3, 0.3, len(fz_abs)) if len(fz_abs) > 1 else np.zeros(1)
    (ln,) = axn.plot(xs, fz_abs, "_", ms=10, mew=1.6, color=NORMAL, gid=NORMAL_GID, label="|f_z|")
    handles["normals"].append(ln)
    over = fz_abs > _float(c.get("f_max")) * (1 + 1e-9)
    if over.any():                     # a normal force above f_max is what puts such a vertex outside
        axn.plot(xs[over], fz_abs[over], "_", ms=10, mew=1.6, color=OUTSIDE)
        axn.text(0.0, 0.02, f"{int(over.sum())} above\nf_max", transform=axn.transAxes, ha="center", fontsize=8,
                 color=OUTSIDE)
    axn.axhline(f_ref, color=LIMIT, lw=1.8)
    axn.text(0.0, f_ref, f"{ref_name}\n{f_ref:.6g}", ha="center", va="bottom", fontsize=8.5, color=LIMIT)
    axn.set_ylim(0, 1.18 * max(f_ref, fz_abs.max(initial=0.0), 1e-9))
    axn.set_xlim(-0.5, 0.5)
    axn.set_xticks([])
    axn.yaxis.set_major_locator(MaxNLocator(5))
    axn.tick_params(labelsize=8.5)
    axn.set_title(f"|f_z|\n[{force_unit}]", fontsize=9.5)


def tip_clusters(f_t, radius):
    """Greedy clusters of arrow tips closer than ``radius``: [(index of the first tip, count)]."""
    left = list(range(len(f_t)))
    out = []
    while left:
        j = left[0]
        near = [k for k in left if np.linalg.norm(f_t[k] - f_t[j]) <= radius]
        out.append((j, len(near)))
        left = [k for k in left if k not in near]
    return out


def _mark_distinct_tips(ax, f_t, ok):
    """A dot at every distinct arrow tip and how many vertices share it (many vertices give equal forces)."""
    if len(f_t) < 2:
        return
    lim = max(np.abs(np.asarray(ax.get_xlim())).max(), 1e-12)
    clusters = tip_clusters(np.asarray(f_t, float), 0.04 * lim)   # tips that one cannot tell apart on the picture
    for j, cnt in clusters:
        ax.plot(*f_t[j], "o", ms=3.2, color=INSIDE if ok[j] else OUTSIDE, zorder=3)
        if len(clusters) <= 10:
            ax.annotate(f"{cnt}", f_t[j], xytext=(5, 2), textcoords="offset points", fontsize=8.5, color="0.3")


def _zoom(ax, f_t, ok, lim):
    """Forces much smaller than the cone get a magnified copy in the upper-right corner (far from them)."""
    from matplotlib.patches import FancyArrowPatch

    reach = np.abs(f_t).max(initial=0.0)
    if not 0 < reach < 0.15 * lim or len(f_t) < 1:
        return
    inset = ax.inset_axes([0.67, 0.62, 0.31, 0.31])
    r = 1.15 * reach
    for k in range(len(f_t)):
        inset.add_artist(FancyArrowPatch((0, 0), tuple(f_t[k]), arrowstyle="-|>", mutation_scale=7, lw=0.9,
                                         shrinkA=0, shrinkB=0, color=INSIDE if ok[k] else OUTSIDE))
    inset.set_xlim(-r, r)
    inset.set_ylim(-r, r)
    inset.set_aspect("equal")
    inset.set_xticks([])
    inset.set_yticks([])
    inset.set_title(f"zoom \u00d7{lim / r:.0f}", fontsize=8, pad=2)


def _legend(fig):
    """One legend for the whole figure, above the grid (never over a cone)."""
    from matplotlib.lines import Line2D

    items = [
        Line2D([], [], color=LIMIT, lw=1.8, label="cone at f_max (radius mu_t f_max); f_max in the strips"),
        Line2D([], [], color=NORMAL, lw=1.4, ls="--", label="cone at the smallest |f_z| (radius mu_t |f_z|)"),
        Line2D([], [], color=INSIDE, lw=1.4, marker=">", ms=6, label="tangential force inside its cone"),
        Line2D([], [], color=OUTSIDE, lw=1.4, marker=">", ms=6, label="outside its cone (rejected)"),
        Line2D([], [], color=NORMAL, ls="none", marker="_", ms=10, mew=1.6,
               label="|f_z| of a vertex (red: above f_max)"),
        Line2D([], [], color="0.3", ls="none", marker="$n$", ms=7, label="n vertices share this force"),
    ]
    fig.legend(handles=items, loc="lower center", bbox_to_anchor=(0.5, 0.0), ncol=3, fontsize=10.5,
               frameon=False, handlelength=2.2, columnspacing=1.6)
