"""Setup optimisation: the setup with the best index for a circuit, within the car's limits.

A :class:`Problem` names the variables (car-file keys with bounds, some integer), the circuits
(one, or a weighted set), the objectives and the constraints; ``make_car(levels) -> Car`` builds
the car of a setup (the edges build it from the car file through the same variations as a
study). :func:`optimise` minimises the first objective with scipy's differential evolution and
keeps every evaluated setup: the best feasible one, the constraints active or violated there, the
Pareto front of all the objectives over the evaluated setups and its knee.

Why differential evolution (:func:`scipy.optimize.differential_evolution`): it needs no
gradients (the index has kinks where a bump stop starts to touch), handles bounds, integer
variables (``integrality``, for damper clicks) and nonlinear constraints (Lampinen's feasibility
rules: a feasible setup beats an infeasible one, two infeasible ones compare by their
violations), is deterministic with a seed, and evaluates a whole generation at once
(``vectorized``), which is where the process pool or the Dask cluster takes over. One analysis
takes about 10-30 ms, so the few thousand evaluations it needs take a minute.

Constraints are bounds ``low <= metric <= high`` on the metrics of :data:`METRICS`; a setup whose
analysis fails (no equilibrium, an invalid car, no valid RMS in a window) violates the pseudo
constraint ``analysis`` and is never chosen. Nothing here raises for a bad setup.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from aeroride.core.analysis import LINEARISATIONS, AnalysisResult, analyze, speeds_covering
from aeroride.core.car import Car
from aeroride.core.clearance import contact_probability, ride_height_rms_at
from aeroride.core.quasistatic import KPH
from aeroride.core.response import DEFAULT_BAND
from aeroride.core.rhpi import Circuit
from aeroride.core.road import RoadPSD, iso8608
from aeroride.core.stability import (
    body_damping,
    circuit_span,
    combined_index,
    speed_weights,
    speeds_for_margin,
    stability_index,
)
from aeroride.errors import AeroRideError, InputError, StudyError
from aeroride.parallel import chunk_size_for, map_chunks

__all__ = [
    "FULL_CAR_METRICS",
    "FULL_CAR_OBJECTIVES",
    "HALF_CAR_OBJECTIVES",
    "METRICS",
    "OBJECTIVES",
    "Constraint",
    "Evaluation",
    "OptimiseResult",
    "Problem",
    "Variable",
    "evaluate",
    "evaluate_many",
    "knee_point",
    "non_dominated",
    "optimise",
]

# name -> (description, unit, sense: +1 minimise / -1 maximise)
OBJECTIVES = {
    "rhpi": ("RHPI, mean of front and rear", "N*km/h", 1),
    "rhpi_front": ("RHPI of the front axle", "N*km/h", 1),
    "rhpi_rear": ("RHPI of the rear axle", "N*km/h", 1),
    "rhpi_t": ("RHPI_t: contact-load RMS weighted by time at speed, on the circuit road", "N", 1),
    "downforce": ("Cz at the reference speed", "-", -1),
    "stability": ("aero-stability index", "-", -1),
    "combined": ("combined road-holding and stability index", "-", 1),
    "rhpi_corner": ("RHPI, mean of the four corners", "N*km/h", 1),  # full car only
}
HALF_CAR_OBJECTIVES = tuple(o for o in OBJECTIVES if o != "rhpi_corner")
"""The objectives of the half car (no corners: no ``rhpi_corner``)."""
# name -> (description, SI unit)
METRICS = {
    "clearance": ("ride height above the ground clearance at the top speed, lower axle", "m"),
    "ground_contact": ("probability of ground contact on the circuit's road at its top speed", "-"),
    "damping": ("smallest body damping ratio over the circuit speeds", "-"),
    "balance_shift": ("aero balance range over the speed window", "-"),
    "bump_stop_front": ("speed of front bump-stop contact (inf: none)", "m/s"),
    "bump_stop_rear": ("speed of rear bump-stop contact (inf: none)", "m/s"),
    "cz": ("Cz at the reference speed", "-"),
}
ACTIVE_SHARE = 0.01  # a constraint within 1 % of its bound's scale counts as active
DISTINCT_SHARE = 0.05  # setups of the top list differ by > 5 % of some variable's range


@dataclass(frozen=True)
class Variable:
    """A variable of the setup: a car-file key and its bounds, in the level's own unit."""

    key: str
    low: float
    high: float
    integer: bool = False
    unit: str = ""  # for display: the unit of the levels ("mm", "N/mm", "" for factors)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise InputError(f"variable {self.key}: expected finite bounds LOW < HIGH")
        if self.integer and math.ceil(self.low) > math.floor(self.high):
            raise InputError(f"variable {self.key}: no integer between the bounds")


