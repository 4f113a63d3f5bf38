"""Instructions per call of ``MarginStream.solve`` and of the bare active-set solve, counted by callgrind.

``kdh-plan bench --case optimize`` times the two in one run; on a shared machine the times move with the
load, the instructions do not.  This runs the bench's two step functions (the peg moved through its
tolerance box, 40 grasps in turn, every active set seen once before) under ``valgrind --tool=callgrind``,
counting only inside the timed calls, and prints the instructions per call and their ratio, for the
lexicographic point and for the first stage alone, with the stream's forces made and checked by each
kernel (``numba`` only where it is installed).  Needs valgrind on PATH; takes about a minute a count.

Usage::

    python tools/stream_instructions.py [--calls 400] [--kernel numpy|numba]

An older tree is counted the same way with ``PYTHONPATH`` pointing at an export of it (the tool uses
only ``MarginStream``, ``MarginSolver`` and the bench's ``peg_stream``).
"""
from __future__ import annotations

import argparse
import functools
import glob
import os
import subprocess
import sys
import tempfile
from importlib.util import find_spec


def count(kind, what, calls):
    """Instructions per call of one step function, from a callgrind run of this file's ``--inner`` mode.

    Parameters
    ----------
    kind : str, "lex" (the lexicographic point) or "vertex" (the first stage alone)
    what : str, "bare" or the stream's kernel ("numpy" or "numba")
    calls : int, timed calls (after two passes over the grasps)

    Returns
    -------
    float
    """
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "cg.out")
        subprocess.run(["valgrind", "--tool=callgrind", "--collect-atstart=no", "--toggle-collect=functools_reduce",
                        f"--callgrind-out-file={out}", sys.executable, __file__, "--inner", kind, what, str(calls)],
                       check=True, capture_output=True)
        for path in glob.glob(out + "*"):
            with open(path) as fh:
                for line in fh:
                    if line.startswith(("summary:", "totals:")):
                        return int(line.split()[1]) / calls
    raise RuntimeError("callgrind wrote no totals")


def inner(kind, what, calls):
    """The counted run: ``calls`` steps inside one ``functools.reduce`` (the only part callgrind counts).

    Parameters
    ----------
    kind : str, "lex" or "vertex"
    what : str, "bare" or the stream's kernel ("numpy" or "numba")
    calls : int
    """
    from threadpoolctl import threadpool_limits

    from kdh_kb.bench.optimize import peg_stream
    from kdh_kb.io.taskfile import load_task
    from kdh_kb.optimization.lexicographic import MarginSolver
    from kdh_kb.optimization.stream import MarginStream
    from kdh_kb.resources import find_task

    threadpool_limits(1)
    task = load_task(find_task("peg_in_hole"))
    W, grasps, lex = task.force_area.vertices, peg_stream(task, 40), kind == "lex"
    kernel = "numpy" if what == "bare" else what
    stream, bare = MarginStream(task.grasp, lexicographic=lex, kernel=kernel), MarginSolver(lexicographic=lex)

    def bare_solve(g):
        problem, b, s, _ = stream.rows(g, W)
        return bare.solve(problem["A"], b, s)
    step = bare_solve if what == "bare" else (lambda g: stream.solve(g, W))
    for g in grasps * 2:
        step(g)
    functools.reduce(lambda acc, i: (step(grasps[i % len(grasps)]), acc)[1], range(calls), 0)


def main(argv=None):
    """Print the instructions per call and the ratio, for the lexicographic point and the first stage.

    Parameters
    ----------
    argv : list of str or None, the command line (None: ``sys.argv[1:]``)

    Returns
    -------
    int, the exit code
    """
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--inner"]:
        inner(argv[1], argv[2], int(argv[3]))
        return 0
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=400)
    parser.add_argument("--kernel", choices=("numpy", "numba"), action="append",
                        help="the stream's kernel (repeatable; default: numpy, and numba where it is installed)")
    args = parser.parse_args(argv)
    kernels = args.kernel or ["numpy"] + (["numba"] if find_spec("numba") else [])
    for kind, words in (("lex", "lexicographic point"), ("vertex", "first stage only")):
        bare = count(kind, "bare", args.calls)
        for kernel in kernels:
            stream = count(kind, kernel, args.calls)
            print(f"{words}: MarginStream.solve ({kernel}) {stream:,.0f}, bare active-set solve {bare:,.0f} "
                  f"instructions a call: {stream / bare:.3f}x", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
