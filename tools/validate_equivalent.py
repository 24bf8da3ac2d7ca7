"""Validate the equivalent (Gaussian statistical) linearisation against the non-linear rig.

For each car (the example car with its linear dampers, and the same car with digressive,
bump/rebound asymmetric dampers, ``tests/data/f3_digressive.toml``) and each ISO 8608 road
class (A, B, C), at each speed the compiled rig runs the car on several independent Gaussian
realisations of the road (random phases and Rayleigh amplitudes, one seed each) and the
contact-load RMS of the records is pooled (mean of the variances). The tangent and the
equivalent analyses (``aeroride.core.analysis.analyze``) give the linear models' RMS on the same
band. The records are long enough that the pooled RMS has a relative standard error below 1 %
(``aeroride.core.rig.linear.sampling_error`` of the tangent contact-load PSD, Bendat and
Piersol's ``1 / (2 sqrt(B_e T))``); the spread of the seeds' RMS gives a second, empirical
standard error, and the band drawn is 1.96 times the larger of the two.

The rig's contact load cannot pull (it is clipped at zero), so every linear model's RMS here is
that of its own Gaussian load clipped at zero (``clipped_gaussian_std``): the equivalent model's
unclipped load ``N(unclipped_load, unclipped_load_rms^2)``, the tangent model's
``N(quasi-static load, RMS^2)``. Below about 1 % lift-off this is the linear model's RMS.

Goal: the equivalent RMS within 5 % of the rig wherever the rig's lift-off share is below 5 %,
within 15 % elsewhere.

Run ``python tools/validate_equivalent.py`` to print the tables and write
``docs/figures/validation.png``; ``--car PATH`` (repeatable) validates other car files: each car
as it is and, if it has non-linear dampers, the same car with linear dampers of its rate at
0 m/s. ``--cache DIR`` keeps the rig's statistics between runs (keyed by car, road, speed and
record), ``--quick`` runs a reduced case. See docs/validation.md for the run time.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import aeroride as ar
from aeroride.core import analysis, equivalent
from aeroride.core.analysis import analyze
from aeroride.core.equivalent import clipped_gaussian_std
from aeroride.core.model import suspension_travel
from aeroride.core.rig import RigOptions, road_input, sampling_error, simulate_batch

ROOT = Path(__file__).resolve().parents[1]
DIGRESSIVE = ROOT / "tests" / "data" / "f3_digressive.toml"
FROZEN = ROOT / "tests" / "data" / "golden" / "f3.toml"  # the example car of this validation
FIGURE = ROOT / "docs" / "figures" / "validation.png"
AXLES = ("front", "rear")
KPH = 1.0 / 3.6
SPEEDS_KPH = (50.0, 70.0, 90.0, 110.0, 130.0, 150.0, 170.0, 190.0, 210.0, 230.0)
CLASSES = ("A", "B", "C")
TARGET_EPS = 0.01  # [-] relative standard error of the pooled rig RMS
LIFT_OFF_LIMIT = 0.05  # [-] rig lift-off share separating the two tolerances
TOLERANCES = (0.05, 0.15)  # [-] below / above the lift-off limit


def cars(paths=None) -> dict[str, ar.Car]:
    """The cars of the validation, by name.

    Default: the seed-era example car with linear dampers (``tests/data/golden/f3.toml``, its
    frozen copy, where it exists, else the example car) as ``linear``, and
    ``tests/data/f3_digressive.toml`` (the same car with digressive dampers) as ``digressive``.
    Given ``paths``: each car file by its name, and after a car with non-linear dampers the
    same car with linear dampers (``with_linear_dampers``), named ``<name>, linear dampers``.
    """
    if not paths:
        linear = ar.load_car(FROZEN) if FROZEN.exists() else ar.load_car()
        return {"linear": linear, "digressive": ar.load_car(DIGRESSIVE)}
    out = {}
    for path in paths:
        car, name = ar.load_car(path), Path(path).stem
        out[name] = car
        if not (car.front.linear_dampers and car.rear.linear_dampers):
            out[f"{name}, linear dampers"] = with_linear_dampers(car)
    return out


def with_linear_dampers(car: ar.Car) -> ar.Car:
    """The car with each damper replaced by a linear one of its rate at 0 m/s (the tangent
    model's damper, at the damper: the mean of the bump and rebound low-speed slopes)."""
    axles = {}
    for name in AXLES:
        ax = getattr(car, name)
        springs = tuple(
            dataclasses.replace(e, damper=None, damper_rate=e.tangent_damper_rate)
            for e in ax.springs
        )
        axles[name] = dataclasses.replace(ax, springs=springs)
    return dataclasses.replace(car, **axles)


@dataclass(frozen=True)
class Case:
    """One car on one road class: arrays (n speeds, 2 axles) unless noted."""

    car: str
    road: str
    speed_kph: np.ndarray  # (n,)
    tangent: np.ndarray  # [N] std of the tangent model's Gaussian load clipped at 0
    equivalent: np.ndarray  # [N] std of the equivalent model's Gaussian load clipped at 0
    equivalent_linear: np.ndarray  # [N] contact-load RMS of the equivalent linear model
    equivalent_lift_off: np.ndarray  # [-] P(lift-off) of the equivalent model
    rig: np.ndarray  # [N] pooled contact-load RMS of the rig
    rig_se: np.ndarray  # [N] standard error of `rig` (the larger of theory and seed spread)
    eps: np.ndarray  # [-] relative standard error of the pooled record (sampling_error)
    lift_off: np.ndarray  # [-] share of the rig's time the tyre is off the ground
    travel_shift: np.ndarray  # [m] rig mean wheel travel minus the quasi-static travel
    travel_rms_rig: np.ndarray  # [m] std of the rig's wheel travel
    travel_rms_eq: np.ndarray  # [m] wheel-travel RMS of the equivalent model
    travel_shift_eq: np.ndarray  # [m] equivalent mean travel minus the quasi-static travel
    seeds: int
    duration: float  # [s] per seed
    seconds: float = 0.0  # [s] wall time of the case (rig and models)

    @property
    def tolerance(self) -> np.ndarray:
        """The goal's tolerance per speed and axle [-]."""
        return np.where(self.lift_off < LIFT_OFF_LIMIT, *TOLERANCES)

    @property
    def error(self) -> np.ndarray:
        """Equivalent over rig, minus 1 [-]."""
        return self.equivalent / self.rig - 1.0

    @property
    def met(self) -> np.ndarray:
        """bool (n, 2): the equivalent RMS within the goal's tolerance of the rig."""
        return np.abs(self.error) <= self.tolerance


clipped_std = clipped_gaussian_std  # the name this tool had for it


def record_length(tan_psd, freq, seeds: int, eps: float = TARGET_EPS, least: float = 20.0):
    """Per-seed record [s] so the pooled RMS of ``seeds`` records has relative error < eps."""
    _, be = sampling_error(tan_psd, freq, 1.0)
    total = 1.0 / (4.0 * eps**2 * np.nanmin(be))
    return max(least, 5.0 * math.ceil(total / seeds / 5.0))


def run_case(
    car: ar.Car,
    car_name: str,
    road_class: str,
    speeds_kph=SPEEDS_KPH,
    *,
    seeds: int = 8,
    duration: float | None = None,
    options: RigOptions | None = None,
    cache: Path | None = None,
) -> Case:
    """Tangent, equivalent and rig contact-load RMS of one car on one ISO road class."""
    t0 = time.perf_counter()
    road = ar.iso8608(road_class)
    v = np.asarray(speeds_kph, dtype=float) * KPH
    tan = analyze(car, road=road, speeds=v)
    eq = analyze(car, road=road, speeds=v, linearisation="equivalent")
    psd = np.moveaxis(tan.response.psd, 1, 2)
    if duration is None:
        duration = record_length(psd, tan.response.freq, seeds)
    opts = options or RigOptions(output_step=2e-3)
    rig = np.array(
        [rig_statistics(car, road, speed, seeds, duration, opts, cache) for speed in v]
    )  # (n, 5 statistics, 2 axles)
    if np.isnan(rig).any():
        bad = v[np.isnan(rig).any(axis=(1, 2))] / KPH
        raise SystemExit(
            f"{car_name} on class {road_class}: a rig run diverged at {bad[0]:.0f} km/h"
        )
    eps, _ = sampling_error(psd, tan.response.freq, seeds * duration)
    rms = rig[:, 0]
    sig_t = np.sqrt(tan.response.variance)
    e = eq.equivalent
    return Case(
        car=car_name,
        road=road_class,
        speed_kph=v / KPH,
        tangent=clipped_gaussian_std(tan.sweep.contact_load, sig_t),
        equivalent=e.contact_load_rms,
        equivalent_linear=np.sqrt(eq.response.variance),
        equivalent_lift_off=eq.liftoff_probability,
        rig=rms,
        rig_se=np.maximum(rig[:, 1], eps * rms),
        eps=eps,
        lift_off=rig[:, 2],
        travel_shift=rig[:, 3],
        travel_rms_rig=rig[:, 4],
        travel_rms_eq=e.travel_rms,
        travel_shift_eq=e.travel_shift,
        seeds=seeds,
        duration=float(duration),
        seconds=time.perf_counter() - t0,
    )


def rig_statistics(car, road, speed, seeds, duration, options, cache=None) -> np.ndarray:
    """The rig's statistics at one speed (5, 2 axles): pooled contact-load RMS, its empirical
    standard error, lift-off share, mean travel minus the quasi-static travel, travel RMS.

    With ``cache`` (a directory) the statistics are kept in a file named by a hash of the car,
    the road, the speed, the seeds, the record and the rig options; NaN where a run diverged.
    """
    key = None
    if cache is not None:
        import hashlib

        with np.printoptions(threshold=sys.maxsize):  # whole arrays (e.g. aeromap grids)
            text = repr((car, road, float(speed), seeds, float(duration), options))
        key = Path(cache) / f"rig-{hashlib.sha256(text.encode()).hexdigest()[:20]}.npy"
        if key.exists():
            return np.load(key)
    inputs = [
        road_input(road, speed, car.wheelbase, duration=duration, seed=s, amplitudes="rayleigh")
        for s in range(seeds)
    ]
    runs = simulate_batch(car, [speed] * seeds, inputs, options, parallel=True)
    if any(r.diverged for r in runs):
        return np.full((5, 2), np.nan)
    var = np.array([r.contact.var(axis=0) for r in runs])
    travel = np.concatenate([r.wheel_travel for r in runs])
    out = np.array(
        [
            np.sqrt(var.mean(axis=0)),
            np.sqrt(var).std(axis=0, ddof=1) / math.sqrt(seeds),
            np.mean([r.lift_off_share for r in runs], axis=0),
            travel.mean(axis=0) - suspension_travel(car, runs[0].equilibrium[:4]),
            np.sqrt(np.mean([r.wheel_travel.var(axis=0) for r in runs], axis=0)),
        ]
    )
    if key is not None:
        key.parent.mkdir(parents=True, exist_ok=True)
        np.save(key, out)
    return out


def table(cases: list[Case]) -> str:
    """The validation table in Markdown, one row per car, road, speed and axle."""
    head = (
        "| car | road | km/h | axle | tangent [N] | equivalent [N] | rig [N] | rig 95 % [N] "
        "| equiv./rig - 1 | tangent/rig - 1 | rig lift-off | equiv. P(lift-off) | goal |"
    )
    rows = [head, "|" + "---|" * 13]
    for c in cases:
        for i, v in enumerate(c.speed_kph):
            for k, ax in enumerate(AXLES):
                tol = c.tolerance[i, k]
                ok = "met" if c.met[i, k] else f"**missed** (±{tol:.0%})"
                rows.append(
                    f"| {c.car} | {c.road} | {v:.0f} | {ax} | {c.tangent[i, k]:.0f} "
                    f"| {c.equivalent[i, k]:.0f} | {c.rig[i, k]:.0f} "
                    f"| ±{1.96 * c.rig_se[i, k]:.0f} | {c.error[i, k]:+.1%} "
                    f"| {c.tangent[i, k] / c.rig[i, k] - 1:+.1%} | {c.lift_off[i, k]:.1%} "
                    f"| {c.equivalent_lift_off[i, k]:.1%} | {ok} |"
                )
    return "\n".join(rows)


def summary(cases: list[Case]) -> str:
    """Per car and road: cells meeting the goal, the worst errors, the record used."""
    rows = [
        "| car | road | goal met | worst equiv. error, lift-off < 5 % | worst, elsewhere "
        "| worst tangent error | worst equiv. error, unclipped | seeds x record | largest eps "
        "| run time |",
        "|" + "---|" * 10,
    ]
    for c in cases:
        low = c.lift_off < LIFT_OFF_LIMIT
        err = np.abs(c.error)
        lin = np.abs(c.equivalent_linear / c.rig - 1.0)
        tan = np.abs(c.tangent / c.rig - 1.0)

        def worst(mask, e=err):
            return f"{e[mask].max():.1%}" if mask.any() else "-"

        rows.append(
            f"| {c.car} | {c.road} | {int(c.met.sum())}/{c.met.size} | {worst(low)} "
            f"| {worst(~low)} | {tan.max():.1%} | {lin.max():.1%} "
            f"| {c.seeds} x {c.duration:.0f} s | {c.eps.max():.2%} | {c.seconds:.0f} s |"
        )
    return "\n".join(rows)


def without_stops(car: ar.Car, aero: bool = True) -> ar.Car:
    """The car without bump stops; without aero loads too (zero aeromap) unless ``aero``."""
    axles = {}
    for name in AXLES:
        ax = getattr(car, name)
        axles[name] = dataclasses.replace(
            ax, springs=tuple(dataclasses.replace(e, bump_stop=None) for e in ax.springs)
        )
    out = dataclasses.replace(car, **axles)
    if not aero:
        zero = dataclasses.replace(
            car.aero,
            downforce=ar.Polynomial2(),
            balance=ar.Polynomial2(c0=0.5),
            pitch_moment=None,
        )
        out = dataclasses.replace(out, aero=zero)
    return out


def ablation(
    the_cars=None, speeds_kph=(80.0, 160.0), seeds: int = 6, duration: float = 60.0, cache=None
) -> str:
    """Equivalent and tangent error against the rig with the non-linearities taken out one by
    one (bump stops, then the aero loads), on classes A and B, as a Markdown table."""
    rows = [
        "| car | variant | road | km/h | axle | equiv./rig - 1 | tangent/rig - 1 | rig lift-off |",
        "|" + "---|" * 8,
    ]
    for name, car in (the_cars or cars()).items():
        variants = {
            "as is": car,
            "no bump stops": without_stops(car),
            "no bump stops, no aero": without_stops(car, aero=False),
        }
        for label, c in variants.items():
            for cls in ("A", "B"):
                r = run_case(c, name, cls, speeds_kph, seeds=seeds, duration=duration, cache=cache)
                for i, k in np.ndindex(r.error.shape):
                    rows.append(
                        f"| {name} | {label} | {cls} | {r.speed_kph[i]:.0f} | {AXLES[k]} "
                        f"| {r.error[i, k]:+.1%} | {r.tangent[i, k] / r.rig[i, k] - 1:+.1%} "
                        f"| {r.lift_off[i, k]:.1%} |"
                    )
    return "\n".join(rows)


def damper_statistics(
    the_cars=None, road_class: str = "B", speeds_kph=(90.0, 130.0, 210.0), seeds: int = 4
):
    """The digressive car's shaft-velocity statistics in the rig against the equivalent model:
    velocity RMS, excess kurtosis, the least-squares rate E[F v] / E[v^2] of the rig's motion
    and the model's Gaussian E[dF/dv] (wheel values, per axle), as a Markdown table."""
    from scipy.stats import kurtosis

    car = next(
        c
        for c in (the_cars or cars()).values()
        if not (c.front.linear_dampers and c.rear.linear_dampers)
    )
    road = ar.iso8608(road_class)
    rows = [
        "| km/h | axle | velocity RMS rig / equiv. [m/s] | excess kurtosis (rig) "
        "| rig E[F v]/E[v^2] [N*s/m] | equiv. E[dF/dv] [N*s/m] "
        "| Maxwell closure at the rig's RMS [N*s/m] | its excess kurtosis |",
        "|" + "---|" * 8,
    ]
    for kph in speeds_kph:
        v = kph * KPH
        eq = analyze(car, road=road, speeds=[v], linearisation="equivalent").equivalent
        inputs = [
            road_input(road, v, car.wheelbase, duration=125.0, seed=s, amplitudes="rayleigh")
            for s in range(seeds)
        ]
        runs = simulate_batch(car, [v] * seeds, inputs, RigOptions(output_step=2e-3))
        x = np.concatenate([r.state for r in runs])
        w = np.column_stack(
            [x[:, 6] - x[:, 4] - car.a * x[:, 5], x[:, 7] - x[:, 4] + car.b * x[:, 5]]
        )
        for k, ax in enumerate((car.front, car.rear)):
            f = sum(
                e.count * e.motion_ratio * e.damper.force(e.motion_ratio * w[:, k])
                for e in ax.springs
            )
            c_rig = np.mean(f * w[:, k]) / np.mean(w[:, k] ** 2)
            table = equivalent.velocity_closure(
                equivalent._axle_damper_curve(ax.springs), "maxwell"
            )
            sv = float(np.sqrt(np.mean(w[:, k] ** 2)))
            kurt = np.interp(np.log(sv), table.log_sigma, table.kurtosis)
            rows.append(
                f"| {kph:.0f} | {AXLES[k]} | {w[:, k].std():.3f} / "
                f"{eq.travel_velocity_rms[0, k]:.3f} | {kurtosis(w[:, k]):.2f} | {c_rig:.0f} "
                f"| {eq.damper_rate[0, k]:.0f} | {float(table(sv).rate):.0f} | {kurt:.2f} |"
            )
    return "\n".join(rows)


def misses(cases: list[Case]) -> str:
    """The cells that miss the goal, with the rig's mean-travel shift and the travel RMS."""
    rows = [
        "| car | road | km/h | axle | equiv./rig - 1 | rig lift-off | equiv. P(lift-off) "
        "| mean travel - quasi-static, rig / equiv. [mm] | travel RMS rig / equiv. [mm] |",
        "|" + "---|" * 9,
    ]
    for c in cases:
        for i, k in zip(*np.nonzero(~c.met), strict=True):
            rows.append(
                f"| {c.car} | {c.road} | {c.speed_kph[i]:.0f} | {AXLES[k]} | {c.error[i, k]:+.1%} "
                f"| {c.lift_off[i, k]:.1%} | {c.equivalent_lift_off[i, k]:.1%} "
                f"| {c.travel_shift[i, k] * 1e3:+.2f} / {c.travel_shift_eq[i, k] * 1e3:+.2f} "
                f"| {c.travel_rms_rig[i, k] * 1e3:.2f} / {c.travel_rms_eq[i, k] * 1e3:.2f} |"
            )
    return "\n".join(rows)


def figure(cases: list[Case], path: Path = FIGURE) -> Path:
    """RMS against speed per car and road: tangent, equivalent, rig with its 95 % band."""
    from aeroride.plots.style import COLORS, GREY, SPEED_LABEL, new_figure, savefig, styled

    @styled
    def draw():
        roads = sorted({c.road for c in cases})
        names = list(dict.fromkeys(c.car for c in cases))
        fig, axes = new_figure(len(names), len(roads), figsize=(4.2 * len(roads), 3.4 * len(names)))
        for c in cases:
            ax = axes[names.index(c.car), roads.index(c.road)]
            for k, axle in enumerate(AXLES):
                col = COLORS[axle]
                lo = (c.rig[:, k] - 1.96 * c.rig_se[:, k]) / 1e3
                hi = (c.rig[:, k] + 1.96 * c.rig_se[:, k]) / 1e3
                ax.fill_between(c.speed_kph, lo, hi, color=col, alpha=0.25, lw=0)
                ax.plot(
                    c.speed_kph,
                    c.rig[:, k] / 1e3,
                    "o",
                    color=col,
                    ms=4,
                    label=f"rig, {axle} (95 % band)",
                )
                ax.plot(
                    c.speed_kph,
                    c.equivalent[:, k] / 1e3,
                    "-",
                    color=col,
                    label=f"equivalent, {axle}",
                )
                ax.plot(
                    c.speed_kph,
                    c.tangent[:, k] / 1e3,
                    "--",
                    color=col,
                    alpha=0.8,
                    label=f"tangent, {axle}",
                )
                off = c.lift_off[:, k] >= LIFT_OFF_LIMIT
                ax.plot(c.speed_kph[off], c.rig[off, k] / 1e3, "x", color=GREY, ms=7)
            name = (
                c.car
                if "dampers" in c.car or c.car not in ("linear", "digressive")
                else (f"{c.car} dampers")
            )
            ax.set_title(f"{name}, ISO 8608 class {c.road}")
            ax.set_xlabel(SPEED_LABEL)
            ax.set_ylabel("Contact-load RMS [kN]")
            ax.set_ylim(bottom=0)
        axes[0, 0].plot([], [], "x", color=GREY, ms=7, label="rig lift-off share >= 5 %")
        axes[0, 0].legend(fontsize=7, loc="upper left")
        return fig

    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(savefig(draw()))
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--car",
        action="append",
        type=Path,
        help="car file to validate (repeatable; default the example car and "
        "tests/data/f3_digressive.toml); a car with non-linear dampers also runs with linear ones",
    )
    ap.add_argument("--quick", action="store_true", help="8 speeds, 3 seeds, class C only")
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--classes", default="".join(CLASSES), help="ISO 8608 classes, e.g. ABC")
    ap.add_argument("--cache", type=Path, help="directory keeping the rig's statistics")
    ap.add_argument(
        "--ablation", action="store_true", help="only the runs without bump stops / aero loads"
    )
    ap.add_argument("--figure", type=Path, default=FIGURE)
    ap.add_argument(
        "--damper-closure",
        choices=equivalent.DAMPER_CLOSURES,
        help=f"velocity density of the damper linearisation (default {equivalent.DAMPER_CLOSURE})",
    )
    ap.add_argument(
        "--spring-closure",
        choices=equivalent.SPRING_CLOSURES,
        help=f"travel density of the spring linearisation (default {equivalent.SPRING_CLOSURE})",
    )
    ap.add_argument(
        "--aero-range",
        action="store_true",
        help="average the polynomial aeromap held at the rig's range (analysis.AERO_RANGE)",
    )
    ap.add_argument(
        "--aero-quadratic",
        action="store_true",
        help="add the aero loads' second-order term (analysis.AERO_QUADRATIC)",
    )
    args = ap.parse_args(argv)
    analysis.AERO_RANGE = analysis.AERO_RANGE or args.aero_range
    analysis.AERO_QUADRATIC = analysis.AERO_QUADRATIC or args.aero_quadratic
    if args.damper_closure:
        equivalent.DAMPER_CLOSURE = args.damper_closure
    if args.spring_closure:
        equivalent.SPRING_CLOSURE = args.spring_closure
    the_cars = cars(args.car)
    if args.ablation:
        print(ablation(the_cars, cache=args.cache), end="\n\n")
        print(damper_statistics(the_cars))
        return 0
    classes = ("C",) if args.quick else tuple(args.classes.upper())
    speeds = SPEEDS_KPH[1:9] if args.quick else SPEEDS_KPH
    seeds = 3 if args.quick else args.seeds
    duration = 40.0 if args.quick else None
    cases = []
    t0 = time.perf_counter()
    for name, car in the_cars.items():
        for cls in classes:
            cases.append(
                run_case(car, name, cls, speeds, seeds=seeds, duration=duration, cache=args.cache)
            )
            print(f"{name} / class {cls}: {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    print(summary(cases), end="\n\n")
    print(table(cases), end="\n\n")
    print(misses(cases))
    met = sum(int(c.met.sum()) for c in cases)
    total = sum(c.met.size for c in cases)
    print(
        f"\ngoal met in {met} of {total} cells; {time.perf_counter() - t0:.0f} s", file=sys.stderr
    )
    print(f"figure: {figure(cases, args.figure)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
