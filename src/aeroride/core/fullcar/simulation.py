"""Time-domain simulation of the non-linear full car: one-side kerbs, steps, any wheel input.

The equations of :mod:`aeroride.core.fullcar.model` (springs, bump stops, bars, dampers, tyres
with optional lift-off, aero with the induced angle) are integrated from the quasi-static state
at a constant speed by classical RK4 at a fixed step, with the wheel inputs sampled exactly at
the stage times (half steps), run by run (:func:`run` for a batch of one car at one speed,
:func:`run_many` for runs of different cars, speeds and records). The road is given per track
(left, right) as a function of the distance travelled; the rear wheels meet it one wheelbase
later.

The right-hand side and the RK4 loop are :mod:`aeroride.core.fullcar.rig_rhs`, compiled by
numba when it is installed (:mod:`aeroride.core.fullcar.rig_fast`), else run in the
interpreter; a result's loads are those the loop formed at the samples. :func:`make_forces`
evaluates that right-hand side on arrays; the tests hold it to
:func:`~aeroride.core.fullcar.model.generalised_forces` at random states with bump stops, bars,
lift-off and aero active (the rig adds the bump stops' hysteresis loops, which the model takes
on their loading curve).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from aeroride.core.conventions import to_kph
from aeroride.core.fullcar import model, rig_fast, rig_rhs
from aeroride.core.fullcar.car import FullCar
from aeroride.core.fullcar.quasistatic import solve_equilibrium
from aeroride.errors import ConvergenceError, InputError, LimitError, RigError

Track = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]  # x [m] -> (height, slope)
Wheels = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]  # t [s] -> (u, du) (..., 4)

MAX_STEP = 1e-3  # [s] longest RK4 step (wheel hop ~25 Hz: omega*h ~ 0.16)
MAX_STEPS = 400_000  # RK4 steps of one call (400 s at 1 ms); times the batch below
MAX_STATE_SAMPLES = 40_000_000  # steps x runs of one call (about 1 GB of inputs and states)


def flat(x) -> tuple[np.ndarray, np.ndarray]:
    """A flat track: height and slope zero."""
    x = np.asarray(x, dtype=float)
    return np.zeros_like(x), np.zeros_like(x)


def kerb(height: float, length: float, start: float, ramp: float = 0.1) -> Track:
    """A kerb on one track: ramps of ``ramp`` metres up to ``height`` [m] and down, ``length``
    [m] long in all, from ``start`` [m] on; raised-cosine ramps so the slope is continuous."""
    if not (np.isfinite(height) and length > 2 * ramp > 0):
        raise InputError("kerb(): expected a finite height and length > 2*ramp > 0 [m]")

    def track(x):
        x = np.asarray(x, dtype=float) - start
        up = np.clip(x / ramp, 0.0, 1.0)
        down = np.clip((length - x) / ramp, 0.0, 1.0)
        shape = np.minimum(0.5 - 0.5 * np.cos(np.pi * up), 0.5 - 0.5 * np.cos(np.pi * down))
        d_up = np.where((x > 0) & (x < ramp), 0.5 * np.pi / ramp * np.sin(np.pi * up), 0.0)
        d_down = np.where(
            (x > length - ramp) & (x < length), -0.5 * np.pi / ramp * np.sin(np.pi * down), 0.0
        )
        slope = np.where(x < 0.5 * length, d_up, d_down)
        return height * shape, height * slope

    return track


def step(height: float, start: float, ramp: float = 0.1) -> Track:
    """A step on one track: a raised-cosine ramp of ``ramp`` metres up to ``height`` [m] from
    ``start`` [m] on, then the raised level (the kerb of :func:`kerb` that does not come down)."""
    if not (np.isfinite(height) and np.isfinite(start) and ramp > 0):
        raise InputError("step(): expected a finite height and start and a ramp > 0 [m]")

    def track(x):
        up = np.clip((np.asarray(x, dtype=float) - start) / ramp, 0.0, 1.0)
        inside = (up > 0) & (up < 1)
        slope = np.where(inside, 0.5 * np.pi / ramp * np.sin(np.pi * up), 0.0)
        return height * (0.5 - 0.5 * np.cos(np.pi * up)), height * slope

    return track


@dataclass(frozen=True)
class Simulation:
    """A time history. Axis 0 the time (axis 1 the run of a batch); corners FL, FR, RL, RR.

    ``q`` from the static state at rest; loads are those of
    :func:`~aeroride.core.fullcar.model.generalised_forces` at the samples.
    """

    time: np.ndarray  # [s] (t,)
    q: np.ndarray  # (t, 7) coordinates from the static state at rest
    contact_load: np.ndarray  # [N] (t, 4) tyre loads
    road: np.ndarray  # [m] (t, 4) road (post) height under each tyre
    speed: float  # [m/s]
    dq: np.ndarray | None = None  # (t, 7) rates
    road_rate: np.ndarray | None = None  # [m/s] (t, 4)
    suspension_load: np.ndarray | None = None  # [N] (t, 4) increment on the static load
    aero_load: np.ndarray | None = None  # [N] (t, 2) front, rear, down positive
    static_ride_height: np.ndarray | None = None  # [m] (4,) at rest
    travel_map: np.ndarray | None = None  # (4, 7) s = T q
    body_points: np.ndarray | None = None  # (4, 7) body heights above the corners
    equilibrium: np.ndarray | None = None  # (7,) quasi-static state the run starts from

    @property
    def ride_height(self) -> np.ndarray:
        """Ride height of each corner above its post [m] (t, 4)."""
        assert self.body_points is not None, "a Simulation of run() holds its body points"
        return self.static_ride_height + self.q @ self.body_points.T - self.road

    @property
    def wheel_travel(self) -> np.ndarray:
        """Suspension travel from static at rest, bump positive [m] (t, 4)."""
        assert self.travel_map is not None, "a Simulation of run() holds its travel map"
        return self.q @ self.travel_map.T

    @property
    def tyre_deflection(self) -> np.ndarray:
        """Tyre compression from static at rest, road minus wheel [m] (t, 4)."""
        return self.road - self.q[..., 3:]

    @property
    def tyre_deflection_rate(self) -> np.ndarray:
        """Rate of the tyre compression [m/s] (t, 4)."""
        assert self.road_rate is not None and self.dq is not None
        return self.road_rate - self.dq[..., 3:]


def _wheel_road(full: FullCar, left: Track, right: Track, speed: float, t):
    x = speed * np.asarray(t, dtype=float)
    lb = full.car.wheelbase
    parts = [left(x), right(x), left(x - lb), right(x - lb)]
    height = np.stack([p[0] for p in parts], axis=-1)
    rate = speed * np.stack([p[1] for p in parts], axis=-1)
    return height, rate


def simulate(
    full: FullCar,
    speed: float,
    duration: float,
    *,
    left: Track = flat,
    right: Track = flat,
    dt: float = 1e-3,
    lift_off: bool = True,
) -> Simulation:
    """Integrate the non-linear full car over ``duration`` [s] at ``speed`` [m/s] on two tracks.

    Parameters
    ----------
    left, right : callable x -> (height [m], slope [-])
        The two tracks as functions of distance [m] (``kerb(...)``, ``step(...)``, ``flat``).
    dt : float
        Output step [s]; RK4 steps of at most ``MAX_STEP`` (1 ms) within it.
    lift_off : bool
        Tyres cannot pull (contact loads clipped at zero).
    """
    return run(
        full,
        speed,
        duration,
        lambda t: _wheel_road(full, left, right, speed, t),
        dt=dt,
        lift_off=lift_off,
    )


def aeromap_window(full: FullCar, aeromap_range="default") -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper axle ride heights [m] (2,) where the aeromap is read (clipped outside).

    ``"default"``: the half car rig's range, from the ground clearance to twice the static ride
    height of each axle (:func:`aeroride.core.rig.rhs.default_aeromap_range`: a polynomial map
    extrapolated far above the car turns downforce into lift); None: no clip; or
    ``((front lo, hi), (rear lo, hi))``.
    """
    from aeroride.core.rig.rhs import default_aeromap_range

    if aeromap_range is None:
        return np.full(2, -np.inf), np.full(2, np.inf)
    rng = default_aeromap_range(full.car) if isinstance(aeromap_range, str) else aeromap_range
    (a, b), (c, d) = rng
    return np.array([a, c], dtype=float), np.array([b, d], dtype=float)


