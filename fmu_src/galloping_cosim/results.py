"""Simulate one FMU with fmpy and keep the results: CSV (written atomically), amplitudes,
wall time.

Scenarios are ``run(..., **overrides) -> result`` functions over this module, the
build (:mod:`galloping_build`) and the master (:mod:`galloping_cosim.master`).
"""
from __future__ import annotations

import csv
import os
import tempfile
import time
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np

from galloping import limit_cycle_amplitude


def results_dir(name: str = "") -> Path:
    """results/<name> of the working folder (scenarios write there by default)."""
    return Path.cwd() / "results" / name


def simulate(fmu: Path | str, stop_time: float = 600.0, step: float = 0.01,
             start_values: Mapping[str, float] | None = None,
             inputs: np.ndarray | None = None, outputs: Sequence[str] | None = None,
             **fmpy_options):
    """fmpy.simulate_fmu of a co-simulation FMU; the communication step is ``step`` [s].
    Returns fmpy's structured result array (field 'time' [s] and one per output)."""
    from fmpy import simulate_fmu

    return simulate_fmu(str(fmu), stop_time=stop_time, output_interval=step,
                        start_values=dict(start_values or {}), input=inputs,
                        output=list(outputs) if outputs else None, **fmpy_options)


def amplitude_table(result, keep_from: float, names: Iterable[str]) -> dict[str, float]:
    """Limit-cycle amplitude (half peak-to-peak for t >= keep_from) of each named field."""
    return {n: limit_cycle_amplitude(result["time"], result[n], keep_from) for n in names}


def save_csv(result, path: Path | str) -> Path:
    """Write a structured result array as CSV with a header row, atomically: a temporary
    file in the same folder, then a rename (an interrupted write leaves no half file)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".part")
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(result.dtype.names)
            w.writerows(result.tolist())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


class Stopwatch:
    """``with Stopwatch() as sw: ...; sw.seconds`` (wall time)."""

    def __enter__(self):
        self._t0 = time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.seconds = time.perf_counter() - self._t0
