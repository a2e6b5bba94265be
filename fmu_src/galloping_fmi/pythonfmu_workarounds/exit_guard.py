"""Keep a process that loaded a pythonfmu 0.7.0 FMU from crashing (at exit and before).

Every FMU built with pythonfmu 0.7.0 carries pythonfmu's C++ export library
(``libpythonfmu-export.so``, copied to ``binaries/linux64/<modelIdentifier>.so``). That
library has two reference-counting defects:

1. **Double release of the library-level PyState.** The library keeps the embedded
   interpreter's owner in a namespace-scope ``std::shared_ptr<pythonfmu::PyState>``
   (``(anonymous namespace)::pyState``). At process exit this pointer is released twice:
   first by its static destructor (registered with ``__cxa_atexit``), then by the
   library's ``__attribute__((destructor))`` function ``onLibraryUnload()``, which calls
   the exported ``finalizePythonInterpreter()``; that reloads the stale control-block
   pointer from the destroyed ``shared_ptr`` and releases it again, writing into memory
   that ``free`` already owns. (The library defines ``STB_GNU_UNIQUE`` symbols, so
   ``dlclose`` never unloads it and this always happens inside ``exit()``.) In a C
   importer the first release also runs ``Py_Finalize`` from inside ``exit()``.
2. **One foreign reference released per instance.** At every ``fmi2Instantiate`` the
   class lookup imports the *slave script* named in ``resources/slavemodule.txt``,
   takes that module's ``__dict__`` with ``PyModule_GetDict`` (a borrowed reference),
   executes the script again with it as globals, and ends with ``Py_DECREF`` on it. A
   thin slave script (``from galloping_fmi.x import Span``) defines no function, so its
   ``__dict__`` is referenced only by its module: the first instantiate already frees
   it, and the next dictionary Python allocates (the keyword arguments pythonfmu then
   passes to the class) takes its memory. Measured here: with the guard off, a second
   ``simulate_fmu`` of the same FMU in one process fails with ``findClass:
   AttributeError("module has no attribute ...")``, and exits may crash.

Without counter-measures a process that loaded such an FMU often aborts at exit, after
all results are out (``corrupted double-linked list``/``corrupted unsorted chunks``,
return code 134, or 139): here in most C-host runs, and in fmpy processes depending on
what else the process loaded (numba, scipy).

Each slave script calls :func:`protect_process` once, at module level, **before** the
import of the model class, with its own ``globals()``::

    # GallopingLine.py - the slave script named in resources/slavemodule.txt
    from galloping_fmi.pythonfmu_workarounds.exit_guard import protect_process
    protect_process(globals())
    from galloping_fmi.line import GallopingLine

pythonfmu executes that module code at every ``fmi2Instantiate`` before its release of
defect 2, so the reference is back in time, whatever the script contains. A call from
anywhere else (a class's ``__init__``, after that release) gives nothing back and says so.

This module imports neither the physics nor pythonfmu nor fmpy, only the standard
library, and :func:`protect_process` never raises. Setting the environment variable
``GALLOPING_DISABLE_EXIT_GUARD=1`` turns both counter-measures off (used to measure what
they prevent, ``benchmarks/exit_crash_check.py``).
"""

from __future__ import annotations

import ctypes
import functools
import os
import platform
import struct
import sys
import threading
import types
from pathlib import Path

from . import WRITTEN_FOR, applies, pythonfmu_version

__all__ = ["protect_process", "last_message", "DISABLE_ENV_VAR", "HELD_REFERENCES"]

#: Environment variable that disables both counter-measures when set to 1/true/yes/on.
DISABLE_ENV_VAR = "GALLOPING_DISABLE_EXIT_GUARD"

#: References added, once per loaded library, to the PyState control block. The exit
#: path releases the library's single reference twice, so two extra references keep the
#: use count at one afterwards: the PyState is never destroyed at exit, the freed-memory
#: write cannot happen, and (in a C importer, where the library started the interpreter)
#: ``Py_Finalize`` is not run from inside ``exit()``, after other libraries' destructors.
HELD_REFERENCES = 2

