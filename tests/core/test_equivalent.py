"""Gaussian equivalent linearisation kernels against closed forms and Monte Carlo.

References:
- Roberts & Spanos, *Random Vibration and Statistical Linearization* (Wiley 1990), ch. 5:
  the equivalent rate of a cubic spring k1*x + k3*x^3 under N(0, s^2) is k1 + 3*k3*s^2, and
  the Duffing oscillator's statistically linearised variance (section 5.3 example).
- Truncated Gaussian: E[max(0, X)] = mu*Phi(mu/s) + s*phi(mu/s) for X ~ N(mu, s^2) (standard
  result, e.g. Johnson, Kotz & Balakrishnan, *Continuous Univariate Distributions* vol. 1, 13.10).
- Price's theorem / Stein's lemma: E[F'(X)] = Cov(F(X), X) / s^2.
- White-noise response of a linear oscillator m x'' + c x' + k x = w, two-sided force PSD S0:
  var(x) = pi*S0/(c*k) (Crandall & Mark, *Random Vibration in Mechanical Systems*, 1963).
Monte Carlo: seeded, 1e6 samples, tolerance 5 standard errors of the sample mean.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy.special import ndtr

from aeroride.core.car import BumpStop, SpringElement
from aeroride.core.elements import element_force
from aeroride.core.equivalent import (
    PiecewisePolynomial,
    axle_equivalent,
    element_curve,
    exceedance_probability,
    fixed_point,
    gauss_hermite,
    hysteresis_damping,
    loss_factor_damping,
    partial_moments,
    tyre_liftoff,
)
from aeroride.errors import ConvergenceError, InputError

N_MC = 1_000_000


def phi(z):
    return np.exp(-0.5 * z**2) / np.sqrt(2 * np.pi)


def assert_mc(samples: np.ndarray, value: float) -> None:
    """|sample mean - value| within 5 standard errors of the mean."""
    se = samples.std() / np.sqrt(samples.size)
    assert abs(samples.mean() - value) <= 5 * se + 1e-12 * abs(value), (samples.mean(), value, se)


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(20261216)


def cubic(k1: float, k3: float) -> PiecewisePolynomial:
    # one polynomial on both sides of the (arbitrary) break at 0
    return PiecewisePolynomial((0.0,), ((0.0, k1, 0.0, k3), (0.0, k1, 0.0, k3)))


# F3 example rear bump stop (src/aeroride/data/f3.toml) on a 60 N/mm spring, MR 0.8
REAR_STOP = BumpStop((0.0, 0.002, 0.004, 0.006, 0.008), (0.0, 450.0, 1800.0, 4500.0, 8400.0))
REAR = SpringElement(rate=60_000.0, motion_ratio=0.8, bump_stop_gap=0.006, bump_stop=REAR_STOP)


def test_cubic_spring_roberts_spanos():
    k1, k3 = 2.0e4, 5.0e8
    s = np.array([0.0, 1e-3, 5e-3, 2e-2])
    g = cubic(k1, k3).gaussian(0.0, s)
    assert_allclose(g.rate, k1 + 3 * k3 * s**2, rtol=1e-12)  # Roberts & Spanos
    assert_allclose(g.mean, 0.0, atol=1e-9)
    mu = 4e-3  # with a mean: E[k1 + 3 k3 X^2], E[k1 X + k3 X^3] (Gaussian moments)
    g = cubic(k1, k3).gaussian(mu, s)
    assert_allclose(g.rate, k1 + 3 * k3 * (mu**2 + s**2), rtol=1e-12)
    assert_allclose(g.mean, k1 * mu + k3 * (mu**3 + 3 * mu * s**2), rtol=1e-12)


def test_cubic_spring_monte_carlo(rng):
    k1, k3, mu, s = 2.0e4, 5.0e8, 2e-3, 1e-2
    x = rng.normal(mu, s, N_MC)
    g = cubic(k1, k3).gaussian(mu, s)
    assert_mc(k1 + 3 * k3 * x**2, float(g.rate))
    assert_mc(k1 * x + k3 * x**3, float(g.mean))


def bilinear_closed_form(k1, k2, gap, mu, s):
    # F = k1 x + (k2 - k1) max(0, x - gap): truncated Gaussian mean and Phi for the rate
    z = (mu - gap) / s
    mean = k1 * mu + (k2 - k1) * ((mu - gap) * ndtr(z) + s * phi(z))
    return mean, k1 + (k2 - k1) * ndtr(z)


def test_bilinear_element_closed_form_and_monte_carlo(rng):
    k1, k2, gap = 3.0e4, 4.0e5, 6e-3
    curve = PiecewisePolynomial.linear((gap,), (k1 * gap,), k1, k2)
    mu = np.array([-2e-3, 2e-3, 6e-3, 1e-2])
    s = np.array([1e-3, 3e-3, 2e-3, 4e-3])
    mean, rate = bilinear_closed_form(k1, k2, gap, mu, s)
    g = curve.gaussian(mu, s)
    assert_allclose(g.mean, mean, rtol=1e-12)
    assert_allclose(g.rate, rate, rtol=1e-12)
    x = rng.normal(2e-3, 3e-3, N_MC)
    assert_mc(curve.value(x), float(g.mean[1]))
    assert_mc(curve.slope(x), float(g.rate[1]))


def test_price_theorem_second_route_on_pchip_bump_stop(rng):
    curve = element_curve(REAR)
    mu, s = 8e-3, 2.5e-3
    x = rng.normal(mu, s, N_MC)
    g = curve.gaussian(mu, s)
    f = curve.value(x)
    # Cov(F, X)/s^2 as a sample mean of F*(X - mu)/s^2 (mu, s known)
    assert_mc(f * (x - mu) / s**2, float(g.rate))
    assert_mc(curve.slope(x), float(g.rate))
    assert_mc(f, float(g.mean))


def test_element_curve_is_the_element_force():
    # second route: the sweep's own element force and tangent rate
    s = np.linspace(-0.02, 0.03, 2001)
    force, rate, _ = element_force(REAR, s)
    curve = element_curve(REAR)
    assert_allclose(curve.value(s), force, rtol=1e-12, atol=1e-9)
    assert_allclose(curve.slope(s), rate, rtol=1e-12, atol=1e-6)


def test_gauss_hermite_order_against_closed_form():
    # kinks (contact) slow Gauss-Hermite to ~order^-1.5: the docs' order table comes from here
    curve = element_curve(REAR)
    mu = np.linspace(0.0, 0.015, 31)[:, None]
    s = np.array([5e-4, 1e-3, 2e-3, 4e-3])[None, :]
    exact = curve.gaussian(mu, s)

    def worst(order):
        g = gauss_hermite(lambda x: (curve.value(x), curve.slope(x)), mu, s, order=order)
        mean_err = np.abs(g.mean - exact.mean) / np.max(np.abs(exact.mean))
        return np.max(np.abs(g.rate / exact.rate - 1)), np.max(mean_err)

    assert worst(200)[0] < 1e-3 and worst(200)[1] < 1e-3
    assert worst(20)[0] > 5e-3  # low orders are not enough: the order matters
    smooth = gauss_hermite(lambda x: (x**3, 3 * x**2), 1.0, 0.5, order=4)  # exact to degree 7
    assert_allclose(smooth.rate, 3 * (1 + 0.25), rtol=1e-12)


def test_zero_sigma_is_the_tangent():
    curve = element_curve(REAR)
    mu = np.array([-1e-3, 0.0, 0.0075, 0.0075 + 0.004 / 0.8, 0.02])
    g = curve.gaussian(mu, np.zeros_like(mu))
    assert_allclose(g.mean, curve.value(mu), rtol=1e-12, atol=1e-12)
    assert_allclose(g.rate, curve.slope(mu), rtol=1e-12)
    near = curve.gaussian(mu, 1e-9)  # continuous in sigma
    assert_allclose(near.rate, g.rate, rtol=1e-5)
    kink = PiecewisePolynomial.linear((0.0,), (0.0,), 1.0, 3.0).gaussian(0.0, 0.0)
    assert kink.rate == pytest.approx(2.0)  # mean of the one-sided slopes


def test_linear_element_equivalent_equals_tangent():
    # no bump stop: the equivalent model is the tangent model whatever the spread
    e = SpringElement(rate=50_000.0, motion_ratio=0.9)
    g = element_curve(e).gaussian(np.array([0.0, 0.01]), np.array([0.0, 0.05]))
    assert_allclose(g.rate, 2 * 0.9**2 * 50_000.0, rtol=1e-12)


def test_axle_equivalent_sums_elements(rng):
    from aeroride.core.car import Axle

    heave = SpringElement(
        rate=1.0e5, motion_ratio=1.0, count=1, bump_stop_gap=0.01, bump_stop=REAR_STOP
    )
    axle = Axle(unsprung_mass=30.0, tyre_rate=5e5, static_ride_height=0.04, springs=(REAR, heave))
    mu, s = 0.006, 0.004
    s_samples = rng.normal(mu, s, N_MC)
    total = element_curve(REAR).value(s_samples) + element_curve(heave).value(s_samples)
    g = axle_equivalent(axle, mu, s)
    assert_mc(total, float(g.mean))


def test_partial_moments_standard_normal():
    # E[X^j 1{X>0}] for N(0,1): 1/2, phi(0), 1/2, 2 phi(0) (half-normal moments)
    m = partial_moments(0.0, np.inf, 0.0, 0.0, 1.0)
    assert_allclose(m, [0.5, phi(0.0), 0.5, 2 * phi(0.0)], rtol=1e-14)


def test_tyre_liftoff_truncated_gaussian(rng):
    load, k = 1500.0, 3.0e5
    mu = np.array([0.0, -2e-3, 1e-3])
    s = np.array([2e-3, 4e-3, 0.0])
    t = tyre_liftoff(load, k, mu, s)
    m, sd = load + k * mu, k * s
    with np.errstate(divide="ignore"):
        z = np.where(sd > 0, m / np.where(sd > 0, sd, 1.0), np.inf)
    assert_allclose(t.mean_load[:2], (m * ndtr(z) + sd * phi(z))[:2], rtol=1e-12)
    assert t.mean_load[2] == pytest.approx(m[2])
    assert_allclose(t.rate, k * ndtr(z), rtol=1e-12)
    assert_allclose(t.liftoff_probability, ndtr(-z), rtol=1e-12, atol=1e-300)
    d = rng.normal(-2e-3, 4e-3, N_MC)
    f = load + k * d
    assert_mc(np.maximum(0.0, f), float(t.mean_load[1]))
    assert_mc((f < 0).astype(float), float(t.liftoff_probability[1]))


def test_tyre_liftoff_with_damping_monte_carlo(rng):
    load, k, c, s, sr = 1000.0, 2.5e5, 800.0, 3e-3, 0.4
    t = tyre_liftoff(load, k, 0.0, s, damping=c, sigma_rate=sr)
    d, dd = rng.normal(0.0, s, N_MC), rng.normal(0.0, sr, N_MC)
    f = load + k * d + c * dd
    assert_mc(np.maximum(0.0, f), float(t.mean_load))
    assert_mc(k * (f > 0), float(t.rate))
    assert_mc((f < 0).astype(float), float(t.liftoff_probability))
    # the 1/3-of-the-load rule: a Gaussian load at RMS = load/3 is negative 0.135 % of the time
    third = tyre_liftoff(load, k, 0.0, load / 3 / k)
    assert third.liftoff_probability == pytest.approx(ndtr(-3.0), rel=1e-12)


def test_bump_stop_contact_probability(rng):
    p = exceedance_probability(np.array([0.002, 0.006, 0.01]), 0.003, 0.006)
    assert_allclose(p, 1 - ndtr((0.006 - np.array([0.002, 0.006, 0.01])) / 0.003), rtol=1e-12)
    assert_mc((rng.normal(0.002, 0.003, N_MC) > 0.006).astype(float), float(p[0]))
    assert_allclose(exceedance_probability([0.0, 0.006, 0.01], 0.0, 0.006), [0.0, 0.5, 1.0])
    assert_allclose(exceedance_probability([0.0, 0.01], [0.0, 0.003], np.inf), 0.0)  # no stop


def test_hysteresis_damping_energy_balance_monte_carlo(rng):
    # loop width D(x) = 2e5 * max(0, x - 1 mm): dissipated power E[D(X)/2 |V|], X, V independent
    width = PiecewisePolynomial.linear((1e-3,), (0.0,), 0.0, 2e5)
    mu, s, sv = 2e-3, 2e-3, 0.08
    c = hysteresis_damping(width, mu, s, sv)
    x, v = rng.normal(mu, s, N_MC), rng.normal(0.0, sv, N_MC)
    assert_mc(0.5 * width.value(x) * np.abs(v) / sv**2, float(c))
    assert hysteresis_damping(width, mu, s, 0.0) == np.inf
    assert hysteresis_damping(width, -1.0, 0.0, 0.0) == 0.0  # never in contact


def test_loss_factor_matches_sine_energy():
    # a sine of amplitude A at omega: viscous pi c omega A^2 = loss factor pi eta k A^2
    eta, k, amp, omega = 0.15, 4e5, 3e-3, 2 * np.pi * 12.0
    c = loss_factor_damping(eta, k, amp / np.sqrt(2), amp * omega / np.sqrt(2))
    assert np.pi * c * omega * amp**2 == pytest.approx(np.pi * eta * k * amp**2, rel=1e-12)


def duffing_variance(k1, k3, c, s0):
    # sigma^2 = pi S0 / (c (k1 + 3 k3 sigma^2)): the positive root of the quadratic
    return (-k1 + np.sqrt(k1**2 + 12 * k3 * np.pi * s0 / c)) / (6 * k3)


def test_fixed_point_duffing_white_noise():
    k1, k3, c = 1.0e4, 2.0e8, 150.0
    s0 = np.array([0.0, 1e-2, 1.0, 50.0, 2000.0])  # one "speed" per excitation level
    spring = cubic(k1, k3)
    seen = []

    def linear_rms(sig, index):
        seen.append(index.copy())
        k_eq = spring.gaussian(0.0, sig[:, 0]).rate
        return np.sqrt(np.pi * s0[index] / (c * k_eq))[:, None]

    init = np.sqrt(np.pi * s0 / (c * k1))[:, None]  # the tangent (linear) model
    res = fixed_point(linear_rms, init, rtol=1e-10)
    assert res.converged.all()
    assert_allclose(res.value[:, 0] ** 2, duffing_variance(k1, k3, c, s0), rtol=1e-8)
    assert seen[-1].size < s0.size  # converged speeds are not evaluated again
    # accept="input": a converged speed keeps the x it was last evaluated at, and its image g(x)
    kept = fixed_point(linear_rms, init, rtol=1e-10, accept="input")
    assert kept.converged.all()
    assert_allclose(kept.value[:, 0] ** 2, duffing_variance(k1, k3, c, s0), rtol=1e-8)
    assert_array_equal(kept.image, linear_rms(kept.value, np.arange(s0.size)))
    with pytest.raises(InputError, match="accept"):
        fixed_point(linear_rms, init, accept="output")


def test_fixed_point_flags_non_convergence():
    def drift(x, index):
        g = x + 1.0
        g[index == 1] = np.nan  # a breakdown at one speed
        g[index == 2] = 5.0  # converges
        return g

    res = fixed_point(drift, np.ones((3, 2)), max_iter=10)
    assert res.converged.tolist() == [False, False, True]
    assert res.iterations[0] == 10
    assert_allclose(res.value[2], 5.0)
    with pytest.raises(ConvergenceError, match=r"36 km/h, 72 km/h"):
        res.raise_if_not_converged(np.array([10.0, 20.0, 30.0]))


def test_bad_input_is_a_clear_error():
    with pytest.raises(InputError, match="negative"):
        cubic(1.0, 1.0).gaussian(0.0, -1.0)
    with pytest.raises(InputError, match="finite"):
        cubic(1.0, 1.0).gaussian(np.nan, 1.0)
    with pytest.raises(InputError, match="continuous"):
        PiecewisePolynomial((0.0,), ((0.0, 1.0), (1.0, 1.0)))
    with pytest.raises(InputError, match="increase"):
        PiecewisePolynomial.linear((1.0, 0.0), (0.0, 0.0), 0.0, 0.0)
    with pytest.raises(InputError, match="increase"):
        PiecewisePolynomial.linear((0.0, 0.0), (0.0, 1.0), 0.0, 0.0)  # no division warning
    with pytest.raises(InputError, match="one length"):
        PiecewisePolynomial.pchip((0.0,), (0.0,))
    with pytest.raises(InputError, match="tyre rate"):
        tyre_liftoff(1000.0, 0.0, 0.0, 1e-3)
    with pytest.raises(InputError, match="order"):
        gauss_hermite(lambda x: (x, np.ones_like(x)), 0.0, 1.0, order=1000)
    with pytest.raises(InputError, match="relaxation"):
        fixed_point(lambda x, i: x, np.ones((1, 1)), relaxation=0.0)


def test_integral_exact():
    curve = element_curve(REAR)
    x = np.linspace(-0.01, 0.02, 300_001)
    y = curve.value(x)
    trapz = float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)))
    assert curve.integral(-0.01, 0.02) == pytest.approx(trapz, rel=1e-8)
    assert curve.integral(0.02, -0.01) == pytest.approx(-trapz, rel=1e-8)


def test_tyre_unclipped_load_round_trip(rng):
    from aeroride.core.equivalent import tyre_unclipped_load

    target = np.array([1500.0, 1500.0, 800.0, 800.0])
    s = np.array([0.0, 300.0, 800.0, 3000.0])  # up to a load RMS well above the load
    m = tyre_unclipped_load(target, s)
    assert np.all(m <= target)
    z = m / np.where(s > 0, s, 1.0)
    g = np.where(s > 0, m * ndtr(z) + s * phi(z), m)  # truncated Gaussian mean, closed form
    assert_allclose(g, target, rtol=1e-10)
    load = rng.normal(m[3], s[3], N_MC)
    assert_mc(np.maximum(0.0, load), 800.0)
    with pytest.raises(InputError, match="mean load"):
        tyre_unclipped_load(0.0, 100.0)


# --- the cost of the Gaussian assumption: exact non-Gaussian responses -------------------------
# For m x'' + c x' + F(x) = w, white noise of two-sided PSD S0, the stationary density is exact:
# p(x) ~ exp(-c U(x) / (pi S0)), U the potential of F (Caughey 1963; Roberts & Spanos ch. 5 use
# it to judge statistical linearisation). Its variance is the reference for the fixed point.


def exact_moments(force_potential, scale, breaks=()):
    """Mean, RMS about the mean and P(x > breaks[0]) of p(x) ~ exp(-U(x)), x in units of scale."""
    from scipy.integrate import quad

    def w(u):
        return np.exp(-force_potential(u * scale))

    pts = [b / scale for b in breaks if abs(b / scale) < 12] or None
    z = quad(w, -12, 12, points=pts, limit=400)[0]
    mean = quad(lambda u: u * w(u), -12, 12, points=pts, limit=400)[0] / z
    var = quad(lambda u: (u - mean) ** 2 * w(u), -12, 12, points=pts, limit=400)[0] / z
    contact = 0.0
    if pts:
        contact = quad(w, pts[0], 12, limit=400)[0] / z
    return mean * scale, np.sqrt(var) * scale, contact


def test_duffing_gaussian_closure_against_exact_density():
    k1, k3, c = 1.0e4, 2.0e8, 150.0
    for s0 in (1e-2, 1.0, 50.0, 2000.0, 1e7):
        beta = c / (np.pi * s0)
        scale = min(np.sqrt(np.pi * s0 / (c * k1)), (1 / (beta * k3)) ** 0.25)
        _, rms, _ = exact_moments(lambda x, b=beta: b * (k1 * x**2 / 2 + k3 * x**4 / 4), scale)
        ratio = np.sqrt(duffing_variance(k1, k3, c, s0)) / rms
        # Gaussian closure underestimates a hardening spring's RMS, at most in the pure cubic
        # limit: (1/3)^(1/4) / sqrt(2 Gamma(3/4)/Gamma(1/4)) = 0.9242
        assert 0.9242 - 1e-4 < ratio <= 1.0 + 1e-6
    assert ratio == pytest.approx(0.92425, abs=2e-4)


def test_bump_stop_oscillator_against_exact_density():
    # spring k1 with a bump stop 20 times stiffer 4 mm away, white noise of rising strength
    from scipy.optimize import brentq

    k1, k2, gap, c = 1.0e4, 2.0e5, 0.004, 150.0
    curve = PiecewisePolynomial.linear((gap,), (k1 * gap,), k1, k2)
    for s0 in (0.05, 1.0, 2.0, 5.0, 10.0, 50.0):  # exact contact 0, 0.16, 1.2, 4.5, 7.5, 13 %
        beta = c / (np.pi * s0)
        tangent = np.sqrt(np.pi * s0 / (c * k1))
        potential = lambda x, b=beta: b * (k1 * x**2 / 2 + (k2 - k1) * max(0.0, x - gap) ** 2 / 2)  # noqa: E731
        mean, rms, contact = exact_moments(potential, tangent, (gap,))

        def mean_travel(s):  # E[F(X)] = 0: no mean force on the mass
            return brentq(lambda m: float(curve.gaussian(m, s).mean), -1.0, 1.0, xtol=1e-15)

        def rms_map(sig, index, s0=s0):
            k_eq = [float(curve.gaussian(mean_travel(s), s).rate) for s in sig[:, 0]]
            return np.sqrt(np.pi * s0 / (c * np.array(k_eq)))[:, None]

        res = fixed_point(rms_map, [[tangent]], rtol=1e-8)
        assert res.converged.all()
        eq = float(res.value[0, 0])
        if contact == 0.0:
            assert eq == pytest.approx(rms, rel=1e-6) and tangent == pytest.approx(rms, rel=1e-6)
            continue
        # the documented accuracy: within 17 % of the exact RMS, better than the tangent model
        # once contact exceeds a few per cent; the mean moves away from the stop as it should
        assert abs(eq / rms - 1) < 0.17
        if contact > 0.05:
            assert abs(eq / rms - 1) < abs(tangent / rms - 1)
        assert mean_travel(eq) < 0.0 and mean < 0.0


def test_tyre_unclipped_load_off_the_ground_most_of_the_time():
    # E[max(0, L)] of a tyre airborne almost all the time (99.9999 % at the first load): the
    # log-concave Newton still lands on it. Reference: the truncated-Gaussian mean written as
    # psi(z) = phi(z) - |z| Phi(-|z|) for z < 0, with scipy.stats' tails (1e-7 of s at z = -4.9)
    from scipy.stats import norm

    from aeroride.core.equivalent import tyre_unclipped_load

    s = np.array([25_000.0, 10_000.0, 3000.0])
    target = np.array([0.00245, 100.0, 2998.0])
    m = tyre_unclipped_load(target, s, initial=target * 0.5)
    z = m / s
    back = s * (norm.pdf(z) - np.abs(z) * norm.sf(np.abs(z)))  # psi(z) for z < 0
    back[2] = m[2] * norm.cdf(z[2]) + s[2] * norm.pdf(z[2])
    assert_allclose(back, target, rtol=1e-8)
    assert z[0] < -4.5 and z[1] < -1.5


def test_clipped_gaussian_std_monte_carlo_and_limits(rng):
    from scipy.integrate import quad
    from scipy.stats import norm

    from aeroride.core.equivalent import clipped_gaussian_std

    for mean, sigma in ((1000.0, 1500.0), (-2000.0, 1000.0), (0.0, 1.0)):
        # numerical quadrature of the first two moments of max(0, X), and Monte Carlo
        m1 = quad(lambda x, m=mean, s=sigma: x * norm.pdf(x, m, s), 0, mean + 12 * sigma)[0]
        m2 = quad(lambda x, m=mean, s=sigma: x * x * norm.pdf(x, m, s), 0, mean + 12 * sigma)[0]
        got = clipped_gaussian_std(mean, sigma)
        assert got == pytest.approx(np.sqrt(m2 - m1**2), rel=1e-7)
        x = np.maximum(rng.normal(mean, sigma, N_MC), 0.0)
        assert got == pytest.approx(x.std(), rel=2e-2)
    # rare lift-off: the std is sigma (no cancellation at z = 3e6), and zero without spread
    assert clipped_gaussian_std(3000.0, 1e-3) == pytest.approx(1e-3, rel=1e-12)
    assert clipped_gaussian_std(5.0, 0.0) == 0.0


def test_aero_expectation_monte_carlo(rng):
    # E[CzX(H)] and E[dCzX/dh] over a correlated bivariate Gaussian, by 3 x 3 Gauss-Hermite
    # (exact for the cubic of a quadratic Cz times a linear balance) against Monte Carlo
    from aeroride.core.car import Aero, Polynomial2
    from aeroride.core.equivalent import aero_expectation

    aero = Aero(
        1.0,
        1.225,
        0.025,
        0.05,
        Polynomial2(3.6, -12.0, -4.8, -200.0, -290.0, 80.0),
        balance=Polynomial2(0.41, 0.3, -0.3),
    )
    mean = np.array([[0.02, 0.045]])
    cov = np.array([[[4e-4, 2.2e-4], [2.2e-4, 3e-4]]])
    cz, slope = aero_expectation(aero, mean, cov, order=3)
    h = rng.multivariate_normal(mean[0], cov[0], N_MC)
    czf, czr, dczf, dczr = aero.axle_coefficients(h[:, 0], h[:, 1])
    for got, sample in (
        (cz[0, 0], czf),
        (cz[0, 1], czr),
        (slope[0, 0, 0], dczf[0]),
        (slope[0, 0, 1], dczf[1]),
        (slope[0, 1, 0], dczr[0]),
        (slope[0, 1, 1], dczr[1]),
    ):
        assert_mc(sample, got)
    # the curvature costs downforce: E[Cz] = Cz(mean) + ff var_f + rr var_r + fr cov
    total = cz.sum()
    want = 3.6 - 12 * (0.02 - 0.025) - 4.8 * (0.045 - 0.05) - 200 * (25e-6 + 4e-4)
    want += -290 * (25e-6 + 3e-4) + 80 * (25e-6 + 2.2e-4)
    assert total == pytest.approx(want, rel=1e-12)
