"""The full-car loader: a car file with the roll keys in, a validated :class:`FullCar` out.

A full-car file is a half-car file (``docs/car-file.md``) with these keys added
(``docs/full-car.md``)::

    [chassis] roll_inertia = "90 kg*m^2"          (required)
              cross_weight = 0.5                  (FL + RR share of the weight, optional)
    [front]   track_width = "1.58 m"              (required; [rear] too)
              anti_roll_bar = "60 N/mm"           (the bar's rate at the wheel in roll)
                  or { rate = "200 N/mm", motion_ratio = 0.55 }   (wheel rate MR^2 * rate)
              roll_damper = "0 N*s/m"             (optional, at the wheel)
    [aero]    roll_moment_derivative = 0.0        (dCmx/dtheta [1/rad], optional)
    [front_left] spring_rate, damper_rate or damper (a curve, the axle's forms), motion_ratio,
                 bump_stop_gap, static_ride_height
                 (per-corner overrides, optional; also [front_right], [rear_left], [rear_right])

The loader takes these keys out, builds the half car from the rest through
:func:`aeroride.io.carfile.car_from_dict` (so a half-car file means what it always meant) and
then the :class:`FullCar`. Every problem is a :class:`CarFileError` naming the file and key.
"""

from __future__ import annotations

import copy
import difflib
from pathlib import Path

from aeroride.core.car import Car
from aeroride.core.fullcar.car import CORNER_KEYS, FullCar, with_corner
from aeroride.io.carfile import car_from_dict, read_car_document
from aeroride.io.units import CarFileError, describe, number, quantity, shown
from aeroride.text import printable

__all__ = [
    "example_full_car_path",
    "full_car_from_dict",
    "full_setup_builder",
    "is_full_car_document",
    "load_any_car",
    "load_full_car",
    "load_half_car",
]

_AXLE_KEYS = ("track_width", "anti_roll_bar", "roll_damper")
FULL_CAR_KEYS: dict[str, tuple[str, ...]] = {
    # table: the full car's keys in it, beside the half car's (docs/full-car.md)
    "chassis": ("roll_inertia", "cross_weight"),
    "front": _AXLE_KEYS,
    "rear": _AXLE_KEYS,
    "aero": ("roll_moment_derivative",),
}
"""The full car's keys per table; the corner tables ([front_left], ...) are its own too."""
REQUIRED_FULL_KEYS = ("chassis.roll_inertia", "front.track_width", "rear.track_width")
_CORNER_KEYS = {
    "spring_rate": "stiffness",
    "damper_rate": "damping",
    "bump_stop_gap": "length",
    "static_ride_height": "length",
    "motion_ratio": None,
    "damper": "curve",
}
_CORNER_FIELDS = {
    "spring_rate": "rate",
    "damper_rate": "damper_rate",
    "bump_stop_gap": "bump_stop_gap",
    "motion_ratio": "motion_ratio",
}


def example_full_car_path() -> Path:
    """Path of the built-in full-car example, ``aeroride/data/f3_full.toml``."""
    from importlib import resources

    return Path(str(resources.files("aeroride.data").joinpath("f3_full.toml")))


def _pop(doc: dict, table: str, key: str):
    t = doc.get(table)
    if isinstance(t, dict) and key in t:
        return t.pop(key)
    return None


def _positive(value, dimension: str, file: str, key: str, *, zero_ok: bool = False) -> float:
    x = quantity(value, dimension, file, key)
    if not (x >= 0 if zero_ok else x > 0):
        raise CarFileError(
            file, key, f"must be {'zero or ' if zero_ok else ''}positive, got {shown(value)}"
        )
    return x


