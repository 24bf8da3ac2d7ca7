"""``aeroride rig [CAR]``: the virtual seven-post rig (docs/rig.md).

Runs the non-linear car at one speed on a random road, the in-phase sine sweep and a kerb strike
(or one of them), writes the time histories (CSV), the indexes (JSON) and the figures (PNG) to
``--out`` (through :class:`~aeroride.io.outputs.OutputDir`: all files or none); with
``--compare-linear`` the contact-load RMS of the rig against the linearised model at a sweep of
speeds. Parse, call :mod:`aeroride.core.rig`, print.
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

from aeroride.cli import _common as c
from aeroride.cli._options import (
    SPEEDS_HELP,
    add_clearance_argument,
    add_force_argument,
    clearance_from_args,
    with_clearance,
)
from aeroride.core.car import AERO_DATUMS
from aeroride.core.conventions import DEFAULT_BAND, to_kph
from aeroride.errors import AeroRideWarning
from aeroride.io.export import write_csv, write_json
from aeroride.io.outputs import OutputDir
from aeroride.io.rig_export import (
    engineering_columns,
    engineering_value,
    history_rows,
    load_weights,
)
from aeroride.io.rig_export import indexes_dict as _indexes_dict
from aeroride.text import printable

# the format part of the shared --speeds help (the default there is the analysis grid's)
SPEEDS_FORMAT = SPEEDS_HELP.partition("; default")[0]
HELP = "virtual seven-post rig: non-linear time-domain runs, rig indexes, linear vs non-linear"
INPUTS = ("road", "sweep", "kerb", "all")
DEFAULT_OUT = "aeroride-rig"


# (flag, default, help) of the options that take a value as text
TEXT_OPTIONS = (
    ("--speed", "200 km/h", 'rig speed with its unit, default "200 km/h"'),
    ("--sweep-velocity", "30 mm/s", 'peak post velocity, default "30 mm/s"'),
    ("--kerb-height", "25 mm", 'kerb step height, default "25 mm"'),
    ("--kerb-ramp", "200 mm", 'kerb ramp length, default "200 mm"'),
    (
        "--speeds",
        "25:225:25",
        "speeds of --compare-linear: " + SPEEDS_FORMAT + "; default 25:225:25",
    ),
    ("--weights", None, "TOML file of weights and reference scales of the overall index"),
)
# metavars spelled as the other commands spell them
METAVARS = {
    "--speed": "SPEED",
    "--speeds": "SPEC",
    "--weights": "TOML",
    "--sweep-velocity": "VELOCITY",
    "--kerb-height": "LENGTH",
    "--kerb-ramp": "LENGTH",
    "--duration": "S",
    "--road-scale": "FACTOR",
    "--sweep-time": "S",
    "--dt": "MS",
    "--small-scale": "FACTOR",
}
MILLISECONDS = c.number_in("--dt", "ms", "a time step", "1 ms", zero=True)
# (flag, default, type, help); zero and negative values are judged where they are used
NUMBER_OPTIONS = (
    (
        "--duration",
        60.0,
        c.number_in("--duration", "s", "a time", "60 s", zero=True),
        'random-road record length [s; "2 min"], default 60',
    ),
    ("--road-scale", 1.0, float, "road amplitude factor, default 1"),
    (
        "--sweep-time",
        60.0,
        c.number_in("--sweep-time", "s", "a time", "60 s", zero=True),
        'sweep length [s; "90 s"], default 60',
    ),
    ("--dt", 1.0, MILLISECONDS, 'integration time step [ms; "0.5 ms"], default 1'),
    (
        "--small-scale",
        0.01,
        float,
        "--compare-linear also on the road scaled by this factor, its 'small F/R' columns: "
        "the ratio rig/linear there (default 0.01; 0: no)",
    ),
)
# (title, column of LinearComparison.columns, format, factor) of the printed comparison
COMPARE_TABLE = (
    ("speed\nkm/h", "speed_kph", ".0f", 1.0),
    ("rig F\nN", "rms_rig_front_N", ".0f", 1.0),
    ("lin F\nN", "rms_linear_front_N", ".0f", 1.0),
    ("ratio F", "ratio_front", ".3f", 1.0),
    ("rig R\nN", "rms_rig_rear_N", ".0f", 1.0),
    ("lin R\nN", "rms_linear_rear_N", ".0f", 1.0),
    ("ratio R", "ratio_rear", ".3f", 1.0),
    ("3 s.e.\n%", "se3", ".1f", 1.0),
    ("off F\n%", "lift_off_share_front", ".1f", 100.0),
    ("off R\n%", "lift_off_share_rear", ".1f", 100.0),
    ("small F", "small_ratio_front", ".4f", 1.0),
    ("small R", "small_ratio_rear", ".4f", 1.0),
)
# Table labels of indexes whose JSON key reads as something else (the keys stay as they are)
LABELS = {"min_ride_height": "ride_height_lost (min_ride_height)"}
FLAGS = (
    (
        "--aero-on-road",
        "aeromap at the ride height above the posts (the same as --aero-datum road), over "
        "the car's aero.datum",
    ),
    ("--steady-aero", "constant quasi-static aero loads (a rig's air-spring actuators)"),
    ("--compare-linear", "contact-load RMS of the rig vs the linearised model at --speeds"),
    ("--no-figures", "write no PNG"),
)


class _Formatter(argparse.HelpFormatter):
    """``--sweep-range LO HI`` shown as ``--band`` shows its pair (it also takes one "LO:HI")."""

    def _format_args(self, action, default_metavar):
        if action.dest == "sweep_range":
            return "LO HI"
        return super()._format_args(action, default_metavar)


def _add_sweep_range(p) -> None:
    """``--sweep-range LO HI`` as ``--band`` (one "LO:HI" word, its older form, too)."""
    p.add_argument(
        "--sweep-range",
        nargs="+",
        default=["0.5", "30"],
        metavar="LO HI",
        help='band of the sine sweep [Hz, or with a unit: "30 Hz"], written as --band (default '
        '0.5 30; the older "LO:HI" in one word works too)',
    )


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "rig", help=HELP, description=HELP + " (seed section 1.1).", formatter_class=_Formatter
    )
    c.add_car_argument(p)
    p.add_argument(
        "--input",
        choices=INPUTS,
        help="which run (default all three, with the overall index; none with --compare-linear)",
    )
    c.add_out_argument(p, DEFAULT_OUT, "rig output")
    add_force_argument(p)
    add_clearance_argument(p)
    p.add_argument(
        "--rng-seed",
        type=int,
        default=0,
        dest="seed",
        metavar="N",
        help="random seed of the road's phases, default 0",
    )
    c.add_road_arguments(p)
    # the old name of --road-profile, hidden (a road profile CSV is played on the posts)
    p.add_argument("--profile", dest="road_profile", help=argparse.SUPPRESS)
    for flag, text_default, text in TEXT_OPTIONS:
        p.add_argument(flag, default=text_default, metavar=METAVARS[flag], help=text)
    for flag, number_default, kind, text in NUMBER_OPTIONS:
        dest = {"--dt": "step"}.get(flag)  # args.step: the name the full car's rig reads
        kw = {"dest": dest} if dest else {}
        p.add_argument(
            flag, type=kind, default=number_default, metavar=METAVARS[flag], help=text, **kw
        )
    # the old names of --dt and --rng-seed, hidden (--step is a study's preset step elsewhere)
    p.add_argument("--step", type=MILLISECONDS, dest="step", default=1.0, help=argparse.SUPPRESS)
    p.add_argument("--seed", type=int, dest="seed", default=0, help=argparse.SUPPRESS)
    p.add_argument(
        "--band",
        nargs=2,
        type=c.HERTZ,
        default=list(DEFAULT_BAND),
        metavar=("LO", "HI"),
        help="frequency band [Hz] of --compare-linear: the road realisation and the linear RMS "
        f"(default {DEFAULT_BAND[0]:g} {DEFAULT_BAND[1]:g}, as analyze)",
    )
    _add_sweep_range(p)
    for flag, text in FLAGS:
        p.add_argument(flag, action="store_true", help=text)
    p.add_argument(
        "--aero-datum",
        choices=AERO_DATUMS,
        help='ride heights of the aeromap: "mean plane" or "road" (above the posts); default '
        "the car file's aero.datum, which this option (and --aero-on-road) overrides",
    )
    from aeroride.cli.fullcar import add_rig_arguments

    add_rig_arguments(p)  # a full-car file runs the seven-post rig on four posts
    p.set_defaults(func=run)


def _print_indexes(con, idx, caught=()) -> None:
    from aeroride.core.rig import SCORE_NAMES, UNITS

    t = c.table(con, "index", "value", "unit", "score\n-", "weight", title="Rig indexes")
    for name, v in idx.values.items():
        val, unit = engineering_value(name, v, UNITS)
        scored = name in SCORE_NAMES
        score, weight = idx.scores.get(name), idx.weights.get(name)
        extra = (c.fmt(score, ".3f"), c.fmt(weight, ".2g")) if scored else ("", "")
        t.add_row(LABELS.get(name, name), c.fmt(val, ".4g"), unit, *extra)
    c.print_table(con, t)
    con.print(f"Overall index (weighted mean of the scores, lower is better): {idx.overall:.3f}")
    grounded = getattr(idx, "grounded_runs", ())
    if grounded:
        runs = ", ".join(f"the {k} run" for k in grounded)
        con.print(
            f"NOT VALID: the overall index and the table are computed on a run with ground contact "
            f"({runs}): the car went on through the ground (warnings below)",
            style="bold red" if con.is_terminal else None,
        )
    c.print_warnings(con, [*idx.notes, *(str(w.message) for w in caught)])


def _check_runs(runs) -> None:
    for r in runs:
        if r is not None and r.diverged:
            raise c.CliError(
                f"the {r.input.kind} run at {to_kph(r.speed):.4g} km/h diverged at "
                f"t = {r.diverged_at:.4g} s: no output written; try a shorter --dt"
            )


def _figure(od: OutputDir, name: str, fig) -> None:
    from aeroride.plots.style import savefig

    od.write(name, savefig(fig))


def _compare(args, car, con, od: OutputDir, road, options) -> None:
    from aeroride.core.rig import compare_linear

    speeds = c.parse_speeds(args.speeds)
    speeds = speeds[speeds > 0]
    if speeds.size == 0:
        raise c.CliError("--speeds: no speed > 0 to compare at")
    kw = dict(duration=args.duration, seed=args.seed, options=options, band=c.band_from_args(args))
    cmp = compare_linear(car, speeds, road, scale=args.road_scale, **kw)
    small = None
    if args.small_scale > 0:
        small = compare_linear(car, speeds, road, scale=args.small_scale * args.road_scale, **kw)
    _check_runs([*cmp.runs, *(small.runs if small else ())])
    cols = dict(cmp.columns(small))
    cols["se3"] = 300 * cmp.sampling_error.max(axis=1)
    table = [t for t in COMPARE_TABLE if t[1] in cols]
    title = f"Contact-load RMS, rig vs linearised, {printable(road.name)} x {args.road_scale:g}"
    t = c.table(con, *(col[0] for col in table), labels=False, title=title)
    for k in range(speeds.size):
        t.add_row(*(c.fmt(cols[name][k] * scale, f) for _, name, f, scale in table))
    c.print_table(con, t)
    smalls = (
        f"; small F/R: the ratio rig/linear of the same runs on the road scaled by "
        f"{args.small_scale:g} (--small-scale), where the car stays near its linear range"
        if small is not None
        else ""
    )
    con.print(
        "ratio: rig RMS / linear RMS; 3 s.e.: three standard errors of an RMS from a Gaussian "
        f"record of this length (docs/rig.md); off: time with the tyre off the ground{smalls}"
    )
    c.print_warnings(con, _compare_notes(cmp.runs))
    csv = cmp.columns(small)
    rows = [[f"{v[k]:.6g}" for _, v in csv] for k in range(speeds.size)]
    write_csv(od.path("compare_linear.csv"), [n for n, _ in csv], rows)
    if not args.no_figures:
        from aeroride.plots.rig import linear_comparison

        _figure(od, "compare_linear.png", linear_comparison(cmp, small=small))


def _compare_notes(runs) -> list[str]:
    """Ground contact and lift-off of the comparison's runs, one line each over the speeds."""
    import numpy as np

    from aeroride.core.rig.indexes import LIFT_OFF_WARN_SHARE

    runs = [r for r in runs if not r.diverged]
    out = []
    low = [(float(r.ground_gap.min()), to_kph(r.speed)) for r in runs]
    hit = [(h, v) for h, v in low if h < 0]
    if hit:
        deep, at = min(hit)
        gc = 1e3 * runs[0].car.ground_clearance
        out.append(
            f"ground contact (clearance above the posts below the {gc:.1f} mm ground clearance) "
            f"at {_kph_list(v for _, v in hit)} km/h, deepest {-1e3 * deep:.3g} mm below it at "
            f"{at:.0f} km/h; the rig has no plank/skid model, so the car went on through the "
            "ground"
        )
    off = [(float(np.max(r.lift_off_share)), to_kph(r.speed)) for r in runs]
    off = [(x, v) for x, v in off if x > LIFT_OFF_WARN_SHARE]
    if off:
        most, at = max(off)
        out.append(
            f"tyres off the ground more than {100 * LIFT_OFF_WARN_SHARE:.0f} % of the time at "
            f"{_kph_list(v for _, v in off)} km/h (up to {100 * most:.3g} % at {at:.0f} km/h)"
        )
    return out


