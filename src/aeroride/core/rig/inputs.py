"""Post inputs of the rig: random road, measured profile, sine sweep, kerb strike.

Every input gives the front and rear post heights and rates ``(road, droad)``, each (len(t), 2)
[m, m/s], at any times t [s]. Road-like inputs reach the rear posts a wheelbase later,
``u_r(t) = u_f(t - L/V)`` (seed eq. 7); the sine sweep moves all posts in phase.

References
----------
ISO 8608:2016, Mechanical vibration - Road surface profiles - Reporting of measured data.
The seed paper, section 1.1 (four- and seven-post rig testing, sine sweep, kerb strike).
"""

from __future__ import annotations

import math
import sys
import warnings
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal, Protocol

import numpy as np
import scipy.fft
from scipy.interpolate import CubicSpline

from aeroride.core.enveloping import contact_filter_gain
from aeroride.core.rig.options import DEFAULT_BAND, MAX_HARMONICS, MAX_PROFILE_SAMPLES
from aeroride.errors import AeroRideWarning, InputError, LimitError, RoadProfileError

Amplitudes = Literal["deterministic", "rayleigh"]


class TemporalPSD(Protocol):
    """A road as the rig needs it: a one-sided temporal PSD [m^2/Hz] at speeds [m/s]."""

    def temporal_psd(self, freq, speed) -> np.ndarray: ...


_PACKAGE = str(Path(__file__).parents[2])  # .../aeroride, as the frames spell it


def user_stacklevel() -> int:
    """The ``stacklevel`` of the first caller outside aeroride, for ``warnings.warn`` in the
    function that calls this: a rig warning names the user's line (``rig.rig_test(car, v)``),
    not the package's internal call, and the same condition met through several internal calls
    of one user line is one warning (Python shows a warning once per text and line)."""
    frame = sys._getframe(1)
    level = 1
    while frame is not None and frame.f_code.co_filename.startswith(_PACKAGE):
        frame = frame.f_back  # type: ignore[assignment]
        level += 1
    return level


