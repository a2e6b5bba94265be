"""Wind-speed sweep of the GallopingLine FMU: limit-cycle amplitude and mean of every
modal coordinate against the wind speed (the data of the paper's Fig. 2).

One case per wind speed, run through fmpy ``simulate_fmu`` (communication step ``step``),
in parallel through :func:`galloping_cosim.study.run_study` (a local process pool, or
dask). Per speed and per modal coordinate (q_v1..q_thetaN) the CSV holds
``<name>_amplitude`` (half peak-to-peak over t >= keep_from, default the last third) and
``<name>_mean`` (mean over the same window) [m or rad], with the case's ``U``,
``stop_time``, ``step``, ``keep_from`` and start values, written as the speeds finish.
A re-run with the same output file resumes from the speeds already done by the same FMU.
The command line is ``scenarios/wind_sweep.py``.
"""
from __future__ import annotations

import argparse
import sys
from functools import partial
from pathlib import Path

import numpy as np

from galloping import coordinate_names

from galloping_build import ensure_fmu
from .results import amplitude_table, results_dir, simulate
from .study import run_study

#: the default sweep: 40 speeds, 0.5 to 20 m/s
DEFAULT_SPEEDS = tuple(float(u) for u in np.round(np.linspace(0.5, 20.0, 40), 12))
CASE_SETTINGS = ("stop_time", "step", "keep_from")


def sweep_case(case: dict, fmu: str, modes: int = 2) -> dict:
    """Worker: one wind speed. ``case`` has U [m/s], stop_time [s], step [s], keep_from
    [s] and any FMU start values; returns {name_amplitude, name_mean} per coordinate."""
    names = coordinate_names(modes)
    start = {k: v for k, v in case.items() if k not in CASE_SETTINGS}
    result = simulate(fmu, case["stop_time"], case["step"], start_values=start,
                             outputs=names)
    keep = result["time"] >= case["keep_from"]
    amplitudes = amplitude_table(result, case["keep_from"], names)
    out = {}
    for name in names:
        out[f"{name}_amplitude"] = amplitudes[name]
        out[f"{name}_mean"] = float(np.mean(result[name][keep]))
    return out


def warm_up_kernel(modes: int = 2) -> None:
    """Load (or compile) the compiled kernel in this process: the FMU's carried physics
    finds it by its content hash, so processes forked from here start without it."""
    from galloping import GallopingModel, LineParameters

    import fmpy.fmi2  # noqa: F401  (the workers inherit it, too)

    GallopingModel(LineParameters(n_modes=modes)).warm_up()


def make_cases(speeds, stop_time: float = 600.0, step: float = 0.05,
               keep_from: float | None = None, **start_values) -> list[dict]:
    """One case dict per wind speed (keep_from None -> the last third)."""
    keep_from = stop_time * 2.0 / 3.0 if keep_from is None else float(keep_from)
    return [{"U": float(U), "stop_time": float(stop_time), "step": float(step),
             "keep_from": keep_from, **start_values} for U in speeds]


def run(speeds=DEFAULT_SPEEDS, stop_time: float = 600.0, step: float = 0.05,
        keep_from: float | None = None, out_csv: Path | str | None = None,
        scheduler: str | None = None, local_cluster: bool = False,
        n_workers: int | None = None, modes: int = 2, progress: bool = True,
        **start_values) -> list[dict]:
    """Run the sweep (see module docstring); returns the study's rows in speed order.
    ``out_csv`` defaults to results/wind_sweep.csv of the working folder."""
    fmu = ensure_fmu("GallopingLine", modes)   # built once here, never by the workers
    if not (scheduler or local_cluster):
        warm_up_kernel(modes)        # forked pool workers inherit the loaded kernel
    cases = make_cases(speeds, stop_time, step, keep_from, **start_values)
    out_csv = results_dir() / "wind_sweep.csv" if out_csv is None else Path(out_csv)
    return run_study(cases, partial(sweep_case, fmu=str(fmu), modes=modes), out_csv,
                     scheduler=scheduler, local_cluster=local_cluster, n_workers=n_workers,
                     progress=progress, fingerprint=fmu_guid(fmu))


def fmu_guid(fmu) -> str:
    """The FMU's GUID: a new one at every build, so a resumed sweep (run_study's
    ``resume``) reuses only the cases computed by this very FMU."""
    from fmpy import read_model_description

    return read_model_description(str(fmu)).guid


