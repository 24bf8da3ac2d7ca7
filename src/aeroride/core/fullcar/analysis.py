"""The full car's method in one call: sweep, linearise, respond, index per corner and axle."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from aeroride.core import checks
from aeroride.core.analysis import (
    EQUIVALENT_MAX_ITER,
    LINEARISATIONS,
    _circuits,
    circuit_responses,
    speeds_covering,
)
from aeroride.core.cache import DerivedCache
from aeroride.core.conventions import DEFAULT_BAND, DEFAULT_RTOL, KPH, MAX_SPEEDS
from aeroride.core.fullcar.car import CORNERS, FullCar
from aeroride.core.fullcar.clearance import FullRideHeightStats, full_ride_height_statistics
from aeroride.core.fullcar.equivalent import FullEquivalentResult, equivalent_linearisation
from aeroride.core.fullcar.linear import FullLinearModel, FullModesResult, linearise
from aeroride.core.fullcar.quasistatic import FullSweepResult, sweep
from aeroride.core.fullcar.response import (
    FullResponseResult,
    enveloped,
    full_response,
    rescaled,
)
from aeroride.core.fullcar.road import coherence as make_coherence
from aeroride.core.response import liftoff_probability, liftoff_warnings
from aeroride.core.rhpi import (
    Circuit,
    own_response,
    road_key,
    time_weighted,
    window_error,
    window_integral,
)
from aeroride.core.road import RoadPSD, default_road
from aeroride.errors import InputError, WindowError


@dataclass(frozen=True)
class FullRhpiResult:
    """RHPI per circuit (axis 0): corners (c, 4), axles (c, 2) and the car (c,), as integrals
    [N*km/h] and window means [N], and the time-weighted RHPI_t [N] on each circuit's own road.
    The car's is the mean of its axles', as for the half car."""

    circuits: tuple[Circuit, ...]
    corner: np.ndarray  # [N*km/h] (c, 4) FL, FR, RL, RR
    axle: np.ndarray  # [N*km/h] (c, 2) front, rear (left + right loads)
    car: np.ndarray  # [N*km/h] (c,)
    corner_mean: np.ndarray  # [N] (c, 4)
    axle_mean: np.ndarray  # [N] (c, 2)
    car_mean: np.ndarray  # [N] (c,)
    corner_t: np.ndarray | None = None  # [N] (c, 4) RHPI_t per corner
    axle_t: np.ndarray | None = None  # [N] (c, 2) RHPI_t per axle
    car_t: np.ndarray | None = None  # [N] (c,) RHPI_t of the car (mean of the axles')

    def __post_init__(self) -> None:
        c = len(self.circuits)
        for name, shape in (("corner_t", (c, 4)), ("axle_t", (c, 2)), ("car_t", (c,))):
            if getattr(self, name) is None:  # not computed: NaN
                object.__setattr__(self, name, np.full(shape, np.nan))


def _window_check(resp: FullResponseResult, c: Circuit) -> None:
    v = resp.speed_kph
    lo, hi = c.v_min / KPH, c.v_max / KPH
    if lo < v[0] - 1e-9 or hi > v[-1] + 1e-9:
        raise WindowError(
            f"circuit {c.name!r}: window {lo:.0f}-{hi:.0f} km/h is outside the analysed "
            f"speeds {v[0]:.0f}-{v[-1]:.0f} km/h"
        )
    first = max(int(np.searchsorted(v, lo, side="right")) - 1, 0)
    last = min(int(np.searchsorted(v, hi, side="left")), v.size - 1)
    bad = ~resp.valid[first : last + 1]
    if bad.any():
        at = ", ".join(f"{x:.0f}" for x in v[first : last + 1][bad])
        raise WindowError(
            f"circuit {c.name!r}: no valid contact-load RMS at {at} km/h inside its window "
            "(unstable or on the ground)"
        )


def full_rhpi(resp: FullResponseResult, circuits, road_responses=None) -> FullRhpiResult:
    """RHPI (window integral) and RHPI_t (time-weighted) of each circuit per corner, axle, car.

    Parameters
    ----------
    resp : FullResponseResult
        The response on the analysis road (the window integral's).
    circuits : sequence of Circuit
    road_responses : mapping, optional
        ``{road_key(road): FullResponseResult}`` on the circuits' own roads, on the speeds of
        ``resp``; without it a circuit with its own road has a NaN RHPI_t (not computed).

    Raises
    ------
    WindowError
        If a window or a distribution is outside the analysed speeds or covers an invalid speed.
    """
    circuits = _circuits(circuits, "full_rhpi()")
    rms = np.nan_to_num(np.sqrt(resp.variance))  # (n, 6)
    index = np.empty((len(circuits), 6))
    tw = np.full((len(circuits), 6), np.nan)
    for i, c in enumerate(circuits):
        _window_check(resp, c)
        own = own_response(resp, c, road_responses, "full_rhpi()", "analyze_full()")
        # the half car's check reads only speed_kph and valid, which the full car's result has
        why = window_error(cast(Any, resp), c, cast(Any, own))
        if why is not None:
            raise WindowError(why)
        index[i] = window_integral(resp.speed_kph, rms, c.v_min / KPH, c.v_max / KPH)
        if own is not None:
            own_rms = np.nan_to_num(np.sqrt(own.variance))
            tw[i] = time_weighted(own.speed_kph, own_rms, c.speed_distribution)
    widths = np.array([(c.v_max - c.v_min) / KPH for c in circuits]).reshape(-1, 1)
    mean = index / widths if circuits else index
    return FullRhpiResult(
        circuits=circuits,
        corner=index[:, :4],
        axle=index[:, 4:],
        car=index[:, 4:].mean(axis=1),
        corner_mean=mean[:, :4],
        axle_mean=mean[:, 4:],
        car_mean=mean[:, 4:].mean(axis=1),
        corner_t=tw[:, :4],
        axle_t=tw[:, 4:],
        car_t=tw[:, 4:].mean(axis=1),
    )


@dataclass(frozen=True)
class FullAnalysisResult:
    """Every stage of the analysis of one full car."""

    sweep: FullSweepResult
    linear: FullLinearModel
    response: FullResponseResult
    rhpi: FullRhpiResult
    linearisation: str = "tangent"  # "tangent" or "equivalent"
    equivalent: FullEquivalentResult | None = None  # the fixed point, in equivalent mode
    road_responses: tuple = ()  # ((road, FullResponseResult), ...) on the circuits' own roads
    _cache: DerivedCache = field(
        default_factory=DerivedCache, init=False, repr=False, compare=False
    )

    @property
    def liftoff_probability(self) -> np.ndarray:
        """P(tyre lift-off) per speed and corner [-] (n, 4), from the model of
        ``linearisation`` (equivalent: about the unclipped mean that carries the mean load)."""
        if self.equivalent is not None:
            return self.equivalent.liftoff_probability
        return np.where(
            self.response.valid[:, None],
            liftoff_probability(self.response.variance[:, :4], self.sweep.contact_load),
            0.0,
        )

    @property
    def modes(self) -> FullModesResult:
        """Natural frequencies and damping ratios of the named modes per speed."""
        return self.response.modes

    @property
    def ride_height(self) -> FullRideHeightStats:
        """Dynamic ride height above the road at each corner on the analysis road
        (:func:`aeroride.core.fullcar.clearance.full_ride_height_statistics`, computed once)."""
        return self._cache.get("ride_height", lambda: full_ride_height_statistics(self))

    @property
    def ride_height_rms(self) -> np.ndarray:
        """RMS of the ride height above the road about its quasi-static mean [m] (n, 4);
        NaN where the response is not valid."""
        return self.ride_height.rms

    @property
    def ground_contact_probability(self) -> np.ndarray:
        """P(ride height < ground clearance) per speed and corner [-] (n, 4), a Gaussian ride
        height of :attr:`ride_height_rms` about the quasi-static one; NaN where not valid."""
        return self.ride_height.ground_contact_probability

    @property
    def warnings(self) -> tuple[str, ...]:
        """The sweep's warnings, the response's, then the dynamic ride height's; a corner's
        warning that its axle's other side repeats word for word is said once for both
        (:func:`merge_sides`)."""
        return merge_sides(self.sweep.warnings + self.response.warnings + self.ride_height.warnings)

    def to_dataframe(self):
        """Per speed: the contact-load RMS of the response, then per corner the ride height's
        mean and RMS [mm] and P(ground contact) [-] (pandas, lazily)."""
        from aeroride.core.fullcar.car import CORNER_KEYS

        df = self.response.to_dataframe()
        rh = self.ride_height
        for i, name in enumerate(CORNER_KEYS):
            df[f"ride_height_{name}_mm"] = 1e3 * rh.mean[:, i]
            df[f"ride_height_rms_{name}_mm"] = 1e3 * rh.rms[:, i]
            df[f"ground_contact_probability_{name}"] = rh.ground_contact_probability[:, i]
        return df


def analyze_full(
    full_car: FullCar,
    circuits=(),
    *,
    road: RoadPSD | None = None,
    coherence="isotropic",
    speeds=None,
    band: tuple[float, float] = DEFAULT_BAND,
    rtol: float = DEFAULT_RTOL,
    points: int | None = None,
    linearisation: str = "tangent",
) -> FullAnalysisResult:
    """Quasi-static sweep, linearisation, contact-load response and RHPI of a full car.

    Parameters
    ----------
    full_car : FullCar
    circuits : sequence of Circuit
        Circuits to index; the default speeds are extended to cover their windows.
    road : RoadPSD, optional
        The road of one wheel track; default ISO 8608 class C.
    coherence : "isotropic", float in [-1, 1], callable rho(n, B) or Coherence
        Coherency between the left and right paths; default the isotropic road's.
    speeds : array_like, optional
        Speeds [m/s].
    band : (float, float)
        Frequency band [Hz].
    rtol : float
        Grid-convergence tolerance of the RMS [-].
    points : int, optional
        A fixed frequency grid (odd number of points) instead of the doubling.
    linearisation : {"tangent", "equivalent"}
        ``"tangent"`` (default): every element linearised at the quasi-static point.
        ``"equivalent"``: per corner, the Gaussian equivalent of the springs and bump stops,
        dampers, heave elements and tyres (with lift-off), iterated to a fixed point per speed
        (:func:`aeroride.core.fullcar.equivalent.equivalent_linearisation`); speeds that do
        not converge are warned about and left without an RMS.

    Returns
    -------
    FullAnalysisResult
    """
    if not isinstance(full_car, FullCar):
        raise InputError("analyze_full(): expected a FullCar (aeroride.io.fullcar.load_full_car)")
    circuits = _circuits(circuits, "analyze_full()")
    road = default_road() if road is None else road
    checks.instance(road, RoadPSD, "analyze_full()", "a road (aeroride.iso8608('C'))")
    speed = (
        speeds_covering(circuits)
        if speeds is None
        else checks.speeds(speeds, "analyze_full()", MAX_SPEEDS)
    )
    if linearisation not in LINEARISATIONS:
        raise InputError(
            f"analyze_full(): linearisation must be one of "
            f"{', '.join(map(repr, LINEARISATIONS))}, got {linearisation!r}"
        )
    coh = make_coherence(coherence)
    sw = sweep(full_car, speed)
    lin = linearise(sw)
    lin_t = lin

    def respond(other: RoadPSD):
        """(model, response, fixed point) on the road ``other`` of one track."""
        out = full_response(lin_t, other, coh, band=band, rtol=rtol, points=points)
        if linearisation == "equivalent":  # the rates depend on the road: iterated again
            return _equivalent(lin_t, out, other, coh, band, rtol, points)
        return lin_t, out, None

    lin, resp, eq = respond(road)

    def own(other: RoadPSD) -> FullResponseResult:
        scaled = rescaled(resp, other) if linearisation == "tangent" else None
        return respond(other)[1] if scaled is None else scaled

    pairs = circuit_responses(circuits, own)
    return FullAnalysisResult(
        sweep=sw,
        linear=lin,
        response=resp,
        rhpi=full_rhpi(resp, circuits, {road_key(r): x for r, x in pairs}),
        linearisation=linearisation,
        equivalent=eq,
        road_responses=pairs,
    )


def _equivalent(lin, resp, road, coh, band, rtol, points):
    """The equivalent model at the fixed point, its response (lift-off warnings from the
    equivalent tyres, speeds that did not converge left invalid) and the fixed point."""
    size = resp.frequency_points
    freq = np.linspace(*band, size)[:: 2 if size >= 257 else 1]
    eq = equivalent_linearisation(lin, enveloped(lin, road), coh, freq, resp.valid)
    sw = lin.sweep
    inc = eq.included
    lin_eq = linearise(
        sw,
        corner_rate=np.where(inc[:, None, None], eq.corner_rate, sw.corner_rate),
        corner_damping=np.where(inc[:, None, None], eq.corner_damping, lin_tangent_damping(sw)),
        tyre_rate=eq.tyre_rate,
        tyre_damping=eq.tyre_damping,
    )
    out = full_response(lin_eq, road, coh, band=band, rtol=rtol, points=points)
    failed = inc & ~eq.converged
    kept = [w for w in out.warnings if "tyre lift-off probability above" not in w]
    prob = np.where(out.valid[:, None], eq.liftoff_probability, 0.0)
    kept += liftoff_warnings(out.speed_kph, prob, "equivalent model", names=CORNERS)
    if failed.any():
        v = out.speed_kph[failed]
        kept.append(
            "equivalent linearisation did not converge at "
            + ", ".join(f"{x:.0f}" for x in v[:8])
            + (f" and {v.size - 8} more" if v.size > 8 else "")
            + f" km/h (within {EQUIVALENT_MAX_ITER} iterations): no RMS is reported there"
        )
    out = dataclasses.replace(out, valid=out.valid & ~failed, warnings=tuple(kept))
    return lin_eq, out, eq


def lin_tangent_damping(sw) -> np.ndarray:
    """The tangent suspension damping in wheel space (n, 4, 4) [N*s/m]."""
    from aeroride.core.fullcar.model import damping_matrix_corners

    return np.broadcast_to(damping_matrix_corners(sw.full_car), (sw.speed.size, 4, 4))


def merge_sides(warnings) -> tuple[str, ...]:
    """``warnings`` with each "<axle> left ..." warning whose "<axle> right ..." twin says the
    same (the same speeds and figures: a symmetric car on a symmetric road) said once, as
    "<axle> left and right ...", in the left one's place; the rest unchanged, in order."""
    items: list[str | None] = list(warnings)
    out: list[str] = []
    for i, w in enumerate(items):
        if w is None:  # the right-hand twin of a merged warning
            continue
        for axle in ("front", "rear"):
            left = f"{axle} left "
            if w.startswith(left):
                twin = f"{axle} right " + w[len(left) :]
                j = next((k for k in range(i + 1, len(items)) if items[k] == twin), None)
                if j is not None:
                    items[j] = None
                    w = f"{axle} left and right " + w[len(left) :]
        out.append(w)
    return tuple(out)
