"""Rig runs against references from outside the simulator.

References: the quasi-static sweep (the start state), scipy.signal.lsim of a quarter car, the FRF
rebuilt from M, C, K of the linearisation, the closed-form mechanical energy with the PCHIP
antiderivative of the bump-stop tables.
"""

from __future__ import annotations

import dataclasses as dc
from pathlib import Path

import numpy as np
import pytest
from rig_cars import linear_variant

import aeroride as ar
from aeroride.core import rig
from aeroride.core import rig_indexes as ri
from aeroride.core.elements import _pchip
from aeroride.core.response import frf

# the pre-retune example car, frozen (tests/data/golden): the values these tests were written on
GOLDEN_CAR = Path(__file__).resolve().parents[1] / "data" / "golden" / "f3.toml"

KPH = 1 / 3.6


@pytest.fixture(scope="module")
def car():
    return ar.load_car(GOLDEN_CAR)


@pytest.fixture(scope="module")
def linear_car(car):
    return linear_variant(car)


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
    from scipy import signal  # here: the only test of this file that needs it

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
    c = linear_variant(car, damping=False)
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
