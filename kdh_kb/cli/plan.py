"""``kdh-plan plan TASK [--json] [--explain] [--trace FILE] [--allow-rules] [--plot DIR]``: the section 5 planner."""
from __future__ import annotations

import sys

import numpy as np

from kdh_kb.cli.output import plot_and_print_json
from kdh_kb.documents.plan import plan_document
from kdh_kb.errors import KdhError
from kdh_kb.io import options
from kdh_kb.io.taskfile import load_task
from kdh_kb.knowledge.budget import RuleBudget
from kdh_kb.resources import find_task


def register(sub):
    """Add ``kdh-plan plan`` to the command parsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-parsers; ``plan`` adds ``task``, ``--json``, ``--explain``, ``--trace``, ``--allow-rules``,
        ``--rules-seconds`` and ``--plot``.
    """
    p = sub.add_parser("plan", help="rule-based grasp force planning (section 5: Rules 1-5 in CLIPS)")
    p.add_argument("task", help=options.TASK_HELP)
    p.add_argument("--json", action="store_true", help="print the JSON contract document")
    p.add_argument("--explain", action="store_true", help="print the chain of decisions with their numbers")
    p.add_argument("--trace", type=options.nonempty, metavar="FILE",
                   help="write the rule firings and fact changes to FILE (default: no trace)")
    p.add_argument("--allow-rules", action="store_true",
                   help="load the task's own rule files (key 'rules'; CLIPS rules can run system commands)")
    p.add_argument("--rules-seconds", type=float, default=RuleBudget.seconds, metavar="S",
                   help="time budget of the knowledge base when task rule files are loaded (default %(default)s)")
    p.add_argument("--plot", type=options.nonempty, metavar="DIR",
                   help="draw the friction cones with the planned forces into DIR (default: no pictures)")
    p.set_defaults(func=run_plan)


def run_plan(args):
    """``kdh-plan plan``: the section 5 planner on the task, printed as lambda, interval, Psi and Omega (or
    the document), with the explanation on ``--explain``.

    Parameters
    ----------
    args : argparse.Namespace
        ``task``, ``json``, ``explain``, ``trace``, ``allow_rules``, ``rules_seconds``, ``plot``.

    Returns
    -------
    int
        0 when the rules accepted the grasp, 1 when not (the verdict printed).

    Raises
    ------
    KdhError
        When ``--rules-seconds`` is not a finite number > 0.
    """
    task = load_task(find_task(args.task))
    if not (np.isfinite(args.rules_seconds) and args.rules_seconds > 0):
        raise KdhError(f"--rules-seconds must be a finite number > 0, got {args.rules_seconds}")
    doc = plan_document(task, explain=args.explain, trace=args.trace, allow_rules=args.allow_rules,
                        budget=RuleBudget(seconds=args.rules_seconds))
    code = plot_and_print_json(task, doc, args, "plan")
    if code is not None:
        return code
    out = sys.stdout
    unit = task.units.force
    lam = ", ".join(f"{v:.1f}" for v in doc["lambda"])
    lo, hi = doc["stability_interval"]
    state = "success" if doc["success"] else f"FAILED ({doc['failed_rule']})"
    print(f"task {task.name}: rule-based plan {state}", file=out)
    if doc["success"] or np.any(np.asarray(doc["lambda"]) != 0):
        print(f"  lambda{'_opt' if doc['success'] else ' (best attempt)'} = ({lam}) {unit}", file=out)
    else:
        print("  no lambda_opt: no common grasp force was formed", file=out)
    print(f"  stability interval [{lo:.4g}, {hi:.4g}] {unit}, bisection ended at "
          f"[{doc['final_interval'][0]:.6g}, {doc['final_interval'][1]:.6g}] after {doc['bisection_steps']} steps",
          file=out)
    print(f"  Psi (min over {len(task.force_area.vertices)} vertices) = {doc['psi']:.4g} {unit}, "
          f"Omega = {doc['omega']:.4g} {unit}", file=out)
    print(f"  {doc['rules_fired']} rules fired, {doc['candidates']} applicable grasp forces, "
          f"{doc['time']['total'] * 1e3:.0f} ms (engine {doc['time']['engine'] * 1e3:.1f} ms)", file=out)
    if args.explain:
        print("explanation:", file=out)
        for line in doc["explanation"]:
            print(f"  - {line}", file=out)
    elif not doc["success"]:
        print(f"  {doc['verdict']}", file=out)
    return 0 if doc["success"] else 1
