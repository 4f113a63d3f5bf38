"""Time plots along a motion (simulate documents): joint angles, joint torques against their limits,
the contact forces' smallest cone margins, and lambda; the moves shaded and named, the events marked."""
from __future__ import annotations

import numpy as np

from kdh_kb.errors import KdhError
from kdh_kb.viz.common import DPI, LIMIT, OUTSIDE, _array, require_matplotlib

# ------------------------------------------------------------------------------------------------
# motions (simulate documents)
# what the pictures read from a step record of the simulate document (kdh_kb.motion.simulator, the
# document's ``steps``): the quantity's name here -> its key; the per-finger and per-contact ones are lists
# in the order of the document's contacts
STEP_KEYS = {"t": "t", "move": "move", "q": "joint_angles", "tau": "joint_torques", "margin": "margins",
             "lam": "lambda", "F": "contact_forces", "points": "contact_points", "pose": "object_pose"}


def step_value(step, what):
    """A quantity of one step of a simulate document.

    Parameters
    ----------
    step : dict
        A step record (an item of :func:`steps_of`).
    what : str
        ``t``, ``move`` (its name), ``q`` (joint angles, a list per contact), ``tau`` (joint torques,
        likewise), ``margin`` (the smallest cone margin per contact), ``lam``, ``F`` (contact forces per
        contact), ``points`` (the contact points, hand frame), ``r_o_h`` or ``A_o_h`` (the object pose).

    Returns
    -------
    object
        The step's value as the document holds it; None for the forces, torques, margins and lambda of a
        step without forces.
    """
    if what in ("r_o_h", "A_o_h"):
        return step["object_pose"]["position" if what == "r_o_h" else "rotation"]
    return step[STEP_KEYS[what]]


def steps_of(doc):
    """The steps of a simulate document: a list of step records, each with every key of ``STEP_KEYS``.

    Parameters
    ----------
    doc : dict
        The document to draw, which must be a simulate document.

    Returns
    -------
    list of dict

    Raises
    ------
    KdhError
        When the document has no steps (not a simulate document, or an empty motion), or steps of another
        shape.
    """
    steps = doc.get("steps")
    if steps is None:
        raise KdhError("the document has no 'steps': only a simulate document holds a motion to draw")
    if not steps:
        raise KdhError("the simulate document has no steps: the motion is empty")
    if not isinstance(steps, list) or not isinstance(steps[0], dict):
        raise KdhError("the document's 'steps' is not a list of step records, as a simulate document's is")
    missing = sorted(set(STEP_KEYS.values()) - set(steps[0]))
    if missing:
        raise KdhError(f"the document's steps lack {missing}: they are not the steps of a simulate document")
    return steps


def _flat_series(steps, what):
    """(T, n) array of a per-step quantity, the per-contact entries side by side in the contacts' order."""
    rows = []
    for s in steps:
        v = step_value(s, what)
        if v is None:   # a step without forces (kinematics only, or the run stopped): a gap
            rows.append(None)
        elif isinstance(v, list):
            rows.append(np.concatenate([np.ravel(_array(x)) for x in v]))
        else:
            rows.append(np.atleast_1d(_array(v)).ravel())
    width = max((len(r) for r in rows if r is not None), default=None)
    if width is None:
        return None
    # gaps and ragged rows become NaN, which matplotlib leaves out of the lines (never written to a file)
    return np.array([np.full(width, np.nan) if r is None or len(r) != width else r for r in rows], float)


def _series_labels(doc):
    """Legend words for the four plots' lines: finger and joint, contact, lambda's edge."""
    contacts = doc["contacts"]
    joints = [f"finger {c['finger']}, joint {j + 1}" for c in contacts for j in range(len(np.ravel(c["joint_angles"])))]
    margins = [f"{c['name']} (finger {c['finger']})" for c in contacts]
    ndim = int(doc["ndim"])
    if doc["null_basis"] == "triangle" and ndim == 3:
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
    for j, mv in enumerate(moves):
        t0, t1 = float(mv["t_start"]), float(mv["t_end"])
        for ax in axes:
            if j % 2:
                ax.axvspan(t0, t1, color="0.93", zorder=0)
        level = level + 1 if (t0 - last_end) < 0.12 * t_span and (t1 - t0) < 0.15 * t_span else 0
        last_end = (t0 + t1) / 2
        axes[0].text((t0 + t1) / 2, 1.03 + 0.13 * (level % 3), f"{mv['name']} ({mv['type']})",
                     transform=axes[0].get_xaxis_transform(), ha="center", va="bottom", fontsize=8, color="0.25")


def _mark_events(axes, events, handles):
    """Guarded-move terminations and limits met: a dash-dot line on every plot, named in words."""
    marked = set()
    for ev in events:
        te = float(ev["t"])
        if te in marked or len(marked) >= 12:
            continue
        marked.add(te)
        for ax in axes:
            handles.setdefault("events", []).append(ax.axvline(te, color="tab:purple", lw=0.9, ls="-.",
                                                               gid="motion-event"))
        what = ev["kind"].replace("_", " ")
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
    t = _flat_series(steps, "t")[:, 0]
    fig, axes = plt.subplots(4, 1, figsize=(11.0, 11.0), dpi=DPI, sharex=True)
    units = doc["units"]
    handles = {"q": [], "tau": [], "margin": [], "lam": [], "limits": []}
    tau_min = np.concatenate([_array(c["tau_min"]).ravel() for c in doc["contacts"]])
    tau_max = np.concatenate([_array(c["tau_max"]).ravel() for c in doc["contacts"]])
    labels = _series_labels(doc)
    spec = [("q", "joint angles [deg]", np.rad2deg), ("tau", f"joint torques [{units['moment']}]", None),
            ("margin", f"smallest friction-cone\nmargin [{units['force']}]", None),
            ("lam", f"internal force lambda\n[{units['force']}]", None)]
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
            _torque_limits(ax, Y, tau_min, tau_max, handles["tau"], handles, units["moment"])
        if key == "margin":
            ax.axhline(0.0, color=OUTSIDE, lw=1.1, ls="--", label="0: the cone's border")
        ax.legend(fontsize=7.5, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                  frameon=False, borderaxespad=0.0)
    _mark_moves(axes, doc["moves"], float(np.nanmax(t) - np.nanmin(t)) or 1.0)
    _mark_events(axes, doc["events"], handles)
    axes[-1].set_xlabel("t [s]", fontsize=9.5)
    fig.suptitle(f"{doc['task']}: the motion, {len(steps)} steps (moves shaded in turn)", fontsize=12)
    fig.subplots_adjust(left=0.09, right=0.72, bottom=0.05, top=0.88, hspace=0.12)
    return fig, handles