# Itanium C++ ABI names of the symbols the layout check relies on (the export library is
# shipped unstripped, so its .symtab names them).
_SYM_PYSTATE = "_ZN12_GLOBAL__N_17pyStateE"  # (anonymous namespace)::pyState
_SYM_CREATE = "_ZN9pythonfmu14createInstanceENS_8fmu_dataE"  # pythonfmu::createInstance
_SP_INPLACE = "St23_Sp_counted_ptr_inplaceIN9pythonfmu7PyStateESaIS1_ELN9__gnu_cxx12_Lock_policyE2EE"
_SYM_CTRL_VTABLE = "_ZTV" + _SP_INPLACE  # vtable of the shared_ptr control block
_SYM_CTRL_DISPOSE = "_ZN" + _SP_INPLACE + "10_M_disposeEv"
_SYM_CTRL_DESTROY = "_ZN" + _SP_INPLACE + "10_M_destroyEv"
_SYM_PYSTATE_VTABLE = "_ZTVN9pythonfmu7PyStateE"
_REQUIRED_SYMBOLS = (
    _SYM_PYSTATE, _SYM_CREATE, _SYM_CTRL_VTABLE, _SYM_CTRL_DISPOSE, _SYM_CTRL_DESTROY,
    _SYM_PYSTATE_VTABLE,
)

_RTLD_LAZY = 0x0001
_RTLD_NOLOAD = 0x0004
_PTR = 8  # x86-64 pointer size [bytes]


def _process_state() -> types.SimpleNamespace:
    """State shared by every copy of this module in the process.

    An FMU may import its carried ``galloping_fmi`` under another name, so several copies
    of this module can live in one process; they must agree on what is already done.
    """
    module = sys.modules.get(_STATE_MODULE)
    if module is None:
        module = types.ModuleType(_STATE_MODULE, "Process-wide state of galloping_fmi.pythonfmu_workarounds.exit_guard.")
        module.state = types.SimpleNamespace(
            lock=threading.RLock(), calls=0, script_protected=set(), held={},
            last_message="exit guard: protect_process() has not been called in this process")
        module = sys.modules.setdefault(_STATE_MODULE, module)
    return module.state


_STATE_MODULE = "_galloping_fmi_exit_guard_state"
# calls: calls from slave scripts; script_protected: ids of dicts protected by such a call
# (never freed afterwards, so the ids stay valid); held: {(library path, load bias): note};
# last_message: what the latest call did.
_state = _process_state()
_libraries: dict[tuple[str, int], "_Library | None"] = {}  # mapped objects already classified


class _Library:
    """A loaded pythonfmu export library: its file, load bias and symbol table."""

    def __init__(self, path: str, bias: int, symbols: dict[str, tuple[int, int]]):
        self.path = path
        self.bias = bias
        self.symbols = symbols  # name -> (st_value, st_size)

    def address(self, name: str) -> int:
        return self.bias + self.symbols[name][0]


# --------------------------------------------------------------------------------------
# Public API
# --------------------------------------------------------------------------------------