def _finite(value, what: str, *, positive: bool = True, zero: bool = False) -> float:
    """``value`` as a float, refused (InputError) when not finite or not > 0 (>= 0 with zero)."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{what}: expected a number, got {value!r}") from None
    if not math.isfinite(x):
        raise InputError(f"{what}: expected a finite number, got {value!r}")
    if positive and not (x > 0 or (zero and x == 0)):
        raise InputError(f"{what}: expected a value {'>=' if zero else '>'} 0, got {value!r}")
    return x


class RigInput:
    """Base of the post inputs. ``sample(t)`` returns (road, droad), each (len(t), 2) [m, m/s].

    ``duration`` is the recorded length [s]; ``warmup`` the time simulated before t = 0 (and not
    recorded) to let the start transient die out.
    """

    kind: str = "input"
    duration: float = 0.0
    warmup: float = 0.0

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
        raise NotImplementedError

    def too_long_hint(self) -> str:
        """How to shorten this input when a run of it exceeds the step limit."""
        return "use a shorter duration or a longer step"

    def enveloped(self, lengths: tuple[float, float], speed: float) -> RigInput:
        """The input as tyres of contact lengths (front, rear) [m] see it at ``speed`` [m/s].

        The base class and inputs that are not a road (the rig's sine sweep moves flat post
        pads, no wavelength passes under the tyre) return themselves. Road-like inputs
        (:class:`HarmonicInput`, :class:`KerbInput`) apply the moving average over the contact
        length (:mod:`aeroride.core.enveloping`). Always from the unfiltered road: calling it
        again replaces the filter, it never filters twice.
        """
        return self


@dataclass(frozen=True)
class ZeroInput(RigInput):
    """Posts at rest (free response, energy checks)."""

    duration: float = 1.0  # [s]
    warmup: float = 0.0  # [s]
    kind: str = "zero"

    def sample(self, t):
        z = np.zeros((np.size(t), 2))
        return z, z.copy()


def _fade(t, t0: float, t1: float):
    """Raised-cosine fade from 0 at t0 to 1 at t1, and its time derivative."""
    t = np.asarray(t, dtype=float)
    if t1 <= t0:
        return np.ones_like(t), np.zeros_like(t)
    w = np.where(t >= t1, 1.0, 0.0)  # the cosine's values at its ends, exactly
    dw = np.zeros_like(t)
    inside = (t > t0) & (t < t1)
    x = (t[inside] - t0) / (t1 - t0)
    w[inside] = 0.5 - 0.5 * np.cos(np.pi * x)
    dw[inside] = 0.5 * np.pi / (t1 - t0) * np.sin(np.pi * x)
    return w, dw


def _one_period(k: np.ndarray, coef: np.ndarray, m: int) -> np.ndarray:
    """Re sum_k coef_k exp(j 2 pi k i / m) at i = 0 .. m-1 (inverse FFT)."""
    spec = np.zeros(m // 2 + 1, dtype=complex)
    np.add.at(spec, k.astype(int), coef)
    return np.fft.irfft(spec, n=m) * (0.5 * m)


@dataclass(frozen=True, eq=False)
class HarmonicInput(RigInput):
    """A periodic road input as a sum of harmonics of 1/period (random road, measured profile).

    ``u_f(t) = w(t) * Re sum_k c_k exp(j 2 pi k t / P)`` with w a raised-cosine fade-in over the
    first half of the warm-up; the rear sees the same road a wheelbase later,
    ``u_r(t) = u_f(t - delay)`` (the fade included), with delay = L/V. Sampling is exact on a
    uniform grid of a whole number of samples per period (the rig's half-step grid, checked
    once per call): one period of the front and rear heights and rates by an inverse real FFT
    each (the rear rolled from the front when the delay is a whole number of samples), tiled,
    the fade applied on its rows only. Elsewhere an 8-times oversampled periodic cubic spline
    (relative error below 1e-6 in the 60 Hz band).
    """

    k: np.ndarray  # [-] harmonic numbers (integers > 0)
    coef: np.ndarray  # [m] complex amplitudes c_k of the front input
    period: float  # [s] P
    delay: float  # [s] rear input delay (L/V); 0 for in-phase inputs
    duration: float  # [s] recorded length
    warmup: float = 0.0  # [s] simulated before t = 0, fade-in over its first half
    kind: str = "road"
    band: tuple[float, float] | None = None  # [Hz] temporal band kept
    length: float | None = None  # [m] profile length (measured profiles)
    contact_length: tuple[float, float] = (0.0, 0.0)  # [m] tyre filter applied (front, rear)
    contact_gain: np.ndarray | None = None  # [-] (k, 2) its signed gain per harmonic and axle

    def enveloped(self, lengths: tuple[float, float], speed: float) -> HarmonicInput:
        """Each harmonic times the contact filter's gain ``sin(pi n l) / (pi n l)`` at
        n = f_k / V, per axle (exact: the moving average in space of the periodic road)."""
        lf, lr = (float(x) for x in lengths)
        if not speed > 0 or (lf == lr == 0.0 and self.contact_gain is None):
            return self
        if lf == 0.0 and lr == 0.0:
            return replace(self, contact_length=(0.0, 0.0), contact_gain=None)
        n = self.freq / float(speed)
        gain = np.column_stack([contact_filter_gain(n, lf), contact_filter_gain(n, lr)])
        return replace(self, contact_length=(lf, lr), contact_gain=gain)

    @property
    def freq(self) -> np.ndarray:
        """Harmonic frequencies [Hz]."""
        return self.k / self.period

    @property
    def rms(self) -> float:
        """RMS of the periodic input (no fade) [m]."""
        return float(np.sqrt(0.5 * np.sum(np.abs(self.coef) ** 2)))

    def _periodic(self, t: np.ndarray, coef: np.ndarray) -> np.ndarray:
        """Re sum_k coef_k exp(j w_k t) at any times t: an 8-times oversampled periodic cubic
        spline of one period (the times off a grid of a whole number of samples per period)."""
        t = np.asarray(t, dtype=float)
        if t.size == 0:
            return np.zeros(0)
        m = int(2 ** math.ceil(math.log2(max(16 * int(self.k.max()), 64))))
        one = _one_period(self.k, coef, m)
        tg = np.linspace(0.0, self.period, m + 1)
        spline = CubicSpline(tg, np.append(one, one[0]), bc_type="periodic")
        return spline(np.mod(t, self.period))

    def _axle_coef(self, i: int, shift: float) -> np.ndarray:
        """The harmonics of axle i (0 front, 1 rear) [m]: the contact filter's gain and the
        delay ``shift`` [s] as a phase."""
        c = self.coef if self.contact_gain is None else self.coef * self.contact_gain[:, i]
        return c * np.exp(-1j * (2 * np.pi * self.k / self.period) * shift) if shift else c

    def _samples_per_period(self, t: np.ndarray) -> int | None:
        """m when t is a uniform grid (rtol 1e-9) of a whole number m > 2 k_max of samples
        per period, else None (checked once per call)."""
        dt = _grid_step(t)
        if dt is None:
            return None
        m_float = self.period / dt
        m = round(m_float)
        return m if abs(m_float - m) < 1e-6 and m > 2 * int(self.k.max()) else None

    def _grid_rows(self, t0: float, dt: float, m: int) -> list[np.ndarray]:
        """One period (m,) each on the grid t0 + i*dt: front and rear heights, then their rates.

        An inverse real FFT per signal (scipy's, one row at a time: faster than numpy's and
        than its own batch of rows); the rear is the front rolled by d samples when the delay
        is a whole number d of samples and both axles see the same harmonics."""
        w_rad = 2 * np.pi * self.k / self.period
        start = np.exp(1j * 2 * np.pi * self.k * t0 / self.period)  # the grid starts at t0
        kk = self.k.astype(int)
        d = self.delay / dt
        same = self.contact_gain is None or np.array_equal(*self.contact_gain.T)
        whole = same and abs(d - round(d)) <= 1e-12 * max(1.0, abs(d))
        axles = (0,) if whole else (0, 1)
        spec = np.zeros((2 * len(axles), int(kk.max()) + 1), dtype=complex)
        for j, i in enumerate(axles):
            c = self._axle_coef(i, (0.0, self.delay)[i])
            np.add.at(spec[j], kk, c * start)
            np.add.at(spec[len(axles) + j], kk, (1j * w_rad * c) * start)
        # Re sum_k c_k exp(j 2 pi k i / m) = irfft(c / 2) without the 1/m ("forward" norm)
        rows = [scipy.fft.irfft(0.5 * row, n=m, norm="forward") for row in spec]
        if whole:  # u_r(t_i) = u_f(t_i - d dt) = u_f(t_{i-d}) on the periodic grid
            back = [np.roll(row, round(d)) for row in rows]
            return [rows[0], back[0], rows[1], back[1]]
        return rows

    def _sample_grid(self, t: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`sample` on a uniform grid of m samples per period: one period by inverse
        FFT, tiled, the fade applied where it is not 1 (its first rows)."""
        n = t.size
        rows = self._grid_rows(float(t[0]), float(t[1] - t[0]), m)
        out = np.empty((4, n))
        filled = min(n, m)
        for r, row in enumerate(rows):
            out[r, :filled] = row[:filled]
        while filled < n:  # periodic: copy what is there (a whole number of periods)
            c = min(filled, n - filled)
            out[:, filled : filled + c] = out[:, :c]
            filled += c
        t_lo, t_hi = -self.warmup, -0.5 * self.warmup
        if t_hi > t_lo:
            for i, shift in enumerate((0.0, self.delay)):
                # w = 1 and dw = 0 exactly from t - shift >= t_hi on: only the rows before
                last = n if t[1] < t[0] else min(n, int(np.searchsorted(t, t_hi + shift)) + 2)
                w, dw = _fade(t[:last] - shift, t_lo, t_hi)
                u = out[i, :last].copy()
                out[i, :last] = w * u
                out[2 + i, :last] = w * out[2 + i, :last] + dw * u
        return out[:2].T, out[2:].T

    def sample(self, t):
        """Front and rear heights and rates (len(t), 2) each [m, m/s] at the times t [s].

        Exact on a uniform grid of a whole number of samples per period (the rig's half-step
        grid): one period of the four signals by one batch of inverse real FFTs, tiled, the
        arrays column-major (each axle's column contiguous). Elsewhere the periodic spline of
        :meth:`_periodic` per axle."""
        t = np.asarray(t, dtype=float)
        m = self._samples_per_period(t) if t.ndim == 1 else None
        if m is not None:
            return self._sample_grid(t, m)
        w_rad = 2 * np.pi * self.k / self.period
        t0, t1 = -self.warmup, -0.5 * self.warmup
        out_u = np.empty((t.size, 2))
        out_du = np.empty((t.size, 2))
        for i, shift in enumerate((0.0, self.delay)):
            c = self._axle_coef(i, shift)
            u = self._periodic(t, c)
            du = self._periodic(t, 1j * w_rad * c)
            w, dw = _fade(t - shift, t0, t1)
            out_u[:, i] = w * u
            out_du[:, i] = w * du + dw * u
        return out_u, out_du


