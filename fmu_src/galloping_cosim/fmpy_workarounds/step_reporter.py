"""Which component's ``doStep`` failed in fmpy 0.3.32's ``simulate_ssp``, and when.

fmpy 0.3.32's ``simulate_ssp`` steps every component through the module-level function
``fmpy.ssp.simulation.do_step(component, time, step_size)``; when an FMU refuses a step,
the exception it raises names neither the component nor the communication point, and the
FMUs were instantiated without logging, so their own reason is lost too.
:func:`located_failures` replaces that function for the duration of a ``with`` block by a
wrapper that records ``component`` (the SSD component name) and ``time`` [s] of a failing
step, and restores fmpy's function afterwards, also when the block raises.

Version gate: only on fmpy :data:`~galloping_cosim.fmpy_workarounds.WRITTEN_FOR`, and only
while ``do_step`` is still the module-level function with that signature. On another
version nothing is patched and a :class:`~galloping_cosim.fmpy_workarounds.FmpyWorkaroundWarning`
says so; the yielded dict then stays empty (the error of a stopped run lacks the component
and the time). Delete this module when fmpy's error names the component and the time, or
when ``simulate_ssp`` takes a logger.
"""
from __future__ import annotations

import inspect
import warnings
from contextlib import contextmanager

from . import WRITTEN_FOR, FmpyWorkaroundWarning, gate

#: The parameters of fmpy 0.3.32's ``fmpy.ssp.simulation.do_step``.
_SIGNATURE = ("component", "time", "step_size")
#: What a skipped work-around changes (for the warning).
_SKIPPED = ("fmpy.ssp.simulation.do_step is not patched, so an error of simulate_ssp does "
            "not name the component and the time")


@contextmanager
def located_failures():
    """While the block runs, fmpy's ``do_step`` notes a failing step in the yielded dict
    (``{"component": name, "time": t [s]}``; empty while no step failed, and always empty
    where the work-around does not apply). fmpy's own exception propagates unchanged."""
    failure: dict = {}
    if not gate("step_reporter", _SKIPPED, stacklevel=4):
        yield failure
        return
    import fmpy.ssp.simulation as simulation

    original = getattr(simulation, "do_step", None)
    try:
        parameters = tuple(inspect.signature(original).parameters)
    except (TypeError, ValueError):  # absent, or not a Python function
        parameters = None
    if parameters != _SIGNATURE:  # an fmpy 0.3.32 that is not the released one
        warnings.warn(FmpyWorkaroundWarning(
            f"galloping_cosim.fmpy_workarounds.step_reporter: fmpy.ssp.simulation.do_step "
            f"takes {parameters}, not {_SIGNATURE} as in the fmpy {WRITTEN_FOR} release: "
            f"{_SKIPPED}"), stacklevel=3)
        yield failure
        return

    def do_step(component, time, step_size):
        try:
            original(component, time, step_size)
        except Exception:
            failure.update(component=component.name, time=time)
            raise
    simulation.do_step = do_step
    try:
        yield failure
    finally:
        simulation.do_step = original


__all__ = ["located_failures"]
