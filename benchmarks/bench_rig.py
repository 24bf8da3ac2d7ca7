"""Speed of the virtual seven-post rig: compiled (numba) against the interpreter, same run.

    python benchmarks/bench_rig.py [--quick] [--solve-ivp]

1. Compile and cache: the first call of the compiled RK4 in a fresh process with an empty numba
   cache (compile time), then in a second fresh process (load from the cache).
2. One run: the example F3 at 200 km/h on ISO 8608 class C, 60 s of rig time, RK4 at 1 ms,
   output at 1 kHz: the RK4 alone (input sampled beforehand; wall and CPU time) and the whole
   ``simulate`` call, compiled and in the
   interpreter, in rig-seconds per wall-second, and their ratio (goal: >= 2 000 compiled).
   Then the new route against the old one in the same process, interleaved, best of N on the
   CPU clock: the road synthesis (one batch of inverse FFTs against eight FFTs and four grid
   checks, :class:`OldSampling`), the compiled RK4 and loads without reference counting
   against the same functions compiled with it, and the whole ``simulate`` call of both.
3. A batch: N runs of the road at speeds 100-230 km/h (own seeds), whole ``simulate_batch``
   calls: compiled run after run, compiled in parallel over the runs (``parallel=True``,
   ``prange``), and the interpreter.

4. ``--solve-ivp``: scipy.integrate.solve_ivp (RK45, DOP853, LSODA) on the same right-hand side
   (the road as a cubic spline of the same samples) over 10 s, with the difference of the
   contact-load RMS to the RK4 run.

Both paths run the same functions (``aeroride.core.rig.rhs``); the states are compared.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass, fields

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

import aeroride as ar
from aeroride.core import rig
from aeroride.core.model import equations_of_motion
from aeroride.core.rig import fast, rhs
from aeroride.core.rig import simulation as sim
from aeroride.core.rig.inputs import HarmonicInput, _fade
from aeroride.core.rig.rhs import make_rhs, run_constants
from aeroride.errors import AeroRideWarning

_CHILD = """
import time
t0 = time.perf_counter()
import numpy as np, numba
from aeroride.core.rig import fast, rhs
from aeroride.core.rig.rhs import N_PARAMETERS
t1 = time.perf_counter()
k = fast.kernels()
z = np.zeros(3); z6 = np.zeros(6); x = np.zeros(8); out = np.zeros(16)
p = (0.0,) * 15 + (1.0,) * 4 + (0.0,) * (N_PARAMETERS - 19)
k.run_one(p, np.zeros(0), np.zeros(4), x, z, z, z, z, 1e-3, 1, 1, out)
t2 = time.perf_counter()
k.run_many(p, np.zeros(0), np.zeros((2, 4)), np.zeros((2, 8)), z6, z6, z6, z6,
           np.array([0, 3]), np.array([1, 1]), 1e-3, 1, np.zeros(32), np.array([0, 16]),
           np.zeros(2, dtype=np.int64))
print(t1 - t0, t2 - t1, time.perf_counter() - t2)
"""


def compile_times() -> list[list[float]]:
    """[imports, single-run kernel, batch kernel] [s] in a fresh process with an empty numba
    cache, then in a second fresh process that loads the cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        run = [sys.executable, "-c", _CHILD]
        return [
            [
                float(v)
                for v in subprocess.run(
                    run, env=env, capture_output=True, text=True, check=True
                ).stdout.split()
            ]
            for _ in range(2)
        ]


