"""``aeroride rig [CAR]``: the virtual seven-post rig (issue 6, docs/rig.md).

Runs the non-linear car at one speed on a random road, the in-phase sine sweep and a kerb strike
(or one of them), writes the time histories (CSV), the indexes (JSON) and the figures (PNG) to
``--out``; with ``--compare-linear`` the contact-load RMS of the rig against the linearised model
at a sweep of speeds.
"""

from __future__ import annotations

import math
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np

from aeroride.cli import _common as c
from aeroride.io.export import plain, write_csv, write_json

HELP = "virtual seven-post rig: non-linear time-domain runs, rig indexes, linear vs non-linear"

INPUTS = ("road", "sweep", "kerb", "all")


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("rig", help=HELP, description=HELP + " (seed section 1.1).")
    c.add_car_argument(p)
    p.add_argument(
        "--speed", default="200 km/h", help='rig speed with its unit, default "200 km/h"'
    )
    p.add_argument(
        "--input",
        choices=INPUTS,
        default=None,
        help="which run: random road, in-phase sine sweep, kerb strike, or all three with the "
        "overall index (default: all; none with --compare-linear alone)",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument(
        "--duration", type=float, default=60.0, help="random-road record length [s], default 60"
    )
    p.add_argument("--road-class", default="C", help="ISO 8608 class A-H, default C (the seed's)")
    p.add_argument("--road-scale", type=float, default=1.0, help="road amplitude factor")
    p.add_argument("--seed", type=int, default=0, help="random-phase seed, default 0")
    p.add_argument(
        "--profile",
        metavar="CSV",
        help="measured road profile for the road run, replacing the ISO road: CSV with a header "
        'row, columns distance and elevation with units ("distance [m]", "elevation_mm"), '
        "as aeroride analyze --road-profile reads",
    )
    p.add_argument(
        "--sweep-range", default="0.5:30", help='sweep band "LO:HI" [Hz], default 0.5:30'
    )
    p.add_argument("--sweep-time", type=float, default=60.0, help="sweep length [s], default 60")
    p.add_argument(
        "--sweep-velocity", default="30 mm/s", help='peak post velocity, default "30 mm/s"'
    )
    p.add_argument("--kerb-height", default="25 mm", help='kerb step height, default "25 mm"')
    p.add_argument("--kerb-ramp", default="200 mm", help='kerb ramp length, default "200 mm"')
    p.add_argument("--weights", metavar="TOML", help="weights and reference scales of the index")
    p.add_argument(
        "--aero-on-road",
        action="store_true",
        help="aeromap at the ride height above the posts, not above the mean road plane",
    )
    p.add_argument(
        "--steady-aero",
        action="store_true",
        help="constant quasi-static aero loads (a rig's air-spring actuators) instead of the map",
    )
    p.add_argument("--step", type=float, default=1.0, help="integration step [ms], default 1")
    p.add_argument(
        "--compare-linear",
        action="store_true",
        help="contact-load RMS of the rig vs the linearised model on the random road at --speeds",
    )
    p.add_argument(
        "--speeds",
        default="25:225:25",
        metavar="SPEC",
        help="speeds of --compare-linear (km/h unless a unit follows), default 25:225:25",
    )
    p.add_argument(
        "--small-scale",
        type=float,
        default=0.01,
        help="--compare-linear also on the road scaled by this amplitude factor (the check that "
        "the two agree; 0 skips it), default 0.01",
    )
    p.add_argument("--no-figures", action="store_true", help="write no PNG")
    p.set_defaults(func=run)


# --------------------------------------------------------------------------------------------
# Parsing


def _speed(text: str) -> float:
    v = c.parse_speeds(text, "--speed")
    if v.size != 1 or v[0] <= 0:
        raise c.CliError(f'--speed: expected one speed > 0 such as "200 km/h", got "{text}"')
    return float(v[0])


def _velocity(text: str, option: str) -> float:
    from aeroride.io.units import CarFileError, ureg

    try:
        q = ureg.Quantity(text)
        value = float(q.to("m/s").magnitude)
    except Exception as e:  # pint raises many kinds
        raise c.CliError(f'{option}: expected a velocity such as "30 mm/s", got "{text}"') from (
            e if isinstance(e, CarFileError) else None
        )
    if not value > 0:
        raise c.CliError(f"{option}: must be > 0")
    return value


def _range(text: str, option: str) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in text.split(":"))
    except ValueError:
        raise c.CliError(f'{option}: expected "LO:HI" in Hz, got "{text}"') from None
    if not 0 < lo < hi:
        raise c.CliError(f"{option}: expected 0 < LO < HI")
    return lo, hi


