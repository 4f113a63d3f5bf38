"""The rule-based grasp force planner of section 5: ``plan_grasp`` and ``plan_task``.

The CLIPS knowledge base (``rules/*.clp``) drives the phases and Rules 1-5; the numbers come from
:mod:`kdh_kb.planning.grasp_planning`.  Reading of the paper (docs/planner.md): when the most stable grasp
force fails, the interval search still runs (section 7) over [0, min_k max_c Psi[c, k]] unless the
setting ``interval_when_unstable`` is false (section 5).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from kdh_kb.errors import KdhError
from kdh_kb.knowledge.budget import RuleBudget
from kdh_kb.knowledge.engine import RuleEngine
from kdh_kb.knowledge.explain import compact_explanation
from kdh_kb.knowledge.planner_section import PlannerSection
from kdh_kb.knowledge.sandbox import call_with_time_limit
from kdh_kb.planning.grasp_planning import PlanningProblem, psi
from kdh_kb.planning.grasp_planning import omega as omega_of


@dataclass
class PlanResult:
    """The answer of the rule-based planner.

    ``lam`` (ndim,), ``f_h`` (m,) the optimal grasp force, ``stability_interval`` (2,) the initial
    interval [psi_min, psi_max] of the interval search (the paper's [0, 1100]), ``final_interval`` where the
    bisection ended, ``psi`` the smallest Psi over all vertices of the final forces, ``omega`` = Omega(f_h),
    ``F`` (K, m) contact forces per vertex (order of W), ``tau`` (K, n_joints).  On failure the arrays hold
    the best attempt (the most stable force, if one was formed) and ``failure`` names the rule, the vertex
    with its wrench, the contact and the constraint.
    """

    success: bool
    lam: np.ndarray
    f_h: np.ndarray
    stability_interval: np.ndarray
    psi: float
    omega: float
    F: np.ndarray
    tau: np.ndarray
    explanation: list
    verdict: str
    time_total: float
    time_engine: float
    rules_fired: int
    final_interval: np.ndarray = None
    failed_rule: str = ""
    failure: dict = field(default_factory=dict)
    bisection_steps: int = 0
    n_candidates: int = 0
    trace: str = ""
    time_setup: float = 0.0        # creating the CLIPS environment and loading the rule files
    extra: dict = field(default_factory=dict)   # most_stable / most_secure lambda (Fig. 8 panels)
    settings: dict = field(default_factory=dict)   # the planner settings used (defaults filled in)


def plan_grasp(grasp, W, planner: PlannerSection | None = None, *, explain=False, trace=None, extra_rules=(),
               budget=None) -> PlanResult:
    """Plan the internal force lambda_opt for a grasp and a task force area with the CLIPS knowledge base.

    Parameters
    ----------
    grasp : Grasp
        The grasp (contacts, G, N, the hand's joint limits).
    W : (K, 6) array
        External wrenches (object frame), the vertices of the task force area EA.
    planner : PlannerSection, optional
        The planner section (eps0, omega0, grid, budget, refine, the readings; docs/planner.md); None, or a
        key it leaves out: the planner's default.
    explain : bool
        Add the per-vertex answers of the most stable search to the explanation.
    trace : None, path or writable text stream
        Receives the rule firings and fact changes.
    extra_rules : sequence of paths
        Rule files loaded after the built-in ones (the caller checks that they are allowed); the plan then
        runs in a child process that is stopped after ``budget.seconds``.
    budget : RuleBudget, optional
        The limits (seconds, facts, firings) of the run; default ``RuleBudget.for_area(len(W))``.

    Returns
    -------
    PlanResult
        The planned force, its stability interval and Psi/Omega, the explanation and the verdict.
    """
    planner = PlannerSection() if planner is None else planner
    if not isinstance(planner, PlannerSection):
        raise TypeError(f"plan_grasp takes the planner settings as a PlannerSection "
                       f"(kdh_kb.knowledge.planner_section), got a {type(planner).__name__}")
    settings = planner.settings()
    budget = budget or RuleBudget.for_area(len(np.atleast_2d(W)))
    if extra_rules:
        result = call_with_time_limit(_plan, (grasp, W, settings, explain, trace is not None, tuple(extra_rules),
                                              budget), seconds=budget.seconds)
    else:
        result = _plan(grasp, W, settings, explain, trace is not None, (), budget)
    if trace is not None:
        _write_trace(trace, result.trace)
    return result


def _plan(grasp, W, settings, explain, traced, extra_rules, budget):
    t0 = time.perf_counter()
    problem = PlanningProblem(grasp, W, settings)
    t1 = time.perf_counter()
    engine = RuleEngine(problem, extra_rules=extra_rules, trace=traced, budget=budget)
    t_setup = time.perf_counter() - t1
    fired, t_engine, _ = engine.run()
    result = _collect(engine, problem, explain)
    result.rules_fired, result.time_engine, result.time_setup = int(fired), float(t_engine), t_setup
    result.settings = dict(problem.settings)
    result.trace = engine.trace_text
    result.time_total = time.perf_counter() - t0
    return result


def _write_trace(trace, text):
    if hasattr(trace, "write"):
        trace.write(text)
        return
    try:
        Path(trace).write_text(text)
    except OSError as exc:
        raise KdhError(f"cannot write the trace file {trace}: {exc.strerror}") from None


def _most_stable_id(engine):
    """The search the rules marked as the most stable one (purpose most-stable), 0 if none ran."""
    marked = [int(f["id"]) for f in engine.facts("search") if str(f["purpose"]) == "most-stable"]
    return marked[0] if marked else 0


def _collect(engine, problem, explain):
    g = problem.grasp
    verdicts = engine.facts("verdict")
    if not verdicts:
        raise KdhError("the knowledge base finished without a verdict (a task rule file may have stopped it)")
    failures = [v for v in verdicts if str(v["status"]) == "failure"]
    v = failures[0] if failures else verdicts[0]
    success = not failures
    first = _most_stable_id(engine)
    optimum = engine.facts("optimum")
    sid = int(optimum[0]["search"]) if optimum else (first if first and problem.searches[first].lam is not None
                                                      else 0)   # else the best attempt: the most stable force
    if sid:
        lam, f_h, F, tau = problem.map_backward(sid)
    else:
        lam, f_h = np.zeros(g.ndim), np.zeros(g.m)
        F = g.manipulation_force(problem.W)
        tau = g.joint_torques(F)
    psi_all = psi(g, F)
    intervals = engine.facts("interval")
    if intervals:
        iv = intervals[0]
        interval = np.array([0.0, float(iv["initial-hi"])])
        final = np.array([float(iv["lo"]), float(iv["hi"])])
        steps, stop = int(iv["steps"]), str(iv["stop"])
    else:
        interval, final, steps, stop = np.zeros(2), np.zeros(2), 0, ""
    notes = engine.notes()
    verdict_line = ("Verdict: " if success else f"Verdict: FAILED in {v['rule']}: ") + str(v["message"])
    explanation = (compact_explanation(problem, notes, first, verdict_line) if explain
                   else [m for _, _, m in notes] + [verdict_line])
    failure = {}
    if not success:
        failure = {"rule": str(v["rule"]), "message": str(v["message"])}
        detail = problem.details.get(str(v["rule"]))
        s = problem.searches.get(sid or first)
        if detail is not None:
            failure.update(detail)
        elif s is not None and s.worst:
            failure.update({k: s.worst[k] for k in ("vertex", "wrench", "contact", "constraint", "margin")})
    secure = [s for s in problem.searches.values() if s.kind == "security" and s.lam is not None]
    best_secure = [s for s in secure if s.success]
    shown = (best_secure or secure or [None])[-1]
    extra = {"most_stable": problem.searches[first].lam if first else None,
             "most_secure": None if shown is None else shown.lam,
             "most_stable_id": first, "most_secure_id": 0 if shown is None else shown.id,
             "optimum_id": int(optimum[0]["search"]) if optimum else 0, "stop": stop,
             "searches": search_log(problem, first)}
    return PlanResult(
        extra=extra, success=success, lam=lam, f_h=f_h, stability_interval=interval,
        psi=float(psi_all.min()) if len(psi_all) else 0.0, omega=float(omega_of(g, f_h)), F=F, tau=tau,
        explanation=explanation, verdict=str(v["message"]), time_total=0.0, time_engine=0.0, rules_fired=0,
        final_interval=final, failed_rule="" if success else str(v["rule"]), failure=failure,
        bisection_steps=steps, n_candidates=0 if problem.Lam is None else len(problem.Lam))


def search_log(problem, most_stable):
    """One record per search: its rule, kind, threshold, range force, Psi/Omega and whether it was accepted.

    Parameters
    ----------
    problem : PlanningProblem
        The planning problem the rules ran on (its searches).
    most_stable : int
        The id of the search the rules marked as the most stable one (0: none).

    Returns
    -------
    list of dict
        In the order the searches ran; ``lambda`` (ndim,) each, None where a search formed none.
    """
    out = []
    for s in problem.searches.values():
        w = s.worst or {}
        out.append({"id": s.id, "rule": "rule-4-most-stable-grasp-force" if s.id == most_stable
                    else "rule-5-most-secure-grasp-force", "kind": s.kind, "threshold": s.threshold,
                    "lambda": s.lam, "psi": s.psi, "omega": s.omega, "accepted": bool(s.success),
                    "needed": s.needed, "weakest_vertex": w.get("vertex"), "weakest_contact": w.get("contact"),
                    "weakest_constraint": w.get("constraint"), "margin": w.get("margin")})
    return out


def task_rule_files(task, allow_rules=False):
    """The task's own rule files (key ``rules``, found by the loader); refused unless allowed.

    Parameters
    ----------
    task : Task
        The task, its rule files as the loader found them.
    allow_rules : bool
        Whether they may be loaded (CLIPS rules can run system commands).

    Returns
    -------
    list of Path
        Empty when the task names none.

    Raises
    ------
    TaskError
        At the key ``rules``, when the task names rule files and they are not allowed.
    """
    if task.rules and not allow_rules:
        raise task.error(f"the task adds its own rule files {list(task.rules)}; CLIPS rules can run system "
                         f"commands, so they are loaded only with --allow-rules (allow_rules=True)", ("rules",))
    return list(task.rule_files)


def plan_task(task, *, explain=False, trace=None, allow_rules=False, budget=None) -> PlanResult:
    """``plan_grasp`` on a loaded Task: its grasp, force_area.vertices, planner section and rule files.

    Parameters
    ----------
    task : Task
        A loaded task.
    explain : bool
        Add the per-vertex answers of the most stable search to the explanation.
    trace : None, path or writable text stream
        Receives the rule firings and fact changes.
    allow_rules : bool
        Whether the task's own rule files may be loaded (CLIPS rules can run system commands).
    budget : RuleBudget, optional
        The limits of the run (default: for the task's force area).

    Returns
    -------
    PlanResult
    """
    extra = task_rule_files(task, allow_rules)
    return plan_grasp(task.grasp, task.force_area.vertices, task.planner, explain=explain, trace=trace,
                      extra_rules=extra, budget=budget)