def _kph_list(speeds) -> str:
    return ", ".join(f"{v:.0f}" for v in speeds)


def _rig_options(args):
    from aeroride.core.rig import RigOptions

    return RigOptions(
        step=c.finite_positive(args.step, "--dt", "ms") * 1e-3,
        aero="steady" if args.steady_aero else "map",
        aero_on_road=_aero_on_road(args),
    )


def _aero_on_road(args) -> bool | None:
    """The datum options over the car's ``aero.datum``: True (road), False (mean plane) or
    None (the car's own). ``--aero-on-road`` is ``--aero-datum road``; the two cannot differ."""
    datum = getattr(args, "aero_datum", None)
    if args.aero_on_road:
        if datum == "mean plane":
            raise c.CliError(
                '--aero-on-road and --aero-datum "mean plane" contradict each other: give one'
            )
        return True
    return None if datum is None else datum == "road"


def _run_inputs(args, car, speed: float, kinds) -> dict:
    """The sweep, kerb and profile inputs of the options (the random road is rig_test's)."""
    from aeroride.core import rig

    f_lo, f_hi = c.parse_band(args.sweep_range, "--sweep-range", min_lo=0.1)
    sweep_time = c.finite_positive(args.sweep_time, "--sweep-time", "s")
    peak = c.parse_velocity(args.sweep_velocity, "--sweep-velocity")
    height = c.parse_length(args.kerb_height, "--kerb-height")
    ramp = c.parse_length(args.kerb_ramp, "--kerb-ramp") or 1e-3
    made: dict = dict(
        sweep=rig.SweepInput(f_start=f_lo, f_end=f_hi, sweep_time=sweep_time, peak_velocity=peak),
        kerb=rig.kerb_input(speed, car.wheelbase, height=height, ramp_length=ramp),
    )
    if args.road_profile and "road" in kinds:
        from aeroride.io.tables import read_profile

        x, z = read_profile(args.road_profile)
        try:
            made["profile"] = rig.profile_input(x, z, speed, car.wheelbase, duration=args.duration)
        except ValueError as e:
            raise c.CliError(f"{printable(args.road_profile)}: {e}") from None
    return made


