"""The events of a motion: what happened at which step, to which finger, with which quantity and limit.

An event is a dict (the ``events`` of the simulate document): ``kind`` (guarded_stop, joint_limit,
torque_limit, loss_of_reach, contact_drift, singular, friction_cone, no_forces, spin, slip, strain, ...),
``step``, ``t``, ``move``, ``finger``, ``quantity``, ``value``, ``limit``, ``message`` and ``stop`` (the
event ends the motion).
"""
from __future__ import annotations


class EventLog:
    """The events of one run, in the order they happened; a limit met stays met, so some are kept once.

    Attributes
    ----------
    events : list of dict
        The events so far.
    """

    def __init__(self):
        self.events = []
        self._seen = set()      # keys of events reported once per move

    def event(self, kind, step, t, move, message, finger=None, quantity=None, value=None, limit=None,
              once_key=None, stop=False):
        """Record an event of a move at one step.

        Parameters
        ----------
        kind : str
            guarded_stop, joint_limit, torque_limit, slip, ... (the module's list).
        step : int
            The step of the run (from 0).
        t : float
            The time of the run.
        move : Move
            The move it happened in (its name is recorded).
        message : str
            The event in words.
        finger : str, optional
            The finger it concerns.
        quantity : str, optional
            What was measured (a sensor's kind, ``residual``, ``slip``, ...).
        value, limit : float, optional
            The quantity's value and the limit it met.
        once_key : hashable, optional
            An event whose key was seen before is not recorded again.
        stop : bool
            Whether the event ends the motion.
        """
        if once_key is not None:
            if once_key in self._seen:
                return
            self._seen.add(once_key)
        self.events.append({"kind": kind, "step": step, "t": t, "move": move.name, "finger": finger,
                            "quantity": quantity, "value": value, "limit": limit, "message": message,
                            "stop": stop})
