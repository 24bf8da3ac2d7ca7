"""The rig's right-hand side and the RK4 loop that steps it: one source, run by Python or numba.

The accelerations of ``aeroride.core.model``'s non-linear half car are written once, in
:func:`accelerations`, in a scalar style over plain sequences of numbers: the car's parameters
(:func:`car_parameters`, a flat vector laid out by :data:`PARAMETER_NAMES`) and its bump-stop
tables and non-linear elements (:func:`rig_table`: the core's PCHIP of each bump-stop table,
the damper curves and hysteresis loops, packed flat). The same functions
serve two paths:

- Python: lists of floats, stepped by :func:`rk4_run` in the interpreter (no numba needed);
- compiled: :mod:`aeroride.core.rig.fast` hands these very functions to numba
  (``register_jitable`` and ``njit(cache=True)``) with numpy arrays of the same numbers.

Both evaluate the same arithmetic in the same order, so their states agree to the last bits (the
tests compare them). The parts come from the core's objects: the bump-stop curves are the core's
own PCHIP of each table (``aeroride.core.elements``), extended linearly beyond it; the aeromap
is the car's :class:`~aeroride.core.car.Polynomial2` coefficients; the static loads are
``aeroride.core.model.static_suspension_loads`` and ``Car.static_axle_loads``. The tests check
the accelerations against ``aeroride.core.model.equations_of_motion`` and the bump forces
against ``aeroride.core.elements.axle_force`` at random states.

Non-linear dampers and bump-stop hysteresis loops (``SpringElement.damper`` /
``.hysteresis``, :mod:`aeroride.core.dampers`) are evaluated exactly, never linearised: each
curve is packed as a flat record of its breaks and piece coefficients
(:func:`element_table`), the damper's force from the shaft velocity, the loop's from the
compression and the direction of motion (loading curve while compressing, unloading while
extending, their mean at rest, as :class:`~aeroride.core.dampers.HysteresisLoop` defines it).
Elements with a plain ``damper_rate`` stay in the linear wheel damping of the parameters.

Beyond the reference equations the rig adds three options (:class:`RigOptions`): the aeromap
ride heights clipped to a range, evaluated above the posts (``aero_on_road``), or replaced by
constant quasi-static loads (``aero='steady'``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from aeroride.core.aeromap_grid import GridAeromap
from aeroride.core.car import Aeromap, Axle, Car, Polynomial2
from aeroride.core.elements import _pchip
from aeroride.core.equivalent import PiecewisePolynomial
from aeroride.core.model import equations_of_motion, static_suspension_loads
from aeroride.core.rig.options import RideHeightRange, RigOptions
from aeroride.errors import RigError

__all__ = [
    "PARAMETER_NAMES",
    "BumpCurve",
    "RunConstants",
    "accelerations",
    "bump_curves",
    "bump_forces",
    "bump_range_forces",
    "bump_table",
    "car_parameters",
    "element_forces",
    "element_table",
    "grid_value",
    "linear_damping",
    "loads",
    "make_rhs",
    "map_table",
    "rig_table",
    "rk4_run",
    "rk4_runs",
    "run_constants",
    "sample_loads",
]

# numba.prange when aeroride.core.rig.fast compiles rk4_runs; range in the interpreter
prange = range

PARAMETER_NAMES = (
    "a", "b", "g",  # [m, m, m/s^2] CG to front and rear axle, gravity
    "fs0f", "fs0r", "fc0f", "fc0r",  # [N] static suspension and contact loads at rest
    "kf", "kr", "cf", "cr",  # [N/m, N s/m] wheel rates and dampings
    "ktf", "ktr", "ctf", "ctr",  # [N/m, N s/m] tyre rates and dampings
    "inv_ms", "inv_i", "inv_mf", "inv_mr",  # [1/kg, 1/(kg m^2)] inverse masses and inertia
    "lq", "lift_off",  # [m] induced-angle lever; 1 when tyres may leave the ground, else 0
    "hf0", "hr0", "road_k",  # [m] static ride heights - map reference; 1 for aero on road
    "lof", "hif", "lor", "hir",  # [m] aeromap window of the deviations
    "share_is_balance",  # 1: front share = balance * Cz; 0: front Cz = Cz - Cm
    "cz0", "czf", "czr", "czff", "czrr", "czfr",  # Cz polynomial (Polynomial2 order)
    "sh0", "shf", "shr", "shff", "shrr", "shfr",  # balance or Cm polynomial
)  # fmt: skip
N_PARAMETERS = len(PARAMETER_NAMES)
BUMP_HEADER = 8  # axle, count*MR, MR, gap, x_end, f_end, k_end, number of breaks
KIND_DAMPER = 1.0  # element_table record kinds
KIND_LOOP = 2.0
Seq = list | np.ndarray


@dataclass(frozen=True)
class BumpCurve:
    """One kind of element's bump stop as the rig evaluates it: the core's PCHIP of the table.

    Wheel force ``count * MR * f(MR * s - gap)`` [N] at wheel travel s [m]; f is zero below
    contact, the PCHIP of the table inside it, linear with the last tangent rate beyond it
    (as :func:`aeroride.core.elements.bump_stop_force`).
    """

    count_mr: float  # [-] count * motion ratio
    motion_ratio: float  # [-]
    gap: float  # [m] at the spring
    breaks: np.ndarray  # [m] PCHIP breakpoints
    coefs: np.ndarray  # (4, n) PCHIP coefficients, highest power first
    x_end: float  # [m] last table travel
    f_end: float  # [N] last table force
    k_end: float  # [N/m] tangent rate at the end of the table

    def packed(self, axle: int) -> list[float]:
        """The curve as one record of :func:`bump_table` (axle 0 front, 1 rear)."""
        head = [float(axle), self.count_mr, self.motion_ratio, self.gap]
        head += [self.x_end, self.f_end, self.k_end, float(self.breaks.size)]
        return head + [float(x) for x in self.breaks] + [float(c) for c in self.coefs.T.ravel()]


def bump_curves(axle: Axle) -> tuple[BumpCurve, ...]:
    """The bump stops of an axle's elements, from the core's PCHIP of each table (stops with
    a hysteresis loop are left to :func:`element_table`)."""
    out = []
    for e in axle.springs:
        if e.bump_stop is None or e.hysteresis is not None:
            continue  # a stop with a loop is an element_table record
        p, _, x_end, f_end, k_end = _pchip(e.bump_stop)
        out.append(
            BumpCurve(
                count_mr=e.count * e.motion_ratio,
                motion_ratio=e.motion_ratio,
                gap=e.bump_stop_gap,
                breaks=np.asarray(p.x, dtype=float),
                coefs=np.asarray(p.c, dtype=float),
                x_end=x_end,
                f_end=f_end,
                k_end=k_end,
            )
        )
    return tuple(out)


def bump_table(car: Car) -> list[float]:
    """All bump stops of the car as one flat list of records (front axle first).

    Each record: ``axle, count*MR, MR, gap, x_end, f_end, k_end, m``, the m PCHIP breaks
    [m], then (m - 1) x 4 coefficients (highest power first, interval by interval).
    """
    out: list[float] = []
    for k, axle in enumerate((car.front, car.rear)):
        for c in bump_curves(axle):
            out += c.packed(k)
    return out


def linear_damping(axle: Axle) -> float:
    """Wheel damping [N*s/m] of the axle's elements with a plain ``damper_rate`` (no curve)."""
    return float(sum(e.wheel_damping for e in axle.springs if e.damper is None))