def run(args) -> int:
    from aeroride.cli.fullcar import is_full_car_file, refuse_full_car_options, run_rig
    from aeroride.errors import AeroRideWarning

    clearance_from_args(args)  # a bad length fails before the car is loaded
    if not args.no_figures:  # before the runs, not after
        c.require_extra("matplotlib", "rig", "or --no-figures")
    if is_full_car_file(args.car):
        if args.clearance is not None:
            raise c.CliError("--clearance: the full-car rig takes the clearance of its car file")
        return run_rig(args)
    refuse_full_car_options(args, "rig")

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", AeroRideWarning)
        return _run(args, caught)


def _run(args, caught) -> int:
    car = with_clearance(c.load_car_arg(args), args)
    speed = c.parse_one_speed(args.speed, "--speed")
    beyond = c.top_speed_note(car, speed, "--speed")
    if beyond:  # printed with the run's warnings
        warnings.warn(beyond, AeroRideWarning, stacklevel=1)
    for flag, zero in (("--duration", False), ("--road-scale", False), ("--small-scale", True)):
        c.finite_positive(getattr(args, flag[2:].replace("-", "_")), flag, "-", zero=zero)
    road, _ = c.road_from_args(args)
    weights, refs = load_weights(args.weights)
    options = _rig_options(args)
    con = c.console()
    con.print(f"Car: {printable(car.name)}   File: {printable(c.car_source(car))}")
    which = args.input or (None if args.compare_linear else "all")
    out = Path(args.out)
    with OutputDir(out, "rig", force=args.force, main=None) as od:
        if which is not None:
            kinds = ("road", "sweep", "kerb") if which == "all" else (which,)
            _rig_runs(args, con, od, car, speed, kinds, road, (weights, refs), options, caught)
        if args.compare_linear:
            _compare(args, car, con, od, road, options)
    con.print(c.wrote_line((p.name for p in od.written), out))
    return 0