def load_weights(path: str | None) -> tuple[dict, dict]:
    """Weights and references: the shipped file, overridden by ``path``'s names."""
    from aeroride.core.rig_indexes import SCORE_NAMES

    text = resources.files("aeroride").joinpath("data/rig_weights.toml").read_text()
    base = tomllib.loads(text)
    if path is None:
        return dict(base["weights"]), dict(base["references"])
    try:
        doc = tomllib.loads(Path(path).read_text())
    except OSError as e:
        raise c.CliError(f"cannot read the weights file {path}: {e.strerror or e}") from None
    except tomllib.TOMLDecodeError as e:
        raise c.CliError(f"{path}: not valid TOML: {e}") from None
    out = []
    for table in ("weights", "references"):
        got = doc.get(table, {})
        if not isinstance(got, dict):
            raise c.CliError(f"{path}: [{table}] must be a table")
        for k, v in got.items():
            if k not in SCORE_NAMES:
                raise c.CliError(
                    f"{path}: {table}.{k}: unknown index; expected one of {', '.join(SCORE_NAMES)}"
                )
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise c.CliError(f"{path}: {table}.{k}: expected a number, got {v!r}")
            if v < 0 or (table == "references" and v == 0):
                raise c.CliError(f"{path}: {table}.{k}: must be positive")
        out.append({**base[table], **{k: float(v) for k, v in got.items()}})
    return out[0], out[1]


def _profile(path: str):
    from aeroride.io.tables import read_profile

    x, z = read_profile(path)
    if x.size < 16:
        raise c.CliError(f"{path}: a profile needs a header and at least 16 rows")
    return x, z


# --------------------------------------------------------------------------------------------
# Output


def _eng(name: str, value: float, units: dict) -> tuple[float, str]:
    unit = units.get(name, "-")
    if unit == "m":
        return value * 1e3, "mm"
    return value, unit


def history_rows(r) -> tuple[list[str], list[list[str]]]:
    """One rig run as a CSV table in engineering units, one row per output sample."""
    cols = [("time_s", r.time)]
    for i, ax in enumerate(("front", "rear")):
        cols += [
            (f"post_{ax}_mm", r.road[:, i] * 1e3),
            (f"ride_height_{ax}_mm", r.ride_height[:, i] * 1e3),
            (f"clearance_{ax}_mm", r.clearance[:, i] * 1e3),
            (f"wheel_travel_{ax}_mm", r.wheel_travel[:, i] * 1e3),
            (f"tyre_deflection_{ax}_mm", r.tyre_deflection[:, i] * 1e3),
            (f"contact_{ax}_N", r.contact[:, i]),
            (f"suspension_{ax}_N", r.suspension[:, i]),
            (f"aero_{ax}_N", r.aero[:, i]),
        ]
    cols += [("heave_mm", r.state[:, 0] * 1e3), ("pitch_deg", np.degrees(r.state[:, 1]))]
    header = [n for n, _ in cols]
    arr = np.column_stack([v for _, v in cols])
    rows = [[f"{x:.6g}" for x in row] for row in arr]
    return header, rows


def _indexes_dict(car, speed, idx, kinds, options) -> dict:
    from aeroride import __version__
    from aeroride.core.rig_indexes import UNITS

    values, units = {}, {}
    for k, v in idx.values.items():
        values[k], units[k] = _eng(k, v, UNITS)
    refs = {k: _eng(k, v, UNITS)[0] for k, v in idx.references.items()}
    return plain(
        {
            "aeroride_version": __version__,
            "car": car.name,
            "speed_kph": speed * 3.6,
            "runs": list(kinds),
            "options": options,
            "values": values,
            "units": units,
            "scores": idx.scores,
            "weights": idx.weights,
            "references": refs,
            "overall_index": idx.overall,
            "lower_is_better": True,
            "notes": list(idx.notes),
        }
    )


def _save(fig, path: Path, con) -> None:
    try:
        fig.savefig(path, dpi=130)
    except OSError as e:
        raise c.CliError(f"cannot write the figure {path}: {e.strerror or e}") from None
    con.print(f"Wrote {path}")


def _print_indexes(con, idx) -> None:
    from aeroride.core.rig_indexes import SCORE_NAMES, UNITS

    t = c.table(con, "index", "value", "unit", "score\n-", "weight", title="Rig indexes")
    for name, v in idx.values.items():
        val, unit = _eng(name, v, UNITS)
        score = idx.scores.get(name)
        t.add_row(
            name,
            c.fmt(val, ".4g"),
            unit,
            c.fmt(score, ".3f") if name in SCORE_NAMES else "",
            c.fmt(idx.weights.get(name), ".2g") if name in SCORE_NAMES else "",
        )
    c.print_table(con, t)
    con.print(f"Overall index (weighted mean of the scores, lower is better): {idx.overall:.3f}")
    c.print_warnings(con, idx.notes)


