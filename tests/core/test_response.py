"""Contact-load frequency response and RMS by independent routes."""

import numpy as np
import pytest
from conftest import KPH, make_car, no_aero
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import quad_vec, simpson, trapezoid

import aeroride as ar
from aeroride.core.car import Polynomial2
from aeroride.core.response import delayed_sum, frf, frf_direct
from aeroride.core.road import ISO_8608_LEVELS
from aeroride.errors import InputError

FREQ = np.geomspace(0.1, 60.0, 400)  # [Hz]


def _rel_err(actual, expected):
    return float(np.abs(actual - expected).max() / np.abs(expected).max())


@pytest.mark.parametrize("v_kph", [5, 100, 160, 230])
def test_frf_equals_python_control_with_the_delay_by_hand(example_linear, v_kph):
    import control  # python-control loads only for the tests that use it

    lin = example_linear
    i = int(np.flatnonzero(np.isclose(lin.speed_kph, v_kph))[0])
    omega = 2 * np.pi * FREQ
    ref = control.frequency_response(lin.to_control(i), omega).complex  # (2 out, 2 in, f)
    tau = lin.tau[i]
    assert tau == pytest.approx(2.80 / (v_kph * KPH), rel=1e-12)  # L / V
    h_ref = ref[:, 0, :] + ref[:, 1, :] * np.exp(-1j * omega * tau)  # (2 out, f)
    h_axle = frf(lin, FREQ)[i]  # (f, 2 out, 2 in)
    assert _rel_err(h_axle, np.moveaxis(ref, -1, 0)) < 1e-9
    h = delayed_sum(frf(lin, FREQ), FREQ, lin.tau)[i]  # (f, 2 out)
    assert _rel_err(h, h_ref.T) < 1e-9


def test_response_grid_frf_equals_python_control(example_response):
    import control  # python-control loads only for the tests that use it

    resp = example_response
    i = int(np.argmax(resp.speed_kph >= 200))
    omega = 2 * np.pi * resp.freq
    ref = control.frequency_response(resp.linear.to_control(i), omega).complex
    h_ref = ref[:, 0, :] + ref[:, 1, :] * np.exp(-1j * omega * resp.linear.tau[i])
    assert _rel_err(resp.h[i], h_ref.T) < 1e-9
    g = resp.road.temporal_psd(resp.freq, resp.speed[i : i + 1])[0]
    np.testing.assert_allclose(resp.psd[i], np.abs(h_ref.T) ** 2 * g[:, None], rtol=1e-8)


def test_frf_equals_frf_direct(example_linear):
    assert _rel_err(frf(example_linear, FREQ), frf_direct(example_linear, FREQ)) < 1e-9


def test_frf_equals_frf_direct_with_tyre_damping(example_car):
    car = ar.replace_path(example_car, "front.tyre_damping", 1500.0)
    car = ar.replace_path(car, "rear.tyre_damping", 1800.0)
    lin = ar.linearise(ar.sweep(car))
    assert np.all(lin.E[:, 0, 0] == 1500.0)
    h, h_d = frf(lin, FREQ), frf_direct(lin, FREQ)
    assert _rel_err(h, h_d) < 1e-9
    # tyre damping really enters: the high-frequency FRF is not the undamped one
    h0 = frf(ar.linearise(ar.sweep(example_car)), FREQ)
    assert _rel_err(h, h0) > 1e-2
    with pytest.raises(InputError):
        lin.to_control(5)  # E != 0: no proper state-space model with road-height inputs


def _variance(lin, road, freq, integrate=simpson):
    h = delayed_sum(frf(lin, freq), freq, lin.tau)
    psd = np.abs(h) ** 2 * road.temporal_psd(freq, lin.speed)[:, :, None]
    return integrate(psd, x=freq, axis=1)