@dataclass(frozen=True)
class Constraint:
    """``low <= metric <= high`` (either bound may be None), SI units as :data:`METRICS`."""

    metric: str
    low: float | None = None
    high: float | None = None

    def __post_init__(self) -> None:
        if self.metric not in METRICS:
            raise InputError(
                f"constraint {self.metric!r}: unknown; expected one of {', '.join(METRICS)}"
            )
        if self.low is None and self.high is None:
            raise InputError(f"constraint {self.metric}: give a lower or an upper bound")
        if self.low is not None and self.high is not None and self.low > self.high:
            raise InputError(f"constraint {self.metric}: lower bound above the upper one")

    @property
    def name(self) -> str:
        lo = "" if self.low is None else f"{self.low:g} <= "
        hi = "" if self.high is None else f" <= {self.high:g}"
        unit = METRICS[self.metric][1]
        return f"{lo}{self.metric}{hi}" + ("" if unit == "-" else f" [{unit}]")

    def violation(self, value: float) -> float:
        """How far ``value`` is outside the bounds (0 inside), in the metric's unit; inf for
        NaN (not evaluated) and for an infinite value beyond a bound."""
        if math.isnan(value):
            return math.inf
        lo = 0.0 if self.low is None or value >= self.low else self.low - value
        hi = 0.0 if self.high is None or value <= self.high else value - self.high
        return lo + hi

    def status(self, value: float) -> str:
        """ "violated", "active" (within :data:`ACTIVE_SHARE` of a bound) or "inactive"."""
        if self.violation(value) > 0:
            return "violated"
        for bound in (self.low, self.high):
            if bound is not None and math.isfinite(value):
                scale = max(abs(bound), 1e-3 if METRICS[self.metric][1] == "m" else 1e-2)
                if abs(value - bound) <= ACTIVE_SHARE * scale:
                    return "active"
        return "inactive"


@dataclass(frozen=True)
class Problem:
    """What to optimise. ``make_car(levels)`` builds the car of ``{key: level}`` (``{}``: the
    baseline); it must be picklable for worker processes (a module-level callable)."""

    make_car: Callable[[Mapping[str, float]], Car]
    variables: tuple[Variable, ...]
    circuits: tuple[Circuit, ...]
    objectives: tuple[str, ...] = ("rhpi",)
    constraints: tuple[Constraint, ...] = ()
    circuit_weights: tuple[float, ...] | None = None  # default equal weights
    road: RoadPSD | None = None  # default ISO 8608 class C
    speeds: np.ndarray | None = None  # [m/s]; default covering the circuits and the margin
    band: tuple[float, float] = DEFAULT_BAND
    rtol: float = 1e-3
    reference_speed: float = 200.0 * KPH  # [m/s] of the Cz metric and the downforce objective
    rhpi_ref: float | None = None  # [N*km/h] of the combined index; set from the baseline
    linearisation: str = "tangent"  # analyze()'s: "tangent" (the seed's) or "equivalent"
    full_car: bool = False  # make_car builds a FullCar, analysed by analyze_full
    coherence: object = "isotropic"  # the full car's left/right road coherency

    def __post_init__(self) -> None:
        if self.full_car:
            _refuse_for_full_car(self)
        elif "rhpi_corner" in self.objectives:
            raise InputError("objective 'rhpi_corner': for a full car only (the half car has "
                             "no corners)")  # fmt: skip
        if not self.variables:
            raise InputError("optimise: give at least one variable")
        if not self.circuits:
            raise InputError("optimise: give at least one circuit")
        if self.linearisation not in LINEARISATIONS:
            raise InputError(
                f"linearisation {self.linearisation!r}: expected one of "
                + ", ".join(LINEARISATIONS)
            )
        bad = [o for o in self.objectives if o not in OBJECTIVES]
        if bad or not self.objectives:
            raise InputError(
                f"objective {bad[0] if bad else '(none)'!r}: expected one of "
                + ", ".join(OBJECTIVES)
            )
        w = self.weights
        if w.shape != (len(self.circuits),) or not (np.isfinite(w).all() and (w >= 0).all()):
            raise InputError("circuit weights: one finite weight >= 0 per circuit expected")
        if not w.sum() > 0:
            raise InputError("circuit weights: at least one must be positive")

    @property
    def weights(self) -> np.ndarray:
        """Circuit weights normalised to sum 1."""
        w = np.ones(len(self.circuits)) if self.circuit_weights is None else self.circuit_weights
        w = np.asarray(w, dtype=float)
        return w / w.sum() if w.size and w.sum() > 0 else w

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(v.key for v in self.variables)

    def analysis_speeds(self) -> np.ndarray:
        """The analysed speeds [m/s]: the given ones or the grid covering the circuits, extended
        to the stability margin above the fastest circuit."""
        v = speeds_covering(self.circuits) if self.speeds is None else self.speeds
        return speeds_for_margin(self.circuits, v)


