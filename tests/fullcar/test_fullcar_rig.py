"""The full car's seven-post rig: statics of warp and single-post inputs, the linear FRF."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.integrate import cumulative_simpson

import aeroride
from aeroride.core.fullcar import FullCar, linearise, sweep
from aeroride.core.fullcar.response import frf
from aeroride.core.fullcar.rig import sines, single_post_kerb, stepped_sine
from aeroride.core.fullcar.simulation import run
from aeroride.errors import InputError

SPEED = 150 / 3.6


def _plain(bars=(0.0, 0.0), track_rear=1.465):
    """The example car without bump stops and with linear dampers (each at its rate at 0 m/s):
    linear springs, so statics have closed forms, and a linear car for the FRF checks."""
    car = _linear_damper_car(aeroride.load_car())

    def strip(axle):
        springs = tuple(dataclasses.replace(e, bump_stop=None) for e in axle.springs)
        return dataclasses.replace(axle, springs=springs)

    car = dataclasses.replace(car, front=strip(car.front), rear=strip(car.rear))
    return FullCar(car=car, roll_inertia=90.0, track_front=1.58, track_rear=track_rear,
                   anti_roll_bar_front=bars[0], anti_roll_bar_rear=bars[1])  # fmt: skip


def _series(full):
    """Spring and tyre in series per corner, front and rear [N/m]."""
    out = []
    for axle in (full.car.front, full.car.rear):
        kw = axle.springs[0].motion_ratio ** 2 * axle.springs[0].rate
        kt = 0.5 * axle.tyre_rate
        out.append(kw * kt / (kw + kt))
    return out


def test_quasi_static_warp_loads_the_diagonals_as_statics_says():
    # posts (A, -A, -A, A); the body rolls until the front and rear roll moments balance:
    # k_f tf (A - tf th/2) = k_r tr (A + tr th/2), then dF_FL = k_f (A - tf th/2) and
    # dF_RL = -k_r (A + tr th/2) (statics of a rigid body on four spring-tyre legs)
    full = _plain()
    kf, kr = _series(full)
    tf, tr = full.track_front, full.track_rear
    th = 2 * (kf * tf - kr * tr) / (kf * tf**2 + kr * tr**2)  # per unit A
    expected = np.array([kf * (1 - tf * th / 2), -kf * (1 - tf * th / 2),
                         -kr * (1 + tr * th / 2), kr * (1 + tr * th / 2)])  # fmt: skip
    # 0.2 Hz is quasi-static for this car (body modes above 1.5 Hz: (0.2/1.5)^2 < 2 %, and the
    # fit takes the in-phase part); RK4 at 4 ms resolves the 25 Hz wheel hop (omega*h = 0.6)
    res = stepped_sine(full, SPEED, "warp", [0.2], aero="loads", periods=1, settle=1.0,
                       max_step=4e-3)  # fmt: skip
    np.testing.assert_allclose(res.contact_load[0].real, expected, rtol=5e-3)
    assert res.q[0, 2].real == pytest.approx(th, rel=5e-3)


def test_quasi_static_single_post_is_a_quarter_warp():
    # a four-legged table with one leg lifted: heave, pitch and roll of the lift move the body
    # freely, only its warp part (a quarter of a warp input) loads the legs. With equal tracks
    # (1, 0, 0, 0) = (heave + pitch + roll + warp) / 4 and the first three are rigid-body
    # motions; with unequal tracks the roll pattern itself holds some warp
    full = _plain(bars=(6e4, 3e4), track_rear=1.58)
    res = sines(full, SPEED, {"one": [1.0, 0, 0, 0], "warp": "warp"}, [0.2], aero="loads",
                periods=1, settle=1.0, max_step=4e-3)  # fmt: skip
    one, warp = res["one"], res["warp"]
    np.testing.assert_allclose(one.contact_load.real, 0.25 * warp.contact_load.real, rtol=5e-3)


@pytest.mark.slow
def test_heave_posts_at_8_hz_follow_the_linear_frf():
    full = _plain(bars=(6e4, 3e4))
    res = stepped_sine(full, SPEED, "heave", [8.0], aero="map", amplitude=2e-4)
    h = frf(linearise(sweep(full, [SPEED])), [8.0])[0, 0]  # (4 out, 4 in), no delay on a rig
    expected = h @ np.ones(4)
    np.testing.assert_allclose(res.contact_load[0], expected, rtol=3e-3)


def test_held_aero_loads_keep_the_car_at_its_quasi_static_state():
    full = _plain()
    fixed = sweep(full, [SPEED]).axle_downforce[0]
    sim = run(full, SPEED, 0.2, lambda t: (np.zeros((*np.shape(t), 4)),) * 2, aero_fixed=fixed)
    assert np.abs(sim.q - sim.q[0]).max() < 1e-9


@pytest.mark.slow
def test_single_post_kerb_strikes_one_wheel():
    full = _plain(bars=(6e4, 3e4))
    sim = single_post_kerb(full, SPEED, 0, height=0.015)
    peak = np.abs(sim.contact_load - sim.contact_load[0]).max(axis=0)
    assert np.argmax(peak) == 0
    np.testing.assert_allclose(sim.road[:, 1:], 0.0)
    with pytest.raises(InputError, match="corner"):
        single_post_kerb(full, SPEED, 5)
    with pytest.raises(InputError, match="aero"):
        stepped_sine(full, SPEED, "heave", [1.0], aero="tunnel")


# --- the rig's right-hand side, roll and warp, kerbs, energy -----------------------------------


def test_rig_forces_are_the_models_at_random_states():
    # the lean right-hand side against model.generalised_forces: bump stops engaged, bars, a
    # heave element, a roll damper, a per-corner override, lift-off and both aero modes
    from aeroride.core.fullcar import model, with_corner
    from aeroride.core.fullcar.simulation import make_forces
    from aeroride.io.fullcar import load_full_car

    full = load_full_car()
    front = full.car.front
    heave = dataclasses.replace(front.springs[0], count=1, rate=3e4, bump_stop_gap=0.002)
    car = dataclasses.replace(
        full.car, front=dataclasses.replace(front, springs=(*front.springs, heave))
    )
    full = dataclasses.replace(full, car=car, roll_damper_front=800.0, roll_moment_derivative=0.3)
    full = with_corner(full, 3, rate=1.2 * full.corners[3][0].rate, static_ride_height=0.06)
    rng = np.random.default_rng(3)
    q, dq = rng.normal(0, 0.01, (200, 7)), rng.normal(0, 0.3, (200, 7))
    q[:, 3:] += rng.uniform(0.0, 0.03, (200, 4))  # wheels up: the bump stops engage
    u, du = rng.normal(0, 0.02, (200, 4)), rng.normal(0, 0.5, (200, 4))
    for lift_off, fixed in ((True, None), (False, [2500.0, 3500.0])):
        kw = dict(lift_off=lift_off, aero_fixed=fixed)
        got = make_forces(full, 50.0, aeromap_range=None, **kw)(q, dq, u, du)
        ref = model.generalised_forces(full, 50.0, q, dq, u, du, **kw)
        np.testing.assert_allclose(got[0], ref[0], rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(got[1], ref[1], rtol=1e-12, atol=1e-9)


def _q_frf(lin, freq, pattern):
    """Coordinates per unit post motion from M, C, K, B0, B1 of the linear model (index 0)."""
    w = 2 * np.pi * np.asarray(freq)[:, None, None]
    z = -(w**2) * lin.M[0] + 1j * w * lin.C[0] + lin.K[0]
    rhs = (lin.B0[0] + 1j * w * lin.B1[0]) @ pattern
    return np.linalg.solve(z, rhs[..., None])[..., 0]


def test_roll_and_warp_posts_follow_the_linear_frf():
    # small posts (0.2 mm) on the example full car at 100 km/h, aeromap on: the tangent model
    from aeroride.io.fullcar import load_full_car

    # linear dampers: the knee dampers' bump and rebound rates differ, a small sine on them is
    # not the tangent model's (the mean of the two sides); both rigs integrate the curves
    full, speed, freq = _linear_dampers(load_full_car()), 100 / 3.6, [3.0, 9.0]
    res = sines(full, speed, ("roll", "warp"), freq, amplitude=2e-4)
    lin = linearise(sweep(full, [speed]))
    h = frf(lin, freq)[0]  # (f, 4 out, 4 in)
    for name in ("roll", "warp"):
        p = res[name].pattern
        np.testing.assert_allclose(res[name].contact_load, h @ p, rtol=3e-3)
        q = _q_frf(lin, freq, p)
        np.testing.assert_allclose(res[name].q[:, 2], q[:, 2], rtol=3e-3)  # roll [rad/m]
    # a symmetric car: the roll and warp posts do not heave or pitch the body
    assert np.abs(res["roll"].q[:, :2]).max() < 1e-6 * np.abs(res["roll"].q[:, 2]).max()


def _linear(full):
    """No bump stops, linear dampers: the car is linear while its tyres stay on the ground."""
    car = _linear_dampers(full).car

    def strip(axle):
        return dataclasses.replace(
            axle, springs=tuple(dataclasses.replace(e, bump_stop=None) for e in axle.springs)
        )

    return dataclasses.replace(
        full, car=dataclasses.replace(car, front=strip(car.front), rear=strip(car.rear))
    )


def _linear_dampers(full):
    """Each damper curve replaced by a linear damper of its rate at 0 m/s.

    The tuned example car has knee (digressive, asymmetric) dampers; superposition, the energy
    balance and the linear FRF need linear ones. Both rigs integrate the damper curves
    themselves, so the kerb strike below is run with each (the "knee" case).
    """

    return dataclasses.replace(full, car=_linear_damper_car(full.car))


def _linear_damper_car(car):
    """The half car with each damper curve replaced by its rate at 0 m/s."""

    def lin(axle):
        springs = tuple(
            dataclasses.replace(e, damper=None, damper_rate=e.tangent_damper_rate)
            for e in axle.springs
        )
        return dataclasses.replace(axle, springs=springs)

    return dataclasses.replace(car, front=lin(car.front), rear=lin(car.rear))


@pytest.mark.parametrize("dampers", ["linear", "knee"])
def test_kerb_on_both_sides_is_the_half_car_rig(dampers):
    # a symmetric car on identical posts left and right is the half car: the half car's rig
    # (its own right-hand side and RK4, interpreted) on its kerb strike gives the axle loads.
    # The tuned example car has knee dampers ("knee"); "linear": the same car with linear
    # dampers of their rate at 0 m/s, as the pre-retune car had
    from aeroride.core import rig as half
    from aeroride.core.fullcar.inputs import kerb_tracks
    from aeroride.core.fullcar.rig import rig_run
    from aeroride.io.fullcar import load_full_car

    full, speed = load_full_car(), 150 / 3.6
    if dampers == "linear":
        full = _linear_dampers(full)
    kw = dict(height=0.02, ramp_length=0.2, settle=0.4)
    mine = rig_run(full, speed, kerb_tracks(full, speed, side="both", **kw))
    ref = half.simulate(full.car, speed, half.kerb_input(speed, full.car.wheelbase, **kw),
                        compiled=False)  # fmt: skip
    axle = mine.sim.contact_load @ np.array([[1, 0], [1, 0], [0, 1], [0, 1]])
    n = min(axle.shape[0], ref.contact.shape[0])
    np.testing.assert_allclose(axle[:n], ref.contact[:n], atol=1e-6 * ref.contact.max())
    np.testing.assert_allclose(mine.sim.q[:n, 1], ref.state[:n, 1], atol=1e-9)  # pitch


def test_one_side_kerb_on_a_linear_car_is_half_the_half_cars_kerb():
    # superposition: posts (u, 0) = (u/2, u/2) + (u/2, -u/2); on a symmetric linear car the
    # anti-symmetric half rolls the car and loads the sides in opposition (axle sums zero), so
    # each axle's load and the heave and pitch are the half car's under a kerb of half the height
    from aeroride.core import rig as half
    from aeroride.core.fullcar.inputs import kerb_tracks
    from aeroride.core.fullcar.rig import rig_run
    from aeroride.io.fullcar import load_full_car

    full, speed, height = _linear(load_full_car()), 120 / 3.6, 0.01
    kw = dict(ramp_length=0.2, settle=0.3)
    mine = rig_run(full, speed, kerb_tracks(full, speed, side="left", height=height, **kw),
                   aero="loads", lift_off=False)  # fmt: skip
    ref = half.simulate(full.car, speed, half.kerb_input(speed, full.car.wheelbase,
                        height=height / 2, **kw), compiled=False, aero="steady", lift_off=False)  # fmt: skip  # noqa: E501
    s = mine.sim
    n = min(s.time.size, ref.time.size)
    d_axle = (s.contact_load - mine.equilibrium_contact) @ np.array(
        [[1, 0], [1, 0], [0, 1], [0, 1]]
    )
    d_ref = ref.contact - ref.equilibrium_contact
    np.testing.assert_allclose(d_axle[:n], d_ref[:n], atol=1e-6 * np.abs(d_ref).max())
    np.testing.assert_allclose(s.q[:n, :2] - s.q[0, :2], ref.state[:n, :2] - ref.state[0, :2],
                               atol=1e-9)  # fmt: skip
    assert np.abs(s.q[:, 2]).max() > 1e-3  # it rolls [rad]
    # the seed's strike: the front left post first, the rear left one wheelbase later
    t_fl = s.time[np.argmax(s.road[:, 0] > 1e-5)]
    t_rl = s.time[np.argmax(s.road[:, 2] > 1e-5)]
    assert t_rl - t_fl == pytest.approx(full.car.wheelbase / speed, abs=1.5e-3)
    np.testing.assert_allclose(s.road[:, [1, 3]], 0.0)


def test_energy_after_the_posts_stop_is_kept_less_what_the_dampers_take():
    # linear car, held aero: once the posts stand still, kinetic plus elastic energy about the
    # new equilibrium falls by exactly the dampers' work (and stays constant without dampers)
    from aeroride.core.fullcar import model
    from aeroride.core.fullcar.inputs import distance_tracks
    from aeroride.core.fullcar.rig import rig_run
    from aeroride.core.fullcar.simulation import step
    from aeroride.io.fullcar import load_full_car

    base, speed = _linear(load_full_car()), 100 / 3.6
    t_map = model.travel_map(base)
    k = t_map.T @ model.suspension(base, np.zeros(4))[1] @ t_map
    k[3:, 3:] += np.diag(base.tyre_rate)
    m = base.mass_matrix
    for damped in (True, False):
        full = base if damped else dataclasses.replace(base, car=_undamped(base.car))
        inp = distance_tracks(full, speed, 0.5, left=step(0.01, 0.5, ramp=0.3))
        s = rig_run(full, speed, inp, aero="loads", lift_off=False, step=5e-4).sim
        after = s.time >= (0.8 + full.car.wheelbase) / speed + 0.01  # all four posts up
        uf = s.road[after][0]
        q_eq = s.q[0] + np.linalg.solve(k, np.concatenate([np.zeros(3), base.tyre_rate * uf]))
        dx = s.q[after] - q_eq
        energy = 0.5 * np.einsum("ti,ij,tj->t", s.dq[after], m, s.dq[after])
        energy += 0.5 * np.einsum("ti,ij,tj->t", dx, k, dx)
        ds = s.dq[after] @ t_map.T
        power = np.einsum("ti,ij,tj->t", ds, model.damping_matrix_corners(full), ds)
        lost = cumulative_simpson(power, x=s.time[after], initial=0.0)
        np.testing.assert_allclose(energy + lost, energy[0], rtol=1e-5)
        assert damped == (lost[-1] > 0.1 * energy[0])


def _undamped(car):
    def no(axle):
        springs = tuple(dataclasses.replace(e, damper_rate=0.0, damper=None) for e in axle.springs)
        return dataclasses.replace(axle, springs=springs, tyre_damping=0.0)

    return dataclasses.replace(car, front=no(car.front), rear=no(car.rear))


# --- inputs and indexes ---------------------------------------------------------------------


def test_road_tracks_coherency():
    # rho = 1: identical tracks; 0: the independent realisation; a constant rho: the harmonic
    # cross-spectrum Re(c_L c_R*) summed over the band over the left's variance is rho to the
    # sampling spread of random phases (about 1/sqrt(harmonics))
    from aeroride.core.fullcar.inputs import road_tracks
    from aeroride.io.fullcar import load_full_car

    full, road, speed = load_full_car(), aeroride.iso8608("C"), 100 / 3.6
    same = road_tracks(full, road, speed, coherency=1.0, duration=20.0)
    np.testing.assert_array_equal(same.left.coef, same.right.coef)
    t = np.linspace(0.0, 2.0, 401)
    u = same.sample(t)[0]
    np.testing.assert_array_equal(u[:, 0], u[:, 1])
    mixed = road_tracks(full, road, speed, coherency=0.6, duration=60.0)
    cl, cr = mixed.left.coef, mixed.right.coef
    assert np.sum((cl * np.conj(cr)).real) / np.sum(np.abs(cl) ** 2) == pytest.approx(0.6, abs=0.05)
    assert np.sum(np.abs(cr) ** 2) / np.sum(np.abs(cl) ** 2) == pytest.approx(1.0, abs=0.1)


def test_two_measured_profiles_from_csv_play_on_their_own_sides(tmp_path):
    # a sine of 20 m wavelength on the left, 8 m on the right (unit headers in mm): the left
    # posts play z_L(V t), the rear one L/V later; the right posts play z_R
    from aeroride.core.fullcar.inputs import profile_tracks
    from aeroride.io.fullcar import load_full_car
    from aeroride.io.tables import read_profile

    x = np.arange(0.0, 400.0, 0.05)
    for name, lam, amp in (("left", 20.0, 5.0), ("right", 8.0, 3.0)):
        z = amp * np.sin(2 * np.pi * x / lam)
        rows = "\n".join(f"{a:.3f},{b:.6f}" for a, b in zip(x, z, strict=True))
        (tmp_path / f"{name}.csv").write_text("distance [m],elevation [mm]\n" + rows + "\n")
    full, speed = load_full_car(), 50 / 3.6
    left, right = (read_profile(tmp_path / f"{n}.csv") for n in ("left", "right"))
    inp = profile_tracks(full, left, right, speed)
    t = np.linspace(10.0, 12.0, 201)  # mid-record, away from the tapered ends
    u = inp.sample(t)[0]
    lb = full.car.wheelbase
    np.testing.assert_allclose(u[:, 0], 5e-3 * np.sin(2 * np.pi * speed * t / 20.0), atol=5e-5)
    np.testing.assert_allclose(
        u[:, 2], 5e-3 * np.sin(2 * np.pi * (speed * t - lb) / 20.0), atol=5e-5
    )
    np.testing.assert_allclose(u[:, 1], 3e-3 * np.sin(2 * np.pi * speed * t / 8.0), atol=5e-5)


def test_symmetric_car_on_identical_tracks_scores_the_half_cars_indexes():
    # road (both tracks the same) and the kerb on both sides: the axle indexes and the overall
    # index of the half car's rig (its own integrator, interpreted) on the same inputs
    from aeroride.core import rig as half
    from aeroride.core.fullcar.inputs import kerb_tracks, road_tracks
    from aeroride.core.fullcar.rig import rig_run
    from aeroride.core.fullcar.rig_indexes import full_rig_indexes
    from aeroride.core.rig.indexes import SCORE_NAMES
    from aeroride.io.fullcar import load_full_car

    # the tuned example car as it is (knee dampers): both rigs integrate the damper curves and
    # report the suspension loads of their own right-hand sides
    full, speed, road = load_full_car(), 120 / 3.6, aeroride.iso8608("C")
    lb = full.car.wheelbase
    rk = dict(duration=1.5, scale=0.3, warmup=0.5)
    kk = dict(height=0.02, settle=0.5)
    mine = full_rig_indexes(
        full,
        road=rig_run(full, speed, road_tracks(full, road, speed, coherency=1.0, **rk)),
        kerb=rig_run(full, speed, kerb_tracks(full, speed, side="both", **kk)),
    )
    runs = half.simulate_batch(full.car, [speed] * 2, [half.road_input(road, speed, lb, **rk),
                               half.kerb_input(speed, lb, **kk)], compiled=False)  # fmt: skip
    ref = half.rig_indexes(road=runs[0], kerb=runs[1])
    names = [n for n in SCORE_NAMES if n in ref.values]
    assert len(names) == len(SCORE_NAMES) - 1  # all but the sweep's coupling
    got = [mine.values[n] for n in names]
    np.testing.assert_allclose(got, [ref.values[n] for n in names], rtol=1e-8)
    assert mine.overall == pytest.approx(ref.overall, rel=1e-8)
    # per corner: each of the two wheels carries half the axle's load variation
    axle = [mine.values[f"wheel_load_variation_{a}"] for a in ("front", "rear")]
    corner = mine.corner_table()["wheel_load_variation"]
    np.testing.assert_allclose(corner, np.repeat(axle, 2) / 2, rtol=1e-9)


def test_seed_kerb_strike_indexes_and_the_sines():
    # the seed's single-wheel strike on the left: the struck corners carry the peak, the far
    # side less; roll and warp responses of the stepped sines are reported, not weighted
    from aeroride.core.fullcar.rig_indexes import SINE_PATTERNS, full_rig_test
    from aeroride.io.fullcar import load_full_car

    full = load_full_car()
    rt = full_rig_test(full, 120 / 3.6, inputs=("kerb", "sine"), sine_freq=[4.0, 8.0],
                       kerb_settle=0.5)  # fmt: skip
    v = rt.indexes.values
    assert v["kerb_peak_load_FL"] > v["kerb_peak_load_FR"]
    assert v["kerb_peak_load_RL"] > v["kerb_peak_load_RR"]
    assert set(rt.sine) == set(SINE_PATTERNS)
    assert v["roll_gain"] > 0 and v["warp_load"] > 0
    assert v["heave_roll_coupling"] < 1e-9  # a symmetric car: heave posts do not roll it
    assert "roll_gain" not in rt.indexes.scores and "kerb_peak_load_front" in rt.indexes.scores
    with pytest.raises(InputError, match="side"):
        full_rig_test(full, 30.0, inputs=("kerb",), kerb_side="middle")


def test_linear_sines_are_the_frf_of_the_linear_model():
    # the direct solve against the pole-residue FRF of the state-space model (a second route)
    from aeroride.core.fullcar.rig import PATTERNS, linear_sines
    from aeroride.io.fullcar import load_full_car

    full, speed, freq = load_full_car(), 150 / 3.6, [1.0, 7.0, 20.0]
    got = linear_sines(full, speed, PATTERNS, freq)
    h = frf(linearise(sweep(full, [speed])), freq)[0]
    for name, p in PATTERNS.items():
        np.testing.assert_allclose(got[name].contact_load, h @ p, rtol=1e-8)
