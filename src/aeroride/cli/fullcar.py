"""``aeroride analyze-full [CAR]``: the full car's contact-load RMS and RHPI per corner and axle.

Registered by adding ``"fullcar"`` to ``SUBCOMMANDS`` in :mod:`aeroride.cli.main`. The car file
is a full-car file (``docs/full-car.md``); the left and right wheel tracks are related by the
isotropic road's coherency unless ``--coherence`` gives a constant one.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from aeroride.cli import _common as c
from aeroride.cli._options import (
    add_clearance_argument,
    add_linearisation_argument,
    clearance_from_args,
    linearisation_from_args,
    output_path,
)
from aeroride.core.fullcar import analyze_full
from aeroride.io.export import full_car_dict, plain, write_json
from aeroride.io.fullcar import load_full_car
from aeroride.text import printable

HELP = "full car (roll, bars, two wheel tracks): contact-load RMS and RHPI per corner and axle"
_SHORT = ("FL", "FR", "RL", "RR")
_MODE_SHORT = ("heave", "pitch", "roll", "hop F", "tramp F", "hop R", "tramp R")


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("analyze-full", help=HELP, description=HELP + ".")
    p.add_argument(
        "car",
        nargs="?",
        metavar="CAR",
        default=None,
        help="full-car file (TOML, docs/full-car.md); default: the built-in F3 full car",
    )
    c.add_circuit_arguments(p)
    c.add_analysis_arguments(p)
    add_linearisation_argument(p)
    p.add_argument(
        "--coherence",
        default="isotropic",
        metavar="RHO",
        help='left/right coherency of the road: "isotropic" (default, Kamash and Robson) or '
        "a number in [-1, 1] (1: identical tracks, 0: independent, -1: mirrored)",
    )
    add_clearance_argument(p)
    p.add_argument("--json", metavar="PATH", type=output_path, help="write the results as JSON")
    p.set_defaults(func=run)


def _coherence(text: str):
    if text.strip().lower() == "isotropic":
        return "isotropic"
    try:
        value = float(text)
    except ValueError:
        raise c.CliError(
            f'--coherence: expected "isotropic" or a number in [-1, 1], got "{printable(text)}"'
        ) from None
    if not -1.0 <= value <= 1.0:
        raise c.CliError(f"--coherence: a coherency lies in [-1, 1], got {value:g}")
    return value


def rhpi_table(con, res):
    r = res.rhpi
    u = c.RHPI_UNIT
    t = c.table(
        con,
        "circuit",
        *(f"RHPI {s}\n{u}" for s in _SHORT),
        f"RHPI F axle\n{u}",
        f"RHPI R axle\n{u}",
        f"RHPI car\n{u}",
        title="Road Holding Performance Index per corner, axle and car (lower is better)",
    )
    for i, circ in enumerate(r.circuits):
        t.add_row(
            printable(circ.name),
            *(c.fmt_rhpi(v) for v in (*r.corner[i], *r.axle[i], r.car[i])),
        )
    return t


def rhpi_t_table(con, res):
    """RHPI_t per corner, axle and car [N], each circuit on its own road."""
    from aeroride.cli.analyze import road_label

    r = res.rhpi
    t = c.table(
        con,
        "circuit",
        "road",
        *(f"RHPI_t {s}\nN" for s in _SHORT),
        "RHPI_t F axle\nN",
        "RHPI_t R axle\nN",
        "RHPI_t car\nN",
        title="Time-weighted RHPI_t per corner, axle and car on each circuit's own road "
        "(lower is better)",
    )
    for i, circ in enumerate(r.circuits):
        t.add_row(
            printable(circ.name),
            road_label(circ, res.response.road),
            *(c.fmt(v, ".0f") for v in (*r.corner_t[i], *r.axle_t[i], r.car_t[i])),
        )
    return t


def speed_table(con, res):
    resp, md = res.response, res.modes
    t = c.table(
        con,
        "speed\nkm/h",
        *(f"RMS {s}\nN" for s in _SHORT),
        "RMS F axle\nN",
        "RMS R axle\nN",
        *(f"{name}\nHz" for name in _MODE_SHORT),
        title="Per speed: contact-load RMS and modes",
        labels=False,
    )
    for i, v in enumerate(resp.speed_kph):
        t.add_row(
            c.fmt(v, ".0f"),
            *(c.fmt(x, ".0f") for x in (*resp.rms_corner[i], *resp.rms_axle[i])),
            *(c.fmt(f, ".2f") for f in md.frequency[i]),
        )
    return t


def ride_height_table(con, res):
    """Per speed and corner: the dynamic ride height's mean +- RMS [mm] and P(ground contact)."""
    rh = res.ride_height
    t = c.table(
        con,
        "speed\nkm/h",
        *(f"{s} ride height\nmm" for s in _SHORT),
        *(f"P(ground) {s}\n%" for s in _SHORT),
        title=f"Per speed: ride height above the road, mean +- RMS, and P(ground contact) at "
        f"{rh.ground_clearance * 1e3:.1f} mm clearance",
        labels=False,
    )
    for i, v in enumerate(rh.speed_kph):
        cells = [
            c.fmt(m * 1e3, ".1f") + ("" if not np.isfinite(r) else f" +- {r * 1e3:.1f}")
            for m, r in zip(rh.mean[i], rh.rms[i], strict=True)
        ]
        t.add_row(
            c.fmt(v, ".0f"),
            *cells,
            *(c.fmt(100 * p, ".1f") for p in rh.ground_contact_probability[i]),
        )
    return t