def parse_speeds(text: str) -> list[float]:
    """'1:20:0.5' (start:stop:step, stop included) or '3,5,8' -> wind speeds [m/s]."""
    if ":" in text:
        start, stop, inc = (float(x) for x in text.split(":"))
        if not inc > 0:
            raise argparse.ArgumentTypeError(f"step {inc} in {text!r}: must be > 0")
        n = int(np.floor((stop - start) / inc + 1e-9)) + 1
        return [float(u) for u in np.round(start + inc * np.arange(max(n, 0)), 12)]
    return [float(x) for x in text.split(",") if x.strip()]


# -- limit cycles or transients: the drift criterion, longer reruns, galloping windows -----
#: a modal amplitude above this gallops (scenarios/amplitude_sweep.py): 5 mm for the
#: in-plane (v) and out-of-plane (w) coordinates [m], 0.01 rad for torsion (theta) [rad]
GALLOPING_THRESHOLD = {"v": 0.005, "w": 0.005, "theta": 0.01}
#: relative change of the half peak-to-peak between the two halves of the kept window above
#: which a coordinate still drifts (a settled limit cycle of the default FMU changes by
#: < 1e-4; 1 % over 100 s is a growth or decay rate of about 1e-4 1/s)
DRIFT_TOLERANCE = 0.01
#: a coordinate that shrinks is at rest, not drifting, once it is below this fraction of
#: its galloping threshold (0.5 mm, 0.001 rad)
DRIFT_FLOOR = 0.1
#: a coordinate that grows drifts down to this amplitude [m or rad] (an unstable mode that
#: is still small gallops later)
GROWTH_FLOOR = 1e-9


def galloping_threshold(name: str) -> float:
    """:data:`GALLOPING_THRESHOLD` of a modal coordinate ('q_v1' -> 0.005 m)."""
    return GALLOPING_THRESHOLD[name[2:].rstrip("0123456789")]


def half_window_amplitudes(time, values, keep_from: float) -> tuple[float, float]:
    """Half peak-to-peak of ``values`` over the first and over the second half of the kept
    window t >= keep_from [s] (same unit as values)."""
    time, values = np.asarray(time), np.asarray(values)
    middle = 0.5 * (keep_from + time[-1])
    first = values[(time >= keep_from) & (time < middle)]
    second = values[time >= middle]
    if first.size == 0 or second.size == 0:
        raise ValueError(f"keep_from = {keep_from}: the kept window up to t = {time[-1]} "
                         "has no sample in one of its halves")
    return 0.5 * float(np.ptp(first)), 0.5 * float(np.ptp(second))


def relative_drift(first: float, second: float) -> float:
    """|second - first| / max(first, second) [-] (0 when both are 0)."""
    big = max(first, second)
    return abs(second - first) / big if big > 0 else 0.0


def drifts(first: float, second: float, threshold: float,
           tolerance: float = DRIFT_TOLERANCE) -> bool:
    """The drift criterion: the half peak-to-peak changes by more than ``tolerance``
    (relative to the larger) from the ``first`` to the ``second`` half of the kept window,
    and the coordinate either grows (to above :data:`GROWTH_FLOOR`) or shrinks but is not
    yet at rest (``second`` at least :data:`DRIFT_FLOOR` x its galloping ``threshold``)."""
    if relative_drift(first, second) <= tolerance:
        return False
    if second > first:
        return second > GROWTH_FLOOR
    return second >= DRIFT_FLOOR * threshold


def settling_case(case: dict, fmu: str, modes: int = 2) -> dict:
    """Worker: one wind speed, like :func:`sweep_case`, with each coordinate's half
    peak-to-peak over the first and the second half of the kept window added
    (``<name>_first``, ``<name>_second``) for the drift criterion."""
    names = coordinate_names(modes)
    start = {k: v for k, v in case.items() if k not in CASE_SETTINGS}
    result = simulate(fmu, case["stop_time"], case["step"], start_values=start, outputs=names)
    keep = result["time"] >= case["keep_from"]
    out = {}
    for name in names:
        first, second = half_window_amplitudes(result["time"], result[name], case["keep_from"])
        out[f"{name}_amplitude"] = 0.5 * float(np.ptp(result[name][keep]))
        out[f"{name}_mean"] = float(np.mean(result[name][keep]))
        out[f"{name}_first"], out[f"{name}_second"] = first, second
    return out


def drifting_coordinates(row: dict, modes: int = 2,
                         tolerance: float = DRIFT_TOLERANCE) -> list[str]:
    """The coordinates of a :func:`settling_case` row that still drift (:func:`drifts`)."""
    return [n for n in coordinate_names(modes)
            if drifts(row[f"{n}_first"], row[f"{n}_second"], galloping_threshold(n), tolerance)]


