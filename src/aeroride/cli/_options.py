"""The options every command spells the same way, and the values with units they take.

Road (``--road-class`` / ``--road-profile``, ``--waviness``), speeds (``--speeds``) and band
(``--band``): one definition, one default and one help text for ``analyze``, ``report``,
``study`` and ``rig``; ``static`` takes ``--speeds``. Sizes are bounded here, before anything is
allocated (:class:`~aeroride.errors.LimitError` with the limit and the way around it).
"""

from __future__ import annotations

import math
import re

import numpy as np

from aeroride.core.conventions import (  # DEFAULT_*: re-exported through _common
    DEFAULT_BAND,
    DEFAULT_ROAD_CLASS,
    DEFAULT_WAVINESS,
    from_kph,
    to_kph,
)
from aeroride.errors import AeroRideError, LimitError
from aeroride.io.units import CarFileError, parse_unit, quantity, ureg
from aeroride.text import printable


class CliError(AeroRideError):
    """A command-line value is wrong (printed as one line, exit 1)."""


# --------------------------------------------------------------------------------------------
# Values with units on the command line

MAX_SPEEDS = 2001  # speeds of one grid (0-400 km/h every 0.2 km/h)
_SPEEDS = re.compile(r"^\s*(?P<nums>[\d.\s:,+-]*?)\s*(?P<unit>[A-Za-z/].*)?\s*$")


def _speed_factor(unit_text: str, option: str) -> float:
    """Factor from a speed unit to km/h."""
    try:
        unit = parse_unit(unit_text, option, "")
    except CarFileError:
        raise CliError(
            f'{option}: "{printable(unit_text)}" is not a speed unit; expected numbers then a '
            'unit, such as "0:240:5 km/h", "200 km/h" or "55 m/s"'
        ) from None
    if unit.dimensionality != ureg.parse_units("km/h").dimensionality:
        raise CliError(
            f'{option}: "{printable(unit_text)}" is not a speed unit (use km/h, m/s or mph)'
        )
    return float(ureg.Quantity(1.0, unit).to("km/h").magnitude)


def parse_speeds(spec: str, option: str = "--speeds") -> np.ndarray:
    """Speeds [m/s] from "START:STOP:STEP" (STOP included), "START:STOP" (step 5) or a list
    "0,100,200"; in km/h unless a unit follows ("0:60:2 m/s").
    """
    m = _SPEEDS.match(spec)
    if m is None or not m["nums"].strip():
        raise CliError(
            f'{option}: cannot read "{printable(spec)}"; expected START:STOP:STEP in km/h'
        )
    nums = m["nums"].strip()
    if nums.endswith((":", ",")) or nums.startswith((":", ",")):
        raise CliError(
            f'{option}: cannot read "{printable(spec)}"; expected START:STOP:STEP [unit] such '
            'as "0:240:5 km/h", or a list "0,100,200 km/h" (numbers, then one speed unit)'
        )
    factor = _speed_factor(m["unit"].strip(), option) if m["unit"] else 1.0
    try:
        if ":" in nums:
            parts = [float(x) for x in nums.split(":")]
            if len(parts) == 2:
                parts.append(5.0)
            if len(parts) != 3:
                raise ValueError
            start, stop, step = parts
            if not (0 <= start <= stop < math.inf and 0 < step < math.inf):
                raise CliError(
                    f'{option}: "{printable(spec)}": expected 0 <= START <= STOP and STEP > 0'
                )
            n = math.floor((stop - start) / step + 1e-9)
            if n + 1 > MAX_SPEEDS:
                raise LimitError(
                    f'{option}: "{printable(spec)}" gives {n + 1:.3g} speeds, above the limit '
                    f"of {MAX_SPEEDS}; use a larger STEP"
                )
            values = start + step * np.arange(n + 1)
        else:
            values = np.array([float(x) for x in nums.replace(",", " ").split()])
    except LimitError:
        raise
    except ValueError:
        raise CliError(
            f'{option}: cannot read "{printable(spec)}"; expected START:STOP:STEP or a list, '
            "in km/h"
        ) from None
    values = values * factor
    if (
        values.size == 0
        or not np.all(np.isfinite(values))
        or np.any(values < 0)
        or np.any(np.diff(values) <= 0)
    ):
        raise CliError(
            f'{option}: "{printable(spec)}": speeds must be >= 0, finite and strictly ascending'
        )
    if values.size > MAX_SPEEDS:
        raise LimitError(f"{option}: {values.size} speeds, above the limit of {MAX_SPEEDS}")
    _below_speed_limit(values, option, spec)
    return from_kph(values)


