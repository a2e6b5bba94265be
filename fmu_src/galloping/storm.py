"""A storm's wind (docs/MODEL.md s.10.2): a mean speed that ramps up, holds and ramps down,
with turbulence about it, as the series the WindGust FMU interpolates. Used by
scenarios/storm.py (up and down through the whole run) and the grid's line section
(galloping_grid.section)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .parameters import ParameterError, Range, check_fields

_SPEED = Range(0.0, 40.0, meaning="mean wind speed of the storm [m/s]")
STORM_RANGES = {
    "U_low": _SPEED, "U_high": _SPEED,
    "rise": Range(0.0, 1e6, meaning="time of the ramp up from U_low to U_high [s]"),
    "fall": Range(0.0, 1e6, meaning="time of the ramp down at the storm's end [s]"),
    "turbulence_intensity": Range(0.0, 0.5, meaning="turbulence intensity sigma_u/U [-]"),
    "seed": Range(0, 2 ** 63 - 1, integer=True, meaning="seed of the turbulence [-]"),
    "series_step": Range(0.0, 1.0, exclusive_minimum=True,
                         meaning="sampling step of the wind series [s]"),
}


@dataclass(frozen=True)
class Storm:
    """A storm: the mean wind ramps from ``U_low`` to ``U_high`` [m/s] over ``rise`` [s],
    holds, and ramps back to ``U_low`` over the last ``fall`` [s] of the run; Kaimal
    turbulence of intensity ``turbulence_intensity`` about it:
    ``U(t) = max(0, U_m(t) (1 + u'(t)/U_ref))``, u' of ``galloping.wind.WindModel`` at
    ``U_ref = (U_low + U_high)/2`` (seed ``seed``), sampled every ``series_step`` [s]
    into the series the WindGust FMU interpolates (docs/MODEL.md s.10.2)."""

    U_low: float = 6.0
    U_high: float = 20.0
    rise: float = 600.0
    fall: float = 600.0
    turbulence_intensity: float = 0.1
    seed: int = 1
    series_step: float = 0.05

    def check(self, duration: float) -> "Storm":
        check_fields(self, STORM_RANGES)
        if self.rise + self.fall > duration:
            raise ParameterError("rise + fall", self.rise + self.fall,
                                 f"must be <= the run's stop time {duration:g} s")
        return self

    def mean_speed(self, t, duration: float) -> np.ndarray:
        """U_m(t) [m/s] of a run of ``duration`` [s]."""
        t = np.asarray(t, dtype=float)
        up = np.clip(t / self.rise, 0.0, 1.0) if self.rise > 0 else np.ones_like(t)
        down = np.clip((duration - t) / self.fall, 0.0, 1.0) if self.fall > 0 else np.ones_like(t)
        return self.U_low + (self.U_high - self.U_low) * np.minimum(up, down)

    def series(self, duration: float) -> np.ndarray:
        """(time [s], speed [m/s]) of the storm, every series_step from 0 to the first sample
        at or after ``duration``."""
        from galloping.wind import WindModel, WindParameters

        U_ref = 0.5 * (self.U_low + self.U_high)
        n = int(math.ceil(duration / self.series_step - 1e-9))
        t = np.arange(n + 1) * self.series_step
        speed = self.mean_speed(t, duration)
        if self.turbulence_intensity > 0 and U_ref > 0:
            model = WindModel(WindParameters(U_mean=U_ref, seed=int(self.seed),
                                             turbulence_intensity=self.turbulence_intensity))
            speed = speed * (1.0 + model.turbulence(t) / U_ref)
        out = np.zeros(n + 1, dtype=[("time", float), ("speed", float)])
        out["time"], out["speed"] = t, np.maximum(0.0, speed)
        return out


__all__ = ["STORM_RANGES", "Storm"]
