"""``kdh-plan readings TASK [--json] [--allow-rules]``: the planner under every reading of the paper."""
from __future__ import annotations

from kdh_kb.documents.contract import dumps
from kdh_kb.documents.readings import readings_document
from kdh_kb.io import options
from kdh_kb.io.taskfile import load_task
from kdh_kb.resources import find_task

SHORT = {"gauss": "gauss", "paper": "paper", "printed": "printed", "positive": "positive",
         "min-over-vertices": "min-over-area", "grasp-force-alone": "f_h alone", "mean": "mean",
         "hull-centroid": "hull centroid", True: "Success=FALSE", False: "unsatisfactory", "either": "-"}


def register(sub):
    """Add ``kdh-plan readings`` to the command parsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-parsers; ``readings`` adds ``task``, ``--json`` and ``--allow-rules``.
    """
    p = sub.add_parser("readings", help="plan once per reading of the paper's open steps, beside its result")
    p.add_argument("task", help=options.TASK_HELP)
    p.add_argument("--json", action="store_true", help="print the JSON document")
    p.add_argument("--allow-rules", action="store_true", help="load the task's own rule files (key 'rules')")
    p.set_defaults(func=run_readings)


def table_lines(doc, unit=""):
    """The readings table as text lines (the README and docs/planner.md show it).

    Parameters
    ----------
    doc : dict
        The readings document (``rows``, ``paper``, ``closest``).
    unit : str
        The force unit, for the closing line.

    Returns
    -------
    list of str
        Header, one line per row, the paper's line and (for ndim 3) the rows nearest the paper.
    """
    head = (f"{'#':>2} {'frames':6} {'Rule 5 test':11} {'psi_max':13} {'range force':13} {'fails (s.7)':14} "
            f"{'lambda':22} {'I_psi':14} {'Psi':>7} {'Omega':>7} {'margin':>7} {'holds':5} {'d(lambda)':>9}")
    out = [head]
    for i, r in enumerate(doc["rows"]):
        rd = r["readings"]
        lam = "(" + ", ".join(f"{v:.0f}" for v in r["lambda"]) + ")"
        lo, hi = r["stability_interval"]
        d = f"{100 * r['lambda_distance_to_paper']:.1f} %" if "lambda_distance_to_paper" in r else "-"
        state = "" if r["success"] else f"  FAILED ({r['failed_rule']})"
        out.append(f"{i:>2} {SHORT[rd['contact_frames']]:6} {SHORT[rd['security_success']]:11} "
                   f"{SHORT[rd['psi_max']]:13} {SHORT[rd['range_force']]:13} {SHORT[rd['interval_when_unstable']]:14} "
                   f"{lam:22} {f'[{lo:.0f}, {hi:.0f}]':14} {r['psi']:7.1f} {r['omega']:7.0f} "
                   f"{r['worst_exact_cone_margin']:7.1f} {'yes' if r['every_vertex_holds'] else 'NO':5} {d:>9}{state}")
    p = doc["paper"]
    out.append(f"{'':2} {'paper':6} {'':11} {'':13} {'':13} {'':14} "
               f"{'(' + ', '.join(f'{v:.0f}' for v in p['lambda']) + ')':22} "
               f"{'[{:.0f}, {:.0f}]'.format(*tuple(p['stability_interval'])):14}")
    c = doc["closest"]
    if c["lambda"] is not None:
        r, s = doc["rows"][c["lambda"]], doc["rows"][c["stability_interval"]]
        out.append(f"nearest the paper's lambda: row {c['lambda']}, {100 * r['lambda_distance_to_paper']:.1f} % away "
                   f"(|lambda - paper| / |paper|); nearest its psi_max = 1100: row {c['stability_interval']}, "
                   f"psi_max = {s['stability_interval'][1]:.0f} {unit} ({s['psi_max_minus_paper']:+.0f} {unit}).")
    return out


def run_readings(args):
    """``kdh-plan readings``: the readings table (or the document).

    Parameters
    ----------
    args : argparse.Namespace
        ``task``, ``json``, ``allow_rules`` (the task's rule files, loaded for every reading).

    Returns
    -------
    int
        0 when at least one reading found a plan, else 1.
    """
    task = load_task(find_task(args.task))
    doc = readings_document(task, allow_rules=args.allow_rules)
    if args.json:
        print(dumps(doc))
    else:
        print(f"task {task.name}: the section 5 planner under each reading (docs/planner.md, Readings); forces in "
              f"{task.units.force}, margin = worst exact-cone margin over the vertices")
        for line in table_lines(doc, task.units.force):
            print(line)
    return 0 if doc["success"] else 1
