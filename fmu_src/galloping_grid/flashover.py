"""Power-frequency flashover distances and the flashover detector (docs/grid.md s.1).

Distances. IEC 60071-2:2018 (Insulation co-ordination, Part 2: Application guidelines),
Annex F, eq. (F.1) gives the 50 % power-frequency breakdown voltage of a rod-plane air gap
of ``d`` metres, and eq. (F.2) that of another configuration of (switching-impulse) gap
factor ``K``::

    U50_RP = 750 sqrt(2) ln(1 + 0.55 d^1.2)      [kV crest]                      (F.1)
    U50    = U50_RP (1.35 K - 0.35 K^2)                                          (F.2)

EN 50341-1:2012 (Overhead electrical lines exceeding AC 1 kV, Part 1), Annex E, Table E.5,
inverts them for the distances that withstand the highest voltage of the system ``Us``
[kV rms] (phase-to-earth stress ``Us / sqrt(3)``, phase-to-phase ``Us``)::

    D_el = 1.64 [exp(Us / (sqrt(3) 750 k_a k_z,pf k_g,pf)) - 1]^0.833            [m]
    D_pp = 1.64 [exp(Us / (        750 k_a k_z,pf k_g,pf)) - 1]^0.833            [m]

with ``k_g,pf = 1.35 K - 0.35 K^2``, the deviation factor ``k_z,pf = 0.91`` (``1 - 3
sigma``, ``sigma = 3 %``: the withstand voltage three standard deviations below U50) and
the atmospheric factor ``k_a = exp(-H / 8150)`` at altitude ``H`` [m] (IEC 60071-2 s.6.2.2,
exponent ``m = 1`` for power frequency). Here the exact inverse of (F.1) is used (1.6458
and 1/1.2 = 0.8333, which EN 50341-1 rounds to 1.64 and 0.833; the two differ by < 0.5 %).
These are read from the formulas as summarised in the text above, not from the standards'
own pages (see docs/grid.md for what was and was not verified).

Detector. A flashover happens when a clearance is below its distance while its circuit is
energised. Between two samples a clearance is interpolated linearly, so the onset time is
the crossing time (or the energisation time, when a circuit is closed onto a gap already
below its distance), not the sample time. Once struck, a power arc burns until the breaker
interrupts it, whatever the gap does: a gap reports one flashover per energisation of its
circuit (the latch of :class:`FlashoverDetector`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

from galloping.parameters import ParameterError, Range, check_fields, require_finite

#: Allowed ranges of the distance parameters. Us: the lines of EN 50341-1 (above AC 1 kV)
#: up to the 800 kV of IEC 60038; (F.1) rests on gaps up to about 3 m, which D_pp reaches
#: at about 760 kV (K = 1). K: above 1.93 the factor 1.35 K - 0.35 K^2 would fall again.
DISTANCE_RANGES = {
    "Us": Range(1.0, 800.0, meaning="highest voltage of the system [kV rms]"),
    "gap_factor_earth": Range(1.0, 1.9, meaning="gap factor K of the phase-to-earth gaps [-]"),
    "gap_factor_phase": Range(1.0, 1.9, meaning="gap factor K of the phase-to-phase gaps [-]"),
    "deviation_factor": Range(0.5, 1.0, meaning="deviation factor k_z,pf (1: the 50 % "
                              "breakdown distance) [-]"),
    "altitude": Range(0.0, 5000.0, meaning="altitude above sea level [m]"),
}
MIN_DURATION_RANGE = Range(0.0, 1.0, meaning="time a gap stays below its distance before "
                           "it flashes over [s]")
#: IEC 60071-2 s.6.2.2: k_a = exp(-m H / 8150), m = 1 for power-frequency voltage.
ALTITUDE_SCALE = 8150.0


def rod_plane_breakdown_voltage(d: float) -> float:
    """U50_RP [kV crest] of a rod-plane gap of ``d`` [m]: IEC 60071-2 eq. (F.1)."""
    return 750.0 * math.sqrt(2.0) * math.log1p(0.55 * d ** 1.2)


def rod_plane_gap(u50_crest: float) -> float:
    """The rod-plane gap [m] whose U50_RP is ``u50_crest`` [kV crest]: (F.1) inverted."""
    return (math.expm1(u50_crest / (750.0 * math.sqrt(2.0))) / 0.55) ** (1.0 / 1.2)


def power_frequency_gap_factor(K: float) -> float:
    """k_g,pf = 1.35 K - 0.35 K^2 (IEC 60071-2 eq. (F.2)) of a gap of factor ``K``."""
    return 1.35 * K - 0.35 * K * K


def atmospheric_factor(altitude: float) -> float:
    """k_a = exp(-H / 8150) [-] at ``altitude`` H [m] for power frequency (IEC 60071-2 s.6.2.2)."""
    return math.exp(-altitude / ALTITUDE_SCALE)


def flashover_distance(u_rms: float, gap_factor: float = 1.0, deviation_factor: float = 0.91,
                       altitude: float = 0.0) -> float:
    """The distance [m] that just withstands ``u_rms`` [kV rms] across the gap: the rod-plane
    gap of U50_RP = sqrt(2) u_rms / (k_a k_z,pf k_g,pf) (EN 50341-1 Table E.5 form)."""
    strength = atmospheric_factor(altitude) * deviation_factor * power_frequency_gap_factor(gap_factor)
    return rod_plane_gap(math.sqrt(2.0) * u_rms / strength)


def is_to_earth(phases: str) -> bool:
    """Whether a gap label ``'L1-E'`` (phase to earth) or ``'L1-L2'`` (phase to phase) is to
    earth; raise ParameterError for any other form."""
    parts = phases.split("-") if isinstance(phases, str) else []
    if len(parts) != 2 or not all(parts) or parts[0] == "E" or parts[0] == parts[1]:
        raise ParameterError("phases", phases, "must be 'P1-P2' (two phases) or 'P-E' "
                             "(a phase to earth), e.g. 'L1-L2' or 'L1-E'", "gap label")
    return parts[1] == "E"


@dataclass(frozen=True)
class FlashoverDistances:
    """D_el and D_pp [m] of a system of highest voltage ``Us`` [kV rms] (module docstring;
    e.g. Us = 245 kV for a 220 kV system). ``gap_factor_*``: the gap factor K of the gaps
    (1 = rod-plane, the largest distance); ``deviation_factor`` k_z,pf (0.91 in EN 50341-1;
    1 gives the 50 % breakdown distance); ``altitude`` [m]. Checked on construction."""

    Us: float = 245.0
    gap_factor_earth: float = 1.0
    gap_factor_phase: float = 1.0
    deviation_factor: float = 0.91
    altitude: float = 0.0

    def __post_init__(self):
        check_fields(self, DISTANCE_RANGES)

    @property
    def D_el(self) -> float:
        """Phase-to-earth distance [m]: the stress Us / sqrt(3)."""
        return flashover_distance(self.Us / math.sqrt(3.0), self.gap_factor_earth,
                                  self.deviation_factor, self.altitude)

    @property
    def D_pp(self) -> float:
        """Phase-to-phase distance [m]: the stress Us."""
        return flashover_distance(self.Us, self.gap_factor_phase, self.deviation_factor,
                                  self.altitude)

    def distance(self, phases: str) -> float:
        """D_el for a gap ``'P-E'``, D_pp for a gap ``'P1-P2'`` [m]."""
        return self.D_el if is_to_earth(phases) else self.D_pp


@dataclass(frozen=True)
class Flashover:
    """One flashover: its onset ``time`` [s], the ``circuit``, the gap's ``phases`` (e.g.
    ``'L1-L2'``), the clearance ``gap`` [m] at the onset and the flashover ``distance`` [m]."""

    time: float
    circuit: str
    phases: str
    gap: float
    distance: float


def _energised_value(circuit, value, t):
    """A circuit's energisation as given: None/False (de-energised), True, or the time
    [s] since which it is energised (-inf: always; otherwise finite and <= t)."""
    if value is None or isinstance(value, bool):
        return value
    name, meaning = f"energised[{circuit!r}]", "time since which the circuit is energised [s]"
    if not (isinstance(value, (int, float)) and value == -math.inf):
        require_finite(name, value, meaning)
        if float(value) > t:
            raise ParameterError(name, value, f"must be <= t = {t!r}", meaning)
    return float(value)


class FlashoverDetector:
    """Decide flashovers from sampled clearances and the circuits' energisation.

    :meth:`step` takes, at each sample time ``t``, the clearances ``{(circuit, phases): gap
    [m]}`` and ``energised = {circuit: since}``, ``since`` being the time [s] since which the
    circuit is energised (``ProtectionRelay.energised_since_by(t)``), ``True`` (energised;
    since this sample if it was not at the previous one) or ``None``/``False``
    (de-energised). A gap flashes over at ``max(t_below, since) + min_duration`` if it is
    still below its distance then, ``t_below`` the interpolated time it went below its
    distance (module docstring); one flashover per gap and energisation. ``min_duration``
    [s] (default 0): a power-frequency gap breaks down at a voltage crest, so at most half a
    period (0.01 s at 50 Hz) after it became too short; 0 is the conservative choice.
    Deterministic: the same inputs give the same flashovers.
    """

    def __init__(self, distances: FlashoverDistances | None = None, min_duration: float = 0.0):
        MIN_DURATION_RANGE.check("min_duration", min_duration)
        self.distances = distances if distances is not None else FlashoverDistances()
        self.min_duration = float(min_duration)
        self._distance = {True: self.distances.D_el, False: self.distances.D_pp}
        self._t = -math.inf
        self._prev: dict = {}          # gap -> (t, clearance) of its last sample
        self._below_since: dict = {}   # gap -> time it went below its distance
        self._reported: dict = {}      # gap -> `since` of the energisation it flashed over in
        self._was_energised: dict = {}  # circuit -> its `since` (for True given as a bool)

    def _since(self, circuit, value, t):
        value = _energised_value(circuit, value, t)
        if value is None or value is False:
            self._was_energised[circuit] = None
            return None
        if value is True:
            before = self._was_energised.get(circuit, -math.inf)
            value = before if before is not None else t
        self._was_energised[circuit] = value
        return value

    def step(self, t: float, clearances: Mapping, energised: Mapping) -> list[Flashover]:
        """The flashovers whose onset falls in (previous t, t], in time order (module and
        class docstrings). ``t`` [s] must increase from call to call; every clearance
        must be a finite gap >= 0 [m]; every circuit of ``clearances`` must be in
        ``energised``."""
        require_finite("t", t, "sample time [s]")
        if t <= self._t:
            raise ParameterError("t", t, f"must be > the previous sample time {self._t!r}",
                                 "sample time [s]")
        since_of = {}
        found = []
        for key, gap in clearances.items():
            if not (isinstance(key, tuple) and len(key) == 2 and isinstance(key[0], str)):
                raise ParameterError("clearances", key, "keys must be (circuit, phases) "
                                     "pairs, e.g. ('c1', 'L1-L2')", "gap")
            circuit, phases = key
            distance = self._distance[is_to_earth(phases)]
            require_finite(f"clearance[{key!r}]", gap, "clearance [m]")
            if gap < 0:
                raise ParameterError(f"clearance[{key!r}]", gap, "must be >= 0", "clearance [m]")
            if circuit not in since_of:
                if circuit not in energised:
                    raise ParameterError("energised", sorted(energised), f"must name circuit "
                                         f"{circuit!r} of clearance {key!r}", "circuits")
                since_of[circuit] = self._since(circuit, energised[circuit], t)
            flashover = self._gap_step(t, key, float(gap), distance, since_of[circuit])
            if flashover is not None:
                found.append(flashover)
        self._t = t
        return sorted(found, key=lambda f: f.time)

    def _gap_step(self, t, key, gap, distance, since):
        """Advance one gap to ``(t, gap)``; its flashover in this interval, or None."""
        prev = self._prev.get(key)
        t_prev, g_prev = prev if prev is not None else (t, gap)
        start = end = None
        if g_prev < distance:                      # below since an earlier sample
            start = self._below_since.get(key, t_prev)
            end = t if gap < distance else _crossing(t_prev, g_prev, t, gap, distance)
        elif gap < distance:                       # goes below in this interval
            start, end = _crossing(t_prev, g_prev, t, gap, distance), t
        self._prev[key] = (t, gap)
        if gap < distance:
            self._below_since[key] = start
        else:
            self._below_since.pop(key, None)
        if start is None or since is None or self._reported.get(key) == since:
            return None
        onset = max(start, since) + self.min_duration
        if onset > t or (gap >= distance and onset >= end):   # not below any more by then
            return None
        self._reported[key] = since
        circuit, phases = key
        return Flashover(onset, circuit, phases, _interpolate(t_prev, g_prev, t, gap, onset),
                         distance)


def _crossing(t0, g0, t1, g1, level):
    """The time in [t0, t1] where the line through (t0, g0), (t1, g1) reaches ``level``."""
    return t0 + (t1 - t0) * (g0 - level) / (g0 - g1)


def _interpolate(t0, g0, t1, g1, t):
    """The linear interpolation of (t0, g0), (t1, g1) at t, held at the ends."""
    if t <= t0 or t1 == t0:
        return g0 if t <= t0 else g1
    return g1 if t >= t1 else g0 + (g1 - g0) * (t - t0) / (t1 - t0)