def result_dict(res) -> dict:
    """The results as plain JSON values (:func:`aeroride.io.export.full_car_dict`)."""
    return full_car_dict(res)


def run(args) -> int:
    gap = clearance_from_args(args)  # a bad --clearance fails before anything is done
    full = load_full_car(args.car)
    if gap is not None:
        full = dataclasses.replace(full, car=dataclasses.replace(full.car, ground_clearance=gap))
    circuits = c.circuits_from_args(args)
    road, road_text = c.road_from_args(args)
    band = c.band_from_args(args)
    speeds = c.speeds_from_args(args, circuits)
    coh = _coherence(args.coherence)
    mode = linearisation_from_args(args)
    res = analyze_full(
        full, circuits, road=road, coherence=coh, band=band, speeds=speeds, linearisation=mode
    )
    con = c.console()
    con.print(f"Car: {printable(full.car.name)}   File: {printable(c.car_source(full.car))}")
    con.print(f"{road_text}; left/right coherency: {coh}; {mode} linearisation")
    con.print(
        f"Band {band[0]:g}-{band[1]:g} Hz on {res.response.frequency_points} frequency points"
    )
    con.print()
    c.print_table(con, rhpi_table(con, res))
    if res.rhpi.circuits:
        con.print()
        c.print_table(con, rhpi_t_table(con, res))
    con.print()
    c.print_table(con, speed_table(con, res))
    con.print()
    c.print_table(con, ride_height_table(con, res))
    c.print_warnings(con, res.warnings)
    if args.json:
        path = c.write_output("JSON", args.json, write_json, result_dict(res))
        con.print(f"Wrote {path}")
    return 0


# --------------------------------------------------------------------------------------------
# ``aeroride rig`` with a full-car file: the seven-post rig of the full car (docs/full-car.md)

RIG_KINDS = {"road": "road", "sweep": "sine", "kerb": "kerb"}  # --input -> full-car run
KERB_SIDES = ("left", "right", "both")


def is_full_car_file(path) -> bool:
    """True when ``path`` is a car file with full-car keys (``chassis.roll_inertia`` or a
    ``track_width``); None (the built-in half car) and unreadable files are not."""
    import tomllib
    from pathlib import Path

    if path is None:
        return False
    try:
        doc = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False  # the half car's loader says what is wrong with it
    tables = [doc.get(k) for k in ("chassis", "front", "rear")]
    keys = {k for t in tables if isinstance(t, dict) for k in t}
    return bool(keys & {"roll_inertia", "track_width"})


