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

Every public function meets them: the test lists each one that does not, with what it misses.
"""
from __future__ import annotations

import ast
import logging
import re
from pathlib import Path

import griffe  # the parser of the API reference: the docs extra, part of the test extra)

ROOT = Path(__file__).resolve().parents[1]
ARRAY = re.compile(r"\b(nd)?arrays?\b", re.IGNORECASE)
SHAPE = re.compile(r"\(\s*[^()]*,[^()]*\)|\(\s*\.\.\.\s*\)|shape")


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
    assert not failures, "numpydoc rules broken (see this file's docstring):\n" + "\n".join(
        f"{name}: {fn}: {'; '.join(p)}" for name, bad in failures.items() for fn, p in bad.items())
