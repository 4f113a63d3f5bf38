"""Behaviour kept: the ``--json`` documents of every bundled task, written before a change and compared after.

``write DIR`` runs ``kdh-plan grasp``, ``plan``, ``optimize`` (each solver), ``simulate`` and ``forces``
with ``--json`` on every bundled task (the sweep specs aside) and stores, per run, one file
``DIR/TASK.LABEL.json`` holding the command line, the exit code and the document.  ``compare A B`` reads
two such folders and lists every number that differs by more than ``tol * max(1, |a|, |b|)`` (1e-9 unless
told), every other value that differs, every missing key and file, and every changed exit code.
Wall-clock keys (``time`` of plan and optimize, ``time_total`` and ``time_per_step`` of simulate) are left
out, since they change from run to run; what a run wrote on stderr is kept in its file, to read, but not
compared (a message's wording may change where its meaning does not).

Usage::

    python tools/snapshot_documents.py write out/before
    ...change the code...
    python tools/snapshot_documents.py write out/after
    python tools/snapshot_documents.py compare out/before out/after

``compare`` exits 0 when the snapshots agree, 1 when they differ (the differences are printed), 2 on bad
input (a folder that is not there or holds no snapshot).  The commands run in this process (through
``kdh_kb.cli.main.main``), so a snapshot takes the planner's time, not 90 interpreter start-ups.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import sys
from pathlib import Path

TOL = 1e-9
SOLVERS = ("lp", "socp", "hooke-jeeves", "parallel-hooke-jeeves")
TIMING_KEYS = frozenset({"time", "time_total", "time_per_step"})   # plan, optimize: "time"; simulate: summary


def runs_of(task):
    """The ``(label, argv)`` pairs written for one task.

    Parameters
    ----------
    task : str
        A bundled task's name or a task file's path.

    Returns
    -------
    list of (str, list of str)
        The label (a file name part) and the ``kdh-plan`` arguments of each run.
    """
    runs = [("grasp", ["grasp", task]), ("plan", ["plan", task, "--allow-rules"])]
    runs += [(f"optimize-{s}", ["optimize", task, "--solver", s]) for s in SOLVERS]
    runs += [("simulate", ["simulate", task]), ("forces", ["forces", task])]
    return [(label, argv + ["--json", "--quiet"]) for label, argv in runs]


def bundled_task_names():
    """The names of the bundled task files, the sweep specs left out.

    Returns
    -------
    list of str
        Sorted task names, as ``kdh-plan tasks`` lists them.
    """
    from kdh_kb.resources import bundled_tasks

    return [name for name, line in bundled_tasks().items() if not line.startswith("[sweep spec")]


def run_captured(argv):
    """Run ``kdh-plan ARGV`` in this process.

    Parameters
    ----------
    argv : list of str
        The command's arguments.

    Returns
    -------
    dict
        ``argv``, ``exit`` (the exit code), ``document`` (the parsed JSON, or None when stdout was not
        JSON) and ``stdout`` (the text, only when it was not JSON).
    """
    from kdh_kb.cli.main import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(argv))
    text = out.getvalue()
    record = {"argv": list(argv), "exit": code, "document": None}
    try:
        record["document"] = json.loads(text) if text.strip() else None
    except json.JSONDecodeError:
        record["stdout"] = text
    record["stderr"] = err.getvalue()
    return record


def write_snapshot(folder, tasks=None, labels=None, echo=print):
    """Write one file per run of every task into ``folder``.

    Parameters
    ----------
    folder : path-like
        Created if missing.
    tasks : list of str, optional
        Task names or paths; default every bundled task.
    labels : list of str, optional
        Only these runs (``grasp``, ``plan``, ``optimize-lp``, ...); default all of them.
    echo : callable
        Receives one line per run.

    Returns
    -------
    int
        The number of files written.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = 0
    for task in tasks or bundled_task_names():
        for label, argv in runs_of(task):
            if labels and label not in labels:
                continue
            record = run_captured(argv)
            name = f"{Path(task).stem}.{label}.json"
            (folder / name).write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")
            echo(f"{name}: exit {record['exit']}")
            written += 1
    return written


def numbers_differ(a, b, tol=TOL):
    """True when two numbers differ by more than ``tol * max(1, |a|, |b|)`` (NaN equals NaN).

    Parameters
    ----------
    a, b : float
    tol : float

    Returns
    -------
    bool

    Examples
    --------
    >>> numbers_differ(4484.0, 4484.0 + 1e-7), numbers_differ(1e-12, 5e-12), numbers_differ(1.0, 1.0 + 1e-6)
    (False, False, True)
    """
    if math.isnan(a) or math.isnan(b):
        return not (math.isnan(a) and math.isnan(b))
    return abs(a - b) > tol * max(1.0, abs(a), abs(b))