# (dest, flag, default or the values a half car may take) of the options that only a full-car
# file uses, per command
FULL_CAR_ONLY = {
    "rig": (
        ("kerb_side", "--kerb-side", ("left", "both")),  # both: the half car's own strike
        ("road_profile_right", "--road-profile-right", None),
        ("coherence", "--coherence", "isotropic"),
        ("aero_downforce", "--aero-downforce", None),
        ("aero_balance", "--aero-balance", None),
        ("aero_roll_moment", "--aero-roll-moment", None),
    ),
    "report": (("rig_speed", "--rig-speed", None), ("coherence", "--coherence", "isotropic")),
    "optimise": (("coherence", "--coherence", "isotropic"),),
}


def refuse_full_car_options(args, command: str) -> None:
    """A CliError if a full-car-only option of ``command`` is given with a half-car file: it
    would change nothing, and saying nothing would let the user believe it did."""
    from aeroride.io.fullcar import example_full_car_path

    for dest, flag, default in FULL_CAR_ONLY[command]:
        allowed = default if isinstance(default, tuple) else (default,)
        if getattr(args, dest, allowed[0]) not in allowed:
            what = "the built-in example" if args.car is None else printable(str(args.car))
            raise c.CliError(
                f"{flag} applies to a full-car file; {what} is a half car (a full-car file adds "
                f"roll_inertia and track_width, docs/full-car.md; the example: "
                f"{printable(str(example_full_car_path()))})"
            )


def add_rig_arguments(p) -> None:
    """The full car's options of ``aeroride rig`` (the half car's options keep their names)."""
    p.add_argument(
        "--kerb-side",
        choices=KERB_SIDES,
        default="left",
        help="full car: the kerb strike under the front wheel of this side, then the same-side "
        "rear a wheelbase later (the seed's); both: the half car's strike (default left)",
    )
    p.add_argument(
        "--road-profile-right",
        metavar="CSV",
        help="full car: the right track's measured profile (--road-profile is the left one; "
        "without this option both tracks play --road-profile)",
    )
    p.add_argument(
        "--coherence",
        default="isotropic",
        metavar="RHO",
        help='full car: left/right coherency of the random road: "isotropic" (default) or a '
        "number in [-1, 1]",
    )
    p.add_argument(
        "--aero-downforce",
        metavar="FORCE",
        help='full car: the actuators hold this total downforce ("4000 N"; implies held aero '
        "loads, --steady-aero)",
    )
    p.add_argument(
        "--aero-balance",
        type=float,
        metavar="SHARE",
        help="full car: front share of the held downforce, 0-1 (implies held aero loads)",
    )
    p.add_argument(
        "--aero-roll-moment",
        metavar="MOMENT",
        help='full car: roll moment of the front actuators ("300 N*m", left side up; implies '
        "held aero loads)",
    )


def _rig_aero(args):
    from aeroride.core.fullcar.rig import RigAero
    from aeroride.io.units import CarFileError, quantity, ureg

    force = None
    if args.aero_downforce is not None:
        try:
            force = quantity(args.aero_downforce, "force", "--aero-downforce", "")
        except CarFileError as e:
            raise c.CliError(f"--aero-downforce: {e.message}") from None
    moment = 0.0
    if args.aero_roll_moment is not None:
        try:
            moment = float(ureg.Quantity(args.aero_roll_moment).to("N*m").magnitude)
        except Exception:  # pint raises many kinds
            raise c.CliError(
                '--aero-roll-moment: expected a moment such as "300 N*m", got '
                f'"{printable(args.aero_roll_moment)}"'
            ) from None
    balance = args.aero_balance
    if balance is not None and not 0.0 <= balance <= 1.0:
        raise c.CliError(f"--aero-balance: a front share lies in [0, 1], got {balance:g}")
    held = args.steady_aero or force is not None or balance is not None or moment != 0.0
    if not held:
        return RigAero()
    try:
        return RigAero("loads", downforce=force, balance=balance, roll_moment=moment)
    except ValueError as e:
        raise c.CliError(str(e)) from None


def _refuse_half_car_only(args) -> None:
    for flag, on in (
        ("--compare-linear", args.compare_linear),
        ("--aero-on-road", args.aero_on_road),
    ):
        if on:
            raise c.CliError(f"{flag}: not available for a full-car file (half car only)")