def _bar(value, file: str, key: str) -> float:
    """The bar's rate at the wheel [N/m]: a stiffness, or a table {rate, motion_ratio}."""
    if value is None:
        return 0.0
    if isinstance(value, dict):
        unknown = set(value) - {"rate", "motion_ratio"}
        if unknown:
            raise CarFileError(
                file, f"{key}.{sorted(unknown)[0]}", "unknown key; expected rate or motion_ratio"
            )
        if "rate" not in value or "motion_ratio" not in value:
            raise CarFileError(file, key, "a bar table needs rate and motion_ratio")
        rate = _positive(value["rate"], "stiffness", file, f"{key}.rate", zero_ok=True)
        mr = number(value["motion_ratio"], file, f"{key}.motion_ratio")
        if not mr > 0:
            raise CarFileError(file, f"{key}.motion_ratio", "must be positive")
        return mr**2 * rate
    return _positive(value, "stiffness", file, key, zero_ok=True)


def _checked(value: float, kind: str, file: str, key: str) -> float:
    """Refuse a value outside its hard limit, warn outside its typical range
    (``aeroride/data/plausibility.toml``, as the half car's keys)."""
    from aeroride.io.carfile import check_value
    from aeroride.io.plausibility import ranges, warn

    rng = ranges().get(kind)
    if rng is not None:
        notes: list[str] = []
        check_value(rng, value, file, key, notes)
        for message in notes:
            warn(message)
    return value


def _full_keys(doc: dict, file: str) -> dict:
    """Take the full-car keys out of ``doc`` (in place); their SI values, range-checked."""
    out: dict = {"corners": {}}
    roll = _pop(doc, "chassis", "roll_inertia")
    key = "chassis.roll_inertia"
    out["roll_inertia"] = (
        None if roll is None else _checked(_positive(roll, "inertia", file, key), key, file, key)
    )
    cross = _pop(doc, "chassis", "cross_weight")
    if cross is not None:
        out["cross_weight"] = number(cross, file, "chassis.cross_weight", example="0.5")
        if not 0 < out["cross_weight"] < 1:
            raise CarFileError(file, "chassis.cross_weight", "expected a share between 0 and 1")
    for axle in ("front", "rear"):
        track = _pop(doc, axle, "track_width")
        key = f"{axle}.track_width"
        out[f"track_{axle}"] = (
            None
            if track is None
            else _checked(_positive(track, "length", file, key), "axle.track_width", file, key)
        )
        key = f"{axle}.anti_roll_bar"
        bar = _bar(_pop(doc, axle, "anti_roll_bar"), file, key)
        out[f"bar_{axle}"] = _checked(bar, "axle.anti_roll_bar", file, key)
        damper = _pop(doc, axle, "roll_damper")
        out[f"roll_damper_{axle}"] = (
            0.0
            if damper is None
            else _positive(damper, "damping", file, f"{axle}.roll_damper", zero_ok=True)
        )
    rmd = _pop(doc, "aero", "roll_moment_derivative")
    out["roll_moment"] = (
        0.0 if rmd is None else number(rmd, file, "aero.roll_moment_derivative", example="0.0")
    )
    for i, key in enumerate(CORNER_KEYS):
        table = doc.pop(key, None)
        if table is not None:
            out["corners"][i] = _corner(table, file, key)
    return out


def _corner(table, file: str, key: str) -> dict:
    if not isinstance(table, dict):
        raise CarFileError(file, key, f"expected a table [{key}], got {describe(table)}")
    out = {}
    for name, raw in table.items():
        if name not in _CORNER_KEYS:
            raise CarFileError(
                file, f"{key}.{name}", "unknown key; expected one of: " + ", ".join(_CORNER_KEYS)
            )
        dim = _CORNER_KEYS[name]
        if dim == "curve":
            value = _damper_curve(raw, file, key)
        elif dim is None:
            value = number(raw, file, f"{key}.{name}")
            if not value > 0:
                raise CarFileError(file, f"{key}.{name}", "must be positive")
        else:
            value = _positive(raw, dim, file, f"{key}.{name}", zero_ok=name != "motion_ratio")
        out[name] = value
    return out


def _damper_curve(raw, file: str, key: str):
    """A corner's ``damper`` table (the axle's forms: knees, dyno table, clicks, a CSV file)."""
    from aeroride.io.carfile import _damper, _Table  # the half car's parser of the same table
    from aeroride.io.plausibility import warn

    parent = _Table(file, key, {"damper": raw}, ("damper",))
    try:
        return _damper(parent)
    finally:
        for message in parent.notes:
            warn(message)


