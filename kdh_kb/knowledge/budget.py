"""The limits of one run of the knowledge base (importable without clips)."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class RuleBudget:
    """Limits of one run of the knowledge base: seconds, facts and rule firings.

    The built-in knowledge base needs a few hundred firings and facts per plan; the limits are there
    for a task's own rule files, which may loop.  ``seconds`` is checked between chunks of firings here
    and enforced from outside (a child process that is ended) when task rule files are loaded.
    """

    seconds: float = 60.0
    facts: int = 100_000
    firings: int = 1_000_000

    @classmethod
    def for_area(cls, vertices):
        """The default limits grown with the force area: the built-in knowledge base keeps a few facts and
        firings per vertex, so a large but legal area (10000 vertices) must not look like a looping rule.

        Parameters
        ----------
        vertices : int
            Number of force-area vertices (a negative number counts as 0).

        Returns
        -------
        RuleBudget
            60 s + 0.05 s, 100000 + 50 facts and 1000000 + 500 firings per vertex.
        """
        v = max(int(vertices), 0)
        return cls(seconds=60.0 + 0.05 * v, facts=100_000 + 50 * v, firings=1_000_000 + 500 * v)
