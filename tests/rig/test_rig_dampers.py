"""Non-linear dampers and bump-stop hysteresis in the rig: exact curves, energy per cycle.

References from outside the rig: the energy a linear damper dissipates per cycle of a sine of
amplitude X at w, ``pi c w X^2`` (Den Hartog, Mechanical Vibrations, section 2.7 / any vibration
text); the same integral for a piecewise-linear (knee) damper in closed form (derived in
:func:`knee_cycle_energy`); the area of a hysteresis loop, the integral of loading minus
unloading force over the travel swept, by scipy's own PCHIP and adaptive quadrature.
"""

from __future__ import annotations

import dataclasses as dc
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.interpolate import PchipInterpolator

import aeroride as ar
from aeroride.core import rig
from aeroride.core.dampers import ClickDamper, DamperBranch, DynoTable, KneeDamper, LinearDamper
from aeroride.core.rig import fast, rhs  # noqa: F401 (fast: read by the skip condition)
from tests.rig.rig_cars import hysteretic, linear_variant, with_dampers

# the pre-retune example car, frozen (tests/data/golden): the values these tests were written on
GOLDEN_CAR = Path(__file__).resolve().parents[1] / "data" / "golden" / "f3.toml"

# a string condition: evaluated when a test runs, so collection does not import numba
needs_numba = pytest.mark.skipif("not fast.available()", reason="numba is not installed")
KPH = 1 / 3.6

KNEE_F = KneeDamper(
    DamperBranch((3000.0, 1200.0), (0.03,)), DamperBranch((5000.0, 2000.0), (0.03,))
)
KNEE_R = KneeDamper(
    DamperBranch((4500.0, 2500.0, 1000.0), (0.02, 0.1)), DamperBranch((7500.0, 3000.0), (0.05,))
)
DYNO = DynoTable((-0.3, -0.05, 0.0, 0.04, 0.3), (-2400.0, -600.0, 0.0, 200.0, 900.0))
CLICKS = ClickDamper(
    (LinearDamper(2000.0), KNEE_F, DYNO), (DYNO, KNEE_R), bump_click=1, rebound_click=0
)


def shoelace(x, y) -> float:
    """Area enclosed by the closed polygon (x, y) (positive counter-clockwise in (x, y))."""
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def knee_side(c1: float, c2: float, vk: float, v: float) -> float:
    """int_{-pi/2}^{pi/2} F(v cos t) cos t dt for one side: rate c1 to the knee vk, c2 beyond."""
    base = c1 * v * math.pi / 2
    if v <= vk:
        return base
    tk = math.acos(vk / v)
    return base + (c2 - c1) * (v * (tk + math.sin(tk) * math.cos(tk)) - 2.0 * vk * math.sin(tk))


def knee_cycle_energy(d: KneeDamper, x: float, w: float) -> float:
    """Energy [J] per cycle of a one-knee damper on a sine of amplitude x [m] at w [rad/s].

    ``E = int F(v) v dt = (V / w) int_0^{2 pi} F(V cos t) cos t dt`` with V = x w, split into
    the bump half (cos t > 0) and the rebound half, each in closed form (:func:`knee_side`).
    """
    v = x * w
    bump = knee_side(*d.bump.rates, d.bump.knees[0], v)
    reb = knee_side(*d.rebound.rates, d.rebound.knees[0], v)
    return v / w * (bump + reb)


@pytest.fixture(scope="module")
def car():
    return ar.load_car(GOLDEN_CAR)


def test_element_forces_are_the_curves(car):
    """The packed records give each element's damper curve and loop force at the wheel."""
    nl = hysteretic(with_dampers(car, CLICKS, KNEE_R), share=0.4)
    tab = rhs.rig_table(nl)
    rng = np.random.default_rng(3)
    for _ in range(300):
        s = rng.uniform(-0.01, 0.03, 2)
        w = rng.uniform(-0.6, 0.6, 2) * rng.choice([0.0, 0.01, 1.0])
        got = rhs.element_forces(tab, s[0], s[1], w[0], w[1])
        for k, ax in enumerate((nl.front, nl.rear)):
            want = 0.0
            for e in ax.springs:
                mr = e.motion_ratio
                want += e.count * mr * float(e.damper.force(mr * w[k]))
                x = mr * s[k] - e.bump_stop_gap
                want += e.count * mr * float(e.hysteresis.force(x, mr * w[k]))
            assert got[k] == pytest.approx(want, rel=1e-12, abs=1e-9)


