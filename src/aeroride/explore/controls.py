"""The explorer's controls: which car-file keys it offers, their units, ranges and defaults, and
how a control's value becomes setup variations (:mod:`aeroride.io.variations`).

Every control but two sets one car-file key to a value with its unit (``front.spring_rate =
"320 N/mm"``), whatever unit the file wrote it in. The two others are the aero balance, the
front share of downforce at the aeromap's reference ride heights (moved at constant total
downforce, ``aero.balance_shift``), and the aero scale, a factor on every term of the downforce
(and pitch-moment) polynomial, which keeps the balance. A car given by an ``aero.map`` grid has
neither. A key the car file does not give gets no control.

A slider's grid is anchored on the car file's value, so the default is always a grid point and
moving a slider back reaches the baseline exactly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from aeroride.core.car import Car
from aeroride.errors import InputError
from aeroride.io.units import CarFileError, quantity
from aeroride.io.variations import (
    BALANCE_SHIFT,
    Scale,
    Variation,
    format_quantity,
    parse_variation,
    vary,
)
from aeroride.text import printable

__all__ = [
    "AERO_SCALE",
    "BALANCE",
    "Control",
    "controls_for",
    "parse_changes",
    "setup_variations",
]

AERO_SCALE = "aero.scale"
"""Pseudo-key of the aero-scale control (a factor on the downforce polynomial)."""
BALANCE = "aero.balance"
"""Pseudo-key of the aero-balance control (front share at the reference ride heights)."""

# key suffix, label, display unit, dimension, group, note
_SPRINGS = "Springs and dampers (at the spring and the damper)"
_AXLE_KEYS = (
    ("spring_rate", "spring rate", "N/mm", "stiffness", _SPRINGS, "per corner"),
    ("damper_rate", "damper rate", "N*s/m", "damping", _SPRINGS, "per corner"),
    ("heave.spring_rate", "heave spring rate", "N/mm", "stiffness", _SPRINGS, ""),
    ("heave.damper_rate", "heave damper rate", "N*s/m", "damping", _SPRINGS, ""),
    ("bump_stop_gap", "bump-stop gap", "mm", "length", "Bump-stop gaps (at the spring)", ""),
    ("heave.bump_stop_gap", "heave bump-stop gap", "mm", "length", "Bump-stop gaps", ""),
    ("static_ride_height", "static ride height", "mm", "length", "Ride heights (at rest)", ""),
)
_SI_PER_UNIT = {"N/mm": 1e3, "N*s/m": 1.0, "mm": 1e-3, "%": 1e-2, "": 1.0}


@dataclass(frozen=True)
class Control:
    """One setup control: a car-file key (or pseudo-key), its unit, its slider and default.

    Values are in the display unit ``unit`` (N/mm, N*s/m, mm, % or bare).
    """

    key: str  # car-file key, or AERO_SCALE / BALANCE
    label: str  # "front spring rate"
    unit: str  # display unit, "" for a bare factor
    default: float  # [unit] the car file's value
    start: float  # [unit] lowest slider value
    end: float  # [unit] highest slider value
    step: float  # [unit] slider step
    group: str  # heading the control is shown under
    note: str = ""  # where the value acts ("at the spring")
    terms: tuple[str, ...] = ()  # aero scale: the polynomial terms it scales

    @property
    def title(self) -> str:
        """The slider's title: label, unit and note (``"front spring rate [N/mm], at the
        spring"``)."""
        unit = f" [{self.unit}]" if self.unit else " [-]"
        return self.label + unit + (f", {self.note}" if self.note else "")

    @property
    def digits(self) -> int:
        """Decimals that show a value of the slider's grid."""
        return max(0, -math.floor(math.log10(self.step) + 1e-9))

    def snap(self, value: float) -> float:
        """``value`` on the slider's grid (anchored on the default), clipped to its range (what
        the page's slider shows; the analysis uses the value itself, :meth:`value_of`)."""
        n = round((float(value) - self.default) / self.step)
        snapped = self.default + n * self.step
        return round(min(max(snapped, self.start), self.end), self.digits + 3)

    def value_of(self, value: float) -> float:
        """The value analysed: ``value`` itself (a script's 510 N/mm is 510 N/mm, not the
        slider's nearest 515), rounded to a thousandth of the slider's step.

        Raises
        ------
        InputError
            ``value`` is not a finite number inside the control's range.
        """
        v = float(value)
        slack = 1e-9 * (self.end - self.start)
        if not math.isfinite(v) or not self.start - slack <= v <= self.end + slack:
            unit = f" {self.unit}" if self.unit else ""
            raise InputError(
                f"{self.key}: {v:g}{unit} is outside the explorer's range "
                f"{self.start:.{self.digits}f} to {self.end:.{self.digits}f}{unit}"
            )
        return round(min(max(v, self.start), self.end), self.digits + 3)

    def changed(self, value: float) -> bool:
        """Whether ``value`` differs from the default (by more than a hundredth of a step)."""
        return abs(self.value_of(value) - self.default) > 0.01 * self.step

    def _decimals(self, v: float) -> int:
        """Decimals that show ``v`` exactly: the slider's, more for a value off its grid."""
        d = self.digits
        while d < self.digits + 3 and round(v, d) != v:
            d += 1
        return d

    def text(self, value: float) -> str:
        """The change as the snapshot table shows it: ``"front.spring_rate = 320 N/mm"``."""
        v = self.value_of(value)
        if self.terms:  # a scale: the aero's, or a damper curve's
            return f"{self.key} = x{v:.{self._decimals(v)}f}"
        if self.key == BALANCE:
            return f"{BALANCE_SHIFT} = {(v - self.default) / 100:+.{self._decimals(v) + 2}f}"
        return f"{self.key} = {format_quantity(v, self.unit)}"

    def variations(self, value: float) -> tuple[Variation, ...]:
        """The setup variations that put the car at ``value`` (none at the default)."""
        if not self.changed(value):
            return ()
        v = self.value_of(value)
        if self.terms:  # the aero scale on its polynomial terms, a damper's on its curve
            return tuple(Variation(t, f"x{v:g}", Scale(v)) for t in self.terms)
        if self.key == BALANCE:
            return (vary(BALANCE_SHIFT, f"{(v - self.default) / 100:+.12g}"),)
        return (vary(self.key, format_quantity(v, self.unit)),)


