"""The native kind of build: no Python in the host, the physics compiled from the kernel.

    from galloping_build.native import build_native_fmu
    build_native_fmu("GallopingLine", "dist")            # dist/GallopingLineNative.fmu
    build_native_fmu("GallopingLine", "dist", modes=4)   # dist/GallopingLineNative_4modes.fmu
    build_native_fmu("WindGust", "dist")                 # dist/WindGustNative.fmu

A native FMU is the twin of a pythonfmu FMU (its registry entry's ``twin_of``): the same
variable table, so the same names, value references, units, ranges, descriptions,
documentation and default experiment; its own model identifier (the entry's name,
``<twin>Native``) and GUID. Its binary is

- the kernel's entry points compiled ahead of time (:mod:`galloping_native.aot`),
- the one FMI core ``c/native_core.c`` (with ``c/native_state.c``), the front end of its
  version of the standard (``c/fmi2_functions.c``; ``fmi_version=3``: ``c/fmi3_functions.c``)
  and the entry's model file (``c/line_model.c``, ``c/tower_model.c``, ``c/wind_model.c``),
- the headers generated here, one function each (:func:`generated_headers`):
  ``galloping_kernel.h`` (:func:`kernel_header`), ``model_table.h``
  (:func:`model_table_header`, from the variable table with its ranges and the entry's
  own constants), and the contracts' rules and messages (:func:`contract_headers`,
  written by :mod:`galloping_native.codegen`: ``fmi_contract.h`` and the entry's model
  contract, ``line_contract.h``, ``tower_contract.h`` or ``wind_contract.h``),

linked by the C compiler (``$CC``, else cc, gcc or clang) into
``binaries/linux64/<identifier>.so`` (FMI 3.0: ``binaries/x86_64-linux/``) that needs only
the C library and libm and exports only its version's ``fmi2*`` or ``fmi3*``. The FMI
headers are fmpy's (``fmpy/c-code``). An FMI 3.0 FMU's XML is written by
:mod:`galloping_build.fmi3` from the same table (with the arrays and the terminals). A C
compiler is needed at build time only; without one, :class:`NativeBuildError` says so and
nothing else of the build is affected.
"""
from __future__ import annotations

import hashlib
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from datetime import datetime, timezone
from pathlib import Path
from xml.etree import ElementTree as ET

import galloping
from galloping import jit
import galloping_native
from galloping_fmi.core import BUILD_CONFIG
from galloping_fmi.variables import array_elements
from galloping_native import codegen

from . import documentation
from . import fmi3
from .model_description import complete_model_description
from .registry import REGISTRY, FmuEntry, build_config, default_dist, native_twin

#: The one FMI core and the model files (package data of galloping_native).
C_SOURCES = Path(galloping_native.__file__).resolve().parent / "c"


class NativeBuildError(RuntimeError):
    """The native FMU cannot be built here (no C compiler, another platform, ...)."""


def native_entry(name: str) -> FmuEntry:
    """The registry entry of the native twin of pythonfmu FMU ``name``."""
    twin = native_twin(name)
    if twin is None:
        have = ", ".join(e.twin_of for e in REGISTRY.values() if e.kind == "native")
        raise NativeBuildError(f"FMU {name!r} has no native build (only {have})")
    return twin


def native_identifier(name: str) -> str:
    """Model identifier of the native twin of FMU ``name``: ``GallopingLineNative``."""
    return native_entry(name).name


def native_file_name(name: str, modes: int | None = None) -> str:
    """``GallopingLineNative.fmu`` (2 modes), ``GallopingLineNative_<N>modes.fmu``."""
    return native_entry(name).file_name(modes)


def find_c_compiler() -> str:
    """The C compiler to use: $CC, else the first of cc, gcc, clang on PATH."""
    wanted = os.environ.get("CC")
    candidates = [wanted] if wanted else ["cc", "gcc", "clang"]
    for candidate in candidates:
        found = shutil.which(candidate.split()[0]) if candidate else None
        if found:
            return found
    raise NativeBuildError(
        "--native needs a C compiler at build time (to link the compiled kernel and the FMI "
        f"core into the FMU's shared library), and found none: "
        f"{'CC=' + repr(wanted) + ' is not on PATH' if wanted else 'no cc, gcc or clang on PATH'}. "
        "Install one (Debian/Ubuntu: apt install gcc) or set CC. The pythonfmu FMUs "
        "(python build_fmu.py without --native) need no compiler.")


