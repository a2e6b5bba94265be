"""The plan of one run: every argument of :meth:`CoSimulation.run`, checked and resolved
into an immutable :class:`RunPlan` before any FMU is touched.

The plan holds what the run loop needs and nothing it changes: the time span, how the
step sizes come (:class:`FixedSteps`, a schedule, or :class:`StepControl` for the
adaptive step), the coupling algorithm and, per connection, whether its input gets the
source's new value (Gauss-Seidel) or is extrapolated, and the residual scales ``a_c``.
Times and steps are in seconds [s]; the formulas are those of the package docstring
(:mod:`galloping_cosim.master`, "Coupling algorithms" and "Adaptive step").
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from .connections import Connection
from .errors import CouplingError
from .instances import Instance
from .variables import VariableInfo

ALGORITHMS = ("gauss-seidel", "jacobi")
EXTRAPOLATIONS = ("none", "linear")
ADAPTIVE_OPTIONS = ("tolerance", "min_step", "max_step", "abs_tol")


@dataclass(frozen=True)
class FixedSteps:
    """Equal steps ``t_n = start_time + n step``, ``count`` of them, the last one ``last`` [s]
    (shorter when the span is not a multiple of ``step``)."""

    count: int
    step: float
    last: float


@dataclass(frozen=True)
class StepControl:
    """The adaptive step: halve when the coupling residual exceeds ``tolerance``
    (dimensionless), double when ``norm * 2**order <= tolerance / 2``; steps in
    ``[min_step, max_step]`` [s], the first ``initial`` [s]; ``order`` is that of the
    residual in ``h`` (1 without, 2 with linear extrapolation)."""

    tolerance: float
    min_step: float
    max_step: float
    order: int
    initial: float


@dataclass(frozen=True)
class ResidualScale:
    """A predicted Real continuous connection (index in the system's connections) that
    enters the residual norm, with its absolute scale ``a_c`` (unit of the variable)."""

    connection: int
    scale: float


@dataclass(frozen=True)
class RunPlan:
    """One run, checked. Exactly one of ``fixed``, ``schedule`` and ``control`` says how
    the steps come.

    Attributes
    ----------
    start_time, stop_time : float
        The span [s].
    tiny : float
        ``1e-12 max(1, |stop_time|, |start_time|)`` [s]: an adaptive run stops within it.
    fixed : FixedSteps or None
    schedule : tuple of float or None
        The step sizes to take, in order [s].
    control : StepControl or None
    records : tuple of str
        ``"instance.variable"`` names to record, as given.
    algorithm : {"gauss-seidel", "jacobi"}
    extrapolation : {"none", "linear"}
    refresh : bool
        ``refresh_feedthrough``.
    progress : bool
    initial_passes : int or None
        Fixed number of Gauss-Seidel passes at ``t0``; None: until settled.
    order : tuple of str
        Instance order (Gauss-Seidel order; Jacobi steps in it too).
    updated : tuple of bool
        Per connection: its input gets the source's new value in the step (Gauss-Seidel,
        source earlier in the order).
    extrapolated : tuple of bool
        Per connection: linear extrapolation (or interpolation) applies (Real, continuous
        source, ``extrapolation="linear"``).
    residual : tuple of ResidualScale
        The connections of the residual norm (adaptive only, else empty).
    """

    start_time: float
    stop_time: float
    tiny: float
    fixed: FixedSteps | None
    schedule: tuple[float, ...] | None
    control: StepControl | None
    records: tuple[str, ...]
    algorithm: str
    extrapolation: str
    refresh: bool
    progress: bool
    initial_passes: int | None
    order: tuple[str, ...]
    updated: tuple[bool, ...]
    extrapolated: tuple[bool, ...]
    residual: tuple[ResidualScale, ...]


def make_plan(instances: Mapping[str, Instance], order: Sequence[str], connections: Sequence[Connection],
              lookup: Callable[[str, str, str], VariableInfo], *, stop_time: float, step,
              start_time: float, record: Iterable[str], algorithm: str, extrapolation: str,
              adaptive: bool | Mapping[str, Any], refresh_feedthrough: bool, initial_passes: int | None,
              progress: bool | None) -> RunPlan:
    """Check the arguments of :meth:`CoSimulation.run` against the system and resolve them.

    ``instances`` and ``order``: the system's instances and their order; ``lookup(instance,
    variable, what)`` returns a :class:`VariableInfo` or raises a :class:`CouplingError`.
    The other arguments are those of :meth:`CoSimulation.run`.

    Raises
    ------
    CouplingError
        Naming the argument, its value and what is allowed.
    """
    algorithm = str(algorithm).lower().replace("_", "-")
    if algorithm in ("gauss-seidel", "gs", "gaussseidel"):
        algorithm = "gauss-seidel"
    if algorithm not in ALGORITHMS:
        raise CouplingError(f"algorithm {algorithm!r}: expected 'gauss-seidel' or 'jacobi'")
    if extrapolation not in EXTRAPOLATIONS:
        raise CouplingError(f"extrapolation {extrapolation!r}: expected 'none' or 'linear'")
    start_time = float(start_time)
    stop_time = float(stop_time)
    if not (math.isfinite(start_time) and math.isfinite(stop_time)) or stop_time <= start_time:
        raise CouplingError(f"stop_time {stop_time} must be finite and after start_time {start_time}")
    span = stop_time - start_time
    tiny = 1e-12 * max(1.0, abs(stop_time), abs(start_time))

    schedule = None
    if np.ndim(step) == 0:
        step = float(step)
        if not (step > 0 and math.isfinite(step)):
            raise CouplingError(f"step {step}: must be a positive number [s]")
    else:
        schedule = tuple(float(h) for h in step)
        if not schedule or any(not (h > 0 and math.isfinite(h)) for h in schedule):
            raise CouplingError("step: a sequence of positive step sizes [s] is expected")
        end = start_time
        for h in schedule:
            end += h
        if abs(end - stop_time) > 1e-9 * max(1.0, abs(stop_time)):
            raise CouplingError(f"step: the step sizes add up to t = {end!r} s, not stop_time = {stop_time!r} s")
        if adaptive:
            raise CouplingError("step: a sequence of step sizes cannot be combined with adaptive")

    control = None
    abs_tol = None
    if adaptive:
        if adaptive is True:
            raise CouplingError("adaptive: give a mapping with at least 'tolerance'")
        options = dict(adaptive)
        unknown = set(options) - set(ADAPTIVE_OPTIONS)
        if unknown:
            raise CouplingError(f"adaptive: unknown option(s) {sorted(unknown)} "
                                "(known: tolerance, min_step, max_step, abs_tol)")
        if "tolerance" not in options or not float(options["tolerance"]) > 0:
            raise CouplingError("adaptive: a positive 'tolerance' is required")
        max_step = float(options.get("max_step", step))
        min_step = float(options.get("min_step", max_step / 1024.0))
        if not (0 < min_step <= max_step):
            raise CouplingError(f"adaptive: need 0 < min_step ({min_step}) <= max_step ({max_step})")
        control = StepControl(tolerance=float(options["tolerance"]), min_step=min_step, max_step=max_step,
                              order=2 if extrapolation == "linear" else 1,
                              initial=min(max(step, min_step), max_step))
        abs_tol = options.get("abs_tol")
        for name, inst in instances.items():
            cs = inst.md.coSimulation
            if not cs.canGetAndSetFMUstate:
                raise CouplingError(f"adaptive: instance {name!r} ({inst.label}) cannot get and set its state "
                                    "(canGetAndSetFMUstate is false), so a step cannot be rolled back")
            if not cs.canHandleVariableCommunicationStepSize:
                raise CouplingError(f"adaptive: instance {name!r} ({inst.label}) cannot handle a variable "
                                    "communication step size")

    fixed = None
    if control is None and schedule is None:
        fixed = _fixed_steps(instances, span, step)
    if schedule is not None and len(set(schedule)) > 1:
        for name, inst in instances.items():
            if not inst.md.coSimulation.canHandleVariableCommunicationStepSize:
                raise CouplingError(f"step: instance {name!r} ({inst.label}) cannot handle a variable step size")

    records = _records(record, lookup)

    if control is not None:
        expected = span / min(control.initial, control.max_step)
    elif schedule is not None:
        expected = len(schedule)
    else:
        expected = fixed.count
    if progress is None:
        progress = expected > 10_000

    if initial_passes is not None and (isinstance(initial_passes, bool) or int(initial_passes) != initial_passes
                                       or initial_passes < 1):
        raise CouplingError(f"initial_passes {initial_passes!r}: expected None or an integer >= 1")

    position = {name: i for i, name in enumerate(order)}
    gs = algorithm == "gauss-seidel"
    updated = tuple(gs and position[c.src_instance] < position[c.dst_instance] for c in connections)
    extrapolated = tuple(extrapolation == "linear" and c.continuous for c in connections)
    residual = ()
    if control is not None:
        residual = _residual_scales(instances, connections, updated, abs_tol)

    return RunPlan(start_time=start_time, stop_time=stop_time, tiny=tiny, fixed=fixed, schedule=schedule,
                   control=control, records=records, algorithm=algorithm, extrapolation=extrapolation,
                   refresh=bool(refresh_feedthrough), progress=bool(progress),
                   initial_passes=None if initial_passes is None else int(initial_passes),
                   order=tuple(order), updated=updated, extrapolated=extrapolated, residual=residual)


def _fixed_steps(instances: Mapping[str, Instance], span: float, step: float) -> FixedSteps:
    """Equal steps over ``span`` [s]; a shorter last step needs variable-step FMUs."""
    n = span / step
    n_full = round(n)
    if abs(n_full * step - span) <= 1e-9 * step and n_full >= 1:
        n_steps, last = n_full, step
    else:
        n_steps = int(math.floor(n + 1e-9)) + 1
        last = span - (n_steps - 1) * step
    if abs(last - step) > 1e-9 * step:
        for name, inst in instances.items():
            if not inst.md.coSimulation.canHandleVariableCommunicationStepSize:
                raise CouplingError(f"step: the span {span} s is not a multiple of the step {step} s and "
                                    f"instance {name!r} ({inst.label}) cannot handle a variable step size")
    return FixedSteps(count=n_steps, step=step, last=last)


def _records(record: Iterable[str], lookup) -> tuple[str, ...]:
    """The recorded names, checked: ``"instance.variable"`` of a Real, Integer,
    Enumeration or Boolean variable, each once, not ``"time"``."""
    records = []
    for name in record:
        if not isinstance(name, str):
            raise CouplingError(f"record: {name!r} is not an 'instance.variable' name")
        instance, dot, variable = name.partition(".")
        if not dot:
            raise CouplingError(f"record: {name!r} is not an 'instance.variable' name")
        info = lookup(instance, variable, f"record {name!r}")
        if info.type not in ("Real", "Integer", "Enumeration", "Boolean"):
            raise CouplingError(f"record {name!r}: variables of type {info.type} cannot be recorded")
        if name in records or name == "time":
            raise CouplingError(f"record: {name!r} is given twice (or is 'time')")
        records.append(name)
    return tuple(records)


def _residual_scales(instances: Mapping[str, Instance], connections: Sequence[Connection],
                     updated: Sequence[bool], abs_tol) -> tuple[ResidualScale, ...]:
    """The predicted Real continuous connections and their scales ``a_c``: ``abs_tol`` (a
    number, or a mapping by connection text or destination; the destination wins when
    both are given), else the source's ``nominal``, else 1."""
    residual = []
    for index, c in enumerate(connections):
        if updated[index] or not c.continuous:
            continue
        scale = None
        if isinstance(abs_tol, Mapping):
            for key in (c.text, c.destination):
                if key in abs_tol:
                    scale = float(abs_tol[key])
            unknown = set(abs_tol) - {cc.text for cc in connections} - {cc.destination for cc in connections}
            if unknown:
                raise CouplingError(f"adaptive abs_tol: {sorted(unknown)} name no connection "
                                    "(use 'a.x -> b.u' or the destination 'b.u')")
        elif abs_tol is not None:
            scale = float(abs_tol)
        if scale is None:
            nominal = instances[c.src_instance].vars[c.src_variable].nominal
            scale = abs(nominal) if nominal else 1.0
        if not scale > 0:
            raise CouplingError(f"adaptive abs_tol of {c.text!r}: must be positive, got {scale}")
        residual.append(ResidualScale(connection=index, scale=scale))
    return tuple(residual)
