"""Documentation of every FMU, generated from the same variable table as the XML (the
FMU module's ``FmuSpec``): ``documentation/index.html`` inside the FMU and the
nomenclature tables of the README.

Build time only (no adapter reads it at run time), hence here and not in ``galloping_fmi``:
both kinds of build (:mod:`galloping_build.pythonfmu`, :mod:`galloping_build.native`) write
the page, ``python build_fmu.py --print-nomenclature`` prints the tables.
"""
from __future__ import annotations

import html

from galloping_fmi.variables import Variable

from .registry import variable_table

C_HOST_NOTE = """The binary is pythonfmu's export library: it is not linked against libpython and
runs the model in an embedded CPython 3.11 with numpy, scipy and numba (see
resources/requirements.txt). Inside a Python host (fmpy) it uses that interpreter. From a
C/C++ importer, start the host with, for example:

    LD_PRELOAD=$PREFIX/lib/libpython3.11.so.1.0 \\
    PYTHONHOME=$PREFIX \\
    PYTHONPATH=<site-packages holding numpy, scipy, numba> \\
    ./my_master {name}.fmu

where $PREFIX is the Python installation (python3 -c "import sys; print(sys.base_prefix)")."""

STATUS_NOTE = """pythonfmu 0.7.0 cannot return fmi2Error. Invalid parameters are reported (status
error, naming the variable, its value and the allowed range) when leaving initialisation and
then fmi2Fatal is returned; an input the model refuses (for the line: a non-finite input or a
negative wind), a non-positive step, a step that does not start at the current time or a
diverging state make fmi2DoStep return fmi2Discard with a message, and the state stays at the
last good communication point. Parameters set after initialisation are ignored with a
warning. Warnings, discards and errors reach the importer's logger with logging on or off
(on Linux x86-64; elsewhere only with logging on); debug messages only when it is on (fmpy:
debug_logging=True)."""

NATIVE_STATUS_NOTE = """This is the native build: a shared library compiled from the package's kernel
(numba ahead of time) and a C FMI layer; it needs no Python. Statuses follow the
standard's intent: an invalid parameter makes fmi2ExitInitializationMode return fmi2Error
with a message naming the variable, its value and the allowed range (fmi2Reset starts
over); a step the model refuses (the line: an input out of its range, a diverging state,
more than 1e7 RK4 sub-steps) makes fmi2DoStep return fmi2Discard with the reason, the state stays at the last
good communication point, fmi2Terminated reads true and fmi2LastSuccessfulTime is that
point; a call the standard does not allow (wrong order, a step not starting at the current
time or not > 0, setting an output, or a parameter after initialisation, a String
parameter other than its default: the native build reads no files) returns fmi2Error
and changes nothing. Messages of status warning, discard and error always reach the
importer's logger. (The pythonfmu {twin} FMU reports the same cases as fmi2Fatal /
fmi2Discard / warning: pythonfmu cannot return fmi2Error.)"""

NATIVE_HOST_NOTE = """binaries/linux64/{name}.so needs only the C library and libm (ldd shows no libpython):
load it from any FMI 2.0 co-simulation importer (fmpy, fmusim, libcosim, OMSimulator, a C
or C++ master) with no Python environment, no LD_PRELOAD, PYTHONHOME or PYTHONPATH. An
instance starts in about a millisecond (the pythonfmu FMU: 1 to 5 s)."""

NATIVE_BUILT_WITH = "compiled from the package's kernel (numba ahead of time) with a C FMI layer"

NATIVE_FMI3_STATUS_NOTE = """This is the native build as an FMI 3.0 co-simulation FMU: the same shared library
code (the package's kernel compiled ahead of time, the one C FMI core) as its FMI 2.0
twin {twin}Native.fmu behind the FMI 3.0 entry points; it needs no Python and gives the
twin's numbers to the last bit. Statuses: an invalid parameter makes
fmi3ExitInitializationMode return fmi3Error with a message naming the variable, its value
and the allowed range (fmi3Reset starts over); a step the model refuses (the line: an
input out of its range, a diverging state, more than 1e7 RK4 sub-steps) makes fmi3DoStep
return fmi3Discard with the reason, terminateSimulation true and lastSuccessfulTime the
last good communication point, where the state stays (a later step, fmi3SetFMUState or
fmi3Reset may go on from it); a call the standard does not allow (wrong order, a step not
starting at the current time or not > 0, setting an output, the independent variable or a
parameter after initialisation, a String parameter other than its default, nValues that
does not match the arrays) returns fmi3Error and changes nothing. No event mode, clocks,
configuration mode, intermediate update or derivatives: these calls return fmi3Error with
the reason. Messages of status warning, discard and error always reach the importer's
logger."""

