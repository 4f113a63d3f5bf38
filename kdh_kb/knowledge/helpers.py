"""The helpers the rules call (``py-...``): numbers through a PlanningProblem, texts for the notes.

A helper returns numbers, symbols and strings; the rules decide what to do with them.
"""
from __future__ import annotations

import time

import clips
import numpy as np

from kdh_kb.optimization.constraints import unbalanced_wrenches
from kdh_kb.planning.grasp_planning import CONSTRAINT_NAMES, describe_wrench
from kdh_kb.planning.joint_torques import describe_torque_check, joint_torque_check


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
            "py-range-force": self.range_force,
            "py-describe-range": self.describe_range,
            "py-psi-of-grasp-force": lambda sid: self.p.psi_of_grasp_force(int(sid)),
            "py-best-single-stability": self.p.best_single_stability,
            "py-describe-interval-start": self.describe_interval_start,
            "py-describe-interval-end": self.describe_interval_end,
            "py-describe-no-optimum": self.describe_no_optimum,
            "py-map-backward": self.map_backward,
            "py-describe-backward": self.describe_backward,
            "py-describe-optimum": self.describe_optimum,
            "py-equilibrium": self.equilibrium,
            "py-torque-check": self.torque_check,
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
        inside = int((p.index < 0).sum())
        kept = f"{len(p.W_d)} distinct" + (
            f" extreme points of the mapped area; {inside} inside it cannot bind" if inside else "")
        return (f"Mapping forward: {len(p.W)} force-area vertices ({kept}) become manipulation forces "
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
        if p.enum_info["method"] == "exact":
            return (f"Rule 1 (applicable grasp forces): {rng} (LP bounds); not enumerated (planner.rule1: exact): "
                    f"the applicable set is convex, and every per-vertex search is a convex program over it.")
        return (f"Rule 1 (applicable grasp forces): {rng} (LP bounds); {p.enum_info['grid']} points per axis, "
                f"{p.enum_info['outer_nonempty']} of {p.enum_info['outer']} outer points have a non-empty innermost "
                f"interval; {len(p.Lam)} applicable grasp forces f_h = N lambda lie inside every truncated cone.")

    def compensation(self, sid, k):
        s = self.p.searches[int(sid)]
        k = int(k)
        return [clips.Symbol("found" if s.found[k] else "none"), float(s.value_k[k]) if s.found[k] else 0.0]

    def range_force(self, sid, how):
        """(formed TRUE/FALSE, psi, omega, worst vertex, contact, constraint) of Rule 3's range force."""
        p = self.p
        formed = p.range_force(int(sid), str(how))
        s = p.searches[int(sid)]
        w = s.worst
        return [clips.Symbol("TRUE" if formed else "FALSE"), float(s.psi), float(s.omega), int(w["vertex"]),
                str(w["contact"]), clips.Symbol(w["constraint"])]

    def describe_range(self, sid, status, needed):
        """Records the rules' verdict on the search and returns its sentence."""
        s = self.p.searches[int(sid)]
        s.success, s.needed = str(status) == "success", float(needed)
        return self.search_message(s)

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
        of = "mean" if self.p.settings["range_force"] == "mean" else "hull centroid"
        rule = "Rule 4" if s.kind == "stability" else "Rule 5"
        head = (f"{rule} search, Rule 3 range force: {what}: {of} of {len(s.lam_k)} per-vertex answers "
                f"lambda = {_vec(s.lam)}, Omega = {s.omega:.4g}, min Psi over the area = {s.psi:.4g}")
        if s.success:
            return head + f" > {s.needed:.6g}: holds at every vertex (weakest: {where}, margin {w['margin']:.4g})."
        return head + (f": fails (needs > {s.needed:.6g}) at {where}, margin {w['margin']:.4g}, "
                       f"force there {_vec(w['force'])}.")

    def describe_interval_start(self, sid, hi, how):
        texts = {
            "most-stable-over-area": "psi_max = Psi of the most stable grasp force, min over the area (section 5)",
            "grasp-force-alone": "psi_max = Psi(f_h,best) of the most stable grasp force by itself (section 5, "
                                 "read literally)",
            "best-single-stability": "the most stable grasp force fails (Rule 3 above); reading of section 7: "
                                     "the interval search still runs, psi_max = min over vertices of the best "
                                     "single-vertex stability (no common grasp force can be more stable)",
            "grasp-force-alone-failed": "the most stable grasp force fails (Rule 3 above); reading of section 7: "
                                        "the interval search still runs, psi_max = Psi(f_h,best) of that force "
                                        "by itself",
        }
        tail = "; that force is f_h,opt until a more secure one holds." if str(how) in (
            "most-stable-over-area", "grasp-force-alone") else "."
        return f"Stability interval I_psi = [0, {float(hi):.6g}]: {texts[str(how)]}{tail}"

    def describe_interval_end(self, lo, hi, best, why):
        p = self.p
        n = sum(1 for s in p.searches.values() if s.kind == "security")
        if int(best) > 0:
            s = p.searches[int(best)]
            src = ("the most stable grasp force" if s.kind == "stability"
                   else f"the most secure grasp force at psi0 = {s.threshold:.6g}")
        else:
            src = "no grasp force"
        stop = {"accuracy": f"width < eps0 = {p.settings['eps0']:g}",
                "float-resolution": f"stopped at float resolution: the interval cannot be halved further, "
                                    f"eps0 = {p.settings['eps0']:g} is below the float spacing there",
                "step-cap": f"stopped at the cap of {p.settings['max_bisection_steps']} steps "
                            f"(planner.max_bisection_steps) before the width fell below eps0 = {p.settings['eps0']:g}"}
        return (f"Interval search: {n} bisection steps (Rule 5) narrowed I_psi to [{lo:.6g}, {hi:.6g}] "
                f"({stop[str(why)]}); f_h,opt is {src}.")

    def describe_no_optimum(self, most_stable):
        first = self.p.searches[int(most_stable)]
        return ("Rule 5 failed: no most secure grasp force held every vertex for any psi0 of the interval, and "
                "the most stable one did not either. " + self.search_message(first))

    def equilibrium(self):
        """(balanced | unbalanced, first unbalanced vertex or -1, message): G f + w_ext = 0 reachable?"""
        p = self.p
        bad, why = unbalanced_wrenches(p.grasp, p.W)
        if why is None:
            return [clips.Symbol("balanced"), -1, ""]
        k = int(bad[0])
        p.details["equilibrium"] = {"vertex": k, "wrench": p.W[k].copy()}
        return [clips.Symbol("unbalanced"), k, why]

    def torque_check(self, sid):
        """(within | exceeded | unlimited, message): tau = D f of the search's force at every vertex."""
        p = self.p
        tau = p.map_backward(int(sid))[3]
        check = joint_torque_check(p.grasp, tau)
        if check["status"] == "exceeded":
            p.details["joint-torque-limits"] = {k: check[k] for k in (
                "vertex", "contact", "finger", "joint", "tau", "limit", "bound", "excess", "count")}
            p.details["joint-torque-limits"]["wrench"] = p.W[check["vertex"]].copy()
        return [clips.Symbol(check["status"]), describe_torque_check(check, len(p.W))]

    def map_backward(self, sid):
        lam = self.p.map_backward(int(sid))[0]
        return [float(v) for v in lam]

    def describe_backward(self, sid):
        p = self.p
        lam, f_h, _, _ = p.map_backward(int(sid))
        parts = ", ".join(f"{c.name} {np.linalg.norm(f_h[sl]):.4g}" for c, sl in zip(p.grasp.contacts, p.grasp.slices))
        return f"Mapping backward: lambda_opt = N* f_h,opt = {_vec(lam)}; |f_h,i| per contact: {parts}."

    def describe_optimum(self, sid):
        s = self.p.searches[int(sid)]
        return (f"Success: one grasp force compensates all {len(self.p.W)} manipulation forces with stability "
                f"Psi = {s.psi:.4g} (weakest: vertex {s.worst['vertex']}, contact {s.worst['contact']}, "
                f"{CONSTRAINT_NAMES[s.worst['constraint']]}) and security Omega = {s.omega:.4g}.")
