"""Gaussian statistical (equivalent) linearisation kernels.

A non-linear element ``F(x)`` driven by a Gaussian ``X ~ N(mu, sigma^2)`` is replaced by the
linear element that minimises the mean-square error ``E[(F(X) - F_mean - k*(X - mu))^2]``:

    k_eq = E[F'(X)] = Cov(F(X), X) / sigma^2          (Price's theorem / Stein's lemma)
    F_mean = E[F(X)]                                    (the mean-force shift)

(Roberts & Spanos, *Random Vibration and Statistical Linearization*, Wiley 1990, ch. 5).
As ``sigma -> 0`` both tend to the tangent linearisation at ``mu`` (at a kink, the mean of the
two one-sided slopes).

The curves handled in closed form are continuous piecewise polynomials of degree <= 3
(:class:`PiecewisePolynomial`): linear pieces (knee dampers, dyno tables, bilinear springs) and
monotone cubic (PCHIP) tables (bump stops). Each piece contributes truncated Gaussian moments
``E[(X - a)^j 1{l < X < u}]``, j <= 3, so the expectations are exact. Any other callable can be
integrated by Gauss-Hermite quadrature (:func:`gauss_hermite`).

Everything is vectorised: ``mu`` and ``sigma`` broadcast together (one entry per speed, say) and
the result has their broadcast shape. See ``docs/dampers-and-equivalent-linearisation.md``.

Where numba is in use (:func:`aeroride.core._kernel.backend_in_use`), the Gaussian moments of
the piecewise curves, the axles' damper sums, the equal-variance tyre and the mean-state Newton
iteration of the equivalent analysis run compiled (imported and compiled on first use,
``cache=True``): the same recursions one value at a time, equal to the numpy routes to rounding
(``tests/core/test_equivalent_compiled.py``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from math import comb
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from aeroride.core.conventions import to_kph
from aeroride.errors import ConvergenceError, InputError


def ndtr(x):
    """The standard normal CDF (scipy.special.ndtr), imported on first use: scipy.special costs
    a command line that never linearises 0.2 s of start-up."""
    from scipy.special import ndtr as _ndtr

    return _ndtr(x)


if TYPE_CHECKING:  # the car's elements hold damper curves built on this module
    from aeroride.core.car import Axle, SpringElement

_SQRT2PI = float(np.sqrt(2.0 * np.pi))
_DEGREE = 3  # highest polynomial degree of a piece
_MAX_GH_ORDER = 300  # numpy's hermegauss weights overflow beyond about 360 nodes


class GaussianLinearisation(NamedTuple):
    """Equivalent (statistically linearised) element."""

    mean: np.ndarray  # [N] E[F(X)]: mean force
    rate: np.ndarray  # [N/unit of X] E[F'(X)]: equivalent rate


def _phi(z: np.ndarray) -> np.ndarray:
    return np.exp(-0.5 * z * z) / _SQRT2PI


def _standardise(bound: np.ndarray, mu: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """``(bound - mu) / sigma`` with its sigma -> 0 limit (+-inf, or 0 at bound == mu)."""
    d = bound - mu
    pos = sigma > 0.0
    z = d / np.where(pos, sigma, 1.0)
    limit = np.where(d > 0.0, np.inf, np.where(d < 0.0, -np.inf, 0.0))
    return np.where(pos, z, limit)


def _as_mu_sigma(mu, sigma) -> tuple[np.ndarray, np.ndarray]:
    mu = np.asarray(mu, dtype=float)
    sigma = np.asarray(sigma, dtype=float)
    if mu.shape != sigma.shape:
        if mu.ndim == 0:
            mu = np.full(sigma.shape, mu)
        elif sigma.ndim == 0:
            sigma = np.full(mu.shape, sigma)
        else:
            mu, sigma = np.broadcast_arrays(mu, sigma)
    if not (np.isfinite(mu).all() and np.isfinite(sigma).all()):
        raise InputError("Gaussian linearisation: mean and standard deviation must be finite")
    if (sigma < 0.0).any():
        raise InputError("Gaussian linearisation: the standard deviation must not be negative")
    return mu, sigma


def partial_moments(lo, hi, anchor, mu, sigma, order: int = _DEGREE) -> list[np.ndarray]:
    """Truncated Gaussian moments ``M_j = E[(X - anchor)^j 1{lo < X < hi}]``, j = 0..order.

    Parameters
    ----------
    lo, hi : array
        Interval bounds [unit of X]; may be -inf / +inf.
    anchor : array
        Centre of the powers [unit of X] (finite).
    mu, sigma : array
        Mean and standard deviation of X [unit of X]; sigma may be 0.

    Notes
    -----
    With ``Y = X - anchor``, ``m = mu - anchor`` and ``p`` the density of Y, integration by parts
    of ``y^(j-1) (y - m) p(y) = -sigma^2 y^(j-1) p'(y)`` gives the recursion
    ``M_j = m M_(j-1) + (j-1) sigma^2 M_(j-2) - sigma^2 [y^(j-1) p(y)]_lo^hi``, with
    ``M_0 = Phi(z_hi) - Phi(z_lo)``. ``sigma^2 p = sigma phi(z)`` vanishes as sigma -> 0.
    """
    zl, zh = _standardise(lo, mu, sigma), _standardise(hi, mu, sigma)
    m = mu - anchor
    yl = np.where(np.isfinite(lo), lo - anchor, 0.0)
    yh = np.where(np.isfinite(hi), hi - anchor, 0.0)
    pl, ph = sigma * _phi(zl), sigma * _phi(zh)
    moments = [ndtr(zh) - ndtr(zl)]
    if order >= 1:
        moments.append(m * moments[0] - (ph - pl))
    for j in range(2, order + 1):
        boundary = yh ** (j - 1) * ph - yl ** (j - 1) * pl
        moments.append(m * moments[j - 1] + (j - 1) * sigma**2 * moments[j - 2] - boundary)
    return moments


def _points(x, y, least: int) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.ndim != 1 or x.shape != y.shape or x.size < least:
        raise InputError(f"piecewise curve: x and y need one length, at least {least}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise InputError("piecewise curve: points must be finite")
    if np.any(np.diff(x) <= 0.0):
        raise InputError("piecewise curve: x must increase strictly")
    return x, y


@dataclass(frozen=True)
class PiecewisePolynomial:
    """A continuous piecewise polynomial (degree <= 3) on the whole real line.

    ``n`` strictly increasing breaks split the line into ``n + 1`` pieces:
    ``(-inf, b_0), [b_0, b_1), ..., [b_(n-1), inf)``. Piece 0 is a polynomial in ``x - b_0``,
    piece i >= 1 a polynomial in ``x - b_(i-1)`` (its left break), coefficients in ascending
    powers. Build one with :meth:`linear` or :meth:`pchip` rather than by hand.
    """

    breaks: tuple[float, ...]  # [unit of x] strictly increasing, at least one
    coeffs: tuple[tuple[float, ...], ...]  # per piece, ascending powers of (x - anchor)
    _b: np.ndarray = field(init=False, repr=False, compare=False)
    _c: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        b = np.asarray(self.breaks, dtype=float)
        if b.ndim != 1 or b.size < 1 or not np.all(np.isfinite(b)):
            raise InputError("piecewise curve: needs at least one finite break")
        if np.any(np.diff(b) <= 0.0):
            raise InputError("piecewise curve: breaks must increase strictly")
        if len(self.coeffs) != b.size + 1 or any(len(c) > _DEGREE + 1 for c in self.coeffs):
            raise InputError("piecewise curve: needs one polynomial (degree <= 3) per piece")
        c = np.zeros((b.size + 1, _DEGREE + 1))
        for i, ci in enumerate(self.coeffs):
            c[i, : len(ci)] = ci
        if not np.all(np.isfinite(c)):
            raise InputError("piecewise curve: coefficients must be finite")
        object.__setattr__(self, "_b", b)
        object.__setattr__(self, "_c", c)
        self._check_continuity()

    # --- construction -----------------------------------------------------------------------
    @classmethod
    def linear(cls, x, y, slope_below: float, slope_above: float) -> PiecewisePolynomial:
        """Linear interpolation of points (x, y), extended with the given end slopes."""
        x, y = _points(x, y, 1)
        inner = np.diff(y) / np.diff(x)
        coeffs = [(y[0], slope_below)]
        coeffs += [(y[i], inner[i]) for i in range(x.size - 1)]
        coeffs.append((y[-1], slope_above))
        return cls(tuple(x), tuple(tuple(float(v) for v in c) for c in coeffs))

    @classmethod
    def pchip(cls, x, y, slope_below: float | None = None, slope_above: float | None = None):
        """Monotone cubic (PCHIP, Fritsch-Carlson) through (x, y), extended linearly.

        Beyond the ends the curve continues with ``slope_below`` / ``slope_above``; None takes
        the PCHIP end tangent (continuous rate there).
        """
        from aeroride.core.elements import PiecewiseCubic  # scipy's PCHIP, bit for bit

        x, y = _points(x, y, 2)
        p = PiecewiseCubic.pchip(x, y)
        dp = p.derivative()
        lo = float(dp(x[0])) if slope_below is None else slope_below
        hi = float(dp(x[-1])) if slope_above is None else slope_above
        inner = [tuple(float(v) for v in p.c[::-1, i]) for i in range(x.size - 1)]
        y0, y1 = float(p(x[0])), float(p(x[-1]))
        return cls(tuple(x), ((y0, lo), *inner, (y1, hi)))

    # --- transformations --------------------------------------------------------------------
    def scaled(self, x_scale: float, y_scale: float) -> PiecewisePolynomial:
        """The curve ``G(s) = y_scale * F(x_scale * s)`` (x_scale > 0)."""
        powers = x_scale ** np.arange(_DEGREE + 1)
        c = y_scale * self._c * powers
        return PiecewisePolynomial(tuple(self._b / x_scale), tuple(map(tuple, c)))

    def shifted(self, dx: float) -> PiecewisePolynomial:
        """The curve ``G(x) = F(x - dx)``."""
        return PiecewisePolynomial(tuple(self._b + dx), self.coeffs)

    def plus_linear(self, rate: float) -> PiecewisePolynomial:
        """The curve ``G(x) = F(x) + rate * x``."""
        c = self._c.copy()
        c[:, 0] += rate * self._anchors()
        c[:, 1] += rate
        return PiecewisePolynomial(self.breaks, tuple(map(tuple, c)))

    @classmethod
    def join(cls, left: PiecewisePolynomial, right: PiecewisePolynomial, at: float = 0.0):
        """The curve equal to ``left`` below ``at`` and to ``right`` above it (continuous at it).

        Used for dampers whose bump side and rebound side come from different curves.
        """
        lb, rb = left._b, right._b
        breaks = np.concatenate([lb[lb < at], [at], rb[rb > at]])
        lower = np.concatenate([[-np.inf], breaks])
        upper = np.concatenate([breaks, [np.inf]])
        anchors = np.concatenate([breaks[:1], breaks])
        coeffs = []
        for lo, hi, a in zip(lower, upper, anchors, strict=True):
            src = left if hi <= at else right
            inside = hi - 1.0 if np.isinf(lo) else (lo + 1.0 if np.isinf(hi) else 0.5 * (lo + hi))
            piece = int(np.searchsorted(src._b, inside, side="right"))
            coeffs.append(tuple(_taylor_shift(src._c[piece], a - src._anchors()[piece])))
        return cls(tuple(breaks), tuple(coeffs))

    @property
    def coefficients(self) -> np.ndarray:
        """Copy of the coefficients, shape (n_pieces, 4), ascending powers of (x - anchor)."""
        return self._c.copy()

    # --- evaluation -------------------------------------------------------------------------
    def _anchors(self) -> np.ndarray:
        return np.concatenate([self._b[:1], self._b])

    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return np.concatenate([[-np.inf], self._b]), np.concatenate([self._b, [np.inf]])

    def _piece_value(self, piece: np.ndarray, x: np.ndarray, deriv: int) -> np.ndarray:
        t = x - self._anchors()[piece]
        c = self._c[piece]
        out = np.zeros_like(t)
        for j in range(_DEGREE, deriv - 1, -1):
            factor = 1.0 if deriv == 0 else float(j)
            out = out * t + factor * c[..., j]
        return out

    def value(self, x) -> np.ndarray:
        """F(x), vectorised [unit of F]."""
        x = np.asarray(x, dtype=float)
        return self._piece_value(np.searchsorted(self._b, x, side="right"), x, 0)

    def slope(self, x) -> np.ndarray:
        """F'(x), vectorised; at a break the mean of the two one-sided slopes."""
        x = np.asarray(x, dtype=float)
        right = self._piece_value(np.searchsorted(self._b, x, side="right"), x, 1)
        left = self._piece_value(np.searchsorted(self._b, x, side="left"), x, 1)
        return 0.5 * (left + right)

    def integral(self, lo: float, hi: float) -> float:
        """Exact integral of F from lo to hi (finite) [unit of F * unit of x]."""
        if hi < lo:
            return -self.integral(hi, lo)
        lower, upper = self._bounds()
        a = self._anchors()
        j = np.arange(_DEGREE + 1)
        left = np.clip(lower, lo, hi) - a
        right = np.clip(upper, lo, hi) - a
        prim = self._c / (j + 1)
        return float(np.sum(prim * (right[:, None] ** (j + 1) - left[:, None] ** (j + 1))))

    def gaussian(self, mu, sigma) -> GaussianLinearisation:
        """E[F(X)] and E[F'(X)] for X ~ N(mu, sigma^2), exact (vectorised over mu, sigma)."""
        mu, sigma = _as_mu_sigma(mu, sigma)
        return self._gaussian(mu, sigma)

    def _gaussian(self, mu: np.ndarray, sigma: np.ndarray) -> GaussianLinearisation:
        """:meth:`gaussian` of checked, broadcast arrays (compiled with numba, else numpy)."""
        compiled = _compiled_gaussian()
        if compiled is None:
            return self._gaussian_numpy(mu, sigma)
        mu_b, sigma_b = np.broadcast_arrays(mu, sigma)
        mean = np.empty(mu_b.shape)
        rate = np.empty(mu_b.shape)
        compiled(
            self._b,
            self._c,
            np.ascontiguousarray(mu_b, dtype=float).reshape(-1),
            np.ascontiguousarray(sigma_b, dtype=float).reshape(-1),
            mean.reshape(-1),
            rate.reshape(-1),
        )
        return GaussianLinearisation(mean, rate)

    def _gaussian_numpy(self, mu: np.ndarray, sigma: np.ndarray) -> GaussianLinearisation:
        """:meth:`_gaussian` in numpy (the compiled loop's reference)."""
        m = np.stack(self._moments(mu[..., None], sigma[..., None]))  # (4, ..., pieces)
        c = self._c
        mean = np.einsum("j...p,pj->...", m, c)
        rate = np.einsum("j...p,pj->...", m[:-1], c[:, 1:] * np.arange(1.0, _DEGREE + 1))
        return GaussianLinearisation(mean, rate)

    def _moments(self, mu: np.ndarray, sigma: np.ndarray) -> list[np.ndarray]:
        """:func:`partial_moments` of every piece, each break's Gaussian terms computed once
        (a break is the upper bound of one piece and the lower bound of the next)."""
        b = self._b
        z = _standardise(b, mu, sigma)
        cdf, dens = ndtr(z), sigma * _phi(np.where(np.isfinite(z), z, 0.0)) * np.isfinite(z)
        shape = np.broadcast_shapes((*mu.shape[:-1], 1), (*sigma.shape[:-1], 1))
        zero, one = np.zeros(shape), np.ones(shape)
        c_lo, c_hi = np.concatenate([zero, cdf], -1), np.concatenate([cdf, one], -1)
        p_lo, p_hi = np.concatenate([zero, dens], -1), np.concatenate([dens, zero], -1)
        anchor = self._anchors()
        y_lo = np.concatenate([[0.0], b - anchor[1:]])  # the end pieces' infinite bounds: 0
        y_hi = np.concatenate([b - anchor[:-1], [0.0]])
        m = mu - anchor
        s2 = sigma**2
        moments = [c_hi - c_lo]
        moments.append(m * moments[0] - (p_hi - p_lo))
        for j in range(2, _DEGREE + 1):
            boundary = y_hi ** (j - 1) * p_hi - y_lo ** (j - 1) * p_lo
            moments.append(m * moments[j - 1] + (j - 1) * s2 * moments[j - 2] - boundary)
        return moments

    def _check_continuity(self) -> None:
        b = self._b
        left = self._piece_value(np.arange(b.size), b, 0)
        right = self._c[1:, 0]
        scale = max(1.0, float(np.max(np.abs(self._c[:, 0]))))
        if np.any(np.abs(left - right) > 1e-9 * scale):
            i = int(np.argmax(np.abs(left - right)))
            raise InputError(f"piecewise curve: jumps at x = {b[i]:.6g}; it must be continuous")