NATIVE_FMI3_HOST_NOTE = """binaries/x86_64-linux/{name}.so needs only the C library and libm (ldd shows no
libpython): load it from any FMI 3.0 co-simulation importer (fmpy, fmusim, ecos, a C or
C++ master) with no Python environment. Besides the scalars of the FMI 2.0 twin (same
names and value references) it has the independent variable time (value reference =
the number of scalars), the arrays {arrays}, and terminalsAndIcons/terminalsAndIcons.xml
{terminals}."""

def _fmt(v: Variable) -> str:
    if v.start is None:
        return ""
    if v.kind == "String":
        return f'"{v.start}"'
    return str(v.start) if v.kind in ("Integer", "Boolean") else f"{v.start:.6g}"


def nomenclature_markdown(variables: list[Variable]) -> str:
    """The README's nomenclature table (name, causality, meaning, unit, default)."""
    rows = ["| name | causality | meaning | unit | default |", "|---|---|---|---|---|"]
    for v in variables:
        rows.append(f"| `{v.name}` | {v.causality} | {v.description} | {v.unit or '-'} | {_fmt(v)} |")
    return "\n".join(rows)


def nomenclature(name: str, modes: int | None = None) -> str:
    """The README's nomenclature table of one FMU of the registry (and mode variant)."""
    return nomenclature_markdown(variable_table(name, modes))


def _rules_html(rules) -> str:
    """The rules that depend on other quantities, as a table (galloping.rules.Rule)."""
    esc = html.escape
    rows = []
    for r in rules:
        used = " ".join([r.holds] + [e for _, e in r.terms])
        where = "; ".join([f"{name} = {expression}" for name, expression in r.terms]
                          + [f"{name} = {value:g}" for name, value in r.constants if name in used])
        rows.append(f"<tr><td><code>{esc(r.name)}</code></td><td><code>{esc(r.holds)}</code>"
                    f"{'<br>where ' + esc(where) if where else ''}</td><td>{r.severity}</td>"
                    f"<td>{esc(r.meaning)}</td></tr>")
    return ("<h2>Rules that depend on other quantities</h2><p>Checked after each variable's "
            "own range (min and max in the variable table below); the first that fails is reported, by name. Both the "
            "pythonfmu and the native build check these same rules.</p>\n<table><tr><th>variable"
            "</th><th>must hold</th><th>if not</th><th>meaning</th></tr>\n" + "\n".join(rows)
            + "\n</table>")


def documentation_html(spec, variables: list[Variable], version: str, config: dict,
                       title: str | None = None, status_note: str = STATUS_NOTE,
                       host_note: str | None = None, built_with: str = "built with pythonfmu",
                       fmi_version: int = 2, arrays=()) -> str:
    """documentation/index.html of one FMU (spec: its ``core.FmuSpec``); the native build
    (:mod:`galloping_build.native`) gives its own title, status and host notes, its
    version of the standard (``fmi_version`` 2 or 3) and, for FMI 3.0, its arrays
    (``FmuSpec.array_table``), listed after the scalars."""
    esc = html.escape
    title = title or spec.name
    host_note = C_HOST_NOTE.format(name=spec.name) if host_note is None else host_note
    rows = "\n".join(
        f"<tr><td><code>{esc(v.name)}</code></td><td>{v.causality}</td><td>{esc(v.unit or '-')}</td>"
        f"<td>{esc(_fmt(v))}</td><td>{esc(v.description)}</td></tr>" for v in variables)
    by_name = {v.name: v for v in variables}
    for a in arrays:
        first = by_name[a.elements[0]]
        rows += (f"\n<tr><td><code>{esc(a.name)}[{len(a.elements)}]</code></td><td>{first.causality}</td>"
                 f"<td>{esc(first.unit or '-')}</td><td>-</td><td>{esc(a.description)}</td></tr>")
    variant = "".join(f", {k} = {v}" for k, v in sorted(config.items()))
    sections = "\n".join(f"<h2>{esc(title)}</h2><pre>{esc(text)}</pre>"
                         for title, text in spec.documentation)
    if spec.rules is not None:
        sections += "\n" + _rules_html(spec.rules({**spec.config_defaults, **config}))
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{esc(title)} FMU</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:2em auto}}td,th{{border-bottom:1px solid #ccc;padding:2px 6px;text-align:left}}pre{{background:#f4f4f4;padding:1em;overflow-x:auto;white-space:pre-wrap}}</style>
</head><body>
<h1>{esc(title)}, version {esc(version)}{esc(variant)}</h1>
<p>{esc(spec.description)} FMI {fmi_version}.0 co-simulation, {esc(built_with)} by the galloping-line
project. <b>All angles are radians</b>; every Real carries its SI unit.</p>
{sections}
<h2>Errors and statuses</h2><pre>{esc(status_note)}</pre>
<h2>Using it from a C/C++ importer</h2><pre>{esc(host_note)}</pre>
<h2>Variables</h2>
<table><tr><th>name</th><th>causality</th><th>unit</th><th>default</th><th>description</th></tr>
{rows}
</table>
</body></html>
"""
