"""Grid aeromaps in the rig: the compiled cells, the linear model, the flagged extension.

References from outside the code:
- an interpolating bicubic spline is a cubic polynomial on each knot cell (de Boor, A Practical
  Guide to Splines, 1978), so its cell-by-cell power form must equal scipy's own evaluation of
  the spline (``RectBivariateSpline.ev`` through ``GridAeromap``) to rounding, inside the map
  and, with the documented tangent-plane or clamped extension, outside it;
- for small amplitudes the non-linear rig is its own linearisation: a sine on the posts gives
  the complex contact-load amplitude of the linear model's FRF ``H_f + H_r exp(-j w L/V)``
  (seed eq. 7) of the same grid car (its aero stiffness from the interpolant's slopes),
  projected from the time record over whole periods;
- the interpreter and numba run the same functions: their records agree to rounding.
"""

from __future__ import annotations

import dataclasses as dc
import warnings

import numpy as np
import pytest
from conftest import make_car

import aeroride as ar
from aeroride.core import rig
from aeroride.core.aeromap import fit_polynomial2
from aeroride.core.aeromap_grid import GridAeromap
from aeroride.core.linear import linearise
from aeroride.core.model import aero_loads
from aeroride.core.quasistatic import sweep
from aeroride.core.response import delayed_sum, frf
from aeroride.core.rig import fast, gridmap, rhs  # noqa: F401 (fast: the skip condition)
from aeroride.core.rig.inputs import HarmonicInput
from aeroride.errors import AeroRideWarning

SPEED = 50.0  # [m/s]
STALL = 0.026  # [m] below the map's reference rear height: where the car sits at SPEED


def _stall(x, y):
    """Cz with a diffuser stall over 4 mm of rear ride height: no quadratic holds it."""
    return 3.0 - 12.0 * x - 20.0 * y + 0.4 * np.tanh((y + STALL) / 0.004)


def _mesh(f_span=(-0.035, 0.015), r_span=(-0.045, 0.015), n=(6, 13)):
    return np.meshgrid(np.linspace(*f_span, n[0]), np.linspace(*r_span, n[1]), indexing="ij")


def _grid_car(extrapolation="linear", scattered=False, **spans):
    x, y = _mesh(**spans)
    z, b = _stall(x, y), 0.42 + 3.0 * x - 2.0 * y
    if scattered:  # holes in the grid: the thin-plate spline
        keep = np.ones(x.size, dtype=bool)
        keep[[3, 17, 40]] = False
        cz = GridAeromap(x.ravel()[keep], y.ravel()[keep], z.ravel()[keep])
    else:
        cz = GridAeromap(x, y, z, extrapolation=extrapolation)
    bal = GridAeromap(x, y, b, extrapolation=extrapolation)
    car = make_car()
    return dc.replace(car, aero=dc.replace(car.aero, downforce=cz, balance=bal))


@pytest.mark.parametrize("extrapolation", ["linear", "clamp"])
def test_the_cells_are_the_bicubic_spline_inside_and_outside(extrapolation):
    x, y = _mesh()
    grid = GridAeromap(x, y, _stall(x, y), extrapolation=extrapolation)
    assert grid.kind == "bicubic"
    rec = gridmap.grid_record(grid)
    rng = np.random.default_rng(3)
    px, py = rng.uniform(-0.05, 0.03, 800), rng.uniform(-0.06, 0.03, 800)
    px[:5], py[:5] = x.ravel()[:5], y.ravel()[:5]  # the nodes and the edges too
    got = np.array([rhs.grid_value(rec, 0, a, b) for a, b in zip(px, py, strict=True)])
    assert grid.outside(px, py).sum() > 300  # many points outside the box
    np.testing.assert_allclose(got, grid.value(px, py), rtol=0, atol=1e-13 * np.ptp(grid.values))


