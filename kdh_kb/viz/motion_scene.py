"""Fig. 9 along a motion: one step of a simulate document (hand, object at its pose, the step's forces)
and the GIF of the whole motion, with one view box and one force scale for every frame.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from kdh_kb.models.contact import split_components
from kdh_kb.viz.common import DPI, per_contact, require_matplotlib
from kdh_kb.viz.motion_plots import step_value, steps_of
from kdh_kb.viz.scene import draw_scene, separating_azimuth

ANIMATION_MAX_FRAMES = 40          # a GIF to hand on, not a film: subsample longer motions


def _step_joint_angles(step, task):
    """Finger name -> joint angles (rad) of a step: the document lists them per contact."""
    return {c.finger: np.asarray(q, float) for c, q in zip(task.grasp.contacts, step_value(step, "q"))}


def step_title(task, doc, index):
    """The title of one motion step: the task, the step, its time and its move.

    Parameters
    ----------
    task : Task
    doc : dict
        A simulate document with a step ``index``.
    index : int

    Returns
    -------
    str
    """
    s = steps_of(doc)[index]
    return f"{task.name}: step {index}, t = {float(step_value(s, 't')):.3g} s, move {step_value(s, 'move')}"


def step_scene(ax, task, doc, index, *, bounds=None, force_scale=None):
    """Draw motion step ``index`` of a simulate document: hand, object at its pose, the step's forces.

    Parameters
    ----------
    ax : matplotlib 3-D Axes
    task : Task
    doc : dict
        A simulate document.
    index : int
    bounds : tuple of two (3,) arrays, optional
        The view box (lo, hi); default everything drawn.
    force_scale : float, optional
        Length per force unit of the arrows (one for every frame of an animation).

    Returns
    -------
    dict
        The handles of :func:`~kdh_kb.viz.scene.draw_scene`.
    """
    s = steps_of(doc)[index]
    F = step_value(s, "F")
    h = draw_scene(ax, task, joint_angles=_step_joint_angles(s, task), r_o_h=step_value(s, "r_o_h"),
                   A_o_h=step_value(s, "A_o_h"), forces=[F] if F is not None else None,
                   contacts=doc["contacts"] if F is not None else None,
                   contact_points_h=np.asarray(step_value(s, "points"), float),
                   force_scale=force_scale, bounds=bounds)
    ax.set_title(step_title(task, doc, index), fontsize=10)
    return h


def _motion_view(task, doc, idx):
    """One view box and one force scale for every frame (the picture must not jump between frames)."""
    plt = require_matplotlib()
    fig = plt.figure()
    ax = fig.add_subplot(projection="3d")
    lo, hi, fmax = np.full(3, np.inf), np.full(3, -np.inf), 0.0
    steps = steps_of(doc)
    for i in sorted({int(idx[0]), int(idx[len(idx) // 2]), int(idx[-1])}):
        h = step_scene(ax, task, doc, i)
        lo, hi = np.minimum(lo, h["bounds"][0]), np.maximum(hi, h["bounds"][1])
        ax.cla()
    for i in idx:
        F = step_value(steps[i], "F")
        if F is not None:
            for c, Fi in zip(doc["contacts"], per_contact([F], doc["contacts"])):
                f_t, f_z, _ = split_components(c["model"], Fi)
                fmax = max(fmax, float(np.hypot(np.linalg.norm(f_t, axis=-1), f_z).max()))
    plt.close(fig)
    scale = 0.35 * np.max(hi - lo) / fmax if fmax > 0 else None
    return (lo, hi), scale


def write_animation(task, doc, path, *, max_frames=ANIMATION_MAX_FRAMES, fps=6, dpi=100):
    """A GIF of a simulated motion: the hand, the object at its pose and the contact forces at every step.

    At most ``max_frames`` frames (steps evenly subsampled, the first and last always in), one view box,
    one view (separating the fingers) and one force scale for all.

    Parameters
    ----------
    task : Task
    doc : dict
        A simulate document.
    path : str or Path
        The GIF.
    max_frames : int
    fps : int
        Frames per second.
    dpi : int

    Returns
    -------
    path : Path
    frames : int
        The number of frames written.
    """
    plt = require_matplotlib()
    from matplotlib.animation import FuncAnimation, PillowWriter

    steps = steps_of(doc)
    idx = np.unique(np.linspace(0, len(steps) - 1, min(max_frames, len(steps))).round().astype(int))
    bounds, scale = _motion_view(task, doc, idx)
    azim = separating_azimuth(task, 22.0, _step_joint_angles(steps[0], task))
    fig = plt.figure(figsize=(7.0, 7.0), dpi=dpi)
    ax = fig.add_subplot(projection="3d")
    fig.subplots_adjust(left=0.0, right=0.95, bottom=0.02, top=0.9)   # room for the title above the box

    def frame(n):
        ax.cla()
        step_scene(ax, task, doc, int(idx[n]), bounds=bounds, force_scale=scale)
        ax.set_title("")
        fig.suptitle(step_title(task, doc, int(idx[n])) + "\ngreen: forces inside their friction cones, red: outside",
                     fontsize=12)
        ax.view_init(elev=22, azim=azim)
        return []

    anim = FuncAnimation(fig, frame, frames=len(idx), blit=False)
    path = Path(path)
    anim.save(path, writer=PillowWriter(fps=fps), dpi=dpi)
    plt.close(fig)
    return path, len(idx)


def motion_scene_figure(task, doc, index=-1):
    """Fig. 9 of a motion: one step (default the last) with its contact forces.

    Parameters
    ----------
    task : Task
    doc : dict
        A simulate document.
    index : int
        The step; negative counts from the end.

    Returns
    -------
    fig : matplotlib Figure
    handles : dict
        As :func:`step_scene` returns them.
    """
    plt = require_matplotlib()
    steps = steps_of(doc)
    index = index % len(steps)
    fig = plt.figure(figsize=(8.0, 8.0), dpi=DPI)
    ax = fig.add_subplot(projection="3d")
    h = step_scene(ax, task, doc, index)
    ax.view_init(elev=22, azim=separating_azimuth(task, 22.0, _step_joint_angles(steps[index], task)))
    return fig, h
