"""C generated from the Python contracts, so that no C file restates a rule or a message.

- :func:`fmi_contract_header` (``fmi_contract.h``, for the one FMI core ``native_core.c``):
  the step rules and messages of ``galloping_fmi.contract``.
- :func:`line_contract_header` (``line_contract.h``, for ``line_model.c``): the line's
  dependent parameter rules, initial-value rules and input rules
  (``galloping.line_rules``), its step messages and the status texts of
  ``galloping.model.STATUS_TEXT``; :func:`line_table_constants`, the line's lines of
  ``model_table.h`` (the build's mode count, the variable groups the model file reads by
  offset).
- :func:`wind_contract_header` (``wind_contract.h``, for ``wind_model.c``): the wind's
  dependent parameter rule and messages (``galloping.wind_rules``) and the packing of the
  kernel's raw wind parameters (``galloping.kernel.wind.WIND_RAW_NAMES``).

Conditions come through :func:`galloping.rules.to_c` (the same operations, in the same
order, in doubles); messages through :func:`galloping.rules.template_fields` (``%s`` of a
repr, ``%.6g``, ``%d``). Values are read from the FMU's value array by value reference
(``values[VR_<name>]``), so every name a rule reads must be an FMU variable.
"""
from __future__ import annotations

from galloping import rules as rule_language


def c_string(text: str) -> str:
    """A C string literal of ``text``."""
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", " ") + '"'


def _value(name: str) -> str:
    return f"values[VR_{name}]"


def _printf(text: str) -> str:
    return text.replace("%", "%%")


def _repr_slots(fields) -> dict[int, int]:
    """Field position -> buffer number of the fields shown as a repr."""
    slots = {}
    for i, f in enumerate(fields):
        if f.c_type == "repr":
            slots[i] = len(slots)
    return slots


def _arguments(fields, c_of) -> str:
    """snprintf's arguments for a template's fields (repr fields shown into buffers)."""
    slots = _repr_slots(fields)
    out = [f"shown{slots[i]}" if i in slots else
           f"(int)({c_of(f.name)})" if f.c_type == "int" else c_of(f.name)
           for i, f in enumerate(fields)]
    return "".join(", " + a for a in out)


def _show(fields, c_of, indent: str) -> list[str]:
    slots = _repr_slots(fields)
    return [f"{indent}native_format_double(shown{slots[i]}, sizeof shown{slots[i]}, {c_of(f.name)});"
            for i, f in enumerate(fields) if i in slots]


def _buffers(count: int, indent: str) -> list[str]:
    return [f"{indent}char shown{i}[64];" for i in range(count)]


def rule_block(rule, target: str = "error") -> list[str]:
    """C statements that check one rule on ``values[]``: on refusal they write the message
    into ``error`` and return 1; a warning's message goes into ``warning``."""
    constants = {name: repr(float(value)) for name, value in rule.constants}
    terms = {name: f"t_{name}" for name, _ in rule.terms}

    def c_of(name: str) -> str:
        return terms.get(name) or constants.get(name) or _value(name)

    head = _printf(f"{rule.prefix}{rule.name} = ") + "%s: "
    tail = _printf(f" ({rule.meaning})") if rule.meaning else ""
    fmt, fields = rule_language.template_fields(rule.rule)
    value = _value(rule.name)
    lines = [f"    {{   /* {rule.severity}: {rule.name} */"]
    shown_value = rule.severity == "error"   # the value is shown after the rule's fields
    lines += _buffers(max(1, sum(f.c_type == "repr" for f in fields) + shown_value), "        ")
    if rule.finite:
        lines += [f"        if (!isfinite({value})) {{",
                  f"            native_format_double(shown0, sizeof shown0, {value});",
                  f"            snprintf(error, NATIVE_MESSAGE_SIZE, {c_string(head + 'must be finite' + tail)}, shown0);",
                  "            return 1;", "        }"]
    for name, expression in rule.terms:
        lines.append(f"        const double t_{name} = {rule_language.to_c(expression, _Names(c_of))};")
    lines.append(f"        if (!{rule_language.to_c(rule.holds, _Names(c_of))}) {{")
    if rule.severity == "error":
        # the value first (shown into the last buffer), then the rule's own fields
        n = sum(f.c_type == "repr" for f in fields)
        lines += _show(fields, c_of, "            ")
        lines += [f"            native_format_double(shown{n}, sizeof shown{n}, {value});",
                  f"            snprintf(error, NATIVE_MESSAGE_SIZE, {c_string(head + fmt + tail)}, "
                  f"shown{n}{_arguments(fields, c_of)});", "            return 1;"]
    else:
        lines += _show(fields, c_of, "            ")
        lines.append(f"            snprintf(warning, NATIVE_MESSAGE_SIZE, {c_string(fmt)}{_arguments(fields, c_of)});")
    lines += ["        }", "    }"]
    return lines


