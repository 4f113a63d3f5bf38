"""The house rules, checked on every run of the suite: ruff clean with the rule set stated in pyproject.toml,
mypy clean on the typed layers, no file over 500 lines and no function over 60 lines in the package, every
module importable, the docstring examples there to be collected, docs/layout.md naming every module.
"""
from __future__ import annotations

import ast
import importlib
import importlib.util
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import kdh_kb

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "kdh_kb"
MAX_FILE_LINES = 500
MAX_FUNCTION_LINES = 60
OPTIONAL = {"matplotlib", "mujoco", "trimesh", "yourdfpy", "dask", "distributed", "plotly", "numba"}


def _run_tool(module, *args):
    if importlib.util.find_spec(module) is None:
        pytest.skip(f"{module} is not installed (it is in the test extra: pip install -e '.[test]')")
    return subprocess.run([sys.executable, "-m", module, *args], cwd=ROOT, capture_output=True, text=True)


def test_ruff_finds_nothing_with_the_stated_rule_set():
    run = _run_tool("ruff", "check", "--no-cache", ".")
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-1000:]


def test_mypy_finds_nothing_in_the_typed_layers():
    run = _run_tool("mypy", "--no-incremental")     # files and options: [tool.mypy] in pyproject.toml
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-1000:]
    assert "no issues found" in run.stdout


def test_the_typed_layers_say_so():
    """PEP 561: a type checker reads the package's hints only when it ships ``py.typed``."""
    assert (PACKAGE / "py.typed").is_file()


def _sources():
    return sorted(PACKAGE.rglob("*.py"))


def _function_lengths(path):
    """``{qualified name: lines from the def to the function's last line}`` of one file (decorators aside)."""
    out = {}

    def visit(node, prefix):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                name = f"{prefix}{child.name}"
                if not isinstance(child, ast.ClassDef):
                    out[name] = child.end_lineno - child.lineno + 1
                visit(child, name + ".")
            else:
                visit(child, prefix)

    visit(ast.parse(path.read_text()), "")
    return out


def test_function_lengths_are_measured_from_the_def_to_the_last_line(tmp_path):
    src = tmp_path / "m.py"
    src.write_text("class A:\n    @staticmethod\n    def f():\n        def g():\n            pass\n"
                   "        return 1\n\n\ndef h(): return 2\n")
    assert _function_lengths(src) == {"A.f": 4, "A.f.g": 2, "h": 1}


def test_no_file_in_the_package_is_over_500_lines():
    over = {str(p.relative_to(ROOT)): len(p.read_text().splitlines()) for p in _sources()}
    over = {name: n for name, n in over.items() if n > MAX_FILE_LINES}
    assert over == {}, f"files over {MAX_FILE_LINES} lines: {over}"


def test_no_function_in_the_package_is_over_60_lines():
    over = {f"{p.relative_to(ROOT)}::{name}": n for p in _sources() for name, n in _function_lengths(p).items()
            if n > MAX_FUNCTION_LINES}
    assert over == {}, f"functions over {MAX_FUNCTION_LINES} lines: {over}"


def _module_names():
    return sorted(info.name for info in pkgutil.walk_packages(kdh_kb.__path__, "kdh_kb.")
                  if not info.name.endswith("__main__"))


@pytest.mark.parametrize("name", _module_names())
def test_every_module_imports(name):
    """The doctest collection passes over a module that cannot be imported; this test does not, unless the
    module needs an optional extra that is not installed (then it says which)."""
    try:
        importlib.import_module(name)
    except ImportError as exc:
        if getattr(exc, "name", None) and exc.name.split(".")[0] in OPTIONAL:
            pytest.skip(f"{name} needs {exc.name} (an optional extra)")
        raise


def test_the_suite_collects_the_docstring_examples():
    """``python -m pytest`` (the README's test command) collects the package's doctests, and there are some:
    a silent zero would leave the examples unchecked."""
    import doctest
    import tomllib

    ini = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    assert "--doctest-modules" in ini["addopts"].split() and "kdh_kb" in ini["testpaths"]
    finder = doctest.DocTestFinder()
    examples = 0
    for name in _module_names():
        try:
            module = importlib.import_module(name)
        except ImportError:
            continue
        examples += sum(len(t.examples) for t in finder.find(module))
    assert examples >= 8


def test_the_layout_page_names_every_module():
    """docs/layout.md describes the layout as it is: every module of a room is named there as ``room/file.py``
    (and the top-level ones by their file names), and every name there is a module."""
    import re

    text = (ROOT / "docs" / "layout.md").read_text()
    named = {name for name in re.findall(r"`([a-z_0-9]+/[a-z_0-9]+\.py)`", text)
             if name.split("/")[0] not in ("tests", "tools")}
    rooms = {str(p.relative_to(PACKAGE)) for p in PACKAGE.glob("*/*.py") if p.name != "__init__.py"}
    assert rooms - named == set(), "modules docs/layout.md does not name"
    assert named - rooms == set(), "names in docs/layout.md that are not modules"
    top = {p.name for p in PACKAGE.glob("*.py") if p.name != "__main__.py"}
    assert {name for name in top if f"`{name}`" not in text} == set(), "top-level modules docs/layout.md leaves out"
