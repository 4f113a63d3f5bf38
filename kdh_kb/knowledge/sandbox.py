"""Run a plan with a task's own rule files in a child process, under a time limit.

A CLIPS rule can loop inside one firing (``(while TRUE do ...)``) where no budget check between firings
sees it, and ``(exit)`` ends the whole process that hosts the engine.  So a plan that loads task rule
files runs in a forked child: the parent waits at most the budget's seconds, ends the child (by its
PID) when it overruns, and turns a child that ended without an answer into a RuleEngineError.
"""
from __future__ import annotations

import os
import pickle
import sys

from kdh_kb import errors
from kdh_kb.errors import RuleEngineError


def _child(conn, fn, args, kwargs):
    try:
        conn.send(("ok", fn(*args, **kwargs)))
    except BaseException as exc:  # noqa: BLE001 - everything, SystemExit too, goes back as a message
        try:
            conn.send(("error", type(exc).__name__, str(exc)))
        except (OSError, pickle.PicklingError):
            pass
    finally:
        conn.close()
        os._exit(0)                        # no atexit handlers of the parent's copy


def call_with_time_limit(fn, args=(), kwargs=None, *, seconds, what="the task's rule files"):
    """``fn(*args, **kwargs)`` in a forked child; its result, or a RuleEngineError within ``seconds``.

    Parameters
    ----------
    fn : callable
        Called in the child; it and its result must pickle through a pipe.
    args : tuple
        Positional arguments of ``fn``.
    kwargs : dict or None
        Keyword arguments of ``fn``.
    seconds : float
        How long the parent waits for the answer before it ends the child.
    what : str
        What runs, for the messages.

    Returns
    -------
    object
        What ``fn`` returned.

    Raises
    ------
    KdhError
        The child's KdhError (same class and message) when ``fn`` raised one.
    RuleEngineError
        When the child overran ``seconds``, ended without an answer, or raised anything else.
    """
    import multiprocessing  # here: only a task's own rule files run in a child process

    ctx = multiprocessing.get_context("fork")
    recv, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(send, fn, args, kwargs or {}), daemon=True)
    for stream in (sys.stdout, sys.stderr):   # the child must not write the parent's buffers again
        stream.flush()
    proc.start()
    send.close()
    try:
        if not recv.poll(seconds):
            raise RuleEngineError(f"the knowledge base with {what} ran longer than its time budget of "
                                  f"{seconds:g} s and was stopped: a rule keeps running (an endless loop?)")
        try:
            message = recv.recv()
        except EOFError:
            proc.join()
            raise RuleEngineError(f"the knowledge base with {what} ended without an answer (exit status "
                                  f"{proc.exitcode}): a rule called (exit) or the engine crashed") from None
    finally:
        recv.close()
        if proc.is_alive():
            proc.kill()
        proc.join()
    if message[0] == "ok":
        return message[1]
    cls = getattr(errors, message[1], None)
    if isinstance(cls, type) and issubclass(cls, errors.KdhError):
        exc = cls.__new__(cls)
        Exception.__init__(exc, message[2])   # the message as the child formatted it
        raise exc
    raise RuleEngineError(f"the knowledge base with {what} raised {message[1]}: {message[2]}")
