"""How many steps fmpy 0.3.32's ``simulate_ssp`` takes, and at which time its rows are.

fmpy 0.3.32's ``simulate_ssp(..., stop_time, step_size)`` loops
``while time < stop_time: <step every component>; <record a row [time, ...]>; time += step``:

1. the number of steps follows from a float comparison of an accumulated sum; a stop
   time half a step short of ``n_steps`` steps (:func:`stop_time_for`) gives exactly
   ``n_steps`` steps whatever the round-off of the sum;
2. each row carries the communication point at the *start* of its step and the values at
   its *end*; :func:`step_end_times` gives the times the values belong to (the row's time
   plus one step), as libcosim's rows and the project's master's are stamped.

Version gate: on fmpy :data:`~galloping_cosim.fmpy_workarounds.WRITTEN_FOR` the layout is
taken as measured; on another version a
:class:`~galloping_cosim.fmpy_workarounds.FmpyWorkaroundWarning` says that it is checked
instead. On every version :func:`step_end_times` checks that the result has ``n_steps``
rows stamped ``0, step, 2 step, ...`` (to a thousandth of a step, far above the round-off
of the sum and far below a step) and refuses any other layout with a clear message
rather than shifting it by one step silently. Delete this module when ``simulate_ssp``
takes a number of steps and stamps its rows at the end of their step.
"""
from __future__ import annotations

import numpy as np

from . import WRITTEN_FOR, gate
from .. import fmpy_workarounds as _versions  # its fmpy_version(), looked up when used

#: Largest difference between a row's time and its step's start, as a fraction of the step.
TIME_TOLERANCE = 1e-3


def stop_time_for(n_steps: int, step: float) -> float:
    """The ``stop_time`` [s] that makes fmpy 0.3.32's ``simulate_ssp`` take exactly
    ``n_steps`` steps of ``step`` [s] from a start time of 0: ``(n_steps - 0.5) step``."""
    if int(n_steps) < 1:
        raise ValueError(f"n_steps = {n_steps!r}: must be >= 1")
    if not float(step) > 0.0:
        raise ValueError(f"step = {step!r} s: must be > 0")
    return (int(n_steps) - 0.5) * float(step)


def step_end_times(result: np.ndarray, n_steps: int, step: float) -> np.ndarray:
    """The time [s] each row of a ``simulate_ssp`` result (run from 0 with
    :func:`stop_time_for`) belongs to: the row's own time plus ``step`` [s].

    Raises RuntimeError when the rows are not ``n_steps`` rows stamped at the start of
    their step (the layout of fmpy 0.3.32, the version this was written for)."""
    gate("ssp_steps", "the number of rows and their time stamps are checked against fmpy "
         f"{WRITTEN_FOR}'s layout instead of assumed", stacklevel=3)
    time = np.asarray(result["time"], dtype=float)
    starts = np.arange(int(n_steps)) * float(step)
    if len(time) != len(starts) or (
            len(time) and np.max(np.abs(time - starts)) > TIME_TOLERANCE * float(step)):
        first = ", ".join(f"{t:.9g}" for t in time[:3])
        raise RuntimeError(
            f"fmpy {_versions.fmpy_version()}'s simulate_ssp returned {len(time)} rows at "
            f"t = {first}, ... for {n_steps} steps of {step!r} s; "
            "galloping_cosim.fmpy_workarounds.ssp_steps "
            f"expects fmpy {WRITTEN_FOR}'s layout ({n_steps} rows at t = 0, {step!r}, ...: "
            "the start of each step) and does not re-stamp another one")
    return time + float(step)


__all__ = ["TIME_TOLERANCE", "step_end_times", "stop_time_for"]