def protect_process(module_globals: dict) -> str:
    """Counter pythonfmu 0.7.0's two reference-counting defects for one instantiation.

    Call it at module level in the slave script (the module named in
    ``resources/slavemodule.txt``), before the import of the model class, with that
    script's own ``globals()``::

        from galloping_fmi.pythonfmu_workarounds.exit_guard import protect_process
        protect_process(globals())
        from galloping_fmi.line import GallopingLine

    pythonfmu executes the slave script's module code at every ``fmi2Instantiate`` (and
    once more at the first import) *before* its class lookup releases that module's
    ``__dict__``, so the call runs once per instantiation, in time. Pass exactly
    ``globals()`` of the slave script, not the ``globals()`` of the module that defines
    the class. ``fmi2Reset`` neither executes the script nor releases the dictionary,
    so resets need nothing.

    What it does (the defects are described in the module docstring):

    1. **Every call from the slave script**: ``Py_IncRef`` on ``module_globals``, the
       one reference that pythonfmu's class lookup releases at this
       ``fmi2Instantiate`` (defect 2). The call made by the first import has no
       matching release, so the dictionary keeps one spare reference and is never
       freed while the process lives.

       Called from anywhere else (the release has then already happened), nothing is
       given back and the message says that the slave-script call is needed.
    2. **Once per loaded library** (idempotent, keyed by file and load address): adds
       ``HELD_REFERENCES`` (2) to the use count of the control block of the library's
       ``std::shared_ptr<pythonfmu::PyState>`` (defect 1), so that the double release
       at exit leaves it at one: the PyState is never destroyed, nothing is written
       into freed memory, and in a C importer ``Py_Finalize`` never runs at unload (so
       Python-level buffered output that the model wrote to ``sys.stdout`` is not
       flushed there; ``sys.stderr`` is line-buffered; FMI logging is unaffected). One
       extra reference is not enough: the PyState is then destroyed at the second
       release and ``Py_Finalize`` runs inside ``exit()`` after other libraries'
       destructors, which crashed 1 of 6 C-host runs here.

       This depends on the binary's memory layout, so it is applied only after a check
       that must pass completely; otherwise nothing is written and the message says
       why. For every mapped object that exports ``pythonfmu::createInstance`` (found
       with ``dlopen(RTLD_NOLOAD)``/``dlsym``/``dladdr``): its ELF ``.symtab`` has the
       local object ``(anonymous namespace)::pyState`` of 16 bytes, the 56-byte vtable
       of ``_Sp_counted_ptr_inplace<pythonfmu::PyState, ...>``, that class's
       ``_M_dispose``/``_M_destroy`` and the ``pythonfmu::PyState`` vtable; the load
       bias from ``dlsym`` equals the one from ``/proc/self/maps``; in memory, the
       stored control block lies in a writable mapping, its vtable pointer is that
       vtable + 16 with ``_M_dispose`` and ``_M_destroy`` in slots 2 and 3, the stored
       object pointer is the control block + 16 (in-place storage) and points at the
       ``pythonfmu::PyState`` vtable + 16, and both counts lie in [1, 2**20]. The
       count is raised atomically (``__atomic_fetch_add_4`` from libatomic) when
       libatomic is present, else with a plain write under the GIL.

    Counter-measure 2 needs Linux x86-64; elsewhere only 1 is applied. Where no pythonfmu
    export library is loaded (while ``pythonfmu build`` imports the script to write the
    model description, or in plain Python) nothing is applied. With
    ``GALLOPING_DISABLE_EXIT_GUARD=1`` nothing is applied.

    Parameters
    ----------
    module_globals : dict
        ``globals()`` of the slave script, evaluated in the slave script (anything else
        is accepted and reported).

    Returns
    -------
    str
        One line saying what was and was not applied (also kept for
        :func:`last_message`). The function never raises.
    """
    try:
        if _disabled():
            message = (f"exit guard disabled by {DISABLE_ENV_VAR}="
                       f"{os.environ.get(DISABLE_ENV_VAR)}: no reference given back, PyState not held")
        elif not applies():
            message = (f"exit guard: pythonfmu {pythonfmu_version()} is not {WRITTEN_FOR}, the "
                       "version whose defects it counters: nothing applied")
        else:
            from_script = sys._getframe(1).f_globals is module_globals
            with _state.lock:
                message = _protect(module_globals, from_script)
    except Exception as error:  # pragma: no cover - defensive
        message = f"exit guard failed before completing ({type(error).__name__}: {error}); state unknown"
    _state.last_message = message
    return message


def last_message() -> str:
    """Return the message of the latest :func:`protect_process` call in this process.

    The model class can log it from ``__init__`` (``self.log(last_message())``): the
    slave script's call runs just before each instantiation creates the class.

    Returns
    -------
    str
        That message, or a note that :func:`protect_process` has not been called.
    """
    return _state.last_message


# --------------------------------------------------------------------------------------
# Counter-measures
# --------------------------------------------------------------------------------------

def _disabled() -> bool:
    return os.environ.get(DISABLE_ENV_VAR, "").strip().lower() in {"1", "true", "yes", "on"}