def run_until_settled(speeds, stop_time: float = 600.0, keep_from: float = 400.0,
                      max_stop_time: float = 2400.0, step: float = 0.05,
                      out_dir: Path | str | None = None, tolerance: float = DRIFT_TOLERANCE,
                      modes: int = 2, fmu: Path | str | None = None,
                      scheduler: str | None = None, local_cluster: bool = False,
                      n_workers: int | None = None, progress: bool = True,
                      **start_values) -> tuple[list[dict], list[dict]]:
    """Sweep the wind speeds (:func:`settling_case` on the study executor), then run every
    speed where a coordinate still drifts (:func:`drifting_coordinates`) again with the
    stop time doubled, capped at
    ``max_stop_time``, the kept window keeping its length (stop_time - keep_from) at the
    end of the run; until no speed drifts or the cap is reached. Each run starts from the
    same initial state, so a rerun continues the shorter run's history.

    Each round's study CSV is ``out_dir/runs_<stop>s.csv``. Returns (final, runs): one row
    per speed from its longest run, in speed order, and every run's row in (speed, stop
    time) order; each row with ``drifting`` (the names still drifting in it) and ``runs``
    (how many stop times its speed ran up to it) added.
    """
    window = float(stop_time) - float(keep_from)
    if not 0.0 < window <= stop_time:
        raise ValueError(f"keep_from = {keep_from}: must be in [0, stop_time = {stop_time})")
    fmu = ensure_fmu("GallopingLine", modes) if fmu is None else fmu
    if not (scheduler or local_cluster):
        warm_up_kernel(modes)
    out_dir = results_dir("amplitude_sweep") if out_dir is None else Path(out_dir)
    worker = partial(settling_case, fmu=str(fmu), modes=modes)
    history: dict[float, list[dict]] = {}
    todo, stop = [float(u) for u in speeds], float(stop_time)
    while todo:
        cases = make_cases(todo, stop, step, stop - window, **start_values)
        rows = run_study(cases, worker, out_dir / f"runs_{stop:g}s.csv", scheduler=scheduler,
                         local_cluster=local_cluster, n_workers=n_workers, progress=progress,
                         fingerprint=fmu_guid(fmu))
        todo = []
        for row in rows:
            runs = history.setdefault(row["U"], [])
            moving = drifting_coordinates(row, modes, tolerance) if row["status"] == "ok" else []
            runs.append({**row, "drifting": moving, "runs": len(runs) + 1})
            if moving and stop < max_stop_time:
                todo.append(row["U"])
        nxt = min(2.0 * stop, float(max_stop_time))
        if todo and progress:
            print(f"{len(todo)} speeds still drift after {stop:g} s: "
                  f"{', '.join(f'{u:g}' for u in todo)} m/s; rerunning them to {nxt:g} s",
                  file=sys.stderr, flush=True)
        stop = nxt
    final = [history[U][-1] for U in sorted(history)]
    return final, [row for U in sorted(history) for row in history[U]]


def _above(speeds, amplitudes, threshold) -> tuple[np.ndarray, np.ndarray]:
    """(speeds sorted, mask of those above threshold in that order); see galloping_speeds."""
    speeds = np.asarray(speeds, dtype=float)
    amps = np.atleast_2d(np.asarray(amplitudes, dtype=float))
    thresholds = np.broadcast_to(np.asarray(threshold, dtype=float), (amps.shape[0],))
    order = np.argsort(speeds, kind="stable")
    return speeds[order], np.all(amps[:, order] > thresholds[:, None], axis=0)


def galloping_speeds(speeds, amplitudes, threshold) -> np.ndarray:
    """The speeds (sorted) whose amplitude is above ``threshold``; ``amplitudes`` and
    ``threshold`` may be lists (one array and one threshold per coordinate): then the
    speeds where every coordinate is above its threshold. NaN counts as below."""
    speeds, above = _above(speeds, amplitudes, threshold)
    return speeds[above]


def galloping_window(speeds, amplitudes, threshold) -> tuple[float, float] | None:
    """(first, last) speed above threshold (see :func:`galloping_speeds`); None if none."""
    above = galloping_speeds(speeds, amplitudes, threshold)
    return (float(above[0]), float(above[-1])) if above.size else None


def galloping_intervals(speeds, amplitudes, threshold) -> list[tuple[float, float]]:
    """The runs of consecutive swept speeds above threshold, as (first, last) each (see
    :func:`galloping_speeds`): a single interval when the window has no gap."""
    speeds, above = _above(speeds, amplitudes, threshold)
    intervals: list[tuple[float, float]] = []
    for i in np.flatnonzero(above):
        if intervals and i > 0 and above[i - 1]:
            intervals[-1] = (intervals[-1][0], float(speeds[i]))
        else:
            intervals.append((float(speeds[i]), float(speeds[i])))
    return intervals
