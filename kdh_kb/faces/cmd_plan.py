"""``kdh-plan plan TASK [--json] [--explain] [--trace FILE] [--allow-rules] [--plot DIR]``: the section 5 planner."""
from __future__ import annotations

import sys

import numpy as np

from ..resources import find_task
from .contract import base_document, dumps, per_vertex_contact_forces
from ..errors import TaskError
from .taskfile import line_of, load_task


def register(sub):
    p = sub.add_parser("plan", help="rule-based grasp force planning (section 5: Rules 1-5 in CLIPS)")
    p.add_argument("task", help="task file (or the name of a bundled task, e.g. peg_in_hole)")
    p.add_argument("--json", action="store_true", help="print the JSON contract document")
    p.add_argument("--explain", action="store_true", help="print the chain of decisions with their numbers")
    p.add_argument("--trace", metavar="FILE", help="write the rule firings and fact changes to FILE")
    p.add_argument("--allow-rules", action="store_true",
                   help="load the task's own rule files (key 'rules'; CLIPS rules can run system commands)")
    p.add_argument("--plot", metavar="DIR", help="draw the friction cones with the planned forces into DIR")
    p.set_defaults(func=run_plan)


def require_finite_force_limits(task):
    """The planner's truncated cones need f_max at every contact: say which contact, file and line."""
    for i, c in enumerate(task.grasp.contacts):
        if not np.isfinite(c.f_max):
            raise TaskError(f"contact {c.name}: the rule-based planner needs a finite f_max (its cones are "
                            f"truncated there); give 'f_max' for this contact", task.path, f"contacts[{i}]",
                            line_of(task.lines, ("contacts", i)))


def plan_document(task, *, explain=False, trace=None, allow_rules=False):
    """The plan's JSON document: the contract plus method, success, lambda, f_h, stability_interval, psi,
    omega, contact_forces (per vertex of force_area.vertices, per contact), joint_torques, explanation."""
    from ..knowledge.planner import plan_task

    require_finite_force_limits(task)
    res = plan_task(task, explain=explain, trace=trace, allow_rules=allow_rules)
    g = task.grasp
    doc = base_document(task)
    doc.update({
        "command": "plan",
        "method": "rules",
        "success": bool(res.success),
        "lambda": res.lam,
        "f_h": [res.f_h[sl] for sl in g.slices],
        "stability_interval": res.stability_interval,
        "final_interval": res.final_interval,
        "psi": res.psi,
        "omega": res.omega,
        "contact_forces": per_vertex_contact_forces(g, res.F),
        "joint_torques": res.tau,
        "equilibrium_residual": float(np.abs(g.equilibrium_residual(res.F, task.force_area.vertices)).max()),
        "explanation": res.explanation,
        "verdict": res.verdict,
        "failed_rule": res.failed_rule,
        "failure": res.failure,
        "bisection_steps": res.bisection_steps,
        "candidates": res.n_candidates,
        "rules_fired": res.rules_fired,
        "time": {"total": res.time_total, "engine": res.time_engine},
        "searches": _searches(task, res),
    })
    return doc


def _searches(task, res):
    """The most stable force and the final most secure attempt, for the Fig. 8 panels."""
    out = []
    for name, lam in (("stability", res.extra.get("most_stable")), ("security", res.extra.get("most_secure"))):
        if lam is not None:
            F = task.grasp.contact_force(task.force_area.vertices, lam)
            out.append({"name": name, "lambda": lam, "contact_forces": per_vertex_contact_forces(task.grasp, F)})
    return out


def run_plan(args):
    task = load_task(find_task(args.task))
    doc = plan_document(task, explain=args.explain, trace=args.trace, allow_rules=args.allow_rules)
    if args.plot:
        from .plots import write_plots
        write_plots(task, doc, args.plot, "plan")
    if args.json:
        print(dumps(doc))
        return 0 if doc["success"] else 1
    out = sys.stdout
    unit = task.units.get("force", "")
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