def _profiles(args, full, speed):
    from aeroride.core.fullcar.inputs import profile_tracks
    from aeroride.io.tables import read_profile

    left = read_profile(args.road_profile)
    right = read_profile(args.road_profile_right) if args.road_profile_right else left
    try:
        return profile_tracks(full, left, right, speed, duration=args.duration)
    except ValueError as e:
        raise c.CliError(f"{printable(args.road_profile)}: {e}") from None


def _rig_test(args, full, speed, kinds, road, weights):
    from aeroride.core.fullcar.rig_indexes import full_rig_test

    f_lo, f_hi = c.parse_band(args.sweep_range, "--sweep-range", min_lo=0.1)
    if args.road_profile_right and not args.road_profile:
        raise c.CliError("--road-profile-right needs --road-profile (the left track)")
    profile = _profiles(args, full, speed) if args.road_profile and "road" in kinds else None
    return full_rig_test(
        full,
        speed,
        inputs=kinds,
        road=road,
        coherency=_coherence(args.coherence),
        road_duration=args.duration,
        seed=args.seed,
        road_scale=args.road_scale,
        profile=profile,
        sine_freq=np.geomspace(f_lo * 1.2, f_hi / 1.05, 12),
        sine_velocity=c.parse_velocity(args.sweep_velocity, "--sweep-velocity"),
        kerb_side=args.kerb_side,
        kerb_height=c.parse_length(args.kerb_height, "--kerb-height"),
        kerb_ramp=c.parse_length(args.kerb_ramp, "--kerb-ramp") or 1e-3,
        aero=_rig_aero(args),
        step=c.finite_positive(args.step, "--dt", "ms") * 1e-3,
        weights=weights[0],
        references=weights[1],
    )


def run_rig(args) -> int:
    """``aeroride rig FULL_CAR_FILE ...``: road, stepped sines and kerb strike on four posts."""
    import warnings
    from pathlib import Path

    from aeroride.errors import AeroRideWarning
    from aeroride.io.outputs import OutputDir
    from aeroride.io.rig_export import load_weights

    _refuse_half_car_only(args)
    full = load_full_car(args.car)
    speed = c.parse_one_speed(args.speed, "--speed")
    for flag in ("--duration", "--road-scale"):
        c.finite_positive(getattr(args, flag[2:].replace("-", "_")), flag, "-")
    road, _ = c.road_from_args(args)
    weights = load_weights(args.weights)
    which = args.input or "all"
    kinds = tuple(RIG_KINDS.values()) if which == "all" else (RIG_KINDS[which],)
    con = c.console()
    con.print(
        f"Car: {printable(full.car.name)} (full car)   File: {printable(c.car_source(full.car))}"
    )
    out = Path(args.out)
    with OutputDir(out, "rig", force=args.force, main=None) as od:  # refused before the runs
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", AeroRideWarning)
            rt = _rig_test(args, full, speed, kinds, road, weights)
        _print_rig(con, rt, speed, kinds, [str(w.message) for w in caught])
        _write_rig(od, args, full, speed, rt, kinds)
    con.print(c.wrote_line((p.name for p in od.written), out))
    return 0


