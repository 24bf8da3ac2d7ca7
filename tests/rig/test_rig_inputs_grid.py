"""The road synthesis on a uniform grid (one batch of inverse FFTs) against the sum of harmonics.

Reference: the definition of a harmonic input, ``u_a(t) = w(t - s_a) Re sum_k g_ka c_k
exp(j w_k (t - s_a))`` with s_a the axle's delay, g_ka its contact filter gain and w the
raised-cosine fade ``0.5 - 0.5 cos(pi x)`` over the first half of the warm-up, summed directly
at randomly chosen times of the grid (no FFT, no tiling), and its time derivative by hand.
"""

from __future__ import annotations

import numpy as np
import pytest

import aeroride as ar
from aeroride.core import rig


def _exact(inp, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Heights and rates (len(t), 2) by the direct sum of the harmonics."""
    w_k = 2 * np.pi * inp.k / inp.period
    lo, hi = -inp.warmup, -0.5 * inp.warmup
    u, du = np.empty((t.size, 2)), np.empty((t.size, 2))
    for a, shift in enumerate((0.0, inp.delay)):
        gain = 1.0 if inp.contact_gain is None else inp.contact_gain[:, a]
        ts = t - shift
        e = (inp.coef * gain)[None, :] * np.exp(1j * np.outer(ts, w_k))
        p, dp = e.real.sum(axis=1), (1j * w_k * e).real.sum(axis=1)
        x = np.clip((ts - lo) / (hi - lo), 0.0, 1.0)
        fade = 0.5 - 0.5 * np.cos(np.pi * x)
        dfade = np.where((x > 0) & (x < 1), 0.5 * np.pi / (hi - lo) * np.sin(np.pi * x), 0.0)
        u[:, a], du[:, a] = fade * p, fade * dp + dfade * p
    return u, du


@pytest.mark.parametrize(
    ("speed", "wheelbase", "lengths"),
    [
        (37.3, 2.7, (0.12, 0.18)),  # a delay of no whole number of samples, unequal tyres
        (50.0, 2.5, (0.1, 0.1)),  # L/V = 0.05 s = 125 samples: the rear rolled from the front
        (50.0, 2.5, (0.0, 0.0)),
    ],
)
def test_grid_sampling_is_the_sum_of_harmonics(speed, wheelbase, lengths):
    inp = rig.road_input(
        ar.iso8608("C"), speed, wheelbase, duration=2.0, band=(0.5, 40.0), warmup=1.0, seed=5
    )
    inp = inp.enveloped(lengths, speed)
    rng = np.random.default_rng(11)
    m = 5000  # samples per period: dt = 0.4 ms
    dt = inp.period / m
    t = -1.0 + dt * np.arange(int(2.6 * m))  # from the warm-up's start, tiled past one period
    u, du = inp.sample(t)
    idx = np.concatenate([rng.integers(0, t.size, 150), rng.integers(0, 1500, 100)])  # + the fades
    ref_u, ref_du = _exact(inp, t[idx])
    np.testing.assert_allclose(u[idx], ref_u, rtol=0, atol=1e-12 * np.abs(ref_u).max())
    np.testing.assert_allclose(du[idx], ref_du, rtol=0, atol=1e-12 * np.abs(ref_du).max())
    # the same times in pieces (a grid starting elsewhere) and off the grid give the same road
    part = slice(1234, 4321)
    np.testing.assert_allclose(inp.sample(t[part])[0], u[part], rtol=0, atol=1e-12 * inp.rms)
    spline = inp.sample(t[idx])[0]  # not a uniform grid: the periodic spline, 1e-6
    np.testing.assert_allclose(spline, ref_u, rtol=0, atol=1e-6 * np.abs(ref_u).max())
