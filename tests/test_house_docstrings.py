"""Numpydoc on every public function of the package, with shapes: checked with the parser that builds the API
reference (griffe, numpy style: ``mkdocs.yml``), so what passes here is what the reference renders.

The rules, for every public function and method (a name without a leading underscore, in a public module
and class, not a dunder method):

- it has a docstring (a property needs no more: numpydoc documents it as an attribute);
- when it takes arguments, a ``Parameters`` section names each of them (``a, b : ...`` names both) and
  names nothing else;
- when it returns a value, a ``Returns`` (or ``Yields``) section says what;
- every parameter or returned value documented as an array states its shape, e.g. ``(3,) array`` or
  ``array (K, 6)``.

``WAITING`` counts, per file, the functions that do not meet the rules yet.  A count may only go down: a
file with more failures than its count fails, and so does one with fewer (lower the count, or remove the
file once it reaches zero), so that the list always says where the work is.
"""
from __future__ import annotations

import ast
import logging
import re
from pathlib import Path

import pytest

griffe = pytest.importorskip("griffe", reason="griffe builds the API reference (docs extra, in the test extra)")

ROOT = Path(__file__).resolve().parents[1]
ARRAY = re.compile(r"\b(nd)?arrays?\b", re.IGNORECASE)
SHAPE = re.compile(r"\(\s*[^()]*,[^()]*\)|\(\s*\.\.\.\s*\)|shape")

WAITING = {
    "kdh_kb/batch/backends.py": 13,
    "kdh_kb/batch/jobs.py": 13,
    "kdh_kb/batch/outputs.py": 6,
    "kdh_kb/batch/results.py": 9,
    "kdh_kb/batch/run.py": 4,
    "kdh_kb/batch/summary.py": 10,
    "kdh_kb/batch/worker.py": 13,
    "kdh_kb/bench/batch.py": 1,
    "kdh_kb/bench/optimize.py": 6,
    "kdh_kb/bench/plan_scaling.py": 4,
    "kdh_kb/cli/batch.py": 5,
    "kdh_kb/io/taskfile.py": 1,
    "kdh_kb/math/hull.py": 8,
    "kdh_kb/math/mesh.py": 10,
    "kdh_kb/math/rigid.py": 1,
    "kdh_kb/math/surfaces.py": 34,
    "kdh_kb/models/contact.py": 9,
    "kdh_kb/models/descriptions.py": 10,
    "kdh_kb/models/grasp.py": 17,
    "kdh_kb/models/kdh.py": 3,
    "kdh_kb/models/kinematics.py": 21,
    "kdh_kb/motion/compliance.py": 11,
    "kdh_kb/motion/contact_kinematics.py": 6,
    "kdh_kb/motion/driven.py": 8,
    "kdh_kb/motion/moves.py": 5,
    "kdh_kb/motion/rolling.py": 22,
    "kdh_kb/motion/rolling_hand.py": 4,
    "kdh_kb/motion/step_checks.py": 6,
    "kdh_kb/motion/step_forces.py": 1,
    "kdh_kb/optimization/check.py": 5,
    "kdh_kb/optimization/cone_answer.py": 3,
    "kdh_kb/optimization/constraints.py": 13,
    "kdh_kb/optimization/lexicographic.py": 3,
    "kdh_kb/optimization/lp.py": 8,
    "kdh_kb/optimization/margin_answer.py": 2,
    "kdh_kb/optimization/optimize.py": 11,
    "kdh_kb/optimization/result.py": 12,
    "kdh_kb/optimization/socp.py": 4,
    "kdh_kb/optimization/stream.py": 2,
    "kdh_kb/peg/insertion.py": 15,
    "kdh_kb/peg/modes.py": 6,
    "kdh_kb/physics/scene.py": 8,
    "kdh_kb/physics/simulate.py": 12,
    "kdh_kb/physics/verify.py": 10,
    "kdh_kb/planning/grasp_planning.py": 19,
    "kdh_kb/planning/joint_torques.py": 2,
    "kdh_kb/planning/rule1.py": 8,
    "kdh_kb/planning/rule1_exact.py": 1,
    "kdh_kb/viz/scene.py": 8,
}


def _returns_value(node):
    """True when the function's own body (not a nested function's) returns something other than None."""
    stack = list(node.body)
    while stack:
        child = stack.pop()
        if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef, ast.Lambda)):
            continue
        if isinstance(child, ast.Return) and child.value is not None and not (
                isinstance(child.value, ast.Constant) and child.value.value is None):
            return True
        if isinstance(child, (ast.Yield, ast.YieldFrom)):
            return True
        stack.extend(ast.iter_child_nodes(child))
    return False


