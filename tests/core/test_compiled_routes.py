"""The compiled twins of the tangent analysis against the numpy routes they replace.

Each compiled piece (the sweep's Newton speed by speed, the modes' DOF assignment, the kernel's
pole pairs, the spring table of all elements) repeats the arithmetic of a numpy route that the
rest of the suite checks against outside references (hand computations, the equations of
motion, python-control, finite differences): here the two routes must agree, bit for bit where
the operations are the same and to rounding where only the order of a sum differs.
"""

import dataclasses

import numpy as np
import pytest

import aeroride as ar
from aeroride.core import _kernel as K
from aeroride.core import elements as el
from aeroride.core import modes as M
from aeroride.core import quasistatic as qs
from aeroride.core.aeromap_grid import GridAeromap
from aeroride.core.car import BumpStop, Polynomial2, SpringElement
from aeroride.core.response import residues

pytestmark = pytest.mark.skipif(
    K.backend_in_use() != "numba", reason="numba not installed or switched off"
)

STATE_FIELDS = ("fs", "ks", "h", "fa", "r", "jac")


def _mixed_car(car):
    """The example with a heave element (its own bump stop) at the front, a rear corner without
    a bump stop beside a stiffer one, and the aero split by a pitch moment with cross terms."""
    stop = BumpStop(travel=(0.0, 0.002, 0.004, 0.006), force=(0.0, 300.0, 1100.0, 2600.0))
    heave = SpringElement(rate=60000.0, motion_ratio=0.9, bump_stop_gap=0.004, bump_stop=stop)
    front = dataclasses.replace(car.front, springs=(*car.front.springs, heave))
    plain = dataclasses.replace(car.rear.springs[0], bump_stop=None, bump_stop_gap=0.0)
    rear = dataclasses.replace(car.rear, springs=(plain, car.rear.springs[0]))
    cm = Polynomial2(c0=2.1, f=-7.0, r=-8.0, ff=-90.0, rr=-200.0, fr=40.0)
    aero = dataclasses.replace(car.aero, balance=None, pitch_moment=cm)
    return dataclasses.replace(car, front=front, rear=rear, aero=aero)


@pytest.fixture(scope="module")
def mixed_car(example_car):
    return _mixed_car(example_car)


@pytest.mark.parametrize("which", ["example", "mixed"])
def test_compiled_newton_is_the_numpy_newton(which, example_car, mixed_car):
    car = example_car if which == "example" else mixed_car
    speed = ar.default_speeds()
    q = 0.5 * car.aero.air_density * speed**2
    s0 = np.zeros((speed.size, 2))
    s_c, st_c, _ = qs._fast_newton(car, q, s0, qs._TOL, qs._MAX_ITER)
    s_n, st_n, norm_n = qs._numpy_newton(car, q, s0, qs._TOL, qs._MAX_ITER)
    assert np.all(norm_n <= qs._TOL)  # a real equilibrium at every speed, not two failures
    # the same operations in the same order: the same numbers
    np.testing.assert_allclose(s_c, s_n, rtol=1e-14, atol=1e-18)
    for name in STATE_FIELDS:
        np.testing.assert_allclose(
            getattr(st_c, name), getattr(st_n, name), rtol=1e-13, atol=1e-9, err_msg=name
        )


def test_sweep_by_either_route_is_the_same(mixed_car):
    fast = ar.sweep(mixed_car)
    with K.prefer("numpy"):
        slow = ar.sweep(mixed_car)
        assert qs._fast_newton(mixed_car, np.ones(1), np.zeros((1, 2)), 1e-9, 100) is None
    for f in ("wheel_travel", "ride_height", "contact_load", "axle_rate", "bump_stop_force"):
        np.testing.assert_allclose(getattr(fast, f), getattr(slow, f), rtol=1e-13, err_msg=f)
    for a, b in zip(fast.bump_stop_contact_speed, slow.bump_stop_contact_speed, strict=True):
        assert (a is None) == (b is None) and (a is None or abs(a - b) < 1e-9)
    assert fast.warnings == slow.warnings


def test_a_grid_aeromap_keeps_the_numpy_route(example_car):
    hf, hr = (
        x.ravel() for x in np.meshgrid(np.linspace(-0.02, 0.02, 5), np.linspace(-0.03, 0.03, 7))
    )
    grid = GridAeromap(hf, hr, example_car.aero.downforce.value(hf, hr))
    car = dataclasses.replace(
        example_car, aero=dataclasses.replace(example_car.aero, downforce=grid)
    )
    assert qs._scalar_tables(car) is None
    assert qs._scalar_tables(example_car) is not None


def test_spring_table_is_element_force_element_by_element(mixed_car):
    rng = np.random.default_rng(4)
    s = rng.uniform(-0.03, 0.06, (500, 2))  # open, inside the tables and beyond them
    force, rate, fb, x = el.spring_table(mixed_car).evaluate(s)
    f_ref, k_ref = el.wheel_forces(mixed_car, s)
    np.testing.assert_array_equal(force, f_ref)
    np.testing.assert_array_equal(rate, k_ref)
    channels = [(i, e) for i, a in enumerate((mixed_car.front, mixed_car.rear)) for e in a.springs]
    for j, (i, e) in enumerate(channels):
        np.testing.assert_array_equal(fb[:, j], el.element_force(e, s[:, i])[2])
        if e.bump_stop is not None:
            np.testing.assert_array_equal(x[:, j], e.motion_ratio * s[:, i] - e.bump_stop_gap)
        else:
            assert np.all(x[:, j] < 0)  # no bump stop: never in contact


