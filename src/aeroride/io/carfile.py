"""The car-file loader: a TOML file with unit strings in, a validated :class:`Car` out.

The format is described key by key in ``docs/car-file.md``. Values are given per corner, as
engineers measure them (spring rate per spring, tyre rate per tyre, unsprung mass per corner);
the loader sums them into the per-axle values of :mod:`aeroride.core.car` (MODEL.md section 1).
Every problem raises :class:`CarFileError` naming the file and the dotted key.
"""

from __future__ import annotations

import copy
import csv
import difflib
import math
import re
import tomllib
from collections.abc import Collection
from importlib import resources
from pathlib import Path

import numpy as np

from aeroride.core.aeromap import AeromapFit, fit_polynomial2
from aeroride.core.car import GRAVITY, Aero, Axle, BumpStop, Car, Polynomial2, SpringElement
from aeroride.io.tables import read_rows
from aeroride.io.units import DIMENSIONS, CarFileError, number, parse_unit, quantity, ureg

__all__ = ["CarFileError", "car_from_dict", "example_car_path", "load_car", "loads_car"]

_TOP_KEYS = ("name", "description", "chassis", "front", "rear", "aero")
_CHASSIS_KEYS = (
    "sprung_mass",
    "pitch_inertia",
    "wheelbase",
    "cg_to_front_axle",
    "ground_clearance",
    "gravity",
)
_AXLE_KEYS = (
    "unsprung_mass",
    "tyre_rate",
    "tyre_damping",
    "spring_rate",
    "motion_ratio",
    "damper_rate",
    "static_ride_height",
    "bump_stop_gap",
    "bump_stop",
    "heave",
)
_HEAVE_KEYS = ("spring_rate", "motion_ratio", "damper_rate", "bump_stop_gap", "bump_stop")
_BUMP_STOP_KEYS = ("travel", "force")
_AERO_KEYS = (
    "reference_area",
    "air_density",
    "ride_height_reference",
    "downforce",
    "balance",
    "pitch_moment",
    "pitch_moment_sign",
    "map",
    "induced_lever",
    "drag",
)
_RIDE_HEIGHT_REFERENCE_KEYS = ("front", "rear")
# Polynomial terms and their dimension (seed eqs. 8-9); c0 is a bare number.
_POLY_TERMS = {
    "c0": None,
    "f": "per_length",
    "r": "per_length",
    "ff": "per_area",
    "rr": "per_area",
    "fr": "per_area",
}
_PITCH_MOMENT_SIGNS = ("nose-up", "nose-down")

_REQUIRED = object()


def _shown(value) -> str:
    """A value as the user wrote it, for messages."""
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, bool):
        return str(value).lower()
    return str(value)


def _type_name(value) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, str):
        return f'the string "{value}"'
    if isinstance(value, int | float):
        return f"the number {value}"
    return f"a {type(value).__name__}"


class _Table:
    """One table of the document, with its dotted key, checked for unknown keys on opening."""

    def __init__(self, file: str, key: str, data, allowed: Collection[str]) -> None:
        self.file = file
        self.key = key
        if not isinstance(data, dict):
            what = f"a table [{key}]" if key else "a table of car-file keys"
            raise CarFileError(file, key, f"expected {what}, got {_type_name(data)}")
        self.data = data
        for name in data:
            if name not in allowed:
                close = difflib.get_close_matches(str(name), list(allowed), n=1)
                hint = (
                    f"did you mean '{close[0]}'?"
                    if close
                    else "expected one of: " + ", ".join(allowed)
                )
                raise CarFileError(file, self.path(name), f"unknown key; {hint}")

    def path(self, name: str) -> str:
        return f"{self.key}.{name}" if self.key else str(name)

    def __contains__(self, name: str) -> bool:
        return name in self.data

    def error(self, name: str | None, message: str) -> CarFileError:
        return CarFileError(self.file, self.key if name is None else self.path(name), message)

    def missing(self, name: str, what: str) -> CarFileError:
        return self.error(name, f"missing required key ({what})")

    def quantity(
        self,
        name: str,
        dimension: str,
        *,
        default=_REQUIRED,
        positive: bool = False,
        nonnegative: bool = False,
        bare_zero: bool = False,
    ) -> float:
        """An SI float from a value with a unit, with an optional sign check."""
        dim = DIMENSIONS[dimension]
        if name not in self.data:
            if default is _REQUIRED:
                raise self.missing(name, f'{dim.noun} [{dim.label}] such as "{dim.example}"')
            return default
        raw = self.data[name]
        value = quantity(raw, dimension, self.file, self.path(name), bare_zero=bare_zero)
        self._check_sign(name, raw, value, positive, nonnegative)
        return value

    def number(
        self,
        name: str,
        *,
        example: str = "0.75",
        default=_REQUIRED,
        positive: bool = False,
    ) -> float:
        """A dimensionless value written as a bare number."""
        if name not in self.data:
            if default is _REQUIRED:
                raise self.missing(name, f"a bare number such as {example}")
            return default
        raw = self.data[name]
        value = number(raw, self.file, self.path(name), example=example)
        self._check_sign(name, raw, value, positive, False)
        return value

    def string(self, name: str, *, default=_REQUIRED, example: str = '"F3 baseline"') -> str:
        if name not in self.data:
            if default is _REQUIRED:
                raise self.missing(name, f"a string such as {example}")
            return default
        raw = self.data[name]
        if not isinstance(raw, str):
            raise self.error(name, f"expected a string such as {example}, got {_type_name(raw)}")
        return raw

    def table(self, name: str, allowed: Collection[str], *, required: bool = True):
        if name not in self.data:
            if required:
                raise self.error(name, f"missing required table [{self.path(name)}]")
            return None
        return _Table(self.file, self.path(name), self.data[name], allowed)

    def _check_sign(self, name, raw, value, positive, nonnegative) -> None:
        if positive and not value > 0:
            raise self.error(name, f"must be positive, got {_shown(raw)}")
        if nonnegative and not value >= 0:
            raise self.error(name, f"must be zero or positive, got {_shown(raw)}")


