"""A seven-post rig for the full car: four wheel posts and three aero actuators.

The car stands on four posts that move its tyres; the aero comes either from the aeromap at the
rig's speed (``aero="map"``: the ride heights feed back) or from three actuators on the sprung
mass, two over the front axle and one over the rear, that hold loads at the front and the rear
and a roll moment (``aero="loads"``, or a :class:`RigAero` with the downforce and its balance:
no feedback), as industry rigs do both (seed section 1.1). Post patterns (amplitude per post,
FL, FR, RL, RR):

- heave ``(1, 1, 1, 1)``, pitch ``(1, 1, -1, -1)``, roll ``(1, -1, 1, -1)``,
  warp ``(1, -1, -1, 1)`` (times the amplitude);
- a single post: a strike under one wheel (:func:`single_post_kerb`); the seed's kerb strike,
  one front wheel and then the same-side rear a wheelbase later (:func:`rig_run` of
  :func:`~aeroride.core.fullcar.inputs.kerb_tracks`).

:func:`stepped_sine` and :func:`sines` run a sine at each frequency (all frequencies and
patterns as one batch) and return the complex amplitude of every corner load and coordinate
(least squares on the periods after the settling time), so the rig's transfer functions are
measured as a rig measures them. :func:`rig_runs` makes runs of several cars (set-ups), speeds
and inputs together. The runs are the compiled RK4 of :mod:`aeroride.core.fullcar.rig_rhs`
when numba is installed, else the same functions in the interpreter (``compiled=``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from aeroride.core.fullcar.car import CORNERS, FullCar
from aeroride.core.fullcar.quasistatic import sweep
from aeroride.core.fullcar.simulation import MAX_STEP, RunSpec, Simulation, run, run_many
from aeroride.core.fullcar.simulation import _steps as sim_steps
from aeroride.errors import InputError

PATTERNS = {
    "heave": np.array([1.0, 1.0, 1.0, 1.0]),
    "pitch": np.array([1.0, 1.0, -1.0, -1.0]),
    "roll": np.array([1.0, -1.0, 1.0, -1.0]),
    "warp": np.array([1.0, -1.0, -1.0, 1.0]),
}
AERO_MODES = ("map", "loads")


@dataclass(frozen=True)
class RigAero:
    """The rig's aero: the aeromap (``mode="map"``) or three actuators (``mode="loads"``).

    With actuators, ``downforce`` [N] and ``balance`` [-] (front share) set the front and rear
    loads, ``roll_moment`` [N*m] (left side up positive) the difference of the two front
    actuators (a lateral load transfer); None takes the quasi-static downforce and balance of
    the aeromap at the rig's speed.
    """

    mode: str = "map"
    downforce: float | None = None  # [N]
    balance: float | None = None  # [-] front share
    roll_moment: float = 0.0  # [N*m]

    def __post_init__(self) -> None:
        if self.mode not in AERO_MODES:
            raise InputError(f'rig: aero must be "map" or "loads", got {self.mode!r}')
        for name, lo, hi in (("downforce", -math.inf, math.inf), ("balance", 0.0, 1.0)):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, int | float) and lo <= v <= hi):
                raise InputError(f"rig aero: {name} must be a finite number in [{lo}, {hi}]")
        if not math.isfinite(self.roll_moment):
            raise InputError("rig aero: roll_moment must be a finite number [N*m]")
        if self.mode == "map" and (self.downforce, self.balance, self.roll_moment) != (
            None,
            None,
            0.0,
        ):
            raise InputError('rig aero: downforce, balance and roll_moment need mode "loads"')


def rig_aero(aero) -> RigAero:
    """A :class:`RigAero` from ``"map"``, ``"loads"`` or itself."""
    if isinstance(aero, RigAero):
        return aero
    if isinstance(aero, str):
        return RigAero(mode=aero)
    raise InputError(f'rig: aero must be "map", "loads" or a RigAero, got {aero!r}')


def actuator_loads(full: FullCar, speed: float, aero) -> tuple[np.ndarray | None, float]:
    """(front, rear) loads [N] held by the actuators (None for the aeromap) and the roll moment."""
    a = rig_aero(aero)
    if a.mode == "map":
        return None, 0.0
    qs = sweep(full, [speed]).axle_downforce[0]
    total = float(qs.sum()) if a.downforce is None else float(a.downforce)
    share = float(qs[0] / qs.sum()) if a.balance is None else float(a.balance)
    if a.balance is None and a.downforce is None:
        return qs, a.roll_moment
    return np.array([share * total, (1.0 - share) * total]), a.roll_moment


def _pattern(pattern) -> np.ndarray:
    if isinstance(pattern, str):
        if pattern not in PATTERNS:
            raise InputError(f"rig: pattern {pattern!r}: expected one of {', '.join(PATTERNS)}")
        return PATTERNS[pattern]
    p = np.asarray(pattern, dtype=float)
    if p.shape != (4,) or not np.all(np.isfinite(p)):
        raise InputError("rig: a post pattern is 4 finite numbers (FL, FR, RL, RR)")
    return p


@dataclass(frozen=True)
class SteppedSine:
    """Rig transfer functions per frequency (axis 0). Complex amplitudes per unit post motion."""

    freq: np.ndarray  # [Hz] (f,)
    pattern: np.ndarray  # (4,) post amplitudes per unit input
    contact_load: np.ndarray  # [N/m] (f, 4) complex, FL, FR, RL, RR
    q: np.ndarray  # (f, 7) complex, per metre of input: z_s [m/m], phi, theta [rad/m], wheels


def _amplitude(t, y, f):
    """Complex amplitude of the f-Hz part of y (t, k): y ~ Re(Y e^{j 2 pi f t}) + const.

    Least squares by its normal equations (cos, sin and 1 over whole periods are nearly
    orthogonal: a well-conditioned 3 x 3 system)."""
    w = 2 * np.pi * f
    basis = np.stack([np.cos(w * t), np.sin(w * t), np.ones_like(t)], axis=1)
    coef = np.linalg.solve(basis.T @ basis, basis.T @ y)
    return coef[0] - 1j * coef[1]


def sines(
    full: FullCar,
    speed: float,
    patterns,
    freq,
    *,
    amplitude: float | np.ndarray = 5e-4,
    aero="map",
    periods: int = 4,
    settle: float = 1.5,
    max_step: float = MAX_STEP,
    compiled: bool | None = None,
    parallel: bool = False,
) -> dict[str, SteppedSine]:
    """Stepped sines of several post patterns at several frequencies, in one batch of runs.

    Parameters
    ----------
    patterns : mapping name -> pattern, or sequence of names
        Each pattern a name of ``PATTERNS`` or 4 post amplitudes (FL, FR, RL, RR).
    freq : array
        Frequencies [Hz], > 0.
    amplitude : float or array (f,)
        Post amplitude [m] (per frequency: ``v / (2 pi f)`` is a constant peak post velocity
        v, as a rig's sweep); small, so the answer is the tangent one unless bump stops engage.
    aero : "map", "loads" or RigAero
        The aeromap at the rig's speed, or loads held by the actuators.
    periods, settle : int, float
        At each frequency the fit takes the time after ``settle`` [s], at least ``periods``
        periods (the runs last as long as the lowest frequency needs).
    max_step : float
        Longest RK4 step [s].
    compiled, parallel : bool
        The compiled RK4 (default when numba is installed) or the interpreter; the runs on a
        thread per core (:func:`~aeroride.core.fullcar.simulation.run_many`).
    """
    named = dict(patterns) if isinstance(patterns, dict) else {p: p for p in patterns}
    pats = {name: _pattern(p) for name, p in named.items()}
    freqs = np.atleast_1d(np.asarray(freq, dtype=float))
    if not (freqs.size and np.all(np.isfinite(freqs) & (freqs > 0))):
        raise InputError("stepped_sine(): frequencies must be finite and > 0 [Hz]")
    a = np.asarray(amplitude, dtype=float)
    if not (np.all(np.isfinite(a) & (a > 0)) and a.ndim <= 1 and periods >= 1 and settle >= 0):
        raise InputError("stepped_sine(): expected amplitude > 0 [m], periods >= 1, settle >= 0")
    fixed, moment = actuator_loads(full, speed, aero)
    amps = np.broadcast_to(np.asarray(amplitude, dtype=float), freqs.shape)
    grid = np.array(list(pats.values()))  # (P, 4)
    w = 2 * np.pi * np.tile(freqs, len(pats))  # (P*F,) runs: pattern-major
    amp = np.repeat(grid, freqs.size, axis=0) * np.tile(amps, len(pats))[:, None]  # (P*F, 4)

    duration = settle + periods / freqs.min()
    dt = min(max_step, 1.0 / (20 * freqs.max()))
    spec = RunSpec(full, float(speed), float(duration), None, False, fixed, moment)  # type: ignore[arg-type]
    n_out, every, h = sim_steps(duration, dt, w.size, max_step)
    wt = np.multiply.outer(0.5 * h * np.arange(2 * n_out * every + 1), w)  # (t, runs)
    up, rate = np.sin(wt), w * np.cos(wt)  # each run's posts: its sine times its pattern
    roads = [np.concatenate([np.multiply.outer(up[:, j], amp[j]),
                             np.multiply.outer(rate[:, j], amp[j])], axis=1)
             for j in range(w.size)]  # fmt: skip
    runs = run_many([spec] * w.size, dt=dt, max_step=max_step, compiled=compiled,
                    parallel=parallel, roads=roads)  # fmt: skip
    out = {}
    for i, (name, p) in enumerate(pats.items()):
        loads, coords = [], []
        for j, f in enumerate(freqs):
            sim = runs[i * freqs.size + j]
            keep = sim.time >= settle
            # a sine input sin(wt) = Re(-j e^{jwt}): divide by -j*amplitude for the unit response
            scale = 1.0 / (-1j * amps[j])
            y = np.concatenate([sim.contact_load[keep], sim.q[keep]], axis=1)
            fit = _amplitude(sim.time[keep], y, f) * scale
            loads.append(fit[:4])
            coords.append(fit[4:])
        out[name] = SteppedSine(freqs, p, np.array(loads), np.array(coords))
    return out


def stepped_sine(full: FullCar, speed: float, pattern, freq, **kwargs) -> SteppedSine:
    """Rig transfer functions of one post pattern by stepped sines (:func:`sines`).

    ``pattern``: ``"heave"``, ``"pitch"``, ``"roll"``, ``"warp"`` or post amplitudes (FL, FR,
    RL, RR); ``speed`` [m/s] is the aero's (the posts are a rig's: no wheelbase delay).
    """
    return sines(full, speed, {"run": pattern}, freq, **kwargs)["run"]


@dataclass(frozen=True)
class RigRun:
    """One rig run: its input, the recorded time history (after the warm-up) and the
    quasi-static state it started from."""

    kind: str  # "road", "profile", "kerb", "track", ...
    input: Any  # PostInput or PatternInput (inputs.py)
    sim: Simulation
    equilibrium_contact: np.ndarray  # [N] (4,) quasi-static tyre loads
    equilibrium_ride_height: np.ndarray  # [m] (4,) quasi-static corner ride heights
    aero: RigAero

    @property
    def speed(self) -> float:
        return self.sim.speed


def _recorded(sim: Simulation, t0: float, duration: float) -> Simulation:
    """The record of ``duration`` [s] from t0: samples t0 <= t < t0 + duration (the half car
    rig's record: a periodic input's period once)."""
    dt = float(sim.time[1] - sim.time[0])
    a, b = np.searchsorted(sim.time, [t0 - 1e-9 * dt, t0 + duration - 1e-9 * dt])
    n = sim.time.shape[0]
    cut = {
        f.name: getattr(sim, f.name)[a:b]
        for f in dataclasses.fields(sim)
        if isinstance(getattr(sim, f.name), np.ndarray) and getattr(sim, f.name).shape[:1] == (n,)
    }
    cut["time"] = cut["time"] - cut["time"][0]
    return dataclasses.replace(sim, **cut)


def rig_run(
    full: FullCar,
    speed: float,
    inp,
    *,
    aero="map",
    step: float = 1e-3,
    lift_off: bool = True,
    compiled: bool | None = None,
) -> RigRun:
    """Run the car on the four posts of ``inp`` (:mod:`aeroride.core.fullcar.inputs`).

    The run starts at the quasi-static state of the speed (of the held loads with actuators),
    simulates the input's warm-up, and records ``inp.duration`` seconds, output every ``step``
    [s] (RK4 steps of at most 1 ms). ``compiled``: the numba-compiled RK4 (default when numba
    is installed) or the interpreter, the same functions (:mod:`~aeroride.core.fullcar.rig_rhs`).
    """
    return rig_runs(full, speed, [inp], aero=aero, step=step, lift_off=lift_off,
                    compiled=compiled)[0]  # fmt: skip


def _many(value, n: int, name: str) -> list:
    """``value`` as a list of n (one value for all, or a sequence of n)."""
    if not isinstance(value, list | tuple | np.ndarray):
        return [value] * n
    out = list(value)
    if len(out) != n:
        raise InputError(f"rig_runs(): {len(out)} {name} for {n} runs")
    return out


def rig_runs(
    full,
    speeds,
    inputs,
    *,
    aero="map",
    step: float = 1e-3,
    lift_off: bool = True,
    compiled: bool | None = None,
    parallel: bool = True,
) -> list[RigRun]:
    """Several rig runs: each its own car (set-up), speed and post input.

    ``full``, ``speeds`` [m/s], ``inputs`` and ``aero``: one for all or one per run (a
    sequence). The runs are those of :func:`rig_run`, integrated together: compiled, on a
    thread per core (``parallel``), else in the interpreter one after the other.
    """
    many = [x for x in (full, speeds, inputs, aero) if isinstance(x, list | tuple | np.ndarray)]
    n = max([len(x) for x in many], default=1)
    fulls, vs = _many(full, n, "cars"), _many(speeds, n, "speeds")
    inps, aeros = _many(inputs, n, "inputs"), [rig_aero(a) for a in _many(aero, n, "aero")]
    specs = []
    for f, v, inp, a in zip(fulls, vs, inps, aeros, strict=True):
        fixed, moment = actuator_loads(f, float(v), a)
        warm = float(inp.warmup)
        wheels = _shifted(inp, warm)
        specs.append(RunSpec(f, float(v), warm + float(inp.duration), wheels, lift_off, fixed,
                             moment))  # fmt: skip
    sims = run_many(specs, dt=step, compiled=compiled, parallel=parallel)
    rows = zip(fulls, inps, sims, aeros, strict=True)
    return [_rig_result(f, inp, sim, a, lift_off) for f, inp, sim, a in rows]


def _shifted(inp, warm: float):
    """The posts of ``inp`` from its warm-up on: ``wheels(t)`` of the rig's clock, with the
    input's ``posts`` (the 8 columns at once) as ``wheels.posts`` where it has them."""

    def wheels(t):
        return inp.sample(np.asarray(t, dtype=float) - warm)

    if hasattr(inp, "posts"):
        wheels.posts = lambda t: inp.posts(np.asarray(t, dtype=float) - warm)  # type: ignore[attr-defined]
    return wheels