def _rig_runs(args, con, od, car, speed, kinds, road, weighting, options, caught) -> None:
    """The road, sweep and kerb runs of the options: run, print, write."""
    from aeroride.core.rig import rig_test

    kw = dict(road=road, road_duration=args.duration, seed=args.seed, road_scale=args.road_scale)
    kw.update(weights=weighting[0], references=weighting[1], options=options)
    rt = rig_test(car, speed, inputs=kinds, **kw, **_run_inputs(args, car, speed, kinds))
    results = {"road": rt.road, "sweep": rt.sweep, "kerb": rt.kerb}
    _check_runs(results.values())
    con.print(f"Speed {to_kph(speed):.0f} km/h; runs: {', '.join(kinds)}")
    _print_indexes(con, rt.indexes, caught)
    opts = dict(road=f"profile {args.road_profile}" if args.road_profile else road.name)
    opts.update(road_scale=args.road_scale, duration_s=args.duration, seed=args.seed)
    opts.update(step_ms=args.step, aero=options.aero, aero_on_road=options.on_road(car))
    opts.update(aero_datum=options.datum(car))
    write_json(od.path("indexes.json"), _indexes_dict(car, speed, rt.indexes, kinds, opts))
    for kind, r in results.items():
        if r is None:
            continue
        write_csv(od.path(f"{kind}_time_history.csv"), *clear_names(*history_rows(r)))
        if not args.no_figures:
            from aeroride.plots.rig import time_histories

            _figure(od, f"{kind}_time_history.png", time_histories(r))
    if rt.sweep is not None:
        _sweep_outputs(rt.sweep, car, speed, od, args.no_figures)


