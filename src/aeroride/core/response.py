"""Tyre contact-load frequency response and RMS per speed (seed section 4).

With the front road input u(t) and the rear one u(t - tau), tau = L/V (seed eq. 7), the contact
load of each axle responds to the front road as ``H = H_f + H_r * exp(-j*w*tau)``, computed exactly
(no Pade approximation). The contact-load PSD ("inertance" in the seed) is ``|H|^2 * G(f)`` and
its integral over the band the variance.

The FRF is evaluated in pole-residue form, ``H(jw) = Cs V diag(1/(jw - lambda)) V^-1 B + Ds +
jw E``, one eigen-decomposition per speed and pure broadcasting over frequencies; speeds whose
eigenvector matrix is ill-conditioned fall back to a direct batched solve of
``(-w^2 M + jw C + K) Q = B0 + jw B1``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from aeroride.core import checks
from aeroride.core.cache import DerivedCache
from aeroride.core.conventions import (
    AXLES,
    BAND_LIMITS,
    DEFAULT_BAND,
    DEFAULT_RTOL,
    MAX_FREQUENCY_POINTS,
    MAX_SPECTRUM_VALUES,
    speed_span,
    to_kph,
)
from aeroride.core.linear import LinearModel, axle_damping
from aeroride.core.modes import UNSTABLE_TOL, ModesResult, modes
from aeroride.core.road import EnvelopedRoad, MeasuredRoad, Road, RoadPSD
from aeroride.errors import ConvergenceError, InputError, LimitError, PhysicsError

__all__ = [
    "DEFAULT_BAND",
    "FREQUENCY_POINTS_CEILING",
    "LIFT_OFF_SHARE",
    "ConvergenceError",
    "ResponseResult",
    "contact_gains",
    "delay_factor",
    "delayed_sum",
    "enveloped_road",
    "frf",
    "frf_direct",
    "liftoff_probability",
    "motion_frf",
    "motion_kernel_sums",
    "motion_spectra",
    "motion_sums",
    "motion_variance",
    "normal_cdf",
    "residues",
    "response",
    "road_band_notes",
    "simpson_weights",
    "start_points",
    "well_conditioned",
]

LIFT_OFF_SHARE = 1.0 / 3.0  # RMS / mean contact load of the old flag (kept for the JSON key)
LIFT_OFF_WARNING = 0.01  # [-] lift-off probability from which a warning is given
FREQUENCY_POINTS_CEILING = 2**24 + 1  # the largest max_points accepted (time, not memory)
NO_DAMPING = 1e-6  # [-] a mode with a damping ratio below this has, in effect, none
_COND_LIMIT = 1e10


def _frequencies(freq, where: str) -> np.ndarray:
    """Frequencies [Hz] as a finite 1-D float array, else InputError."""
    try:
        f = np.asarray(freq, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{where}: frequencies must be numbers [Hz]") from None
    if f.ndim != 1 or not np.all(np.isfinite(f)):
        raise InputError(f"{where}: frequencies must be a 1-D array of finite numbers [Hz]")
    return f


def frf_direct(lin: LinearModel, freq) -> np.ndarray:
    """Contact-load FRF per road input, by a direct batched solve.

    Returns
    -------
    (n_speed, n_freq, 2 outputs, 2 inputs) complex [N/m]; inputs (front road, rear road) with no
    delay applied.
    """
    omega = 2 * np.pi * _frequencies(freq, "frf_direct()")
    jw = 1j * omega[None, :, None, None]
    z = -(omega[None, :, None, None] ** 2) * lin.M[:, None] + jw * lin.C[:, None] + lin.K[:, None]
    rhs = lin.B0[:, None] + jw * lin.B1[:, None]
    qh = np.linalg.solve(z, rhs)  # (n, f, 4, 2)
    cq = lin.Cs[:, None, :, :4]
    cdq = lin.Cs[:, None, :, 4:]
    kt = lin.Ds[:, None] - cdq @ np.linalg.solve(lin.M, lin.B1)[:, None]  # Du
    return (cq + jw * cdq) @ qh + kt + jw * lin.E[:, None]


def residues(lin: LinearModel):
    """Pole-residue data of the FRF, computed once per linear model (kept in its cache).

    Returns ``(ok, lam, res)``: the speeds whose eigenvector matrix is well conditioned, their
    eigenvalues (m, 8) and residues ``R_k[i, j] = (Cs v_k)_i (w_k B)_j`` laid out (m, 8, 4).
    """

    def compute() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        from aeroride.core._kernel import conditioned_inverse

        lam, vec = lin.eig
        ok, inv = conditioned_inverse(vec, _COND_LIMIT)
        cv = lin.Cs[ok] @ vec[ok]  # (m, 2, 8)
        # w_k B from the inverse the condition check computed (well conditioned: as a solve)
        vb = (
            inv[ok] @ lin.B[ok]
            if inv is not None
            else np.linalg.solve(vec[ok], lin.B[ok].astype(complex))
        )  # (m, 8, 2)
        res = (cv.transpose(0, 2, 1)[:, :, :, None] * vb[:, :, None, :]).reshape(-1, 8, 4)
        return ok, lam[ok], res

    return lin.cached("residues", compute)


def frf(lin: LinearModel, freq) -> np.ndarray:
    """Contact-load FRF per road input (n_speed, n_freq, 2, 2) [N/m], pole-residue form.

    Parameters
    ----------
    lin : LinearModel
    freq : array_like (f,)
        Frequencies [Hz], finite.
    """
    omega = 2 * np.pi * _frequencies(freq, "frf()")
    ok, lam, res = residues(lin)
    # 1/(jw - lam), built in place: jw - lam = -Re(lam) + j(w - Im(lam))
    pole = np.empty((lam.shape[0], omega.size, lam.shape[1]), dtype=complex)
    pole.real[...] = -lam.real[:, None, :]
    np.subtract(omega[None, :, None], lam.imag[:, None, :], out=pole.imag)
    np.reciprocal(pole, out=pole)
    h = (pole @ res).reshape(-1, omega.size, 2, 2)
    h += lin.Ds[ok][:, None]
    if np.any(lin.E):
        h += 1j * omega[None, :, None, None] * lin.E[ok][:, None]
    if ok.all():
        return h
    out = np.empty((ok.size, omega.size, 2, 2), dtype=complex)
    out[ok] = h
    out[~ok] = frf_direct(_subset(lin, ~ok), freq)
    return out


def _subset(lin: LinearModel, mask) -> LinearModel:
    """The rows ``mask`` of a linear model (:meth:`LinearModel.rows`)."""
    return lin.rows(mask)


def motion_frf(lin: LinearModel, freq, rows=None, dtype=complex) -> np.ndarray:
    """FRF of the motion outputs (``linear.MOTION_OUTPUTS``) per road input, pole-residue form.

    Parameters
    ----------
    lin : LinearModel
    freq : array_like (f,)
        Frequencies [Hz], finite.
    rows : sequence of int, optional
        The output rows wanted (default all eight).
    dtype : numpy complex dtype
        ``complex`` (default); ``numpy.complex64`` halves the cost where single precision
        (relative rounding ~1e-7 per term) is ample, as in an iteration on RMS values.

    Returns
    -------
    (n_speed, n_freq, n_rows, 2 inputs) complex [m/m, (m/s)/m]; no delay applied. Speeds with
    an ill-conditioned eigenvector matrix use a direct solve, as :func:`frf` does.
    """
    omega = 2 * np.pi * _frequencies(freq, "motion_frf()")
    rows = np.arange(lin.Cm.shape[1]) if rows is None else np.asarray(rows, dtype=int)
    no = rows.size

    def compute():
        lam, vec = lin.eig
        # the inverse gives both w_k B and a 1-norm condition number (no SVD per speed)
        vinv = np.linalg.inv(vec)
        norm1 = np.abs(vec).sum(axis=1).max(axis=1) * np.abs(vinv).sum(axis=1).max(axis=1)
        ok = norm1 < _COND_LIMIT
        cv = lin.Cm[ok][:, rows] @ vec[ok]  # (m, rows, 8)
        vb = vinv[ok] @ lin.B[ok]  # (m, 8 modes, 2)
        res = (cv.transpose(0, 2, 1)[:, :, :, None] * vb[:, :, None, :]).reshape(-1, 8, 2 * no)
        # the feedthrough Dm as a ninth "pole" of value 1: one product gives H
        res = np.concatenate([res, lin.Dm[ok][:, rows].reshape(-1, 1, 2 * no)], axis=1)
        return ok, lam[ok], res

    ok, lam, res = lin.cached(f"motion_residues{tuple(rows)}", compute)
    dm, em = lin.Dm[:, rows], lin.Em[:, rows]
    nm = lam.shape[1]
    pole = np.empty((lam.shape[0], omega.size, nm + 1), dtype=dtype)
    pole.real[:, :, :nm] = -lam.real[:, None, :]
    np.subtract(
        omega[None, :, None], lam.imag[:, None, :], out=pole.imag[:, :, :nm], casting="unsafe"
    )
    np.reciprocal(pole[:, :, :nm], out=pole[:, :, :nm])
    pole[:, :, nm] = 1.0
    h = (pole @ res.astype(dtype, copy=False)).reshape(-1, omega.size, no, 2)
    fed = np.flatnonzero(np.any(em != 0, axis=(0, 2)))  # only the rate rows feed du
    if fed.size:
        h.imag[:, :, fed] += omega[None, :, None, None] * em[ok][:, None, fed]
    if ok.all():
        return h
    out = np.empty((ok.size, omega.size, no, 2), dtype=complex)
    out[ok] = h
    sub = _subset(lin, ~ok)
    jw = 1j * omega[None, :, None, None]
    z = -(omega[None, :, None, None] ** 2) * sub.M[:, None] + jw * sub.C[:, None] + sub.K[:, None]
    qh = np.linalg.solve(z, sub.B0[:, None] + jw * sub.B1[:, None])  # (m, f, 4, 2)
    minv_b1 = np.linalg.solve(sub.M, sub.B1)[:, None]
    cm = sub.Cm[:, rows]
    cq, cw = cm[:, None, :, :4], cm[:, None, :, 4:]
    out[~ok] = cq @ qh + cw @ (jw * qh - minv_b1) + dm[~ok][:, None] + jw * em[~ok][:, None]
    return out


_DISPLACEMENTS = (0, 1, 4, 5)  # travel and tyre deflection rows; their rates follow by j*w


def motion_variance(lin: LinearModel, speed, road, freq, dtype=complex) -> np.ndarray:
    """Variance of the motion outputs (n, 8) [m^2, (m/s)^2] by Simpson's rule on ``freq``.

    ``freq`` is a uniform grid with an odd number of points (a converged grid of
    :func:`response`); the wheelbase delay is applied exactly as for the contact loads. Only the
    travel and tyre-deflection FRFs are evaluated: a rate's FRF is ``j*w`` times its
    displacement's, so its PSD is ``w^2`` times theirs. With numba (and ``dtype`` complex) the
    fused kernel integrates them (:func:`motion_kernel_sums`); else the FRF is evaluated in
    blocks of at most ``MAX_SPECTRUM_VALUES`` speed-frequency pairs; ``dtype`` as for
    :func:`motion_frf`.
    """
    freq = _frequencies(freq, "motion_variance()")
    if np.dtype(dtype) == np.complex128:
        fast = _kernel_motion_variance(lin, speed, road, freq)
        if fast is not None:
            return fast
    return _chain_motion_variance(lin, speed, road, freq, dtype)


def _kernel_motion_variance(lin: LinearModel, speed, road, freq):
    """:func:`motion_variance` by the fused kernel (:func:`motion_kernel_sums`), the speeds it
    does not take by the numpy chain; None where the kernel does not apply."""
    from aeroride.core._kernel import road_factors

    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        scale, shape = road_factors(road, freq, np.asarray(speed, dtype=float))
    if not (np.all(np.isfinite(scale)) and np.all(np.isfinite(shape))):
        raise InputError("motion_variance(): the road gives no finite PSD on the grid")
    got = motion_kernel_sums(lin, freq, simpson_weights(freq), scale, shape)
    if got is None:
        return None
    out, rest = got
    if rest.any():
        at = np.flatnonzero(rest)
        out[at] = _chain_motion_variance(lin.rows(at), np.asarray(speed)[at], road, freq)
    return out


def _chain_motion_variance(lin: LinearModel, speed, road, freq, dtype=complex) -> np.ndarray:
    """:func:`motion_variance` by the numpy chain, in blocks of frequencies."""
    n = speed.size
    block = max(64, MAX_SPECTRUM_VALUES // max(2 * n, 1))
    weights = simpson_weights(freq)
    out = np.zeros((n, 8))
    for start in range(0, freq.size, block):
        f = freq[start : start + block]
        spectra = motion_spectra(lin.tau, speed, road, f, weights[start : start + block], dtype)
        out += motion_sums(lin, f, spectra, dtype)
    return out


def motion_spectra(tau, speed, road, freq, weights, dtype=complex):
    """What :func:`motion_sums` needs of a grid besides the model, computed once per grid.

    Returns the wheelbase delay ``exp(-j*w*tau)`` (n, f) and the road PSD times the quadrature
    weights, without and with ``w^2`` (n, f, 2) [m^2/Hz * Hz].
    """
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        g = np.asarray(road.temporal_psd(freq, speed), dtype=float) * weights
    if not np.all(np.isfinite(g)):
        raise InputError("motion_variance(): the road gives no finite PSD on the grid")
    w2 = (2 * np.pi * freq) ** 2
    delay = delay_factor(2 * np.pi * freq, tau).astype(dtype)
    return delay, np.stack([g, g * w2], axis=-1)


def motion_sums(lin: LinearModel, freq, spectra, dtype=complex) -> np.ndarray:
    """Weighted sums over ``freq`` of the motion PSDs (n, 8), from :func:`motion_spectra`."""
    delay, g = spectra
    h = motion_frf(lin, freq, _DISPLACEMENTS, dtype)
    gains = contact_gains(lin, freq)
    if gains is not None:
        h = h * gains[:, :, None, :].astype(h.real.dtype)
    h = h[..., 0] + h[..., 1] * delay[:, :, None]
    sums = np.matmul((h.real**2 + h.imag**2).transpose(0, 2, 1), g.astype(h.real.dtype))
    disp, rate = sums[..., 0], sums[..., 1]  # (n, 4): travel f/r, deflection f/r
    return np.concatenate([disp[:, :2], rate[:, :2], disp[:, 2:], rate[:, 2:]], axis=1)


def motion_kernel_sums(lin: LinearModel, freq, weights, scale, shape):
    """Weighted sums of the motion PSDs by the fused kernel: ``(sums (n, 8), rest)``, or None.

    None without numba; ``rest`` (n,) marks the speeds left NaN for :func:`motion_sums`.

    The travel and tyre-deflection rows go through :func:`aeroride.core._kernel.fused_sums` as
    two pairs of outputs, with the weights ``weights`` and ``weights * w^2`` (the rates); the road
    is ``scale * shape`` (:func:`aeroride.core._kernel.road_factors`, rows of ``lin``). Speeds
    whose eigenvectors are ill-conditioned or whose poles do not pair take :func:`motion_sums`.
    """
    from aeroride.core._kernel import PairForm, backend_in_use, fused_sums

    if backend_in_use() != "numba" or contact_gains(lin, freq[:1]) is not None:
        return None  # no numba, or per-axle contact filters (the numpy chain applies them)
    freq = np.asarray(freq, dtype=float)
    w2 = np.stack([weights, weights * (2 * np.pi * freq) ** 2])
    n = lin.A.shape[0]
    sel, pf = _motion_pairs(lin)
    dm = lin.Dm[sel][:, list(_DISPLACEMENTS)]
    shp = shape if shape.shape[0] == 1 else shape[sel]
    out = np.full((n, 8), np.nan)
    for k, first in enumerate((0, 2)):  # travel (f, r), then tyre deflection (f, r)
        cut = slice(4 * k, 4 * k + 4)  # the pair's entries 2*row + input
        pairs = PairForm(pf.p, pf.q, pf.a[..., cut], pf.b[..., cut], pf.ok)
        d = dm[:, first : first + 2]
        sums = fused_sums(freq, pairs, d, np.zeros_like(d), lin.tau[sel], scale[sel], shp, w2)
        cols = np.arange(4) + (0 if first == 0 else 4)  # displacements, then their rates
        out[np.ix_(sel, cols[:2])] = sums[:, 0, :]
        out[np.ix_(sel, cols[2:])] = sums[:, 1, :]
    done = np.zeros(n, dtype=bool)
    done[sel] = True
    return out, ~done


def _motion_pairs(lin: LinearModel):
    """The speeds the kernel takes and the pole pairs of the four displacement rows (entries
    ``2*row + input``, rows travel f, r, deflection f, r): compiled, else in numpy."""
    from aeroride.core._kernel import PairForm, _compiled_pairs, pair_form

    cm = lin.Cm[:, list(_DISPLACEMENTS)]  # (n, 4, 8)
    got = _compiled_pairs(lin, cm)
    if got is not None:
        return got
    lam, vec = lin.eig
    ok = well_conditioned(vec)
    vb = np.linalg.solve(vec[ok], lin.B[ok].astype(complex))  # (m, 8 modes, 2)
    res = (cm[ok] @ vec[ok]).transpose(0, 2, 1)[:, :, :, None] * vb[:, :, None, :]
    pf = pair_form(lam[ok], res.reshape(-1, 8, 8))
    g = pf.ok
    return np.flatnonzero(ok)[g], PairForm(pf.p[g], pf.q[g], pf.a[g], pf.b[g], pf.ok[g])


def _cdf_value(x: float) -> float:
    # cephes' ndtr (scipy.special.ndtr): erf near zero, the complement erfc in the tails
    z = x * _SQRT_HALF
    if abs(z) < _SQRT_HALF:
        return 0.5 + 0.5 * math.erf(z)
    y = 0.5 * math.erfc(abs(z))
    return 1.0 - y if z > 0 else y


_SQRT_HALF = math.sqrt(0.5)
_CDF = np.frompyfunc(_cdf_value, 1, 1)


def normal_cdf(x) -> np.ndarray:
    """The standard normal CDF [-] of small arrays (speeds x axles), as a float array.

    scipy.special.ndtr's formula on the standard library's erf and erfc (they agree to
    rounding); importing scipy.special would cost a command line 0.2-0.35 s of start-up.
    """
    with np.errstate(invalid="ignore"):  # NaN in, NaN out, as scipy's
        return np.asarray(_CDF(np.asarray(x, dtype=float)), dtype=float)


_normal_cdf = normal_cdf  # the name used before it was public


def liftoff_probability(variance, mean_load) -> np.ndarray:
    """P(contact load < 0) of a Gaussian load N(mean_load, variance) [-] (0 where no spread)."""
    sigma = np.sqrt(np.asarray(variance, dtype=float))
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(sigma > 0, mean_load / np.where(sigma > 0, sigma, 1.0), np.inf)
    return normal_cdf(-z)


def delay_factor(omega, tau) -> np.ndarray:
    """``exp(-j*omega*tau)`` (n_speed, n_freq), zero where tau is infinite (at rest).

    For a uniform ``omega`` by angle addition on blocks of 64 points: exact trigonometry at the
    block starts and the 64 offsets, one complex product per point (rounding ~1e-16, as direct
    evaluation, for a fraction of the cost of an exp per point).
    """
    omega = np.asarray(omega, dtype=float)
    tau = np.asarray(tau, dtype=float)
    finite = np.isfinite(tau)
    t = np.where(finite, tau, 0.0)
    nf = omega.size
    step = (omega[-1] - omega[0]) / (nf - 1) if nf > 1 else 0.0
    if nf > 1 and np.allclose(np.diff(omega), step, rtol=1e-9, atol=0.0):
        nb = -(-nf // 64)
        starts = omega[0] + step * 64.0 * np.arange(nb)
        offsets = step * np.arange(64.0)
        e_start = np.exp(-1j * starts[None, :] * t[:, None])  # (rows, nb)
        e_off = np.exp(-1j * offsets[None, :] * t[:, None])  # (rows, 64)
        e = (e_start[:, :, None] * e_off[:, None, :]).reshape(t.size, nb * 64)[:, :nf]
    else:
        e = np.exp(-1j * omega[None, :] * t[:, None])
    e[~finite] = 0.0
    return e


def _contact_lengths(lin: LinearModel) -> tuple[float, float]:
    car = lin.sweep.car
    return car.front.tyre_contact_length, car.rear.tyre_contact_length


def enveloped_road(road: RoadPSD, lin: LinearModel) -> RoadPSD:
    """The road as the tyres of ``lin``'s car see it when both contact lengths are equal.

    Equal lengths l > 0: an :class:`~aeroride.core.road.EnvelopedRoad` (the PSD times the
    moving-average factor, so the fused kernel is untouched); point contact, or lengths that
    differ (see :func:`contact_gains`), or a road already enveloped: the road itself.
    """
    lf, lr = _contact_lengths(lin)
    if lf != lr or lf == 0.0 or isinstance(road, EnvelopedRoad):
        return road
    return EnvelopedRoad(road, lf)


def contact_gains(lin: LinearModel, freq) -> np.ndarray | None:
    """Per-axle gains (n, f, 2) of the contact-length filter when the two lengths differ, else None.

    ``g_i = sin(pi n l_i) / (pi n l_i)`` at n = f/V (signed: the cross term of the two axles
    carries ``g_f g_r``), the speed of each row from its wheelbase delay V = L/tau (0 at rest,
    where the road has no PSD). The response to the front road is then
    ``H = g_f H_f + g_r H_r exp(-j w tau)``.
    """
    lf, lr = _contact_lengths(lin)
    if lf == lr:
        return None
    f = np.asarray(freq, dtype=float)
    tau = np.asarray(lin.tau, dtype=float)
    moving = np.isfinite(tau)
    n = f[None, :] * np.where(moving, tau, 0.0)[:, None] / lin.sweep.car.wheelbase
    gains = np.stack([np.sinc(n * lf), np.sinc(n * lr)], axis=-1)
    gains[~moving] = 0.0
    return gains


def delayed_sum(h_axle: np.ndarray, freq, tau) -> np.ndarray:
    """``H = H_f + H_r * exp(-j*w*tau)`` per output (n_speed, n_freq, 2) (seed eq. 7)."""
    delay = delay_factor(2 * np.pi * np.asarray(freq, dtype=float), tau)
    return h_axle[..., 0] + h_axle[..., 1] * delay[:, :, None]


def simpson_weights(freq: np.ndarray) -> np.ndarray:
    """Composite Simpson weights of a uniform grid with an odd number of points."""
    w = np.full(freq.size, 2.0)
    w[1::2] = 4.0
    w[0] = w[-1] = 1.0
    return w * (freq[1] - freq[0]) / 3.0


def well_conditioned(vec: np.ndarray) -> np.ndarray:
    """bool (n,): the eigenvector matrices are safe for the pole-residue form."""
    from aeroride.core._kernel import well_conditioned_fast  # the same decision, cheaper

    return well_conditioned_fast(vec, _COND_LIMIT)


@dataclass(frozen=True)
class ResponseResult:
    """Contact-load response at each speed. Axis order: speed, frequency, axle.

    The variance of each speed is integrated on the uniform grid that speed's group converged on
    (``frequency_points``). The spectra (``h_axle``, ``h``, ``road_psd``, ``psd``) are evaluated
    on first use, on ``freq``: the finest of those grids, so at least as fine as any speed's;
    they are kept in a cache created with the result (the result itself stays frozen).
    """

    linear: LinearModel
    modes: ModesResult
    road: RoadPSD  # Road, MeasuredRoad or any RoadPSD
    band: tuple[float, float]  # [Hz]
    frequency_points: np.ndarray  # (n,) points of the converged grid of each speed
    variance: np.ndarray  # [N^2] (n, 2)
    grid_change: float  # largest relative change of the RMS at the last grid doubling
    valid: np.ndarray  # bool (n,) stable and off the ground: the RMS means something
    warnings: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()  # facts worth stating that are no fault (the road band)
    _cache: DerivedCache = field(
        default_factory=DerivedCache, init=False, repr=False, compare=False
    )

    @property
    def freq(self) -> np.ndarray:
        """[Hz] (f,) uniform grid over the band, the finest that any speed converged on."""
        return self._cache.get(
            "freq", lambda: np.linspace(*self.band, int(self.frequency_points.max()))
        )

    @property
    def h_axle(self) -> np.ndarray:
        """[N/m] (n, f, 2 out, 2 in) FRF per road input."""
        return self._cache.get("h_axle", lambda: frf(self.linear, self.freq))

    @property
    def h(self) -> np.ndarray:
        """[N/m] (n, f, 2) FRF to the front road, the wheelbase delay applied.

        With unequal tyre contact lengths the per-axle filter gains are applied here
        (:func:`contact_gains`); with equal ones the filter is in :attr:`road` instead.
        """
        return self._cache.get("h", self._h)

    def _h(self) -> np.ndarray:
        gains = contact_gains(self.linear, self.freq)
        h_axle = self.h_axle if gains is None else self.h_axle * gains[:, :, None, :]
        return delayed_sum(h_axle, self.freq, self.linear.tau)

    @property
    def road_psd(self) -> np.ndarray:
        """[m^2/Hz] (n, f) temporal road PSD."""
        return self._cache.get("road_psd", lambda: self.road.temporal_psd(self.freq, self.speed))

    @property
    def psd(self) -> np.ndarray:
        """[N^2/Hz] (n, f, 2) contact-load PSD ("inertance" in the seed)."""
        return self._cache.get(
            "psd", lambda: (self.h.real**2 + self.h.imag**2) * self.road_psd[:, :, None]
        )

    @property
    def speed(self) -> np.ndarray:
        """Speeds [m/s] (n,)."""
        return self.linear.speed

    @property
    def speed_kph(self) -> np.ndarray:
        """Speeds [km/h] (n,), for display."""
        return np.asarray(to_kph(self.linear.speed))

    @property
    def rms(self) -> np.ndarray:
        """Contact-load RMS per speed and axle [N] (n, 2); NaN where not ``valid``."""
        return np.where(self.valid[:, None], np.sqrt(self.variance), np.nan)

    @property
    def rms_share(self) -> np.ndarray:
        """RMS over the mean contact load at that speed [-] (n, 2)."""
        return self.rms / self.linear.sweep.contact_load

    @property
    def lift_off_risk(self) -> np.ndarray:
        """bool (n, 2): the RMS exceeds a third of the mean contact load."""
        with np.errstate(invalid="ignore"):
            return self.rms_share > LIFT_OFF_SHARE

    @property
    def motion_variance(self) -> np.ndarray:
        """[m^2, (m/s)^2] (n, 8) variance of ``linear.MOTION_OUTPUTS`` on ``freq`` (kept)."""
        return self._cache.get(
            "motion_variance",
            lambda: motion_variance(self.linear, self.speed, self.road, self.freq),
        )

    def _motion_rms(self, first: int) -> np.ndarray:
        rms = np.sqrt(self.motion_variance[:, first : first + 2])
        return np.where(self.valid[:, None], rms, np.nan)

    @property
    def travel_rms(self) -> np.ndarray:
        """RMS wheel travel about the quasi-static point [m] (n, 2); NaN where not ``valid``."""
        return self._motion_rms(0)

    @property
    def travel_velocity_rms(self) -> np.ndarray:
        """RMS wheel travel velocity [m/s] (n, 2); NaN where not ``valid``."""
        return self._motion_rms(2)

    @property
    def tyre_deflection_rms(self) -> np.ndarray:
        """RMS tyre deflection about the quasi-static point [m] (n, 2); NaN where not ``valid``."""
        return self._motion_rms(4)

    @property
    def liftoff_probability(self) -> np.ndarray:
        """P(a Gaussian contact load of this RMS is negative) [-] (n, 2); NaN where not valid."""
        p = liftoff_probability(self.variance, self.linear.sweep.contact_load)
        return np.where(self.valid[:, None], p, np.nan)

    @property
    def bump_stop_probability(self) -> np.ndarray:
        """P(wheel travel beyond the first bump-stop contact) [-] (n, 2); NaN where not valid.

        The travel is Gaussian about the quasi-static travel with the RMS :attr:`travel_rms`.
        """
        sw = self.linear.sweep
        gap = np.array([sw.car.front.bump_stop_gap, sw.car.rear.bump_stop_gap])
        sigma = np.sqrt(self.motion_variance[:, :2])
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.where(sigma > 0, (gap - sw.wheel_travel) / np.where(sigma > 0, sigma, 1), 0.0)
        z = np.where(sigma > 0, z, np.where(sw.wheel_travel >= gap, -np.inf, np.inf))
        return np.where(self.valid[:, None], normal_cdf(-z), np.nan)

    def to_dataframe(self):
        """Per speed: validity, contact-load RMS [N] and RMS share (pandas, imported lazily)."""
        from aeroride.core.frames import pandas

        pd = pandas()

        cols = {"speed_kph": self.speed_kph, "valid": self.valid}
        for i, ax in enumerate(AXLES):
            cols[f"contact_load_rms_{ax}_N"] = self.rms[:, i]
            cols[f"rms_share_{ax}"] = self.rms_share[:, i]
        return pd.DataFrame(cols)


def _psd(lin, speed, road, freq, h_axle):
    """Contact-load PSD (n, f, 2) at the grid ``freq``; InputError if the road's is not finite."""
    gains = contact_gains(lin, freq)
    if gains is not None:
        h_axle = h_axle * gains[:, :, None, :]
    h = delayed_sum(h_axle, freq, lin.tau)
    return (h.real**2 + h.imag**2) * road_psd(road, freq, speed)[:, :, None]