def document_differences(a, b, path="", tol=TOL, skip=TIMING_KEYS):
    """Every place where two JSON values differ, timing keys left out.

    Parameters
    ----------
    a, b : JSON values (dict, list, str, number, bool, None)
    path : str
        Where ``a`` and ``b`` sit in their documents (prefix of every reported place).
    tol : float
        Relative tolerance on numbers, with an absolute floor of ``tol`` (see ``numbers_differ``).
    skip : set of str
        Keys not compared, wherever they stand.

    Returns
    -------
    list of str
        One line per difference, ``place: a vs b``; empty when the values agree.

    Examples
    --------
    >>> document_differences({"lambda": [1.0, 2.0], "time": 3.0}, {"lambda": [1.0, 2.5], "time": 9.0})
    ['lambda[1]: 2.0 vs 2.5']
    """
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for key in sorted(set(a) | set(b)):
            if key in skip:
                continue
            if key not in a or key not in b:
                out.append(f"{path}.{key}: only in {'the second' if key in b else 'the first'}")
                continue
            out += document_differences(a[key], b[key], f"{path}.{key}" if path else key, tol, skip)
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: {len(a)} items vs {len(b)}"]
        return [d for i, (u, v) in enumerate(zip(a, b)) for d in document_differences(u, v, f"{path}[{i}]", tol, skip)]
    if _is_number(a) and _is_number(b):
        return [f"{path}: {a!r} vs {b!r}"] if numbers_differ(float(a), float(b), tol) else []
    same = a == b and isinstance(a, bool) == isinstance(b, bool)    # JSON true is not the number 1
    return [] if same else [f"{path}: {_short(a)} vs {_short(b)}"]


def _is_number(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _short(x, width=80):
    text = json.dumps(x)
    return text if len(text) <= width else text[:width - 3] + "..."


def compare_snapshots(first, second, tol=TOL):
    """Compare two snapshot folders file by file.

    Parameters
    ----------
    first, second : path-like
        Folders written by ``write_snapshot``.
    tol : float
        See ``document_differences``.

    Returns
    -------
    dict
        ``{file name: list of difference lines}`` for every file that differs (a missing file, a changed
        exit code or changed document); empty when the snapshots agree.
    """
    first, second = Path(first), Path(second)
    names = sorted({p.name for p in first.glob("*.json")} | {p.name for p in second.glob("*.json")})
    out = {}
    for name in names:
        if not (first / name).exists() or not (second / name).exists():
            out[name] = [f"only in {second if (second / name).exists() else first}"]
            continue
        a, b = (json.loads((folder / name).read_text()) for folder in (first, second))
        lines = [f"exit {a['exit']} vs {b['exit']}"] if a["exit"] != b["exit"] else []
        lines += document_differences(a["document"], b["document"], tol=tol)
        if a.get("stdout") != b.get("stdout"):
            lines.append("the text printed instead of a document differs")
        if lines:
            out[name] = lines
    return out


def main(argv=None):
    """``write DIR`` or ``compare A B``; see the module's docstring.

    Parameters
    ----------
    argv : list of str, optional

    Returns
    -------
    int
        0 written or equal, 1 the snapshots differ, 2 bad input.
    """
    parser = argparse.ArgumentParser(prog="snapshot_documents", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="action", required=True)
    w = sub.add_parser("write", help="write the documents of every bundled task into DIR")
    w.add_argument("folder")
    w.add_argument("--task", action="append", help="only this task (name or path; repeatable)")
    w.add_argument("--run", action="append", help="only this run: grasp, plan, optimize-SOLVER, simulate, forces")
    c = sub.add_parser("compare", help="list what differs between two snapshot folders")
    c.add_argument("first")
    c.add_argument("second")
    c.add_argument("--tol", type=float, default=TOL, help=f"relative tolerance, absolute below 1 (default {TOL})")
    c.add_argument("--most", type=int, default=5, help="differences shown per file (default 5)")
    args = parser.parse_args(argv)
    if args.action == "write":
        write_snapshot(args.folder, args.task, args.run)
        return 0
    for folder in (args.first, args.second):
        if not any(Path(folder).glob("*.json")):
            print(f"snapshot_documents: {folder} holds no snapshot (write one with: write {folder})", file=sys.stderr)
            return 2
    found = compare_snapshots(args.first, args.second, args.tol)
    for name, lines in found.items():
        print(f"{name}: {len(lines)} difference(s)")
        for line in lines[:args.most]:
            print(f"  {line}")
    total = len({p.name for p in Path(args.first).glob("*.json")} | {p.name for p in Path(args.second).glob("*.json")})
    print(f"{len(found)} of {total} files differ (tolerance {args.tol:g}, timing keys left out)")
    return 1 if found else 0


if __name__ == "__main__":
    raise SystemExit(main())
