"""Unit strings at the edge: parse "160 N/mm" once, hand the core an SI float.

One shared pint :data:`ureg` serves the whole package. Car files give every dimensional value
as a string with its unit (``"160 N/mm"``, ``"3 mm"``, ``"-0.012 /mm"``); :func:`quantity`
checks its dimension and returns the magnitude in SI (m, kg, s, N). Bare numbers are only
accepted where the value is dimensionless (:func:`number`). Percent strings are not handled.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import pint

from aeroride.errors import AeroRideError

__all__ = ["DIMENSIONS", "CarFileError", "Dimension", "number", "parse_unit", "quantity", "ureg"]

ureg = pint.UnitRegistry()
"""The package's one unit registry."""


class CarFileError(AeroRideError):
    """A car file (or a file it refers to) is unreadable or invalid.

    ``str(err)`` reads ``"<file>: <key>: <message>"``, e.g.
    ``car.toml: front.spring_rate: expected a stiffness [force/length] such as "160 N/mm",
    got the bare number 160``.
    """

    def __init__(self, file: str | Path, key: str | None, message: str) -> None:
        self.file = str(file)
        self.key = key or ""
        self.message = message
        super().__init__(str(self))

    def __str__(self) -> str:
        if self.key:
            return f"{self.file}: {self.key}: {self.message}"
        return f"{self.file}: {self.message}"

    def __reduce__(self):
        return (type(self), (self.file, self.key, self.message))


@dataclass(frozen=True)
class Dimension:
    """A physical dimension a car-file value may have."""

    noun: str  # with its article, for messages: "a stiffness"
    label: str  # readable dimension: "force/length"
    example: str  # an example value string: "160 N/mm"
    si: str  # the SI unit the magnitude is returned in: "N/m"

    @property
    def dimensionality(self):
        return ureg.parse_units(self.si).dimensionality


DIMENSIONS: dict[str, Dimension] = {
    "mass": Dimension("a mass", "mass", "505 kg", "kg"),
    "length": Dimension("a length", "length", "3 mm", "m"),
    "area": Dimension("an area", "length^2", "1.0 m^2", "m^2"),
    "inertia": Dimension("a moment of inertia", "mass*length^2", "700 kg*m^2", "kg*m^2"),
    "stiffness": Dimension("a stiffness", "force/length", "160 N/mm", "N/m"),
    "damping": Dimension("a damping coefficient", "force*time/length", "4000 N*s/m", "N*s/m"),
    "force": Dimension("a force", "force", "400 N", "N"),
    "speed": Dimension("a speed", "length/time", "230 km/h", "m/s"),
    "acceleration": Dimension("an acceleration", "length/time^2", "9.80665 m/s^2", "m/s^2"),
    "density": Dimension("a density", "mass/length^3", "1.225 kg/m^3", "kg/m^3"),
    "per_length": Dimension("a coefficient per length", "1/length", "-0.012 /mm", "1/m"),
    "per_area": Dimension("a coefficient per area", "1/length^2", "-2e-4 /mm^2", "1/m^2"),
}
"""Dimensions by name, as :func:`quantity` accepts them."""

_NUMBER = re.compile(r"\s*([+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?)\s*(.*?)\s*$", re.S)


def _describe(value) -> str:
    """How a wrong value reads in a message."""
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, int | float):
        return f"the bare number {value}"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a table"
    return f"a {type(value).__name__}"


def _dimension_name(dimensionality) -> str:
    """Name a dimensionality for a message: "a force [force]", or pint's form."""
    if not dimensionality:
        return "dimensionless"
    for dim in DIMENSIONS.values():
        if dim.dimensionality == dimensionality:
            return f"{dim.noun} [{dim.label}]"
    return str(dimensionality)


