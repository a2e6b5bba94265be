"""Work-arounds for fmpy 0.3.32's ``simulate_ssp``, in one place, each gated on that version.

The project pins ``fmpy==0.3.32`` (pyproject.toml). :func:`galloping_cosim.ssp.run_ssp_fmpy`
relies on three things that version does and that nothing promises for another one; each
module here holds one of them and checks, before it acts, that the running fmpy is the
version it was written for (:func:`applies`, :func:`gate`):

- ``step_reporter``: fmpy's exception for a refused ``doStep`` names neither the component
  nor the time, and ``simulate_ssp`` instantiates without logging. The work-around wraps
  ``fmpy.ssp.simulation.do_step`` (a monkey-patch, restored afterwards) to remember both.
  On another version it does **not** patch (a :class:`FmpyWorkaroundWarning` says so): the
  error of a stopped run then lacks the component and the time. It can go when fmpy's
  error names the component and the time, or when ``simulate_ssp`` takes a logger.
- ``ssp_steps``: ``simulate_ssp`` loops ``while time < stop_time: ...; time += step``
  (a stop time half a step short of n steps gives exactly n steps whatever the round-off)
  and stamps each row with the time at the *start* of its step while the values are
  those at its end (shifted by one step here). On another version the warning is given
  and the row layout is checked instead of assumed: a layout other than 0.3.32's is
  refused with a clear message, never re-stamped silently. It can go when
  ``simulate_ssp`` takes a number of steps and stamps rows at the end of their step.

Not gated, because each is right on any fmpy version: the bound parameters passed as
``simulate_ssp``'s own ``parameter_set`` argument (0.3.32 ignores the package's bindings; a
version that applied them would get the same values twice), the refusal of String
parameters and of component names that prefix one another (a refusal, never a patch), and
packages with connectors for connected inputs only (valid SSP for every importer). See
:data:`galloping_cosim.ssp.FMPY_DIFFERENCES`.

The project's master (``galloping_cosim.master``) also depends on fmpy 0.3.32's
``fmpy.logging.addLoggerProxy`` keeping one logger per process; that is no patch of fmpy
and lives there. This package imports only the standard library; fmpy is imported when a
work-around runs.
"""
from __future__ import annotations

import functools
import warnings

#: The fmpy release these work-arounds were written for and measured against (pinned in
#: pyproject.toml).
WRITTEN_FOR = "0.3.32"


class FmpyWorkaroundWarning(RuntimeWarning):
    """The running fmpy is not the version a work-around was written for: the work-around
    is skipped (or checks instead of assuming), and the warning says what that changes."""


@functools.lru_cache(maxsize=1)
def fmpy_version() -> str | None:
    """Version of the fmpy that ``import fmpy`` gives here (its ``__version__``; the
    installed metadata as fallback), or None when fmpy is absent."""
    try:
        import fmpy
    except ImportError:
        fmpy = None
    version = getattr(fmpy, "__version__", None)
    if version:
        return str(version)
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as installed
    try:
        return installed("fmpy")
    except PackageNotFoundError:
        return None


def applies() -> bool:
    """True when the importable fmpy is the version the work-arounds were written for."""
    return fmpy_version() == WRITTEN_FOR


def gate(workaround: str, otherwise: str, stacklevel: int = 3) -> bool:
    """True when ``workaround`` (its module name, for the message) may act as written.

    On another fmpy version (or none) it warns with :class:`FmpyWorkaroundWarning`, naming
    the work-around, both versions and ``otherwise`` (what happens instead), and returns
    False: the caller then must not patch fmpy.
    """
    if applies():
        return True
    warnings.warn(FmpyWorkaroundWarning(
        f"galloping_cosim.fmpy_workarounds.{workaround} was written for fmpy {WRITTEN_FOR}, "
        f"this is fmpy {fmpy_version()}: {otherwise}. Check the work-around against this "
        "version, then update WRITTEN_FOR or delete it."), stacklevel=stacklevel)
    return False


__all__ = ["WRITTEN_FOR", "FmpyWorkaroundWarning", "applies", "fmpy_version", "gate"]