def test_a_thin_plate_map_is_tabulated_finely():
    x, y = _mesh()
    keep = np.ones(x.size, dtype=bool)
    keep[[3, 17, 40]] = False
    grid = GridAeromap(x.ravel()[keep], y.ravel()[keep], _stall(x, y).ravel()[keep])
    assert grid.kind == "thin-plate"
    rec = gridmap.grid_record(grid)
    rng = np.random.default_rng(4)
    px, py = rng.uniform(-0.035, 0.015, 500), rng.uniform(-0.045, 0.015, 500)
    got = np.array([rhs.grid_value(rec, 0, a, b) for a, b in zip(px, py, strict=True)])
    # tabulation on 161 x 161 points: measured 2.7e-5 of the range on this stall map
    np.testing.assert_allclose(got, grid.value(px, py), atol=1e-4 * np.ptp(grid.values))


def _sine(car, f, amp, periods=2.0, warmup=3.0):
    m = max(1, int(np.ceil(periods * f)))
    return HarmonicInput(
        k=np.array([float(m)]),
        coef=np.array([amp + 0j]),
        period=m / f,
        delay=car.wheelbase / SPEED,
        duration=m / f,
        warmup=warmup,
    )


def test_rig_equals_the_linear_model_on_a_grid_car_at_small_amplitude():
    car = _grid_car()
    lin = linearise(sweep(car, [SPEED]))
    dh = sweep(car, [SPEED]).ride_height[0, 1] - car.aero.ride_height_reference_rear
    assert abs(dh + STALL) < 0.006  # the rear sits on the stall's slope
    # the quadratic fit of the same points misses that slope: a different car to tell apart
    x, y = _mesh()
    quad = fit_polynomial2(x.ravel(), y.ravel(), _stall(x, y).ravel()).polynomial
    qcar = dc.replace(car, aero=dc.replace(car.aero, downforce=quad))
    qlin = linearise(sweep(qcar, [SPEED]))
    amp = 2e-5  # [m] small against the stall's 4 mm: the describing function is the slope
    for f in (0.5, 3.0, 12.0):
        run = rig.simulate(car, SPEED, _sine(car, f, amp))
        e = np.exp(-2j * np.pi * f * run.time)
        got = 2 * np.mean((run.contact - run.contact.mean(axis=0)) * e[:, None], axis=0) / amp
        fq = np.array([f])
        np.testing.assert_allclose(got, delayed_sum(frf(lin, fq), fq, lin.tau)[0, 0], rtol=1e-3)
        if f < 1.0:
            other = delayed_sum(frf(qlin, fq), fq, qlin.tau)[0, 0]
            assert np.all(np.abs(got / other - 1.0) > 0.02)


@pytest.mark.skipif("not fast.available()", reason="numba not installed")  # checked at run time
def test_compiled_and_python_paths_agree_on_grid_maps():
    car = _grid_car(scattered=True, extrapolation="clamp")  # thin-plate Cz, clamped balance
    inp = rig.road_input(ar.iso8608("C"), SPEED, car.wheelbase, duration=0.6, warmup=0.3,
                         band=(1.0, 30.0), scale=0.2)  # fmt: skip
    a = rig.simulate(car, SPEED, inp, compiled=True)
    b = rig.simulate(car, SPEED, inp, compiled=False)
    np.testing.assert_allclose(a.state, b.state, rtol=1e-9, atol=1e-13)
    for name in ("contact", "suspension", "aero"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-9, atol=1e-7)


def test_leaving_the_grid_warns_and_is_extended_not_clipped():
    # the rear map ends 2 mm below the car's rear height at speed: a class C road takes the
    # rear below it
    car = _grid_car(r_span=(-0.031, 0.03))
    inp = rig.road_input(ar.iso8608("C"), SPEED, car.wheelbase, duration=2.0, scale=0.3)
    with pytest.warns(AeroRideWarning, match=r"rear ride height the aeromap sees leaves its grid"):
        run = rig.simulate(car, SPEED, inp)
    assert run.aeromap_outside_share[1] > 0.01
    h = run.aeromap_ride_height
    # the loads are the grid's own linear extension at the heights reached (no clipping)
    np.testing.assert_allclose(run.aero, aero_loads(car, SPEED, h[:, 0], h[:, 1]), rtol=1e-10)
    with warnings.catch_warnings():
        warnings.simplefilter("error", AeroRideWarning)
        inside = _grid_car(r_span=(-0.06, 0.06), f_span=(-0.06, 0.06))
        rig.simulate(inside, SPEED, inp)  # inside the map: no warning