# --------------------------------------------------------------------------------------------
# Public entry points


def example_car_path() -> Path:
    """Path of the built-in example car, ``aeroride/data/f3.toml`` (a Formula 3 class car)."""
    return Path(str(resources.files("aeroride.data").joinpath("f3.toml")))


def load_car(source: str | Path | None = None) -> Car:
    """Load and validate a car file.

    Parameters
    ----------
    source : str or Path, optional
        Path of a TOML car file (format: ``docs/car-file.md``). None loads the built-in
        example car (:func:`example_car_path`).

    Returns
    -------
    Car
        The car in SI units, per axle. ``car.meta`` holds ``"file"`` (the path as a string),
        ``"document"`` (the parsed TOML as a plain dict) and ``"aeromap_fit"`` (a dict of
        column name -> :class:`~aeroride.core.aeromap.AeromapFit`, empty without a map).

    Raises
    ------
    CarFileError
        If the file cannot be read or is invalid; the message names the file and the key.
    """
    path = example_car_path() if source is None else Path(source)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise CarFileError(path, None, "no such file") from None
    except IsADirectoryError:
        raise CarFileError(path, None, "is a directory, not a car file") from None
    except OSError as err:
        raise CarFileError(path, None, f"cannot read the file: {err.strerror or err}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise CarFileError(path, None, f"not UTF-8 text (TOML must be UTF-8): {err}") from None
    return loads_car(text, file=str(path))


def loads_car(text: str, file: str | Path = "<string>") -> Car:
    """Load and validate a car from TOML text.

    ``file`` names the source in error messages and is the directory an ``aero.map`` path is
    relative to (the current directory for ``"<string>"``).
    """
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise CarFileError(file, None, f"invalid TOML: {err}") from None
    return car_from_dict(doc, file)


def car_from_dict(doc: dict, file: str | Path = "<dict>") -> Car:
    """Build and validate a car from a parsed car-file document (a dict of TOML values)."""
    file = str(file)
    top = _Table(file, "", doc, _TOP_KEYS)
    name = top.string("name")
    if not name.strip():
        raise top.error("name", "must not be empty")
    description = top.string("description", default="")

    chassis = top.table("chassis", _CHASSIS_KEYS)
    sprung_mass = chassis.quantity("sprung_mass", "mass", positive=True)
    pitch_inertia = chassis.quantity("pitch_inertia", "inertia", positive=True)
    wheelbase = chassis.quantity("wheelbase", "length", positive=True)
    a = chassis.quantity("cg_to_front_axle", "length")
    if not 0 < a < wheelbase:
        raise chassis.error(
            "cg_to_front_axle",
            f"the CG must lie inside the wheelbase (0 < cg_to_front_axle < wheelbase = "
            f"{_shown(chassis.data['wheelbase'])}), got {_shown(chassis.data['cg_to_front_axle'])}",
        )
    ground_clearance = chassis.quantity("ground_clearance", "length", default=0.0, nonnegative=True)
    gravity = chassis.quantity("gravity", "acceleration", default=GRAVITY, positive=True)

    front = _axle(top.table("front", _AXLE_KEYS))
    rear = _axle(top.table("rear", _AXLE_KEYS))
    aero, fits = _aero(top.table("aero", _AERO_KEYS))

    try:
        car = Car(
            name=name,
            description=description,
            sprung_mass=sprung_mass,
            pitch_inertia=pitch_inertia,
            wheelbase=wheelbase,
            cg_to_front_axle=a,
            front=front,
            rear=rear,
            aero=aero,
            ground_clearance=ground_clearance,
            gravity=gravity,
            meta={"file": file, "document": copy.deepcopy(doc), "aeromap_fit": fits},
        )
    except ValueError as err:  # a check of the dataclasses the loader does not repeat
        raise CarFileError(file, None, str(err)) from None
    return car


# --------------------------------------------------------------------------------------------
# Axles


def _axle(t: _Table) -> Axle:
    """Sum a per-corner [front]/[rear] table into an Axle (two corners)."""
    unsprung = t.quantity("unsprung_mass", "mass", positive=True)
    tyre_rate = t.quantity("tyre_rate", "stiffness", positive=True)
    tyre_damping = t.quantity("tyre_damping", "damping", default=0.0, nonnegative=True)
    ride_height = t.quantity("static_ride_height", "length", nonnegative=True)
    springs = [_spring_element(t, count=2, damper_required=True, rate_positive=True)]
    heave = t.table("heave", _HEAVE_KEYS, required=False)
    if heave is not None:
        springs.append(_spring_element(heave, count=1, damper_required=False, rate_positive=False))
    return Axle(
        unsprung_mass=2.0 * unsprung,
        tyre_rate=2.0 * tyre_rate,
        tyre_damping=2.0 * tyre_damping,
        static_ride_height=ride_height,
        springs=tuple(springs),
    )


def _spring_element(
    t: _Table, *, count: int, damper_required: bool, rate_positive: bool
) -> SpringElement:
    """A corner spring (count 2) or heave element (count 1) with its damper and bump stop."""
    rate = t.quantity(
        "spring_rate", "stiffness", positive=rate_positive, nonnegative=not rate_positive
    )
    motion_ratio = t.number("motion_ratio", positive=True)
    damper = t.quantity(
        "damper_rate",
        "damping",
        default=_REQUIRED if damper_required else 0.0,
        nonnegative=True,
    )
    bump_stop = _bump_stop(t)
    if bump_stop is not None and "bump_stop_gap" not in t:
        raise t.missing(
            "bump_stop_gap", 'needed with a bump stop: spring travel to contact, such as "3 mm"'
        )
    if "bump_stop_gap" in t:
        gap = quantity(t.data["bump_stop_gap"], "length", t.file, t.path("bump_stop_gap"))
        if gap < 0:
            raise t.error(
                "bump_stop_gap",
                "must be zero or positive (spring travel from static to bump-stop contact; "
                f"preloaded bump stops are not supported), got {_shown(t.data['bump_stop_gap'])}",
            )
    else:
        gap = 0.0
    return SpringElement(
        rate=rate,
        motion_ratio=motion_ratio,
        bump_stop_gap=gap,
        bump_stop=bump_stop,
        count=count,
        damper_rate=damper,
    )


def _bump_stop(parent: _Table) -> BumpStop | None:
    """The bump-stop table {travel = [...], force = [...]}, or None if absent."""
    t = parent.table("bump_stop", _BUMP_STOP_KEYS, required=False)
    if t is None:
        return None
    columns = {}
    for name, dimension in (("travel", "length"), ("force", "force")):
        if name not in t:
            dim = DIMENSIONS[dimension]
            raise t.missing(name, f'a list of values such as ["0 {dim.si}", "{dim.example}"]')
        raw = t.data[name]
        if not isinstance(raw, list):
            raise t.error(name, f"expected a list, got {_type_name(raw)}")
        values = [quantity(v, dimension, t.file, f"{t.path(name)}[{i}]") for i, v in enumerate(raw)]
        columns[name] = (raw, values)
    (travel_raw, travel), (force_raw, force) = columns["travel"], columns["force"]
    if len(travel) != len(force):
        raise t.error(
            None, f"travel and force need the same length, got {len(travel)} and {len(force)}"
        )
    if len(travel) < 2:
        raise t.error(
            None,
            f"needs at least 2 points (travel 0 and force 0 at contact, then more), "
            f"got {len(travel)}",
        )
    if travel[0] != 0 or force[0] != 0:
        raise t.error(
            None,
            "the table must start at contact, travel 0 and force 0; got travel "
            f"{_shown(travel_raw[0])} and force {_shown(force_raw[0])}",
        )
    for i in range(1, len(travel)):
        if not travel[i] > travel[i - 1]:
            raise t.error(
                f"travel[{i}]",
                f"travel must increase strictly, got {_shown(travel_raw[i])} after "
                f"{_shown(travel_raw[i - 1])}",
            )
        if force[i] < force[i - 1]:
            raise t.error(
                f"force[{i}]",
                f"force must not decrease with travel, got {_shown(force_raw[i])} after "
                f"{_shown(force_raw[i - 1])}",
            )
    return BumpStop(travel=tuple(travel), force=tuple(force))


# --------------------------------------------------------------------------------------------
# Aero


def _polynomial(parent: _Table, name: str, *, required: bool = True) -> Polynomial2 | None:
    """A Polynomial2 from {c0 = ..., f = "... /mm", ...}; c0 is required, other terms 0."""
    t = parent.table(name, tuple(_POLY_TERMS), required=required)
    if t is None:
        return None
    terms = {"c0": t.number("c0", example="2.2")}
    for term, dimension in _POLY_TERMS.items():
        if dimension is not None:
            terms[term] = t.quantity(term, dimension, default=0.0, bare_zero=True)
    return Polynomial2(**terms)


def _negated(p: Polynomial2) -> Polynomial2:
    return Polynomial2(*(-float(c) for c in p.as_array()))


def _aero(t: _Table) -> tuple[Aero, dict[str, AeromapFit]]:
    reference_area = t.quantity("reference_area", "area", positive=True)
    air_density = t.quantity("air_density", "density", positive=True)
    href = t.table("ride_height_reference", _RIDE_HEIGHT_REFERENCE_KEYS)
    href_f = href.quantity("front", "length")
    href_r = href.quantity("rear", "length")
    induced_lever = t.quantity("induced_lever", "length", default=None, nonnegative=True)

    sign = t.string("pitch_moment_sign", default="nose-up", example='"nose-up"')
    if sign not in _PITCH_MOMENT_SIGNS:
        close = difflib.get_close_matches(sign, _PITCH_MOMENT_SIGNS, n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise t.error("pitch_moment_sign", f'expected "nose-up" or "nose-down", got "{sign}"{hint}')

    fits: dict[str, AeromapFit] = {}
    if "map" in t:
        given = [k for k in ("downforce", "balance", "pitch_moment") if k in t]
        if given:
            raise t.error(
                "map",
                "give either a map or the downforce/balance/pitch_moment polynomials, not "
                f"both (found {', '.join(given)})",
            )
        fits = _aeromap_fits(t, href_f, href_r)
        downforce = fits["cz"].polynomial
        balance = fits["balance"].polynomial if "balance" in fits else None
        pitch_moment = fits["cm"].polynomial if "cm" in fits else None
        if "cx" in fits and "drag" in t:
            raise t.error("drag", "given both here and as the cx column of aero.map")
        drag = fits["cx"].polynomial if "cx" in fits else _polynomial(t, "drag", required=False)
    else:
        downforce = _polynomial(t, "downforce")
        if "balance" in t and "pitch_moment" in t:
            raise t.error("pitch_moment", "give either balance or pitch_moment, not both")
        if "balance" not in t and "pitch_moment" not in t:
            raise t.missing(
                "balance",
                "the front share of downforce, such as { c0 = 0.45 }; or give pitch_moment",
            )
        balance = _polynomial(t, "balance", required=False)
        pitch_moment = _polynomial(t, "pitch_moment", required=False)
        drag = _polynomial(t, "drag", required=False)

    if "pitch_moment_sign" in t and pitch_moment is None:
        raise t.error("pitch_moment_sign", "applies only with a pitch_moment (or a cm column)")
    if pitch_moment is not None and sign == "nose-down":
        pitch_moment = _negated(pitch_moment)
    if balance is not None and not 0.0 <= balance.c0 <= 1.0:
        key = "map" if "map" in t else "balance.c0"
        raise t.error(
            key,
            f"the front share of downforce at the reference point must lie between 0 and 1, "
            f"got {balance.c0:g}",
        )

    aero = Aero(
        reference_area=reference_area,
        air_density=air_density,
        ride_height_reference_front=href_f,
        ride_height_reference_rear=href_r,
        downforce=downforce,
        balance=balance,
        pitch_moment=pitch_moment,
        induced_lever=induced_lever,
        drag=drag,
    )
    return aero, fits


# --------------------------------------------------------------------------------------------
# Aeromap grid (CSV)

_CSV_RIDE_HEIGHTS = ("front_ride_height", "rear_ride_height")
_CSV_COEFFICIENTS = ("cz", "balance", "cm", "cx")
_CSV_HEADER = re.compile(r"\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:\[([^\]]*)\])?\s*$")


def _aeromap_fits(t: _Table, href_f: float, href_r: float) -> dict[str, AeromapFit]:
    """Read the aero.map CSV grid and fit each coefficient column about the reference point."""
    raw = t.data["map"]
    if not isinstance(raw, str) or not raw.strip():
        raise t.error("map", f'expected a CSV file name such as "aeromap.csv", got {_shown(raw)}')
    base = Path(t.file).parent
    csv_path = Path(raw) if Path(raw).is_absolute() else base / raw

    def fail(message: str) -> CarFileError:
        return t.error("map", f"{csv_path}: {message}")

    try:
        text = csv_path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise fail("no such file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise fail(f"cannot read the file: {err}") from None

    try:
        header, rows = read_rows(text)
    except csv.Error as err:
        raise fail(str(err)) from None
    if header is None:
        raise fail(
            "no header row (expected columns front_ride_height [mm], rear_ride_height "
            "[mm], cz and balance or cm)"
        )

    allowed = _CSV_RIDE_HEIGHTS + _CSV_COEFFICIENTS
    columns: dict[str, tuple[int, float]] = {}  # name -> (index, factor to SI)
    for index, cell in enumerate(header):
        match = _CSV_HEADER.match(cell)
        if match is None:
            raise fail(
                f'cannot read the column header "{cell}" (expected like "cz" or '
                '"front_ride_height [mm]")'
            )
        name, unit_text = match.group(1).lower(), match.group(2)
        if name not in allowed:
            close = difflib.get_close_matches(name, list(allowed), n=1)
            hint = (
                f"did you mean '{close[0]}'?" if close else "expected one of: " + ", ".join(allowed)
            )
            raise fail(f"unknown column '{name}'; {hint}")
        if name in columns:
            raise fail(f"column '{name}' appears twice")
        columns[name] = (index, _csv_unit_factor(name, unit_text, fail, t))

    for name in (*_CSV_RIDE_HEIGHTS, "cz"):
        if name not in columns:
            example = f"{name} [mm]" if name in _CSV_RIDE_HEIGHTS else name
            raise fail(f"missing column '{name}' (header like \"{example}\")")
    if ("balance" in columns) == ("cm" in columns):
        raise fail("give exactly one of the columns 'balance' and 'cm'")

    data = {name: np.empty(len(rows)) for name in columns}
    for row_index, (line, cells) in enumerate(rows):
        if len(cells) != len(header):
            raise fail(f"line {line}: {len(cells)} cells, the header has {len(header)}")
        for name, (index, factor) in columns.items():
            cell = cells[index].strip()
            try:
                value = float(cell)
            except ValueError:
                raise fail(f"line {line}, column '{name}': not a number: \"{cell}\"") from None
            if not math.isfinite(value):
                raise fail(f"line {line}, column '{name}': not a finite number: \"{cell}\"")
            data[name][row_index] = value * factor

    dhf = data["front_ride_height"] - href_f
    dhr = data["rear_ride_height"] - href_r
    fits = {}
    for name in _CSV_COEFFICIENTS:
        if name in columns:
            try:
                fits[name] = fit_polynomial2(dhf, dhr, data[name])
            except ValueError as err:
                raise fail(f"column '{name}': {err}") from None
    return fits


def _csv_unit_factor(name: str, unit_text: str | None, fail, t: _Table) -> float:
    """Factor from a column's unit (in its header) to SI; ride heights need a length unit."""
    if name in _CSV_RIDE_HEIGHTS:
        if not unit_text or not unit_text.strip():
            raise fail(f"column '{name}' needs a length unit in its header, like '{name} [mm]'")
        unit = _csv_unit(unit_text, fail, t)
        if unit.dimensionality != ureg.parse_units("m").dimensionality:
            raise fail(f"column '{name}': expected a length unit such as [mm], got [{unit_text}]")
        return float(ureg.Quantity(1.0, unit).to("m").magnitude)
    if unit_text is None or unit_text.strip() in ("", "-", "1"):
        return 1.0
    raise fail(
        f"column '{name}' is dimensionless: write '{name}' or '{name} [-]', not "
        f"'{name} [{unit_text}]'"
    )


def _csv_unit(unit_text: str, fail, t: _Table):
    try:
        return parse_unit(unit_text, t.file, t.path("map"))
    except CarFileError as err:
        raise fail(err.message) from None
