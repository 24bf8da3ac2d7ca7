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
    "N_SAMPLE",
    "RUN_NAMES",
    "forces",
    "parameters",
    "rk4_run",
    "run_constants",
    "sample_forces",
    "table",
]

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
N_SAMPLE = 24  # rk4_run's output per sample: the state, then the loads (forces()[7:])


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


def _tyre(p, road, o, c, z, v, lift_off):
    """Contact load and its increment on the static load [N] of corner c, its wheel at
    height z [m] rising at v [m/s] (scalars, not the state: a tuple indexed by a variable is
    slow compiled)."""
    ft = p[_KT + c] * (road[o + c] - z) + p[_CT + c] * (road[o + 4 + c] - v)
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


def forces(p, tab, const, x, road, j) -> tuple:
    """The generalised forces and the loads at state ``x`` (14) and road sample j.

    ``p`` :func:`parameters`, ``tab`` :func:`table`, ``const`` :func:`run_constants`; ``road``
    8 numbers per sample. Returns :data:`N_FORCES` numbers: Q (7) [N, N*m], the contact loads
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
    fc0, ft0 = _tyre(p, road, o, 0, x[3], x[10], lift)
    fc1, ft1 = _tyre(p, road, o, 1, x[4], x[11], lift)
    fc2, ft2 = _tyre(p, road, o, 2, x[5], x[12], lift)
    fc3, ft3 = _tyre(p, road, o, 3, x[6], x[13], lift)
    faf, far = _aero(p, tab, const, x)
    b0 = fs0 - 0.5 * faf
    b1 = fs1 - 0.5 * faf
    b2 = fs2 - 0.5 * far
    b3 = fs3 - 0.5 * far
    roll = p[_Y] * b0 + p[_Y + 1] * b1 + p[_Y + 2] * b2 + p[_Y + 3] * b3
    return (
        b0 + b1 + b2 + b3,
        p[_X] * b0 + p[_X + 1] * b1 + p[_X + 2] * b2 + p[_X + 3] * b3,
        roll + const[5] * th + const[6],
        ft0 - fs0, ft1 - fs1, ft2 - fs2, ft3 - fs3,
        fc0, fc1, fc2, fc3,
        fs0, fs1, fs2, fs3,
        faf, far,
    )  # fmt: skip


def _rate(p, x, f) -> tuple:
    """The state's rate (14) at ``x`` from its forces ``f``: the velocities, then M^-1 Q."""
    o = _INV_M
    return (
        x[7], x[8], x[9], x[10], x[11], x[12], x[13],
        f[0] * p[o], f[1] * p[o + 1], f[2] * p[o + 2], f[3] * p[o + 3],
        f[4] * p[o + 4], f[5] * p[o + 5], f[6] * p[o + 6],
    )  # fmt: skip


def _derivative(p, tab, const, x, road, j) -> tuple:
    """The state's rate (14) at ``x`` and road sample j."""
    return _rate(p, x, forces(p, tab, const, x, road, j))


def _stage(x, a, d) -> tuple:
    """``x + a*d`` of two states (14)."""
    return (x[0] + a * d[0], x[1] + a * d[1], x[2] + a * d[2], x[3] + a * d[3], x[4] + a * d[4], x[5] + a * d[5], x[6] + a * d[6], x[7] + a * d[7], x[8] + a * d[8], x[9] + a * d[9], x[10] + a * d[10], x[11] + a * d[11], x[12] + a * d[12], x[13] + a * d[13])  # fmt: skip  # noqa: E501


def _rk4_sum(x, h6, d1, d2, d3, d4) -> tuple:
    """RK4's ``x + h/6 (d1 + 2 (d2 + d3) + d4)`` (14)."""
    return (x[0] + h6 * (d1[0] + 2.0 * (d2[0] + d3[0]) + d4[0]), x[1] + h6 * (d1[1] + 2.0 * (d2[1] + d3[1]) + d4[1]), x[2] + h6 * (d1[2] + 2.0 * (d2[2] + d3[2]) + d4[2]), x[3] + h6 * (d1[3] + 2.0 * (d2[3] + d3[3]) + d4[3]), x[4] + h6 * (d1[4] + 2.0 * (d2[4] + d3[4]) + d4[4]), x[5] + h6 * (d1[5] + 2.0 * (d2[5] + d3[5]) + d4[5]), x[6] + h6 * (d1[6] + 2.0 * (d2[6] + d3[6]) + d4[6]), x[7] + h6 * (d1[7] + 2.0 * (d2[7] + d3[7]) + d4[7]), x[8] + h6 * (d1[8] + 2.0 * (d2[8] + d3[8]) + d4[8]), x[9] + h6 * (d1[9] + 2.0 * (d2[9] + d3[9]) + d4[9]), x[10] + h6 * (d1[10] + 2.0 * (d2[10] + d3[10]) + d4[10]), x[11] + h6 * (d1[11] + 2.0 * (d2[11] + d3[11]) + d4[11]), x[12] + h6 * (d1[12] + 2.0 * (d2[12] + d3[12]) + d4[12]), x[13] + h6 * (d1[13] + 2.0 * (d2[13] + d3[13]) + d4[13]))  # fmt: skip  # noqa: E501