def _kernels(compiled: bool | None):
    """The compiled kernels, or None for the interpreter (``compiled`` False, or no numba)."""
    if compiled is False:
        return None
    k = rig_fast.kernels()
    if k is None and compiled:
        raise RigError(
            "compiled=True needs numba (pip install 'aeroride[fast]'); it is not installed "
            "or AERORIDE_NO_NUMBA is set"
        )
    return k


def _sample(p, tab, const, x: np.ndarray, road: np.ndarray, kernel=None) -> np.ndarray:
    """:func:`~aeroride.core.fullcar.rig_rhs.sample_forces` at states x (n, 14) and road
    (n, 8): the forces (n, 17), compiled with ``kernel``, else in the interpreter."""
    n = x.shape[0]
    if kernel is not None:
        out = np.empty(rig_rhs.N_FORCES * n)  # every sample is written
        x, road = np.ascontiguousarray(x).ravel(), np.ascontiguousarray(road).ravel()
        kernel.loads(p, tab, const, x, road, out)
        return out.reshape(n, rig_rhs.N_FORCES)
    res = [math.nan] * (rig_rhs.N_FORCES * n)
    args = (p.tolist(), tab.tolist(), const.tolist(), x.ravel().tolist(), road.ravel().tolist())
    with np.errstate(all="ignore"):
        try:
            rig_rhs.sample_forces(*args, res)
        except (OverflowError, ZeroDivisionError):
            pass  # a state that has diverged: NaN from there on
    return np.array(res).reshape(n, rig_rhs.N_FORCES)