def finite_positive(value: float, option: str, unit: str, *, zero: bool = False) -> float:
    """``value`` if it is finite and > 0 (>= 0 with ``zero``), else a one-line CliError."""
    if not (math.isfinite(value) and (value > 0 or (zero and value == 0))):
        raise CliError(
            f"{option}: expected a finite number {'>=' if zero else '>'} 0 [{unit}], got {value:g}"
        )
    return value


def _below_speed_limit(kph: np.ndarray, option: str, text: str) -> None:
    """CliError if a speed [km/h] is above what the model holds (core.checks.MAX_SPEED)."""
    from aeroride.core.checks import MAX_SPEED

    limit = float(to_kph(MAX_SPEED))
    if kph.size and float(np.max(kph)) > limit:
        raise CliError(
            f'{option}: "{printable(text)}" reaches {float(np.max(kph)):.0f} km/h, above the '
            f"limit of {limit:.0f} km/h (about Mach 0.5, where an incompressible aeromap no "
            "longer holds)"
        )


_BARE_NUMBER = re.compile(r"^\s*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?\s*$")


def parse_one_speed(text: str, option: str = "--speed") -> float:
    """One speed > 0 [m/s]: "200 km/h", "55 m/s", or a bare number in km/h ("200").

    A bare number is in km/h, as in ``--speeds``: the command line's one rule for speeds.
    """
    expected = f'{option}: expected one finite speed > 0 such as "200 km/h" or "55 m/s"'
    m = _SPEEDS.match(text)
    if m is None or not m["nums"].strip() or any(ch in m["nums"] for ch in ":,"):
        raise CliError(f'{expected}, got "{printable(text)}"')
    try:
        value = float(m["nums"])
    except ValueError:
        raise CliError(f'{expected}, got "{printable(text)}"') from None
    if m["unit"]:
        value *= _speed_factor(m["unit"].strip(), option)
    if not (math.isfinite(value) and value > 0):
        raise CliError(f'{expected}, got "{printable(text)}"')
    _below_speed_limit(np.array([value]), option, text)
    return float(from_kph(value))


def parse_velocity(text: str, option: str) -> float:
    """A velocity > 0 [m/s]: "30 mm/s", or a bare number in m/s."""
    if _BARE_NUMBER.match(text):
        return finite_positive(float(text), option, "m/s")
    try:
        value = float(ureg.Quantity(text).to("m/s").magnitude)
    except Exception:  # pint raises many kinds
        raise CliError(
            f'{option}: expected a velocity such as "30 mm/s", got "{printable(text)}"'
        ) from None
    return finite_positive(value, option, "m/s")


def parse_length(text: str, option: str) -> float:
    """A length [m], zero or positive: "5 mm", "0.005 m", or a bare number in mm."""
    if _BARE_NUMBER.match(text):
        text = f"{text.strip()} mm"
    try:
        value = quantity(text, "length", option, "")
    except CarFileError as e:
        raise CliError(f"{option}: {e.message}") from None
    if value < 0:
        raise CliError(f'{option}: must be zero or positive, got "{printable(text)}"')
    return value


