"""The full car's compiled rig (numba) against the interpreter, its batches, its fallback, and the
bump stops' hysteresis loops against the half car's rig.

Both routes run the same functions of ``aeroride.core.fullcar.rig_rhs``; the reference for the
compiled one is the interpreter's run of those functions on Python floats (IEEE doubles in the
same order), so the states agree to rounding. The physics of those functions is checked against
``model.generalised_forces`` in test_fullcar_rig.py (the right-hand side at random states) and
against the half car's own rig here (the loops, which the model takes on their loading curve).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import aeroride
from aeroride.core import rig as half
from aeroride.core.fullcar import rig_fast, with_corner
from aeroride.core.fullcar.inputs import kerb_tracks, road_tracks
from aeroride.core.fullcar.rig import RigAero, rig_run, rig_runs
from aeroride.core.rig import fast as half_fast
from aeroride.errors import RigError
from aeroride.io.fullcar import load_full_car
from tests.rig.rig_cars import hysteretic

V = 150 / 3.6
needs_numba = pytest.mark.skipif(not rig_fast.available(), reason="numba is not installed")


@pytest.fixture(scope="module")
def busy():
    """The example full car (knee dampers, bump stops, bars) with everything the right-hand side
    has: a front heave element with a hysteresis loop, loops on the corner stops, a roll damper,
    the aero roll moment and one corner of its own (a stiffer spring, a lower ride height)."""
    full = load_full_car()
    front = full.car.front
    heave = dataclasses.replace(front.springs[0], count=1, rate=3e4, bump_stop_gap=0.002)
    car = dataclasses.replace(
        full.car, front=dataclasses.replace(front, springs=(*front.springs, heave))
    )
    car = hysteretic(car, share=0.6)
    full = dataclasses.replace(full, car=car, roll_damper_front=800.0, roll_moment_derivative=0.3)
    return with_corner(full, 3, rate=1.2 * full.corners[3][0].rate, static_ride_height=0.028)


def _runs(full, compiled):
    """A rough two-track road (tyres leave the ground, bump stops close) with the aeromap, and
    the seed's left kerb with held loads and a roll moment; 0.4 s each after 0.1 s."""
    road = road_tracks(full, aeroride.iso8608("C"), V, coherency=0.5, duration=0.4, scale=4.0,
                       warmup=0.1)  # fmt: skip
    kerb = kerb_tracks(full, V, height=0.03, settle=0.1)
    aero = ["map", RigAero("loads", downforce=3000.0, balance=0.4, roll_moment=200.0)]
    return rig_runs(full, V, [road, kerb], aero=aero, compiled=compiled)


@needs_numba
def test_compiled_runs_equal_the_interpreted_ones(busy):
    mine, ref = _runs(busy, True), _runs(busy, False)
    for a, b in zip(mine, ref, strict=True):
        for name in ("q", "dq", "contact_load", "suspension_load", "aero_load"):
            x, y = getattr(a.sim, name), getattr(b.sim, name)
            assert x.shape == y.shape and np.all(np.isfinite(x))
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12 * np.abs(y).max(), err_msg=name)
    # the branches were taken: tyres off the ground, bump stops closed (front gap 3 mm at the
    # spring, motion ratio 0.53: 5.7 mm at the wheel), the loops unloading
    road = ref[0].sim
    assert (road.contact_load <= 0).any()
    assert road.wheel_travel[:, :2].max() > 0.003 / 0.53


def _axles(full):
    return [dataclasses.replace(full, car=hysteretic(full.car, share=s)) for s in (0.4, 1.0)]


