"""kdh_kb: knowledge-based grasp planning and grasp force computation for dextrous multi-finger hands.

The front door is the public API (:mod:`kdh_kb.api`)::

    import kdh_kb as kb
    task = kb.load_task("peg_in_hole")      # a path, or a bundled task's name from any folder
    plan = kb.plan(task)                    # section 5: Rules 1-5 in CLIPS
    best = kb.optimize(task, solver="socp") # section 6

Its names are imported on first use, so ``import kdh_kb`` stays cheap (numpy, CLIPS and the solvers load
only when a function needs them).  The errors (:class:`KdhError` and its subclasses) import from here.

Layers, lowest first; each imports only from the layers before it (checked by import-linter,
see ``[tool.importlinter]`` in pyproject.toml):
math -> models -> optimization | peg -> planning | physics -> motion -> knowledge -> io -> documents
-> viz | batch | export -> cli | bench | api.
"""
__version__ = "0.1.0"

import sys
import types

from kdh_kb.errors import BudgetError as BudgetError
from kdh_kb.errors import GraspError as GraspError
from kdh_kb.errors import InfeasibleError as InfeasibleError
from kdh_kb.errors import KdhError as KdhError
from kdh_kb.errors import RuleEngineError as RuleEngineError
from kdh_kb.errors import TaskError as TaskError
from kdh_kb.errors import UnreachableError as UnreachableError

_API = ("load_task", "list_tasks", "grasp", "plan", "optimize", "compare", "simulate", "forces", "plot", "batch",
        "Result", "GraspResult", "PlanResult", "OptimizeResult", "SimulateResult", "ForcesResult", "BatchResult")

__all__ = sorted([*_API, "__version__", "verify", "BudgetError", "GraspError", "InfeasibleError", "KdhError",
                  "RuleEngineError", "TaskError", "UnreachableError"])


def _api(name):
    import importlib  # by name: the root package sits above no layer, and importing it must stay cheap

    return getattr(importlib.import_module("kdh_kb.api"), name)


def __getattr__(name):
    """The API's names on first use (PEP 562); ``verify``: the MuJoCo check (kdh_kb.documents.verify.verify)."""
    if name == "batch":
        return _BATCH_FRONT
    if name in _API:
        return _api(name)
    if name == "verify":
        from kdh_kb.documents.verify import verify
        return verify
    raise AttributeError(f"module 'kdh_kb' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_API) | {"verify"})


class _BatchFront:
    """``kdh_kb.batch``: callable as the API's ``kb.batch(...)``, and the batch package for everything else
    (``from kdh_kb import batch; batch.load_jobs(...)``); ``import kdh_kb.batch.jobs`` is unchanged."""

    def __call__(self, *args, **kwargs):
        return _api("batch")(*args, **kwargs)

    def __getattr__(self, name):
        import importlib

        return getattr(importlib.import_module("kdh_kb.batch"), name)

    def __repr__(self):
        return "<kdh_kb.batch: the batch package, callable as kb.batch(inputs, out, ...)>"


class _Package(types.ModuleType):
    """The import system binds a subpackage as an attribute of its parent: ``kdh_kb.batch`` is kept callable
    as the API's function through :class:`_BatchFront`."""

    def __getattribute__(self, name):
        if name == "batch":
            return _BATCH_FRONT
        return super().__getattribute__(name)


_BATCH_FRONT = _BatchFront()
sys.modules[__name__].__class__ = _Package
