"""Time plots along a motion (simulate documents): joint angles, joint torques against their limits,
the contact forces' smallest cone margins, and lambda; the moves shaded and named, the events marked."""
from __future__ import annotations

import math

import numpy as np

from kdh_kb.errors import KdhError
from kdh_kb.viz.common import DPI, LIMIT, OUTSIDE, _array, _float, require_matplotlib

# ------------------------------------------------------------------------------------------------
# motions (simulate documents)
_STEP_KEYS = {
    "t": ("t", "time"),
    "q": ("joint_angles", "q"),
    "tau": ("joint_torques", "tau", "torques"),
    "margin": ("margins", "margin", "contact_margins"),
    "lam": ("lambda", "lam"),
    "r_o_h": ("object_position", "r_o_h", "position"),
    "A_o_h": ("object_rotation", "A_o_h", "rotation"),
    "F": ("contact_forces", "forces", "f"),
    "points": ("contact_points", "contact_points_h"),
}


_FINGER_KEYS = {
    "q": ("q", "joint_angles"),
    "tau": ("tau", "torque", "torques", "joint_torques"),
    "margin": ("margin", "margins"),
    "F": ("contact_force", "force", "f"),
    "points": ("contact_point", "contact_point_h", "point"),
}


def _get(step, what):
    """A quantity of one motion step, wherever the simulate document keeps it (None when absent).

    Accepted layouts: top-level keys (``joint_angles``, ``contact_forces``, ...), an ``object_pose`` /
    ``object`` dict for the pose, and per-finger entries under ``fingers`` (a list or a dict of dicts).
    """
    for k in _STEP_KEYS[what]:
        if k in step and step[k] is not None and not (what in ("r_o_h", "A_o_h") and isinstance(step[k], dict)):
            return step[k]
    for pk in ("object_pose", "pose", "object"):
        pose = step.get(pk)
        if isinstance(pose, dict) and what in ("r_o_h", "A_o_h"):
            for k in _STEP_KEYS[what]:
                if pose.get(k) is not None:
                    return pose[k]
    fingers = step.get("fingers")
    if what in _FINGER_KEYS and fingers:
        entries = list(fingers.items()) if isinstance(fingers, dict) else \
            [(f.get("finger", f.get("name", i + 1)), f) for i, f in enumerate(fingers)]
        vals = []
        for name, f in entries:
            v = next((f[k] for k in _FINGER_KEYS[what] if f.get(k) is not None), None)
            if v is None:
                return None
            vals.append((str(name), v))
        return dict(vals) if what == "q" else [v for _, v in vals]
    return None


def steps_of(doc):
    """The steps of a simulate document as a list of dicts (a dict of columns is accepted too).

    Parameters
    ----------
    doc : dict

    Returns
    -------
    list of dict

    Raises
    ------
    KdhError
        When the document has no steps (not a simulate document, or an empty motion).
    """
    steps = doc.get("steps")
    if steps is None:
        raise KdhError("the document has no 'steps': only a simulate document holds a motion to draw")
    if isinstance(steps, dict):   # columns -> rows
        n = len(next(iter(steps.values())))
        steps = [{k: v[i] for k, v in steps.items()} for i in range(n)]
    if not steps:
        raise KdhError("the simulate document has no steps: the motion is empty")
    return steps


def _flat_series(steps, what):
    """(T, ...) array of a per-step quantity; per-finger dicts / per-contact lists are flattened in order."""
    rows = []
    for s in steps:
        v = _get(s, what)
        if v is None:   # e.g. a step without forces (kinematics only, or the run stopped): a gap
            rows.append(None)
            continue
        if isinstance(v, dict):
            v = [v[k] for k in v]
        if isinstance(v, (list, tuple)) and v and isinstance(v[0], dict):   # per contact dicts of margins
            v = [min(_float(x, math.inf) for x in d.values()) for d in v]
        rows.append(np.concatenate([np.atleast_1d(np.asarray(_array(x), float)).ravel() for x in v])
                    if isinstance(v, (list, tuple)) else np.atleast_1d(_array(v)).ravel())
    width = max((len(r) for r in rows if r is not None), default=None)
    if width is None:
        return None
    # gaps and ragged rows become NaN, which matplotlib leaves out of the lines (never written to a file)
    return np.array([np.full(width, np.nan) if r is None or len(r) != width else r for r in rows], float)


def _series_labels(doc):
    """Legend words for the four plots' lines: finger and joint, contact, lambda's edge."""
    contacts = doc.get("contacts", [])
    joints = [f"finger {c.get('finger', i + 1)}, joint {j + 1}" for i, c in enumerate(contacts)
              for j in range(len(np.ravel(c.get("joint_angles", []))))]
    margins = [f"{c.get('name', f'c{i + 1}')} (finger {c.get('finger', i + 1)})" for i, c in enumerate(contacts)]
    ndim = int(doc.get("ndim") or 0)
    if doc.get("null_basis") == "triangle" and ndim == 3:
        lam = [f"lambda_{j + 1}: squeeze along edge {e}" for j, e in enumerate(("1-2", "2-3", "3-1"))]
    else:
        lam = [f"lambda_{j + 1}" for j in range(ndim)]
    return {"q": joints, "tau": joints, "margin": margins, "lam": lam}