def _curve_record(curve: PiecewisePolynomial) -> list[float]:
    """A piecewise polynomial as ``n, breaks (n), coefficients ((n + 1) x 4, ascending)``."""
    c = curve.coefficients
    return [float(len(curve.breaks)), *map(float, curve.breaks), *map(float, c.ravel())]


def element_table(car: Car) -> list[float]:
    """The non-linear dampers and hysteresis loops of the car as one flat list of records.

    Damper record: ``1, axle, count*MR, MR``, then the curve at the damper (force [N] against
    shaft velocity [m/s], bump positive; click dampers resolved to their chosen curves).
    Loop record: ``2, axle, count*MR, MR, gap``, then the loading and the unloading curve
    (force [N] against compression from contact [m]). A curve is ``n``, its n breaks and
    (n + 1) x 4 coefficients in ascending powers of ``x - anchor`` (the anchor is a piece's
    left break, the first break for the first piece), as
    :class:`~aeroride.core.equivalent.PiecewisePolynomial` holds it.
    """
    out: list[float] = []
    for k, axle in enumerate((car.front, car.rear)):
        for e in axle.springs:
            head = [float(k), float(e.count * e.motion_ratio), float(e.motion_ratio)]
            if e.damper is not None:
                out += [KIND_DAMPER, *head, *_curve_record(e.damper.curve())]
            loop = e.hysteresis
            if loop is not None:
                out += [KIND_LOOP, *head, float(e.bump_stop_gap)]
                out += _curve_record(loop.loading_curve) + _curve_record(loop.unloading_curve)
    return out