# Columns of a run's time history added at its end under the names analyze uses (the columns
# before them keep their names and meanings): (new name, the column it repeats)
CLEAR_NAMES = tuple(
    pair
    for ax in ("front", "rear")
    for pair in (
        (f"ride_height_above_post_{ax}_mm", f"clearance_{ax}_mm"),
        (f"height_above_mean_plane_{ax}_mm", f"ride_height_{ax}_mm"),
    )
)


def clear_names(header: list[str], rows: list[list[str]]) -> tuple[list[str], list[list[str]]]:
    """A time history with :data:`CLEAR_NAMES` appended: ``ride_height_above_post_*`` (the ride
    height above the road under the wheel, as ``analyze`` and ``static`` mean it; the older
    column calls it ``clearance_*``) and ``height_above_mean_plane_*`` (what the older
    ``ride_height_*`` column holds: the height above the mean plane of the road)."""
    where = [header.index(old) for _, old in CLEAR_NAMES if old in header]
    if len(where) != len(CLEAR_NAMES):
        return header, rows
    return (
        [*header, *(new for new, _ in CLEAR_NAMES)],
        [[*row, *(row[i] for i in where)] for row in rows],
    )


def _sweep_outputs(r, car, speed, od: OutputDir, no_figures: bool) -> None:
    from aeroride.core.rig import linear_sweep_response, sweep_response

    sr = sweep_response(r)
    lin = linear_sweep_response(car, speed, sr.freq, datum=r.aero_datum)
    write_csv(od.path("sweep_response.csv"), *engineering_columns(sr.columns(lin)))
    if not no_figures:
        from aeroride.plots.rig import sweep_response as plot_sweep

        _figure(od, "sweep_response.png", plot_sweep(sr, linear=(sr.freq, lin.contact, lin.pitch)))