def make_forces(full: FullCar, speed: float, *, lift_off: bool = True, aero_fixed=None,
                roll_moment: float = 0.0, aeromap_range="default", compiled: bool | None = None):  # fmt: skip  # noqa: E501
    """The rig's right-hand side ``(q, dq, u, du) -> (Q, contact)`` of one car at one speed.

    The forces of :func:`aeroride.core.fullcar.rig_rhs.forces`, the ones the integrator steps
    (the model's :func:`~aeroride.core.fullcar.model.generalised_forces` with the options of
    :func:`run`, and the bump stops' hysteresis loops), on arrays (..., 7) and (..., 4), for
    checks and Newton's method rather than speed. ``roll_moment`` [N*m] is a constant moment
    on the roll (a rig actuator's; left side up); the aeromap's ride heights are clipped to
    ``aeromap_window(full, aeromap_range)``.
    """
    p = rig_rhs.parameters(full, lift_off=lift_off, aeromap_range=aeromap_range)
    tab = rig_rhs.table(full)
    const = rig_rhs.run_constants(full, speed, aero_fixed, roll_moment)
    kernel = _kernels(compiled)

    def forces(q, dq, u, du):
        q, dq, u, du = (np.asarray(a, dtype=float) for a in (q, dq, u, du))
        shape = np.broadcast_shapes(q.shape[:-1], dq.shape[:-1], u.shape[:-1], du.shape[:-1])
        q, dq = (np.broadcast_to(a, (*shape, 7)) for a in (q, dq))
        u, du = (np.broadcast_to(a, (*shape, 4)) for a in (u, du))
        x = np.concatenate([q, dq], axis=-1).reshape(-1, 14)
        f = _sample(p, tab, const, x, np.concatenate([u, du], axis=-1).reshape(-1, 8), kernel)
        return f[:, :7].reshape(*shape, 7), f[:, 7:11].reshape(*shape, 4)

    return forces


def rig_equilibrium(forces, q0, *, tol: float = 1e-9, max_iter: int = 30) -> np.ndarray:
    """The state where ``forces`` vanish with the posts still, by Newton's method from q0.

    The Jacobian by central differences (all seven columns in one batched call): used when held
    aero loads are not the quasi-static ones of the speed.
    """
    q = np.array(q0, dtype=float)
    zero, eye, rest = np.zeros(4), 1e-6 * np.eye(7), np.zeros((7, 7))
    for _ in range(max_iter):
        f = forces(q, np.zeros(7), zero, zero)[0]
        if np.abs(f).max() < tol * 1e3:
            return q
        plus = forces(q + eye, rest, zero, zero)[0]
        minus = forces(q - eye, rest, zero, zero)[0]
        jac = (plus - minus).T / 2e-6
        q = q - np.linalg.solve(jac, f)
    raise ConvergenceError("full-car rig: no equilibrium of the held aero loads (Newton)")


def _steps(duration: float, dt: float, batch: int, max_step: float) -> tuple[int, int, float]:
    """(output samples, steps per output, step [s]) of a run, bounded before allocation."""
    every = max(1, math.ceil(dt / max_step - 1e-9))
    n_out = math.ceil(duration / dt - 1e-9)
    n_steps = n_out * every
    if n_steps > MAX_STEPS or n_steps * batch > MAX_STATE_SAMPLES:
        raise LimitError(
            f"full-car simulation: {n_steps:,} RK4 steps x {batch} runs; the limits are "
            f"{MAX_STEPS:,} steps and {MAX_STATE_SAMPLES:,} steps x runs: use a shorter "
            "duration or fewer runs"
        )
    return n_out, every, dt / every


