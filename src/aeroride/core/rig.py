"""The virtual seven-post rig: time-domain simulation of the non-linear half car (issue 6).

The car runs at a constant speed V on posts that move its tyres: front input u_f(t), rear input
u_r(t) = u_f(t - L/V) for road-like inputs (seed eq. 7), the same in phase under both axles for
the rig's sine sweep. The model is the full non-linear one of ``aeroride.core.model`` (MODEL.md
section 3): bump-stop tables, the aeromap polynomials at the instantaneous effective ride heights
(induced angle of attack included), tyres that leave the ground (contact force clipped at zero),
aero loads acting on the sprung mass at the axles. The run starts in the quasi-static equilibrium
at that speed (``aeroride.core.quasistatic.sweep``), so the car is at rest on the posts at t = 0.

Integrator
----------
Classical fixed-step Runge-Kutta (RK4), explicit, vectorised over runs. The system is stiff only
mildly (the fastest mode is the wheel hop, 20-30 Hz with the bump stops closed, so omega*h is
about 0.2 at h = 1 ms, far inside RK4's stability limit of 2.8) and piecewise smooth (bump-stop
contact, tyre lift-off): an adaptive implicit solver would spend its time locating kinks. The
road height and rate are sampled exactly at the stage times (half steps), which is where tyre
damping needs the road velocity. The step is shown converged in ``tests/test_rig.py`` (halving
it changes the contact-load RMS by far less than 0.1 %). One run uses plain Python floats (no
numpy overhead per step, about 60 rig-seconds per wall-second); a batch of runs (speeds or
inputs) uses numpy arrays over the runs with the same code.

State order (``aeroride.core.model.STATE_NAMES``), from the static equilibrium at rest::

    x = (z_s, phi, z_uf, z_ur, dz_s, dphi, dz_uf, dz_ur)

References
----------
ISO 8608:2016, Mechanical vibration - Road surface profiles - Reporting of measured data.
The seed paper, section 1.1 (four- and seven-post rig testing, sine sweep, kerb strike).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline, PchipInterpolator

from aeroride.core.car import Car
from aeroride.core.model import equations_of_motion, suspension_travel
from aeroride.core.quasistatic import sweep
from aeroride.core.road import Road

__all__ = [
    "DEFAULT_BAND",
    "DEFAULT_STEP",
    "VECTOR_MIN_RUNS",
    "HarmonicInput",
    "KerbInput",
    "LinearComparison",
    "RigInput",
    "RigResult",
    "SweepInput",
    "ZeroInput",
    "compare_linear",
    "default_aeromap_range",
    "equilibrium_state",
    "kerb_input",
    "profile_input",
    "road_input",
    "sampling_error",
    "simulate",
    "simulate_batch",
    "sweep_input",
]

DEFAULT_BAND = (0.1, 60.0)  # [Hz] road band in time (seed section 4)
DEFAULT_STEP = 1e-3  # [s] integration step (converged: tests/test_rig.py)


# --------------------------------------------------------------------------------------------
# Inputs: front and rear road heights and rates, sampled on a uniform time grid
# --------------------------------------------------------------------------------------------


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
    x = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    w = 0.5 - 0.5 * np.cos(np.pi * x)
    inside = (t > t0) & (t < t1)
    dw = np.where(inside, 0.5 * np.pi / (t1 - t0) * np.sin(np.pi * x), 0.0)
    return w, dw


@dataclass(frozen=True, eq=False)
class HarmonicInput(RigInput):
    """A periodic road input as a sum of harmonics of 1/period (random road, measured profile).

    ``u_f(t) = w(t) * Re sum_k c_k exp(j 2 pi k t / P)`` with w a raised-cosine fade-in over the
    first half of the warm-up; the rear sees the same road a wheelbase later,
    ``u_r(t) = u_f(t - delay)`` (the fade included), with delay = L/V. Sampling is exact: an
    inverse FFT of one period when P is a whole number of samples, otherwise an 8-times
    oversampled periodic cubic spline (relative error below 1e-6 in the 60 Hz band).
    """

    k: np.ndarray  # [-] harmonic numbers (integers > 0)
    coef: np.ndarray  # [m] complex amplitudes c_k of the front input
    period: float  # [s] P
    delay: float  # [s] rear input delay (L/V); 0 for in-phase inputs
    duration: float  # [s] recorded length
    warmup: float = 0.0  # [s] simulated before t = 0, fade-in over its first half
    kind: str = "road"
    meta: dict = field(default_factory=dict)

    @property
    def freq(self) -> np.ndarray:
        """Harmonic frequencies [Hz]."""
        return self.k / self.period

    @property
    def rms(self) -> float:
        """RMS of the periodic input (no fade) [m]."""
        return float(np.sqrt(0.5 * np.sum(np.abs(self.coef) ** 2)))

    def _periodic(self, t: np.ndarray, coef: np.ndarray) -> np.ndarray:
        """Re sum_k coef_k exp(j w_k t) at the times t (any)."""
        t = np.asarray(t, dtype=float)
        if t.size == 0:
            return np.zeros(0)
        kmax = int(self.k.max())
        dt = np.diff(t)
        uniform = t.size > 2 and np.allclose(dt, dt[0], rtol=1e-9, atol=0.0)
        if uniform:
            m_float = self.period / dt[0]
            m = round(m_float)
            if abs(m_float - m) < 1e-6 and m > 2 * kmax:
                # one period on this grid, phase-shifted to start at t[0], then tiled
                c = coef * np.exp(1j * 2 * np.pi * self.k * t[0] / self.period)
                spec = np.zeros(m // 2 + 1, dtype=complex)
                np.add.at(spec, self.k.astype(int), c)
                one = np.fft.irfft(spec, n=m) * (0.5 * m)
                idx = np.arange(t.size) % m
                return one[idx]
        m = int(2 ** math.ceil(math.log2(max(16 * kmax, 64))))
        spec = np.zeros(m // 2 + 1, dtype=complex)
        np.add.at(spec, self.k.astype(int), coef)
        one = np.fft.irfft(spec, n=m) * (0.5 * m)
        tg = np.linspace(0.0, self.period, m + 1)
        spline = CubicSpline(tg, np.append(one, one[0]), bc_type="periodic")
        return spline(np.mod(t, self.period))

    def sample(self, t):
        t = np.asarray(t, dtype=float)
        w_rad = 2 * np.pi * self.k / self.period
        t0, t1 = -self.warmup, -0.5 * self.warmup
        out_u = np.empty((t.size, 2))
        out_du = np.empty((t.size, 2))
        for i, shift in enumerate((0.0, self.delay)):
            ts = t - shift
            c = self.coef * np.exp(-1j * w_rad * shift) if shift else self.coef
            # sample at t (the grid) with the delay folded into the phases: exact on the grid
            u = self._periodic(t, c)
            du = self._periodic(t, 1j * w_rad * c)
            w, dw = _fade(ts, t0, t1)
            out_u[:, i] = w * u
            out_du[:, i] = w * du + dw * u
        return out_u, out_du


def _harmonic_amplitudes(psd, df, rng, amplitudes: str):
    if amplitudes == "deterministic":
        mag = np.sqrt(2.0 * psd * df)
    elif amplitudes == "rayleigh":
        # |c| Rayleigh with E|c|^2 = 2 G df: a Gaussian process sample
        mag = np.sqrt(psd * df) * np.sqrt(-2.0 * np.log1p(-rng.random(psd.size)))
    else:
        raise ValueError(f"amplitudes {amplitudes!r}: expected 'deterministic' or 'rayleigh'")
    phase = rng.uniform(0.0, 2 * np.pi, psd.size)
    return mag * np.exp(1j * phase)


def road_input(
    road: Road,
    speed: float,
    wheelbase: float,
    *,
    duration: float = 60.0,
    band: tuple[float, float] = DEFAULT_BAND,
    seed: int = 0,
    scale: float = 1.0,
    warmup: float = 3.0,
    amplitudes: str = "deterministic",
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
        Amplitude factor (the PSD is scaled by scale**2).
    warmup : float
        Simulated before t = 0 [s], the road faded in over its first half.
    amplitudes : 'deterministic' or 'rayleigh'
        Deterministic: |c_k| = sqrt(2 G_k df), G_k the bin mean of the PSD, random phases
        only (the realisation has exactly the PSD's discrete spectrum). Rayleigh: random
        amplitudes too (a Gaussian sample).

    Notes
    -----
    ``u(t) = Re sum_k c_k exp(j 2 pi f_k t)``, f_k = k/T in the band, the rear input
    ``u(t - L/V)`` by a phase shift (exact delay, periodic record of period T).
    """
    if speed <= 0:
        raise ValueError("a road input needs a forward speed > 0")
    f_lo, f_hi = band
    if not (0 < f_lo < f_hi):
        raise ValueError(f"band {band}: expected 0 < low < high [Hz]")
    df = 1.0 / duration
    k = np.arange(max(1, math.ceil(f_lo / df - 1e-9)), math.floor(f_hi / df + 1e-9) + 1)
    if k.size < 2:
        raise ValueError("the record is too short for the band: fewer than 2 harmonics")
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
        delay=wheelbase / speed,
        duration=duration,
        warmup=warmup,
        kind="road",
        meta={"band": tuple(band), "seed": seed, "scale": scale, "amplitudes": amplitudes},
    )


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
    else its mean) removed, its ends
    tapered (Tukey window, ``taper`` share of the length) so that it closes on itself, and it is
    band-limited in time at that speed (spatial frequencies f/V for f in ``band``; None keeps
    all). One lap of the profile lasts length/V; ``duration`` defaults to one lap.
    """
    from scipy.signal.windows import tukey

    x = np.asarray(distance, dtype=float)
    z = np.asarray(elevation, dtype=float)
    if x.ndim != 1 or x.shape != z.shape or x.size < 16:
        raise ValueError("a road profile needs at least 16 points of distance and elevation")
    if np.any(np.diff(x) <= 0) or not np.all(np.isfinite(z)):
        raise ValueError("road profile: distance must increase strictly, elevation be finite")
    if speed <= 0:
        raise ValueError("a road input needs a forward speed > 0")
    dx = float(np.median(np.diff(x)))
    n = round((x[-1] - x[0]) / dx) + 1  # samples; the profile closes after n*dx
    xu = x[0] + dx * np.arange(n)
    zu = np.interp(xu, x, z)
    zu = zu - (np.polyval(np.polyfit(xu, zu, 1), xu) if detrend else zu.mean())
    zu = zu * tukey(n, taper)
    length = n * dx
    spec = np.fft.rfft(zu) / n * 2.0
    k = np.arange(spec.size, dtype=float)
    fk = k * speed / length
    keep = k > 0
    if band is not None:
        keep &= (fk >= band[0]) & (fk <= band[1])
    if n % 2 == 0:
        spec[-1] *= 0.5  # Nyquist bin counted once
    period = length / speed
    return HarmonicInput(
        k=k[keep],
        coef=spec[keep],
        period=period,
        delay=wheelbase / speed,
        duration=period if duration is None else duration,
        warmup=warmup,
        kind="profile",
        meta={"band": band, "length_m": length, "spacing_m": dx},
    )


@dataclass(frozen=True)
class SweepInput(RigInput):
    """The rig's sine sweep, in phase under both axles (seed section 1.1).

    ``u = A(t) sin(theta(t))`` with the frequency rising from f_start to f_end over
    ``sweep_time``, linearly (law 'linear') or exponentially (law 'log'); the amplitude is either
    a constant displacement or, with ``peak_velocity``, A = v / (2 pi f(t)) (a constant-velocity
    sweep). A raised-cosine taper over the first period and the last ``taper_end`` seconds; then
    ``tail`` seconds at rest so the response dies out (the FRF estimate needs it).
    """

    f_start: float = 0.5  # [Hz]
    f_end: float = 30.0  # [Hz]
    sweep_time: float = 60.0  # [s]
    amplitude: float = 1e-3  # [m] used when peak_velocity is None
    peak_velocity: float | None = 0.03  # [m/s] constant-velocity sweep
    law: str = "log"  # 'log' or 'linear'
    tail: float = 2.0  # [s]
    taper_end: float = 0.25  # [s]
    warmup: float = 0.0
    kind: str = "sweep"

    def __post_init__(self) -> None:
        if not (0 < self.f_start < self.f_end):
            raise ValueError("sweep: expected 0 < f_start < f_end [Hz]")
        if self.law not in ("log", "linear"):
            raise ValueError(f"sweep law {self.law!r}: expected 'log' or 'linear'")

    @property
    def duration(self) -> float:  # type: ignore[override]
        return self.sweep_time + self.tail

    def frequency(self, t):
        """Instantaneous frequency [Hz] at times t (clipped to the sweep)."""
        x = np.clip(np.asarray(t, dtype=float) / self.sweep_time, 0.0, 1.0)
        if self.law == "log":
            return self.f_start * (self.f_end / self.f_start) ** x
        return self.f_start + (self.f_end - self.f_start) * x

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
        if self.peak_velocity is None:
            amp = np.full_like(t, self.amplitude)
            damp = np.zeros_like(t)
        else:
            amp = self.peak_velocity / (2 * np.pi * f)
            damp = -self.peak_velocity * dfdt / (2 * np.pi * f**2)
        w1, dw1 = _fade(t, 0.0, 1.0 / f0)
        w2, dw2 = _fade(-t, -T, -(T - self.taper_end))  # 1 before the end taper, 0 at T
        w, dw = w1 * w2, dw1 * w2 - w1 * dw2
        on = (t >= 0) & (t <= T)
        s, c = np.sin(theta), np.cos(theta)
        u = np.where(on, w * amp * s, 0.0)
        du = np.where(on, dw * amp * s + w * (damp * s + amp * 2 * np.pi * f * c), 0.0)
        return np.stack([u, u], axis=1), np.stack([du, du], axis=1)


def sweep_input(**kwargs) -> SweepInput:
    """The rig's in-phase sine sweep (see :class:`SweepInput` for the parameters)."""
    return SweepInput(**kwargs)