def road_psd(road, freq, speed) -> np.ndarray:
    """The road's temporal PSD (n, f) [m^2/Hz], checked: InputError if not finite and >= 0."""
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        g = np.asarray(road.temporal_psd(freq, speed), dtype=float)
    if g.shape != (speed.size, freq.size) or not np.all(np.isfinite(g) & (g >= 0)):
        raise InputError(
            f"the road {getattr(road, 'name', '')!r} gives no finite, non-negative PSD of shape "
            f"(speeds, frequencies) between {freq[0]:g} and {freq[-1]:g} Hz (level "
            f"{road.level:g} m^3, waviness {road.waviness:g}): check the road or narrow the band"
        )
    return g


def _check_road(road, freq, speed) -> None:
    """InputError (:func:`road_psd`'s) unless the road's PSD is finite and >= 0 on the grid.

    A power-law :class:`Road` is checked through its exact factors ``scale[i] * shape[k]``
    (:func:`aeroride.core._kernel.road_factors`, what the kernel integrates), without the
    power of every speed-frequency pair; any doubt, and any other road, takes the full check.
    """
    if type(road) is Road:
        from aeroride.core._kernel import road_factors

        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            scale, shape = road_factors(road, freq, speed)
            top = scale.max(initial=0.0) * shape.max(initial=0.0)
        if np.isfinite(top) and scale.min(initial=0.0) >= 0 and shape.min(initial=0.0) >= 0:
            return
    road_psd(road, freq, speed)


