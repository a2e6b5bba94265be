"""Build the native FMUs: no Python in the host, the physics compiled from the kernel.

    from galloping_native.build import build_native_fmu
    build_native_fmu("GallopingLine", "dist")            # dist/GallopingLineNative.fmu
    build_native_fmu("GallopingLine", "dist", modes=4)   # dist/GallopingLineNative_4modes.fmu

The FMU is the pythonfmu FMU's twin: the same variable table (``galloping_fmi.line``),
so the same names, value references, units, ranges, descriptions, documentation and
default experiment; its own model identifier (``<name>Native``) and GUID. Its binary is

- the kernel's entry points compiled ahead of time (:mod:`galloping_native.aot`),
- the one FMI core ``c/fmi2_core.c`` and the FMU's model file (``c/line_model.c``),
- ``model_table.h``, generated here from the variable table and ``LINE_RANGES``,

linked by the C compiler (``$CC``, else cc, gcc or clang) into
``binaries/linux64/<identifier>.so`` that needs only the C library and libm. The FMI 2.0
headers are fmpy's (``fmpy/c-code``). A C compiler is needed at build time only; without
one, :class:`NativeBuildError` says so and nothing else of the build is affected.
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
from galloping_fmi.core import BUILD_CONFIG
from galloping_fmi.documentation import documentation_html

from . import codegen

#: The FMUs that have a native twin (the tower's exact step needs scipy's matrix
#: exponential and the wind's turbulence numpy's random generator: see the README).
NATIVE_FMUS = ("GallopingLine",)
C_SOURCES = Path(__file__).resolve().parent / "c"
#: Model file of each native FMU in C_SOURCES.
MODEL_FILES = {"GallopingLine": "line_model.c"}
#: per model: its generated contract header and the function that writes it (n_modes)
CONTRACT_HEADERS = {"GallopingLine": ("line_contract.h", codegen.line_contract_header)}


class NativeBuildError(RuntimeError):
    """The native FMU cannot be built here (no C compiler, another platform, ...)."""


def native_identifier(name: str) -> str:
    """Model identifier of the native twin of FMU ``name``: ``GallopingLineNative``."""
    return f"{name}Native"


def native_file_name(name: str, modes: int | None = None) -> str:
    """``GallopingLineNative.fmu`` (2 modes), ``GallopingLineNative_<N>modes.fmu``."""
    if modes not in (None, 2):
        return f"{native_identifier(name)}_{int(modes)}modes.fmu"
    return f"{native_identifier(name)}.fmu"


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


def model_table_header(name: str, variables, modes: int, guid: str) -> str:
    """``model_table.h``: the variable table for the C core (value reference = position),
    each parameter's range (``Variable.allowed``, from LINE_RANGES), VR_<name> macros and
    the constants the model file needs; written from the same table as the XML, never by
    hand."""
    rows = []
    for v in variables:
        r = v.allowed if v.causality == "parameter" else None
        rows.append("    {%s, %s, %s, %s, %d, %d, %d, %d, %d, %s, %s, %s, %s}," % (
            _c_string(v.name), "NV_INTEGER" if v.kind == "Integer" else "NV_REAL",
            {"input": "NV_INPUT", "output": "NV_OUTPUT", "parameter": "NV_PARAMETER"}[v.causality],
            _c_double(v.start if v.causality != "output" else 0.0), int(r is not None),
            int(r is not None and r.minimum is not None), int(bool(r and r.exclusive_minimum)),
            int(r is not None and r.maximum is not None), int(bool(r and r.integer)),
            _c_double(r.minimum if r else None), _c_double(r.maximum if r else None),
            _c_string(r.rule() if r else "must be finite"),
            _c_string(r.meaning if r else v.description)))
    index = {v.name: i for i, v in enumerate(variables)}
    first_input = next(i for i, v in enumerate(variables) if v.causality == "input")
    first_output = next(i for i, v in enumerate(variables) if v.causality == "output")
    n_damping = max(2, modes)
    # the model file reads these groups by offset from their first member: check that
    groups = [[f"xi_{d}{k}" for d in ("v", "w", "theta") for k in range(1, n_damping + 1)],
              [f"r_{c}{i}" for c in "yzM" for i in range(4)],
              [f"q_{d}{k}_start" for d in ("v", "w", "theta") for k in range(1, modes + 1)]]
    for group in groups:
        if [index[g] for g in group] != list(range(index[group[0]], index[group[0]] + len(group))):
            raise NativeBuildError(f"the variable table's {group[0]}.. are not contiguous")
    lines = [f"/* model_table.h of {native_identifier(name)}: generated by galloping_native.build",
             " * from the variable table (galloping_fmi) and LINE_RANGES; do not edit. */",
             "#ifndef MODEL_TABLE_H", "#define MODEL_TABLE_H", '#include "native_model.h"', "",
             f"#define NATIVE_MODEL_IDENTIFIER {_c_string(native_identifier(name))}",
             f"#define NATIVE_GUID {_c_string(guid)}",
             f"#define N_VARIABLES {len(variables)}",
             f"#define NATIVE_N_MODES {modes}",
             f"#define NATIVE_N_DAMPING {n_damping}",
             f"#define VR_FIRST_INPUT {first_input}",
             f"#define VR_FIRST_OUTPUT {first_output}",
             ""]
    lines += [f"#define VR_{v.name} {i}" for i, v in enumerate(variables)]
    lines += ["", "static const NativeVariable NATIVE_VARIABLES[N_VARIABLES] = {", *rows, "};",
              "", "#endif", ""]
    return "\n".join(lines)


def base_model_description(spec, variables, identifier: str, guid: str) -> bytes:
    """modelDescription.xml before the build's completion (units, ranges,
    InitialUnknowns: ``galloping_cosim.build.complete_model_description``), in the form
    pythonfmu writes it for the pythonfmu FMU."""
    import llvmlite
    import numba

    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": identifier, "guid": guid,
        "generationTool": f"galloping-line native build (numba {numba.__version__}, "
                          f"llvmlite {llvmlite.__version__})",
        "generationDateAndTime": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "variableNamingConvention": "structured",
        "description": spec.description.replace("documentation/index.html",
                                                "documentation/index.html; native binary"),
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
            "variability": "fixed" if v.causality == "parameter" else "continuous"})
        typed = ET.SubElement(sv, v.kind)
        if v.causality != "output" and v.start is not None:
            # as pythonfmu writes it (16 significant digits); the binary's defaults are exact
            typed.set("start", str(int(v.start)) if v.kind == "Integer" else f"{float(v.start):.16g}")
    structure = ET.SubElement(root, "ModelStructure")
    outputs = ET.SubElement(structure, "Outputs")
    for vr, v in enumerate(variables):
        if v.causality == "output":
            ET.SubElement(outputs, "Unknown", index=str(vr + 1))
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


NATIVE_STATUS_NOTE = """This is the native build: a shared library compiled from the package's kernel
(numba ahead of time) and a C FMI layer; it needs no Python. Statuses follow the
standard's intent: an invalid parameter makes fmi2ExitInitializationMode return fmi2Error
with a message naming the variable, its value and the allowed range (fmi2Reset starts
over); an input the model refuses, a diverging state or a step needing more than 1e7 RK4
sub-steps makes fmi2DoStep return fmi2Discard with the reason, the state stays at the last
good communication point, fmi2Terminated reads true and fmi2LastSuccessfulTime is that
point; a call the standard does not allow (wrong order, a step not starting at the current
time or not > 0, setting an output, or a parameter after initialisation) returns fmi2Error
and changes nothing. Messages of status warning, discard and error always reach the
importer's logger. (The pythonfmu GallopingLine FMU reports the same cases as fmi2Fatal /
fmi2Discard / warning: pythonfmu cannot return fmi2Error.)"""

NATIVE_HOST_NOTE = """binaries/linux64/{name}.so needs only the C library and libm (ldd shows no libpython):
load it from any FMI 2.0 co-simulation importer (fmpy, fmusim, libcosim, OMSimulator, a C
or C++ master) with no Python environment, no LD_PRELOAD, PYTHONHOME or PYTHONPATH. An
instance starts in about a millisecond (the pythonfmu FMU: 1 to 5 s)."""


def _compile(compiler: str, build: Path, objects, model_file: str, target: Path) -> str:
    import fmpy

    headers = Path(fmpy.__file__).resolve().parent / "c-code"
    script = build / "exports.map"
    script.write_text("{ global: fmi2*; local: *; };\n")
    command = [compiler, "-shared", "-fPIC", "-O2", "-std=c99", "-Wall", "-Wextra",
               "-Wno-unused-parameter", f"-I{build}", f"-I{C_SOURCES}", f"-I{headers}",
               "-o", str(target), str(C_SOURCES / "fmi2_core.c"), str(C_SOURCES / model_file),
               *map(str, objects), "-lm", f"-Wl,--version-script={script}", "-Wl,-z,defs"]
    p = subprocess.run(command, capture_output=True, text=True)
    if p.returncode != 0:
        raise NativeBuildError(f"the C compiler failed ({' '.join(command)}):\n{p.stderr}")
    return p.stderr   # the compiler's warnings (none expected: the tests check)


def build_native_fmu(name: str = "GallopingLine", out_dir: Path | str | None = None,
                     modes: int | None = None) -> Path:
    """Build the native twin of FMU ``name`` into ``out_dir`` (default dist/); returns its
    path. Raises NativeBuildError (no compiler, another platform) before any work."""
    from galloping_cosim.build import FMUS, build_config, complete_model_description, default_dist

    if name not in NATIVE_FMUS:
        raise NativeBuildError(f"FMU {name!r} has no native build (only {', '.join(NATIVE_FMUS)})")
    compiler = find_c_compiler()
    folder = _platform_folder()
    from . import aot   # compiles the kernel's entry points (numba): after the checks above

    spec = FMUS[name]
    config = build_config(spec, modes)
    variables = spec.variable_table(galloping, config)
    identifier = native_identifier(name)
    out_dir = Path(out_dir) if out_dir is not None else default_dist()
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / native_file_name(name, modes)
    # the GUID: a digest of the XML and the sources the binary is made of
    digest = hashlib.sha256(re.sub(rb'generationDateAndTime="[^"]*"', b"",
                                   base_model_description(spec, variables, identifier, "")))
    for source in sorted(C_SOURCES.iterdir()):
        digest.update(source.read_bytes())
    digest.update(Path(aot.K.__file__).read_bytes())
    # the contracts' C (rules, messages): generated from Python, so part of the sources
    contract_headers = {"fmi_contract.h": codegen.fmi_contract_header(),
                        CONTRACT_HEADERS[name][0]: CONTRACT_HEADERS[name][1](config["n_modes"])}
    for text in contract_headers.values():
        digest.update(text.encode())
    guid = str(uuid.uuid5(uuid.NAMESPACE_URL, f"galloping-line:{identifier}:{digest.hexdigest()}"))
    with tempfile.TemporaryDirectory(prefix="galloping_native_") as tmp:
        build = Path(tmp)
        objects = aot.compile_objects(build / "kernel")
        shutil.copy(build / "kernel" / "galloping_kernel.h", build / "galloping_kernel.h")
        (build / "model_table.h").write_text(model_table_header(name, variables, config["n_modes"], guid))
        for header, text in contract_headers.items():
            (build / header).write_text(text)
        library = build / f"{identifier}.so"
        warnings = _compile(compiler, build, objects, MODEL_FILES[name], library)
        if warnings.strip():
            print(f"C compiler warnings for {identifier}:\n{warnings}", file=sys.stderr)
        xml = complete_model_description(base_model_description(spec, variables, identifier, guid),
                                         variables)
        doc = documentation_html(spec, variables, galloping.__version__, config,
                                 title=identifier, status_note=NATIVE_STATUS_NOTE,
                                 host_note=NATIVE_HOST_NOTE.format(name=identifier),
                                 built_with="compiled from the package's kernel (numba ahead of "
                                            "time) with a C FMI layer")
        partial = target.with_name(target.name + ".part")
        with zipfile.ZipFile(partial, "w", compression=zipfile.ZIP_DEFLATED) as fmu:
            fmu.writestr("modelDescription.xml", xml)
            fmu.write(library, f"binaries/{folder}/{identifier}.so")
            fmu.writestr("documentation/index.html", doc)
            fmu.writestr(f"resources/{BUILD_CONFIG}",
                         json.dumps({**config, "version": galloping.__version__, "native": True}))
        partial.replace(target)   # never a half-written FMU under the real name
    return target
