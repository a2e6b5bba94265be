"""Line protection with auto-reclose: one state machine per circuit breaker (docs/grid.md s.2).

A flashover starts a fault; the protection clears it ``clearing_time`` later (relay operate
time plus breaker break time): the breaker trips and the circuit is de-energised (it cannot
flash over then). After ``dead_time`` the breaker recloses; if the circuit stays free of
faults for ``reclaim_time`` the sequence has succeeded and the count of attempts returns
to zero. A fault during the reclaim time (a flashover that persists at the reclose, or a
new one) trips again; the trip after the last of ``reclose_attempts`` recloses locks the
breaker out, open for good::

    CLOSED --flashover--> FAULT --clearing_time--> trip --+-- attempts < n --> DEAD_TIME
    DEAD_TIME --dead_time--> reclose (attempts + 1) --> RECLAIM              |
    RECLAIM --reclaim_time--> reclaim (attempts = 0) --> CLOSED             +-- else --> LOCKED_OUT
    RECLAIM --flashover--> FAULT

Event times are exact: a flashover at its onset (``Flashover.time``, not the sample time),
the trip at onset + clearing_time, the reclose at trip + dead_time, the reclaim at reclose +
reclaim_time, whatever the step. At equal times a scheduled breaker action comes before a
flashover. :class:`ProtectionScheme` steps a :class:`~galloping_grid.flashover.FlashoverDetector`
and the relays together; :class:`EventCsvWriter` logs the events line by line.
"""
from __future__ import annotations

import copy
import csv
import math
import os
from dataclasses import dataclass
from enum import Enum
from typing import Iterable, Mapping

from galloping.parameters import ParameterError, Range, check_fields, require_finite

from .flashover import Flashover, FlashoverDetector

#: Allowed ranges of the settings (ranges of numerical relays' settings: reclaim 0.5-300 s
#: and up to 8 recloses in the Siemens 7SA6, dead times of shot 1 up to 120 s in the ABB 670).
PROTECTION_RANGES = {
    "clearing_time": Range(0.0, 5.0, exclusive_minimum=True,
                           meaning="fault clearing time, relay operate plus breaker break [s]"),
    "dead_time": Range(0.0, 600.0, exclusive_minimum=True, meaning="dead time, trip to reclose [s]"),
    "reclose_attempts": Range(0, 8, integer=True, meaning="reclose attempts before lockout"),
    "reclaim_time": Range(0.0, 3600.0, exclusive_minimum=True,
                          meaning="reclaim time after a reclose [s]"),
}

#: The actions of an :class:`Event`.
ACTIONS = ("flashover", "trip", "reclose", "lockout", "reclaim")


@dataclass(frozen=True)
class ProtectionSettings:
    """Settings of one circuit's protection and auto-reclose (docs/grid.md s.2, defaults:
    typical three-pole auto-reclose of a 220 kV line). Checked on construction."""

    clearing_time: float = 0.1
    dead_time: float = 1.0
    reclose_attempts: int = 1
    reclaim_time: float = 30.0

    def __post_init__(self):
        check_fields(self, PROTECTION_RANGES)


class BreakerState(Enum):
    """The states of :class:`ProtectionRelay` (module docstring)."""

    CLOSED = "closed"            # energised, no fault, attempts = 0
    FAULT = "fault"              # energised, arc burning, trip pending
    DEAD_TIME = "open-dead-time"  # tripped, reclose pending
    RECLAIM = "reclaim"          # reclosed, reclaim time running
    LOCKED_OUT = "locked-out"    # tripped for good


@dataclass(frozen=True)
class Event:
    """One protection event: ``time`` [s], ``circuit``, the fault's ``phases`` (``'L1-L2'``,
    ``'L1-E'``; ``''`` for a reclaim), its ``gap`` and flashover ``distance`` [m] (NaN for a
    reclaim), the ``action`` (one of ``ACTIONS``) and ``attempts``, the recloses made so far
    in the sequence (a reclaim reports the attempts it ends)."""

    time: float
    circuit: str
    phases: str
    gap: float
    distance: float
    action: str
    attempts: int


