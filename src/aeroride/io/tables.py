"""Plain CSV tables: the one reader behind aeromap grids and measured road profiles.

A table is a header row and rows of numbers; blank lines and lines starting with ``#`` are
skipped. Header cells may carry a unit in brackets (``distance [m]``, ``elevation [mm]``) or as a
suffix (``distance_m``).
"""

from __future__ import annotations

import csv
import io
import math
import re
from pathlib import Path

import numpy as np

from aeroride.errors import AeroRideError
from aeroride.io.units import CarFileError, parse_unit, ureg


class RoadProfileError(AeroRideError):
    """A road-profile CSV cannot be read."""


def read_rows(text: str):
    """(header cells, [(line number, cells), ...]) of a CSV text; raises csv.Error as csv does.

    Returns a header of None for a table without any row.
    """
    reader = csv.reader(io.StringIO(text))
    header: list[str] | None = None
    rows: list[tuple[int, list[str]]] = []
    for cells in reader:
        if not cells or all(not c.strip() for c in cells) or cells[0].lstrip().startswith("#"):
            continue
        if header is None:
            header = cells
        else:
            rows.append((reader.line_num, cells))
    return header, rows


_HEADER = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_ ]*?)\s*(?:\[([^\]]*)\])?\s*$")
_SUFFIX_UNITS = {"_m": "m", "_mm": "mm", "_cm": "cm", "_um": "um", "_km": "km"}
_DISTANCE_NAMES = ("distance", "x", "s", "station", "position")
_ELEVATION_NAMES = ("elevation", "z", "height", "h", "profile")


def _length_factor(path: Path, column: str, unit_text: str | None) -> float:
    if unit_text is None or not unit_text.strip():
        return 1.0
    try:
        unit = parse_unit(unit_text, path, column)
    except CarFileError as e:
        raise RoadProfileError(str(e)) from None
    if unit.dimensionality != ureg.parse_units("m").dimensionality:
        raise RoadProfileError(f"{path}: {column}: [{unit_text}] is not a length unit")
    return float(ureg.Quantity(1.0, unit).to("m").magnitude)


def read_profile(path) -> tuple[np.ndarray, np.ndarray]:
    """Distance and elevation [m] from a profile CSV (a header row, then numbers).

    Columns are found by name (distance/x/s/station/position, elevation/z/height/h/profile), or
    taken in order when there are just two; units come from the header (``[mm]`` or ``_mm``),
    metres when none is given.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as e:
        why = getattr(e, "strerror", None) or str(e)
        raise RoadProfileError(f"{path}: cannot read the road profile: {why}") from None
    try:
        header, rows = read_rows(text)
    except csv.Error as e:
        raise RoadProfileError(f"{path}: {e}") from None
    if header is None:
        raise RoadProfileError(f"{path}: empty road profile (expected a header row and data)")
    names, units = [], []
    for cell in header:
        m = _HEADER.match(cell)
        if m is None:
            raise RoadProfileError(
                f'{path}: cannot read the column header "{cell}" '
                '(expected like "distance [m]" or "elevation [mm]")'
            )
        name, unit = m[1].strip().lower(), m[2]
        for suffix, u in _SUFFIX_UNITS.items():
            if unit is None and name.endswith(suffix):
                name, unit = name[: -len(suffix)], u
                break
        names.append(name)
        units.append(unit)

    def find(candidates, fallback):
        for i, n in enumerate(names):
            if n in candidates:
                return i
        return fallback if len(names) == 2 else None

    ix, iz = find(_DISTANCE_NAMES, 0), find(_ELEVATION_NAMES, 1)
    if ix is None or iz is None or ix == iz:
        raise RoadProfileError(
            f"{path}: expected columns 'distance' and 'elevation', got {', '.join(header)}"
        )
    fx = _length_factor(path, header[ix].strip(), units[ix])
    fz = _length_factor(path, header[iz].strip(), units[iz])
    x, z = np.empty(len(rows)), np.empty(len(rows))
    for k, (line, cells) in enumerate(rows):
        if len(cells) <= max(ix, iz):
            raise RoadProfileError(
                f"{path}: line {line}: {len(cells)} cells, expected {len(header)}"
            )
        for arr, i, f in ((x, ix, fx), (z, iz, fz)):
            cell = cells[i].strip()
            try:
                v = float(cell)
            except ValueError:
                raise RoadProfileError(
                    f'{path}: line {line}, column {names[i]!r}: not a number: "{cell}"'
                ) from None
            if not math.isfinite(v):
                raise RoadProfileError(f'{path}: line {line}: not a finite number: "{cell}"')
            arr[k] = v * f
    return x, z
