"""Tyre contact-length filter and road band check (aeroride.core.enveloping).

References: the moving average over a window l has the transfer function
H(n) = sin(pi n l) / (pi n l) (closed form: the Fourier transform of a unit-area rectangle;
Sayers & Karamihas, The Little Book of Profiling, 1998), so a PSD is multiplied by H^2.
"""

import numpy as np
import pytest

from aeroride.core.enveloping import (
    ISO_8608_N_MAX,
    ISO_8608_N_MIN,
    contact_filter_factor,
    contact_filter_gain,
    moving_average,
    moving_average_slope,
    road_band_check,
)
from aeroride.errors import InputError

L_CONTACT = 0.17  # [m] a contact length of the order of a racing tyre's


def _amplitude(x, y, n, phase):
    """Least-squares amplitude of y on sin(2 pi n x + phase) and its quadrature."""
    basis = np.column_stack([np.sin(2 * np.pi * n * x + phase), np.cos(2 * np.pi * n * x + phase)])
    return np.linalg.lstsq(basis, y, rcond=None)[0]


def _sinc(u):
    return np.sin(np.pi * u) / (np.pi * u)


@pytest.mark.parametrize("wavelength", [3.0, 0.5, 0.3, 0.17, 0.12, 0.085, 0.05])
def test_moving_average_of_a_sinusoid_scales_it_by_the_sinc(wavelength):
    h = 0.002  # [m] spacing; the linear interpolation adds a relative error ~(pi n h)^2 / 3
    x = np.arange(40000) * h
    n = 1.0 / wavelength
    y = moving_average(np.sin(2 * np.pi * n * x + 0.3), h, L_CONTACT)
    inner = slice(100, -100)  # away from the ends, where the profile is held
    in_phase, quadrature = _amplitude(x[inner], y[inner], n, 0.3)
    tol = 1.5 * (np.pi * n * h) ** 2 / 3 + 1e-9
    assert in_phase == pytest.approx(_sinc(n * L_CONTACT), abs=tol)  # signed: pi phase when < 0
    assert abs(quadrature) < 1e-9  # a centred window adds no phase lag
    assert contact_filter_gain(n, L_CONTACT) == pytest.approx(_sinc(n * L_CONTACT), rel=1e-12)


def test_window_not_a_whole_number_of_samples():
    # the average is exact for any l: a linear ramp is unchanged by a centred average
    h = 0.01
    x = np.arange(500) * h
    y = moving_average(0.3 + 2.0 * x, h, 0.1234)
    np.testing.assert_allclose(y[20:-20], 0.3 + 2.0 * x[20:-20], rtol=1e-12)


def test_a_profile_in_time_filters_as_the_same_profile_in_distance():
    # at speed V a profile sampled every dt is one sampled every V*dt; the window is l/V [s]
    v, dt = 30.0, 2e-4
    rng = np.random.default_rng(8608)
    z = np.cumsum(rng.normal(size=5000)) * 1e-4
    np.testing.assert_allclose(
        moving_average(z, dt, L_CONTACT / v), moving_average(z, v * dt, L_CONTACT), atol=1e-15
    )  # rounding only (z ~ 1e-4 m)
    rate = moving_average_slope(z, dt, L_CONTACT / v)
    want = v * moving_average_slope(z, v * dt, L_CONTACT)
    np.testing.assert_allclose(rate, want, atol=1e-9 * np.max(np.abs(want)))


def test_the_filtered_slope_is_the_derivative_of_the_filtered_profile():
    h = 0.001
    x = np.arange(20000) * h
    n = 1.0 / 0.4
    z = np.sin(2 * np.pi * n * x)
    slope = moving_average_slope(z, h, L_CONTACT)
    # analytic: d/dx [H(n) sin(2 pi n x)] = H(n) 2 pi n cos(2 pi n x)
    want = _sinc(n * L_CONTACT) * 2 * np.pi * n * np.cos(2 * np.pi * n * x)
    np.testing.assert_allclose(slope[500:-500], want[500:-500], atol=1e-4 * 2 * np.pi * n)
    # and the centred difference of the filtered profile (second route)
    fd = np.gradient(moving_average(z, h, L_CONTACT), h)
    np.testing.assert_allclose(slope[500:-500], fd[500:-500], atol=1e-3 * 2 * np.pi * n)