def test_hysteresis_loops_on_a_two_sided_kerb_are_the_half_cars():
    # the half car's rig evaluates the loop of each bump stop on its axle's travel (its own
    # right-hand side, interpreted); a symmetric full car on the two-sided kerb is that car, each
    # axle's load the sum of its two corners'. share 1.0: no loop (the loading curve both ways)
    speed, kw = 150 / 3.6, dict(height=0.03, ramp_length=0.2, settle=0.3)
    loads = []
    for full in _axles(load_full_car()):
        mine = rig_run(full, speed, kerb_tracks(full, speed, side="both", **kw))
        ref = half.simulate(full.car, speed, half.kerb_input(speed, full.car.wheelbase, **kw),
                            compiled=False)  # fmt: skip
        axle = mine.sim.contact_load @ np.array([[1, 0], [1, 0], [0, 1], [0, 1]])
        n = min(axle.shape[0], ref.contact.shape[0])
        np.testing.assert_allclose(axle[:n], ref.contact[:n], atol=1e-6 * ref.contact.max())
        np.testing.assert_allclose(mine.sim.q[:n, 1], ref.state[:n, 1], atol=1e-9)  # pitch
        loads.append(mine.sim.suspension_load)
    # the loop unloads the stops at 40 % while they extend: the strike's loads differ
    assert np.abs(loads[0] - loads[1]).max() > 0.05 * np.abs(loads[1]).max()


@needs_numba
def test_a_batch_of_setups_and_speeds_is_each_run_alone():
    # two set-ups (the second with a softer front left spring) at two speeds, on threads: each
    # run is the run made alone, to the last bit (the same compiled loop on its own arrays)
    full = load_full_car()
    soft = with_corner(full, 0, rate=0.8 * full.corners[0][0].rate)
    speeds = [V, 0.8 * V]
    inps = [kerb_tracks(f, v, settle=0.2) for f, v in zip((full, soft), speeds, strict=True)]
    batch = rig_runs([full, soft], speeds, inps, parallel=True)
    for f, v, inp, got in zip((full, soft), speeds, inps, batch, strict=True):
        alone = rig_run(f, v, inp)
        np.testing.assert_array_equal(got.sim.q, alone.sim.q)
        np.testing.assert_array_equal(got.sim.contact_load, alone.sim.contact_load)
    peak = [r.sim.contact_load[:, 0].max() for r in batch]  # the runs differ: not one run twice
    assert abs(peak[0] - peak[1]) > 100.0


def test_without_numba_the_rig_runs_in_the_interpreter(monkeypatch):
    full = load_full_car()
    inp = kerb_tracks(full, V, settle=0.05)
    monkeypatch.setattr(half_fast, "_import_numba", lambda: None)
    half_fast.reset()
    rig_fast.reset()
    try:
        assert not rig_fast.available()
        got = rig_run(full, V, inp)
        ref = rig_run(full, V, inp, compiled=False)
        np.testing.assert_array_equal(got.sim.q, ref.sim.q)
        with pytest.raises(RigError, match="numba"):
            rig_run(full, V, inp, compiled=True)
    finally:
        monkeypatch.undo()
        half_fast.reset()
        rig_fast.reset()


def test_a_grid_aeromap_is_read_as_the_model_reads_it():
    # the half car's grid records (bicubic cells) in the full car's right-hand side, both routes,
    # against model.generalised_forces (the map's own GridAeromap.evaluate) at random states
    from aeroride.core.fullcar import model
    from aeroride.core.fullcar.simulation import make_forces
    from tests.rig.test_rig_grid_aeromap import _grid_car

    base = load_full_car()
    full = dataclasses.replace(base, car=dataclasses.replace(base.car, aero=_grid_car().aero))
    rng = np.random.default_rng(1)
    q, dq = rng.normal(0, 0.005, (50, 7)), rng.normal(0, 0.1, (50, 7))
    u, du = rng.normal(0, 0.005, (50, 4)), rng.normal(0, 0.1, (50, 4))
    ref = model.generalised_forces(full, V, q, dq, u, du, lift_off=True)
    for compiled in (False, True) if rig_fast.available() else (False,):
        got = make_forces(full, V, aeromap_range=None, compiled=compiled)(q, dq, u, du)
        np.testing.assert_allclose(got[0], ref[0], rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(got[1], ref[1], rtol=1e-12, atol=1e-9)
