"""The whole method in one call: sweep, linearise, respond, index (seed Fig. 8)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aeroride.core.car import Car
from aeroride.core.linear import LinearModel, linearise
from aeroride.core.modes import ModesResult
from aeroride.core.quasistatic import KPH, SweepResult, default_speeds, sweep
from aeroride.core.response import DEFAULT_BAND, ResponseResult, response
from aeroride.core.rhpi import Circuit, RhpiResult, rhpi
from aeroride.core.road import iso8608


@dataclass(frozen=True)
class AnalysisResult:
    """Every stage of the analysis of one car."""

    sweep: SweepResult
    linear: LinearModel
    response: ResponseResult
    rhpi: RhpiResult

    @property
    def modes(self) -> ModesResult:
        return self.response.modes

    @property
    def warnings(self) -> tuple[str, ...]:
        return self.sweep.warnings + self.response.warnings

    def to_dataframe(self):
        """Per-speed summary: the sweep joined with the contact-load RMS (pandas, lazily)."""
        df = self.sweep.to_dataframe()
        rms = self.response.to_dataframe().drop(columns="speed_kph")
        return df.join(rms)


def speeds_covering(circuits, v_max_kph: float = 230.0, step_kph: float = 5.0) -> np.ndarray:
    """The seed's 5 km/h grid from 0, extended to cover every circuit window [m/s]."""
    top = max([v_max_kph, *(c.v_max / KPH for c in circuits)])
    return default_speeds(step_kph * np.ceil(top / step_kph - 1e-9), step_kph)


def analyze(
    car: Car,
    circuits: tuple[Circuit, ...] = (),
    *,
    road=None,
    speeds=None,
    band: tuple[float, float] = DEFAULT_BAND,
    rtol: float = 1e-3,
) -> AnalysisResult:
    """Quasi-static sweep, linearisation, contact-load response and RHPI of a car.

    Parameters
    ----------
    car : Car
    circuits : Circuits to index; the default speed grid is extended to cover their windows.
    road : Road or MeasuredRoad, default ISO 8608 class C (the seed's).
    speeds : array [m/s], default 0-230 km/h in 5 km/h steps (extended for the circuits).
    band : frequency band [Hz], default 0.1-60 Hz.
    rtol : grid-convergence tolerance of the RMS.
    """
    road = iso8608("C") if road is None else road
    speed = speeds_covering(circuits) if speeds is None else np.asarray(speeds, dtype=float)
    sw = sweep(car, speed)
    lin = linearise(sw)
    resp = response(lin, road, band=band, rtol=rtol)
    return AnalysisResult(sweep=sw, linear=lin, response=resp, rhpi=rhpi(resp, circuits))
