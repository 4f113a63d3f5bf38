"""The planner section of a task (``planner``): the settings the section 5 planner takes, typed.

It lives with the planner so that :func:`kdh_kb.knowledge.planner.plan_grasp` can take it; the task reader
(``kdh_kb.io.sections``) builds it from the schema-validated mapping.
"""
from __future__ import annotations

from kdh_kb.optional import given_keys, optional_keys


@optional_keys(eps0=float, omega0=float, grid=int, budget=int, memory_mb=float, rule1=str, refine=int,
               interval_when_unstable=bool, max_bisection_steps=int, security_success=str, psi_max=str,
               range_force=str)
class PlannerSection:
    """The section 5 planner's settings (``planner``; docs/planner.md).  None: the planner's default."""

    def settings(self) -> dict:
        """The settings the file gives (the planner fills in the rest).

        Returns
        -------
        dict
            Setting name -> value, the given ones only.
        """
        return given_keys(self)