def _ndtr_scalar(x: float) -> float:
    """The standard normal CDF as cephes' ndtr computes it (erf near zero, erfc in the tails)."""
    z = x * 0.7071067811865476
    if abs(z) < 0.7071067811865476:
        return 0.5 + 0.5 * math.erf(z)
    y = 0.5 * math.erfc(abs(z))
    return 1.0 - y if z > 0 else y


def _curve_moments(b, c, m0, s):
    """E[F] and E[F'] of the piecewise cubic (breaks ``b``, coefficients ``c`` (pieces, 4))
    over ``N(m0, s^2)``: the recursion of :meth:`PiecewisePolynomial._moments` for one value."""
    nb = b.size
    s2 = s * s
    c_lo, p_lo = 0.0, 0.0
    f_sum, r_sum = 0.0, 0.0
    for piece in range(nb + 1):
        anchor = b[0] if piece == 0 else b[piece - 1]
        if piece < nb:
            d = b[piece] - m0
            if s > 0.0:
                z = d / s
                c_hi = _nb_ndtr(z)
                p_hi = s * math.exp(-0.5 * z * z) / _SQRT2PI
            else:
                c_hi = 1.0 if d > 0.0 else (0.0 if d < 0.0 else 0.5)
                p_hi = 0.0
            y_hi = b[piece] - anchor
        else:
            c_hi, p_hi, y_hi = 1.0, 0.0, 0.0
        y_lo = 0.0 if piece == 0 else b[piece - 1] - anchor
        m = m0 - anchor
        m_0 = c_hi - c_lo
        m_1 = m * m_0 - (p_hi - p_lo)
        m_2 = m * m_1 + s2 * m_0 - (y_hi * p_hi - y_lo * p_lo)
        m_3 = m * m_2 + 2.0 * s2 * m_1 - (y_hi * y_hi * p_hi - y_lo * y_lo * p_lo)
        cp = c[piece]
        f_sum += m_0 * cp[0] + m_1 * cp[1] + m_2 * cp[2] + m_3 * cp[3]
        r_sum += m_0 * cp[1] + 2.0 * m_1 * cp[2] + 3.0 * m_2 * cp[3]
        c_lo, p_lo = c_hi, p_hi
    return f_sum, r_sum


def _gaussian_loops(b, c, mu, sigma, mean, rate):
    """:func:`_curve_moments` of every ``mu[i], sigma[i]`` into ``mean``, ``rate``."""
    for i in range(mu.size):
        mean[i], rate[i] = _nb_curve_moments(b, c, mu[i], sigma[i])


_nb_ndtr = _ndtr_scalar  # the compiled ones once numba compiles
_nb_curve_moments = _curve_moments
_COMPILED: dict = {}


def _compiled_gaussian():
    """The compiled :func:`_gaussian_loops`, or None (no numba, or the numpy backend chosen:
    :func:`aeroride.core._kernel.backend_in_use`); numba imported and compiled on first use."""
    from aeroride.core._kernel import backend_in_use

    if backend_in_use() != "numba":
        return None
    if "gaussian" not in _COMPILED:
        import numba

        jit = numba.njit(cache=True, nogil=True, error_model="numpy")
        g = globals()
        g["_nb_ndtr"] = jit(_ndtr_scalar)
        g["_nb_curve_moments"] = jit(_curve_moments)
        _COMPILED["gaussian"] = jit(_gaussian_loops)
        g["_nb_unclipped"] = jit(_unclipped_rows)
        g["_nb_poly2"] = jit(_poly2)
        g["_nb_aero_point"] = jit(_aero_point)
        g["_nb_aero_mean"] = jit(_aero_mean)
        g["_nb_row_loads"] = jit(_row_loads)
        g["_nb_row_step"] = jit(_row_step)
        _COMPILED["mean"] = jit(_mean_newton_loops)
        _COMPILED["sum"] = jit(_sum_loops)
        _COMPILED["tyre"] = jit(_tyre_rows)
    return _COMPILED["gaussian"]