def _protect(module_globals: dict, from_script: bool) -> str:
    linux_x86_64 = sys.platform.startswith("linux") and platform.machine() == "x86_64"
    libraries = _find_libraries() if linux_x86_64 else None
    if libraries is not None and not libraries:
        return ("exit guard: no pythonfmu export library is loaded in this process "
                "(building the FMU or running in plain Python): nothing applied")

    # Counter-measure 1: the reference that this instantiation's class lookup releases.
    if not isinstance(module_globals, dict):
        part1 = (f"no reference given back (got {type(module_globals).__name__}, not the "
                 "slave module's dict)")
    elif from_script:
        _incref(module_globals)
        # never freed from now on (kept in the process-wide state, which an FMU carrying an
        # earlier version of this module may read)
        _state.script_protected.add(id(module_globals))
        _state.calls += 1
        part1 = (f"slave module '{module_globals.get('__name__', '?')}' dict +1 reference "
                 f"(slave-script call {_state.calls} in this process)")
        if not _namespace_is_slave_module(module_globals):
            part1 += " [warning: not the dict of a module named in a slavemodule.txt]"
    else:
        part1 = ("no reference given back: not called from the slave script's module code "
                 "(after pythonfmu's release the dict may be freed already: call "
                 "protect_process(globals()) in the slave script)")

    # Counter-measure 2: hold the PyState of every loaded library, once each.
    if libraries is None:
        part2 = f"PyState not held (needs Linux x86-64, this is {sys.platform} {platform.machine()})"
    else:
        part2 = "; ".join(_hold_pystate(lib) for lib in libraries)
    return f"exit guard: {part1}; {part2}"


def _incref(obj) -> None:
    # A private prototype, so that ctypes.pythonapi.Py_IncRef stays as other code expects.
    ctypes.PYFUNCTYPE(None, ctypes.py_object)(("Py_IncRef", ctypes.pythonapi))(obj)


def _hold_pystate(lib: "_Library | str") -> str:
    """Hold one library's PyState (once); return a short note on what happened."""
    if isinstance(lib, str):  # a pythonfmu library whose layout could not be read
        return lib
    key = (lib.path, lib.bias)
    held = _state.held
    if key in held:
        return f"PyState of {Path(lib.path).name} already held ({held[key]})"
    problem, ctrl = _check_layout(lib)
    if problem is not None:
        return f"PyState of {Path(lib.path).name} NOT held: layout check failed ({problem})"
    if ctrl is None:
        return f"PyState of {Path(lib.path).name} not created yet: not held yet"
    use_before = _add_use_count(ctrl, HELD_REFERENCES)
    held[key] = f"+{HELD_REFERENCES}, use count {use_before}->{use_before + HELD_REFERENCES}"
    return f"PyState of {Path(lib.path).name} held ({held[key]})"


def _check_layout(lib: _Library) -> tuple[str | None, int | None]:
    """Verify the in-memory layout of the library's PyState shared_ptr.

    Returns (problem, control_block_address); problem is None when every check passed,
    control_block_address is None when the pointer is still empty.
    """
    sizes = {name: lib.symbols[name][1] for name in _REQUIRED_SYMBOLS}
    if sizes[_SYM_PYSTATE] != 2 * _PTR:
        return f"pyState is {sizes[_SYM_PYSTATE]} bytes, expected 16", None
    if sizes[_SYM_CTRL_VTABLE] != 7 * _PTR:
        return f"control-block vtable is {sizes[_SYM_CTRL_VTABLE]} bytes, expected 56", None
    if sizes[_SYM_PYSTATE_VTABLE] < 4 * _PTR:
        return "PyState vtable too small", None
    maps = _read_maps()
    slot = lib.address(_SYM_PYSTATE)
    if not _mapped(maps, slot, 2 * _PTR, writable=True):
        return "pyState address is not in a writable mapping", None
    obj, ctrl = struct.unpack("<QQ", ctypes.string_at(slot, 2 * _PTR))
    if obj == 0 and ctrl == 0:
        return None, None
    if not _mapped(maps, ctrl, 2 * _PTR + 8, writable=True):
        return "control block pointer is not in a writable mapping", None
    vptr, use, weak = struct.unpack("<Qii", ctypes.string_at(ctrl, 16))
    if vptr != lib.address(_SYM_CTRL_VTABLE) + 2 * _PTR:
        return "control block does not point at the _Sp_counted_ptr_inplace<PyState> vtable", None
    dispose, destroy = struct.unpack("<QQ", ctypes.string_at(vptr + 2 * _PTR, 2 * _PTR))
    if dispose != lib.address(_SYM_CTRL_DISPOSE) or destroy != lib.address(_SYM_CTRL_DESTROY):
        return "control-block vtable slots 2/3 are not _M_dispose/_M_destroy", None
    if obj != ctrl + 2 * _PTR:
        return "object pointer is not the control block's in-place storage (+16)", None
    (obj_vptr,) = struct.unpack("<Q", ctypes.string_at(obj, _PTR))
    if obj_vptr != lib.address(_SYM_PYSTATE_VTABLE) + 2 * _PTR:
        return "stored object is not a pythonfmu::PyState", None
    if not (1 <= use <= 1 << 20 and 1 <= weak <= 1 << 20):
        return f"implausible counts use={use} weak={weak}", None
    return None, ctrl


