"""Benchmark: the vectorised analysis of the example car against a python-control loop.

Run with ``python benchmarks/bench_analysis.py`` (needs the test extras: python-control).

The vectorised path is ``aeroride.analyze`` (quasi-static sweep, linearisation, contact-load
response with its grid-convergence search, RHPI) at the seed's 47 speeds (0-230 km/h, 5 km/h).
The alternative is what one would write by hand: the same sweep and linearisation, then a
Python loop over the speeds calling python-control's ``frequency_response`` of each
``LinearModel.to_control(i)`` on the converged frequency grid that ``response`` picked, the
delay ``exp(-j w tau)`` applied to the rear input, and Simpson's rule over the band, as
``response`` does. The loop is given the converged grid for free (no grid search), which
favours it. The two are timed in paired rounds (the loop once, then the analysis best of 20)
and the speed-up is the median of the rounds' ratios: other processes load this machine, and a
ratio within one round compares the same state of it (``time.perf_counter``). The load average
is printed before and after: the absolute times (goal: under 3 ms on a quiet machine) move with
it, the ratio much less.

Also timed: the dynamic ride-height statistics of the analysis (``AnalysisResult.ride_height``,
computed on first use: the JSON output and the warnings ask for them) by the fused kernel and by
the numpy chain it replaces.
"""

from __future__ import annotations

import os
import statistics
import time
import tracemalloc

import control
import numpy as np
from _timing import best_of
from scipy.integrate import simpson

import aeroride as ar
from aeroride.core import clearance
from aeroride.core._kernel import backend_in_use
from aeroride.core.conventions import to_kph
from aeroride.core.response import delayed_sum, frf, frf_direct, simpson_weights
from aeroride.errors import LimitError

TARGET_SPEEDUP = 200.0  # the fused kernel's goal against the python-control loop
TARGET_MS = 3.0  # [ms] the full analysis on a quiet machine
ROUNDS = 5  # paired rounds of loop and analysis


def load() -> str:
    """The 1-minute load average of this machine (2 cores), for the record."""
    try:
        return f"{os.getloadavg()[0]:.2f}"
    except OSError:
        return "n/a"


def loop_rms(lin, road, freq) -> np.ndarray:
    """Contact-load RMS per speed by a Python loop over python-control frequency responses."""
    omega = 2 * np.pi * freq
    g = road.temporal_psd(freq, lin.speed)  # (n, f)
    rms = np.zeros((lin.speed.size, 2))
    for i in range(lin.speed.size):
        h_io = control.frequency_response(lin.to_control(i), omega).complex  # (2 out, 2 in, f)
        delay = np.exp(-1j * omega * lin.tau[i]) if np.isfinite(lin.tau[i]) else 0.0
        h = h_io[:, 0, :] + h_io[:, 1, :] * delay  # (2 out, f)
        rms[i] = np.sqrt(simpson(np.abs(h) ** 2 * g[i], x=freq, axis=1))
    return rms


def vector_rms(lin, road, freq) -> np.ndarray:
    """The same RMS, vectorised over speeds and frequencies (what ``response`` does per grid)."""
    h = delayed_sum(frf(lin, freq), freq, lin.tau)
    psd = np.abs(h) ** 2 * road.temporal_psd(freq, lin.speed)[:, :, None]
    return np.sqrt(simpson(psd, x=freq, axis=1))


def ride_heights(res) -> None:
    """The ride-height statistics by the fused kernel against the numpy chain, same sums."""
    resp = res.response
    lin, freq = resp.linear, resp.freq
    road, lengths = clearance._tyre_filter(lin, resp.road)
    w = simpson_weights(freq)[None, :]
    fused = clearance._variance_sums(lin, road, freq, w, lengths)
    chain = clearance._chain_sums(lin, road, freq, w, lengths)
    rel = np.abs(fused - chain).max() / np.abs(chain).max()
    t_fused = best_of(lambda: clearance.ride_height_statistics(res), repeats=20)
    t_chain = best_of(lambda: clearance._chain_sums(lin, road, freq, w, lengths), repeats=5)
    print(
        f"  ride-height statistics          : {t_fused * 1e3:9.2f} ms (numpy chain's sums "
        f"{t_chain * 1e3:.2f} ms, {t_chain / t_fused:.1f} x; max relative difference {rel:.1e})"
    )


