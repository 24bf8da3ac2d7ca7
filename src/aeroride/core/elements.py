"""Force curves of the suspension elements: springs, bump stops, motion ratios (seed eq. 17).

All forces are increments from the static state at rest, so the static preload never enters:
``dF_wheel(s) = sum_e count * MR * (k * MR * s + f(MR * s - gap))`` for wheel travel s
(compression positive), and the tangent wheel rate ``K(s) = sum_e count * MR**2 * (k + f'(.))``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from aeroride.core.car import Axle, BumpStop, Car, SpringElement
from aeroride.errors import InputError

__all__ = [
    "PiecewiseCubic",
    "SpringTable",
    "axle_damper_force",
    "axle_force",
    "bump_stop_force",
    "element_force",
    "spring_table",
    "wheel_forces",
]


class PiecewiseCubic:
    """A piecewise cubic in scipy's ``PPoly`` layout: ``c[k, i]`` multiplies ``(x - x[i])**(3-k)``
    on ``[x[i], x[i+1]]``; evaluated inside ``[x[0], x[-1]]`` (the caller clips).

    Built by :meth:`pchip`: the same slopes, coefficients and evaluation order as
    ``scipy.interpolate.PchipInterpolator`` (Fritsch-Carlson monotone slopes with the
    three-point end rule), whose import costs a command line 0.3 s for one table.
    """

    __slots__ = ("c", "x")

    def __init__(self, c: np.ndarray, x: np.ndarray) -> None:
        self.c = c  # (4, n - 1) or fewer rows for a derivative
        self.x = x  # (n,) breaks [m]

    @classmethod
    def pchip(cls, x, y) -> PiecewiseCubic:
        """The monotone cubic through (x, y) (x strictly increasing, at least two points)."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        d = _pchip_slopes(x, y)
        dx = np.diff(x)
        slope = np.diff(y) / dx
        t = (d[:-1] + d[1:] - 2 * slope) / dx
        return cls(np.stack((t / dx, (slope - d[:-1]) / dx - t, d[:-1], y[:-1])), x)

    def derivative(self) -> PiecewiseCubic:
        """The derivative, one degree lower."""
        k = self.c.shape[0]
        return PiecewiseCubic(self.c[:-1] * np.arange(k - 1, 0, -1, dtype=float)[:, None], self.x)

    def antiderivative(self) -> PiecewiseCubic:
        """The integral from ``x[0]``, one degree higher (continuous across the breaks)."""
        k = self.c.shape[0]
        powers = np.arange(k, 0, -1, dtype=float)[:, None]  # of each row, once integrated
        c = np.zeros((k + 1, self.c.shape[1]))
        c[:-1] = self.c / powers
        piece = (c[:-1] * np.diff(self.x) ** powers).sum(axis=0)  # integral over each piece
        c[-1, 1:] = np.cumsum(piece)[:-1]
        return PiecewiseCubic(c, self.x)

    def __call__(self, xv) -> np.ndarray:
        xv = np.asarray(xv, dtype=float)
        i = np.clip(np.searchsorted(self.x, xv, side="right") - 1, 0, self.x.size - 2)
        s = xv - self.x[i]
        k = self.c.shape[0]
        res = np.zeros_like(s)
        z = np.ones_like(s)
        for kp in range(k):  # ascending powers, as scipy sums them
            res = res + self.c[k - kp - 1, i] * z
            if kp < k - 1:
                z = z * s
        return res