def _add_use_count(ctrl: int, n: int) -> int:
    """Add n to the control block's 32-bit use count at ctrl+8; return the old value."""
    counter = ctrl + _PTR
    fetch_add = _atomic_fetch_add()
    if fetch_add is not None:
        return int(fetch_add(ctypes.c_void_p(counter), ctypes.c_uint(n), 5))  # 5: seq_cst
    value = ctypes.c_int.from_address(counter)
    old = value.value
    value.value = old + n
    return old


@functools.lru_cache(maxsize=None)
def _atomic_fetch_add():
    """libatomic's __atomic_fetch_add_4 (a lock-prefixed add on x86-64), or None."""
    try:
        function = ctypes.CDLL("libatomic.so.1").__atomic_fetch_add_4
    except (OSError, AttributeError):
        return None
    function.argtypes = [ctypes.c_void_p, ctypes.c_uint, ctypes.c_int]
    function.restype = ctypes.c_int
    return function


# --------------------------------------------------------------------------------------
# Finding the loaded pythonfmu libraries
# --------------------------------------------------------------------------------------

def _read_maps() -> list[tuple[int, int, str, int, str]]:
    """(start, end, perms, offset, path) for each line of /proc/self/maps."""
    rows = []
    with open("/proc/self/maps", "r", encoding="utf-8", errors="replace") as maps:
        for line in maps:
            parts = line.split(maxsplit=5)
            if len(parts) < 5:
                continue
            start, end = (int(x, 16) for x in parts[0].split("-"))
            path = parts[5].rstrip("\n") if len(parts) == 6 else ""
            rows.append((start, end, parts[1], int(parts[2], 16), path))
    return rows


def _mapped(maps, address: int, size: int, writable: bool) -> bool:
    for start, end, perms, _offset, _path in maps:
        if start <= address and address + size <= end:
            return perms[0] == "r" and (not writable or perms[1] == "w")
    return False


def _find_libraries() -> list:
    """Every loaded pythonfmu export library, as _Library or a note why it is unusable."""
    maps = _read_maps()
    starts: dict[str, int] = {}
    executable: set[str] = set()
    for start, _end, perms, offset, path in maps:
        if not path.startswith("/") or path.startswith(("/dev/", "/proc/")):
            continue
        if offset == 0 and (path not in starts or start < starts[path]):
            starts[path] = start
        if "x" in perms:
            executable.add(path)
    found = []
    for path, start in starts.items():
        if path not in executable:
            continue
        key = (path, start)
        if key not in _libraries:
            _libraries[key] = _classify(path, start)
        if _libraries[key] is not None:
            found.append(_libraries[key])
    return found


@functools.lru_cache(maxsize=None)
def _libc():
    libc = ctypes.CDLL(None)
    libc.dlopen.argtypes = [ctypes.c_char_p, ctypes.c_int]
    libc.dlopen.restype = ctypes.c_void_p
    libc.dlsym.argtypes = [ctypes.c_void_p, ctypes.c_char_p]
    libc.dlsym.restype = ctypes.c_void_p
    libc.dlclose.argtypes = [ctypes.c_void_p]
    libc.dladdr.argtypes = [ctypes.c_void_p, ctypes.POINTER(_DlInfo)]
    return libc


class _DlInfo(ctypes.Structure):
    _fields_ = [("dli_fname", ctypes.c_char_p), ("dli_fbase", ctypes.c_void_p),
                ("dli_sname", ctypes.c_char_p), ("dli_saddr", ctypes.c_void_p)]


