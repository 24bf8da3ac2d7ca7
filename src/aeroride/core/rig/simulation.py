"""Time-domain runs of the non-linear half car on the rig: RK4, results, batches.

The car runs at a constant speed V on posts that move its tyres (:mod:`aeroride.core.rig.inputs`).
The model is the full non-linear one of ``aeroride.core.model``: bump-stop tables (with their
hysteresis loops), the exact damper curves, the aeromap
polynomials at the instantaneous effective ride heights (induced angle of attack included), tyres
that leave the ground (contact force clipped at zero), aero loads on the sprung mass at the axles.
The run starts in the quasi-static equilibrium at that speed (``aeroride.core.quasistatic.sweep``),
so the car is at rest on the posts at t = 0.

Integrator
----------
Classical fixed-step Runge-Kutta (RK4), explicit. The system is stiff only
mildly (the fastest mode is the wheel hop, 20-30 Hz with the bump stops closed, so omega*h is
about 0.2 at h = 1 ms, far inside RK4's stability limit of 2.8) and piecewise smooth (bump-stop
contact, tyre lift-off): an adaptive implicit solver would spend its time locating kinks. The
road height and rate are sampled exactly at the stage times (half steps), which is where tyre
damping needs the road velocity. The right-hand side and the RK4 loop are written once, in
:mod:`aeroride.core.rig.rhs`, over plain sequences of numbers: numba compiles them when it is
installed (:mod:`aeroride.core.rig.fast`, several thousand rig-seconds per wall-second, a batch
in parallel over its runs), else the interpreter runs them on Python floats (about 40-50).

State order (``aeroride.core.model.STATE_NAMES``), from the static equilibrium at rest::

    x = (z_s, phi, z_uf, z_ur, dz_s, dphi, dz_uf, dz_ur)
"""

from __future__ import annotations

import dataclasses
import math
import threading
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from aeroride.core.car import Car
from aeroride.core.model import (
    aero_loads,
    effective_ride_heights,
    equations_of_motion,
    suspension_travel,
)
from aeroride.core.quasistatic import sweep
from aeroride.core.rig import fast, rhs
from aeroride.core.rig.inputs import RigInput, user_stacklevel
from aeroride.core.rig.options import (
    MAX_BATCH_STEPS,
    MAX_RUN_STEPS,
    MAX_STEP_OMEGA,
    RigOptions,
)
from aeroride.core.rig.rhs import aeromap_window, bump_curves, run_constants
from aeroride.errors import (
    AeroRideWarning,
    InputError,
    LimitError,
    PlausibilityWarning,
    RigError,
)

__all__ = [
    "VECTOR_MIN_RUNS",
    "RigResult",
    "aeromap_warnings",
    "equilibrium_state",
    "max_step",
    "simulate",
    "simulate_batch",
]

VECTOR_MIN_RUNS = 48  # from this many runs on, a batch shares one grid by default
TOP_SPEED = 125.0  # [m/s] 450 km/h: faster than circuit race cars run; a rig above it warns