def map_table(car: Car) -> list[float]:
    """The grid aeromaps of the car: ``cz_grid, share_grid``, then their records.

    The two flags are 1 where the downforce coefficient, and the front share (balance or Cm),
    is a :class:`~aeroride.core.aeromap_grid.GridAeromap`, whose
    :func:`~aeroride.core.rig.gridmap.grid_record` follows (Cz first); 0 where it is the
    polynomial of :func:`car_parameters`.
    """
    from aeroride.core.rig.gridmap import grid_record

    ae = car.aero
    share = ae.balance if ae.balance is not None else ae.pitch_moment
    flags: list[float] = []
    records: list[float] = []
    for m in (ae.downforce, share):
        flags.append(1.0 if isinstance(m, GridAeromap) else 0.0)
        if isinstance(m, GridAeromap):
            records += grid_record(m)
        elif not (m is None or isinstance(m, Polynomial2)):
            raise RigError(
                f"the rig takes aeromaps as a Polynomial2 or a GridAeromap, got {type(m).__name__}"
            )
    return flags + records


def rig_table(car: Car) -> list[float]:
    """The rig's table: ``nb, ne``, the :func:`bump_table` (nb numbers), the
    :func:`element_table` (ne numbers), then the :func:`map_table`; the ``bump`` argument of
    :func:`loads` and :func:`rk4_run`."""
    bumps, elements = bump_table(car), element_table(car)
    return [float(len(bumps)), float(len(elements)), *bumps, *elements, *map_table(car)]


def _curve_length(tab: Seq, at: int) -> int:
    """Numbers in the curve record at ``tab[at]``: 1 + n breaks + 4 (n + 1) coefficients."""
    return 5 * int(tab[at]) + 5


def curve_value(tab: Seq, at: int, x: float) -> float:
    """The value at x of the curve record starting at ``tab[at]`` (bisection, Horner)."""
    n = int(tab[at])
    xs = at + 1
    lo = 0
    hi = n
    while lo < hi:  # bisect_right over the breaks: piece lo (0 below the first break)
        mid = (lo + hi) // 2
        if x < tab[xs + mid]:
            hi = mid
        else:
            lo = mid + 1
    anchor = tab[xs + lo - 1] if lo > 0 else tab[xs]
    d = x - anchor
    c = xs + n + 4 * lo
    return ((tab[c + 3] * d + tab[c + 2]) * d + tab[c + 1]) * d + tab[c]


def element_forces(tab: Seq, sf: float, sr: float, wf: float, wr: float) -> tuple[float, float]:
    """Wheel forces [N] (front, rear) of the bump stops, non-linear dampers and loops.

    ``tab`` is a :func:`rig_table`; sf, sr [m] wheel travels and wf, wr [m/s] their rates
    (bump positive). A loop follows its loading curve while compressing (rate > 0), its
    unloading curve while extending, their mean at rest.
    """
    nb = int(tab[0])
    ff, fr = bump_range_forces(tab, 2, 2 + nb, sf, sr)
    k = 2 + nb
    n = k + int(tab[1])
    while k < n:
        rear = tab[k + 1] > 0.5
        f = element_record_force(tab, k, sr if rear else sf, wr if rear else wf)
        k += element_record_length(tab, k)
        if rear:
            fr = fr + f
        else:
            ff = ff + f
    return ff, fr


def element_record_force(tab: Seq, k: int, s: float, w: float) -> float:
    """Wheel force [N] of the :func:`element_table` record at ``tab[k]`` at wheel travel s [m]
    and rate w [m/s] (bump positive): a damper's ``count*MR*F(MR*w)``, a loop's
    ``count*MR*f(MR*s - gap)`` on its loading curve while compressing, its unloading curve
    while extending, their mean at rest (zero before contact)."""
    mr = tab[k + 3]
    f = 0.0
    if tab[k] < 1.5:  # damper
        f = tab[k + 2] * curve_value(tab, k + 4, mr * w)
    else:  # hysteresis loop
        c1 = k + 5
        c2 = c1 + _curve_length(tab, c1)
        x = mr * s - tab[k + 4]
        if x > 0.0:
            v = mr * w
            if v > 0.0:
                f = curve_value(tab, c1, x)
            elif v < 0.0:
                f = curve_value(tab, c2, x)
            else:
                f = 0.5 * (curve_value(tab, c1, x) + curve_value(tab, c2, x))
            f = tab[k + 2] * f
    return f