def _unclipped_rows(target, s, z, rtol):
    """:func:`tyre_unclipped_load` of the flat arrays ``target``, ``s`` from ``z`` (the start's
    ``m/s``), in place of ``z`` (then ``m``), with its stopping rule over all of them. Returns
    False where the numpy route must take over: a step into ``z < 0`` (there ``log psi`` needs
    Mills' ratio, which the compiled code does not carry), or no convergence in 60 steps."""
    n = z.size
    log_r = np.empty(n)
    for i in range(n):
        log_r[i] = math.log(target[i] / (s[i] if s[i] > 0.0 else 1.0))
    for _ in range(60):
        done = True
        for i in range(n):
            if z[i] < 0.0:
                return False
            cdf = _nb_ndtr(z[i])
            psi = z[i] * cdf + math.exp(-0.5 * z[i] * z[i]) / _SQRT2PI
            direct = math.log(psi)
            step = (direct - log_r[i]) / (cdf / math.exp(direct)) if s[i] > 0.0 else 0.0
            z[i] = z[i] - step
            if not abs(step) * s[i] <= rtol * (target[i] + abs(z[i]) * s[i]):
                done = False
        if done:
            for i in range(n):
                z[i] = z[i] * s[i] if s[i] > 0.0 else target[i]
            return True
    return False


def _poly2(c, x, y):
    """Value and gradient of a :class:`aeroride.core.car.Polynomial2` (``c = as_array()``)."""
    value = c[0] + c[1] * x + c[2] * y + c[3] * x**2 + c[4] * y**2 + c[5] * x * y
    return value, c[1] + 2.0 * c[3] * x + c[5] * y, c[2] + 2.0 * c[4] * y + c[5] * x


def _aero_point(cz_c, second, balance, hf, hr, out):
    """``Aero.axle_coefficients`` of polynomial maps at one point, into ``out`` (6,): czf, czr,
    dczf/dhf, dczf/dhr, dczr/dhf, dczr/dhr (``hf``, ``hr``: deviations from the reference)."""
    cz, cz_f, cz_r = _nb_poly2(cz_c, hf, hr)
    v, v_f, v_r = _nb_poly2(second, hf, hr)
    if balance:
        czf, d0, d1 = v * cz, v_f * cz + v * cz_f, v_r * cz + v * cz_r
    else:
        czf, d0, d1 = cz - v, cz_f - v_f, cz_r - v_r
    out[0], out[1], out[2], out[3] = czf, cz - czf, d0, d1
    out[4], out[5] = cz_f - d0, cz_r - d1


def _aero_mean(cz_c, second, balance, ref, h, cov, z, w, e):
    """:func:`aero_expectation` of one speed (no bounds, no Hessian) into ``e[:6]``
    (``e[6:12]`` is scratch)."""
    s1 = math.sqrt(max(cov[0, 0], 0.0))
    s2 = math.sqrt(max(cov[1, 1], 0.0))
    rho = cov[0, 1] / (s1 * s2) if s1 * s2 > 0 else 0.0
    rho = min(max(rho, -1.0), 1.0)
    c2 = math.sqrt(1.0 - rho**2)
    e[:6] = 0.0
    v = e[6:12]
    for k in range(w.size):
        hf = h[0] + s1 * z[k, 0]
        hr = h[1] + s2 * (rho * z[k, 0] + c2 * z[k, 1])
        _nb_aero_point(cz_c, second, balance, hf - ref[0], hr - ref[1], v)
        for j in range(6):
            e[j] += v[j] * w[k]


def _row_loads(i, state, curves, out, zt):
    """One speed's step of the mean travels, spring + bump-stop means and rates and contact
    loads (:func:`_mean_newton_loops`); the start of its tyre solve into ``zt``."""
    _, m_start, st, s_load, p0, load_qs, _, fixed, damper_mean = state[:9]
    cb, cc, b_off, p_off, axle_of = curves
    o_mu, step, fs, ks, load = out[:5]
    for a in range(2):
        o_mu[i, a] = o_mu[i, a] - step[i, a]
        fs[i, a], ks[i, a] = 0.0, 0.0
    for c in range(axle_of.size):
        a = axle_of[c]
        f1, r1 = _nb_curve_moments(
            cb[b_off[c] : b_off[c + 1]], cc[p_off[c] : p_off[c + 1]], o_mu[i, a], st[i, a]
        )
        fs[i, a] += f1
        ks[i, a] += r1
    for a in range(2):
        if fixed[i]:
            load[i, a] = load_qs[i, a]
        else:
            load[i, a] = max(p0[i, a] + fs[i, a] + damper_mean[i, a], 1e-6 * p0[i, a])
        sl = s_load[i, a]
        zt[2 * i + a] = min(m_start[i, a], load[i, a]) / (sl if sl > 0.0 else 1.0)
    return load[i, 0] > 0.0 and load[i, 1] > 0.0


def _row_step(i, state, aero, out, zt, e):
    """One speed's mean ride heights, aero expectations and Newton step (LU with partial
    pivoting, as LAPACK's gesv) from its solved tyre loads ``zt``; False if not finite."""
    _, m_start, _, s_load, p0, _, h_qs, fixed, damper_mean, qs, kt, h0, cov = state
    cz_c, second, balance, ref, gz, gw = aero
    o_mu, step, fs, ks, _, m, h, cz, slope = out
    dh = e[12:14]
    for a in range(2):
        m[i, a] = zt[2 * i + a]
        m_start[i, a] = m[i, a]
        sl = s_load[i, a]
        contact = _nb_ndtr(m[i, a] / sl) if sl > 0 else 1.0
        h[i, a] = h_qs[i, a] if fixed[i] else h0[a] - o_mu[i, a] - (m[i, a] - p0[i, a]) / kt[a]
        dh[a] = -(1.0 + ks[i, a] / (kt[a] * max(contact, 1e-12)))
    _nb_aero_mean(cz_c, second, balance, ref, h[i], cov[i], gz, gw, e)
    cz[i, 0], cz[i, 1] = e[0], e[1]
    slope[i, 0, 0], slope[i, 0, 1], slope[i, 1, 0], slope[i, 1, 1] = e[2], e[3], e[4], e[5]
    r0 = 0.0 if fixed[i] else fs[i, 0] + damper_mean[i, 0] - qs[i] * cz[i, 0]
    r1 = 0.0 if fixed[i] else fs[i, 1] + damper_mean[i, 1] - qs[i] * cz[i, 1]
    j00 = -(qs[i] * slope[i, 0, 0]) * dh[0] + ks[i, 0]
    j01 = -(qs[i] * slope[i, 0, 1]) * dh[1]
    j10 = -(qs[i] * slope[i, 1, 0]) * dh[0]
    j11 = -(qs[i] * slope[i, 1, 1]) * dh[1] + ks[i, 1]
    if abs(j10) > abs(j00):
        j00, j01, j10, j11, r0, r1 = j10, j11, j00, j01, r1, r0
    lf = j10 * (1.0 / j00)
    x1 = (r1 - lf * r0) / (j11 - lf * j01)
    x0 = (r0 - j01 * x1) / j00
    step[i, 0], step[i, 1] = x0, x1
    return np.isfinite(x0) and np.isfinite(x1)


def _mean_newton_loops(state, curves, aero, tol, max_iter, out):
    """The Newton iteration of the mean wheel travels (:func:`aeroride.core.analysis.
    _solve_mean`, the Gaussian spring closure and polynomial aero maps), compiled.

    ``state`` = (mu, m_start, st, s_load, p0, load_qs, h_qs, fixed, damper_mean, qs, kt, h0,
    cov); ``curves`` = (breaks, coefficients, break offsets, piece offsets, axle of each
    curve); ``aero`` = (Cz, balance or pitch moment coefficients, balance?, reference ride
    heights, Gauss-Hermite nodes and weights). ``out`` = (mu, step, fs, ks, load, m, h, cz,
    slope), written in place (``m_start`` too). Returns False where the numpy route must take
    over (a tyre solve it does not carry, a non-finite load or step)."""
    n = state[0].shape[0]
    out[0][:] = state[0]
    out[1][:] = 0.0
    e = np.empty(14)  # the aero expectations, then scratch
    zt = np.empty(2 * n)
    for _ in range(max_iter):
        for i in range(n):
            if not _nb_row_loads(i, state, curves, out, zt):
                return False
        if not _nb_unclipped(out[4].ravel(), state[3].ravel(), zt, 1e-12):
            return False
        for i in range(n):
            if not _nb_row_step(i, state, aero, out, zt, e):
                return False
        if np.abs(out[1]).max() <= tol:
            break
    return True


def _tyre_rows(m, s, gain, liftoff):
    """The equal-variance tyre's gain ``std(max(0, L)) / std(L)`` (:func:`clipped_gaussian_std`,
    1 where ``s = 0``) and ``P(L < 0)`` of ``L ~ N(m, s^2)``, flat arrays (compiled)."""
    for i in range(m.size):
        if s[i] > 0.0:
            z = m[i] / s[i]
        else:
            z = math.inf if m[i] > 0.0 else (-math.inf if m[i] < 0.0 else 0.0)
        zc = min(max(z, -40.0), 40.0)
        cdf, tail = _nb_ndtr(zc), _nb_ndtr(-zc)
        pdf = math.exp(-0.5 * zc * zc) / _SQRT2PI
        ratio = zc * zc * cdf * tail + cdf + zc * pdf * (tail - cdf) - pdf * pdf
        std = s[i] * math.sqrt(min(max(ratio, 0.0), 1.0))
        gain[i] = std / s[i] if s[i] > 0.0 else 1.0
        liftoff[i] = 1.0 - _nb_ndtr(z if s[i] > 0.0 else math.inf)


def compiled_tyre_rows():
    """The compiled :func:`_tyre_rows`, or None (no numba or the numpy backend)."""
    return None if _compiled_gaussian() is None else _COMPILED["tyre"]


