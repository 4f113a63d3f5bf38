"""The docstring examples of the package run as tests (each is a small numeric example of its formula)."""
from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import kdh_kb

OPTIONAL = {"matplotlib", "mujoco", "trimesh", "yourdfpy", "dask", "distributed", "plotly", "tqdm"}


def _modules():
    for info in pkgutil.walk_packages(kdh_kb.__path__, "kdh_kb."):
        if info.name.endswith("__main__"):
            continue
        yield info.name


@pytest.mark.parametrize("name", sorted(_modules()))
def test_docstring_examples(name):
    try:
        module = importlib.import_module(name)
    except ImportError as exc:     # a module of an optional extra
        if getattr(exc, "name", None) and exc.name.split(".")[0] in OPTIONAL:
            pytest.skip(f"{name} needs {exc.name} (an optional extra)")
        raise
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE | doctest.ELLIPSIS)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples in {name} failed"


def test_the_examples_are_there():
    """The collection finds the examples (a silent zero would make the test above vacuous)."""
    attempted = 0
    for name in _modules():
        try:
            module = importlib.import_module(name)
        except ImportError:
            continue
        attempted += len([t for t in doctest.DocTestFinder().find(module) if t.examples])
    assert attempted >= 8