FULL_CAR_OBJECTIVES = tuple(OBJECTIVES)
"""The objectives a full car's analysis gives: every one. ``rhpi_corner`` is the one an anti-roll
bar moves on a symmetric car in the tangent model: the axle loads (left plus right) are the
symmetric part of the response, which roll does not enter. ``stability`` (and ``combined``) is
the half car's index on the full car's heave and pitch modes."""
FULL_CAR_METRICS = tuple(METRICS)
"""The constraint metrics a full car's analysis gives: every one. ``clearance`` and
``ground_contact`` over the four corners (:mod:`aeroride.core.fullcar.clearance`), ``damping``
the heave and pitch modes' (as the half car's), the bump-stop speeds either corner's of the axle
(:func:`aeroride.core.fullcar.quasistatic.bump_stop_contact_speed`)."""


def _refuse_for_full_car(problem: Problem) -> None:
    """An :class:`InputError` for an objective or constraint a full car's analysis lacks."""
    for o in problem.objectives:
        if o in OBJECTIVES and o not in FULL_CAR_OBJECTIVES:
            raise InputError(
                f"objective {o!r}: not computed for a full car; expected one of "
                + ", ".join(FULL_CAR_OBJECTIVES)
            )
    for k in problem.constraints:
        if k.metric not in FULL_CAR_METRICS:
            raise InputError(
                f"constraint {k.metric!r}: not computed for a full car (its analysis has no "
                f"{METRICS[k.metric][0]}); expected one of {', '.join(FULL_CAR_METRICS)}"
            )


# --------------------------------------------------------------------------------------------
# One setup


@dataclass(frozen=True)
class Evaluation:
    """The indexes and metrics of one setup (plain numbers; NaN where not evaluated)."""

    levels: tuple[float, ...]  # in Problem.variables order (empty: the baseline)
    objectives: dict[str, float]  # name -> value (OBJECTIVES' units)
    metrics: dict[str, float]  # name -> value (METRICS' SI units)
    per_circuit: dict[str, dict[str, float]] = field(default_factory=dict)
    error: str = ""  # why the analysis failed ("" when it ran)

    @property
    def ok(self) -> bool:
        return not self.error

    def as_dict(self, keys: Sequence[str] = ()) -> dict:
        return {
            "levels": dict(zip(keys, self.levels, strict=False)),
            "objectives": self.objectives,
            "metrics": self.metrics,
            "per_circuit": self.per_circuit,
            "error": self.error,
        }

    @classmethod
    def from_dict(cls, d: Mapping, keys: Sequence[str]) -> Evaluation:
        """The inverse of :meth:`as_dict` (a resumed run's history)."""
        lv = d.get("levels", {})
        return cls(
            levels=tuple(float(lv[k]) for k in keys) if lv else (),
            objectives={k: float(v) for k, v in d.get("objectives", {}).items()},
            metrics={k: float(v) for k, v in d.get("metrics", {}).items()},
            per_circuit={c: dict(v) for c, v in d.get("per_circuit", {}).items()},
            error=str(d.get("error", "")),
        )


def _failed(levels, reason: str, names=HALF_CAR_OBJECTIVES) -> Evaluation:
    nan = math.nan
    return Evaluation(
        levels=tuple(levels),
        objectives={o: nan for o in names},
        metrics={m: nan for m in METRICS},
        error=reason,
    )


def _grid_index(v: np.ndarray, speed: float) -> int:
    """Index of the analysed speed nearest to ``speed``."""
    return int(np.argmin(np.abs(v - speed)))


def _circuit_values(problem: Problem, res: AnalysisResult) -> tuple[dict, str]:
    """Per circuit: RHPI columns, RHPI_t, stability, damping, balance shift.

    ``rhpi_t`` is ``analyze``'s time-weighted RHPI (front and rear averaged): the RMS averaged
    over each bin of the circuit's speed distribution, on the circuit's own road.
    """
    r = res.rhpi
    if r.skipped:
        return {}, r.skipped[0][1]
    sw, md = res.sweep, res.modes
    v = sw.speed
    zb = body_damping(md)
    out = {}
    for i, c in enumerate(r.circuits):
        w = speed_weights(c, v)
        lo, hi = circuit_span(c)
        inside = (v >= lo - 1e-9) & (v <= hi + 1e-9) & (v > 0)
        bal = sw.balance[inside] if inside.any() else sw.balance[w > 0]
        bal = bal[np.isfinite(bal)]  # no balance without downforce
        out[c.name] = {
            "rhpi_front": float(r.index[i, 0]),
            "rhpi_rear": float(r.index[i, 1]),
            "rhpi": float(r.index[i, 2]),
            "rhpi_t": float(np.asarray(r.time_weighted)[i, 2]),
            "stability": stability_index(md, c, v_physical=sw.ground_contact_speed).index,
            "damping": float(zb[w > 0].min()),
            "balance_shift": float(bal.max() - bal.min()) if bal.size else 0.0,
        }
    return out, ""


