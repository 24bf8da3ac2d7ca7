"""Circuits: the seed's Table 1 (shipped as data) and user circuits by name and speed window."""

from __future__ import annotations

import csv
import io
import re
from importlib import resources
from pathlib import Path

from aeroride.core.quasistatic import KPH
from aeroride.core.rhpi import Circuit
from aeroride.errors import AeroRideError


class CircuitError(AeroRideError):
    """A circuit could not be read or found."""


_COLS = ("name", "v_min_kph", "v_max_kph")


def _rows_to_circuits(text: str, file: str) -> tuple[Circuit, ...]:
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    reader = csv.DictReader(io.StringIO("\n".join(lines)))
    missing = [c for c in _COLS if c not in (reader.fieldnames or [])]
    if missing:
        raise CircuitError(f"{file}: missing column(s) {', '.join(missing)}; expected {_COLS}")
    out = []
    for k, row in enumerate(reader, start=2):

        def num(key, row=row, k=k):
            val = (row.get(key) or "").strip()
            if not val:
                return None
            try:
                return float(val)
            except ValueError:
                raise CircuitError(f"{file}: row {k}: {key}: not a number: {val!r}") from None

        lo, hi = num("v_min_kph"), num("v_max_kph")
        if lo is None or hi is None or not (0 <= lo < hi):
            raise CircuitError(f"{file}: row {k}: expected 0 <= v_min_kph < v_max_kph")
        med, apex, turns = num("v_median_kph"), num("v_apex_min_avg_kph"), num("turns")
        out.append(
            Circuit(
                name=row["name"].strip(),
                v_min=lo * KPH,
                v_max=hi * KPH,
                v_median=None if med is None else med * KPH,
                v_apex_min_avg=None if apex is None else apex * KPH,
                aero_configuration=(row.get("aero_configuration") or "").strip(),
                roughness=(row.get("roughness") or "").strip(),
                turns=None if turns is None else int(turns),
            )
        )
    return tuple(out)


def seed_circuits() -> tuple[Circuit, ...]:
    """The six circuits of the seed's Table 1."""
    text = resources.files("aeroride.data").joinpath("circuits.csv").read_text()
    return _rows_to_circuits(text, "circuits.csv (built in)")


def load_circuits(path) -> tuple[Circuit, ...]:
    """Circuits from a CSV file with at least the columns name, v_min_kph, v_max_kph."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as e:
        raise CircuitError(f"{p}: cannot read circuit file: {e.strerror}") from None
    return _rows_to_circuits(text, str(p))


_SPEC = re.compile(r"^\s*(?P<name>[^=:]+?)\s*[=:]\s*(?P<lo>[\d.]+)\s*-\s*(?P<hi>[\d.]+)\s*$")


def parse_circuit(spec: str, known: tuple[Circuit, ...] | None = None) -> Circuit:
    """A circuit from the command line: a known name ("circuit 2", "2") or "NAME=LO-HI" (km/h)."""
    known = seed_circuits() if known is None else known
    m = _SPEC.match(spec)
    if m:
        lo, hi = float(m["lo"]), float(m["hi"])
        if not lo < hi:
            raise CircuitError(f"circuit {spec!r}: expected LO < HI km/h")
        return Circuit(name=m["name"], v_min=lo * KPH, v_max=hi * KPH)
    key = spec.strip().lower()
    for c in known:
        if c.name.lower() == key or c.name.lower() == f"circuit {key}":
            return c
    names = ", ".join(c.name for c in known)
    raise CircuitError(
        f"unknown circuit {spec!r}: use one of {names}, or NAME=LO-HI with a speed window in km/h"
    )
