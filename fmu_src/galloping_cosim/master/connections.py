"""Connections ``"src.output -> dst.input"`` between the instances of a system.

:func:`parse_connection` splits the text; :func:`validate_connections` checks each one
against the FMUs' variables (causality, type, unit, one source per input) and returns
:class:`Connection` records. A :class:`Connection` is immutable: what a run derives from
it (exchange slots, residual scales) lives in the run's own tables
(:mod:`galloping_cosim.master.wiring`), so that running a system never changes it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable

from .errors import CouplingError
from .variables import COUPLED_TYPES, VariableInfo, coupled_type

__all__ = ["Connection", "parse_connection"]

ARROW = "->"


@dataclass(frozen=True)
class Connection:
    """A validated connection ``src_instance.src_variable -> dst_instance.dst_variable``.

    Attributes
    ----------
    text : str
        Canonical text ``"a.x -> b.u"``.
    src_instance, src_variable, dst_instance, dst_variable : str
    type : str
        Real, Integer or Boolean (an Enumeration is coupled as Integer).
    continuous : bool
        Real with a continuous source: may be extrapolated and enters the residual.
    """

    text: str
    src_instance: str
    src_variable: str
    dst_instance: str
    dst_variable: str
    type: str = "Real"
    continuous: bool = False

    @property
    def destination(self) -> str:
        """``"dst_instance.dst_variable"``: the input this connection feeds."""
        return f"{self.dst_instance}.{self.dst_variable}"


def parse_connection(spec) -> tuple[str, str, str, str]:
    """Split a connection ``"src.var -> dst.var"`` (or a pair of names) into its four names.

    The instance name is the part before the first dot; the variable name (which may
    itself contain dots, e.g. ``der(x)`` or ``body.pos``) is the rest.

    Parameters
    ----------
    spec : str or (str, str)
        ``"a.x -> b.u"`` or ``("a.x", "b.u")``.

    Returns
    -------
    tuple of str
        ``(src_instance, src_variable, dst_instance, dst_variable)``.

    Raises
    ------
    CouplingError
        If it is not of that form.
    """
    if isinstance(spec, str):
        parts = spec.split(ARROW)
        if len(parts) != 2:
            raise CouplingError(f"connection {spec!r}: expected 'instance.variable -> instance.variable'")
    elif isinstance(spec, (tuple, list)) and len(spec) == 2 and all(isinstance(p, str) for p in spec):
        parts = list(spec)
    else:
        raise CouplingError(f"connection {spec!r}: expected 'a.x -> b.u' or a pair ('a.x', 'b.u')")
    names = []
    for side, part in zip(("source", "destination"), parts):
        part = part.strip()
        instance, dot, variable = part.partition(".")
        if not dot or not instance.strip() or not variable.strip():
            raise CouplingError(f"connection {spec!r}: the {side} {part!r} is not 'instance.variable'")
        names += [instance.strip(), variable.strip()]
    return tuple(names)


def validate_connections(specs: Iterable, lookup: Callable[[str, str, str], VariableInfo]) -> list[Connection]:
    """Parse and check connections; return them as :class:`Connection` records, in the given order.

    ``lookup(instance, variable, what)`` returns a variable's :class:`VariableInfo` or
    raises a :class:`CouplingError` naming ``what``. The source must be an output, the
    destination an input of the same coupled type (Real, Integer/Enumeration, Boolean),
    with the same unit when both declare one; an input may be fed by one connection only.

    Raises
    ------
    CouplingError
        Naming the connection and what is wrong with it.
    """
    result: list[Connection] = []
    fed: dict[tuple[str, str], str] = {}
    for spec in specs:
        si, sv, di, dv = parse_connection(spec)
        text = f"{si}.{sv} -> {di}.{dv}"
        what = f"connection {text!r}"
        src = lookup(si, sv, what)
        dst = lookup(di, dv, what)
        if src.causality != "output":
            raise CouplingError(f"{what}: the source {si}.{sv} has causality {src.causality!r}; "
                                "a connection must start at an output")
        if dst.causality != "input":
            raise CouplingError(f"{what}: the destination {di}.{dv} has causality {dst.causality!r}; "
                                "a connection must end at an input")
        stype = coupled_type(src.type)
        dtype = coupled_type(dst.type)
        if stype not in COUPLED_TYPES or dtype not in COUPLED_TYPES:
            raise CouplingError(f"{what}: {src.type} -> {dst.type}: only Real, Integer (Enumeration) "
                                "and Boolean variables can be connected")
        if stype != dtype:
            raise CouplingError(f"{what}: type mismatch: {si}.{sv} is {src.type}, {di}.{dv} is {dst.type}")
        if src.unit is not None and dst.unit is not None and src.unit != dst.unit:
            raise CouplingError(f"{what}: unit mismatch: {si}.{sv} is in {src.unit!r}, "
                                f"{di}.{dv} in {dst.unit!r}")
        key = (di, dv)
        if key in fed:
            raise CouplingError(f"{what}: the input {di}.{dv} is already fed by {fed[key]!r}; "
                                "an input can have one source only")
        fed[key] = text
        result.append(Connection(text, si, sv, di, dv, stype,
                                 continuous=(stype == "Real" and src.variability == "continuous")))
    return result
