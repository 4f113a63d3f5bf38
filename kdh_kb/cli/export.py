"""``kdh-plan export TASK --urdf FILE [--mjcf FILE] [--hand-only]``: the task for robotics tools.

URDF (SI units: m, rad, N, N*m): palm link = hand frame, one link per finger joint, tip links with the
fingertip spheres, the object link and one link per contact frame (``c1..cN``).  MJCF: the scene the
physics check builds on (:func:`kdh_kb.physics.scene.build_mjcf`: the hand in the planned configuration,
the free object, the contact sites and pairs ``c1..cN``, one motor per joint; the task's units).
``--hand-only`` writes just the hand, both formats in SI units, as ``hand: {urdf | mjcf: FILE}`` reads
them back (the bundled tasks/hands/kdh.urdf and kdh.xml are written so).
"""
from __future__ import annotations

from pathlib import Path

from kdh_kb.errors import KdhError
from kdh_kb.export.mjcf import hand_mjcf
from kdh_kb.export.urdf import scene_urdf
from kdh_kb.io import options
from kdh_kb.io.taskfile import load_task
from kdh_kb.resources import find_task


def register(sub):
    """Add ``kdh-plan export`` to the command parsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-parsers; ``export`` adds ``task``, ``--urdf``, ``--mjcf`` and ``--hand-only``.
    """
    p = sub.add_parser("export", help="write the task's hand, object and contact frames as URDF and/or MJCF")
    p.add_argument("task", help=options.TASK_HELP)
    p.add_argument("--urdf", metavar="FILE", help="write URDF here (default: not written)")
    p.add_argument("--mjcf", metavar="FILE", help="write MJCF here (default: not written)")
    p.add_argument("--hand-only", action="store_true", help="only the hand (no object, no contact frames)")
    p.set_defaults(func=run_export)


def _inputs(task):
    """Files the task was read from (an output must not replace one of them)."""
    return {Path(p).resolve() for p in task.input_files}


def _mjcf(task, hand_only, out_dir):
    if hand_only:
        return hand_mjcf(task)
    from kdh_kb.physics.scene import build_mjcf  # the physics check's scene (imports no MuJoCo)

    return build_mjcf(task)


def run_export(args):
    """``kdh-plan export``: write the URDF and/or MJCF files and print each path written.

    Parameters
    ----------
    args : argparse.Namespace
        ``task``, ``urdf``, ``mjcf``, ``hand_only``.

    Returns
    -------
    int
        0.

    Raises
    ------
    KdhError
        When no output is given, both name the same file, an output is one of the task's inputs or a
        directory, or its directory does not exist (and the writers' own refusals).
    """
    if not args.urdf and not args.mjcf:
        raise KdhError("give --urdf FILE and/or --mjcf FILE")
    if args.urdf and args.mjcf and Path(args.urdf).resolve() == Path(args.mjcf).resolve():
        raise KdhError("--urdf and --mjcf name the same file")
    task = load_task(find_task(args.task))
    inputs = _inputs(task)
    for flag, out, write in (("--urdf", args.urdf, scene_urdf), ("--mjcf", args.mjcf, _mjcf)):
        if not out:
            continue
        out = Path(out)
        if out.resolve() in inputs:
            raise KdhError(f"{flag} {out} is one of the task's input files: choose another output")
        if out.is_dir():
            raise KdhError(f"{flag} {out} is a directory: give a file name")
        if not out.parent.is_dir():
            raise KdhError(f"{flag} {out}: the directory {out.parent} does not exist")
        out.write_text(write(task, hand_only=args.hand_only, out_dir=out.parent))
        print(out)
    return 0
