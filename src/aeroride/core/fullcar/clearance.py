"""Dynamic ride height above the road at the four corners and the probability of ground contact.

The quasi-static sweep gives the mean ride height at each corner (``FullSweepResult.ride_height``,
the static ride height plus the body's height above the corner). On two coherent random tracks
the ride height above the road under each tyre varies about it by

    dh_c = z_s + x_c phi + y_c theta - u_c = -(s_c + delta_c)

(wheel travel plus tyre deflection, as the half car's :mod:`aeroride.core.clearance`), the rows
:meth:`aeroride.core.fullcar.linear.FullLinearModel.ride_height_rows` of the linear model. Their
PSD is the contact loads' (:mod:`aeroride.core.fullcar.response`): ``(H D) R (H D)^* G`` with the
wheelbase delays ``D`` and the road's coherency ``R`` between the four wheel paths, so a roll
input (one track rougher in phase, or a coherency below one) moves the left and right ride
heights apart. The variance is integrated by Simpson's rule on the contact-load response's
converged grid and band; a Gaussian ride height of that RMS about the quasi-static mean gives
``P(h < ground_clearance)`` (:func:`aeroride.core.clearance.contact_probability`), warned about
per corner from 1 % as the half car does.

With a tyre contact length the tyres see the road through the moving-average filter ``g`` but
the floor sees the road itself: ``dh = P q(g u) - u``. The spectral kernel integrates outputs of
the filtered road only, so then the FRF is formed per frequency (pole-residue) and integrated
directly; with point contact the kernel's sums are used (:class:`OutputSums`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from aeroride.core import checks
from aeroride.core.clearance import (
    RideHeightStats,
    grid_weights,
    ground_contact_warnings,
    rms_and_grid_change,
)
from aeroride.core.fullcar.car import CORNERS
from aeroride.core.fullcar.linear import FullLinearModel
from aeroride.core.fullcar.response import (
    FullResponseResult,
    OutputSums,
    delayed,
    frf,
    input_coherency,
)
from aeroride.core.response import road_psd, simpson_weights
from aeroride.core.road import EnvelopedRoad, Road
from aeroride.errors import InputError

__all__ = [
    "FullRideHeightStats",
    "corner_ground_contact_warnings",
    "full_ride_height_rms_at",
    "full_ride_height_statistics",
    "full_ride_height_variance",
]

_BLOCK_VALUES = 1_000_000  # speed-frequency values of the direct route's FRF held at once


FullRideHeightStats = RideHeightStats
"""The full car's ride-height statistics: the half car's class with the four corners as its
columns (``names=CORNERS``), arrays (n, 4)."""


def corner_ground_contact_warnings(speed_kph, probability, clearance: float, what: str):
    """The half car's ground-contact warnings (:func:`aeroride.core.clearance.
    ground_contact_warnings`) per corner: one per column of ``probability`` (n, 4)."""
    return ground_contact_warnings(speed_kph, probability, clearance, what, names=CORNERS)


def _filters(lin: FullLinearModel, road) -> tuple[object, np.ndarray]:
    """The road under the floor and the tyre contact lengths [m] (2 axles, k filters in series)
    through which the tyres see it, as :func:`aeroride.core.fullcar.response.full_response`
    applies them (an enveloped road for equal lengths, per-axle gains for unequal ones)."""
    car = lin.sweep.full_car.car
    lf, lr = car.front.tyre_contact_length, car.rear.tyre_contact_length
    lengths = []
    if isinstance(road, EnvelopedRoad):  # given enveloped: the response uses it as it is
        lengths.append((road.contact_length, road.contact_length))
        road = road.road
        if lf != lr:
            lengths.append((lf, lr))
    elif lf != 0.0 or lr != 0.0:
        lengths.append((lf, lr))
    return road, np.array(lengths, dtype=float).reshape(-1, 2)


def _gains(lin: FullLinearModel, lengths: np.ndarray, freq: np.ndarray) -> np.ndarray:
    """The tyres' contact-length gains per corner input (n, f, 4), zero at rest."""
    moving = lin.speed > 0
    n = freq[None, :] / np.where(moving, lin.speed, 1.0)[:, None]
    g = np.ones((lin.speed.size, freq.size, 2))
    for lf, lr in lengths:
        g *= np.stack([np.sinc(n * lf), np.sinc(n * lr)], axis=-1)
    return g[:, :, [0, 0, 1, 1]] * moving[:, None, None]


def _converged_grid(resp: FullResponseResult) -> np.ndarray:
    """The response's converged uniform grid [Hz] (its band on ``frequency_points`` points)."""
    lo, hi = (float(x) for x in resp.band)
    return np.linspace(lo, hi, int(resp.frequency_points))


def _direct_sums(lin: FullLinearModel, road, coh, freq, weights, lengths) -> np.ndarray:
    """(n, nw, 4) weighted sums of the ride heights' PSD, FRF by FRF: ``H = P Hq g - I``."""
    c, _, _ = lin.ride_height_rows()
    body = dataclasses.replace(lin, Cs=c, Ds=np.zeros_like(lin.Ds), E=np.zeros_like(lin.E))
    body._cache.put("eig", lin.eig)
    n = lin.speed.size
    out = np.zeros((n, weights.shape[0], 4))
    block = max(16, _BLOCK_VALUES // (16 * max(n, 1)))
    for start in range(0, freq.size, block):
        f = freq[start : start + block]
        h = frf(body, f) * _gains(lin, lengths, f)[:, :, None, :] - np.eye(4)
        y = delayed(lin, h, f)
        r = input_coherency(lin, coh, road.waviness, f)
        yr = y.real @ r, y.imag @ r  # R real and symmetric (as response.output_psd)
        s = np.maximum((yr[0] * y.real + yr[1] * y.imag).sum(axis=-1), 0.0)
        s = s * road_psd(road, f, lin.speed)[:, :, None]
        out += np.einsum("nfc,kf->nkc", s, weights[:, start : start + block])
    return out


def _sums(lin: FullLinearModel, road, coh, freq, weights) -> np.ndarray:
    """(n, nw, 4) weighted sums over ``freq`` of each corner's ride-height PSD [m^2]."""
    floor, lengths = _filters(lin, road)
    if lengths.size and np.any(lengths != 0.0):
        return _direct_sums(lin, floor, coh, freq, weights, lengths)
    corner, _ = OutputSums(lin, [lin.ride_height_rows()], floor, coh).sums(freq, weights)
    return corner[:, :, 0]


def full_ride_height_variance(lin: FullLinearModel, road, coherence, freq) -> np.ndarray:
    """Variance of the ride height above the road [m^2] (n, 4) by Simpson's rule on ``freq``.

    Parameters
    ----------
    lin : FullLinearModel
    road : RoadPSD
        The road of one track (not enveloped: the car's tyre contact lengths filter it).
    coherence : Coherence
        Coherency between the wheel paths (:func:`aeroride.core.fullcar.road.coherence`).
    freq : array_like (f,)
        Uniform grid [Hz] of an odd number of points; the wheelbase delay is applied exactly.

    Returns
    -------
    numpy.ndarray (n, 4)
        [m^2] per speed and corner (0 at rest, where the road has no PSD).
    """
    from aeroride.core.clearance import checked_grid  # the half car's grid check, message

    checks.instance(lin, FullLinearModel, "full_ride_height_variance()", "a FullLinearModel")
    f = checked_grid(freq, "full_ride_height_variance()")
    return np.maximum(_sums(lin, road, coherence, f, simpson_weights(f)[None, :])[:, 0], 0.0)


def full_ride_height_statistics(result) -> FullRideHeightStats:
    """Dynamic ride height RMS and P(ground contact) per speed and corner of a full-car analysis.

    Parameters
    ----------
    result : FullAnalysisResult or FullResponseResult
        The linear model, road, coherency, band and converged grid are the response's, so the
        equivalent model's rates are used when the analysis used them.

    Returns
    -------
    FullRideHeightStats
        Mean (the quasi-static sweep's corner ride heights), RMS [m], the Gaussian
        ``P(h < ground_clearance)`` [-] and the grid check (``grid_change``: the RMS on every
        other point of the grid against all of them).
    """
    resp = getattr(result, "response", result)
    checks.instance(
        resp,
        FullResponseResult,
        "full_ride_height_statistics()",
        "a FullAnalysisResult or FullResponseResult",
    )
    if resp.coherence is None:
        raise InputError(
            "full_ride_height_statistics(): the response has no left/right coherency; build "
            "it with aeroride.core.fullcar.full_response or analyze_full"
        )
    lin, sw = resp.linear, resp.linear.sweep
    freq = _converged_grid(resp)
    valid = np.asarray(resp.valid, dtype=bool)
    sums = _sums(lin, resp.road, resp.coherence, freq, grid_weights(freq))
    rms, change = rms_and_grid_change(np.moveaxis(sums, 1, -1), valid)
    clearance = float(sw.full_car.car.ground_clearance)
    return RideHeightStats.about(
        lin.speed, sw.ride_height, rms, clearance, valid, change, result, names=CORNERS
    )


def _speed_rows(lin: FullLinearModel, rows: np.ndarray) -> FullLinearModel:
    """``lin`` at the speeds ``rows`` only (its sweep too), its eigen-decomposition sliced."""

    def cut(obj):
        n = obj.speed.size
        return dataclasses.replace(
            obj,
            **{
                f.name: getattr(obj, f.name)[rows]
                for f in dataclasses.fields(obj)
                if f.init
                and isinstance(getattr(obj, f.name), np.ndarray)
                and getattr(obj, f.name).shape[:1] == (n,)
            },
        )

    out = dataclasses.replace(cut(lin), sweep=cut(lin.sweep))
    lam, vec = lin.eig
    out._cache.put("eig", (lam[rows], vec[rows]))
    return out


def _response_on(result, road):
    """The response of ``result`` on ``road`` (a circuit's own road), or None."""
    for other, resp in getattr(result, "road_responses", ()):
        try:
            if other is road or other == road:
                return resp
        except (TypeError, ValueError):  # a measured road's arrays
            continue
    return None


def _level_ratio(base, road) -> float | None:
    """``road``'s PSD over ``base``'s when it is the same ISO power law at another level (the
    same waviness and ``n0``): every filter being linear and level-free, the ride-height
    variance scales by it exactly. None otherwise."""
    if road is base:
        return 1.0
    if not (isinstance(road, Road) and isinstance(base, Road)):
        return None
    if road.waviness != base.waviness or road.n0 != base.n0 or not base.level > 0:
        return None
    return road.level / base.level


def full_ride_height_rms_at(result, index, roads=None) -> np.ndarray:
    """RMS of the ride height above the road [m] (m, 4) at chosen speeds, each on its own road.

    The model of :func:`full_ride_height_statistics` at a few speeds: what the optimiser needs
    at each circuit's top speed on the circuit's road. A road the analysis has a response on
    (``FullAnalysisResult.road_responses``) uses that response's linear model (the equivalent
    model's rates on that road); any other the analysis model. On the analysis model an ISO
    road of the analysis road's shape is an exact rescaling (one integral serves them all).
    The grid is the analysis response's converged one; NaN where the response is not valid.
    """
    base = getattr(result, "response", result)
    checks.instance(base, FullResponseResult, "full_ride_height_rms_at()", "a FullAnalysisResult")
    idx = np.asarray(index, dtype=int).reshape(-1)
    if np.any((idx < 0) | (idx >= base.speed.size)):
        raise InputError("full_ride_height_rms_at(): speed index outside the analysed speeds")
    roads = [None] * idx.size if roads is None else list(roads)
    if len(roads) != idx.size:
        raise InputError("full_ride_height_rms_at(): give one road (or None) per speed index")
    groups: dict = {}  # key -> (response, road, [(position, speed index, variance scale)])
    for j, (k, road) in enumerate(zip(idx, roads, strict=True)):
        road = base.road if road is None else road
        resp = _response_on(result, road) or base
        ratio = _level_ratio(base.road, road) if resp.linear is base.linear else None
        if ratio is not None:
            resp, road = base, base.road
        key = (id(resp.linear), id(road))
        groups.setdefault(key, (resp, road, []))[2].append((j, int(k), ratio or 1.0))
    freq = _converged_grid(base)
    weights = simpson_weights(freq)[None, :]
    rms = np.full((idx.size, 4), np.nan)
    for resp, road, members in groups.values():
        rows = np.unique([k for _, k, _ in members])
        lin = _speed_rows(resp.linear, rows)
        var = _sums(lin, road, base.coherence, freq, weights)[:, 0]
        for j, k, scale in members:
            if resp.valid[k]:
                rms[j] = np.sqrt(np.maximum(scale * var[np.searchsorted(rows, k)], 0.0))
    return rms