def _platform_folder() -> str:
    if platform.system() == "Linux" and platform.machine() in ("x86_64", "AMD64"):
        return "linux64"
    raise NativeBuildError(f"--native builds Linux x86_64 binaries (binaries/linux64); this is "
                           f"{platform.system()} {platform.machine()}")


_c_string = codegen.c_string


def _c_double(value) -> str:
    return repr(float(value)) if value is not None else "0.0"


# -- the generated C headers: one function each, all listed in generated_headers() -------
def kernel_header(aot) -> str:
    """``galloping_kernel.h``: the prototypes of the kernel's compiled entry points and the
    kernel constants the model file reads; ``aot``: the imported
    :mod:`galloping_native.aot` (which writes it from the galloping/kernel/ package)."""
    return aot.kernel_header()


def model_table_header(name: str, variables, modes: int | None, guid: str, arrays=()) -> str:
    """``model_table.h``: the variable table for the C core (value reference = position),
    each parameter's range (``Variable.allowed``, e.g. from LINE_RANGES or WIND_RANGES), a
    String variable's start with the reason it is the only value accepted (the registry
    entry's ``string_rules``), VR_<name> macros, and the model file's own constants (the
    entry's ``table_constants``, e.g. the line's mode count); written from the same table
    as the XML, never by hand. ``name``: the pythonfmu twin, ``modes``: Galerkin modes per
    direction (None without mode variants), ``guid``: the FMU's GUID (FMI 3.0: its
    instantiation token), ``arrays``: the FMI 3.0 arrays (``FmuSpec.array_table``), whose
    value references follow the table's and VR_TIME."""
    twin = native_entry(name)
    kinds = {"Integer": "NV_INTEGER", "String": "NV_STRING", "Real": "NV_REAL"}
    rows = []
    for v in variables:
        r = v.allowed if v.causality == "parameter" else None
        rule = r.rule() if r else "must be finite"
        meaning = r.meaning if r else v.description
        if v.kind == "String":
            if v.name not in (twin.string_rules or {}):
                raise NativeBuildError(f"{twin.name}: String variable {v.name!r} needs the words "
                                       "of its string_rules entry (the native core accepts only "
                                       "its start)")
            rule, meaning = twin.string_rules[v.name]
        elif v.kind not in kinds:
            raise NativeBuildError(f"{twin.name}: variable {v.name!r} is a {v.kind}: the native "
                                   "core holds Real, Integer and String variables only")
        rows.append("    {%s, %s, %s, %s, %d, %d, %d, %d, %d, %s, %s, %s, %s, %s}," % (
            _c_string(v.name), kinds[v.kind],
            {"input": "NV_INPUT", "output": "NV_OUTPUT", "parameter": "NV_PARAMETER"}[v.causality],
            _c_double(v.start if v.causality != "output" and v.kind != "String" else 0.0),
            int(r is not None),
            int(r is not None and r.minimum is not None), int(bool(r and r.exclusive_minimum)),
            int(r is not None and r.maximum is not None), int(bool(r and r.integer)),
            _c_double(r.minimum if r else None), _c_double(r.maximum if r else None),
            _c_string(rule), _c_string(meaning),
            _c_string(str(v.start or "")) if v.kind == "String" else "NULL"))
    firsts = []
    for causality, macro in (("input", "VR_FIRST_INPUT"), ("output", "VR_FIRST_OUTPUT")):
        first = next((i for i, v in enumerate(variables) if v.causality == causality), None)
        if first is not None:
            firsts.append(f"#define {macro} {first}")
    try:
        own = list(twin.table_constants(variables, modes)) if twin.table_constants else []
    except codegen.TableLayoutError as err:
        raise NativeBuildError(str(err)) from err
    identifier = twin.name
    lines = [f"/* model_table.h of {identifier}: generated by galloping_build.native",
             " * from the variable table (galloping_fmi) and the physics ranges; do not edit. */",
             "#ifndef MODEL_TABLE_H", "#define MODEL_TABLE_H", '#include "native_model.h"', "",
             f"#define NATIVE_MODEL_IDENTIFIER {_c_string(identifier)}",
             f"#define NATIVE_GUID {_c_string(guid)}",
             f"#define N_VARIABLES {len(variables)}",
             *own, *firsts, ""]
    lines += [f"#define VR_{v.name} {i}" for i, v in enumerate(variables)]
    lines += ["", "static const NativeVariable NATIVE_VARIABLES[N_VARIABLES] = {", *rows, "};", ""]
    # FMI 3.0 (galloping_build.fmi3): the independent variable, then the arrays
    vr_of = {v.name: i for i, v in enumerate(variables)}
    array_vrs = fmi3.array_value_references(variables, arrays)
    lines += ["/* FMI 3.0 only: the independent variable time and the arrays (galloping_build.fmi3) */",
              f"#define VR_TIME {fmi3.time_value_reference(variables)}",
              f"#define N_ARRAYS {len(arrays)}"]
    for k, a in enumerate(arrays):
        array_elements(variables, a)   # checks the elements agree
        lines.append(f"static const unsigned ARRAY_{k}_ELEMENTS[{len(a.elements)}] = "
                     f"{{{', '.join(str(vr_of[n]) for n in a.elements)}}};")
    lines.append("static const NativeArray NATIVE_ARRAYS[N_ARRAYS + 1] = {")
    lines += [f"    {{{_c_string(a.name)}, {array_vrs[a.name]}, {len(a.elements)}, ARRAY_{k}_ELEMENTS}},"
              for k, a in enumerate(arrays)]
    lines += ["    {NULL, 0, 0, NULL}", "};", "", "#endif", ""]
    return "\n".join(lines)


