"""The CLIPS bridge: a fresh ``clips.Environment`` per plan, the knowledge base ``rules/*.clp``, the helpers.

The rules hold the control knowledge (phases, Rules 1-5, the bisection, the readings, verdicts and
reasons); the helpers of :mod:`kdh_kb.knowledge.helpers` do the numbers.  The engine runs with dynamic
constraint checking on, so a value outside a slot's ``allowed-symbols`` (from a rule or from a helper) is
an error.  A Python function called from a rule that raises does not raise out of ``env.run()``, and
neither does a CLIPS evaluation error such as ``(/ 1 0)``: every helper records its exception, a Router
collects what the engine writes to its error names, and after the run the bridge raises (the helper's own
KdhError, or a RuleEngineError naming the helper, the message and the rule).  The run is bounded: rules
fire in chunks, and between chunks the firing count, the fact count and the time are held against a
:class:`RuleBudget`.  The trace comes from the engine itself (``Rule.watch_firings``,
``Template.watch``) through a Router, never from parsing stdout; what rules print goes to the same
Router, never to the command's own output.
"""
from __future__ import annotations

import time
from pathlib import Path

import clips

from kdh_kb.errors import KdhError, RuleEngineError
from kdh_kb.knowledge.budget import RuleBudget
from kdh_kb.knowledge.helpers import PlannerHelpers
from kdh_kb.resources import rules_dir

TRACE_NAMES = ("stdout", "wtrace", "wdisplay", "stdin")
ERROR_NAMES = ("stderr", "werror")        # CLIPS 6.4 names and the older ones
WARNING_NAMES = ("stdwrn", "wwarning")
CHUNK = 5000                              # rule firings between two budget checks


def builtin_rule_files():
    """The knowledge base, loaded in name order (00_main.clp first: it defines the templates).

    Returns
    -------
    list of Path
        The ``*.clp`` files of the bundled ``rules/`` folder, sorted by name.
    """
    return sorted(rules_dir().glob("*.clp"))


class CaptureRouter(clips.Router):
    """Collects what the engine writes to the given logical names (trace or errors)."""

    def __init__(self, name, names, priority=40):
        super().__init__(name, priority)
        self.names, self.parts = set(names), []

    def query(self, name):
        """Whether this router takes what the engine writes to one logical name.

        Parameters
        ----------
        name : str
            A CLIPS logical name such as ``stdout`` or ``werror``.

        Returns
        -------
        bool
            True for the names given at construction.
        """
        return name in self.names

    def write(self, name, message):
        """Keep one piece of output with the logical name it was written to.

        Parameters
        ----------
        name : str
            The logical name.
        message : str
            The text as the engine wrote it (not split into lines).
        """
        self.parts.append((name, message))

    def text_of(self, names):
        """Everything written so far to some of the logical names, in the order written.

        Parameters
        ----------
        names : collection of str
            The logical names to read back.

        Returns
        -------
        str
        """
        return "".join(m for n, m in self.parts if n in names)

    @property
    def text(self):
        """Everything written so far, to any of the router's names, in the order written."""
        return "".join(m for _, m in self.parts)


class EngineOutput:
    """One Router for everything the engine writes, read back as errors, warnings or trace."""

    def __init__(self):
        self.router = CaptureRouter("kdh-output", ERROR_NAMES + WARNING_NAMES + TRACE_NAMES, priority=45)

    @property
    def errors(self):
        """What the engine wrote to its error names (``stderr``, ``werror``), as one string."""
        return self.router.text_of(ERROR_NAMES)

    @property
    def warnings(self):
        """What the engine wrote to its warning names (``stdwrn``, ``wwarning``), as one string."""
        return self.router.text_of(WARNING_NAMES)

    @property
    def trace(self):
        """What the engine wrote to its trace and display names (watched firings, facts, printout)."""
        return self.router.text_of(TRACE_NAMES)


def one_line(text):
    """A message on one line: every run of white space (newlines too) becomes one space.

    Parameters
    ----------
    text : str

    Returns
    -------
    str
    """
    return " ".join(text.split())


