"""One contract, two FMUs: every rule of the line takes the same decision, with the same
message, in the pythonfmu GallopingLine FMU and in its native twin.

The rules live once in Python (``galloping.line_rules``, ``galloping_fmi.contract``, the
variable table's ranges); the native FMU's C is generated from them
(``galloping_native.codegen``). These tests drive both FMUs across each rule's edge and
compare the decisions and the words.
"""
import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from galloping import GallopingModel, LineParameters, line_rules, rules
from galloping.parameters import LINE_RANGES
from galloping_build import variable_table
from galloping_cosim.slave import Slave
from galloping_fmi import contract


# -- the rule language ------------------------------------------------------------------
@pytest.mark.parametrize("expression", ["x ** 2", "x.real", "f(x)", "[x]", "x if y else z",
                                        "'text'", "True", "lambda: 1", "x // 2", "x % 2"])
def test_the_rule_language_refuses_what_c_cannot_say_alike(expression):
    with pytest.raises(rules.RuleSyntaxError):
        rules.parse(expression)


def test_expressions_evaluate_as_c_would():
    # integers are doubles (C reads 1/2 as 0.5 after to_c), overflow is inf, domain errors nan
    assert rules.evaluate("1 / 2", {}) == 0.5
    assert rules.evaluate("sinh(x)", {"x": 1e4}) == math.inf
    assert math.isnan(rules.evaluate("sqrt(x)", {"x": -1.0}))
    assert rules.evaluate("fmax(x, 1.0)", {"x": math.nan}) == 1.0
    assert rules.to_c("0 <= a < b and not c", {"a": "A", "b": "B", "c": "C"}) == \
        "(((0.0 <= A) && (A < B)) && (!C))"


@pytest.mark.parametrize("template,printf", [
    ("{x!r} and {y:.6g}", "%s and %.6g"), ("{n:d} of {s:s}, 100%", "%d of %s, 100%%")])
def test_templates_translate_to_printf(template, printf):
    assert rules.template_fields(template)[0] == printf


def test_a_bare_template_field_is_refused():
    with pytest.raises(rules.RuleSyntaxError, match="needs !r"):
        rules.template_fields("value {x}")


def test_the_kernels_compiled_input_check_is_the_input_rules():
    """The hot path (kernel.input_ok, compiled) and the messages (INPUT_RULES) agree."""
    model = GallopingModel(LineParameters())
    rng = np.random.default_rng(7)
    limits = [150.0] + [62.94] * 6 + [1e3] * 4 + [1e5] * 4
    disagreements = []
    for _ in range(3000):
        u = np.array([rng.uniform(-1.2, 1.2) * x for x in limits])
        u[rng.integers(0, len(u))] *= rng.choice([1.0, 2.0, math.nan])
        if model.inputs_ok(u) != (model.input_violation(u) is None):
            disagreements.append(u)
    assert not disagreements, disagreements[:3]


# -- both FMUs on every rule ------------------------------------------------------------
def _outcome(path, values, capsys, step=0.05, steps=2):
    """('ok', warnings) or ('refused', the message) of one FMU: initialise with ``values``
    (U = 5 m/s unless given) and take two steps."""
    try:
        with Slave(path, {"U": 5.0, **values}, logging_on=True) as s:
            s.run(steps, step, ["q_v1"])
        out = capsys.readouterr().out
        return "ok", sorted(line.split("H = ", 1)[1] for line in out.splitlines()
                            if "y0_x^2 <<" in line)
    except FMICallException:
        out = capsys.readouterr().out
        for key in ("invalid parameter ", "fmi2ExitInitializationMode: ", "rejected: ",
                    "s: input ", "fmi2DoStep at t = 0 s: "):
            if key in out:
                line = next(x for x in out.splitlines() if key in x)
                return "refused", line.split(key, 1)[1].removeprefix("input ")
        return "refused", out


def _same(line_fmu, native_line_fmu, values, capsys):
    a = _outcome(line_fmu, values, capsys)
    b = _outcome(native_line_fmu, values, capsys)
    assert a == b, (values, a, b)
    return a