def element_record_length(tab: Seq, k: int) -> int:
    """Numbers in the :func:`element_table` record at ``tab[k]``."""
    if tab[k] < 1.5:
        return 4 + _curve_length(tab, k + 4)
    c2 = k + 5 + _curve_length(tab, k + 5)
    return c2 + _curve_length(tab, c2) - k


def grid_value(tab: Seq, at: int, x: float, y: float) -> float:
    """The value at deviations (x, y) [m] of the grid record starting at ``tab[at]``
    (:func:`~aeroride.core.rig.gridmap.grid_record`), extended outside its box as
    ``GridAeromap.evaluate`` extends it (linear: the tangent plane of the nearest box point;
    clamp: its value)."""
    nx = int(tab[at + 1])
    ny = int(tab[at + 2])
    xs = at + 4
    ys = xs + nx + 1
    px = x if x > tab[xs] else tab[xs]
    px = px if px < tab[xs + nx] else tab[xs + nx]
    py = y if y > tab[ys] else tab[ys]
    py = py if py < tab[ys + ny] else tab[ys + ny]
    i = 0
    hi = nx - 1
    while i < hi:  # the cell i with x_i <= px (the last cell holds its right edge)
        mid = (i + hi + 1) // 2
        if px < tab[xs + mid]:
            hi = mid - 1
        else:
            i = mid
    j = 0
    hi = ny - 1
    while j < hi:
        mid = (j + hi + 1) // 2
        if py < tab[ys + mid]:
            hi = mid - 1
        else:
            j = mid
    dx = px - tab[xs + i]
    dy = py - tab[ys + j]
    c = ys + ny + 1 + 16 * (i * ny + j)  # a_pq at c + 4 p + q
    r0, y0 = _grid_row(tab, c, dy)
    r1, y1 = _grid_row(tab, c + 4, dy)
    r2, y2 = _grid_row(tab, c + 8, dy)
    r3, y3 = _grid_row(tab, c + 12, dy)
    v = ((r3 * dx + r2) * dx + r1) * dx + r0
    if tab[at + 3] > 0.5:  # linear extension outside the box (ex = ey = 0 inside)
        ex = x - px
        ey = y - py
        if ex != 0.0 or ey != 0.0:
            vx = (3.0 * r3 * dx + 2.0 * r2) * dx + r1
            vy = ((y3 * dx + y2) * dx + y1) * dx + y0
            v = v + vx * ex + vy * ey
    return v


def _grid_row(tab: Seq, o: int, dy: float) -> tuple[float, float]:
    """``sum_q a_q dy^q`` and its dy-derivative of the four coefficients at ``tab[o]``."""
    r = ((tab[o + 3] * dy + tab[o + 2]) * dy + tab[o + 1]) * dy + tab[o]
    ry = (3.0 * tab[o + 3] * dy + 2.0 * tab[o + 2]) * dy + tab[o + 1]
    return r, ry


def _poly(p: Aeromap | None) -> list[float]:
    """The six coefficients of a polynomial map; zeros for a grid map (the table has it)."""
    p = Polynomial2() if p is None else p
    if not isinstance(p, Polynomial2):
        return [0.0] * 6
    return [p.c0, p.f, p.r, p.ff, p.rr, p.fr]


def car_parameters(car: Car, options: RigOptions) -> tuple[float, ...]:
    """The car and the aero options as the tuple of floats named by :data:`PARAMETER_NAMES`."""
    fr_, rr_, ae = car.front, car.rear, car.aero
    fs0f, fs0r = (float(f) for f in static_suspension_loads(car))
    fc0f, fc0r = car.static_axle_loads
    ref_f, ref_r = ae.ride_height_reference_front, ae.ride_height_reference_rear
    (lo_f, hi_f), (lo_r, hi_r) = aeromap_window(car, options)
    vals = [car.a, car.b, car.gravity, fs0f, fs0r, fc0f, fc0r]
    vals += [fr_.wheel_rate, rr_.wheel_rate, linear_damping(fr_), linear_damping(rr_)]
    vals += [fr_.tyre_rate, rr_.tyre_rate, fr_.tyre_damping, rr_.tyre_damping]
    vals += [1.0 / car.sprung_mass, 1.0 / car.pitch_inertia]
    vals += [1.0 / fr_.unsprung_mass, 1.0 / rr_.unsprung_mass]
    vals += [car.induced_lever, 1.0 if options.lift_off else 0.0]
    vals += [fr_.static_ride_height - ref_f, rr_.static_ride_height - ref_r]
    vals += [1.0 if options.on_road(car) else 0.0]
    vals += [lo_f - ref_f, hi_f - ref_f, lo_r - ref_r, hi_r - ref_r]
    vals += [1.0 if ae.balance is not None else 0.0, *_poly(ae.downforce)]
    vals += _poly(ae.balance if ae.balance is not None else ae.pitch_moment)
    assert len(vals) == N_PARAMETERS
    return tuple(float(v) for v in vals)