def _ground_contact(problem: Problem, res: AnalysisResult) -> tuple[float, float]:
    """The least clearance [m] and the largest ground-contact probability [-] over the
    circuits, each at its own top speed on its own road (the analysis road without one), the
    worse axle: the dynamic ride height of :mod:`aeroride.core.clearance` (its RMS at the grid
    speed nearest the top speed, :func:`~aeroride.core.clearance.ride_height_rms_at`), a
    Gaussian about the quasi-static mean interpolated at the top speed; 1 where that mean is at
    or below the clearance. NaN where the response is not valid at that speed."""
    sw = res.sweep
    v = sw.speed
    tops = np.array([circuit_span(c)[1] for c in problem.circuits])
    rms = ride_height_rms_at(
        res, [_grid_index(v, t) for t in tops], [c.road for c in problem.circuits]
    )
    mean = np.stack([np.interp(tops, v, sw.ride_height[:, j]) for j in range(2)], axis=1)
    gap = float(sw.car.ground_clearance)
    prob = np.where(mean <= gap, 1.0, contact_probability(mean, rms, gap))
    return float((mean - gap).min()), float(prob.max())


def _platform(problem: Problem, res: AnalysisResult) -> dict[str, float]:
    """Clearance and ground-contact probability at the circuits' top speeds, Cz at the
    reference speed, bump-stop contact speeds."""
    sw = res.sweep
    v = sw.speed
    clearance, probability = _ground_contact(problem, res)
    bf, br = (math.inf if s is None else float(s) for s in sw.bump_stop_contact_speed)
    return {
        "clearance": clearance,
        "ground_contact": probability,
        "cz": float(np.interp(problem.reference_speed, v, sw.cz)),
        "bump_stop_front": bf,
        "bump_stop_rear": br,
    }


def evaluate(problem: Problem, levels: Sequence[float]) -> Evaluation:
    """Analyse one setup (``levels`` in variable order; empty: the baseline). Never raises for
    a bad setup: its :attr:`Evaluation.error` says why it failed."""
    levels = tuple(float(x) for x in levels)
    if problem.full_car:
        return _evaluate_full(problem, levels)
    try:
        car = problem.make_car(dict(zip(problem.keys, levels, strict=False)))
        res = analyze(
            car,
            problem.circuits,
            road=problem.road or iso8608("C"),
            speeds=problem.analysis_speeds(),
            band=problem.band,
            rtol=problem.rtol,
            on_invalid="skip",
            linearisation=problem.linearisation,
        )
        per, why = _circuit_values(problem, res)
        if why:
            return _failed(levels, why)
        metrics = _platform(problem, res)
    except (AeroRideError, np.linalg.LinAlgError, FloatingPointError) as err:
        return _failed(levels, str(err) or type(err).__name__)
    w = problem.weights
    names = list(problem.circuits)
    mix = {
        k: float(sum(wi * per[c.name][k] for wi, c in zip(w, names, strict=True)))
        for k in ("rhpi", "rhpi_front", "rhpi_rear", "rhpi_t", "stability")
    }
    metrics["damping"] = min(per[c.name]["damping"] for c in names)
    metrics["balance_shift"] = max(per[c.name]["balance_shift"] for c in names)
    ref = problem.rhpi_ref if problem.rhpi_ref else mix["rhpi"]
    objectives = {
        **mix,
        "downforce": metrics["cz"],
        "combined": combined_index(mix["rhpi"], ref, mix["stability"]),
    }
    return Evaluation(levels=levels, objectives=objectives, metrics=metrics, per_circuit=per)


def _full_circuit_values(problem: Problem, res) -> dict:
    """Per circuit of a full car's analysis: the axles' RHPI, the car's (the mean of the
    axles', as the half car's ``rhpi``), its RHPI_t on the circuit's road, the balance shift,
    and the half car's stability index and smallest body damping ratio on the full car's heave
    and pitch modes (:data:`aeroride.core.stability.BODY_MODES`: the first two of both)."""
    r, sw = res.rhpi, res.sweep
    v = sw.speed
    md = cast(Any, res.modes)  # a FullModesResult has the ModesResult fields these read
    zb = body_damping(md)
    total = sw.axle_downforce.sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        bal = np.where(total > 0, sw.axle_downforce[:, 0] / total, np.nan)
    out = {}
    for i, c in enumerate(r.circuits):
        lo, hi = circuit_span(c)
        inside = (v >= lo - 1e-9) & (v <= hi + 1e-9) & np.isfinite(bal)
        b = bal[inside]
        out[c.name] = {
            "rhpi_front": float(r.axle[i, 0]),
            "rhpi_rear": float(r.axle[i, 1]),
            "rhpi": float(r.car[i]),
            "rhpi_t": float(np.asarray(r.car_t)[i]),
            "rhpi_corner": float(r.corner[i].mean()),
            "balance_shift": float(b.max() - b.min()) if b.size else 0.0,
            "stability": stability_index(md, c).index,
            "damping": float(zb[speed_weights(c, v) > 0].min()),
        }
    return out