@dataclass(frozen=True)
class KerbInput(RigInput):
    """A kerb strike: a step of ``height`` with a linear ramp of ``ramp_length`` metres, on the
    front posts at ``t_strike`` and on the rear posts L/V later (seed section 1.1)."""

    height: float = 0.025  # [m]
    ramp_length: float = 0.2  # [m] of road, ramp time = ramp_length / V
    speed: float = 50.0  # [m/s]
    delay: float = 0.05  # [s] L/V
    t_strike: float = 0.2  # [s] front strike
    duration: float = 3.0  # [s]
    warmup: float = 0.0
    kind: str = "kerb"

    @property
    def ramp_time(self) -> float:
        return self.ramp_length / self.speed

    def sample(self, t):
        t = np.asarray(t, dtype=float)
        tr = self.ramp_time
        out_u = np.empty((t.size, 2))
        out_du = np.empty((t.size, 2))
        for i, t0 in enumerate((self.t_strike, self.t_strike + self.delay)):
            x = (t - t0) / tr
            out_u[:, i] = self.height * np.clip(x, 0.0, 1.0)
            out_du[:, i] = np.where((x > 0) & (x < 1), self.height / tr, 0.0)
        return out_u, out_du


def kerb_input(
    speed: float,
    wheelbase: float,
    *,
    height: float = 0.025,
    ramp_length: float = 0.2,
    t_strike: float = 0.2,
    settle: float = 2.5,
) -> KerbInput:
    """Kerb strike at a speed: front at ``t_strike``, rear L/V later, then ``settle`` s."""
    if speed <= 0:
        raise ValueError("a kerb strike needs a forward speed > 0")
    delay = wheelbase / speed
    return KerbInput(
        height=height,
        ramp_length=ramp_length,
        speed=speed,
        delay=delay,
        t_strike=t_strike,
        duration=t_strike + delay + ramp_length / speed + settle,
    )