def _print_rig(con, rt, speed, kinds, caught) -> None:
    from aeroride.cli.rig import LABELS
    from aeroride.core.fullcar.rig_indexes import CORNER_SHORT, FULL_UNITS
    from aeroride.core.rig import SCORE_NAMES
    from aeroride.io.rig_export import engineering_value

    idx = rt.indexes
    aero = "aeromap" if _mode(rt) == "map" else "held loads (actuators)"
    con.print(f"Speed {speed * 3.6:.0f} km/h; runs: {', '.join(kinds)}; aero: {aero}")
    t = c.table(con, "index", "value", "unit", "score\n-", "weight", title="Rig indexes (axles)")
    for name, v in idx.values.items():
        if name[-2:] in CORNER_SHORT:
            continue
        val, unit = engineering_value(name, v, FULL_UNITS)
        unit = "N/mm" if unit == "N/m" else unit
        val = val * 1e-3 if FULL_UNITS.get(name) == "N/m" else val
        extra = (c.fmt(idx.scores.get(name), ".3f"), c.fmt(idx.weights.get(name), ".2g"))
        shown = LABELS.get(name, name)  # the half car's labels (the JSON keys stay)
        t.add_row(shown, c.fmt(val, ".4g"), unit, *(extra if name in SCORE_NAMES else ("", "")))
    c.print_table(con, t)
    table = idx.corner_table()
    if table:
        t = c.table(con, "index", *CORNER_SHORT, "unit", title="Per corner")
        for base, row in table.items():
            unit = FULL_UNITS.get(f"{base}_FL", "-")
            scale, shown = (1e3, "mm") if unit == "m" else (1.0, unit)
            t.add_row(LABELS.get(base, base), *(c.fmt(x * scale, ".4g") for x in row), shown)
        c.print_table(con, t)
    con.print(f"Overall index (weighted mean of the scores, lower is better): {idx.overall:.3f}")
    c.print_warnings(con, [*idx.notes, *caught])


def _mode(rt) -> str:
    return rt.options.get("aero", "map")


def _history(run) -> tuple[list[str], list[list[str]]]:
    """One run's time history as CSV columns in engineering units."""
    from aeroride.core.fullcar.rig_indexes import CORNER_SHORT
    from aeroride.io.rig_export import engineering_columns

    s = run.sim
    cols = [("time_s", s.time)]
    for name, arr in (("post", s.road), ("ride_height", s.ride_height), ("travel", s.wheel_travel)):
        cols += [(f"{name}_{c}_m", arr[:, i]) for i, c in enumerate(CORNER_SHORT)]
    cols += [(f"contact_load_{c}_N", s.contact_load[:, i]) for i, c in enumerate(CORNER_SHORT)]
    cols += [("heave_m", s.q[:, 0]), ("pitch_rad", s.q[:, 1]), ("roll_rad", s.q[:, 2])]
    return engineering_columns(cols)


def _sine_columns(res, lin):
    from aeroride.core.fullcar.rig_indexes import CORNER_SHORT

    cols = [("frequency_Hz", next(iter(res.values())).freq)]
    for name, r in res.items():
        cols += [(f"{name}_heave_gain", np.abs(r.q[:, 0])), (f"{name}_pitch_rad_per_m", np.abs(r.q[:, 1])),  # noqa: E501
                 (f"{name}_roll_rad_per_m", np.abs(r.q[:, 2]))]  # fmt: skip
        cols += [
            (f"{name}_contact_{c}_N_per_m", np.abs(r.contact_load[:, i]))
            for i, c in enumerate(CORNER_SHORT)
        ]
        cols += [
            (f"{name}_linear_contact_{c}_N_per_m", np.abs(lin[name].contact_load[:, i]))
            for i, c in enumerate(CORNER_SHORT)
        ]
    return cols


def _write_rig(od, args, full, speed, rt, kinds) -> None:
    from aeroride.core.fullcar.rig import linear_sines
    from aeroride.io.export import write_csv, write_json
    from aeroride.io.rig_export import engineering_columns

    write_json(od.path("indexes.json"), rig_indexes_dict(full, speed, rt, kinds, args))
    plots = None if args.no_figures else _plots()
    for kind, run in (("road", rt.road), ("kerb", rt.kerb)):
        if run is None:
            continue
        write_csv(od.path(f"{kind}_time_history.csv"), *_history(run))
        if plots:
            od.write(f"{kind}_time_history.png", plots[1](plots[0].rig_time_history(run)))
    if rt.sine:
        freq = next(iter(rt.sine.values())).freq
        aero = _rig_aero(args)
        lin = linear_sines(full, speed, rt.sine.keys(), freq, aero=aero)
        write_csv(od.path("sine_response.csv"), *engineering_columns(_sine_columns(rt.sine, lin)))
        if plots:
            fine = np.geomspace(freq[0], freq[-1], 120)
            dense = linear_sines(full, speed, rt.sine.keys(), fine, aero=aero)
            lever = (0.5 * full.car.wheelbase, 0.25 * (full.track_front + full.track_rear))
            fig = plots[0].rig_sine_response(rt.sine, linear=dense, lever=lever)
            od.write("sine_response.png", plots[1](fig))