def test_rms_converged_at_the_lightest_damped_speed(example_response):
    resp = example_response
    md = resp.modes
    moving = resp.speed > 0
    k = int(np.flatnonzero(moving)[np.argmin(md.damping_ratio[moving].min(axis=1))])
    assert md.damping_ratio[k].min() < 0.1  # a lightly damped mode is there
    lin_k = ar.linearise(ar.sweep(resp.linear.sweep.car, resp.speed[k : k + 1]))
    n = resp.freq.size
    f2 = np.linspace(resp.freq[0], resp.freq[-1], 2 * n - 1)
    rms_2 = np.sqrt(_variance(lin_k, resp.road, f2))[0]
    assert np.all(np.abs(resp.rms[k] - rms_2) / rms_2 < 1e-3)
    # and against an 8 times finer grid with the trapezoidal rule (a different quadrature)
    f8 = np.linspace(resp.freq[0], resp.freq[-1], 8 * (n - 1) + 1)
    rms_8 = np.sqrt(_variance(lin_k, resp.road, f8, integrate=trapezoid))[0]
    assert np.all(np.abs(resp.rms[k] - rms_8) / rms_8 < 1e-3)
    assert resp.grid_change < 1e-3
    # and against adaptive quadrature of the exact integrand, told where the modes are
    road, f_lo, f_hi = resp.road, resp.freq[0], resp.freq[-1]

    def integrand(f):
        h = delayed_sum(frf(lin_k, [f]), [f], lin_k.tau)[0, 0]
        return np.abs(h) ** 2 * road.temporal_psd([f], lin_k.speed)[0, 0]

    modal = md.frequency[k][(md.frequency[k] > f_lo) & (md.frequency[k] < f_hi)]
    var_q, _ = quad_vec(integrand, f_lo, f_hi, epsrel=1e-7, points=sorted(modal), limit=2000)
    np.testing.assert_allclose(resp.rms[k], np.sqrt(var_q), rtol=1e-3)


def test_rms_zero_at_rest(example_response):
    assert example_response.speed[0] == 0
    assert np.all(example_response.rms[0] == 0)
    assert np.all(example_response.psd[0] == 0)


@pytest.mark.parametrize("cls", ["A", "B", "D", "H"])
def test_rms_scales_with_the_square_root_of_the_iso_level(example_response, cls):
    # the PSD is linear in Gd(n0), so RMS ~ sqrt(level); classes are a factor 4 apart
    ratio = ISO_8608_LEVELS[cls] / ISO_8608_LEVELS["C"]
    assert ratio == pytest.approx(4.0 ** ("ABCDEFGH".index(cls) - 2))
    rms_c = example_response.rms[1:]
    rms_x = ar.response(example_response.linear, ar.iso8608(cls)).rms[1:]
    np.testing.assert_allclose(rms_x / rms_c, np.sqrt(ratio), rtol=1e-12)


def test_rms_scales_with_sqrt_speed_without_aero():
    """w = 2: G(f) = Gd(n0) n0^2 V / f^2, so at every frequency the road PSD is proportional to
    V (the road velocity is white with a PSD ~ V). Without aero and with linear springs the
    linear model is the same at every speed; with dynamic index 1 each contact load sees only
    its own axle's road, so the delay L/V drops out and variance ~ V exactly, in any band.
    (In a coupled car the front-rear cross term depends on the delay and breaks the scaling.)
    """
    car = no_aero(make_car(dynamic_index=1.0))
    speeds = np.array([5.0, 10.0, 20.0, 40.0, 80.0])
    resp = ar.response(ar.linearise(ar.sweep(car, speeds)), ar.iso8608("C"), band=(0.01, 500))
    ratio = resp.rms / np.sqrt(speeds)[:, None]
    np.testing.assert_allclose(ratio, np.broadcast_to(ratio[0], ratio.shape), rtol=1e-9)


# ---------------------------------------------------------------- property tests (Hypothesis)

rates = st.floats(4e4, 2e5)
tyres = st.floats(1.5e5, 6e5)
dampers = st.floats(800.0, 6000.0)
unsprung = st.floats(15.0, 60.0)
speed_kph = st.floats(5.0, 250.0)