def _nice_step(span: float) -> float:
    """A 1-2-5 step of about a hundredth of ``span`` (> 0)."""
    raw = span / 100.0
    power = 10.0 ** math.floor(math.log10(raw))
    for m in (1.0, 2.0, 5.0, 10.0):
        if raw <= m * power * 1.0001:
            return m * power
    return 10.0 * power


def _slider(default: float, low: float, high: float, step: float) -> tuple[float, float]:
    """(start, end) of a grid of ``step`` through ``default`` covering [low, high]."""
    start = default - math.floor((default - low) / step + 1e-9) * step
    end = default + math.floor((high - default) / step + 1e-9) * step
    return round(start, 12), round(end, 12)


def _range(dimension: str, default: float) -> tuple[float, float, float]:
    """(low, high, step) of a slider for a key of this dimension around the car's value."""
    if dimension == "stiffness":
        base = default if default > 0 else 100.0
        low, high = 0.25 * base, 3.0 * base
    elif dimension == "damping":
        base = default if default > 0 else 5000.0
        low, high = 0.0, 3.0 * base
    elif default > 0:  # lengths: gaps and ride heights
        low, high = 0.0, max(3.0 * default, default + 10.0)
    else:
        low, high = 0.0, 10.0
    step = _nice_step(high - low)
    if dimension == "length":
        step = min(step, 0.1 if high <= 20 else 0.5)
    return low, high, step


def _get(doc: Mapping, dotted: str):
    node: object = doc
    for seg in dotted.split("."):
        if not isinstance(node, Mapping) or seg not in node:
            return None
        node = node[seg]
    return node


def _key_control(doc: Mapping, file: str, axle: str, spec: tuple) -> Control | None:
    suffix, label, unit, dimension, group, note = spec
    key = f"{axle}.{suffix}"
    raw = _get(doc, key)
    if raw is None:
        return None
    default = quantity(raw, dimension, file, key) / _SI_PER_UNIT[unit]
    low, high, step = _range(dimension, default)
    start, end = _slider(default, low, high, step)
    return Control(key, f"{axle} {label}", unit, default, start, end, step, group, note)


_AERO = "Aero (balance at the map's reference ride heights; scale keeps the balance)"


def _damper_control(doc: Mapping, axle: str) -> Control | None:
    """A scale on the axle's damper curve (``damper = {...}``): the knee form's bump and
    rebound rates, or a dyno table's forces; None for a linear damper (its rate is a control of
    its own) or clicks (varied as clicks)."""
    d = _get(doc, f"{axle}.damper")
    if not isinstance(d, Mapping):
        return None
    terms = tuple(
        f"{axle}.damper.{side}.rates"
        for side in ("bump", "rebound")
        if isinstance(d.get(side), Mapping) and "rates" in d[side]
    )
    if not terms and "force" in d:
        terms = (f"{axle}.damper.force",)
    if not terms:
        return None
    return Control(
        f"{axle}.damper.scale",
        f"{axle} damper scale",
        "",
        1.0,
        0.5,
        2.0,
        0.01,
        _SPRINGS,
        "on its curve, bump and rebound",
        terms,
    )