class ProtectionRelay:
    """Protection and auto-reclose of one circuit (module docstring); starts closed.

    :meth:`step` advances it to ``t`` with the flashover, if any, that began in the last
    interval; :attr:`energised` tells the mechanics and the detector whether the circuit
    is live. Deterministic.
    """

    def __init__(self, circuit: str, settings: ProtectionSettings | None = None):
        if not isinstance(circuit, str) or not circuit:
            raise ParameterError("circuit", circuit, "must be a non-empty string", "circuit name")
        self.circuit = circuit
        self.settings = settings if settings is not None else ProtectionSettings()
        self.state = BreakerState.CLOSED
        self.attempts = 0
        self.energised_since: float | None = -math.inf   # closed since before the start
        self._t = -math.inf              # time stepped to
        self._last_event = -math.inf     # time of the last event
        self._pending: tuple[float, str] | None = None   # (time, action) of the next breaker action
        self._fault = ("", math.nan, math.nan)            # phases, gap, distance of the fault

    @property
    def energised(self) -> bool:
        """Whether the breaker is closed (the circuit can flash over)."""
        return self.energised_since is not None

    @property
    def locked_out(self) -> bool:
        return self.state is BreakerState.LOCKED_OUT

    def next_action_time(self) -> float:
        """Time [s] of the next scheduled breaker action (inf if none)."""
        return self._pending[0] if self._pending else math.inf

    def energised_since_by(self, t: float) -> float | None:
        """The time [s] since which the circuit is energised at ``t`` if no new flashover
        comes (a reclose due by ``t`` counts), None if it is de-energised then: what
        :meth:`FlashoverDetector.step` takes as ``energised``."""
        probe = copy.copy(self)
        probe._advance(t, None)
        return probe.energised_since

    def step(self, t: float, flashover_now: bool = False, gap: Flashover | None = None) -> list[Event]:
        """Advance to ``t`` [s] (>= the previous t); ``flashover_now``: a gap of the circuit
        flashed over, ``gap`` its :class:`Flashover` (onset time, phases, gap, distance;
        without it the onset is ``t``). Return the events of the interval in time order. A
        flashover while de-energised or already faulted changes nothing."""
        require_finite("t", t, "time [s]")
        if t < self._t:
            raise ParameterError("t", t, f"must be >= the previous time {self._t!r}", "time [s]")
        if gap is not None and not flashover_now:
            raise ParameterError("flashover_now", flashover_now, "must be True when a gap is "
                                 "given", "a flashover of the circuit")
        onset = None
        if flashover_now:
            if gap is None:
                gap = Flashover(float(t), self.circuit, "", math.nan, math.nan)
            if gap.circuit != self.circuit:
                raise ParameterError("gap.circuit", gap.circuit, f"must be {self.circuit!r}",
                                     "circuit of the flashover")
            onset = gap.time
            if not self._last_event <= onset <= t:
                raise ParameterError("gap.time", onset, f"must be in [{self._last_event!r}, "
                                     f"{t!r}] (the last event of {self.circuit!r} to t): step the "
                                     "relay more often than its clearing, dead and reclaim times",
                                     "onset of the flashover [s]")
        return self._advance(t, gap if onset is not None else None)

    def _advance(self, t, flashover):
        """Process the scheduled actions up to ``t`` and ``flashover`` in time order."""
        events: list[Event] = []
        while True:
            due = self.next_action_time()
            if flashover is not None and flashover.time < due:
                self._on_flashover(flashover, events)
                flashover = None
            elif due <= t:
                self._pending, action = None, self._pending[1]
                getattr(self, "_on_" + action)(due, events)
            else:
                break
        self._t = max(self._t, t)
        return events

    def _emit(self, events, time, action, fault=None):
        phases, gap, distance = self._fault if fault is None else fault
        events.append(Event(time, self.circuit, phases, gap, distance, action, self.attempts))
        self._last_event = time

    def _on_flashover(self, f, events):
        if self.state not in (BreakerState.CLOSED, BreakerState.RECLAIM):
            return                                     # de-energised, or already faulted
        self._fault = (f.phases, f.gap, f.distance)
        self._emit(events, f.time, "flashover")
        self.state = BreakerState.FAULT
        self._pending = (f.time + self.settings.clearing_time, "trip")

    def _on_trip(self, time, events):
        self._emit(events, time, "trip")
        self.energised_since = None
        if self.attempts < self.settings.reclose_attempts:
            self.state = BreakerState.DEAD_TIME
            self._pending = (time + self.settings.dead_time, "reclose")
        else:
            self._emit(events, time, "lockout")
            self.state = BreakerState.LOCKED_OUT

    def _on_reclose(self, time, events):
        self.attempts += 1
        self._emit(events, time, "reclose")
        self.energised_since = time
        self.state = BreakerState.RECLAIM
        self._pending = (time + self.settings.reclaim_time, "reclaim")

    def _on_reclaim(self, time, events):
        self._emit(events, time, "reclaim", ("", math.nan, math.nan))
        self.attempts = 0
        self.state = BreakerState.CLOSED


