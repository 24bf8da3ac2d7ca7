"""Fused contact-load variance kernel: FRF, wheelbase delay, road PSD and quadrature in one pass.

The FRF of each speed is taken in pole-residue form with the eight poles grouped in four pairs,
each pair a conjugate pair or two real roots, so that one real quadratic serves both::

    R1/(s - l1) + R2/(s - l2) = (a s + b) / (s**2 + p s + q),
    a = R1 + R2,  b = -(R1 l2 + R2 l1),  p = -(l1 + l2),  q = l1 l2

(exact algebra; p and q are real). At ``s = jw`` the denominator ``(q - w**2) + j p w`` is shared
by the four output/input entries of the pair: one real division per pair and frequency. The rear
road is the front one delayed by ``tau`` (``exp(-j w tau)``, by angle addition on blocks of 64
points as in :func:`aeroride.core.response.delay_factor`), the PSD is ``|H|**2`` times the road's
temporal PSD, and the kernel returns weighted sums of it (quadrature weights) without storing any
spectrum. The grid doubling of the convergence check in :mod:`aeroride.core.response` needs
only such sums (Simpson's rule from the sums over the end, odd and even points).

The compiled kernel uses numba (imported on first use, compiled once with ``cache=True``). The
same pair arithmetic also runs vectorised in numpy (:func:`fused_sums` with ``backend="numpy"``,
the compiled code's reference), but without numba :func:`variance_sums` takes the response
module's own numpy chain (``frf``, ``delayed_sum``, the road's PSD), which is faster in numpy.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

import numpy as np

__all__ = [
    "PairForm",
    "backend_in_use",
    "fused_sums",
    "numba_switched_off",
    "pair_form",
    "prefer",
    "road_factors",
    "row_pair_sums",
    "variance_sums",
]

_BLOCK = 64  # points per block of the delay's angle addition
_ENV = "AERORIDE_KERNEL"  # older spelling: "numpy" forces the numpy route, "numba" numba
_NO_NUMBA = "AERORIDE_NO_NUMBA"  # the documented switch: set (not "0") turns numba off
_BACKENDS = ("auto", "numba", "numpy")
_PREFERRED = ["auto"]  # what "auto" means inside prefer()


# --------------------------------------------------------------------------------------------
# pole pairs


class PairForm:
    """Pole pairs of the rows of a linear model (plain arrays, per speed on axis 0).

    Attributes
    ----------
    p, q : (m, 4) [1/s], [1/s^2] real coefficients of each pair's quadratic ``s^2 + p s + q``
    a, b : (m, 4, 4) complex [N/m, N/(m s)] numerators per pair and entry ``2*out + in``
    ok : (m,) bool rows whose poles pair up (conjugates exactly, real roots two by two)
    """

    __slots__ = ("a", "b", "ok", "p", "q")

    def __init__(self, p, q, a, b, ok):
        self.p, self.q, self.a, self.b, self.ok = p, q, a, b, ok


def pair_form(lam: np.ndarray, res: np.ndarray) -> PairForm:
    """Group poles ``lam`` (m, 8) and residues ``res`` (m, 8, 4) into quadratic pairs.

    Complex roots keep their LAPACK order (each root with ``Im > 0`` followed by its conjugate);
    real roots are moved behind them, in order, and paired two by two. A row whose roots do not
    pair that way (never for a real matrix from ``numpy.linalg.eig``) is flagged in ``ok``.
    """
    lam = np.asarray(lam, dtype=complex)
    res = np.asarray(res, dtype=complex)
    n = lam.shape[1]
    real = lam.imag == 0
    order = np.argsort(real, axis=1, kind="stable")
    lam_s = np.take_along_axis(lam, order, axis=1)
    res_s = np.take_along_axis(res, order[:, :, None], axis=1)
    l1, l2 = lam_s[:, 0::2], lam_s[:, 1::2]
    r1, r2 = res_s[:, 0::2], res_s[:, 1::2]
    conj_ok = (l1.imag == 0) | ((l1.imag > 0) & (l2 == np.conj(l1)))
    ok = (n % 2 == 0) & np.all(conj_ok & ((l1.imag == 0) == (l2.imag == 0)), axis=1)
    ssum, prod = l1 + l2, l1 * l2
    a = r1 + r2
    b = -(r1 * l2[:, :, None] + r2 * l1[:, :, None])
    return PairForm(-ssum.real, prod.real, a, b, ok)


# --------------------------------------------------------------------------------------------
# road


def road_factors(road, freq: np.ndarray, speed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The road's temporal PSD as ``scale[i] * shape[row, k]`` [m^2/Hz].

    A power-law :class:`~aeroride.core.road.Road` factors exactly,
    ``level * (f/(V n0))**-w / V = (level V**(w-1)) * (f/n0)**-w``: one row of ``shape`` for all
    speeds. Any other road is evaluated as it is (``shape`` (n, f), ``scale`` ones).

    Returns
    -------
    scale : (n,) [m^2/Hz per unit shape], zero at rest
    shape : (1, f) or (n, f)
    """
    from aeroride.core.road import Road

    speed = np.atleast_1d(np.asarray(speed, dtype=float))
    freq = np.asarray(freq, dtype=float)
    if type(road) is Road:
        moving = speed > 0
        v = np.where(moving, speed, 1.0)
        scale = np.where(moving, road.level * v ** (road.waviness - 1.0), 0.0)
        return scale, ((freq / road.n0) ** (-road.waviness))[None, :]
    return np.ones(speed.size), np.ascontiguousarray(road.temporal_psd(freq, speed), dtype=float)


# --------------------------------------------------------------------------------------------
# the delay


