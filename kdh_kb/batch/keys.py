"""Key paths into task data (``contacts[*].mu_t``): set and get a value, find a number that is not finite."""
from __future__ import annotations

import copy
import math

from kdh_kb.io.sweep import parse_key_path
from kdh_kb.io.taskfile import key_path_str


def set_key(data, tokens, value):
    """Set ``value`` at the key path ``tokens`` of ``data``, in place.

    ``'*'`` selects every item of a list.  Missing mapping keys are created (``optimizer.solver`` in a
    task without an ``optimizer`` section).

    Parameters
    ----------
    data : dict
        Task data.
    tokens : tuple
        A key path from ``parse_key_path``: keys, list indices and ``'*'``.
    value : object
        Copied in at each place.

    Returns
    -------
    dict
        ``data``.

    Raises
    ------
    KeyError
        A missing list item or a wrong type, with the part of the path that failed.
    """
    def walk(node, i, done):
        tok = tokens[i]
        last = i == len(tokens) - 1
        where = key_path_str(done) or "<top>"
        if tok == "*" or isinstance(tok, int):
            if not isinstance(node, list):
                raise KeyError(f"'{where}' is not a list, so [{tok}] selects nothing")
            idx = range(len(node)) if tok == "*" else [tok]
            if tok != "*" and not -len(node) <= tok < len(node):
                raise KeyError(f"'{where}' has {len(node)} items, so [{tok}] is out of range")
            for j in idx:
                if last:
                    node[j] = copy.deepcopy(value)
                else:
                    walk(node[j], i + 1, done + (j,))
            return
        if not isinstance(node, dict):
            raise KeyError(f"'{where}' is not a mapping, so it has no key '{tok}'")
        if last:
            node[tok] = copy.deepcopy(value)
            return
        if tok not in node:
            node[tok] = [] if isinstance(tokens[i + 1], int) or tokens[i + 1] == "*" else {}
        walk(node[tok], i + 1, done + (tok,))

    walk(data, 0, ())
    return data


def get_key(data, key, default=None):
    """The value at a key path without ``*`` (``value``, ``stability_interval[1]``), else ``default``.

    Parameters
    ----------
    data : object
    key : str
    default : object

    Returns
    -------
    object
    """
    node = data
    for tok in parse_key_path(key):
        try:
            node = node[tok]
        except (KeyError, IndexError, TypeError):
            return default
    return node


def non_finite(x, where=()):
    """The key path of the first NaN or infinite number in ``x`` (nested lists and mappings).

    Parameters
    ----------
    x : object
    where : tuple
        The path of ``x`` itself.

    Returns
    -------
    tuple or None
        None when every number is finite.
    """
    if isinstance(x, float) and not math.isfinite(x):
        return where
    items = x.items() if isinstance(x, dict) else enumerate(x) if isinstance(x, (list, tuple)) else ()
    for k, v in items:
        found = non_finite(v, (*where, k))
        if found is not None:
            return found
    return None
