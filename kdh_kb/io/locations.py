"""Where in an input a mistake is: key paths in words, their lines, and the located TaskError."""
from __future__ import annotations

from kdh_kb.errors import TaskError


def key_path_str(path, most=12):
    """``('contacts', 1, 'mu_t')`` -> ``contacts[1].mu_t`` (deep paths shortened after ``most`` parts).

    Parameters
    ----------
    path : sequence of str and int
        Mapping keys and list indices from the top.
    most : int
        Parts written before ``...`` ends the path.

    Returns
    -------
    str
        Empty for an empty path.
    """
    out = ""
    if len(path) > most:
        path = list(path[:most]) + ["..."]
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


def line_of(lines, path):
    """The line of the deepest known prefix of ``path``.

    Parameters
    ----------
    lines : dict
        Key-path tuples to 1-based lines (as ``load_yaml_with_lines`` gives them).
    path : sequence of str and int

    Returns
    -------
    int or None
        None when not even the empty prefix is known.
    """
    path = tuple(path)
    while path and path not in lines:
        path = path[:-1]
    return lines.get(path)


def located_error(message, source, lines, key_path=()):
    """A TaskError at ``key_path`` of an input, with the line of its deepest known prefix.

    Parameters
    ----------
    message : str
        What is wrong, in words.
    source : str or Path or None
        The file (None: an input without a file).
    lines : dict
        Key-path tuples to 1-based lines (as ``load_yaml_with_lines`` gives them).
    key_path : sequence of str and int
        Keys and list indices from the top; empty: the input as a whole (its first line, where known).

    Returns
    -------
    TaskError
        To raise.
    """
    return TaskError(message, str(source) if source else None, key_path_str(key_path) or None,
                     line_of(lines, key_path))
