"""Run an SSP package in libcosim (``libcosimpy``), the Open Simulation Platform's master.

    from galloping_cosim.ssp import run_ssp_libcosim
    res = run_ssp_libcosim(ssp, 20.0, 0.002, record=["line.q_v1", "line.tau", "towerA.v"])
    res["time"], res["line.q_v1"]

libcosim runs a package with its fixed-step (classical Jacobi) algorithm; the project's
master with ``algorithm="jacobi"`` reproduces it to round-off (tests/test_ssp.py). By
default the run happens in a child Python process, the module
:mod:`galloping_cosim.ssp.libcosim_child` (``python -m galloping_cosim.ssp.libcosim_child
job.json``), because libcosimc 0.0.6 terminates its process when an FMU fails during
initialisation.
"""
from __future__ import annotations

import os
import re
import sys
import tempfile
import warnings
from pathlib import Path
from typing import Sequence

import numpy as np

from .common import SspRunError, _captured_output, _structured, refuse_fmi3

#: Nanoseconds per second: libcosim's times and steps are integers in nanoseconds.
_NS = 1_000_000_000
#: The child program of :func:`run_ssp_libcosim` (isolate=True), run with ``python -m``.
CHILD_MODULE = "galloping_cosim.ssp.libcosim_child"


def _to_ns(seconds: float, what: str) -> int:
    ns = int(round(float(seconds) * _NS))
    if ns <= 0 or abs(ns / _NS - float(seconds)) > 1e-12 * max(1.0, abs(float(seconds))):
        raise ValueError(f"{what} = {seconds!r} s: must be > 0 and a whole number of nanoseconds")
    return ns


_LEVELS = ("trace", "debug", "info", "warning", "error", "fatal")
_LEVEL_TAG = re.compile(r"\]\s*\[(trace|debug|info|warning|error|fatal)\]")


def _level_of(line: str) -> int | None:
    match = _LEVEL_TAG.search(line)
    return _LEVELS.index(match.group(1)) if match else None


def _echo(text: str, level: str) -> None:
    """Write the captured lines at ``level`` or above (and untagged ones) to stdout."""
    threshold = _LEVELS.index(level.lower())
    kept = [line for line in text.splitlines()
            if (_level_of(line) is None and line.strip()) or (_level_of(line) or 0) >= threshold]
    if kept:
        sys.stdout.write("\n".join(kept) + "\n")
        sys.stdout.flush()


def _reasons(text: str | None, lines: int = 20) -> str:
    """The FMUs' own messages and libcosim's warnings/errors from a captured log."""
    if text is None:
        return ""
    picked = [line for line in text.splitlines()
              if "FMI status=" in line or (_level_of(line) or 0) >= _LEVELS.index("warning")]
    picked = picked[-lines:]
    return ("libcosim log (FMU messages, warnings, errors):\n" + "\n".join(picked)) if picked \
        else "(libcosim logged no FMU message, warning or error)"


def run_ssp_libcosim(ssp_path: Path | str, stop_time: float, step: float,
                     record: Sequence[str] = ("line.q_v1", "line.tau", "towerA.v"),
                     log_level: str = "warning", isolate: bool = True,
                     timeout: float | None = None) -> np.ndarray:
    """Run an SSP package in libcosim (``libcosimpy``) with its fixed-step (Jacobi)
    algorithm, step ``step`` [s], from the package's start time to ``stop_time`` [s].

    ``record``: ``"component.variable"`` names (any Real variable of the component's FMU).
    Returns a structured array with ``time`` [s] and one float field per recorded name,
    one row per communication point after the start (``time = start + k step``,
    k = 1..n; libcosim initialises its components inside the first step, so the start
    point itself is not observed).

    libcosim's step and times are integers in nanoseconds: ``step`` and ``stop_time`` must
    be whole nanoseconds. libcosim reports an FMU's own messages (a refused step:
    fmi2Discard with the reason) only at its DEBUG level, so its log runs at DEBUG and is
    collected; the lines at ``log_level`` or above (trace, debug, info, warning, error,
    fatal) are echoed to stdout afterwards. When the run stops early, :class:`SspRunError`
    is raised with the time reached, libcosim's error message and the FMU messages,
    warnings and errors of the log.

    ``isolate`` (default): run libcosim in a child Python process. libcosimc 0.0.6 calls
    ``std::terminate`` (the process aborts, rc 134) when an FMU fails during its
    initialisation (an invalid parameter: fmi2Error/fmi2Fatal in
    fmi2ExitInitializationMode, thrown in libcosim's worker thread); in a child this
    becomes an :class:`SspRunError` with the FMU's message. ``isolate=False`` runs in this
    process (about 1 s faster; an initialisation failure then kills the caller).
    ``timeout`` [s]: of the child process (None: none).
    """
    if str(log_level).lower() not in _LEVELS:
        raise ValueError(f"log_level {log_level!r}: one of {', '.join(_LEVELS)}")
    ssp_path = Path(ssp_path).resolve()
    if not ssp_path.is_file():
        raise FileNotFoundError(ssp_path)
    _to_ns(step, "step")
    _to_ns(stop_time, "stop_time")
    refuse_fmi3(ssp_path, "libcosim (libcosimpy 0.0.6, whose FMI Library reads FMI 1.0 and 2.0)")
    for name in record:
        if not name.partition(".")[2]:
            raise ValueError(f"record {name!r}: expected 'component.variable'")
    if isolate:
        return _run_libcosim_child(ssp_path, stop_time, step, list(record), log_level, timeout)
    capture = _captured_output()
    log = capture.__enter__()
    try:
        rows = _libcosim_rows(ssp_path, stop_time, step, record, log)
    finally:
        capture.__exit__(None, None, None)
        _echo(log.final, log_level)
    return _structured(rows, list(record))


