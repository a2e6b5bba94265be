"""Variables of an FMU's model description, and the conversion of values to their FMI type.

:func:`variables` and :func:`start_values` read any FMI 2.0 model description (fmpy);
:func:`convert` checks one value given for a variable of a type (Real, Integer,
Enumeration, Boolean, String) and :func:`validate_start_values` checks a system's start
values. Values are in the units that the FMU declares (``VariableInfo.unit``).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping

import numpy as np

from .errors import CouplingError, close_matches

__all__ = ["VariableInfo", "variables", "start_values"]

#: FMI types whose values the master can set (start values).
SETTABLE_TYPES = ("Real", "Integer", "Enumeration", "Boolean", "String")
#: FMI types that can be connected (an Enumeration is coupled as Integer).
COUPLED_TYPES = ("Real", "Integer", "Boolean")
#: FMI types that can be recorded, and the numpy type of their column.
RECORD_DTYPES = {"Real": np.float64, "Integer": np.int64, "Enumeration": np.int64, "Boolean": np.bool_}


def coupled_type(type_: str) -> str:
    """The FMI type by which a variable is exchanged: Enumeration as Integer, others as they are."""
    return "Integer" if type_ == "Enumeration" else type_


@dataclass(frozen=True)
class VariableInfo:
    """One scalar variable of an FMU's model description.

    Attributes
    ----------
    name, type, causality, variability : str
        As in the model description (``type``: Real, Integer, Enumeration, Boolean, String).
    value_reference : int
    unit : str or None
        Declared unit (of the variable or its declared type).
    start : float, int, bool, str or None
        Start value converted to the type.
    nominal : float or None
    initial : str or None
    description : str or None
    """

    name: str
    type: str
    causality: str
    variability: str
    value_reference: int
    unit: str | None
    start: Any
    nominal: float | None
    initial: str | None
    description: str | None


def convert(type_: str, value, what: str):
    """Convert ``value`` to the Python type used for FMI type ``type_`` (float, int, bool, str).

    Raises :class:`CouplingError` starting with ``what`` (e.g. ``"start value a.m"``) when
    the value does not fit the type (an Integer accepts integral floats, a Boolean 0 and 1).
    """
    if type_ == "Real":
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise CouplingError(f"{what}: expected a Real (number), got {value!r}")
        return float(value)
    if type_ in ("Integer", "Enumeration"):
        if isinstance(value, (bool, np.bool_)):
            raise CouplingError(f"{what}: expected an Integer, got {value!r}")
        if isinstance(value, (int, np.integer)):
            return int(value)
        if isinstance(value, (float, np.floating)) and float(value).is_integer():
            return int(value)
        raise CouplingError(f"{what}: expected an Integer, got {value!r}")
    if type_ == "Boolean":
        if isinstance(value, (bool, np.bool_)) or value in (0, 1):
            return bool(value)
        raise CouplingError(f"{what}: expected a Boolean, got {value!r}")
    if type_ == "String":
        if not isinstance(value, str):
            raise CouplingError(f"{what}: expected a String, got {value!r}")
        return value
    raise CouplingError(f"{what}: variables of type {type_} are not supported")


def parse_start(type_: str, text):
    """The ``start`` attribute of a model description converted to ``type_`` (None if absent;
    a text that does not parse is returned as it is)."""
    if text is None:
        return None
    try:
        if type_ == "Real":
            return float(text)
        if type_ in ("Integer", "Enumeration"):
            return int(text)
        if type_ == "Boolean":
            return str(text).strip().lower() in ("true", "1")
        return str(text)
    except (TypeError, ValueError):
        return text


def variable_info(v) -> VariableInfo:
    """The :class:`VariableInfo` of an fmpy ``ScalarVariable`` (unit and nominal fall back
    to those of its declared type; causality to ``local``, variability to ``continuous``
    for Real and ``discrete`` otherwise, the FMI 2.0 defaults)."""
    unit = v.unit
    if unit is None and v.declaredType is not None:
        unit = getattr(v.declaredType, "unit", None)
    nominal = v.nominal
    if nominal is None and v.declaredType is not None:
        nominal = getattr(v.declaredType, "nominal", None)
    return VariableInfo(
        name=v.name, type=v.type, causality=v.causality or "local",
        variability=v.variability or ("continuous" if v.type == "Real" else "discrete"),
        value_reference=int(v.valueReference), unit=unit or None,
        start=parse_start(v.type, v.start), nominal=float(nominal) if nominal is not None else None,
        initial=v.initial, description=v.description)


def variables(fmu: str | os.PathLike, causality: str | Iterable[str] | None = None,
              validate: bool = True) -> dict[str, VariableInfo]:
    """List the scalar variables of an FMU.

    Parameters
    ----------
    fmu : str or os.PathLike
        ``.fmu`` file or folder of an extracted FMU.
    causality : str or iterable of str, optional
        Keep only these causalities (``"parameter"``, ``"input"``, ``"output"``, ...).
    validate : bool, optional
        Validate the model description against the FMI schema (fmpy).

    Returns
    -------
    dict of str to VariableInfo
        In model-description order.
    """
    from fmpy import read_model_description

    md = read_model_description(str(fmu), validate=validate)
    keep = None if causality is None else ({causality} if isinstance(causality, str) else set(causality))
    return {v.name: variable_info(v) for v in md.modelVariables if keep is None or v.causality in keep}


def start_values(fmu: str | os.PathLike, causality: str | Iterable[str] = ("parameter", "input"),
                 validate: bool = True) -> dict[str, Any]:
    """Start values declared by an FMU, converted to Python types.

    Parameters
    ----------
    fmu : str or os.PathLike
        ``.fmu`` file or folder of an extracted FMU.
    causality : str or iterable of str, optional
        Causalities to include (default: parameters and inputs).
    validate : bool, optional
        Validate the model description (fmpy).

    Returns
    -------
    dict of str to float, int, bool or str
        ``{variable name: start value}`` for the variables that declare one.
    """
    return {name: info.start for name, info in variables(fmu, causality, validate).items()
            if info.start is not None}



def validate_start_values(values: Mapping[str, Mapping[str, Any]], instances: Iterable[str],
                          lookup: Callable[[str, str, str], VariableInfo]) -> dict[str, dict[str, Any]]:
    """Check a system's start values ``{instance: {variable: value}}`` and convert each to its type.

    ``instances`` are the system's instance names; ``lookup(instance, variable, what)``
    returns the variable's :class:`VariableInfo` or raises a :class:`CouplingError` naming
    ``what``. Constants and the independent variable cannot be set; String values are
    allowed here (set before initialization), not on connections.
    """
    names = list(instances)
    checked: dict[str, dict[str, Any]] = {}
    for instance, assignments in values.items():
        if instance not in names:
            raise CouplingError(f"start values: unknown instance {instance!r}"
                                f"{close_matches(instance, names)}")
        checked[instance] = {}
        for variable, value in dict(assignments).items():
            what = f"start value {instance}.{variable}"
            info = lookup(instance, variable, what)
            if info.variability == "constant" or info.causality == "independent":
                raise CouplingError(f"{what}: a {info.variability} {info.causality} cannot be set")
            if info.type not in SETTABLE_TYPES:
                raise CouplingError(f"{what}: variables of type {info.type} are not supported")
            checked[instance][variable] = convert(info.type, value, what)
    return checked