def number_in(
    option: str, unit: str, what: str, example: str, *, zero: bool = False, judge: bool = True
):
    """An argparse ``type`` for ``option``: a bare number in ``unit``, or a value with any unit
    of that kind.

    ``number_in("--duration", "s", "a time", "60 s")`` reads "60", "60 s" and "1 min" as 60.0
    [s]. A value that is not a number, of another kind, not finite or not > 0 (>= 0 with
    ``zero``) is a one-line :class:`CliError` naming the option and the expected unit (raised
    through argparse, which lets non-ValueErrors pass); ``judge=False`` leaves the finiteness
    and the sign to the caller (``--band``: :func:`check_band`). The command line's rule: a bare
    number takes the documented unit, a unit is accepted everywhere.
    """

    def parse(text: str) -> float:
        expected = f'{option}: expected {what} such as "{example}" (a bare number is {unit})'
        try:
            value = float(text)  # a bare number, also "inf" and "nan" (judged below)
        except ValueError:
            try:
                value = float(ureg.Quantity(text).to(unit).magnitude)
            except Exception:  # pint raises many kinds; the message says what was expected
                raise CliError(f'{expected}, got "{printable(text)}"') from None
        if judge and not (math.isfinite(value) and (value > 0 or (zero and value == 0))):
            sign = ">= 0" if zero else "> 0"
            raise CliError(f'{expected}, finite and {sign}, got "{printable(text)}"')
        return value

    return parse


# --------------------------------------------------------------------------------------------
# The ground clearance: the same override in every command that judges ground contact

CLEARANCE_HELP = (
    'ground clearance with its unit ("5 mm"; a bare number is mm): the ride height at which the '
    "plank touches the road, overriding the car file's chassis.ground_clearance"
)


def add_clearance_argument(parser) -> None:
    """``--clearance LENGTH``: the car's ``chassis.ground_clearance`` for this run."""
    parser.add_argument("--clearance", metavar="LENGTH", default=None, help=CLEARANCE_HELP)


def clearance_from_args(args) -> float | None:
    """The ``--clearance`` of a command [m], checked (None: the car file's own)."""
    text = getattr(args, "clearance", None)
    return None if text is None else parse_length(text, "--clearance")


def with_clearance(car, args):
    """``car`` with the ``--clearance`` of ``args`` as its ground clearance (itself without).

    A car loaded from a file gets the value in its document too (as if the file said so), so
    a study's setups, rebuilt from that document with their variations, keep it. Parse the
    option first (:func:`clearance_from_args`) to fail before any loading.
    """
    import dataclasses
    import warnings

    from aeroride.errors import PlausibilityWarning

    value = clearance_from_args(args)
    if value is None:
        return car
    if (getattr(car, "meta", None) or {}).get("document") is not None:
        from aeroride.io.variations import build_car, vary

        with warnings.catch_warnings():  # the file's own warnings were given when it loaded
            warnings.simplefilter("ignore", PlausibilityWarning)
            try:
                return build_car(car, [vary("chassis.ground_clearance", f"{value * 1e3:.12g} mm")])
            except CarFileError:  # a document without that key (a full car's reduction)
                pass
    return dataclasses.replace(car, ground_clearance=value)


# --------------------------------------------------------------------------------------------
# Road, speeds and band: the same options, defaults and help in every command

MAX_BAND_HZ = 200.0  # [Hz] ten times the wheel-hop modes; the grid grows with HI
SPEEDS_HELP = (
    'speeds "START:STOP:STEP" (STOP included), "START:STOP" (step 5) or "0,100,200", in km/h '
    'unless a unit follows ("0:60:2 m/s"); default every 5 km/h from 0 to the fastest circuit\'s '
    "top speed, at least 230 km/h (the seed's four circuits, 0-245 km/h, when none is named)"
)


def add_road_arguments(parser) -> None:
    """``--road-class`` or ``--road-profile``, and ``--waviness``."""
    road = parser.add_mutually_exclusive_group()
    road.add_argument(
        "--road-class",
        default=DEFAULT_ROAD_CLASS,
        metavar="C",
        help="ISO 8608 road class A-H at its geometric-mean level (default C, the seed's)",
    )
    road.add_argument(
        "--road-profile",
        metavar="CSV",
        help="measured road profile: CSV with a header, distance and elevation columns "
        '(in m unless the header gives a unit: "distance [m], elevation [mm]")',
    )
    parser.add_argument(
        "--waviness",
        type=float,
        default=None,
        metavar="W",
        help=f"ISO 8608 waviness w of the road class (default {DEFAULT_WAVINESS:g})",
    )