def parse_unit(text: str, file: str | Path, key: str):
    """Parse a unit expression (``"mm"``, ``"N*s/m"``, ``"/mm^2"``) into a pint unit.

    Raises
    ------
    CarFileError
        If pint cannot read the expression.
    """
    expr = text.strip()
    if expr.startswith("/"):
        expr = "1" + expr
    try:
        return ureg.parse_units(expr)
    except Exception as err:  # pint raises many kinds (UndefinedUnitError, TokenError, ...)
        detail = str(err).strip()
        raise CarFileError(
            file,
            key,
            f'cannot read the unit "{text.strip()}"' + (f": {detail}" if detail else ""),
        ) from None


# SI scale factor of each (unit text, dimension) already read: pint parses a unit once, so that
# building many cars (setup studies) costs microseconds per value, not a pint parse.
_SI_FACTORS: dict[tuple[str, str], float] = {}


def quantity(value, dimension: str, file: str | Path, key: str, *, bare_zero: bool = False):
    """Parse a value with a unit and return its SI magnitude as a float.

    Parameters
    ----------
    value : str
        The value as written in the file: a number followed by a unit, ``"160 N/mm"``.
    dimension : str
        A key of :data:`DIMENSIONS` (``"stiffness"``, ``"length"``, ...).
    file, key : str
        Where the value comes from, for the error message.
    bare_zero : bool
        Accept the bare number 0 (zero in any unit), as polynomial terms do.

    Returns
    -------
    float
        The magnitude in the SI unit of the dimension (``DIMENSIONS[dimension].si``).

    Raises
    ------
    CarFileError
        If the value is a bare number (or a string without a unit), does not parse, has
        another dimension, or is not finite.
    """
    dim = DIMENSIONS[dimension]
    expected = f'expected {dim.noun} [{dim.label}] such as "{dim.example}"'
    if isinstance(value, int | float) and not isinstance(value, bool):
        if bare_zero and value == 0:
            return 0.0
        raise CarFileError(file, key, f"{expected}, got {_describe(value)}")
    if not isinstance(value, str):
        raise CarFileError(file, key, f"{expected}, got {_describe(value)}")
    match = _NUMBER.match(value)
    if match is None:
        raise CarFileError(
            file, key, f'{expected}, got "{value}", which does not start with a number'
        )
    magnitude_text, unit_text = match.groups()
    if not unit_text:
        raise CarFileError(file, key, f'{expected}, got "{value}", a number without a unit')
    factor = _SI_FACTORS.get((unit_text, dimension))
    if factor is not None:
        si = float(magnitude_text) * factor
    else:
        unit = parse_unit(unit_text, file, key)
        if unit.dimensionality != dim.dimensionality:
            raise CarFileError(
                file, key, f'{expected}, got "{value}", {_dimension_name(unit.dimensionality)}'
            )
        try:
            si = float(ureg.Quantity(float(magnitude_text), unit).to(dim.si).magnitude)
            one = ureg.Quantity(1.0, unit).to(dim.si).magnitude
            zero = ureg.Quantity(0.0, unit).to(dim.si).magnitude
        except pint.errors.PintError as err:  # offset units and the like
            raise CarFileError(file, key, f'cannot convert "{value}" to {dim.si}: {err}') from None
        if zero == 0.0:  # a pure scale factor (no offset unit): remember it
            _SI_FACTORS[(unit_text, dimension)] = float(one)
    if not math.isfinite(si):
        raise CarFileError(file, key, f'"{value}" is not a finite number')
    return si


def number(value, file: str | Path, key: str, example: str = "0.75") -> float:
    """Return a dimensionless value written as a bare number (int or float).

    Raises
    ------
    CarFileError
        If the value is not a finite number (a string, a boolean, a table, ...).
    """
    if isinstance(value, bool) or not isinstance(value, int | float):
        hint = (
            " (dimensionless: write it without a unit or quotes)" if isinstance(value, str) else ""
        )
        raise CarFileError(
            file, key, f"expected a bare number such as {example}, got {_describe(value)}{hint}"
        )
    if not math.isfinite(value):
        raise CarFileError(file, key, f"expected a finite number, got {value}")
    return float(value)
