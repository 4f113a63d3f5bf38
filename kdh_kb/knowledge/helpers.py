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
        """The helpers by the name the rules call them.

        Returns
        -------
        dict of str to callable
            ``py-...`` name -> bound method or small lambda over the PlanningProblem.
        """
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
        """``fn`` as the engine calls it: its time added to ``self.time``, its first exception kept.

        CLIPS swallows an exception raised in a Python function and only sets its error state, so the
        first one is recorded in ``self.error`` as ``(name, exception)`` for the engine to raise after
        the run; the exception is still re-raised into CLIPS.

        Parameters
        ----------
        name : str
            The ``py-...`` name the rules call it by.
        fn : callable
            The helper.

        Returns
        -------
        callable
            The wrapper, named ``name`` with ``-`` written as ``_``.
        """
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
        """Map the force area into contact space (f_p^k = G* (-w_ext^k)).

        Returns
        -------
        int
            V, the number of distinct extreme points of the mapped area.
        """
        return self.p.map_forward()

    def describe_forward(self):
        """The note on the forward mapping: vertices kept, m, rank G, ndim and the null basis.

        Returns
        -------
        str
        """
        p, g = self.p, self.p.grasp
        inside = int((p.index < 0).sum())
        kept = f"{len(p.W_d)} distinct" + (
            f" extreme points of the mapped area; {inside} inside it cannot bind" if inside else "")
        return (f"Mapping forward: {len(p.W)} force-area vertices ({kept}) become manipulation forces "
                f"f_p^k = G* (-w_ext^k) in contact space (m = {g.m}, rank G = {g.rank}, ndim = {g.ndim}, "
                f"{g.null_kind} null basis).")

    def enumerate_applicable(self):
        """Rule 1: enumerate the applicable grasp forces.

        Returns
        -------
        list of int
            [C candidates (1 for ``rule1: exact``), outer grid points, outer points with a non-empty
            innermost interval].
        """
        C = self.p.enumerate_applicable()
        return [C, self.p.enum_info["outer"], self.p.enum_info["outer_nonempty"]]

    def describe_applicable(self):
        """The note on Rule 1: the LP bounds of lambda and what the grid (or the exact reading) kept.

        Returns
        -------
        str
        """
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
        """Rule 2's answer of one search at one distinct vertex.

        Parameters
        ----------
        sid : int
            Search id.
        k : int
            Distinct vertex index.

        Returns
        -------
        list
            [``found`` or ``none`` (symbol), the best value there (Psi for a stability search, Omega for
            a security search) or 0.0 when none was found].
        """
        s = self.p.searches[int(sid)]
        k = int(k)
        return [clips.Symbol("found" if s.found[k] else "none"), float(s.value_k[k]) if s.found[k] else 0.0]

    def range_force(self, sid, how):
        """Rule 3: form the search's range force from its per-vertex answers and test it at every vertex.

        Parameters
        ----------
        sid : int
            Search id.
        how : str
            ``mean`` or ``hull-centroid`` (see ``PlanningProblem.range_force``).

        Returns
        -------
        list
            [formed ``TRUE``/``FALSE`` (symbol), min Psi over the area, Omega, worst vertex (first
            position in the force area), worst contact's name, its constraint (symbol)].
        """
        p = self.p
        formed = p.range_force(int(sid), str(how))
        s = p.searches[int(sid)]
        w = s.worst
        return [clips.Symbol("TRUE" if formed else "FALSE"), float(s.psi), float(s.omega), int(w["vertex"]),
                str(w["contact"]), clips.Symbol(w["constraint"])]

    def describe_range(self, sid, status, needed):
        """Record the rules' verdict on a search (success, needed value) and return its sentence.

        Parameters
        ----------
        sid : int
            Search id.
        status : str
            ``success`` or ``failure``, as the RANGE rules decided.
        needed : float
            The value min Psi had to exceed.

        Returns
        -------
        str
        """
        s = self.p.searches[int(sid)]
        s.success, s.needed = str(status) == "success", float(needed)
        return self.search_message(s)

    def search_message(self, s):
        """The sentence on one search: its range force and how it holds, or where Rule 2 found none.

        Parameters
        ----------
        s : Search
            A search of the problem after Rule 3 (its ``worst`` filled).

        Returns
        -------
        str
        """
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
        """The note that opens the stability interval [0, psi_max], saying which reading gave psi_max.

        Parameters
        ----------
        sid : int
            The search the rule starts from (the sentence does not read it).
        hi : float
            psi_max.
        how : str
            ``most-stable-over-area``, ``grasp-force-alone``, ``best-single-stability`` or
            ``grasp-force-alone-failed``.

        Returns
        -------
        str
        """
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
        """The note that closes the interval search: steps, the final interval, why it stopped, f_h,opt.

        Parameters
        ----------
        lo, hi : float
            The final interval I_psi.
        best : int
            The search that gives f_h,opt (0: none).
        why : str
            ``accuracy``, ``float-resolution`` or ``step-cap``.

        Returns
        -------
        str
        """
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
        """The failure verdict's sentence when no search held every vertex.

        Parameters
        ----------
        most_stable : int
            Id of the most stable search (its sentence is appended).

        Returns
        -------
        str
        """
        first = self.p.searches[int(most_stable)]
        return ("Rule 5 failed: no most secure grasp force held every vertex for any psi0 of the interval, and "
                "the most stable one did not either. " + self.search_message(first))

    def equilibrium(self):
        """Whether G f + w_ext = 0 has a solution f at every vertex of the force area.

        The first unbalanced vertex and its wrench are kept in the problem's ``details``.

        Returns
        -------
        list
            [``balanced`` or ``unbalanced`` (symbol), first unbalanced vertex or -1, message or ``""``].
        """
        p = self.p
        bad, why = unbalanced_wrenches(p.grasp, p.W)
        if why is None:
            return [clips.Symbol("balanced"), -1, ""]
        k = int(bad[0])
        p.details["equilibrium"] = {"vertex": k, "wrench": p.W[k].copy()}
        return [clips.Symbol("unbalanced"), k, why]

    def torque_check(self, sid):
        """Joint torques tau = D f of the search's forces at every vertex against the joint limits.

        When a limit is exceeded the worst case is kept in the problem's ``details``.

        Parameters
        ----------
        sid : int
            Search id.

        Returns
        -------
        list
            [``within``, ``exceeded`` or ``unlimited`` (symbol), the sentence on the check].
        """
        p = self.p
        tau = p.map_backward(int(sid))[3]
        check = joint_torque_check(p.grasp, tau)
        if check["status"] == "exceeded":
            p.details["joint-torque-limits"] = {k: check[k] for k in (
                "vertex", "contact", "finger", "joint", "tau", "limit", "bound", "excess", "count")}
            p.details["joint-torque-limits"]["wrench"] = p.W[check["vertex"]].copy()
        return [clips.Symbol(check["status"]), describe_torque_check(check, len(p.W))]

    def map_backward(self, sid):
        """lambda_opt = N* f_h,opt of one search, for the ``internal-force`` fact.

        Parameters
        ----------
        sid : int
            Search id.

        Returns
        -------
        list of float
            The ndim components of lambda_opt.
        """
        lam = self.p.map_backward(int(sid))[0]
        return [float(v) for v in lam]

    def describe_backward(self, sid):
        """The note on the backward mapping: lambda_opt and the magnitude of f_h,opt at each contact.

        Parameters
        ----------
        sid : int
            Search id.

        Returns
        -------
        str
        """
        p = self.p
        lam, f_h, _, _ = p.map_backward(int(sid))
        parts = ", ".join(f"{c.name} {np.linalg.norm(f_h[sl]):.4g}" for c, sl in zip(p.grasp.contacts, p.grasp.slices))
        return f"Mapping backward: lambda_opt = N* f_h,opt = {_vec(lam)}; |f_h,i| per contact: {parts}."

    def describe_optimum(self, sid):
        """The success verdict's sentence: Psi (with its weakest vertex, contact, constraint) and Omega.

        Parameters
        ----------
        sid : int
            The search that gives f_h,opt.

        Returns
        -------
        str
        """
        s = self.p.searches[int(sid)]
        return (f"Success: one grasp force compensates all {len(self.p.W)} manipulation forces with stability "
                f"Psi = {s.psi:.4g} (weakest: vertex {s.worst['vertex']}, contact {s.worst['contact']}, "
                f"{CONSTRAINT_NAMES[s.worst['constraint']]}) and security Omega = {s.omega:.4g}.")