@dataclass(frozen=True, eq=False)
class RigResult:
    """Time histories of one rig run. Axis 0 is time; axis 1, where present, the axle
    (0 front, 1 rear) or the state (``aeroride.core.model.STATE_NAMES`` order).

    Coordinates are from the static equilibrium at rest (as in ``aeroride.core.model``); ride
    heights are above the mean road plane, ``clearance`` above the road under each axle.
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
    options: RigOptions = field(default_factory=RigOptions)

    @property
    def lift_off(self) -> bool:
        """Tyres could leave the ground in this run."""
        return self.options.lift_off

    @property
    def aero_mode(self) -> str:
        """'map' or 'steady' (see :class:`RigOptions`)."""
        return self.options.aero

    @property
    def aero_on_road(self) -> bool:
        """The aeromap saw the ride height above the posts (the option, else the car's datum)."""
        return self.options.on_road(self.car)

    @property
    def aero_datum(self) -> str:
        """The datum of the aeromap's ride heights in this run: "road" or "mean plane"."""
        return self.options.datum(self.car)

    @property
    def aeromap_ride_height(self) -> np.ndarray:
        """The ride heights the aeromap was evaluated at [m] (n, 2), before any clip of
        ``RigOptions.aeromap_range``: the effective heights (induced angle of attack included)
        above the mean plane, or above the posts with the road datum."""
        q, dq = self.state[:, :4], self.state[:, 4:]
        h = effective_ride_heights(self.car, self.speed, q, dq)
        return h - self.road if self.aero_on_road else h

    @property
    def aeromap_outside_share(self) -> np.ndarray:
        """Share of the record [-] (2,) with the front / rear ride height outside a grid
        aeromap's mapped heights (0 for the seed's quadratic, and with steady aero)."""
        if self.options.aero == "steady" or self.car.aero.polynomial:
            return np.zeros(2)
        h = self.aeromap_ride_height
        return self.car.aero.outside_map(h[:, 0], h[:, 1]).mean(axis=0)

    def columns(self) -> list[tuple[str, np.ndarray]]:
        """The run as named SI columns, one value per output sample (its time-history table)."""
        metres = [("post", self.road), ("ride_height", self.ride_height)]
        metres += [("clearance", self.clearance), ("wheel_travel", self.wheel_travel)]
        metres += [("tyre_deflection", self.tyre_deflection)]
        newton = [("contact", self.contact), ("suspension", self.suspension), ("aero", self.aero)]
        cols = [("time_s", self.time)]
        for i, ax in enumerate(("front", "rear")):
            cols += [(f"{n}_{ax}_m", v[:, i]) for n, v in metres]
            cols += [(f"{n}_{ax}_N", v[:, i]) for n, v in newton]
        return [*cols, ("heave_m", self.state[:, 0]), ("pitch_rad", self.state[:, 1])]

    @property
    def clearance(self) -> np.ndarray:
        """Ride height above the road under each axle [m] (n, 2)."""
        return self.ride_height - self.road

    @property
    def ground_gap(self) -> np.ndarray:
        """Clearance above the road less the car's ground clearance [m] (n, 2): negative where
        the plank/skids would be in the road (the rig has no model of them)."""
        return self.clearance - self.car.ground_clearance

    @property
    def ground_contact(self) -> bool:
        """The run reached the ground at some axle (and did not diverge)."""
        return bool(not self.diverged and (self.ground_gap < 0).any())

    @property
    def aeromap_clip_share(self) -> np.ndarray:
        """Share of the record [-] (2,) with the front / rear ride height the aeromap sees
        outside the polynomial's range (``RigOptions.aeromap_range``), where it is clipped: 0
        for a grid aeromap (see :attr:`aeromap_outside_share`) and with steady aero."""
        if self.options.aero == "steady" or not self.car.aero.polynomial:
            return np.zeros(2)
        h = self.aeromap_ride_height
        win = aeromap_window(self.car, self.options)
        return np.array(
            [((h[:, i] < lo) | (h[:, i] > hi)).mean() for i, (lo, hi) in enumerate(win)]
        )

    @property
    def airborne(self) -> np.ndarray:
        """bool (n, 2): the tyre is off the ground (contact load zero)."""
        return self.contact <= 0.0

    @property
    def lift_off_share(self) -> np.ndarray:
        """Share of the time each tyre is off the ground [-] (2,)."""
        return self.airborne.mean(axis=0)

    @property
    def any_lift_off_share(self) -> float:
        """Share of the time with at least one wheel off the ground [-]."""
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
    def diverged_at(self) -> float | None:
        """Time [s] of the first non-finite state sample, None if the run stayed finite."""
        bad = ~np.all(np.isfinite(self.state), axis=1)
        return float(self.time[bad][0]) if bad.any() else None

    @property
    def pitch(self) -> np.ndarray:
        """Pitch [rad] (n,), nose-up positive."""
        return self.state[:, 1]

    @property
    def heave(self) -> np.ndarray:
        """Heave of the CG [m] (n,), up positive."""
        return self.state[:, 0]


def equilibrium_state(car: Car, speed: float) -> np.ndarray:
    """The quasi-static state x (8,) at a speed [m/s] (:func:`aeroride.core.quasistatic.sweep`)."""
    return _equilibria(car, np.array([float(speed)]))[0]


def _equilibria(car: Car, speeds: np.ndarray) -> np.ndarray:
    """Quasi-static states (n, 8) at speeds [m/s]; RigError where the state is not physical."""
    sw = sweep(car, np.unique(speeds))
    for i, v in enumerate(sw.speed):
        why = None
        if sw.grounded[i]:
            why = "its ride height is at the ground clearance (the rig has no plank contact)"
        elif np.any(sw.contact_load[i] <= 0):
            axle = "front" if sw.contact_load[i, 0] <= 0 else "rear"
            why = f"the {axle} tyres carry no load (the aero loads lift that axle off the posts)"
        if why:
            raise RigError(
                f"no rig run at {v * 3.6:.4g} km/h: the car's quasi-static state, where a run "
                f"starts, is not physical there: {why}; run it at a lower speed"
            )
    idx = np.searchsorted(sw.speed, speeds)
    zu = -sw.tyre_deflection[idx]
    zero = np.zeros((speeds.size, 4))
    return np.column_stack([sw.heave[idx], sw.pitch[idx], zu[:, 0], zu[:, 1], zero])


def max_step(car: Car) -> float:
    """Largest RK4 step [s] the rig accepts for this car: ``MAX_STEP_OMEGA / omega_max``.

    ``omega_max`` [rad/s] bounds the fastest eigenvalue of the car, the wheel hop with the bump
    stops fully closed: ``sqrt((k_t + k_wheel + k_bump) / m_u) + (c + c_t) / m_u`` per axle,
    with a damper curve's steepest slope and a loop's loading end rate.
    """
    fastest = 0.0
    for axle in (car.front, car.rear):
        kb = sum(c.count_mr * c.motion_ratio * c.k_end for c in bump_curves(axle))
        k = axle.tyre_rate + axle.wheel_rate + kb + _loop_end_rate(axle)
        w = math.sqrt(max(k, 0.0) / axle.unsprung_mass)
        c = _steepest_damping(axle) + axle.tyre_damping
        fastest = max(fastest, w + c / axle.unsprung_mass)
    return MAX_STEP_OMEGA / fastest if fastest > 0 else math.inf


def _steepest_damping(axle) -> float:
    """Wheel damping [N*s/m] of an axle at its dampers' steepest slopes."""
    c = rhs.linear_damping(axle)
    for e in axle.springs:
        if e.damper is not None:
            slope = np.max(np.abs(e.damper.curve().coefficients[:, 1]))
            c += e.count * e.motion_ratio**2 * float(slope)
    return c


def _loop_end_rate(axle) -> float:
    """Wheel rate [N/m] of an axle's hysteresis loops at their loading end tangents."""
    k = 0.0
    for e in axle.springs:
        if e.hysteresis is not None:
            end = abs(float(e.hysteresis.loading_curve.coefficients[-1, 1]))
            k += e.count * e.motion_ratio**2 * end
    return k


def _check_step(car: Car, step: float) -> None:
    h_max = max_step(car)
    if step > h_max:
        raise RigError(
            f"a {step * 1e3:.4g} ms step is too long for this car: its fastest mode (the wheel "
            f"hop on closed bump stops) needs a step of at most {h_max * 1e3:.3g} ms for RK4 "
            "to stay accurate; use a shorter step"
        )


def _steps(inp: RigInput, step: float, every: int) -> tuple[int, int]:
    """(warm-up steps, total steps) of a run, refused above MAX_RUN_STEPS before allocation."""
    warmup, duration = float(inp.warmup), float(inp.duration)
    if not (math.isfinite(warmup) and math.isfinite(duration) and duration > 0 and warmup >= 0):
        raise InputError(
            f"{inp.kind} run: duration {duration!r} s and warm-up {warmup!r} s must be finite, "
            "the duration > 0"
        )
    total = (warmup + duration) / step
    if total > MAX_RUN_STEPS:
        raise LimitError(
            f"a {inp.kind} run of {warmup + duration:.4g} s ({warmup:.3g} s warm-up) at a "
            f"{step * 1e3:.4g} ms step needs {total:.3g} steps; the limit is "
            f"{MAX_RUN_STEPS:,} steps per run ({MAX_RUN_STEPS * step:.4g} s at this step): "
            f"{inp.too_long_hint()}"
        )
    n_warm = every * math.ceil(round(warmup / step) / every)
    n_rec = round(duration / step)
    return n_warm, n_warm + every * math.ceil(n_rec / every)


def _half_grid(n_warm: int, n_steps: int, step: float) -> np.ndarray:
    """Times of the RK4 stages [s]: 2 * n_steps + 1 half steps from -n_warm steps."""
    return (np.arange(2 * n_steps + 1) - 2 * n_warm) * (0.5 * step)


@dataclass(frozen=True, eq=False)
class _Run:
    """One integrated run before its forces are formed."""

    n_warm: int
    states: np.ndarray  # (n_out, 8)
    road: np.ndarray  # (2 n_steps + 1, 2) on the half-step grid
    droad: np.ndarray
    kernel: tuple | None = None  # (kernels, p, bump, constants) of a compiled run


def _use_compiled(compiled: bool | None):
    """The compiled kernels, or None for the interpreter (``compiled`` False, or no numba)."""
    if compiled is False:
        return None
    k = fast.kernels()
    if k is None and compiled:
        raise RigError(
            "compiled=True needs numba (pip install 'aeroride[fast]'); it is not installed "
            "or AERORIDE_NO_NUMBA is set"
        )
    return k


def _integrate_python(p, bump, consts, x0s, samples, n_steps, step, every) -> list[np.ndarray]:
    """RK4 of each run in the interpreter on Python floats; states (n_out, 8) per run."""
    bump = list(bump)
    out = []
    for r, ((u, du), n) in enumerate(zip(samples, n_steps, strict=True)):
        rows = [math.nan] * (8 * (n // every + 1))
        cols = (u[:, 0].tolist(), u[:, 1].tolist(), du[:, 0].tolist(), du[:, 1].tolist())
        try:
            rhs.rk4_run(p, bump, consts[r].tolist(), x0s[r].tolist(), *cols, step, n, every, rows)
        except (OverflowError, ZeroDivisionError):
            pass  # diverged: the rest of the record is NaN
        out.append(np.array(rows).reshape(-1, 8))
    return out


def _integrate_compiled(k, p, bump, consts, x0s, samples, n_steps, step, every, parallel=False):
    """The same RK4, compiled: run after run (the GIL released), or in parallel over the runs
    on numba's threads (``parallel``, from the main thread only)."""
    n_out = np.array([n // every + 1 for n in n_steps])
    out = np.full(8 * int(n_out.sum()), np.nan)
    bump = np.asarray(bump, dtype=float)
    out_at = 8 * np.concatenate([[0], np.cumsum(n_out)[:-1]]).astype(np.int64)
    main = threading.current_thread() is threading.main_thread()
    if len(samples) == 1 or not (parallel and main):
        for r, ((u, du), n) in enumerate(zip(samples, n_steps, strict=True)):
            cols = tuple(np.ascontiguousarray(c) for c in (u[:, 0], u[:, 1], du[:, 0], du[:, 1]))
            rows = out[out_at[r] : out_at[r] + 8 * n_out[r]]
            k.run_one(p, bump, consts[r], np.ascontiguousarray(x0s[r]), *cols, step, n, every, rows)
    else:
        nr = len(samples)
        road = [np.concatenate([s[i][:, j] for s in samples]) for i in (0, 1) for j in (0, 1)]
        road_at = np.concatenate([[0], np.cumsum([2 * n + 1 for n in n_steps])[:-1]])
        k.run_many(
            p,
            bump,
            np.ascontiguousarray(consts),
            np.ascontiguousarray(x0s),
            *road,
            road_at.astype(np.int64),
            np.asarray(n_steps, dtype=np.int64),
            step,
            every,
            out,
            out_at,
            np.zeros(nr, dtype=np.int64),
        )
    ends = np.cumsum(8 * n_out)
    return [out[e - 8 * m : e].reshape(-1, 8) for e, m in zip(ends, n_out, strict=True)]


def _integrate_runs(
    car, speeds, x0s, inputs, options: RigOptions, common: bool, compiled, parallel=False
):
    """Sample every input on its grid (one common grid with ``common``) and integrate."""
    every, step = options.every, options.step
    grids = [_steps(i, step, every) for i in inputs]  # every run checked before the first
    if common:
        n_warm = max(g[0] for g in grids)
        n_total = n_warm + max(g[1] - g[0] for g in grids)
        if n_total * len(inputs) > MAX_BATCH_STEPS:
            raise LimitError(
                f"a batch of {len(inputs)} runs of {n_total:,} steps on one grid needs "
                f"{n_total * len(inputs):.3g} run-steps; the limit is {MAX_BATCH_STEPS:,}: "
                "integrate them one by one (vectorise=False) or in smaller batches"
            )
        grids = [(n_warm, n_total)] * len(inputs)
    samples = [i.sample(_half_grid(w, n, step)) for i, (w, n) in zip(inputs, grids, strict=True)]
    p, bump = rhs.car_parameters(car, options), rhs.rig_table(car)
    consts = run_constants(car, speeds, options, x0s).table()
    n_steps = [g[1] for g in grids]
    k = _use_compiled(compiled)
    if k is None:
        states = _integrate_python(p, bump, consts, x0s, samples, n_steps, step, every)
    else:
        states = _integrate_compiled(
            k, p, bump, consts, x0s, samples, n_steps, step, every, parallel
        )
    table = np.asarray(bump, dtype=float)
    if k is None and (rhs.element_table(car) or not car.aero.polynomial):
        k = _PYTHON_LOADS  # the reference equations have no damper curves, loops or grid cells
    ctx = [None if k is None else (k, p, table, consts[r]) for r in range(len(inputs))]
    return [
        _Run(g[0], s, u, du, c)
        for g, s, (u, du), c in zip(grids, states, samples, ctx, strict=True)
    ]


def _check_speeds(speeds: np.ndarray, n_runs: int, inputs: Sequence[RigInput]) -> None:
    if len(inputs) != n_runs:
        raise InputError(f"{len(inputs)} rig inputs for {n_runs} speeds")
    if np.any(speeds < 0) or not np.all(np.isfinite(speeds)):
        raise InputError(f"rig speeds {speeds} [m/s]: expected finite values >= 0")


def simulate_batch(
    car: Car,
    speeds,
    inputs: RigInput | Sequence[RigInput],
    options: RigOptions | None = None,
    *,
    initial=None,
    vectorise: bool | None = None,
    compiled: bool | None = None,
    parallel: bool = False,
    **overrides,
) -> tuple[RigResult, ...]:
    """Several rig runs of one car.

    Parameters
    ----------
    car : Car
    speeds : array (n_runs,) [m/s]
        Forward speed of each run (aero loads, induced angle; the input carries its L/V delay).
    inputs : RigInput or sequence of n_runs RigInput
        Post inputs, recorded from t = 0 for their ``duration`` after their ``warmup``.
    options : RigOptions, optional
        Step, output step, lift-off and aero options; keywords named as its fields
        (``step=5e-4``, ``lift_off=False``, ...) replace single fields.
    initial : array (n_runs, 8) or (8,), optional
        Initial state; default the quasi-static equilibrium at each speed.
    vectorise : bool, optional
        Integrate all runs on one common time grid (the longest warm-up and record of the
        batch) or each on its own; default: one grid from ``VECTOR_MIN_RUNS`` (48) runs on,
        while the batch fits ``MAX_BATCH_STEPS``.
    compiled : bool, optional
        Integrate with the numba-compiled RK4 (:mod:`aeroride.core.rig.fast`) or in the
        interpreter; the same functions, the same results to rounding. Default: compiled
        when numba is installed; True without numba is a RigError.
    parallel : bool, optional
        Compiled runs in parallel over the runs on numba's threads (``prange``); called from
        the main thread only (elsewhere the runs go one after the other). Off by default: under
        numba's OpenMP layer a process forked from one that used it dies when it uses it too
        (the forked workers of a study), and the workqueue layer refuses concurrent callers.
    **overrides
        Fields of :class:`RigOptions` replacing those of ``options`` (``lift_off=False``, ...).

    Returns
    -------
    tuple of RigResult, one per run. A run that diverges has NaN from then on
    (``RigResult.diverged``).

    Raises
    ------
    LimitError
        A run longer than ``MAX_RUN_STEPS`` steps (or an array batch over ``MAX_BATCH_STEPS``).
    RigError
        A step too long for the car (:func:`max_step`), or a speed where the quasi-static state
        the run starts from is not physical (on the ground, or a tyre without load).
    """
    opts = dataclasses.replace(options or RigOptions(), **overrides)
    speeds = np.atleast_1d(np.asarray(speeds, dtype=float))
    inputs = [inputs] * speeds.size if isinstance(inputs, RigInput) else list(inputs)
    _check_speeds(speeds, speeds.size, inputs)
    lengths = (car.front.tyre_contact_length, car.rear.tyre_contact_length)
    inputs = [i.enveloped(lengths, float(v)) for i, v in zip(inputs, speeds, strict=True)]
    _check_step(car, opts.step)
    for inp in inputs:
        _steps(inp, opts.step, opts.every)  # bounded before anything is computed
    if initial is None:
        x0s = _equilibria(car, speeds)
    else:
        x0s = np.broadcast_to(np.asarray(initial, dtype=float), (speeds.size, 8)).copy()
    if speeds.size and speeds.max() > TOP_SPEED:
        warnings.warn(
            f"a rig run at {speeds.max() * 3.6:.4g} km/h: above {TOP_SPEED * 3.6:.0f} km/h, "
            "faster than circuit race cars run; the aeromap is used far from where it was fitted",
            PlausibilityWarning,
            stacklevel=user_stacklevel(),
        )
    if vectorise is None:
        longest = max(_steps(i, opts.step, opts.every)[1] for i in inputs)
        vectorise = VECTOR_MIN_RUNS <= speeds.size and longest * speeds.size <= MAX_BATCH_STEPS
    runs = _integrate_runs(car, speeds, x0s, inputs, opts, bool(vectorise), compiled, parallel)
    results = tuple(
        _result(car, float(speeds[r]), inputs[r], run, x0s[r], opts) for r, run in enumerate(runs)
    )
    for message in aeromap_warnings(results):
        warnings.warn(message, AeroRideWarning, stacklevel=user_stacklevel())
    return results


def aeromap_warnings(results: Sequence[RigResult]) -> list[str]:
    """One sentence per axle whose ride height left a grid aeromap's mapped heights in runs,
    or the polynomial aeromap's range (where it is clipped).

    Names the runs (input and speed), the heights reached and the share of the record, the
    mapped range and the extension in use (``aero.map.extrapolation``), as the quasi-static
    sweep warns; for the seed's polynomial the clip range (``RigOptions.aeromap_range``, by
    default :func:`~aeroride.core.rig.default_aeromap_range`). Nothing with steady aero.
    """
    out: list[str] = []
    if not results:
        return out
    if results[0].car.aero.polynomial:
        return _clip_warnings(results)
    car = results[0].car
    grid = car.aero.downforce
    bounds = getattr(grid, "bounds", None)
    how = getattr(grid, "extrapolation", "linear")
    refs = (car.aero.ride_height_reference_front, car.aero.ride_height_reference_rear)
    for i, ax in enumerate(("front", "rear")):
        hits = []
        for r in results:
            share = r.aeromap_outside_share[i]
            if share > 0 and not r.diverged:
                h = r.aeromap_ride_height[:, i]
                hits.append((r, share, float(h.min()), float(h.max())))
        if not hits:
            continue
        span = ""
        if bounds is not None:
            lo, hi = (refs[i] + x for x in bounds[i])
            span = f" (mapped {lo * 1e3:.1f} to {hi * 1e3:.1f} mm)"
        runs = ", ".join(f"the {r.input.kind} run at {r.speed * 3.6:.0f} km/h" for r, *_ in hits)
        most = max(s for _, s, *_ in hits)
        lo_h, hi_h = min(h[2] for h in hits), max(h[3] for h in hits)
        out.append(
            f"rig: the {ax} ride height the aeromap sees leaves its grid{span} in {runs} "
            f"({lo_h * 1e3:.1f} to {hi_h * 1e3:.1f} mm, outside up to {100 * most:.3g} % of "
            f"the record): the map is extrapolated there ({how}), its values and slopes are a "
            "guess" + _datum_note(hits[0][0])
        )
    return out


def _clip_warnings(results: Sequence[RigResult]) -> list[str]:
    """:func:`aeromap_warnings` of the polynomial aeromap: where its ride heights are clipped."""
    out: list[str] = []
    for i, ax in enumerate(("front", "rear")):
        hits = []
        for r in results:
            share = r.aeromap_clip_share[i]
            if share > 0 and not r.diverged:
                h = r.aeromap_ride_height[:, i]
                hits.append((r, share, float(h.min()), float(h.max())))
        if not hits:
            continue
        r0 = hits[0][0]
        lo, hi = aeromap_window(r0.car, r0.options)[i]
        which = (
            "the default range: ground clearance to twice the static ride height"
            if isinstance(r0.options.aeromap_range, str)
            else "the range of aeromap_range"
        )
        names = (f"the {r.input.kind} run at {r.speed * 3.6:.0f} km/h" for r, *_ in hits)
        runs = ", ".join(dict.fromkeys(names))  # a batch of runs alike is named once
        most = max(s for _, s, *_ in hits)
        lo_h, hi_h = min(h[2] for h in hits), max(h[3] for h in hits)
        out.append(
            f"rig: the {ax} ride height the aeromap sees leaves the polynomial's range "
            f"({lo * 1e3:.1f} to {hi * 1e3:.1f} mm, {which}) in {runs} ({lo_h * 1e3:.1f} to "
            f"{hi_h * 1e3:.1f} mm, outside up to {100 * most:.3g} % of the record): the ride "
            "height is clipped there, so the aero loads are held at the range's edge"
            + _datum_note(r0)
        )
    return out


def _datum_note(r: RigResult) -> str:
    """Which ride height the aeromap read, and the way out when it is the mean-plane one."""
    effective = "effective ride heights (with the induced angle of attack of the body's motion)"
    if r.aero_datum != "mean plane":
        return f"; these are {effective} above the posts (the road datum)"
    return (
        f"; these are {effective} above the mean plane of the road (the car's aero.datum), "
        'which the road\'s long waves move with the car: the datum "road" (RigOptions('
        "aero_on_road=True), aeroride rig --aero-datum road) measures them above the posts "
        "and keeps those waves out of the aero"
    )


def _aero(car: Car, speed: float, q, dq, road, x0, options: RigOptions) -> np.ndarray:
    """Aero axle loads [N] (n, 2) of a run, as its right-hand side formed them."""
    if options.aero == "steady":
        c = run_constants(car, np.array([speed]), options, x0[None]).single()
        return np.tile([c.fa_front, c.fa_rear], (q.shape[0], 1))
    h = effective_ride_heights(car, speed, q, dq)
    if options.on_road(car):
        h = h - road
    (lf, hf), (lr, hr) = aeromap_window(car, options)
    return aero_loads(car, speed, np.clip(h[:, 0], lf, hf), np.clip(h[:, 1], lr, hr))


class _PythonLoads:
    """:func:`aeroride.core.rig.rhs.sample_loads` in the interpreter, as a kernel's ``loads``."""

    @staticmethod
    def loads(p, bump, const, x, uf, ur, duf, dur, out) -> None:
        res = [math.nan] * out.size
        cols = (uf.tolist(), ur.tolist(), duf.tolist(), dur.tolist())
        rhs.sample_loads(p, bump.tolist(), const.tolist(), x.tolist(), *cols, res)
        out[:] = res


_PYTHON_LOADS = _PythonLoads()


def _compiled_loads(kernel, x, road, droad):
    """Suspension, contact and aero loads (n, 2) each at the samples, by the compiled
    :func:`aeroride.core.rig.rhs.loads` of the run's right-hand side."""
    k, p, bump, const = kernel
    out = np.full(6 * x.shape[0], np.nan)
    cols = (road[:, 0], road[:, 1], droad[:, 0], droad[:, 1])
    cols = tuple(np.ascontiguousarray(c) for c in cols)
    k.loads(p, bump, const, np.ascontiguousarray(x).ravel(), *cols, out)
    f = out.reshape(-1, 3, 2)
    return f[:, 0], f[:, 1], f[:, 2]


def _result(car, speed: float, inp: RigInput, run: _Run, x0, options: RigOptions) -> RigResult:
    """The forces and ride heights of an integrated run: from the reference equations
    (``aeroride.core.model``) in the interpreter, from the run's own compiled loads when the run
    was compiled (the tests check that both agree); a car with damper curves or hysteresis
    loops, which the reference equations do not have, takes the right-hand side's loads in the
    interpreter too."""
    every, step = options.every, options.step
    k = np.arange(run.states.shape[0]) * every - run.n_warm  # step index relative to t = 0
    t = k * step
    keep = (k >= 0) & (t < inp.duration - 1e-9 * step)
    half = 2 * (k[keep] + run.n_warm)
    x, road, droad, t = run.states[keep], run.road[half], run.droad[half], t[keep]
    q, dq = x[:, :4], x[:, 4:]
    if run.kernel is None:
        with np.errstate(over="ignore", invalid="ignore"):
            _, fc, fs, _ = equations_of_motion(
                car, speed, q, dq, road, droad, lift_off=options.lift_off
            )
            fa = _aero(car, speed, q, dq, road, x0, options)
    else:
        fs, fc, fa = _compiled_loads(run.kernel, x, road, droad)
    a, b = car.a, car.b
    h0 = np.array([car.front.static_ride_height, car.rear.static_ride_height])
    z0 = np.zeros((1, 2))
    with np.errstate(over="ignore", invalid="ignore"):  # a given start state may be wild
        _, fc0, _, _ = equations_of_motion(car, speed, x0[:4][None], x0[4:][None], z0, z0)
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
        ride_height=h0 + np.column_stack([q[:, 0] + a * q[:, 1], q[:, 0] - b * q[:, 1]]),
        wheel_travel=suspension_travel(car, q),
        tyre_deflection=road - q[:, 2:4],
        tyre_deflection_rate=droad - dq[:, 2:4],
        equilibrium=np.asarray(x0, dtype=float),
        equilibrium_contact=fc0[0],
        equilibrium_ride_height=h0 + np.array([x0[0] + a * x0[1], x0[0] - b * x0[1]]),
        options=options,
    )


def simulate(
    car: Car, speed: float, rig_input: RigInput, options: RigOptions | None = None, **kwargs
) -> RigResult:
    """One rig run of one car at one speed.

    Parameters
    ----------
    car : Car
    speed : float
        Forward speed [m/s].
    rig_input : RigInput
        The post input (road, sweep, kerb, ...).
    options : RigOptions, optional
        Step, output step, lift-off and aero options.
    **kwargs
        Passed to :func:`simulate_batch`: ``initial``, ``vectorise`` and :class:`RigOptions`
        fields by name.

    Returns
    -------
    RigResult
        As one run of :func:`simulate_batch` (same errors).
    """
    return simulate_batch(car, [speed], [rig_input], options, **kwargs)[0]
