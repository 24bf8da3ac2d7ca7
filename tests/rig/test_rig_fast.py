"""The compiled rig (numba) against the interpreter, and the interpreter alone without numba.

Both paths run the same functions of ``aeroride.core.rig.rhs``; the reference for the compiled
path is the interpreter's run of those functions on Python floats (IEEE double arithmetic in
the same order), so the states must agree to rounding. The physics of that function is checked
against the core's equations in test_rig_rhs.py.
"""

from __future__ import annotations

import multiprocessing

import numpy as np
import pytest

import aeroride as ar
from aeroride.core import rig
from aeroride.core.rig import fast
from aeroride.errors import RigError

KPH = 1 / 3.6
V = 200 * KPH

# a string condition: evaluated when a test runs, so collection does not import numba
needs_numba = pytest.mark.skipif("not fast.available()", reason="numba is not installed")


@pytest.fixture(scope="module")
def car():
    return ar.load_car()


def _inputs(car):
    L = car.wheelbase
    x = np.linspace(0.0, 60.0, 601)  # [m] about 1.1 s at 200 km/h
    z = 0.004 * np.sin(2 * np.pi * x / 7.0) + 0.002 * np.sin(2 * np.pi * x / 1.3)
    return {
        "road": rig.road_input(ar.iso8608("C"), V, L, duration=1.0, warmup=0.3, seed=2),
        "rough": rig.road_input(ar.iso8608("C"), V, L, duration=1.0, warmup=0.3, scale=4.0),
        "profile": rig.profile_input(x, z, V, L, warmup=0.3),
        "sweep": rig.sweep_input(f_start=2.0, f_end=25.0, sweep_time=1.5, tail=0.3),
        "kerb": rig.kerb_input(V, L, settle=0.6),
    }


CASES = [
    ("road", {}),
    ("rough", {}),  # tyres off the ground most of the time: the lift-off branch
    ("rough", {"lift_off": False}),
    ("profile", {}),
    ("sweep", {}),
    ("kerb", {}),
    ("kerb", {"lift_off": False}),
    ("road", {"aero_on_road": True}),
    ("road", {"aero": "steady"}),
    ("road", {"aeromap_range": None}),
    ("road", {"output_step": 4e-3}),
]


def _same(a, b):
    """States and loads equal to rounding (relative to the largest magnitude)."""
    for name in ("state", "contact", "suspension", "aero"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-12 * np.abs(x).max(), err_msg=name)


@needs_numba
@pytest.mark.parametrize(("kind", "opts"), CASES)
def test_compiled_equals_interpreter(car, kind, opts):
    inp = _inputs(car)[kind]
    a = rig.simulate(car, V, inp, compiled=True, **opts)
    b = rig.simulate(car, V, inp, compiled=False, **opts)
    _same(a, b)
    if kind == "rough" and opts.get("lift_off", True):
        assert a.lift_off_share.min() > 0.1  # the branch is exercised


@needs_numba
@pytest.mark.parametrize(("vectorise", "parallel"), [(False, False), (True, False), (False, True)])
def test_compiled_batch_equals_interpreter(car, vectorise, parallel):
    """A compiled batch, each run on its own or on one common grid, run after run or in
    parallel over the runs (prange)."""
    speeds = np.array([120.0, 170.0, 230.0]) * KPH
    L = car.wheelbase
    ins = [
        rig.road_input(ar.iso8608("C"), s, L, duration=0.6, warmup=0.2 + 0.1 * i, seed=i)
        for i, s in enumerate(speeds)
    ]
    a = rig.simulate_batch(car, speeds, ins, vectorise=vectorise, compiled=True, parallel=parallel)
    b = rig.simulate_batch(car, speeds, ins, vectorise=vectorise, compiled=False)
    for x, y in zip(a, b, strict=True):
        _same(x, y)
    one = rig.simulate(car, speeds[1], ins[1], compiled=True)
    if not vectorise:  # a run of a batch is the run on its own
        np.testing.assert_array_equal(a[1].state, one.state)


@needs_numba
def test_bump_stops_reached_in_kerb_case(car):
    """The kerb strike closes a bump stop, so the comparison above covers the PCHIP branch."""
    res = rig.simulate(car, V, _inputs(car)["kerb"], compiled=True)
    gaps = [e.bump_stop_gap / e.motion_ratio for e in car.front.springs if e.bump_stop]
    assert res.wheel_travel[:, 0].max() > min(gaps)


def test_fallback_without_numba(car, monkeypatch):
    """With numba made unavailable the rig runs in the interpreter, and compiled=True says why."""
    monkeypatch.setattr(fast, "_import_numba", lambda: None)
    fast.reset()
    try:
        assert not fast.available()
        inp = _inputs(car)["kerb"]
        res = rig.simulate(car, V, inp)
        assert res.state.shape[0] == res.time.size and np.all(np.isfinite(res.state))
        ref = rig.simulate(car, V, inp, compiled=False)
        np.testing.assert_array_equal(res.state, ref.state)
        with pytest.raises(RigError, match="numba"):
            rig.simulate(car, V, inp, compiled=True)
    finally:
        monkeypatch.undo()
        fast.reset()


def test_env_switch_turns_the_compiled_path_off(monkeypatch):
    monkeypatch.setenv("AERORIDE_NO_NUMBA", "1")
    fast.reset()
    try:
        assert fast.kernels() is None
    finally:
        monkeypatch.undo()
        fast.reset()


@pytest.mark.parametrize("compiled", [False, pytest.param(True, marks=needs_numba)])
def test_a_diverging_run_is_nan_from_where_it_left_the_floats(car, compiled):
    """A start velocity of 1e200 m/s overflows IEEE doubles within the first step (the aeromap
    squares ride heights of ~1e197 m): the record keeps the finite start and is NaN after."""
    x0 = rig.equilibrium_state(car, V).copy()
    x0[4] = 1e200  # [m/s] heave rate
    res = rig.simulate(
        car, V, rig.ZeroInput(duration=0.01), initial=x0, aeromap_range=None, compiled=compiled
    )
    assert res.diverged and res.diverged_at == pytest.approx(res.step)
    np.testing.assert_array_equal(res.state[0], x0)
    assert np.all(np.isnan(res.state[1:]))


def _contact_rms(args):
    car, v, inp = args
    return rig.simulate(car, v, inp).contact_rms


@needs_numba
def test_compiled_runs_survive_a_fork(car):
    """Studies run in forked worker processes: compiled runs (the default, without numba's
    thread pool) in the parent must not break forked children, which give the same numbers."""
    inp = rig.road_input(ar.iso8608("C"), V, car.wheelbase, duration=0.3, warmup=0.1)
    ref = rig.simulate_batch(car, [V, 0.9 * V], inp)
    ctx = multiprocessing.get_context("fork")
    with ctx.Pool(2) as pool:
        got = pool.map(_contact_rms, [(car, V, inp), (car, 0.9 * V, inp)])
    for r, g in zip(ref, got, strict=True):
        np.testing.assert_array_equal(r.contact_rms, g)
