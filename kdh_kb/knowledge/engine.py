"""The CLIPS bridge: a fresh ``clips.Environment`` per plan, the knowledge base ``rules/*.clp``, the helpers.

The rules hold the control knowledge (phases, Rules 1-5, the bisection, verdicts and reasons); the
helpers registered here with ``env.define_function`` do the numbers through a
:class:`~kdh_kb.planning.grasp_planning.PlanningProblem`.  A Python function called from a rule that
raises does not raise out of ``env.run()``: every helper records its exception, and after the run the
bridge checks that record and ``env.error_state`` and raises (the helper's own KdhError, or a
RuleEngineError naming the helper and the rule).  The trace comes from the engine itself
(``Rule.watch_firings``, ``Template.watch``) through a Router, never from parsing stdout.
"""
from __future__ import annotations

import time
from pathlib import Path

import clips
import numpy as np

from kdh_kb.errors import KdhError, RuleEngineError
from kdh_kb.planning.grasp_planning import CONSTRAINT_NAMES, describe_wrench
from kdh_kb.resources import rules_dir

TRACE_NAMES = ("stdout", "wtrace", "wdisplay")
ERROR_NAMES = ("stderr", "stdwrn", "werror", "wwarning")   # CLIPS 6.4 names and the older ones


def builtin_rule_files():
    """The knowledge base, loaded in name order (00_main.clp first: it defines the templates)."""
    return sorted(rules_dir().glob("*.clp"))


class CaptureRouter(clips.Router):
    """Collects what the engine writes to the given logical names (trace or errors)."""

    def __init__(self, name, names, priority=40):
        super().__init__(name, priority)
        self.names, self.parts = set(names), []

    def query(self, name):
        return name in self.names

    def write(self, name, message):
        self.parts.append(message)

    @property
    def text(self):
        return "".join(self.parts)


def _vec(x, digits=4):
    return "(" + ", ".join(f"{v:.{digits}g}" for v in np.asarray(x, float).ravel()) + ")"


