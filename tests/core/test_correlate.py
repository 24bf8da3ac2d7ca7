"""Correlation with logged ride heights: the fit recovers a car it did not see.

The synthetic log is made by a *true* car (the example car with other static ride heights and,
where said, a scaled downforce): its quasi-static ride heights at the logged speeds, plus
Gaussian noise of known standard deviation, plus cornering samples whose ride heights are offset
(roll and lateral load transfer, which the sweep does not model). The references are the true
car's parameters, put in by the test, and the statistics of the noise (standard error
sigma / sqrt(N), normal quantiles).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from aeroride.core.car import replace_path
from aeroride.core.correlate import (
    SteadyCriteria,
    bin_ride_heights,
    correlate,
    scale_aero,
    steady_mask,
)
from aeroride.core.quasistatic import sweep
from aeroride.errors import InputError
from aeroride.io import load_car

KPH = 1 / 3.6
TRUE_H0 = (0.028, 0.055)  # [m] static ride heights of the car that made the log
CORNER_OFFSET = (-0.006, -0.004)  # [m] ride-height change in the corner samples


@pytest.fixture(scope="module")
def car():
    return load_car()


def true_car(car, scale=1.0):
    c = replace_path(car, "front.static_ride_height", TRUE_H0[0])
    c = replace_path(c, "rear.static_ride_height", TRUE_H0[1])
    return scale_aero(c, scale)


def synthetic_log(truth, sigma, seed=1, rate=20.0, offset=CORNER_OFFSET):
    """Holds of 10 s at 85, 105, ..., 205 km/h joined by 4 m/s^2 ramps, and a 6 s corner at
    145 km/h with 20 m/s^2 lateral acceleration; ride heights of ``truth`` plus noise."""
    rng = np.random.default_rng(seed)
    dt = 1.0 / rate
    v, ax, ay, corner = [], [], [], []
    holds = np.arange(85.0, 206.0, 20.0) * KPH
    for i, vh in enumerate(holds):
        n = int(10 * rate)
        v += [vh] * n
        ax += [0.0] * n
        ay += [0.0] * n
        corner += [False] * n
        if vh == 145 * KPH:
            n = int(6 * rate)
            v += [vh] * n
            ax += [0.0] * n
            ay += [20.0] * n
            corner += [True] * n
        if i + 1 < holds.size:
            ramp = np.arange(vh, holds[i + 1], 4.0 * dt)[1:]
            v += list(ramp)
            ax += [4.0] * ramp.size
            ay += [0.0] * ramp.size
            corner += [False] * ramp.size
    v, ax, ay, corner = map(np.asarray, (v, ax, ay, corner))
    t = np.arange(v.size) * dt
    u, inverse = np.unique(v, return_inverse=True)
    h = sweep(truth, u).ride_height[inverse]  # exact sweep at every logged speed
    h[corner] += offset
    h = h + rng.normal(0.0, sigma, h.shape) if sigma > 0 else h
    return dict(
        time=t,
        speed=v,
        ride_height_front=h[:, 0],
        ride_height_rear=h[:, 1],
        accel_long=ax + (rng.normal(0.0, 0.05, v.size) if sigma > 0 else 0),
        accel_lat=ay + (rng.normal(0.0, 0.05, v.size) if sigma > 0 else 0),
    )


def run(car, log, **kw):
    speed = log["speed"]
    return correlate(
        car, speed, log["ride_height_front"], log["ride_height_rear"],
        time=log["time"], accel_long=log.get("accel_long"), accel_lat=log.get("accel_lat"),
        **kw,
    )  # fmt: skip


def test_noise_free_log_recovers_static_ride_heights_and_aero_scale_exactly(car):
    log = synthetic_log(true_car(car, 1.1), sigma=0.0)
    res = run(car, log, fit_aero_scale=True)
    # reference: the parameters the log was made with
    assert res.static_ride_height == pytest.approx(TRUE_H0, abs=1e-8)
    assert res.aero_scale == pytest.approx(1.1, abs=1e-6)
    assert res.rms_after == pytest.approx([0, 0], abs=1e-8)
    assert np.all(res.rms_before > 2e-3)  # the example car is 3 and 5 mm off
    assert res.n_steady == 7 * 200  # the seven 10 s holds at 20 Hz; ramps and corner left out


def test_noisy_log_recovers_static_ride_heights_within_standard_error(car):
    sigma = 1.0e-3  # [m] laser noise
    log = synthetic_log(true_car(car), sigma=sigma)
    res = run(car, log)
    # reference: a mean of N independent samples of noise sigma has standard error sigma/sqrt(N)
    se_ref = sigma / math.sqrt(res.n_steady)
    assert res.standard_error == pytest.approx([se_ref, se_ref], rel=0.3)
    err = np.abs(res.static_ride_height - TRUE_H0)
    assert np.all(err < 4 * se_ref)
    assert np.all(res.rms_after < res.rms_before)
    # the bins' means scatter about the sweep by their standard error only
    assert np.all(res.rms_after < 4 * sigma / math.sqrt(200))


def test_noisy_log_recovers_aero_scale_within_its_standard_error(car):
    log = synthetic_log(true_car(car, 0.9), sigma=1.0e-3, seed=7)
    res = run(car, log, fit_aero_scale=True)
    z = (np.append(res.static_ride_height, res.aero_scale) - [*TRUE_H0, 0.9]) / res.standard_error
    assert np.all(np.abs(z) < 4)
    assert res.standard_error[2] < 0.02  # the log pins the downforce to 2 %


def test_corners_bias_the_logged_bins_unless_filtered(car):
    sigma = 1.0e-3
    truth = true_car(car)
    log = synthetic_log(truth, sigma=sigma, seed=3)
    loose = run(car, log, criteria=SteadyCriteria(max_accel_lat=100.0))
    tight = run(car, log)
    k = int(np.argmin(np.abs(loose.logged.speed - 145 * KPH)))
    exact = sweep(truth, loose.logged.speed).ride_height[k]
    # reference: 120 corner samples offset by -6 / -4 mm among 320 in the 145 km/h bin
    expected = np.array(CORNER_OFFSET) * 120 / 320
    assert loose.logged.ride_height[k] - exact == pytest.approx(expected, abs=4 * sigma / 16)
    j = int(np.argmin(np.abs(tight.logged.speed - 145 * KPH)))
    assert tight.logged.count[j] == 200
    assert np.all(np.abs(tight.logged.ride_height[j] - exact) < 4 * sigma / math.sqrt(200))
    assert np.all(loose.rms_after > tight.rms_after)


def test_speed_derivative_filter_without_acceleration_channels(car):
    # corners at the sweep's ride heights: without a lateral channel they cannot be told apart
    log = synthetic_log(true_car(car), sigma=0.0, offset=(0.0, 0.0))
    log.pop("accel_long")
    log.pop("accel_lat")
    res = run(car, log)
    assert res.static_ride_height == pytest.approx(TRUE_H0, abs=1e-8)
    assert res.warnings and "corners" in res.warnings[0]
    mask = steady_mask(log["speed"], time=log["time"])
    # a 4 m/s^2 ramp is never steady; the centred difference over 0.5 s reaches 1 m/s^2 within
    # 0.125 s of a ramp's ends, so each 10 s hold (16 s at 145 km/h) keeps all but ~3 samples
    assert 7 * 200 + 120 - 7 * 6 <= mask.sum() <= 7 * 200 + 120


def test_confidence_half_width_is_the_t_interval():
    rng = np.random.default_rng(0)
    n, sigma = 400, 2e-3
    v = np.full(n, 30.0)
    h = np.column_stack([0.02 + rng.normal(0, sigma, n), 0.04 + rng.normal(0, sigma, n)])
    b = bin_ride_heights(v, h, confidence=0.95)
    s = h.std(axis=0, ddof=1)
    # reference: Student's t interval of the mean, t(0.975, n-1) s / sqrt(n)
    from scipy import stats  # here: the only test of this file that needs it

    assert b.half_width[0] == pytest.approx(stats.t.ppf(0.975, n - 1) * s / math.sqrt(n))
    assert b.ride_height[0] == pytest.approx(h.mean(axis=0))
    assert b.speed == pytest.approx([30.0])


def test_scale_aero_scales_the_downforce_only(car):
    c = scale_aero(car, 1.3)
    hf, hr = 0.02, 0.045
    f0, r0, _, _ = car.aero.axle_coefficients(hf, hr)
    f1, r1, _, _ = c.aero.axle_coefficients(hf, hr)
    assert (f1, r1) == pytest.approx((1.3 * f0, 1.3 * r0), rel=1e-12)


def test_errors(car):
    v = np.full(50, 50.0)
    with pytest.raises(InputError, match="ride_height_rear: 3 samples, expected 50"):
        correlate(car, v, np.full(50, 0.02), np.zeros(3), accel_long=np.zeros(50))
    with pytest.raises(InputError, match="give the time or the longitudinal acceleration"):
        correlate(car, v, np.full(50, 0.02), np.full(50, 0.04))
    with pytest.raises(InputError, match="no steady sample"):
        correlate(car, v, np.full(50, 0.02), np.full(50, 0.04), accel_long=np.full(50, 5.0))
    with pytest.raises(InputError, match="1 speed bin"):
        correlate(car, v, np.full(50, 0.02), np.full(50, 0.04), accel_long=np.zeros(50),
                  fit_aero_scale=True)  # fmt: skip


def test_log_file_to_correlation_and_figure(car, tmp_path):
    """A CSV log with laser channels in mm and accelerations in g, through the reader."""
    from aeroride.correlate_plots import save_correlation_figure
    from aeroride.io.logs import read_log

    log = synthetic_log(true_car(car), sigma=0.0)
    lines = ["Time [s],Speed [km/h],RH_Front [mm],RH_Rear [mm],G_Long [g],G_Lat [g]"]
    for row in zip(log["time"], log["speed"] * 3.6, log["ride_height_front"] * 1e3,
                   log["ride_height_rear"] * 1e3, log["accel_long"] / 9.80665,
                   log["accel_lat"] / 9.80665, strict=True):  # fmt: skip
        lines.append(",".join(f"{x:.9f}" for x in row))
    path = tmp_path / "rh.csv"
    path.write_text("\n".join(lines) + "\n")
    data = read_log(path)
    ch = data.channels
    res = correlate(
        car, data.speed, ch["ride_height_front"], ch["ride_height_rear"], time=data.time,
        accel_long=ch["accel_long"], accel_lat=ch["accel_lat"],
    )  # fmt: skip
    # 9 decimals in the file: the truth to well below a micrometre
    assert res.static_ride_height == pytest.approx(TRUE_H0, abs=1e-7)
    png = save_correlation_figure(res, tmp_path / "corr.png")
    assert png.stat().st_size > 20_000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