def _grid_step(t: np.ndarray) -> float | None:
    """The spacing [s] of t when t is a uniform grid of more than two times (every step within
    1e-9 of the first, relative), else None."""
    if t.size <= 2:
        return None
    d = np.diff(t)
    d0 = float(d[0])
    tol = 1e-9 * abs(d0)
    if d0 == 0.0 or not (d.max() - d0 <= tol and d0 - d.min() <= tol):
        return None
    return d0


def _harmonic_amplitudes(psd, df, rng, amplitudes: Amplitudes):
    if amplitudes == "deterministic":
        mag = np.sqrt(2.0 * psd * df)
    elif amplitudes == "rayleigh":
        # |c| Rayleigh with E|c|^2 = 2 G df: a Gaussian process sample
        mag = np.sqrt(psd * df) * np.sqrt(-2.0 * np.log1p(-rng.random(psd.size)))
    else:
        raise InputError(f"amplitudes {amplitudes!r}: expected 'deterministic' or 'rayleigh'")
    phase = rng.uniform(0.0, 2 * np.pi, psd.size)
    return mag * np.exp(1j * phase)


def _check_band(band) -> tuple[float, float]:
    try:
        f_lo, f_hi = (float(f) for f in band)
    except (TypeError, ValueError):
        raise InputError(f"band {band!r}: expected (low, high) [Hz]") from None
    if not (0 < f_lo < f_hi < math.inf):
        raise InputError(f"band {band}: expected 0 < low < high < inf [Hz]")
    return f_lo, f_hi


