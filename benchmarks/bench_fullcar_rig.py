"""Speed of the full car's seven-post rig: compiled (numba) against the interpreter, same run.

    python benchmarks/bench_fullcar_rig.py [--quick]

1. Compile and cache: the first compiled run in a fresh process with an empty numba cache
   (compile time), then in a second fresh process (load from the cache).
2. One run: the F3 full car (f3_full.toml) at 200 km/h on a two-track ISO 8608 class C road
   (isotropic coherency), 60 s recorded after 3 s of warm-up, RK4 at 1 ms, output at 1 kHz:
   the RK4 alone (posts sampled beforehand; wall and CPU time) and the whole ``rig_run``,
   compiled and in the interpreter, in rig-seconds per wall-second, and their ratio (goal:
   >= 1 000 rig-s per wall-second compiled).
   Then the whole ``rig_run`` with the road synthesis of before (:class:`bench_rig.OldSampling`:
   eight FFTs and four grid checks) against today's (one batch of inverse FFTs per track),
   interleaved in this process, best of N on the CPU clock, and the synthesis alone.
3. Batches: the rig test's stepped sines (four patterns at twelve frequencies, one batch of 48
   runs) and eight set-ups (front spring rates 80-120 %) on the road, ``rig_runs`` one run after
   the other and on a thread per core.

Both routes run the same functions (``aeroride.core.fullcar.rig_rhs``); their states are
compared. Timings are the best of several repeats after the first compile; the load average is
printed, since the machine may be shared.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

import aeroride as ar
from aeroride.core.fullcar import rig_fast, with_corner
from aeroride.core.fullcar import simulation as sim
from aeroride.core.fullcar.inputs import road_tracks
from aeroride.core.fullcar.rig import rig_run, rig_runs, sines
from aeroride.core.fullcar.rig_indexes import DEFAULT_SINE_FREQ, SINE_PATTERNS
from aeroride.io.fullcar import load_full_car

GOAL = 1000.0  # [rig-s per wall-s] one 60 s run at 1 kHz, compiled
V = 200 / 3.6

_CHILD = """
import time
t0 = time.perf_counter()
from aeroride.core.fullcar import rig_fast
from aeroride.core.fullcar.inputs import kerb_tracks
from aeroride.core.fullcar.rig import rig_run
from aeroride.io.fullcar import load_full_car
full = load_full_car()
inp = kerb_tracks(full, 50.0, settle=0.01)
t1 = time.perf_counter()
rig_fast.kernels()
rig_run(full, 50.0, inp, compiled=True)
print(t1 - t0, time.perf_counter() - t1)
"""


def compile_times() -> list[list[float]]:
    """[imports and car, first compiled run] [s] in a fresh process with an empty numba cache,
    then in a second fresh process that loads the cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        cmd = [sys.executable, "-c", _CHILD]
        runs = [subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)]
        runs.append(subprocess.run(cmd, env=env, capture_output=True, text=True, check=True))
        return [[float(v) for v in r.stdout.split()] for r in runs]