# --------------------------------------------------------------------------------------------
# The right-hand side, specialised for one car and written for floats or numpy arrays
# --------------------------------------------------------------------------------------------


def _element_bumps(axle):
    """(n*MR, MR, gap, PchipInterpolator) of the elements with a bump stop."""
    out = []
    for e in axle.springs:
        if e.bump_stop is None:
            continue
        p = PchipInterpolator(
            np.asarray(e.bump_stop.travel, float), np.asarray(e.bump_stop.force, float)
        )
        out.append((e.count * e.motion_ratio, e.motion_ratio, e.bump_stop_gap, p))
    return out


def _bump_scalar(elements):
    """Python-float bump-stop force at wheel travel s, summed over the elements (PCHIP)."""
    if not elements:
        return None
    tables = []
    for nmr, mr, gap, p in elements:
        xs = [float(v) for v in p.x]
        coefs = [tuple(float(c) for c in p.c[:, i]) for i in range(p.c.shape[1])]
        x_end = xs[-1]
        f_end = float(p(x_end))
        k_end = float(p.derivative()(x_end))
        tables.append((nmr, mr, gap, xs, coefs, x_end, f_end, k_end))
    br = bisect.bisect_right

    def bump(s):
        total = 0.0
        for nmr, mr, gap, xs, coefs, x_end, f_end, k_end in tables:
            x = mr * s - gap
            if x <= 0.0:
                continue
            if x > x_end:
                total += nmr * (f_end + k_end * (x - x_end))
            else:
                i = br(xs, x) - 1
                if i >= len(coefs):
                    i = len(coefs) - 1
                d = x - xs[i]
                c3, c2, c1, c0 = coefs[i]
                total += nmr * (((c3 * d + c2) * d + c1) * d + c0)
        return total

    return bump


def _bump_array(elements):
    """numpy version of :func:`_bump_scalar`."""
    if not elements:
        return None
    tables = []
    for nmr, mr, gap, p in elements:
        x_end = float(p.x[-1])
        tables.append(
            (nmr, mr, gap, p.x, p.c, x_end, float(p(x_end)), float(p.derivative()(x_end)))
        )

    def bump(s):
        total = 0.0
        for nmr, mr, gap, xs, c, x_end, f_end, k_end in tables:
            last = c.shape[1] - 1
            x = mr * s - gap
            i = np.minimum(np.maximum(np.searchsorted(xs, x, side="right") - 1, 0), last)
            d = x - xs[i]
            inside = ((c[0, i] * d + c[1, i]) * d + c[2, i]) * d + c[3, i]
            f = np.where(x <= 0.0, 0.0, np.where(x > x_end, f_end + k_end * (x - x_end), inside))
            total = total + nmr * f
        return total

    return bump