def _harmonic_numbers(duration: float, band: tuple[float, float]) -> np.ndarray:
    """Harmonic numbers k of the 1/duration grid inside the band, bounded before allocation."""
    f_lo, f_hi = band
    df = 1.0 / duration
    k_lo = max(1, math.ceil(f_lo / df - 1e-9))
    k_hi = math.floor(f_hi / df + 1e-9)
    count = k_hi - k_lo + 1
    if count > MAX_HARMONICS:
        longest = MAX_HARMONICS / (f_hi - f_lo)
        raise LimitError(
            f"a road record of {duration:.4g} s over {f_lo:g}-{f_hi:g} Hz needs {count:.3g} "
            f"harmonics; the limit is {MAX_HARMONICS:,} (a record of about {longest:.0f} s "
            "on this band): use a shorter duration or a narrower band"
        )
    if count < 2:
        raise InputError(
            f"a road record of {duration:.4g} s is too short for the band {f_lo:g}-{f_hi:g} Hz: "
            "fewer than 2 harmonics"
        )
    return np.arange(k_lo, k_hi + 1)


def road_input(
    road: TemporalPSD,
    speed: float,
    wheelbase: float,
    *,
    duration: float = 60.0,
    band: tuple[float, float] = DEFAULT_BAND,
    seed: int = 0,
    scale: float = 1.0,
    warmup: float = 3.0,
    amplitudes: Amplitudes = "deterministic",
) -> HarmonicInput:
    """A random road realisation of an ISO 8608 (or measured) PSD at a speed.

    Parameters
    ----------
    road : Road or MeasuredRoad
        Its ``temporal_psd(freq, speed)`` sets the harmonic amplitudes.
    speed : float
        Forward speed [m/s] (> 0).
    wheelbase : float
        L [m]; the rear input is delayed by L/V.
    duration : float
        Record length and period of the realisation [s]: harmonics at k/duration Hz.
    band : (f_lo, f_hi)
        Temporal band [Hz]; each harmonic carries the PSD integrated over its 1/T bin within
        the band, so the realisation's variance is the band integral of the PSD.
    seed : int
        Seed of the random phases (numpy ``default_rng``).
    scale : float
        Amplitude factor [-] (the PSD is scaled by scale**2), > 0.
    warmup : float
        Simulated before t = 0 [s], the road faded in over its first half.
    amplitudes : 'deterministic' or 'rayleigh'
        Deterministic: |c_k| = sqrt(2 G_k df), G_k the bin mean of the PSD, random phases
        only (the realisation has exactly the PSD's discrete spectrum). Rayleigh: random
        amplitudes too (a Gaussian sample).

    Returns
    -------
    HarmonicInput

    Notes
    -----
    ``u(t) = Re sum_k c_k exp(j 2 pi f_k t)``, f_k = k/T in the band, the rear input
    ``u(t - L/V)`` by a phase shift (exact delay, periodic record of period T).
    """
    speed = _finite(speed, "road input speed [m/s]")
    duration = _finite(duration, "road record duration [s]")
    scale = _finite(scale, "road amplitude scale [-]")
    warmup = _finite(warmup, "road warm-up [s]", zero=True)
    band = _check_band(band)
    k = _harmonic_numbers(duration, band)
    df = 1.0 / duration
    f_lo, f_hi = band
    # each harmonic carries the PSD integrated over its bin [f_k - df/2, f_k + df/2] clipped
    # to the band (Gauss-Legendre, 8 points), so the realisation's variance is the band's
    lo = np.maximum(k * df - 0.5 * df, f_lo)
    hi = np.minimum(k * df + 0.5 * df, f_hi)
    xg, wg = np.polynomial.legendre.leggauss(8)
    fq = 0.5 * (lo + hi)[:, None] + 0.5 * (hi - lo)[:, None] * xg[None, :]
    gq = road.temporal_psd(fq.ravel(), np.array([speed]))[0].reshape(fq.shape)
    g_bin = 0.5 * (hi - lo) * (gq @ wg) * scale**2  # [m^2] variance in each bin
    rng = np.random.default_rng(seed)
    coef = _harmonic_amplitudes(g_bin / df, df, rng, amplitudes)
    return HarmonicInput(
        k=k.astype(float),
        coef=coef,
        period=duration,
        delay=_finite(wheelbase, "wheelbase [m]") / speed,
        duration=duration,
        warmup=warmup,
        kind="road",
        band=band,
    )


