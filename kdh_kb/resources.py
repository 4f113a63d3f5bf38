"""Where the bundled rules/ and tasks/ live.

They stay at the top level of the source tree (design card) and are shipped inside the installed
package as ``kdh_kb.rules`` and ``kdh_kb.tasks`` (pyproject's package-dir mapping), so both an editable
and a plain ``pip install .`` find them through importlib.resources.
"""
from __future__ import annotations

from importlib import resources
from pathlib import Path


def rules_dir() -> Path:
    return Path(str(resources.files("kdh_kb.rules")))


def tasks_dir() -> Path:
    return Path(str(resources.files("kdh_kb.tasks")))


def find_task(name_or_path) -> Path:
    """A task file path as given, else a bundled task by name (``peg_in_hole``, ``peg_in_hole.yaml`` or, as the
    docs write it, ``tasks/peg_in_hole.yaml``).  A missing path in any other folder stays as given, so that
    the loader says it cannot be read instead of quietly running the bundled file of the same name."""
    p = Path(name_or_path)
    if p.exists():
        return p
    if len(p.parts) > 1 and p.parent.as_posix() not in ("tasks", "tasks/hands"):
        return p
    for cand in (tasks_dir() / p.name, tasks_dir() / (p.name + ".yaml"),
                 tasks_dir() / "hands" / p.name, tasks_dir() / "hands" / (p.name + ".yaml")):   # hands from files
        if cand.exists():
            return cand
    return p  # let the loader report that it cannot be read