def _edge_cases():
    """(label, values, expected) across the edge of every rule of the line's contract;
    expected is 'ok', 'refused' (with a message that names the variable) or None (either:
    the model itself decides, e.g. a nearly singular mass matrix that diverges)."""
    p = LineParameters()
    e_max = math.sqrt(p.I / p.m)
    H_min = p.m * p.g * p.l / (2 * math.asinh(math.sqrt(0.25)))
    H_warn = p.m * p.g * p.l / (2 * math.asinh(math.sqrt(0.05)))
    cases = [("e_r at 11.81 mm, below sqrt(I/m)", {"e_r": 0.01181}, "ok"),
             ("e_r within 1e-9 of sqrt(I/m)", {"e_r": e_max * (1 - 1e-9)}, None),
             ("e_r at sqrt(I/m)", {"e_r": e_max}, "refused"),
             ("x_probe at l", {"x_probe": p.l}, "ok"),
             ("x_probe beyond l", {"x_probe": p.l * (1 + 1e-12)}, "refused"),
             ("H just above the shallow bound", {"H": H_min * (1 + 1e-9)}, None),
             ("H below the shallow bound", {"H": H_min * (1 - 1e-9)}, "refused"),
             ("H in the warning band", {"H": 0.5 * (H_min + H_warn)}, None),
             ("H just above the warning band", {"H": H_warn * (1 + 1e-9)}, "ok")]
    for name in line_rules.coordinate_names(2):
        limit = 20 * math.pi if "theta" in name else 0.5 * p.l
        cases += [(f"{name}_start at its limit", {f"{name}_start": -limit}, None),
                  (f"{name}_start beyond", {f"{name}_start": limit * (1 + 1e-12)}, "refused"),
                  (f"{name}_start nan", {f"{name}_start": math.nan}, "refused")]
    for rule in line_rules.INPUT_RULES:
        limit = {"U": 150.0}.get(rule.name, 0.5 * p.l if len(rule.name) == 2 else
                                 1e3 if rule.name.endswith("_dot") else 1e5)
        low = 0.0 if rule.name == "U" else -limit
        cases += [(f"input {rule.name} beyond", {rule.name: limit * (1 + 1e-12)}, "refused"),
                  (f"input {rule.name} below", {rule.name: low - 1e-9 * limit}, "refused"),
                  (f"input {rule.name} inf", {rule.name: math.inf}, "refused")]
    return cases


@pytest.mark.parametrize("label,values,expected", _edge_cases(), ids=[c[0] for c in _edge_cases()])
def test_both_fmus_decide_every_dependent_rule_alike(line_fmu, native_line_fmu, capsys, label,
                                                     values, expected):
    kind, detail = _same(line_fmu, native_line_fmu, values, capsys)
    if expected is not None:
        assert kind == expected, (label, detail)
    if expected == "refused":
        name = next(iter(values))
        assert detail.startswith(f"{name} = "), detail   # the message names the variable
    if label == "H in the warning band":
        assert kind == "ok" or "rejected" not in detail, detail
        assert kind == "ok" and len(detail) == 1 and "its sag terms lose accuracy" in detail[0], detail


def _table_cases():
    """A value just outside each end of each parameter's table range, in table order."""
    for v in variable_table("GallopingLine", 2):
        r = v.allowed
        if v.causality != "parameter" or r is None:
            continue
        if r.minimum is not None:
            yield v.name, (r.minimum if r.exclusive_minimum else r.minimum - max(1e-6, abs(r.minimum) * 1e-6))
        if r.maximum is not None:
            yield v.name, r.maximum * (1 + 1e-6) + (1 if r.integer else 0)


@pytest.mark.slow
@pytest.mark.parametrize("name,value", list(_table_cases()))
def test_both_fmus_refuse_every_table_range_alike(line_fmu, native_line_fmu, capsys, name, value):
    if name == "n_quad":
        value = int(math.floor(value)) if value > 4 else 3
    kind, message = _same(line_fmu, native_line_fmu, {name: value}, capsys)
    assert kind == "refused" and message.startswith(f"{name} = "), message
    assert LINE_RANGES.get(name.rstrip("0123456789") if name.startswith("xi_") else name,
                           None) is None or LINE_RANGES[name.rstrip("0123456789") if name.startswith("xi_") else name].meaning in message


@pytest.mark.parametrize("t_fmu", [0.01, 1000.0])
@pytest.mark.parametrize("factor,accepted", [(0.5, True), (2.0, False)])
def test_both_fmus_apply_the_same_step_start_tolerance(line_fmu, native_line_fmu, t_fmu, factor, accepted):
    """A step may start off the FMU's time by TIME_TOLERANCE * max(1 s, |t|, h) at most:
    1e-9 s at t = 0.01 s, 1e-6 s at t = 1000 s, in both FMUs."""
    h = 0.01
    slack = contract.TIME_TOLERANCE * max(1.0, t_fmu, h)
    for path in (line_fmu, native_line_fmu):
        with Slave(path, {"U": 5.0}, start_time=t_fmu) as s:
            if accepted:
                s.fmu.doStep(t_fmu + factor * slack, h)
            else:
                with pytest.raises(FMICallException):
                    s.fmu.doStep(t_fmu + factor * slack, h)