def _libcosim_rows(ssp_path: Path, stop_time: float, step: float, record: Sequence[str],
                   log) -> np.ndarray:
    """The libcosim run itself: rows (time, recorded...) after each step. ``log()``: the
    log text so far (for error messages)."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy._internal import get_last_error_message

    step_ns = _to_ns(step, "step")
    stop_ns = _to_ns(stop_time, "stop_time")
    log_output_level(CosimLogLevel.DEBUG)
    try:
        try:
            execution = CosimExecution.from_ssp_file(str(ssp_path), step_ns)
        except AssertionError as err:
            raise SspRunError(f"libcosim could not load {ssp_path.name}: "
                              f"{get_last_error_message()}\n{_reasons(log())}") from err
        slaves = {info.name.decode(): info.index for info in execution.slave_infos()}
        refs = []
        for name in record:
            inst, _, var = name.partition(".")
            if inst not in slaves:
                raise KeyError(f"record {name!r}: no component {inst!r} in {ssp_path.name} "
                               f"(components: {', '.join(sorted(slaves))})")
            found = {v.name.decode(): v for v in execution.slave_variables(slaves[inst])}
            if var not in found:
                raise KeyError(f"record {name!r}: {inst} has no variable {var!r}")
            if found[var].type != CosimVariableType.REAL.value:
                raise TypeError(f"record {name!r}: only Real variables are recorded")
            refs.append((slaves[inst], found[var].reference))
        observer = CosimObserver.create_last_value()
        execution.add_observer(observer)
        start_ns = int(execution.status().current_time)
        n_steps = (stop_ns - start_ns) // step_ns
        if n_steps < 1 or start_ns + n_steps * step_ns != stop_ns:
            raise ValueError(f"stop_time {stop_time!r} s is not the start {start_ns / _NS!r} s "
                             f"plus a whole number of steps of {step!r} s")
        by_slave: dict[int, list[int]] = {}
        for index, ref in refs:
            by_slave.setdefault(index, []).append(ref)
        rows = np.empty((n_steps, 1 + len(refs)))
        for k in range(n_steps):
            if not execution.step():
                reached = int(execution.status().current_time) / _NS
                raise SspRunError(
                    f"libcosim stopped {ssp_path.name} at t = {reached:.9g} s (step {k + 1} of "
                    f"{n_steps}, target {stop_time:g} s): "
                    f"{get_last_error_message() or 'no error message'}\n{_reasons(log())}")
            values = {}
            for index, vrs in by_slave.items():
                values.update(zip(((index, vr) for vr in vrs),
                                  observer.last_real_values(index, vrs)))
            rows[k, 0] = int(execution.status().current_time) / _NS
            rows[k, 1:] = [values[r] for r in refs]
        del observer, execution  # frees the FMU instances now, while the log is collected
    finally:
        log_output_level(CosimLogLevel.ERROR)
    return rows



def _run_libcosim_child(ssp_path: Path, stop_time: float, step: float, record: list,
                        log_level: str, timeout: float | None) -> np.ndarray:
    import json
    import signal
    import subprocess

    with tempfile.TemporaryDirectory(prefix="galloping_libcosim_") as tmp:
        tmp = Path(tmp)
        job = {"ssp": str(ssp_path), "stop_time": float(stop_time), "step": float(step),
               "record": record, "rows": str(tmp / "rows.npy"), "error": str(tmp / "error.json")}
        (tmp / "job.json").write_text(json.dumps(job))
        env = dict(os.environ)
        here = str(Path(__file__).resolve().parents[2])  # make the child import this package
        env["PYTHONPATH"] = here + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        try:
            done = subprocess.run([sys.executable, "-m", CHILD_MODULE, str(tmp / "job.json")],
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env,
                                  timeout=timeout)
        except subprocess.TimeoutExpired as err:
            output = (err.stdout or b"").decode("utf-8", "replace")
            raise SspRunError(f"libcosim run of {ssp_path.name} exceeded {timeout} s\n"
                              f"{_reasons(output)}") from None
        output = done.stdout.decode("utf-8", "replace")
        _echo(output, log_level)
        error = tmp / "error.json"
        if error.is_file():
            info = json.loads(error.read_text())
            kind = {"SspRunError": SspRunError, "KeyError": KeyError, "TypeError": TypeError,
                    "ValueError": ValueError}.get(info["type"], SspRunError)
            message = info["message"].rstrip()
            if kind is SspRunError:
                message += "\n" + _reasons(output)
            raise kind(message)
        rows_file = tmp / "rows.npy"
        if not rows_file.is_file():
            rc = done.returncode
            how = (f"was killed by signal {signal.Signals(-rc).name}" if rc < 0
                   else f"exited with rc {rc}" + (" (abort)" if rc == 134 else ""))
            raise SspRunError(
                f"libcosim's process for {ssp_path.name} {how} before the run ended (libcosimc "
                "0.0.6 terminates the process when an FMU fails during initialisation)\n"
                f"{_reasons(output)}")
        rows = np.load(rows_file)
        if done.returncode != 0:
            warnings.warn(f"libcosim's process for {ssp_path.name} wrote its results, then exited "
                          f"with rc {done.returncode}", RuntimeWarning, stacklevel=3)
    return _structured(rows, record)


__all__ = ["CHILD_MODULE", "run_ssp_libcosim"]