def full_car_from_dict(doc: dict, file: str | Path = "<dict>") -> FullCar:
    """Build and validate a full car from a parsed car-file document.

    Raises
    ------
    CarFileError
        If a key is missing or invalid (the message names the file and the key), or if the
        half car built from the rest is invalid.
    """
    file = str(file)
    if not isinstance(doc, dict):
        raise CarFileError(file, None, f"expected a table of car-file keys, got {describe(doc)}")
    doc = copy.deepcopy(doc)
    half = not is_full_car_document(doc)
    keys = _full_keys(doc, file)
    _refuse_near_misses(doc, file)
    if half:  # before the half car's own errors: the file is not the kind the command needs
        raise CarFileError(
            file,
            REQUIRED_FULL_KEYS[0],
            "missing: this is a half-car file (none of the full car's keys; a full-car command "
            f"needs {', '.join(REQUIRED_FULL_KEYS[:-1])} and {REQUIRED_FULL_KEYS[-1]}, "
            "docs/full-car.md); the half-car commands (analyze, report, ...) take it as it is",
        )
    try:
        car = car_from_dict(doc, file)
    except CarFileError as err:
        raise _with_full_keys(err) from None
    return _assemble(car, keys, file)


def _refuse_near_misses(doc: dict, file: str) -> None:
    """A key left in a table after the full car's were taken out that is close to one of them
    (``front.anti_rol_bar``): "did you mean", as the half car's loader says for its keys."""
    for table, names in FULL_CAR_KEYS.items():
        t = doc.get(table)
        if not isinstance(t, dict):
            continue
        for name in t:
            close = difflib.get_close_matches(str(name), names, n=1, cutoff=0.8)
            if close:
                raise CarFileError(
                    file, f"{table}.{name}", f"unknown key; did you mean '{close[0]}'?"
                )
    for name in doc:
        close = difflib.get_close_matches(str(name), CORNER_KEYS, n=1, cutoff=0.8)
        if close and name not in CORNER_KEYS:
            raise CarFileError(file, str(name), f"unknown table; did you mean [{close[0]}]?")


def _with_full_keys(err: CarFileError) -> CarFileError:
    """The half car's "unknown key; expected one of: ..." with the full car's keys of that
    table added: a full-car file's whole key set."""
    table = err.key.partition(".")[0] if "." in err.key else ""
    marker = "expected one of: "
    extra = FULL_CAR_KEYS.get(table, ()) if table else CORNER_KEYS
    if not err.message.startswith("unknown ") or marker not in err.message or not extra:
        return err
    return CarFileError(err.file, err.key, err.message + ", " + ", ".join(extra))


def _assemble(car: Car, keys: dict, file: str) -> FullCar:
    """The full car of a half car and the full-car keys (:func:`_full_keys`), validated."""
    missing = [
        what
        for name, what in zip(
            ("roll_inertia", "track_front", "track_rear"), REQUIRED_FULL_KEYS, strict=True
        )
        if keys[name] is None
    ]
    if missing:
        more = f" (also {', '.join(missing[1:])})" if len(missing) > 1 else ""
        raise CarFileError(file, missing[0], f"missing required key for the full car{more}")
    full = FullCar(
        car=car,
        roll_inertia=keys["roll_inertia"],
        track_front=keys["track_front"],
        track_rear=keys["track_rear"],
        anti_roll_bar_front=keys["bar_front"],
        anti_roll_bar_rear=keys["bar_rear"],
        roll_damper_front=keys["roll_damper_front"],
        roll_damper_rear=keys["roll_damper_rear"],
        cross_weight=keys.get("cross_weight", 0.5),
        roll_moment_derivative=keys["roll_moment"],
    )
    return _overrides(full, keys["corners"], file, car)