def add_speed_argument(parser) -> None:
    """``--speeds`` (default: the grid covering the circuits, see :func:`speeds_from_args`)."""
    parser.add_argument("--speeds", default=None, metavar="SPEC", help=SPEEDS_HELP)


HERTZ = number_in("--band", "Hz", "a frequency", "60 Hz", judge=False)  # check_band judges


def add_band_argument(parser) -> None:
    """``--band LO HI`` in Hz."""
    parser.add_argument(
        "--band",
        nargs=2,
        type=HERTZ,
        default=list(DEFAULT_BAND),
        metavar=("LO", "HI"),
        help=f'frequency band [Hz, or with a unit: "0.5 Hz"] (default {DEFAULT_BAND[0]:g} '
        f"{DEFAULT_BAND[1]:g}; HI at most {MAX_BAND_HZ:g})",
    )


OUT_RULE = (
    "report, rig, optimise and correlate always write, to ./aeroride-COMMAND by default; study, "
    "lap and static write only what --out, --json or --csv name"
)
"""The ``--out`` rule of the writing commands, said in each one's ``--help``."""


def add_out_argument(parser, default: str, what: str = "output") -> None:
    """``--out/-o DIR`` with a default directory, as ``report`` and ``rig`` take it."""
    parser.add_argument(
        "--out",
        "-o",
        metavar="DIR",
        default=default,
        type=output_dir,
        help=f"{what} directory (default: ./{default}; {OUT_RULE})",
    )


FORCE_HELP = (
    "write into a non-empty --out folder that holds no previous output of this command (only "
    "the command's own files are replaced; other files are left as they are)"
)


def add_force_argument(parser) -> None:
    """``--force``, the same for every command that writes an output folder."""
    parser.add_argument("--force", action="store_true", help=FORCE_HELP)


def output_path(text: str) -> str:
    """argparse ``type`` of a single output file (``--json PATH``, ``--csv PATH``).

    Checked when the command line is read, before any computation: not empty, not a directory,
    in a directory that exists (:func:`aeroride.io.outputs.check_file_target`; its
    :class:`~aeroride.errors.OutputError` is the command's one-line error, exit 1).
    """
    import argparse

    from aeroride.io.outputs import check_file_target

    if not text.strip():
        raise argparse.ArgumentTypeError("an empty path: give a file name")
    check_file_target(text)
    return text


def output_dir(text: str) -> str:
    """argparse ``type`` of an output folder (``--out DIR``): not empty, not an existing file.

    Whether the folder may take the command's files (ownership, ``--force``) is the command's
    own check (:meth:`aeroride.io.outputs.OutputDir.check`), also made before computing.
    """
    from aeroride.io.outputs import check_dir_target

    check_dir_target(text)
    return text


LINEARISATIONS = ("tangent", "equivalent")  # as aeroride.core.analysis.LINEARISATIONS


def add_linearisation_argument(parser) -> None:
    """``--linearisation tangent|equivalent`` (default tangent, the seed's)."""
    parser.add_argument(
        "--linearisation",
        choices=LINEARISATIONS,
        default="tangent",
        help="how the non-linear elements are linearised at each speed: 'tangent' (default, the "
        "seed's: slopes at the quasi-static point, dampers at zero velocity) or 'equivalent' "
        "(Gaussian equivalent rates of springs, bump stops, dampers and tyres with lift-off, "
        "iterated with the response's own RMS values)",
    )


def linearisation_from_args(args) -> str:
    """The ``--linearisation`` of a command ("tangent" if the command has no such option)."""
    return getattr(args, "linearisation", None) or "tangent"


def add_analysis_arguments(parser) -> None:
    """The road, speed and band options of every command that computes a response."""
    add_road_arguments(parser)
    add_speed_argument(parser)
    add_band_argument(parser)


