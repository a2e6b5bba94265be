"""The environment a C/C++ importer needs to run the project's FMUs with this Python.

The FMUs' binary is pythonfmu's export library: it embeds CPython but is not linked
against libpython, and the Python it starts knows nothing of the Python that built the
FMU. A C/C++ master (fmusim, fmuCheck, a libcosim or FMI4cpp program, ...) therefore
needs three variables:

``LD_PRELOAD``
    this interpreter's shared libpython (``libpython3.11.so.1.0``): without it the
    binary does not load (``undefined symbol: _Py_NoneStruct``);
``PYTHONHOME``
    ``sys.base_prefix`` (``prefix:exec_prefix`` when they differ): where the embedded
    Python finds its standard library; without it, a Python that was moved after it
    was built stops with ``No module named 'encodings'``;
``PYTHONPATH``
    the folders that hold numpy, scipy and numba (this Python's site-packages, a
    virtual environment's included, and any other folder they are imported from):
    the embedded Python only sees its base installation's site-packages, so from a
    virtual environment or a user install the FMU cannot find them. The FMUs carry
    their own ``galloping`` and ``galloping_fmi`` packages and pythonfmu's modules, so
    the project's source folders are not needed; the folder of pythonfmu's installed
    *metadata* (``pythonfmu-0.7.0.dist-info``) is: the FMUs' exit guard
    (``galloping_fmi.pythonfmu_workarounds``) reads pythonfmu's version from it and does
    nothing without it, and a C host then often crashes at exit (measured: ``free():
    corrupted unsorted chunks``, return code 134).

::

    from galloping_cosim.host_env import host_environment, format_exports
    env = host_environment()          # {"LD_PRELOAD": ..., "PYTHONHOME": ..., "PYTHONPATH": ...}
    print(format_exports(env))        # export NAME=VALUE lines, shell-quoted

``python build_fmu.py --host-env`` prints the same, so that
``eval "$(python build_fmu.py --host-env)"`` prepares a shell. Linux only (``LD_PRELOAD``).
This module imports only the standard library.
"""
from __future__ import annotations

import importlib.util
import os
import shlex
import site
import sys
import sysconfig
from pathlib import Path

__all__ = ["HostEnvironmentError", "REQUIRED_MODULES", "libpython_path", "python_home",
           "python_path", "host_environment", "format_exports", "main"]

#: Modules the FMUs import from the host's Python (resources/requirements.txt: numpy,
#: scipy, numba; llvmlite is numba's compiler). pythonfmu's modules are carried in the FMU.
REQUIRED_MODULES = ("numpy", "scipy", "numba", "llvmlite")

#: Distributions whose installed metadata the FMUs read (pythonfmu: the exit guard's
#: version check, ``importlib.metadata.version("pythonfmu")``).
REQUIRED_METADATA = ("pythonfmu",)

#: Order of the variables in :func:`format_exports`.
VARIABLES = ("LD_PRELOAD", "PYTHONHOME", "PYTHONPATH")


class HostEnvironmentError(RuntimeError):
    """This Python cannot give a C/C++ importer what the FMUs need (the message says why)."""


def _version() -> str:
    return f"{sys.version_info.major}.{sys.version_info.minor}"


def _loaded_libpython() -> str | None:
    """The libpython mapped into this very process (Linux /proc/self/maps), if any."""
    stem = f"libpython{_version()}"
    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as maps:
            for line in maps:
                parts = line.split(maxsplit=5)
                if len(parts) == 6:
                    path = parts[5].strip()
                    name = os.path.basename(path)
                    if name.startswith(stem) and ".so" in name and os.path.isfile(path):
                        return path
    except OSError:
        pass
    return None


def _candidate_libraries() -> list[Path]:
    """Where sysconfig says this Python's shared library is (or would be)."""
    names = [n for n in (sysconfig.get_config_var("INSTSONAME"), sysconfig.get_config_var("LDLIBRARY"),
                         f"libpython{_version()}.so.1.0", f"libpython{_version()}.so")
             if n and ".so" in n]
    folders = []
    libdir = sysconfig.get_config_var("LIBDIR")
    multiarch = sysconfig.get_config_var("MULTIARCH")
    for folder in (libdir, libdir and multiarch and os.path.join(libdir, multiarch),
                   os.path.join(sys.base_prefix, "lib"),
                   os.path.join(sys.base_prefix, "lib", multiarch) if multiarch else None):
        if folder and folder not in folders:
            folders.append(folder)
    return [Path(folder) / name for folder in folders for name in dict.fromkeys(names)]