def _compare(args, car, con, out: Path, kwargs) -> None:
    from aeroride.core.rig import compare_linear
    from aeroride.core.road import iso8608

    speeds = c.parse_speeds(args.speeds)
    speeds = speeds[speeds > 0]
    if speeds.size == 0:
        raise c.CliError("--speeds: no speed > 0 to compare at")
    road = iso8608(args.road_class)
    common = dict(duration=args.duration, seed=args.seed, **kwargs)
    cmp = compare_linear(car, speeds, road, scale=args.road_scale, **common)
    small = None
    if args.small_scale > 0:
        small = compare_linear(
            car, speeds, road, scale=args.small_scale * args.road_scale, **common
        )
    t = c.table(
        con,
        "speed\nkm/h",
        "rig F\nN",
        "lin F\nN",
        "ratio F",
        "rig R\nN",
        "lin R\nN",
        "ratio R",
        "3 s.e.\n%",
        "off F\n%",
        "off R\n%",
        *(("small F", "small R") if small is not None else ()),
        title=f"Contact-load RMS, rig vs linearised, {road.name} x {args.road_scale:g}",
        labels=False,
    )
    rows = []
    for i, v in enumerate(cmp.speed_kph):
        cells = [
            c.fmt(v, ".0f"),
            c.fmt(cmp.rms_rig[i, 0], ".0f"),
            c.fmt(cmp.rms_linear[i, 0], ".0f"),
            c.fmt(cmp.ratio[i, 0], ".3f"),
            c.fmt(cmp.rms_rig[i, 1], ".0f"),
            c.fmt(cmp.rms_linear[i, 1], ".0f"),
            c.fmt(cmp.ratio[i, 1], ".3f"),
            c.fmt(300 * cmp.sampling_error[i].max(), ".1f"),
            c.fmt(100 * cmp.lift_off_share[i, 0], ".1f"),
            c.fmt(100 * cmp.lift_off_share[i, 1], ".1f"),
        ]
        if small is not None:
            cells += [c.fmt(small.ratio[i, 0], ".4f"), c.fmt(small.ratio[i, 1], ".4f")]
        t.add_row(*cells)
        rows.append(
            [
                f"{v:.6g}",
                *(f"{x:.6g}" for x in (*cmp.rms_rig[i], *cmp.rms_linear[i], *cmp.ratio[i])),
                *(f"{x:.6g}" for x in cmp.sampling_error[i]),
                *(f"{x:.6g}" for x in cmp.lift_off_share[i]),
                f"{cmp.any_lift_off_share[i]:.6g}",
                *((f"{x:.6g}" for x in small.ratio[i]) if small is not None else ()),
            ]
        )
    c.print_table(con, t)
    con.print(
        "3 s.e.: three standard errors of an RMS from a Gaussian record of this length "
        "(docs/rig.md); off: time with the tyre off the ground"
    )
    header = [
        "speed_kph",
        "rms_rig_front_N",
        "rms_rig_rear_N",
        "rms_linear_front_N",
        "rms_linear_rear_N",
        "ratio_front",
        "ratio_rear",
        "sampling_error_front",
        "sampling_error_rear",
        "lift_off_share_front",
        "lift_off_share_rear",
        "any_lift_off_share",
        *(("small_ratio_front", "small_ratio_rear") if small is not None else ()),
    ]
    con.print(f"Wrote {c.write_output('CSV', out / 'compare_linear.csv', write_csv, header, rows)}")
    if cmp.diverged.any():
        c.print_warnings(
            con,
            [
                "the rig run diverged at "
                + ", ".join(f"{v:.0f}" for v in cmp.speed_kph[cmp.diverged])
                + " km/h"
            ],
        )
    if not args.no_figures:
        from aeroride.rig_plots import linear_comparison

        _save(linear_comparison(cmp, small=small), out / "compare_linear.png", con)


def run(args) -> int:
    try:
        return _run(args)
    except ValueError as e:  # a core function refused a value the options gave it
        raise c.CliError(str(e)) from None


