"""Numbers the docs state are what the code gives (third review): docs/circuits.md's lap table."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CIRCUITS_MD = (ROOT / "docs" / "circuits.md").read_text(encoding="utf-8")
_ROW = re.compile(
    r"^\| (?P<name>[A-Z][\w ()]+?) \| (?P<sim>\d:\d\d\.\d) \| (?P<pole>\d:\d\d\.\d{3})[^|]*\| "
    r"(?P<lo>\d+) / (?P<med>\d+) / (?P<hi>\d+) \|$",
    re.MULTILINE,
)


def _seconds(text: str) -> float:
    m, s = text.split(":")
    return 60.0 * int(m) + float(s)


def _lap(car, circuit: str):
    from aeroride.core.lap import resample_line, simulate_lap
    from aeroride.io.carfile import lap_parameters
    from aeroride.io.tracks import load_track

    line = load_track(circuit, kind="racing")
    return simulate_lap(car, resample_line(line.x, line.y, name=line.source), lap_parameters(car))


@pytest.fixture(scope="module")
def laps():
    import aeroride as ar

    rows = list(_ROW.finditer(CIRCUITS_MD))
    assert len(rows) == 5, "docs/circuits.md's lap table changed shape"
    car = ar.load_car()
    return [(r, _lap(car, r.group("name").split()[0])) for r in rows]


def test_the_documented_lap_table_is_what_the_lap_simulation_gives(laps):
    from aeroride.core.conventions import to_kph

    for row, lap in laps:
        name = row.group("name")
        assert _seconds(row.group("sim")) == pytest.approx(lap.lap_time, abs=0.051), name
        shown = [round(to_kph(x)) for x in (lap.min_speed, lap.median_speed, lap.max_speed)]
        assert shown == [int(row.group(k)) for k in ("lo", "med", "hi")], name


def test_the_documented_gap_to_the_poles_is_the_tables(laps):
    gaps = [100 * (1 - lap.lap_time / _seconds(r.group("pole"))) for r, lap in laps]
    lo, hi = (int(x) for x in re.search(r"laps are (\d+)-(\d+) % quicker", CIRCUITS_MD).groups())
    assert (round(min(gaps)), round(max(gaps))) == (lo, hi)


def test_the_documented_euro_f3_lap_and_the_source_example():
    import dataclasses

    import aeroride as ar
    from aeroride.io.carfile import lap_parameters

    car = ar.load_car()
    kw, cxs = (float(x) for x in re.search(r"(\d+) kW at the wheels, CxS\s+(\d\.\d)", CIRCUITS_MD)
               .groups())  # fmt: skip
    euro = dataclasses.replace(lap_parameters(car), power=kw * 1e3, drag_area=cxs)
    car = dataclasses.replace(car, meta={**car.meta, "lap": euro})
    (shown,) = re.findall(r"the car laps Spa in (\d:\d\d\.\d)", CIRCUITS_MD)
    assert _seconds(shown) == pytest.approx(_lap(car, "Spa").lap_time, abs=0.051)
    (source,) = re.findall(r'"lap simulation on Spa \.\.\.: (\d:\d\d\.\d{3})"', CIRCUITS_MD)
    spa = _lap(ar.load_car(), "Spa").lap_time
    assert _seconds(source) == pytest.approx(spa, abs=0.0005)
