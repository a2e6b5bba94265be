"""Errors of the co-simulation master, and the helpers that word them.

:class:`CouplingError` is a bad system or argument (raised before any FMU steps);
:class:`CoSimulationError` is an FMI call that failed during a run. :class:`StepFailed`
is internal: the run loop raises it at the failing FMI call and turns it into a
:class:`CoSimulationError` with the run's context (time, step, partial result).
"""
from __future__ import annotations

import difflib

__all__ = ["CouplingError", "CoSimulationError"]


class CouplingError(ValueError):
    """An invalid system: connection, instance or variable name, start value or option."""


class CoSimulationError(RuntimeError):
    """An FMI call failed during a run (status Discard, Error or Fatal).

    Attributes
    ----------
    instance : str or None
        Name of the instance whose call failed.
    function : str or None
        The FMI function (e.g. ``"fmi2DoStep"``).
    status : int or None
        FMI status returned (2 discard, 3 error, 4 fatal).
    time : float or None
        Communication point at which the failing step started [s].
    step : float or None
        Communication step size of the failing step [s].
    result : CoSimulationResult or None
        What was recorded until the last accepted communication point.
    messages : list of str
        The instance's last log messages (status and text).
    """

    def __init__(self, message, *, instance=None, function=None, status=None, time=None, step=None,
                 result=None, messages=()):
        super().__init__(message)
        self.instance = instance
        self.function = function
        self.status = status
        self.time = time
        self.step = step
        self.result = result
        self.messages = list(messages)


class StepFailed(Exception):
    """Internal: an FMI call of ``instance`` failed (``function``, FMI ``status``, the
    original ``error``); the run loop words it as a :class:`CoSimulationError`."""

    def __init__(self, instance, function, status, error):
        super().__init__(str(error))
        self.instance = instance
        self.function = function
        self.status = status
        self.error = error


def close_matches(name, candidates) -> str:
    """``" (did you mean 'x', 'y'?)"`` for the names of ``candidates`` close to ``name``, else ``""``."""
    matches = difflib.get_close_matches(name, list(candidates), n=3)
    return f" (did you mean {', '.join(repr(m) for m in matches)}?)" if matches else ""
