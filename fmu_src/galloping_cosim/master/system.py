"""The system: :class:`CoSimulation`, a set of coupled FMI 2.0 co-simulation FMU instances.

It extracts the FMUs, validates connections and start values, creates the instances,
hands each :meth:`CoSimulation.run` to a :class:`~galloping_cosim.master.run.Run` built
from a checked :class:`~galloping_cosim.master.plan.RunPlan`, and frees everything in
:meth:`CoSimulation.close`. The package docstring (:mod:`galloping_cosim.master`)
describes the life cycle, the algorithms and the adaptive step.
"""
from __future__ import annotations

import os
import shutil
import warnings
import weakref
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from .connections import ARROW, Connection, validate_connections
from .errors import CoSimulationError, CouplingError, close_matches
from .instances import STATUS, Instance, find_variable, unregister_log_target
from .plan import make_plan
from .results import CoSimulationResult
from .run import Run
from .variables import VariableInfo, validate_start_values, variable_info

__all__ = ["CoSimulation"]


class CoSimulation:
    """A system of coupled FMI 2.0 co-simulation FMU instances.

    Parameters
    ----------
    fmus : mapping of str to path
        ``{instance name: FMU file or extracted FMU folder}``. Instance names may not
        contain dots or whitespace. The same file may serve several instances (it is
        extracted once). The mapping's order is the default Gauss-Seidel order.
    connections : iterable of str or (str, str), optional
        ``"src.var -> dst.var"``: the source must be an output, the destination an
        input of the same type (Real, Integer/Enumeration or Boolean), with the same unit
        when both declare one; an input may be fed by one connection only.
    start_values : mapping, optional
        ``{instance: {variable: value}}``, set by type during initialization (see the
        module docstring).
    order : sequence of str, optional
        Gauss-Seidel order of the instances (default: the order of ``fmus``).
    validate : bool, optional
        Validate model descriptions against the FMI schema (fmpy), default True.
    log_level : str or None, optional
        FMU log messages at or above this status (``"ok"``, ``"warning"``, ``"discard"``,
        ``"error"``, ``"fatal"``) are printed to stderr; None prints none. All messages
        are kept (the last 50 per instance) and the relevant ones are quoted in errors.
        Default ``"warning"``. (fmpy formats messages in a C proxy that holds one logger
        per process; the master installs one dispatcher there and routes each message by
        the ``componentEnvironment`` its instance was created with.)

    Raises
    ------
    CouplingError
        Unknown instance or variable, wrong causality, type or unit, an input fed twice,
        a bad start value, or an FMU that is not FMI 2.0 co-simulation.
    """

    def __init__(self, fmus: Mapping[str, str | os.PathLike], connections: Iterable = (),
                 start_values: Mapping[str, Mapping[str, Any]] | None = None,
                 order: Sequence[str] | None = None, *, validate: bool = True,
                 log_level: str | None = "warning"):
        from fmpy import extract, read_model_description

        if not fmus:
            raise CouplingError("no FMUs given")
        if log_level is not None and log_level not in STATUS:
            raise CouplingError(f"log_level {log_level!r}: expected one of {STATUS[:5]} or None")
        level = None if log_level is None else STATUS.index(log_level)
        self._closed = False
        self._temp_dirs: list[str] = []
        self._finalizer = weakref.finalize(self, remove_dirs, self._temp_dirs)
        self._instances: dict[str, Instance] = {}
        self._fatal = False
        try:
            extracted: dict[str, tuple] = {}
            for name, path in fmus.items():
                if not isinstance(name, str) or not name or "." in name or any(c.isspace() for c in name) \
                        or ARROW in name:
                    raise CouplingError(f"instance name {name!r}: must be a non-empty string without dots, "
                                        "whitespace or '->'")
                path = Path(path)
                if not path.exists():
                    raise CouplingError(f"instance {name!r}: FMU {str(path)!r} does not exist")
                key = os.path.realpath(path)
                if key not in extracted:
                    try:
                        md = read_model_description(str(path), validate=validate)
                    except Exception as error:
                        raise CouplingError(f"instance {name!r}: cannot read the model description of "
                                            f"{str(path)!r}: {error}") from error
                    if md.fmiVersion != "2.0" or md.coSimulation is None:
                        raise CouplingError(f"instance {name!r}: {path.name} is not an FMI 2.0 co-simulation FMU "
                                            f"(fmiVersion {md.fmiVersion}, co-simulation "
                                            f"{'yes' if md.coSimulation is not None else 'no'})")
                    if path.is_dir():
                        unzipdir = str(path)
                    else:
                        unzipdir = extract(str(path))
                        self._temp_dirs.append(unzipdir)
                    vars_ = {v.name: variable_info(v) for v in md.modelVariables}
                    extracted[key] = (md, unzipdir, vars_)
                md, unzipdir, vars_ = extracted[key]
                users = [n for n, i in self._instances.items() if os.path.realpath(i.path) == key]
                if users and md.coSimulation.canBeInstantiatedOnlyOncePerProcess:
                    raise CouplingError(f"instance {name!r}: {path.name} can be instantiated only once per "
                                        f"process (canBeInstantiatedOnlyOncePerProcess) and {users[0]!r} uses it")
                self._instances[name] = Instance(name, path, unzipdir, md, vars_, path.name, level)

            if order is None:
                order = list(self._instances)
            order = list(order)
            if sorted(order) != sorted(self._instances) or len(set(order)) != len(order):
                raise CouplingError(f"order {order}: must list every instance exactly once "
                                    f"(instances: {list(self._instances)})")
            self.order: list[str] = order

            self.connections: list[Connection] = validate_connections(connections, self._variable)
            self.start_values: dict[str, dict[str, Any]] = validate_start_values(
                start_values or {}, self._instances, self._variable)

            for name in self.order:
                instance = self._instances[name]
                try:
                    instance.instantiate()
                except Exception as error:
                    raise CouplingError(f"instance {name!r} ({instance.label}): fmi2Instantiate failed: "
                                        f"{error}{instance.quote_messages()}") from error
        except BaseException:
            self.close()
            raise


    # --- validation -----------------------------------------------------------------------
    def _variable(self, instance: str, variable: str, what: str) -> VariableInfo:
        """The :class:`VariableInfo` of ``instance.variable``, or a :class:`CouplingError` naming ``what``."""
        return find_variable(self._instances, instance, variable, what)

    # --- information ----------------------------------------------------------------------
    @property
    def instances(self) -> tuple[str, ...]:
        """Instance names in Gauss-Seidel order."""
        return tuple(self.order)

    def variables(self, instance: str, causality: str | Iterable[str] | None = None) -> dict[str, VariableInfo]:
        """Variables of an instance's FMU (see :func:`variables`)."""
        if instance not in self._instances:
            raise CouplingError(f"unknown instance {instance!r}{close_matches(instance, self._instances)}")
        keep = None if causality is None else ({causality} if isinstance(causality, str) else set(causality))
        return {n: v for n, v in self._instances[instance].vars.items() if keep is None or v.causality in keep}

    def get(self, name: str):
        """Read the current value of ``"instance.variable"`` from its FMU.

        Parameters
        ----------
        name : str
            ``"instance.variable"``.

        Returns
        -------
        float, int, bool or str
        """
        instance, _, variable = name.partition(".")
        info = self._variable(instance, variable, f"get {name!r}")
        slave = self._require_slave(instance)
        getter = {"Real": slave.getReal, "Integer": slave.getInteger, "Enumeration": slave.getInteger,
                  "Boolean": slave.getBoolean, "String": slave.getString}[info.type]
        value = getter([info.value_reference])[0]
        return bool(value) if info.type == "Boolean" else value

    def _require_slave(self, name):
        if self._closed:
            raise CouplingError("the system is closed")
        inst = self._instances[name]
        if inst.slave is None or inst.state in ("freed", "fatal"):
            raise CouplingError(f"instance {name!r} is not available (state {inst.state})")
        return inst.slave

    @staticmethod
    def _quote_messages(instance, min_status=1):
        return instance.quote_messages(min_status)

    # --- run ------------------------------------------------------------------------------
    def run(self, stop_time: float, step: float | Sequence[float], *, start_time: float = 0.0,
            record: Iterable[str] = (), algorithm: str = "gauss-seidel", extrapolation: str = "none",
            adaptive: bool | Mapping[str, Any] = False, refresh_feedthrough: bool = False,
            initial_passes: int | None = None, progress: bool | None = None) -> CoSimulationResult:
        """Initialize every instance and run the coupled system from ``start_time`` to ``stop_time``.

        Parameters
        ----------
        stop_time : float
            End of the run [s].
        step : float or sequence of float
            Communication step [s]. A number: fixed steps ``t_n = start_time + n step``
            (a shorter last step if the span is not a multiple); with ``adaptive`` the
            initial step. A sequence: the step sizes to take, one after the other (their
            sum must reach ``stop_time``; e.g. ``result.stats.step_sizes`` of an earlier
            run).
        start_time : float, optional
            Start of the run [s], default 0.
        record : iterable of str, optional
            ``"instance.variable"`` names to record at every communication point. A
            connected input is recorded as the value of its source at that point.
        algorithm : {"gauss-seidel", "jacobi"}, optional
        extrapolation : {"none", "linear"}, optional
            How inputs are held during a step (module docstring).
        adaptive : bool or mapping, optional
            False (fixed steps) or a mapping with ``tolerance`` (residual norm,
            dimensionless; required), ``min_step`` [s] (default ``max_step / 1024``),
            ``max_step`` [s] (default ``step``) and ``abs_tol`` (absolute scale ``a_c`` of
            the residual, in the connected variable's unit: a number, or a dict by
            connection text or destination name; default the source's nominal or 1).
        refresh_feedthrough : bool, optional
            Make each communication point consistent for outputs with direct feedthrough
            (module docstring). Default False (classical master).
        initial_passes : int or None, optional
            Gauss-Seidel propagation passes at ``t0``: None (default) until the connected
            values settle (at most 50), or exactly this many (>= 1).
        progress : bool or None, optional
            Print progress to stderr (percent of simulated time, wall time, estimated
            remaining time): a line each further 10 % of the span but at most one per
            2 s of wall time (and at least one per 30 s), and a final line. None (default):
            only when the run is expected to take more than 10,000 steps.

        Returns
        -------
        CoSimulationResult

        Raises
        ------
        CouplingError
            Invalid arguments or recorded names.
        CoSimulationError
            An FMI call failed (``error.result`` holds what was recorded so far).
        """
        if self._closed:
            raise CouplingError("the system is closed")
        if self._fatal:
            raise CouplingError("an instance returned fmi2Fatal earlier: the system cannot run again")
        plan = make_plan(self._instances, self.order, self.connections, self._variable, stop_time=stop_time,
                         step=step, start_time=start_time, record=record, algorithm=algorithm,
                         extrapolation=extrapolation, adaptive=adaptive, refresh_feedthrough=refresh_feedthrough,
                         initial_passes=initial_passes, progress=progress)
        self._prepare_instances()
        run = Run(self._instances, self.connections, self.start_values, plan)
        try:
            return run.execute()
        finally:
            if run.fatal:
                self._fatal = True

    def _prepare_instances(self):
        """Bring every instance back to the state after fmi2Instantiate (before a new run).

        fmi2Terminate if still initialized, then fmi2Reset; if the reset fails, the
        instance is freed and instantiated again.
        """
        for name in self.order:
            inst = self._instances[name]
            if inst.state == "instantiated":
                continue
            slave = inst.slave
            try:
                if inst.state in ("initialized", "step_failed"):
                    slave.terminate()
                slave.reset()
                inst.state = "instantiated"
                continue
            except Exception as error:
                reason = f"{type(error).__name__}: {error}"
            try:
                slave.freeInstance()
                inst.slave = None
                inst.state = "freed"
                unregister_log_target(inst.log_id)
                inst.instantiate()
            except Exception as error:
                raise CoSimulationError(
                    f"instance {name!r} ({inst.label}): cannot be reset ({reason}) nor instantiated again "
                    f"({type(error).__name__}: {error}){inst.quote_messages()}", instance=name,
                    function="fmi2Instantiate") from error


    # --- close ----------------------------------------------------------------------------
    def close(self) -> None:
        """Terminate and free every instance and delete the temporary extraction folders.

        Safe to call more than once and after a failed run. An instance that returned
        fmi2Fatal is not freed (FMI 2.0 allows no further call on it).
        """
        if self._closed:
            return
        self._closed = True
        problems = []
        for name in reversed(list(self._instances)):
            inst = self._instances[name]
            slave = inst.slave
            if slave is None:
                continue
            if inst.state in ("initialized", "step_failed"):
                try:
                    slave.terminate()
                except Exception as error:  # a failing terminate must not stop the clean-up
                    problems.append(f"{name}: fmi2Terminate: {error}")
            if inst.state != "fatal":
                try:
                    slave.freeInstance()
                except Exception as error:
                    problems.append(f"{name}: fmi2FreeInstance: {error}")
                inst.state = "freed"
                unregister_log_target(inst.log_id)
            inst.slave = None
        self._finalizer()
        if problems:
            warnings.warn("CoSimulation.close: " + "; ".join(problems), RuntimeWarning, stacklevel=2)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        self.close()
        return False

    def __repr__(self):
        state = "closed" if self._closed else "open"
        return (f"<CoSimulation {state}: {', '.join(f'{n}={i.label}' for n, i in self._instances.items())}; "
                f"{len(getattr(self, 'connections', []))} connections>")


def remove_dirs(dirs):
    """Delete the temporary extraction folders ``dirs`` (a list, emptied)."""
    for d in dirs:
        shutil.rmtree(d, ignore_errors=True)
    dirs.clear()
