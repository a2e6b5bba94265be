"""Shared helper of the scenario scripts: build the FMU if needed, simulate it with fmpy
(``simulate_fmu`` or a step-by-step ``FMU2Slave`` master), and save CSV and plots.

Every scenario is a ``run(..., **overrides) -> result`` function over this module.
"""
from __future__ import annotations

import csv
import sys
import time
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
for _p in (ROOT, ROOT / "fmu_src"):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

import build_fmu  # noqa: E402
from galloping import limit_cycle_amplitude  # noqa: E402

DIST = ROOT / "dist"
RESULTS = ROOT / "results"


def _newest_source_mtime() -> float:
    files = list((ROOT / "fmu_src").rglob("*.py")) + [ROOT / "build_fmu.py"]
    return max(f.stat().st_mtime for f in files)


def ensure_fmu(modes: int = 2, out_dir: Path | str = DIST) -> Path:
    """Path of the GallopingLine FMU, (re)built when missing or older than its sources."""
    path = Path(out_dir) / build_fmu.default_fmu_name(modes)
    if not path.is_file() or path.stat().st_mtime < _newest_source_mtime():
        print(f"building {path} ...", flush=True)
        build_fmu.build_galloping_line(out_dir, modes)
    return path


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


class Slave:
    """A step-by-step fmpy master around one FMU instance (for coupling, rollback and
    tests): ``with Slave(fmu, start_values) as s: s.step(0.05); s.get('q_v1')``."""

    def __init__(self, fmu: Path | str, start_values: Mapping[str, float] | None = None,
                 instance_name: str = "instance", logging_on: bool = False,
                 start_time: float = 0.0):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.md = read_model_description(str(fmu))
        self.unzipdir = extract(str(fmu))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzipdir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=instance_name)
        self.fmu.instantiate(loggingOn=logging_on)
        self.fmu.setupExperiment(startTime=start_time)
        self.fmu.enterInitializationMode()
        self.set(**dict(start_values or {}))
        self.fmu.exitInitializationMode()
        self.time = start_time

    def set(self, **values) -> None:
        """Set variables by name (Real or Integer)."""
        for name, value in values.items():
            if self.types[name] == "Integer":
                self.fmu.setInteger([self.vr[name]], [int(value)])
            else:
                self.fmu.setReal([self.vr[name]], [float(value)])

    def get(self, *names: str) -> np.ndarray:
        """Current values of the named Real variables."""
        return np.array(self.fmu.getReal([self.vr[n] for n in names]))

    def step(self, dt: float) -> None:
        """One communication step of dt [s] (raises fmpy's FMICallException on discard)."""
        self.fmu.doStep(currentCommunicationPoint=self.time, communicationStepSize=dt)
        self.time += dt

    def run(self, n_steps: int, dt: float, names: Sequence[str]) -> np.ndarray:
        """n_steps steps of dt; the named outputs after each step, shape (n_steps, len)."""
        refs = [self.vr[n] for n in names]
        out = np.empty((n_steps, len(names)))
        for i in range(n_steps):
            self.step(dt)
            out[i] = self.fmu.getReal(refs)
        return out

    def close(self) -> None:
        import shutil

        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.unzipdir, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def amplitude_table(result, keep_from: float, names: Iterable[str]) -> dict[str, float]:
    """Limit-cycle amplitude (half peak-to-peak for t >= keep_from) of each named field."""
    return {n: limit_cycle_amplitude(result["time"], result[n], keep_from) for n in names}


def save_csv(result, path: Path | str) -> Path:
    """Write a structured result array as CSV with a header row."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(result.dtype.names)
        w.writerows(result.tolist())
    return path


class Stopwatch:
    """``with Stopwatch() as sw: ...; sw.seconds`` (wall time)."""

    def __enter__(self):
        self._t0 = time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.seconds = time.perf_counter() - self._t0