class PlannerHelpers:
    """The functions the rules call (``py-...``), bound to one PlanningProblem."""

    def __init__(self, problem):
        self.p = problem
        self.time = 0.0                 # seconds spent inside helpers (the rest of env.run is the engine)
        self.error = None               # (helper name, exception) of the first helper that raised

    def table(self):
        return {
            "py-map-forward": self.map_forward,
            "py-vertex-first": lambda k: int(np.flatnonzero(self.p.index == int(k))[0]),
            "py-vertex-multiplicity": lambda k: int(self.p.weights[int(k)]),
            "py-vertex-wrench": lambda k: [float(v) for v in self.p.W_d[int(k)]],
            "py-describe-forward": self.describe_forward,
            "py-enumerate-applicable": self.enumerate_applicable,
            "py-describe-applicable": self.describe_applicable,
            "py-single-search": lambda kind, thr: self.p.single_search(str(kind), float(thr)),
            "py-compensation": self.compensation,
            "py-range-compensation": self.range_compensation,
            "py-best-single-stability": self.p.best_single_stability,
            "py-describe-interval-start": self.describe_interval_start,
            "py-describe-interval-end": self.describe_interval_end,
            "py-describe-no-optimum": self.describe_no_optimum,
            "py-map-backward": self.map_backward,
            "py-describe-backward": self.describe_backward,
            "py-describe-optimum": self.describe_optimum,
        }

    def wrapped(self, name, fn):
        def helper(*args):
            t0 = time.perf_counter()
            try:
                return fn(*args)
            except BaseException as exc:  # recorded here: CLIPS swallows it and only sets its error state
                if self.error is None:
                    self.error = (name, exc)
                raise
            finally:
                self.time += time.perf_counter() - t0
        helper.__name__ = name.replace("-", "_")
        return helper

    # ---------------------------------------------------------------------------------------------
    def map_forward(self):
        return self.p.map_forward()

    def describe_forward(self):
        p, g = self.p, self.p.grasp
        return (f"Mapping forward: {len(p.W)} force-area vertices ({len(p.W_d)} distinct) become manipulation forces "
                f"f_p^k = G* (-w_ext^k) in contact space (m = {g.m}, rank G = {g.rank}, ndim = {g.ndim}, "
                f"{g.null_kind} null basis).")

    def enumerate_applicable(self):
        C = self.p.enumerate_applicable()
        return [C, self.p.enum_info["outer"], self.p.enum_info["outer_nonempty"]]

    def describe_applicable(self):
        p = self.p
        b = p.enum_info["bounds"]
        names = ["alpha", "beta", "gamma"] if p.grasp.ndim == 3 else [f"lambda_{j + 1}" for j in range(p.grasp.ndim)]
        rng = ", ".join(f"{n} in [{lo:.4g}, {hi:.4g}]" for n, (lo, hi) in zip(names, b))
        return (f"Rule 1 (applicable grasp forces): {rng} (LP bounds); {p.enum_info['grid']} points per axis, "
                f"{p.enum_info['outer_nonempty']} of {p.enum_info['outer']} outer points have a non-empty innermost "
                f"interval; {len(p.Lam)} applicable grasp forces f_h = N lambda lie inside every truncated cone.")

    def compensation(self, sid, k):
        s = self.p.searches[int(sid)]
        k = int(k)
        return [clips.Symbol("found" if s.found[k] else "none"), float(s.value_k[k]) if s.found[k] else 0.0]

    def range_compensation(self, sid):
        p = self.p
        ok = p.range_compensation(int(sid))
        s = p.searches[int(sid)]
        w = s.worst
        return [clips.Symbol("success" if ok else "failure"), float(s.psi), float(s.omega), int(w["vertex"]),
                str(w["contact"]), clips.Symbol(w["constraint"]), self.search_message(s)]

    def search_message(self, s):
        w = s.worst
        what = ("most stable grasp force w.r.t. MA with minimum security omega0 = " if s.kind == "stability"
                else "most secure grasp force w.r.t. MA with minimum stability psi0 = ") + f"{s.threshold:.6g}"
        where = (f"vertex {w['vertex']} (wrench {describe_wrench(w['wrench'])}, {len(w['vertices'])} "
                 f"force-area entries), contact {w['contact']}, {w['constraint_text']}")
        if "reason" in w:
            need = "Psi > 0 with Omega > omega0" if s.kind == "stability" else f"Psi > {s.threshold:.6g} with Omega > 0"
            miss = (f"still breaks it by {-w['margin']:.4g}" if w["margin"] < 0
                    else f"only touches it (margin {w['margin']:.4g})")
            return (f"Rule 2 failed in the {what}: no applicable grasp force gives {need} at {where}: the closest "
                    f"applicable candidate (largest signed margin) {miss}, force there {_vec(w['force'])}.")
        need = 0.0 if s.kind == "stability" else s.threshold
        head = (f"Rule 3: {what}: mean of {len(s.lam_k)} per-vertex answers lambda = {_vec(s.lam)}, "
                f"Omega = {s.omega:.4g}, min Psi over the area = {s.psi:.4g}")
        if s.success:
            return head + f" > {need:.6g}: holds at every vertex (weakest: {where}, margin {w['margin']:.4g})."
        return head + (f": fails (needs > {need:.6g}) at {where}, margin {w['margin']:.4g}, "
                       f"force there {_vec(w['force'])}.")

    def describe_interval_start(self, sid, ok):
        p = self.p
        s = p.searches[int(sid)]
        if int(ok):
            return (f"Stability interval I_psi = [0, {s.psi:.6g}]: psi_max = Psi of the most stable grasp force "
                    f"(section 5); that force is f_h,opt until a more secure one holds.")
        return (f"The most stable grasp force fails (Rule 3 above).  Reading of section 7: the interval search "
                f"still runs, over I_psi = [0, {p.best_single_stability():.6g}], psi_max = min over vertices of the "
                f"best single-vertex stability (no common grasp force can be more stable).")

    def describe_interval_end(self, lo, hi, best):
        p = self.p
        n = sum(1 for s in p.searches.values() if s.kind == "security")
        if int(best) > 0:
            s = p.searches[int(best)]
            src = ("the most stable grasp force" if s.kind == "stability"
                   else f"the most secure grasp force at psi0 = {s.threshold:.6g}")
        else:
            src = "no grasp force"
        return (f"Interval search: {n} bisection steps (Rule 5) narrowed I_psi to [{lo:.6g}, {hi:.6g}] "
                f"(width < eps0 = {p.settings['eps0']:g}); f_h,opt is {src}.")

    def describe_no_optimum(self):
        p = self.p
        first = p.searches[1]
        return ("Rule 5 failed: no most secure grasp force held every vertex for any psi0 of the interval, and "
                "the most stable one did not either. " + self.search_message(first))

    def map_backward(self, sid):
        lam = self.p.map_backward(int(sid))[0]
        return [float(v) for v in lam]

    def describe_backward(self, sid):
        p = self.p
        lam, f_h, F, tau = p.map_backward(int(sid))
        parts = ", ".join(f"{c.name} {np.linalg.norm(f_h[sl]):.4g}" for c, sl in zip(p.grasp.contacts, p.grasp.slices))
        return f"Mapping backward: lambda_opt = N* f_h,opt = {_vec(lam)}; |f_h,i| per contact: {parts}."

    def describe_optimum(self, sid):
        s = self.p.searches[int(sid)]
        return (f"Success: one grasp force compensates all {len(self.p.W)} manipulation forces with stability "
                f"Psi = {s.psi:.4g} (weakest: vertex {s.worst['vertex']}, contact {s.worst['contact']}, "
                f"{CONSTRAINT_NAMES[s.worst['constraint']]}) and security Omega = {s.omega:.4g}.")


