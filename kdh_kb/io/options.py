"""Command-line option types: the same limits as the files (``limits``), one-line errors from argparse.

Each factory returns an argparse ``type=`` callable that raises ``ArgumentTypeError`` with the reason, so
``--starts 1000000000``, ``--seed -1``, ``--lambda nan`` or ``--plot ''`` end as ``kdh-plan CMD: error: ...``
(exit 2) instead of running, hanging or being silently ignored.
"""
from __future__ import annotations

import argparse
import math

from kdh_kb.io import limits


def integer(low, high=None, what="a whole number"):
    """An int in [low, high] (``high`` a number or a callable giving it, e.g. the machine's cores).

    Parameters
    ----------
    low : int
        The smallest value accepted.
    high : int, callable or None
        None: no upper bound; a callable is asked at parse time.
    what : str
        What the number is, for the messages.

    Returns
    -------
    callable
        ``parse(text) -> int``, raising ``argparse.ArgumentTypeError``.
    """
    def parse(text):
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"invalid int value: {text!r} ({what})") from None
        top = high() if callable(high) else high
        if n < low:
            raise argparse.ArgumentTypeError(f"must be at least {low}, got {n}")
        if top is not None and n > top:
            raise argparse.ArgumentTypeError(f"must be at most {top} ({what}), got {n}")
        return n
    return parse


def finite_float(positive=False, high=None):
    """A finite float (NaN and infinities refused), optionally > 0 and <= ``high``.

    Parameters
    ----------
    positive : bool
        Refuse zero and negative numbers.
    high : float or None
        Upper bound (None: none).

    Returns
    -------
    callable
        ``parse(text) -> float``; text that is no number, NaN, an infinity or a number out of bounds raises
        ``argparse.ArgumentTypeError`` saying which.
    """
    def parse(text):
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"invalid float value: {text!r}") from None
        if not math.isfinite(x):
            raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
        if positive and x <= 0:
            raise argparse.ArgumentTypeError(f"must be positive, got {x:g}")
        if high is not None and x > high:
            raise argparse.ArgumentTypeError(f"must be at most {high:g}, got {x:g}")
        return x
    return parse


def nonempty(text):
    """A path or address that is not empty (an empty string would be taken as 'not given').

    Parameters
    ----------
    text : str
        The option's value as typed (an output path, a scheduler's address, ...).

    Returns
    -------
    str
        ``text`` unchanged.

    Raises
    ------
    argparse.ArgumentTypeError
        When it is blank or holds a NUL character.
    """
    if not text.strip():
        raise argparse.ArgumentTypeError("must not be empty")
    if "\x00" in text:
        raise argparse.ArgumentTypeError("must not hold a NUL character")
    return text


TASK_HELP = "task file (or the name of a bundled task, e.g. peg_in_hole)"   # the ``task`` argument of a command

STARTS = integer(1, limits.MAX_HJ_STARTS, "start points of parallel Hooke-Jeeves")
WORKERS = integer(1, limits.max_workers, "processes, at most this machine's cores")
SEED = integer(0, limits.MAX_SEED, "a random seed")