def _rig_result(full: FullCar, inp, sim: Simulation, a: RigAero, lift_off: bool) -> RigRun:
    """The :class:`RigRun` of a run: its record after the warm-up and its quasi-static state."""
    from aeroride.core.fullcar import model

    assert sim.equilibrium is not None, "a Simulation of run_many() holds its start"
    zero = np.zeros((1, 4))
    eq = sim.equilibrium[None, :]
    _, fc0 = model.generalised_forces(full, sim.speed, eq, 0 * eq, zero, zero,
                                      lift_off=lift_off)  # fmt: skip
    h0 = full.static_ride_height + sim.equilibrium @ model.body_points(full).T
    rec = _recorded(sim, float(inp.warmup), float(inp.duration))
    return RigRun(inp.kind, inp, rec, fc0[0], h0, a)


def single_post_kerb(
    full: FullCar,
    speed: float,
    corner: int,
    *,
    height: float = 0.02,
    rise: float = 0.02,
    hold: float = 0.03,
    duration: float = 0.6,
    aero="map",
    dt: float = 5e-4,
    compiled: bool | None = None,
) -> Simulation:
    """One post strikes one wheel: a raised-cosine rise to ``height`` [m] in ``rise`` [s],
    held ``hold`` [s], and back; the other three posts stay still."""
    if corner not in range(4):
        raise InputError(f"single_post_kerb(): corner 0-3 ({', '.join(CORNERS)}), got {corner}")
    fixed, moment = actuator_loads(full, speed, aero)
    t0 = 0.1
    sel = np.eye(4)[corner]

    def wheels(t):
        t = np.asarray(t, dtype=float)[..., None] - t0
        up = np.clip(t / rise, 0, 1)
        down = np.clip((2 * rise + hold - t) / rise, 0, 1)
        shape = np.minimum(0.5 - 0.5 * np.cos(np.pi * up), 0.5 - 0.5 * np.cos(np.pi * down))
        rate_up = np.where((t > 0) & (t < rise), 0.5 * np.pi / rise * np.sin(np.pi * up), 0.0)
        in_down = (t > rise + hold) & (t < 2 * rise + hold)
        rate_down = np.where(in_down, -0.5 * np.pi / rise * np.sin(np.pi * down), 0.0)
        return height * shape * sel, height * (rate_up + rate_down) * sel

    return run(full, speed, duration, wheels, dt=dt, lift_off=True, aero_fixed=fixed,
               roll_moment=moment, compiled=compiled)  # fmt: skip


