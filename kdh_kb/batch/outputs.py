"""Where a batch writes: no output may be an input or another output (also through symlinks or hard
links), and every output path is checked before any job runs (a folder, a path under a regular file, a
folder that cannot be written), so a mistake costs nothing."""
from __future__ import annotations

import os
import stat
from pathlib import Path

from kdh_kb.batch.base import BatchError


def file_keys(path):
    """What identifies the file ``path`` reaches: its resolved path and, when it exists, (device, inode).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    set of tuple
    """
    p = Path(path)
    keys = {("path", os.path.realpath(p))}
    try:
        st = p.stat()                      # follows symlinks; a hard link shares the inode
        keys.add(("inode", st.st_dev, st.st_ino))
    except OSError:
        pass
    return keys


def refuse_clashes(outputs, inputs):
    """Raise BatchError when two of ``outputs`` or an output and one of ``inputs`` are the same file.

    Parameters
    ----------
    outputs, inputs : list of (str, str or Path)
        (what, path), e.g. ``("--summary", "r.jsonl")``.

    Raises
    ------
    BatchError
    """
    seen = []
    for what, path in inputs:
        seen.append((what, path, file_keys(path), "input"))
    for what, path in outputs:
        keys = file_keys(path)
        for other, other_path, other_keys, role in seen:
            if keys & other_keys:
                same = "" if str(path) == str(other_path) else f" ({path} and {other_path} reach one file)"
                raise BatchError(f"{what} {path} is the same file as {'the input ' if role == 'input' else ''}"
                                 f"{other}{same}: writing it would destroy it; choose another name")
        seen.append((what, path, keys, "output"))


def check_writable(path, what):
    """Raise BatchError unless a file can be written at ``path`` (creating missing folders).

    Parameters
    ----------
    path : str or Path
    what : str
        How the user named it (``--out``), for the message.

    Raises
    ------
    BatchError
    """
    if str(path) == "":
        raise BatchError(f"{what} needs a file name, got an empty string")
    p = Path(os.path.realpath(path))       # a symlink (also a dangling one) is written through
    if os.path.lexists(p):
        try:
            mode = p.stat().st_mode
        except OSError as exc:
            raise BatchError(f"{what} {path} cannot be used: {exc.strerror}") from None
        if stat.S_ISDIR(mode):
            raise BatchError(f"{what} {path} is a folder; give a file name (e.g. {Path(path) / 'results.jsonl'})")
        if not stat.S_ISREG(mode):
            raise BatchError(f"{what} {path} is not a regular file (a device, pipe or socket)")
        if not os.access(p, os.W_OK):
            raise BatchError(f"{what} {path} is not writable")
        return
    folder = p.absolute().parent
    while not os.path.lexists(folder):
        folder = folder.parent
    if not folder.is_dir():
        raise BatchError(f"{what} {path} cannot be created: {folder} is a file, not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise BatchError(f"{what} {path} cannot be created: the folder {folder} is not writable")


def results_side_files(out):
    """The files a results file ``out`` brings with it: its lock and the temporary file of ``--resume``.

    Parameters
    ----------
    out : str or Path

    Returns
    -------
    lock, tmp : Path
    """
    real = Path(os.path.realpath(out))
    return real.with_name(real.name + ".lock"), real.with_name(real.name + ".tmp")


def job_inputs(jobs):
    """(what, path) of every file the jobs were read from: sweep specs, task files, base tasks.

    Parameters
    ----------
    jobs : list of dict

    Returns
    -------
    list of (str, str)
    """
    found = {}
    for job in jobs:
        for key in ("source", "path"):
            value = job.get(key)
            if value and not value.startswith("<"):
                found.setdefault(value, f"task file {value}" if key == "path" else f"input {value}")
    return [(what, path) for path, what in found.items()]


def check_batch_paths(out, summary=None, inputs=(), jobs=()):
    """Every check of where a batch will write, before any job runs.

    Parameters
    ----------
    out : str or Path
        The results file.
    summary : str or Path or None
        The CSV (with its plot, the same name with ``.png``).
    inputs : list of str or Path
        The files given on the command line.
    jobs : list of dict
        The loaded jobs (their task files).

    Raises
    ------
    BatchError
    """
    check_writable(out, "--out")
    lock, tmp = results_side_files(out)
    outputs = [("--out", out), ("the lock file of --out", lock), ("the temporary file of --out", tmp)]
    if summary is not None:
        check_writable(summary, "--summary")
        outputs += [("--summary", summary), ("the plot of --summary", Path(summary).with_suffix(".png"))]
    refuse_clashes(outputs, [(f"input {p}", p) for p in inputs] + job_inputs(jobs))