@dataclass(frozen=True)
class _Setup:
    """Per-run constants of the right-hand side (floats, or arrays over runs)."""

    qs: object  # [N] q*S for the aeromap (0 for steady aero)
    inv_v: object  # [s/m] 1/V (0 at rest)
    fa_const: object  # [N] (front, rear) constant aero loads (steady aero), else 0
    window: tuple = ((-np.inf, np.inf), (-np.inf, np.inf))  # [m] aeromap ride-height range


def _make_rhs(car: Car, setup: _Setup, *, lift_off: bool, aero_on_road: bool, vector: bool):
    """The accelerations (dd z_s, dd phi, dd z_uf, dd z_ur) of model.equations_of_motion."""
    a, b, g = car.a, car.b, car.gravity
    fr_, rr_ = car.front, car.rear
    w = car.sprung_mass * g / car.wheelbase
    fs0f, fs0r = w * b, w * a
    fc0f, fc0r = car.static_axle_loads
    kf = sum(e.wheel_rate for e in fr_.springs)
    kr = sum(e.wheel_rate for e in rr_.springs)
    cf, cr = fr_.damping, rr_.damping
    ktf, ktr = fr_.tyre_rate, rr_.tyre_rate
    ctf, ctr = fr_.tyre_damping, rr_.tyre_damping
    inv_ms, inv_i = 1.0 / car.sprung_mass, 1.0 / car.pitch_inertia
    inv_mf, inv_mr = 1.0 / fr_.unsprung_mass, 1.0 / rr_.unsprung_mass
    lq = car.induced_lever
    ae = car.aero
    hf0 = fr_.static_ride_height - ae.ride_height_reference_front
    hr0 = rr_.static_ride_height - ae.ride_height_reference_rear
    z0, zf1, zr1, zff, zrr, zfr = (float(v) for v in ae.downforce.as_array())
    if ae.balance is not None:
        b0, bf1, br1, bff, brr, bfr = (float(v) for v in ae.balance.as_array())
        m0 = mf1 = mr1 = mff = mrr = mfr = 0.0
    else:
        b0, bf1, br1, bff, brr, bfr = 1.0, 0.0, 0.0, 0.0, 0.0, 0.0
        m0, mf1, mr1, mff, mrr, mfr = (float(v) for v in ae.pitch_moment.as_array())
    road_k = 1.0 if aero_on_road else 0.0
    (lo_f, hi_f), (lo_r, hi_r) = setup.window
    lof, hif = lo_f - ae.ride_height_reference_front, hi_f - ae.ride_height_reference_front
    lor, hir = lo_r - ae.ride_height_reference_rear, hi_r - ae.ride_height_reference_rear
    qs, inv_v = setup.qs, setup.inv_v
    faf_c, far_c = setup.fa_const
    make = _bump_array if vector else _bump_scalar
    bump_f = make(_element_bumps(fr_))
    bump_r = make(_element_bumps(rr_))
    no_bump_f, no_bump_r = bump_f is None, bump_r is None
    minimum, maximum = np.minimum, np.maximum
    if vector:

        def pos(x):
            return maximum(x, 0.0)
    else:

        def pos(x):
            return x if x > 0.0 else 0.0

    def rhs(zs, ph, zf, zr, vs, vp, vf, vr, uf, ur, duf, dur):
        sf = zf - zs - a * ph
        sr = zr - zs + b * ph
        fsf = fs0f + kf * sf + cf * (vf - vs - a * vp)
        fsr = fs0r + kr * sr + cr * (vr - vs + b * vp)
        if not no_bump_f:
            fsf = fsf + bump_f(sf)
        if not no_bump_r:
            fsr = fsr + bump_r(sr)
        fcf = fc0f + ktf * (uf - zf) + ctf * (duf - vf)
        fcr = fc0r + ktr * (ur - zr) + ctr * (dur - vr)
        if lift_off:
            fcf = pos(fcf)
            fcr = pos(fcr)
        pe = ph + (lq * vp - vs) * inv_v
        dhf = hf0 + zs + a * pe - road_k * uf
        dhr = hr0 + zs - b * pe - road_k * ur
        if vector:
            dhf = minimum(maximum(dhf, lof), hif)
            dhr = minimum(maximum(dhr, lor), hir)
        else:
            dhf = lof if dhf < lof else (hif if dhf > hif else dhf)
            dhr = lor if dhr < lor else (hir if dhr > hir else dhr)
        ff, rr, fr = dhf * dhf, dhr * dhr, dhf * dhr
        cz = z0 + zf1 * dhf + zr1 * dhr + zff * ff + zrr * rr + zfr * fr
        czf = (b0 + bf1 * dhf + br1 * dhr + bff * ff + brr * rr + bfr * fr) * cz - (
            m0 + mf1 * dhf + mr1 * dhr + mff * ff + mrr * rr + mfr * fr
        )
        faf = faf_c + qs * czf
        far = far_c + qs * (cz - czf)
        return (
            (fsf + fsr - faf - far) * inv_ms - g,
            (a * (fsf - faf) - b * (fsr - far)) * inv_i,
            (fcf - fsf) * inv_mf - g,
            (fcr - fsr) * inv_mr - g,
        )

    return rhs