def bump_forces(bump: Seq, sf: float, sr: float) -> tuple[float, float]:
    """Bump-stop wheel forces [N] (front, rear) at wheel travels sf, sr [m] (bump positive).

    ``bump`` is a :func:`bump_table`. Per element: zero below contact, the PCHIP (bisection
    for the interval, Horner) inside the table, linear with the last tangent rate beyond it.
    """
    return bump_range_forces(bump, 0, len(bump), sf, sr)


def bump_range_forces(bump: Seq, k0: int, n: int, sf: float, sr: float) -> tuple[float, float]:
    """:func:`bump_forces` of the bump records in ``bump[k0:n]`` (no copy of the table)."""
    ff = 0.0
    fr = 0.0
    k = k0
    while k < n:
        rear = bump[k] > 0.5
        f = bump_record_force(bump, k, sr if rear else sf)
        if rear:
            fr = fr + f
        else:
            ff = ff + f
        k += bump_record_length(bump, k)
    return ff, fr


def bump_record_force(bump: Seq, k: int, s: float) -> float:
    """Wheel force [N] of the :func:`bump_table` record at ``bump[k]`` at wheel travel s [m]:
    zero below contact, the PCHIP (bisection for the interval, Horner) inside the table,
    linear with the last tangent rate beyond it."""
    m = int(bump[k + 7])
    x = bump[k + 2] * s - bump[k + 3]
    f = 0.0
    if x > 0.0:
        x_end = bump[k + 4]
        if x > x_end:
            f = bump[k + 1] * (bump[k + 5] + bump[k + 6] * (x - x_end))
        else:
            xs = k + BUMP_HEADER
            lo = 0
            hi = m
            while lo < hi:  # bisect_right over the breaks
                mid = (lo + hi) // 2
                if x < bump[xs + mid]:
                    hi = mid
                else:
                    lo = mid + 1
            i = min(max(lo - 1, 0), m - 2)
            d = x - bump[xs + i]
            c = xs + m + 4 * i
            poly = ((bump[c] * d + bump[c + 1]) * d + bump[c + 2]) * d + bump[c + 3]
            f = bump[k + 1] * poly
    return f


def bump_record_length(bump: Seq, k: int) -> int:
    """Numbers in the :func:`bump_table` record at ``bump[k]``."""
    m = int(bump[k + 7])
    return BUMP_HEADER + m + 4 * (m - 1)


def loads(p: tuple, bump: Seq, qs, inv_v, faf_c, far_c, zs, ph, zf, zr, vs, vp, vf, vr, uf, ur, duf, dur):  # fmt: skip  # noqa: E501
    """The loads on the car at a state: (suspension front, rear, contact front, rear, aero
    front, rear) [N], the suspension forces at the wheel and the aero loads down positive.

    ``p`` is :func:`car_parameters` (a tuple of floats), ``bump`` :func:`rig_table`; ``qs``
    [N] q*S for the aeromap (0 for steady aero), ``inv_v`` [s/m] 1/V (0 at rest), ``faf_c``,
    ``far_c`` [N] constant aero loads (steady aero, else 0) (:class:`RunConstants`). Then the
    state (see ``aeroride.core.model.STATE_NAMES``) and the post heights and rates [m, m/s].
    The loads are those of :func:`aeroride.core.model.equations_of_motion` with the aero
    options (clipped window, aero on road, steady aero).
    """
    (a, b, _g, fs0f, fs0r, fc0f, fc0r, kf, kr, cf, cr, ktf, ktr, ctf, ctr, _ims, _ii,
     _imf, _imr, lq, lift_off, hf0, hr0, road_k) = p[:24]  # fmt: skip
    sf = zf - zs - a * ph
    sr = zr - zs + b * ph
    wf = vf - vs - a * vp
    wr = vr - vs + b * vp
    bf, br = element_forces(bump, sf, sr, wf, wr)
    fsf = fs0f + kf * sf + cf * wf + bf
    fsr = fs0r + kr * sr + cr * wr + br
    fcf = fc0f + ktf * (uf - zf) + ctf * (duf - vf)
    fcr = fc0r + ktr * (ur - zr) + ctr * (dur - vr)
    if lift_off > 0.5:
        fcf = fcf if fcf > 0.0 else 0.0
        fcr = fcr if fcr > 0.0 else 0.0
    pe = ph + (lq * vp - vs) * inv_v  # pitch with the induced angle of attack
    dhf = hf0 + zs + a * pe - road_k * uf
    dhr = hr0 + zs - b * pe - road_k * ur
    czf, cz = aero_coefficients(p, bump, dhf, dhr)
    faf = faf_c + qs * czf
    far = far_c + qs * (cz - czf)
    return fsf, fsr, fcf, fcr, faf, far