def _profile_arrays(distance, elevation) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(distance, dtype=float)
    z = np.asarray(elevation, dtype=float)
    if x.ndim != 1 or x.shape != z.shape or x.size < 16:
        raise RoadProfileError("a road profile needs at least 16 points of distance and elevation")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(z))):
        raise RoadProfileError("road profile: distance and elevation must be finite")
    if np.any(np.diff(x) <= 0):
        raise RoadProfileError("road profile: distance must increase strictly")
    return x, z


def _resampled(x, z, detrend: bool, taper: float):
    """Profile on its median spacing, trend removed and ends tapered: (zu, spacing [m])."""
    from scipy.signal.windows import tukey

    dx = float(np.median(np.diff(x)))
    n_float = (x[-1] - x[0]) / dx + 1
    if n_float > MAX_PROFILE_SAMPLES:
        raise LimitError(
            f"a road profile of {x[-1] - x[0]:.4g} m at {dx:.3g} m spacing has {n_float:.3g} "
            f"samples; the limit is {MAX_PROFILE_SAMPLES:,}: resample it coarser or cut it"
        )
    n = round(n_float)  # samples; the profile closes after n*dx
    xu = x[0] + dx * np.arange(n)
    zu = np.interp(xu, x, z)
    zu = zu - (np.polyval(np.polyfit(xu, zu, 1), xu) if detrend else zu.mean())
    return zu * tukey(n, taper), dx