def _rk4(rhs, x0, uf, ur, duf, dur, h: float, n_steps: int, every: int, store):
    """Fixed-step RK4; road samples on the half-step grid (2*n_steps + 1 entries each).

    ``store(k, state)`` is called for steps 0, every, 2*every, ... (state before the step k).
    """
    zs, ph, zf, zr, vs, vp, vf, vr = x0
    hh, h6 = 0.5 * h, h / 6.0
    k_out = 0
    for i in range(n_steps):
        if i % every == 0:
            store(k_out, (zs, ph, zf, zr, vs, vp, vf, vr))
            k_out += 1
        j = 2 * i
        u0f, u0r, d0f, d0r = uf[j], ur[j], duf[j], dur[j]
        u1f, u1r, d1f, d1r = uf[j + 1], ur[j + 1], duf[j + 1], dur[j + 1]
        a1s, a1p, a1f, a1r = rhs(zs, ph, zf, zr, vs, vp, vf, vr, u0f, u0r, d0f, d0r)
        vs2, vp2, vf2, vr2 = vs + hh * a1s, vp + hh * a1p, vf + hh * a1f, vr + hh * a1r
        a2s, a2p, a2f, a2r = rhs(
            zs + hh * vs,
            ph + hh * vp,
            zf + hh * vf,
            zr + hh * vr,
            vs2,
            vp2,
            vf2,
            vr2,
            u1f,
            u1r,
            d1f,
            d1r,
        )
        vs3, vp3, vf3, vr3 = vs + hh * a2s, vp + hh * a2p, vf + hh * a2f, vr + hh * a2r
        a3s, a3p, a3f, a3r = rhs(
            zs + hh * vs2,
            ph + hh * vp2,
            zf + hh * vf2,
            zr + hh * vr2,
            vs3,
            vp3,
            vf3,
            vr3,
            u1f,
            u1r,
            d1f,
            d1r,
        )
        vs4, vp4, vf4, vr4 = vs + h * a3s, vp + h * a3p, vf + h * a3f, vr + h * a3r
        j2 = j + 2
        a4s, a4p, a4f, a4r = rhs(
            zs + h * vs3,
            ph + h * vp3,
            zf + h * vf3,
            zr + h * vr3,
            vs4,
            vp4,
            vf4,
            vr4,
            uf[j2],
            ur[j2],
            duf[j2],
            dur[j2],
        )
        zs = zs + h6 * (vs + 2.0 * (vs2 + vs3) + vs4)
        ph = ph + h6 * (vp + 2.0 * (vp2 + vp3) + vp4)
        zf = zf + h6 * (vf + 2.0 * (vf2 + vf3) + vf4)
        zr = zr + h6 * (vr + 2.0 * (vr2 + vr3) + vr4)
        vs = vs + h6 * (a1s + 2.0 * (a2s + a3s) + a4s)
        vp = vp + h6 * (a1p + 2.0 * (a2p + a3p) + a4p)
        vf = vf + h6 * (a1f + 2.0 * (a2f + a3f) + a4f)
        vr = vr + h6 * (a1r + 2.0 * (a2r + a3r) + a4r)
    if n_steps % every == 0:
        store(k_out, (zs, ph, zf, zr, vs, vp, vf, vr))


# --------------------------------------------------------------------------------------------
# Results and the public entry points
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class RigResult:
    """Time histories of one rig run. Axis 0 is time; axis 1, where present, the axle
    (0 front, 1 rear) or the state (``aeroride.core.model.STATE_NAMES`` order).

    Coordinates are from the static equilibrium at rest (as in ``aeroride.core.model``); ride
    heights are above the mean road plane (MODEL.md section 1), ``clearance`` above the road
    under each axle.
    """

    car: Car
    speed: float  # [m/s]
    input: RigInput
    step: float  # [s] integration step
    time: np.ndarray  # [s] (n,) from 0, output samples
    state: np.ndarray  # (n, 8) [m, rad, m/s, rad/s]
    road: np.ndarray  # [m] (n, 2) post heights under the front and rear tyres
    droad: np.ndarray  # [m/s] (n, 2) post velocities
    contact: np.ndarray  # [N] (n, 2) tyre contact loads (>= 0 with lift-off)
    suspension: np.ndarray  # [N] (n, 2) suspension forces at the wheel (static included)
    aero: np.ndarray  # [N] (n, 2) aero axle loads, down positive
    ride_height: np.ndarray  # [m] (n, 2) at the axles, above the mean road plane
    wheel_travel: np.ndarray  # [m] (n, 2) suspension travel from static, bump positive
    tyre_deflection: np.ndarray  # [m] (n, 2) z_road - z_u, compression from static at rest
    tyre_deflection_rate: np.ndarray  # [m/s] (n, 2)
    equilibrium: np.ndarray  # (8,) quasi-static state at this speed (t = 0)
    equilibrium_contact: np.ndarray  # [N] (2,) quasi-static contact loads
    equilibrium_ride_height: np.ndarray  # [m] (2,) quasi-static ride heights
    lift_off: bool = True
    aero_mode: str = "map"
    aero_on_road: bool = False

    @property
    def clearance(self) -> np.ndarray:
        """Ride height above the road under each axle [m] (n, 2)."""
        return self.ride_height - self.road

    @property
    def airborne(self) -> np.ndarray:
        """bool (n, 2): the tyre is off the ground (contact load zero)."""
        return self.contact <= 0.0

    @property
    def lift_off_share(self) -> np.ndarray:
        """Share of the time each tyre is off the ground (2,)."""
        return self.airborne.mean(axis=0)

    @property
    def any_lift_off_share(self) -> float:
        """Share of the time with at least one wheel off the ground."""
        return float(self.airborne.any(axis=1).mean())

    @property
    def contact_rms(self) -> np.ndarray:
        """RMS of the contact-load variation about its mean [N] (2,) (= std)."""
        return self.contact.std(axis=0)

    @property
    def diverged(self) -> bool:
        """The run blew up (non-finite state somewhere)."""
        return not bool(np.all(np.isfinite(self.state)))

    @property
    def pitch(self) -> np.ndarray:
        return self.state[:, 1]

    @property
    def heave(self) -> np.ndarray:
        return self.state[:, 0]


def equilibrium_state(car: Car, speed: float) -> np.ndarray:
    """The quasi-static state x (8,) at a speed, from :func:`aeroride.core.quasistatic.sweep`."""
    sw = sweep(car, np.array([float(speed)]))
    zu = -sw.tyre_deflection[0]
    return np.array([sw.heave[0], sw.pitch[0], zu[0], zu[1], 0.0, 0.0, 0.0, 0.0])