def aero_coefficients(p: Seq | tuple, bump: Seq, dhf: float, dhr: float) -> tuple[float, float]:
    """The front and the total downforce coefficient (Cz_f, Cz) [-] at ride-height deviations
    dhf, dhr [m] from the map's reference, clipped to the window of ``p`` (a
    :func:`car_parameters`, read at its aero entries) and read from the polynomials of ``p`` or
    the grid records of ``bump`` (a :func:`rig_table`, at its :func:`map_table`)."""
    lof, hif, lor, hir, balance = p[24], p[25], p[26], p[27], p[28]
    dhf = lof if dhf < lof else (hif if dhf > hif else dhf)
    dhr = lor if dhr < lor else (hir if dhr > hir else dhr)
    ff = dhf * dhf
    rr = dhr * dhr
    m0 = 2 + int(bump[0]) + int(bump[1])  # the map_table: flags, then the grid records
    if bump[m0] > 0.5:
        cz = grid_value(bump, m0 + 2, dhf, dhr)
    else:
        cz = p[29] + p[30] * dhf + p[31] * dhr + p[32] * ff + p[33] * rr + p[34] * dhf * dhr
    if bump[m0 + 1] > 0.5:
        at = m0 + 2 + (int(bump[m0 + 2]) if bump[m0] > 0.5 else 0)
        sh = grid_value(bump, at, dhf, dhr)
    else:
        sh = p[35] + p[36] * dhf + p[37] * dhr + p[38] * ff + p[39] * rr + p[40] * dhf * dhr
    czf = sh * cz if balance > 0.5 else cz - sh
    return czf, cz


def accelerations(p: tuple, bump: Seq, qs, inv_v, faf_c, far_c, zs, ph, zf, zr, vs, vp, vf, vr, uf, ur, duf, dur):  # fmt: skip  # noqa: E501
    """The accelerations (dd z_s, dd phi, dd z_uf, dd z_ur) of the car on the posts, from its
    :func:`loads` (same arguments): Newton on the sprung mass in heave and pitch about the CG
    and on each unsprung mass."""
    fsf, fsr, fcf, fcr, faf, far = loads(p, bump, qs, inv_v, faf_c, far_c, zs, ph, zf, zr, vs, vp, vf, vr, uf, ur, duf, dur)  # fmt: skip  # noqa: E501
    a = p[0]
    b = p[1]
    g = p[2]
    return (
        (fsf + fsr - faf - far) * p[15] - g,
        (a * (fsf - faf) - b * (fsr - far)) * p[16],
        (fcf - fsf) * p[17] - g,
        (fcr - fsr) * p[18] - g,
    )


def sample_loads(p: tuple, bump: Seq, run: Seq, x: Seq, uf: Seq, ur: Seq, duf: Seq, dur: Seq, out: Seq) -> None:  # fmt: skip  # noqa: E501
    """:func:`loads` at n samples: states ``x`` flat (8 per sample), road rows n long, the six
    loads written to the flat ``out`` (6 per sample)."""
    for i in range(len(uf)):
        o = 8 * i
        f = loads(p, bump, run[0], run[1], run[2], run[3], x[o], x[o + 1], x[o + 2], x[o + 3], x[o + 4], x[o + 5], x[o + 6], x[o + 7], uf[i], ur[i], duf[i], dur[i])  # fmt: skip  # noqa: E501
        for j in range(6):
            out[6 * i + j] = f[j]


