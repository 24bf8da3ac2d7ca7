"""The full car against outside references: the half car as its symmetric special case, closed
forms of roll and warp, finite differences of the non-linear equations, python-control."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import aeroride
from aeroride.core.car import SpringElement
from aeroride.core.fullcar import (
    FullCar,
    analyze_full,
    full_modes,
    full_response,
    isotropic_coherency,
    linearise,
    model,
    sweep,
    warp_stiffness,
    with_corner,
)
from aeroride.core.fullcar.response import delayed, frf, output_psd
from aeroride.core.fullcar.road import coherence
from aeroride.core.linear import linearise as half_linearise
from aeroride.core.modes import modes as half_modes
from aeroride.core.quasistatic import sweep as half_sweep
from aeroride.core.response import delayed_sum
from aeroride.core.response import frf as half_frf
from aeroride.core.response import response as half_response
from aeroride.errors import InputError

KPH = 1 / 3.6
SPEEDS = np.array([0.0, 60.0, 120.0, 180.0, 230.0]) * KPH


@pytest.fixture(scope="module")
def car():
    # the pre-retune example car, frozen: every mode oscillatory (the tuned example's overdamped
    # wheel modes are tested in test_fullcar_modes.py)
    return aeroride.load_car(Path(__file__).parents[1] / "data" / "golden" / "f3.toml")


@pytest.fixture(scope="module")
def full(car):
    return FullCar(car=car, roll_inertia=120.0, track_front=1.5, track_rear=1.5,
                   anti_roll_bar_front=6e4, anti_roll_bar_rear=2e4)  # fmt: skip


def test_symmetric_sweep_is_the_half_cars(car, full):
    sw, hs = sweep(full, SPEEDS), half_sweep(car, SPEEDS)
    np.testing.assert_allclose(sw.axle_ride_height, hs.ride_height, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sw.axle_contact_load, hs.contact_load, rtol=1e-12)
    np.testing.assert_allclose(sw.roll, 0.0, atol=1e-15)


def test_symmetric_frf_is_the_half_cars(car, full):
    # coherent tracks: u_FL = u_FR, u_RL = u_RR; the axle load (L + R) is the half car's
    freq = np.linspace(0.1, 60.0, 401)
    lin, hl = linearise(sweep(full, SPEEDS)), half_linearise(half_sweep(car, SPEEDS))
    h = delayed(lin, frf(lin, freq), freq)
    h_axle = np.stack([h[:, :, :2].sum(axis=(2, 3)), h[:, :, 2:].sum(axis=(2, 3))], axis=-1)
    h_half = delayed_sum(half_frf(hl, freq), freq, hl.tau)
    np.testing.assert_allclose(h_axle, h_half, rtol=1e-9, atol=1e-9 * np.abs(h_half).max())


def test_symmetric_rms_is_the_half_cars_to_1e9(car, full):
    # the half car on its first grid and one doubling (rtol ~1 stops there: 2*257-1 points),
    # the full car on that same grid, fully coherent tracks
    road = aeroride.iso8608("C")
    hl = half_linearise(half_sweep(car, SPEEDS))
    half = half_response(hl, road, first_points=257, rtol=0.999)
    lin = linearise(sweep(full, SPEEDS))
    res = full_response(lin, road, coherence(1.0), points=513)
    np.testing.assert_allclose(res.rms_axle[1:], half.rms[1:], rtol=1e-9)
    assert np.all(res.rms_axle[0] == 0)


def test_symmetric_modes_heave_pitch_hop_are_the_half_cars(car, full):
    md = full_modes(linearise(sweep(full, SPEEDS)))
    hm = half_modes(half_linearise(half_sweep(car, SPEEDS)))
    # MODE_NAMES: heave, pitch, roll, front hop, front tramp, rear hop, rear tramp
    np.testing.assert_allclose(md.frequency[:, [0, 1, 3, 5]], hm.frequency, rtol=1e-9)
    np.testing.assert_allclose(md.damping_ratio[:, [0, 1, 3, 5]], hm.damping_ratio, rtol=1e-8)


def _roll_only(car, bar_f, bar_r, t=1.5):
    """The example car without bump stops or dampers: springs, bars and tyres alone."""

    def strip(axle):
        springs = tuple(
            dataclasses.replace(e, bump_stop=None, damper_rate=0.0) for e in axle.springs
        )
        return dataclasses.replace(axle, springs=springs, tyre_damping=0.0)

    c = dataclasses.replace(car, front=strip(car.front), rear=strip(car.rear))
    return FullCar(car=c, roll_inertia=100.0, track_front=t, track_rear=t,
                   anti_roll_bar_front=bar_f, anti_roll_bar_rear=bar_r)  # fmt: skip


def test_roll_frequency_against_the_closed_form(car):
    # rigid tyres isolate the body roll: f = sqrt(K_roll / I_x) / 2pi with
    # K_roll = sum over axles of (k_wheel + k_bar) * t^2 / 2 (springs and bars in roll,
    # e.g. Milliken & Milliken, Race Car Vehicle Dynamics, ch. 16)
    fc = _roll_only(car, 5e4, 2e4)
    stiff = dataclasses.replace(
        fc.car,
        front=dataclasses.replace(fc.car.front, tyre_rate=1e12),
        rear=dataclasses.replace(fc.car.rear, tyre_rate=1e12),
    )
    fc = dataclasses.replace(fc, car=stiff)
    k_roll = sum(
        (axle.springs[0].motion_ratio ** 2 * axle.springs[0].rate + bar) * 1.5**2 / 2
        for axle, bar in ((car.front, 5e4), (car.rear, 2e4))
    )
    md = full_modes(linearise(sweep(fc, [0.0])))
    expected = np.sqrt(k_roll / 100.0) / (2 * np.pi)
    assert md.frequency[0, 2] == pytest.approx(expected, rel=1e-5)
    assert fc.roll_stiffness.sum() == pytest.approx(k_roll, rel=1e-12)


def test_warp_stiffness_bars_only_is_the_series_of_the_axle_bars(car):
    # no corner springs in warp: springs of zero rate, heave elements carry nothing here.
    # body free in roll, wheels warped by w: E = kbf/4 (w - t th)^2 + kbr/4 (w + t th)^2,
    # minimised over th: K_warp = 2 / (1/kbf + 1/kbr) (equal tracks)
    # heave (third) springs carry the body in heave and pitch and see no warp (their mean
    # travel is zero), so the bars alone resist it
    fc = _roll_only(car, 5e4, 2e4)
    third = SpringElement(rate=2e5, motion_ratio=1.0, count=1, damper_rate=2000.0)
    axles = {
        name: dataclasses.replace(ax, springs=(*ax.springs, third))
        for name, ax in (("front", fc.car.front), ("rear", fc.car.rear))
    }
    fc = dataclasses.replace(fc, car=dataclasses.replace(fc.car, **axles))
    springs = [tuple(dataclasses.replace(e, rate=0.0) for e in c) for c in fc.corners]
    fc = dataclasses.replace(fc, corner_springs=tuple(springs))
    lin = linearise(sweep(fc, [0.0]))
    assert warp_stiffness(lin)[0] == pytest.approx(2 / (1 / 5e4 + 1 / 2e4), rel=1e-12)
    # no mode at zero frequency: the tyres hold the wheels, the bars the body's roll
    assert np.all(np.abs(np.linalg.eigvals(lin.A[0])) > 1.0)


def test_warp_of_springs_without_bars(car):
    # springs only: the warp of the wheels compresses each spring by w/2: K = 4 k (1/2)^2 = k
    # for four equal corners, whatever the body does (its equilibrium keeps it still)
    fc = _roll_only(car, 0.0, 0.0)
    k = 1e5
    springs = [tuple(dataclasses.replace(e, rate=k / e.motion_ratio**2) for e in c)
               for c in fc.corners]  # fmt: skip
    fc = dataclasses.replace(fc, corner_springs=tuple(springs))
    assert warp_stiffness(linearise(sweep(fc, [0.0])))[0] == pytest.approx(k, rel=1e-12)


def test_antisymmetric_road_excites_no_heave_or_pitch(full):
    # coherency -1: the right track mirrors the left; a symmetric car's axle loads (L + R) and
    # its body heave and pitch stay at zero
    lin = linearise(sweep(full, SPEEDS))
    freq = np.linspace(0.5, 40.0, 101)
    psd = output_psd(lin, aeroride.iso8608("C"), coherence(-1.0), freq)
    corner = psd[1:, :, :4].max()
    assert corner > 0
    assert np.abs(psd[1:, :, 4:]).max() < 1e-12 * corner  # rounding of the quadratic form


def test_linear_matrices_against_finite_differences(car):
    fc = FullCar(car=car, roll_inertia=120.0, track_front=1.52, track_rear=1.44,
                 anti_roll_bar_front=6e4, anti_roll_bar_rear=2e4, roll_damper_front=300.0,
                 roll_moment_derivative=0.05)  # fmt: skip
    fc = with_corner(fc, 0, rate=3.2e5, damper_rate=4500.0)
    sw = sweep(fc, [200 * KPH])
    lin = linearise(sw)
    v, q0 = sw.speed, sw.q
    zero4 = np.zeros((1, 4))
    eps = 1e-7
    kk, cc = np.zeros((7, 7)), np.zeros((7, 7))
    for j in range(7):
        d = np.zeros((1, 7))
        d[0, j] = eps
        f = [model.generalised_forces(fc, v, q0 + s * d, 0 * q0, zero4, zero4)[0] for s in (1, -1)]
        kk[:, j] = -(f[0] - f[1])[0] / (2 * eps)
        g = [model.generalised_forces(fc, v, q0, s * d, zero4, zero4)[0] for s in (1, -1)]
        cc[:, j] = -(g[0] - g[1])[0] / (2 * eps)
    scale_k, scale_c = np.abs(lin.K[0]).max(), np.abs(lin.C[0]).max()
    np.testing.assert_allclose(lin.K[0], kk, atol=1e-6 * scale_k)
    np.testing.assert_allclose(lin.C[0], cc, atol=1e-6 * scale_c)
    # road input: B0 = d Q / d u
    b0 = np.zeros((7, 4))
    for j in range(4):
        d = np.zeros((1, 4))
        d[0, j] = eps
        f = [model.generalised_forces(fc, v, q0, 0 * q0, s * d, zero4)[0] for s in (1, -1)]
        b0[:, j] = (f[0] - f[1])[0] / (2 * eps)
    np.testing.assert_allclose(lin.B0[0], b0, atol=1e-6 * np.abs(b0).max())


def test_frf_against_python_control(car):
    pytest.importorskip("control")  # lin.to_control builds a python-control model
    fc = with_corner(
        FullCar(car=car, roll_inertia=120.0, track_front=1.5, track_rear=1.45,
                anti_roll_bar_front=6e4),
        3, rate=5.2e5,
    )  # fmt: skip
    lin = linearise(sweep(fc, [150 * KPH]))
    freq = np.linspace(0.5, 50.0, 57)
    ours = frf(lin, freq)[0]
    sys = lin.to_control(0)
    theirs = np.moveaxis(sys(2j * np.pi * freq), -1, 0)  # (f, 4, 4)
    np.testing.assert_allclose(ours, theirs, rtol=1e-8, atol=1e-8 * np.abs(theirs).max())


def test_isotropic_coherency_closed_forms():
    n = np.array([0.0, 0.01, 0.1, 1.0])
    # waviness 1: K_1/2 gives the exponential coherency exp(-2 pi n B) (Kamash & Robson 1978)
    np.testing.assert_allclose(isotropic_coherency(n, 1.5, 1.0), np.exp(-2 * np.pi * n * 1.5))
    # waviness 2: 2 pi n B K_1(2 pi n B) -> 1 as n B -> 0 (x K_1(x) -> 1)
    from scipy.special import k1

    x = 2 * np.pi * n[1:] * 1.5
    np.testing.assert_allclose(isotropic_coherency(n[1:], 1.5, 2.0), x * k1(x), rtol=1e-12)
    assert isotropic_coherency(np.array([1e-9]), 1.5)[0] == pytest.approx(1.0, abs=1e-6)


def test_independent_tracks_add_the_two_sides_powers(full):
    # coherency 0 on a symmetric car: each corner's PSD is the sum of the powers from its own
    # side and the other; the axle PSD lies between the anti-symmetric and the coherent ones
    lin = linearise(sweep(full, SPEEDS[1:3]))
    freq = np.linspace(0.5, 40.0, 51)
    road = aeroride.iso8608("C")
    p = {c: output_psd(lin, road, coherence(c), freq) for c in (-1.0, 0.0, 1.0)}
    np.testing.assert_allclose(p[0.0], 0.5 * (p[-1.0] + p[1.0]), rtol=1e-9, atol=1e-12)


def test_analyze_full_rhpi_per_corner_axle_and_car(full):
    circuits = aeroride.seed_circuits()[:2]
    res = analyze_full(full, circuits)
    r = res.rhpi
    assert r.corner.shape == (2, 4) and r.axle.shape == (2, 2)
    # a symmetric car: left and right corners alike
    np.testing.assert_allclose(r.corner[:, 0], r.corner[:, 1], rtol=1e-9)
    np.testing.assert_allclose(r.car, r.axle.mean(axis=1))
    # the isotropic road is less coherent than identical tracks: smaller axle loads
    same = analyze_full(full, circuits, coherence=1.0)
    assert np.all(r.axle < same.rhpi.axle)


def test_bad_inputs_are_named(car):
    with pytest.raises(InputError, match="roll_inertia"):
        FullCar(car=car, roll_inertia=-1.0, track_front=1.5, track_rear=1.5)
    with pytest.raises(InputError, match="coherency"):
        coherence(1.5)
    with pytest.raises(InputError, match="corner"):
        with_corner(FullCar(car=car, roll_inertia=1.0, track_front=1.5, track_rear=1.5), 4)


def test_constant_coherency_keeps_each_side_one_path(car):
    # unequal tracks: with a constant left/right coherency the rear wheel still runs in the
    # front wheel's path, so coherency -1 leaves a symmetric car's axle loads at zero and
    # coherency 0 halves the coherent axle PSD (the anti-symmetric half vanishes)
    fc = FullCar(car=car, roll_inertia=90.0, track_front=1.58, track_rear=1.465)
    lin = linearise(sweep(fc, SPEEDS[1:3]))
    freq = np.linspace(0.5, 40.0, 51)
    road = aeroride.iso8608("C")
    p = {c: output_psd(lin, road, coherence(c), freq) for c in (-1.0, 0.0, 1.0)}
    assert np.abs(p[-1.0][..., 4:]).max() < 1e-12 * p[1.0][..., 4:].max()
    np.testing.assert_allclose(p[0.0][..., 4:], 0.5 * p[1.0][..., 4:], rtol=1e-9)


def test_lift_off_warning_starts_where_the_half_cars_does(car, full):
    # identical tracks: each corner carries half its axle's RMS and half its mean load, so the
    # RMS share, its Gaussian lift-off probability and the speed from which that exceeds 1 %
    # are the half car's
    speeds = np.arange(0.0, 101.0, 5.0) * KPH
    half = aeroride.analyze(car, (), speeds=speeds)
    res = analyze_full(full, (), speeds=speeds, coherence=1.0)
    np.testing.assert_allclose(res.response.rms_share[:, 0], half.response.rms_share[:, 0],
                               rtol=2e-3)  # fmt: skip
    first = [w.split(" at ")[1].split("-")[0] for w in half.warnings if "front tyre" in w]
    assert first, half.warnings
    # the two front corners say the same, so it is said once for both
    left = [w for w in res.warnings if w.startswith("front left and right tyre lift-off prob")]
    assert len(left) == 1 and f"above 1% at {first[0]}-" in left[0], (first, left)
    assert not [w for w in res.warnings if w.startswith(("front left tyre", "front right"))]


def test_one_sides_warning_is_merged_only_with_its_word_for_word_twin():
    from aeroride.core.fullcar.analysis import merge_sides

    said = ("sweep note", "front left x at 5-9 km/h", "rear left y (2.0%)",
            "front right x at 5-9 km/h", "rear right y (2.1%)", "front right z")  # fmt: skip
    assert merge_sides(said) == (
        "sweep note",
        "front left and right x at 5-9 km/h",
        "rear left y (2.0%)",  # the figures differ: both sides are said
        "rear right y (2.1%)",
        "front right z",
    )


def test_aero_roll_sensitivity_softens_the_roll_by_its_closed_form(car):
    # M_x = q S t_mean dCmx/dtheta theta acts as a negative roll stiffness: with rigid tyres,
    # f = sqrt((K_roll - q S t_mean c) / I_x) / 2pi (the aero's heave/pitch terms do not roll)
    fc = _roll_only(car, 5e4, 2e4)
    stiff = dataclasses.replace(
        fc.car,
        front=dataclasses.replace(fc.car.front, tyre_rate=1e12),
        rear=dataclasses.replace(fc.car.rear, tyre_rate=1e12),
    )
    fc = dataclasses.replace(fc, car=stiff, roll_moment_derivative=0.8)
    v = 200 * KPH
    q_s = 0.5 * car.aero.air_density * v**2 * car.aero.reference_area
    k_eff = fc.roll_stiffness.sum() - q_s * 1.5 * 0.8
    md = full_modes(linearise(sweep(fc, [v])))
    assert md.frequency[0, 2] == pytest.approx(np.sqrt(k_eff / 100.0) / (2 * np.pi), rel=1e-5)


# ------------------------------------------------------------------------------------------
# the spectral kernel and the equivalent linearisation


def test_kernel_routes_match_the_direct_assembly_on_an_asymmetric_car(car, full):
    # an asymmetric car (one stiffer corner, one higher) takes the 14-state kernel with four
    # inputs; the symmetric car its two halves. Both against the numpy assembly of the FRF per
    # corner input, the delays and the coherency matrix (output_psd), integrated by Simpson
    from aeroride.core.fullcar.response import converged_variance
    from aeroride.core.response import simpson_weights

    asym = with_corner(full, 0, rate=1.3 * full.corners[0][0].rate, static_ride_height=0.027)
    filtered = dataclasses.replace(  # unequal tyre contact lengths: gains per input
        asym,
        car=dataclasses.replace(
            car,
            front=dataclasses.replace(car.front, tyre_contact_length=0.1),
            rear=dataclasses.replace(car.rear, tyre_contact_length=0.15),
        ),
    )
    road = aeroride.iso8608("C")
    freq = np.linspace(0.1, 60.0, 257)
    for fc in (full, asym, filtered):
        lin = linearise(sweep(fc, SPEEDS[1:4]))
        for coh in ("isotropic", 0.3):
            c = coherence(coh)
            var, _ = converged_variance(lin, road, c, (0.1, 60.0), 0.1, np.ones(3, bool), 257)
            ref = np.einsum("nfk,f->nk", output_psd(lin, road, c, freq), simpson_weights(freq))
            np.testing.assert_allclose(var, ref, rtol=1e-10)


def _linear_car(car, gap=0.05):
    """The example car with linear dampers and its bump stops far out of reach."""

    def far(axle):
        springs = tuple(
            dataclasses.replace(
                e, bump_stop_gap=gap, damper=None, damper_rate=e.damper_rate or 3000.0
            )
            for e in axle.springs
        )
        return dataclasses.replace(axle, springs=springs)

    return dataclasses.replace(car, front=far(car.front), rear=far(car.rear))


def test_equivalent_of_a_car_that_stays_linear_is_the_tangent(car):
    # a road so smooth (1e-8 of class C) that no bump stop is reached and no tyre lifts:
    # every element's Gaussian equivalent is its tangent, and so is the response
    smooth = aeroride.Road(level=256e-6 * 1e-8, name="smooth")
    fc = FullCar(car=_linear_car(car), roll_inertia=110.0, track_front=1.55, track_rear=1.45,
                 anti_roll_bar_front=5e4, anti_roll_bar_rear=2e4)  # fmt: skip
    speeds = SPEEDS[:4]
    tan = analyze_full(fc, (), road=smooth, speeds=speeds, points=257)
    eq = analyze_full(fc, (), road=smooth, speeds=speeds, points=257, linearisation="equivalent")
    np.testing.assert_allclose(eq.response.variance, tan.response.variance, rtol=1e-12)
    assert np.all(eq.equivalent.converged) and np.all(eq.equivalent.liftoff_probability == 0)


@pytest.fixture
def half_car_without_mean_state(monkeypatch):
    """The half car's equivalent model as far as the full car's goes: the mean held at the
    quasi-static state, the aero tangent and the tyre's gain P(contact) (Price's theorem). The
    half car also solves its mean state and takes the equal-variance tyre
    (docs/dampers-and-equivalent-linearisation.md); the full car does not yet."""
    from aeroride.core import analysis

    monkeypatch.setattr(analysis, "MEAN_STATE", False)
    monkeypatch.setattr(analysis, "TYRE_CRITERION", "price")


def test_symmetric_equivalent_is_the_half_cars(car, full, half_car_without_mean_state):
    # identical tracks: each corner sees half its axle, so the per-corner fixed point is the
    # half car's (non-linear bump stops and tyre lift-off of the example car at speed); the two
    # agree to the fixed point's tolerance (the RMS values of both converge to EQUIVALENT_RTOL)
    from aeroride.core.analysis import EQUIVALENT_RTOL

    speeds = SPEEDS[[1, 2, 4]]
    half = aeroride.analyze(car, (), speeds=speeds, linearisation="equivalent")
    res = analyze_full(full, (), speeds=speeds, coherence=1.0, linearisation="equivalent")
    assert half.equivalent.bump_stop_probability.max() > 0.1  # the non-linearity is reached
    tol = 4 * EQUIVALENT_RTOL
    np.testing.assert_allclose(res.response.rms_axle, half.response.rms, rtol=tol)
    eq, heq = res.equivalent, half.equivalent
    np.testing.assert_allclose(eq.wheel_rate[:, [0, 2]], 0.5 * heq.wheel_rate, rtol=tol)
    np.testing.assert_allclose(eq.tyre_rate[:, [0, 2]], 0.5 * heq.tyre_rate, rtol=tol)
    np.testing.assert_allclose(eq.travel_rms[:, [1, 3]], heq.travel_rms, rtol=tol)
    np.testing.assert_allclose(eq.liftoff_probability[:, [0, 2]], heq.liftoff_probability,
                               rtol=tol, atol=1e-6)  # fmt: skip
    # the dynamic ride height of the equivalent model, per corner the half car's axle's
    rh, hrh = res.ride_height, half.ride_height
    assert rh.linearisation == "equivalent"
    np.testing.assert_allclose(rh.mean[:, [1, 3]], hrh.mean, rtol=1e-12)
    np.testing.assert_allclose(rh.rms[:, [0, 2]], hrh.rms, rtol=tol)
    # and the tangent model is not the answer: the linearisation matters here
    tangent = analyze_full(full, (), speeds=speeds, coherence=1.0)
    assert np.abs(tangent.response.rms_axle / res.response.rms_axle - 1).max() > 0.05


def test_equivalent_damper_curve_per_corner_at_its_own_rms(car):
    # one corner with a digressive knee damper: at the fixed point its equivalent rate is the
    # curve's E[dF/dv] at the travel-velocity RMS the model itself gives, and that RMS agrees
    # with an independent integration (direct solve of the second-order model, numpy
    # assembly of the coherent inputs)
    from aeroride.core.dampers import DamperBranch, KneeDamper
    from aeroride.core.fullcar.response import delayed, input_coherency
    from aeroride.core.response import simpson_weights

    knee = KneeDamper(bump=DamperBranch((9000.0, 2500.0), (0.05,)),
                      rebound=DamperBranch((12000.0, 4000.0), (0.06,)))  # fmt: skip
    base = FullCar(car=car, roll_inertia=100.0, track_front=1.55, track_rear=1.45,
                   anti_roll_bar_front=4e4, anti_roll_bar_rear=2e4)  # fmt: skip
    fc = with_corner(base, 1, damper=knee, damper_rate=0.0)
    speeds = SPEEDS[[1, 3]]
    res = analyze_full(fc, (), speeds=speeds, linearisation="equivalent")
    eq = res.equivalent
    e = fc.corners[1][0]
    sv = eq.travel_velocity_rms[:, 1]
    want = e.damper_curve.at_wheel(e.motion_ratio).equivalent(sv).rate
    np.testing.assert_allclose(eq.damper_rate[:, 1], want, rtol=1e-12)
    assert np.all(eq.damper_rate[:, 1] < knee.rate(0.0) * e.motion_ratio**2)  # digressive
    # independent RMS of the travel velocity of the final model
    lin = res.linear
    size = res.response.frequency_points
    freq = np.linspace(0.1, 60.0, size)
    w = 2 * np.pi * freq
    jw = 1j * w[None, :, None, None]
    z = -(w[None, :, None, None] ** 2) * lin.M[:, None] + jw * lin.C[:, None] + lin.K[:, None]
    hq = np.linalg.solve(z, lin.B0[:, None] + jw * lin.B1[:, None])  # (n, f, 7, 4)
    hv = jw * (model.travel_map(fc) @ hq)  # travel velocity per corner input
    hv = delayed(lin, hv, freq)
    r = input_coherency(lin, coherence("isotropic"), 2.0, freq)
    psd = np.einsum("nfoc,nfcd,nfod->nfo", hv, r, hv.conj()).real
    g = aeroride.iso8608("C").temporal_psd(freq, lin.speed)
    rms = np.sqrt(np.einsum("nfo,nf,f->no", psd, g, simpson_weights(freq)))
    # the fixed point stops within EQUIVALENT_RTOL (5e-4), on every other grid point
    np.testing.assert_allclose(rms[:, 1], sv, rtol=2e-3)


def test_equivalent_bad_linearisation_is_named(full):
    with pytest.raises(InputError, match="linearisation"):
        analyze_full(full, (), speeds=SPEEDS[:2], linearisation="secant")


def test_isotropic_table_is_x_k1():
    # the compiled table of rho = x K_1(x) (w = 2) against scipy's K_1 (exact closed form)
    from scipy.special import k1

    from aeroride.core.fullcar.kernel import isotropic_w2

    x = np.concatenate([np.logspace(-8, 1.9, 5001), [0.0, 5e-7, 61.0]])
    got = isotropic_w2([0.5, 2.0], 2.0 * x)  # x = scale * freq: the rows 1x and 4x
    if got is not None:
        assert got.shape == (2, x.size)
        np.testing.assert_allclose(got[1], isotropic_w2([1.0], 4.0 * x)[0], rtol=0, atol=1e-14)
        got = got[0]
    if got is None:
        pytest.skip("numba is not installed: the exact K_1 is used")
    with np.errstate(under="ignore"):
        ref = np.where(x > 0, x * k1(np.where(x > 0, x, 1.0)), 1.0)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-11)


def test_symmetric_equivalent_with_heave_elements_is_the_half_cars(
    car, half_car_without_mean_state
):
    # a third element with its own bump stop and damper on each axle: the full car takes it on
    # the axle's mean travel, the half car on its axle travel; identical tracks make them one
    from aeroride.core.analysis import EQUIVALENT_RTOL
    from aeroride.core.car import BumpStop

    stop = BumpStop(travel=(0.0, 0.004, 0.008), force=(0.0, 800.0, 4000.0))

    def with_heave(axle, gap):
        heave = SpringElement(rate=2e4, motion_ratio=1.0, count=1, bump_stop_gap=gap,
                              bump_stop=stop, damper_rate=1500.0)  # fmt: skip
        return dataclasses.replace(axle, springs=(*axle.springs, heave))

    c = dataclasses.replace(car, front=with_heave(car.front, 0.004),
                            rear=with_heave(car.rear, 0.008))  # fmt: skip
    fc = FullCar(car=c, roll_inertia=110.0, track_front=1.55, track_rear=1.45,
                 anti_roll_bar_front=4e4, anti_roll_bar_rear=2e4)  # fmt: skip
    speeds = SPEEDS[[2, 4]]
    half = aeroride.analyze(c, (), speeds=speeds, linearisation="equivalent")
    res = analyze_full(fc, (), speeds=speeds, coherence=1.0, linearisation="equivalent")
    tol = 4 * EQUIVALENT_RTOL
    np.testing.assert_allclose(res.response.rms_axle, half.response.rms, rtol=tol)
    # the heave elements' equivalent rate is part of the half car's axle wheel rate
    heq = half.equivalent.wheel_rate
    full_axle = 2 * res.equivalent.wheel_rate[:, [0, 2]] + res.equivalent.heave_rate
    np.testing.assert_allclose(full_axle, heq, rtol=tol)
    assert np.any(res.equivalent.heave_rate > 2e4 * 1.01)  # its bump stop is reached


@pytest.mark.parametrize("lengths", [(0.12, 0.12), (0.10, 0.16)], ids=["equal", "unequal"])
def test_symmetric_car_with_road_datum_and_contact_filter_is_the_half_car(car, lengths):
    # the aero loads on the height above the road (aero.datum = "road") and the tyre contact
    # filter (enveloped road for equal lengths, per-axle gains otherwise) as the half car has
    # them: a symmetric car on identical tracks gives its axle RMS to 1e-9 on one grid
    aero = dataclasses.replace(car.aero, datum="road")
    c = dataclasses.replace(
        car,
        aero=aero,
        front=dataclasses.replace(car.front, tyre_contact_length=lengths[0]),
        rear=dataclasses.replace(car.rear, tyre_contact_length=lengths[1]),
    )
    fc = FullCar(car=c, roll_inertia=120.0, track_front=1.5, track_rear=1.4,
                 anti_roll_bar_front=6e4, anti_roll_bar_rear=2e4)  # fmt: skip
    road = aeroride.iso8608("C")
    half = half_response(half_linearise(half_sweep(c, SPEEDS)), road, first_points=257, rtol=0.999)
    res = analyze_full(fc, (), road=road, speeds=SPEEDS, coherence=1.0, points=513)
    np.testing.assert_allclose(res.response.rms_axle[1:], half.rms[1:], rtol=1e-9)
    plain = analyze_full(dataclasses.replace(fc, car=car), (), road=road, speeds=SPEEDS,
                         coherence=1.0, points=513)  # fmt: skip
    assert np.abs(plain.response.rms_axle[1:] / res.response.rms_axle[1:] - 1).max() > 1e-3


def _circuits_with_roads():
    """Three circuits: on the analysis road, on ISO class D (w = 2), on a steeper road
    (w = 2.5, not a rescaling); each with an uneven time-at-speed distribution."""
    from aeroride.core.rhpi import Circuit
    from aeroride.core.speed_distribution import SpeedDistribution

    edges = np.array([60.0, 100.0, 150.0, 200.0, 230.0]) * KPH
    dist = SpeedDistribution(edges, np.array([0.1, 0.2, 0.4, 0.3]), name="lap")
    steep = aeroride.Road(level=64e-6, waviness=2.5, name="steep")
    return (
        Circuit("common", 60 * KPH, 230 * KPH, distribution=dist),
        Circuit("rough", 60 * KPH, 230 * KPH, distribution=dist, road=aeroride.iso8608("D")),
        Circuit("steep", 80 * KPH, 200 * KPH, distribution=dist, road=steep),
    )


def test_symmetric_rhpi_t_per_circuit_road_is_the_half_cars_to_1e9(car, full):
    # the half car's RHPI_t (aeroride.core.rhpi.rhpi on its own response per road, evaluated
    # directly on each road) against the full car's per axle on identical tracks; the half
    # car on its first grid and one doubling, the full car on that same grid (513 points)
    from aeroride.core.rhpi import rhpi as half_rhpi
    from aeroride.core.rhpi import road_key

    circuits = _circuits_with_roads()
    road = aeroride.iso8608("C")
    hl = half_linearise(half_sweep(car, SPEEDS))

    def half_on(r):
        return half_response(hl, r, first_points=257, rtol=0.999)

    own = {road_key(c.road): half_on(c.road) for c in circuits if c.road is not None}
    half = half_rhpi(half_on(road), circuits, road_responses=own)
    res = analyze_full(full, circuits, road=road, coherence=1.0, speeds=SPEEDS, points=513)
    r = res.rhpi
    np.testing.assert_allclose(r.axle_t, half.time_weighted[:, :2], rtol=1e-9)
    np.testing.assert_allclose(r.car_t, half.time_weighted[:, 2], rtol=1e-9)
    np.testing.assert_allclose(r.axle, half.index[:, :2], rtol=1e-9)
    # identical tracks, a symmetric car: each corner carries half its axle's load
    np.testing.assert_allclose(r.corner_t[:, [0, 2]], 0.5 * r.axle_t, rtol=1e-12)
    assert len(res.road_responses) == 2  # one response per distinct own road


def test_per_circuit_iso_road_is_an_exact_rescaling_of_the_common_roads(full):
    # class D is 4x class C's Gd(n0) at the same waviness: the analysis rescales the common
    # road's variance; a direct evaluation on class D (the same grid) is the reference
    from aeroride.core.fullcar.road import coherence as make_coherence
    from aeroride.core.rhpi import time_weighted

    circuits = _circuits_with_roads()
    asym = with_corner(full, 0, rate=1.3 * full.corners[0][0].rate)  # cross weight: asymmetric
    res = analyze_full(asym, circuits[:2], speeds=SPEEDS, points=257)
    (road_d, scaled), = res.road_responses  # fmt: skip
    direct = full_response(res.linear, road_d, make_coherence("isotropic"), points=257)
    np.testing.assert_allclose(scaled.variance, direct.variance, rtol=1e-12, atol=0)
    np.testing.assert_allclose(scaled.variance[1:], 4.0 * res.response.variance[1:], rtol=1e-12)
    rms = np.sqrt(direct.variance)
    expected = time_weighted(direct.speed_kph, rms, circuits[1].speed_distribution)
    got = np.concatenate([res.rhpi.corner_t[1], res.rhpi.axle_t[1]])
    np.testing.assert_allclose(got, expected, rtol=1e-12)
    # one ISO class up: exactly a factor 2 in every RHPI_t (linear in the road)
    np.testing.assert_allclose(res.rhpi.axle_t[1], 2.0 * res.rhpi.axle_t[0], rtol=1e-12)


def test_symmetric_equivalent_with_the_equal_variance_tyre_is_the_half_cars(car, full, monkeypatch):
    # the half car's default tyre (the equal-variance gain std(max(0, L))/std(L), Johnson,
    # Kotz & Balakrishnan's rectified-normal moments) on both, the half car's mean state off:
    # identical tracks give the half car's fixed point per corner
    from aeroride.core import analysis
    from aeroride.core.analysis import EQUIVALENT_RTOL

    monkeypatch.setattr(analysis, "MEAN_STATE", False)
    assert analysis.TYRE_CRITERION == "variance"
    speeds = SPEEDS[[2, 4]]
    half = aeroride.analyze(car, (), speeds=speeds, linearisation="equivalent")
    res = analyze_full(full, (), speeds=speeds, coherence=1.0, linearisation="equivalent")
    tol = 4 * EQUIVALENT_RTOL
    eq, heq = res.equivalent, half.equivalent
    np.testing.assert_allclose(res.response.rms_axle, half.response.rms, rtol=tol)
    np.testing.assert_allclose(eq.tyre_rate[:, [0, 2]], 0.5 * heq.tyre_rate, rtol=tol)
    # the gain is not P(contact) where the tyre lifts off (the two criteria differ there)
    price = full.tyre_rate * (1.0 - eq.liftoff_probability)
    assert eq.liftoff_probability.max() > 0.01
    assert np.abs(eq.tyre_rate / price - 1).max() > 10 * tol


def test_equivalent_rhpi_t_is_iterated_again_on_the_circuits_own_road(full):
    # in the equivalent model the rates depend on the road: a circuit on class D must get the
    # fixed point on class D, i.e. what the analysis gives with class D as its analysis road
    from aeroride.core.rhpi import Circuit

    speeds = SPEEDS[1:]
    window = dict(v_min=60 * KPH, v_max=230 * KPH)
    own = Circuit("own road", **window, road=aeroride.iso8608("D"))
    res = analyze_full(full, (own,), speeds=speeds, linearisation="equivalent")
    ref = analyze_full(full, (Circuit("common", **window),), road=aeroride.iso8608("D"),
                       speeds=speeds, linearisation="equivalent")  # fmt: skip
    np.testing.assert_allclose(res.rhpi.corner_t, ref.rhpi.corner_t, rtol=1e-12)
    np.testing.assert_allclose(res.rhpi.axle_t, ref.rhpi.axle_t, rtol=1e-12)
    # and not the analysis road's equivalent model rescaled: the non-linearity is level-dependent
    scaled = 2.0 * analyze_full(full, (Circuit("c", **window),), speeds=speeds,
                                linearisation="equivalent").rhpi.axle_t  # fmt: skip
    assert np.abs(res.rhpi.axle_t / scaled - 1).max() > 0.01