def _setup(car: Car, speeds: np.ndarray, aero_mode: str, x0s: np.ndarray):
    rho_s = car.aero.air_density * car.aero.reference_area
    q = 0.5 * rho_s * speeds**2
    inv_v = np.where(speeds > 0, 1.0 / np.where(speeds > 0, speeds, 1.0), 0.0)
    if aero_mode == "map":
        fa = (np.zeros_like(speeds), np.zeros_like(speeds))
        qs = q
    elif aero_mode == "steady":
        d = equations_of_motion(
            car,
            speeds,
            x0s[:, :4],
            x0s[:, 4:],
            np.zeros((speeds.size, 2)),
            np.zeros((speeds.size, 2)),
        )[3]
        fa = (d[:, 0], d[:, 1])
        qs = np.zeros_like(speeds)
    else:
        raise ValueError(f"aero mode {aero_mode!r}: expected 'map' or 'steady'")
    return qs, inv_v, fa


VECTOR_MIN_RUNS = 48  # below this many runs a loop of float runs is faster than numpy arrays


def default_aeromap_range(car: Car) -> tuple[tuple[float, float], tuple[float, float]]:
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


def _window(car: Car, aeromap_range):
    if aeromap_range is None:
        return ((-np.inf, np.inf), (-np.inf, np.inf))
    if isinstance(aeromap_range, str):
        if aeromap_range != "default":
            raise ValueError(f"aeromap_range {aeromap_range!r}: expected 'default', None or ranges")
        return default_aeromap_range(car)
    (a, b), (c, d) = aeromap_range
    return ((float(a), float(b)), (float(c), float(d)))


def _grid(inp: RigInput, step: float, every: int):
    n_warm = every * math.ceil(round(inp.warmup / step) / every)
    n_rec = round(inp.duration / step)
    n_steps = n_warm + every * math.ceil(n_rec / every)
    t_half = (np.arange(2 * n_steps + 1) - 2 * n_warm) * (0.5 * step)
    return n_warm, n_steps, t_half


def _integrate(car, speeds, x0s, road_u, road_du, n_steps, step, every, opts, vector):
    """Run RK4 for all runs; returns states (runs, n_out, 8)."""
    qs, inv_v, fa = _setup(car, speeds, opts["aero"], x0s)
    window = _window(car, opts["aeromap_range"])
    if vector:
        st = _Setup(qs=qs, inv_v=inv_v, fa_const=fa, window=window)
        cols = [road_u[:, 0, :], road_u[:, 1, :], road_du[:, 0, :], road_du[:, 1, :]]
        x0 = tuple(np.array(c) for c in x0s.T)
    else:
        st = _Setup(
            qs=float(qs[0]),
            inv_v=float(inv_v[0]),
            fa_const=(float(fa[0][0]), float(fa[1][0])),
            window=window,
        )
        cols = [
            road_u[:, 0, 0].tolist(),
            road_u[:, 1, 0].tolist(),
            road_du[:, 0, 0].tolist(),
            road_du[:, 1, 0].tolist(),
        ]
        x0 = tuple(float(v) for v in x0s[0])
    rhs = _make_rhs(
        car, st, lift_off=opts["lift_off"], aero_on_road=opts["aero_on_road"], vector=vector
    )
    n_out = n_steps // every + 1
    if vector:
        buf = np.empty((n_out, 8, speeds.size))

        def store(k, s):
            buf[k] = s

        with np.errstate(over="ignore", invalid="ignore"):
            _rk4(rhs, x0, *cols, step, n_steps, every, store)
        return np.moveaxis(buf, 2, 0)
    rows: list = []
    try:
        _rk4(rhs, x0, *cols, step, n_steps, every, lambda k, s: rows.append(s))
    except (OverflowError, ZeroDivisionError):
        pass  # diverged: the rest of the record is NaN
    out = np.full((1, n_out, 8), np.nan)
    if rows:
        out[0, : len(rows)] = np.asarray(rows, dtype=float)
    return out


def simulate_batch(
    car: Car,
    speeds,
    inputs,
    *,
    step: float = DEFAULT_STEP,
    output_step: float | None = None,
    lift_off: bool = True,
    aero: str = "map",
    aero_on_road: bool = False,
    aeromap_range="default",
    initial=None,
    vectorise: bool | None = None,
) -> tuple[RigResult, ...]:
    """Several rig runs of one car, vectorised over the runs.

    Parameters
    ----------
    car : Car
    speeds : array (n_runs,) [m/s]
        Forward speed of each run (aero loads, induced angle; the input carries its L/V delay).
    inputs : RigInput or sequence of n_runs RigInput
        Post inputs, recorded from t = 0 for their ``duration`` after their ``warmup``.
    step : float
        RK4 step [s]; ``output_step`` (default ``step``) must be a whole multiple of it.
    lift_off : bool
        Tyres leave the ground (contact load clipped at zero).
    aero : 'map' or 'steady'
        'map': the aeromap at the instantaneous effective ride heights; 'steady': constant
        quasi-static aero loads (a rig's low-rate air-spring actuators).
    aero_on_road : bool
        Evaluate the aeromap at the ride height above the post under each axle instead of above
        the mean road plane (MODEL.md's convention, and the linear model's).
    aeromap_range : 'default', None or ((front lo, hi), (rear lo, hi)) [m]
        Ride heights outside the range are clipped before the aeromap is evaluated
        (:func:`default_aeromap_range`); None uses the polynomial everywhere.
    initial : array (n_runs, 8) or (8,), optional
        Initial state; default the quasi-static equilibrium at each speed.
    vectorise : bool, optional
        Integrate all runs at once on numpy arrays (one common time grid) or one after the other
        on Python floats; default: arrays from ``VECTOR_MIN_RUNS`` (48) runs on.

    Returns
    -------
    tuple of RigResult, one per run. A run that diverges has NaN from then on
    (``RigResult.diverged``).
    """
    speeds = np.atleast_1d(np.asarray(speeds, dtype=float))
    n_runs = speeds.size
    if isinstance(inputs, RigInput):
        inputs = [inputs] * n_runs
    inputs = list(inputs)
    if len(inputs) != n_runs:
        raise ValueError(f"{len(inputs)} inputs for {n_runs} speeds")
    if np.any(speeds < 0) or not np.all(np.isfinite(speeds)):
        raise ValueError("speeds must be finite and >= 0")
    if not step > 0:
        raise ValueError("the step must be > 0")
    every = 1 if output_step is None else round(output_step / step)
    if every < 1 or abs(every * step - (output_step or step)) > 1e-9 * step:
        raise ValueError("output_step must be a whole multiple of step")
    if initial is None:
        sw = sweep(car, np.unique(speeds))
        idx = np.searchsorted(sw.speed, speeds)
        zu = -sw.tyre_deflection[idx]
        x0s = np.column_stack(
            [sw.heave[idx], sw.pitch[idx], zu[:, 0], zu[:, 1], np.zeros((n_runs, 4))]
        )
    else:
        x0s = np.broadcast_to(np.asarray(initial, dtype=float), (n_runs, 8)).copy()
    opts = dict(
        lift_off=lift_off, aero=aero, aero_on_road=aero_on_road, aeromap_range=aeromap_range
    )
    vector = n_runs >= VECTOR_MIN_RUNS if vectorise is None else bool(vectorise)
    runs = []  # (t_out, states, road, droad) per run
    if vector:
        # one grid for all: the longest warm-up and record
        class _Span:
            warmup = max(i.warmup for i in inputs)
            duration = max(i.duration for i in inputs)

        n_warm, n_steps, t_half = _grid(_Span, step, every)
        u = np.empty((t_half.size, 2, n_runs))
        du = np.empty_like(u)
        for r, inp in enumerate(inputs):
            u[:, :, r], du[:, :, r] = inp.sample(t_half)
        states = _integrate(car, speeds, x0s, u, du, n_steps, step, every, opts, True)
        for r in range(n_runs):
            runs.append((n_warm, states[r], u[:, :, r], du[:, :, r]))
    else:
        for r, inp in enumerate(inputs):
            n_warm, n_steps, t_half = _grid(inp, step, every)
            u, du = inp.sample(t_half)
            states = _integrate(
                car,
                speeds[r : r + 1],
                x0s[r : r + 1],
                u[:, :, None],
                du[:, :, None],
                n_steps,
                step,
                every,
                opts,
                False,
            )
            runs.append((n_warm, states[0], u, du))
    results = []
    for r, (n_warm, x, u, du) in enumerate(runs):
        k = np.arange(x.shape[0]) * every - n_warm  # step index relative to t = 0
        t = k * step
        keep = (k >= 0) & (t < inputs[r].duration - 1e-9 * step)
        half = 2 * (k[keep] + n_warm)
        results.append(
            _result(
                car,
                float(speeds[r]),
                inputs[r],
                step,
                t[keep],
                x[keep],
                u[half],
                du[half],
                x0s[r],
                opts,
            )
        )
    return tuple(results)