def profile_input(
    distance,
    elevation,
    speed: float,
    wheelbase: float,
    *,
    band: tuple[float, float] | None = DEFAULT_BAND,
    duration: float | None = None,
    warmup: float = 3.0,
    taper: float = 0.05,
    detrend: bool = True,
) -> HarmonicInput:
    """A measured road profile (elevation vs distance) as a periodic post input at a speed.

    The profile is resampled to its median spacing, its linear trend (grade; with ``detrend``,
    else its mean) removed, its ends tapered (Tukey window, ``taper`` share of the length) so
    that it closes on itself, and it is band-limited in time at that speed (spatial frequencies
    f/V for f in ``band`` [Hz]; None keeps all). One lap of the profile lasts length/V [s];
    ``duration`` [s] defaults to one lap. A record shorter than a lap plays only part of the
    profile: an :class:`~aeroride.errors.AeroRideWarning` says how much.

    Raises
    ------
    RoadProfileError
        Fewer than 16 points, non-finite values, distance not increasing, or nothing left to
        play (a flat profile, or no content in the band at this speed).
    """
    x, z = _profile_arrays(distance, elevation)
    speed = _finite(speed, "profile speed [m/s]")
    warmup = _finite(warmup, "profile warm-up [s]", zero=True)
    zu, dx = _resampled(x, z, detrend, taper)
    n = zu.size
    length = n * dx
    spec = np.fft.rfft(zu) / n * 2.0
    k = np.arange(spec.size, dtype=float)
    keep = k > 0
    if band is not None:
        f_lo, f_hi = _check_band(band)
        fk = k * speed / length
        keep &= (fk >= f_lo) & (fk <= f_hi)
    if n % 2 == 0:
        spec[-1] *= 0.5  # Nyquist bin counted once
    if not np.any(np.abs(spec[keep]) > 0):
        raise RoadProfileError(
            f"the road profile has no elevation content to play at {speed * 3.6:.4g} km/h "
            f"(flat, or nothing in the {band} Hz band once its trend is removed)"
        )
    if k[keep].max() > MAX_HARMONICS:
        raise LimitError(
            f"the road profile played at {speed * 3.6:.4g} km/h has harmonics up to number "
            f"{k[keep].max():.3g}; the limit is {MAX_HARMONICS:,}: give a band or cut the profile"
        )
    period = length / speed
    record = period if duration is None else _finite(duration, "profile duration [s]")
    if record < 0.95 * period:
        warnings.warn(
            f"the {length / 1e3:.4g} km road profile lasts {period:.4g} s at "
            f"{speed * 3.6:.4g} km/h; the {record:.4g} s record plays its first "
            f"{speed * record / 1e3:.4g} km ({100 * record / period:.3g} %)",
            AeroRideWarning,
            stacklevel=user_stacklevel(),
        )
    return HarmonicInput(
        k=k[keep],
        coef=spec[keep],
        period=period,
        delay=_finite(wheelbase, "wheelbase [m]") / speed,
        duration=record,
        warmup=warmup,
        kind="profile",
        band=None if band is None else (float(band[0]), float(band[1])),
        length=length,
    )