def _full_platform(problem: Problem, res) -> dict[str, float]:
    """Clearance and ground-contact probability at the circuits' top speeds over the four
    corners, as the half car's :func:`_ground_contact` per axle (the RMS of
    :func:`aeroride.core.fullcar.clearance.full_ride_height_rms_at` at the grid speed nearest
    the top speed on the circuit's road, the corner means interpolated at it), and the
    bump-stop contact speeds of the axles (inf: none)."""
    from aeroride.core.fullcar.clearance import full_ride_height_rms_at
    from aeroride.core.fullcar.quasistatic import bump_stop_contact_speed

    sw = res.sweep
    v = sw.speed
    tops = np.array([circuit_span(c)[1] for c in problem.circuits])
    rms = full_ride_height_rms_at(
        res, [_grid_index(v, t) for t in tops], [c.road for c in problem.circuits]
    )
    mean = np.stack([np.interp(tops, v, sw.ride_height[:, j]) for j in range(4)], axis=1)
    gap = float(sw.full_car.car.ground_clearance)
    prob = np.where(mean <= gap, 1.0, contact_probability(mean, rms, gap))
    bf, br = (math.inf if x is None else float(x) for x in bump_stop_contact_speed(sw))
    return {
        "clearance": float((mean - gap).min()),
        "ground_contact": float(prob.max()),
        "bump_stop_front": bf,
        "bump_stop_rear": br,
    }


def _full_cz(problem: Problem, res) -> float:
    """Cz at the reference speed: the axles' downforce over q*S, interpolated [-]."""
    sw = res.sweep
    aero = sw.full_car.car.aero
    v = sw.speed
    moving = v > 0
    cz = sw.axle_downforce[moving].sum(axis=1) / (
        0.5 * aero.air_density * v[moving] ** 2 * aero.reference_area
    )
    return float(np.interp(problem.reference_speed, v[moving], cz)) if cz.size else math.nan


def _evaluate_full(problem: Problem, levels: tuple[float, ...]) -> Evaluation:
    """:func:`evaluate` of a full car: :func:`aeroride.core.fullcar.analyze_full`."""
    from aeroride.core.fullcar import analyze_full

    try:
        car = problem.make_car(dict(zip(problem.keys, levels, strict=False)))
        res = analyze_full(
            car,
            problem.circuits,
            road=problem.road or iso8608("C"),
            coherence=problem.coherence,
            speeds=problem.analysis_speeds(),
            band=problem.band,
            rtol=problem.rtol,
            linearisation=problem.linearisation,
        )
        per = _full_circuit_values(problem, res)
        cz = _full_cz(problem, res)
        platform = _full_platform(problem, res)
    except (AeroRideError, np.linalg.LinAlgError, FloatingPointError) as err:
        return _failed(levels, str(err) or type(err).__name__, tuple(OBJECTIVES))
    names = [c.name for c in problem.circuits]
    mix = {
        k: float(sum(wi * per[n][k] for wi, n in zip(problem.weights, names, strict=True)))
        for k in ("rhpi", "rhpi_front", "rhpi_rear", "rhpi_t", "rhpi_corner", "stability")
    }
    metrics = {m: math.nan for m in METRICS}
    metrics.update(platform)
    metrics.update(
        cz=cz,
        balance_shift=max(per[n]["balance_shift"] for n in names),
        damping=min(per[n]["damping"] for n in names),
    )
    ref = problem.rhpi_ref if problem.rhpi_ref else mix["rhpi"]
    objectives = {
        **mix,
        "downforce": cz,
        "combined": combined_index(mix["rhpi"], ref, mix["stability"]),
    }
    return Evaluation(levels=levels, objectives=objectives, metrics=metrics, per_circuit=per)


def _chunk(items, problem: Problem) -> list[Evaluation]:
    return [evaluate(problem, x) for x in items]


def evaluate_many(
    problem: Problem,
    points: Sequence[Sequence[float]],
    *,
    workers: int = 1,
    scheduler=None,
) -> list[Evaluation]:
    """Evaluate many setups, in this process, on worker processes or on a Dask cluster."""
    points = [tuple(float(x) for x in p) for p in points]
    out: list = [None] * len(points)
    parallel = scheduler is not None or workers > 1
    size = chunk_size_for(len(points), workers, parallel, 8)
    chunks = [(i, points[i : i + size]) for i in range(0, len(points), size)]

    def done(start, results):
        out[start : start + len(results)] = results

    if chunks:
        map_chunks(_chunk, chunks, (problem,), done=done, workers=workers, scheduler=scheduler)
    return out


