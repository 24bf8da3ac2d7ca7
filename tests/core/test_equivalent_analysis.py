"""Non-linear dampers in the car and the equivalent-linearisation analysis mode.

References from outside the code:

- a damper given as a two-point dyno table through the origin is the linear damper of its slope
  (F = c*v), so every number of the analysis must equal the ``damper_rate`` car's;
- the Gaussian equivalent of a smooth element tends to its tangent as the motion goes to zero
  (Roberts & Spanos 1990, ch. 5), and the equivalent rate of a kinked damper to the mean of its
  two slopes, so on a road a million times smoother than ISO class A the two modes agree;
- the motion outputs (travel, its velocity, tyre deflection) are checked against a second route,
  the direct solve of ``(-w^2 M + jw C + K) q = B0 u + jw B1 u`` (the rates as jw times the
  displacements);
- a Monte Carlo time simulation of the quarter car written here (fourth-order Runge-Kutta, or
  the exact stepping of the linear system; random-phase road from the same PSD, seeded)
  checks the RMS of the equivalent model.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

import aeroride as ar
from aeroride.core._kernel import EIG_INVERSE
from aeroride.core.analysis import analyze
from aeroride.core.car import Aero, Axle, Car, Polynomial2, SpringElement
from aeroride.core.dampers import DamperBranch, DynoTable, KneeDamper, LinearDamper
from aeroride.core.linear import MOTION_OUTPUTS
from aeroride.core.response import motion_frf
from aeroride.core.road import Road
from aeroride.errors import InputError
from aeroride.io import load_car

# the pre-retune example car, frozen (tests/data/golden): the values these tests were written on
GOLDEN_CAR = Path(__file__).resolve().parents[1] / "data" / "golden" / "f3.toml"


@pytest.fixture(scope="module")
def frozen_car():
    return load_car(GOLDEN_CAR)


SPEEDS = np.array([0.0, 40.0, 100.0, 160.0, 220.0]) / 3.6


def with_damper(car: Car, damper) -> Car:
    """The car with every corner damper replaced by ``damper`` (damper_rate 0)."""

    def axle(a: Axle) -> Axle:
        e = dataclasses.replace(a.springs[0], damper_rate=0.0, damper=damper)
        return dataclasses.replace(a, springs=(e, *a.springs[1:]))

    return dataclasses.replace(car, front=axle(car.front), rear=axle(car.rear))


def linear_rate_car(car: Car, rate: float) -> Car:
    def axle(a: Axle) -> Axle:
        e = dataclasses.replace(a.springs[0], damper_rate=rate)
        return dataclasses.replace(a, springs=(e, *a.springs[1:]))

    return dataclasses.replace(car, front=axle(car.front), rear=axle(car.rear))


@pytest.mark.parametrize("mode", ["tangent", "equivalent"])
def test_two_point_dyno_table_reproduces_damper_rate(frozen_car, mode):
    # F = 4000 N*s/m * v through (-0.3, -1200) and (0.3, 1200): the linear damper exactly
    dyno = with_damper(frozen_car, DynoTable((-0.3, 0.3), (-1200.0, 1200.0)))
    linear = linear_rate_car(frozen_car, 4000.0)
    a = analyze(dyno, ar.seed_circuits(), linearisation=mode)
    b = analyze(linear, ar.seed_circuits(), linearisation=mode)
    assert_allclose(a.response.rms, b.response.rms, rtol=1e-12)
    assert_allclose(a.rhpi.index, b.rhpi.index, rtol=1e-12)
    assert_allclose(a.modes.frequency, b.modes.frequency, rtol=1e-12)
    assert_allclose(a.liftoff_probability, b.liftoff_probability, rtol=1e-10, atol=1e-15)
    assert_allclose(a.bump_stop_probability, b.bump_stop_probability, rtol=1e-10, atol=1e-15)


def test_tangent_rate_of_a_knee_damper_is_the_mean_of_its_sides(frozen_car):
    # bump 6000 and rebound 10000 N*s/m below the knee: the tangent at 0 m/s is 8000, and the
    # wheel damping of two corners through MR 0.75 is 2 * 0.75^2 * 8000 = 9000 N*s/m
    knee = KneeDamper(
        DamperBranch((6000.0, 2000.0), (0.05,)), DamperBranch((10000.0, 3000.0), (0.05,))
    )
    car = with_damper(frozen_car, knee)
    assert car.front.damping == pytest.approx(9000.0, rel=1e-14)
    a = analyze(car, speeds=SPEEDS)
    b = analyze(linear_rate_car(frozen_car, 8000.0), speeds=SPEEDS)
    assert_allclose(a.response.rms, b.response.rms, rtol=1e-12)


def test_equivalent_equals_tangent_on_a_tiny_road(frozen_car):
    # a road 1e-12 of class C: RMS travels of nanometres, no bump-stop contact, no lift-off;
    # the equivalent rates are the tangent ones to O(sigma^2), the dampers' to the mean slopes
    knee = KneeDamper(
        DamperBranch((6000.0, 2000.0), (0.05,)), DamperBranch((10000.0, 3000.0), (0.05,))
    )
    car = with_damper(frozen_car, knee)
    road = Road(256e-6 * 1e-12, name="tiny")
    speeds = np.array([0.0, 20.0, 40.0, 60.0]) / 3.6  # below the quasi-static bump-stop contact
    t = analyze(car, speeds=speeds, road=road)
    e = analyze(car, speeds=speeds, road=road, linearisation="equivalent")
    assert e.linearisation == "equivalent" and t.linearisation == "tangent"
    assert np.all(e.equivalent.converged)
    assert_allclose(e.response.rms, t.response.rms, rtol=1e-6)
    tangent_damping = [car.front.damping, car.rear.damping]  # 9000 at the front (MR 0.75)
    assert_allclose(e.equivalent.damper_rate[1:], np.tile(tangent_damping, (3, 1)), rtol=1e-6)
    assert np.all(e.liftoff_probability < 1e-12) and np.all(e.bump_stop_probability < 1e-12)


def test_equivalent_mode_on_the_example_car(frozen_car):
    # the example car on ISO class C: the front tyre lifts off, the rear reaches its bump stop
    t = analyze(frozen_car, speeds=SPEEDS)
    e = analyze(frozen_car, speeds=SPEEDS, linearisation="equivalent")
    eq = e.equivalent
    assert np.all(eq.converged) and eq.iterations.max() <= 20
    moving = SPEEDS > 0
    # lift-off: the equivalent tyre k*P(contact) is softer, the unclipped mean load lower
    kt = [frozen_car.front.tyre_rate, frozen_car.rear.tyre_rate]
    assert np.all(eq.tyre_rate[moving] < kt)
    assert np.all(eq.unclipped_load[moving] < e.sweep.contact_load[moving])
    assert np.all(e.liftoff_probability[moving] >= t.liftoff_probability[moving])
    # a bump stop acts before the mean travel reaches it: where the quasi-static travel is below
    # the stop, the equivalent rate is stiffer than the tangent (on the stop the mean moves off
    # it, the rectification, and the average can be softer than the tangent there)
    off = moving[:, None] & ~e.sweep.bump_stop_contact
    assert off.sum() >= 4
    assert np.all(eq.wheel_rate[off] >= e.sweep.axle_rate[off] * (1 - 1e-9))
    # rectification: on a rough road the car rides higher than its quasi-static point
    assert np.all(eq.travel_shift[moving] < 0.0)
    # the fixed point: the equivalent model's own RMS travels are the ones its rates came from
    assert_allclose(e.response.travel_rms[moving], eq.travel_rms[moving], rtol=3e-3)
    assert any("equivalent model" in w for w in e.warnings)
    # the final model takes the eigen-decompositions of the fixed point's last models: they
    # must be its own (LAPACK on its state matrices again)
    lam, vec = np.linalg.eig(e.linear.A)
    assert_allclose(e.linear.eig[0], lam, rtol=1e-12, atol=0.0)
    assert_allclose(e.linear.eig[1], vec, rtol=1e-12, atol=1e-15)
    ok, inv = e.linear.cached(
        EIG_INVERSE, lambda: (np.ones(vec.shape[0], bool), np.linalg.inv(vec))
    )
    assert ok.all()
    assert_allclose(inv @ vec, np.broadcast_to(np.eye(vec.shape[1]), vec.shape), atol=1e-9)


def test_linearisation_argument_checked(frozen_car):
    with pytest.raises(InputError, match="linearisation"):
        analyze(frozen_car, speeds=SPEEDS, linearisation="secant")


def test_motion_outputs_against_direct_solve(example_linear):
    lin = example_linear
    freq = np.linspace(0.3, 40.0, 37)
    got = motion_frf(lin, freq)
    omega = 2 * np.pi * freq
    jw = 1j * omega[None, :, None, None]
    z = -(omega[None, :, None, None] ** 2) * lin.M[:, None] + jw * lin.C[:, None] + lin.K[:, None]
    q = np.linalg.solve(z, lin.B0[:, None] + jw * lin.B1[:, None])  # (n, f, 4, 2)
    a, b = lin.sweep.car.a, lin.sweep.car.b
    travel = np.stack(
        [
            q[..., 2, :] - q[..., 0, :] - a * q[..., 1, :],
            q[..., 3, :] - q[..., 0, :] + b * q[..., 1, :],
        ],
        axis=2,
    )
    road = np.broadcast_to(np.eye(2), travel.shape)
    deflection = road - q[..., 2:4, :]
    want = np.concatenate([travel, jw * travel, deflection, jw * deflection], axis=2)
    assert len(MOTION_OUTPUTS) == 8
    assert_allclose(got, want, rtol=1e-8, atol=1e-12 * np.abs(want).max())


# --------------------------------------------------------------------------------------------
# Monte Carlo of a quarter car with a digressive damper

MS, LB, CG = 400.0, 2.8, 1.4  # sprung mass [kg], wheelbase [m], CG to front axle [m]
MU, KT, KS = 30.0, 250e3, 40e3  # unsprung [kg], tyre and wheel rate [N/m] per axle
V_MC, BAND = 20.0, (0.5, 30.0)  # [m/s], [Hz]


def quarter_car(damper) -> Car:
    """A half car whose axles are independent quarter cars: I = m*a*b, no aero, MR 1."""
    aero = Aero(1.0, 1.2, 0.05, 0.05, Polynomial2(0.0), balance=Polynomial2(0.5))
    ax = Axle(MU, KT, 0.05, (SpringElement(KS, 1.0, count=1, damper=damper),))
    return Car("quarter", MS, MS * CG * (LB - CG), LB, CG, ax, ax, aero)


def monte_carlo(damper, road, realisations: int, duration: float, seed: int = 1):
    """RMS travel velocity and contact load of the front quarter car, per realisation.

    The road is a random-phase sum over the FFT frequencies of the band with the road's
    temporal PSD (one-sided G: variance sum G df), sampled every 1/512 s and interpolated
    linearly; a fixed-step fourth-order Runge-Kutta integrates all realisations at once, or,
    for a linear damper, the exact first-order-hold stepping of the linear system (the same
    road, no integration error).
    """
    m1 = MS * (LB - CG) / LB
    dt = 1.0 / 512
    nt = int(duration / dt)
    f = np.fft.rfftfreq(nt, dt)
    inside = (f >= BAND[0]) & (f <= BAND[1])
    g = np.zeros(f.size)
    g[inside] = road.temporal_psd(f[inside], [V_MC])[0]
    rng = np.random.default_rng(seed)
    shape = (f.size, realisations)
    spec = np.sqrt(g * (f[1] - f[0]) / 4)[:, None] * (
        rng.standard_normal(shape) + 1j * rng.standard_normal(shape)
    )
    u = np.fft.irfft(spec, n=nt, axis=0) * nt  # (nt, realisations)
    r = realisations
    if isinstance(damper, LinearDamper):
        return _statistics(u, _exact_linear(damper.coefficient, u, dt, m1), dt)

    def rhs(y, road):
        zs, zu, vs, vu = y
        fs = KS * (zu - zs) + damper.force(vu - vs)
        return np.stack([vs, vu, fs / m1, (KT * (road - zu) - fs) / MU])

    # classical fourth-order Runge-Kutta at the road's sample step, the road linear between
    # samples (its mid-step value the mean of two samples): local error (w dt)^5/120 ~ 2e-6 at
    # the 14 Hz wheel-hop mode
    y = np.zeros((4, r))
    out = np.empty((4, r, nt - 2))
    for i in range(nt - 2):
        out[:, :, i] = y
        mid = 0.5 * (u[i] + u[i + 1])
        k1 = rhs(y, u[i])
        k2 = rhs(y + 0.5 * dt * k1, mid)
        k3 = rhs(y + 0.5 * dt * k2, mid)
        k4 = rhs(y + dt * k3, u[i + 1])
        y = y + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return _statistics(u, out, dt)


def _statistics(u, y, dt):
    """RMS travel velocity and contact load per realisation, the first 3 s dropped."""
    k = np.flatnonzero(np.arange(y.shape[-1]) * dt > 3.0)
    y = y[..., k]
    velocity = np.sqrt(np.mean((y[3] - y[2]) ** 2, axis=1))
    load = np.sqrt(np.mean((KT * (u[k].T - y[1])) ** 2, axis=1))
    return velocity, load


def _exact_linear(c, u, dt, m1):
    """The linear quarter car stepped exactly for a road linear between samples (first-order
    hold: the matrix exponential of the system augmented with the input and its slope), all
    realisations at once: states (4, realisations, samples)."""
    from scipy.linalg import expm

    a = np.array(
        [
            [0, 0, 1, 0],
            [0, 0, 0, 1],
            [-KS / m1, KS / m1, -c / m1, c / m1],
            [KS / MU, -(KS + KT) / MU, c / MU, -c / MU],
        ]
    )
    b = np.array([0.0, 0.0, 0.0, KT / MU])
    big = np.zeros((6, 6))
    big[:4, :4], big[:4, 4], big[4, 5] = a * dt, b * dt, 1.0
    e = expm(big)
    phi, g1, g2 = e[:4, :4], e[:4, 4] - e[:4, 5], e[:4, 5]
    nt = u.shape[0] - 2
    x = np.zeros((4, u.shape[1]))
    out = np.empty((4, u.shape[1], nt))
    for i in range(nt):
        out[:, :, i] = x
        x = phi @ x + np.outer(g1, u[i]) + np.outer(g2, u[i + 1])
    return out


def mean_and_error(samples):
    return samples.mean(), samples.std(ddof=1) / np.sqrt(samples.size)


def test_quarter_car_linear_damper_against_monte_carlo():
    # the harness itself: with a linear damper the analysis is exact, so MC agrees to 3 SE
    damper = LinearDamper(3000.0)
    road = ar.iso8608("B")
    res = analyze(
        quarter_car(damper), speeds=[V_MC], road=road, band=BAND, linearisation="equivalent"
    )
    velocity, load = monte_carlo(damper, road, realisations=16, duration=20.0)
    for mc, model in (
        (velocity, res.equivalent.travel_velocity_rms[0, 0]),
        (load, res.response.rms[0, 0]),
    ):
        mean, se = mean_and_error(mc)
        assert abs(mean - model) <= 3 * se, (mean, se, model)


@pytest.mark.slow
def test_quarter_car_digressive_damper_against_monte_carlo():
    # bump 3000 -> 750 N*s/m, rebound 4500 -> 1125 N*s/m beyond 0.1 m/s: the travel velocity
    # (RMS about 0.11 m/s) spends much of its time past the knee. The Gaussian closure of the
    # equivalent model is not exact for the non-Gaussian response it causes: it is held to the
    # sampling error plus 5 % on the velocity and 3 % on the load (the accuracy the equivalent
    # model is built for), while the tangent model (8000 N*s/m... its low-speed rates) misses
    # by far more.
    damper = KneeDamper(
        DamperBranch((3000.0, 750.0), (0.1,)), DamperBranch((4500.0, 1125.0), (0.1,))
    )
    road = ar.iso8608("B")
    car = quarter_car(damper)
    eq = analyze(car, speeds=[V_MC], road=road, band=BAND, linearisation="equivalent")
    tg = analyze(car, speeds=[V_MC], road=road, band=BAND)
    assert eq.liftoff_probability[0, 0] < 1e-6  # no lift-off in the simulation either
    velocity, load = monte_carlo(damper, road, realisations=16, duration=20.0)
    cases = (
        (
            velocity,
            eq.equivalent.travel_velocity_rms[0, 0],
            tg.response.travel_velocity_rms[0, 0],
            0.05,
        ),
        (load, eq.response.rms[0, 0], tg.response.rms[0, 0], 0.03),
    )
    for mc, model, tangent, closure in cases:
        mean, se = mean_and_error(mc)
        assert abs(model / mean - 1) <= closure + 3 * se / mean, (mean, se, model)
        assert abs(tangent / mean - 1) > 2 * abs(model / mean - 1), (mean, tangent, model)
    # the non-Gaussian damper closures (options): the Gaussian velocity (4.5 % low) and the
    # Maxwell density's heavy tails (its overdamped limit, 6 % high) bracket the simulated
    # velocity RMS; the drag density is within 2.2 % of it, closer than the Gaussian. None of
    # them brings the contact load closer (all 1.8-3.2 % low), as on the rig
    from aeroride.core import equivalent as equiv_module

    got = {}
    for name in ("maxwell", "drag"):
        monkey = pytest.MonkeyPatch()
        monkey.setattr(equiv_module, "DAMPER_CLOSURE", name)
        r = analyze(car, speeds=[V_MC], road=road, band=BAND, linearisation="equivalent")
        monkey.undo()
        got[name] = (r.equivalent.travel_velocity_rms[0, 0], r.response.rms[0, 0])
    v_mc, se = mean_and_error(velocity)
    v_gauss = eq.equivalent.travel_velocity_rms[0, 0]
    assert v_gauss < v_mc - se and got["maxwell"][0] > v_mc + se
    assert abs(got["drag"][0] / v_mc - 1) < abs(v_gauss / v_mc - 1)
    assert abs(got["drag"][0] / v_mc - 1) < 0.03 + 3 * se / v_mc
    l_mc, _ = mean_and_error(load)
    for name in got:
        assert abs(got[name][1] / l_mc - 1) >= abs(eq.response.rms[0, 0] / l_mc - 1) - 1e-3


def test_equations_of_motion_use_the_damper_curve(frozen_car):
    # at a wheel velocity of 0.2 m/s the shaft moves 0.75 * 0.2 = 0.15 m/s: a knee damper gives
    # 6000 * 0.05 + 2000 * 0.10 = 500 N per corner, 2 * 0.75 * 500 = 750 N at the front wheel
    from aeroride.core.model import equations_of_motion

    knee = KneeDamper(
        DamperBranch((6000.0, 2000.0), (0.05,)), DamperBranch((10000.0, 3000.0), (0.05,))
    )
    car = with_damper(frozen_car, knee)
    q = np.zeros(4)
    dq = np.array([0.0, 0.0, 0.2, 0.0])  # front wheel up: travel velocity +0.2 m/s (bump)
    _, _, fs, _ = equations_of_motion(car, 0.0, q, dq, np.zeros(2), np.zeros(2))
    _, _, fs0, _ = equations_of_motion(car, 0.0, q, np.zeros(4), np.zeros(2), np.zeros(2))
    assert fs[0] - fs0[0] == pytest.approx(750.0, rel=1e-12)


def test_cli_linearisation_and_json_keys(tmp_path, capsys):
    import json

    from aeroride.cli.main import main

    out = tmp_path / "eq.json"
    main(["analyze", "--linearisation", "equivalent", "--speeds", "0:250:50", "--json", str(out)])
    text = capsys.readouterr().out
    assert "equivalent linearisation" in text and "lift-off" in text
    data = json.loads(out.read_text())
    assert data["linearisation"] == "equivalent"
    for key in ("liftoff_probability", "bump_stop_probability"):
        assert set(data[key]) == {"front", "rear"} and len(data[key]["front"]) == 6
        assert all(0.0 <= p <= 1.0 for p in data[key]["front"])
    assert data["liftoff_probability"]["front"][0] == 0.0  # at rest
    assert "contact_load_rms_N" in data and "lift_off_risk" in data


def test_equivalent_mode_same_without_the_compiled_kernel(frozen_car, monkeypatch):
    # the numpy chain (single precision) is the second route of the iteration's statistics
    a = analyze(frozen_car, speeds=SPEEDS, linearisation="equivalent")
    monkeypatch.setenv("AERORIDE_KERNEL", "numpy")
    b = analyze(frozen_car, speeds=SPEEDS, linearisation="equivalent")
    assert_allclose(a.response.rms, b.response.rms, rtol=1e-5)
    assert_allclose(a.equivalent.travel_rms, b.equivalent.travel_rms, rtol=1e-5)


def test_bump_stop_hysteresis_in_equivalent_mode(frozen_car):
    # an unloading curve at half the loading force: the loop width D = F/2; where the rear
    # travel reaches its bump stop the loop adds viscous damping E[D]/(sqrt(2 pi) sigma_v) and
    # the elastic (mid) curve is softer than the loading one
    from aeroride.core.dampers import HysteresisLoop

    def with_loop(a: Axle) -> Axle:
        e = a.springs[0]
        stop = e.bump_stop
        loop = HysteresisLoop(stop.travel, stop.force, tuple(0.5 * f for f in stop.force))
        return dataclasses.replace(a, springs=(dataclasses.replace(e, hysteresis=loop),))

    car = dataclasses.replace(frozen_car, rear=with_loop(frozen_car.rear))
    plain = analyze(frozen_car, speeds=SPEEDS, linearisation="equivalent").equivalent
    loop = analyze(car, speeds=SPEEDS, linearisation="equivalent").equivalent
    contact = loop.bump_stop_probability[:, 1] > 0.05
    assert contact.any()
    assert np.all(loop.hysteresis_damping[contact, 1] > 0)
    assert np.all(loop.hysteresis_damping[:, 0] == 0)  # no loop at the front
    assert np.all(loop.wheel_rate[contact, 1] < plain.wheel_rate[contact, 1])
    # tangent mode ignores the loop: the seed's numbers
    t0 = analyze(frozen_car, speeds=SPEEDS)
    t1 = analyze(car, speeds=SPEEDS)
    assert_allclose(t1.response.rms, t0.response.rms, rtol=1e-12)


def test_a_speed_that_does_not_converge_is_named_and_left_without_rms(frozen_car):
    from aeroride.core.analysis import _equivalent_response, equivalent_linearisation

    res = analyze(frozen_car, speeds=SPEEDS)
    eq = equivalent_linearisation(res.response, max_iter=1)  # one evaluation: not converged
    failed = eq.included & ~eq.converged
    assert failed.any() and not failed[0]
    resp = _equivalent_response(res.response, eq)
    assert not resp.valid[failed].any() and np.all(np.isnan(resp.rms[failed]))
    message = [w for w in resp.warnings if "did not converge" in w]
    assert message and f"{SPEEDS[failed][0] * 3.6:.0f}" in message[0]


# --------------------------------------------------------------------------------------------
# the mean state: the Gaussian mean forces in equilibrium


def test_mean_state_balances_the_gaussian_mean_forces_monte_carlo(frozen_car):
    # Second route: Monte Carlo of the same Gaussians through the exact element functions (the
    # sweep's axle_force, the damper curves at the wheel, the aeromap itself, max(0, L) for the
    # tyre). At the equivalent model's mean state, per axle: E[spring + bump stop] + E[damper]
    # = E[aero load] (the mean equilibrium), the clipped tyre load carries the mean contact
    # load, and the reported mean downforce is E[q*S*CzX(H)] over the ride-height Gaussian.
    from aeroride.core.elements import axle_force

    car = frozen_car
    speeds = np.array([90.0, 210.0]) / 3.6  # below and on the rear bump stop
    eq = analyze(car, road=ar.iso8608("B"), speeds=speeds, linearisation="equivalent").equivalent
    assert np.all(eq.converged) and np.all(eq.mean_level == 2)
    rng = np.random.default_rng(7)
    n = 250_000
    qs = 0.5 * car.aero.air_density * car.aero.reference_area * speeds**2
    for i in range(speeds.size):
        h = rng.multivariate_normal(eq.mean_ride_height[i], eq.ride_height_cov[i], size=n)
        czf, czr, _, _ = car.aero.axle_coefficients(h[:, 0], h[:, 1])
        aero = qs[i] * np.stack([czf, czr], axis=1)
        # the quadrature is exact for the polynomial map: MC agrees to its sampling error
        se = aero.std(axis=0) / np.sqrt(n)
        assert np.all(np.abs(aero.mean(axis=0) - eq.mean_downforce[i]) < 4 * se + 1e-9)
        for k, axle in enumerate((car.front, car.rear)):
            s = rng.normal(eq.mean_travel[i, k], eq.travel_rms[i, k], n)
            v = rng.normal(0.0, eq.travel_velocity_rms[i, k], n)
            spring = axle_force(axle, s)[0]
            damper = sum(
                e.count * e.motion_ratio * e.damper_curve.force(e.motion_ratio * v)
                for e in axle.springs
            )
            total = spring + damper
            err = total.std() / np.sqrt(n)
            assert abs(total.mean() - eq.mean_downforce[i, k]) < 4 * err + 1e-6 * aero.std()
            load = rng.normal(eq.unclipped_load[i, k], eq.unclipped_load_rms[i, k], n)
            clipped = np.maximum(load, 0.0)
            err = clipped.std() / np.sqrt(n)
            assert abs(clipped.mean() - eq.mean_contact_load[i, k]) < 4 * err
            assert clipped.std() == pytest.approx(eq.contact_load_rms[i, k], rel=6e-3)


def test_mean_state_moves_off_the_bump_stop(frozen_car):
    # the rectification the rig shows (docs/validation.md): on a rough road the car rides
    # higher than its quasi-static point, most at the rear on its stop; the bump-stop contact
    # probability is taken about the mean travel
    speeds = np.array([110.0, 210.0]) / 3.6
    eq = analyze(
        frozen_car, road=ar.iso8608("B"), speeds=speeds, linearisation="equivalent"
    ).equivalent
    shift = eq.travel_shift
    assert np.all(shift < 0.0) and np.all(shift[1] < shift[0])
    gap = [frozen_car.front.bump_stop_gap, frozen_car.rear.bump_stop_gap]
    from aeroride.core.equivalent import exceedance_probability

    assert_allclose(
        eq.bump_stop_probability, exceedance_probability(eq.mean_travel, eq.travel_rms, gap)
    )


def linear_car(car: Car) -> Car:
    """The car with every element linear: no bump stops, linear dampers (their rate at 0 m/s),
    a downforce linear in the ride heights and a constant balance."""

    def axle(a: Axle) -> Axle:
        springs = tuple(
            dataclasses.replace(e, bump_stop=None, damper=None, damper_rate=e.tangent_damper_rate)
            for e in a.springs
        )
        return dataclasses.replace(a, springs=springs)

    d = car.aero.downforce
    aero = dataclasses.replace(
        car.aero,
        downforce=Polynomial2(d.c0, d.f, d.r),
        balance=Polynomial2(0.41),
        pitch_moment=None,
    )
    return dataclasses.replace(car, front=axle(car.front), rear=axle(car.rear), aero=aero)


def test_equivalent_equals_tangent_when_every_element_is_linear(frozen_car):
    # E[F(X)] = F(E[X]) and E[F'] = F' for a linear F: on a real road (class A, 50-210 km/h,
    # travels of millimetres), with no bump stop, linear dampers, a linear aeromap and no
    # lift-off (P below 1e-6), the equivalent model is the tangent one, mean state included
    car = linear_car(frozen_car)
    speeds = np.array([50.0, 130.0, 210.0]) / 3.6
    t = analyze(car, speeds=speeds, road=ar.iso8608("A"))
    e = analyze(car, speeds=speeds, road=ar.iso8608("A"), linearisation="equivalent")
    assert np.all(t.liftoff_probability < 1e-6) and np.all(e.liftoff_probability < 1e-6)
    assert_allclose(e.response.rms, t.response.rms, rtol=1e-6)
    assert np.abs(e.equivalent.travel_shift).max() < 1e-9
    assert_allclose(e.equivalent.mean_downforce, t.sweep.axle_downforce, rtol=1e-9)
    assert_allclose(e.equivalent.wheel_rate, t.sweep.axle_rate, rtol=1e-12)


@pytest.mark.parametrize("datum", ["mean plane", "road"])
def test_equivalent_model_with_the_tangent_state_is_the_tangent_model(example_car, datum):
    # the equivalent model's assembly (the sweep shifted to the mean state, the aero stiffness
    # replaced in the first-order form) at the quasi-static state and tangent rates is
    # linearise's model; with another aero stiffness its A and B are linearise's first-order
    # form of the changed K, C and B0 (a second route: linear._first_order)
    from aeroride.core.analysis import _tangent_mean, _tangent_rates, equivalent_model
    from aeroride.core.linear import _first_order

    car = dataclasses.replace(example_car, aero=dataclasses.replace(example_car.aero, datum=datum))
    sw = ar.sweep(car, SPEEDS)
    lin = ar.linearise(sw)
    rates, mean = _tangent_rates(sw), _tangent_mean(sw)
    eq = equivalent_model(sw, rates, mean)
    for name in ("K", "C", "B0", "A", "B", "Cs", "Ds", "E", "Cm", "Dm"):
        assert_allclose(getattr(eq, name), getattr(lin, name), rtol=1e-12, atol=1e-9)
    mean["slope"] = mean["slope"] * 1.7 + 2e4
    eq = equivalent_model(sw, rates, mean)
    kt, ct = rates["kt"], rates["ct"]
    a_mat, b_mat, *_ = _first_order(eq.M, eq.C, eq.K, eq.B0, eq.B1, kt, ct)
    assert_allclose(eq.A, a_mat, rtol=1e-12, atol=1e-9 * np.abs(a_mat).max())
    assert_allclose(eq.B, b_mat, rtol=1e-12, atol=1e-9 * np.abs(b_mat).max())
    assert not np.allclose(eq.K, lin.K)
    # the fixed point's direct assembly (no aeromap evaluation, no first-order increments) is
    # the same model, with other rates too
    from aeroride.core.analysis import _assembled_model

    rates = {k: v * (1.0 + 0.3 * (k in ("k", "c", "kt"))) for k, v in rates.items()}
    rows = np.arange(1, SPEEDS.size)
    eq = equivalent_model(sw, rates, mean, rows=rows)
    direct = _assembled_model(sw, rates, mean, rows)
    for name in ("K", "C", "B0", "B1", "A", "B", "Cs", "Ds", "E", "Cm", "Dm", "Em", "tau"):
        x = getattr(eq, name)
        assert_allclose(getattr(direct, name), x, rtol=1e-12, atol=1e-12 * np.abs(x).max())
