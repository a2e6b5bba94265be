"""The variable tables of the project's FMUs: what one variable is, and the units.

Each FMU module (``line``, ``tower``, ``wind``) lists its variables as :class:`Variable`
rows; that one table drives the registration (``core``), the XML units and ranges, the
HTML documentation and the README's nomenclature (``galloping_build``).
Names are a contract (scenarios, SSP files and other people's masters rely on them):
add, never rename. Defaults and ranges are read from the physics package, never
restated. Value references are the positions in the table.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

#: Units used by the FMU: name -> SI base-unit exponents (FMI 2.0 <BaseUnit>).
UNITS = {
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad": {"rad": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "kg/m": {"kg": 1, "m": -1},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "m2": {"m": 2},
    "N.m2/rad": {"kg": 1, "m": 3, "s": -2, "rad": -1},
    "kg.m": {"kg": 1, "m": 1},
    "kg/m3": {"kg": 1, "m": -3},
    "s": {"s": 1},
    "Hz": {"s": -1},
    "kg": {"kg": 1},
    "N/m": {"kg": 1, "s": -2},
    "1": {},
    "1/rad": {"rad": -1},
    "1/rad2": {"rad": -2},
    "1/rad3": {"rad": -3},
}
#: Display units offered to importers (unit -> (display name, factor)).
DISPLAY_UNITS = {"rad": ("deg", 180.0 / math.pi)}


@dataclass(frozen=True)
class Variable:
    """One FMU variable.

    ``kind`` is 'Real', 'Integer', 'Boolean' or 'String'; ``causality`` 'input', 'output'
    or 'parameter'; ``unit`` a key of UNITS (Real only); ``start`` the default (inputs
    and parameters); ``minimum``/``maximum`` optional bounds written to the XML.
    ``variability``: None (parameters fixed, the others continuous) or "discrete" for an
    output meant to be held over the next communication step (a master that extrapolates
    continuous outputs holds it instead).
    ``allowed`` is the physics package's range of a parameter (``galloping.parameters.Range``:
    bounds, open or closed, integer, meaning): when given, the FMI core checks the value
    against it on leaving initialisation, in table order, before the model is made (the
    native core checks the same ranges, generated from this table), and ``minimum`` /
    ``maximum`` default to its bounds.
    ``depends_on`` (outputs only): the names of the inputs that the output depends on
    directly at a communication point (direct feedthrough: the output changes when the
    input is set, before any step), in any order; ``()`` declares that it depends on no
    input; ``None`` declares nothing (an importer then assumes every input). The build
    writes it as the output's FMI 2.0 ``ModelStructure`` ``dependencies``
    (:func:`dependency_indices`); tests/test_output_dependencies.py checks every
    declaration against the physics.
    """

    name: str
    causality: str
    unit: str | None
    description: str
    start: float | int | str | None = None
    kind: str = "Real"
    minimum: float | None = None
    maximum: float | None = None
    allowed: object = None
    variability: str | None = None
    depends_on: tuple[str, ...] | None = None

    def __post_init__(self):
        if self.depends_on is not None:
            if self.causality != "output":
                raise ValueError(f"variable {self.name!r}: depends_on is for outputs only "
                                 f"(causality is {self.causality!r})")
            if isinstance(self.depends_on, str) or not all(
                    isinstance(n, str) for n in self.depends_on):
                raise TypeError(f"variable {self.name!r}: depends_on = {self.depends_on!r}: "
                                "must be a tuple of input names")
            object.__setattr__(self, "depends_on", tuple(self.depends_on))
        if self.allowed is not None:
            if self.minimum is None:
                object.__setattr__(self, "minimum", self.allowed.minimum)
            if self.maximum is None:
                object.__setattr__(self, "maximum", self.allowed.maximum)


@dataclass(frozen=True)
class ArrayVariable:
    """An FMI 3.0 array variable over scalar variables of the table (e.g. the line's
    ``q_v`` = [q_v1 .. q_vN]): written beside them in the FMI 3.0 FMUs (their own value
    reference after the table's; the scalars keep theirs), absent from FMI 2.0, which has
    no arrays. Causality, unit and kind are the elements' (they must agree:
    :func:`array_elements`); ``description`` says what it holds."""

    name: str
    description: str
    elements: tuple[str, ...]


def array_elements(variables: list[Variable], array: ArrayVariable) -> list[Variable]:
    """The table's variables that are ``array``'s elements, in order; ValueError naming the
    array when one is missing or they differ in causality, unit, kind or variability."""
    by_name = {v.name: v for v in variables}
    missing = [n for n in array.elements if n not in by_name]
    if missing or not array.elements:
        raise ValueError(f"array {array.name!r}: elements {missing or '()'} are not variables "
                         "of the table")
    elements = [by_name[n] for n in array.elements]
    first = elements[0]
    for v in elements[1:]:
        for attribute in ("causality", "unit", "kind", "variability"):
            if getattr(v, attribute) != getattr(first, attribute):
                raise ValueError(f"array {array.name!r}: element {v.name!r} has {attribute} "
                                 f"{getattr(v, attribute)!r}, {first.name!r} has "
                                 f"{getattr(first, attribute)!r}")
    if array.name in by_name:
        raise ValueError(f"array {array.name!r}: a scalar variable has that name")
    return elements


def check_order(variables: list[Variable], inputs, outputs) -> None:
    """The table's inputs and outputs must be the kernel's vectors, in the kernel's order
    (the adapters hand them to the model as array views): raise if they are not."""
    for causality, expected in (("input", list(inputs)), ("output", list(outputs))):
        names = [v.name for v in variables if v.causality == causality]
        if names != expected:
            raise RuntimeError(f"the {causality}s of the variable table are not the model's "
                               f"order: {names} != {expected}")
    for v in variables:   # every declared dependency names an input of the table
        if v.causality == "output":
            dependency_indices(variables, v)


#: FMI 2.0 ``dependenciesKind`` written for every declared dependency: "dependent" (no
#: particular structure), which is true of every dependency (the stronger kinds
#: "constant", "fixed", ... promise a linear factor).
DEPENDENCY_KIND = "dependent"


def dependency_indices(variables: list[Variable], output: Variable) -> list[int] | None:
    """The 1-based positions in ``variables`` (the FMI 2.0 ``ModelVariables`` index, which
    is the value reference + 1) of the inputs that ``output`` depends on, ascending; None
    when it declares nothing (``depends_on`` None). Raises ValueError for a name that is
    not an input of the table."""
    if output.depends_on is None:
        return None
    index = {v.name: i for i, v in enumerate(variables, start=1) if v.causality == "input"}
    missing = [n for n in output.depends_on if n not in index]
    if missing:
        raise ValueError(f"output {output.name!r}: depends_on names {', '.join(map(repr, missing))}, "
                         f"which {'is' if len(missing) == 1 else 'are'} not an input of the table "
                         f"(inputs: {', '.join(index) or 'none'})")
    return sorted({index[n] for n in output.depends_on})
