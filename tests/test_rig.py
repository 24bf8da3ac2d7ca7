"""The virtual seven-post rig (issue 6): simulator, inputs, indexes, linear vs non-linear, CLI.

Reference values come from outside the simulator: the frequency-domain RMS and FRF of the linear
model (``aeroride.core.response``, and the FRF rebuilt here from M, C, K), scipy.signal.lsim of a
quarter car, the closed-form mechanical energy, the reference equations of motion
(``aeroride.core.model``).
"""

from __future__ import annotations

import dataclasses as dc
import json
import math
import tomllib
from importlib import resources

import numpy as np
import pytest
from scipy import signal

import aeroride as ar
from aeroride.core import rig
from aeroride.core import rig_indexes as ri
from aeroride.core.elements import _pchip
from aeroride.core.model import equations_of_motion
from aeroride.core.response import frf

KPH = 1 / 3.6


@pytest.fixture(scope="module")
def car():
    return ar.load_car()


def _linear(car, *, damping=True, aero=False):
    """The car without bump stops and (unless aero) with an aeromap of zero coefficients."""
    axles = {}
    for name in ("front", "rear"):
        ax = getattr(car, name)
        springs = tuple(
            dc.replace(e, bump_stop=None, damper_rate=e.damper_rate if damping else 0.0)
            for e in ax.springs
        )
        axles[name] = dc.replace(ax, springs=springs)
    out = dc.replace(car, **axles)
    if not aero:
        zero = dc.replace(
            car.aero, downforce=ar.Polynomial2(), balance=ar.Polynomial2(c0=0.5), pitch_moment=None
        )
        out = dc.replace(out, aero=zero)
    return out


@pytest.fixture(scope="module")
def linear_car(car):
    return _linear(car)


# --------------------------------------------------------------------------------------------
# The right-hand side and the equilibrium


@pytest.mark.parametrize("vector", [False, True])
def test_rhs_matches_model_equations(car, vector):
    """The fast right-hand side equals aeroride.core.model.equations_of_motion, bump stops,
    aeromap, induced angle and lift-off included."""
    v = 200 * KPH
    x0 = rig.equilibrium_state(car, v)
    rng = np.random.default_rng(7)
    scale = np.array([0.01, 0.005, 0.01, 0.01, 0.3, 0.1, 0.5, 0.5])
    for lift in (True, False):
        st = rig._Setup(qs=0.5 * car.aero.air_density * v**2, inv_v=1 / v, fa_const=(0.0, 0.0))
        rhs = rig._make_rhs(car, st, lift_off=lift, aero_on_road=False, vector=vector)
        x = x0 + rng.normal(size=(40, 8)) * scale
        road = rng.normal(size=(40, 2)) * 0.01
        droad = rng.normal(size=(40, 2)) * 0.3
        ddq = equations_of_motion(car, v, x[:, :4], x[:, 4:], road, droad, lift_off=lift)[0]
        if vector:
            got = np.array(rhs(*x.T, *road.T, *droad.T)).T
        else:
            got = np.array([rhs(*x[i], *road[i], *droad[i]) for i in range(40)])
        np.testing.assert_allclose(got, ddq, rtol=1e-10, atol=1e-8)


def test_starts_and_stays_in_equilibrium(car):
    """No input: the car sits still at the quasi-static state of the sweep."""
    v = 200 * KPH
    r = rig.simulate(car, v, rig.ZeroInput(duration=1.0))
    sw = ar.sweep(car, [v])
    np.testing.assert_allclose(
        r.ride_height, np.broadcast_to(sw.ride_height, (r.time.size, 2)), atol=1e-9
    )
    np.testing.assert_allclose(
        r.contact, np.broadcast_to(sw.contact_load, (r.time.size, 2)), atol=1e-4
    )