def _state(v, o: int) -> tuple:
    """The 14 numbers of ``v`` from ``v[o]`` as a state."""
    return (v[o], v[o + 1], v[o + 2], v[o + 3], v[o + 4], v[o + 5], v[o + 6], v[o + 7], v[o + 8], v[o + 9], v[o + 10], v[o + 11], v[o + 12], v[o + 13])  # fmt: skip  # noqa: E501


def _put(out, o: int, x, f) -> bool:
    """Write the state x (14) and the loads of its forces f (contact 4, suspension 4, aero 2)
    to ``out[o:o + 24]`` if the state is finite; whether it was."""
    chk = x[0] + x[1] + x[2] + x[3] + x[4] + x[5] + x[6] + x[7] + x[8] + x[9] + x[10] + x[11] + x[12] + x[13]  # fmt: skip  # noqa: E501
    if chk - chk != 0.0:
        return False
    out[o], out[o + 1], out[o + 2], out[o + 3], out[o + 4], out[o + 5], out[o + 6] = x[:7]
    out[o + 7], out[o + 8], out[o + 9], out[o + 10], out[o + 11], out[o + 12], out[o + 13] = x[7:]
    out[o + 14], out[o + 15], out[o + 16], out[o + 17], out[o + 18] = f[7:12]
    out[o + 19], out[o + 20], out[o + 21], out[o + 22], out[o + 23] = f[12:]
    return True


def rk4_run(p, tab, const, x0, road, h: float, n_steps: int, every: int, out) -> int:
    """Fixed-step RK4 of one run; road samples on the half-step grid (2 n_steps + 1, 8 each).

    Before steps 0, every, 2 every, ... the state (14) and its loads (contact 4, suspension
    increments 4, aero 2: :func:`forces`, the first stage's) are written to the flat ``out``
    (:data:`N_SAMPLE` per sample); a state that is not finite stops the run there (the rest of
    ``out`` is left as it was). Returns the number of samples written. The state is a tuple,
    not an array: this loop is the rig's run time (four right-hand sides per step).
    """
    x = _state(x0, 0)
    hh = 0.5 * h
    h6 = h / 6.0
    k_out = 0
    for i in range(n_steps + 1):
        j = 2 * i
        f = forces(p, tab, const, x, road, j)
        if i % every == 0:
            if not _put(out, N_SAMPLE * k_out, x, f):
                return k_out
            k_out += 1
        if i == n_steps:
            break
        d1 = _rate(p, x, f)
        d2 = _derivative(p, tab, const, _stage(x, hh, d1), road, j + 1)
        d3 = _derivative(p, tab, const, _stage(x, hh, d2), road, j + 1)
        d4 = _derivative(p, tab, const, _stage(x, h, d3), road, j + 2)
        x = _rk4_sum(x, h6, d1, d2, d3, d4)
    return k_out


def sample_forces(p, tab, const, x, road, out) -> None:
    """:func:`forces` at n samples: states ``x`` flat (14 per sample), road 8 per sample, the
    forces written to the flat ``out`` (:data:`N_FORCES` per sample)."""
    for i in range(len(x) // N_STATE):
        f = forces(p, tab, const, _state(x, N_STATE * i), road, i)
        o = N_FORCES * i
        out[o], out[o + 1], out[o + 2], out[o + 3], out[o + 4], out[o + 5], out[o + 6] = f[:7]
        out[o + 7], out[o + 8], out[o + 9], out[o + 10] = f[7:11]
        out[o + 11], out[o + 12], out[o + 13], out[o + 14], out[o + 15], out[o + 16] = f[11:]