def _uniform(omega: np.ndarray) -> bool:
    nf = omega.size
    if nf < 2:
        return False
    step = (omega[-1] - omega[0]) / (nf - 1)
    return bool(np.allclose(np.diff(omega), step, rtol=1e-9, atol=0.0))


def delay_numpy(omega: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """``exp(-j omega tau)`` (m, f), zero where ``tau`` is infinite; blocks of 64 if uniform."""
    finite = np.isfinite(tau)
    t = np.where(finite, tau, 0.0)
    nf = omega.size
    if _uniform(omega):
        step = (omega[-1] - omega[0]) / (nf - 1)
        nb = -(-nf // _BLOCK)
        starts = omega[0] + step * float(_BLOCK) * np.arange(nb)
        offsets = step * np.arange(float(_BLOCK))
        e_start = np.exp(-1j * starts[None, :] * t[:, None])
        e_off = np.exp(-1j * offsets[None, :] * t[:, None])
        e = (e_start[:, :, None] * e_off[:, None, :]).reshape(t.size, nb * _BLOCK)[:, :nf]
    else:
        e = np.exp(-1j * omega[None, :] * t[:, None])
    e[~finite] = 0.0
    return e


# --------------------------------------------------------------------------------------------
# numpy route


def _sums_numpy(omega, p, q, a, b, d, e, tau, scale, shape, weights):
    """Vectorised twin of the compiled kernel: same arguments, same result (m, nw, 2).

    Real arithmetic throughout; the sums over the pairs are one real matrix product per speed:
    with ``1/d = xr + j xi``, ``(a s + b)/d`` at ``s = jw`` has the real part
    ``br xr - bi xi - w (ai xr + ar xi)`` and the imaginary part ``bi xr + br xi + w (ar xr -
    ai xi)``.
    """
    w = omega[None, None, :]
    dr = q[:, :, None] - w * w  # (m, P, f)
    di = p[:, :, None] * w
    s = 1.0 / (dr * dr + di * di)
    x = np.concatenate([dr * s, -di * s], axis=1)  # (m, 2P, f): xr, xi
    coef = np.concatenate(
        [
            np.concatenate([b.real, -b.imag], axis=1),  # rows: re part, times (xr, xi)
            np.concatenate([b.imag, b.real], axis=1),  # im part
            np.concatenate([a.imag, a.real], axis=1),  # -re / w
            np.concatenate([a.real, -a.imag], axis=1),  # im / w
        ],
        axis=2,
    ).transpose(0, 2, 1)  # (m, 16, 2P)
    y = coef @ x  # (m, 16, f)
    re = y[:, 0:4] - w * y[:, 8:12] + d[:, :, None]  # (m, 4 entries, f)
    im = y[:, 4:8] + w * (y[:, 12:16] + e[:, :, None])
    delay = delay_numpy(omega, tau)
    er, ei = delay.real[:, None, :], delay.imag[:, None, :]
    hr = re[:, 0::2] + (re[:, 1::2] * er - im[:, 1::2] * ei)  # (m, 2 out, f)
    hi = im[:, 0::2] + (re[:, 1::2] * ei + im[:, 1::2] * er)
    g = scale[:, None] * shape  # (m, f) or broadcast (1, f)
    psd = (hr * hr + hi * hi) * g[:, None, :]
    return (psd @ weights.T).transpose(0, 2, 1)  # (m, nw, 2)


# --------------------------------------------------------------------------------------------
# numba route: plain functions compiled on first use (numba resolves the _nb_* globals)


def _delay_row(omega, tau, uniform, er, ei):
    """Fill ``er + j ei = exp(-j omega tau)`` for one speed (zero if tau is infinite)."""
    nf = omega.size
    if not np.isfinite(tau):
        er[:] = 0.0
        ei[:] = 0.0
        return
    if not uniform:
        for k in range(nf):
            er[k] = np.cos(omega[k] * tau)
            ei[k] = -np.sin(omega[k] * tau)
        return
    step = (omega[nf - 1] - omega[0]) / (nf - 1)
    n_off = min(64, nf)
    cr = np.empty(n_off)
    ci = np.empty(n_off)
    for j in range(n_off):
        x = step * float(j) * tau
        cr[j] = np.cos(x)
        ci[j] = -np.sin(x)
    for k0 in range(0, nf, 64):
        x = (omega[0] + step * 64.0 * float(k0 // 64)) * tau
        sr, si = np.cos(x), -np.sin(x)
        for j in range(min(64, nf - k0)):
            er[k0 + j] = sr * cr[j] - si * ci[j]
            ei[k0 + j] = sr * ci[j] + si * cr[j]


def _accumulate_pair(omega, p, q, a, b, acc):
    """Add one pair's ``(a s + b)/(s^2 + p s + q)`` at ``s = j omega`` to ``acc`` (8, f).

    Rows of ``acc``: (re, im) of the entries 2*out + in. One loop over the frequencies with the
    coefficients in registers, which the compiler turns into SIMD code.
    """
    ar0, ar1, ar2, ar3 = a[0].real, a[1].real, a[2].real, a[3].real
    ai0, ai1, ai2, ai3 = a[0].imag, a[1].imag, a[2].imag, a[3].imag
    br0, br1, br2, br3 = b[0].real, b[1].real, b[2].real, b[3].real
    bi0, bi1, bi2, bi3 = b[0].imag, b[1].imag, b[2].imag, b[3].imag
    c0, c1, c2, c3, c4, c5, c6, c7 = acc[0], acc[1], acc[2], acc[3], acc[4], acc[5], acc[6], acc[7]
    for k in range(omega.size):
        w = omega[k]
        dr = q - w * w
        di = p * w
        s = 1.0 / (dr * dr + di * di)
        xr = dr * s
        xi = -di * s
        nr, ni = br0 - ai0 * w, bi0 + ar0 * w
        c0[k] += nr * xr - ni * xi
        c1[k] += nr * xi + ni * xr
        nr, ni = br1 - ai1 * w, bi1 + ar1 * w
        c2[k] += nr * xr - ni * xi
        c3[k] += nr * xi + ni * xr
        nr, ni = br2 - ai2 * w, bi2 + ar2 * w
        c4[k] += nr * xr - ni * xi
        c5[k] += nr * xi + ni * xr
        nr, ni = br3 - ai3 * w, bi3 + ar3 * w
        c6[k] += nr * xr - ni * xi
        c7[k] += nr * xi + ni * xr


def _psd_row(omega, acc, d, e, er, ei, scale, g, out_psd):
    """``out_psd[o, k] = |H_o0 + H_o1 exp(-j w tau)|^2 scale g[k]`` for one speed (SIMD loop)."""
    d0, d1, d2, d3 = d[0], d[1], d[2], d[3]
    e0, e1, e2, e3 = e[0], e[1], e[2], e[3]
    p0, p1 = out_psd[0], out_psd[1]
    for k in range(omega.size):
        w = omega[k]
        gk = scale * g[k]
        h0r = acc[0, k] + d0
        h0i = acc[1, k] + w * e0
        h1r = acc[2, k] + d1
        h1i = acc[3, k] + w * e1
        hr = h0r + (h1r * er[k] - h1i * ei[k])
        hi = h0i + (h1r * ei[k] + h1i * er[k])
        p0[k] = (hr * hr + hi * hi) * gk
        h0r = acc[4, k] + d2
        h0i = acc[5, k] + w * e2
        h1r = acc[6, k] + d3
        h1i = acc[7, k] + w * e3
        hr = h0r + (h1r * er[k] - h1i * ei[k])
        hi = h0i + (h1r * ei[k] + h1i * er[k])
        p1[k] = (hr * hr + hi * hi) * gk


def _pair_x(w, p, q):
    """``1/(q - w**2 + j p w)`` as (real, imag)."""
    dr = q - w * w
    di = p * w
    s = 1.0 / (dr * dr + di * di)
    return dr * s, -di * s


def _pair_term(w, xr, xi, ar, ai, br, bi):
    """``(a jw + b) (xr + j xi)`` as (real, imag): one pair's share of one entry."""
    nr = br - ai * w
    ni = bi + ar * w
    return nr * xr - ni * xi, nr * xi + ni * xr


def _entry(w, x, c):
    """One entry's sum over the four pairs; ``c`` its 16 coefficients (ar, ai, br, bi) x 4."""
    r0, i0 = _nb_pair_term(w, x[0], x[1], c[0], c[1], c[2], c[3])
    r1, i1 = _nb_pair_term(w, x[2], x[3], c[4], c[5], c[6], c[7])
    r2, i2 = _nb_pair_term(w, x[4], x[5], c[8], c[9], c[10], c[11])
    r3, i3 = _nb_pair_term(w, x[6], x[7], c[12], c[13], c[14], c[15])
    return ((r0 + r1) + r2) + r3, ((i0 + i1) + i2) + i3


def _coefficients(a, b, c):
    """The 16 coefficients (ar, ai, br, bi per pair) of entry ``c`` as a tuple."""
    return (
        a[0, c].real,
        a[0, c].imag,
        b[0, c].real,
        b[0, c].imag,
        a[1, c].real,
        a[1, c].imag,
        b[1, c].real,
        b[1, c].imag,
        a[2, c].real,
        a[2, c].imag,
        b[2, c].real,
        b[2, c].imag,
        a[3, c].real,
        a[3, c].imag,
        b[3, c].real,
        b[3, c].imag,
    )


def _psd_row4(omega, p, q, a, b, d, e, er, ei, scale, g, out_psd):
    """:func:`_accumulate_pair` of four pairs and :func:`_psd_row` in one loop: the usual case
    (eight states, four pairs), the same operations in the same order (the same result), with
    the pairs' coefficients in registers and no accumulator written to memory."""
    c0, c1 = _nb_coefficients(a, b, 0), _nb_coefficients(a, b, 1)
    c2, c3 = _nb_coefficients(a, b, 2), _nb_coefficients(a, b, 3)
    p0, p1, p2, p3 = p[0], p[1], p[2], p[3]
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    d0, d1, d2, d3 = d[0], d[1], d[2], d[3]
    e0, e1, e2, e3 = e[0], e[1], e[2], e[3]
    ps0, ps1 = out_psd[0], out_psd[1]
    for k in range(omega.size):
        w = omega[k]
        x = (
            *_nb_pair_x(w, p0, q0),
            *_nb_pair_x(w, p1, q1),
            *_nb_pair_x(w, p2, q2),
            *_nb_pair_x(w, p3, q3),
        )
        h0r, h0i = _nb_entry(w, x, c0)
        h1r, h1i = _nb_entry(w, x, c1)
        h2r, h2i = _nb_entry(w, x, c2)
        h3r, h3i = _nb_entry(w, x, c3)
        gk = scale * g[k]
        ps0[k] = (
            _nb_delayed_power(h0r + d0, h0i + w * e0, h1r + d1, h1i + w * e1, er[k], ei[k]) * gk
        )
        ps1[k] = (
            _nb_delayed_power(h2r + d2, h2i + w * e2, h3r + d3, h3i + w * e3, er[k], ei[k]) * gk
        )


def _psd_row8(omega, p, q, a, b, d, er, ei, scale, g, out_psd):
    """:func:`_psd_row4` of two pairs of rows at once (``a``, ``b`` (4, 8), ``d`` (8,),
    ``out_psd`` (4, f)): the pairs' denominators once per frequency for both, each entry the
    same operations as there (the same result)."""
    c0, c1 = _nb_coefficients(a, b, 0), _nb_coefficients(a, b, 1)
    c2, c3 = _nb_coefficients(a, b, 2), _nb_coefficients(a, b, 3)
    c4, c5 = _nb_coefficients(a, b, 4), _nb_coefficients(a, b, 5)
    c6, c7 = _nb_coefficients(a, b, 6), _nb_coefficients(a, b, 7)
    p0, p1, p2, p3 = p[0], p[1], p[2], p[3]
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    for k in range(omega.size):
        w = omega[k]
        x = (
            *_nb_pair_x(w, p0, q0),
            *_nb_pair_x(w, p1, q1),
            *_nb_pair_x(w, p2, q2),
            *_nb_pair_x(w, p3, q3),
        )
        gk = scale * g[k]
        h0r, h0i = _nb_entry(w, x, c0)
        h1r, h1i = _nb_entry(w, x, c1)
        out_psd[0, k] = _nb_delayed_power(h0r + d[0], h0i, h1r + d[1], h1i, er[k], ei[k]) * gk
        h0r, h0i = _nb_entry(w, x, c2)
        h1r, h1i = _nb_entry(w, x, c3)
        out_psd[1, k] = _nb_delayed_power(h0r + d[2], h0i, h1r + d[3], h1i, er[k], ei[k]) * gk
        h0r, h0i = _nb_entry(w, x, c4)
        h1r, h1i = _nb_entry(w, x, c5)
        out_psd[2, k] = _nb_delayed_power(h0r + d[4], h0i, h1r + d[5], h1i, er[k], ei[k]) * gk
        h0r, h0i = _nb_entry(w, x, c6)
        h1r, h1i = _nb_entry(w, x, c7)
        out_psd[3, k] = _nb_delayed_power(h0r + d[6], h0i, h1r + d[7], h1i, er[k], ei[k]) * gk


def _delayed_power(h0r, h0i, h1r, h1i, er, ei):
    """``|h0 + h1 (er + j ei)|**2``."""
    hr = h0r + (h1r * er - h1i * ei)
    hi = h0i + (h1r * ei + h1i * er)
    return hr * hr + hi * hi


def _weigh_row(psd, weights, out):
    """``out[j, o] = sum_k weights[j, k] psd[o, k]``."""
    for j in range(weights.shape[0]):
        wj = weights[j]
        s0 = 0.0
        s1 = 0.0
        for k in range(wj.size):
            s0 += wj[k] * psd[0, k]
            s1 += wj[k] * psd[1, k]
        out[j, 0] = s0
        out[j, 1] = s1


def _evenly_spaced(omega):
    """:func:`_uniform` in loops, for the compiled kernels: whether the grid ``omega`` (f,) is
    evenly spaced (to 1e-9 of its step), so that the delay's phasor advances by one rotation
    per point."""
    nf = omega.size
    if nf < 2:
        return False
    step = (omega[nf - 1] - omega[0]) / (nf - 1)
    for k in range(1, nf):
        if abs((omega[k] - omega[k - 1]) - step) > 1e-9 * abs(step):
            return False
    return True


def _sums_loops(omega, p, q, a, b, d, e, tau, scale, shape, weights):
    """Compiled kernel: (m, nw, 2) weighted sums of the contact-load PSD per speed."""
    m, npair = p.shape
    nf = omega.size
    uniform = _nb_uniform(omega)
    out = np.zeros((m, weights.shape[0], 2))
    acc = np.empty((8, nf))
    er = np.empty(nf)
    ei = np.empty(nf)
    psd = np.empty((2, nf))
    for i in range(m):
        if scale[i] == 0.0:
            continue  # at rest: the road PSD is zero
        _nb_delay_row(omega, tau[i], uniform, er, ei)
        row = 0 if shape.shape[0] == 1 else i
        if npair == 4:
            _nb_psd_row4(
                omega, p[i], q[i], a[i], b[i], d[i], e[i], er, ei, scale[i], shape[row], psd
            )
        else:
            acc[:, :] = 0.0
            for j in range(npair):
                _nb_accumulate_pair(omega, p[i, j], q[i, j], a[i, j], b[i, j], acc)
            _nb_psd_row(omega, acc, d[i], e[i], er, ei, scale[i], shape[row], psd)
        _nb_weigh_row(psd, weights, out[i])
    return out


def _rows_loops(omega, p, q, a, b, d, tau, scale, shape, weights, delays, delay_at, out):
    """:func:`_sums_loops` of R pairs of output rows on one grid, into ``out`` (m, R, nw, 2).

    ``a``, ``b`` (m, P, 4R) and ``d`` (m, 4R) hold the pairs of rows side by side (entries
    ``4*r + 2*out + in``); the delay of each speed is computed once for all of them, or taken
    from ``delays[:, delay_at[i]]`` (real, imaginary part) where ``delay_at`` is not empty. Each
    pair of rows takes the same operations as :func:`_sums_loops` (the same result), without
    the feedthrough rate term (``e = 0``)."""
    m, npair = p.shape
    nf = omega.size
    uniform = _nb_uniform(omega)
    acc = np.empty((8, nf))
    er_own = np.empty(nf)
    ei_own = np.empty(nf)
    psd = np.empty((2, nf))
    psd4 = np.empty((4, nf))
    e = np.zeros(4)
    for i in range(m):
        if scale[i] == 0.0:
            out[i] = 0.0
            continue
        if delay_at.size:  # the delays computed beforehand (:func:`delay_rows`)
            er, ei = delays[0, delay_at[i]], delays[1, delay_at[i]]
        else:
            er, ei = er_own, ei_own
            _nb_delay_row(omega, tau[i], uniform, er, ei)
        row = 0 if shape.shape[0] == 1 else i
        if npair == 4 and out.shape[1] == 2:
            _nb_psd_row8(omega, p[i], q[i], a[i], b[i], d[i], er, ei, scale[i], shape[row], psd4)
            _nb_weigh_row(psd4[0:2], weights, out[i, 0])
            _nb_weigh_row(psd4[2:4], weights, out[i, 1])
            continue
        for r in range(out.shape[1]):
            ar, br = a[i, :, 4 * r : 4 * r + 4], b[i, :, 4 * r : 4 * r + 4]
            dr = d[i, 4 * r : 4 * r + 4]
            if npair == 4:
                _nb_psd_row4(omega, p[i], q[i], ar, br, dr, e, er, ei, scale[i], shape[row], psd)
            else:
                acc[:, :] = 0.0
                for j in range(npair):
                    _nb_accumulate_pair(omega, p[i, j], q[i, j], ar[j], br[j], acc)
                _nb_psd_row(omega, acc, dr, e, er, ei, scale[i], shape[row], psd)
            _nb_weigh_row(psd, weights, out[i, r])


# the compiled kernel calls these names; until numba compiles them they are the plain functions
# (so ``_sums_loops`` also runs, slowly, as Python)
_nb_delay_row = _delay_row
_nb_uniform = _evenly_spaced
_nb_accumulate_pair = _accumulate_pair
_nb_psd_row = _psd_row
_nb_weigh_row = _weigh_row
_nb_psd_row4 = _psd_row4
_nb_psd_row8 = _psd_row8
_nb_pair_x = _pair_x
_nb_pair_term = _pair_term
_nb_entry = _entry
_nb_coefficients = _coefficients
_nb_delayed_power = _delayed_power

_COMPILED: dict = {}


def _numba_kernel():
    """The compiled kernel, or None without numba (import and compilation on first call)."""
    if "kernel" not in _COMPILED:
        try:
            import numba
        except ImportError:
            _COMPILED["kernel"] = None
        else:
            # IEEE division (no ZeroDivisionError check), which lets the loops vectorise; no
            # fastmath, so the arithmetic is the numpy route's to rounding
            jit = numba.njit(cache=True, nogil=True, error_model="numpy")
            g = globals()
            g["_nb_delay_row"] = jit(_delay_row)
            g["_nb_uniform"] = jit(_evenly_spaced)
            g["_nb_accumulate_pair"] = jit(_accumulate_pair)
            g["_nb_psd_row"] = jit(_psd_row)
            for name in ("pair_x", "pair_term", "entry", "coefficients", "delayed_power"):
                g[f"_nb_{name}"] = jit(g[f"_{name}"])
            g["_nb_psd_row4"] = jit(_psd_row4)
            g["_nb_psd_row8"] = jit(_psd_row8)
            # the quadrature sums may be reordered (positive terms: the order moves the result
            # by rounding only), which lets them vectorise too
            g["_nb_weigh_row"] = numba.njit(
                cache=True, nogil=True, error_model="numpy", fastmath={"reassoc"}
            )(_weigh_row)
            _COMPILED["kernel"] = jit(_sums_loops)
            _COMPILED["rows"] = jit(_rows_loops)
            _COMPILED["delays"] = jit(_delay_loops)
            g["_nb_root_order"], g["_nb_residue_row"] = jit(_root_order), jit(_residue_row)
            _COMPILED["pairs"] = jit(_pair_rows)
    return _COMPILED["kernel"]


def numba_switched_off() -> bool:
    """True when the environment turns numba off for the whole package.

    ``AERORIDE_NO_NUMBA`` set to anything but ``""`` or ``"0"`` is the switch; the older
    ``AERORIDE_KERNEL=numpy`` still works. The rig (:mod:`aeroride.core.rig.fast`) and the
    contact-load kernel both ask here.
    """
    return os.environ.get(_NO_NUMBA, "") not in ("", "0") or os.environ.get(_ENV) == "numpy"


def _environment_choice() -> str | None:
    """The backend the environment asks for, or None."""
    if os.environ.get(_ENV):
        return os.environ[_ENV]
    return "numpy" if numba_switched_off() else None


def backend_in_use(backend: str | None = None) -> str:
    """``"numba"`` or ``"numpy"``: what :func:`fused_sums` runs for ``backend`` (None: auto).

    Auto takes numba when it imports, unless the environment turns it off
    (``AERORIDE_NO_NUMBA=1``, or the older ``AERORIDE_KERNEL=numpy``; ``AERORIDE_KERNEL=numba``
    insists on it), or, without those, :func:`prefer` chose the backend.
    """
    choice = backend or _environment_choice() or _PREFERRED[-1]
    if choice not in _BACKENDS:
        raise ValueError(f"kernel backend {choice!r}: expected 'auto', 'numba' or 'numpy'")
    if choice == "numpy":
        return "numpy"
    if _numba_kernel() is None:
        if choice == "numba":
            raise ImportError("the numba kernel backend needs numba (pip install numba)")
        return "numpy"
    return "numba"


@contextlib.contextmanager
def prefer(backend: str) -> Iterator[None]:
    """Within the block, the automatic backend is ``backend`` (``"numpy"``, ``"numba"`` or
    ``"auto"``); an explicit ``backend=`` argument or the environment still wins.

    The compiled kernel costs about 0.3 s of import and 1.3 s of first call per process (numba's
    cache included): a process that analyses one car runs faster on the numpy route, one that
    analyses many setups on the compiled one. Nested blocks restore the outer choice.
    """
    if backend not in _BACKENDS:
        raise ValueError(f"kernel backend {backend!r}: expected 'auto', 'numba' or 'numpy'")
    _PREFERRED.append(backend)
    try:
        yield
    finally:
        _PREFERRED.pop()


# --------------------------------------------------------------------------------------------
# public entry points


def fused_sums(
    freq, pairs: PairForm, d, e, tau, scale, shape, weights, *, backend: str | None = None
) -> np.ndarray:
    """Weighted sums of the contact-load PSD per speed: ``(m, n_weights, 2 axles)`` [N^2].

    ``out[i, j, o] = sum_k weights[j, k] * |H_o0(f_k) + H_o1(f_k) exp(-j w_k tau_i)|^2 *
    scale[i] * shape[i or 0, k]``, with ``H`` the pair form of ``pairs`` plus ``d + j w e``.
    With Simpson weights this is the variance of each axle's contact load.

    Parameters
    ----------
    freq : (f,) [Hz] frequency grid (uniform grids get the blocked delay)
    pairs : PairForm of the m speeds (all rows must be ``ok``)
    d, e : (m, 2, 2) [N/m], [N*s/m] direct terms ``Ds`` and ``E`` (out, in)
    tau : (m,) [s] wheelbase delay, inf at rest
    scale, shape : road PSD factors from :func:`road_factors` (rows already selected)
    weights : (n_weights, f) [Hz] quadrature weights
    backend : "numba", "numpy" or None (auto, see :func:`backend_in_use`)
    """
    omega = 2.0 * np.pi * np.asarray(freq, dtype=float)
    weights = np.ascontiguousarray(np.atleast_2d(weights), dtype=float)
    m = pairs.p.shape[0]
    if weights.shape[1] != omega.size or shape.shape[-1] != omega.size:
        raise ValueError("fused_sums: weights and road shape need one column per frequency")
    if not np.all(pairs.ok):
        raise ValueError("fused_sums: every row must pair up (PairForm.ok); route the others")
    args = (
        omega,
        np.ascontiguousarray(pairs.p, dtype=float),
        np.ascontiguousarray(pairs.q, dtype=float),
        np.ascontiguousarray(pairs.a, dtype=complex),
        np.ascontiguousarray(pairs.b, dtype=complex),
        np.ascontiguousarray(np.reshape(d, (m, 4)), dtype=float),
        np.ascontiguousarray(np.reshape(e, (m, 4)), dtype=float),
        np.ascontiguousarray(tau, dtype=float),
        np.ascontiguousarray(scale, dtype=float),
        np.ascontiguousarray(np.atleast_2d(shape), dtype=float),
        weights,
    )
    if m == 0:
        return np.zeros((0, weights.shape[0], 2))
    if backend_in_use(backend) == "numba":
        return _numba_kernel()(*args)
    return _sums_numpy(*args)


def delay_rows(freq, tau) -> np.ndarray:
    """The wheelbase delays ``exp(-j w tau)`` of the speeds ``tau`` (m,) on ``freq``, as the
    compiled kernel computes them: (2, m, f), real and imaginary part (numpy's where numba is
    not in use), for :func:`row_pair_sums`' ``delays``."""
    omega = 2.0 * np.pi * np.asarray(freq, dtype=float)
    tau = np.asarray(tau, dtype=float)
    if backend_in_use() != "numba":
        e = delay_numpy(omega, tau)
        return np.stack([e.real, e.imag])
    out = np.empty((2, tau.size, omega.size))
    _COMPILED["delays"](omega, np.ascontiguousarray(tau), out)
    return out


def _delay_loops(omega, tau, out):
    """:func:`_delay_row` of every speed into ``out`` (2, m, f)."""
    uniform = _nb_uniform(omega)
    for i in range(tau.size):
        _nb_delay_row(omega, tau[i], uniform, out[0, i], out[1, i])


def row_pair_sums(
    freq, pairs: PairForm, d, tau, scale, shape, weights, delays=None, delay_at=None
) -> np.ndarray:
    """:func:`fused_sums` of R pairs of output rows at once: ``(m, R, n_weights, 2)`` [N^2].

    ``pairs.a``, ``pairs.b`` (m, P, 4R) and ``d`` (m, 2R, 2) hold the R pairs of rows in order
    (the layout of :func:`_compiled_pairs` for 2R rows), without the feedthrough rate term.
    Pair r of the result equals ``fused_sums`` of the entries ``4r .. 4r + 3`` and the rows
    ``2r, 2r + 1`` of ``d``; the compiled kernel computes the delay of a speed once for all of
    them (numba, else the numpy route of :func:`fused_sums` pair by pair). ``delays`` (2, k, f)
    from :func:`delay_rows` and ``delay_at`` (m,) int: the delays of the m speeds computed
    beforehand (the compiled route; the numpy one recomputes them).
    """
    m = pairs.p.shape[0]
    n_rows = pairs.a.shape[2] // 4
    weights = np.ascontiguousarray(np.atleast_2d(weights), dtype=float)
    d = np.reshape(d, (m, 4 * n_rows))
    out = np.zeros((m, n_rows, weights.shape[0], 2))
    if m == 0:
        return out
    if backend_in_use() != "numba":
        for r in range(n_rows):
            cut = slice(4 * r, 4 * r + 4)
            sub = PairForm(pairs.p, pairs.q, pairs.a[..., cut], pairs.b[..., cut], pairs.ok)
            dr = d[:, cut].reshape(m, 2, 2)
            out[:, r] = fused_sums(freq, sub, dr, np.zeros_like(dr), tau, scale, shape, weights)
        return out
    if weights.shape[1] != np.size(freq) or shape.shape[-1] != np.size(freq):
        raise ValueError("row_pair_sums: weights and road shape need one column per frequency")
    _COMPILED["rows"](
        2.0 * np.pi * np.asarray(freq, dtype=float),
        np.ascontiguousarray(pairs.p, dtype=float),
        np.ascontiguousarray(pairs.q, dtype=float),
        np.ascontiguousarray(pairs.a, dtype=complex),
        np.ascontiguousarray(pairs.b, dtype=complex),
        np.ascontiguousarray(d, dtype=float),
        np.ascontiguousarray(tau, dtype=float),
        np.ascontiguousarray(scale, dtype=float),
        np.ascontiguousarray(np.atleast_2d(shape), dtype=float),
        weights,
        np.zeros((2, 0, 0)) if delays is None else delays,
        np.zeros(0, dtype=np.int64) if delay_at is None else np.asarray(delay_at, dtype=np.int64),
        out,
    )
    return out


def _root_order(lam_n, order):
    """Complex roots first, in order, then the real ones (as :func:`pair_form` sorts them)."""
    k0 = 0
    for real in (False, True):
        for k in range(lam_n.size):
            if (lam_n[k].imag == 0) == real:
                order[k0] = k
                k0 += 1


def _residue_row(vec_n, inv_n, cs_n, bb_n, res):
    """``res[k, 2*o + i] = (Cs v_k)_o (w_k B)_i`` of one speed (:func:`~aeroride.core.response.
    residues`' layout)."""
    n8 = vec_n.shape[0]
    for k in range(n8):
        for o in range(cs_n.shape[0]):
            cv = 0j
            for j in range(n8):
                cv += cs_n[o, j] * vec_n[j, k]
            for i in range(2):
                vb = 0j
                for j in range(n8):
                    vb += inv_n[k, j] * bb_n[j, i]
                res[k, 2 * o + i] = cv * vb


_nb_root_order = _root_order  # the compiled ones once numba compiles (as above)
_nb_residue_row = _residue_row


def _pair_rows(lam, vec, inv, cs, bb, ok, p, q, a, b):
    """:func:`pair_form` of the residues of :func:`aeroride.core.response.residues`, speed by
    speed into p, q (m, 4) and a, b (m, 4, 2r) for the rows ``ok`` (bool (n,)) of the model
    (eigenvalues ``lam``, eigenvectors ``vec`` and their inverses ``inv``, r output rows ``cs``
    (n, r, 8), input map ``bb`` (n, 8, 2)). Returns whether each of them pairs up (m,)."""
    n8 = lam.shape[1]
    good = np.zeros(p.shape[0], dtype=np.bool_)
    order = np.empty(n8, dtype=np.int64)
    res = np.empty((n8, 2 * cs.shape[1]), dtype=np.complex128)
    m = 0
    for n in np.flatnonzero(ok):
        _nb_root_order(lam[n], order)
        _nb_residue_row(vec[n], inv[n], cs[n], bb[n], res)
        fine = n8 % 2 == 0
        for j in range(n8 // 2):
            l1, l2 = lam[n, order[2 * j]], lam[n, order[2 * j + 1]]
            fine = fine and (l1.imag == 0) == (l2.imag == 0)
            fine = fine and (l1.imag == 0 or (l1.imag > 0 and l2 == np.conj(l1)))
            p[m, j] = -(l1 + l2).real
            q[m, j] = (l1 * l2).real
            for c in range(res.shape[1]):
                r1, r2 = res[order[2 * j], c], res[order[2 * j + 1], c]
                a[m, j, c] = r1 + r2
                b[m, j, c] = -(r1 * l2 + r2 * l1)
        good[m] = fine
        m += 1
    return good


EIG_INVERSE = "eig_inverse"  # a model's cache key: conditioned_inverse of its eigenvectors


def _compiled_pairs(lin, cs=None):
    """``(rows, PairForm)`` of :func:`_pairs_of` by the compiled :func:`_pair_rows`, or None
    (no numba, or the numpy backend chosen).

    ``cs`` (n, r, 8): other output rows than the contact loads ``lin.Cs`` (the motion or ride
    height rows); the numerators are then (m, 4 pairs, 2r), entry ``2*row + input``, as
    :func:`pair_form` of their residues lays them out. ``rows`` are the speeds whose
    eigenvectors are well conditioned and whose poles pair up."""
    from aeroride.core.response import _COND_LIMIT

    if backend_in_use() != "numba" or "pairs" not in _COMPILED:
        return None
    lam, vec = lin.eig
    if lam.shape[1] % 2:
        return None
    # the eigenvector inverses, once per model (the contact-load and the motion rows share them)
    ok, inv = lin.cached(EIG_INVERSE, lambda: conditioned_inverse(vec, _COND_LIMIT))
    if inv is None:
        return None
    m, half = int(ok.sum()), lam.shape[1] // 2
    p, q = np.empty((m, half)), np.empty((m, half))
    cs = np.ascontiguousarray(lin.Cs if cs is None else cs, dtype=float)
    entries = 2 * cs.shape[1]
    a, b = np.empty((m, half, entries), dtype=complex), np.empty((m, half, entries), dtype=complex)
    bb = np.ascontiguousarray(lin.B, dtype=float)
    good = _COMPILED["pairs"](lam, vec, inv, cs, bb, ok, p, q, a, b)
    return np.flatnonzero(ok)[good], PairForm(p[good], q[good], a[good], b[good], good[good])


def _pairs_of(lin) -> tuple[np.ndarray, PairForm]:
    """Rows of ``lin`` that the kernel takes and their pair form (cached on the model).

    With numba the residues and their pairs come from one compiled pass (:func:`_pair_rows`,
    the same algebra as :func:`aeroride.core.response.residues` and :func:`pair_form`, its
    sums in another order: the pairs agree to rounding)."""

    def compute() -> tuple[np.ndarray, PairForm]:
        fast = _compiled_pairs(lin)
        if fast is not None:
            return fast
        from aeroride.core.response import residues

        ok, lam, res = residues(lin)
        pf = pair_form(lam, res)
        rows = np.flatnonzero(ok)[pf.ok]
        return rows, PairForm(pf.p[pf.ok], pf.q[pf.ok], pf.a[pf.ok], pf.b[pf.ok], pf.ok[pf.ok])

    return lin.cached("kernel_pairs", compute)


def variance_sums(lin, road, freq, weights, *, backend: str | None = None) -> np.ndarray:
    """Weighted sums of the contact-load PSD of every speed of ``lin``: (n, n_weights, 2) [N^2].

    With numba, the speeds whose eigenvectors are well conditioned and whose poles pair up go
    through the compiled kernel; the others (ill-conditioned, defective) through the direct
    batched solve (:func:`aeroride.core.response.frf_direct`) and the same delay and road PSD.
    Without numba (or ``backend="numpy"``) every speed takes the response module's numpy chain.

    Parameters
    ----------
    lin : LinearModel
    road : Road or MeasuredRoad (or anything with ``temporal_psd(freq, speed)``)
    freq : (f,) [Hz] grid
    weights : (n_weights, f) [Hz] quadrature weights, e.g. Simpson's
    backend : "numba", "numpy" or None (auto)

    Returns
    -------
    (n, n_weights, 2) array [N^2]: with Simpson weights, the variance per speed and axle.
    """
    freq = np.asarray(freq, dtype=float)
    weights = np.atleast_2d(np.asarray(weights, dtype=float))
    if backend_in_use(backend) == "numpy":
        return _chain_sums(lin, road, freq, weights)
    n = lin.speed.size
    rows, pairs = _pairs_of(lin)
    scale, shape = road_factors(road, freq, lin.speed)
    sel = shape if shape.shape[0] == 1 else shape[rows]
    out = np.empty((n, weights.shape[0], 2))
    out[rows] = fused_sums(
        freq,
        pairs,
        lin.Ds[rows],
        lin.E[rows],
        lin.tau[rows],
        scale[rows],
        sel,
        weights,
        backend=backend,
    )
    rest = np.ones(n, dtype=bool)
    rest[rows] = False
    if rest.any():
        out[rest] = _direct_sums(lin, rest, freq, scale[rest], shape, weights)
    return out


def _chain_sums(lin, road, freq, weights) -> np.ndarray:
    """The weighted PSD sums by the response module's numpy chain (the route without numba)."""
    from aeroride.core.response import _psd, frf

    psd = _psd(lin, lin.speed, road, freq, frf(lin, freq))
    return (psd.transpose(0, 2, 1) @ weights.T).transpose(0, 2, 1)


def _direct_sums(lin, rest, freq, scale, shape, weights) -> np.ndarray:
    """The weighted PSD sums of the rows ``rest`` (bool mask) by the direct batched solve."""
    from aeroride.core.response import _subset, frf_direct

    h_axle = frf_direct(_subset(lin, rest), freq)  # (r, f, 2, 2)
    delay = delay_numpy(2.0 * np.pi * freq, lin.tau[rest])
    h = h_axle[..., 0] + h_axle[..., 1] * delay[:, :, None]
    g = scale[:, None] * (shape if shape.shape[0] == 1 else shape[rest])
    psd = (h.real**2 + h.imag**2) * g[:, :, None]
    return np.einsum("rfo,wf->rwo", psd, weights)


def simpson_rows(freq: np.ndarray) -> np.ndarray:
    """Weights (3, f) on a uniform grid of 2k+1 points for one kernel pass of the first check.

    Row 0: Simpson on the even points (the grid of k+1 points); row 1: Simpson on all points;
    row 2: the running sum ``U`` of :func:`doubled_simpson` (1 at the ends, 2 inside).
    """
    nf = freq.size
    h = freq[1] - freq[0]
    w = np.empty((3, nf))
    w[0] = 0.0
    coarse = np.full((nf + 1) // 2, 2.0)
    coarse[1::2] = 4.0
    coarse[0] = coarse[-1] = 1.0
    w[0, 0::2] = coarse * (2.0 * h) / 3.0
    fine = np.full(nf, 2.0)
    fine[1::2] = 4.0
    fine[0] = fine[-1] = 1.0
    w[1] = fine * h / 3.0
    w[2] = 2.0
    w[2, 0] = w[2, -1] = 1.0
    return w


def well_conditioned_fast(vec: np.ndarray, limit: float) -> np.ndarray:
    """``numpy.linalg.cond(vec) < limit`` per matrix (bool (n,)), mostly without an SVD.

    ``cond_2(V) <= ||V||_F ||V^-1||_F``: where that bound is below ``limit`` the answer is yes;
    only the other matrices (none for a usual car) get the singular values. A batch with a
    singular matrix takes the SVD route for all.
    """
    return conditioned_inverse(vec, limit)[0]


def conditioned_inverse(vec: np.ndarray, limit: float) -> tuple[np.ndarray, np.ndarray | None]:
    """:func:`well_conditioned_fast`'s answer and the inverses it computed on the way (None for
    a batch with a singular matrix), so that a caller needs no second factorisation."""
    vec = np.asarray(vec)
    try:
        inv = np.linalg.inv(vec)
    except np.linalg.LinAlgError:
        return np.linalg.cond(vec) < limit, None
    with np.errstate(invalid="ignore", over="ignore"):
        bound = np.linalg.norm(vec, axis=(-2, -1)) * np.linalg.norm(inv, axis=(-2, -1))
    out = bound < limit
    unsure = ~out
    if unsure.any():
        out[unsure] = np.linalg.cond(vec[unsure]) < limit
    return out, inv
