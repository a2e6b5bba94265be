"""galloping_build: every build of the project's FMUs, in one place.

    from galloping_build import build, build_fmu, build_native_fmu, ensure, ensure_fmu
    build_fmu("GallopingLine", "dist", modes=4)   # dist/GallopingLine_4modes.fmu (pythonfmu)
    build_native_fmu("GallopingLine", "dist")     # dist/GallopingLineNative.fmu (no Python)
    build("GallopingLineNative", "dist")          # any FMU of the registry, by its kind
    ensure("TowerNative", out_dir="dist")         # built when missing or older than the sources

``registry``: the one list of FMUs (kind, spec, mode variants, file names, native model
file); ``pythonfmu`` and ``native``: one module per kind of build; ``model_description``:
the XML completion both share; ``documentation``: the FMU's documentation page and the
README's nomenclature tables. Imports run downward only: this package uses ``galloping``
(physics), ``galloping_fmi`` (adapters, variable tables) and ``galloping_native`` (the
kernel compiled ahead of time, the C sources); ``galloping_cosim``, the command line
``build_fmu.py``, scenarios, benchmarks and tests use it.
"""
from __future__ import annotations

from pathlib import Path

from .documentation import nomenclature
from .model_description import complete_model_description
from .native import NativeBuildError, build_native_fmu, find_c_compiler, native_file_name
from .pythonfmu import build_all, build_fmu, ensure_fmu
from .registry import (FMUS, REGISTRY, FmuEntry, build_config, default_dist, entry,
                       fmu_file_name, native_twin, variable_table)

__all__ = ["FMUS", "REGISTRY", "FmuEntry", "NativeBuildError", "build", "build_all",
           "build_config", "build_fmu", "build_native_fmu", "complete_model_description",
           "default_dist", "ensure", "ensure_fmu", "entry", "find_c_compiler", "fmu_file_name",
           "native_file_name", "native_twin", "nomenclature", "variable_table"]

#: The function that builds each kind of FMU, called with its pythonfmu name
#: (a native twin: the name of the FMU it is the twin of).
BUILDERS = {"pythonfmu": build_fmu, "native": build_native_fmu}


def build(name: str, out_dir: Path | str | None = None, modes: int | None = None,
          fmi_version: int = 2) -> Path:
    """Build FMU ``name`` of the registry (any kind) into ``out_dir`` (default dist/);
    ``modes``: Galerkin modes per direction of an FMU with mode variants; ``fmi_version``
    3: its FMI 3.0 form (native FMUs only, ``<name>_fmi3.fmu``). Returns its path."""
    e = entry(name)
    if fmi_version != 2:
        if e.kind != "native":
            raise ValueError(f"FMU {name!r}: FMI {fmi_version}.0 is built for the native FMUs "
                             f"only ({', '.join(n for n, x in REGISTRY.items() if x.kind == 'native')}; "
                             "docs/fmi3.md says why not the pythonfmu ones)")
        return build_native_fmu(e.twin_of, out_dir, modes, fmi_version=fmi_version)
    return BUILDERS[e.kind](e.twin_of or e.name, out_dir, modes)


def ensure(name: str, modes: int | None = None, out_dir: Path | str | None = None,
           fmi_version: int = 2) -> Path:
    """Path of FMU ``name`` of the registry (any kind) in ``out_dir`` (default dist/),
    (re)built by :func:`build` when missing or older than the project's sources (for a
    native FMU also its C sources, ``galloping_native/c``); ``fmi_version`` 3: its FMI 3.0
    form (native FMUs only)."""
    e = entry(name)
    if e.kind == "pythonfmu" and fmi_version == 2:
        return ensure_fmu(name, modes, out_dir)
    import sys

    from .native import C_SOURCES
    from .pythonfmu import _newest_source_mtime

    path = ((Path(out_dir) if out_dir is not None else default_dist())
            / e.file_name(modes, fmi_version))
    newest = max([_newest_source_mtime()] + [f.stat().st_mtime for f in C_SOURCES.iterdir()])
    if not path.is_file() or path.stat().st_mtime < newest:
        print(f"building {path} ...", file=sys.stderr, flush=True)
        build(name, path.parent, modes, fmi_version)
    return path