@settings(max_examples=25, deadline=None)
@given(
    k=st.tuples(rates, rates),
    kt=st.tuples(tyres, tyres),
    c=st.tuples(dampers, dampers),
    mu=st.tuples(unsprung, unsprung),
    di=st.floats(0.6, 1.4),
    v=speed_kph,
    cls=st.sampled_from("ABCDEFGH"),
)
def test_contact_load_psd_is_non_negative(k, kt, c, mu, di, v, cls):
    car = make_car(
        spring_rate=k,
        tyre_rate=kt,
        damper_rate=c,
        unsprung_mass=mu,
        dynamic_index=di,
        static_ride_height=(0.2, 0.2),
    )
    resp = ar.response(ar.linearise(ar.sweep(car, np.array([v * KPH]))), ar.iso8608(cls))
    assert np.all(np.isfinite(resp.psd)) and np.all(resp.psd >= 0)
    assert np.all(resp.rms > 0)


@settings(max_examples=25, deadline=None)
@given(
    k=rates,
    kt=tyres,
    c=dampers,
    mu=unsprung,
    wheelbase=st.floats(2.0, 3.5),
    cz_slope=st.floats(-40.0, 0.0),
    v=speed_kph,
)
def test_symmetric_decoupled_car_has_no_heave_pitch_coupling(k, kt, c, mu, wheelbase, cz_slope, v):
    """a = b, identical axles, dynamic index 1 and a map symmetric in (hf, hr) with balance 0.5.

    Then a heave motion loads both axles alike and a pitch motion oppositely: the heave-pitch
    entries of K and C vanish (aero stiffness and induced-angle damping included), and the FRF
    is symmetric (front road -> front load equals rear road -> rear load).
    """
    car = make_car(
        wheelbase=wheelbase,
        a=wheelbase / 2,
        dynamic_index=1.0,
        spring_rate=(k, k),
        tyre_rate=(kt, kt),
        damper_rate=(c, c),
        unsprung_mass=(mu, mu),
        static_ride_height=(0.2, 0.2),
        downforce=Polynomial2(c0=3.0, f=cz_slope, r=cz_slope, ff=-50.0, rr=-50.0),
        balance=Polynomial2(c0=0.5),
    )
    lin = ar.linearise(ar.sweep(car, np.array([v * KPH])))
    for mat in (lin.K[0], lin.C[0]):
        scale = np.abs(mat).max()
        assert abs(mat[0, 1]) <= 1e-12 * scale and abs(mat[1, 0]) <= 1e-12 * scale
    assert lin.M[0, 0, 1] == 0 and lin.M[0, 1, 0] == 0
    h = frf(lin, FREQ)[0]
    scale = np.abs(h).max()
    assert np.abs(h[:, 0, 0] - h[:, 1, 1]).max() <= 1e-9 * scale
    assert np.abs(h[:, 0, 1] - h[:, 1, 0]).max() <= 1e-9 * scale


@settings(max_examples=25, deadline=None)
@given(
    k=st.tuples(rates, rates),
    kt=st.tuples(tyres, tyres),
    c=st.tuples(dampers, dampers),
    factor=st.floats(1.05, 3.0),
    v=speed_kph,
)
def test_stiffer_tyres_raise_the_wheel_hop_frequency(k, kt, c, factor, v):
    """Oscillatory wheel hop only: an overdamped hop (soft tyre, hard damper) has no natural
    frequency of its own; modes() reports sqrt(l1*l2) of its two real roots, which in the
    coupled car need not follow the tyre rate."""

    def hop(tyre_rate):
        car = make_car(spring_rate=k, tyre_rate=tyre_rate, damper_rate=c)
        md = ar.modes(ar.linearise(ar.sweep(car, np.array([v * KPH]))))
        assume(np.all(md.damped_frequency[0, 2:4] > 0))
        return md.frequency[0, 2:4]  # front and rear wheel hop [Hz]

    base = hop(kt)
    stiff = hop((factor * kt[0], factor * kt[1]))
    assert np.all(stiff > base)
