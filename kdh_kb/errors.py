"""The exception tree of kdh_kb: every failure a user can cause or meet says what, where and why."""
from __future__ import annotations


class KdhError(Exception):
    """Base of every error kdh_kb raises on purpose."""


class MissingExtraError(KdhError):
    """An optional dependency is not installed: names the extra that brings it (``pip install "kdh_kb[plot]"``)."""


class TaskError(KdhError):
    """A task (or sweep) file that cannot be used: names the file, the key path and the line."""

    def __init__(self, message, path=None, key_path=None, line=None):
        self.path, self.key_path, self.line, self.reason = path, key_path, line, message
        prefix = (str(path) + (f":{line}" if line else "") + ": ") if path else ""
        if key_path:
            prefix += f"at '{key_path}': "
        super().__init__(prefix + message)


class UnreachableError(KdhError):
    """A contact that a finger cannot reach: names the finger and the distance left."""

    def __init__(self, finger, distance, target=None, unit=None):
        self.finger, self.distance, self.target = finger, float(distance), target
        super().__init__(self.describe(unit))

    def describe(self, unit=None):
        """The message with the distance in ``unit`` (the task's length unit), else in "length units"."""
        u = f" {unit}" if unit else " length units"
        msg = (f"finger {self.finger} cannot reach its contact: the fingertip centre stays {self.distance:.3g}{u} "
               f"away from the target")
        if self.target is not None:
            msg += " (" + ", ".join(f"{x:.4g}" for x in self.target) + " in the hand frame)"
        return msg


class GraspError(KdhError):
    """A grasp that is geometrically or statically unusable (rank, collinearity, ...)."""


class InfeasibleError(KdhError):
    """No contact forces satisfy the constraints: carries a verdict in words."""


class SolverError(KdhError):
    """A back-end solver stopped without an answer (its status is translated into words)."""


class UnboundedError(KdhError):
    """The margin grows without bound: nothing limits the squeezing forces."""


class RuleEngineError(KdhError):
    """The CLIPS engine reported an error, or a Python helper called from a rule raised."""


class BudgetError(KdhError):
    """A search would exceed its candidate budget."""


class DescriptionError(KdhError):
    """A robot description (URDF, MJCF) or mesh file that cannot be used: names the file and the line."""

    def __init__(self, message, path=None, line=None, finger=None, key=None):
        self.path, self.line, self.reason = path, line, message
        self.finger, self.key = finger, key    # the task's finger and its key (tip, base) the error is about
        super().__init__((f"{path}" + (f":{line}" if line else "") + ": " if path else "") + message)
