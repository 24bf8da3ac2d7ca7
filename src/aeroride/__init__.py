"""aeroride: ride and aero-platform analysis of high-downforce race cars.

The method of "A Road-Holding Index Based on Ride Dynamics for High-Downforce Racing Cars":
quasi-static speed sweep, linearisation at every speed, tyre contact-load response with the
wheelbase delay, ISO 8608 road, contact-load RMS per speed and the Road Holding Performance Index.

>>> import aeroride as ar
>>> car = ar.load_car()                       # the built-in F3 example
>>> res = ar.analyze(car, ar.seed_circuits())
>>> res.rhpi.to_dataframe()                   # doctest: +SKIP
"""

__version__ = "0.1.0"

from aeroride.core.analysis import AnalysisResult, analyze, speeds_covering  # noqa: E402
from aeroride.core.car import (  # noqa: E402
    Aero,
    Axle,
    BumpStop,
    Car,
    Polynomial2,
    SpringElement,
    replace_path,
)
from aeroride.core.linear import LinearModel, linearise  # noqa: E402
from aeroride.core.modes import ModesResult, modes  # noqa: E402
from aeroride.core.quasistatic import SweepResult, default_speeds, sweep  # noqa: E402
from aeroride.core.response import ResponseResult, response  # noqa: E402
from aeroride.core.rhpi import Circuit, RhpiResult, rhpi  # noqa: E402
from aeroride.core.road import MeasuredRoad, Road, iso8608, profile_psd  # noqa: E402
from aeroride.errors import AeroRideError  # noqa: E402
from aeroride.io import example_car_path, load_car  # noqa: E402
from aeroride.io.circuits import load_circuits, parse_circuit, seed_circuits  # noqa: E402

__all__ = [
    "Aero",
    "AeroRideError",
    "AnalysisResult",
    "Axle",
    "BumpStop",
    "Car",
    "Circuit",
    "LinearModel",
    "MeasuredRoad",
    "ModesResult",
    "Polynomial2",
    "ResponseResult",
    "RhpiResult",
    "Road",
    "SpringElement",
    "SweepResult",
    "analyze",
    "default_speeds",
    "example_car_path",
    "iso8608",
    "linearise",
    "load_car",
    "load_circuits",
    "modes",
    "parse_circuit",
    "profile_psd",
    "replace_path",
    "response",
    "rhpi",
    "seed_circuits",
    "speeds_covering",
    "sweep",
]