def test_batch_vectorised_equals_loop(car):
    speeds = np.array([120.0, 160.0, 200.0]) * KPH
    inputs = [
        rig.road_input(
            ar.iso8608("C"), s, car.wheelbase, duration=1.0, seed=1, band=(1.0, 60.0), warmup=0.2
        )
        for s in speeds
    ]
    a = rig.simulate_batch(car, speeds, inputs, vectorise=True)
    b = rig.simulate_batch(car, speeds, inputs, vectorise=False)
    for ra, rb in zip(a, b, strict=True):
        np.testing.assert_allclose(ra.state, rb.state, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(ra.contact, rb.contact, rtol=1e-9, atol=1e-6)


# --------------------------------------------------------------------------------------------
# Inputs


def test_road_input_spectrum_and_delay(car):
    """Deterministic amplitudes: the realisation's mean square is the PSD's band integral, and
    the rear post is the front one L/V later."""
    v = 150 * KPH
    road = ar.iso8608("C")
    inp = rig.road_input(road, v, car.wheelbase, duration=20.0, seed=4, warmup=0.0)
    f = np.linspace(0.1, 60.0, 200_001)
    var = np.trapezoid(road.temporal_psd(f, [v])[0], f)
    assert inp.rms == pytest.approx(math.sqrt(var), rel=1e-6)
    dt = 1e-3
    t = np.arange(20_000) * dt
    u, _ = inp.sample(t)
    assert np.std(u[:, 0]) == pytest.approx(inp.rms, rel=1e-6)
    lag = inp.delay
    u_shift, _ = inp.sample(t + lag)
    np.testing.assert_allclose(u_shift[:, 1], u[:, 0], atol=1e-9)
    # the rate is the derivative of the height (centred differences on a 0.1 ms grid)
    tf = np.arange(20_000) * 1e-4
    uf, duf = inp.sample(tf)
    np.testing.assert_allclose(
        np.gradient(uf[:, 0], 1e-4)[1:-1], duf[1:-1, 0], rtol=0, atol=1e-3 * np.abs(duf).max()
    )
    # a grid that is not a divisor of the period goes through the spline: same values
    t2 = np.linspace(0.0, 3.0, 7001)
    exact = np.array(
        [np.real(np.sum(inp.coef * np.exp(2j * np.pi * inp.freq * ti))) for ti in t2[:50]]
    )
    np.testing.assert_allclose(inp.sample(t2)[0][:50, 0], exact, atol=1e-6 * inp.rms)


def test_profile_input_is_the_profile(car):
    """A measured sine profile of wavelength 20 m becomes a 20 m wave at V, the rear L/V later."""
    x = np.arange(0.0, 2000.0, 0.05)
    z = 0.004 * np.sin(2 * np.pi * x / 20.0)
    v = 40.0
    inp = rig.profile_input(x, z, v, car.wheelbase, warmup=0.0, taper=0.0, detrend=False)
    t = np.arange(0.0, 10.0, 1e-3)
    u, _ = inp.sample(t)
    np.testing.assert_allclose(u[:, 0], 0.004 * np.sin(2 * np.pi * v * t / 20.0), atol=1e-6)
    np.testing.assert_allclose(
        u[:, 1], 0.004 * np.sin(2 * np.pi * (v * t - car.wheelbase) / 20.0), atol=1e-6
    )


def test_kerb_input_timing():
    k = rig.kerb_input(50.0, 2.5, height=0.03, ramp_length=0.25, t_strike=0.1)
    u, du = k.sample(np.array([0.1, 0.1025, 0.105, 0.15, 0.1525, 0.155, 1.0]))
    np.testing.assert_allclose(u[:, 0], [0, 0.015, 0.03, 0.03, 0.03, 0.03, 0.03], atol=1e-12)
    np.testing.assert_allclose(u[:, 1], [0, 0, 0, 0, 0.015, 0.03, 0.03], atol=1e-12)
    assert du[1, 0] == pytest.approx(0.03 / 0.005)


# --------------------------------------------------------------------------------------------
# Linear car against the frequency domain


def test_linear_car_random_road_rms_matches_frequency_domain(linear_car):
    """Time-domain contact-load RMS of the linear car = frequency-domain RMS over the same band,
    within the record's sampling error (and, with deterministic amplitudes, to 0.1 %)."""
    v = 200 * KPH
    cmp = rig.compare_linear(linear_car, [v], duration=20.0, scale=1e-2, seed=3)
    assert np.all(cmp.agrees)
    np.testing.assert_allclose(cmp.ratio, 1.0, atol=1e-3)
    assert cmp.lift_off_share.max() == 0.0
    # a Gaussian sample (random amplitudes too) agrees within three standard errors
    cmp_g = rig.compare_linear(
        linear_car, [v], duration=20.0, scale=1e-2, seed=5, amplitudes="rayleigh"
    )
    assert np.all(np.abs(cmp_g.ratio - 1) < 3 * cmp_g.sampling_error)
    assert 0.01 < cmp_g.sampling_error.min() < 0.2


def test_step_is_converged(car):
    """Halving the 1 ms step changes the contact-load RMS on class C by < 0.1 % (lift-off and
    bump stops active)."""
    v = 200 * KPH
    inp = rig.road_input(ar.iso8608("C"), v, car.wheelbase, duration=8.0, seed=2)
    a = rig.simulate(car, v, inp, step=1e-3)
    b = rig.simulate(car, v, inp, step=5e-4, output_step=1e-3)
    assert a.lift_off_share.max() > 0.02  # the non-linearities are exercised
    np.testing.assert_allclose(a.contact_rms, b.contact_rms, rtol=1e-3)


def _inphase_frf(lin, freq):
    """FRF per unit in-phase post input from M, C, K: (z_s, phi) and contact loads."""
    w = 2 * np.pi * freq
    z = -(w[:, None, None] ** 2) * lin.M[0] + 1j * w[:, None, None] * lin.C[0] + lin.K[0]
    rhs = (lin.B0[0] + 1j * w[:, None, None] * lin.B1[0]) @ np.ones(2)
    q = np.linalg.solve(z, rhs[..., None])[..., 0]
    return q


def test_sine_sweep_gain_matches_frf(linear_car):
    """The sweep estimate of the linear car equals its FRF (contact load and pitch)."""
    v = 150 * KPH
    sw_in = rig.SweepInput(f_start=0.5, f_end=30.0, sweep_time=30.0)
    r = rig.simulate(linear_car, v, sw_in)
    sr = ri.sweep_response(r)
    lin = ar.linearise(ar.sweep(linear_car, [v]))
    band = (sr.freq > 1.0) & (sr.freq < 25.0)
    f = sr.freq[band]
    h = frf(lin, f)[0].sum(axis=-1)  # in phase: front + rear inputs, (f, 2)
    np.testing.assert_allclose(np.abs(sr.contact[band]), np.abs(h), rtol=0.02)
    q = _inphase_frf(lin, f)
    np.testing.assert_allclose(
        np.abs(sr.pitch[band]), np.abs(q[:, 1]), rtol=0.03, atol=0.01 * np.abs(q[:, 1]).max()
    )


def test_symmetric_decoupled_car_has_no_heave_pitch_coupling(linear_car):
    """a = b, equal axles: an in-phase input excites no pitch."""
    c = dc.replace(linear_car, cg_to_front_axle=linear_car.wheelbase / 2, rear=linear_car.front)
    r = rig.simulate(c, 150 * KPH, rig.SweepInput(sweep_time=10.0))
    vals = ri.sweep_values(r)
    assert vals["heave_pitch_coupling"] < 1e-6
    r2 = rig.simulate(linear_car, 150 * KPH, rig.SweepInput(sweep_time=10.0))
    assert ri.sweep_values(r2)["heave_pitch_coupling"] > 0.05


def test_kerb_strike_matches_quarter_car_lsim(linear_car):
    """Dynamic index 1 decouples the axles: the front kerb response is that of the front
    quarter car (sprung mass m*b/L), by scipy.signal.lsim."""
    car = dc.replace(linear_car, pitch_inertia=linear_car.sprung_mass * linear_car.a * linear_car.b)
    assert car.dynamic_index == pytest.approx(1.0)
    v = 50.0
    k_in = rig.kerb_input(v, car.wheelbase, height=0.01, ramp_length=1.0, t_strike=0.1, settle=1.0)
    r = rig.simulate(car, v, k_in)
    mb = car.sprung_mass * car.b / car.wheelbase
    mw = car.front.unsprung_mass
    k, c, kt = car.front.wheel_rate, car.front.damping, car.front.tyre_rate
    # x = (z_b, z_w, dz_b, dz_w); u = road
    a = np.array(
        [
            [0, 0, 1, 0],
            [0, 0, 0, 1],
            [-k / mb, k / mb, -c / mb, c / mb],
            [k / mw, -(k + kt) / mw, c / mw, -c / mw],
        ]
    )
    b = np.array([[0], [0], [0], [kt / mw]])
    cc = np.array([[1, 0, 0, 0], [0, -kt, 0, 0]])
    d = np.array([[0], [kt]])
    _, y, _ = signal.lsim((a, b, cc, d), r.road[:, 0], r.time)
    body = r.state[:, 0] + car.a * r.state[:, 1]
    dfc = r.contact[:, 0] - r.equilibrium_contact[0]
    assert r.lift_off_share[0] == 0.0
    np.testing.assert_allclose(body, y[:, 0], atol=1e-4 * 0.01)
    np.testing.assert_allclose(dfc, y[:, 1], atol=1e-3 * np.abs(y[:, 1]).max())


def _axle_energy(axle, s):
    """Potential of the axle's suspension force increment, int_0^s dF_wheel (closed form)."""
    w = 0.0
    for e in axle.springs:
        w = w + 0.5 * e.wheel_rate * s**2
        if e.bump_stop is None:
            continue
        p, _, x_end, f_end, k_end = _pchip(e.bump_stop)
        prim = p.antiderivative()
        x = e.motion_ratio * s - e.bump_stop_gap
        xc = np.clip(x, 0.0, x_end)
        beyond = np.maximum(x - x_end, 0.0)
        # d/ds of count * int_0^x f = count * MR * f(x): the wheel force of the bump stops
        w = w + e.count * (prim(xc) + f_end * beyond + 0.5 * k_end * beyond**2)
    return w


def test_energy_is_conserved_without_damping(car):
    """No damping, no input, no aero: kinetic + spring + bump stop + tyre + gravity energy is
    constant (to RK4's truncation error), with the bump stops hit hard."""
    c = _linear(car, damping=False)
    c = dc.replace(
        c,
        front=dc.replace(
            car.front, springs=tuple(dc.replace(e, damper_rate=0.0) for e in car.front.springs)
        ),
        rear=dc.replace(
            car.rear, springs=tuple(dc.replace(e, damper_rate=0.0) for e in car.rear.springs)
        ),
    )
    x0 = np.array([-0.014, 0.003, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    r = rig.simulate(
        c,
        0.0,
        rig.ZeroInput(duration=5.0),
        initial=x0,
        step=2.5e-4,
        output_step=1e-3,
        lift_off=False,
    )
    assert r.wheel_travel[:, 1].max() * 0.47 > c.rear.springs[0].bump_stop_gap + 1e-3
    q, dq = r.state[:, :4], r.state[:, 4:]
    g = c.gravity
    masses = np.array([c.sprung_mass, c.pitch_inertia, c.front.unsprung_mass, c.rear.unsprung_mass])
    kin = 0.5 * (masses * dq**2).sum(axis=1)
    fs0 = np.array([c.sprung_mass * g * c.b, c.sprung_mass * g * c.a]) / c.wheelbase
    fc0 = np.array(c.static_axle_loads)
    kt = np.array([c.front.tyre_rate, c.rear.tyre_rate])
    s = r.wheel_travel
    pot = g * (
        c.sprung_mass * q[:, 0] + c.front.unsprung_mass * q[:, 2] + c.rear.unsprung_mass * q[:, 3]
    )
    pot = (
        pot + (fs0 * s).sum(axis=1) + _axle_energy(c.front, s[:, 0]) + _axle_energy(c.rear, s[:, 1])
    )
    pot = pot + (-fc0 * q[:, 2:] + 0.5 * kt * q[:, 2:] ** 2).sum(axis=1)
    e = kin + pot
    swing = kin.max()
    assert swing > 10.0  # J: a real oscillation
    assert np.abs(e - e[0]).max() < 1e-6 * swing


# --------------------------------------------------------------------------------------------
# Linear vs non-linear, indexes


def test_small_road_non_linear_agrees_class_c_parts(car):
    """The full non-linear F3 on a tiny road agrees with the linearised RMS within the record's
    sampling error; on class C the rear parts (bump stop) and the tyres leave the ground."""
    speeds = np.array([100.0, 200.0]) * KPH
    small = rig.compare_linear(car, speeds, duration=10.0, scale=1e-2)
    assert np.all(small.agrees)
    np.testing.assert_allclose(small.ratio, 1.0, atol=2e-3)
    full = rig.compare_linear(car, speeds[1:], duration=20.0)
    assert full.ratio[0, 1] > 1 + 3 * full.sampling_error[0, 1]
    assert full.any_lift_off_share[0] > 0.05
    assert not full.diverged.any()


def test_rig_test_indexes(car, tmp_path):
    rt = ri.rig_test(car, 200 * KPH, road_duration=10.0, sweep=rig.SweepInput(sweep_time=15.0))
    idx = rt.indexes
    assert set(idx.scores) == set(ri.SCORE_NAMES)
    assert all(np.isfinite(v) and v >= 0 for v in idx.scores.values())
    expected = sum(ri.DEFAULT_WEIGHTS[k] * s for k, s in idx.scores.items()) / sum(
        ri.DEFAULT_WEIGHTS.values()
    )
    assert idx.overall == pytest.approx(expected)
    # contact-load std of the road run is the wheel-load variation
    assert idx.values["wheel_load_variation_rear"] == pytest.approx(rt.road.contact[:, 1].std())
    # a softer rear tyre lowers the rear kerb peak load
    soft = dc.replace(car, rear=dc.replace(car.rear, tyre_rate=0.7 * car.rear.tyre_rate))
    rt2 = ri.rig_test(soft, 200 * KPH, inputs=("kerb",))
    assert rt2.indexes.values["kerb_peak_load_rear"] < idx.values["kerb_peak_load_rear"]
    assert ri.overall_index({"a": 1.0, "b": 3.0}, {"a": 1.0, "b": 0.0}) == 1.0


def test_tyre_energy_of_a_sine():
    """c_t * int (d deflection/dt)^2 over whole periods = c_t * (A w)^2 / 2 * T."""

    class _Fake:
        pass

    t = np.arange(0.0, 2.0, 1e-4)
    w = 2 * np.pi * 5
    fake = _Fake()
    fake.car = ar.load_car()
    fake.time = t
    fake.tyre_deflection_rate = np.column_stack([1e-3 * w * np.cos(w * t)] * 2)
    fake.tyre_deflection = np.column_stack([1e-3 * np.sin(w * t)] * 2)
    fake.wheel_travel = fake.tyre_deflection
    fake.contact = np.ones((t.size, 2))
    fake.road = np.zeros((t.size, 2))
    fake.ride_height = np.ones((t.size, 2))
    fake.clearance = fake.ride_height
    fake.lift_off_share = np.zeros(2)
    fake.equilibrium_ride_height = np.ones(2)
    v = ri.road_values(fake, tyre_damping=500.0)
    assert v["tyre_energy_front"] == pytest.approx(500.0 * (1e-3 * w) ** 2 / 2 * 2.0, rel=1e-3)
    assert v["tyre_energy"] == pytest.approx(2 * 500.0 * (1e-3 * w) ** 2 / 2, rel=1e-3)


def test_shipped_weights_file_matches_defaults():
    text = resources.files("aeroride").joinpath("data/rig_weights.toml").read_text()
    doc = tomllib.loads(text)
    assert doc["weights"] == ri.DEFAULT_WEIGHTS
    assert doc["references"] == ri.DEFAULT_REFERENCES


# --------------------------------------------------------------------------------------------
# Command line


def test_cli_kerb_writes_outputs(tmp_path):
    from aeroride.cli.main import main

    out = tmp_path / "rig"
    assert main(["rig", "--speed", "180 km/h", "--input", "kerb", "--out", str(out)]) == 0
    data = json.loads((out / "indexes.json").read_text())
    assert data["speed_kph"] == pytest.approx(180.0)
    assert "kerb_peak_load_front" in data["values"]
    header = (out / "kerb_time_history.csv").read_text().splitlines()[0]
    assert "contact_front_N" in header
    assert (out / "kerb_time_history.png").stat().st_size > 10_000


def test_cli_compare_linear_writes_plot(tmp_path):
    from aeroride.cli.main import main

    args = ["rig", "--compare-linear", "--speeds", "100,200", "--duration", "5", "--out"]
    assert main([*args, str(tmp_path)]) == 0
    rows = (tmp_path / "compare_linear.csv").read_text().splitlines()
    assert len(rows) == 3 and rows[0].startswith("speed_kph,rms_rig_front_N")
    small = [float(x) for x in rows[2].split(",")[-2:]]
    np.testing.assert_allclose(small, 1.0, atol=2e-3)
    assert (tmp_path / "compare_linear.png").stat().st_size > 10_000
    assert not (tmp_path / "indexes.json").exists()


def test_cli_error_is_one_line(capsys):
    from aeroride.cli.main import main

    assert main(["rig", "--speed", "fast", "--input", "kerb", "--out", "x"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("aeroride: error:")