def test_linear_curve_is_damper_rate(car):
    """A damper given as a linear curve runs as the same car with ``damper_rate`` (to rounding)."""
    c_f, c_r = (e.damper_rate for e in (car.front.springs[0], car.rear.springs[0]))
    curved = with_dampers(car, LinearDamper(c_f), DynoTable((-1.0, 0.0, 1.0), (-c_r, 0.0, c_r)))
    inp = rig.road_input(ar.iso8608("C"), 150 * KPH, car.wheelbase, duration=2.0, scale=2.0)
    a = rig.simulate(car, 150 * KPH, inp, compiled=False)
    b = rig.simulate(curved, 150 * KPH, inp, compiled=False)
    assert a.lift_off_share.max() > 0.02  # bump stops and lift-off exercised
    for name in ("state", "contact", "suspension"):
        x, y = getattr(a, name), getattr(b, name)
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-9 * np.abs(x).max(), err_msg=name)


def _sine(freq: float, amplitude: float, cycles: int, warmup: float = 3.0):
    """In-phase sine on all posts: ``amplitude * cos(2 pi f t)``, whole cycles recorded."""
    return rig.HarmonicInput(
        k=np.array([1.0]),
        coef=np.array([amplitude + 0j]),
        period=1.0 / freq,
        delay=0.0,
        duration=cycles / freq,
        warmup=warmup,
        kind="sine",
    )


def _last_cycle(res, freq):
    n = round(1.0 / (freq * (res.time[1] - res.time[0])))
    return slice(res.time.size - n, res.time.size)


def test_linear_damper_energy_per_cycle_in_the_rig(car):
    """Rig run of a linear car on a sine: damper work per cycle = pi c w X^2."""
    c = 4000.0
    lin = with_dampers(linear_variant(car), LinearDamper(c), LinearDamper(6000.0))
    f = 4.0  # [Hz] a whole number of 0.25 ms steps per cycle
    res = rig.simulate(lin, 0.0, _sine(f, 0.004, 12), step=2.5e-4)
    cyc = _last_cycle(res, f)
    s = res.wheel_travel[cyc, 0]
    x = res.state[cyc]
    ws = x[:, 6] - x[:, 4] - lin.a * x[:, 5]
    force = np.array(
        [
            rhs.element_forces(rhs.rig_table(lin), si, 0.0, wi, 0.0)[0]
            for si, wi in zip(s, ws, strict=True)
        ]
    )
    t = res.time[cyc]
    w = 2 * np.pi * f
    basis = np.column_stack([np.cos(w * t), np.sin(w * t), np.ones_like(t)])
    coef = np.linalg.lstsq(basis, s, rcond=None)[0]
    amp = math.hypot(coef[0], coef[1])
    e = lin.front.springs[0]
    c_wheel = e.count * e.motion_ratio**2 * c
    assert abs(shoelace(s, force)) == pytest.approx(math.pi * c_wheel * w * amp**2, rel=2e-4)


@pytest.mark.parametrize("amplitude", [0.005, 0.02, 0.05])  # below, at and far above the knee
def test_knee_damper_loop_area(car, amplitude):
    """Force-travel loop of a digressive, asymmetric damper on a sine = its closed form."""
    one = with_dampers(car, KNEE_F, KNEE_F)
    tab = rhs.rig_table(one)
    e = one.front.springs[0]
    w = 2 * np.pi * 2.0
    t = np.linspace(0.0, 2 * np.pi / w, 4001)[:-1]
    s = amplitude * np.sin(w * t)  # wheel travel [m]
    ds = amplitude * w * np.cos(w * t)
    fw = np.array([rhs.element_forces(tab, 0.0, 0.0, v, 0.0)[0] for v in ds])
    want = e.count * knee_cycle_energy(KNEE_F, e.motion_ratio * amplitude, w)
    assert -shoelace(s, fw) == pytest.approx(want, rel=1e-5)


def _loop_reference(e, x_lo: float, x_hi: float) -> float:
    """int (loading - unloading) dx over [x_lo, x_hi] in contact, scipy PCHIP and quad."""
    t = np.asarray(e.hysteresis.travel)
    lo = PchipInterpolator(t, e.hysteresis.loading)
    un = PchipInterpolator(t, e.hysteresis.unloading)
    a, b = max(x_lo, 0.0), x_hi
    return quad(lambda x: float(lo(x) - un(x)), a, b, points=list(t[(t > a) & (t < b)]))[0]