# --------------------------------------------------------------------------------------------
# Pareto front and knee


def non_dominated(f) -> np.ndarray:
    """bool (m,): the rows of ``f`` (m, k) that no other row dominates (all objectives to be
    minimised; a row dominates another when it is no worse in every objective and better in
    one). Rows with a NaN are dominated."""
    f = np.asarray(f, dtype=float)
    if f.ndim != 2:
        raise InputError("non_dominated(): expected a 2-D array (points, objectives)")
    finite = np.isfinite(f).all(axis=1)
    keep = finite.copy()
    g = f[finite]
    idx = np.flatnonzero(finite)
    for start in range(0, g.shape[0], 256):
        block = g[start : start + 256]  # (b, k)
        le = (g[None, :, :] <= block[:, None, :]).all(axis=2)  # (b, m): row j no worse
        lt = (g[None, :, :] < block[:, None, :]).any(axis=2)
        keep[idx[start : start + block.shape[0]]] = ~(le & lt).any(axis=1)
    return keep


def knee_point(f) -> int:
    """Row of the knee of a Pareto front ``f`` (m, k), all objectives minimised.

    The knee after Das (1999, "On characterizing the 'knee' of the Pareto curve based on
    Normal-Boundary Intersection", Struct. Optim. 18, 107-115): each objective is normalised
    to [0, 1] over the front, the hyperplane through the k extreme points (each the best in one
    objective) is drawn, and the knee is the point farthest from it towards the ideal point
    (the origin). For two objectives the plane is the line between the two extremes.
    """
    f = np.asarray(f, dtype=float)
    if f.ndim != 2 or f.shape[0] == 0 or not np.isfinite(f).all():
        raise InputError("knee_point(): expected a finite, non-empty (points, objectives) array")
    lo, hi = f.min(axis=0), f.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    z = (f - lo) / span
    ext = z[np.argmin(f, axis=0)]  # (k, k): row j is the best point in objective j
    try:
        normal = np.linalg.solve(ext, np.ones(f.shape[1]))  # plane n.z = 1 through the extremes
    except np.linalg.LinAlgError:
        normal = np.ones(f.shape[1])  # degenerate extremes: the plane through the unit points
    if not np.isfinite(normal).all() or not np.any(normal):
        normal = np.ones(f.shape[1])
    distance = (1.0 - z @ normal) / np.linalg.norm(normal)  # > 0 on the side of the origin
    return int(np.argmax(distance))


# --------------------------------------------------------------------------------------------
# The optimiser