def _torque_limits(ax, Y, tau_min, tau_max, lines, handles, unit):
    """Each joint's limits dotted in its line's colour, and one label per distinct limit value."""
    for j in range(min(Y.shape[1], len(tau_max))):
        for lim in (tau_min[j], tau_max[j]):
            if np.isfinite(lim):
                handles["limits"].append(ax.axhline(lim, color=lines[j].get_color(), ls=":", lw=0.9,
                                                    gid="torque-limit"))
    for lim in sorted({float(v) for v in np.concatenate([tau_min, tau_max]) if np.isfinite(v)}):
        ax.text(0.005, lim, f"joint torque limit {lim:.3g} {unit} (dotted)", transform=ax.get_yaxis_transform(),
                fontsize=7.5, va="top" if lim > 0 else "bottom", ha="left", color=LIMIT)


def _mark_moves(axes, moves, t_span):
    """The moves shaded in turn and named above the first plot; short neighbours' names are staggered."""
    last_end = -np.inf
    level = 0
    for j, mv in enumerate(moves or []):
        if not (isinstance(mv, dict) and mv.get("t_start") is not None and mv.get("t_end") is not None):
            continue
        t0, t1 = float(mv["t_start"]), float(mv["t_end"])
        for ax in axes:
            if j % 2:
                ax.axvspan(t0, t1, color="0.93", zorder=0)
        level = level + 1 if (t0 - last_end) < 0.12 * t_span and (t1 - t0) < 0.15 * t_span else 0
        last_end = (t0 + t1) / 2
        axes[0].text((t0 + t1) / 2, 1.03 + 0.13 * (level % 3), f"{mv.get('name', '')} ({mv.get('type', '')})".strip(),
                     transform=axes[0].get_xaxis_transform(), ha="center", va="bottom", fontsize=8, color="0.25")


def _mark_events(axes, events, t, handles):
    """Guarded-move terminations and limits met: a dash-dot line on every plot, named in words."""
    marked = set()
    for ev in events or []:
        if not isinstance(ev, dict) or len(marked) >= 12:
            continue
        if ev.get("t") is not None:
            te = float(ev["t"])
        elif ev.get("step") is not None and 0 <= int(ev["step"]) < len(t):
            te = float(t[int(ev["step"])])
        else:
            continue
        if te in marked:
            continue
        marked.add(te)
        for ax in axes:
            handles.setdefault("events", []).append(ax.axvline(te, color="tab:purple", lw=0.9, ls="-.",
                                                               gid="motion-event"))
        what = str(ev.get("kind") or ev.get("type") or ev.get("event") or ev.get("message") or "").replace("_", " ")
        axes[-1].annotate(f"event: {what[:30]}", (te, 0.97), xycoords=("data", "axes fraction"), fontsize=7.5,
                          rotation=90, va="top", ha="right", color="tab:purple")


def motion_figure(doc):
    """Time plots along a motion: joint angles, torques with their limits, contact-force margins, lambda.

    Parameters
    ----------
    doc : dict
        A simulate document.

    Returns
    -------
    fig : matplotlib Figure
    handles : dict
        ``handles[name]`` lists the lines of each of the four plots (empty when the steps lack the
        quantity), ``limits`` the torque-limit lines, ``events`` the event marks.
    """
    plt = require_matplotlib()
    steps = steps_of(doc)
    t = _flat_series(steps, "t")
    t = np.arange(len(steps), dtype=float) if t is None else t[:, 0]
    fig, axes = plt.subplots(4, 1, figsize=(11.0, 11.0), dpi=DPI, sharex=True)
    units = doc.get("units", {})
    handles = {"q": [], "tau": [], "margin": [], "lam": [], "limits": []}
    contacts = doc.get("contacts", [])
    tau_min = np.concatenate([_array(c.get("tau_min", [])).ravel() for c in contacts]) if contacts else np.zeros(0)
    tau_max = np.concatenate([_array(c.get("tau_max", [])).ravel() for c in contacts]) if contacts else np.zeros(0)
    labels = _series_labels(doc)
    spec = [("q", "joint angles [deg]", np.rad2deg), ("tau", f"joint torques [{units.get('moment', '')}]", None),
            ("margin", f"smallest friction-cone\nmargin [{units.get('force', '')}]", None),
            ("lam", f"internal force lambda\n[{units.get('force', '')}]", None)]
    for ax, (key, ylabel, conv) in zip(axes, spec):
        Y = _flat_series(steps, key)
        ax.set_ylabel(ylabel, fontsize=9.5)
        ax.tick_params(labelsize=8.5)
        ax.grid(alpha=0.3)
        if Y is None or Y.size == 0:
            ax.text(0.5, 0.5, f"no '{key}' in the steps", ha="center", va="center", transform=ax.transAxes)
            continue
        Y = conv(Y) if conv else Y
        for j in range(Y.shape[1]):
            lab = labels[key][j] if j < len(labels[key]) else f"{key} {j + 1}"
            (ln,) = ax.plot(t, Y[:, j], lw=1.3, label=lab, gid=f"motion-{key}")
            handles[key].append(ln)
        if key == "tau":
            _torque_limits(ax, Y, tau_min, tau_max, handles["tau"], handles, units.get("moment", ""))
        if key == "margin":
            ax.axhline(0.0, color=OUTSIDE, lw=1.1, ls="--", label="0: the cone's border")
        ax.legend(fontsize=7.5, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                  frameon=False, borderaxespad=0.0)
    _mark_moves(axes, doc.get("moves"), float(np.nanmax(t) - np.nanmin(t)) or 1.0)
    _mark_events(axes, doc.get("events"), t, handles)
    axes[-1].set_xlabel("t [s]" if _flat_series(steps, "t") is not None else "step", fontsize=9.5)
    fig.suptitle(f"{doc.get('task', '')}: the motion, {len(steps)} steps (moves shaded in turn)", fontsize=12)
    fig.subplots_adjust(left=0.09, right=0.72, bottom=0.05, top=0.88, hspace=0.12)
    return fig, handles