def contract_headers(twin: FmuEntry, modes: int | None) -> dict[str, str]:
    """The contracts' C, file name -> text: ``fmi_contract.h`` (the FMI core's step rules
    and messages) and the entry's model contract (``FmuEntry.contract_header``: its file
    name and the :mod:`galloping_native.codegen` function that writes it for ``modes``).
    Generated from Python, so the GUID's digest covers them."""
    file_name, write = twin.contract_header
    return {"fmi_contract.h": codegen.fmi_contract_header(), file_name: write(modes)}


def generated_headers(twin: FmuEntry, variables, modes: int | None, guid: str, aot,
                      contracts: dict[str, str] | None = None, arrays=()) -> dict[str, str]:
    """Every C header the build generates into the compiler's include folder: file name ->
    text (``contracts``: :func:`contract_headers`, when already made). One more generated
    header is one more line here."""
    return {"galloping_kernel.h": kernel_header(aot),
            "model_table.h": model_table_header(twin.twin_of, variables, modes, guid, arrays),
            **(contract_headers(twin, modes) if contracts is None else contracts)}


def _header_words(spec, identifier: str) -> tuple[str, str]:
    """(generationTool, description) of a native FMU's XML, either version."""
    import llvmlite
    import numba

    return (f"galloping-line native build (numba {numba.__version__}, llvmlite {llvmlite.__version__})",
            spec.description.replace("documentation/index.html",
                                     "documentation/index.html; native binary"))