class RuleEngine:
    """One CLIPS environment for one plan.

    Parameters
    ----------
    problem : PlanningProblem
    extra_rules : sequence of paths, loaded after the built-in knowledge base
    trace : bool, record rule firings and fact changes (``trace_text`` after ``run``)
    """

    def __init__(self, problem, extra_rules=(), trace=False):
        self.problem = problem
        self.helpers = PlannerHelpers(problem)
        self.env = clips.Environment()
        self.errors = CaptureRouter("kdh-errors", ERROR_NAMES, priority=45)
        self.env.add_router(self.errors)
        self.tracer = None
        for name, fn in self.helpers.table().items():
            self.env.define_function(self.helpers.wrapped(name, fn), name)
        for path in list(builtin_rule_files()) + [Path(p) for p in extra_rules]:
            self.load(path)
        if trace:
            self.tracer = CaptureRouter("kdh-trace", TRACE_NAMES, priority=40)
            self.env.add_router(self.tracer)
            main = self.env.current_module
            for module in self.env.modules():   # rules() and templates() list the current module only
                self.env.current_module = module
                for rule in self.env.rules():
                    rule.watch_firings = True
                for tpl in self.env.templates():
                    if not tpl.implied:
                        tpl.watch = True
            self.env.current_module = main

    def load(self, path):
        path = Path(path)
        if not path.is_file():
            raise RuleEngineError(f"rule file {path} does not exist")
        try:
            self.env.load(str(path))
        except clips.CLIPSError as exc:
            detail = " ".join(f"{exc} {self.errors.text}".split())   # CLIPS' own message, on one line
            raise RuleEngineError(f"rule file {path} does not load: {detail}") from None

    def assert_settings(self, settings):
        tpl = self.env.find_template("setting")
        for key, value in settings.items():
            if isinstance(value, bool):
                value = clips.Symbol("TRUE" if value else "FALSE")
            elif isinstance(value, str):
                value = clips.Symbol(value)
            tpl.assert_fact(name=clips.Symbol(key.replace("_", "-")), value=value)

    def run(self):
        """Assert the goal, run, check errors; returns (rules fired, engine-only seconds, total seconds)."""
        self.assert_settings(self.problem.settings)
        self.env.find_template("goal").assert_fact(name=clips.Symbol("optimal-internal-force"))
        t0 = time.perf_counter()
        fired = self.env.run()
        total = time.perf_counter() - t0
        self.check()
        return fired, total - self.helpers.time, total

    def check(self):
        if self.helpers.error is not None:
            name, exc = self.helpers.error
            if isinstance(exc, KdhError):
                raise exc
            where = " ".join(line for line in self.errors.text.splitlines() if "defrule" in line).strip()
            raise RuleEngineError(f"the rule engine's helper {name} raised {type(exc).__name__}: {exc}"
                                  + (f" ({where})" if where else "")) from exc
        state = self.env.error_state
        if state is not None:
            raise RuleEngineError(f"the rule engine reported an error: {state} {self.errors.text.strip()}")

    # ---------------------------------------------------------------------------------------------
    def facts(self, template):
        return [f for f in self.env.facts() if f.template.name == template]

    def notes(self):
        return [(str(f["rule"]), str(f["message"])) for f in self.facts("note")]

    @property
    def trace_text(self):
        return self.tracer.text if self.tracer else ""