@dataclass(frozen=True)
class OptimiseResult:
    """Every evaluated setup, the best feasible one and the Pareto front.

    ``history`` holds the evaluations in the order they were made (the baseline first);
    ``best`` indexes it (None: no feasible setup); ``pareto`` the non-dominated feasible
    setups over ``problem.objectives`` and ``knee`` the knee among them (None with one
    objective).
    """

    problem: Problem
    history: tuple[Evaluation, ...]
    best: int | None
    pareto: tuple[int, ...]
    knee: int | None
    generations: int
    message: str

    @property
    def baseline(self) -> Evaluation:
        return self.history[0]

    def violations(self, e: Evaluation) -> dict[str, float]:
        """Violation of every constraint by setup ``e`` (0: satisfied), ``analysis`` first."""
        out = {"analysis": 0.0 if e.ok else math.inf}
        for c in self.problem.constraints:
            out[c.name] = c.violation(e.metrics.get(c.metric, math.nan))
        return out

    def feasible(self, e: Evaluation) -> bool:
        return all(v == 0 for v in self.violations(e).values())

    def constraint_status(self, e: Evaluation | None = None) -> list[tuple[Constraint, float, str]]:
        """(constraint, value, "active" / "violated" / "inactive") at ``e`` (default the best,
        else the setup with the least violation)."""
        e = e or self.closest()
        return [
            (c, e.metrics.get(c.metric, math.nan), c.status(e.metrics.get(c.metric, math.nan)))
            for c in self.problem.constraints
        ]

    def closest(self) -> Evaluation:
        """The best setup, or the one violating the constraints least when none is feasible."""
        if self.best is not None:
            return self.history[self.best]
        ok = [e for e in self.history if e.ok] or list(self.history)
        return min(ok, key=lambda e: _total_violation(self, e))

    def at_bounds(self, e: Evaluation | None = None) -> list[str]:
        """The variables at (within 0.5 % of the range of) one of their bounds."""
        e = e or self.closest()
        out = []
        for v, x in zip(self.problem.variables, e.levels, strict=False):
            tol = 0.005 * (v.high - v.low)
            if x <= v.low + tol:
                out.append(f"{v.key} at its lower bound")
            elif x >= v.high - tol:
                out.append(f"{v.key} at its upper bound")
        return out

    def require_feasible(self) -> None:
        """Raise a :class:`StudyError` naming the constraint that no evaluated setup meets."""
        if self.best is not None:
            return
        e = self.closest()
        if not e.ok:
            raise StudyError(f"no setup could be analysed; the closest: {e.error}")
        bad = [(n, v) for n, v in self.violations(e).items() if v > 0]
        names = ", ".join(n for n, _ in bad)
        raise StudyError(
            f"no setup of the {len(self.history)} evaluated meets the constraints: the closest "
            f"still violates {names}; relax {'it' if len(bad) == 1 else 'them'} or widen the "
            "variable bounds"
        )

    def top(self, n: int = 10, *, distinct: float = DISTINCT_SHARE) -> list[int]:
        """Rows of the ``n`` best distinct feasible setups by the first objective (the baseline
        apart), best first.

        Two setups are the same when every variable agrees within ``distinct`` times its
        range (``high - low``); of such a cluster only the best is kept, so that the list is
        not ten copies of the optimum the search converged on. ``distinct=0`` keeps every
        setup that differs at all.
        """
        name = self.problem.objectives[0]
        sense = OBJECTIVES[name][2]
        feas = [i for i, e in enumerate(self.history) if i > 0 and self.feasible(e)]
        feas.sort(key=lambda i: sense * self.history[i].objectives[name])
        span = np.array([v.high - v.low for v in self.problem.variables])
        kept: list[int] = []
        for i in feas:
            x = np.asarray(self.history[i].levels, dtype=float)
            if not any(
                np.all(np.abs(x - np.asarray(self.history[j].levels)) <= distinct * span)
                for j in kept
            ):
                kept.append(i)
                if len(kept) == n:
                    break
        return kept

    def as_dict(self) -> dict:
        """The run as plain data (JSON): problem, constraints at the best, every evaluation."""
        p = self.problem
        best = None if self.best is None else self.history[self.best].as_dict(p.keys)
        return {
            "variables": [dataclasses.asdict(v) for v in p.variables],
            "objectives": list(p.objectives),
            "constraints": [
                {
                    "name": k.name,
                    "metric": k.metric,
                    "low": k.low,
                    "high": k.high,
                    "value": val,
                    "status": s,
                }
                for k, val, s in self.constraint_status()
            ],
            "circuits": [c.name for c in p.circuits],
            "circuit_weights": p.weights.tolist(),
            "linearisation": p.linearisation,
            "message": self.message,
            "generations": self.generations,
            "best": best,
            "at_bounds": self.at_bounds(),
            "pareto": list(self.pareto),
            "knee": self.knee,
            "evaluations": [e.as_dict(p.keys) for e in self.history],
        }

    def convergence(self) -> np.ndarray:
        """The best feasible value of the first objective after each evaluation (NaN before
        the first feasible one), in the objective's own sign."""
        name = self.problem.objectives[0]
        sense = OBJECTIVES[name][2]
        best = math.inf
        out = np.full(len(self.history), np.nan)
        for i, e in enumerate(self.history):
            if self.feasible(e):
                best = min(best, sense * e.objectives[name])
            if math.isfinite(best):
                out[i] = sense * best
        return out


def _total_violation(res: OptimiseResult, e: Evaluation) -> float:
    v = res.violations(e).values()
    return sum(min(x, 1e12) for x in v)


class _Archive:
    """Every evaluation by its levels: a point is analysed once, whichever run asks for it."""

    def __init__(self, problem, history, workers, scheduler, on_batch, progress) -> None:
        self.problem = problem
        self.by_levels: dict[tuple[float, ...], Evaluation] = {}
        self.order: list[Evaluation] = []
        self.known = {e.levels: e for e in history}
        self.workers, self.scheduler = workers, scheduler
        self.on_batch, self.progress = on_batch, progress

    def get(self, points: np.ndarray) -> list[Evaluation]:
        """The evaluations of ``points`` (S, N), analysing the new ones as one batch."""
        keys = [tuple(float(x) for x in p) for p in points]
        new = [k for k in dict.fromkeys(keys) if k not in self.by_levels]
        fresh = [k for k in new if k not in self.known]
        done = evaluate_many(self.problem, fresh, workers=self.workers, scheduler=self.scheduler)
        computed = dict(zip(fresh, done, strict=True))
        for k in new:
            e = computed.get(k) or self.known[k]
            self.by_levels[k] = e
            self.order.append(e)
        if fresh and self.on_batch is not None:
            self.on_batch(done)
        if new and self.progress is not None:
            self.progress(len(self.order))
        return [self.by_levels[k] for k in keys]