def _psd_sums(lin, speed, road, freq: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Sums over frequency of the contact-load PSD, one per label: (n, 2, n_labels).

    ``labels`` (f, n_labels) are 0/1 weights of each point. The FRF is evaluated in blocks of
    frequencies so that no more than ``MAX_SPECTRUM_VALUES`` speed-frequency pairs are held at
    once: the memory stays bounded whatever the grid.
    """
    from aeroride.core._kernel import variance_sums  # the fused kernel (numba when installed)

    n = speed.size
    block = max(64, MAX_SPECTRUM_VALUES // max(n, 1))
    out = np.zeros((n, 2, labels.shape[1]))
    # unequal contact lengths: per-axle gains, which the fused kernel does not take
    backend = None if contact_gains(lin, freq[:1]) is None else "numpy"
    for start in range(0, freq.size, block):
        f = freq[start : start + block]
        w = labels[start : start + block].T
        out += variance_sums(lin, road, f, w, backend=backend).transpose(0, 2, 1)
    return out


def _simpson(ends, odd, even, h):
    """Composite Simpson's rule from the sums of the end, odd and even interior points."""
    return (ends + 4.0 * odd + 2.0 * even) * h / 3.0


def start_points(lin: LinearModel, band: tuple[float, float], floor: int = 129) -> np.ndarray:
    """Points of the first uniform grid over ``band`` for each speed (2**k + 1), from the physics.

    Four points per period of the wheelbase-delay ripple ``exp(-j*w*tau)`` (period 1/tau in Hz)
    and two across the half-power bandwidth ``|Re(lambda)|/pi`` of the sharpest oscillatory mode
    in the band, so that the doubling check compares grids that already resolve the integrand
    (and cannot be fooled by aliasing). Low speeds, with their long delay, need the finest grids.
    A mode without damping needs infinitely many: its count is clipped at 2**62 + 1.
    """
    f_lo, f_hi = band
    with np.errstate(divide="ignore"):
        df = np.where(np.isfinite(lin.tau), 1.0 / (4.0 * lin.tau), np.inf)
    lam = lin.eig[0]
    fd = lam.imag / (2 * np.pi)
    # roots not in the right half plane (as the stability check counts them), in the band
    stable = lam.real <= UNSTABLE_TOL * np.maximum(np.abs(lam), 1.0)
    sharp = stable & (fd >= f_lo) & (fd <= f_hi)
    width = np.where(sharp, np.maximum(-lam.real, 0.0), np.inf).min(axis=1) / (2 * np.pi)
    df = np.minimum(df, width)
    with np.errstate(divide="ignore", invalid="ignore"):
        n = np.where(np.isfinite(df), np.ceil((f_hi - f_lo) / df) + 1, floor)
    n = np.clip(n, floor, 2.0**62)
    return (2 ** np.ceil(np.log2(n - 1))).astype(np.int64) + 1


def _undamped(car, name: str) -> str:
    """Which axles without dampers or tyre damping leave the mode ``name`` undamped ('' if none)."""
    bare = [
        ax
        for ax, axle in zip(AXLES, (car.front, car.rear), strict=True)
        if axle_damping(axle) == 0 and axle.tyre_damping == 0
    ]
    if name.endswith("wheel hop"):
        bare = [ax for ax in bare if name.startswith(ax)]
    elif len(bare) < 2:
        return ""
    return " and ".join(bare)


def _grid_limit_error(lin, md: ModesResult, band, k: int, points: int, max_points: int):
    """The error for a first grid beyond ``max_points`` at speed index k: why, and what to do."""
    f_lo, f_hi = band
    v = to_kph(float(lin.speed[k]))
    in_band = (md.damped_frequency[k] >= f_lo) & (md.damped_frequency[k] <= f_hi)
    width = np.where(in_band, np.maximum(md.damping_ratio[k], 0.0) * md.frequency[k], np.inf)
    j = int(np.argmin(width))
    tau = float(lin.tau[k])
    delay_points = (f_hi - f_lo) * 4.0 * tau if np.isfinite(tau) else 0.0
    mode_points = (f_hi - f_lo) / width[j] if width[j] > 0 else np.inf
    if not (mode_points >= delay_points and np.isfinite(width[j])):
        return LimitError(
            f"the contact-load RMS at {v:.0f} km/h needs {points} frequency points over "
            f"{f_lo:g}-{f_hi:g} Hz (the wheelbase delay of {tau:.3g} s ripples the spectrum "
            f"every {1 / tau:.3g} Hz), more than the {max_points} allowed (max_points): narrow "
            "the band, leave the lowest speeds out, or raise max_points"
        )
    name, zeta, fn = md.names[j], float(md.damping_ratio[k, j]), float(md.frequency[k, j])
    bare = _undamped(lin.sweep.car, name)
    if zeta < NO_DAMPING or bare:
        cause = f"no dampers and no tyre damping on the {bare} axle" if bare else "in effect none"
        return PhysicsError(
            f"at {v:.0f} km/h the car has no damping of its {name} mode ({fn:.1f} Hz, damping "
            f"ratio {zeta:.1e}; {cause}): its contact-load resonance is all but unbounded and "
            "the RMS cannot be integrated; give the car dampers (damper_rate) or tyre damping"
        )
    return LimitError(
        f"the contact-load RMS at {v:.0f} km/h needs {points} frequency points over "
        f"{f_lo:g}-{f_hi:g} Hz (the {name} mode at {fn:.1f} Hz has a damping ratio of only "
        f"{zeta:.2g}), more than the {max_points} allowed (max_points): give that mode more "
        "damping, narrow the band, or raise max_points"
    )


@lru_cache(maxsize=32)
def _first_labels(size: int) -> np.ndarray:
    """0/1 weights (size, 4) of the end, odd, even and every-fourth (from 2) points of a grid,
    laid out so that a block of rows transposed is contiguous; kept per size (not to be
    written to: the compiled kernel takes it as it is, a read-only array would be another
    signature to compile)."""
    idx = np.arange(size)
    end = (idx == 0) | (idx == size - 1)
    rows = np.stack([end, idx % 2 == 1, (idx % 2 == 0) & ~end, idx % 4 == 2]).astype(float)
    return rows.T


def _converged_variance(lin, speed, road, band, rtol, valid, n0, max_points):
    """The grid-doubling loop on the rows of ``lin``: (variance (n, 2), points, change).

    Only the sums of the PSD over the end, odd and even points of the current grid are kept: a
    doubling evaluates the new midpoints, which become the odd points, and the old interior
    points become the even ones (Simpson's rule needs nothing else).
    """
    f_lo, f_hi = band
    # the first check compares the first grid with its doubling: both come from one evaluation
    # on the doubled grid (the first grid is its even points)
    size = 2 * n0 - 1
    freq = np.linspace(f_lo, f_hi, size)
    _check_road(road, freq, speed)  # a bad road fails here, in the project's words
    sums = _psd_sums(lin, speed, road, freq, _first_labels(size))
    ends, odd, even, odd_coarse = (sums[..., i] for i in range(4))
    h = (f_hi - f_lo) / (size - 1)
    var = _simpson(ends, odd_coarse, even - odd_coarse, 2.0 * h)
    first = True
    while True:
        if not first:
            # double the grid: the FRF and PSD are computed at the new midpoints only
            mid = np.linspace(f_lo + 0.5 * h, f_hi - 0.5 * h, size - 1)
            odd, even = _psd_sums(lin, speed, road, mid, np.ones((mid.size, 1)))[..., 0], odd + even
            size, h = 2 * size - 1, 0.5 * h
        first = False
        prev, var = var, _simpson(ends, odd, even, h)
        rms0, rms1 = np.sqrt(prev), np.sqrt(var)
        with np.errstate(invalid="ignore", divide="ignore"):
            rel = np.where(rms1 > 0, np.abs(rms1 - rms0) / np.where(rms1 > 0, rms1, 1), 0.0)
        rel = np.where(valid[:, None], rel, 0.0)
        change = float(rel.max())
        if change < rtol:
            return var, size, change
        if size >= max_points:
            k = int(np.unravel_index(np.argmax(rel), rel.shape)[0])
            raise ConvergenceError(
                f"contact-load RMS not converged on {size} frequency points: it still "
                f"changes by {change:.2%} at {to_kph(speed[k]):.1f} km/h; raise max_points "
                "or rtol"
            )


def _warnings(md: ModesResult, lin: LinearModel, var, valid) -> tuple[str, ...]:
    warnings = []
    sweep = lin.sweep
    for axle_name, axle in zip(AXLES, (sweep.car.front, sweep.car.rear), strict=True):
        if axle_damping(axle) == 0 and axle.tyre_damping == 0:
            warnings.append(
                f"the {axle_name} axle has no dampers and no tyre damping: its wheel hop is "
                "damped by nothing but the aero coupling, if at all"
            )
    if md.unstable.any():
        warnings.append(
            "UNSTABLE linear model (a root in the right half plane: aero stiffness or negative "
            f"aero damping beats the suspension, the onset of porpoising) at "
            f"{', '.join(f'{v:.0f}' for v in md.unstable_kph)} km/h: no RMS is reported there"
        )
    prob = np.where(valid[:, None], liftoff_probability(var, sweep.contact_load), 0.0)
    warnings.extend(liftoff_warnings(sweep.speed_kph, prob))
    return tuple(warnings)


def liftoff_warnings(
    speed_kph, probability, what: str = "tangent model", names: tuple[str, ...] = AXLES
) -> list[str]:
    """One warning per axle (or per name of ``names``, one per column of ``probability``: the
    full car's corners) whose tyre lift-off probability exceeds ``LIFT_OFF_WARNING``.

    Names the speed range and the largest probability; a Gaussian load with its RMS at a third of
    the mean is negative only 0.13 % of the time, so a moderate RMS is no warning.
    """
    out = []
    for i, ax in enumerate(names):
        p = np.nan_to_num(probability[:, i])
        risky = p > LIFT_OFF_WARNING
        if risky.any():
            v = np.asarray(speed_kph)[risky]
            k = int(np.argmax(p))
            out.append(
                f"{ax} tyre lift-off probability above {LIFT_OFF_WARNING:.0%} at "
                f"{speed_span(v)} ({what}; up to {p[k]:.1%} at {speed_kph[k]:.0f} km/h): a "
                "tyre cannot pull, so the linear contact load is approximate there"
            )
    return out


ROAD_EXPECTED = (
    "a road with temporal_psd(freq, speed), name, level and waviness (aeroride.iso8608('C'), "
    "aeroride.profile_psd(distance, elevation) or aeroride.Road(level, waviness))"
)


def road_argument(road, where: str):
    """``road`` if it is a RoadPSD, else :func:`aeroride.core.checks.instance`'s InputError.

    The package's own roads pass on their type: ``isinstance`` against the runtime-checkable
    protocol inspects its members (about 20-60 us, several times per analysis).
    """
    if type(road) in (Road, EnvelopedRoad, MeasuredRoad):
        return road
    return checks.instance(road, RoadPSD, where, ROAD_EXPECTED)


def _points_argument(value, name: str, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise InputError(f"response(): {name} must be an int, got {type(value).__name__}")
    if not low <= value <= high:
        raise LimitError(f"response(): {name} = {value}: expected {low} to {high} frequency points")
    return int(value)


def response(
    lin: LinearModel,
    road: RoadPSD,
    *,
    band: tuple[float, float] = DEFAULT_BAND,
    rtol: float = DEFAULT_RTOL,
    first_points: int | None = None,
    max_points: int = MAX_FREQUENCY_POINTS,
) -> ResponseResult:
    """Contact-load PSD and RMS at each speed on a frequency grid checked to converge.

    The uniform grid over ``band`` starts at :func:`start_points` (or ``first_points``) and is
    doubled until the RMS of every speed and axle changes by less than ``rtol`` (0.1 % by
    default); the finer grid is kept. The first grid covers the valid (stable, off the ground)
    moving speeds; the PSD is zero at rest.

    Parameters
    ----------
    lin : LinearModel
    road : RoadPSD
        The road: :func:`aeroride.iso8608`, :func:`aeroride.profile_psd` or any object with
        ``temporal_psd(freq, speed)``, ``name``, ``level`` and ``waviness``. With tyre contact
        lengths on the car it is seen through them: equal lengths wrap it in an
        :class:`~aeroride.core.road.EnvelopedRoad` (the result's ``road``), unequal ones apply
        :func:`contact_gains` per axle.
    band : (float, float)
        Frequency band [Hz], 0 < low < high, finite.
    rtol : float
        Relative RMS change at a doubling below which the grid has converged, 0 < rtol < 1.
    first_points : int, optional
        Points of the first grid, instead of :func:`start_points`.
    max_points : int
        Most frequency points per grid (default ``conventions.MAX_FREQUENCY_POINTS``,
        2**18 + 1; at most ``FREQUENCY_POINTS_CEILING``). Memory does not grow with it.

    Returns
    -------
    ResponseResult
        With ``notes``: where the band asks the road for wavelengths outside ISO 8608's range
        (:func:`road_band_notes`), a fact of every default run rather than a warning.

    Raises
    ------
    InputError
        If an argument has the wrong type or value.
    LimitError
        If the first grid would need more than ``max_points`` points (names the speed and why).
    PhysicsError
        If a mode of a valid moving speed has no damping (its RMS is unbounded).
    ConvergenceError
        If ``max_points`` is reached first (names the speed with the largest change).
    """
    checks.instance(
        lin, LinearModel, "response()", "a LinearModel", "from aeroride.linearise(sweep)"
    )
    road_argument(road, "response()")
    band = checks.band(band, "response()", BAND_LIMITS)
    rtol = checks.finite_number(rtol, "response()", "rtol", low=0.0, high=1.0)
    max_points = _points_argument(max_points, "max_points", 5, FREQUENCY_POINTS_CEILING)
    road = enveloped_road(road, lin)
    md = modes(lin)
    valid = ~md.unstable & ~lin.sweep.grounded_from_contact
    speed = lin.speed
    if first_points is None:
        # one grid for all speeds (vectorised over them): the finest any speed needs to start with
        need = start_points(lin, band)
        rows = np.flatnonzero(valid & (speed > 0))
        k = int(rows[np.argmax(need[rows])]) if rows.size else 0
        n0 = int(need[k]) if rows.size else 129
        if 2 * n0 - 1 > max_points:
            raise _grid_limit_error(lin, md, band, k, 2 * n0 - 1, max_points)
    else:
        n0 = _points_argument(first_points, "first_points", 3, (max_points + 1) // 2)
    var, npts, change = _converged_variance(lin, speed, road, band, rtol, valid, n0, max_points)
    return ResponseResult(
        linear=lin,
        modes=md,
        road=road,
        band=band,
        frequency_points=np.full(speed.size, npts),
        variance=var,
        grid_change=change,
        valid=valid,
        warnings=_warnings(md, lin, var, valid),
        notes=road_band_notes(lin, band),
    )


def road_band_notes(lin: LinearModel, band: tuple[float, float]) -> tuple[str, ...]:
    """Where the band asks the road for wavelengths outside ISO 8608's range, in km/h (0 or 1).

    A note, not a warning: the seed's band (0.1-60 Hz) on its speeds (to 230 km/h) leaves the
    range at both ends on every run (shorter than 0.35 m below 76 km/h, longer than 91 m above
    33 km/h), where the PSD is the power law extrapolated.
    """
    from aeroride.core.enveloping import road_band_check

    moving = lin.speed > 0
    if not moving.any():
        return ()
    chk = road_band_check(band[0], band[1], lin.speed[moving])
    n0, n1 = chk.n_range
    v = np.asarray(to_kph(chk.speed))
    parts = []
    if chk.too_short.any():
        k = np.flatnonzero(chk.too_short)
        lf, lr = _contact_lengths(lin)
        tyre = (
            f"the tyre contact filter ({lf * 1e3:.0f}/{lr * 1e3:.0f} mm) attenuates them"
            if lf or lr
            else "a point-contact tyre takes them in full (front/rear.tyre_contact_length)"
        )
        parts.append(
            f"shorter than {1 / n1:.2g} m at {v[k[0]]:.0f}-{v[k[-1]]:.0f} km/h (above "
            f"{chk.f_valid_high[k[0]]:.3g} Hz at {v[k[0]]:.0f} km/h; {tyre})"
        )
    if chk.too_long.any():
        k = np.flatnonzero(chk.too_long)
        parts.append(
            f"longer than {1 / n0:.3g} m at {v[k[0]]:.0f}-{v[k[-1]]:.0f} km/h (below "
            f"{chk.f_valid_low[k[-1]]:.3g} Hz at {v[k[-1]]:.0f} km/h)"
        )
    if not parts:
        return ()
    return (
        f"the band {band[0]:g}-{band[1]:g} Hz asks the road for wavelengths outside ISO 8608's "
        f"range ({n0:g}-{n1:g} cycle/m), where its PSD is the power law extrapolated: "
        + "; ".join(parts),
    )
