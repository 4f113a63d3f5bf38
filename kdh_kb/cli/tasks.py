"""``kdh-plan tasks``: the bundled tasks and sweep specs, one line each (any command takes their names)."""
from __future__ import annotations

from kdh_kb.resources import bundled_tasks


def register(sub):
    """Add ``kdh-plan tasks`` to the command parsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-parsers; ``tasks`` takes no arguments.
    """
    p = sub.add_parser("tasks", help="list the bundled tasks and sweep specs, one line each")
    p.set_defaults(func=run_tasks)


def run_tasks(args):
    """``kdh-plan tasks``: print each bundled task and sweep spec with its one-line description.

    Parameters
    ----------
    args : argparse.Namespace
        Not read.

    Returns
    -------
    int
        0.
    """
    tasks = bundled_tasks()
    width = max(map(len, tasks))
    for name, what in tasks.items():
        print(f"{name:<{width}}  {what}")
    return 0