def _pchip_slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """PCHIP slopes at the points: weighted harmonic mean of the neighbouring secants, zero at
    an extremum, the shape-preserving three-point formula at the ends (Fritsch & Carlson 1980,
    Moler, Numerical Computing with MATLAB, section 3.4)."""
    h = np.diff(x)
    m = np.diff(y) / h
    if x.size == 2:
        return np.array([m[0], m[0]])
    sm = np.sign(m)
    flat = (sm[1:] != sm[:-1]) | (m[1:] == 0) | (m[:-1] == 0)
    w1 = 2 * h[1:] + h[:-1]
    w2 = h[1:] + 2 * h[:-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        whmean = (w1 / m[:-1] + w2 / m[1:]) / (w1 + w2)
    d = np.zeros_like(y)
    d[1:-1] = np.where(flat, 0.0, 1.0 / np.where(flat, 1.0, whmean))
    d[0] = _end_slope(h[0], h[1], m[0], m[1])
    d[-1] = _end_slope(h[-1], h[-2], m[-1], m[-2])
    return d


def _end_slope(h0: float, h1: float, m0: float, m1: float) -> float:
    """One-sided three-point slope at an end, kept of the end secant's sign and under 3x it."""
    e = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    if np.sign(e) != np.sign(m0):
        return 0.0
    if np.sign(m0) != np.sign(m1) and abs(e) > 3.0 * abs(m0):
        return 3.0 * m0
    return float(e)


@lru_cache(maxsize=256)
def _pchip(bump_stop: BumpStop) -> tuple[PiecewiseCubic, PiecewiseCubic, float, float, float]:
    t = np.asarray(bump_stop.travel, dtype=float)
    f = np.asarray(bump_stop.force, dtype=float)
    p = PiecewiseCubic.pchip(t, f)
    dp = p.derivative()
    return p, dp, float(t[-1]), float(f[-1]), float(dp(t[-1]))


@lru_cache(maxsize=256)
def _table(bump_stop: BumpStop) -> tuple[np.ndarray, np.ndarray, float, float, float]:
    """The PCHIP of :func:`_pchip` laid out for one gather per evaluation: breaks (n,), rows
    (c3, c2, c1, c0, dc2, dc1, dc0) x (n - 1) of the value's and the slope's coefficients in
    ascending powers, and the table's end (travel, force, tangent rate)."""
    p, dp, x_end, f_end, k_end = _pchip(bump_stop)
    c = np.concatenate((p.c[::-1], dp.c[::-1]))
    return p.x, np.ascontiguousarray(c), x_end, f_end, k_end


def bump_stop_force(bump_stop: BumpStop | None, x):
    """Bump-stop force and tangent rate at compression x from contact.

    Zero for x <= 0 (open), PCHIP inside the table, linear with the last tangent rate beyond it.
    Value and slope come from one table lookup, summed in ascending powers as
    :class:`PiecewiseCubic` (and scipy) sum them, so both equal ``_pchip``'s curves bit for bit.

    Returns
    -------
    force : array [N]
    rate : array [N/m]
    """
    x = np.asarray(x, dtype=float)
    if bump_stop is None:
        return np.zeros_like(x), np.zeros_like(x)
    breaks, c, x_end, f_end, k_end = _table(bump_stop)
    xc = np.minimum(np.maximum(x, 0.0), x_end)
    i = np.minimum(np.searchsorted(breaks, xc, side="right") - 1, breaks.size - 2)
    ci = c[:, i]
    s = xc - breaks[i]
    s2 = s * s
    value = ci[0] + ci[1] * s + ci[2] * s2 + ci[3] * (s2 * s)
    slope = ci[4] + ci[5] * s + ci[6] * s2
    beyond = x > x_end
    inside = x > 0.0
    force = np.where(beyond, f_end + k_end * (x - x_end), np.where(inside, value, 0.0))
    rate = np.where(beyond, k_end, np.where(inside, slope, 0.0))
    return force, rate


def element_force(element: SpringElement, s):
    """Wheel-force increment and tangent wheel rate of one kind of element at wheel travel s.

    Returns
    -------
    force : array [N]   at the wheel, all ``count`` elements
    rate : array [N/m]  tangent wheel rate, all ``count`` elements
    bump_force : array [N]  bump-stop force per element, at the spring
    """
    mr = element.motion_ratio
    x = mr * np.asarray(s, dtype=float)
    fb, kb = bump_stop_force(element.bump_stop, x - element.bump_stop_gap)
    n = element.count
    return n * mr * (element.rate * x + fb), n * mr**2 * (element.rate + kb), fb


def axle_force(axle: Axle, s):
    """Suspension force increment at the wheel and tangent wheel rate of an axle.

    Parameters
    ----------
    axle : Axle
    s : array
        Wheel travel from static, compression positive [m].

    Returns
    -------
    force : array [N], rate : array [N/m]
    """
    s = np.asarray(s, dtype=float)
    force = rate = None
    for element in axle.springs:
        f, k, _ = element_force(element, s)
        force, rate = (f, k) if force is None else (force + f, rate + k)
    if force is None:  # an axle without springs carries nothing
        return np.zeros_like(s), np.zeros_like(s)
    return force, rate


class SpringTable:
    """Every spring element of a car as one column ("channel") of arrays, for one evaluation of
    all of them at once (:meth:`evaluate`): the same arithmetic as :func:`element_force` and
    :func:`bump_stop_force` element by element, with a handful of array operations in place of
    some twenty per element (the quasi-static sweep evaluates its state about fifteen times).
    Built by :func:`spring_table`, kept per set of elements.
    """

    def __init__(self, axles: tuple[Axle, Axle]) -> None:
        elements = [(i, e) for i, axle in enumerate(axles) for e in axle.springs]
        self.axle = np.array([i for i, _ in elements], dtype=int)  # (E,) axle of each channel
        self.stop = np.array([e.bump_stop is not None for _, e in elements], dtype=bool)
        self.mr = np.array([e.motion_ratio for _, e in elements], dtype=float)
        self.gap = np.array([e.bump_stop_gap for _, e in elements], dtype=float)
        self.rate = np.array([e.rate for _, e in elements], dtype=float)
        self.n_mr = np.array([e.count * e.motion_ratio for _, e in elements], dtype=float)
        self.n_mr2 = np.array([e.count * e.motion_ratio**2 for _, e in elements], dtype=float)
        # the bump stops' tables side by side: piece columns of (c3 .. c0, dc2 .. dc0) and their
        # left breaks; channel j's pieces start at first[j] (a zero piece for no bump stop)
        coef, left = [np.zeros((7, 1))], [np.zeros(1)]
        self.breaks: list[np.ndarray | None] = []  # each bump stop's breaks (None: no stop)
        first, ends = [], []
        for _, e in elements:
            if e.bump_stop is None:
                first.append(0)
                ends.append((1.0, 0.0, 0.0))
                self.breaks.append(None)
                continue
            breaks, c, x_end, f_end, k_end = _table(e.bump_stop)
            first.append(sum(x.size for x in left))
            coef.append(c)
            left.append(breaks[:-1])
            ends.append((x_end, f_end, k_end))
            self.breaks.append(breaks)
        self.coef = np.ascontiguousarray(np.concatenate(coef, axis=1))
        self.left = np.concatenate(left)
        self.first = np.array(first, dtype=int)
        self.x_end, self.f_end, self.k_end = np.array(ends, dtype=float).reshape(-1, 3).T
        self.per_axle = [np.flatnonzero(self.axle == i) for i in range(2)]
        self.one_each = bool(self.axle.tolist() == [0, 1])  # one element per axle, in order

    def evaluate(self, s: np.ndarray):
        """Wheel forces and rates (..., 2), and per channel (..., E) the bump-stop force at the
        spring and the bump-stop compression (negative: open; -1 without a bump stop), at wheel
        travels ``s`` (..., 2) [m]."""
        xs = s[..., self.axle] * self.mr  # spring travel
        x = xs - self.gap
        if not self.stop.all():
            x = np.where(self.stop, x, -1.0)
        xc = np.minimum(np.maximum(x, 0.0), self.x_end)
        piece = np.broadcast_to(self.first, x.shape).copy()
        for j in np.flatnonzero(self.stop):
            b = self.breaks[j]
            assert b is not None  # a channel with a bump stop has its breaks
            i = np.minimum(np.searchsorted(b, xc[..., j], side="right") - 1, b.size - 2)
            piece[..., j] += i
        ci = self.coef[:, piece]
        t = xc - self.left[piece]
        t2 = t * t
        value = ci[0] + ci[1] * t + ci[2] * t2 + ci[3] * (t2 * t)
        slope = ci[4] + ci[5] * t + ci[6] * t2
        beyond = x > self.x_end
        inside = x > 0.0
        fb = np.where(
            beyond, self.f_end + self.k_end * (x - self.x_end), np.where(inside, value, 0.0)
        )
        kb = np.where(beyond, self.k_end, np.where(inside, slope, 0.0))
        force = self.n_mr * (self.rate * xs + fb)
        rate = self.n_mr2 * (self.rate + kb)
        if self.one_each:
            return force, rate, fb, x
        return self._per_axle(force), self._per_axle(rate), fb, x

    def _per_axle(self, per_channel: np.ndarray) -> np.ndarray:
        """Channel values summed per axle, in element order (as :func:`axle_force` adds them)."""
        out = np.zeros((*per_channel.shape[:-1], 2))
        for i, cols in enumerate(self.per_axle):
            if cols.size:
                acc = per_channel[..., cols[0]]
                for c in cols[1:]:
                    acc = acc + per_channel[..., c]
                out[..., i] = acc
        return out


_TABLES: dict = {}  # SpringTable per key of the elements it was built from


def spring_table(car: Car) -> SpringTable:
    """The :class:`SpringTable` of a car's springs and bump stops, kept per set of elements
    (count, motion ratio, rate, gap and bump stop of each: all that the table is made of)."""
    axles = (car.front, car.rear)
    key = tuple(
        tuple((e.count, e.motion_ratio, e.rate, e.bump_stop_gap, e.bump_stop) for e in a.springs)
        for a in axles
    )
    try:
        table = _TABLES.get(key)
    except TypeError:  # an unhashable element: built each time
        return SpringTable(axles)
    if table is None:
        if len(_TABLES) >= 256:
            _TABLES.clear()
        table = _TABLES[key] = SpringTable(axles)
    return table


def wheel_forces(car: Car, s) -> tuple[np.ndarray, np.ndarray]:
    """Suspension force increments and tangent wheel rates of both axles, on arrays of travels.

    Springs and bump stops only (no dampers, no static preload): the force the suspension adds,
    at the wheel, to its static load when the wheels travel ``s`` from the static state.

    Parameters
    ----------
    car : Car
    s : array_like (..., 2)
        Wheel travels (front, rear) from static, compression positive [m]; any leading shape
        (speeds, time steps, setups of one car).

    Returns
    -------
    force : numpy.ndarray (..., 2)
        Suspension force increment at the wheel [N], all elements of each axle.
    rate : numpy.ndarray (..., 2)
        Tangent wheel rate d force / d s [N/m].
    """
    s = np.asarray(s, dtype=float)
    if s.ndim == 0 or s.shape[-1] != 2:
        raise InputError(f"wheel_forces(): travels need a last axis (front, rear), got {s.shape}")
    force = np.empty_like(s)
    rate = np.empty_like(s)
    for i, axle in enumerate((car.front, car.rear)):
        force[..., i], rate[..., i] = axle_force(axle, s[..., i])
    return force, rate


def axle_damper_force(axle: Axle, ds) -> np.ndarray:
    """Damper force of an axle at the wheel [N] at wheel travel velocity ds [m/s] (bump +).

    Each element's damper curve through its motion ratio, ``count * MR * F(MR * ds)`` (virtual
    work); for linear dampers exactly ``axle.damping * ds``. Vectorised over any shape of ds.
    """
    ds = np.asarray(ds, dtype=float)
    if axle.linear_dampers:
        return axle.damping * ds
    out = np.zeros_like(ds)
    for e in axle.springs:
        out = out + e.count * e.motion_ratio * e.damper_curve.force(e.motion_ratio * ds)
    return out