def _result(car, speed, inp, step, t, x, road, droad, x0, opts):
    from aeroride.core.model import aero_loads, effective_ride_heights

    q, dq = x[:, :4], x[:, 4:]
    with np.errstate(over="ignore", invalid="ignore"):
        _, fc, fs, _ = equations_of_motion(
            car, speed, q, dq, road, droad, lift_off=opts["lift_off"]
        )
        if opts["aero"] == "map":
            h = effective_ride_heights(car, speed, q, dq)
            if opts["aero_on_road"]:
                h = h - road
            (lf, hf), (lr, hr) = _window(car, opts["aeromap_range"])
            fa = aero_loads(car, speed, np.clip(h[:, 0], lf, hf), np.clip(h[:, 1], lr, hr))
        else:
            fa0 = _setup(car, np.array([speed]), "steady", x0[None])[2]
            fa = np.tile([fa0[0][0], fa0[1][0]], (t.size, 1))
    a, b = car.a, car.b
    h0 = np.array([car.front.static_ride_height, car.rear.static_ride_height])
    ride = h0 + np.column_stack([q[:, 0] + a * q[:, 1], q[:, 0] - b * q[:, 1]])
    z0 = np.zeros((1, 2))
    _, fc0, _, _ = equations_of_motion(car, speed, x0[:4][None], x0[4:][None], z0, z0)
    ride0 = h0 + np.array([x0[0] + a * x0[1], x0[0] - b * x0[1]])
    return RigResult(
        car=car,
        speed=speed,
        input=inp,
        step=step,
        time=t,
        state=x,
        road=road,
        droad=droad,
        contact=fc,
        suspension=fs,
        aero=fa,
        ride_height=ride,
        wheel_travel=suspension_travel(car, q),
        tyre_deflection=road - q[:, 2:4],
        tyre_deflection_rate=droad - dq[:, 2:4],
        equilibrium=np.asarray(x0, dtype=float),
        equilibrium_contact=fc0[0],
        equilibrium_ride_height=ride0,
        lift_off=opts["lift_off"],
        aero_mode=opts["aero"],
        aero_on_road=opts["aero_on_road"],
    )


def simulate(car: Car, speed: float, rig_input: RigInput, **kwargs) -> RigResult:
    """One rig run (see :func:`simulate_batch` for the keyword arguments)."""
    return simulate_batch(car, [speed], [rig_input], **kwargs)[0]


# --------------------------------------------------------------------------------------------
# Linear vs non-linear (issue 6 item 3)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _ScaledRoad:
    """A road whose PSD is scaled by ``factor`` (amplitude scale squared)."""

    road: object
    factor: float

    def temporal_psd(self, freq, speed):
        return self.road.temporal_psd(freq, speed) * self.factor

    @property
    def level(self) -> float:
        return self.road.level * self.factor

    @property
    def waviness(self) -> float:
        return self.road.waviness

    @property
    def name(self) -> str:
        return f"{getattr(self.road, 'name', 'road')} x {math.sqrt(self.factor):.3g}"