@dataclass(frozen=True)
class SweepInput(RigInput):
    """The rig's sine sweep, in phase under both axles (seed section 1.1).

    ``u = A(t) sin(theta(t))`` with the frequency rising from f_start to f_end [Hz] over
    ``sweep_time`` [s], linearly (law 'linear') or exponentially (law 'log'); the amplitude is
    either a constant displacement [m] or, with ``peak_velocity`` [m/s], A = v / (2 pi f(t)) (a
    constant-velocity sweep). A raised-cosine taper over the first period and the last
    ``taper_end`` seconds; then ``tail`` seconds at rest so the response dies out (the FRF
    estimate needs it).
    """

    f_start: float = 0.5  # [Hz]
    f_end: float = 30.0  # [Hz]
    sweep_time: float = 60.0  # [s]
    amplitude: float = 1e-3  # [m] used when peak_velocity is None
    peak_velocity: float | None = 0.03  # [m/s] constant-velocity sweep
    law: Literal["log", "linear"] = "log"
    tail: float = 2.0  # [s]
    taper_end: float = 0.25  # [s]
    warmup: float = 0.0
    kind: str = "sweep"

    def __post_init__(self) -> None:
        f0 = _finite(self.f_start, "sweep start frequency [Hz]")
        f1 = _finite(self.f_end, "sweep end frequency [Hz]")
        if not f0 < f1:
            raise InputError(f"sweep {f0:g}-{f1:g} Hz: expected 0 < f_start < f_end [Hz]")
        if self.law not in ("log", "linear"):
            raise InputError(f"sweep law {self.law!r}: expected 'log' or 'linear'")
        t = _finite(self.sweep_time, "sweep time [s]")
        _finite(self.tail, "sweep tail [s]", zero=True)
        taper = _finite(self.taper_end, "sweep end taper [s]", zero=True)
        if t < 1.0 / f0 + taper:
            raise InputError(
                f"sweep time {t:g} s: shorter than its start taper (one period at "
                f"{f0:g} Hz, {1 / f0:g} s) and end taper ({taper:g} s); expected at least "
                f"{1 / f0 + taper:g} s"
            )
        if self.peak_velocity is None:
            _finite(self.amplitude, "sweep amplitude [m]")
        else:
            _finite(self.peak_velocity, "sweep peak post velocity [m/s]")

    @property
    def duration(self) -> float:  # type: ignore[override]
        return self.sweep_time + self.tail

    def too_long_hint(self) -> str:
        return "use a shorter sweep time or a longer step"

    def frequency(self, t):
        """Instantaneous frequency [Hz] at times t [s] (clipped to the sweep)."""
        x = np.clip(np.asarray(t, dtype=float) / self.sweep_time, 0.0, 1.0)
        if self.law == "log":
            return self.f_start * (self.f_end / self.f_start) ** x
        return self.f_start + (self.f_end - self.f_start) * x

    def _amplitude(self, t, f, dfdt):
        """A(t) [m] and dA/dt [m/s]."""
        if self.peak_velocity is None:
            return np.full_like(t, self.amplitude), np.zeros_like(t)
        return (
            self.peak_velocity / (2 * np.pi * f),
            -self.peak_velocity * dfdt / (2 * np.pi * f**2),
        )

    def sample(self, t):
        t = np.asarray(t, dtype=float)
        ts = np.clip(t, 0.0, self.sweep_time)
        f0, f1, T = self.f_start, self.f_end, self.sweep_time
        f = self.frequency(t)
        if self.law == "log":
            r = math.log(f1 / f0) / T
            theta = 2 * np.pi * f0 * np.expm1(r * ts) / r
            dfdt = r * f
        else:
            theta = 2 * np.pi * (f0 * ts + 0.5 * (f1 - f0) / T * ts**2)
            dfdt = np.full_like(t, (f1 - f0) / T)
        amp, damp = self._amplitude(t, f, dfdt)
        w1, dw1 = _fade(t, 0.0, 1.0 / f0)
        w2, dw2 = _fade(-t, -T, -(T - self.taper_end))  # 1 before the end taper, 0 at T
        w, dw = w1 * w2, dw1 * w2 - w1 * dw2
        on = (t >= 0) & (t <= T)
        s, c = np.sin(theta), np.cos(theta)
        u = np.where(on, w * amp * s, 0.0)
        du = np.where(on, dw * amp * s + w * (damp * s + amp * 2 * np.pi * f * c), 0.0)
        return np.stack([u, u], axis=1), np.stack([du, du], axis=1)


def sweep_input(**kwargs) -> SweepInput:
    """The rig's in-phase sine sweep, the same on all four posts.

    Parameters
    ----------
    **kwargs
        :class:`SweepInput` fields by name: ``f_start``, ``f_end`` [Hz], ``sweep_time`` [s],
        ``amplitude`` [m] (used when ``peak_velocity`` is None), ``peak_velocity`` [m/s],
        ``law`` ('log' or 'linear'), ``tail`` and ``taper_end`` [s], ``warmup`` [s].

    Returns
    -------
    SweepInput
    """
    return SweepInput(**kwargs)


