"""The one registry of the project's FMUs: what is built, of which kind, under which name.

    from galloping_build.registry import REGISTRY, fmu_file_name
    REGISTRY["GallopingLine"].kind             # "pythonfmu"
    REGISTRY["GallopingLineNative"].twin_of    # "GallopingLine"
    REGISTRY["WindGustNative"].twin_of         # "WindGust"
    fmu_file_name("GallopingLine", 4)          # "GallopingLine_4modes.fmu"

Every FMU is an :class:`FmuEntry`: its model identifier, its kind of build (``"pythonfmu"``:
:mod:`galloping_build.pythonfmu`; ``"native"``: :mod:`galloping_build.native`), the
:class:`galloping_fmi.core.FmuSpec` that holds its variable table, whether it comes in
variants by mode count (``n_modes`` of the build configuration, docs/MODEL.md: the Galerkin
modes per direction) and, for a native twin, its model file in ``galloping_native/c`` and
the pythonfmu FMU whose table it shares. No other module names an FMU to decide how to
build it: they ask this registry.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import galloping
from galloping_fmi import line, tower, wind
from galloping_fmi.core import FmuSpec
from galloping_native import codegen

#: The kinds of build (the module of galloping_build that builds each).
KINDS = ("pythonfmu", "native")


@dataclass(frozen=True)
class FmuEntry:
    """One FMU of the project.

    name : model identifier, FMU file stem (``GallopingLine``, ``GallopingLineNative``)
    kind : one of :data:`KINDS`
    spec : its FmuSpec (a native twin: its pythonfmu twin's, so the same variable table)
    has_modes : built in variants by mode count (``--modes N``): file ``<name>_<N>modes.fmu``
        for N other than the spec's default ``n_modes``
    model_file : native only: the C model file in ``galloping_native/c``
    twin_of : native only: the pythonfmu FMU whose variable table and behaviour it shares
    contract_header : native only: (file name, ``n_modes -> C text``) of the model file's
        generated contract header (:mod:`galloping_native.codegen`; n_modes None without
        mode variants)
    table_constants : native only, optional: ``(variables, n_modes) -> C lines`` of the
        model file's own constants in ``model_table.h`` (may check the table's layout)
    string_rules : native only: {String variable: (why only its start is accepted,
        its meaning)}; the native core refuses any other value (it reads no text)
    """

    name: str
    kind: str
    spec: FmuSpec
    has_modes: bool = False
    model_file: str | None = None
    twin_of: str | None = None
    contract_header: tuple[str, Callable[[int | None], str]] | None = None
    table_constants: Callable[[list, int | None], list[str]] | None = None
    string_rules: dict[str, tuple[str, str]] | None = None

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"FMU {self.name!r}: kind = {self.kind!r}, must be one of {KINDS}")
        if self.has_modes != ("n_modes" in self.spec.config_defaults):
            raise ValueError(f"FMU {self.name!r}: has_modes = {self.has_modes} but its spec "
                             f"{'lacks' if self.has_modes else 'has'} an n_modes default")
        named = [f is not None for f in (self.model_file, self.twin_of, self.contract_header)]
        if (not all(named)) if self.kind == "native" else any(named):
            raise ValueError(f"FMU {self.name!r}: a native FMU, and only one, names its "
                             "model_file, twin_of and contract_header")
        if self.kind != "native" and (self.table_constants or self.string_rules):
            raise ValueError(f"FMU {self.name!r}: table_constants and string_rules are for "
                             "native FMUs only")

    @property
    def default_modes(self) -> int | None:
        """The spec's default mode count (the variant without suffix), None without modes."""
        return self.spec.config_defaults.get("n_modes")

    def file_name(self, modes: int | None = None, fmi_version: int = 2) -> str:
        """``<name>.fmu`` (default variant), ``<name>_<N>modes.fmu`` (N modes per direction);
        FMI 3.0 (``fmi_version`` 3): ``<name>_fmi3.fmu``, ``<name>_<N>modes_fmi3.fmu``."""
        if modes is not None and not self.has_modes:
            raise ValueError(f"--modes applies to {modal_names(self.kind)} only, not to {self.name}")
        if fmi_version not in (2, 3):
            raise ValueError(f"fmi_version = {fmi_version!r}: must be 2 or 3")
        stem = self.name
        if self.has_modes and modes not in (None, self.default_modes):
            stem = f"{self.name}_{int(modes)}modes"
        return f"{stem}{'_fmi3' if fmi_version == 3 else ''}.fmu"


