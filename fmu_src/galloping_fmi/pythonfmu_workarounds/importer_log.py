"""Warnings, discards and errors reach the importer's logger with logging off (pythonfmu 0.7.0).

FMI 2.0 (section 2.1.3 and the fmi2Status list) makes ``loggingOn`` / fmi2SetDebugLogging
govern *debug* logging; a function that returns fmi2Warning, fmi2Discard, fmi2Error or
fmi2Fatal has called the logger to say why. pythonfmu 0.7.0 drops every message while
debug logging is off: the Python side (``Fmi2Slave.log``) only appends to a queue, and its
C++ export library drains the queue through ``PyLogger::log`` (``Logger.hpp``), which calls
the importer's ``fmi2CallbackLogger`` only ``if (debugLogging_)``; its own fatal messages
("Fatal py exception encountered ...") pass the same gate. So an importer that keeps
logging off (fmpy's ``simulate_fmu`` by default) got fmi2Fatal or a discarded step and no
reason. No public Python API reaches the callback.

What pythonfmu does pass to the slave is the address of that C++ logger (the ``logger``
keyword of ``__init__``, a ``Py_ssize_t``). :class:`ImporterLog` identifies the object
behind it and, while the importer has logging off, hands a message of status warning or
worse straight to the importer's callback, as pythonfmu's ``Fmi2Logger::debugLog`` would
(same arguments: componentEnvironment, instance name, status, category, message). With
logging on, messages go the usual way (the queue), so the importer's categories apply.

The object is used only when every check passes (else the message is queued as before):
pythonfmu is the version this was written for (:func:`applies`), the process is Linux
x86-64 (the layout below is the libstdc++ one of the shipped linux64 binary), the address
is in a writable mapping, its vtable pointer is that of ``(anonymous)::Fmi2Logger`` in a
loaded pythonfmu export library (read from its ``.symtab``), the debug flag is 0 or 1, and
the ``std::string`` at +16 holds the instance name. Layout of 0.7.0 (``Logger.hpp``,
``fmi2.cpp``)::

    +0  vptr   +8  bool debugLogging_   +16 std::string instanceName_ (pointer, size, ...)
    +48 std::vector<std::string> categories_   +72 const fmi2CallbackFunctions* f_

Nothing is ever written there; the callbacks struct is read when a message is sent (FMI
2.0: it stays valid until fmi2FreeInstance, and pythonfmu reads it then too).

When to delete: when pythonfmu's ``PyLogger::log`` lets status >= fmi2Warning through with
debug logging off (:func:`applies` already turns this off for any other version;
``tests/test_refusals.py`` then shows whether the new release delivers them itself).
"""
from __future__ import annotations

import ctypes
import platform
import struct
import sys

from . import applies

__all__ = ["ImporterLog", "last_note"]

_SYM_LOGGER_VTABLE = "_ZTVN12_GLOBAL__N_110Fmi2LoggerE"  # vtable for (anonymous)::Fmi2Logger
_PTR = 8
_OBJECT_SIZE = 80         # sizeof(Fmi2Logger) in the 0.7.0 linux64 binary [bytes]
_DEBUG_FLAG = 8           # bool debugLogging_
_NAME = 16                # std::string instanceName_: char* data, size_t size
_CALLBACKS = 72           # const fmi2CallbackFunctions* f_
_CALLBACKS_SIZE = 5 * _PTR  # logger, allocateMemory, freeMemory, stepFinished, componentEnvironment
_ENVIRONMENT = 4 * _PTR

#: fmi2CallbackLogger with its five fixed arguments (the text is passed as the format, with
#: every '%' doubled by the caller, as pythonfmu passes it).
_LOGGER_TYPE = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int,
                                ctypes.c_char_p, ctypes.c_char_p)

_last_note = ["ImporterLog.attach() has not been called"]
_vtables: dict[tuple[str, int], int | None] = {}  # (library, load bias) -> vptr of Fmi2Logger


