"""Contact-load response of the full car on two coherent wheel tracks, and its RHPI.

The four road inputs lie on the road surface at the corners: the rears are the fronts delayed by
the wheelbase, tau = L/V, and the left and right paths are related by the road's coherency
(``aeroride.core.fullcar.road``). With the FRF per corner input ``H`` (outputs FL, FR, RL, RR)
and the delays ``D = diag(1, 1, e^-jwtau, e^-jwtau)``, the cross-spectral matrix of the outputs
is ``(H D) R (H D)^* * G(f)`` with ``R_ij = rho(f/V, |y_i - y_j|)`` and G the temporal PSD of one
track. Axle outputs are the left plus right loads; the car's index is the mean of the axles', as
for the half car. The variance is integrated by Simpson's rule on a uniform grid doubled until
every RMS changes by less than ``rtol``; the RHPI is the half car's window integral
(:func:`aeroride.core.rhpi.window_integral`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from aeroride.core.conventions import DEFAULT_BAND, DEFAULT_RTOL, MAX_FREQUENCY_POINTS, to_kph
from aeroride.core.fullcar import spectral
from aeroride.core.fullcar.car import CORNER_KEYS, CORNERS
from aeroride.core.fullcar.kernel import isotropic_w2
from aeroride.core.fullcar.linear import FullLinearModel, FullModesResult, full_modes
from aeroride.core.fullcar.road import Coherence
from aeroride.core.response import (
    liftoff_probability,
    liftoff_warnings,
    road_psd,
    simpson_weights,
    well_conditioned,
)
from aeroride.errors import ConvergenceError

# output rows: the four corners, then the axles (left + right)
OUTPUTS = np.array(
    [
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [1.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 1.0],
    ]
)
_BLOCK_VALUES = 2_000_000  # speed-frequency-state values held at once


def frf(lin: FullLinearModel, freq) -> np.ndarray:
    """Contact-load FRF per corner road input, no delay applied (n, f, 4 out, 4 in) [N/m].

    Pole-residue form per speed, ``Cs V diag(1/(jw - lambda)) V^-1 B + Ds + jw E``; a speed
    whose eigenvectors are ill-conditioned is solved directly.
    """
    omega = 2 * np.pi * np.asarray(freq, dtype=float)
    lam, vec = lin.eig
    ok = well_conditioned(vec)
    n = lam.shape[0]
    out = np.empty((n, omega.size, 4, 4), dtype=complex)
    if ok.any():
        cv = lin.Cs[ok] @ vec[ok]
        vb = np.linalg.solve(vec[ok], lin.B[ok].astype(complex))
        res = (cv.transpose(0, 2, 1)[:, :, :, None] * vb[:, :, None, :]).reshape(-1, 14, 16)
        pole = 1.0 / (1j * omega[None, :, None] - lam[ok][:, None, :])
        out[ok] = (pole @ res).reshape(-1, omega.size, 4, 4) + lin.Ds[ok][:, None]
    for k in np.flatnonzero(~ok):
        jw = 1j * omega[:, None, None]
        z = -(omega[:, None, None] ** 2) * lin.M[k] + jw * lin.C[k] + lin.K[k]
        qh = np.linalg.solve(z, lin.B0[k] + jw * lin.B1[k])
        sel = lin.Cs[k][:, :7], lin.Cs[k][:, 7:]
        du = lin.Ds[k] - sel[1] @ np.linalg.solve(lin.M[k], lin.B1[k])
        out[k] = (sel[0] + jw * sel[1]) @ qh + du
    if np.any(lin.E):
        out += 1j * omega[None, :, None, None] * lin.E[:, None]
    return out


def delayed(lin: FullLinearModel, h: np.ndarray, freq) -> np.ndarray:
    """``H D``: the rear inputs delayed by the wheelbase, zero at rest (n, f, 4, 4)."""
    omega = 2 * np.pi * np.asarray(freq, dtype=float)
    finite = np.isfinite(lin.tau)
    d = np.exp(-1j * omega[None, :] * np.where(finite, lin.tau, 0.0)[:, None])
    d[~finite] = 0.0
    out = h.copy()
    out[..., 2:] *= d[:, :, None, None]
    return out


def coherency_parts(lin: FullLinearModel, coh: Coherence, waviness: float, freq):
    """The four coherencies of the corner paths at ``f/V`` (n, f) each [-].

    ``(rho_f, rho_r, rho_s, rho_x)``: across the front and the rear axle, from a front path to
    the same side's rear path and to the other side's. The isotropic road and a coherency
    function see every lateral distance, also the ``|tf - tr|/2`` between a front wheel's path
    and the rear one's on the same side; a constant coherency relates the left and right paths
    only (each side one wheel path, ``rho_s = 1``). The isotropic road of ISO 8608's w = 2
    is evaluated by the compiled table of :func:`aeroride.core.fullcar.kernel.isotropic_w2`
    (to about 1e-11) when numba is in use.
    """
    full = lin.sweep.full_car
    tf, tr = full.track_front, full.track_rear
    v = np.where(lin.speed > 0, lin.speed, 1.0)
    n_sp = np.asarray(freq, dtype=float)[None, :] / v[:, None]
    done: dict[float, np.ndarray] = {}  # one evaluation per distinct lateral distance

    fast = coh.kind == "isotropic" and waviness == 2.0

    def rho(b: float) -> np.ndarray:
        if b not in done:
            table = isotropic_w2((2 * np.pi * b) / v, freq) if fast and b > 0 else None
            done[b] = coh.coherency(n_sp, b, waviness) if table is None else table
        return done[b]

    same = np.ones_like(n_sp) if coh.kind == "constant" else rho(abs(tf - tr) / 2)
    return rho(tf), rho(tr), same, rho((tf + tr) / 2)


def input_coherency(lin: FullLinearModel, coh: Coherence, waviness: float, freq) -> np.ndarray:
    """R (n, f, 4, 4): coherency of the road between the corner paths at ``f/V``.

    Built from :func:`coherency_parts` (the rules of the distances are there).
    """
    parts = coherency_parts(lin, coh, waviness, freq)
    r = spectral.input_spectra(parts, np.ones_like(parts[0]), symmetric=False)[0]
    return np.moveaxis(r, 3, 1)  # (n, f, 4, 4)


def input_gains(lin: FullLinearModel, freq) -> np.ndarray | None:
    """Contact-length filter gains of the four corner inputs (n, f, 4) when the front and rear
    tyre contact lengths differ, else None (equal lengths: the road is enveloped instead, as
    for the half car, :func:`aeroride.core.response.enveloped_road`).

    ``g = sin(pi n l) / (pi n l)`` at ``n = f/V`` per axle, the half car's filter, left and
    right alike.
    """
    car = lin.sweep.full_car.car
    lf, lr = car.front.tyre_contact_length, car.rear.tyre_contact_length
    if lf == lr:
        return None
    moving = lin.speed > 0
    n = np.asarray(freq, dtype=float)[None, :] / np.where(moving, lin.speed, 1.0)[:, None]
    gf, gr = np.sinc(n * lf), np.sinc(n * lr)
    return np.stack([gf, gf, gr, gr], axis=-1) * moving[:, None, None]


def enveloped(lin: FullLinearModel, road):
    """The road as the tyres see it when both contact lengths are equal (else itself)."""
    from aeroride.core.road import EnvelopedRoad

    car = lin.sweep.full_car.car
    lf, lr = car.front.tyre_contact_length, car.rear.tyre_contact_length
    if lf != lr or lf == 0.0 or isinstance(road, EnvelopedRoad):
        return road
    return EnvelopedRoad(road, lf)


def output_psd(lin: FullLinearModel, road, coh: Coherence, freq) -> np.ndarray:
    """Contact-load PSD of each output (n, f, 6) [N^2/Hz]: FL, FR, RL, RR, front, rear axle."""
    freq = np.asarray(freq, dtype=float)
    g = road_psd(road, freq, lin.speed)  # (n, f)
    out = np.empty((lin.speed.size, freq.size, 6))
    block = max(16, _BLOCK_VALUES // (14 * 16 * max(lin.speed.size, 1)))
    for start in range(0, freq.size, block):
        f = freq[start : start + block]
        h = frf(lin, f)
        gains = input_gains(lin, f)
        if gains is not None:
            h = h * gains[:, :, None, :]
        y = OUTPUTS @ delayed(lin, h, f)  # (n, fb, 6, 4)
        r = input_coherency(lin, coh, road.waviness, f)
        yr = y.real @ r, y.imag @ r  # R real and symmetric: Re(Y R Y^*) = Yr R Yr' + Yi R Yi'
        s = np.maximum((yr[0] * y.real + yr[1] * y.imag).sum(axis=-1), 0.0)
        out[:, start : start + block] = s * g[:, start : start + block, None]
    return out


class OutputSums:
    """Weighted sums over frequency of the PSDs of per-corner output groups, by the kernel.

    ``groups`` are ``(C, D, E)`` (n, 4, 14 / 4 / 4) maps of four corner outputs each (contact
    loads, wheel travels, ...); :meth:`sums` gives per group the corner sums and the axle-mean
    sums (:func:`aeroride.core.fullcar.spectral.corner_sums`). A mirror-symmetric model is
    split into its symmetric and anti-symmetric halves.
    """

    def __init__(self, lin: FullLinearModel, groups, road, coh: Coherence) -> None:
        self.lin, self.road, self.coh = lin, road, coh
        self.n_groups = len(groups)
        self.symmetric = spectral.mirror_symmetric(lin)
        self.systems = spectral.systems(lin, groups, self.symmetric)
        if self.symmetric and "eig" not in lin._cache:  # the halves' give the whole model's
            lin._cache.put("eig", spectral.full_eig(self.systems))

    def sums(self, freq, weights) -> tuple[np.ndarray, np.ndarray]:
        """(corner (n, nw, G, 4), axle mean (n, nw, G, 2)) weighted sums on the grid ``freq``."""
        freq = np.asarray(freq, dtype=float)
        weights = np.atleast_2d(weights)
        lin = self.lin
        n = lin.speed.size
        corner = np.zeros((n, weights.shape[0], self.n_groups, 4))
        mean = np.zeros((n, weights.shape[0], self.n_groups, 2))
        block = max(64, _BLOCK_VALUES // (16 * max(n, 1)))
        for start in range(0, freq.size, block):
            f = freq[start : start + block]
            g = road_psd(self.road, f, lin.speed)
            parts = coherency_parts(lin, self.coh, self.road.waviness, f)
            spectra = spectral.input_spectra(parts, g, self.symmetric)
            gains = input_gains(lin, f)
            if gains is not None:  # real gains per input: S_ij g_i g_j
                gi = gains[:, :, [0, 2]] if self.symmetric else gains
                for s in spectra:
                    s *= np.moveaxis(gi[:, :, :, None] * gi[:, :, None, :], 1, 3)
            c, m = spectral.corner_sums(
                self.systems,
                self.n_groups,
                f,
                lin.tau,
                spectra,
                weights[:, start : start + block],
                self.symmetric,
            )
            corner += c
            mean += m
        return corner, mean


def _load_sums(sums: OutputSums, freq, weights) -> np.ndarray:
    """(n, nw, 6): corners, then axles (left + right: four times the mean's PSD)."""
    corner, mean = sums.sums(freq, weights)
    return np.concatenate([corner[:, :, 0], 4.0 * mean[:, :, 0]], axis=-1)


def _start_points(lin: FullLinearModel, band, floor: int = 129) -> int:
    """First grid: four points per delay ripple, two per half-power width of the sharpest mode."""
    lam = lin.eig[0]
    fd = lam.imag / (2 * np.pi)
    sharp = (lam.real < 0) & (fd >= band[0]) & (fd <= band[1])
    width = np.where(sharp, -lam.real, np.inf).min(axis=1) / (2 * np.pi)
    with np.errstate(divide="ignore"):
        df = np.minimum(np.where(np.isfinite(lin.tau), 1 / (4 * lin.tau), np.inf), width)
    df = df[np.isfinite(df) & (lin.speed > 0)]
    need = (band[1] - band[0]) / df.min() + 1 if df.size else floor
    return int(2 ** np.ceil(np.log2(max(need, floor) - 1))) + 1


def _simpson(ends, odd, even, h):
    return (ends + 4.0 * odd + 2.0 * even) * h / 3.0


def load_sums(lin: FullLinearModel, road, coh: Coherence) -> OutputSums:
    """The contact-load sums of ``lin`` (one group: the four tyre loads)."""
    return OutputSums(lin, [(lin.Cs, lin.Ds, lin.E)], road, coh)


def converged_variance(lin, road, coh, band, rtol, valid, points=None, max_points=None, sums=None):
    """Variance (n, 6) [N^2] on a Simpson grid doubled until converged, and its size.

    With ``points`` the grid is that size and is not doubled. As for the half car only sums of
    the PSD over the end, odd and even points are kept: a doubling evaluates the new midpoints.
    ``sums`` is the model's :func:`load_sums` if already built.
    """
    max_points = MAX_FREQUENCY_POINTS if max_points is None else max_points
    sums = load_sums(lin, road, coh) if sums is None else sums
    if points is not None:
        freq = np.linspace(*band, int(points))
        return _load_sums(sums, freq, simpson_weights(freq))[:, 0], int(points)
    n0 = _start_points(lin, band)
    size = 2 * n0 - 1
    freq = np.linspace(*band, size)
    idx = np.arange(size)
    end = (idx == 0) | (idx == size - 1)
    labels = np.stack([end, idx % 2 == 1, (idx % 2 == 0) & ~end, idx % 4 == 2]).astype(float)
    ends, odd, even, odd_coarse = np.moveaxis(_load_sums(sums, freq, labels), 1, 0)
    h = (band[1] - band[0]) / (size - 1)
    var = _simpson(ends, odd_coarse, even - odd_coarse, 2.0 * h)
    first = True
    while True:
        if not first:
            mid = np.linspace(band[0] + 0.5 * h, band[1] - 0.5 * h, size - 1)
            odd, even = _load_sums(sums, mid, np.ones((1, mid.size)))[:, 0], odd + even
            size, h = 2 * size - 1, 0.5 * h
        first = False
        prev, var = var, _simpson(ends, odd, even, h)
        r0, r1 = np.sqrt(np.maximum(prev, 0.0)), np.sqrt(np.maximum(var, 0.0))
        with np.errstate(invalid="ignore", divide="ignore"):
            rel = np.where(r1 > 0, np.abs(r1 - r0) / np.where(r1 > 0, r1, 1.0), 0.0)
        change = float(np.where(valid[:, None], rel, 0.0).max())
        if change < rtol:
            return np.maximum(var, 0.0), size
        if size >= max_points:
            raise ConvergenceError(
                f"full car: contact-load RMS not converged on {size} frequency points (still "
                f"changes by {change:.2%}); raise max_points or rtol"
            )


@dataclass(frozen=True)
class FullResponseResult:
    """Contact-load RMS per speed (axis 0) and corner (FL, FR, RL, RR) or axle (front, rear)."""

    linear: FullLinearModel
    modes: FullModesResult
    band: tuple[float, float]  # [Hz]
    frequency_points: int
    variance: np.ndarray  # [N^2] (n, 6): FL, FR, RL, RR, front axle, rear axle
    valid: np.ndarray  # bool (n,) stable and off the ground
    warnings: tuple[str, ...] = ()
    road: object = None  # the road of one track as given (before the tyres' enveloping)
    coherence: Coherence | None = None  # the coherency of the wheel paths it was computed with

    @property
    def speed(self) -> np.ndarray:
        """Speeds [m/s] (n,)."""
        return self.linear.speed

    @property
    def speed_kph(self) -> np.ndarray:
        """Speeds [km/h] (n,)."""
        return np.asarray(to_kph(self.linear.speed))

    @property
    def rms_corner(self) -> np.ndarray:
        """Contact-load RMS of each corner [N] (n, 4); NaN where not valid."""
        return np.where(self.valid[:, None], np.sqrt(self.variance[:, :4]), np.nan)

    @property
    def rms_share(self) -> np.ndarray:
        """Corner RMS over the corner's mean contact load [-] (n, 4)."""
        return self.rms_corner / self.linear.sweep.contact_load

    def to_dataframe(self):
        """Per speed: validity and the RMS of every corner and axle [N] (pandas, lazily)."""
        from aeroride.core.frames import pandas

        pd = pandas()

        cols: dict = {"speed_kph": self.speed_kph, "valid": self.valid}
        for i, name in enumerate(CORNER_KEYS):
            cols[f"contact_load_rms_{name}_N"] = self.rms_corner[:, i]
        for i, name in enumerate(("front", "rear")):
            cols[f"contact_load_rms_{name}_axle_N"] = self.rms_axle[:, i]
        return pd.DataFrame(cols)

    @property
    def rms_axle(self) -> np.ndarray:
        """Contact-load RMS of each axle, left plus right loads [N] (n, 2); NaN where not valid."""
        return np.where(self.valid[:, None], np.sqrt(self.variance[:, 4:]), np.nan)


def full_response(
    lin: FullLinearModel,
    road,
    coherence: Coherence,
    *,
    band: tuple[float, float] = DEFAULT_BAND,
    rtol: float = DEFAULT_RTOL,
    points: int | None = None,
) -> FullResponseResult:
    """Contact-load RMS of every corner and axle at each speed.

    Parameters
    ----------
    lin : FullLinearModel
    road : RoadPSD
        The road of one track (``aeroride.iso8608('C')``, a measured road).
    coherence : Coherence
        Coherency between the wheel paths (``aeroride.core.fullcar.road.coherence``).
    band : (float, float)
        Frequency band [Hz].
    rtol : float
        Relative RMS change at a grid doubling below which the grid has converged.
    points : int, optional
        A fixed uniform grid of this many points (odd), not doubled.
    """
    given, road = road, enveloped(lin, road)
    sums = load_sums(lin, road, coherence)  # first: a symmetric car's halves give lin.eig
    md = full_modes(lin)
    valid = ~md.unstable & ~np.maximum.accumulate(lin.sweep.grounded)
    var, size = converged_variance(lin, road, coherence, band, rtol, valid, points, sums=sums)
    return FullResponseResult(
        linear=lin,
        modes=md,
        band=band,
        frequency_points=size,
        variance=var,
        valid=valid,
        warnings=_warnings(lin, md, var, valid),
        road=given,
        coherence=coherence,
    )


def rescaled(resp: FullResponseResult, road) -> FullResponseResult | None:
    """``resp`` moved onto another ISO 8608 road of the same shape, or None if it is not one.

    The response is linear in the road: on a road whose PSD is ``k`` times the analysed one at
    every spatial frequency (the same waviness and ``n0``, another level; the tyres' enveloping
    and the coherency do not depend on the level) every variance is ``k`` times, on the same
    converged grid (:func:`aeroride.core.rhpi.rescaled_response` for the half car). The result
    has no warnings of its own.
    """
    from aeroride.core.road import EnvelopedRoad, Road

    base = resp.road
    if isinstance(base, EnvelopedRoad) or isinstance(road, EnvelopedRoad):
        return None
    if not (isinstance(road, Road) and isinstance(base, Road)):
        return None
    if road.waviness != base.waviness or road.n0 != base.n0 or not base.level > 0:
        return None
    k = road.level / base.level
    return dataclasses.replace(resp, road=road, variance=resp.variance * k, warnings=())


def _warnings(lin, md, var, valid) -> tuple[str, ...]:
    out = []
    if md.unstable.any():
        at = ", ".join(f"{v:.0f}" for v in to_kph(lin.speed[md.unstable]))
        out.append(
            f"UNSTABLE linear full car (a root in the right half plane) at {at} km/h: no RMS "
            "is reported there"
        )
    # the half car's rule: the Gaussian lift-off probability of each corner above 1 %
    prob = np.where(valid[:, None], liftoff_probability(var[:, :4], lin.sweep.contact_load), 0.0)
    out.extend(liftoff_warnings(to_kph(lin.speed), prob, names=CORNERS))
    return tuple(out)