def test_psd_of_a_filtered_random_profile_is_g_times_sinc_squared():
    # white noise of variance s^2 at spacing h has the one-sided PSD G = 2 s^2 h [m^3] (flat);
    # its moving average must have G * sinc^2(n l). Welch over ~4000 Hann segments: ~2 % scatter
    # per bin, under 1 % after averaging 8 bins. Compared on the main lobe (sinc^2 > 0.05), from
    # the third bin (the first ones carry the leakage of the removed mean).
    h, s = 0.01, 1e-3
    rng = np.random.default_rng(2016)
    z = rng.normal(scale=s, size=2**21)
    length = 0.3
    from scipy.signal import welch  # here: the only test of this file that needs it

    n, g = welch(moving_average(z, h, length), fs=1.0 / h, nperseg=1024)
    _, g_raw = welch(z, fs=1.0 / h, nperseg=1024)
    idx = np.flatnonzero((np.arange(n.size) >= 2) & (np.sinc(n * length) ** 2 > 0.05))
    want = 2 * s**2 * h * _sinc(n[idx] * length) ** 2
    assert idx.size > 20
    for block in np.array_split(np.arange(idx.size), idx.size // 8):
        assert g[idx][block].mean() == pytest.approx(want[block].mean(), rel=0.04)
    # the same realisation before and after: the ratio is |H|^2 with far less scatter
    np.testing.assert_allclose(g[idx] / g_raw[idx], _sinc(n[idx] * length) ** 2, rtol=0.01)


def test_filter_factor_over_speeds_and_frequencies():
    f = np.array([0.0, 1.0, 10.0, 100.0])
    v = np.array([10.0, 50.0])
    got = contact_filter_factor(f, v, L_CONTACT)
    assert got.shape == (2, 4)
    np.testing.assert_allclose(got[:, 0], 1.0)
    u = f[1:] * L_CONTACT / v[:, None]
    np.testing.assert_allclose(got[:, 1:], (np.sin(np.pi * u) / (np.pi * u)) ** 2, rtol=1e-12)
    # zeros at the wavelengths l, l/2: f = k V / l
    assert contact_filter_factor([10.0 / L_CONTACT, 20.0 / L_CONTACT], 10.0, L_CONTACT) == (
        pytest.approx(np.zeros((1, 2)), abs=1e-28)
    )
    np.testing.assert_array_equal(contact_filter_factor(f, v, 0.0), 1.0)  # point contact
    np.testing.assert_array_equal(contact_filter_factor(f, v, None), 1.0)
    np.testing.assert_array_equal(contact_filter_factor(f, 0.0, L_CONTACT), [[1, 0, 0, 0]])


def test_band_check_flags_wavelengths_outside_iso_8608():
    # 0.5-50 Hz: at 10 m/s n reaches 50/10 = 5 cycle/m > 2.83 (wavelengths < 0.35 m above
    # 2.83*10 = 28.3 Hz); at 80 m/s it starts at 0.5/80 = 0.00625 < 0.011 (longer than 91 m)
    c = road_band_check(0.5, 50.0, [10.0, 20.0, 80.0])
    np.testing.assert_array_equal(c.too_short, [True, False, False])
    np.testing.assert_array_equal(c.too_long, [False, False, True])
    np.testing.assert_allclose(c.f_valid_high, [28.3, 56.6, 226.4])
    np.testing.assert_allclose(c.n_low, [0.05, 0.025, 0.00625])
    assert c.any
    msgs = c.messages()
    assert len(msgs) == 2
    assert "10 m/s" in msgs[0] and "28.3 Hz" in msgs[0] and "0.353 m" in msgs[0]
    assert "80 m/s" in msgs[1] and "90.9 m" in msgs[1]
    assert (ISO_8608_N_MIN, ISO_8608_N_MAX) == (0.011, 2.83)
    assert not road_band_check(0.0, 5.0, 20.0).any  # from DC: the low end is not flagged


@pytest.mark.parametrize(
    ("call", "words"),
    [
        (lambda: contact_filter_gain(1.0, -0.1), "contact length"),
        (lambda: contact_filter_gain(1.0, "wide"), "contact length"),
        (lambda: contact_filter_factor([1.0], [-1.0], 0.1), "speeds"),
        (lambda: moving_average([1.0], 0.01, 0.1), "at least 2"),
        (lambda: moving_average([1.0, np.nan], 0.01, 0.1), "finite"),
        (lambda: moving_average([1.0, 2.0], 0.0, 0.1), "spacing"),
        (lambda: road_band_check(5.0, 1.0, 10.0), "f1 < f2"),
        (lambda: road_band_check(1.0, 5.0, 0.0), "speeds"),
    ],
)
def test_bad_input_is_a_clear_error(call, words):
    with pytest.raises(InputError, match=words):
        call()


def test_several_profiles_filter_row_by_row():
    # front and rear (or several realisations) on the leading axis, each filtered on its own
    h = 0.005
    rng = np.random.default_rng(7)
    z = rng.normal(size=(2, 3, 400)) * 1e-3
    y = moving_average(z, h, L_CONTACT)
    s = moving_average_slope(z, h, L_CONTACT)
    assert y.shape == s.shape == z.shape
    for i in range(2):
        for j in range(3):
            np.testing.assert_allclose(y[i, j], moving_average(z[i, j], h, L_CONTACT), rtol=1e-12)
            np.testing.assert_allclose(s[i, j], moving_average_slope(z[i, j], h, L_CONTACT))