class _Names(dict):
    """A name -> C mapping for rules.to_c that asks ``c_of`` for every name."""

    def __init__(self, c_of):
        super().__init__()
        self.c_of = c_of

    def __missing__(self, name):
        return self.c_of(name)


def rules_function(name: str, rules, doc: str) -> list[str]:
    """``static int name(const double *values, char *error, char *warning)``: the rules in
    order; 0 when every one holds (warnings may be written), 1 with the message."""
    lines = [f"/* {doc} */",
             f"static int {name}(const double *values, char *error, char *warning) {{",
             "    (void)warning;"]
    for rule in rules:
        lines += rule_block(rule)
    return lines + ["    return 0;", "}", ""]


def message_function(key: str, template: str, prefix: str = "msg_") -> list[str]:
    """``static void msg_<key>(char *out, <fields>)``: the template filled in, as the
    Python ``template.format(**fields)`` writes it."""
    fmt, fields = rule_language.template_fields(template)
    unique = list(dict.fromkeys(f.name for f in fields))
    kinds = {f.name: f.c_type for f in fields}
    c_type = {"repr": "double", "double": "double", "int": "int", "text": "const char *"}
    params = "".join(f", {c_type[kinds[n]]}{'' if kinds[n] == 'text' else ' '}{n}" for n in unique)
    lines = [f"static void {prefix}{key}(char *out{params}) {{"]
    lines += _buffers(sum(f.c_type == "repr" for f in fields), "    ")
    lines += _show(fields, lambda n: n, "    ")
    if not fields:
        lines.append(f"    snprintf(out, NATIVE_MESSAGE_SIZE, \"%s\", {c_string(template)});")
    else:
        lines.append(f"    snprintf(out, NATIVE_MESSAGE_SIZE, {c_string(fmt)}"
                     f"{_arguments(fields, lambda n: n)});")
    return lines + ["}", ""]


def _header(guard: str, title: str, body: list[str]) -> str:
    return "\n".join([f"/* {title}: generated by galloping_native.codegen; do not edit. */",
                      f"#ifndef {guard}", f"#define {guard}", "#include <math.h>",
                      "#include <stdio.h>", '#include "native_model.h"', "", *body,
                      "#endif", ""])


def fmi_contract_header() -> str:
    """``fmi_contract.h``: galloping_fmi.contract's step rules and messages in C."""
    from galloping_fmi import contract

    constants = {k: repr(float(v)) for k, v in contract.CONSTANTS.items()}
    names = _Names(lambda n: constants.get(n, n))
    body = [f"#define MAX_STEP_SIZE {constants['MAX_STEP_SIZE']}",
            f"#define TIME_TOLERANCE {constants['TIME_TOLERANCE']}", "",
            "/* galloping_fmi.contract.STEP_SIZE_OK */",
            f"static int contract_step_size_ok(double h) {{ return {rule_language.to_c(contract.STEP_SIZE_OK, names)}; }}",
            "/* galloping_fmi.contract.STEP_STARTS_NOW */",
            "static int contract_step_starts_now(double t_call, double t_fmu, double h) {",
            f"    return {rule_language.to_c(contract.STEP_STARTS_NOW, names)};", "}", ""]
    for key, template in contract.MESSAGES.items():
        body += message_function(key, template.replace("{MAX_STEP_SIZE:g}", "{max_step:g}"),
                                 prefix="contract_msg_")
    return _header("FMI_CONTRACT_H", "fmi_contract.h", body)


def raw_parameters_function(name: str, names, source: list[str],
                            count_macro: str | None = None) -> list[str]:
    """C lines of ``static void <name>(const double *values, double *R)``: the kernel's raw
    parameter vector ``R[i] = values[VR_<names[i]>]`` in the order of ``names``; ``source``:
    the comment lines that name where the order comes from; ``count_macro``: also
    ``#define <count_macro> len(names)``."""
    names = list(names)
    lines = list(source)
    if count_macro:
        lines.append(f"#define {count_macro} {len(names)}")
    lines.append(f"static void {name}(const double *values, double *R) {{")
    lines += [f"    R[{i}] = {_value(n)};" for i, n in enumerate(names)]
    return lines + ["}", ""]


