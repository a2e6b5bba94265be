"""What a run returns: the recorded values (:class:`CoSimulationResult`), the run's
statistics (:class:`RunStats`), and the progress lines printed during long runs.

Times are in seconds [s] of the FMUs' independent variable (communication points) or of
wall-clock time (``wall_time``, ``fmu_time``, ``master_time``); recorded values are in the
units that the FMUs declare.
"""
from __future__ import annotations

import sys
import time as _time
from dataclasses import dataclass, field

import numpy as np

__all__ = ["RunStats", "CoSimulationResult"]


@dataclass
class RunStats:
    """Statistics of one run.

    Attributes
    ----------
    algorithm, extrapolation : str
    adaptive : bool
    steps : int
        Accepted macro steps.
    rejected : int
        Macro steps rolled back (residual above tolerance, or discarded).
    discarded : int
        Of those, the ones rolled back because an FMU returned fmi2Discard.
    forced : int
        Steps accepted at ``min_step`` with a residual above the tolerance.
    initial_passes : int
        Gauss-Seidel propagation passes made at ``t0``.
    wall_time : float
        Wall-clock time of the run [s] (initialization included).
    fmu_time : float
        Wall-clock time spent inside FMI calls (doStep, get/set, state functions,
        initialization) [s].
    master_time : float
        ``wall_time - fmu_time``: the master's own cost (bookkeeping, extrapolation,
        recording, and the ctypes marshalling that fmpy does around each call) [s].
    master_time_per_step : float
        ``master_time / max(steps, 1)`` [s].
    step_sizes : numpy.ndarray
        Accepted communication step sizes [s].
    stopped_at : float or None
        Last accepted communication point [s].
    """

    algorithm: str = "gauss-seidel"
    extrapolation: str = "none"
    adaptive: bool = False
    steps: int = 0
    rejected: int = 0
    discarded: int = 0
    forced: int = 0
    initial_passes: int = 0
    wall_time: float = 0.0
    fmu_time: float = 0.0
    master_time: float = 0.0
    master_time_per_step: float = 0.0
    step_sizes: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    stopped_at: float | None = None


@dataclass
class CoSimulationResult:
    """Recorded values at every communication point (``t0`` included) and statistics.

    Attributes
    ----------
    data : numpy.ndarray
        Structured array: field ``"time"`` [s] and one field per recorded name, exactly as
        given (e.g. ``"plant.y"``); float64 for Real, int64 for Integer/Enumeration, bool
        for Boolean.
    stats : RunStats
    """

    data: np.ndarray
    stats: RunStats

    @property
    def time(self) -> np.ndarray:
        """Communication points [s]."""
        return self.data["time"]

    @property
    def names(self) -> tuple[str, ...]:
        """Recorded names (without ``"time"``)."""
        return self.data.dtype.names[1:]

    def __getitem__(self, name):
        return self.data[name]

    def __len__(self):
        return len(self.data)


class Progress:
    """Progress lines on stderr: each further 10 %, at most one per 2 s, at least one per 30 s.

    ``t0``, ``t1``: the simulated span [s]; ``wall_start``: ``time.perf_counter()`` at the
    start of the run [s].
    """

    def __init__(self, t0, t1, wall_start):
        self.t0, self.span = t0, t1 - t0
        self.wall_start = wall_start
        self.last_print = wall_start
        self.last_decile = 0

    def update(self, t):
        now = _time.perf_counter()
        since = now - self.last_print
        if since < 2.0:
            return
        fraction = (t - self.t0) / self.span
        decile = int(fraction * 10 + 1e-9)
        if decile > self.last_decile or since >= 30.0:
            elapsed = now - self.wall_start
            remaining = elapsed * (1 - fraction) / fraction if fraction > 0 else float("nan")
            print(f"[cosim] {100 * fraction:5.1f} % (t = {t:.6g} s), wall {elapsed:.1f} s, "
                  f"about {remaining:.1f} s left", file=sys.stderr, flush=True)
            self.last_print = now
            self.last_decile = decile

    def finish(self, t, stats):
        print(f"[cosim] done: t = {t:.6g} s, {stats.steps} steps ({stats.rejected} rejected), wall "
              f"{stats.wall_time:.2f} s, master overhead {1e6 * stats.master_time_per_step:.1f} us/step",
              file=sys.stderr, flush=True)
