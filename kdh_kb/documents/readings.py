"""``kdh-plan readings TASK [--json]``: the section 5 planner under every reading of the paper, one row each.

The paper leaves some steps open (docs/planner.md, "Readings"); each is a switch, and this document
plans the task once per combination: the contact frames (``object.contact_frames``), Rule 5's success
test, the upper end psi_max of the stability interval and Rule 3's range force.  What "fails" means in
section 7 (``interval_when_unstable``) only matters where the most stable force fails, so that switch
adds a row only there.  Beside the rows stands the paper's own result (its peg-in-hole example); the
distance of every successful row's lambda to it is reported (ndim 3 only), and the rows are never ranked
or filtered by it.
"""
from __future__ import annotations

from dataclasses import replace
from itertools import product

import numpy as np

from kdh_kb.documents.contract import base_document
from kdh_kb.documents.plan import require_finite_force_limits
from kdh_kb.io.taskfile import with_contact_frames

PAPER = {"lambda": [5400.0, 6300.0, 5200.0], "stability_interval": [0.0, 1100.0],
         "source": "section 7: lambda = (5400, 6300, 5200) mN, stability interval [0, 1100]"}
SWITCHES = {"contact_frames": ("gauss", "paper"), "security_success": ("printed", "positive"),
            "psi_max": ("min-over-vertices", "grasp-force-alone"), "range_force": ("mean", "hull-centroid")}


def readings_document(task, *, allow_rules=False):
    """The document: the contract, ``paper`` and ``rows`` (one per combination of readings that matters).

    Parameters
    ----------
    task : Task
    allow_rules : bool
        Load the task's own rule files.

    Returns
    -------
    dict
        ``success`` when at least one reading found a plan; ``closest`` as :func:`closest_rows`.

    Raises
    ------
    TaskError
        When a contact has no finite f_max, or the task's rule files are not allowed.
    """
    from kdh_kb.knowledge.planner import plan_grasp, task_rule_files
    from kdh_kb.planning.grasp_planning import signed_margin

    require_finite_force_limits(task)
    extra = task_rule_files(task, allow_rules)
    rows = []
    for frames in SWITCHES["contact_frames"]:
        t = with_contact_frames(task, frames)
        for sec, pmax, rf in product(*(SWITCHES[k] for k in ("security_success", "psi_max", "range_force"))):
            readings = replace(t.planner, security_success=sec, psi_max=pmax, range_force=rf)
            for unstable in (True, False):
                res = plan_grasp(t.grasp, t.force_area.vertices, replace(readings, interval_when_unstable=unstable),
                                 extra_rules=extra)
                worst = float(signed_margin(t.grasp, res.F).min())
                rows.append(_row(frames, res, worst, len(t.force_area.vertices)))
                if not _most_stable_formed_and_rejected(res):
                    rows[-1]["readings"]["interval_when_unstable"] = "either"   # the switch is not read
                    break
    doc = base_document(task)
    n_ok = sum(r["success"] for r in rows)
    doc.update({"command": "readings", "method": "rules", "paper": PAPER, "rows": rows,
                "success": n_ok > 0,
                "reason": f"{n_ok} of {len(rows)} readings found a plan" + (
                    "" if n_ok else f"; the first fails in {rows[0]['failed_rule']}"),
                "closest": closest_rows(rows)})
    return doc


def _most_stable_formed_and_rejected(res):
    """Whether the "fails" switch is read: a most stable range force was formed and the rules rejected it."""
    log = {s["id"]: s for s in res.extra.get("searches", [])}
    first = log.get(res.extra.get("most_stable_id"))
    return first is not None and first["lambda"] is not None and not first["accepted"]


def _row(frames, res, worst, K):
    s = res.settings
    lam = np.asarray(res.lam, float)
    row = {"readings": {"contact_frames": frames, "security_success": s["security_success"], "psi_max": s["psi_max"],
                        "range_force": s["range_force"], "interval_when_unstable": s["interval_when_unstable"]},
           "success": bool(res.success), "failed_rule": res.failed_rule, "lambda": lam,
           "stability_interval": res.stability_interval, "psi": res.psi, "omega": res.omega,
           "worst_exact_cone_margin": worst, "every_vertex_holds": bool(worst > 0.0), "vertices": K,
           "bisection_steps": res.bisection_steps}
    if lam.shape == (3,) and res.success:     # a failed plan's best attempt is no answer to compare
        row["lambda_distance_to_paper"] = float(np.linalg.norm(lam - PAPER["lambda"]) / np.linalg.norm(PAPER["lambda"]))
        row["psi_max_minus_paper"] = float(res.stability_interval[1] - PAPER["stability_interval"][1])
    return row


def closest_rows(rows):
    """Index of the row nearest the paper's lambda and of the row nearest its interval (None without ndim 3).

    Parameters
    ----------
    rows : list of dict
        The readings rows; only successful ndim-3 rows carry the distances to the paper.

    Returns
    -------
    dict
        ``lambda`` and ``stability_interval``: a row index or None.
    """
    lam = [(r["lambda_distance_to_paper"], i) for i, r in enumerate(rows) if "lambda_distance_to_paper" in r]
    itv = [(abs(r["psi_max_minus_paper"]), i) for i, r in enumerate(rows) if "psi_max_minus_paper" in r]
    return {"lambda": min(lam)[1] if lam else None, "stability_interval": min(itv)[1] if itv else None}
