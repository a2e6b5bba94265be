"""What an FMU said, kept and quoted: the log messages behind a refused FMI call.

fmpy formats an FMU's log messages (their printf arguments) in a small C proxy that holds
ONE Python logger for the whole process (``fmpy.logging.addLoggerProxy`` keeps the latest
one given). The master (:mod:`galloping_cosim.master`) installs one dispatcher there and
tells instances apart by the ``componentEnvironment`` each was instantiated with; the
step-by-step :class:`~galloping_cosim.slave.Slave` and
:func:`galloping_cosim.results.simulate` route their messages through the same dispatcher
(:func:`callbacks_for`), so that several users in one process never take each other's
messages, and :func:`reinstall` puts it back after ``fmpy.simulate_fmu(logger=...)``
(which leaves the proxy pointing at a callback that is freed when the call returns).

:class:`FmuRefusal` is fmpy's ``FMICallException`` (same ``function`` and ``status``)
whose text quotes the FMU's own messages: "GallopingLine: fmi2ExitInitializationMode
failed with status 4 (fatal): GallopingLine: invalid parameter D = 0.0: must be in (0, 1]
(...)" instead of fmpy's bare status.
"""
from __future__ import annotations

import collections
import sys
from ctypes import byref

from fmpy.fmi1 import FMICallException

#: FMI 2.0 status names, by value (fmi2OK = 0 ... fmi2Pending = 5)
STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
WARNING, DISCARD = 1, 2


def label(status: int) -> str:
    """'discard' for 2; the number itself for a status FMI 2.0 does not define."""
    return STATUS[status] if 0 <= status < len(STATUS) else str(status)


class FmuRefusal(FMICallException):
    """An FMI call that an FMU refused (status discard, error or fatal), with the FMU's
    messages: ``function`` and ``status`` as fmpy's ``FMICallException``, ``model`` the
    model name and ``messages`` the FMU's [(status, text)] that explain it."""

    def __init__(self, function: str, status: int, model: str = "", messages=()):
        super().__init__(function, status)
        self.model = model
        self.messages = list(messages)

    def __str__(self) -> str:
        head = f"{self.model}: " if self.model else ""
        head += f"{self.function} failed with status {self.status} ({label(self.status)})"
        reasons = quote(self.messages, min_status=WARNING)
        return f"{head}: {reasons}" if reasons else f"{head} (the FMU gave no message)"


def quote(messages, min_status: int = WARNING, n: int = 3) -> str:
    """The last ``n`` distinct texts at or above ``min_status``, joined by '; '."""
    texts = []
    for status, text in messages:
        if status >= min_status and text not in texts:
            texts.append(text)
    return "; ".join(texts[-n:])


class MessageLog:
    """The messages of one FMU instance (the last ``keep``), for :class:`FmuRefusal`.

    ``echo``: statuses printed as fmpy's default logger prints them (``[DISCARD] text`` on
    stdout) when they arrive; the others are only kept (and quoted by the refusal).
    """

    def __init__(self, model: str = "", echo=(0, 1, 2, 3, 4, 5), keep: int = 50):
        self.model = model
        self.echo = frozenset(echo)
        self.messages: collections.deque = collections.deque(maxlen=keep)

    def log(self, status, text: str) -> None:
        """Keep (and maybe print) one message; called by the process's dispatcher."""
        self.messages.append((int(status), text))
        if int(status) in self.echo:
            print(f"[{label(int(status)).upper()}] {text}")

    def refusal(self, error: FMICallException) -> FmuRefusal:
        """fmpy's exception of a refused call, with this FMU's messages."""
        return FmuRefusal(error.function, error.status, self.model, self.messages)

    def fmpy_logger(self, chained=None):
        """A logger for ``fmpy.simulate_fmu(logger=...)`` that keeps this FMU's messages
        (fmpy gives it no componentEnvironment), hands other instances' to their owners,
        and calls ``chained`` (the caller's own logger) too. Call :func:`reinstall` after
        simulate_fmu returns."""
        from .master import _dispatch_log

        def logger(environment, instance_name, status, category, message):
            try:
                if environment:   # an instance of the master or of a Slave
                    _dispatch_log(environment, instance_name, status, category, message)
                    return
                self.log(status, message.decode("utf-8", "replace") if message else "")
                if chained is not None:
                    chained(environment, instance_name, status, category, message)
            except Exception as error:  # never raise into C
                print(f"FMU log message lost: {error}", file=sys.stderr)

        return logger


def callbacks_for(target) -> tuple:
    """(fmi2CallbackFunctions, ident) whose messages go to ``target.log(status, text)``
    through the process's one dispatcher; give ident to :func:`forget` when done."""
    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions)
    from fmpy.logging import addLoggerProxy

    from .master import _dispatching_logger, _register_log_target

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = _dispatching_logger()
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    ident = _register_log_target(target)
    callbacks.componentEnvironment = ident
    addLoggerProxy(byref(callbacks))
    return callbacks, ident


def forget(ident) -> None:
    """No more messages to the target of :func:`callbacks_for`'s ident."""
    from .master import _unregister_log_target

    _unregister_log_target(ident)


def reinstall() -> None:
    """Make the process's dispatcher fmpy's logger again (after simulate_fmu(logger=...))."""
    from fmpy.fmi2 import fmi2CallbackFunctions
    from fmpy.logging import addLoggerProxy

    from .master import _dispatching_logger

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = _dispatching_logger()
    addLoggerProxy(byref(callbacks))
