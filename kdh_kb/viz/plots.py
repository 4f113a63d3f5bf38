"""Pictures of grasps, plans, optimisations and motions (the paper's Fig. 8 and Fig. 9, and more).

Everything works from a command's JSON document (``grasp``, ``plan``, ``optimize``, ``simulate``), before
or after ``jsonable`` (an absent f_max may be ``inf`` or ``None``), plus the task for the geometry that the
document does not carry (the hand's links, the object's shape, the hole).  matplotlib (and plotly for the
interactive scene) are in the optional ``plot`` extra: ``pip install "kdh_kb[plot]"``; the Agg backend is
used, so nothing needs a display.  Pictures are drawn at 150 dpi, and a colour means one thing in all of
them (:mod:`kdh_kb.viz.common`).

- :mod:`kdh_kb.viz.cones` -- Fig. 8: a grid of the friction cones, one row per search, one column per contact;
- :mod:`kdh_kb.viz.scene` -- Fig. 9: the hand, the object, the hole and the contact forces, with a force
  scale; one step of a motion; the GIF of a motion;
- :mod:`kdh_kb.viz.scene3d` -- the same scene in plotly, one self-contained HTML file to rotate;
- :mod:`kdh_kb.viz.motion_plots` -- joint angles, torques against their limits, cone margins and lambda
  along a motion.

Each picture function returns the figure and a dict of the artists it added (tests count them; every
artist also carries a ``gid``).  :func:`plot_document` draws what a document holds and writes the files.
"""
from __future__ import annotations

import copy
from pathlib import Path

from kdh_kb.errors import KdhError, MissingExtraError
from kdh_kb.viz.common import (  # noqa: F401  (the picture API in one place)
    DPI,
    FORMATS,
    contact_forces_of,
    per_contact,
    png_bytes,
    require_matplotlib,
    same_forces,
    search_panels,
)
from kdh_kb.viz.cones import ARROW_GID, INNER_GID, NORMAL_GID, OUTER_GID, friction_cone_figure  # noqa: F401
from kdh_kb.viz.motion_plots import STEP_KEYS, motion_figure, step_value, steps_of  # noqa: F401
from kdh_kb.viz.motion_scene import ANIMATION_MAX_FRAMES, motion_scene_figure, step_scene, write_animation  # noqa: F401
from kdh_kb.viz.names import display_name, file_stem
from kdh_kb.viz.scene import (  # noqa: F401
    SCENE_ARROW_GID,
    draw_scene,
    hole_geometry,
    object_mesh,
    scene_figure,
    separating_azimuth,
)

SCENE_COMMANDS = ("grasp", "plan", "optimize", "lambda")


def write_plots(task, doc, outdir, command, stream=None):
    """The ``--plot DIR`` option of plan, optimize and simulate: draw the document, name each file on stderr.

    Parameters
    ----------
    task : Task
    doc : dict
        The command's document.
    outdir : str or Path
    command : str
        ``plan``, ``optimize`` or ``simulate``.
    stream : file-like, optional
        Where the file names go (default stderr).

    Returns
    -------
    list of Path
    """
    import sys

    paths = plot_document(task, doc, outdir, command)
    for p in paths:
        print(f"wrote {p}", file=stream or sys.stderr)
    return paths


