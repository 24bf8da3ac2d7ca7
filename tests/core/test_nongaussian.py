"""Non-Gaussian closures and the aero loads' second-order term, against exact densities and
Monte Carlo (docs/dampers-and-equivalent-linearisation.md, 3.1, 3.2 and 3.6)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from aeroride.core.dampers import DamperBranch, KneeDamper
from aeroride.core.equivalent import (
    PiecewisePolynomial,
    aero_expectation,
    fixed_point,
    potential_closure,
    quadratic_form_psd,
    velocity_closure,
)
from tests.core.test_equivalent import exact_moments


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(1216)


KNEE = KneeDamper(DamperBranch((1.0, 0.4), (1.0,)), DamperBranch((1.6, 0.64), (1.0,)))


@pytest.mark.parametrize("closure", ["maxwell", "drag", "envelope"])
def test_closures_of_a_linear_curve_are_gaussian(closure):
    # E[F V]/E[V^2] = E[dF/dv] and E[F] over a Gaussian (Stein's lemma): a linear damper, and an
    # asymmetric linear one (bump 5000, rebound 3000 N*s/m) whose density is Gaussian only for
    # the envelope (symmetric arcsine mixture): there the Gaussian values, 4000 N*s/m and
    # E[F] = (5000 - 3000) sigma / sqrt(2 pi) (the half-normal means)
    lin = PiecewisePolynomial.linear((0.0,), (0.0,), 3000.0, 3000.0)
    got = velocity_closure(lin, closure)(np.array([1e-3, 0.1, 3.0]))
    assert_allclose(got.rate, 3000.0, rtol=1e-9)
    assert_allclose(got.mean, 0.0, atol=1e-9)
    asym = PiecewisePolynomial.linear((0.0,), (0.0,), 3000.0, 5000.0)
    g = velocity_closure(asym, closure)(np.array([0.01, 0.1]))
    if closure == "envelope":
        assert_allclose(g.rate, 4000.0, rtol=1e-4)
        assert_allclose(g.mean, 2000.0 * np.array([0.01, 0.1]) / np.sqrt(2 * np.pi), rtol=1e-3)
    else:  # a skewed density, damped less than the Gaussian says, homogeneous in sigma
        assert 3500.0 < g.rate[0] < 4000.0
        assert g.rate[1] == pytest.approx(g.rate[0], rel=1e-6)


def test_maxwell_closure_against_monte_carlo(rng):
    # the knee damper (rates 1 and 0.4 past |v| = 1, rebound 1.6 times) in series with a spring
    # K = 1 driven at a white-noise velocity: dF = K (u - V(F)) dt, simulated by Euler-Maruyama
    # on F (4000 paths, 30 time constants); the closure's energy-balance rate, mean force and
    # kurtosis at the simulated velocity RMS against the samples', and the Gaussian E[dF/dv]
    # 6-9 % above them
    curve = KNEE.curve()
    b = np.asarray(curve.breaks)
    fb = curve.value(b)

    lo, hi = curve.coefficients[0, 1], curve.coefficients[-1, 1]  # 0.64 and 0.4

    def velocity(f):
        big = 1e6
        return np.interp(
            f, np.r_[fb[0] - big, fb, fb[-1] + big], np.r_[b[0] - big / lo, b, b[-1] + big / hi]
        )

    dt, steps, paths, noise = 5e-3, 6000, 4000, 1.5
    f = np.zeros(paths)
    samples = []
    for i in range(steps):
        f += -velocity(f) * dt + noise * np.sqrt(dt) * rng.standard_normal(paths)
        if i * dt > 5.0 and i % 20 == 0:
            samples.append(f.copy())
    f = np.concatenate(samples)
    v = velocity(f)
    sv = np.sqrt(np.mean(v * v))
    got = velocity_closure(curve, "maxwell")(sv)
    rate_mc = np.mean(f * v) / sv**2
    assert float(got.rate) == pytest.approx(rate_mc, rel=0.02)
    assert float(got.mean) == pytest.approx(np.mean(f), abs=0.02 * np.std(f))
    kurt = np.mean(v**4) / sv**4 - 3
    table = velocity_closure(curve, "maxwell")
    assert np.interp(np.log(sv), table.log_sigma, table.kurtosis) == pytest.approx(kurt, abs=0.25)
    gaussian = float(curve.gaussian(0.0, sv).rate)
    assert 1.05 * rate_mc < gaussian < 1.12 * rate_mc


def test_potential_closure_recovers_the_exact_bump_stop_oscillator():
    # m x'' + c x' + F(x) = w with a bump stop 20 times stiffer 4 mm away (the oscillator of
    # test_equivalent's Gaussian-closure test): its exact density is exp(-c U / (pi S0))
    # (Caughey 1963), so the potential closure's fixed point is the exact RMS and mean, where
    # the Gaussian closure is 6-16 % low at 1-13 % contact
    from scipy.optimize import brentq

    k1, k2, gap, c = 1.0e4, 2.0e5, 0.004, 150.0
    curve = PiecewisePolynomial.linear((gap,), (k1 * gap,), k1, k2)
    for s0 in (1.0, 5.0, 50.0):  # exact contact 0.16, 4.5 and 13 %
        beta = c / (np.pi * s0)
        tangent = np.sqrt(np.pi * s0 / (c * k1))
        potential = lambda x, b=beta: b * (k1 * x**2 / 2 + (k2 - k1) * max(0.0, x - gap) ** 2 / 2)  # noqa: E731
        mean, rms, _ = exact_moments(potential, tangent, (gap,))

        def mean_travel(s):  # no mean force on the mass
            return brentq(
                lambda m: float(potential_closure(curve.value, m, s).mean), -0.05, 0.05, xtol=1e-14
            )

        def rms_map(sig, index, s0=s0):
            k = [float(potential_closure(curve.value, mean_travel(s), s).rate) for s in sig[:, 0]]
            return np.sqrt(np.pi * s0 / (c * np.array(k)))[:, None]

        res = fixed_point(rms_map, [[tangent]], rtol=1e-7)
        assert res.converged.all()
        eq = float(res.value[0, 0])
        assert eq == pytest.approx(rms, rel=2e-3)
        assert mean_travel(eq) == pytest.approx(mean, abs=2e-3 * rms)


def test_potential_closure_of_a_linear_spring_is_gaussian():
    lin = PiecewisePolynomial.linear((0.0,), (0.0,), 5e4, 5e4)
    got = potential_closure(lin.value, np.array([0.0, 0.01]), np.array([0.003, 0.002]))
    assert_allclose(got.rate, 5e4, rtol=1e-6)
    assert_allclose(got.mean, [0.0, 500.0], atol=1e-6 * 500)


# ---------------------------------------------------------------------------------------------
# quadratic forms of a Gaussian vector process

DF, N = 0.02, 200
F = DF * np.arange(1, N + 1)
W = 2 * np.pi * F
TRANSFER = np.stack(
    [1 / (1 + 1j * W / 3.0), 0.5 * np.exp(-0.3j * W) / (1 + 1j * W) + 0.3 / (1 + 1j * W / 8)], -1
)[None]
PSD = (1.0 / (0.1 + F**2))[None]
FORMS = np.array([[[1.0, 0.4], [0.4, -0.7]], [[0.2, -0.5], [-0.5, 1.5]]])[None]


def test_quadratic_form_psd_integrates_to_isserlis():
    # zero lag: Cov(Q_i, Q_j) = 2 tr(B_i R0 B_j R0) (Isserlis), R0 = sum Re(conj(t) t^T) G df.
    # On the period 1/df the forms also have a zero-frequency part, each harmonic times itself,
    # sum_k (t_k^H B_i t_k) |Z_k|^2 / 2 with E|Z_k|^2 = 2 G_k df exponential, of covariance
    # sum_k a_ik a_jk (G_k df)^2, which a record's mean removes and which is not returned; with
    # it, and the transfer padded with zeros to twice its band (the products' whole spectrum
    # kept), the spectrum integrates to Isserlis' value exactly
    t = TRANSFER[0]
    r0 = np.real(np.einsum("fa,fb,f->ab", t.conj(), t, PSD[0])) * DF
    want = np.array(
        [[2 * np.trace(FORMS[0, i] @ r0 @ FORMS[0, j] @ r0) for j in (0, 1)] for i in (0, 1)]
    )
    a = np.real(np.einsum("fa,iab,fb->fi", t.conj(), FORMS[0], t))
    dc = np.einsum("fi,fj,f->ij", a, a, (PSD[0] * DF) ** 2)
    pad = np.concatenate([TRANSFER, np.zeros_like(TRANSFER)], axis=1)
    g = quadratic_form_psd(pad, np.concatenate([PSD, np.zeros_like(PSD)], axis=1), FORMS, DF)
    assert_allclose(np.real(g[0].sum(axis=0)) * DF + dc, want, rtol=1e-10)
    assert_allclose(g[0], np.conj(np.swapaxes(g[0], 1, 2)), atol=1e-12 * np.abs(g).max())
    # without the padding only the products' part above the band is missing (< 0.5 %)
    g = quadratic_form_psd(TRANSFER, PSD, FORMS, DF)
    assert_allclose(np.real(g[0].sum(axis=0)) * DF + dc, want, rtol=5e-3)


def test_quadratic_form_psd_against_monte_carlo(rng):
    # random-phase realisations of the process (complex Gaussian harmonics, period 1/DF), the
    # forms' cross-periodograms averaged over 150 records in three frequency bands
    g = quadratic_form_psd(TRANSFER, PSD, FORMS, DF)[0]
    m = 2048
    acc = np.zeros((N, 2, 2), dtype=complex)
    reps = 150
    for _ in range(reps):
        z = (rng.standard_normal(N) + 1j * rng.standard_normal(N)) * np.sqrt(PSD[0] * DF)
        spec = np.zeros((m // 2 + 1, 2), dtype=complex)
        spec[1 : N + 1] = TRANSFER[0] * z[:, None]
        x = np.fft.irfft(spec, n=m, axis=0) * (m / 2)
        q = np.einsum("ta,iab,tb->ti", x, FORMS[0], x)
        qk = np.fft.rfft(q, axis=0)[1 : N + 1] * (2 / m)
        acc += qk[:, :, None] * qk[:, None, :].conj() / (2 * DF)
    acc /= reps
    for lo, hi in ((0, 25), (25, 100), (100, 200)):
        for i, j in ((0, 0), (1, 1), (0, 1)):
            model = g[lo:hi, i, j].sum()
            mc = acc[lo:hi, i, j].sum()
            scale = np.sqrt(np.abs(g[lo:hi, i, i].sum() * g[lo:hi, j, j].sum()))
            assert abs(model - mc) < 0.08 * scale, (lo, hi, i, j, model, mc)


def test_aero_expectation_of_a_clipped_map_and_its_hessian(rng):
    # the seed-like map held at its range (ride heights clipped) against Monte Carlo, and the
    # Stein Hessian of the unclipped cubic against the Hessian at the mean (exact for a cubic:
    # the second derivative is linear in the ride heights)
    from aeroride.core.car import Aero, Polynomial2

    aero = Aero(
        1.0,
        1.225,
        0.025,
        0.05,
        Polynomial2(3.6, -12.0, -4.8, -200.0, -290.0, 80.0),
        balance=Polynomial2(0.41, 0.3, -0.3),
    )
    mean = np.array([[0.01, 0.04]])
    cov = np.array([[[1.0e-4, 0.5e-4], [0.5e-4, 2.0e-4]]])
    bounds = ((0.0, 0.05), (0.0, 0.1))
    cz, slope = aero_expectation(aero, mean, cov, order=31, bounds=bounds)
    h = rng.multivariate_normal(mean[0], cov[0], 400_000)
    hc = np.clip(h, [0.0, 0.0], [0.05, 0.1])
    czf, czr, dczf, dczr = aero.axle_coefficients(hc[:, 0], hc[:, 1])
    inside = (h > [0.0, 0.0]) & (h < [0.05, 0.1])
    for got, sample in (
        (cz[0, 0], czf),
        (cz[0, 1], czr),
        (slope[0, 0, 0], dczf[0] * inside[:, 0]),
        (slope[0, 1, 1], dczr[1] * inside[:, 1]),
    ):
        se = sample.std() / np.sqrt(sample.size)
        assert abs(got - sample.mean()) < 5 * se + 2e-3 * abs(sample.mean())
    _, _, hess, ok = aero_expectation(aero, mean, cov, order=3, hessian=True)
    assert ok.all()
    e = 1e-4
    for j in (0, 1):
        d = np.zeros(2)
        d[j] = e
        up = aero.axle_coefficients(mean[:, 0] + d[0], mean[:, 1] + d[1])
        dn = aero.axle_coefficients(mean[:, 0] - d[0], mean[:, 1] - d[1])
        for axle, k in ((0, 2), (1, 3)):
            fd = (np.stack(up[k], -1) - np.stack(dn[k], -1))[0] / (2 * e)
            assert_allclose(hess[0, axle, :, j], fd, rtol=1e-6, atol=1e-8)