def _run(args) -> int:
    from aeroride.core import rig
    from aeroride.core.rig_indexes import rig_test
    from aeroride.core.road import iso8608

    car = c.load_car_arg(args)
    speed = _speed(args.speed)
    if not args.duration > 0:
        raise c.CliError("--duration: must be > 0 [s]")
    if not args.step > 0:
        raise c.CliError("--step: must be > 0 [ms]")
    try:
        road = iso8608(args.road_class)
    except ValueError as e:
        raise c.CliError(f"--road-class: {e}") from None
    weights, refs = load_weights(args.weights)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise c.CliError(f"cannot create the output directory {out}: {e.strerror or e}") from None
    kwargs = dict(
        step=args.step * 1e-3,
        aero="steady" if args.steady_aero else "map",
        aero_on_road=args.aero_on_road,
    )
    con = c.console()
    con.print(f"Car: {car.name}   File: {c.car_source(car)}")
    which = args.input or (None if args.compare_linear else "all")
    if which is not None:
        kinds = ("road", "sweep", "kerb") if which == "all" else (which,)
        f_lo, f_hi = _range(args.sweep_range, "--sweep-range")
        sweep_in = rig.SweepInput(
            f_start=f_lo,
            f_end=f_hi,
            sweep_time=args.sweep_time,
            peak_velocity=_velocity(args.sweep_velocity, "--sweep-velocity"),
        )
        kerb_in = rig.kerb_input(
            speed,
            car.wheelbase,
            height=c.parse_length(args.kerb_height, "--kerb-height"),
            ramp_length=c.parse_length(args.kerb_ramp, "--kerb-ramp") or 1e-3,
        )
        if args.profile and "road" in kinds:
            x, z = _profile(args.profile)
            try:
                prof = rig.profile_input(x, z, speed, car.wheelbase, duration=args.duration)
            except ValueError as e:
                raise c.CliError(f"{args.profile}: {e}") from None
            runs = rig.simulate_batch(car, [speed], [prof], **kwargs)
            rt = (
                rig_test(
                    car,
                    speed,
                    inputs=tuple(k for k in kinds if k != "road"),
                    sweep=sweep_in,
                    kerb=kerb_in,
                    weights=weights,
                    references=refs,
                    **kwargs,
                )
                if len(kinds) > 1
                else None
            )
            from aeroride.core.rig_indexes import rig_indexes

            idx = rig_indexes(
                road=runs[0],
                sweep=rt.sweep if rt else None,
                kerb=rt.kerb if rt else None,
                weights=weights,
                references=refs,
            )
            results = {
                "road": runs[0],
                "sweep": rt.sweep if rt else None,
                "kerb": rt.kerb if rt else None,
            }
        else:
            rt = rig_test(
                car,
                speed,
                inputs=kinds,
                road=road,
                road_duration=args.duration,
                seed=args.seed,
                road_scale=args.road_scale,
                sweep=sweep_in,
                kerb=kerb_in,
                weights=weights,
                references=refs,
                **kwargs,
            )
            idx = rt.indexes
            results = {"road": rt.road, "sweep": rt.sweep, "kerb": rt.kerb}
        con.print(f"Speed {speed * 3.6:.0f} km/h; runs: {', '.join(kinds)}")
        _print_indexes(con, idx)
        options = dict(
            road=road.name if not args.profile else f"profile {args.profile}",
            road_scale=args.road_scale,
            duration_s=args.duration,
            seed=args.seed,
            step_ms=args.step,
            aero=kwargs["aero"],
            aero_on_road=args.aero_on_road,
        )
        p = c.write_output(
            "JSON", out / "indexes.json", write_json, _indexes_dict(car, speed, idx, kinds, options)
        )
        con.print(f"Wrote {p}")
        for kind, r in results.items():
            if r is None:
                continue
            p = c.write_output("CSV", out / f"{kind}_time_history.csv", write_csv, *history_rows(r))
            con.print(f"Wrote {p}")
            if not args.no_figures:
                from aeroride.rig_plots import time_histories

                _save(time_histories(r), out / f"{kind}_time_history.png", con)
        if results.get("sweep") is not None:
            _sweep_outputs(results["sweep"], car, speed, out, con, args.no_figures)
    if args.compare_linear:
        _compare(args, car, con, out, kwargs)
    return 0


def _sweep_outputs(r, car, speed, out, con, no_figures) -> None:
    from aeroride.core.rig_indexes import linear_sweep_response, sweep_response

    sr = sweep_response(r)
    lin = linear_sweep_response(car, speed, sr.freq)
    h, pitch_lin = lin.contact, lin.pitch
    header = [
        "frequency_Hz",
        "heave_gain",
        "pitch_coupling",
        "contact_gain_front_N_per_mm",
        "contact_gain_rear_N_per_mm",
        "ride_height_gain_front",
        "ride_height_gain_rear",
        "linear_contact_gain_front_N_per_mm",
        "linear_contact_gain_rear_N_per_mm",
        "linear_pitch_coupling",
    ]
    cols = np.column_stack(
        [
            sr.freq,
            np.abs(sr.heave),
            sr.coupling,
            np.abs(sr.contact) * 1e-3,
            np.abs(sr.ride_height),
            np.abs(h) * 1e-3,
            lin.coupling,
        ]
    )
    rows = [[f"{x:.6g}" for x in row] for row in cols]
    p = c.write_output("CSV", out / "sweep_response.csv", write_csv, header, rows)
    con.print(f"Wrote {p}")
    if not no_figures:
        from aeroride.rig_plots import sweep_response as plot_sweep

        _save(plot_sweep(sr, linear=(sr.freq, h, pitch_lin)), out / "sweep_response.png", con)
