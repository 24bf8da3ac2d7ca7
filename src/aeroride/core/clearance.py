"""Dynamic ride height above the road and the probability of ground contact, per speed and axle.

The quasi-static sweep gives the mean ride height at each axle (``SweepResult.ride_height``,
``h = h0 - s - dF/k_t``: static ride height minus wheel travel minus tyre deflection). On a
random road the ride height *above the road under the axle* varies about that mean by

    dh_i = (z_body_i - u_i) = -(s_i + delta_i)

with ``s_i`` the wheel travel (at the wheel, compression positive: motion ratios are already in
it) and ``delta_i = u_i - z_u_i`` the tyre deflection, both rows of the linear model's motion
outputs (``aeroride.core.linear.MOTION_OUTPUTS``). The two are correlated, so the FRF of their
sum is formed first and the variance is the band integral of ``|H|^2 G``, not the sum of the two
variances. The rear road is the front one a wheelbase later: per axle,
``H_i = H_i,front + H_i,rear * exp(-j*w*tau)`` (exact delay, as for the contact loads).

With a tyre contact length the tyres see the road through the moving-average filter ``g``
(:mod:`aeroride.core.enveloping`), but the floor sees the road itself: the ride height above
the road is ``-(s + delta) + (g - 1) u``, the last term the road's own short waves.

The variance is integrated by Simpson's rule on the contact-load response's converged frequency
grid and band (``ResponseResult.freq``); a Gaussian ride height of that RMS about the
quasi-static mean gives ``P(h < ground_clearance)``. docs/ride-height.md states the model and
its validation.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from aeroride.core import checks
from aeroride.core.conventions import AXLES, MAX_SPECTRUM_VALUES, speed_span, to_kph
from aeroride.core.linear import LinearModel
from aeroride.core.response import (
    ResponseResult,
    delay_factor,
    enveloped_road,
    motion_frf,
    road_psd,
    simpson_weights,
)
from aeroride.core.response import normal_cdf as ndtr
from aeroride.core.road import EnvelopedRoad, Road, RoadPSD
from aeroride.errors import InputError

__all__ = [
    "GROUND_CONTACT_WARNING",
    "RideHeightStats",
    "contact_probability",
    "ground_contact_warnings",
    "ride_height_frf",
    "ride_height_rms_at",
    "ride_height_statistics",
    "ride_height_variance",
]

GROUND_CONTACT_WARNING = 0.01  # [-] P(ride height < ground clearance) from which a warning is given
SIGMA_MARGIN = 3.0  # [-] the "3-sigma" minimum ride height is the mean minus this many RMS

_TRAVEL, _DEFLECTION = slice(0, 2), slice(4, 6)  # rows of MOTION_OUTPUTS, front and rear


@dataclass(frozen=True)
class RideHeightStats:
    """Dynamic ride height above the road at each axle. Arrays (n, 2): speed, axle (front, rear);
    for the full car (n, 4): speed, corner (FL, FR, RL, RR), named by ``names``.

    Values are NaN where the response is not ``valid`` (unstable, on the ground, or an
    equivalent linearisation that did not converge).
    """

    speed: np.ndarray  # [m/s] (n,)
    mean: np.ndarray  # [m] (n, 2) the linear model's mean: quasi-static, or the equivalent mean
    rms: np.ndarray  # [m] (n, 2) RMS of the ride height above the road about the mean
    ground_clearance: float  # [m] ride height at which the plank/skids touch the road
    ground_contact_probability: np.ndarray  # [-] (n, 2) Gaussian P(ride height < clearance)
    valid: np.ndarray  # bool (n,) the response's valid speeds
    grid_change: float  # [-] largest relative RMS change from every other grid point to all
    linearisation: str = "tangent"  # the model the statistics come from, for messages
    names: tuple[str, ...] = AXLES  # the columns: the axles, or the full car's corners

    @classmethod
    def about(cls, speed, mean, rms, clearance: float, valid, grid_change: float, result,
              names: tuple[str, ...] = AXLES) -> RideHeightStats:  # fmt: skip
        """The statistics of a Gaussian ride height of ``rms`` about ``mean`` [m], its
        probability of ground contact below ``clearance`` [m] derived here; the model's name
        from ``result`` (an analysis or response result)."""
        return cls(
            speed=speed,
            mean=mean,
            rms=rms,
            ground_clearance=clearance,
            ground_contact_probability=contact_probability(mean, rms, clearance),
            valid=valid,
            grid_change=grid_change,
            linearisation=getattr(result, "linearisation", "tangent"),
            names=names,
        )

    @property
    def speed_kph(self) -> np.ndarray:
        """Speeds [km/h] (n,), for display."""
        return np.asarray(to_kph(self.speed))

    @property
    def min_ride_height(self) -> np.ndarray:
        """The "3-sigma" minimum ride height [m] (n, k): mean minus ``SIGMA_MARGIN`` RMS."""
        return self.mean - SIGMA_MARGIN * self.rms

    @property
    def warnings(self) -> tuple[str, ...]:
        """One warning per axle (corner) where P(ground contact) exceeds
        ``GROUND_CONTACT_WARNING``."""
        what = f"{self.linearisation} model"
        return tuple(
            ground_contact_warnings(
                self.speed_kph,
                self.ground_contact_probability,
                self.ground_clearance,
                what,
                names=self.names,
            )
        )


def _tyre_filter(lin: LinearModel, road: RoadPSD) -> tuple[RoadPSD, tuple[float, float]]:
    """The road under the floor and the contact lengths [m] through which the tyres see it.

    The response wraps the road in an :class:`EnvelopedRoad` when both contact lengths are equal
    and applies per-axle gains when they differ; either way the floor sees the road itself.
    """
    if isinstance(road, EnvelopedRoad):
        return road.road, (road.contact_length, road.contact_length)
    car = lin.sweep.car
    lf, lr = car.front.tyre_contact_length, car.rear.tyre_contact_length
    return road, ((lf, lr) if lf != lr else (0.0, 0.0))


def _ride_height_model(lin: LinearModel) -> LinearModel:
    """``lin`` whose motion outputs are the two ride heights ``-(travel + tyre deflection)``.

    Summing the output maps first halves the pole-residue work of
    :func:`aeroride.core.response.motion_frf`; the eigen-decomposition is shared, and the model
    is kept in ``lin``'s cache.
    """

    def build() -> LinearModel:
        def combined(m: np.ndarray) -> np.ndarray:
            return -(m[:, _TRAVEL] + m[:, _DEFLECTION])

        out = dataclasses.replace(
            lin, Cm=combined(lin.Cm), Dm=combined(lin.Dm), Em=combined(lin.Em)
        )
        out.seed_cache("eig", lin.eig)
        return out

    return lin.cached("ride_height_model", build)


def ride_height_frf(lin: LinearModel, freq, contact_length=(0.0, 0.0)) -> np.ndarray:
    """FRF of the ride height above the road under each axle, per road input, no delay applied.

    ``H[..., i, j] = -g_j (H_travel + H_deflection)[i, j] + (g_i - 1) delta_ij``, with ``g`` the
    tyres' contact-length filter ``sinc(f l / V)`` (1 for point contact).

    Parameters
    ----------
    lin : LinearModel
    freq : array_like (f,)
        Frequencies [Hz], finite.
    contact_length : (float, float)
        Tyre contact lengths [m] (front, rear) the tyres see the road through; default point
        contact. Pass the road itself, not an enveloped one, to the integral.

    Returns
    -------
    (n_speed, n_freq, 2 axles, 2 inputs) complex [m/m]
        Inputs: front road, rear road (the rear one is delayed by ``lin.tau`` on the road).
    """
    checks.instance(lin, LinearModel, "ride_height_frf()", "a LinearModel")
    freq = np.asarray(freq, dtype=float)
    return _frf(_ride_height_model(lin), freq, contact_length, lin.sweep.car.wheelbase)


def _frf(model: LinearModel, freq: np.ndarray, contact_length, wheelbase: float) -> np.ndarray:
    """:func:`ride_height_frf` of a ride-height model (whole, or some of its rows)."""
    h = motion_frf(model, freq)  # (n, f, 2, 2)
    lengths = np.asarray(contact_length, dtype=float)
    if np.any(lengths != 0.0):
        tau = np.asarray(model.tau, dtype=float)
        moving = np.isfinite(tau)
        n = freq[None, :] * np.where(moving, tau, 0.0)[:, None] / wheelbase
        g = np.stack([np.sinc(n * lengths[0]), np.sinc(n * lengths[1])], axis=-1)  # (n, f, 2)
        h = h * g[:, :, None, :]
        for i in range(2):
            h[:, :, i, i] += g[:, :, i] - 1.0
    return h


def _variance_sums(lin, road, freq, weights, contact_length, rows=None) -> np.ndarray:
    """Weighted sums over ``freq`` of the ride-height PSD: (n, 2 axles, k) for weights (k, f).

    ``rows``: the speed indices wanted (default all). With numba and point contact the fused
    kernel takes them (:func:`_kernel_sums`), else (and for the speeds it does not take) the
    numpy chain (:func:`_chain_sums`).
    """
    got = _kernel_sums(lin, road, freq, weights, contact_length, rows)
    if got is None:
        return _chain_sums(lin, road, freq, weights, contact_length, rows)
    sums, rest = got
    if rest.size:
        picked = rest if rows is None else np.asarray(rows)[rest]
        sums[rest] = _chain_sums(lin, road, freq, weights, contact_length, picked)
    return sums


def _kernel_sums(lin, road, freq, weights, contact_length, rows=None):
    """The ride-height PSD sums by the fused kernel (:func:`aeroride.core._kernel.fused_sums`
    on the two ride-height rows, their pole pairs compiled): ``(sums, rest)``, ``rest`` the
    positions it left (ill-conditioned or unpaired poles), or None (no numba, or a tyre contact
    filter, which the kernel does not take)."""
    from aeroride.core._kernel import _compiled_pairs, fused_sums, road_factors
    from aeroride.core.response import _check_road

    if np.any(np.asarray(contact_length, dtype=float) != 0.0):
        return None
    model = _ride_height_model(lin)
    speed = np.asarray(lin.speed, dtype=float)
    if rows is not None:
        model, speed = model.rows(rows), speed[rows]
    got = _compiled_pairs(model, model.Cm)
    if got is None:
        return None
    _check_road(road, freq, speed)  # a bad road fails as the numpy chain's does
    ok, pairs = got
    scale, shape = road_factors(road, freq, speed)
    shp = shape if shape.shape[0] == 1 else shape[ok]
    out = np.zeros((speed.size, 2, weights.shape[0]))
    d, e = model.Dm[ok], model.Em[ok]
    done = fused_sums(freq, pairs, d, e, model.tau[ok], scale[ok], shp, weights)
    out[ok] = done.transpose(0, 2, 1)
    rest = np.ones(speed.size, dtype=bool)
    rest[ok] = False
    return out, np.flatnonzero(rest)


def _chain_sums(lin, road, freq, weights, contact_length, rows=None) -> np.ndarray:
    """:func:`_variance_sums` by the numpy chain: the FRF evaluated in blocks of at most
    ``MAX_SPECTRUM_VALUES`` speed-frequency pairs."""
    model, speed = _ride_height_model(lin), np.asarray(lin.speed, dtype=float)
    if rows is not None:
        model, speed = model.rows(rows), speed[rows]
    n, wheelbase = speed.size, lin.sweep.car.wheelbase
    block = max(64, MAX_SPECTRUM_VALUES // max(2 * n, 1))
    out = np.zeros((n, 2, weights.shape[0]))
    for start in range(0, freq.size, block):
        f = freq[start : start + block]
        g = road_psd(road, f, speed)  # (n, f), checked finite and >= 0
        h = _frf(model, f, contact_length, wheelbase)
        delay = delay_factor(2 * np.pi * f, model.tau)
        hd = h[..., 0] + h[..., 1] * delay[:, :, None]  # (n, f, 2)
        psd = (hd.real**2 + hd.imag**2) * g[:, :, None]
        out += np.einsum("nfa,kf->nak", psd, weights[:, start : start + block])
    return out


def checked_grid(freq, where: str) -> np.ndarray:
    try:
        f = np.asarray(freq, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{where}: frequencies must be numbers [Hz]") from None
    uniform = bool(f.ndim == 1 and f.size >= 3 and f.size % 2 == 1 and np.all(np.isfinite(f)))
    if uniform:
        step = np.diff(f)
        uniform = bool(step[0] > 0 and np.allclose(step, step[0], rtol=1e-9, atol=0.0))
    if not uniform:
        raise InputError(
            f"{where}: frequencies must be a uniform ascending grid of an odd number (>= 3) of "
            "finite points [Hz] (Simpson's rule), e.g. a response's freq"
        )
    return f


def ride_height_variance(lin: LinearModel, road: RoadPSD, freq, contact_length=(0.0, 0.0)):
    """Variance of the ride height above the road [m^2] (n, 2) by Simpson's rule on ``freq``.

    Parameters
    ----------
    lin : LinearModel
    road : RoadPSD
        The road under the car (not enveloped: the tyre filter is ``contact_length``).
    freq : array_like (f,)
        Uniform grid [Hz] with an odd number of points; the wheelbase delay is applied exactly.
    contact_length : (float, float)
        Tyre contact lengths [m] (front, rear); default point contact.

    Returns
    -------
    numpy.ndarray (n, 2)
        [m^2] per speed and axle (0 at rest, where the road has no PSD).
    """
    checks.instance(lin, LinearModel, "ride_height_variance()", "a LinearModel")
    checks.instance(road, RoadPSD, "ride_height_variance()", "a road (RoadPSD)")
    f = checked_grid(freq, "ride_height_variance()")
    return _variance_sums(lin, road, f, simpson_weights(f)[None, :], contact_length)[..., 0]


def grid_weights(freq: np.ndarray) -> np.ndarray:
    """Simpson weights on ``freq`` (f,), and where the grid allows (4k + 1 points) a second row
    on every other point, the check of the grid: (1 or 2, f)."""
    weights = [simpson_weights(freq)]
    if freq.size >= 5 and (freq.size - 1) % 4 == 0:
        w2 = np.zeros(freq.size)
        w2[::2] = simpson_weights(freq[::2])
        weights.append(w2)
    return np.stack(weights)


def rms_and_grid_change(sums: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, float]:
    """The RMS [m] (n, k) from the variance sums (n, k, 1 or 2) of :func:`grid_weights`' rows
    (NaN where not ``valid``), and the largest relative change of the valid RMS from every other
    grid point to all (0 without the second row)."""
    rms = np.where(valid[:, None], np.sqrt(np.maximum(sums[..., 0], 0.0)), np.nan)
    if sums.shape[-1] < 2:
        return rms, 0.0
    r2 = np.sqrt(np.maximum(sums[..., 1], 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.where(rms > 0, np.abs(rms - r2) / np.where(rms > 0, rms, 1.0), 0.0)
    return rms, float(np.max(np.where(valid[:, None], rel, 0.0), initial=0.0))


def ride_height_statistics(result) -> RideHeightStats:
    """Dynamic ride height RMS and P(ground contact) per speed and axle of an analysis.

    Parameters
    ----------
    result : AnalysisResult or ResponseResult
        An analysis (:func:`aeroride.analyze`, tangent or equivalent linearisation) or a
        contact-load response. The linear model, road, band and converged frequency grid are
        the response's (``result.response``), so the equivalent model's rates are used when the
        analysis used them.

    Returns
    -------
    RideHeightStats
        Mean ride height (the linear model's operating point: the quasi-static sweep in the
        tangent mode, the equivalent model's mean state in the equivalent mode), its RMS [m],
        the Gaussian probability
        ``P(h < ground_clearance)`` [-] and the grid check (``grid_change``: the RMS on every
        other point of the grid against all of them).

    Raises
    ------
    InputError
        If ``result`` is neither an analysis nor a response.
    """
    resp = getattr(result, "response", result)
    checks.instance(
        resp, ResponseResult, "ride_height_statistics()", "an AnalysisResult or ResponseResult"
    )
    lin = resp.linear
    sw = lin.sweep
    road, lengths = _tyre_filter(lin, resp.road)
    freq = resp.freq
    valid = np.asarray(resp.valid, dtype=bool)
    sums = _variance_sums(lin, road, freq, grid_weights(freq), lengths)
    rms, change = rms_and_grid_change(sums, valid)
    clearance = float(sw.car.ground_clearance)
    return RideHeightStats.about(lin.speed, sw.ride_height, rms, clearance, valid, change, result)


def _same_shape_ratio(base: RoadPSD, road: RoadPSD) -> float | None:
    """``road``'s PSD over ``base``'s when it is the same power law at another level, else None
    (an ISO 8608 road of the same waviness and ``n0``: the variance scales exactly)."""
    if road is base:
        return 1.0
    if not (isinstance(road, Road) and isinstance(base, Road)):
        return None
    if road.waviness != base.waviness or road.n0 != base.n0 or not base.level > 0:
        return None
    return road.level / base.level


def _response_on(result, road):
    """The response of ``result`` computed on ``road`` (an analysis's circuit road), or None."""
    for other, resp in getattr(result, "road_responses", ()):
        try:
            if other == road:
                return resp
        except (TypeError, ValueError):  # a measured road's arrays
            if other is road:
                return resp
    return None


def ride_height_rms_at(result, index, roads=None) -> np.ndarray:
    """RMS of the ride height above the road [m] (m, 2) at chosen speeds, each on its own road.

    The same model as :func:`ride_height_statistics`, at a few speeds: what the optimiser
    needs at each circuit's top speed on the circuit's road.

    Parameters
    ----------
    result : AnalysisResult or ResponseResult
    index : array_like of int (m,)
        Speed indices of the analysis.
    roads : sequence of RoadPSD or None (m,), optional
        The road at each of them (None, the default: the analysis road). A road the analysis
        has a response on (``AnalysisResult.road_responses``) uses that response's linear
        model; any other the analysis model. On one linear model a road that is the analysis
        road at another level (same waviness and ``n0``, same tyre filter) is an exact
        rescaling of the variance, so it costs nothing; any other road is integrated itself.
        The frequency grid is always the response's converged one.

    Returns
    -------
    numpy.ndarray (m, 2)
        [m] per chosen speed and axle; NaN where the response is not valid there.
    """
    base = getattr(result, "response", result)
    checks.instance(
        base, ResponseResult, "ride_height_rms_at()", "an AnalysisResult or ResponseResult"
    )
    idx = np.asarray(index, dtype=int).reshape(-1)
    if np.any((idx < 0) | (idx >= base.linear.speed.size)):
        raise InputError("ride_height_rms_at(): speed index outside the analysed speeds")
    roads = [None] * idx.size if roads is None else list(roads)
    if len(roads) != idx.size:
        raise InputError("ride_height_rms_at(): give one road (or None) per speed index")
    rms = np.full((idx.size, 2), np.nan)
    for resp, groups in _plan(result, base, idx, roads).values():
        weights = simpson_weights(resp.freq)[None, :]
        valid = np.asarray(resp.valid, dtype=bool)
        for road, lengths, members in groups.values():
            rows = np.unique([k for _, k, _ in members])
            sums = _variance_sums(resp.linear, road, resp.freq, weights, lengths, rows)[..., 0]
            for j, k, scale in members:
                if valid[k]:
                    rms[j] = np.sqrt(np.maximum(scale * sums[np.searchsorted(rows, k)], 0.0))
    return rms


def _plan(result, base: ResponseResult, idx: np.ndarray, roads: list) -> dict:
    """The integrals :func:`ride_height_rms_at` needs, grouped by linear model, then by road.

    ``{id(model): (response, {key: (road, filter, [(position, index, variance scale)])})}``:
    the response gives the model, grid and validity; roads that rescale its own share one
    integral.
    """
    plan: dict = {}
    for j, (k, road) in enumerate(zip(idx, roads, strict=True)):
        resp = base if road is None else (_response_on(result, road) or base)
        if resp.linear is base.linear:
            resp, road = base, (base.road if road is None else road)
        else:
            road = resp.road
        lin = resp.linear
        floor, lengths = _tyre_filter(lin, enveloped_road(road, lin))
        home, home_lengths = _tyre_filter(lin, resp.road)
        ratio = _same_shape_ratio(home, floor) if lengths == home_lengths else None
        key: tuple
        if ratio is None:
            key, entry, ratio = ("own", id(floor), lengths), (floor, lengths), 1.0
        else:
            key, entry = ("home",), (home, home_lengths)
        groups = plan.setdefault(id(lin), (resp, {}))[1]
        groups.setdefault(key, (*entry, []))[2].append((j, int(k), ratio))
    return plan


def contact_probability(mean, rms, clearance: float) -> np.ndarray:
    """P(h < clearance) [-] of a Gaussian ride height N(mean, rms^2); NaN where rms is NaN.

    With no spread it is 1 at or below the clearance and 0 above it.
    """
    mean, rms = np.asarray(mean, dtype=float), np.asarray(rms, dtype=float)
    margin = mean - clearance
    with np.errstate(invalid="ignore", divide="ignore"):
        z = np.where(
            rms > 0, margin / np.where(rms > 0, rms, 1.0), np.where(margin > 0, np.inf, -np.inf)
        )
    return np.where(np.isnan(rms), np.nan, ndtr(-z))


def ground_contact_warnings(
    speed_kph,
    probability,
    clearance: float,
    what: str = "tangent model",
    names: tuple[str, ...] = AXLES,
) -> list[str]:
    """One warning per axle (or per name of ``names``, one per column of ``probability``: the
    full car's corners) whose P(ground contact) exceeds ``GROUND_CONTACT_WARNING``.

    Names the speed range and the largest probability, as the lift-off warnings do.

    Parameters
    ----------
    speed_kph : array (n,)
        Speeds [km/h].
    probability : array (n, len(names))
        P(ride height < clearance) [-] per speed and axle (NaN: no value).
    clearance : float
        Ground clearance [m], for the message.
    what : str
        The model the probability comes from.
    names : tuple of str
        The name of each column of ``probability`` (default the axles).
    """
    out = []
    speed_kph = np.asarray(speed_kph, dtype=float)
    for i, ax in enumerate(names):
        p = np.nan_to_num(np.asarray(probability, dtype=float)[:, i])
        risky = p > GROUND_CONTACT_WARNING
        if risky.any():
            v = speed_kph[risky]
            k = int(np.argmax(p))
            out.append(
                f"{ax} ground-contact probability above {GROUND_CONTACT_WARNING:.0%} at "
                f"{speed_span(v)} ({what}; up to {p[k]:.1%} at {speed_kph[k]:.0f} "
                f"km/h): the dynamic ride height on this road reaches the {clearance * 1e3:.1f} "
                "mm ground clearance, which the quasi-static sweep alone does not show"
            )
    return out