def rk4_run(p: tuple, bump: Seq, run: Seq, x0: Seq, uf: Seq, ur: Seq, duf: Seq, dur: Seq, h: float, n_steps: int, every: int, out: Seq) -> int:  # fmt: skip  # noqa: E501
    """Fixed-step RK4 of one run; road samples on the half-step grid (2 n_steps + 1 each).

    ``run`` is (qs, inv_v, faf_c, far_c) of :class:`RunConstants`. The states before steps 0,
    every, 2 every, ... are written to the flat ``out`` (8 per sample); a sample that is not
    finite stops the run there (the rest of ``out`` is left as it was, NaN). Returns the
    number of samples written. Written out over the eight state variables, without arrays of
    the state: this loop is the rig's run time (four right-hand sides per step).
    """
    zs, ph, zf, zr, vs, vp, vf, vr = x0[0], x0[1], x0[2], x0[3], x0[4], x0[5], x0[6], x0[7]
    qs, inv_v, faf, far = run[0], run[1], run[2], run[3]
    hh = 0.5 * h
    h6 = h / 6.0
    k_out = 0
    for i in range(n_steps + 1):
        if i % every == 0:
            chk = zs + ph + zf + zr + vs + vp + vf + vr
            if chk - chk != 0.0:
                return k_out
            o = 8 * k_out
            out[o], out[o + 1], out[o + 2], out[o + 3] = zs, ph, zf, zr
            out[o + 4], out[o + 5], out[o + 6], out[o + 7] = vs, vp, vf, vr
            k_out += 1
        if i == n_steps:
            break
        j = 2 * i
        a1s, a1p, a1f, a1r = accelerations(p, bump, qs, inv_v, faf, far, zs, ph, zf, zr, vs, vp, vf, vr, uf[j], ur[j], duf[j], dur[j])  # fmt: skip  # noqa: E501
        vs2, vp2, vf2, vr2 = vs + hh * a1s, vp + hh * a1p, vf + hh * a1f, vr + hh * a1r
        u1f, u1r, d1f, d1r = uf[j + 1], ur[j + 1], duf[j + 1], dur[j + 1]
        a2s, a2p, a2f, a2r = accelerations(p, bump, qs, inv_v, faf, far, zs + hh * vs, ph + hh * vp, zf + hh * vf, zr + hh * vr, vs2, vp2, vf2, vr2, u1f, u1r, d1f, d1r)  # fmt: skip  # noqa: E501
        vs3, vp3, vf3, vr3 = vs + hh * a2s, vp + hh * a2p, vf + hh * a2f, vr + hh * a2r
        a3s, a3p, a3f, a3r = accelerations(p, bump, qs, inv_v, faf, far, zs + hh * vs2, ph + hh * vp2, zf + hh * vf2, zr + hh * vr2, vs3, vp3, vf3, vr3, u1f, u1r, d1f, d1r)  # fmt: skip  # noqa: E501
        vs4, vp4, vf4, vr4 = vs + h * a3s, vp + h * a3p, vf + h * a3f, vr + h * a3r
        j2 = j + 2
        a4s, a4p, a4f, a4r = accelerations(p, bump, qs, inv_v, faf, far, zs + h * vs3, ph + h * vp3, zf + h * vf3, zr + h * vr3, vs4, vp4, vf4, vr4, uf[j2], ur[j2], duf[j2], dur[j2])  # fmt: skip  # noqa: E501
        zs = zs + h6 * (vs + 2.0 * (vs2 + vs3) + vs4)
        ph = ph + h6 * (vp + 2.0 * (vp2 + vp3) + vp4)
        zf = zf + h6 * (vf + 2.0 * (vf2 + vf3) + vf4)
        zr = zr + h6 * (vr + 2.0 * (vr2 + vr3) + vr4)
        vs = vs + h6 * (a1s + 2.0 * (a2s + a3s) + a4s)
        vp = vp + h6 * (a1p + 2.0 * (a2p + a3p) + a4p)
        vf = vf + h6 * (a1f + 2.0 * (a2f + a3f) + a4f)
        vr = vr + h6 * (a1r + 2.0 * (a2r + a3r) + a4r)
    return k_out