def _aero_controls(car: Car) -> list[Control]:
    doc = car.meta.get("document") or {}
    aero = doc.get("aero") or {}
    if "map" in aero:
        return []
    a = car.aero
    # the coefficients at the map's reference ride heights (zero deviation)
    if a.balance is not None:
        share = float(a.balance.value(0.0, 0.0))
    else:
        assert a.pitch_moment is not None  # exactly one of the two
        cz = float(a.downforce.value(0.0, 0.0))
        share = (cz - float(a.pitch_moment.value(0.0, 0.0))) / cz
    terms = tuple(f"aero.downforce.{t}" for t in aero.get("downforce", {}))
    terms += tuple(f"aero.pitch_moment.{t}" for t in aero.get("pitch_moment", {}))
    pct = round(100.0 * share, 3)
    return [
        Control(
            BALANCE,
            "aero balance",
            "%",
            pct,
            *_slider(pct, pct - 10.0, pct + 10.0, 0.1),
            0.1,
            _AERO,
            "front",
        ),
        Control(
            AERO_SCALE,
            "aero scale",
            "",
            1.0,
            0.5,
            1.5,
            0.01,
            _AERO,
            "on Cz",
            terms,
        ),
    ]


def controls_for(car: Car) -> tuple[Control, ...]:
    """The controls of a car loaded from a car file, its values as the defaults.

    Parameters
    ----------
    car : Car
        A car with its car-file document (``load_car``).

    Returns
    -------
    tuple of Control
        Springs and dampers, bump-stop gaps, static ride heights (front, then rear, for each key
        the file gives), then the aero balance and scale (not for an ``aero.map`` car).
    """
    doc = car.meta.get("document")
    if doc is None:
        raise CarFileError(
            car.meta.get("file", "<car>"), None, "the explorer needs a car loaded from a car file"
        )
    file = str(car.meta.get("file", "<car>"))
    out: list[Control] = []
    for spec in _AXLE_KEYS:
        for axle in ("front", "rear"):
            control = _key_control(doc, file, axle, spec)
            if control is not None:
                out.append(control)
        if spec[0] == "damper_rate":  # a damper curve's scale beside the linear rate's slot
            out += [c for c in (_damper_control(doc, ax) for ax in ("front", "rear")) if c]
    return (*out, *_aero_controls(car))


def parse_changes(text: str, file: str = "<more changes>") -> tuple[Variation, ...]:
    """Variations written one per line, ``key = value`` as in a study plan.

    ``rear.tyre_rate = +10 %`` or ``front.bump_stop.force = "+20 %"``: the value may be quoted;
    blank lines and lines starting with ``#`` are ignored.

    Parameters
    ----------
    text : str
        The lines.
    file : str
        What the error messages call the text.

    Returns
    -------
    tuple of Variation

    Raises
    ------
    CarFileError
        If a line has no ``=`` or its variation cannot be read (the message names the line).
    """
    out = []
    for i, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        key, sep, value = line.partition("=")
        if not sep or not key.strip():
            raise CarFileError(
                f"{file}, line {i}",
                None,
                f'expected "key = value" such as "rear.tyre_rate = +10 %", got "{printable(line)}"',
            )
        value = value.strip()
        if len(value) >= 2 and value[0] == value[-1] and value[0] in "\"'":
            value = value[1:-1]
        out.append(parse_variation(key.strip(), value, f"{file}, line {i}"))
    return tuple(out)


def setup_variations(
    controls: Sequence[Control], values: Mapping[str, float], extra: Sequence[Variation] = ()
) -> tuple[tuple[str, ...], tuple[Variation, ...]]:
    """The changes from the baseline, as text and as variations, for the controls' values.

    Parameters
    ----------
    controls : sequence of Control
    values : mapping key -> value
        Each control's value in its display unit (a missing key stays at its default).
    extra : sequence of Variation
        Further variations (the "more changes" box), applied after the controls'.

    Returns
    -------
    changes : tuple of str
        ``"front.spring_rate = 320 N/mm"``, one per changed control, then one per extra.
    variations : tuple of Variation
        What :func:`aeroride.io.variations.build_car` applies (the aero scale before the
        balance shift, so the shift moves the scaled downforce).
    """
    known = {c.key for c in controls}
    unknown = sorted(set(values) - known)
    if unknown:
        raise InputError(
            f"{printable(unknown[0])}: not a control of the explorer; controls: "
            + ", ".join(sorted(known))
        )
    changes: list[str] = []
    variations: list[Variation] = []
    order = sorted(controls, key=lambda c: c.key == BALANCE)
    for control in order:
        value = values.get(control.key, control.default)
        found = control.variations(value)
        if found:
            changes.append(control.text(value))
            variations.extend(found)
    changes.extend(str(v) for v in extra)
    variations.extend(extra)
    return tuple(changes), tuple(variations)