def linear_sines(full: FullCar, speed: float, patterns, freq, *, aero="map") -> dict:
    """The linear model's answer to the rig's post patterns (:func:`sines` without time domain).

    ``q = (-w^2 M + jw C + K)^-1 (B0 + jw B1) p`` of the linearisation at ``speed``
    (:func:`~aeroride.core.fullcar.linearise`), with the aero stiffness and damping left out
    when actuators hold the loads; the contact loads ``k_t (p - z) + c_t jw (p - z)``.
    """
    from aeroride.core.fullcar.linear import linearise

    lin = linearise(sweep(full, [speed]))
    k, c = lin.K[0], lin.C[0]
    if rig_aero(aero).mode == "loads":
        k, c = k - lin.K_aero[0], c - lin.C_aero[0]
    freqs = np.atleast_1d(np.asarray(freq, dtype=float))
    jw = 2j * np.pi * freqs[:, None, None]
    z = jw**2 * lin.M[0] + jw * c + k
    out = {}
    named = dict(patterns) if isinstance(patterns, dict) else {p: p for p in patterns}
    for name, pat in named.items():
        p = _pattern(pat)
        rhs = (lin.B0[0] + jw * lin.B1[0]) @ p
        q = np.linalg.solve(z, rhs[..., None])[..., 0]
        rel = p - q[:, 3:]
        load = full.tyre_rate * rel + full.tyre_damping * jw[:, :, 0] * rel
        out[name] = SteppedSine(freqs, p, load, q)
    return out
