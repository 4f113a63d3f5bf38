"""Progress on long jobs: tqdm bars on the terminal, nothing anywhere else.

Library code opens a bar around a long loop and ticks it; the bars draw only after a front end switched
them on with :func:`enable` (``kdh-plan`` does when stderr is a terminal and ``--quiet`` is not given), so
the Python API, pipes, files and the tests stay silent.  Code deep in a layer that must not know about
its caller ticks the innermost open bar with :func:`tick`.

>>> with bar(total=3, desc="demo") as b:   # silent: nothing enabled
...     for _ in range(3):
...         b.update()
"""
from __future__ import annotations

import os
import sys
from contextlib import contextmanager

_STATE = {"stream": None}
_OPEN = []          # the bars open now, innermost last


class _Silent:
    """A bar that draws nothing (progress off)."""

    n = 0

    def update(self, n=1):
        self.n += n

    def set_description_str(self, text, refresh=True):
        pass

    def set_postfix_str(self, text="", refresh=True):
        pass

    def write(self, text):
        pass


def enable(stream=None):
    """Draw bars on ``stream`` (default sys.stderr) from now on.

    Parameters
    ----------
    stream : file-like, optional
    """
    _STATE["stream"] = stream or sys.stderr


def disable():
    """No bars from now on (the commands call it when they end)."""
    _STATE["stream"] = None


def enabled() -> bool:
    """Whether bars are drawn now.

    Returns
    -------
    bool
        True between :func:`enable` and :func:`disable`.
    """
    return _STATE["stream"] is not None


def wanted(quiet=False, stream=None) -> bool:
    """Progress is for a person: on when ``stream`` (default stderr) is a terminal and not ``quiet``.

    Parameters
    ----------
    quiet : bool
        The user asked for none (``--quiet``).
    stream : file-like, optional

    Returns
    -------
    bool
    """
    stream = stream or sys.stderr
    return not quiet and bool(getattr(stream, "isatty", lambda: False)())


def _columns(stream):
    try:
        return os.get_terminal_size(stream.fileno()).columns
    except (AttributeError, OSError, ValueError):
        return 0


@contextmanager
def bar(total=None, desc="", unit="it"):
    """A tqdm bar (rate, ETA) when progress is enabled, else a silent stand-in; closed on exit.

    Parameters
    ----------
    total : int, optional
        Steps to come; None when not known.
    desc : str
        What is being done, shown before the bar.
    unit : str
        What a step is (``run``, ``job``).

    Yields
    ------
    tqdm or a silent stand-in
        With ``update(n)``; :func:`tick` advances the innermost one.
    """
    if not enabled():
        b = _Silent()
    else:
        from tqdm import tqdm

        sized = _columns(_STATE["stream"]) > 0       # a terminal without a size (e.g. under `script`) gets 100
        b = tqdm(total=total, desc=desc, unit=unit, file=_STATE["stream"], dynamic_ncols=sized,
                 ncols=None if sized else 100, nrows=None if sized else 24, mininterval=0.25, leave=False,
                 position=len(_OPEN))
        b.refresh()        # drawn at once, before the first tick
    _OPEN.append(b)
    try:
        yield b
    finally:
        _OPEN.remove(b)
        if hasattr(b, "close"):
            b.close()


def tick(n=1):
    """Advance the innermost open bar (no-op when none is open).

    Parameters
    ----------
    n : int
        Steps done.
    """
    if _OPEN:
        _OPEN[-1].update(n)


def note(text):
    """One line for the person at the terminal (printed above the bars), only when progress is enabled.

    Parameters
    ----------
    text : str
    """
    if enabled():
        if _OPEN and hasattr(_OPEN[-1], "write"):
            from tqdm import tqdm

            tqdm.write(text, file=_STATE["stream"])
        else:
            print(text, file=_STATE["stream"], flush=True)