@dataclass(frozen=True)
class KerbInput(RigInput):
    """A kerb strike: a step of ``height`` [m] with a linear ramp of ``ramp_length`` metres, on
    the front posts at ``t_strike`` [s] and on the rear posts L/V later (seed section 1.1)."""

    height: float = 0.025  # [m]
    ramp_length: float = 0.2  # [m] of road, ramp time = ramp_length / V
    speed: float = 50.0  # [m/s]
    delay: float = 0.05  # [s] L/V
    t_strike: float = 0.2  # [s] front strike
    duration: float = 3.0  # [s]
    warmup: float = 0.0
    kind: str = "kerb"
    contact_length: tuple[float, float] = (0.0, 0.0)  # [m] tyre filter applied (front, rear)

    def enveloped(self, lengths: tuple[float, float], speed: float) -> KerbInput:
        """The kerb under tyres of contact lengths (front, rear) [m]: the moving average of
        the ramp over each length (closed form, see :meth:`sample`)."""
        lf, lr = (float(x) for x in lengths)
        if (lf, lr) == tuple(self.contact_length) or not speed > 0:
            return self
        return replace(self, contact_length=(lf, lr))

    @property
    def ramp_time(self) -> float:
        """Time the ramp takes under a tyre [s]."""
        return self.ramp_length / self.speed

    def too_long_hint(self) -> str:
        return (
            f"the strike lasts {self.ramp_time:.3g} s on the ramp and the rear posts follow "
            f"{self.delay:.3g} s later at {self.speed * 3.6:.4g} km/h: use a shorter ramp or a "
            "higher speed"
        )

    def sample(self, t):
        t = np.asarray(t, dtype=float)
        tr = self.ramp_time
        out_u = np.empty((t.size, 2))
        out_du = np.empty((t.size, 2))
        for i, t0 in enumerate((self.t_strike, self.t_strike + self.delay)):
            x = (t - t0) / tr
            w = self.contact_length[i] / self.ramp_length  # window in ramp lengths
            if w > 0.0:
                # (1/w) int_{x-w/2}^{x+w/2} clip(s, 0, 1) ds and its rate, exactly
                hi, lo = x + 0.5 * w, x - 0.5 * w
                out_u[:, i] = self.height * (_ramp_integral(hi) - _ramp_integral(lo)) / w
                rate = (np.clip(hi, 0.0, 1.0) - np.clip(lo, 0.0, 1.0)) / w
                out_du[:, i] = self.height / tr * rate
                continue
            out_u[:, i] = self.height * np.clip(x, 0.0, 1.0)
            out_du[:, i] = np.where((x > 0) & (x < 1), self.height / tr, 0.0)
        return out_u, out_du


def _ramp_integral(s: np.ndarray) -> np.ndarray:
    """``int_{-inf}^s clip(u, 0, 1) du``: 0, s^2 / 2, then s - 1/2."""
    c = np.clip(s, 0.0, 1.0)
    return 0.5 * c**2 + np.maximum(s - 1.0, 0.0)


def kerb_input(
    speed: float,
    wheelbase: float,
    *,
    height: float = 0.025,
    ramp_length: float = 0.2,
    t_strike: float = 0.2,
    settle: float = 2.5,
) -> KerbInput:
    """Kerb strike at a speed: front posts at ``t_strike``, rear posts L/V later.

    Parameters
    ----------
    speed : float
        Forward speed [m/s] (> 0); sets the ramp time and the rear delay.
    wheelbase : float
        L [m] (> 0).
    height : float
        Kerb height [m] (> 0).
    ramp_length : float
        Length of road over which the kerb rises [m] (> 0).
    t_strike : float
        Time of the front strike [s] (>= 0).
    settle : float
        Time recorded after the rear ramp ends [s] (>= 0).

    Returns
    -------
    KerbInput
        Its ``duration`` covers the strike, the rear delay, the ramp and ``settle``.

    Raises
    ------
    InputError
        A value that is not a finite number in its range.
    """
    speed = _finite(speed, "kerb strike speed [m/s]")
    height = _finite(height, "kerb height [m]")
    ramp_length = _finite(ramp_length, "kerb ramp length [m]")
    t_strike = _finite(t_strike, "kerb strike time [s]", zero=True)
    settle = _finite(settle, "kerb settling time [s]", zero=True)
    delay = _finite(wheelbase, "wheelbase [m]") / speed
    return KerbInput(
        height=height,
        ramp_length=ramp_length,
        speed=speed,
        delay=delay,
        t_strike=t_strike,
        duration=t_strike + delay + ramp_length / speed + settle,
    )