def _classify(path: str, map_start: int):
    """None if the object is not a pythonfmu export library, else _Library or a note."""
    if path.endswith(" (deleted)"):
        return None  # cannot be read any more; if it was a pythonfmu library it was seen before
    libc = _libc()
    handle = libc.dlopen(path.encode(), _RTLD_LAZY | _RTLD_NOLOAD)  # no load, no constructors
    if not handle:
        return None
    try:
        create = libc.dlsym(handle, _SYM_CREATE.encode())
        info = _DlInfo()
        if not create or not libc.dladdr(create, ctypes.byref(info)) or info.dli_fbase != map_start:
            return None  # not exported by this very object
    finally:
        libc.dlclose(handle)
    name = Path(path).name
    try:
        symbols, first_load_vaddr = _read_elf(path, _REQUIRED_SYMBOLS)
    except (OSError, ValueError, struct.error) as error:
        return f"PyState of {name} NOT held: cannot read its ELF symbols ({error})"
    missing = [s for s in _REQUIRED_SYMBOLS if s not in symbols]
    if missing:
        return f"PyState of {name} NOT held: layout check failed (symbols missing: {', '.join(missing)})"
    bias = create - symbols[_SYM_CREATE][0]
    if bias != map_start - first_load_vaddr:
        return f"PyState of {name} NOT held: layout check failed (load bias from dlsym != /proc/self/maps)"
    return _Library(path, bias, symbols)


def _read_elf(path: str, wanted) -> tuple[dict[str, tuple[int, int]], int]:
    """Read (value, size) of the wanted symbols from .symtab, and the first PT_LOAD vaddr."""
    wanted = set(wanted)
    with open(path, "rb") as elf:
        header = elf.read(64)
        if header[:4] != b"\x7fELF" or header[4] != 2 or header[5] != 1:
            raise ValueError("not a little-endian ELF64 file")
        (e_phoff, e_shoff) = struct.unpack_from("<QQ", header, 0x20)
        (e_phentsize, e_phnum, e_shentsize, e_shnum) = struct.unpack_from("<HHHH", header, 0x36)
        elf.seek(e_phoff)
        program = elf.read(e_phentsize * e_phnum)
        loads = []
        for i in range(e_phnum):
            p_type, _flags, p_offset, p_vaddr = struct.unpack_from("<IIQQ", program, i * e_phentsize)
            if p_type == 1:  # PT_LOAD
                loads.append((p_offset, p_vaddr))
        if not loads or loads[0][0] != 0:
            raise ValueError("first PT_LOAD does not map the file start")
        first_load_vaddr = loads[0][1] & ~0xFFF
        elf.seek(e_shoff)
        table = elf.read(e_shentsize * e_shnum)
        sections = [struct.unpack_from("<IIQQQQIIQQ", table, i * e_shentsize) for i in range(e_shnum)]
        symtab = next((s for s in sections if s[1] == 2), None)  # SHT_SYMTAB
        if symtab is None:
            raise ValueError("no .symtab (stripped binary)")
        strtab = sections[symtab[6]]  # sh_link
        elf.seek(strtab[4])
        strings = elf.read(strtab[5])
        elf.seek(symtab[4])
        data = elf.read(symtab[5])
    found: dict[str, tuple[int, int]] = {}
    for offset in range(0, len(data) - 23, 24):
        st_name, _info, _other, _shndx, st_value, st_size = struct.unpack_from("<IBBHQQ", data, offset)
        if st_name == 0 or st_value == 0:
            continue
        end = strings.find(b"\0", st_name)
        name = strings[st_name:end].decode("ascii", "replace")
        if name in wanted:
            found[name] = (st_value, st_size)
    return found, first_load_vaddr


# --------------------------------------------------------------------------------------
# Slave module identification
# --------------------------------------------------------------------------------------

def _read_slave_module_name(resources: Path) -> str | None:
    try:
        with open(resources / "slavemodule.txt", "r", encoding="utf-8") as f:
            return f.readline().strip() or None
    except OSError:
        return None


def _is_slave_module(module) -> bool:
    """Whether slavemodule.txt next to the module's file (or in the newest resources
    folder, sys.path[0], when an earlier extraction folder was deleted) names it."""
    name = getattr(module, "__name__", None)
    file = getattr(module, "__file__", None)
    folders = [Path(file).parent] if file else []
    if sys.path and sys.path[0]:
        folders.append(Path(sys.path[0]))
    return any(_read_slave_module_name(folder) == name for folder in folders)


def _namespace_is_slave_module(namespace: dict) -> bool:
    module = sys.modules.get(namespace.get("__name__", ""))
    return module is not None and vars(module) is namespace and _is_slave_module(module)