def _arguments(node):
    a = node.args
    names = [x.arg for x in a.posonlyargs + a.args + a.kwonlyargs]
    names += [f"*{a.vararg.arg}"] if a.vararg else []
    names += [f"**{a.kwarg.arg}"] if a.kwarg else []
    return [n for n in names if n not in ("self", "cls")]


def _sections(text):
    logging.getLogger("griffe").setLevel(logging.ERROR)
    out = {}
    for section in griffe.Docstring(text, parser="numpy").parse():
        out.setdefault(section.kind.value, []).extend(section.value if isinstance(section.value, list) else [])
    return out


def docstring_problems(node, doc):
    """What keeps one function's docstring from the rules (an empty list when it meets them).

    Parameters
    ----------
    node : ast.FunctionDef
    doc : str or None
        Its docstring, as ``ast.get_docstring`` gives it.

    Returns
    -------
    list of str
    """
    if not doc:
        return ["no docstring"]
    if any(isinstance(d, ast.Name) and d.id in ("property", "cached_property") for d in node.decorator_list):
        return []      # an attribute: its docstring says what it is (numpydoc has no sections for it)
    sections, problems = _sections(doc), []
    args = _arguments(node)
    given = [p.name for p in sections.get("parameters", []) + sections.get("other parameters", [])]
    bare = {n.lstrip("*") for n in given}
    missing = [a for a in args if a.lstrip("*") not in bare]
    if missing:
        problems.append(f"parameters not documented: {', '.join(missing)}")
    extra = sorted(bare - {a.lstrip("*") for a in args})
    if extra:
        problems.append(f"documented but not parameters: {', '.join(extra)}")
    returned = sections.get("returns", []) + sections.get("yields", [])
    if _returns_value(node) and not returned:
        problems.append("returns a value but has no Returns section")
    for item in sections.get("parameters", []) + returned:
        kind = str(item.annotation or "")
        if ARRAY.search(kind) and not SHAPE.search(kind):
            problems.append(f"array without a shape: {item.name or 'returned'} : {kind}")
    return problems


def public_functions(path):
    """``(qualified name, node, docstring)`` of every public function and method of one file.

    Parameters
    ----------
    path : Path

    Returns
    -------
    list of (str, ast.FunctionDef, str or None)
    """
    out = []

    def visit(body, prefix):
        for node in body:
            if isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
                visit(node.body, f"{prefix}{node.name}.")
            elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and not node.name.startswith("_"):
                out.append((prefix + node.name, node, ast.get_docstring(node)))

    visit(ast.parse(path.read_text()).body, "")
    return out


def _public_files():
    return sorted(p for p in (ROOT / "kdh_kb").rglob("*.py")
                  if not any(part.startswith("_") and part != "__init__.py" for part in p.relative_to(ROOT).parts))


def _failures():
    out = {}
    for path in _public_files():
        bad = {name: problems for name, node, doc in public_functions(path)
               if (problems := docstring_problems(node, doc))}
        if bad:
            out[str(path.relative_to(ROOT))] = bad
    return out


def test_the_rules_catch_what_they_say(tmp_path):
    src = '''
def good(W, lam, scale=1.0):
    """Forces.

    Parameters
    ----------
    W : (K, 6) array
    lam, scale : float

    Returns
    -------
    array (K, m)
    """
    return W

def shapeless(W):
    """Forces.

    Parameters
    ----------
    W : array
    """

def bare(a):
    """One line, no sections."""
    return a
'''
    (tmp_path / "m.py").write_text(src)
    found = {name: docstring_problems(node, doc) for name, node, doc in public_functions(tmp_path / "m.py")}
    assert found == {"good": [], "shapeless": ["array without a shape: W : array"],
                     "bare": ["parameters not documented: a", "returns a value but has no Returns section"]}


def test_every_public_function_has_numpydoc_with_shapes():
    failures = _failures()
    counts = {name: len(bad) for name, bad in failures.items()}
    worse = {name: failures[name] for name, n in counts.items() if n > WAITING.get(name, 0)}
    assert not worse, "numpydoc rules broken (see this file's docstring):\n" + "\n".join(
        f"{name}: {fn}: {'; '.join(p)}" for name, bad in worse.items() for fn, p in bad.items())
    better = {name: counts.get(name, 0) for name, n in WAITING.items() if counts.get(name, 0) < n}
    assert not better, f"fewer failures than WAITING says: lower these counts to {better}"