def rk4_runs(p: tuple, bump: Seq, runs: np.ndarray, x0s: np.ndarray, uf: np.ndarray, ur: np.ndarray, duf: np.ndarray, dur: np.ndarray, road_at: np.ndarray, n_steps: np.ndarray, h: float, every: int, out: np.ndarray, out_at: np.ndarray, done: np.ndarray) -> None:  # fmt: skip  # noqa: E501
    """:func:`rk4_run` over runs r (in parallel when compiled), each on its own slices.

    All runs share the car's parameters ``p`` (:func:`car_parameters`) and :func:`rig_table`. Run r:
    constants ``runs[r]`` (runs, 4); start ``x0s[r]``; road ``uf``, ``ur``, ``duf``, ``dur``
    (the runs' half-step samples one after the other) from ``road_at[r]``,
    ``2 n_steps[r] + 1`` long; samples written to ``out`` from ``out_at[r]``; ``done[r]`` the
    samples written.
    """
    for r in prange(runs.shape[0]):
        a = road_at[r]
        b = a + 2 * n_steps[r] + 1
        o = out_at[r]
        m = 8 * (n_steps[r] // every + 1)
        done[r] = rk4_run(
            p,
            bump,
            runs[r],
            x0s[r],
            uf[a:b],
            ur[a:b],
            duf[a:b],
            dur[a:b],
            h,
            n_steps[r],
            every,
            out[o : o + m],
        )


@dataclass(frozen=True)
class RunConstants:
    """Per-run constants of the right-hand side: floats for one run, arrays over a batch."""

    qs: float | np.ndarray  # [N] q*S for the aeromap (0 for steady aero)
    inv_v: float | np.ndarray  # [s/m] 1/V (0 at rest)
    fa_front: float | np.ndarray  # [N] constant aero load (steady aero), else 0
    fa_rear: float | np.ndarray  # [N]

    def single(self, i: int = 0) -> RunConstants:
        """The constants of run i as Python floats."""
        return RunConstants(*(float(np.asarray(v).ravel()[i]) for v in self.astuple()))

    def astuple(self) -> tuple:
        return (self.qs, self.inv_v, self.fa_front, self.fa_rear)

    def table(self) -> np.ndarray:
        """The constants as an array (runs, 4) in :func:`accelerations` order."""
        return np.column_stack([np.atleast_1d(np.asarray(v, dtype=float)) for v in self.astuple()])


def run_constants(car: Car, speeds: np.ndarray, options: RigOptions, x0s: np.ndarray):
    """The :class:`RunConstants` of runs at ``speeds`` [m/s] starting from states x0s (n, 8)."""
    q = 0.5 * car.aero.air_density * car.aero.reference_area * speeds**2
    inv_v = np.where(speeds > 0, 1.0 / np.where(speeds > 0, speeds, 1.0), 0.0)
    if options.aero == "map":
        zero = np.zeros_like(speeds)
        return RunConstants(qs=q, inv_v=inv_v, fa_front=zero, fa_rear=zero.copy())
    z = np.zeros((speeds.size, 2))
    fa = equations_of_motion(car, speeds, x0s[:, :4], x0s[:, 4:], z, z)[3]
    return RunConstants(qs=np.zeros_like(speeds), inv_v=inv_v, fa_front=fa[:, 0], fa_rear=fa[:, 1])


def default_aeromap_range(car: Car) -> RideHeightRange:
    """Ride-height range [m] where the aeromap polynomial is used: from the ground clearance to
    twice the static ride height, per axle ((front lo, hi), (rear lo, hi)).

    The polynomial is a local fit (seed eqs. 8-9); a quadratic extrapolated far above the car's
    ride heights turns downforce into lift and throws the car off the rig. Outside the range the
    coefficients are those of its edge (the ride height is clipped), as aeromap tables are held
    constant beyond their last point.
    """
    c = car.ground_clearance
    return (
        (c, 2.0 * car.front.static_ride_height),
        (c, 2.0 * car.rear.static_ride_height),
    )


def aeromap_window(car: Car, options: RigOptions) -> RideHeightRange:
    """The ride-height range [m] of the options: the default one, everything, or as given."""
    rng = options.aeromap_range
    if rng is None or (isinstance(rng, str) and not car.aero.polynomial):
        return ((-np.inf, np.inf), (-np.inf, np.inf))  # a grid map has its own extension
    if isinstance(rng, str):
        return default_aeromap_range(car)
    (a, b), (c, d) = rng
    return ((float(a), float(b)), (float(c), float(d)))


def make_rhs(
    car: Car, run: RunConstants, options: RigOptions, *, vector: bool = False
) -> Callable[..., tuple]:
    """:func:`accelerations` of one car bound to its parameters, as
    ``rhs(zs, ph, zf, zr, vs, vp, vf, vr, uf, ur, duf, dur)``.

    With ``vector`` the arguments (and ``run``'s fields) are arrays that broadcast together
    and the result is four arrays, evaluated element by element (for checks, not for speed).
    """
    p, bump = car_parameters(car, options), rig_table(car)
    if not vector:
        consts = tuple(float(v) for v in run.astuple())
        return lambda *x: accelerations(p, bump, *consts, *x)

    def rhs(*x):
        args = np.broadcast_arrays(*run.astuple(), *x)
        flat = zip(*(np.ravel(v).tolist() for v in args), strict=True)
        res = np.array([accelerations(p, bump, *row) for row in flat]).reshape(-1, 4)
        return tuple(res[:, k].reshape(args[0].shape) for k in range(4))

    return rhs