class ProtectionScheme:
    """A :class:`FlashoverDetector` and one :class:`ProtectionRelay` per circuit, stepped
    together: at each sample the detector sees each circuit's energisation up to ``t``
    (:meth:`ProtectionRelay.energised_since_by`), each relay the first flashover of its
    circuit. ``writer``: an :class:`EventCsvWriter` to log the events to (optional)."""

    def __init__(self, relays: Iterable[ProtectionRelay], detector: FlashoverDetector | None = None,
                 writer: "EventCsvWriter | None" = None):
        self.relays: dict[str, ProtectionRelay] = {}
        for relay in relays:
            if relay.circuit in self.relays:
                raise ParameterError("relays", relay.circuit, "must name each circuit once",
                                     "circuits of the relays")
            self.relays[relay.circuit] = relay
        self.detector = detector if detector is not None else FlashoverDetector()
        self.writer = writer

    @property
    def energised(self) -> dict[str, bool]:
        """{circuit: energised} now: what the mechanics needs back."""
        return {c: r.energised for c, r in self.relays.items()}

    def step(self, t: float, clearances: Mapping) -> list[Event]:
        """Advance to the sample ``(t, clearances)`` (``FlashoverDetector.step``); return
        (and log) the events of all circuits in time order."""
        since = {c: r.energised_since_by(t) for c, r in self.relays.items()}
        first: dict[str, Flashover] = {}
        for f in self.detector.step(t, clearances, since):
            first.setdefault(f.circuit, f)
        events = []
        for circuit, relay in self.relays.items():
            f = first.get(circuit)
            events.extend(relay.step(t, f is not None, f))
        events.sort(key=lambda e: e.time)              # stable: a circuit's order kept
        if self.writer is not None:
            self.writer.write(events)
        return events


def open_intervals(events: Iterable[Event], stop: float) -> list[tuple[float, float]]:
    """(start, end) [s] of every time the relay holds the circuit open, from its events in
    time order: from a trip (or lockout) to the next reclose, or to ``stop`` [s]."""
    spans, start = [], None
    for e in events:
        if e.action in ("trip", "lockout") and start is None:
            start = e.time
        elif e.action == "reclose" and start is not None:
            spans.append((start, e.time))
            start = None
    return spans + ([(start, stop)] if start is not None else [])


#: The columns of the event CSV (units in the names).
CSV_COLUMNS = ("time_s", "circuit", "phases", "gap_m", "distance_m", "action", "attempts")


def _number(x: float) -> str:
    """A float in the shortest text that reads back to the same float; '' for NaN."""
    return "" if math.isnan(x) else repr(float(x))


class EventCsvWriter:
    """Write events to a CSV file (``CSV_COLUMNS``), one line per event, flushed at once:
    an interrupted run leaves only complete lines. A path or an open text file; use as a
    context manager or call :meth:`close`."""

    def __init__(self, target):
        self._own = isinstance(target, (str, os.PathLike))
        self._file = open(target, "w", newline="", encoding="utf-8") if self._own else target
        self._csv = csv.writer(self._file, lineterminator="\n")
        self._line(CSV_COLUMNS)

    def _line(self, row):
        self._csv.writerow(row)
        self._file.flush()

    def write_event(self, e: Event) -> None:
        self._line((_number(e.time), e.circuit, e.phases, _number(e.gap), _number(e.distance),
                    e.action, e.attempts))

    def write(self, events: Iterable[Event]) -> None:
        for e in events:
            self.write_event(e)

    def close(self) -> None:
        if self._own and not self._file.closed:
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_events(path) -> list[Event]:
    """The events of a CSV written by :class:`EventCsvWriter`."""
    def number(text):
        return float(text) if text else math.nan
    with open(path, newline="", encoding="utf-8") as f:
        return [Event(float(r["time_s"]), r["circuit"], r["phases"], number(r["gap_m"]),
                      number(r["distance_m"]), r["action"], int(r["attempts"]))
                for r in csv.DictReader(f)]