def figures_for_document(task, doc, command, *, vertex=None):
    """Every figure a document holds.  The caller closes the figures.

    Parameters
    ----------
    task : Task
    doc : dict
    command : str
        The document's command (``grasp``, ``plan``, ``optimize``, ``simulate``, ``forces``, ``lambda``).
    vertex : int, optional
        Only this force-area vertex's forces.

    Returns
    -------
    list of tuple
        ``(name, caption, fig, handles)``.
    """
    out = []
    units = doc.get("units", task.units.as_dict())
    if command in SCENE_COMMANDS or doc.get("contact_forces") is not None:
        panels = search_panels(doc)
        fig, h = friction_cone_figure(doc["contacts"], panels, vertex=vertex, units=units, doc=doc,
                                      title=f"{task.name}: friction cones of every contact ({command}, Fig. 8)")
        out.append((f"{command}_cones", "Fig. 8: each contact's friction cone seen along its normal, with the "
                    "tangential force of every force-area vertex (green inside the cone, red outside) and the "
                    "normal forces against f_max", fig, h))
        fig, h = scene_figure(task, doc, vertex=vertex)
        out.append((f"{command}_scene", "Fig. 9: the hand holding the object over the hole, with the contact "
                    "forces of every vertex as arrows ending at the contacts", fig, h))
    if doc.get("jamming") is not None:   # a `kdh-plan forces` document: the simulator's own picture
        from kdh_kb.viz.jamming import jamming_figure
        out.append((f"{command}_jamming", "The jamming diagram: every simulated insertion state against the "
                    "wedging and jamming boundaries", jamming_figure(doc), {}))
    if command == "simulate" or doc.get("steps") is not None:
        if doc.get("steps") is not None:
            fig, h = motion_figure(doc)
            out.append((f"{command}_motion", "Along the motion: joint angles, joint torques against their limits, "
                        "the smallest friction-cone margin of each contact, and lambda", fig, h))
        if doc.get("contact_forces") is None:
            fig, h = motion_scene_figure(task, doc, -1)
            out.append((f"{command}_scene", "The hand, the object and the contact forces at the last step of the "
                        "motion", fig, h))
    return out


def _picture_folder(outdir):
    """``outdir`` as a Path, created if missing; a folder that cannot be made is the user's error."""
    outdir = Path(outdir)
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise KdhError(f"cannot create the picture directory {outdir}: {exc.strerror}") from None
    return outdir


def plot_document(task, doc, outdir, command, *, fmt="png", vertex=None, animate=True, collect=None, frames=None):
    """Draw what a command's document holds into ``outdir``; returns the files written.

    A document with contact forces also gets the interactive 3-D scene (``NAME_scene.html``) when plotly is
    installed.

    Parameters
    ----------
    task : Task
    doc : dict
        The command's document (before or after ``jsonable``).
    outdir : str or Path
        Created if missing.
    command : {"grasp", "plan", "optimize", "simulate", "forces", "lambda"}
    fmt : {"png", "svg"}
    vertex : int, optional
        Draw only this force-area vertex.
    animate : bool
        Write a GIF of a simulate document's steps.
    collect : list, optional
        Receives (name, caption, png bytes) of every picture (for the report).
    frames : int, optional
        At most this many GIF frames (default ANIMATION_MAX_FRAMES).

    Returns
    -------
    list of Path
        The files written.
    """
    plt = require_matplotlib()
    task = copy.copy(task)                  # shown and named by a name any file system and font take
    task.name = display_name(task.name)
    if fmt not in FORMATS:
        raise KdhError(f"picture format must be one of {list(FORMATS)}, got {fmt!r}")
    outdir = _picture_folder(outdir)
    paths = []
    for name, caption, fig, _ in figures_for_document(task, doc, command, vertex=vertex):
        try:
            p = outdir / f"{file_stem(task.name)}_{name}.{fmt}"
            fig.savefig(p, format=fmt, dpi=fig.dpi, bbox_inches="tight")
            paths.append(p)
            if collect is not None:
                collect.append((name, caption, p.read_bytes() if fmt == "png" else png_bytes(fig)))
        finally:
            plt.close(fig)
    if command in SCENE_COMMANDS and vertex is None:
        from kdh_kb.viz.scene3d import scene_html
        try:
            paths.append(scene_html(task, doc, outdir / f"{file_stem(task.name)}_{command}_scene.html"))
        except MissingExtraError:
            pass                                   # the PNG scene stands; plotly is optional
    if animate and doc.get("steps") is not None:
        p, _ = write_animation(task, doc, outdir / f"{file_stem(task.name)}_{command}_motion.gif",
                               max_frames=frames or ANIMATION_MAX_FRAMES)
        paths.append(p)
        if collect is not None:
            collect.append((f"{command}_animation", "The simulated motion, frame by frame", p.read_bytes()))
    return paths