def _best(fn, repeat: int):
    """(best wall time [s], result, best CPU time of this process [s]) over repeats."""
    best, cpu, out = np.inf, np.inf, None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        best = min(best, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    return best, out, cpu


def _old_periodic(inp: HarmonicInput, t: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """The road synthesis before this route (a reference copy): per signal a grid check and one
    inverse FFT of one period, phase-shifted to t[0] and tiled (else a periodic spline)."""
    kmax = int(inp.k.max())
    dt = np.diff(t)
    if t.size > 2 and np.allclose(dt, dt[0], rtol=1e-9, atol=0.0):
        m_float = inp.period / dt[0]
        m = round(m_float)
        if abs(m_float - m) < 1e-6 and m > 2 * kmax:
            c = coef * np.exp(1j * 2 * np.pi * inp.k * t[0] / inp.period)
            spec = np.zeros(m // 2 + 1, dtype=complex)
            np.add.at(spec, inp.k.astype(int), c)
            return np.resize(np.fft.irfft(spec, n=m) * (0.5 * m), t.size)
    return inp._periodic(t, coef)


@dataclass(frozen=True, eq=False)
class OldSampling(HarmonicInput):
    """A :class:`HarmonicInput` sampled as before: each axle's heights and rates by their own
    grid check and inverse FFT (eight FFTs and four checks for the full car's two tracks)."""

    def sample(self, t):
        t = np.asarray(t, dtype=float)
        w_rad = 2 * np.pi * self.k / self.period
        t0, t1 = -self.warmup, -0.5 * self.warmup
        out_u, out_du = np.empty((t.size, 2)), np.empty((t.size, 2))
        for i, shift in enumerate((0.0, self.delay)):
            c = self.coef if self.contact_gain is None else self.coef * self.contact_gain[:, i]
            c = c * np.exp(-1j * w_rad * shift) if shift else c
            u, du = _old_periodic(self, t, c), _old_periodic(self, t, 1j * w_rad * c)
            w, dw = _fade(t - shift, t0, t1)
            out_u[:, i], out_du[:, i] = w * u, w * du + dw * u
        return out_u, out_du


def old_sampling(inp: HarmonicInput) -> OldSampling:
    """The same input with the old sampling."""
    return OldSampling(**{f.name: getattr(inp, f.name) for f in fields(HarmonicInput)})


def counted_kernels(k: fast.Kernels) -> fast.Kernels:
    """The single-run kernels compiled as before, with numba's reference counting (not cached:
    numba's cache does not tell the options apart)."""
    import numba

    opts = {"nogil": True}
    return fast.Kernels(
        run_one=numba.njit(**opts)(rhs.rk4_run),
        run_many=k.run_many,
        loads=numba.njit(**opts)(rhs.sample_loads),
    )


def interleaved(fns: dict, repeat: int) -> dict:
    """{name: (best wall [s], best CPU [s])}: the functions called in turn, best of repeats."""
    best = {name: [np.inf, np.inf] for name in fns}
    for _ in range(repeat):
        for name, fn in fns.items():
            t0, c0 = time.perf_counter(), time.process_time()
            fn()
            b = best[name]
            b[0], b[1] = min(b[0], time.perf_counter() - t0), min(b[1], time.process_time() - c0)
    return {name: tuple(b) for name, b in best.items()}


def one_run(car, v: float, duration: float, repeat: int) -> None:
    inp = rig.road_input(ar.iso8608("C"), v, car.wheelbase, duration=duration, seed=1)
    x0 = rig.equilibrium_state(car, v)[None]
    opts = rig.RigOptions()
    n_warm, n = sim._steps(inp, opts.step, 1)
    samples = [inp.sample(sim._half_grid(n_warm, n, opts.step))]
    p, bump = rhs.car_parameters(car, opts), rhs.rig_table(car)
    consts = rhs.run_constants(car, np.array([v]), opts, x0).table()
    args = (p, bump, consts, x0, samples, [n], opts.step, 1)
    k = fast.kernels()
    rig_s = n * opts.step  # warm-up included
    print(f"one run: {duration:.0f} s recorded (+{inp.warmup:.0f} s warm-up), 1 ms step, 1 kHz")
    kernel = {
        "compiled": _best(lambda: sim._integrate_compiled(k, *args), repeat),
        "interpreter": _best(lambda: sim._integrate_python(*args), 1),
    }
    whole = {
        "compiled": _best(lambda: rig.simulate(car, v, inp, compiled=True), repeat)[::2],
        "interpreter": _best(lambda: rig.simulate(car, v, inp, compiled=False), 1)[::2],
    }
    for name, (w, _, cpu) in kernel.items():
        ww, wc = whole[name]  # rig-s with the warm-up, as the RK4's
        print(
            f"  {name:11s} RK4 {w:7.3f} s -> {rig_s / w:7.0f} rig-s/wall-s ({rig_s / cpu:5.0f} "
            f"per CPU-s); whole simulate() {ww:6.3f} s -> {rig_s / ww:6.0f} rig-s/wall-s "
            f"({rig_s / wc:5.0f} per CPU-s)"
        )
    ratio = kernel["interpreter"][0] / kernel["compiled"][0]
    diff = np.abs(kernel["compiled"][1][0] - kernel["interpreter"][1][0]).max()
    rate = rig_s / kernel["compiled"][0]
    print(
        f"  ratio compiled / interpreter: RK4 {ratio:.0f}x, whole call "
        f"{whole['interpreter'][0] / whole['compiled'][0]:.0f}x; largest state difference "
        f"{diff:.1e}"
    )
    print(f"  goal >= 2000 rig-s/wall-s for the RK4: {'met' if rate >= 2000 else 'NOT met'}")
    new_vs_old(car, v, inp, samples, args, rig_s, repeat)


def new_vs_old(car, v, inp, samples, args, rig_s, repeat: int) -> None:
    """The new route against the old one, interleaved in this process (CPU clock)."""
    old_inp = old_sampling(inp)
    n_warm, n = sim._steps(inp, 1e-3, 1)
    t = sim._half_grid(n_warm, n, 1e-3)
    (u_new, du_new), (u_old, du_old) = inp.sample(t), old_inp.sample(t)
    scale = np.abs(u_old).max(), np.abs(du_old).max()
    diff = max(np.abs(u_new - u_old).max() / scale[0], np.abs(du_new - du_old).max() / scale[1])
    k = fast.kernels()
    counted = counted_kernels(k)
    sim._integrate_compiled(counted, *args)  # compile
    same = np.array_equal(sim._integrate_compiled(counted, *args)[0],
                          sim._integrate_compiled(k, *args)[0], equal_nan=True)  # fmt: skip

    def whole_old():
        fast._CACHE["k"] = counted
        try:
            return rig.simulate(car, v, old_inp)
        finally:
            fast._CACHE["k"] = k

    fns = {
        "synthesis new": lambda: inp.sample(t),
        "synthesis old": lambda: old_inp.sample(t),
        "RK4 new (no ref. counts)": lambda: sim._integrate_compiled(k, *args),
        "RK4 old (ref. counts)": lambda: sim._integrate_compiled(counted, *args),
        "whole simulate() new": lambda: rig.simulate(car, v, inp),
        "whole simulate() old": whole_old,
    }
    res = interleaved(fns, repeat)
    print(f"  new route against the old one, interleaved, best of {repeat} (load "
          f"{os.getloadavg()[0]:.2f}):")  # fmt: skip
    for name, (w, cpu) in res.items():
        print(f"    {name:26s} {1e3 * w:7.2f} ms wall {1e3 * cpu:7.2f} ms CPU -> "
              f"{rig_s / w:6.0f} rig-s/wall-s {rig_s / cpu:6.0f} per CPU-s")  # fmt: skip
    pairs = (("synthesis", "synthesis"), ("RK4", "RK4"), ("whole simulate()", "whole simulate()"))
    for what, key in pairs:
        a, b = (
            next(v for n, v in res.items() if n.startswith(f"{key} {w}")) for w in ("new", "old")
        )
        print(f"    {what}: old / new CPU time {b[1] / a[1]:.2f}x")
    print(f"    synthesis new - old: {diff:.1e} of the largest value; RK4 states without and "
          f"with reference counts {'bit-identical' if same else 'DIFFERENT'}")  # fmt: skip


def batch(car, n: int, duration: float) -> None:
    speeds = np.linspace(100, 230, n) / 3.6
    inputs = [
        rig.road_input(ar.iso8608("C"), s, car.wheelbase, duration=duration, seed=i)
        for i, s in enumerate(speeds)
    ]
    total = sum(sim._steps(i, 1e-3, 1)[1] for i in inputs) * 1e-3
    print(f"batch: {n} runs of {duration:.0f} s (+3 s warm-up each), speeds 100-230 km/h")
    rates = {}
    paths = (
        ("compiled", True, False),
        ("compiled, prange", True, True),
        ("interpreter", False, False),
    )
    for name, comp, par in paths:
        run = lambda c=comp, q=par: rig.simulate_batch(car, speeds, inputs, compiled=c, parallel=q)  # noqa: E731
        w, _, cpu = _best(run, 2 if comp else 1)
        rates[name] = total / w
        print(f"  {name:16s} {w:7.3f} s wall ({cpu:6.3f} s CPU) -> {total / w:6.0f} rig-s/wall-s")
    print(
        f"  ratio compiled / interpreter: {rates['compiled'] / rates['interpreter']:.0f}x; "
        f"prange / one after the other: {rates['compiled, prange'] / rates['compiled']:.2f}x"
    )


def versus_solve_ivp(car, v, duration, reference):
    inp = rig.road_input(ar.iso8608("C"), v, car.wheelbase, duration=60.0, seed=1)
    n_warm, n_steps = sim._steps(inp, 1e-3, 1)
    t_half = sim._half_grid(n_warm, n_steps, 1e-3)
    u, du = inp.sample(t_half)
    su = CubicSpline(t_half, u)
    sdu = CubicSpline(t_half, du)
    x0 = rig.equilibrium_state(car, v)
    opts = rig.RigOptions()
    rhs = make_rhs(
        car, run_constants(car, np.array([v]), opts, x0[None]).single(), opts, vector=False
    )

    def f(t, x):
        uf, ur = su(t)
        duf, dur = sdu(t)
        acc = rhs(*x, uf, ur, duf, dur)
        return [x[4], x[5], x[6], x[7], *acc]

    # warm up as the rig does, then integrate `duration` seconds of the record
    t0 = -inp.warmup
    t_eval = np.arange(0.0, duration, 1e-3)
    ref = reference.contact[reference.time < duration]
    ref_rms = ref.std(axis=0)
    print(f"solve_ivp on {duration:.0f} s (+{inp.warmup:.0f} s warm-up), same right-hand side:")
    for method, kw in (
        ("RK45", dict(rtol=1e-6, atol=1e-9)),
        ("DOP853", dict(rtol=1e-6, atol=1e-9)),
        ("LSODA", dict(rtol=1e-6, atol=1e-9)),
    ):
        t_start = time.perf_counter()
        sol = solve_ivp(f, (t0, duration), x0, method=method, t_eval=t_eval, **kw)
        wall = time.perf_counter() - t_start
        x = sol.y.T
        road = su(t_eval)
        droad = sdu(t_eval)
        fc = equations_of_motion(car, v, x[:, :4], x[:, 4:], road, droad, lift_off=True)[1]
        diff = np.abs(fc.std(axis=0) / ref_rms - 1).max()
        print(
            f"  {method:7s} {wall:6.2f} s wall  -> {(duration + inp.warmup) / wall:6.2f} "
            f"rig-s per wall-s, {sol.nfev} evaluations, contact RMS vs RK4 1 ms: {diff:.1e}"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="10 s run, smaller batch")
    ap.add_argument("--solve-ivp", action="store_true", help="also scipy's solve_ivp, 10 s")
    args = ap.parse_args()
    warnings.simplefilter("ignore", AeroRideWarning)  # the aeromap range, run after run
    if not fast.available():
        sys.exit("numba is not installed (pip install 'aeroride[fast]'): nothing to compare")
    (i1, c1, b1), (i2, c2, b2) = compile_times()
    print(
        "compile, fresh processes: imports (numpy, numba, aeroride.core.rig) | one-run kernel "
        "| batch kernel (parallel)"
    )
    print(f"  empty numba cache: {i1:5.2f} s | compile {c1:5.2f} s | compile {b1:5.2f} s")
    print(f"  second process   : {i2:5.2f} s | load    {c2:5.2f} s | load    {b2:5.2f} s")
    car = ar.load_car()
    rig.simulate(car, 50.0, rig.ZeroInput(duration=0.01))  # compile / load this process's kernels
    rig.simulate_batch(car, [50.0, 60.0], rig.ZeroInput(duration=0.01), parallel=True)
    one_run(car, 200 / 3.6, 10.0 if args.quick else 60.0, 9)
    batch(car, 4 if args.quick else 16, 5.0 if args.quick else 10.0)
    if args.solve_ivp:
        v = 200 / 3.6
        inp = rig.road_input(ar.iso8608("C"), v, car.wheelbase, duration=60.0, seed=1)
        versus_solve_ivp(car, v, 10.0, rig.simulate(car, v, inp))


if __name__ == "__main__":
    main()