def _plots():
    from aeroride.plots import fullcar as pf
    from aeroride.plots.style import savefig

    return pf, savefig


def rig_indexes_dict(full, speed, rt, kinds, args) -> dict:
    """The full car's rig indexes as plain data (``indexes.json``), lengths in mm."""
    from aeroride import __version__
    from aeroride.core.fullcar.rig_indexes import FULL_UNITS
    from aeroride.io.rig_export import engineering_value

    idx = rt.indexes
    eng = {k: engineering_value(k, v, FULL_UNITS) for k, v in idx.values.items()}
    ref = {k: engineering_value(k, v, FULL_UNITS)[0] for k, v in idx.references.items()}
    options = dict(kerb_side=args.kerb_side, coherence=str(args.coherence), step_ms=args.step,
                   road_scale=args.road_scale, duration_s=args.duration, seed=args.seed,
                   aero=_mode(rt), road_profile=args.road_profile,
                   road_profile_right=args.road_profile_right)  # fmt: skip
    doc = dict(aeroride_version=__version__, car=full.car.name, full_car=True,
               speed_kph=speed * 3.6, runs=list(kinds), options=options,
               values={k: v for k, (v, _) in eng.items()},
               units={k: u for k, (_, u) in eng.items()}, scores=idx.scores,
               weights=idx.weights, references=ref, overall_index=idx.overall,
               lower_is_better=True, notes=list(idx.notes))  # fmt: skip
    return plain(doc)


# --------------------------------------------------------------------------------------------
# ``aeroride report`` with a full-car file: the full car's page (report/fullcar.py)


def run_report(args) -> int:
    """``aeroride report FULL_CAR_FILE``: the full car's analysis figures and page; with
    ``--rig-speed`` also its seven-post rig test at that speed (road, sines, kerb)."""
    from pathlib import Path

    from aeroride.cli._options import clearance_from_args, linearisation_from_args
    from aeroride.core.fullcar.rig_indexes import full_rig_test
    from aeroride.io.outputs import OutputDir
    from aeroride.report.fullcar import COMMAND, write_full_report

    gap = clearance_from_args(args)  # a bad --clearance fails before anything is done
    OutputDir(args.out, COMMAND, force=args.force).check()  # before the analysis, not after
    full = load_full_car(args.car)
    if gap is not None:  # the ground clearance the page's ground-contact figures judge
        full = dataclasses.replace(full, car=dataclasses.replace(full.car, ground_clearance=gap))
    circuits = c.circuits_from_args(args)
    road, _ = c.road_from_args(args)
    band = c.band_from_args(args)
    speeds = c.speeds_from_args(args, circuits)
    coh = _coherence(getattr(args, "coherence", "isotropic"))
    res = analyze_full(
        full,
        circuits,
        road=road,
        coherence=coh,
        band=band,
        speeds=speeds,
        linearisation=linearisation_from_args(args),
    )
    rig = None
    rig_speed = getattr(args, "rig_speed", None)
    if rig_speed:
        v = c.parse_one_speed(rig_speed, "--rig-speed")
        rig = full_rig_test(full, v, road=road, coherency=coh, road_duration=20.0)
    path = write_full_report(res, Path(args.out), rig=rig, force=args.force)
    con = c.console()
    c.print_warnings(con, res.warnings)
    names = sorted((p.name for p in path.parent.iterdir()), key=lambda n: (n != path.name, n))
    con.print(c.wrote_line(names, path.parent))
    con.print(f"Open {printable(path)}")
    return 0


def add_report_arguments(p) -> None:
    """The full car's options of ``aeroride report`` (used only with a full-car file)."""
    p.add_argument(
        "--rig-speed",
        metavar="SPEED",
        default=None,
        help='full car: add its seven-post rig test at this speed ("150 km/h")',
    )
    if "--coherence" not in p._option_string_actions:
        p.add_argument(
            "--coherence",
            default="isotropic",
            metavar="RHO",
            help='full car: left/right coherency of the road, "isotropic" or a number in [-1, 1]',
        )