def libpython_path() -> str:
    """This interpreter's shared libpython, for ``LD_PRELOAD``.

    The library mapped into this process when there is one (it is the interpreter's own),
    else the shared library sysconfig names (a statically linked distribution Python, such
    as Debian's, may still have its ``libpython3.X.so.1.0`` installed beside it).

    Raises
    ------
    HostEnvironmentError
        Not on Linux, or no shared libpython of this version exists (a static build).
    """
    if not sys.platform.startswith("linux"):
        raise HostEnvironmentError(
            f"--host-env covers Linux only (LD_PRELOAD); this is {sys.platform}. The FMU's "
            "binary needs this Python's shared library loaded before it (macOS: "
            "DYLD_INSERT_LIBRARIES; Windows: python3X.dll on PATH) and PYTHONHOME/PYTHONPATH as on Linux.")
    loaded = _loaded_libpython()
    if loaded:
        return loaded
    candidates = _candidate_libraries()
    for path in candidates:
        if path.is_file():
            return str(path)
    shared = sysconfig.get_config_var("Py_ENABLE_SHARED")
    raise HostEnvironmentError(
        f"this Python ({sys.executable}, {sys.version.split()[0]}) has no shared libpython: it is "
        f"linked statically (Py_ENABLE_SHARED = {shared}) and none of "
        f"{', '.join(str(p) for p in candidates) or 'the usual places'} exists. A C/C++ importer "
        "must preload libpython for pythonfmu FMUs (LD_PRELOAD); use a Python built with "
        f"--enable-shared (pyenv: PYTHON_CONFIGURE_OPTS=--enable-shared pyenv install {sys.version.split()[0]}; "
        f"Debian/Ubuntu: apt install libpython{_version()}) and run this command with it.")


def python_home() -> str:
    """``PYTHONHOME``: ``sys.base_prefix``, or ``base_prefix:base_exec_prefix`` when they differ."""
    if sys.base_exec_prefix and sys.base_exec_prefix != sys.base_prefix:
        return f"{sys.base_prefix}{os.pathsep}{sys.base_exec_prefix}"
    return sys.base_prefix


def _import_root(module: str) -> str | None:
    """The sys.path folder a top-level module is imported from here, or None if absent."""
    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError):
        return None
    if spec is None:
        return None
    if spec.submodule_search_locations:
        location = list(spec.submodule_search_locations)[0]
    elif spec.origin and os.path.isabs(spec.origin):
        location = spec.origin
    else:
        return None
    return os.path.dirname(os.path.abspath(location))


def _metadata_root(distribution: str) -> str | None:
    """The sys.path folder that holds a distribution's installed metadata, or None."""
    from importlib import metadata

    try:
        found = metadata.distribution(distribution)
    except metadata.PackageNotFoundError:
        return None
    return str(found.locate_file(""))


def python_path(required=REQUIRED_MODULES, metadata=REQUIRED_METADATA) -> list[str]:
    """``PYTHONPATH`` folders: this Python's site-packages, then where the required modules
    and the required distributions' metadata live.

    Folders put on ``sys.path`` by ``.pth`` files are not processed for a folder that comes
    from ``PYTHONPATH``, so the folder of each required module is listed itself.

    Raises
    ------
    HostEnvironmentError
        A required module cannot be imported by this Python (the FMU would not find it
        either), or pythonfmu is not installed in it (the FMU's exit guard would be off).
    """
    folders: list[str] = []

    def add(folder):
        if folder and os.path.isdir(folder):
            folder = os.path.abspath(folder)
            if folder not in folders:
                folders.append(folder)

    for folder in site.getsitepackages():
        add(folder)
    if site.ENABLE_USER_SITE:
        add(site.getusersitepackages())
    missing = []
    for module in required:
        root = _import_root(module)
        if root is None:
            missing.append(module)
        else:
            add(root)
    if missing:
        raise HostEnvironmentError(
            f"this Python ({sys.executable}) cannot import {', '.join(missing)}, which the FMUs "
            "need at run time (resources/requirements.txt): install them into it "
            f"({sys.executable} -m pip install {' '.join(missing)}) and run this command again")
    for distribution in metadata:
        root = _metadata_root(distribution)
        if root is None:
            raise HostEnvironmentError(
                f"{distribution} is not installed in this Python ({sys.executable}): the FMUs' exit "
                f"guard reads {distribution}'s version from its installed metadata and does nothing "
                "without it, and a C/C++ importer then often crashes at exit; install it "
                f"({sys.executable} -m pip install pythonfmu==0.7.0) and run this command again")
        add(root)
    return folders


def host_environment() -> dict[str, str]:
    """``{"LD_PRELOAD", "PYTHONHOME", "PYTHONPATH"}`` for a C/C++ importer, for this Python.

    Raises
    ------
    HostEnvironmentError
        No shared libpython (e.g. a static build), not Linux, or numpy/scipy/numba missing.
    """
    return {"LD_PRELOAD": libpython_path(), "PYTHONHOME": python_home(),
            "PYTHONPATH": os.pathsep.join(python_path())}


def format_exports(env: dict[str, str], comment: bool = True) -> str:
    """``export NAME=VALUE`` lines (values quoted with :func:`shlex.quote`), for ``eval``."""
    names = [n for n in VARIABLES if n in env] + sorted(n for n in env if n not in VARIABLES)
    lines = []
    if comment:
        lines.append(f"# C/C++ importers of the galloping FMUs, Python {sys.version.split()[0]} "
                     f"({sys.executable})")
    lines += [f"export {name}={shlex.quote(str(env[name]))}" for name in names]
    return "\n".join(lines)


def main(stdout=None, stderr=None) -> int:
    """Print :func:`format_exports` of :func:`host_environment`; 0, or 2 with the reason on stderr."""
    stdout = stdout or sys.stdout
    stderr = stderr or sys.stderr
    try:
        env = host_environment()
    except HostEnvironmentError as error:
        print(f"build_fmu.py --host-env: error: {error}", file=stderr)
        return 2
    print(format_exports(env), file=stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
