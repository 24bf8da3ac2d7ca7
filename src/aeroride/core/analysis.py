"""The whole method in one call: sweep, linearise, respond, index (seed Fig. 8).

Two linearisations (``analyze(..., linearisation=...)``): ``"tangent"`` (the seed's, the
default) linearises every element at the quasi-static point, dampers at zero shaft velocity;
``"equivalent"`` replaces the springs and bump stops, the dampers, the bump-stop hysteresis,
the tyres (with lift-off) and the aero loads by their Gaussian equivalents over the response's
own RMS travels, velocities, deflections and ride heights, about the mean state in which the
Gaussian mean forces are in equilibrium, iterated to a fixed point per speed
(:func:`equivalent_linearisation`, ``docs/dampers-and-equivalent-linearisation.md``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Literal, cast

import numpy as np

from aeroride.core import checks
from aeroride.core._kernel import PairForm, road_factors
from aeroride.core.cache import DerivedCache
from aeroride.core.car import Car
from aeroride.core.clearance import RideHeightStats, ride_height_statistics
from aeroride.core.conventions import (
    BAND_LIMITS,
    DEFAULT_BAND,
    DEFAULT_RTOL,
    DEFAULT_SPEED_STEP_KPH,
    DEFAULT_V_MAX_KPH,
    MAX_SPEEDS,
    to_kph,
)
from aeroride.core.equivalent import (
    FixedPointResult,
    GaussianLinearisation,
    aero_expectation,
    axle_damper_equivalent,
    axle_equivalent,
    axle_hysteresis_damping,
    clipped_gaussian_std,
    exceedance_probability,
    fixed_point,
    ndtr,
    quadratic_form_psd,
    tyre_unclipped_load,
)
from aeroride.core.linear import (
    LinearModel,
    _kinematics,
    aero_road_input,
    linearise,
)
from aeroride.core.modes import ModesResult
from aeroride.core.quasistatic import SweepResult, default_speeds, sweep
from aeroride.core.response import (
    ResponseResult,
    liftoff_warnings,
    motion_spectra,
    motion_sums,
    response,
    road_argument,
    simpson_weights,
)
from aeroride.core.rhpi import Circuit, RhpiResult, rescaled_response, rhpi, road_key
from aeroride.core.road import RoadPSD, default_road
from aeroride.errors import InputError

LINEARISATIONS = ("tangent", "equivalent")
# [-] fixed-point tolerance on the RMS travels, velocities and deflections: the default grid
# tolerance of the RMS (DEFAULT_RTOL). The accelerated iteration's last step lands well inside
# it: against half of it the contact-load RMS moves by at most 5e-5 (the clipped one 4e-4) on
# classes B and C for both example cars, with 8-14 % fewer evaluations
EQUIVALENT_RTOL = DEFAULT_RTOL
EQUIVALENT_MAX_ITER = 60  # map evaluations per speed before it is declared not converged
MEAN_ATOL = 1e-6  # [m] Newton step on the mean wheel travels at which the mean is solved
MEAN_MAX_ITER = 20  # Newton steps of the final mean solve (from the fixed point's: 1 or 2)


@dataclass(frozen=True)
class EquivalentResult:
    """The Gaussian equivalent linearisation at each speed. Arrays (n, 2): speed, axle.

    Rates are at the wheel, per axle; RMS values are the fixed point's (the response's own).
    Speeds left out of the iteration (at rest, unstable or grounded in the tangent model) keep
    the tangent rates and zero RMS, with ``converged`` True at rest and False elsewhere.
    """

    wheel_rate: np.ndarray  # [N/m] springs and bump stops (E[dF/ds], mid curve of a loop)
    damper_rate: np.ndarray  # [N*s/m] dampers, E[dF/dv]
    hysteresis_damping: np.ndarray  # [N*s/m] bump-stop loops, equivalent viscous
    tyre_rate: np.ndarray  # [N/m] k * gain (the equal-variance tyre, TYRE_CRITERION)
    tyre_damping: np.ndarray  # [N*s/m] c * gain
    spring_mean_force: np.ndarray  # [N] E[dF_spring(S)] - dF_spring(mean travel)
    damper_mean_force: np.ndarray  # [N] E[F_damper] (jacking; not fed back into the sweep)
    unclipped_load: np.ndarray  # [N] mean of the unclipped tyre load carrying the mean load
    travel_rms: np.ndarray  # [m]
    travel_velocity_rms: np.ndarray  # [m/s]
    tyre_deflection_rms: np.ndarray  # [m]
    liftoff_probability: np.ndarray  # [-]
    bump_stop_probability: np.ndarray  # [-]
    iterations: np.ndarray  # (n,) map evaluations used
    converged: np.ndarray  # (n,) bool
    included: np.ndarray  # (n,) bool: iterated (moving, valid in the tangent model)
    # the mean state (the quasi-static one where not iterated): the equilibrium of the Gaussian
    # mean forces, about which the rates above are taken
    mean_travel: np.ndarray  # [m] (n, 2) mean wheel travel from static
    mean_ride_height: np.ndarray  # [m] (n, 2) mean ride height at the axles
    mean_contact_load: np.ndarray  # [N] (n, 2) mean (clipped) contact load
    mean_downforce: np.ndarray  # [N] (n, 2) E[aero load] over the ride-height distribution
    aero_stiffness: np.ndarray  # [N/m] (n, 2, 2) E[dF_aero_i/dh_j]
    ride_height_cov: np.ndarray  # [m^2] (n, 2, 2) ride-height covariance (the aero's datum)
    unclipped_load_rms: np.ndarray  # [N] (n, 2) std of the unclipped tyre load
    quasi_static_travel: np.ndarray  # [m] (n, 2) the sweep's wheel travel
    # (n,) int: 2 the full mean state (the Gaussian mean forces in equilibrium, aero averaged
    # over the ride-height spread); 1 the aero loads at the mean ride heights only; 0 the mean
    # held at the quasi-static state: the fall-backs where the fuller model has no fixed point
    mean_level: np.ndarray
    # [N^2] (n, 2) contact-load variance of the aero loads' quadratic part (AERO_QUADRATIC),
    # included in the response's variance and in contact_load_rms
    aero_quadratic_variance: np.ndarray | None = None

    @property
    def wheel_damping(self) -> np.ndarray:
        """[N*s/m] (n, 2) suspension damping at the wheel: dampers plus loops."""
        return self.damper_rate + self.hysteresis_damping

    @property
    def ride_height_rms(self) -> np.ndarray:
        """[m] (n, 2) RMS ride-height fluctuation at the axles (above the aero's datum)."""
        return np.sqrt(np.diagonal(self.ride_height_cov, axis1=1, axis2=2))

    @property
    def travel_shift(self) -> np.ndarray:
        """[m] (n, 2) mean wheel travel minus the quasi-static one (rectification)."""
        return self.mean_travel - self.quasi_static_travel

    @property
    def contact_load_rms(self) -> np.ndarray:
        """[N] (n, 2) standard deviation of the contact load a tyre that cannot pull carries:
        the Gaussian unclipped load ``N(unclipped_load, unclipped_load_rms^2)`` clipped at zero
        (:func:`aeroride.core.equivalent.clipped_gaussian_std`). Below about 1 % lift-off it is
        the linear model's contact-load RMS; beyond, it is what a rig or a load cell records."""
        extra = 0.0 if self.aero_quadratic_variance is None else self.aero_quadratic_variance
        return clipped_gaussian_std(
            self.unclipped_load, np.sqrt(self.unclipped_load_rms**2 + extra)
        )


@dataclass(frozen=True)
class AnalysisResult:
    """Every stage of the analysis of one car."""

    sweep: SweepResult
    linear: LinearModel
    response: ResponseResult
    rhpi: RhpiResult
    linearisation: str = "tangent"  # "tangent" or "equivalent"
    equivalent: EquivalentResult | None = None  # the fixed point, in equivalent mode
    road_responses: tuple[tuple[RoadPSD, ResponseResult], ...] = ()  # circuits' own roads
    _cache: DerivedCache = field(
        default_factory=DerivedCache, init=False, repr=False, compare=False
    )

    @property
    def liftoff_probability(self) -> np.ndarray:
        """P(tyre lift-off) per speed and axle [-] (n, 2), from the model of ``linearisation``.

        Tangent: a Gaussian contact load about the quasi-static load; equivalent: about the
        unclipped mean that carries the mean load (``EquivalentResult.unclipped_load``).
        """
        if self.equivalent is not None:
            return self.equivalent.liftoff_probability
        return self.response.liftoff_probability

    @property
    def bump_stop_probability(self) -> np.ndarray:
        """P(wheel travel beyond the first bump-stop contact) per speed and axle [-] (n, 2)."""
        if self.equivalent is not None:
            return self.equivalent.bump_stop_probability
        return self.response.bump_stop_probability

    @property
    def ride_height(self) -> RideHeightStats:
        """Dynamic ride height above the road on the analysis road, per speed and axle
        (:func:`aeroride.core.clearance.ride_height_statistics`, computed once)."""
        return self._cache.get("ride_height", lambda: ride_height_statistics(self))

    @property
    def ride_height_rms(self) -> np.ndarray:
        """RMS of the ride height above the road about its quasi-static mean [m] (n, 2);
        NaN where the response is not valid."""
        return self.ride_height.rms

    @property
    def ground_contact_probability(self) -> np.ndarray:
        """P(ride height < ground clearance) per speed and axle [-] (n, 2), a Gaussian ride
        height of :attr:`ride_height_rms` about the quasi-static one; NaN where not valid."""
        return self.ride_height.ground_contact_probability

    @property
    def modes(self) -> ModesResult:
        """Natural frequencies, damping ratios and stability per speed."""
        return self.response.modes

    @property
    def warnings(self) -> tuple[str, ...]:
        """The sweep's warnings, the response's, then the dynamic ride height's."""
        return self.sweep.warnings + self.response.warnings + self.ride_height.warnings

    def to_dataframe(self):
        """Per-speed summary: the sweep joined with the contact-load RMS (pandas, lazily)."""
        df = self.sweep.to_dataframe()
        rms = self.response.to_dataframe().drop(columns="speed_kph")
        return df.join(rms)


def _circuits(circuits, where: str) -> tuple[Circuit, ...]:
    if isinstance(circuits, Circuit):
        return (circuits,)
    if isinstance(circuits, str | bytes) or not hasattr(circuits, "__iter__"):
        raise InputError(
            f"{where} takes circuits as a sequence of Circuit (aeroride.seed_circuits() or "
            f"aeroride.load_circuits(path)), got {type(circuits).__name__}"
        )
    out = tuple(circuits)
    for c in out:
        checks.instance(c, Circuit, where, "circuits of type Circuit", "aeroride.seed_circuits()")
    return out


def speeds_covering(
    circuits,
    v_max_kph: float = DEFAULT_V_MAX_KPH,
    step_kph: float = DEFAULT_SPEED_STEP_KPH,
) -> np.ndarray:
    """The seed's grid from 0, extended to cover every circuit window.

    Parameters
    ----------
    circuits : sequence of Circuit
    v_max_kph : float
        Top of the grid [km/h] when the circuits end below it; default 230.
    step_kph : float
        Grid step [km/h]; default 5.

    Returns
    -------
    numpy.ndarray
        Speeds [m/s].
    """
    circuits = _circuits(circuits, "speeds_covering()")
    v_max_kph = checks.finite_number(v_max_kph, "speeds_covering()", "v_max_kph", low=0.0)
    step_kph = checks.finite_number(step_kph, "speeds_covering()", "step_kph", low=0.0)
    top = max([v_max_kph, *(to_kph(c.top_speed) for c in circuits)])
    return default_speeds(step_kph * np.ceil(top / step_kph - 1e-9), step_kph)


def analyze(
    car: Car,
    circuits: tuple[Circuit, ...] = (),
    *,
    road: RoadPSD | None = None,
    speeds=None,
    band: tuple[float, float] = DEFAULT_BAND,
    rtol: float = DEFAULT_RTOL,
    on_invalid: Literal["raise", "skip"] = "raise",
    linearisation: str = "tangent",
) -> AnalysisResult:
    """Quasi-static sweep, linearisation, contact-load response and RHPI of a car.

    Parameters
    ----------
    car : Car
        The car (``aeroride.load_car(path)`` reads a car file).
    circuits : sequence of Circuit
        Circuits to index; the default speed grid is extended to cover their windows and
        speed distributions.
    road : RoadPSD, optional
        Road or MeasuredRoad of the seed's window integral, and of ``RHPI_t`` on circuits
        without a road of their own; default ISO 8608 class C (the seed's). A circuit's own
        road (``Circuit.road``) gets its response once per distinct road.
    speeds : array_like, optional
        Speeds [m/s]; default 0-230 km/h in 5 km/h steps (extended for the circuits).
    band : (float, float)
        Frequency band [Hz]; default 0.1-60 Hz.
    rtol : float
        Grid-convergence tolerance of the RMS [-].
    on_invalid : {"raise", "skip"}
        A circuit whose window or distribution reaches speeds without a valid RMS: raise a
        WindowError, or leave it out of the RHPI with its reason (:func:`~aeroride.core.rhpi.rhpi`).
    linearisation : {"tangent", "equivalent"}
        ``"tangent"`` (default, the seed's): elements linearised at the quasi-static point.
        ``"equivalent"``: Gaussian equivalent linearisation iterated to a fixed point per speed
        (:func:`equivalent_linearisation`); speeds that do not converge are warned about and
        left without an RMS.

    Returns
    -------
    AnalysisResult

    Raises
    ------
    InputError
        If an argument has the wrong type or a NaN, infinite or out-of-range value.
    PhysicsError
        If the physics breaks down (no equilibrium, no damping); names the speed and why.
    """
    checks.instance(car, Car, "analyze()", "a Car", "use aeroride.load_car(path) for a file")
    if linearisation not in LINEARISATIONS:
        raise InputError(
            f"analyze(): linearisation must be one of {', '.join(map(repr, LINEARISATIONS))}, "
            f"got {linearisation!r}"
        )
    circuits = _circuits(circuits, "analyze()")
    road = default_road() if road is None else road
    road_argument(road, "analyze()")
    band = checks.band(band, "analyze()", BAND_LIMITS)
    speed = (
        speeds_covering(circuits)
        if speeds is None
        else checks.speeds(speeds, "analyze()", MAX_SPEEDS)
    )
    sw = sweep(car, speed)
    lin, resp, eq = linearised_response(sw, road, band=band, rtol=rtol, linearisation=linearisation)

    def respond(other: RoadPSD) -> ResponseResult:
        if linearisation == "tangent":  # linear in the road: a level change is a rescaling
            scaled = rescaled_response(resp, other)
            return response(lin, other, band=band, rtol=rtol) if scaled is None else scaled
        return linearised_response(sw, other, band=band, rtol=rtol, linearisation=linearisation)[1]

    own = circuit_responses(circuits, respond)
    by_road = {road_key(r): x for r, x in own}
    return AnalysisResult(
        sweep=sw,
        linear=lin,
        response=resp,
        rhpi=rhpi(resp, circuits, on_invalid=on_invalid, road_responses=by_road),
        linearisation=linearisation,
        equivalent=eq,
        road_responses=own,
    )


def circuit_responses(circuits, respond) -> tuple[tuple[RoadPSD, ResponseResult], ...]:
    """The contact-load response on each distinct road of the circuits, computed once per road.

    Circuits without a road of their own (``road=None``) use the analysis road and add nothing.
    Equal ISO roads share one response (see :func:`aeroride.core.rhpi.road_key`).

    Parameters
    ----------
    circuits : sequence of Circuit
    respond : callable
        ``respond(road) -> ResponseResult`` on the analysis's model (an equivalent
        linearisation is iterated again on each road: its rates depend on the road).

    Returns
    -------
    tuple of (RoadPSD, ResponseResult)
        One pair per distinct road, in the order the circuits first name them.
    """
    seen: dict = {}
    for c in _circuits(circuits, "circuit_responses()"):
        if c.road is not None and road_key(c.road) not in seen:
            seen[road_key(c.road)] = (c.road, respond(c.road))
    return tuple(seen.values())


def linearised_response(
    sw: SweepResult,
    road: RoadPSD,
    *,
    band: tuple[float, float] = DEFAULT_BAND,
    rtol: float = DEFAULT_RTOL,
    linearisation: str = "tangent",
) -> tuple[LinearModel, ResponseResult, EquivalentResult | None]:
    """The linear model and response of a sweep in either linearisation (what analyze runs).

    Returns ``(linear, response, equivalent)``: in tangent mode the seed's model and None; in
    equivalent mode the model at the fixed point's rates, its response (lift-off warnings from
    the equivalent model; speeds that did not converge named and left invalid) and the
    :class:`EquivalentResult`.
    """
    if linearisation not in LINEARISATIONS:
        raise InputError(
            f"linearisation must be one of {', '.join(map(repr, LINEARISATIONS))}, "
            f"got {linearisation!r}"
        )
    lin = linearise(sw)
    resp = response(lin, road, band=band, rtol=rtol)
    if linearisation == "tangent":
        return lin, resp, None
    eq, eigs = _equivalent_state(resp, EQUIVALENT_RTOL, EQUIVALENT_MAX_ITER)
    # equivalent_model's matrices assembled directly (equal to rounding, tested)
    lin_eq = _assembled_model(sw, _rates_of(eq), _mean_of(eq), np.arange(sw.speed.size))
    eigs.seed(lin_eq)  # the fixed point's last model at each speed is the final one
    resp_eq = response(lin_eq, road, band=band, rtol=rtol)
    if AERO_QUADRATIC:
        extra = np.zeros_like(eq.unclipped_load_rms)
        on = eq.included & resp_eq.valid
        if on.any():
            extra[on] = aero_quadratic_variance(
                lin_eq.rows(on),
                sw.speed[on],
                eq.mean_ride_height[on],
                eq.ride_height_cov[on] * (eq.mean_level[on] == 2)[:, None, None],
                resp_eq.road,
                band,
            )
        eq = dataclasses.replace(eq, aero_quadratic_variance=extra)
        resp_eq = dataclasses.replace(resp_eq, variance=resp_eq.variance + extra)
    return lin_eq, _equivalent_response(resp_eq, eq), eq


def _rates_of(eq: EquivalentResult) -> dict:
    return {
        "k": eq.wheel_rate,
        "c": eq.damper_rate,
        "h": eq.hysteresis_damping,
        "kt": eq.tyre_rate,
        "ct": eq.tyre_damping,
    }


def _mean_of(eq: EquivalentResult) -> dict:
    return {
        "mu": eq.mean_travel,
        "h": eq.mean_ride_height,
        "load": eq.mean_contact_load,
        "aero": eq.mean_downforce,
        "slope": eq.aero_stiffness,
    }


def _equivalent_response(resp: ResponseResult, eq: EquivalentResult) -> ResponseResult:
    """The equivalent model's response with its warnings: lift-off from the equivalent model,
    and the speeds that did not converge (left without an RMS)."""
    failed = eq.included & ~eq.converged
    kept = [w for w in resp.warnings if "tyre lift-off probability above" not in w]
    kept += liftoff_warnings(
        resp.speed_kph,
        np.where(resp.valid[:, None], eq.liftoff_probability, 0.0),
        "equivalent model",
    )
    for level, what in (
        (1, "aero loads at the mean ride heights only (averaged over the ride-height spread"),
        (0, "mean held at the quasi-static state (with the Gaussian mean forces"),
    ):
        flat = eq.included & (eq.mean_level == level) & resp.valid
        if flat.any():
            v = resp.speed_kph[flat]
            kept.append(
                f"equivalent model: {what}, it has no stationary state) at "
                + ", ".join(f"{x:.0f}" for x in v[:8])
                + (f" and {v.size - 8} more" if v.size > 8 else "")
                + " km/h: the road is too rough for the Gaussian mean state there"
            )
    if failed.any():
        v = resp.speed_kph[failed]
        kept.append(
            "equivalent linearisation did not converge at "
            + ", ".join(f"{x:.0f}" for x in v[:8])
            + (f" and {v.size - 8} more" if v.size > 8 else "")
            + f" km/h (within {EQUIVALENT_MAX_ITER} iterations): no RMS is reported there"
        )
    return dataclasses.replace(resp, valid=resp.valid & ~failed, warnings=tuple(kept))


def _tyre_equivalent(car: Car, load: np.ndarray, sd: np.ndarray, sdd: np.ndarray):
    """Equivalent tyre rate, damping, unclipped mean load and lift-off probability (n, 2)."""
    kt, ct = _tyre_constants(car)
    s = np.sqrt((kt * sd) ** 2 + (ct * sdd) ** 2)
    m = tyre_unclipped_load(load, s)
    contact = ndtr(_ratio(m, s))
    return kt * contact, ct * contact, m, 1.0 - contact


# how the tyre that cannot pull is linearised: "variance" (default), the linear tyre whose
# force has the variance of the clipped Gaussian load, gain std(max(0, L))/std(L); "price", the
# least-squares (Price) gain P(contact). docs/dampers-and-equivalent-linearisation.md, 3.3
TYRE_CRITERION = "variance"
# True: the mean state is solved (the Gaussian mean forces in equilibrium, the aero averaged over
# the ride heights); False: the mean is held at the quasi-static state and the aero is tangent,
# the model without its mean state (what the full car's equivalent linearisation still is)
MEAN_STATE = True


def _tyre_gain(m: np.ndarray, s: np.ndarray) -> np.ndarray:
    """The equivalent tyre's gain on its rate and damping [-] (m, 2) (``TYRE_CRITERION``)."""
    if TYRE_CRITERION == "price":
        return ndtr(_ratio(m, s))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(s > 0, clipped_gaussian_std(m, s) / np.where(s > 0, s, 1.0), 1.0)


def _tyre_rates(m: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The tyre's gain (:func:`_tyre_gain`) and lift-off probability ``P(L < 0)`` (m, 2), by
    the compiled loop for the default criterion where numba is in use."""
    from aeroride.core.equivalent import compiled_tyre_rows

    rows = compiled_tyre_rows() if TYRE_CRITERION == "variance" else None
    if rows is None:
        return _tyre_gain(m, s), 1.0 - ndtr(_ratio(m, s))
    m, s = np.ascontiguousarray(m, dtype=float), np.ascontiguousarray(s, dtype=float)
    gain, liftoff = np.empty(m.shape), np.empty(m.shape)
    rows(m.reshape(-1), s.reshape(-1), gain.reshape(-1), liftoff.reshape(-1))
    return gain, liftoff


def _tyre_constants(car: Car) -> tuple[np.ndarray, np.ndarray]:
    return (
        np.array([car.front.tyre_rate, car.rear.tyre_rate]),
        np.array([car.front.tyre_damping, car.rear.tyre_damping]),
    )


def _ratio(m: np.ndarray, s: np.ndarray) -> np.ndarray:
    """m / s with its s -> 0 limit (+inf for the positive loads of a car on the ground)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(s > 0, m / np.where(s > 0, s, 1.0), np.inf)


def _ride_height_cov(sig: np.ndarray) -> np.ndarray:
    """Ride-height covariance (m, 2, 2) [m^2] from the RMS of hf, hr and hf + hr (columns 8-10)."""
    vf, vr, vs = sig[:, 8] ** 2, sig[:, 9] ** 2, sig[:, 10] ** 2
    c = 0.5 * (vs - vf - vr)
    return np.stack([np.stack([vf, c], axis=-1), np.stack([c, vr], axis=-1)], axis=1)


def _solve_mean(sw: SweepResult, rows, sig, mean: dict, spring_mean, damper_mean):
    """Newton's method for the mean wheel travels of the speeds ``rows`` (m, 2) [m], in place.

    The mean equations are, per axle i, ``E[dF_spring_i(S_i)] + E[F_damper_i] =
    q*S*E[CzX_i(H)]``, with ``S_i ~ N(mu_i, sigma_i^2)``, the mean ride heights
    ``h0 - mu - (m - P0)/k_t`` (``m`` the unclipped tyre load whose clipped mean is the mean
    contact load ``P0 + E[dF_spring] + E[F_damper]``, :func:`tyre_unclipped_load`) and
    ``H ~ N(h_mean, cov)``. From the last solution (``mean["guess"]``), until a step is below
    ``MEAN_ATOL`` (in every evaluation of the fixed point: its last model is the final one).
    The mean state of the last travel evaluated is written to ``mean``; returns its spring
    rates (m, 2), the unclipped tyre load and its spread. The same iteration runs compiled
    where numba is in use and the model is the default one (:func:`_mean_compiled`), else in
    numpy below.
    """
    car = sw.car
    kt, ct = _tyre_constants(car)
    h0 = np.array([car.front.static_ride_height, car.rear.static_ride_height])
    p0 = (sw.contact_load - sw.axle_downforce)[rows]
    qs = 0.5 * car.aero.air_density * car.aero.reference_area * sw.speed[rows] ** 2
    st = sig[:, 0:2]
    s_load = np.sqrt((kt * sig[:, 4:6]) ** 2 + (ct * sig[:, 6:8]) ** 2)
    level = mean["level"][rows]
    cov = _ride_height_cov(sig) * (level == 2)[:, None, None]
    fixed = (level == 0)[:, None]  # the mean held at the quasi-static state
    order = _aero_order(car)
    mu = mean["guess"][rows]
    m_start = mean["m"][rows]
    qs_state = (sw.contact_load[rows], sw.ride_height[rows], level == 0)
    state = (mu, m_start.copy(), st, s_load, p0, *qs_state, damper_mean, qs, kt, h0, cov)
    fast = _mean_compiled(car, state, MEAN_ATOL)
    if fast is not None:
        mu, step, fs, ks, load, m, h, cz, slope = fast
        return _store_mean(mean, rows, mu, step, h, load, qs, cz, slope, m, s_load, ks)
    step = np.zeros_like(mu)
    for _ in range(MEAN_MAX_ITER):
        mu = mu - step
        fs, ks = spring_mean(mu, st)
        load = np.where(fixed, sw.contact_load[rows], np.maximum(p0 + fs + damper_mean, 1e-6 * p0))
        m = tyre_unclipped_load(load, s_load, initial=m_start)
        m_start = m
        contact = ndtr(_ratio(m, s_load))
        h = np.where(fixed, sw.ride_height[rows], h0 - mu - (m - p0) / kt)
        cz, slope = aero_expectation(car.aero, h, cov, order, bounds=_aero_bounds(car))
        res = np.where(fixed, 0.0, fs + damper_mean - qs[:, None] * cz)
        dh = -(1.0 + ks / (kt * np.maximum(contact, 1e-12)))
        jac = -(qs[:, None, None] * slope) * dh[:, None, :]
        jac[:, 0, 0] += ks[:, 0]
        jac[:, 1, 1] += ks[:, 1]
        step = np.linalg.solve(jac, res[:, :, None])[:, :, 0]
        largest = np.abs(step).max()
        if largest <= MEAN_ATOL:
            break
    return _store_mean(mean, rows, mu, step, h, load, qs, cz, slope, m, s_load, ks)


def _store_mean(mean, rows, mu, step, h, load, qs, cz, slope, m, s_load, ks):
    """Write the mean state of the speeds ``rows`` to ``mean``; :func:`_solve_mean`'s return."""
    mean["guess"][rows] = mu - step
    mean["mu"][rows], mean["h"][rows], mean["load"][rows] = mu, h, load
    mean["aero"][rows], mean["slope"][rows] = qs[:, None] * cz, qs[:, None, None] * slope
    mean["m"][rows], mean["s_load"][rows] = m, s_load
    return ks, m, s_load


def _mean_compiled(car: Car, state: tuple, tol: float):
    """:func:`_solve_mean`'s Newton iteration compiled (numba), or None where it does not apply
    (no numba, a spring closure other than the Gaussian, an aeromap that is not the seed's
    polynomial or is held at its range) or hands over to the numpy loop (a tyre whose unclipped
    mean load goes negative, a non-finite step): ``(mu, step, fs, ks, load, m, h, cz, slope)``
    of the same iteration, the same arithmetic to rounding (tested)."""
    from aeroride.core import equivalent as eqm

    newton = eqm.compiled_mean_newton()
    if newton is None or _aero_order(car) != 3 or _aero_bounds(car) is not None:
        return None
    springs = (car.front.springs, car.rear.springs)
    stops = any(e.bump_stop is not None for axle in springs for e in axle)
    if (eqm.SPRING_CLOSURE != "gaussian" and stops) or not all(springs):
        return None
    a = car.aero
    maps = cast(Any, (a.downforce, a.balance if a.balance is not None else a.pitch_moment))
    refs = np.array([a.ride_height_reference_front, a.ride_height_reference_rear])
    nodes, weights = eqm._hermite_2d(3)  # polynomials (_aero_order 3): as_array() exists
    aero = (maps[0].as_array(), maps[1].as_array(), a.balance is not None, refs, nodes, weights)
    args = tuple(np.ascontiguousarray(x) for x in state)
    n = args[0].shape[0]
    out = (*(np.empty((n, 2)) for _ in range(8)), np.empty((n, 2, 2)))
    if not newton(args, _spring_curves(springs), aero, tol, MEAN_MAX_ITER, out):
        return None
    return out


@lru_cache(maxsize=32)
def _spring_curves(springs: tuple) -> tuple:
    """The axles' spring + bump-stop curves (mid curves of loops) flattened for the compiled
    mean-state Newton: breaks, coefficients, their offsets per curve and the curve's axle."""
    from aeroride.core.equivalent import _element_curve

    curves = [(i, _element_curve(e, True)) for i, axle in enumerate(springs) for e in axle]
    b_off = np.cumsum([0] + [c.breaks.__len__() for _, c in curves])
    p_off = np.cumsum([0] + [len(c.breaks) + 1 for _, c in curves])
    return (
        np.concatenate([np.asarray(c.breaks, dtype=float) for _, c in curves]),
        np.ascontiguousarray(np.concatenate([c.coefficients for _, c in curves])),
        b_off.astype(np.int64),
        p_off.astype(np.int64),
        np.array([i for i, _ in curves], dtype=np.int64),
    )


def _aero_order(car: Car) -> int:
    """Gauss-Hermite points per ride height for the aero expectations: 3 for the seed's
    polynomials (a quadratic Cz times a linear balance or pitch moment is a cubic, integrated
    exactly), 7 for a grid (spline) map or a polynomial held at its range (``AERO_RANGE``)."""
    from aeroride.core.car import Polynomial2

    a = car.aero
    maps = (a.downforce, a.balance if a.balance is not None else a.pitch_moment)
    exact = all(type(x) is Polynomial2 for x in maps)
    return 3 if exact and _aero_bounds(car) is None else AERO_RANGE_ORDER


# True: the equivalent model averages the seed's polynomial aeromap as the rig runs it, held at
# its range's edges (ground clearance to twice the static ride height, the ride height clipped:
# rig.default_aeromap_range); False: the polynomial everywhere (docs/..., 3.6)
AERO_RANGE = False
# Gauss-Hermite points per ride height over a clipped (kinked) map: the validation's cell
# counts move by up to 4 of 120 between 7 and 21 points, and settle from 21 to 31
AERO_RANGE_ORDER = 31


def _aero_bounds(car: Car):
    """The ride-height range ((lo, hi), (lo, hi)) [m] of the seed's polynomial map, or None."""
    if not (AERO_RANGE and car.aero.polynomial):
        return None
    c = car.ground_clearance
    return ((c, 2.0 * car.front.static_ride_height), (c, 2.0 * car.rear.static_ride_height))


def _damper_equivalent(axle, sigma_v: np.ndarray):
    """:func:`axle_damper_equivalent`, at once for linear dampers (their own rate, no mean)."""
    if axle.linear_dampers:
        return GaussianLinearisation(np.zeros_like(sigma_v), np.full_like(sigma_v, axle.damping))
    return axle_damper_equivalent(axle, sigma_v)


def _element_rates(sw: SweepResult, rows: np.ndarray, sig: np.ndarray, mean: dict) -> dict:
    """Equivalent rates of the speeds ``rows`` from their RMS values ``sig`` (m, 11), about the
    mean state (:func:`_solve_mean` to ``MEAN_ATOL``, updated in ``mean``)."""
    car = sw.car
    axles = (car.front, car.rear)
    d = [_damper_equivalent(axle, sig[:, 2 + i]) for i, axle in enumerate(axles)]
    damper_mean = np.stack([x.mean for x in d], axis=1)

    def spring_mean(mu, st):
        return _spring_mean(car, mu, st)

    ks, m, s_load = _solve_mean(sw, rows, sig, mean, spring_mean, damper_mean)
    mu = mean["mu"][rows]
    kt, ct = _tyre_constants(car)
    contact, liftoff = _tyre_rates(m, s_load)
    out = {"k": ks, "c": np.stack([x.rate for x in d], axis=1), "h": np.zeros((rows.size, 2))}
    for i, axle in enumerate(axles):
        if all(e.hysteresis is None for e in axle.springs):
            continue  # no loops: no loop damping
        h = axle_hysteresis_damping(axle, mu[:, i], sig[:, i], sig[:, 2 + i])
        out["h"][:, i] = np.where(np.isfinite(h), h, 0.0)
    out.update(kt=kt * contact, ct=ct * contact, m=m, p=liftoff)
    return out


def _spring_mean(car: Car, mu: np.ndarray, st) -> tuple[np.ndarray, np.ndarray]:
    """Mean spring + bump-stop forces and equivalent rates (m, 2) of the axles at the mean
    travels ``mu`` and RMS travels ``st`` (m, 2) [m] (loops by their mid curve)."""
    axles = (car.front, car.rear)
    g = [axle_equivalent(a, mu[:, i], st[:, i], loop_mid=True) for i, a in enumerate(axles)]
    return np.stack([x.mean for x in g], axis=1), np.stack([x.rate for x in g], axis=1)


def _mean_forces(car: Car, sig: np.ndarray, mu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The dampers' mean forces and the springs' mean-force shifts (m, 2) [N] of the speeds
    whose RMS values are ``sig`` (m, 11), about the mean travels ``mu`` (m, 2) [m]."""
    axles = (car.front, car.rear)
    damper = np.stack([_damper_equivalent(a, sig[:, 2 + i]).mean for i, a in enumerate(axles)], 1)
    spring = _spring_mean(car, mu, sig[:, 0:2])[0] - _spring_mean(car, mu, 0.0 * mu)[0]
    return damper, spring


def _tangent_rates(sw: SweepResult) -> dict:
    """The tangent model's element rates, in the layout of :func:`_element_rates`."""
    car = sw.car
    n = sw.speed.size
    axles = (car.front, car.rear)

    def per_axle(values) -> np.ndarray:
        return np.broadcast_to(np.asarray(values, dtype=float), (n, 2)).copy()

    return {
        "k": np.array(sw.axle_rate, dtype=float),
        "kmean": np.zeros((n, 2)),
        "c": per_axle([a.damping for a in axles]),
        "cmean": np.zeros((n, 2)),
        "h": np.zeros((n, 2)),
        "kt": per_axle([a.tyre_rate for a in axles]),
        "ct": per_axle([a.tyre_damping for a in axles]),
        "m": np.array(sw.contact_load, dtype=float),
        "p": np.zeros((n, 2)),
    }


def _tangent_mean(sw: SweepResult) -> dict:
    """The quasi-static state in the layout of the mean state of :func:`_solve_mean`."""
    car = sw.car
    h = np.array(sw.ride_height, dtype=float)
    _, _, dczf, dczr = car.aero.axle_coefficients(h[:, 0], h[:, 1])
    qs = 0.5 * car.aero.air_density * car.aero.reference_area * sw.speed**2
    slope = np.stack([np.stack(dczf, axis=-1), np.stack(dczr, axis=-1)], axis=1)
    return {
        "mu": np.array(sw.wheel_travel, dtype=float),
        "guess": np.array(sw.wheel_travel, dtype=float),
        "h": h,
        "load": np.array(sw.contact_load, dtype=float),
        "aero": np.array(sw.axle_downforce, dtype=float),
        "slope": qs[:, None, None] * slope,
        "m": np.array(sw.contact_load, dtype=float),
        "s_load": np.zeros((sw.speed.size, 2)),
        # 2: the full mean state; 1: aero loads at the mean ride heights only; 0: the mean held
        # at the quasi-static state (the fall-backs where the fuller model found no fixed point)
        "level": np.full(sw.speed.size, 2),
    }


def equivalent_model(sw: SweepResult, rates: dict, mean: dict, rows=None) -> LinearModel:
    """The linear model about the equivalent mean state with the equivalent rates.

    The sweep's travels, ride heights, contact loads and aero loads are replaced by the mean
    state's (the shifted equilibrium), the element rates by ``rates`` and the aero stiffness
    ``q*S*dCzX/dh`` (and the induced-angle damping, ``rho*S*V/2 * dCzX/dh``) by the Gaussian
    average over the ride heights. ``rows`` selects speeds (default all).
    """
    sel = slice(None) if rows is None else rows
    shifted = dataclasses.replace(
        sw,
        speed=sw.speed[sel],
        wheel_travel=mean["mu"][sel],
        ride_height=mean["h"][sel],
        contact_load=mean["load"][sel],
        axle_downforce=mean["aero"][sel],
        axle_rate=rates["k"][sel],
    )
    lin = linearise(
        shifted,
        wheel_rate=rates["k"][sel],
        wheel_damping=rates["c"][sel] + rates["h"][sel],
        tyre_rate=rates["kt"][sel],
        tyre_damping=rates["ct"][sel],
    )
    return _with_aero_slope(lin, mean["slope"][sel])


def _assembled_model(sw: SweepResult, rates: dict, mean: dict, rows: np.ndarray) -> LinearModel:
    """:func:`equivalent_model` of the speeds ``rows`` assembled directly, for the fixed point.

    The same matrices (``K = T' diag(k) T + diag(0, 0, k_t) + P' G P``, ``C`` likewise with the
    induced-angle map, seed eqs. 10-16) from the rates and the mean aero stiffness ``G``
    without evaluating the aeromap at the ride heights, which the equivalent model replaces
    anyway; equal to :func:`equivalent_model` to rounding (tested).
    """
    from aeroride.core.linear import _SEL_U, assembled

    car = sw.car
    n = rows.size
    t, p, pt, w, tt, uu, m0, minv = _assembly_constants(car)
    speed = sw.speed[rows]
    g = mean["slope"][rows]
    g_damp = g / np.where(speed > 0, speed, 1.0)[:, None, None] * (speed > 0)[:, None, None]
    kt, ct = rates["kt"][rows], rates["ct"][rows]
    k_aero = pt @ g @ p  # P' G P
    c_aero = pt @ g_damp @ w
    kk = (rates["k"][rows] @ tt + kt @ uu).reshape(n, 4, 4) + k_aero
    cw = rates["c"][rows] + rates["h"][rows]
    cc = (cw @ tt + ct @ uu).reshape(n, 4, 4) + c_aero
    b0 = _SEL_U.T[None] * kt[:, None, :]
    if car.aero.datum == "road":
        b0 = b0 + aero_road_input(k_aero, car.a, car.b)
    b1 = _SEL_U.T[None] * ct[:, None, :]
    mm = np.broadcast_to(m0, (n, 4, 4))
    a_mat, b_mat, minv_b1 = _first_order_states(minv, cc, kk, b0, b1)
    cq, cdq = -kt[:, :, None] * _SEL_U, -ct[:, :, None] * _SEL_U
    cs = np.concatenate([cq, cdq], axis=2)
    ds = kt[:, :, None] * np.eye(2) + cdq @ minv_b1
    e = ct[:, :, None] * np.eye(2)
    shifted = dataclasses.replace(
        sw,
        speed=speed,
        wheel_travel=mean["mu"][rows],
        ride_height=mean["h"][rows],
        contact_load=mean["load"][rows],
        axle_downforce=mean["aero"][rows],
        axle_rate=rates["k"][rows],
    )
    first = (a_mat, b_mat, cs, ds, e, minv_b1)
    return assembled(shifted, np.array(mm), cc, kk, b0, b1, k_aero, c_aero, first, t)


def _assembly_constants(car: Car) -> tuple:
    """The car's constant maps for :func:`_assembled_model`: T, P, P', the induced-angle map,
    the rate outer products of T and of the unsprung selection, the mass matrix and its
    inverse (shared, read-only)."""
    return _constants_of(
        car.a,
        car.b,
        car.induced_lever,
        car.sprung_mass,
        car.pitch_inertia,
        car.front.unsprung_mass,
        car.rear.unsprung_mass,
    )


@lru_cache(maxsize=16)
def _constants_of(a, b, lq, m, inertia, m_front, m_rear) -> tuple:
    from aeroride.core.linear import _SEL_U

    t, p = _kinematics(a, b)
    w = np.array([[-a, a * lq, 0.0, 0.0], [b, -b * lq, 0.0, 0.0]])
    tt = (t[:, :, None] * t[:, None, :]).reshape(2, 16)
    uu = (_SEL_U[:, :, None] * _SEL_U[:, None, :]).reshape(2, 16)
    mm = np.diag([m, inertia, m_front, m_rear])
    out = (t, p, np.ascontiguousarray(p.T), w, tt, uu, mm, np.linalg.inv(mm))
    for x in out:
        x.flags.writeable = False
    return out


def _first_order_states(minv, cc, kk, b0, b1):
    """The state matrices of :func:`aeroride.core.linear._first_order` with one mass matrix
    (inverse ``minv`` (4, 4)): ``A`` (n, 8, 8), ``B`` (n, 8, 2) and ``M^-1 B1``."""
    n = cc.shape[0]
    minv_b1 = minv @ b1
    a_mat = np.zeros((n, 8, 8))
    a_mat[:, :4, 4:] = np.eye(4)
    a_mat[:, 4:, :4] = -minv @ kk
    a_mat[:, 4:, 4:] = -minv @ cc
    b_mat = np.concatenate([minv_b1, minv @ (b0 - cc @ minv_b1)], axis=1)
    return a_mat, b_mat, minv_b1


def _with_aero_slope(lin: LinearModel, g: np.ndarray) -> LinearModel:
    """``lin`` with the aero stiffness matrix ``g[i, j] = dF_aero_i/dh_j`` (n, 2, 2) [N/m]."""
    car = lin.sweep.car
    a, b = car.a, car.b
    _, p = _kinematics(a, b)
    lq = car.induced_lever
    w = np.array([[-a, a * lq, 0.0, 0.0], [b, -b * lq, 0.0, 0.0]])  # as in linearise
    v = lin.sweep.speed
    g_damp = g / np.where(v > 0, v, 1.0)[:, None, None] * (v > 0)[:, None, None]
    k_aero = np.einsum("ia,nij,jb->nab", p, g, p)
    c_aero = np.einsum("ia,nij,jb->nab", p, g_damp, w)
    dk, dc = k_aero - lin.K_aero, c_aero - lin.C_aero
    db0 = np.zeros_like(lin.B0)
    if car.aero.datum == "road":
        db0 = aero_road_input(k_aero, a, b) - aero_road_input(lin.K_aero, a, b)
    # the first-order form (linear._first_order) changed by the increments only: the mass
    # matrix is the car's at every speed, so one inverse
    minv = np.linalg.inv(lin.M[0])
    a_mat = lin.A.copy()
    a_mat[:, 4:, :4] -= minv @ dk
    a_mat[:, 4:, 4:] -= minv @ dc
    b_mat = lin.B.copy()
    b_mat[:, 4:] += minv @ (db0 - dc @ (minv @ lin.B1))
    return dataclasses.replace(
        lin,
        K=lin.K + dk,
        C=lin.C + dc,
        K_aero=k_aero,
        C_aero=c_aero,
        B0=lin.B0 + db0,
        A=a_mat,
        B=b_mat,
    )


def equivalent_linearisation(
    resp: ResponseResult,
    *,
    rtol: float = EQUIVALENT_RTOL,
    max_iter: int = EQUIVALENT_MAX_ITER,
) -> EquivalentResult:
    """Gaussian equivalent linearisation of a tangent response, iterated to a fixed point.

    Per speed, the RMS wheel travel, travel velocity, tyre deflection and its rate, and the
    ride-height covariance of the linear model (on the tangent response's converged frequency
    grid, wheelbase delay exact) give the mean state and the equivalent rates: the mean travels
    at which the Gaussian mean forces (springs and bump stops, dampers, the tyre's lift-off, the
    aero loads over the ride-height distribution) are in equilibrium (:func:`_solve_mean`), and
    about them the equivalent spring + bump-stop rate, the damper rate ``E[dF/dv]``, the loops'
    viscous equivalent, the equal-variance tyre and the aero stiffness ``E[dF_aero/dh]``.
    The car is linearised again about that state until the RMS values agree to ``rtol``
    (:func:`aeroride.core.equivalent.fixed_point`, Anderson accelerated), at most ``max_iter``
    evaluations per speed. The statistics are integrated on every other point of the tangent
    response's converged grid (the grid the physics asks for first:
    :func:`aeroride.core.response.start_points`); the final equivalent model's contact loads get
    their own converged grid. Speeds at rest, unstable or grounded are left out.
    """
    return _equivalent_state(resp, rtol, max_iter)[0]


def _equivalent_state(resp: ResponseResult, rtol: float, max_iter: int):
    """:func:`equivalent_linearisation` and the eigen-decompositions of the model last evaluated
    at each speed (an :class:`_EigenStore`): ``(eq, store)``.

    A converged speed keeps the RMS values its last model was evaluated at (``accept="input"``
    of :func:`fixed_point`), so that model, with its mean state solved to ``MEAN_ATOL``, is the
    final equivalent model, and its statistics (the image of that evaluation) are reported.
    """
    sw, lin_t = resp.linear.sweep, resp.linear
    # every other point of the converged grid: the first grid the physics asks for (four points
    # per delay ripple, two per half-power bandwidth), ample for the element statistics
    freq, road = resp.freq[:: 2 if resp.freq.size >= 257 else 1], resp.road
    rows = np.flatnonzero(resp.valid & (sw.speed > 0) & np.all(sw.contact_load > 0, axis=1))
    rates = _tangent_rates(sw)
    mean = _tangent_mean(sw)
    if not MEAN_STATE:
        mean["level"][:] = 0
    grid = _MotionGrid(freq, road, lin_t.tau[rows], sw.speed[rows])
    tangent = lin_t.rows(rows)  # with the eigen-decomposition the tangent response computed
    _seed_inverse(lin_t, tangent, rows)
    start = grid.rms(tangent, np.arange(rows.size))
    store = _EigenStore(sw.speed.size)

    def iterate(at: np.ndarray) -> FixedPointResult:
        """The fixed point of the speeds ``rows[at]`` (positions ``at`` in the grid's rows)."""

        def evaluate(sig: np.ndarray, index: np.ndarray) -> np.ndarray:
            r = rows[at[index]]
            new = _element_rates(sw, r, sig, mean)
            for key, value in new.items():
                rates[key][r] = value
            lin = _assembled_model(sw, rates, mean, r)
            out = grid.rms(lin, at[index])
            store.keep(lin, r)
            return out

        return fixed_point(
            evaluate,
            start[at],
            relaxation=1.0,
            rtol=rtol,
            max_iter=max_iter,
            memory=3,
            accept="input",
        )

    fp = iterate(np.arange(rows.size))
    fresh = _tangent_mean(sw)
    for level in (1, 0) if MEAN_STATE else ():  # again, with less of the mean state, where
        # there is no fixed point
        failed = np.flatnonzero(~fp.converged)
        if not failed.size:
            break
        for key in mean:
            mean[key][rows[failed]] = fresh[key][rows[failed]]
        mean["level"][rows[failed]] = level
        again = iterate(failed)
        fp = FixedPointResult(
            *(
                _merge(getattr(fp, f), getattr(again, f), failed)
                for f in ("value", "converged", "iterations", "residual", "image")
            )
        )
    return _fixed_point_result(sw, rows, fp, rates, mean), store


def _fixed_point_result(sw, rows, fp: FixedPointResult, rates: dict, mean: dict):
    """The :class:`EquivalentResult` of the fixed point ``fp`` of the speeds ``rows``: a
    converged speed's rates and mean state are those of its last evaluation (``rates``,
    ``mean``), its statistics that evaluation's image; the others' rates are evaluated at their
    last iterate. The mean forces are added."""
    open_rows = ~fp.converged  # their last iterate was not evaluated: their model at it
    if open_rows.any():
        final = _element_rates(sw, rows[open_rows], fp.value[open_rows], mean)
        for key, value in final.items():
            rates[key][rows[open_rows]] = value
    rates["cmean"][rows], rates["kmean"][rows] = _mean_forces(sw.car, fp.value, mean["mu"][rows])
    image = fp.value if fp.image is None else fp.image
    stats = np.zeros((sw.speed.size, _N_STATS))
    stats[rows] = np.where(fp.converged[:, None], image, fp.value)
    return _equivalent_result(sw, rates, mean, stats, rows, fp)


def _cached_inverse(lin: LinearModel):
    """``(ok, inv)`` of :func:`aeroride.core._kernel.conditioned_inverse` of the eigenvectors
    of ``lin`` where the kernel computed them already, else ``(None, None)``."""
    from aeroride.core._kernel import EIG_INVERSE

    if EIG_INVERSE not in lin._cache:
        return None, None
    return lin.cached(EIG_INVERSE, lambda: (None, None))


def _seed_inverse(lin: LinearModel, part: LinearModel, rows: np.ndarray) -> None:
    """Give ``part`` (the speeds ``rows`` of ``lin``) the eigenvector inverses ``lin`` has."""
    from aeroride.core._kernel import EIG_INVERSE

    ok, inv = _cached_inverse(lin)
    if inv is not None:
        part.seed_cache(EIG_INVERSE, (ok[rows], inv[rows]))


class _EigenStore:
    """The state matrices and eigen-decompositions of the models evaluated, per sweep row (the
    last one kept): :meth:`seed` gives a model whose rows have the same ``A`` those, and
    computes the others'."""

    def __init__(self, n: int) -> None:
        self.n = n  # speeds of the sweep
        self.a: np.ndarray | None = None

    def keep(self, lin: LinearModel, rows: np.ndarray) -> None:
        """Keep the eigen-decompositions of ``lin``, whose speeds are the sweep rows ``rows``."""
        lam, vec = lin.eig
        if self.a is None:
            n, k = self.n, lin.A.shape[1]
            self.a = np.full((n, k, k), np.nan)
            self.lam, self.vec = np.zeros((n, k), complex), np.zeros((n, k, k), complex)
            self.inv, self.ok = np.zeros((n, k, k), complex), np.zeros(n, dtype=bool)
            self.has_inv = np.zeros(n, dtype=bool)
        self.a[rows], self.lam[rows], self.vec[rows] = lin.A, lam, vec
        ok, inv = _cached_inverse(lin)
        self.has_inv[rows] = inv is not None
        if inv is not None:
            self.inv[rows], self.ok[rows] = inv, ok

    def seed(self, lin: LinearModel) -> None:
        """Give ``lin`` (all the sweep's speeds) its eigen-decomposition, the kept rows reused."""
        if self.a is None or self.a.shape != lin.A.shape:
            return
        same = np.all(lin.A == self.a, axis=(1, 2))
        if not same.any():
            return
        from aeroride.core._kernel import EIG_INVERSE, conditioned_inverse
        from aeroride.core.response import _COND_LIMIT

        lam, vec = self.lam.copy(), self.vec.copy()
        ok, inv = self.ok.copy(), self.inv.copy()
        other = np.flatnonzero(~same)
        if other.size:
            lam[other], vec[other] = np.linalg.eig(lin.A[other])
        lin.seed_cache("eig", (lam, vec))
        if not self.has_inv[same].all():
            return
        if other.size:  # the inverses of the others (None: one is singular, as for all at once)
            ok[other], inv_other = conditioned_inverse(vec[other], _COND_LIMIT)
            if inv_other is None:
                return
            inv[other] = inv_other
        lin.seed_cache(EIG_INVERSE, (ok, inv))


def _merge(first: np.ndarray, second: np.ndarray, at: np.ndarray) -> np.ndarray:
    out = np.array(first, copy=True)
    if out.dtype.kind == "i":
        out[at] += second
    else:
        out[at] = second
    return out


_N_STATS = 11  # travel, velocity, deflection, deflection rate (f, r); ride heights f, r, f + r


def _ride_height_rows(lin: LinearModel) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Output rows (n, 4, 8) and road feedthrough (n, 4, 2) of the ride-height fluctuations
    hf, hr, hf + hr and hf - hr: the body heights at the axles (``aero.datum = "mean plane"``),
    minus the road under each axle where the aero loads act on the height above the road."""
    car = lin.sweep.car
    _, p = _kinematics(car.a, car.b)
    n = lin.A.shape[0]
    rows = np.zeros((4, 8))
    rows[0, :4], rows[1, :4] = p[0], p[1]
    rows[2, :4], rows[3, :4] = p[0] + p[1], p[0] - p[1]
    feed = np.zeros((4, 2))
    if car.aero.datum == "road":
        feed[:] = -np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, -1.0]])
    return np.broadcast_to(rows, (n, 4, 8)), np.broadcast_to(feed, (n, 4, 2)), [8, 9, 10]


def _ride_height_model(lin: LinearModel) -> LinearModel:
    """``lin`` whose displacement motion rows (travel, deflection) are the ride-height rows."""
    cm_rh, dm_rh, _ = _ride_height_rows(lin)
    cm, dm = np.zeros_like(lin.Cm), np.zeros_like(lin.Dm)
    cm[:, [0, 1, 4, 5]], dm[:, [0, 1, 4, 5]] = cm_rh, dm_rh
    return dataclasses.replace(lin, Cm=cm, Dm=dm, Em=np.zeros_like(lin.Em))


RIDE_HEIGHT_POINTS = 129  # log-spaced points of the ride-height grid
RIDE_HEIGHT_TOP = 20.0  # [Hz] top of the ride-height grid (the body does not follow beyond)


def ride_height_grid(freq: np.ndarray, points: int = RIDE_HEIGHT_POINTS):
    """Frequencies (log-spaced from the bottom of ``freq`` to 20 Hz or its top) and Simpson
    weights in ``ln f``, for the ride-height variances.

    The ride heights above the mean plane follow the road's long waves, whose PSD falls as
    ``f^-2`` or faster: their variance comes from the bottom of the band, which the contact
    loads' uniform grid resolves poorly (11 % off on the example car). Simpson's rule in
    ``ln f`` on 129 points to 20 Hz is within 0.5 % of a 16385-point uniform grid over
    0.1-60 Hz there (the variances enter only the aero loads' curvature terms).
    """
    top = min(float(freq[-1]), max(RIDE_HEIGHT_TOP, 10.0 * float(freq[0])))
    x = np.linspace(np.log(freq[0]), np.log(top), points)
    f = np.exp(x)
    return f, simpson_weights(x) * f


class _MotionGrid:
    """The frequency grids of the iteration and what they need of the road, computed once.

    ``rms(lin, index)`` gives the RMS motion outputs and ride heights (m, 11) of the linear
    model ``lin`` whose rows are the grid's speeds ``index``: by the fused kernel when numba is
    in use, else (and for speeds the kernel does not take) by the single-precision numpy chain.
    The motion outputs use ``freq``, the ride heights :func:`ride_height_grid`.
    """

    def __init__(self, freq, road, tau, speed) -> None:
        self.road, self.tau, self.speed = road, tau, speed
        self.grids = []
        for f, w in ((freq, simpson_weights(freq)), ride_height_grid(freq)):
            scale, shape = road_factors(road, f, speed)
            self.grids.append((f, w, scale, shape))
        # the motion rows' weights: Simpson's, and times w^2 for the rates; the ride heights'
        (f, w, *_), (_, w_rh, *_) = self.grids
        self._weights = (np.stack([w, w * (2 * np.pi * f) ** 2]), w_rh[None])
        self._spectra: list | None = None
        self._delays: list | None = None  # per grid (2, speeds, f), on the compiled route

    def delays(self) -> list:
        """The wheelbase delays of the grids' speeds, computed once (:func:`delay_rows`)."""
        from aeroride.core._kernel import delay_rows

        if self._delays is None:
            self._delays = [delay_rows(f, self.tau) for f, *_ in self.grids]
        return self._delays

    def _numpy(self, lin, index) -> np.ndarray:
        if self._spectra is None:
            self._spectra = [
                motion_spectra(self.tau, self.speed, self.road, f, w, np.complex64)
                for f, w, _, _ in self.grids
            ]
        (f, *_), (f_rh, *_) = self.grids
        sp, sp_rh = ((s[0][index], s[1][index]) for s in self._spectra)
        motion = motion_sums(lin, f, sp, np.complex64)
        rh = motion_sums(_ride_height_model(lin), f_rh, sp_rh, np.complex64)
        return np.concatenate([motion, rh[:, [0, 1, 4]]], axis=1)

    def rms(self, lin, index) -> np.ndarray:
        (cm, dm, _), (cm_rh, dm_rh, _) = _motion_rows(lin), _ride_height_rows(lin)
        specs = []
        for (f, _, scale, shape), weights in zip(self.grids, self._weights, strict=True):
            shp = shape if shape.shape[0] == 1 else shape[index]
            specs.append((f, weights, scale[index], shp))
        delays = (self.delays(), index)
        got = _kernel_sums(
            lin,
            np.concatenate([cm, cm_rh], axis=1),
            np.concatenate([dm, dm_rh], axis=1),
            specs,
            delays,
        )
        if got is None:
            var = self._numpy(lin, index)
            var[lin.eig[0].real.max(axis=1) >= 0.0] = np.nan
            return np.sqrt(np.maximum(var, 0.0))
        (motion, heights), rest = got
        var = np.concatenate(
            [motion.reshape(index.size, -1), heights.reshape(index.size, -1)[:, :3]], axis=1
        )
        if rest.any():
            var[rest] = self._numpy(lin.rows(np.flatnonzero(rest)), index[rest])
        var[lin.eig[0].real.max(axis=1) >= 0.0] = np.nan  # unstable: no stationary response
        return np.sqrt(np.maximum(var, 0.0))


def _motion_rows(lin: LinearModel):
    """Travel and tyre-deflection rows (n, 4, 8), their feedthrough and the columns of their
    variances and of their rates' in the statistics (displacement pairs, then rates)."""
    sel = [0, 1, 4, 5]
    return lin.Cm[:, sel], lin.Dm[:, sel], [0, 1, 2, 3, 4, 5, 6, 7]


def _kernel_sums(lin: LinearModel, cm, dm, specs, delays=None):
    """Weighted sums of the PSDs of output rows ``cm x + dm u``, in pairs, by the fused kernel.

    ``specs[g] = (freq, weights (n_weights, f), scale, shape)`` is the grid of the rows
    ``4g .. 4g + 3`` (two pairs of rows). Returns ``(sums, rest)``, ``sums[g]`` of shape
    (n, 2 pairs, n_weights, 2), or None (no numba, or per-axle contact filters, as
    :func:`aeroride.core.response.motion_kernel_sums`); ``rest`` (n,) marks the speeds the
    kernel does not take (their sums are NaN). One compiled call per grid
    (:func:`aeroride.core._kernel.row_pair_sums`); ``delays`` = (per grid the delays of
    :func:`aeroride.core._kernel.delay_rows`, the rows of ``lin`` in them), if computed.
    """
    from aeroride.core._kernel import _compiled_pairs, backend_in_use, row_pair_sums
    from aeroride.core.response import contact_gains

    if backend_in_use() != "numba" or contact_gains(lin, specs[0][0][:1]) is not None:
        return None
    n = lin.A.shape[0]
    got = _compiled_pairs(lin, np.ascontiguousarray(cm))
    sel, pf = got if got is not None else _numpy_pairs(lin, cm)
    dm = dm[sel]
    out = []
    for g, (freq, weights, scale, shape) in enumerate(specs):
        cut = slice(8 * g, 8 * g + 8)
        pairs = PairForm(pf.p, pf.q, pf.a[..., cut], pf.b[..., cut], pf.ok)
        shp = shape if shape.shape[0] == 1 else shape[sel]
        sums = np.full((n, 2, weights.shape[0], 2), np.nan)
        pre = {} if delays is None else {"delays": delays[0][g], "delay_at": delays[1][sel]}
        sums[sel] = row_pair_sums(
            freq, pairs, dm[:, 4 * g : 4 * g + 4], lin.tau[sel], scale[sel], shp, weights, **pre
        )
        out.append(sums)
    done = np.zeros(n, dtype=bool)
    done[sel] = True
    return out, ~done


def _numpy_pairs(lin: LinearModel, cm):
    """The speeds the kernel takes and the pole pairs of the output rows ``cm`` in numpy (the
    route where the compiled pass does not apply: a batch with a singular eigenvector matrix)."""
    from aeroride.core._kernel import pair_form
    from aeroride.core.response import well_conditioned

    lam, vec = lin.eig
    ok = well_conditioned(vec)
    vb = np.linalg.solve(vec[ok], lin.B[ok].astype(complex))  # (m, 8 modes, 2)
    res = (cm[ok] @ vec[ok]).transpose(0, 2, 1)[:, :, :, None] * vb[:, :, None, :]
    pf = pair_form(lam[ok], res.reshape(-1, lam.shape[1], 2 * cm.shape[1]))
    g = pf.ok
    return np.flatnonzero(ok)[g], PairForm(pf.p[g], pf.q[g], pf.a[g], pf.b[g], pf.ok[g])


def _equivalent_result(sw, rates, mean, stats, rows, fp) -> EquivalentResult:
    n = sw.speed.size
    gap = np.array([sw.car.front.bump_stop_gap, sw.car.rear.bump_stop_gap])
    included = np.zeros(n, dtype=bool)
    included[rows] = True
    converged = ~included | (sw.speed == 0)
    converged[rows] = fp.converged
    iterations = np.zeros(n, dtype=int)
    iterations[rows] = fp.iterations
    return EquivalentResult(
        wheel_rate=rates["k"],
        damper_rate=rates["c"],
        hysteresis_damping=rates["h"],
        tyre_rate=rates["kt"],
        tyre_damping=rates["ct"],
        spring_mean_force=rates["kmean"],
        damper_mean_force=rates["cmean"],
        unclipped_load=rates["m"],
        travel_rms=stats[:, 0:2],
        travel_velocity_rms=stats[:, 2:4],
        tyre_deflection_rms=stats[:, 4:6],
        liftoff_probability=rates["p"],
        bump_stop_probability=exceedance_probability(mean["mu"], stats[:, 0:2], gap),
        iterations=iterations,
        converged=converged,
        included=included,
        mean_travel=mean["mu"],
        mean_ride_height=mean["h"],
        mean_contact_load=mean["load"],
        mean_downforce=mean["aero"],
        aero_stiffness=mean["slope"],
        ride_height_cov=_ride_height_cov(stats),
        unclipped_load_rms=mean["s_load"],
        quasi_static_travel=np.array(sw.wheel_travel, dtype=float),
        mean_level=np.where(included, mean["level"], 0),
    )


# the aero loads' quadratic part (docs/dampers-and-equivalent-linearisation.md, 3.6): True adds
# the contact-load variance of the second-order aero load of the Gaussian ride heights
AERO_QUADRATIC = False
QUADRATIC_STEP = 0.05  # [Hz] uniform grid of the ride-height and quadratic-load spectra
QUADRATIC_TOP = 10.0  # [Hz] its top (the ride heights' variance lies well below)


def _aero_hessian(car: Car, h: np.ndarray, qs: np.ndarray) -> np.ndarray:
    """Half the Hessian of each axle's aero load in the ride heights, (n, 2 axles, 2, 2) [N/m^2]:
    the quadratic form ``dh^T B_i dh`` of the load about the mean ride heights ``h`` (n, 2)
    (central differences of the analytic slopes: exact for the seed's cubic axle coefficients)."""
    step = 1e-4  # [m]
    cols = []
    for j in range(2):
        e = np.zeros(2)
        e[j] = step
        up = car.aero.axle_coefficients(h[:, 0] + e[0], h[:, 1] + e[1])
        dn = car.aero.axle_coefficients(h[:, 0] - e[0], h[:, 1] - e[1])
        cols.append(
            np.stack(
                [
                    (np.stack(up[2], -1) - np.stack(dn[2], -1)) / (2 * step),
                    (np.stack(up[3], -1) - np.stack(dn[3], -1)) / (2 * step),
                ],
                axis=1,
            )
        )  # (n, axle, i) = d(dCz_axle/dh_i)/dh_j
    hess = np.stack(cols, axis=-1)
    hess = 0.5 * (hess + np.swapaxes(hess, -1, -2))
    return 0.5 * qs[:, None, None, None] * hess


def _resolvent_rows(lin: LinearModel, rows: np.ndarray, cols: np.ndarray, w: np.ndarray):
    """``rows (iw - A)^-1 cols`` (n, f, r, c) by the pole-residue form (direct solves where the
    eigenvectors are ill-conditioned)."""
    from aeroride.core.response import well_conditioned

    lam, vec = lin.eig
    out = np.empty((lam.shape[0], w.size, rows.shape[1], cols.shape[2]), dtype=complex)
    ok = well_conditioned(vec)
    if ok.any():
        left = rows[ok] @ vec[ok]  # (m, r, 8)
        right = np.linalg.solve(vec[ok], cols[ok].astype(complex))  # (m, 8, c)
        pole = 1.0 / (1j * w[None, :, None] - lam[ok][:, None, :])  # (m, f, 8)
        out[ok] = (left[:, None] * pole[:, :, None, :]) @ right[:, None]
    for s in np.flatnonzero(~ok):
        eye = np.eye(lin.A.shape[1])
        x = np.linalg.solve(1j * w[:, None, None] * eye - lin.A[s], cols[s])
        out[s] = rows[s] @ x
    return out


def _binned_psd(road, speed: np.ndarray, f: np.ndarray, df: float, band) -> np.ndarray:
    """The road's temporal PSD averaged over each bin ``[f - df/2, f + df/2]`` within the band
    (n, f) [m^2/Hz]: 4-point Gauss-Legendre in each bin's part inside the band, so a coarse
    grid still carries the band's variance where the PSD is steep (its bottom)."""
    x, wq = np.polynomial.legendre.leggauss(4)
    lo = np.clip(f - 0.5 * df, *band)
    hi = np.clip(f + 0.5 * df, *band)
    nodes = (0.5 * (lo + hi))[:, None] + (0.5 * (hi - lo))[:, None] * x
    keep = hi > lo
    out = np.zeros((speed.size, f.size))
    psd = road.temporal_psd(nodes[keep].ravel(), speed).reshape(speed.size, -1, x.size)
    out[:, keep] = (psd @ wq) * (0.5 * (hi - lo)[keep]) / df
    return out


def _aero_forms(car: Car, mean_h: np.ndarray, cov: np.ndarray, qs: np.ndarray) -> np.ndarray:
    """The quadratic forms B_i (n, 2 axles, 2, 2) [N/m^2] of the aero loads' second-order
    Wiener-Hermite term: half the Gaussian mean Hessian ``E[grad2 F_i(H)]`` of the map the
    model averages (held at its range, :func:`_aero_bounds`), the Hessian at the mean where the
    ride heights have no spread."""
    b = _aero_hessian(car, mean_h, qs)
    _, _, hess, ok = aero_expectation(
        car.aero, mean_h, cov, _aero_order(car), bounds=_aero_bounds(car), hessian=True
    )
    b[ok] = 0.5 * qs[ok, None, None, None] * 0.5 * (hess[ok] + np.swapaxes(hess[ok], -1, -2))
    return b


def aero_quadratic_variance(
    lin: LinearModel, speed: np.ndarray, mean_h: np.ndarray, cov: np.ndarray, road, band
) -> np.ndarray:
    """Contact-load variance (n, 2) [N^2] of the aero loads' quadratic part.

    The equivalent linear model carries the aero loads' Gaussian mean and mean slope; the
    quadratic remainder ``Q_i = dh^T B_i dh - tr(B_i Cov h)`` (B_i: half the Hessian of axle i's
    load at the mean ride heights, :func:`_aero_hessian`) is uncorrelated with every linear
    output of the Gaussian ride heights (their odd moments vanish), so it adds its own
    variance: its covariance follows from the ride heights' covariance function ``R(t)``
    exactly, ``Cov(Q_i(0), Q_j(t)) = 2 tr(B_i R(t) B_j R(t)^T)`` (Isserlis' theorem), and it
    reaches the contact loads through the model as forces on the body at the axles (the
    second-order Volterra term of the aero loads). Spectra on a uniform grid of
    ``QUADRATIC_STEP`` up to ``QUADRATIC_TOP``, covariances by real FFTs.
    """
    car = lin.sweep.car
    n = lin.A.shape[0]
    df = QUADRATIC_STEP
    top = min(QUADRATIC_TOP, band[1])
    f = df * np.arange(1, round(top / df) + 1)
    w = 2 * np.pi * f
    g = _binned_psd(road, speed, f, df, band)
    _, p = _kinematics(car.a, car.b)
    crh, drh, _ = _ride_height_rows(lin)
    lin_b = np.concatenate([lin.B, np.zeros_like(lin.B)], axis=2)
    lin_b[:, 4:, 2:] = np.linalg.solve(lin.M, np.broadcast_to(p.T, (n, 4, 2)))
    cols = lin_b  # road inputs, then the axle forces on the body
    h_all = _resolvent_rows(lin, np.concatenate([crh[:, :2], lin.Cs], axis=1), cols, w)
    h_road = h_all[:, :, :2, :2] + drh[:, None, :2]  # ride heights per road input
    hc = h_all[:, :, 2:, 2:]  # contact loads per axle force
    delay = np.exp(-1j * w[None, :] * lin.tau[:, None])
    t = h_road[..., 0] + h_road[..., 1] * delay[..., None]  # (n, f, 2) per unit road
    qs = 0.5 * car.aero.air_density * car.aero.reference_area * speed**2
    sq = quadratic_form_psd(t, g, _aero_forms(car, mean_h, cov, qs), df)
    sc = np.einsum("nfab,nfbc,nfdc->nfad", hc, sq, hc.conj())
    return df * np.sum(np.real(np.diagonal(sc, axis1=2, axis2=3)), axis=1)