_nb_unclipped = _unclipped_rows
_nb_row_loads = _row_loads
_nb_row_step = _row_step
_nb_poly2 = _poly2
_nb_aero_point = _aero_point
_nb_aero_mean = _aero_mean


def compiled_mean_newton():
    """The compiled :func:`_mean_newton_loops`, or None (no numba or the numpy backend)."""
    return None if _compiled_gaussian() is None else _COMPILED["mean"]


def _taylor_shift(c: np.ndarray, d: float) -> np.ndarray:
    """Coefficients of ``p(t + d)`` in powers of t, for ``p(t) = sum c_j t^j``."""
    out = np.zeros_like(c)
    for j in range(c.size):
        for k in range(j + 1):
            out[k] += c[j] * comb(j, k) * d ** (j - k)
    return out


def gauss_hermite(
    func: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]], mu, sigma, order: int = 200
) -> GaussianLinearisation:
    """E[F(X)] and E[F'(X)] for any curve by Gauss-Hermite quadrature.

    Parameters
    ----------
    func : callable
        ``func(x) -> (force, rate)`` vectorised, e.g. ``lambda s: axle_force(axle, s)``.
    mu, sigma : array
        Mean and standard deviation of X; where sigma == 0 the tangent ``func(mu)`` is returned.
    order : int
        Number of nodes. The rate uses Stein's identity ``E[F'] = E[F(X) Z] / sigma`` (X = mu +
        sigma*Z), whose integrand is continuous where F is, so kinks (bump-stop contact) cost
        less accuracy than integrating a discontinuous F'. See the docs for the order needed.
    """
    if not 2 <= order <= _MAX_GH_ORDER:
        raise InputError(f"Gauss-Hermite order must be between 2 and {_MAX_GH_ORDER}")
    mu, sigma = _as_mu_sigma(mu, sigma)
    z, w = np.polynomial.hermite_e.hermegauss(order)
    w = w / _SQRT2PI
    force, _ = func(mu[..., None] + sigma[..., None] * z)
    mean = np.sum(w * force, axis=-1)
    pos = sigma > 0.0
    stein = np.sum(w * z * force, axis=-1) / np.where(pos, sigma, 1.0)
    f0, k0 = func(mu)
    return GaussianLinearisation(
        np.where(pos, mean, f0), np.where(pos, stein, np.broadcast_to(k0, mu.shape))
    )


def exceedance_probability(mu, sigma, level) -> np.ndarray:
    """P(X > level) for X ~ N(mu, sigma^2): e.g. bump-stop contact, travel beyond the gap.

    sigma == 0 gives the indicator of ``mu > level`` (0.5 at equality).
    """
    mu, sigma = _as_mu_sigma(mu, sigma)
    return ndtr(-_standardise(np.asarray(level, dtype=float), mu, sigma))


class TyreLinearisation(NamedTuple):
    """Equivalent tyre that cannot pull (lift-off)."""

    mean_load: np.ndarray  # [N] E[max(0, F)]
    rate: np.ndarray  # [N/m] k * P(F > 0)
    damping: np.ndarray  # [N*s/m] c * P(F > 0)
    liftoff_probability: np.ndarray  # [-] P(F < 0)


def tyre_liftoff(load, rate, mu, sigma, damping: float = 0.0, sigma_rate=0.0) -> TyreLinearisation:
    """Gaussian linearisation of a linear tyre with lift-off, ``F = max(0, F0 + k*d + c*dd)``.

    Parameters
    ----------
    load : array
        Contact load at zero deflection increment, F0 [N] (the quasi-static load).
    rate : float or array
        Tyre rate k [N/m] (> 0).
    mu, sigma : array
        Mean and standard deviation of the deflection increment d, compression positive [m].
    damping : float
        Tyre damping c [N*s/m].
    sigma_rate : array
        Standard deviation of the deflection rate [m/s] (d and its rate are independent for a
        stationary Gaussian process, so the unclipped load has variance k^2 sigma^2 + c^2 s_r^2).

    Notes
    -----
    With the unclipped load ``L ~ N(m, s^2)``, ``m = F0 + k*mu``: the truncated Gaussian mean
    ``E[max(0, L)] = m Phi(m/s) + s phi(m/s)``, the equivalent rate ``k Phi(m/s)`` and damping
    ``c Phi(m/s)`` (Price's theorem: ``d max(0, L)/dL`` is the indicator of contact), and the
    lift-off probability ``Phi(-m/s)``.
    """
    mu, sigma = _as_mu_sigma(mu, sigma)
    load = np.asarray(load, dtype=float)
    k = np.asarray(rate, dtype=float)
    if np.any(k <= 0.0) or damping < 0.0:
        raise InputError("tyre lift-off: the tyre rate must be positive, its damping >= 0")
    m = load + k * mu
    s = np.sqrt((k * sigma) ** 2 + (damping * np.asarray(sigma_rate, dtype=float)) ** 2)
    z = -_standardise(np.zeros_like(m), m, s)  # m / s with its s -> 0 limit
    contact = ndtr(z)
    mean = np.where(s > 0.0, m * contact + s * _phi(z), np.maximum(m, 0.0))
    return TyreLinearisation(mean, k * contact, damping * contact, ndtr(-z))


def hysteresis_damping(width: PiecewisePolynomial, mu, sigma, sigma_v) -> np.ndarray:
    """Equivalent viscous damping of a direction-dependent (loading/unloading) loop [N*s/m].

    Parameters
    ----------
    width : PiecewisePolynomial
        Loop width ``D(x) = F_loading(x) - F_unloading(x) >= 0`` against travel [N].
    mu, sigma : array
        Mean and standard deviation of the travel [m].
    sigma_v : array
        Standard deviation of the travel velocity [m/s].

    Notes
    -----
    The element's force is ``F_mid(x) + D(x)/2 * sign(v)``. Its dissipated power is
    ``D(x)/2 * |v|``; for a stationary Gaussian process x and v are independent, so the expected
    power is ``E[D(X)]/2 * sigma_v * sqrt(2/pi)``. The viscous damper ``c`` with the same power
    ``c * sigma_v^2`` is ``c = E[D(X)] / (sqrt(2 pi) sigma_v)``; Price's theorem on the sign term
    (``E[D(X) delta(V)] = E[D(X)] p_V(0)``) gives the same c, so the energy balance and the
    mean-square linearisation agree. The value grows without bound as sigma_v -> 0 (a friction
    element that does not move): inf where sigma_v == 0 and the loop is open.
    """
    mu, sigma, sv = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (mu, sigma, sigma_v)))
    mean_width = width.gaussian(mu, sigma).mean
    if np.any(sv < 0.0) or not np.all(np.isfinite(sv)):
        raise InputError("hysteresis damping: the velocity standard deviation must be >= 0")
    safe = np.where(sv > 0.0, sv, 1.0)
    c = mean_width / (_SQRT2PI * safe)
    return np.where(sv > 0.0, c, np.where(mean_width > 0.0, np.inf, 0.0))


def loss_factor_damping(loss_factor: float, rate, sigma, sigma_v) -> np.ndarray:
    """Equivalent viscous damping of a loss factor eta on an element of rate k [N*s/m].

    A loss factor dissipates ``pi * eta * k * A^2`` per cycle of amplitude A at any frequency;
    a viscous damper ``pi * c * omega * A^2``, so ``c = eta * k / omega``. For a random response
    this needs one frequency: the narrow-band assumption takes Rice's mean frequency
    ``omega_0 = sigma_v / sigma``, so ``c = eta * k * sigma / sigma_v`` (0 where sigma == 0).
    """
    if not (np.isfinite(loss_factor) and loss_factor >= 0.0):
        raise InputError("loss factor must be finite and >= 0")
    k, s, sv = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (rate, sigma, sigma_v)))
    safe = np.where(sv > 0.0, sv, 1.0)
    c = loss_factor * k * s / safe
    return np.where(s > 0.0, np.where(sv > 0.0, c, np.inf), 0.0)


@lru_cache(maxsize=256)
def element_curve(element: SpringElement, *, loop_mid: bool = False) -> PiecewisePolynomial:
    """Wheel-force increment of a spring element (with its bump stop) against wheel travel.

    The same curve as :func:`aeroride.core.elements.element_force` (all ``count`` elements:
    ``n * MR * (k * MR * s + f(MR * s - gap))``), as an exact piecewise cubic for
    :meth:`PiecewisePolynomial.gaussian`. With ``loop_mid`` an element with a hysteresis loop
    uses the loop's mid curve (the mean of loading and unloading: its elastic part) for ``f``.
    """
    if element.bump_stop is None:
        spring = PiecewisePolynomial.linear((0.0,), (0.0,), element.rate, element.rate)
    else:
        if loop_mid and element.hysteresis is not None:
            stop = element.hysteresis.mid_curve
        else:
            stop = PiecewisePolynomial.pchip(
                element.bump_stop.travel, element.bump_stop.force, slope_below=0.0
            )
        spring = stop.shifted(element.bump_stop_gap).plus_linear(element.rate)
    mr = element.motion_ratio
    return spring.scaled(mr, element.count * mr)


@lru_cache(maxsize=256)
def _element_curve(element: SpringElement, loop_mid: bool) -> PiecewisePolynomial:
    """:func:`element_curve`, built once per element (the curve is immutable)."""
    return element_curve(element, loop_mid=loop_mid)


def axle_equivalent(
    axle: Axle, mu, sigma, *, loop_mid: bool = False, closure: str | None = None
) -> GaussianLinearisation:
    """Equivalent wheel rate and mean force increment of an axle's springs and bump stops.

    Parameters
    ----------
    axle : Axle
    mu, sigma : array
        Mean and standard deviation of the wheel travel from static, compression positive [m].
    loop_mid : bool
        Use the mid curve of bump stops with a hysteresis loop (see :func:`element_curve`).

    Returns
    -------
    GaussianLinearisation
        ``mean`` [N] E[dF_wheel], ``rate`` [N/m] E[dF_wheel/ds] (sum over the axle's elements:
        the expectation is linear).
    """
    mu, sigma = _as_mu_sigma(mu, sigma)
    mean = np.zeros_like(mu)
    rate = np.zeros_like(mu)
    for element in axle.springs:
        g = _element_curve(element, loop_mid)._gaussian(mu, sigma)
        mean = mean + g.mean
        rate = rate + g.rate
    closure = SPRING_CLOSURE if closure is None else closure
    if closure == "gaussian" or all(e.bump_stop is None for e in axle.springs):
        return GaussianLinearisation(mean, rate)
    curves = [_element_curve(e, loop_mid) for e in axle.springs]

    def force(s):
        return sum(c.value(s) for c in curves)

    out = potential_closure(force, mu, sigma, guess=GaussianLinearisation(mean, rate))
    return GaussianLinearisation(out.mean, np.where(sigma > 0, out.rate, rate))