def _de_functions(archive: _Archive, objective: str):
    """The vectorised objective and constraint-violation functions of one DE run."""
    problem = archive.problem
    sense = OBJECTIVES[objective][2]

    def violations(x):  # x (N, S) -> (M, S)
        evals = archive.get(np.atleast_2d(np.asarray(x).T))
        rows = []
        for e in evals:
            row = [0.0 if e.ok else 1.0]
            row += [c.violation(e.metrics.get(c.metric, math.nan)) for c in problem.constraints]
            rows.append(row)
        return np.minimum(np.array(rows, dtype=float).T, 1e12)

    def energy(x):  # x (N, S) -> (S,)
        evals = archive.get(np.atleast_2d(np.asarray(x).T))
        values = [sense * e.objectives.get(objective, math.nan) for e in evals]
        return np.nan_to_num(np.array(values, dtype=float), nan=1e300, posinf=1e300)

    return energy, violations


def _run_de(archive, objective, seed, popsize, maxiter, tol, x0):
    from scipy.optimize import NonlinearConstraint, differential_evolution

    problem = archive.problem
    energy, violations = _de_functions(archive, objective)
    m = 1 + len(problem.constraints)
    con = NonlinearConstraint(violations, -np.inf, np.zeros(m))
    res = differential_evolution(
        energy,
        [(v.low, v.high) for v in problem.variables],
        constraints=(con,),
        integrality=[v.integer for v in problem.variables],
        vectorized=True,
        updating="deferred",
        polish=False,
        popsize=popsize,
        maxiter=maxiter,
        tol=tol,
        rng=seed,
        init="latinhypercube",
        x0=x0,
    )
    return res


def optimise(
    problem: Problem,
    *,
    seed: int = 0,
    popsize: int = 15,
    maxiter: int = 60,
    tol: float = 1e-4,
    workers: int = 1,
    scheduler=None,
    history: Sequence[Evaluation] = (),
    on_batch: Callable[[list[Evaluation]], None] | None = None,
    progress: Callable[[int], None] | None = None,
) -> OptimiseResult:
    """Minimise the problem's first objective; the other objectives are minimised in turn
    from the same archive, so the Pareto front has its extremes.

    Parameters
    ----------
    problem : Problem
    seed : int
        Seed of the differential evolution: the same seed gives the same answer.
    popsize, maxiter, tol : as :func:`scipy.optimize.differential_evolution` (population per
        variable, generations, relative convergence tolerance of the population).
    workers, scheduler : as :func:`aeroride.core.study.run_study`: each generation is one
        batch of setups for the process pool or the Dask cluster.
    history : sequence of Evaluation
        Evaluations of an earlier run (resumed): a setup found here is not analysed again, so a
        resumed run gives the answer of an uninterrupted one.
    on_batch : callable, optional
        ``on_batch(evaluations)`` after every batch of new analyses (a journal for resuming).
    progress : callable, optional
        ``progress(n_evaluated)``.

    Returns
    -------
    OptimiseResult
    """
    archive = _Archive(problem, history, workers, scheduler, on_batch, progress)
    (base,) = archive.get(np.zeros((1, 0)))  # the baseline: no variation
    if problem.rhpi_ref is None and base.ok and base.objectives["rhpi"] > 0:
        # the baseline is its own reference (its combined index is the same either way)
        problem = dataclasses.replace(problem, rhpi_ref=base.objectives["rhpi"])
        archive.problem = problem
    generations, messages = 0, []
    for name in dict.fromkeys(problem.objectives):
        r = _run_de(archive, name, seed, popsize, maxiter, tol, None)
        generations += int(r.nit)
        messages.append(f"{name}: {r.message}")
    return _result(problem, archive.order, generations, "; ".join(messages))


def _result(problem, order, generations, message) -> OptimiseResult:
    res = OptimiseResult(problem, tuple(order), None, (), None, generations, message)
    feas = [i for i, e in enumerate(order) if i > 0 and res.feasible(e)]
    if not feas:
        return res
    first = problem.objectives[0]
    sense = OBJECTIVES[first][2]
    best = min(feas, key=lambda i: sense * order[i].objectives[first])
    names = list(dict.fromkeys(problem.objectives))
    f = np.array([[OBJECTIVES[n][2] * order[i].objectives[n] for n in names] for i in feas])
    front = [feas[j] for j in np.flatnonzero(non_dominated(f))]
    knee = None
    if len(names) > 1 and front:
        ff = np.array([[OBJECTIVES[n][2] * order[i].objectives[n] for n in names] for i in front])
        knee = front[knee_point(ff)]
    return OptimiseResult(problem, tuple(order), best, tuple(front), knee, generations, message)