def _shares(lin):
    lam, vec = lin.eig
    masses = np.diagonal(lin.M, axis1=1, axis2=2)
    energy = masses[:, :, None] * np.abs(vec[:, 4:, :]) ** 2
    return energy / energy.sum(axis=1, keepdims=True), lam


def test_compiled_modes_choose_as_numpy_on_the_example(example_linear):
    share, lam = _shares(example_linear)
    assert np.count_nonzero(lam.imag == 0) > 0  # overdamped modes: the pairing of real roots
    for got, want in zip(M._compiled_modes(share, lam), M._numpy_modes(share, lam), strict=True):
        # the same choice of roots; |lambda| by the compiled hypot can differ in the last bit
        np.testing.assert_allclose(got, want, rtol=1e-15, atol=0.0)


def test_compiled_modes_choose_as_numpy_on_random_roots_with_ties():
    rng = np.random.default_rng(7)
    for trial in range(200):
        nr = int(rng.choice([0, 2, 4, 6, 8]))
        z = rng.normal(size=(8 - nr) // 2) + 1j * np.abs(rng.normal(size=(8 - nr) // 2))
        lam = np.concatenate([z, np.conj(z), rng.normal(size=nr) + 0j])
        rng.shuffle(lam)
        share = rng.random((1, 4, 8))
        if trial % 2:
            share = np.round(share, 1)  # repeated values: the first maximum must win
        share /= share.sum(axis=1, keepdims=True)
        got = M._compiled_modes(share, lam[None])
        want = M._numpy_modes(share, lam[None])
        for g, w in zip(got, want, strict=True):
            np.testing.assert_allclose(g, w, rtol=1e-15, atol=0.0, err_msg=str(trial))


def test_compiled_pairs_are_the_pair_form_of_the_residues(example_linear):
    rows, pairs = K._compiled_pairs(example_linear)
    ok, lam, res = residues(example_linear)
    ref = K.pair_form(lam, res)
    np.testing.assert_array_equal(rows, np.flatnonzero(ok)[ref.ok])
    for name in ("p", "q", "a", "b"):
        got, want = getattr(pairs, name), getattr(ref, name)[ref.ok]
        assert np.abs(got - want).max() <= 1e-14 * np.abs(want).max(), name


def test_ride_height_sums_by_the_kernel_are_the_numpy_chain(example_response):
    from aeroride.core import clearance as C

    lin, freq = example_response.linear, example_response.freq
    road, lengths = C._tyre_filter(lin, example_response.road)
    w = np.stack([C.simpson_weights(freq), np.linspace(0.0, 1.0, freq.size)])
    sums, rest = C._kernel_sums(lin, road, freq, w, lengths)
    assert rest.size == 0
    want = C._chain_sums(lin, road, freq, w, lengths)
    np.testing.assert_allclose(sums, want, rtol=1e-12, atol=1e-30)
    rows = [2, 17, 46]
    np.testing.assert_allclose(
        C._variance_sums(lin, road, freq, w, lengths, rows), want[rows], rtol=1e-12
    )
    assert C._kernel_sums(lin, road, freq, w, (0.1, 0.1)) is None  # the tyre filter: numpy


def test_motion_variance_by_the_kernel_is_the_numpy_chain(example_response):
    from aeroride.core import response as R

    lin, freq, road = example_response.linear, example_response.freq, example_response.road
    rows = [0, 6, 20, 46]  # at rest, 30, 100 and 230 km/h
    lin, speed = lin.rows(rows), lin.speed[rows]  # (the sweep stays whole)
    got = R.motion_variance(lin, speed, road, freq)
    want = R._chain_motion_variance(lin, speed, road, freq)
    assert np.all(want[0] == 0) and np.all(want[1:] > 0)  # no road PSD at rest
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=0.0)
    with K.prefer("numpy"):  # the chain itself when the kernel is not in use
        np.testing.assert_array_equal(R.motion_variance(lin, speed, road, freq), want)


def test_no_equilibrium_is_found_alike_by_both_routes():
    """A front downforce growing as the car drops (Cz = c0 + ff dhf^2) beats the suspension
    above a speed (test_quasistatic's hand-derived limit): both routes fail there alike (and
    the sweep's EquilibriumError, tested there, comes from the compiled one)."""
    from conftest import KPH, make_car

    car = make_car(
        static_ride_height=(0.12, 0.12),
        downforce=Polynomial2(c0=3.0, ff=2.0e4),
        balance=Polynomial2(c0=1.0),
    )
    speed = np.array([0.0, 100, 200, 300]) * KPH
    s_c, r_c, ok_c = qs.solve_equilibrium(car, speed)
    with K.prefer("numpy"):
        s_n, r_n, ok_n = qs.solve_equilibrium(car, speed)
    assert ok_n.any() and not ok_n.all()
    np.testing.assert_array_equal(ok_c, ok_n)
    np.testing.assert_allclose(s_c, s_n, rtol=1e-13, atol=1e-15, equal_nan=True)
    np.testing.assert_allclose(r_c, r_n, rtol=1e-12, atol=1e-9, equal_nan=True)