def _best(fn, repeat: int):
    """(best wall time [s], result, best CPU time of this process [s]) over repeats."""
    best, cpu, out = np.inf, np.inf, None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        best = min(best, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    return best, out, cpu


def _prepared(full, inp):
    """The run's spec, preparation and posts on the half-step grid, as ``rig_run`` forms them."""
    warm = inp.warmup
    spec = sim.RunSpec(full, V, warm + inp.duration, lambda t: inp.sample(t - warm))
    n_out, every, h = sim._steps(spec.duration, 1e-3, 1, sim.MAX_STEP)
    u, du = spec.wheels(0.5 * h * np.arange(2 * n_out * every + 1))
    return sim._prepare(spec), np.concatenate([u, du], axis=1), n_out * every, h


def one_run(full, duration: float, repeat: int) -> None:
    inp = road_tracks(full, ar.iso8608("C"), V, duration=duration, seed=1)
    prep, road, n, h = _prepared(full, inp)
    rig_s = n * h  # warm-up included
    print(f"one run: {duration:.0f} s recorded (+{inp.warmup:.0f} s warm-up), 1 ms step, 1 kHz")
    k = rig_fast.kernels()
    kernel = {
        "compiled": _best(lambda: sim._integrate(k, [prep], [road], [n], h, 1, False), repeat),
        "interpreter": _best(lambda: sim._integrate(None, [prep], [road], [n], h, 1, False), 1),
    }
    whole = {
        "compiled": _best(lambda: rig_run(full, V, inp, compiled=True), repeat),
        "interpreter": _best(lambda: rig_run(full, V, inp, compiled=False), 1),
    }
    for name, (w, _, cpu) in kernel.items():
        ww, _, wc = whole[name]
        print(
            f"  {name:11s} RK4 {w:7.3f} s -> {rig_s / w:6.0f} rig-s/wall-s ({rig_s / cpu:5.0f} "
            f"per CPU-s); whole rig_run() {ww:6.3f} s -> {rig_s / ww:5.0f} rig-s/wall-s "
            f"({rig_s / wc:5.0f} per CPU-s)"
        )
    ratio = kernel["interpreter"][0] / kernel["compiled"][0]
    a, b = kernel["compiled"][1][0], kernel["interpreter"][1][0]
    diff = np.abs(a - b).max() / np.abs(b).max()
    print(
        f"  ratio compiled / interpreter: RK4 {ratio:.0f}x, whole call "
        f"{whole['interpreter'][0] / whole['compiled'][0]:.0f}x; largest difference of the "
        f"states and loads {diff:.1e} of the largest value"
    )
    for what, (w, _, cpu) in (("RK4", kernel["compiled"]), ("whole run", whole["compiled"])):
        ok = "met" if rig_s / w >= GOAL else f"not met on the wall clock at load {load():.1f}"
        print(f"  goal >= {GOAL:.0f} rig-s/wall-s, {what}: {ok} ({rig_s / w:.0f} per wall-s, "
              f"{rig_s / cpu:.0f} per CPU-s)")  # fmt: skip


def new_vs_old(full, duration: float, repeat: int) -> None:
    """The whole rig_run with the old road synthesis against the new, interleaved (CPU clock)."""
    from bench_rig import interleaved, old_sampling

    inp = road_tracks(full, ar.iso8608("C"), V, duration=duration, seed=1)
    old = dataclasses.replace(inp, left=old_sampling(inp.left), right=old_sampling(inp.right))
    n_out, every, h = sim._steps(inp.warmup + inp.duration, 1e-3, 1, sim.MAX_STEP)
    t = 0.5 * h * np.arange(2 * n_out * every + 1) - inp.warmup
    a, b = inp.posts(t), old.posts(t)
    diff = (np.abs(a - b).max(axis=0) / np.abs(b).max(axis=0)).max()
    ra, rb = rig_run(full, V, inp), rig_run(full, V, old)
    same = np.abs(ra.sim.q - rb.sim.q).max() / np.abs(rb.sim.q).max()
    rig_s = n_out * every * h
    fns = {
        "posts new": lambda: inp.posts(t),
        "posts old": lambda: old.posts(t),
        "whole rig_run() new": lambda: rig_run(full, V, inp),
        "whole rig_run() old": lambda: rig_run(full, V, old),
    }
    res = interleaved(fns, repeat)
    print(f"  new road synthesis against the old, interleaved, best of {repeat} (load "
          f"{load():.2f}):")  # fmt: skip
    for name, (w, cpu) in res.items():
        print(f"    {name:20s} {1e3 * w:7.2f} ms wall {1e3 * cpu:7.2f} ms CPU -> "
              f"{rig_s / w:6.0f} rig-s/wall-s {rig_s / cpu:6.0f} per CPU-s")  # fmt: skip
    for what in ("posts", "whole rig_run()"):
        print(f"    {what}: old / new CPU time "
              f"{res[f'{what} old'][1] / res[f'{what} new'][1]:.2f}x")  # fmt: skip
    print(f"    posts new - old: {diff:.1e} of the largest value per post; states of the two "
          f"runs {same:.1e} of the largest")  # fmt: skip


def load() -> float:
    return os.getloadavg()[0]


def batches(full, n_setups: int, duration: float) -> None:
    freq = np.asarray(DEFAULT_SINE_FREQ)
    amp = 0.1 / (2 * np.pi * freq)  # the rig test's sweep: 0.1 m/s peak post velocity
    print(f"stepped sines: {len(SINE_PATTERNS)} patterns x {freq.size} frequencies, one batch")
    rig_s = len(SINE_PATTERNS) * freq.size * (1.5 + 4 / freq.min())  # settle + 4 periods
    for name, par in (("one after the other", False), ("threads", True)):
        w, _, cpu = _best(lambda q=par: sines(full, V, SINE_PATTERNS, freq, amplitude=amp,
                                               parallel=q), 2)  # fmt: skip
        print(f"  {name:20s} {w:6.3f} s wall ({cpu:6.3f} s CPU) -> {rig_s / w:6.0f} rig-s/wall-s")
    setups = [with_corner(full, 0, rate=s * full.corners[0][0].rate)
              for s in np.linspace(0.8, 1.2, n_setups)]  # fmt: skip
    inp = road_tracks(full, ar.iso8608("C"), V, duration=duration, seed=2)
    total = n_setups * (inp.warmup + inp.duration)
    print(f"set-ups: {n_setups} front-left spring rates on the road, {duration:.0f} s each")
    rates = {}
    for name, par in (("one after the other", False), ("threads", True)):
        w, _, cpu = _best(lambda q=par: rig_runs(setups, V, inp, parallel=q), 2)
        rates[name] = total / w
        print(f"  {name:20s} {w:6.3f} s wall ({cpu:6.3f} s CPU) -> {total / w:6.0f} rig-s/wall-s")
    print(f"  threads / one after the other: {rates['threads'] / rates['one after the other']:.2f}x"
          f" on {os.cpu_count()} cores")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="10 s run, fewer set-ups")
    args = ap.parse_args()
    if not rig_fast.available():
        sys.exit("numba is not installed (pip install 'aeroride[fast]'): nothing to compare")
    print(f"aeroride full-car rig benchmark; load average {os.getloadavg()[0]:.2f} "
          f"on {os.cpu_count()} cores")  # fmt: skip
    (imp0, first), (imp1, cached) = compile_times()
    print(f"compile: first compiled run {first:.2f} s in a fresh process (empty cache), "
          f"{cached:.2f} s from the cache (imports and car {imp0:.2f} / {imp1:.2f} s)")  # fmt: skip
    full = load_full_car()
    rig_run(full, V, road_tracks(full, ar.iso8608("C"), V, duration=0.1, warmup=0.0))  # compile
    one_run(full, 10.0 if args.quick else 60.0, 3 if args.quick else 7)
    new_vs_old(full, 10.0 if args.quick else 60.0, 5 if args.quick else 9)
    batches(full, 4 if args.quick else 8, 5.0 if args.quick else 20.0)
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
