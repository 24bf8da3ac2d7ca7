"""Benchmark: the equivalent analysis against the tangent one, and the kernels' cost.

Run with ``python benchmarks/bench_equivalent.py``. First the whole analysis of the example car
(``aeroride.analyze``, default speeds and road) in tangent and in equivalent mode, best of a few
interleaved repeats, and their ratio (the equivalent analysis is meant to stay within 5x).
Then the kernels at the seed's 47 speeds: one fixed-point iteration of the equivalent
analysis evaluates, per axle, the spring + bump-stop equivalent (exact piecewise cubic), the
damper equivalent (piecewise linear), the tyre with lift-off and the contact probability; this
times one such evaluation for both axles of the example car, and compares the exact closed form
with Gauss-Hermite quadrature of the sweep's own element force at the order that reaches the
same accuracy. Timings are the best of a few repeats (``time.perf_counter``).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from _timing import best_of

import aeroride as ar
from aeroride.core._kernel import EIG_INVERSE
from aeroride.core.dampers import DamperBranch, KneeDamper
from aeroride.core.elements import axle_force
from aeroride.core.equivalent import (
    axle_equivalent,
    exceedance_probability,
    gauss_hermite,
    tyre_liftoff,
)


def analysis_times(car, clock, repeats: int = 10) -> tuple[float, float]:
    """Best times [s] of the tangent and the equivalent analysis, interleaved, on ``clock``."""
    ar.analyze(car, linearisation="equivalent")  # warm caches and imports
    tangent, equivalent = [], []
    for _ in range(repeats):
        for out, mode in ((tangent, "tangent"), (equivalent, "equivalent")):
            t0 = clock()
            ar.analyze(car, linearisation=mode)
            out.append(clock() - t0)
    return min(tangent), min(equivalent)


def main() -> None:
    car = ar.load_car()
    eq = ar.analyze(car, linearisation="equivalent").equivalent
    print(
        f"fixed point in at most {int(eq.iterations.max())} iterations per speed, "
        f"{int(eq.iterations.sum())} speed-iterations in all"
    )
    # CPU time of this process as well as wall time: on a shared machine the wall time of the
    # longer run suffers more from the other processes
    for label, clock in (("CPU", time.process_time), ("wall", time.perf_counter)):
        t_tan, t_eq = analysis_times(car, clock)
        print(
            f"{label:4s} time: tangent analysis {t_tan * 1e3:.1f} ms, equivalent analysis "
            f"{t_eq * 1e3:.1f} ms, ratio {t_eq / t_tan:.2f}"
        )
    # where the equivalent analysis' time goes: the fixed point alone (on the tangent response),
    # then the final model's own response
    from aeroride.core import analysis

    tangent = ar.analyze(car).response
    t_fp = best_of(lambda: analysis.equivalent_linearisation(tangent), repeats=10)
    lin_eq = ar.analyze(car, linearisation="equivalent").linear

    def final_response():
        # a fresh copy given the eigen-decomposition and eigenvector inverses of the fixed
        # point's last models, as in the analysis
        copy = dataclasses.replace(lin_eq)
        copy.seed_cache("eig", lin_eq.eig)
        if EIG_INVERSE in lin_eq._cache:
            copy.seed_cache(EIG_INVERSE, lin_eq.cached(EIG_INVERSE, lambda: None))
        return ar.response(copy, tangent.road)

    t_resp = best_of(final_response, repeats=10)
    print(
        f"of which the fixed point {t_fp * 1e3:.1f} ms, the final model's response "
        f"{t_resp * 1e3:.1f} ms"
    )
    # the analysis options beyond the Gaussian closure (docs/validation.md): their own cost

    for flag in ("AERO_QUADRATIC", "AERO_RANGE"):
        setattr(analysis, flag, True)
        try:
            ar.analyze(car, linearisation="equivalent")
            t_opt = best_of(lambda: ar.analyze(car, linearisation="equivalent"), repeats=3)
        finally:
            setattr(analysis, flag, False)
        print(f"equivalent analysis with {flag}: {t_opt * 1e3:.0f} ms")
    n = 47
    mu = np.linspace(0.0, 0.02, n)
    sigma = np.linspace(0.0, 0.006, n)
    sigma_v = np.linspace(0.0, 0.3, n)
    damper = KneeDamper(
        DamperBranch((8000.0, 3000.0), (0.05,)), DamperBranch((12000.0, 5000.0), (0.05,))
    ).at_wheel(0.75)

    def one_iteration() -> None:
        for axle in (car.front, car.rear):
            axle_equivalent(axle, mu, sigma)
            damper.equivalent(sigma_v)
            tyre_liftoff(2000.0, axle.tyre_rate, -mu / 4, sigma / 2)
            exceedance_probability(mu, sigma, axle.springs[0].wheel_gap)

    def quadrature() -> None:
        for axle in (car.front, car.rear):
            gauss_hermite(lambda s, a=axle: axle_force(a, s), mu, sigma, order=200)

    t_exact = best_of(one_iteration, repeats=20)
    t_gh = best_of(quadrature, repeats=20)
    print(f"one equivalent evaluation, both axles, {n} speeds: {t_exact * 1e3:.2f} ms")
    print(f"Gauss-Hermite (order 200) springs only, both axles: {t_gh * 1e3:.2f} ms")


if __name__ == "__main__":
    main()