def _overrides(full: FullCar, corners: dict, file: str, car: Car) -> FullCar:
    for i, values in corners.items():
        changes = {_CORNER_FIELDS[k]: v for k, v in values.items() if k in _CORNER_FIELDS}
        if "damper" in values and "damper_rate" in values:
            raise CarFileError(
                file, f"{CORNER_KEYS[i]}.damper", "give damper_rate or damper, not both"
            )
        if "damper" in values:
            changes.update(damper=values["damper"], damper_rate=0.0)
        elif "damper_rate" in values:
            changes["damper"] = None  # a linear damper replaces the axle's curve
        if "static_ride_height" in values:
            h = values["static_ride_height"]
            if h <= car.ground_clearance:
                raise CarFileError(
                    file,
                    f"{CORNER_KEYS[i]}.static_ride_height",
                    "is not above the ground clearance (chassis.ground_clearance)",
                )
            changes["static_ride_height"] = h
        try:
            full = with_corner(full, i, **changes)
        except ValueError as err:
            raise CarFileError(file, CORNER_KEYS[i], str(err)) from None
    return full


def _document(source) -> tuple[dict, str]:
    return read_car_document(example_full_car_path() if source is None else source)


def load_full_car(source: str | Path | None = None) -> FullCar:
    """Load and validate a full-car file (None: the built-in ``f3_full.toml``).

    Raises
    ------
    CarFileError
        If the file cannot be read or is invalid; the message names the file and the key.
    """
    doc, file = _document(source)
    return full_car_from_dict(doc, file)


def load_half_car(source: str | Path | None = None) -> Car:
    """The half car of a car file, full-car keys ignored: a full-car file analysed as today.

    None loads the built-in half car, ``aeroride/data/f3.toml``, as :func:`load_car` does.
    """
    doc, file = read_car_document(source)
    _full_keys(doc, file)
    return car_from_dict(doc, file)


def is_full_car_document(doc: dict) -> bool:
    """True if a parsed car file has any of the full car's keys (``docs/full-car.md``)."""
    if not isinstance(doc, dict):
        return False
    if any(k in doc for k in CORNER_KEYS):
        return True
    tables = {"chassis": ("roll_inertia", "cross_weight"), "front": _AXLE_KEYS,
              "rear": _AXLE_KEYS, "aero": ("roll_moment_derivative",)}  # fmt: skip
    return any(
        isinstance(doc.get(t), dict) and any(k in doc[t] for k in keys)
        for t, keys in tables.items()
    )


def load_any_car(source: str | Path | None = None) -> tuple[Car, str | None]:
    """The half car of a half- or full-car file, and for a full-car file a one-line note.

    What the half-car commands (``check``, ``analyze``, ``static``, ``study``, ...) run on a
    full-car file (``rig``, ``report`` and ``optimise`` run the full car itself): its half-car
    reduction, both sides of each axle together, with the note saying so (and that per-corner
    overrides are left out) and naming ``analyze-full``. None: the built-in half car, no note.
    A full-car file is validated as one (a missing ``chassis.roll_inertia`` is an error here
    too).
    """
    doc, file = read_car_document(source)
    if not is_full_car_document(doc):
        return car_from_dict(doc, file), None
    keys = _full_keys(doc, file)
    car = car_from_dict(doc, file)
    _assemble(car, keys, file)  # a full-car file must be a valid one, whatever reads it
    overrides = [CORNER_KEYS[i] for i in sorted(keys["corners"])]
    left_out = (
        f"; its per-corner overrides ({', '.join(overrides)}) are left out" if overrides else ""
    )
    note = (
        f"{printable(file)} is a full-car file: this is its half-car reduction (left and right "
        f"of each axle together, roll keys ignored{left_out}); aeroride analyze-full runs the "
        "four-wheel car"
    )
    return car, note


def full_setup_builder(source: str | Path | None, kinds=()):
    """The :class:`~aeroride.io.variations.FullSetupBuilder` of a full-car file (None: the
    built-in ``f3_full.toml``): ``levels -> FullCar`` with the variations applied to the whole
    document. The file is validated as a full car here (a :class:`CarFileError` if not one).
    """
    from aeroride.io.variations import FullSetupBuilder

    doc, file = _document(source)
    if not is_full_car_document(doc):
        raise CarFileError(file, None, "not a full-car file (docs/full-car.md)")
    full = full_car_from_dict(doc, file)
    return FullSetupBuilder(full.car, copy.deepcopy(doc), tuple(kinds))