@lru_cache(maxsize=256)
def _wheel_damper(element: SpringElement):
    """The element's damper curve seen at the wheel (built once per element)."""
    return element.damper_curve.at_wheel(element.motion_ratio)


@lru_cache(maxsize=64)
def _axle_damper_curve(springs: tuple) -> PiecewisePolynomial:
    """The axle's dampers at the wheel as one curve (the sum over its elements)."""
    curves = [(e.count, _wheel_damper(e).curve()) for e in springs]
    breaks = np.unique(np.concatenate([c.breaks for _, c in curves]))
    x = np.concatenate([breaks, [breaks[-1] + 1.0]]) if breaks.size == 1 else breaks
    y = sum(n * c.value(x) for n, c in curves)
    below = sum(n * c.coefficients[0, 1] for n, c in curves)
    above = sum(n * c.coefficients[-1, 1] for n, c in curves)
    return PiecewisePolynomial.linear(x, y, float(below), float(above))


@lru_cache(maxsize=64)
def _axle_damper_curves(springs: tuple) -> tuple:
    """The axle's dampers at the wheel flattened for :func:`_sum_loops` (breaks, coefficients,
    their offsets per curve, the element counts)."""
    curves = [_wheel_damper(e).curve() for e in springs]
    return _flat_curves(curves, [float(e.count) for e in springs])


def _flat_curves(curves, counts) -> tuple:
    b_off = np.cumsum([0] + [len(c.breaks) for c in curves]).astype(np.int64)
    p_off = np.cumsum([0] + [len(c.breaks) + 1 for c in curves]).astype(np.int64)
    flat = (
        np.concatenate([np.asarray(c.breaks, dtype=float) for c in curves]),
        np.ascontiguousarray(np.concatenate([c.coefficients for c in curves])),
        b_off,
        p_off,
        np.asarray(counts, dtype=float),
    )
    for x in flat:
        x.flags.writeable = False
    return flat


def _sum_loops(curves, sigma, mean, rate):
    """``sum_c count_c * E[F_c(X)]`` and the same of ``E[F_c'(X)]`` over ``X ~ N(0, sigma^2)``,
    curve by curve in order (the numpy sums' order)."""
    cb, cc, b_off, p_off, counts = curves
    for i in range(sigma.size):
        f_sum, r_sum = 0.0, 0.0
        for c in range(counts.size):
            f1, r1 = _nb_curve_moments(
                cb[b_off[c] : b_off[c + 1]], cc[p_off[c] : p_off[c + 1]], 0.0, sigma[i]
            )
            f_sum += counts[c] * f1
            r_sum += counts[c] * r1
        mean[i], rate[i] = f_sum, r_sum


def _compiled_sum(curves: tuple, sigma: np.ndarray) -> GaussianLinearisation | None:
    """:func:`_sum_loops` compiled, or None without numba (the caller's numpy loop)."""
    if _compiled_gaussian() is None:
        return None
    sv = np.ascontiguousarray(sigma, dtype=float)
    mean, rate = np.empty(sv.shape), np.empty(sv.shape)
    _COMPILED["sum"](curves, sv.reshape(-1), mean.reshape(-1), rate.reshape(-1))
    return GaussianLinearisation(mean, rate)


def axle_damper_equivalent(
    axle: Axle, sigma_v, closure: str | None = None
) -> GaussianLinearisation:
    """Equivalent wheel damping and mean (jacking) force of an axle's dampers.

    Parameters
    ----------
    axle : Axle
    sigma_v : array
        Standard deviation of the wheel travel velocity [m/s] (zero mean).
    closure : {"gaussian", "drag", "envelope"}, optional
        The velocity density (default :data:`DAMPER_CLOSURE`): ``"gaussian"``, ``E[dF/dv]``
        and ``E[F]`` over ``N(0, sigma_v^2)``; ``"drag"`` or ``"envelope"``, the energy-balance
        rate ``E[F V]/E[V^2]`` and ``E[F]`` over the non-Gaussian stationary density of
        :func:`velocity_closure`, with the RMS ``sigma_v`` (the same for a linear damper).

    Returns
    -------
    GaussianLinearisation
        ``rate`` [N*s/m] at the wheel, ``mean`` [N] E[F] at the wheel, summed over the axle's
        elements (each damper seen at the wheel through its motion ratio).
    """
    _, sv = _as_mu_sigma(0.0, sigma_v)
    closure = DAMPER_CLOSURE if closure is None else closure
    if closure not in DAMPER_CLOSURES:
        raise InputError(f"damper closure must be one of {DAMPER_CLOSURES}, got {closure!r}")
    if closure != "gaussian" and not axle.linear_dampers:
        return velocity_closure(_axle_damper_curve(axle.springs), closure)(sv)
    summed = _compiled_sum(_axle_damper_curves(axle.springs), sv) if axle.springs else None
    if summed is not None:
        return summed
    mean = np.zeros_like(sv)
    rate = np.zeros_like(sv)
    zero = np.zeros_like(sv)
    for element in axle.springs:
        g = _wheel_damper(element).curve()._gaussian(zero, sv)  # its equivalent(sv), checked
        mean = mean + element.count * g.mean
        rate = rate + element.count * g.rate
    return GaussianLinearisation(mean, rate)


def axle_hysteresis_damping(axle: Axle, mu, sigma, sigma_v) -> np.ndarray:
    """Equivalent viscous wheel damping [N*s/m] of the hysteresis loops of an axle's bump stops.

    The loop of an element acts on its bump stop's compression ``x = MR*s - gap`` (velocity
    ``MR*v``); at the wheel its damping is ``count * MR^2 * c`` (:func:`hysteresis_damping`).
    Where a loop is open and the travel does not move (sigma_v = 0), the limit is infinite; the
    caller skips those speeds (a car at rest).
    """
    mu, sigma = _as_mu_sigma(mu, sigma)
    out = np.zeros(np.broadcast_shapes(mu.shape, np.shape(sigma_v)))
    for element in axle.springs:
        loop = element.hysteresis
        if loop is None:
            continue
        mr = element.motion_ratio
        x_mu = mr * mu - element.bump_stop_gap
        c = hysteresis_damping(loop.width_curve, x_mu, mr * sigma, mr * np.asarray(sigma_v))
        out = out + element.count * mr**2 * c
    return out


@dataclass(frozen=True)
class FixedPointResult:
    """Result of :func:`fixed_point`; axis 0 is the speed (or case), axis 1 the element."""

    value: np.ndarray  # (n_speed, n_element) last iterate (converged where `converged`)
    converged: np.ndarray  # (n_speed,) bool
    iterations: np.ndarray  # (n_speed,) int, map evaluations used per speed
    residual: np.ndarray  # (n_speed,) max over elements of |g(x) - x| / (atol + rtol*|g(x)|)
    image: np.ndarray | None = None  # (n_speed, n_element) the last g(x) evaluated per speed

    def raise_if_not_converged(self, speed, what: str = "equivalent linearisation") -> None:
        """Raise :class:`ConvergenceError` naming the speeds [m/s] that did not converge."""
        bad = np.flatnonzero(~self.converged)
        if bad.size:
            v = np.asarray(speed, dtype=float)[bad]
            listed = ", ".join(f"{to_kph(x):.0f} km/h" for x in v[:5])
            more = f" and {bad.size - 5} more" if bad.size > 5 else ""
            raise ConvergenceError(
                f"{what} did not converge at {listed}{more} (residual "
                f"{np.max(self.residual[bad]):.3g} of the tolerance after "
                f"{int(np.max(self.iterations[bad]))} iterations)"
            )


def fixed_point(
    func: Callable[[np.ndarray, np.ndarray], np.ndarray],
    initial,
    *,
    relaxation: float = 0.7,
    rtol: float = 1e-4,
    atol: float = 1e-12,
    max_iter: int = 100,
    memory: int = 0,
    accept: str = "image",
) -> FixedPointResult:
    """Solve ``x = func(x)`` per speed by under-relaxed (or Anderson-accelerated) iteration.

    Parameters
    ----------
    func : callable
        ``func(x, index) -> g`` with ``x`` of shape (m, n_element), the element standard
        deviations for the speeds ``index`` (m integer row numbers into ``initial``), returning
        the linear model's standard deviations for those speeds, same shape. Only the speeds not
        yet converged are passed.
    initial : array (n_speed, n_element)
        First guess (e.g. the tangent model's RMS values).
    relaxation : float
        Starting under-relaxation ``x <- x + r (g - x)``, 0 < r <= 1; halved for a speed whose
        residual grew (down to r/64), which damps the two-cycle oscillations a stiffening
        element can cause.
    rtol, atol : float
        Converged when ``|g - x| <= atol + rtol*|g|`` for every element of a speed.
    max_iter : int
        Cap on map evaluations per speed; speeds that reach it (or give non-finite values) are
        flagged ``converged = False`` and never returned silently as converged.
    memory : int
        0: the relaxed iteration above. m >= 1: Anderson acceleration with the last m
        differences (Walker & Ni, SIAM J. Numer. Anal. 49, 2011), residuals scaled by ``|g|``;
        a step that is not finite or not >= 0 (standard deviations), or a speed whose residual
        grew, falls back to the relaxed step and forgets its history.
    accept : {"image", "input"}
        What a converged speed keeps as its ``value``: the last image ``g(x)`` (default), or
        the ``x`` it was evaluated at (then the caller's state of that last evaluation is the
        solution's own, and ``image`` holds its ``g``).
    """
    if accept not in ("image", "input"):
        raise InputError(f"fixed point: accept must be 'image' or 'input', got {accept!r}")
    if not 0.0 < relaxation <= 1.0 or max_iter < 1 or memory < 0:
        raise InputError("fixed point: relaxation must be in (0, 1], max_iter >= 1 and memory >= 0")
    x = np.array(initial, dtype=float, ndmin=2)
    n, d = x.shape
    converged = np.zeros(n, dtype=bool)
    iterations = np.zeros(n, dtype=int)
    residual = np.full(n, np.inf)
    r = np.full(n, relaxation)
    history = _AndersonHistory(n, d, memory)
    active = np.arange(n)
    image = x.copy()
    for _ in range(max_iter):
        if active.size == 0:
            break
        xa = x[active]
        g = np.asarray(func(xa, active), dtype=float).reshape(xa.shape)
        iterations[active] += 1
        image[active] = g
        finite = np.all(np.isfinite(g), axis=1)
        with np.errstate(invalid="ignore"):
            res = np.max(np.abs(g - xa) / (atol + rtol * np.abs(g)), axis=1)
        res = np.where(finite, res, np.inf)
        grew = res > residual[active]
        r[active] = np.where(grew, np.maximum(r[active] / 2, relaxation / 64), r[active])
        residual[active] = res
        done = finite & (res <= 1.0)
        step = xa + r[active, None] * (g - xa)
        if memory:
            step = history.step(active, xa, g, step, grew | ~finite)
        step = np.where(done[:, None], g if accept == "image" else xa, step)
        x[active] = np.where(finite[:, None], step, xa)
        converged[active[done]] = True
        active = active[~done & finite]
    return FixedPointResult(x, converged, iterations, residual, image)