@dataclass(frozen=True, eq=False)
class RunSpec:
    """One run of :func:`run_many`: the car, its speed [m/s], its record [s] and its posts.

    ``wheels(t)`` returns the post heights [m] and rates [m/s] (len(t), 4) under FL, FR, RL,
    RR; ``aero_fixed`` (front, rear) [N] are loads held by actuators instead of the aeromap's,
    ``roll_moment`` [N*m] a constant roll moment.
    """

    full: FullCar
    speed: float
    duration: float
    wheels: Wheels
    lift_off: bool = True
    aero_fixed: np.ndarray | None = None
    roll_moment: float = 0.0


@dataclass(frozen=True, eq=False)
class _Prepared:
    """A run's parameters, table, constants and start (shared by runs of one car and speed)."""

    p: np.ndarray
    tab: np.ndarray
    const: np.ndarray
    q0: np.ndarray


def _prepare(spec: RunSpec) -> _Prepared:
    full, speed = spec.full, spec.speed
    p = rig_rhs.parameters(full, lift_off=spec.lift_off)
    tab = rig_rhs.table(full)
    const = rig_rhs.run_constants(full, speed, spec.aero_fixed, spec.roll_moment)
    q0 = solve_equilibrium(full, [speed])[0][0]
    if spec.aero_fixed is not None or spec.roll_moment:
        forces = make_forces(full, speed, lift_off=spec.lift_off, aero_fixed=spec.aero_fixed,
                             roll_moment=spec.roll_moment)  # fmt: skip
        q0 = rig_equilibrium(forces, q0)
    return _Prepared(p, tab, const, q0)


def _check(spec: RunSpec, dt: float, max_step: float) -> None:
    speed, duration = spec.speed, spec.duration
    if not (np.isfinite(speed) and speed > 0 and np.isfinite(duration) and duration > 0):
        raise InputError("simulate(): expected speed > 0 [m/s] and duration > 0 [s], finite")
    if not (np.isfinite(dt) and 0 < dt <= duration and np.isfinite(max_step) and max_step > 0):
        raise InputError("simulate(): expected 0 < dt <= duration and max_step > 0 [s]")


