"""The chain of decisions on one screen (``--explain``): the notes, with runs of alike bisection steps
collapsed into one line that keeps their count, their psi0 range and what decided each of them.

Vertices are numbered one way: their first position in ``force_area.vertices``, with the distinct
vertex index (the ``vertex`` slot of the manipulation-force facts) in brackets.
"""
from __future__ import annotations

import numpy as np

RANGE_NOTE = "rule-3-range-compensating-grasp-force"


def per_vertex_lines(problem, s):
    """The per-vertex answers (Rule 2) of one search, one line per distinct vertex.

    Parameters
    ----------
    problem : PlanningProblem
        After the run (its ``index`` maps force-area entries to distinct vertices).
    s : Search
        One search: its ``found``, ``value_k`` and ``lam_k`` per distinct vertex.

    Returns
    -------
    list of str
        Each line names the vertex (first position, distinct index, entries), lambda (or ``none``) and
        Psi (stability search) or Omega (security search).
    """
    out = []
    rule = "Rule 4" if s.kind == "stability" else "Rule 5"
    for k, (ok, val) in enumerate(zip(s.found, s.value_k)):
        K = np.flatnonzero(problem.index == k)
        lam_k = "none" if not ok else "(" + ", ".join(f"{x:.4g}" for x in s.lam_k[k]) + ")"
        out.append(f"  Rule 2 in the {rule} search, vertex {K[0]} [{k}] ({len(K)} entries): lambda = {lam_k}, "
                   f"{'Psi' if s.kind == 'stability' else 'Omega'} = {val if ok else 0.0:.4g}")
    return out


def compact_explanation(problem, notes, most_stable, verdict_line):
    """Notes in order; the per-vertex answers after the most stable search; alike bisection steps merged.

    Parameters
    ----------
    problem : PlanningProblem after the run
    notes : list of (rule, search id, message) in the order the rules asserted them
    most_stable : id of the search marked most-stable (0: none)
    verdict_line : the last line

    Returns
    -------
    list of str
        The lines of the explanation, ``verdict_line`` last.
    """
    out, run = [], []
    for rule, sid, message in notes:
        s = problem.searches.get(sid) if rule == RANGE_NOTE else None
        if s is not None and s.kind == "security":
            if run and _outcome(run[-1][0]) != _outcome(s):
                out.extend(_bisection_lines(problem, run))
                run = []
            run.append((s, message))
            continue
        if run:
            out.extend(_bisection_lines(problem, run))
            run = []
        out.append(message)
        if s is not None and sid == most_stable:
            out.extend(per_vertex_lines(problem, s))
    out.extend(_bisection_lines(problem, run))
    out.append(verdict_line)
    return out


def _outcome(s):
    """What decided a bisection step: accepted, rejected by Rule 3's test, or no range force (Rule 2)."""
    return (s.success, s.lam is not None)


def _bisection_lines(problem, run):
    """One line for a run of bisection steps with the same outcome (the full note for a single step)."""
    if not run:
        return []
    if len(run) == 1:
        return [run[0][1]]
    searches = [s for s, _ in run]
    s0 = searches[0]
    first = 1 + sorted(x.id for x in problem.searches.values() if x.kind == "security").index(s0.id)
    psi0 = [s.threshold for s in searches]
    psi = [s.psi for s in searches]
    weakest = sorted({(s.worst["vertex"], s.worst["distinct"], s.worst["contact"], s.worst["constraint"])
                      for s in searches})
    where = "; ".join(f"vertex {v} [{d}] contact {c} ({what})" for v, d, c, what in weakest)
    verdict = "accepted" if s0.success else "rejected"
    head = (f"Rule 5 search, Rule 3 range force, bisection steps {first}-{first + len(run) - 1}: most secure grasp "
            f"force w.r.t. MA at psi0 = {psi0[0]:.6g} ... {psi0[-1]:.6g}, {verdict} {len(run)} times")
    if s0.lam is None:
        return [head + f": Rule 2 found no applicable grasp force with Psi > psi0 (and Omega > 0) at {where}."]
    need = [s.needed for s in searches]
    return [(f"{head}: min Psi over the area {min(psi):.4g} ... {max(psi):.4g} against needs > {min(need):.6g} ... "
             f"{max(need):.6g}; weakest: {where}.")]
