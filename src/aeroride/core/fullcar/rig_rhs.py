"""The full car's right-hand side and RK4 loop: one source, run by Python or compiled by numba.

The forces of :func:`aeroride.core.fullcar.model.generalised_forces` (corner springs and bump
stops, heave elements on the mean travel of an axle, anti-roll bars, the damping matrix and the
damper curves, tyres that can leave the ground, the aeromap at the axles' ride heights with the
induced angle, or loads held by the rig's actuators, the aero roll moment) are written once, in
:func:`forces`, in the scalar style of the half car's rig (:mod:`aeroride.core.rig.rhs`) over
plain sequences of numbers: the car's parameters (:func:`parameters`, the half car's
:func:`~aeroride.core.rig.rhs.car_parameters` of the wrapped car followed by
:data:`FULL_PARAMETER_NAMES`), its table of non-linear elements (:func:`table`) and the run's
constants (:func:`run_constants`, :data:`RUN_NAMES`). The half car's pieces are reused, not
copied: each bump stop is the half car's PCHIP record (``rhs.bump_record_force``), each damper
curve and hysteresis loop its element record (``rhs.element_record_force``: the loop's loading
curve while compressing, unloading while extending, their mean at rest) and the aeromap, a
polynomial or a grid, its ``rhs.aero_coefficients``; a record names the corner it acts on (0-3,
FL, FR, RL, RR) or the axle of a heave element (4 front, 5 rear).

The same functions serve two paths: lists of floats stepped by :func:`rk4_run` in the
interpreter, and numpy arrays in the same functions compiled by numba
(:mod:`aeroride.core.fullcar.rig_fast`); the arithmetic and its order are the same, so the two
agree to rounding (the tests compare them). Beyond the model, the rig evaluates the bump stops'
hysteresis loops, which the quasi-static and linear models take on their loading curve.

State (14 per run): ``q = (z_s, phi, theta, z_FL, z_FR, z_RL, z_RR)`` from the static state at
rest, then its rates. Road: 8 numbers per half-step sample, the four post heights [m] and their
rates [m/s] (FL, FR, RL, RR).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from aeroride.core.dampers import LinearDamper
from aeroride.core.fullcar import model
from aeroride.core.fullcar.car import FullCar
from aeroride.core.rig import rhs as half
from aeroride.core.rig.options import RigOptions
from aeroride.core.rig.rhs import (
    KIND_DAMPER,
    KIND_LOOP,
    _curve_record,
    aero_coefficients,
    bump_record_force,
    bump_record_length,
    element_record_force,
    element_record_length,
)

__all__ = [
    "FULL_PARAMETER_NAMES",
    "N_FORCES",
    "RUN_NAMES",
    "forces",
    "parameters",
    "rk4_run",
    "rk4_runs",
    "run_constants",
    "sample_forces",
    "table",
]

# numba.prange when aeroride.core.fullcar.rig_fast compiles rk4_runs; range in the interpreter
prange = range

_H = half.N_PARAMETERS  # the half car's parameters come first (its aero entries are read)
FULL_PARAMETER_NAMES = (
    *(f"x_{c}" for c in ("fl", "fr", "rl", "rr")),  # [m] corners ahead of the CG
    *(f"y_{c}" for c in ("fl", "fr", "rl", "rr")),  # [m] corners left of the centre line
    *(f"kt_{c}" for c in ("fl", "fr", "rl", "rr")),  # [N/m] tyre rates
    *(f"ct_{c}" for c in ("fl", "fr", "rl", "rr")),  # [N*s/m] tyre dampings
    *(f"fc0_{c}" for c in ("fl", "fr", "rl", "rr")),  # [N] static contact loads at rest
    *(f"k_{c}" for c in ("fl", "fr", "rl", "rr")),  # [N/m] linear corner wheel rates
    "kh_front", "kh_rear",  # [N/m] heave elements' linear wheel rate on the mean travel
    "bar_front", "bar_rear",  # [N/m] half the anti-roll bar rate at the wheel
    *(f"c_{i}{j}" for i in range(4) for j in range(4)),  # [N*s/m] damping matrix (travels)
    *(f"inv_m_{k}" for k in range(7)),  # [1/kg, 1/(kg m^2)] inverse masses and inertias
    "h0_front", "h0_rear",  # [m] axle static ride heights less the aeromap reference
)  # fmt: skip
_X, _Y, _KT, _CT, _FC0, _K = (_H + 4 * i for i in range(6))
_KH, _BAR, _C = _H + 24, _H + 26, _H + 28
_INV_M, _H0 = _C + 16, _C + 23
N_PARAMETERS = _H + len(FULL_PARAMETER_NAMES)
RUN_NAMES = (
    "qs",  # [N] q*S of the aeromap
    "inv_v",  # [s/m] 1/V
    "held",  # 1: the actuators hold the aero loads, 0: the aeromap
    "fa_front", "fa_rear",  # [N] held axle loads, down positive
    "roll_rate",  # [N*m/rad] aero roll moment per roll angle
    "roll_moment",  # [N*m] the actuators' roll moment
)  # fmt: skip
N_FORCES = 17  # forces(): Q (7), contact loads (4), suspension increments (4), aero (2)
N_STATE = 14


@dataclasses.dataclass(frozen=True)
class _Springs:
    """A tuple of elements where :func:`~aeroride.core.rig.rhs.bump_curves` wants an axle."""

    springs: tuple


def parameters(full: FullCar, *, lift_off: bool = True, aeromap_range="default") -> np.ndarray:
    """The car as the flat vector of the half car's parameters and :data:`FULL_PARAMETER_NAMES`.

    The aeromap window (``aeromap_range`` as :func:`~aeroride.core.fullcar.simulation.
    aeromap_window`) replaces the half car's; the lift-off flag is the half car's.
    """
    from aeroride.core.fullcar.simulation import aeromap_window

    car, ae = full.car, full.car.aero
    p = list(half.car_parameters(car, RigOptions(lift_off=bool(lift_off))))
    ref = np.array([ae.ride_height_reference_front, ae.ride_height_reference_rear])
    lo, hi = aeromap_window(full, aeromap_range)
    p[24:28] = [lo[0] - ref[0], hi[0] - ref[0], lo[1] - ref[1], hi[1] - ref[1]]
    rates = [sum(e.wheel_rate for e in c) for c in full.corners]
    heave = [sum(e.wheel_rate for e in h) for h in full.heave_elements]
    damping = model.curve_dampers(full)[1]  # the damper curves are records of the table
    h0 = 0.5 * (model._PAIR @ full.static_ride_height) - ref
    p += [*full.x, *full.y, *full.tyre_rate, *full.tyre_damping, *full.static_contact_loads]
    p += [*rates, *heave, *(0.5 * full.anti_roll_bar), *damping.ravel()]
    p += [*(1.0 / np.diagonal(full.mass_matrix)), *h0]
    assert len(p) == N_PARAMETERS
    return np.array(p, dtype=float)


def table(full: FullCar) -> np.ndarray:
    """The non-linear elements: ``nb, ne``, nb numbers of bump-stop records, ne of damper and
    loop records, then the aeromap's :func:`~aeroride.core.rig.rhs.map_table`.

    Bump stops are the half car's :class:`~aeroride.core.rig.rhs.BumpCurve` records, dampers
    and loops its :func:`~aeroride.core.rig.rhs.element_table` records, the axle index replaced
    by the target: corner 0-3, or 4 + axle for a heave element. Damper curves act on the corner
    elements (heave and roll dampers are linear, as in :mod:`~aeroride.core.fullcar.model`).
    """
    groups = [(c, elements) for c, elements in enumerate(full.corners)]
    groups += [(4 + i, elements) for i, elements in enumerate(full.heave_elements)]
    bumps: list[float] = []
    records: list[float] = []
    for target, elements in groups:
        for curve in half.bump_curves(_Springs(elements)):  # type: ignore[arg-type]
            bumps += curve.packed(target)
        for e in elements:
            head = [float(target), float(e.count * e.motion_ratio), float(e.motion_ratio)]
            if target < 4 and e.damper is not None and not isinstance(e.damper, LinearDamper):
                records += [KIND_DAMPER, *head, *_curve_record(e.damper.curve())]
            if e.hysteresis is not None:
                records += [KIND_LOOP, *head, float(e.bump_stop_gap)]
                loop = e.hysteresis
                records += _curve_record(loop.loading_curve) + _curve_record(loop.unloading_curve)
    out = [float(len(bumps)), float(len(records)), *bumps, *records, *half.map_table(full.car)]
    return np.array(out, dtype=float)


def run_constants(full: FullCar, speed: float, aero_fixed=None, roll_moment: float = 0.0):
    """The run's constants (:data:`RUN_NAMES`) at ``speed`` [m/s]: the aeromap's q*S, or the
    held axle loads ``aero_fixed`` (front, rear) [N]; the roll moment [N*m]."""
    ae = full.car.aero
    qs = 0.5 * ae.air_density * ae.reference_area * speed**2
    held = aero_fixed is not None
    fa = np.zeros(2) if not held else np.asarray(aero_fixed, dtype=float)
    kx = float(model.roll_moment_rate(full, speed))
    vals = [qs, 1.0 / speed, float(held), fa[0], fa[1], kx, float(roll_moment)]
    return np.array(vals, dtype=float)


def _pick(t, a0, a1, a2, a3, a4, a5):
    """The value of target t (0-5) of six."""
    if t < 2:
        return a0 if t == 0 else a1
    if t < 4:
        return a2 if t == 2 else a3
    return a4 if t == 4 else a5


def _add(t, f, a0, a1, a2, a3, a4, a5):
    """The six values with f added to that of target t (0-5)."""
    if t == 0:
        a0 += f
    elif t == 1:
        a1 += f
    elif t == 2:
        a2 += f
    elif t == 3:
        a3 += f
    elif t == 4:
        a4 += f
    else:
        a5 += f
    return a0, a1, a2, a3, a4, a5


def _element_forces(tab, s0, s1, s2, s3, w0, w1, w2, w3):
    """The forces [N] of the table's records on the corners (4) and the heave elements (2) at
    wheel travels s [m] and rates w [m/s] (bump positive)."""
    sh0 = 0.5 * (s0 + s1)
    sh1 = 0.5 * (s2 + s3)
    wh0 = 0.5 * (w0 + w1)
    wh1 = 0.5 * (w2 + w3)
    f0 = f1 = f2 = f3 = g0 = g1 = 0.0
    k = 2
    n = 2 + int(tab[0])
    while k < n:
        t = int(tab[k] + 0.5)
        f = bump_record_force(tab, k, _pick(t, s0, s1, s2, s3, sh0, sh1))
        f0, f1, f2, f3, g0, g1 = _add(t, f, f0, f1, f2, f3, g0, g1)
        k += bump_record_length(tab, k)
    n = n + int(tab[1])
    while k < n:
        t = int(tab[k + 1] + 0.5)
        s = _pick(t, s0, s1, s2, s3, sh0, sh1)
        f = element_record_force(tab, k, s, _pick(t, w0, w1, w2, w3, wh0, wh1))
        f0, f1, f2, f3, g0, g1 = _add(t, f, f0, f1, f2, f3, g0, g1)
        k += element_record_length(tab, k)
    return f0, f1, f2, f3, g0, g1


def _tyre(p, road, o, x, c, lift_off):
    """Contact load and its increment on the static load [N] of corner c."""
    ft = p[_KT + c] * (road[o + c] - x[3 + c]) + p[_CT + c] * (road[o + 4 + c] - x[10 + c])
    fc = p[_FC0 + c] + ft
    if lift_off and fc < 0.0:
        fc = 0.0
        ft = -p[_FC0 + c]
    return fc, ft


def _damping(p, c, w0, w1, w2, w3):
    """Row c of the linear damping matrix times the travel rates [N]."""
    o = _C + 4 * c
    return p[o] * w0 + p[o + 1] * w1 + p[o + 2] * w2 + p[o + 3] * w3


def _aero(p, tab, const, x):
    """Aero axle loads (front, rear) [N, down]: held by the actuators or from the aeromap at
    the axles' ride heights with the induced angle of the pitch rate (the half car's)."""
    if const[2] > 0.5:
        return const[3], const[4]
    pe = x[1] + (p[19] * x[8] - x[7]) * const[1]
    dhf = p[_H0] + x[0] + p[0] * pe
    dhr = p[_H0 + 1] + x[0] - p[1] * pe
    czf, cz = aero_coefficients(p, tab, dhf, dhr)
    return const[0] * czf, const[0] * (cz - czf)


def forces(p, tab, const, x, road, j, out) -> None:
    """The generalised forces and the loads at state ``x`` (14) and road sample j.

    ``p`` :func:`parameters`, ``tab`` :func:`table`, ``const`` :func:`run_constants`; ``road``
    8 numbers per sample. Writes ``out`` (:data:`N_FORCES`): Q (7) [N, N*m], the contact loads
    (4) [N], the suspension force increments at the wheels (4) [N], the aero loads (2) [N].
    """
    zs, ph, th, vs, vp, vt = x[0], x[1], x[2], x[7], x[8], x[9]
    s0 = x[3] - (zs + p[_X] * ph + p[_Y] * th)
    s1 = x[4] - (zs + p[_X + 1] * ph + p[_Y + 1] * th)
    s2 = x[5] - (zs + p[_X + 2] * ph + p[_Y + 2] * th)
    s3 = x[6] - (zs + p[_X + 3] * ph + p[_Y + 3] * th)
    w0 = x[10] - (vs + p[_X] * vp + p[_Y] * vt)
    w1 = x[11] - (vs + p[_X + 1] * vp + p[_Y + 1] * vt)
    w2 = x[12] - (vs + p[_X + 2] * vp + p[_Y + 2] * vt)
    w3 = x[13] - (vs + p[_X + 3] * vp + p[_Y + 3] * vt)
    e0, e1, e2, e3, g0, g1 = _element_forces(tab, s0, s1, s2, s3, w0, w1, w2, w3)
    hf = 0.5 * (p[_KH] * (0.5 * (s0 + s1)) + g0)  # each corner's half of the heave element
    hr = 0.5 * (p[_KH + 1] * (0.5 * (s2 + s3)) + g1)
    bf = p[_BAR] * (s0 - s1)
    br = p[_BAR + 1] * (s2 - s3)
    fs0 = p[_K] * s0 + _damping(p, 0, w0, w1, w2, w3) + e0 + hf + bf
    fs1 = p[_K + 1] * s1 + _damping(p, 1, w0, w1, w2, w3) + e1 + hf - bf
    fs2 = p[_K + 2] * s2 + _damping(p, 2, w0, w1, w2, w3) + e2 + hr + br
    fs3 = p[_K + 3] * s3 + _damping(p, 3, w0, w1, w2, w3) + e3 + hr - br
    lift = p[20] > 0.5
    o = 8 * j
    fc0, ft0 = _tyre(p, road, o, x, 0, lift)
    fc1, ft1 = _tyre(p, road, o, x, 1, lift)
    fc2, ft2 = _tyre(p, road, o, x, 2, lift)
    fc3, ft3 = _tyre(p, road, o, x, 3, lift)
    faf, far = _aero(p, tab, const, x)
    b0 = fs0 - 0.5 * faf
    b1 = fs1 - 0.5 * faf
    b2 = fs2 - 0.5 * far
    b3 = fs3 - 0.5 * far
    out[0] = b0 + b1 + b2 + b3
    out[1] = p[_X] * b0 + p[_X + 1] * b1 + p[_X + 2] * b2 + p[_X + 3] * b3
    out[2] = p[_Y] * b0 + p[_Y + 1] * b1 + p[_Y + 2] * b2 + p[_Y + 3] * b3
    out[2] = out[2] + const[5] * th + const[6]
    out[3], out[4], out[5], out[6] = ft0 - fs0, ft1 - fs1, ft2 - fs2, ft3 - fs3
    out[7], out[8], out[9], out[10] = fc0, fc1, fc2, fc3
    out[11], out[12], out[13], out[14] = fs0, fs1, fs2, fs3
    out[15], out[16] = faf, far


def _derivative(p, tab, const, xs, road, j, f, d) -> None:
    """The state's rate ``d`` (14) at ``xs`` and road sample j (``f``: forces' scratch)."""
    forces(p, tab, const, xs, road, j, f)
    for i in range(7):
        d[i] = xs[7 + i]
        d[7 + i] = f[i] * p[_INV_M + i]


def rk4_run(p, tab, const, x0, road, h: float, n_steps: int, every: int, out, work) -> int:
    """Fixed-step RK4 of one run; road samples on the half-step grid (2 n_steps + 1, 8 each).

    The states before steps 0, every, 2 every, ... are written to the flat ``out`` (14 per
    sample); a sample that is not finite stops the run there (the rest of ``out`` is left as
    it was, NaN). ``work`` is six rows of at least 17 numbers (scratch). Returns the number of
    samples written.
    """
    x, xs, k1, k2, k3, k4 = work[0], work[1], work[2], work[3], work[4], work[5]
    f = work[6]
    for m in range(N_STATE):
        x[m] = x0[m]
    hh = 0.5 * h
    h6 = h / 6.0
    k_out = 0
    for i in range(n_steps + 1):
        if i % every == 0:
            chk = 0.0
            for m in range(N_STATE):
                chk += x[m]
            if chk - chk != 0.0:
                return k_out
            o = N_STATE * k_out
            for m in range(N_STATE):
                out[o + m] = x[m]
            k_out += 1
        if i == n_steps:
            break
        j = 2 * i
        _derivative(p, tab, const, x, road, j, f, k1)
        for m in range(N_STATE):
            xs[m] = x[m] + hh * k1[m]
        _derivative(p, tab, const, xs, road, j + 1, f, k2)
        for m in range(N_STATE):
            xs[m] = x[m] + hh * k2[m]
        _derivative(p, tab, const, xs, road, j + 1, f, k3)
        for m in range(N_STATE):
            xs[m] = x[m] + h * k3[m]
        _derivative(p, tab, const, xs, road, j + 2, f, k4)
        for m in range(N_STATE):
            x[m] = x[m] + h6 * (k1[m] + 2.0 * (k2[m] + k3[m]) + k4[m])
    return k_out


def rk4_runs(ps, tabs, tab_at, consts, x0s, road, road_at, n_steps, h: float, every: int, out, out_at, done, work) -> None:  # fmt: skip  # noqa: E501
    """:func:`rk4_run` over runs r (in parallel when compiled), each on its own slices.

    Run r: parameters ``ps[r]``, table ``tabs[tab_at[r]:tab_at[r + 1]]``, constants
    ``consts[r]``, start ``x0s[r]``, road ``road`` from ``road_at[r]`` (8 (2 n_steps[r] + 1)
    numbers), samples written to ``out`` from ``out_at[r]``, scratch ``work[r]``; ``done[r]``
    the samples written.
    """
    for r in prange(consts.shape[0]):
        a = road_at[r]
        b = a + 8 * (2 * n_steps[r] + 1)
        o = out_at[r]
        m = N_STATE * (n_steps[r] // every + 1)
        tab = tabs[tab_at[r] : tab_at[r + 1]]
        done[r] = rk4_run(
            ps[r], tab, consts[r], x0s[r], road[a:b], h, n_steps[r], every, out[o : o + m], work[r]
        )


def sample_forces(p, tab, const, x, road, out, f) -> None:
    """:func:`forces` at n samples: states ``x`` flat (14 per sample), road 8 per sample, the
    forces written to the flat ``out`` (:data:`N_FORCES` per sample); ``f`` scratch (17)."""
    n = len(x) // N_STATE
    for i in range(n):
        forces(p, tab, const, x[N_STATE * i : N_STATE * (i + 1)], road, i, f)
        for k in range(N_FORCES):
            out[N_FORCES * i + k] = f[k]
