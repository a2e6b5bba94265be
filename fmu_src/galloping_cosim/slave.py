"""A step-by-step fmpy master around one FMU instance, for scripts, tests and rollback.

    from galloping_cosim.slave import Slave
    with Slave("dist/GallopingLine.fmu", {"U": 5.0}) as line:
        line.step(0.05)
        print(line.get("q_v1", "tau"))

A call the FMU refuses raises :class:`~galloping_cosim.fmu_log.FmuRefusal` (fmpy's
``FMICallException``, same ``status``) quoting the FMU's messages, e.g. "GallopingLine:
fmi2ExitInitializationMode failed with status 4 (fatal): GallopingLine: invalid parameter
D = 0.0: must be in (0, 1] (...)". The messages are printed as fmpy prints them, and kept
(``messages``, the last 50).

For several coupled FMUs use :mod:`galloping_cosim.master`.
"""
from __future__ import annotations

import functools
import shutil
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
from fmpy.fmi1 import FMICallException

from . import fmu_log


def _quoting_the_fmu(method):
    """fmpy's FMICallException of a call becomes an FmuRefusal with the FMU's messages."""
    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        try:
            return method(self, *args, **kwargs)
        except fmu_log.FmuRefusal:
            raise
        except FMICallException as error:
            raise self._log.refusal(error) from error
    return wrapper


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
        self._log = fmu_log.MessageLog(self.md.modelName)
        self._callbacks, self._log_id = fmu_log.callbacks_for(self._log)
        self.time = start_time
        self._closed = False
        try:
            self._start(start_values, logging_on, start_time)
        except BaseException:
            self._release(instantiated=getattr(self.fmu, "component", None) is not None)
            raise

    @property
    def messages(self) -> list:
        """The FMU's latest log messages, [(status, text)] (at most 50)."""
        return list(self._log.messages)

    @_quoting_the_fmu
    def _start(self, start_values, logging_on, start_time):
        self.fmu.instantiate(callbacks=self._callbacks, loggingOn=logging_on)
        self.fmu.setupExperiment(startTime=start_time)
        self.fmu.enterInitializationMode()
        self.set(**dict(start_values or {}))
        self.fmu.exitInitializationMode()

    @_quoting_the_fmu
    def set(self, **values) -> None:
        """Set variables by name (Real, Integer, Boolean or String)."""
        for name, value in values.items():
            if name not in self.types:
                raise KeyError(f"{name!r} is not a variable of {self.md.modelName}")
            kind = self.types[name]
            if kind in ("Integer", "Enumeration"):
                self.fmu.setInteger([self.vr[name]], [int(value)])
            elif kind == "Boolean":
                self.fmu.setBoolean([self.vr[name]], [bool(value)])
            elif kind == "String":
                self.fmu.setString([self.vr[name]], [str(value)])
            else:
                self.fmu.setReal([self.vr[name]], [float(value)])

    def get(self, *names: str) -> np.ndarray:
        """Current values of the named Real variables."""
        return np.array(self.fmu.getReal([self.vr[n] for n in names]))

    @_quoting_the_fmu
    def step(self, dt: float) -> None:
        """One communication step of dt [s] (raises FmuRefusal, an fmpy FMICallException,
        on discard, with the FMU's message)."""
        self.fmu.doStep(currentCommunicationPoint=self.time, communicationStepSize=dt)
        self.time += dt

    @_quoting_the_fmu
    def run(self, n_steps: int, dt: float, names: Sequence[str]) -> np.ndarray:
        """n_steps steps of dt; the named outputs after each step, shape (n_steps, len)."""
        refs = [self.vr[n] for n in names]
        out = np.empty((n_steps, len(names)))
        for i in range(n_steps):
            self.step(dt)
            out[i] = self.fmu.getReal(refs)
        return out

    def close(self) -> None:
        """Terminate and free the instance, remove its extracted folder (once)."""
        if self._closed:
            return
        try:
            self.fmu.terminate()
        finally:
            self._release(instantiated=True)

    def _release(self, instantiated: bool) -> None:
        self._closed = True
        try:
            if instantiated:
                self.fmu.freeInstance()
        finally:
            fmu_log.forget(self._log_id)
            shutil.rmtree(self.unzipdir, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
