"""File names made from a task's name: one safe path component, so every picture lands in its ``--out``."""
from __future__ import annotations

import hashlib
import re

STEM_LIMIT = 100            # characters: room left for "_<picture>.<ext>" under the usual 255
WINDOWS_RESERVED = {"CON", "PRN", "AUX", "NUL", *(f"COM{i}" for i in range(1, 10)), *(f"LPT{i}" for i in range(1, 10))}


def file_stem(name, limit=STEM_LIMIT):
    """``name`` as a file-name stem: ASCII letters, digits, ``.``, ``_``, ``-`` only (separators, ``..``,
    NUL, control characters and lone surrogates become ``_``), no leading dot, at most ``limit``
    characters (a longer one keeps its start and gains 8 hex digits of its SHA-256, so distinct long
    names stay distinct).

    Parameters
    ----------
    name : str
        A task's name, from its file (any text).
    limit : int
        Longest stem.

    Returns
    -------
    str

    Examples
    --------
    >>> file_stem("peg_in_hole")
    'peg_in_hole'
    >>> file_stem("../../etc/passwd")
    'etc_passwd'
    >>> file_stem("/abs/dir/NAME")
    'abs_dir_NAME'
    """
    text = str(name)
    stem = re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("._-") or "task"
    if stem.split(".")[0].upper() in WINDOWS_RESERVED:
        stem = "_" + stem
    if len(stem) > limit:
        digest = hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest()[:8]
        stem = f"{stem[:limit - 9]}_{digest}"
    return stem


def display_name(name):
    """``name`` as text any picture or report can show: lone surrogates (not encodable) become U+FFFD,
    NUL and other control characters a space.

    Parameters
    ----------
    name : str

    Returns
    -------
    str

    Examples
    --------
    >>> display_name("peg\\ud800")
    'peg\\ufffd'
    """
    return "".join("\ufffd" if 0xD800 <= ord(c) <= 0xDFFF else " " if ord(c) < 32 or ord(c) == 127 else c
                   for c in str(name))