class _AndersonHistory:
    """Per-speed Anderson history for :func:`fixed_point`: residuals f = g - x and images g."""

    def __init__(self, n: int, d: int, memory: int) -> None:
        self.m = memory
        self.f = np.zeros((n, memory + 1, d))
        self.g = np.zeros((n, memory + 1, d))
        self.count = np.zeros(n, dtype=int)

    def step(self, rows, x, g, fallback, reset) -> np.ndarray:
        """The accelerated next iterate of ``rows`` (fallback where there is no history)."""
        scale = 1.0 / np.maximum(np.abs(g), 1e-300)
        f = (g - x) * scale
        self.f[rows, :-1] = self.f[rows, 1:]  # the history moves back by one
        self.g[rows, :-1] = self.g[rows, 1:]
        self.f[rows, -1], self.g[rows, -1] = f, g
        self.count[rows] = np.where(reset, 0, np.minimum(self.count[rows] + 1, self.m + 1))
        k = self.count[rows] - 1  # differences available
        out = fallback.copy()
        use = k >= 1
        if not use.any():
            return out
        fh, gh = self.f[rows[use]], self.g[rows[use]]
        df = np.diff(fh, axis=1) * (np.arange(self.m)[None, :, None] >= self.m - k[use, None, None])
        dg = np.diff(gh, axis=1) * (np.arange(self.m)[None, :, None] >= self.m - k[use, None, None])
        a = df @ df.transpose(0, 2, 1) + 1e-12 * np.eye(self.m)
        b = df @ f[use][:, :, None]
        gamma = np.linalg.solve(a, b)[..., 0]
        new = g[use] - np.einsum("sm,smd->sd", gamma, dg)
        ok = np.all(np.isfinite(new) & (new >= 0.0), axis=1)
        out[use] = np.where(ok[:, None], new, fallback[use])
        return out