def check_band(
    lo: float, hi: float, option: str = "--band", *, min_lo: float = 0.0
) -> tuple[float, float]:
    """A frequency band [Hz] with ``min_lo`` <= LO < HI <= :data:`MAX_BAND_HZ` (LO > 0)."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise CliError(
            f"{option}: LO and HI must be finite numbers [Hz], got {lo:g} {hi:g} (HI is at "
            f"most {MAX_BAND_HZ:g} Hz)"
        )
    if not lo > 0:
        raise CliError(f"{option}: LO must be > 0 Hz, got {lo:g}")
    if not lo < hi:
        raise CliError(f"{option}: LO must be below HI, got {lo:g} {hi:g} [Hz]")
    if lo < min_lo:
        raise CliError(f"{option}: LO = {lo:g} Hz is below {min_lo:g} Hz; give LO >= {min_lo:g}")
    if hi > MAX_BAND_HZ:
        raise LimitError(
            f"{option}: HI = {hi:g} Hz is above the limit of {MAX_BAND_HZ:g} Hz (the frequency "
            f"grid grows with HI); the contact-load modes of a race car lie below 30 Hz, "
            f"so give HI up to {MAX_BAND_HZ:g}"
        )
    return float(lo), float(hi)


def parse_band(text, option: str, *, min_lo: float = 0.0) -> tuple[float, float]:
    """A band in Hz written as ``--band`` takes it, two values ``LO HI`` (a sequence of two
    strings, each a bare number in Hz or with a unit), or as one ``"LO:HI"`` (the older form of
    ``rig --sweep-range``, kept), checked by :func:`check_band`."""
    parts = [text] if isinstance(text, str) else list(text)
    if len(parts) == 1:
        parts = parts[0].split(":")
    try:
        if len(parts) != 2:
            raise ValueError
        lo, hi = (_band_value(x, option) for x in parts)
    except ValueError:
        got = printable(" ".join([text] if isinstance(text, str) else text))
        raise CliError(
            f'{option}: expected LO HI (or "LO:HI") in Hz, e.g. 0.5 30, got "{got}"'
        ) from None
    return check_band(lo, hi, option, min_lo=min_lo)


def _band_value(text: str, option: str) -> float:
    """One end of a band [Hz]: a bare number, or a frequency with its unit."""
    text = text.strip()
    try:
        return float(text)
    except ValueError:
        return number_in(option, "Hz", "a frequency", "30 Hz", judge=False)(text)


def band_from_args(args) -> tuple[float, float]:
    """The ``--band`` [Hz], checked."""
    lo, hi = args.band
    return check_band(lo, hi)


def speeds_from_args(args, circuits=()) -> np.ndarray:
    """The ``--speeds`` [m/s], or the 5 km/h grid from 0 covering 230 km/h and the circuits."""
    from aeroride.core.analysis import speeds_covering

    if args.speeds is None:
        return speeds_covering(circuits)
    return parse_speeds(args.speeds)


def road_from_args(args):
    """The road of ``--road-class`` / ``--road-profile`` / ``--waviness`` and a line saying so."""
    from aeroride.core.road import iso8608, profile_psd
    from aeroride.io.tables import RoadProfileError, read_profile

    if getattr(args, "road_profile", None):
        if args.waviness is not None:
            raise CliError(
                "--waviness applies to an ISO 8608 --road-class; a measured profile has its own"
            )
        x, z = read_profile(args.road_profile)
        try:
            road = profile_psd(x, z)
        except ValueError as e:
            raise RoadProfileError(f"{args.road_profile}: {e}") from None
        return road, _profile_text(args.road_profile, x, road)
    waviness = DEFAULT_WAVINESS if args.waviness is None else args.waviness
    if not (math.isfinite(waviness) and waviness > 0):
        raise CliError(f"--waviness: expected a positive number, got {args.waviness}")
    try:
        road = iso8608(args.road_class, waviness)
    except ValueError:
        raise CliError(
            f"--road-class: unknown ISO 8608 road class {printable(args.road_class)!r}; "
            "use one of A-H"
        ) from None
    text = (
        f"Road: {road.name}, Gd(n0 = 0.1 cycle/m) = {road.level * 1e6:.0f}e-6 m^3, "
        f"waviness w = {road.waviness:g}"
    )
    return road, text


def _profile_text(path, x, road) -> str:
    fit = road.fit
    lam = 1.0 / road.n
    return (
        f"Road: measured profile {printable(path)} ({x.size} points over "
        f"{x[-1] - x[0]:.1f} m; wavelengths {lam.min():.2f}-{lam.max():.1f} m measured).\n"
        f"  Fitted power law: Gd(n0 = 0.1 cycle/m) = {fit.level * 1e6:.1f}e-6 m^3, waviness "
        f"w = {fit.waviness:.2f}; equivalent ISO 8608 class {fit.iso_class}"
        + ("" if abs(fit.waviness - 2.0) < 0.25 else " (the ISO class assumes w = 2)")
    )


# --------------------------------------------------------------------------------------------
# Display units

RHPI_UNIT = "kN*km/h"  # RHPI as displayed (the results and JSON keep N*km/h)


def fmt_rhpi(value_n_kph, spec: str = ".2f") -> str:
    """An RHPI [N*km/h] for display in :data:`RHPI_UNIT`; None, NaN and inf print as "-"."""
    if value_n_kph is None or not math.isfinite(float(value_n_kph)):
        return "-"
    return format(float(value_n_kph) / 1e3, spec)


# --------------------------------------------------------------------------------------------
# Optional packages

OPTIONAL_EXTRAS: dict[str, tuple[str, str]] = {
    # top-level module: (what it is, the extra of pyproject.toml that brings it)
    "matplotlib": ("matplotlib", "plot"),
    "pandas": ("pandas", "frame"),
    "bokeh": ("Bokeh", "explore"),
    "control": ("python-control", "control"),
    "dask": ("dask.distributed", "dask"),
    "distributed": ("dask.distributed", "dask"),
    "asammdf": ("asammdf", "logs"),
    "numba": ("numba", "fast"),
}
"""The optional packages: a command that needs a missing one says which ``pip install``."""


def extra_message(module: str, command: str | None, hint: str = "") -> str | None:
    """The one-line message for a missing optional ``module`` (None: not an optional one).

    Parameters
    ----------
    module : str
        The module that could not be imported (``matplotlib.figure`` counts as
        ``matplotlib``).
    command : str or None
        The subcommand that needs it, named in the message.
    hint : str
        Said after the ``pip install`` line (``"or --no-figures"``).
    """
    top = module.partition(".")[0]
    if top not in OPTIONAL_EXTRAS:
        return None
    package, extra = OPTIONAL_EXTRAS[top]
    who = f"aeroride {command}" if command else "aeroride"
    more = f" ({hint})" if hint else ""
    return f"{who} needs {package}: pip install 'aeroride[{extra}]'{more}"


def require_extra(module: str, command: str, hint: str = "") -> None:
    """Refuse a command before its work when an optional package it will need is missing.

    Raises
    ------
    CliError
        The one line of :func:`extra_message`.
    """
    import importlib.util

    try:
        found = importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        found = False
    if not found:
        raise CliError(extra_message(module, command, hint) or f"{command} needs {module}")


def top_speed_note(car, v_max: float, option: str) -> str | None:
    """A one-line note when ``option`` asks for speeds above the car's own top speed.

    Parameters
    ----------
    car : Car
        A car whose file may have a ``[lap]`` table (power and drag: its top speed).
    v_max : float
        The highest speed asked for [m/s].
    option : str
        The option that asked (``"--speeds"``, ``"--speed"``).

    Returns
    -------
    str or None
        None when the car has no top speed or ``v_max`` is within it.
    """
    lap = (getattr(car, "meta", None) or {}).get("lap")
    if lap is None:
        return None
    try:
        cap = float(lap.speed_cap(car.aero.air_density))
    except (AttributeError, ArithmeticError, ValueError):
        return None
    if not np.isfinite(cap) or v_max <= cap * (1.0 + 1e-9):
        return None
    return (
        f"{option} {'go to' if option.endswith('s') else 'is'} {to_kph(v_max):.0f} km/h, "
        f"beyond the car's own top speed of "
        f"{to_kph(cap):.0f} km/h (its [lap] power and drag): the car never reaches the speeds "
        "above it"
    )