@dataclass(frozen=True, eq=False)
class LinearComparison:
    """Contact-load RMS on the same random road, non-linear rig vs linearised model, per speed.

    Axis 0 is the speed, axis 1 the axle (0 front, 1 rear).
    """

    speed: np.ndarray  # [m/s] (n,)
    rms_rig: np.ndarray  # [N] (n, 2) std of the simulated contact load
    rms_linear: np.ndarray  # [N] (n, 2) linearised RMS over the same band (aeroride.response)
    mean_contact: np.ndarray  # [N] (n, 2) quasi-static contact load
    lift_off_share: np.ndarray  # [-] (n, 2) share of the time the tyre is off the ground
    any_lift_off_share: np.ndarray  # [-] (n,) share of the time with a wheel off the ground
    bandwidth: np.ndarray  # [Hz] (n, 2) statistical bandwidth B_e of the linear contact load
    sampling_error: np.ndarray  # [-] (n, 2) relative standard error of a Gaussian RMS estimate
    diverged: np.ndarray  # bool (n,)
    duration: float  # [s] record length
    scale: float  # road amplitude scale
    amplitudes: str  # 'deterministic' or 'rayleigh'
    aero_on_road: bool
    runs: tuple = field(default=(), repr=False)  # the RigResult of each speed

    @property
    def speed_kph(self) -> np.ndarray:
        return self.speed * 3.6

    @property
    def ratio(self) -> np.ndarray:
        """Rig RMS over linear RMS (n, 2)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return self.rms_rig / self.rms_linear

    @property
    def agrees(self) -> np.ndarray:
        """bool (n, 2): |ratio - 1| within three standard errors of the record."""
        return np.abs(self.ratio - 1.0) <= 3.0 * self.sampling_error


def sampling_error(psd, freq, duration: float):
    """Relative standard error of an RMS estimated from a record, and the bandwidth.

    For a Gaussian process of one-sided PSD G(f) recorded over T, the mean-square estimate has
    variance ``(1/T) * int G^2 df``, so its relative standard error is ``1/sqrt(B_e T)`` with the
    statistical bandwidth ``B_e = (int G df)^2 / int G^2 df``; the RMS has half of it,
    ``eps = 1 / (2 sqrt(B_e T))`` (Bendat and Piersol, Random Data, section 8.2, for band-limited
    white noise B_e = B).

    Parameters
    ----------
    psd : array (..., f) [any^2/Hz], freq : array (f,) [Hz], duration : float [s]

    Returns
    -------
    eps : array (...) [-], bandwidth : array (...) [Hz]
    """
    from scipy.integrate import trapezoid

    psd = np.asarray(psd, dtype=float)
    m1 = trapezoid(psd, x=freq, axis=-1)
    m2 = trapezoid(psd**2, x=freq, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        be = np.where(m2 > 0, m1**2 / np.where(m2 > 0, m2, 1.0), np.nan)
        return 1.0 / (2.0 * np.sqrt(be * duration)), be


def _linear_on_road(lin, road, freq):
    """Contact-load PSD of the linear model when the aeromap sees the height above the road."""
    from aeroride.core.response import delayed_sum, frf_direct

    car = lin.sweep.car
    p = np.array([[1.0, car.a, 0.0, 0.0], [1.0, -car.b, 0.0, 0.0]])
    h = lin.sweep.ride_height
    _, _, dczf, dczr = car.aero.axle_coefficients(h[:, 0], h[:, 1])
    dcz = np.stack([np.stack(dczf, axis=-1), np.stack(dczr, axis=-1)], axis=1)
    g = 0.5 * car.aero.air_density * car.aero.reference_area * lin.speed[:, None, None] ** 2 * dcz
    import dataclasses

    lin2 = dataclasses.replace(lin, B0=lin.B0 + np.einsum("ia,nij->naj", p, g))
    hh = delayed_sum(frf_direct(lin2, freq), freq, lin.tau)
    return np.abs(hh) ** 2 * road.temporal_psd(freq, lin.speed)[:, :, None]


def compare_linear(
    car: Car,
    speeds,
    road=None,
    *,
    duration: float = 60.0,
    band: tuple[float, float] = DEFAULT_BAND,
    seed: int = 0,
    scale: float = 1.0,
    amplitudes: str = "deterministic",
    aero_on_road: bool = False,
    step: float = DEFAULT_STEP,
    **kwargs,
) -> LinearComparison:
    """Contact-load RMS on a random road: the non-linear rig against the linearised model.

    At each speed the rig runs on a realisation of ``road`` (default ISO 8608 class C) scaled by
    ``scale`` (:func:`road_input`, same seed at every speed), and the linear RMS comes from
    ``aeroride.core.response.response`` on the same band and scaled PSD. With
    ``aero_on_road`` the linear model's aero input is changed to match (the aero loads then
    follow the height above the road). The sampling error of the record is
    :func:`sampling_error` of the linear contact-load PSD.
    """
    from aeroride.core.linear import linearise
    from aeroride.core.response import response
    from aeroride.core.road import iso8608

    speeds = np.atleast_1d(np.asarray(speeds, dtype=float))
    if np.any(speeds <= 0) or np.any(np.diff(speeds) <= 0):
        raise ValueError("speeds must be > 0 and strictly ascending")
    road = iso8608("C") if road is None else road
    scaled = _ScaledRoad(road, scale**2)
    inputs = [
        road_input(
            road,
            v,
            car.wheelbase,
            duration=duration,
            band=band,
            seed=seed,
            scale=scale,
            amplitudes=amplitudes,
        )
        for v in speeds
    ]
    runs = simulate_batch(car, speeds, inputs, step=step, aero_on_road=aero_on_road, **kwargs)
    lin = linearise(sweep(car, speeds))
    resp = response(lin, scaled, band=band)
    if aero_on_road:
        psd = _linear_on_road(lin, scaled, resp.freq)
        from scipy.integrate import simpson

        rms_lin = np.sqrt(simpson(psd, x=resp.freq, axis=1))
    else:
        psd = resp.psd
        rms_lin = np.sqrt(resp.variance)
    eps, be = sampling_error(np.moveaxis(psd, 1, 2), resp.freq, duration)
    rms_rig = np.array([r.contact_rms for r in runs])
    return LinearComparison(
        speed=speeds,
        rms_rig=rms_rig,
        rms_linear=np.where(resp.valid[:, None], rms_lin, np.nan),
        mean_contact=np.array([r.equilibrium_contact for r in runs]),
        lift_off_share=np.array([r.lift_off_share for r in runs]),
        any_lift_off_share=np.array([r.any_lift_off_share for r in runs]),
        bandwidth=be,
        sampling_error=eps,
        diverged=np.array([r.diverged for r in runs]),
        duration=duration,
        scale=scale,
        amplitudes=amplitudes,
        aero_on_road=aero_on_road,
        runs=runs,
    )