def base_model_description(spec, variables, identifier: str, guid: str) -> bytes:
    """modelDescription.xml before the build's completion (units, ranges,
    InitialUnknowns, the outputs' dependencies:
    :func:`galloping_build.model_description.complete_model_description`), in the form
    pythonfmu writes it for the pythonfmu twin (``Outputs`` with bare ``Unknown index``)."""
    tool, description = _header_words(spec, identifier)
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": identifier, "guid": guid,
        "generationTool": tool,
        "generationDateAndTime": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "variableNamingConvention": "structured",
        "description": description,
        "author": "galloping-line project", "license": "MIT", "version": galloping.__version__})
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": identifier, "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true", "canNotUseMemoryManagementFunctions": "true"})
    categories = ET.SubElement(root, "LogCategories")
    for category, text in (("logStatusWarning", "Log messages with fmi2Warning status."),
                           ("logStatusDiscard", "Log messages with fmi2Discard status."),
                           ("logStatusError", "Log messages with fmi2Error status."),
                           ("logAll", "Log all messages.")):
        ET.SubElement(categories, "Category", name=category, description=text)
    start, stop, step = spec.default_experiment
    ET.SubElement(root, "DefaultExperiment", startTime=repr(float(start)),
                  stopTime=repr(float(stop)), stepSize=repr(float(step)))
    model_variables = ET.SubElement(root, "ModelVariables")
    for vr, v in enumerate(variables):
        sv = ET.SubElement(model_variables, "ScalarVariable", {
            "name": v.name, "valueReference": str(vr), "description": v.description,
            "causality": v.causality,
            "variability": "fixed" if v.causality == "parameter" else (v.variability or "continuous")})
        typed = ET.SubElement(sv, v.kind)
        if v.causality != "output" and v.start is not None:
            # as pythonfmu writes it (16 significant digits); the binary's defaults are exact
            typed.set("start", str(v.start) if v.kind == "String" else str(int(v.start))
                      if v.kind == "Integer" else f"{float(v.start):.16g}")
    structure = ET.SubElement(root, "ModelStructure")
    outputs = ET.SubElement(structure, "Outputs")
    for vr, v in enumerate(variables):
        if v.causality == "output":
            ET.SubElement(outputs, "Unknown", index=str(vr + 1))
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


#: The FMI front end of each version (c/): the entry points over the one core.
FRONT_ENDS = {2: "fmi2_functions.c", 3: "fmi3_functions.c"}
#: The versions of the standard a native FMU is built for (``--fmi3``: 3).
FMI_VERSIONS = tuple(FRONT_ENDS)


def _compile(compiler: str, build: Path, objects, model_file: str, target: Path,
             fmi_version: int = 2) -> str:
    import fmpy

    headers = Path(fmpy.__file__).resolve().parent / "c-code"
    script = build / "exports.map"
    script.write_text(f"{{ global: fmi{fmi_version}*; local: *; }};\n")
    command = [compiler, "-shared", "-fPIC", "-O2", "-std=c99", "-Wall", "-Wextra",
               "-Wno-unused-parameter", f"-I{build}", f"-I{C_SOURCES}", f"-I{headers}",
               "-o", str(target), str(C_SOURCES / "native_core.c"), str(C_SOURCES / "native_state.c"),
               str(C_SOURCES / FRONT_ENDS[fmi_version]), str(C_SOURCES / model_file),
               *map(str, objects), "-lm", f"-Wl,--version-script={script}", "-Wl,-z,defs",
               # every kernel object is linked; the entry points this model file does not
               # call (another FMU's) are dropped
               "-Wl,--gc-sections"]
    p = subprocess.run(command, capture_output=True, text=True)
    if p.returncode != 0:
        raise NativeBuildError(f"the C compiler failed ({' '.join(command)}):\n{p.stderr}")
    return p.stderr   # the compiler's warnings (none expected: the tests check)


#: The platform folder under binaries/ of each version (FMI 3.0: the platform tuple).
PLATFORM_FOLDERS = {2: "linux64", 3: "x86_64-linux"}


def model_description_xml(spec, variables, arrays, identifier: str, guid: str,
                          fmi_version: int) -> bytes:
    """The complete modelDescription.xml of a native FMU of either version, from one table."""
    if fmi_version == 3:
        tool, description = _header_words(spec, identifier)
        return fmi3.model_description(spec, variables, arrays, identifier, guid, tool, description)
    return complete_model_description(base_model_description(spec, variables, identifier, guid),
                                      variables)