def line_contract_header(n_modes: int) -> str:
    """``line_contract.h``: the line's rules (dependent parameters, initial values, inputs),
    its step messages and status texts, for ``n_modes`` modes per direction."""
    from galloping import line_rules, model

    status = [model.STATUS_TEXT.get(i, "") for i in range(max(model.STATUS_TEXT) + 1)]
    body = [f"#define LINE_NAMED_COORDINATES {line_rules.NAMED_COORDINATES}",
            "static const char *LINE_STATUS_TEXT[] = {" + ", ".join(c_string(t) for t in status) + "};", ""]
    body += rules_function("line_check_parameters",
                           line_rules.PARAMETER_RULES + line_rules.initial_value_rules(n_modes),
                           "galloping.line_rules.PARAMETER_RULES, then initial_value_rules(N)")
    body += rules_function("line_check_inputs", line_rules.INPUT_RULES,
                           "galloping.line_rules.INPUT_RULES (the message of the first bad input)")
    for key, template in line_rules.MESSAGES.items():
        body += message_function(key, template)
    body += raw_parameters_function(
        "line_raw_parameters", model.raw_parameter_names(n_modes),
        ["/* the kernel's raw parameter vector from the values (galloping.model.RAW_SCALARS,",
         " * raw_parameter_names) */"], "LINE_N_RAW_PARAMETERS")
    return _header("LINE_CONTRACT_H", "line_contract.h", body)


def tower_contract_header(n_modes=None) -> str:
    """``tower_contract.h``: the tower's rules (the damping ratios' open bound, the inputs'
    ranges: ``galloping.tower_rules``), its step message and the packing of the kernel's
    raw parameter vector (``galloping.tower.RAW_NAMES``); ``n_modes``: unused (the tower
    has no mode variants)."""
    from galloping import tower, tower_rules

    body = rules_function("tower_check_parameters", tower_rules.PARAMETER_RULES,
                          "galloping.tower_rules.PARAMETER_RULES (after the table's ranges)")
    body += rules_function("tower_check_inputs", tower_rules.INPUT_RULES,
                           "galloping.tower_rules.INPUT_RULES (the message of the first bad input)")
    for key, template in tower_rules.MESSAGES.items():
        body += message_function(key, template)
    body += raw_parameters_function(
        "tower_raw_parameters", tower.RAW_NAMES,
        ["/* the kernel's raw parameter vector from the values (galloping.tower.RAW_NAMES) */"],
        "TOWER_N_RAW_PARAMETERS")
    return _header("TOWER_CONTRACT_H", "tower_contract.h", body)


class TableLayoutError(ValueError):
    """The variable table is not laid out as a model file reads it."""


def line_table_constants(variables, n_modes: int) -> list[str]:
    """The line's lines of ``model_table.h``: NATIVE_N_MODES, NATIVE_N_DAMPING, after
    checking that the groups ``line_model.c`` reads by offset from their first member
    (xi_*, r_*, q_*_start) are contiguous in ``variables`` (TableLayoutError if not)."""
    index = {v.name: i for i, v in enumerate(variables)}
    n_damping = max(2, n_modes)
    groups = [[f"xi_{d}{k}" for d in ("v", "w", "theta") for k in range(1, n_damping + 1)],
              [f"r_{c}{i}" for c in "yzM" for i in range(4)],
              [f"q_{d}{k}_start" for d in ("v", "w", "theta") for k in range(1, n_modes + 1)]]
    for group in groups:
        if [index[g] for g in group] != list(range(index[group[0]], index[group[0]] + len(group))):
            raise TableLayoutError(f"the variable table's {group[0]}.. are not contiguous")
    return [f"#define NATIVE_N_MODES {n_modes}", f"#define NATIVE_N_DAMPING {n_damping}"]


def wind_contract_header(n_modes=None) -> str:
    """``wind_contract.h``: the wind's rule that depends on two parameters (f_max > f_min),
    its messages (the band refusal, a non-finite speed) and the raw parameter vector of
    the kernel's ``wind_setup_in``, from the FMU's values. ``n_modes``: unused (the wind
    has no mode variants)."""
    from galloping import wind_rules
    from galloping.jit import load_constants

    body = rules_function("wind_check_parameters", wind_rules.PARAMETER_RULES,
                          "galloping.wind_rules.PARAMETER_RULES")
    for key, template in wind_rules.MESSAGES.items():
        body += message_function(key, template)
    body += raw_parameters_function(
        "wind_raw_parameters", load_constants().WIND_RAW_NAMES,
        ["/* the kernel's raw wind parameters from the values (galloping.kernel.wind.",
         " * WIND_RAW_NAMES, the WindParameters fields in order) */"])
    return _header("WIND_CONTRACT_H", "wind_contract.h", body)
