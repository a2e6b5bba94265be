"""Run an SSP package with fmpy's ``simulate_ssp`` (fmpy 0.3.32, pinned in pyproject.toml).

    from galloping_cosim.ssp import run_ssp_fmpy
    res = run_ssp_fmpy(ssp, 2.0, 0.01, record=["line.q_v1", "towerA.u"])

fmpy's ``simulate_ssp`` is a fixed-step Jacobi master with its own start-up and its own
conventions (:data:`FMPY_DIFFERENCES`). What :func:`run_ssp_fmpy` does about them that
depends on fmpy's internals lives in :mod:`galloping_cosim.fmpy_workarounds`, each piece
gated on the fmpy version it was written for.
"""
from __future__ import annotations

import warnings
from pathlib import Path
from typing import Sequence

import numpy as np

from ..fmpy_workarounds.ssp_steps import step_end_times, stop_time_for
from ..fmpy_workarounds.step_reporter import located_failures
from .common import SspRunError, _structured, refuse_fmi3

FMPY_DIFFERENCES = """fmpy.ssp.simulate_ssp (fmpy 0.3.32) is a fixed-step Jacobi master, but not the same
Jacobi master as libcosim's or the project's:
1. It ignores the SSD's ParameterBindings (it reads them, then never applies them). This
   function applies them itself: the bound .ssv values become simulate_ssp's own
   `parameter_set` argument (names 'component.variable'), which it sets between
   setupExperiment and enterInitializationMode, as libcosim sets start values.
2. It starts every connector at 0.0 and sets each input connector before every doStep from
   the value transferred after the previous step: the first step of every component runs
   on inputs = 0, not on the other components' initial outputs as libcosim (which
   propagates initial values through its initialisation) and the project's master do. In
   this system the line's first step sees U = 0 and the towers' first step sees no line
   force at all: each tower is released from its static load F_static for one step, an
   impulse of about |F_static| * step, and oscillates from it (towerA.u = -1.0e-3 m after
   the first 0.01 s step; libcosim's start-up: -3.2e-6 m). The results therefore differ from
   libcosim's by that transient (a tower at zero wind does not stay at rest), not by
   round-off: measured over 2 s at 0.01 s, by 3.6 (line.q_v1) to 31 (towerA.u) times
   libcosim's largest values; a Jacobi loop with this start-up reproduces simulate_ssp bit
   for bit. (Before the towers' prediction the kicked system with the default U = 5 m/s
   failed: the line refused its step at 4.06 s at a 0.002 s step; now it runs.)
3. Its rows carry the communication point at the *start* of each step with the values at
   its end; this function shifts the time column by one step (values at time t are the
   state at t, as libcosim's).
4. It cannot set String parameters (set_value raises) and matches parameters to
   components by name prefix: component names where one is a prefix of another
   (line1, line10) are refused here.
5. Its get_connections wires an input connector that no connection feeds to the source of
   the last connection it examined (a stale loop variable): in a first version of these
   packages the unused inputs F1_* of towerA received towerB.w_ddot and towerB's F2_*
   received line.FB_z. The packages therefore declare connectors only for connected inputs
   (and every output); unconnected inputs take their parameter-set value.
6. It instantiates without logging: an FMU's reason for refusing a step is lost (the
   error names the component and the time, found by this function).
"""


class FmpySspWarning(UserWarning):
    """fmpy's simulate_ssp ran, but its start-up differs from libcosim's (see
    :data:`FMPY_DIFFERENCES`)."""


def fmpy_parameter_set(ssp_path: Path | str):
    """The package's component-level bound parameters as one ``fmpy.ssp.ssd.ParameterSet``
    with ``component.variable`` names, the form ``simulate_ssp(parameter_set=...)`` applies.
    Raises NotImplementedError where simulate_ssp cannot apply them (String values;
    component names of which one is a prefix of another)."""
    from fmpy.ssp.ssd import Parameter, ParameterSet, find_components, read_ssd

    ssd = read_ssd(str(ssp_path), validate=True)
    components = find_components(ssd.system)
    names = sorted(c.name for c in components)
    for a in names:
        for b in names:
            if a != b and b.startswith(a):
                raise NotImplementedError(
                    f"fmpy's simulate_ssp matches parameters to components by name prefix: "
                    f"{a!r} is a prefix of {b!r}, so {a}'s parameters would go to {b} too")
    parameter_set = ParameterSet(name="bound_parameters")
    for component in components:
        for binding in component.parameterBindings[:1]:  # libcosim's default set: the first
            for values in binding.parameterValues:
                for p in values.parameters:
                    if p.type not in ("Real", "Integer", "Boolean"):
                        raise NotImplementedError(
                            f"fmpy's simulate_ssp cannot set {component.name}.{p.name} "
                            f"(a {p.type}; it sets Real, Integer and Boolean only)")
                    parameter_set.parameters.append(
                        Parameter(name=f"{component.name}.{p.name}", type=p.type, value=p.value))
    return parameter_set



