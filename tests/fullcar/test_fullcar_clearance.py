"""The full car's dynamic ride height and ground contact against references from outside it.

- The half car: a symmetric full car on identical tracks has each corner's ride height (mean,
  RMS, P(ground contact)) of the half car's axle (:mod:`aeroride.core.clearance`), to 1e-9.
- python-control: on an asymmetric car with a partial left/right coherency (a roll input) the
  RMS is the band integral of ``|H|^2`` with the FRF of ``control.ss`` on the model's matrices
  and the coherency matrix and delays written out here, by scipy's Simpson rule.
- Time domain: the linear model driven through ``scipy.signal.lsim`` by two synthesised tracks
  (the left one on the even frequency lines of a periodic record, the right one's independent
  part on the odd lines, so that no cross term of a random phase survives the time average),
  the rears the fronts a wheelbase later.
- The Gaussian tail: ``P = erfc(z / sqrt 2) / 2`` (``math.erfc``), 2.275 % at two standard
  deviations (Abramowitz and Stegun, Table 26.1: 1 - Phi(2) = 0.02275).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

import aeroride
from aeroride.core.clearance import ride_height_statistics
from aeroride.core.fullcar import FullCar, analyze_full, linearise, sweep, with_corner
from aeroride.core.fullcar.clearance import (
    full_ride_height_rms_at,
    full_ride_height_statistics,
    full_ride_height_variance,
)
from aeroride.core.fullcar.road import coherence
from aeroride.core.linear import linearise as half_linearise
from aeroride.core.quasistatic import sweep as half_sweep
from aeroride.core.response import response as half_response
from aeroride.errors import InputError

KPH = 1 / 3.6
SPEEDS = np.array([0.0, 60.0, 120.0, 180.0, 230.0]) * KPH


@pytest.fixture(scope="module")
def car():
    # the pre-retune example car, frozen (as tests/fullcar/test_fullcar.py)
    return aeroride.load_car(Path(__file__).parents[1] / "data" / "golden" / "f3.toml")


def _full(car, **kw) -> FullCar:
    return FullCar(car=car, roll_inertia=120.0, track_front=1.5, track_rear=1.4,
                   anti_roll_bar_front=6e4, anti_roll_bar_rear=2e4, **kw)  # fmt: skip


def _asymmetric(car) -> FullCar:
    """A stiffer front-left spring and a front-left corner set 3 mm lower."""
    full = _full(car)
    rate = full.corners[0][0].rate
    return with_corner(
        full, 0, rate=1.3 * rate, static_ride_height=car.front.static_ride_height - 3e-3
    )


@pytest.mark.parametrize("lengths", [(0.0, 0.0), (0.12, 0.12), (0.10, 0.16)],
                         ids=["point", "equal", "unequal"])  # fmt: skip
def test_symmetric_ride_height_is_the_half_cars_to_1e9(car, lengths):
    # the half car on its first grid and one doubling (513 points), the full car on that grid;
    # with a contact length the floor sees the road itself, the tyres the filtered one (the
    # kernel's sums for point contact, the direct FRF route otherwise)
    c = dataclasses.replace(
        car,
        front=dataclasses.replace(car.front, tyre_contact_length=lengths[0]),
        rear=dataclasses.replace(car.rear, tyre_contact_length=lengths[1]),
    )
    road = aeroride.iso8608("C")
    half = ride_height_statistics(
        half_response(half_linearise(half_sweep(c, SPEEDS)), road, first_points=257, rtol=0.999)
    )
    res = analyze_full(_full(c), (), road=road, speeds=SPEEDS, coherence=1.0, points=513)
    rh = res.ride_height
    for corners, axle in (([0, 1], 0), ([2, 3], 1)):
        for k in corners:
            np.testing.assert_allclose(rh.mean[:, k], half.mean[:, axle], rtol=0, atol=1e-12)
            np.testing.assert_allclose(rh.rms[1:, k], half.rms[1:, axle], rtol=1e-9)
            np.testing.assert_allclose(
                rh.ground_contact_probability[:, k], half.ground_contact_probability[:, axle],
                rtol=1e-9, atol=1e-15,
            )  # fmt: skip
    assert rh.rms[0].tolist() == [0.0] * 4 and rh.rms[-1].min() > 5e-3  # the road is felt
    assert rh.grid_change < 0.01


def _psd(road, freq, speed):
    """ISO 8608 temporal PSD [m^2/Hz] written out: G_d(n0) (n/n0)^-w / V at n = f/V."""
    n = freq / speed
    return road.level * (n / road.n0) ** (-road.waviness) / speed


def test_asymmetric_roll_input_rms_against_python_control(car):
    control = pytest.importorskip("control")
    full = _asymmetric(car)
    rho, speed = 0.3, 150 * KPH
    road = aeroride.iso8608("C")
    lin = linearise(sweep(full, [speed]))
    freq = np.linspace(0.5, 40.0, 2049)
    ours = np.sqrt(full_ride_height_variance(lin, road, coherence(rho), freq)[0])
    # second route: python-control's FRF of (A, B, C_h, D_h) and the corner coherencies of a
    # constant rho (left-right rho, each side one wheel path: front-rear of a side 1)
    c_h, d_h, _ = lin.ride_height_rows()
    sys = control.ss(lin.A[0], lin.B[0], c_h[0], d_h[0])
    h = np.moveaxis(sys(2j * np.pi * freq), -1, 0)  # (f, 4, 4)
    tau = car.wheelbase / speed
    h[:, :, 2:] *= np.exp(-2j * np.pi * freq * tau)[:, None, None]
    side = np.array([0, 1, 0, 1])
    r = np.where(side[:, None] == side[None, :], 1.0, rho)
    psd = np.einsum("fij,jk,fik->fi", h, r, h.conj()).real * _psd(road, freq, speed)[:, None]
    from scipy.integrate import simpson

    theirs = np.sqrt(simpson(psd, x=freq, axis=0))
    np.testing.assert_allclose(ours, theirs, rtol=1e-9)
    assert abs(ours[0] / ours[1] - 1) > 1e-3  # the left and right corners differ


def _interleaved_tracks(road, speed, band, period, dt, rho, rng):
    """Left and right elevations of a periodic record as functions of a time shift: the left
    on the even lines of the record (spacing 2/period), the right ``rho`` times the left plus
    ``sqrt(1 - rho^2)`` times an independent track on the odd lines; each line's amplitude
    ``sqrt(2 G(f) 2/period)``, so that each track has the PSD G in the band."""
    size = round(period / dt)
    f = np.fft.rfftfreq(size, d=dt)
    k = np.arange(f.size)
    inside = (f >= band[0]) & (f <= band[1])
    amp = np.where(
        inside, np.sqrt(2.0 * _psd(road, np.where(f > 0, f, 1.0), speed) * 2 / period), 0
    )
    phase = np.exp(1j * rng.uniform(0, 2 * np.pi, f.size))
    even, odd = (k % 2 == 0), (k % 2 == 1)
    c_left = 0.5 * size * amp * phase * even
    c_right = rho * c_left + np.sqrt(1 - rho**2) * 0.5 * size * amp * phase * odd

    def make(coef):
        return lambda shift: np.fft.irfft(coef * np.exp(-2j * np.pi * f * shift), size)

    return make(c_left), make(c_right)


def test_asymmetric_roll_input_rms_against_a_time_domain_run(car):
    from scipy.signal import lsim

    full = _asymmetric(car)
    rho, speed, band = 0.3, 150 * KPH, (0.5, 30.0)
    road = aeroride.iso8608("C")
    lin = linearise(sweep(full, [speed]))
    freq = np.linspace(*band, 4097)
    rms_fd = np.sqrt(full_ride_height_variance(lin, road, coherence(rho), freq)[0])
    period, dt = 40.0, 1.0 / 1000.0
    left, right = _interleaved_tracks(road, speed, band, period, dt, rho, np.random.default_rng(3))
    tau = car.wheelbase / speed
    u = np.stack([left(0.0), right(0.0), left(tau), right(tau)], axis=1)
    u = np.concatenate([u[-round(5.0 / dt) :], u])  # 5 s to settle, then one whole period
    t = dt * np.arange(u.shape[0])
    c_h, d_h, _ = lin.ride_height_rows()
    _, y, _ = lsim((lin.A[0], lin.B[0], c_h[0], d_h[0]), u, t)
    y = y[-round(period / dt) :]
    rms_td = np.sqrt(np.mean(y**2, axis=0))
    # the record's lines are a Riemann sum of the band integral (0.025 Hz apart) and lsim's
    # first-order hold at 1 kHz: they agree to ~1e-4 (a coherency of 1 instead: 15 % off)
    np.testing.assert_allclose(rms_td, rms_fd, rtol=1e-3)
    assert abs(rms_fd[0] / rms_fd[1] - 1) > 1e-3


def test_ground_contact_is_the_gaussian_tail_and_warns_per_corner(car):
    full = _asymmetric(car)
    speeds = np.array([100.0, 150.0]) * KPH
    base = analyze_full(full, (), speeds=speeds, coherence=0.3)
    rh = base.ride_height
    mean, rms = rh.mean[1, 0], rh.rms[1, 0]  # front left at 150 km/h, the lowest corner
    assert mean == rh.mean[1].min()
    # the clearance two standard deviations below the front-left mean
    gap = mean - 2.0 * rms
    moved = dataclasses.replace(full, car=dataclasses.replace(full.car, ground_clearance=gap))
    res = analyze_full(moved, (), speeds=speeds, coherence=0.3)
    out = res.ride_height
    np.testing.assert_allclose(out.rms, rh.rms, rtol=1e-12)  # the clearance moves no RMS
    assert out.ground_contact_probability[1, 0] == pytest.approx(0.022750131948179, rel=1e-9)
    z = (out.mean - gap) / out.rms
    tail = np.vectorize(lambda x: 0.5 * math.erfc(x / math.sqrt(2.0)))(z)
    np.testing.assert_allclose(out.ground_contact_probability, tail, rtol=1e-9)
    # a warning for each corner above 1 %, naming it, the speeds and the largest probability
    above = out.ground_contact_probability.max(axis=0) > 0.01
    assert above.tolist() == [True, True, False, False]  # the front corners only
    names = ("front left", "front right", "rear left", "rear right")
    warned = [w for w in res.warnings if "ground-contact probability" in w]
    expected = [n for n, a in zip(names, above, strict=True) if a]
    assert [w.split(" ground-contact")[0] for w in warned] == expected
    fl = warned[0]
    assert fl.startswith("front left ground-contact probability above 1% at 150 km/h")
    assert "up to 2.3% at 150 km/h" in fl and f"{gap * 1e3:.1f} mm ground clearance" in fl


def test_rms_at_a_circuit_top_speed_on_its_own_road(car):
    # the optimiser's route (one speed, a circuit's road) against the whole grid's statistics:
    # the analysis road itself, and class D (4x class C's level: 2x its RMS, exactly)
    full = _asymmetric(car)
    res = analyze_full(full, (), speeds=SPEEDS[1:], coherence=0.3)
    rms = full_ride_height_rms_at(res, [1, 3], [None, aeroride.iso8608("D")])
    np.testing.assert_allclose(rms[0], res.ride_height.rms[1], rtol=1e-12)
    np.testing.assert_allclose(rms[1], 2.0 * res.ride_height.rms[3], rtol=1e-9)
    df = res.to_dataframe()  # the per-speed table: contact loads, then the ride heights
    np.testing.assert_allclose(df["ride_height_rms_rear_right_mm"], 1e3 * res.ride_height.rms[:, 3])
    assert "contact_load_rms_front_left_N" in df and "ground_contact_probability_front_left" in df
    with pytest.raises(InputError, match="speed index outside"):
        full_ride_height_rms_at(res, [9])
    with pytest.raises(InputError, match="FullAnalysisResult"):
        full_ride_height_statistics(object())
    bare = dataclasses.replace(res.response, coherence=None)
    with pytest.raises(InputError, match="no left/right coherency"):
        full_ride_height_statistics(bare)