def main() -> None:
    car = ar.load_car()
    road = ar.default_road()  # ISO 8608 class C, the seed's
    speeds = ar.default_speeds()  # 0-230 km/h in 5 km/h steps
    res = ar.analyze(car, road=road, speeds=speeds)  # warm-up (imports, caches)
    lin, resp = res.linear, res.response
    freq = resp.freq

    print("aeroride analysis benchmark: F3 example car, ISO 8608 class C")
    print(f"  kernel backend, load average    : {backend_in_use()}, {load()} (1 min, 2 cores)")
    print(
        f"  speeds                          : {speeds.size} ({to_kph(speeds[0]):.0f}-"
        f"{to_kph(speeds[-1]):.0f} km/h)"
    )
    print(
        f"  converged frequency grid        : {freq.size} points, {freq[0]:g}-{freq[-1]:g} Hz "
        f"(last doubling changed the RMS by {resp.grid_change:.2e})"
    )

    # same RMS by both routes
    rms_loop = loop_rms(lin, road, freq)
    moving = resp.speed > 0
    rel = np.abs(rms_loop[moving] - resp.rms[moving]) / resp.rms[moving]
    print(f"  max relative RMS difference     : {rel.max():.2e} (loop vs analyze)")
    assert np.all(rms_loop[~moving] == 0) and np.all(resp.rms[~moving] == 0)

    # full analysis vs sweep + linearise + python-control loop on the converged grid, paired:
    # each round times the loop once and the analysis (best of 20) right after it, so that the
    # ratio of a round compares the same machine state (other processes load this machine)
    def loop_analysis():
        lin_l = ar.linearise(ar.sweep(car, speeds))
        return loop_rms(lin_l, road, freq)

    fulls, loops, ratios = [], [], []
    for _ in range(ROUNDS):
        loops.append(best_of(loop_analysis, repeats=1))
        fulls.append(best_of(lambda: ar.analyze(car, road=road, speeds=speeds), repeats=20))
        ratios.append(loops[-1] / fulls[-1])
    t_full = min(fulls)
    print(
        f"  full analysis, vectorised       : {t_full * 1e3:9.2f} ms (min; median "
        f"{statistics.median(fulls) * 1e3:.2f} ms over {ROUNDS} rounds), of which"
    )
    sw = ar.sweep(car, speeds)
    t_sweep = best_of(lambda: ar.sweep(car, speeds), repeats=40)
    t_lin = best_of(lambda: ar.linearise(sw), repeats=40)
    t_resp = best_of(lambda: ar.response(ar.linearise(sw), road), repeats=40) - t_lin
    print(f"    sweep                         : {t_sweep * 1e3:9.2f} ms")
    print(f"    linearise                     : {t_lin * 1e3:9.2f} ms")
    print(f"    response (modes, grid search) : {t_resp * 1e3:9.2f} ms")
    print(
        f"  sweep + linearise + loop        : {min(loops) * 1e3:9.1f} ms (min; median "
        f"{statistics.median(loops) * 1e3:.1f} ms)"
    )
    speedup = statistics.median(ratios)
    ok = "meets" if speedup >= TARGET_SPEEDUP else "MISSES"
    print(
        f"  speed-up (full analysis)        : {speedup:9.1f} x median of the rounds' ratios "
        f"(min {min(ratios):.1f}, max {max(ratios):.1f}; {ok} the {TARGET_SPEEDUP:.0f} x target)"
    )
    fast = "under" if t_full * 1e3 < TARGET_MS else "OVER"
    print(
        f"  full analysis vs {TARGET_MS:.0f} ms goal      : {fast} it (min {t_full * 1e3:.2f} ms; "
        f"load average now {load()})"
    )
    ride_heights(res)

    # like for like: the FRF-to-RMS step on one grid
    t_vec_step = best_of(lambda: vector_rms(lin, road, freq))
    t_loop_step = best_of(lambda: loop_rms(lin, road, freq), repeats=5)
    print(f"  RMS on one grid, vectorised     : {t_vec_step * 1e3:9.1f} ms")
    print(f"  RMS on one grid, control loop   : {t_loop_step * 1e3:9.1f} ms")
    print(f"  speed-up (one grid)             : {t_loop_step / t_vec_step:9.1f} x")

    # the two internal FRF routes
    t_frf = best_of(lambda: frf(lin, freq))
    t_direct = best_of(lambda: frf_direct(lin, freq))
    diff = np.abs(frf(lin, freq) - frf_direct(lin, freq)).max() / np.abs(frf(lin, freq)).max()
    print(f"  frf (pole-residue)              : {t_frf * 1e3:9.1f} ms")
    print(
        f"  frf_direct (batched solve)      : {t_direct * 1e3:9.1f} ms "
        f"({t_direct / t_frf:.1f} x frf; max relative difference {diff:.1e})"
    )

    # peak memory of the vectorised path
    tracemalloc.start()
    ar.analyze(car, road=road, speeds=speeds)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    print(f"  peak memory of analyze          : {peak / 2**20:9.1f} MiB (tracemalloc)")

    # a band that would need more than max_points is refused before anything is allocated
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        ar.analyze(car, road=road, speeds=speeds, band=(0.1, 1e5))
    except LimitError:
        pass
    t_refuse = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    print(
        f"  0.1-1e5 Hz band refused in      : {t_refuse * 1e3:9.1f} ms, peak "
        f"{peak / 2**20:.1f} MiB (LimitError)"
    )


if __name__ == "__main__":
    main()