def run_ssp_fmpy(ssp_path: Path | str, stop_time: float, step: float,
                 record: Sequence[str] | None = ("line.q_v1", "line.tau", "towerA.v"),
                 warn: bool = True) -> np.ndarray:
    """Run an SSP package with ``fmpy.ssp.simulate_ssp`` and return ``time`` plus the
    recorded connectors (``"component.variable"``; None: every connector), one row per
    communication point after the start, like :func:`run_ssp_libcosim`.

    It runs, with the package's bound parameter values applied by this function (fmpy
    ignores bindings: :func:`fmpy_parameter_set`), and then runs the same steps as a
    Jacobi master, but from another start: every input is 0 in the first step (point 2
    below), so its results differ from libcosim's and the master's by that transient; a
    :class:`FmpySspWarning` says so unless ``warn=False``. Only connectors can be
    recorded (fmpy records the connectors, not other variables). A refused step raises
    :class:`SspRunError` naming the component and the time (on fmpy 0.3.32 only:
    :mod:`galloping_cosim.fmpy_workarounds.step_reporter`); on another fmpy whose rows are
    not laid out as 0.3.32's, RuntimeError (:mod:`galloping_cosim.fmpy_workarounds.ssp_steps`).
    """
    from fmpy.ssp.simulation import simulate_ssp

    refuse_fmi3(Path(ssp_path), "fmpy's simulate_ssp (0.3.32: FMI 2.0 slaves only)")
    parameter_set = fmpy_parameter_set(ssp_path)
    n_steps = int(round(float(stop_time) / float(step)))
    if n_steps < 1 or abs(n_steps * float(step) - float(stop_time)) > 1e-9 * float(stop_time):
        raise ValueError(f"stop_time {stop_time!r} s is not a whole number of steps of {step!r} s")
    if warn:
        warnings.warn(FmpySspWarning(
            "fmpy's simulate_ssp starts every input at 0 for the first step (towers released "
            "from their static load for one step), so its results differ from libcosim's; "
            "see galloping_cosim.ssp.FMPY_DIFFERENCES"), stacklevel=2)
    # simulate_ssp's own loop decides the number of steps (fmpy_workarounds.ssp_steps)
    with located_failures() as failure:
        try:
            result = simulate_ssp(str(ssp_path), start_time=0.0,
                                  stop_time=stop_time_for(n_steps, step),
                                  step_size=float(step), parameter_set=parameter_set)
        except Exception as err:
            where = (f" in {failure['component']}'s doStep at t = {failure['time']:.9g} s"
                     if failure else "")
            raise SspRunError(f"fmpy's simulate_ssp stopped {Path(ssp_path).name}{where}: "
                              f"{err} (simulate_ssp instantiates without logging, so the FMU's "
                              "reason is not available; run_ssp_libcosim reports it)") from err
    names = list(result.dtype.names[1:]) if record is None else list(record)
    missing = [n for n in names if n not in result.dtype.names]
    if missing:
        raise KeyError(f"fmpy records connectors only; not connectors of the package: {missing}")
    rows = np.empty((len(result), 1 + len(names)))
    rows[:, 0] = step_end_times(result, n_steps, step)  # values at t are the state at t
    for i, n in enumerate(names, start=1):
        rows[:, i] = result[n]
    return _structured(rows, names)


run_ssp_fmpy.__doc__ += "\n" + "\n".join("    " + line for line in FMPY_DIFFERENCES.splitlines())


__all__ = ["FMPY_DIFFERENCES", "FmpySspWarning", "fmpy_parameter_set", "run_ssp_fmpy"]
