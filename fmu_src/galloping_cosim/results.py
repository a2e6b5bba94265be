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
from fmpy.fmi1 import FMICallException

from galloping import limit_cycle_amplitude


def results_dir(name: str = "") -> Path:
    """results/<name> of the working folder (scenarios write there by default)."""
    return Path.cwd() / "results" / name


def simulate(fmu: Path | str, stop_time: float = 600.0, step: float = 0.01,
             start_values: Mapping[str, float] | None = None,
             inputs: np.ndarray | None = None, outputs: Sequence[str] | None = None,
             **fmpy_options):
    """fmpy.simulate_fmu of a co-simulation FMU; the communication step is ``step`` [s].
    Returns fmpy's structured result array (field 'time' [s] and one per output).

    Raises :class:`~galloping_cosim.fmu_log.FmuRefusal` (fmpy's ``FMICallException``)
    quoting the FMU's messages when the FMU refuses a call (fmpy raises) or discards a step
    and stops the run before ``stop_time`` (fmpy would return the rows up to there and
    say nothing): "GallopingLine: fmi2DoStep failed with status 2 (discard): GallopingLine
    at t = 0 s: input U = -1.0: must be in [0, 150] m/s (...)". Warnings are printed as
    fmpy prints them; a ``logger`` in ``fmpy_options`` gets every message too.
    """
    from fmpy import read_model_description, simulate_fmu

    from . import fmu_log

    if fmpy_options.get("model_description") is None:
        fmpy_options["model_description"] = read_model_description(
            str(fmu), validate=fmpy_options.get("validate", True))
    model = fmpy_options["model_description"].modelName
    log = fmu_log.MessageLog(model, echo=(0, fmu_log.WARNING))   # ok (debug) and warnings
    logger = log.fmpy_logger(fmpy_options.pop("logger", None))
    try:
        result = simulate_fmu(str(fmu), stop_time=stop_time, output_interval=step,
                              start_values=dict(start_values or {}), input=inputs,
                              output=list(outputs) if outputs else None, logger=logger,
                              **fmpy_options)
    except FMICallException as error:
        raise log.refusal(error) from error
    finally:
        fmu_log.reinstall()
    refused = [m for m in log.messages if m[0] >= fmu_log.DISCARD]
    if refused and stop_time is not None and len(result) \
            and result["time"][-1] < float(stop_time) - 0.5 * float(step or 0.0):
        raise fmu_log.FmuRefusal("fmi2DoStep", max(m[0] for m in refused), model, log.messages)
    for status, text in refused:   # a refusal the run got over: say it all the same
        print(f"[{fmu_log.label(status).upper()}] {text}")
    return result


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