def _log_psi(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``log psi(z)`` and ``psi'(z)/psi(z)`` of ``psi(z) = z*Phi(z) + phi(z) = E[max(0, Z + z)]``,
    without cancellation for z << 0: there ``psi = phi(z) * (1 - x*R(x))``, ``x = -z``, with
    Mills' ratio ``R(x) = Phi(-x)/phi(x) = sqrt(pi/2) * erfcx(x/sqrt(2))``."""
    from scipy.special import erfcx

    x = np.maximum(-z, 0.0)
    mills = np.sqrt(np.pi / 2.0) * erfcx(x / np.sqrt(2.0))
    tail = -0.5 * z * z - np.log(_SQRT2PI) + np.log(np.maximum(1.0 - x * mills, 1e-300))
    zp = np.maximum(z, 0.0)
    direct = np.log(zp * ndtr(zp) + _phi(zp))
    neg = z < 0.0
    log_psi = np.where(neg, tail, direct)
    ratio = np.where(neg, mills / np.maximum(1.0 - x * mills, 1e-300), ndtr(zp) / np.exp(direct))
    return log_psi, ratio


def tyre_unclipped_load(mean_load, sigma_load, *, rtol: float = 1e-12, initial=None) -> np.ndarray:
    """Unclipped mean load m whose clipped mean ``E[max(0, L)]`` is ``mean_load``, L ~ N(m, s^2).

    In the equivalent model the contact load must still carry, on average, the axle's share of
    weight and downforce; with lift-off the tyre's unclipped mean must be lower than that load,
    by the amount this returns (``m <= mean_load``). The mean deflection shift is
    ``(m - F0) / k``.

    Parameters
    ----------
    mean_load : array
        Required mean contact load [N] (> 0).
    sigma_load : array
        Standard deviation of the unclipped load, ``sqrt(k^2 sigma_d^2 + c^2 sigma_d'^2)`` [N].
    initial : array, optional
        A first guess of ``m`` [N] (a previous solution); default ``mean_load``.

    Notes
    -----
    With ``z = m/s``, ``E[max(0, L)] = s*psi(z)``, ``psi(z) = z Phi(z) + phi(z)``: increasing,
    log-concave (the integral of the log-concave Phi) and ``psi(z) >= z``. Newton's method on
    ``log psi(z) = log(mean_load/s)`` from ``z = mean_load/s`` therefore lands left of the root
    and then climbs to it monotonically, however small the load against its spread (a tyre off
    the ground most of the time). Raises :class:`ConvergenceError` if it has not in 60 steps.
    """
    target, s = np.broadcast_arrays(
        np.asarray(mean_load, dtype=float), np.asarray(sigma_load, dtype=float)
    )
    if np.any(~np.isfinite(target) | (target <= 0.0)) or np.any(~np.isfinite(s) | (s < 0.0)):
        raise InputError("tyre load: the mean load must be > 0 N and its spread >= 0 N, finite")
    pos = s > 0.0
    r = target / np.where(pos, s, 1.0)  # required E[max(0, L)] / s
    # psi(z) >= z: the root is at or left of r; any start is fine (the first step lands left)
    z = (
        r.copy()
        if initial is None
        else np.minimum(np.asarray(initial, dtype=float), target) / np.where(pos, s, 1.0)
    )
    log_r = np.log(r)
    for _ in range(60):
        log_psi, ratio = _log_psi(z)  # log psi(z), psi'(z)/psi(z) = Phi(z)/psi(z)
        step = np.where(pos, (log_psi - log_r) / ratio, 0.0)
        z = z - step
        if np.all(np.abs(step) * s <= rtol * (target + np.abs(z) * s)):
            return np.where(pos, z * s, target)
    raise ConvergenceError("tyre load: the lift-off mean-load solve did not converge")


def clipped_gaussian_std(mean, sigma) -> np.ndarray:
    """Standard deviation of ``max(0, L)`` for ``L ~ N(mean, sigma^2)`` (a rectified Gaussian).

    A tyre cannot pull, so the contact load a rig or a load cell records is the clipped load,
    not the linear model's Gaussian one. From the first two moments of the truncated normal
    (Johnson, Kotz & Balakrishnan, ch. 13), with ``z = mean/sigma``::

        E[max(0, L)]   = mean*Phi(z) + sigma*phi(z)
        E[max(0, L)^2] = (mean^2 + sigma^2)*Phi(z) + mean*sigma*phi(z)

    Parameters
    ----------
    mean : array
        Mean of the unclipped load [N].
    sigma : array
        Its standard deviation [N] (>= 0; zero gives zero).

    Returns
    -------
    numpy.ndarray
        [N], the broadcast shape of the inputs; equal to ``sigma`` where lift-off never occurs.
    """
    m, s = _as_mu_sigma(mean, sigma)
    z = np.clip(-_standardise(np.zeros_like(m), m, s), -40.0, 40.0)  # beyond: the limits
    cdf, tail, pdf = ndtr(z), ndtr(-z), _phi(z)
    # Var/s^2 = z^2 Phi Q + Phi + z phi (Q - Phi) - phi^2, Q = 1 - Phi: the same moments
    # without the cancellation of E[.^2] - E[.]^2 when lift-off is rare (z >> 1)
    ratio = z * z * cdf * tail + cdf + z * pdf * (tail - cdf) - pdf * pdf
    return s * np.sqrt(np.clip(ratio, 0.0, 1.0))


@lru_cache(maxsize=8)
def _hermite_2d(order: int) -> tuple[np.ndarray, np.ndarray]:
    """Tensor Gauss-Hermite nodes (k, 2) and weights (k,) of the standard bivariate normal."""
    z, w = np.polynomial.hermite_e.hermegauss(order)
    w = w / w.sum()
    zz = np.stack(np.meshgrid(z, z, indexing="ij"), axis=-1).reshape(-1, 2)
    return zz, np.outer(w, w).ravel()


def aero_expectation(aero, mean, cov, order: int = 5, bounds=None, hessian: bool = False):
    """Gaussian expectations of the axle downforce coefficients and of their slopes.

    Over the ride heights ``H ~ N(mean, cov)`` (front, rear), by tensor Gauss-Hermite
    quadrature of ``order`` points per axis (exact for polynomials of degree ``2*order - 1`` in
    each ride height: the seed's quadratic aeromap times a linear balance is a cubic). The
    statistical linearisation of the aero loads uses ``E[CzX(H)]`` for the mean load (a map
    curved in the ride heights loses or gains downforce on a rough road) and ``E[dCzX/dh]`` for
    the aero stiffness and damping (Roberts & Spanos, ch. 5, for a function of several
    Gaussian variables).

    Parameters
    ----------
    aero : Aero
        The car's aero (``axle_coefficients(hf, hr)``).
    mean : (n, 2) array
        Mean ride heights [m].
    cov : (n, 2, 2) array
        Their covariance [m^2] (symmetric, positive semi-definite).
    order : int
        Nodes per ride height.
    bounds : ((lo, hi), (lo, hi)), optional
        Ride-height range [m] per axle beyond which the map is held at its edge (the ride height
        clipped, as the rig holds the seed's polynomial: ``rig.default_aeromap_range``); the
        slopes are zero outside. None: the map everywhere.
    hessian : bool
        Also return ``E[d2CzX/dh dh]`` (n, 2, 2, 2) [1/m^2], by Stein's second-order identity
        ``E[grad2 g(H)] = L^-T E[(Z Z^T - I) g] L^-1`` (H = mean + L Z), which needs no second
        derivative and counts the curvature of the edges of a clipped map.

    Returns
    -------
    cz : (n, 2) array
        ``E[CzX]`` per axle [-].
    slope : (n, 2, 2) array
        ``E[dCzX_i/dh_j]`` [1/m].
    """
    mean = np.asarray(mean, dtype=float)
    cov = np.asarray(cov, dtype=float)
    s1 = np.sqrt(np.maximum(cov[:, 0, 0], 0.0))
    s2 = np.sqrt(np.maximum(cov[:, 1, 1], 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = np.where(s1 * s2 > 0, cov[:, 0, 1] / np.where(s1 * s2 > 0, s1 * s2, 1.0), 0.0)
    rho = np.clip(rho, -1.0, 1.0)
    z, w = _hermite_2d(int(order))
    n, k = mean.shape[0], w.size
    c2 = np.sqrt(1.0 - rho**2)
    hf = mean[:, 0:1] + s1[:, None] * z[None, :, 0]
    hr = mean[:, 1:2] + s2[:, None] * (rho[:, None] * z[None, :, 0] + c2[:, None] * z[None, :, 1])
    inside = np.ones((2, n, k))
    if bounds is not None:
        (flo, fhi), (rlo, rhi) = bounds
        inside = np.stack([(hf > flo) & (hf < fhi), (hr > rlo) & (hr < rhi)]).astype(float)
        hf, hr = np.clip(hf, flo, fhi), np.clip(hr, rlo, rhi)
    czf, czr, dczf, dczr = aero.axle_coefficients(hf.ravel(), hr.ravel())
    inside = inside.reshape(2, -1)
    values = np.stack(
        [
            czf,
            czr,
            dczf[0] * inside[0],
            dczf[1] * inside[1],
            dczr[0] * inside[0],
            dczr[1] * inside[1],
        ],
        axis=-1,
    )
    e = np.einsum("nkv,k->nv", np.reshape(values, (n, k, 6)), w)
    if not hessian:
        return e[:, :2], e[:, 2:].reshape(n, 2, 2)
    zz = z[:, :, None] * z[:, None, :] - np.eye(2)  # (k, 2, 2)
    m2 = np.einsum("nka,kij,k->naij", np.reshape(values[:, :2], (n, k, 2)), zz, w)
    lower = np.zeros((n, 2, 2))
    lower[:, 0, 0], lower[:, 1, 0], lower[:, 1, 1] = s1, s2 * rho, s2 * c2
    ok = np.abs(lower[:, 0, 0] * lower[:, 1, 1]) > 1e-12 * np.maximum(s1 * s2, 1e-300)
    ok &= (s1 > 0) & (s2 > 0)
    inv = np.zeros_like(lower)
    inv[ok] = np.linalg.inv(lower[ok])
    hess = np.einsum("nba,nkbc,ncd->nkad", inv, m2, inv)
    return e[:, :2], e[:, 2:].reshape(n, 2, 2), hess, ok


# ---------------------------------------------------------------------------------------------
# Non-Gaussian closures of a damper: the energy-balance rate under a stationary velocity density

DAMPER_CLOSURES = ("gaussian", "maxwell", "drag", "envelope")
# how the analysis linearises a non-linear damper (docs/dampers-and-equivalent-linearisation.md,
# 3.1): "gaussian" E[dF/dv] over a Gaussian velocity; the energy-balance rate E[F V]/E[V^2] over
# the stationary velocity density of "maxwell", the damper in series with a spring driven at a
# white-noise velocity (the road's, ISO 8608 waviness 2), "drag", a mass driven by white-noise
# force against the damper alone, or "envelope", the energy envelope (stochastic averaging) of
# a lightly damped mode
DAMPER_CLOSURE = "gaussian"
_TABLE_POINTS = 161  # temperatures of a closure table
_VELOCITY_POINTS = 2001  # velocity (or amplitude) nodes per temperature
_SPAN = 14.0  # [-] the velocity grid's half-width in units of sqrt(D / c_low)


@dataclass(frozen=True)
class VelocityClosure:
    """Equivalent rate and mean force of a damper curve against its velocity RMS, tabulated.

    ``rate`` is the energy-balance rate ``E[F(V) V] / E[V^2]`` and ``mean`` the mean force
    ``E[F(V)]`` over the closure's stationary zero-mean velocity density with ``E[V^2] =
    sigma^2``, on a log grid of ``sigma``; beyond the grid (a curve that is homogeneous there:
    linear sides below the first knee and beyond the last) the rate is held and the mean force
    scales with ``sigma``. Built by :func:`velocity_closure`.
    """

    log_sigma: np.ndarray  # [ln(m/s)] increasing
    rate: np.ndarray  # [N*s/m]
    mean_per_sigma: np.ndarray  # [N*s/m] E[F] / sigma
    kurtosis: np.ndarray  # [-] excess kurtosis of the velocity density

    def __call__(self, sigma_v) -> GaussianLinearisation:
        sv = np.asarray(sigma_v, dtype=float)
        x = np.log(np.maximum(sv, 1e-300))
        rate = np.interp(x, self.log_sigma, self.rate)
        mean = np.interp(x, self.log_sigma, self.mean_per_sigma) * sv
        return GaussianLinearisation(np.where(sv > 0, mean, 0.0), rate)


def _log_weights(expo: np.ndarray) -> np.ndarray:
    w = np.exp(expo - expo.max(axis=-1, keepdims=True))
    return w / w.sum(axis=-1, keepdims=True)


def _drag_moments(force, v: np.ndarray, temperature: np.ndarray):
    """Moments of ``p(v) ~ exp(-(G(v) - lam*v)/D)``, ``G = int_0^v F``, with lam such that the
    mean velocity is zero (Newton on lam: ``d E[V]/d lam = Var(V)/D``); v (k, n), D (k,)."""
    f = force(v)
    g = np.concatenate(
        [np.zeros((v.shape[0], 1)), np.cumsum(0.5 * (f[:, 1:] + f[:, :-1]) * np.diff(v), axis=1)],
        axis=1,
    )
    g = g - g[:, v.shape[1] // 2 : v.shape[1] // 2 + 1]  # v = 0 at the centre node
    lam = np.zeros(v.shape[0])
    d = temperature[:, None]
    for _ in range(40):
        w = _log_weights(-(g - lam[:, None] * v) / d)
        m1 = np.sum(w * v, axis=1)
        var = np.sum(w * v * v, axis=1) - m1 * m1
        step = m1 * temperature / var
        lam = lam - step
        if np.all(np.abs(m1) <= 1e-10 * np.sqrt(var)):
            break
    w = _log_weights(-(g - lam[:, None] * v) / d)
    return w, f


def _maxwell_weights(curve: PiecewisePolynomial, f: np.ndarray, temperature, c_lo: float):
    """Velocities ``V(F)`` (the inverse curve) at the force nodes ``f`` (k, n) and the weights
    of ``p(F) ~ exp(-int_0^F V df / D)``; the ends continue with slopes of at least c_lo."""
    b = np.asarray(curve.breaks)
    fb = curve.value(b)
    lo = max(float(curve.coefficients[0, 1]), c_lo)
    hi = max(float(curve.coefficients[-1, 1]), c_lo)
    big = float(np.abs(f).max()) + float(np.abs(fb).max())
    pb = np.concatenate([[fb[0] - big], fb, [fb[-1] + big]])
    vb = np.concatenate([[b[0] - big / lo], b, [b[-1] + big / hi]])
    v = np.interp(f, pb, vb)
    u = np.concatenate(
        [np.zeros((f.shape[0], 1)), np.cumsum(0.5 * (v[:, 1:] + v[:, :-1]) * np.diff(f), axis=1)],
        axis=1,
    )
    centre = f.shape[1] // 2  # F = 0 at the centre node
    return v, _log_weights(-(u - u[:, centre : centre + 1]) / temperature[:, None])


def _envelope_moments(force, u: np.ndarray, temperature: np.ndarray):
    """Per-amplitude weights of ``p(u) ~ u exp(-Phi(u)/D)`` with ``Phi(u) = int_0^u 2 P(a)/a da``,
    ``P(a) = E[F(a sin t) a sin t]`` over a uniform phase (the power at amplitude a), and the
    conditional arcsine moments E[F], E[F v], E[v^2], E[v^4] at each amplitude."""
    k = 32  # Gauss-Chebyshev nodes of the arcsine law: E[h(a sin t)] = mean of h(a cos(...))
    s = np.cos((2.0 * np.arange(1, k + 1) - 1.0) * np.pi / (2 * k))
    vel = u[..., None] * s
    f = force(vel)
    power = np.mean(f * vel, axis=-1)
    mean_f = np.mean(f, axis=-1)
    integrand = 2.0 * power / u
    phi = np.concatenate(
        [
            0.5 * integrand[:, :1] * u[:, :1],
            0.5 * (integrand[:, 1:] + integrand[:, :-1]) * np.diff(u),
        ],
        axis=1,
    ).cumsum(axis=1)
    du = np.gradient(u, axis=1)
    w = _log_weights(np.log(u * du) - phi / temperature[:, None])
    return w, power, mean_f


@lru_cache(maxsize=64)
def velocity_closure(curve: PiecewisePolynomial, closure: str = "maxwell") -> VelocityClosure:
    """The damper closure table of a force-velocity curve (:class:`VelocityClosure`).

    Parameters
    ----------
    curve : PiecewisePolynomial
        Damper force against velocity [N] (through the origin, non-decreasing; e.g. an axle's
        dampers at the wheel).
    closure : {"maxwell", "drag", "envelope"}
        ``"maxwell"``: the damper in series with a spring K (a Maxwell element), driven at a
        white-noise velocity u: the damper force obeys ``dF/dt = K (u - V(F))``, V the inverse
        curve, whose stationary density is exactly ``p(F) ~ exp(-int_0^F V(f) df / D)``
        (Fokker-Planck, zero flux), so ``p(v) ~ F'(v) exp(-int_0^v s F'(s) ds / D)``; its mean
        velocity is zero by itself and ``E[F V] = D``. It is the quarter car's wheel-hop limit
        with a massless wheel: the tyre and the spring in series with the damper, driven by
        the road's velocity, which ISO 8608 (waviness 2) makes white.
        ``"drag"``: the stationary density of ``m dV/dt = -F(V) + lam + white noise``, exact
        from the Fokker-Planck equation, ``p(v) ~ exp(-(G(v) - lam*v)/D)`` with ``G`` the
        integral of F and ``lam`` the mean force that holds the mean velocity at zero (the
        spring's reaction to the damper's jacking); the limit of a heavily damped mode.
        ``"envelope"``: stochastic averaging of a lightly damped mode (Roberts & Spanos,
        Int. J. Non-Linear Mech. 21, 1986): the amplitude density
        ``p(u) ~ u exp(-int_0^u c(a) a da / D)`` with the describing-function damping
        ``c(a) = 2 P(a)/a^2`` and, given the amplitude, an arcsine velocity. All three give
        ``E[F V] = D`` and reduce to the Gaussian for a linear curve, whose energy-balance rate
        is ``E[dF/dv]`` (Stein's lemma).
    """
    if closure not in ("maxwell", "drag", "envelope"):
        raise InputError(f"damper closure must be 'maxwell', 'drag' or 'envelope', got {closure!r}")
    b = np.abs(curve.breaks)
    scales = b[b > 0] if np.any(b > 0) else np.array([1.0])
    slopes = curve.coefficients[:, 1]
    c_hi = float(slopes.max())
    if not c_hi > 0.0:
        raise InputError("damper closure: the curve needs a positive rate")
    c_lo = max(float(slopes.min()), 0.02 * c_hi)
    sig = np.geomspace(1e-3 * scales.min(), 1e3 * scales.max(), _TABLE_POINTS)
    temperature = sig**2 * np.sqrt(c_lo * c_hi)
    spread = np.sqrt(temperature / c_lo)[:, None]
    if closure == "maxwell":
        f = np.sqrt(temperature * c_hi)[:, None] * np.linspace(-_SPAN, _SPAN, _VELOCITY_POINTS)
        v, w = _maxwell_weights(curve, f, temperature, c_lo)
        m2 = np.sum(w * v * v, axis=1)
        e_fv, e_f, m4 = np.sum(w * f * v, axis=1), np.sum(w * f, axis=1), np.sum(w * v**4, axis=1)
    elif closure == "drag":
        v = spread * np.linspace(-_SPAN, _SPAN, _VELOCITY_POINTS)
        w, f = _drag_moments(curve.value, v, temperature)
        m2 = np.sum(w * v * v, axis=1)
        e_fv, e_f, m4 = np.sum(w * f * v, axis=1), np.sum(w * f, axis=1), np.sum(w * v**4, axis=1)
    else:  # amplitudes: fewer nodes (each carries a phase average)
        u = spread * np.linspace(_SPAN / 400, _SPAN, 400)
        w, power, mean_f = _envelope_moments(curve.value, u, temperature)
        m2 = 0.5 * np.sum(w * u * u, axis=1)
        e_fv, e_f = np.sum(w * power, axis=1), np.sum(w * mean_f, axis=1)
        m4 = 0.375 * np.sum(w * u**4, axis=1)
    s = np.sqrt(m2)
    order = np.argsort(s)
    return VelocityClosure(
        np.log(s[order]), (e_fv / m2)[order], (e_f / s)[order], (m4 / m2**2 - 3.0)[order]
    )


# ---------------------------------------------------------------------------------------------
# The spring closure on the stationary (potential) density of the travel

SPRING_CLOSURES = ("gaussian", "potential")
# how the analysis linearises springs and bump stops: "gaussian", E[dF/ds] over N(mu, sigma^2);
# "potential", the energy-balance rate over p(s) ~ exp(-U(s)/T) (docs/dampers-..., 3.2)
SPRING_CLOSURE = "gaussian"
_SPRING_NODES = np.linspace(-9.0, 9.0, 361)  # [sigma] travel nodes about the mean


def potential_closure(force, mu, sigma, guess=None) -> GaussianLinearisation:
    """Equivalent rate and mean force of a spring curve over its potential density.

    The stationary travel density of an oscillator with the restoring force ``F(s) - a``
    (``a`` the mean load it carries), linear damping and white-noise forcing is exactly
    ``p(s) ~ exp(-(G(s) - a*s)/T)``, ``G = int F`` (Caughey 1963); ``T`` is the equivalent
    linear model's ``k_eq * sigma^2``. Given the mean travel ``mu`` and the RMS ``sigma`` [m],
    ``a`` and ``T`` are solved so that p has that mean and variance (two-dimensional Newton,
    vectorised); then ``E_p[F] = a`` (the mean force) and the energy-balance rate
    ``E_p[(F - a)(S - mu)] / sigma^2 = T / sigma^2`` (integration by parts) is the rate whose
    linear oscillator has the variance of p. For a linear spring both equal the Gaussian values.

    Parameters
    ----------
    force : callable
        ``force(s) -> F`` [N] vectorised, non-decreasing (e.g. ``PiecewisePolynomial.value``).
    mu, sigma : array
        Mean and RMS of the travel [m] (broadcast together; sigma > 0 where not tangent).
    guess : GaussianLinearisation, optional
        Starting (mean force, rate), default the Gaussian ones of the caller.
    """
    mu, sigma = _as_mu_sigma(mu, sigma)
    pos = sigma > 0.0
    sd = np.where(pos, sigma, 1.0)[..., None]
    s = mu[..., None] + sd * _SPRING_NODES
    f = force(s)
    dt = sd * (_SPRING_NODES[1] - _SPRING_NODES[0])
    g = np.concatenate(
        [np.zeros((*f.shape[:-1], 1)), np.cumsum(0.5 * (f[..., 1:] + f[..., :-1]) * dt, -1)], -1
    )
    y = (s - mu[..., None]) / sd  # standardised travel
    if guess is None:
        c = np.gradient(f, axis=-1) / dt
        w = np.exp(-0.5 * y * y)
        w = w / w.sum(-1, keepdims=True)
        a, k = np.sum(w * f, -1), np.sum(w * c, -1)
    else:
        a, k = np.broadcast_to(guess.mean, mu.shape), np.broadcast_to(guess.rate, mu.shape)
    beta = 1.0 / np.maximum(k * sd[..., 0] ** 2, 1e-300)  # 1/T
    gy = g / sd  # G in units of force*sigma
    for _ in range(30):
        expo = -beta[..., None] * sd * (gy - a[..., None] * y)
        w = _log_weights(expo)
        m1 = np.sum(w * y, -1)
        yc = y - m1[..., None]
        m2 = np.sum(w * yc * yc, -1)
        e = sd * (gy - a[..., None] * y)
        ec = e - np.sum(w * e, -1)[..., None]
        # d(m1, m2)/d(a, beta): the exponent is -beta*(G - a*s)
        j11 = beta * sd[..., 0] * m2
        j12 = -np.sum(w * yc * ec, -1)
        j21 = beta * sd[..., 0] * np.sum(w * yc**3, -1)
        j22 = -np.sum(w * (yc * yc - m2[..., None]) * ec, -1)
        r1, r2 = m1, m2 - 1.0
        det = j11 * j22 - j12 * j21
        da = (j22 * r1 - j12 * r2) / det
        db = (j11 * r2 - j21 * r1) / det
        a = a - da
        beta = np.maximum(beta - db, 0.2 * beta)
        if np.all(np.abs(r1) + np.abs(r2) < 1e-10):
            break
    rate = 1.0 / (beta * sd[..., 0] ** 2)
    f0 = force(mu)
    return GaussianLinearisation(np.where(pos, a, f0), np.where(pos, rate, np.nan))


def quadratic_form_psd(transfer, psd, forms, step: float) -> np.ndarray:
    """One-sided cross PSD of quadratic forms ``Q_i = X^T B_i X`` of a Gaussian vector process.

    ``X(t)`` (d components) is the response of transfer functions ``transfer`` to one scalar
    stationary Gaussian input of one-sided PSD ``psd``, both on the uniform grid
    ``f_k = k*step``, k = 1..N (nothing below ``step`` or above ``N*step``). By Isserlis'
    theorem the fluctuations of the forms have the covariance
    ``Cov(Q_i(t), Q_j(t + s)) = 2 tr(B_i R(s) B_j R(s)^T)``, ``R(s) = E[X(t) X(t + s)^T]``;
    R comes from the spectrum and the forms' spectrum back from their covariance by real FFTs
    on the period ``1/step`` (the frequencies of the products reach ``2*N*step``; their part
    above ``N*step`` is not returned). Q is uncorrelated with every linear functional of X
    (odd moments of a zero-mean Gaussian vanish).

    Parameters
    ----------
    transfer : (n, N, d) complex array
        X per unit input at each frequency (n independent cases, e.g. speeds).
    psd : (n, N) array
        One-sided PSD of the input [unit^2/Hz].
    forms : (n, q, d, d) array
        Symmetric matrices B_i.
    step : float
        Frequency step [Hz].

    Returns
    -------
    (n, N, q, q) complex array
        One-sided cross PSD ``G_ij(f_k)`` of the forms (Hermitian in i, j), with
        ``Cov(Q_i, Q_j) ~ sum_k Re G_ij(f_k) * step`` up to the products' part above the grid.
    """
    t = np.asarray(transfer)
    n, size, _ = t.shape
    # one-sided spectral matrix E[X_a conj(X_b)] = t_a conj(t_b) psd; R(s) = Re sum conj(.) e^{iws}
    spec = t[..., :, None].conj() * t[..., None, :] * psd[..., None, None]
    m = 4 * (size + 1)  # twice the spectrum's span: the products' frequencies do not alias
    pad = np.zeros((n, 1, *spec.shape[2:]), dtype=complex)
    r = np.fft.irfft(np.concatenate([pad, spec], axis=1), n=m, axis=1) * (0.5 * m * step)
    b = np.asarray(forms, dtype=float)
    brb = (b[:, :, None, None] @ r[:, None, None]) @ b[:, None, :, None]  # (n, i, j, m, d, d)
    cov = 2.0 * np.sum(brb * r[:, None, None], axis=(-1, -2))  # tr(B_i R B_j R^T)
    g = (2.0 / (m * step)) * np.conj(np.fft.rfft(cov, axis=-1))[..., 1 : size + 1]
    return np.moveaxis(g, -1, 1)
