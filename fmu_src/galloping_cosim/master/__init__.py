"""Coupling master for FMI 2.0 co-simulation FMUs, on fmpy's low-level ``FMU2Slave``.

Works with any FMI 2.0 co-simulation FMU; it knows nothing of the models it couples::

    from galloping_cosim.master import CoSimulation

    with CoSimulation(
            fmus={"plant": "Plant.fmu", "controller": "Controller.fmu"},
            connections=["plant.y -> controller.u", "controller.y -> plant.u"],
            start_values={"plant": {"m": 2.0}, "controller": {"k_p": 10.0}}) as system:
        result = system.run(stop_time=10.0, step=0.01, record=["plant.y", "controller.y"])
    result["plant.y"], result.time, result.stats.steps

Life cycle of an instance
-------------------------
:class:`CoSimulation` extracts each distinct FMU file once (``fmpy.extract``; an already
extracted folder is used as it is), reads its model description, validates the
connections and start values against it, and creates one ``FMU2Slave`` per instance
name (``fmi2Instantiate``). :meth:`CoSimulation.run` then, for every instance:
``fmi2SetupExperiment(start_time)``; sets the start values of variables with
``initial="approx"`` (only allowed before initialization); ``fmi2EnterInitializationMode``;
sets every other start value (parameters, inputs, ...) by type;
``fmi2ExitInitializationMode``. Then the **initial propagation** at ``t0``: Gauss-Seidel
passes in the instance order (each instance gets its connected inputs from the current
outputs of their sources, then its outputs are read again), by default repeated until no
connected value changes by more than a few ulps (an algebraic loop through outputs with
direct feedthrough converges geometrically), at most 50 passes (a warning if it has not
settled by then); ``run(initial_passes=n)`` makes exactly ``n`` passes instead.
``stats.initial_passes`` says how many were made.
At the end of a run every instance is terminated (``fmi2Terminate``); a further run first
resets it (``fmi2Reset``). :meth:`CoSimulation.close` (or leaving the ``with`` block)
frees the instances and deletes the temporary extraction folders.

Coupling algorithms (one macro step from ``t`` to ``t + h``)
------------------------------------------------------------
``u_c(t)`` is the value of the source output of connection ``c`` at communication point
``t``. In FMI 2.0 co-simulation (without input derivatives) an input is held constant
during ``doStep``; the *held* value is:

``algorithm="gauss-seidel"`` (default)
    Instances step one after the other in the instance order (``order=``, default: the
    order of the ``fmus`` mapping). An input whose source instance has already stepped in
    this macro step ("updated" input) gets the source's new output ``u_c(t+h)``; with
    ``extrapolation="linear"`` it gets ``(u_c(t) + u_c(t+h)) / 2``, the mean over the step
    of the linear interpolant. Any other input ("predicted": source later in the order,
    or the instance itself) is handled as in Jacobi.
``algorithm="jacobi"``
    Every instance steps on the values of the previous communication point (libcosim's
    fixed-step algorithm): ``u_c(t)``; with ``extrapolation="linear"`` the line through
    the last two communication points, ``u_c(t) + s_c h / 2`` with
    ``s_c = (u_c(t) - u_c(t_prev)) / (t - t_prev)``, i.e. the mean of the extrapolated
    line over the step (``s_c = 0`` at the first step). This makes zero-order-hold
    coupling (order 1 in ``h``) second order.

Extrapolation and interpolation apply only to Real connections whose source has
``variability="continuous"``; Integer, Boolean and discrete Real values are held.

**Consistent communication points** (``refresh_feedthrough=True``, opt-in): after the
step, one Gauss-Seidel pass at ``t + h`` sets each instance's connected inputs to the new
source values ``u_c(t+h)`` and reads its outputs again, so that outputs with direct
feedthrough (an output that is an algebraic function of an input, e.g. a force computed
from an input displacement) are those of the new inputs rather than of the value held
during the step. An instance is skipped when the model description's
``ModelStructure/Outputs`` ``dependencies`` say that none of the outputs the master reads
depends on a connected input (pythonfmu writes no dependencies: then it is never skipped).
A chain of feedthrough against the instance order needs more than one pass: it is
resolved to one communication step of delay. The default, ``refresh_feedthrough=False``,
is the classical master (libcosim, ``fmpy.ssp``): outputs are read right after
``doStep`` only, so a feedthrough output at ``t + h`` is that of the input held during
the step; with feedthrough outputs on connections this loses the second order of linear
extrapolation (the tests measure order 1 instead of 2). Jacobi is then the classical
fixed-step Jacobi (the tests compare it with an independent ``FMU2Slave`` loop: equal to
1e-14).

Adaptive step (``adaptive=dict(tolerance=..., min_step=..., max_step=...)``)
----------------------------------------------------------------------------
Requires ``canGetAndSetFMUstate`` and ``canHandleVariableCommunicationStepSize`` of every
FMU. Before each macro step the master saves every instance's state
(``fmi2GetFMUstate``). After the step it computes the **coupling residual** of every
*predicted* Real continuous connection (all connections for Jacobi; for Gauss-Seidel
those whose destination steps before its source, or on itself)::

    r_c = |p_c - u_c(t+h)| / (|u_c(t+h)| + a_c)

where ``p_c`` is the value that the held input predicted for the end of the step
(``u_c(t)`` without extrapolation, ``u_c(t) + s_c h`` with linear extrapolation) and
``u_c(t+h)`` the source output at the end of the step (after the feedthrough refresh
when it is on);
``a_c`` is an absolute scale in the unit of the connected variable: ``abs_tol`` (a number
for every connection, or a dict by connection text ``"a.x -> b.u"`` or destination
``"b.u"``), else the source variable's ``nominal``, else 1. The residual norm is
``max_c r_c`` (dimensionless). When it exceeds ``tolerance`` every instance is restored
(``fmi2SetFMUstate``), the step is halved (not below ``min_step``) and retried. A step
that still fails at ``min_step`` is accepted and counted in ``stats.forced`` (a warning
at the end). After an accepted step whose residual is "easy",
``norm * 2**p <= tolerance / 2`` (``p`` = 1 without, 2 with extrapolation: the order of
the residual in ``h``), the step is doubled (up to ``max_step``). A step that an FMU
discards (fmi2Discard) is rolled back and halved the same way (``stats.discarded``); at
``min_step`` it raises. Saved states are freed (``fmi2FreeFMUstate``) after each
accepted step and when the run ends (also after an error). The accepted step sizes are
in ``result.stats.step_sizes``; passing them as ``step=`` replays the run without
rollback (bit for bit when the FMUs restore their state exactly).

Recording and statistics
------------------------
``record=["inst.var", ...]`` records at every accepted communication point (``t0``
included) the values as the master holds them there: outputs and other variables as read
after the step (after the refresh when on); a *connected input* is recorded as the value
of its source at that point. :class:`CoSimulationResult` holds a structured array (field
``time`` and one per name, as given) and :class:`RunStats`: accepted and rejected steps,
wall time, the time inside FMI calls and the master's own time (wall minus FMI calls,
per step too). ``progress=True`` prints progress lines to stderr (default: on for runs of
more than 10,000 steps).

Errors
------
Invalid connections, names or start values raise :class:`CouplingError` (a
``ValueError``) naming the connection or variable. An FMI call that returns Discard,
Error or Fatal during a run raises :class:`CoSimulationError` naming the instance, the
FMI function, the time and the step, with the FMU's last log messages; it carries the
result recorded so far (``error.result``). The system stays closable (and may run again
unless an instance returned fmi2Fatal, after which its instance is not freed: FMI 2.0
allows no further call).

Units: times and steps are in seconds [s] of the FMUs' independent variable; other values
are in the units that the FMUs declare.

Modules
-------
``errors`` (:class:`CouplingError`, :class:`CoSimulationError`), ``variables``
(:class:`VariableInfo`, :func:`variables`, :func:`start_values`, type conversion),
``connections`` (:class:`Connection`, :func:`parse_connection`, validation),
``instances`` (one FMU instance, routing of log messages), ``system``
(:class:`CoSimulation`), ``plan`` (the checked, immutable plan of a run), ``wiring``
(its exchange tables), ``exchange`` (FMI calls with time accounting), ``run`` (the
coupling algorithms, the adaptive step and the run loop), ``results``
(:class:`CoSimulationResult`, :class:`RunStats`, progress lines). Everything public is
imported here: ``from galloping_cosim.master import ...`` is the public path.
"""

from __future__ import annotations

from .connections import Connection, parse_connection
from .errors import CoSimulationError, CouplingError
from .results import CoSimulationResult, RunStats
from .system import CoSimulation
from .variables import VariableInfo, start_values, variables

__all__ = [
    "CoSimulation",
    "CoSimulationResult",
    "RunStats",
    "Connection",
    "VariableInfo",
    "CouplingError",
    "CoSimulationError",
    "parse_connection",
    "variables",
    "start_values",
]