class ImporterLog:
    """The importer's fmi2CallbackLogger behind pythonfmu 0.7.0's C++ logger of one instance.

    Use :meth:`attach`; :meth:`send` delivers one message when the importer has logging off.
    """

    def __init__(self, address: int, instance_name: bytes):
        self._address = address
        self._name = instance_name

    @classmethod
    def attach(cls, address, instance_name: str) -> "ImporterLog | None":
        """The logger at ``address`` (pythonfmu's ``logger`` keyword), or None when any
        check of the module docstring fails; never raises."""
        try:
            problem = _check(address, instance_name)
        except Exception as error:  # pragma: no cover - never raise inside an FMU
            problem = f"{type(error).__name__}: {error}"
        _last_note[0] = "importer log attached" if problem is None else \
            f"importer log not attached: {problem}"
        if problem is not None:
            return None
        return cls(int(address), instance_name.encode("utf-8"))

    def logging_on(self) -> bool:
        """The importer's current debug-logging flag (loggingOn / fmi2SetDebugLogging)."""
        return ctypes.c_uint8.from_address(self._address + _DEBUG_FLAG).value != 0

    def send(self, status: int, category: str, text: str) -> bool:
        """Give ``text`` (a printf format: '%' already doubled) to the importer's logger now,
        when its logging is off; False (nothing sent) when logging is on: the message then
        goes through pythonfmu's queue, under the importer's categories. Never raises
        (False: the caller queues the message as pythonfmu would)."""
        try:
            if self.logging_on():
                return False
            (callbacks,) = struct.unpack("<Q", ctypes.string_at(self._address + _CALLBACKS, _PTR))
            (function,) = struct.unpack("<Q", ctypes.string_at(callbacks, _PTR))
            (environment,) = struct.unpack("<Q", ctypes.string_at(callbacks + _ENVIRONMENT, _PTR))
            if not function:
                return False
            _LOGGER_TYPE(function)(environment or None, self._name, int(status),
                                   category.encode("utf-8") if category else None,
                                   text.encode("utf-8", "replace"))
            return True
        except Exception:  # pragma: no cover - never raise inside an FMU
            return False


def last_note() -> str:
    """What the latest :meth:`ImporterLog.attach` did, and why not when it did not."""
    return _last_note[0]


def _check(address, instance_name: str) -> str | None:
    if not applies():
        return "pythonfmu is not the version this was written for"
    if not (sys.platform.startswith("linux") and platform.machine() == "x86_64"):
        return f"layout known for Linux x86-64 only, this is {sys.platform} {platform.machine()}"
    if not isinstance(address, int) or isinstance(address, bool) or address <= 0:
        return f"no logger address (got {address!r})"
    from .exit_guard import _find_libraries, _mapped, _read_maps

    maps = _read_maps()
    if not _mapped(maps, address, _OBJECT_SIZE, writable=True):
        return "logger address is not in a writable mapping"
    vptr, flag = struct.unpack("<QB", ctypes.string_at(address, _PTR + 1))
    vtables = [_logger_vtable(lib) for lib in _find_libraries() if not isinstance(lib, str)]
    if vptr not in vtables:
        return "the object is not a pythonfmu (anonymous)::Fmi2Logger"
    if flag not in (0, 1):
        return f"debug flag byte is {flag}, not a bool"
    data, size = struct.unpack("<QQ", ctypes.string_at(address + _NAME, 2 * _PTR))
    name = instance_name.encode("utf-8")
    if size != len(name) or not _mapped(maps, data, max(size, 1), writable=False) \
            or ctypes.string_at(data, size) != name:
        return "its instanceName_ is not this instance's name"
    (callbacks,) = struct.unpack("<Q", ctypes.string_at(address + _CALLBACKS, _PTR))
    if not _mapped(maps, callbacks, _CALLBACKS_SIZE, writable=False):
        return "its fmi2CallbackFunctions pointer is not readable"
    if not struct.unpack("<Q", ctypes.string_at(callbacks, _PTR))[0]:
        return "the importer gave no logger callback"
    return None


def _logger_vtable(lib) -> int | None:
    """Address the vptr of an Fmi2Logger of this library holds (vtable + 16), or None."""
    key = (lib.path, lib.bias)
    if key not in _vtables:
        from .exit_guard import _read_elf
        try:
            symbols, _ = _read_elf(lib.path, [_SYM_LOGGER_VTABLE])
        except (OSError, ValueError, struct.error):
            symbols = {}
        entry = symbols.get(_SYM_LOGGER_VTABLE)
        _vtables[key] = None if entry is None else lib.bias + entry[0] + 2 * _PTR
    return _vtables[key]