#: Every FMU of the project, by model identifier: the pythonfmu FMUs, then native twins.
REGISTRY: dict[str, FmuEntry] = {e.name: e for e in (
    FmuEntry(line.SPEC.name, "pythonfmu", line.SPEC, has_modes=True),
    FmuEntry(tower.SPEC.name, "pythonfmu", tower.SPEC),
    FmuEntry(wind.SPEC.name, "pythonfmu", wind.SPEC),
    FmuEntry(line.SPEC.name + "Native", "native", line.SPEC, has_modes=True,
             model_file="line_model.c", twin_of=line.SPEC.name,
             contract_header=("line_contract.h", codegen.line_contract_header),
             table_constants=codegen.line_table_constants),
    FmuEntry(tower.SPEC.name + "Native", "native", tower.SPEC, model_file="tower_model.c",
             twin_of=tower.SPEC.name,
             contract_header=("tower_contract.h", codegen.tower_contract_header)),
    FmuEntry(wind.SPEC.name + "Native", "native", wind.SPEC,
             model_file="wind_model.c", twin_of=wind.SPEC.name,
             contract_header=("wind_contract.h", codegen.wind_contract_header),
             string_rules={"series_file": (
                 f'must be "" in {wind.SPEC.name}Native, which reads no files: a recorded wind '
                 f"series needs the pythonfmu {wind.SPEC.name}.fmu (python build_fmu.py --fmu "
                 f"{wind.SPEC.name})", "recorded wind speed series (CSV)")}),
)}

#: The pythonfmu FMUs' specs by name (``python build_fmu.py`` builds these).
FMUS: dict[str, FmuSpec] = {n: e.spec for n, e in REGISTRY.items() if e.kind == "pythonfmu"}


def names(kind: str) -> list[str]:
    """The FMUs of one kind of build, in registry order."""
    return [n for n, e in REGISTRY.items() if e.kind == kind]


def modal_names(kind: str = "pythonfmu") -> str:
    """``"GallopingLine"``: the FMUs of a kind that have mode variants, for messages."""
    return " and ".join(n for n in names(kind) if REGISTRY[n].has_modes)


def entry(name: str) -> FmuEntry:
    """The registry entry of FMU ``name``; ValueError naming the allowed ones otherwise."""
    if name not in REGISTRY:
        raise ValueError(f"FMU {name!r}: must be one of {', '.join(REGISTRY)}")
    return REGISTRY[name]


def native_twin(name: str) -> FmuEntry | None:
    """The native twin of pythonfmu FMU ``name`` (``GallopingLine`` ->
    ``GallopingLineNative``), None when it has none."""
    return next((e for e in REGISTRY.values() if e.twin_of == name), None)


def modes_of(name: str, modes: int | None) -> int | None:
    """``modes`` for an FMU with mode variants, None for the others (one command line's
    ``--modes`` applied to every FMU it builds)."""
    return modes if entry(name).has_modes else None


def fmu_file_name(name: str, modes: int | None = None) -> str:
    """``GallopingLine.fmu`` (2 modes), ``GallopingLine_<N>modes.fmu``, ``Tower.fmu`` ..."""
    return entry(name).file_name(modes)


def build_config(spec: FmuSpec, modes: int | None = None) -> dict:
    """The build configuration written into resources/ (the spec's defaults, overridden);
    ``modes``: Galerkin modes per direction (docs/MODEL.md), an integer >= 1."""
    config = dict(spec.config_defaults)
    if modes is not None:
        if "n_modes" not in config:
            raise ValueError(f"--modes applies to {modal_names()} only, not to {spec.name}")
        if int(modes) < 1:
            raise ValueError(f"modes = {modes}: must be >= 1")
        config["n_modes"] = int(modes)
    return config


def variable_table(name: str, modes: int | None = None) -> list:
    """The variable table of one FMU (and mode variant) as the build writes it."""
    spec = entry(name).spec
    return spec.variable_table(galloping, build_config(spec, modes))


def default_dist() -> Path:
    """dist/ of the repository this package runs from, else dist/ of the working folder."""
    repo = Path(galloping.__file__).resolve().parents[2]
    return repo / "dist" if (repo / "pyproject.toml").is_file() else Path.cwd() / "dist"