def test_hysteresis_loop_area_kinematic(car):
    """The rig's loop force switches with the direction: loop area = integral of the width."""
    hc = hysteretic(car, share=0.3)
    tab = rhs.rig_table(hc)
    e = hc.rear.springs[0]
    w = 2 * np.pi * 4.0
    t = np.linspace(0.0, 2 * np.pi / w, 20001)[:-1]
    s0, amp = 0.014, 0.004  # [m] wheel travel: contact at 12.8 mm, spring x up to 3.6 mm
    s = s0 + amp * np.sin(w * t)
    ds = amp * w * np.cos(w * t)
    fw = np.array(
        [rhs.element_forces(tab, 0.0, si, 0.0, vi)[1] for si, vi in zip(s, ds, strict=True)]
    )
    mr = e.motion_ratio
    x = mr * s - e.bump_stop_gap
    want = e.count * _loop_reference(e, x.min(), x.max())
    assert want > 0.5  # [J] a real loop
    assert -shoelace(s, fw) == pytest.approx(want, rel=1e-3)


def test_hysteresis_loop_energy_in_the_rig(car):
    """A rig run on a sine: the front stop's loop encloses the width integral of its cycle."""
    base = linear_variant(car)  # no bump stops, no aero: the loop is the only non-linearity
    stop = car.front.springs[0]
    loop = hysteretic(car, share=0.4).front.springs[0].hysteresis
    elem = dc.replace(
        base.front.springs[0],
        bump_stop=stop.bump_stop,
        bump_stop_gap=stop.bump_stop_gap,
        hysteresis=loop,
    )
    hc = dc.replace(base, front=dc.replace(base.front, springs=(elem,)))
    f = 8.0  # [Hz] between the body and wheel-hop modes: large travel
    res = rig.simulate(hc, 0.0, _sine(f, 0.01, 16), step=2.5e-4, lift_off=False)
    cyc = _last_cycle(res, f)
    x = res.state[cyc]
    s = res.wheel_travel[cyc, 0]
    ws = x[:, 6] - x[:, 4] - hc.a * x[:, 5]
    tab = rhs.rig_table(hc)
    assert int(tab[0]) == 0  # the stop is in the loop record only
    fw = np.array(
        [rhs.element_forces(tab, si, 0.0, wi, 0.0)[0] for si, wi in zip(s, ws, strict=True)]
    )
    xs = elem.motion_ratio * s - elem.bump_stop_gap
    want = elem.count * _loop_reference(elem, xs.min(), xs.max())
    assert xs.max() > 0.002  # [m] well into the stop
    assert -shoelace(s, fw) == pytest.approx(want, rel=0.01)


@needs_numba
@pytest.mark.parametrize("kind", ["road", "sweep", "kerb"])
def test_compiled_equals_interpreter_nonlinear(car, kind):
    """Damper curves, clicks and loops: the compiled rig equals the interpreter to rounding."""
    nl = hysteretic(with_dampers(car, CLICKS, KNEE_R), share=0.5)
    v = 180 * KPH
    inp = {
        "road": rig.road_input(
            ar.iso8608("C"), v, car.wheelbase, duration=1.0, warmup=0.3, scale=3.0
        ),
        "sweep": rig.sweep_input(f_start=2.0, f_end=25.0, sweep_time=1.5, tail=0.3),
        "kerb": rig.kerb_input(v, car.wheelbase, settle=0.6),
    }[kind]
    a = rig.simulate(nl, v, inp, compiled=True)
    b = rig.simulate(nl, v, inp, compiled=False)
    for name in ("state", "contact", "suspension", "aero"):
        x, y = getattr(a, name), getattr(b, name)
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-12 * np.abs(x).max(), err_msg=name)
    assert a.wheel_travel[:, 1].max() > nl.rear.bump_stop_gap  # in the rear loop


def test_step_limit_sees_the_steepest_damper(car):
    """A damper whose high-speed rate is steeper than its low-speed one tightens max_step."""
    steep = KneeDamper(DamperBranch((4000.0, 40000.0), (0.05,)), DamperBranch((4000.0,)))
    assert rig.max_step(with_dampers(car, steep, KNEE_R)) < rig.max_step(
        with_dampers(car, KNEE_F, KNEE_R)
    )