class RuleEngine:
    """One CLIPS environment for one plan.

    Parameters
    ----------
    problem : PlanningProblem
    extra_rules : sequence of paths, loaded after the built-in knowledge base
    trace : bool, record rule firings and fact changes (``trace_text`` after ``run``)
    budget : RuleBudget, limits of the run
    """

    def __init__(self, problem, extra_rules=(), trace=False, budget=None):
        self.problem, self.budget = problem, budget or RuleBudget()
        self.helpers = PlannerHelpers(problem)
        self.env = clips.Environment()
        self.output = EngineOutput()             # errors, warnings, the trace and what rules print
        self.env.add_router(self.output.router)
        self.env.eval("(set-dynamic-constraint-checking TRUE)")
        for name, fn in self.helpers.table().items():
            self.env.define_function(self.helpers.wrapped(name, fn), name)
        for path in list(builtin_rule_files()) + [Path(p) for p in extra_rules]:
            self.load(path)
        self.traced = bool(trace)
        if trace:
            self.watch_all()

    def watch_all(self):
        """Watch the firings of every rule and the facts of every explicit template, in every module."""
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
        """Load one rule file into the environment.

        Parameters
        ----------
        path : str or Path
            A ``.clp`` file.

        Raises
        ------
        RuleEngineError
            When the file does not exist, or CLIPS refuses it or reports an error while loading it (the
            message carries CLIPS' own words on one line).
        """
        path = Path(path)
        if not path.is_file():
            raise RuleEngineError(f"rule file {path} does not exist")
        try:
            self.env.load(str(path))
        except clips.CLIPSError as exc:
            detail = one_line(f"{exc} {self.output.errors}")   # CLIPS' own message, on one line
            raise RuleEngineError(f"rule file {path} does not load: {detail}") from None
        if self.output.errors:
            raise RuleEngineError(f"rule file {path} does not load: {one_line(self.output.errors)}")

    def assert_settings(self, settings):
        """Assert one ``setting`` fact per planner setting.

        Parameters
        ----------
        settings : mapping of str to bool, str or number
            Keys become the ``name`` slot with ``_`` written as ``-``; a bool becomes the symbol
            ``TRUE``/``FALSE``, a string a symbol, a number stays a number.
        """
        tpl = self.env.find_template("setting")
        for key, value in settings.items():
            if isinstance(value, bool):
                value = clips.Symbol("TRUE" if value else "FALSE")
            elif isinstance(value, str):
                value = clips.Symbol(value)
            tpl.assert_fact(name=clips.Symbol(key.replace("_", "-")), value=value)

    def run(self):
        """Assert the settings and the goal, run within the budget, then raise what went wrong.

        Returns
        -------
        fired : int
            Rule firings.
        engine_s : float
            Seconds of the run spent outside the Python helpers.
        total_s : float
            Seconds of the whole run.
        """
        self.assert_settings(self.problem.settings)
        self.env.find_template("goal").assert_fact(name=clips.Symbol("optimal-internal-force"))
        t0 = time.perf_counter()
        fired = self.run_bounded(t0)
        total = time.perf_counter() - t0
        self.check()
        return fired, total - self.helpers.time, total

    def run_bounded(self, t0):
        """``env.run`` in chunks of CHUNK firings; between chunks the budget is checked.

        Parameters
        ----------
        t0 : float
            ``time.perf_counter()`` at the start of the run: the budget's seconds count from it.

        Returns
        -------
        int
            Rule firings, when the agenda is empty or a helper or the engine reported an error.

        Raises
        ------
        RuleEngineError
            When the firings, the facts or the seconds exceed the budget.
        """
        b, fired = self.budget, 0
        while True:
            n = self.env.run(CHUNK)
            fired += n
            if n < CHUNK or self.helpers.error is not None or self.output.errors:
                return fired
            n_facts = sum(1 for _ in self.env.facts())
            spent = time.perf_counter() - t0
            if fired >= b.firings or n_facts > b.facts or spent > b.seconds:
                self.check()
                raise RuleEngineError(
                    f"the knowledge base was stopped after {fired} rule firings, {n_facts} facts and "
                    f"{spent:.1f} s (budget: {b.firings} firings, {b.facts} facts, {b.seconds:g} s): a rule "
                    f"keeps firing; check the task's own rule files for a loop")

    def check(self):
        """Raise what went wrong in the run, if anything.

        Raises
        ------
        KdhError
            A helper's own KdhError, as it was raised.
        RuleEngineError
            Any other helper exception (naming the helper and the rule), an error the engine wrote, or
            the environment's ``error_state``.
        """
        if self.helpers.error is not None:
            name, exc = self.helpers.error
            if isinstance(exc, KdhError):
                raise exc
            where = " ".join(line for line in self.output.errors.splitlines() if "defrule" in line).strip()
            raise RuleEngineError(f"the rule engine's helper {name} raised {type(exc).__name__}: {exc}"
                                  + (f" ({where})" if where else "")) from exc
        if self.output.errors:
            halted = one_line(self.output.warnings)
            raise RuleEngineError(f"the rule engine reported an error: {one_line(self.output.errors)}"
                                  + (f" ({halted})" if halted else ""))
        state = self.env.error_state
        if state is not None:
            raise RuleEngineError(f"the rule engine reported an error: {state}")

    # ---------------------------------------------------------------------------------------------
    def facts(self, template):
        """The facts of one template, in the order asserted.

        Parameters
        ----------
        template : str
            The template's name, e.g. ``"search"`` or ``"verdict"``.

        Returns
        -------
        list of clips.Fact
        """
        return [f for f in self.env.facts() if f.template.name == template]

    def notes(self):
        """Every ``note`` fact, in the order asserted.

        Returns
        -------
        list of (str, int, str)
            (rule, search id or 0, message) of each note.
        """
        return [(str(f["rule"]), int(f["search"]), str(f["message"])) for f in self.facts("note")]

    @property
    def trace_text(self):
        """The recorded firings and fact changes (an empty string unless built with ``trace``)."""
        return self.output.trace if self.traced else ""
