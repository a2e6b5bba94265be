"""One FMU instance of a system (:class:`Instance`, on fmpy's ``FMU2Slave``) and the
routing of FMU log messages to the instance that wrote them.

fmpy formats the variadic arguments of a log message in a small C proxy that keeps ONE
Python logger for the whole process (the latest one given to
``fmpy.logging.addLoggerProxy``). So the master registers one dispatching logger and tells
the instances apart by the ``componentEnvironment`` pointer each was instantiated with (a
number of this module's registry); messages of other FMUs (fmpy's default callbacks pass
no ``componentEnvironment``) are printed as fmpy's default logger prints them.
"""
from __future__ import annotations

import collections
import itertools
import sys
import weakref
from ctypes import byref
from typing import Mapping

from .errors import CouplingError, close_matches
from .variables import VariableInfo

#: FMI 2.0 status names, by status number (fmi2OK = 0 ... fmi2Pending = 5).
STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")


class Instance:
    """One FMU2Slave instance and what the master knows about it.

    ``name``: the instance name; ``path``: the FMU file or folder given; ``unzipdir``: its
    extracted folder; ``md``: fmpy's model description; ``variables_``: ``{name:
    VariableInfo}``; ``fmu_label``: the FMU's file name (in messages); ``log_level``: FMI
    status number from which messages are printed to stderr (None: none). ``state`` is
    one of new, instantiated, initialized, step_failed, error, fatal, terminated, freed.
    """

    def __init__(self, name, path, unzipdir, md, variables_, fmu_label, log_level):
        self.name = name
        self.path = path
        self.unzipdir = unzipdir
        self.md = md
        self.vars = variables_  # name -> VariableInfo
        self.label = fmu_label
        self.log_level = log_level
        self.messages = collections.deque(maxlen=50)
        self.slave = None
        self.state = "new"  # new, instantiated, initialized, step_failed, error, fatal, terminated, freed
        self._callbacks = None
        self.log_id = None
        outputs_deps = {}
        for unknown in md.outputs:
            deps = unknown.dependencies
            outputs_deps[unknown.variable.name] = None if deps is None else {d.name for d in deps}
        self.output_dependencies = outputs_deps  # None: unknown (may depend on every input)

    def log(self, status, text):
        """Keep (and print, at or above the log level) one message of this instance's FMU."""
        label = STATUS[status] if 0 <= status < len(STATUS) else str(status)
        self.messages.append((int(status), f"[{label}] {text}"))
        if self.log_level is not None and status >= self.log_level:
            print(f"[{self.name}] [{label}] {text}", file=sys.stderr)

    def instantiate(self):
        """fmi2Instantiate, with the dispatching logger and this instance's log number."""
        from fmpy import calloc, free
        from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions)

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = dispatching_logger()
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        # the FMU passes componentEnvironment back to the logger: it names this instance
        self.log_id = register_log_target(self)
        callbacks.componentEnvironment = self.log_id
        try:
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(byref(callbacks))
        except Exception:  # pragma: no cover - messages then lose their variadic arguments
            pass
        self._callbacks = callbacks
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=str(self.unzipdir),
                               modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=self.name)
        self.slave.instantiate(callbacks=callbacks, loggingOn=True)
        self.state = "instantiated"

    def last_messages(self, min_status=1, n=5):
        """The last ``n`` kept messages with an FMI status at or above ``min_status``."""
        found = [m for s, m in self.messages if s >= min_status]
        return found[-n:]

    def quote_messages(self, min_status=1) -> str:
        """``"; FMU messages: ..."`` with the last messages at or above ``min_status``, else ``""``."""
        found = self.last_messages(min_status)
        return ("; FMU messages: " + " | ".join(found)) if found else ""


def find_variable(instances: Mapping[str, Instance], instance: str, variable: str, what: str) -> VariableInfo:
    """The :class:`VariableInfo` of ``instance.variable`` in ``instances``.

    Raises a :class:`CouplingError` starting with ``what`` for an unknown instance or
    variable (with close matches).
    """
    if instance not in instances:
        raise CouplingError(f"{what}: unknown instance {instance!r}{close_matches(instance, instances)}"
                            f" (instances: {', '.join(instances)})")
    inst = instances[instance]
    if variable not in inst.vars:
        raise CouplingError(f"{what}: instance {instance!r} ({inst.label}) has no variable {variable!r}"
                            f"{close_matches(variable, inst.vars)}")
    return inst.vars[variable]


# log messages: see the module docstring
_LOG_TARGETS: dict[int, "weakref.ref[Instance]"] = {}
_LOG_IDS = itertools.count(1)
_DISPATCHER = []


def register_log_target(instance) -> int:
    """A new ``componentEnvironment`` number whose messages go to ``instance`` (held weakly)."""
    ident = next(_LOG_IDS)
    _LOG_TARGETS[ident] = weakref.ref(instance)
    return ident


def unregister_log_target(ident) -> None:
    """Forget a ``componentEnvironment`` number (its instance is freed)."""
    _LOG_TARGETS.pop(ident, None)


def dispatch_log(env, instance_name, status, category, message):
    """The process's one fmi2 logger: hands a message to the instance registered as ``env``."""
    try:
        text = message.decode("utf-8", "replace") if message else ""
        target = _LOG_TARGETS.get(env or 0)
        instance = target() if target is not None else None
        if instance is not None:
            instance.log(status, text)
        else:  # as fmpy.fmi1.printLogMessage
            label = STATUS[status] if 0 <= status < len(STATUS) else str(status)
            print(f"[{label.upper()}] {text}")
    except Exception:  # never raise into C
        pass


def dispatching_logger():
    """The one ctypes logger callback of the process (created on first use, never freed)."""
    if not _DISPATCHER:
        from fmpy.fmi2 import fmi2CallbackLoggerTYPE

        _DISPATCHER.append(fmi2CallbackLoggerTYPE(dispatch_log))
    return _DISPATCHER[0]