def _integrate(k, runs: list[_Prepared], roads, n_steps, h, every, parallel) -> list[np.ndarray]:
    """RK4 of each run: in the interpreter (k None), or compiled, run after run or on threads
    (``parallel``: the compiled loop releases the GIL)."""
    n_out = [n // every + 1 for n in n_steps]
    if k is None:
        out = []
        for r, road, n, m in zip(runs, roads, n_steps, n_out, strict=True):
            rows = [math.nan] * (rig_rhs.N_SAMPLE * m)
            args = (r.p.tolist(), r.tab.tolist(), r.const.tolist(), r.q0.tolist() + [0.0] * 7)
            try:
                rig_rhs.rk4_run(*args, road.ravel().tolist(), h, n, every, rows)
            except (OverflowError, ZeroDivisionError):
                pass  # diverged: the rest of the record is NaN
            out.append(np.array(rows).reshape(-1, rig_rhs.N_SAMPLE))
        return out
    out = [np.empty(rig_rhs.N_SAMPLE * m) for m in n_out]

    def one(i: int) -> None:
        r = runs[i]
        x0 = np.concatenate([r.q0, np.zeros(7)])
        road = np.ascontiguousarray(roads[i], dtype=float).ravel()
        done = k.run_one(r.p, r.tab, r.const, x0, road, h, n_steps[i], every, out[i])
        out[i][rig_rhs.N_SAMPLE * done :] = np.nan  # diverged: NaN from there on

    workers = min(len(runs), os.cpu_count() or 1) if parallel else 1
    if workers > 1:
        with ThreadPoolExecutor(max_workers=workers) as pool:
            list(pool.map(one, range(len(runs))))
    else:
        for i in range(len(runs)):
            one(i)
    return [o.reshape(-1, rig_rhs.N_SAMPLE) for o in out]


def run_many(
    specs: list[RunSpec],
    *,
    dt: float = 1e-3,
    max_step: float = MAX_STEP,
    compiled: bool | None = None,
    parallel: bool = False,
    roads: list | None = None,
) -> list[Simulation]:
    """Integrate several runs (each its own car, speed, record and posts) from their
    quasi-static states; one :class:`Simulation` per run.

    ``compiled``: the numba-compiled RK4 (:mod:`aeroride.core.fullcar.rig_fast`) or the
    interpreter, the same functions and results to rounding; default compiled when numba is
    installed, True without it a RigError. ``parallel``: compiled runs in parallel on a thread
    per core (the compiled loop releases the GIL; no numba threading layer, so forked workers
    may use it too). ``roads``: the
    posts already sampled on the half-step grid, (2 n + 1, 8) per run, in place of ``wheels``.
    """
    for spec in specs:
        _check(spec, dt, max_step)
    grids = [_steps(s.duration, dt, len(specs), max_step) for s in specs]
    every, h = grids[0][1], grids[0][2]
    k = _kernels(compiled)
    prepared: dict[tuple, _Prepared] = {}
    runs = []
    for s in specs:  # runs of one car, speed and aero share their preparation
        key = (id(s.full), s.speed, s.lift_off, id(s.aero_fixed), s.roll_moment)
        if key not in prepared:
            prepared[key] = _prepare(s)
        runs.append(prepared[key])
    n_steps = [g[0] * every for g in grids]
    if roads is None:
        roads = []
        for s, n in zip(specs, n_steps, strict=True):
            t = 0.5 * h * np.arange(2 * n + 1)
            posts = getattr(s.wheels, "posts", None)  # (len(t), 8) at once, when it can
            if posts is not None:
                roads.append(posts(t))
                continue
            u, du = (np.asarray(a, dtype=float) for a in s.wheels(t))
            roads.append(np.concatenate([u, du], axis=-1))
    states = _integrate(k, runs, roads, n_steps, h, every, parallel)
    out = []
    for s, r, x, road in zip(specs, runs, states, roads, strict=True):
        if not np.all(np.isfinite(x)):
            raise ConvergenceError(
                f"full-car simulation at {to_kph(s.speed):.0f} km/h diverged: use a shorter step"
            )
        out.append(_result(s, r, x, road[:: 2 * every], dt))
    return out


def run(
    full: FullCar,
    speed: float,
    duration: float,
    wheels: Wheels,
    *,
    dt: float = 1e-3,
    lift_off: bool = True,
    aero_fixed=None,
    roll_moment: float = 0.0,
    batch: int | None = None,
    max_step: float = MAX_STEP,
    compiled: bool | None = None,
    parallel: bool = False,
):
    """Integrate from the quasi-static state with the wheel inputs ``wheels(t)``.

    ``wheels(t)`` returns the road heights [m] and rates [m/s] under FL, FR, RL, RR (arrays
    (len(t), 4), or (len(t), batch, 4) for ``batch`` runs at once); ``aero_fixed`` (front,
    rear) [N] replaces the aeromap's loads and ``roll_moment`` [N*m] adds a constant roll moment
    (a rig's aero actuators). RK4 steps of at most ``max_step`` [s], output every ``dt``;
    ``compiled`` and ``parallel`` as :func:`run_many`. Returns a :class:`Simulation`, or a
    list of them with ``batch``.
    """
    nb = 1 if batch is None else int(batch)
    fixed = None if aero_fixed is None else np.asarray(aero_fixed, dtype=float)
    spec = RunSpec(full, float(speed), float(duration), wheels, lift_off, fixed, roll_moment)
    _check(spec, dt, max_step)
    n_out, every, h = _steps(duration, dt, nb, max_step)
    u, du = (np.asarray(a, dtype=float) for a in wheels(0.5 * h * np.arange(2 * n_out * every + 1)))
    if batch is None:
        u, du = u[:, None], du[:, None]
    road = np.concatenate([u, du], axis=-1)
    roads = [np.ascontiguousarray(road[:, j]) for j in range(nb)]
    sims = run_many([spec] * nb, dt=dt, max_step=max_step, compiled=compiled, parallel=parallel,
                    roads=roads)  # fmt: skip
    return sims if batch is not None else sims[0]


def _result(spec: RunSpec, r: _Prepared, x, road, dt) -> Simulation:
    """The time history of a run (``x``: :func:`~aeroride.core.fullcar.rig_rhs.rk4_run`'s
    samples, the states and the loads of the right-hand side it was stepped with)."""
    full = spec.full
    t_map = model.travel_map(full)
    return Simulation(
        time=dt * np.arange(x.shape[0]),
        q=x[:, :7],
        contact_load=x[:, 14:18],
        road=road[:, :4],
        speed=float(spec.speed),
        dq=x[:, 7:14],
        road_rate=road[:, 4:],
        suspension_load=x[:, 18:22],
        aero_load=x[:, 22:24],
        static_ride_height=full.static_ride_height,
        travel_map=t_map,
        body_points=model.body_points(full),
        equilibrium=r.q0,
    )
