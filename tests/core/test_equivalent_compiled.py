"""The compiled twins of the equivalent analysis against the numpy routes they replace.

The fixed point's compiled pieces (the Gaussian moments of piecewise cubics, the axles' damper
sums, the mean-state Newton iteration, the kernel's pairs of output rows and its delays computed
once) repeat the arithmetic of numpy routes that the rest of the suite checks against outside
references (closed forms, Monte Carlo, the rig): the two routes must agree to rounding.
"""

import dataclasses

import numpy as np
import pytest

import aeroride as ar
from aeroride.core import _kernel as K
from aeroride.core import analysis as an
from aeroride.core import equivalent as E
from tests.core.test_compiled_routes import _mixed_car

pytestmark = pytest.mark.skipif(
    K.backend_in_use() != "numba", reason="numba not installed or switched off"
)


def _numpy_elements(monkeypatch) -> None:
    """Every compiled element route off (the kernel stays compiled)."""
    monkeypatch.setattr(E, "_compiled_gaussian", lambda: None)


def test_compiled_gaussian_moments_are_the_numpy_recursion(example_car):
    rng = np.random.default_rng(3)
    spring = E.element_curve(example_car.front.springs[0], loop_mid=True)
    damper = E._wheel_damper(example_car.rear.springs[0]).curve()
    for curve in (spring, damper):
        mu = rng.normal(0.0, 0.02, 400)
        sigma = np.abs(rng.normal(0.0, 0.01, 400))
        sigma[:40] = 0.0  # the tangent limit, at a break too (mean of the one-sided slopes)
        mu[:5] = curve.breaks[0]
        pairs = zip(curve._gaussian(mu, sigma), curve._gaussian_numpy(mu, sigma), strict=True)
        for got, want in pairs:
            assert np.abs(got - want).max() <= 1e-13 * np.abs(want).max()
    grid = spring.gaussian(mu[:6].reshape(2, 3), 0.004)  # broadcast, shape kept
    assert grid.mean.shape == (2, 3)


def test_damper_sums_are_the_numpy_loop(example_car, monkeypatch):
    car = _mixed_car(example_car)  # two elements on each axle
    sv = np.linspace(0.0, 0.4, 31)
    fast = [E.axle_damper_equivalent(a, sv) for a in (car.front, car.rear)]
    _numpy_elements(monkeypatch)
    for axle, got in zip((car.front, car.rear), fast, strict=True):
        want = E.axle_damper_equivalent(axle, sv)
        for g, w in zip(got, want, strict=True):
            np.testing.assert_allclose(g, w, rtol=1e-13, atol=1e-9)


@pytest.mark.parametrize("mixed", [False, True])
def test_fixed_point_with_compiled_elements_is_the_numpy_one(example_car, monkeypatch, mixed):
    """The whole fixed point (mean-state Newton, dampers, moments compiled) against the same
    iteration with every element route in numpy: the balance and the pitch-moment aero split,
    one and two elements per axle."""
    car = _mixed_car(example_car) if mixed else example_car
    lin = ar.linearise(ar.sweep(car, np.linspace(0.0, 70.0, 8)))
    resp = ar.response(lin, ar.iso8608("C"))
    calls = []
    original = an._mean_compiled
    monkeypatch.setattr(an, "_mean_compiled", lambda *a: calls.append(original(*a)) or calls[-1])
    fast = an.equivalent_linearisation(resp)
    ran = [c is not None for c in calls]
    # the compiled Newton ran; on the mixed car a front tyre's unclipped mean load goes negative
    # at the top speed in the first evaluations, where the numpy loop takes over
    assert all(ran) if not mixed else (any(ran) and not all(ran))
    _numpy_elements(monkeypatch)
    slow = an.equivalent_linearisation(resp)
    np.testing.assert_array_equal(fast.iterations, slow.iterations)
    for f in dataclasses.fields(slow):
        want = getattr(slow, f.name)
        if want is None:
            continue
        got = getattr(fast, f.name)
        if want.dtype.kind in "bi":
            np.testing.assert_array_equal(got, want, err_msg=f.name)
            continue
        assert np.abs(got - want).max() <= 1e-9 * max(np.abs(want).max(), 1e-300), f.name


def test_mean_newton_hands_over_where_it_does_not_apply(example_car, monkeypatch):
    """A spring closure or an aeromap range the compiled Newton does not carry: numpy."""
    state = (np.zeros((1, 2)),) * 7 + (np.zeros(1, dtype=bool),) + (np.zeros((1, 2)),)
    state += (np.ones(1), np.ones(2), np.ones(2), np.zeros((1, 2, 2)))
    monkeypatch.setattr(an, "AERO_RANGE", True)
    assert an._mean_compiled(example_car, state, 1e-6) is None
    monkeypatch.setattr(an, "AERO_RANGE", False)
    monkeypatch.setattr(E, "SPRING_CLOSURE", "potential")
    assert an._mean_compiled(example_car, state, 1e-6) is None


def test_row_pair_sums_are_fused_sums_pair_by_pair(example_response):
    lin, freq = example_response.linear, example_response.freq[::2]
    cm = np.ascontiguousarray(lin.Cm[:, [0, 1, 4, 5]])
    rows, pf = K._compiled_pairs(lin, cm)
    d = lin.Dm[rows][:, [0, 1, 4, 5]]
    scale, shape = K.road_factors(example_response.road, freq, lin.speed[rows])
    w = np.stack([np.full(freq.size, freq[1] - freq[0]), freq])
    got = K.row_pair_sums(freq, pf, d, lin.tau[rows], scale, shape, w)
    delays = K.delay_rows(freq, lin.tau)
    pre = K.row_pair_sums(freq, pf, d, lin.tau[rows], scale, shape, w, delays, rows)
    np.testing.assert_array_equal(pre, got)  # the same delays, computed beforehand
    for r in range(2):
        cut = slice(4 * r, 4 * r + 4)
        sub = K.PairForm(pf.p, pf.q, pf.a[..., cut], pf.b[..., cut], pf.ok)
        dr = d[:, 2 * r : 2 * r + 2]
        want = K.fused_sums(freq, sub, dr, np.zeros_like(dr), lin.tau[rows], scale, shape, w)
        np.testing.assert_array_equal(got[:, r], want)  # the same operations
        with K.prefer("numpy"):
            np.testing.assert_allclose(
                K.row_pair_sums(freq, pf, d, lin.tau[rows], scale, shape, w)[:, r],
                want,
                rtol=1e-10,
            )
    with K.prefer("numpy"):
        np.testing.assert_allclose(K.delay_rows(freq, lin.tau), delays, rtol=0, atol=1e-12)


def test_tyre_gain_and_liftoff_are_the_numpy_ones(monkeypatch):
    m = np.array([[3000.0, 200.0], [-150.0, 0.0], [40.0, 5000.0], [-1e5, 1.0]])
    s = np.array([[400.0, 900.0], [300.0, 0.0], [0.0, 0.0], [10.0, 1e-3]])
    gain, liftoff = an._tyre_rates(m, s)
    _numpy_elements(monkeypatch)
    want_gain, want_liftoff = an._tyre_rates(m, s)
    np.testing.assert_allclose(gain, want_gain, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(liftoff, want_liftoff, rtol=1e-13, atol=1e-15)
    assert liftoff[3, 0] == 1.0 and gain[2, 1] == 1.0  # in the air; no spread
