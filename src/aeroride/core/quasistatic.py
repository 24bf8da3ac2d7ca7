"""Quasi-static speed sweep: the dynamic ride heights (seed section 3.1).

At each speed, with no longitudinal acceleration, the car sits in the static equilibrium of the
equations of motion (``aeroride.core.model``) with the aero loads. Each axle's suspension and
tyre carry that axle's downforce, so with the wheel travels s = (s_f, s_r) as unknowns::

    R_i(s) = dF_wheel_i(s_i) - q*S*CzX_i(h_f, h_r) = 0,
    h_i = h0_i - s_i - dF_wheel_i(s_i) / k_t_i          (drop = suspension + tyre),

solved by Newton's method with a backtracking line search, vectorised over speeds.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from aeroride.core import checks
from aeroride.core.car import Car, SpringElement
from aeroride.core.conventions import (
    AXLES,
    DEFAULT_SPEED_STEP_KPH,
    DEFAULT_V_MAX_KPH,
    KPH,
    MAX_SPEEDS,
    from_kph,
    to_kph,
)
from aeroride.core.elements import element_force, wheel_forces
from aeroride.errors import EquilibriumError, LimitError

__all__ = [
    "AXLES",
    "KPH",
    "EquilibriumError",
    "SweepResult",
    "default_speeds",
    "solve_equilibrium",
    "sweep",
    "to_kph",
]


def default_speeds(
    v_max_kph: float = DEFAULT_V_MAX_KPH, step_kph: float = DEFAULT_SPEED_STEP_KPH
) -> np.ndarray:
    """The seed's grid: 0 to ``v_max_kph`` in steps of ``step_kph``.

    Parameters
    ----------
    v_max_kph : float
        Top speed [km/h], >= 0; default 230.
    step_kph : float
        Step [km/h], > 0; default 5.

    Returns
    -------
    numpy.ndarray
        Speeds [m/s].
    """
    top = checks.finite_number(v_max_kph, "default_speeds()", "v_max_kph", low=0.0, strict=False)
    step = checks.finite_number(step_kph, "default_speeds()", "step_kph", low=0.0)
    n = round(top / step)
    if n + 1 > MAX_SPEEDS:
        raise LimitError(
            f"default_speeds(): {n + 1} speeds, more than the {MAX_SPEEDS} one analysis takes: "
            "use a larger step"
        )
    return from_kph(np.linspace(0.0, n * step, n + 1))


def _axles(car: Car):
    return car.front, car.rear


_TOL = 1e-9  # [N] force residual of the equilibrium
_MAX_ITER = 100  # Newton iterations


class _State(NamedTuple):
    """Everything that follows from wheel travels s (n, 2) at dynamic pressures q (n,)."""

    fs: np.ndarray  # [N] (n, 2) suspension force increment at the wheel
    ks: np.ndarray  # [N/m] (n, 2) tangent wheel rate
    h: np.ndarray  # [m] (n, 2) ride heights
    fa: np.ndarray  # [N] (n, 2) aero axle loads
    r: np.ndarray  # [N] (n, 2) residual fs - fa
    jac: np.ndarray  # [N/m] (n, 2, 2) dr/ds


def _tyre_rates(car: Car) -> np.ndarray:
    return np.array([car.front.tyre_rate, car.rear.tyre_rate])


def _state(car: Car, s: np.ndarray, q: np.ndarray) -> _State:
    """The residual R(s), its Jacobian and the quantities they are made of, in one evaluation."""
    fs, ks = wheel_forces(car, s)
    kt = _tyre_rates(car)
    h = np.array([car.front.static_ride_height, car.rear.static_ride_height]) - s - fs / kt
    czf, czr, dczf, dczr = car.aero.axle_coefficients(h[:, 0], h[:, 1])
    qs = q * car.aero.reference_area
    fa = np.empty_like(s)
    fa[:, 0] = qs * czf
    fa[:, 1] = qs * czr
    # dR_i/ds_j = K_i delta_ij - G_ij * dh_j/ds_j with G_ij = d F_a_i / d h_j and
    # dh_j/ds_j = -(1 + K_j/kt_j)
    dh_ds = -(1.0 + ks / kt)
    jac = np.empty((s.shape[0], 2, 2))
    for i, dcz in enumerate((dczf, dczr)):
        for j in range(2):
            jac[:, i, j] = -(qs * dcz[j]) * dh_ds[:, j]
    jac[:, 0, 0] += ks[:, 0]
    jac[:, 1, 1] += ks[:, 1]
    return _State(fs, ks, h, fa, fs - fa, jac)


def _determinant(jac: np.ndarray) -> np.ndarray:
    return jac[:, 0, 0] * jac[:, 1, 1] - jac[:, 0, 1] * jac[:, 1, 0]


def _newton(car: Car, q: np.ndarray, s: np.ndarray, tol: float, max_iter: int):
    """Newton's method with a backtracking line search on all speeds at once: the travels, the
    state evaluated there (nothing is evaluated twice) and the largest residual per speed.

    With numba, cars with polynomial aeromaps take the compiled twin (:func:`_scalar_newton`),
    the same iteration speed by speed."""
    fast = _fast_newton(car, q, s, tol, max_iter)
    if fast is not None:
        return fast
    return _numpy_newton(car, q, s, tol, max_iter)


def _numpy_newton(car: Car, q: np.ndarray, s: np.ndarray, tol: float, max_iter: int):
    """:func:`_newton` in numpy, vectorised over the speeds."""
    st = _state(car, s, q)
    norm = np.abs(st.r).max(axis=1)
    for _ in range(max_iter):
        active = norm > tol
        if not active.any():
            break
        jac, r = st.jac, st.r
        det = _determinant(jac)
        det = np.where(det == 0.0, np.finfo(float).tiny, det)
        step = np.empty_like(s)
        step[:, 0] = (jac[:, 1, 1] * r[:, 0] - jac[:, 0, 1] * r[:, 1]) / det
        step[:, 1] = (jac[:, 0, 0] * r[:, 1] - jac[:, 1, 0] * r[:, 0]) / det
        step[~active] = 0.0
        # backtracking: halve the step until the residual decreases
        lam = np.ones(s.shape[0])
        for _ in range(40):
            trial = s - lam[:, None] * step
            st_t = _state(car, trial, q)
            norm_t = np.abs(st_t.r).max(axis=1)
            ok = (norm_t < norm) | ~active
            if ok.all():
                break
            lam = np.where(ok, lam, 0.5 * lam)
        s, st, norm = trial, st_t, norm_t
    return s, st, norm


# --------------------------------------------------------------------------------------------
# the same Newton, speed by speed, in scalar code that numba compiles (one evaluation of the
# state costs ~1 us there against ~80 us of small-array numpy): the arithmetic of _state and
# _newton in the same order, so that both routes give the same travels (the tests compare them)


def _scalar_springs(t, brk, coef, s0, s1):
    """Wheel forces and rates (f0, f1, k0, k1) of the channels ``t`` (:func:`_scalar_tables`)
    at wheel travels s0, s1: :meth:`aeroride.core.elements.SpringTable.evaluate` per channel,
    summed per axle in element order."""
    f0 = f1 = k0 = k1 = 0.0
    for j in range(t.shape[0]):
        rear = t[j, 0] > 0.5
        xs = (s1 if rear else s0) * t[j, 2]
        x = xs - t[j, 3]
        fb = 0.0
        kb = 0.0
        if t[j, 1] > 0.5:  # a bump stop
            fb, kb = _nb_stop(t[j], brk, coef, x)
        force = t[j, 5] * (t[j, 4] * xs + fb)
        rate = t[j, 6] * (t[j, 4] + kb)
        first = t[j, 13] > 0.5  # the axle's first element: its sum starts here
        if rear:
            f1, k1 = (force, rate) if first else (f1 + force, k1 + rate)
        else:
            f0, k0 = (force, rate) if first else (f0 + force, k0 + rate)
    return f0, f1, k0, k1


def _scalar_stop(row, brk, coef, x):
    """Force and rate of one channel's bump stop at compression ``x`` from contact, as
    :func:`aeroride.core.elements.bump_stop_force` (the PCHIP inside its table, linear beyond)."""
    x_end = row[7]
    if x > x_end:
        return row[8] + row[9] * (x - x_end), row[9]
    if not x > 0.0:
        return 0.0, 0.0
    b0, nb = int(row[10]), int(row[11])
    lo, hi = 0, nb
    while lo < hi:  # bisect_right over the breaks, as numpy.searchsorted(side="right")
        mid = (lo + hi) // 2
        if x < brk[b0 + mid]:
            hi = mid
        else:
            lo = mid + 1
    i = min(lo - 1, nb - 2)
    piece = int(row[12]) + i
    u = x - brk[b0 + i]
    u2 = u * u
    value = coef[0, piece] + coef[1, piece] * u + coef[2, piece] * u2 + coef[3, piece] * (u2 * u)
    return value, coef[4, piece] + coef[5, piece] * u + coef[6, piece] * u2


def _scalar_poly(c, dhf, dhr):
    """A :class:`~aeroride.core.car.Polynomial2` ``c`` (c0, f, r, ff, rr, fr): the value and the
    gradient, in the order of its ``value`` and ``gradient``."""
    v = c[0] + c[1] * dhf + c[2] * dhr + c[3] * dhf**2 + c[4] * dhr**2 + c[5] * dhf * dhr
    gf = c[1] + 2.0 * c[3] * dhf + c[5] * dhr
    gr = c[2] + 2.0 * c[4] * dhr + c[5] * dhf
    return v, gf, gr


def _scalar_state(t, brk, coef, a, s0, s1, q, out):
    """:func:`_state` of one speed into ``out`` (fs0, fs1, ks0, ks1, h0, h1, fa0, fa1, r0, r1,
    j00, j01, j10, j11); ``a`` the aero row of :func:`_scalar_tables`."""
    fs0, fs1, ks0, ks1 = _nb_springs(t, brk, coef, s0, s1)
    h0 = a[0] - s0 - fs0 / a[2]
    h1 = a[1] - s1 - fs1 / a[3]
    dhf = h0 - a[4]
    dhr = h1 - a[5]
    cz, cz_f, cz_r = _nb_poly(a[8:14], dhf, dhr)
    sh, sh_f, sh_r = _nb_poly(a[14:20], dhf, dhr)
    if a[6] > 0.5:  # balance: front share of Cz
        czf = sh * cz
        dczf0 = sh_f * cz + sh * cz_f
        dczf1 = sh_r * cz + sh * cz_r
    else:  # pitch moment: front Cz = Cz - Cm
        czf = cz - sh
        dczf0 = cz_f - sh_f
        dczf1 = cz_r - sh_r
    czr = cz - czf
    dczr0 = cz_f - dczf0
    dczr1 = cz_r - dczf1
    qs = q * a[7]
    fa0 = qs * czf
    fa1 = qs * czr
    dh0 = -(1.0 + ks0 / a[2])
    dh1 = -(1.0 + ks1 / a[3])
    out[0], out[1], out[2], out[3], out[4], out[5] = fs0, fs1, ks0, ks1, h0, h1
    out[6], out[7], out[8], out[9] = fa0, fa1, fs0 - fa0, fs1 - fa1
    out[10] = -(qs * dczf0) * dh0 + ks0
    out[11] = -(qs * dczf1) * dh1
    out[12] = -(qs * dczr0) * dh0
    out[13] = -(qs * dczr1) * dh1 + ks1


def _scalar_norm(r0, r1):
    """``max(|r0|, |r1|)``, NaN if either is (as numpy's max of the two)."""
    if r0 != r0 or r1 != r1:
        return np.nan
    return max(abs(r0), abs(r1))


def _scalar_newton(t, brk, coef, a, q, s, tol, max_iter, out):
    """:func:`_newton` speed by speed: travels ``s`` (n, 2) in place, the final states into
    ``out`` (n, 15: :func:`_scalar_state`'s fourteen and the largest residual)."""
    tiny = np.finfo(np.float64).tiny
    st = np.empty(14)
    tr = np.empty(14)
    for n in range(q.size):
        s0, s1 = s[n, 0], s[n, 1]
        _nb_state(t, brk, coef, a, s0, s1, q[n], st)
        norm = _nb_norm(st[8], st[9])
        for _ in range(max_iter):
            if not norm > tol:
                break
            det = st[10] * st[13] - st[11] * st[12]
            if det == 0.0:
                det = tiny
            d0 = (st[13] * st[8] - st[11] * st[9]) / det
            d1 = (st[10] * st[9] - st[12] * st[8]) / det
            lam = 1.0
            for _ in range(40):  # backtracking: halve the step until the residual decreases
                t0 = s0 - lam * d0
                t1 = s1 - lam * d1
                _nb_state(t, brk, coef, a, t0, t1, q[n], tr)
                norm_t = _nb_norm(tr[8], tr[9])
                if norm_t < norm:
                    break
                lam = 0.5 * lam
            s0, s1, norm = t0, t1, norm_t
            st[:] = tr
        s[n, 0], s[n, 1] = s0, s1
        out[n, :14] = st
        out[n, 14] = norm


_nb_springs = _scalar_springs
_nb_stop = _scalar_stop
_nb_norm = _scalar_norm
_nb_poly = _scalar_poly
_nb_state = _scalar_state
_COMPILED: dict = {}


def _compiled_newton():
    """:func:`_scalar_newton` compiled (numba, cached on disk), or None: no numba, or the
    contact-load kernel's backend is numpy (:func:`aeroride.core._kernel.backend_in_use`: the
    command line's single analyses skip numba's start-up)."""
    from aeroride.core._kernel import backend_in_use

    if backend_in_use() != "numba":
        return None
    if "newton" not in _COMPILED:
        import numba

        jit = numba.njit(cache=True, nogil=True, error_model="numpy")
        g = globals()
        g["_nb_stop"], g["_nb_springs"] = jit(_scalar_stop), jit(_scalar_springs)
        g["_nb_poly"], g["_nb_norm"] = jit(_scalar_poly), jit(_scalar_norm)
        g["_nb_state"] = jit(_scalar_state)
        _COMPILED["newton"] = jit(_scalar_newton)
    return _COMPILED["newton"]


_TABLES: dict = {}  # _scalar_tables per spring table and aero numbers


def _scalar_tables(car: Car):
    """The car as the arrays of :func:`_scalar_newton` (channels, breaks, coefficients, aero),
    or None where it does not apply (a grid aeromap: the numpy route). Kept per spring table
    and aero numbers."""
    from aeroride.core.car import Polynomial2
    from aeroride.core.elements import spring_table

    ae = car.aero
    share = ae.balance if ae.balance is not None else ae.pitch_moment
    if not (isinstance(ae.downforce, Polynomial2) and isinstance(share, Polynomial2)):
        return None
    tab = spring_table(car)
    aero = [car.front.static_ride_height, car.rear.static_ride_height]
    aero += [car.front.tyre_rate, car.rear.tyre_rate]
    aero += [ae.ride_height_reference_front, ae.ride_height_reference_rear]
    aero += [1.0 if ae.balance is not None else 0.0, ae.reference_area]
    aero += list(ae.downforce.as_array()) + list(share.as_array())
    key = (id(tab), tuple(aero))
    if _TABLES.get(key, (None,))[0] is not tab:  # the table itself kept: its id stays its own
        if len(_TABLES) >= 256:
            _TABLES.clear()
        _TABLES[key] = (tab, _table_arrays(tab, aero))
    return _TABLES[key][1]


def _table_arrays(tab, aero: list):
    """:func:`_scalar_tables`' arrays of a :class:`~aeroride.core.elements.SpringTable`."""
    brk, first_break = [np.zeros(0)], []
    for b in tab.breaks:
        first_break.append(sum(x.size for x in brk))
        brk.append(np.zeros(2) if b is None else b)
    rows = np.stack(
        [tab.axle, tab.stop, tab.mr, tab.gap, tab.rate, tab.n_mr, tab.n_mr2, tab.x_end,
         tab.f_end, tab.k_end, first_break, [b.size if b is not None else 2 for b in tab.breaks],
         tab.first, _first_of_axle(tab.axle)],
        axis=1,
    ).astype(float)  # fmt: skip
    return rows.reshape(-1, 14), np.concatenate(brk), tab.coef, np.array(aero, dtype=float)


def _first_of_axle(axle: np.ndarray) -> np.ndarray:
    """1 for the first channel of each axle, else 0."""
    out = np.zeros(axle.size)
    for i in (0, 1):
        at = np.flatnonzero(axle == i)
        if at.size:
            out[at[0]] = 1.0
    return out


def _fast_newton(car: Car, q: np.ndarray, s: np.ndarray, tol: float, max_iter: int):
    """:func:`_newton` by the compiled scalar route, or None where it does not apply."""
    newton = _compiled_newton()
    tables = None if newton is None else _scalar_tables(car)
    if tables is None:
        return None
    s = np.array(s, dtype=float, copy=True)
    out = np.empty((q.size, 15))
    newton(*tables, np.ascontiguousarray(q, dtype=float), s, float(tol), int(max_iter), out)
    jac = out[:, 10:14].reshape(-1, 2, 2)
    st = _State(out[:, 0:2], out[:, 2:4], out[:, 4:6], out[:, 6:8], out[:, 8:10], jac)
    return s, st, out[:, 14].copy()


def solve_equilibrium(
    car: Car, speed, *, tol: float = _TOL, max_iter: int = _MAX_ITER, initial=None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Wheel travels at equilibrium for each speed.

    Parameters
    ----------
    car : Car
    speed : array_like
        Forward speeds [m/s].
    tol : float
        Force residual to reach [N].
    initial : (n, 2) array, optional
        Starting wheel travels [m]; default zero (the static state).

    Returns
    -------
    s : (n, 2) array
        Wheel travel from static, (front, rear), compression positive [m].
    residual : (n, 2) array
        Final force residual [N].
    converged : (n,) bool array
    """
    checks.instance(car, Car, "solve_equilibrium()", "a Car")
    speed = np.atleast_1d(np.asarray(speed, dtype=float))
    q = 0.5 * car.aero.air_density * speed**2
    s0 = np.zeros((speed.size, 2)) if initial is None else np.array(initial, dtype=float)
    s, st, norm = _newton(car, q, s0, tol, max_iter)
    return s, st.r, norm <= tol


@dataclass(frozen=True)
class SweepResult:
    """The quasi-static state of the car at each speed of a grid.

    Arrays are per speed (axis 0); axis 1, where present, is the axle: 0 front, 1 rear.
    Travels and deflections are from the static state at rest, compression positive. Every value
    is SI: ``speed``, ``bump_stop_contact_speed`` and ``ground_contact_speed`` are in m/s (the
    edges convert with ``conventions.to_kph``; ``speed_kph`` is there for display).
    """

    car: Car
    speed: np.ndarray  # [m/s] (n,)
    wheel_travel: np.ndarray  # [m] (n, 2) suspension travel at the wheel (one name: wheel_travel)
    spring_travel: np.ndarray  # [m] (n, 2) corner spring travel (MR * wheel travel)
    tyre_deflection: np.ndarray  # [m] (n, 2) tyre compression from rest
    ride_height: np.ndarray  # [m] (n, 2) at the axles
    suspension_force: np.ndarray  # [N] (n, 2) axle suspension force increment at the wheel
    bump_stop_force: np.ndarray  # [N] (n, 2) corner bump-stop force, per bump stop, at the spring
    bump_stop_contact: np.ndarray  # bool (n, 2) corner bump stop compressed
    axle_rate: np.ndarray  # [N/m] (n, 2) tangent suspension wheel rate of the axle
    axle_downforce: np.ndarray  # [N] (n, 2) aero load on each axle
    contact_load: np.ndarray  # [N] (n, 2) mean tyre contact load (static + aero)
    cz: np.ndarray  # [-] (n,) downforce coefficient
    czf: np.ndarray  # [-] (n,) front axle share of Cz
    czr: np.ndarray  # [-] (n,) rear axle share of Cz
    heave: np.ndarray  # [m] (n,) CG vertical displacement z_s, up positive
    pitch: np.ndarray  # [rad] (n,) pitch angle, nose-up positive
    residual: np.ndarray  # [N] (n, 2) equilibrium residual
    # [m/s] first speed of bump-stop contact per axle (front, rear); None: no contact or no stop
    bump_stop_contact_speed: tuple[float | None, float | None]
    # [m/s] first speed with a ride height at the ground clearance; None: never
    ground_contact_speed: float | None
    grounded: np.ndarray = field(repr=False)  # bool (n,) ride height at or below clearance
    warnings: tuple[str, ...] = ()

    @property
    def speed_kph(self) -> np.ndarray:
        """Speeds [km/h] (n,), for display (``conventions.to_kph``)."""
        return np.asarray(to_kph(self.speed))

    @property
    def grounded_from_contact(self) -> np.ndarray:
        """bool (n,): on the ground at this speed or at a slower one (the speeds are ascending,
        and past the first ground contact nothing of the sweep is physical)."""
        return np.maximum.accumulate(self.grounded)

    @property
    def ride_height_drop(self) -> np.ndarray:
        """Static minus dynamic ride height [m] (n, 2)."""
        h0 = np.array([self.car.front.static_ride_height, self.car.rear.static_ride_height])
        return h0 - self.ride_height

    @property
    def tyre_share(self) -> np.ndarray:
        """Share of the ride-height drop taken by the tyre [-] (n, 2); NaN at rest."""
        drop = self.ride_height_drop
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(drop > 0, self.tyre_deflection / np.where(drop > 0, drop, 1), np.nan)

    @property
    def downforce(self) -> np.ndarray:
        """Total downforce [N] (n,)."""
        return self.axle_downforce.sum(axis=1)

    @property
    def balance(self) -> np.ndarray:
        """Aero balance, front share of downforce [-] (n,)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return self.czf / self.cz

    @property
    def cm(self) -> np.ndarray:
        """Pitch-moment coefficient about the front-axle ground point, nose-up positive [-]."""
        return self.czr

    @property
    def tyre_rate(self) -> np.ndarray:
        """Tyre vertical rate per axle [N/m] (2,)."""
        return np.array([self.car.front.tyre_rate, self.car.rear.tyre_rate])

    def columns(self) -> dict[str, np.ndarray]:
        """The sweep's table in engineering units, by column name: the columns of
        :meth:`to_dataframe` and of ``aeroride static --csv`` / the report's ``sweep.csv``."""
        cols = {"speed_kph": self.speed_kph}
        for i, ax in enumerate(AXLES):
            cols[f"ride_height_{ax}_mm"] = self.ride_height[:, i] * 1e3
            cols[f"wheel_travel_{ax}_mm"] = self.wheel_travel[:, i] * 1e3
            cols[f"spring_travel_{ax}_mm"] = self.spring_travel[:, i] * 1e3
            cols[f"tyre_deflection_{ax}_mm"] = self.tyre_deflection[:, i] * 1e3
            cols[f"bump_stop_force_{ax}_N"] = self.bump_stop_force[:, i]
            cols[f"bump_stop_contact_{ax}"] = self.bump_stop_contact[:, i]
            cols[f"axle_rate_{ax}_N_per_mm"] = self.axle_rate[:, i] * 1e-3
            cols[f"downforce_{ax}_N"] = self.axle_downforce[:, i]
        cols.update(
            cz=self.cz,
            czf=self.czf,
            czr=self.czr,
            cm=self.cm,
            aero_balance_front=self.balance,
            downforce_N=self.downforce,
        )
        return cols

    def to_dataframe(self):
        """The sweep as a pandas DataFrame in engineering units (pandas imported lazily): the
        columns of :meth:`columns`."""
        from aeroride.core.frames import pandas

        return pandas().DataFrame(self.columns())


_Metric = Callable[[np.ndarray, np.ndarray], np.ndarray]


def _first_crossings(
    car: Car, speed: np.ndarray, s_grid, cases: list[tuple[np.ndarray, _Metric]]
) -> list[float | None]:
    """First speed [m/s] at which each metric turns positive, or None.

    ``cases`` holds pairs (values on the grid, metric(s, h)) where the metric is evaluated on
    equilibrium wheel travels s (n, 2) with their ride heights h (n, 2). Each bracketing grid
    interval is resolved on 33 speeds, all brackets in one vectorised equilibrium solve started
    from the grid solution ``s_grid`` interpolated, then interpolated linearly (the metrics are
    smooth between their kinks: the error is far below 1e-3 km/h).
    """
    out: list[float | None] = []
    blocks = []
    for k, (values, _) in enumerate(cases):
        idx = np.flatnonzero(values > 0.0)
        if idx.size == 0:
            out.append(None)
        elif idx[0] == 0:
            out.append(float(speed[0]))
        else:
            out.append(None)
            blocks.append((k, np.linspace(speed[idx[0] - 1], speed[idx[0]], 33)))
    if blocks:
        v_all = np.concatenate([v for _, v in blocks])
        s0 = np.empty((v_all.size, 2))
        for i in range(2):
            s0[:, i] = np.interp(v_all, speed, s_grid[:, i])
        q_all = 0.5 * car.aero.air_density * v_all**2
        s_all, st, _ = _newton(car, q_all, s0, _TOL, _MAX_ITER)
        for j, (k, v) in enumerate(blocks):
            part = slice(33 * j, 33 * (j + 1))
            y = cases[k][1](s_all[part], st.h[part])
            i = max(int(np.argmax(y > 0.0)), 1)
            lo, hi, y_lo, y_hi = v[i - 1], v[i], y[i - 1], y[i]
            ok = np.isfinite(y_lo) and np.isfinite(y_hi) and y_hi != y_lo
            out[k] = float(lo + (hi - lo) * (-y_lo) / (y_hi - y_lo)) if ok else float(hi)
    return out


def _require_equilibrium(speed, res, ok, det, grounded) -> None:
    """EquilibriumError at the speeds without equilibrium where the car is still off the ground."""
    bad = ~ok & ~np.maximum.accumulate(grounded)
    if not bad.any():
        return
    v = to_kph(speed[bad])
    why = (
        "the aero stiffness exceeds the suspension and tyre stiffness (static divergence)"
        if np.any(det[bad] <= 0)
        else "Newton's method did not converge"
    )
    raise EquilibriumError(
        f"no quasi-static equilibrium at {', '.join(f'{x:.1f}' for x in v)} km/h: {why}; "
        f"largest residual {np.abs(res[bad]).max():.3g} N"
    )


def _stops(car: Car) -> list[list[SpringElement]]:
    """Per axle, every element with a bump stop (corner springs and heave element)."""
    return [[e for e in ax.springs if e.bump_stop is not None] for ax in _axles(car)]


def _engagement(stops: list[SpringElement], s_i) -> np.ndarray:
    """Largest bump-stop compression [m] (negative: open) of an axle at wheel travels s_i."""
    x = [e.motion_ratio * s_i - e.bump_stop_gap for e in stops]
    return np.max(x, axis=0) if x else np.full(np.shape(s_i), -np.inf)


def _axle_coefficients(car: Car, q, fa, h) -> tuple[np.ndarray, np.ndarray]:
    """Axle downforce coefficients (czf, czr) [-]; at rest those of the static ride heights."""
    qs = q * car.aero.reference_area
    with np.errstate(invalid="ignore", divide="ignore"):
        czf_c = np.where(qs > 0, fa[:, 0] / np.where(qs > 0, qs, 1.0), np.nan)
        czr_c = np.where(qs > 0, fa[:, 1] / np.where(qs > 0, qs, 1.0), np.nan)
    czf0, czr0, _, _ = car.aero.axle_coefficients(h[:, 0], h[:, 1])
    return np.where(qs > 0, czf_c, czf0), np.where(qs > 0, czr_c, czr0)


def _contact_speeds(car: Car, speed, s, h, stops):
    """First speeds [m/s] of bump-stop contact per axle and of ground contact (None: never)."""

    def ground_metric(s_v, h_v):
        return car.ground_clearance - h_v.min(1)

    def engagement_metric(i: int) -> _Metric:
        return lambda s_v, h_v: _engagement(stops[i], s_v[:, i])

    cases: list[tuple[np.ndarray, _Metric]] = [
        (_engagement(stops[i], s[:, i]), engagement_metric(i)) for i in range(2) if stops[i]
    ]
    cases.append((car.ground_clearance - h.min(axis=1), ground_metric))
    found = _first_crossings(car, speed, s, cases)
    ground_speed = found.pop()
    contact_front = found.pop(0) if stops[0] else None
    contact_speed = (contact_front, found.pop(0) if stops[1] else None)
    return contact_speed, ground_speed


def _sweep_warnings(car: Car, speed, s, det, grounded, stops, ground_speed) -> list[str]:
    warnings = []
    if ground_speed is not None:
        warnings.append(
            f"the car touches the ground (ride height at the {car.ground_clearance * 1e3:.1f} mm "
            f"clearance) at {to_kph(ground_speed):.1f} km/h; results above it are not physical"
        )
    diverged = (det <= 0) & ~np.maximum.accumulate(grounded)
    if diverged.any():
        warnings.append(
            "static divergence: the equilibrium is statically unstable (the aero stiffness "
            "exceeds the suspension and tyre stiffness) at "
            f"{', '.join(f'{v:.0f}' for v in to_kph(speed[diverged]))} km/h; the car would not "
            "settle there"
        )
    for i in range(2):
        for e in stops[i]:
            assert e.bump_stop is not None
            over = e.motion_ratio * s[:, i] - e.bump_stop_gap > e.bump_stop.travel[-1]
            if over.any():
                kind = "heave" if e.count == 1 else "corner"
                warnings.append(
                    f"{AXLES[i]} {kind} bump stop compressed beyond its table from "
                    f"{to_kph(float(speed[np.flatnonzero(over)[0]])):.0f} km/h "
                    f"(extended with its last rate)"
                )
    return warnings


def _aeromap_warnings(car: Car, speed: np.ndarray, h: np.ndarray) -> list[str]:
    """One warning per axle whose quasi-static ride height leaves a grid aeromap's heights."""
    out = car.aero.outside_map(h[:, 0], h[:, 1])
    grid = car.aero.downforce
    how = getattr(grid, "extrapolation", "linear")
    bounds = getattr(grid, "bounds", None)
    warnings = []
    for i, ax in enumerate(AXLES):
        if not out[:, i].any():
            continue
        v = to_kph(speed[out[:, i]])
        href = (car.aero.ride_height_reference_front, car.aero.ride_height_reference_rear)[i]
        span = ""
        if bounds is not None:
            lo, hi = (href + x for x in bounds[i])
            span = f" (mapped {lo * 1e3:.1f} to {hi * 1e3:.1f} mm)"
        hh = h[out[:, i], i] * 1e3
        warnings.append(
            f"the {ax} ride height leaves the aeromap grid{span} at {v[0]:.0f}-{v[-1]:.0f} "
            f"km/h ({hh.min():.1f} to {hh.max():.1f} mm): the map is extrapolated there "
            f"({how}), its values and slopes are a guess"
        )
    return warnings


def sweep(car: Car, speeds=None) -> SweepResult:
    """Quasi-static equilibrium at each speed (seed section 3.1).

    Parameters
    ----------
    car : Car
    speeds : array_like, optional
        Forward speeds [m/s], ascending; default 0 to 230 km/h in 5 km/h steps.

    Returns
    -------
    SweepResult

    Raises
    ------
    InputError
        If ``car`` is not a Car or the speeds are not finite, ascending and >= 0
        (:class:`LimitError` beyond ``conventions.MAX_SPEEDS`` speeds).
    EquilibriumError
        If the equilibrium is not found at a speed where the car is still off the ground;
        the message names the speeds and the likely reason.
    """
    checks.instance(car, Car, "sweep()", "a Car", "use aeroride.load_car(path) for a file")
    speed = default_speeds() if speeds is None else checks.speeds(speeds, "sweep()", MAX_SPEEDS)
    q = 0.5 * car.aero.air_density * speed**2
    s, st, norm = _newton(car, q, np.zeros((speed.size, 2)), _TOL, _MAX_ITER)
    fs, ks, h, fa, res = st.fs, st.ks, st.h, st.fa, st.r
    kt = _tyre_rates(car)
    det = _determinant(st.jac)
    grounded = h.min(axis=1) <= car.ground_clearance
    _require_equilibrium(speed, res, norm <= _TOL, det, grounded)

    corner = [ax.springs[0] for ax in _axles(car)]
    stops = _stops(car)
    czf_c, czr_c = _axle_coefficients(car, q, fa, h)
    contact_speed, ground_speed = _contact_speeds(car, speed, s, h, stops)
    heave = -(car.b * (s[:, 0] + fs[:, 0] / kt[0]) + car.a * (s[:, 1] + fs[:, 1] / kt[1]))
    drop = np.array([car.front.static_ride_height, car.rear.static_ride_height]) - h
    return SweepResult(
        car=car,
        speed=speed,
        wheel_travel=s,
        spring_travel=np.stack([corner[i].motion_ratio * s[:, i] for i in range(2)], axis=1),
        tyre_deflection=fs / kt,
        ride_height=h,
        suspension_force=fs,
        bump_stop_force=np.stack([element_force(corner[i], s[:, i])[2] for i in range(2)], axis=1),
        bump_stop_contact=np.stack([_engagement(stops[i], s[:, i]) > 0 for i in range(2)], axis=1),
        axle_rate=ks,
        axle_downforce=fa,
        contact_load=np.array(car.static_axle_loads) + fa,
        cz=czf_c + czr_c,
        czf=czf_c,
        czr=czr_c,
        heave=heave / car.wheelbase,
        pitch=(drop[:, 1] - drop[:, 0]) / car.wheelbase,
        residual=res,
        bump_stop_contact_speed=contact_speed,
        ground_contact_speed=ground_speed,
        grounded=grounded,
        warnings=tuple(
            _sweep_warnings(car, speed, s, det, grounded, stops, ground_speed)
            + _aeromap_warnings(car, speed, h)
        ),
    )