def build_native_fmu(name: str = "GallopingLine", out_dir: Path | str | None = None,
                     modes: int | None = None, fmi_version: int = 2) -> Path:
    """Build the native twin of pythonfmu FMU ``name`` into ``out_dir`` (default dist/);
    ``modes``: its mode variant; ``fmi_version``: 2 (FMI 2.0) or 3 (FMI 3.0, file
    ``<name>_fmi3.fmu``: the same table, core and model file behind the FMI 3.0 front end).
    Returns its path. Raises NativeBuildError (no twin, no compiler, another platform)
    before any work."""
    if fmi_version not in FMI_VERSIONS:
        raise ValueError(f"fmi_version = {fmi_version!r}: must be one of {FMI_VERSIONS}")
    twin = native_entry(name)
    compiler = find_c_compiler()
    _platform_folder()
    folder = PLATFORM_FOLDERS[fmi_version]
    from galloping_native import aot   # compiles the kernel's entry points (numba): after the checks

    spec = twin.spec
    config = build_config(spec, modes)
    variables = spec.variable_table(galloping, config)
    arrays = spec.array_table(config)
    identifier = twin.name
    out_dir = Path(out_dir) if out_dir is not None else default_dist()
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / twin.file_name(modes, fmi_version)
    # the GUID (FMI 3.0: the instantiation token): a digest of the XML and the sources the
    # binary is made of
    digest = hashlib.sha256(re.sub(rb'generationDateAndTime="[^"]*"', b"", model_description_xml(
        spec, variables, arrays, identifier, "", fmi_version)))
    for source in sorted(C_SOURCES.iterdir()):
        digest.update(source.read_bytes())
    # the whole kernel package the objects are compiled from (not only its __init__.py)
    digest.update(jit.package_digest(jit.package_files(Path(aot.K.__file__).parent)).encode())
    modes_used = config.get("n_modes")   # None: no mode variants (the wind)
    contracts = contract_headers(twin, modes_used)
    for text in contracts.values():
        digest.update(text.encode())
    guid = str(uuid.uuid5(uuid.NAMESPACE_URL, f"galloping-line:{identifier}:{digest.hexdigest()}"))
    with tempfile.TemporaryDirectory(prefix="galloping_native_") as tmp:
        build = Path(tmp)
        try:
            objects = aot.compile_objects(build / "kernel")
        except aot.NativeBuildError as err:   # the kernel left a symbol to the linker
            raise NativeBuildError(str(err)) from err
        headers = generated_headers(twin, variables, modes_used, guid, aot, contracts, arrays)
        for header, text in headers.items():
            (build / header).write_text(text)
        library = build / f"{identifier}.so"
        warnings = _compile(compiler, build, objects, twin.model_file, library, fmi_version)
        if warnings.strip():
            print(f"C compiler warnings for {identifier}:\n{warnings}", file=sys.stderr)
        xml = model_description_xml(spec, variables, arrays, identifier, guid, fmi_version)
        if fmi_version == 3:
            status = documentation.NATIVE_FMI3_STATUS_NOTE.format(twin=twin.twin_of)
            plugs = fmi3.terminals(twin.twin_of)
            host = documentation.NATIVE_FMI3_HOST_NOTE.format(
                name=identifier,
                arrays=", ".join(f"{a.name}[{len(a.elements)}]" for a in arrays) or "(none)",
                terminals=("with the terminals " + ", ".join(t[0] for t in plugs)
                           + " (plug: a line's support_A into a tower's span_side2, support_B "
                           "into span_side1)") if plugs else "(none: no terminals)")
        else:
            status = documentation.NATIVE_STATUS_NOTE.format(twin=twin.twin_of)
            host = documentation.NATIVE_HOST_NOTE.format(name=identifier)
        doc = documentation.documentation_html(
            spec, variables, galloping.__version__, config, title=identifier, status_note=status,
            host_note=host, built_with=documentation.NATIVE_BUILT_WITH, fmi_version=fmi_version,
            arrays=arrays if fmi_version == 3 else ())
        terminals = fmi3.terminals_and_icons(twin.twin_of) if fmi_version == 3 else None
        partial = target.with_name(target.name + ".part")
        with zipfile.ZipFile(partial, "w", compression=zipfile.ZIP_DEFLATED) as fmu:
            fmu.writestr("modelDescription.xml", xml)
            fmu.write(library, f"binaries/{folder}/{identifier}.so")
            fmu.writestr("documentation/index.html", doc)
            if terminals is not None:
                fmu.writestr("terminalsAndIcons/terminalsAndIcons.xml", terminals)
            fmu.writestr(f"resources/{BUILD_CONFIG}",
                         json.dumps({**config, "version": galloping.__version__, "native": True,
                                     "fmi_version": f"{fmi_version}.0"}))
        partial.replace(target)   # never a half-written FMU under the real name
    return target
