"""``aeroride lap [CAR] --circuit NAME|FILE``: the car's quasi-steady lap of a circuit.

The car file's ``[lap]`` section gives the grip, power and drag (docs/circuits.md); the line is
a built-in circuit (case-insensitive name) or a racing-line CSV file with x and y columns.
Prints the lap time and speed statistics; ``--json`` writes them with the speed over distance
and the time-at-speed histogram, ``--out`` the figures, the JSON and a CSV of the trace.
"""

from __future__ import annotations

import json

from aeroride.cli import _common as c
from aeroride.cli._options import OUT_RULE, add_force_argument, output_dir, output_path
from aeroride.core.conventions import to_kph
from aeroride.core.lap import LapResult, resample_line, simulate_lap
from aeroride.io.carfile import lap_parameters
from aeroride.io.export import plain, write_csv, write_json
from aeroride.io.outputs import OutputDir
from aeroride.io.tracks import load_track, track_names
from aeroride.text import printable

HELP = "quasi-steady lap of a circuit: lap time, speed over distance, time at each speed"
FIGURES = ("lap", "speed_trace", "track_map", "histogram")


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "lap",
        help=HELP,
        description=HELP + ". Built-in circuits: " + ", ".join(track_names()) + ".",
    )
    c.add_car_argument(p)
    p.add_argument(
        "--circuit",
        "--track",
        dest="track",
        required=True,
        metavar="NAME|FILE",
        help="a built-in circuit (Spa, monza, Hungaroring, ...) or a CSV file with x and y "
        "columns and their units (x_m,y_m), a closed loop, as --circuit of the other commands "
        "takes them (--track is the same option)",
    )
    p.add_argument(
        "--line",
        choices=("racing", "centre"),
        default="racing",
        help="for a built-in circuit: its racing line (default) or centre line",
    )
    p.add_argument("--json", metavar="PATH", type=output_path, help="write the lap as JSON")
    p.add_argument(
        "--out",
        "-o",
        metavar="DIR",
        default=None,
        type=output_dir,
        help="write the figures (PNG and SVG), lap.json and lap.csv into DIR (no default: "
        f"without --out the lap is printed and nothing is written; {OUT_RULE})",
    )
    add_force_argument(p)
    p.set_defaults(func=run)


def lap_dict(lap: LapResult) -> dict:
    """The lap's JSON: lap time, length, speed over distance, histogram and statistics."""
    return plain(
        {
            "lap_time_s": lap.lap_time,
            "distance_m": lap.length,
            "speed_kph": to_kph(lap.speed),
            "distance_grid_m": lap.distance,
            "time_share": lap.time_share,
            "speed_bins_kph": to_kph(lap.speed_bin_edges),
            "min_kph": to_kph(lap.min_speed),
            "median_kph": to_kph(lap.median_speed),
            "max_kph": to_kph(lap.max_speed),
        }
    )


def _trace_rows(lap: LapResult):
    header = ["distance_m", "speed_kph", "curvature_per_m", "x_m", "y_m"]
    g = lap.geometry
    rows = [
        [f"{s:.6g}", f"{to_kph(v):.6g}", f"{k:.6g}", f"{x:.6g}", f"{y:.6g}"]
        for s, v, k, x, y in zip(lap.distance, lap.speed, g.curvature, g.x, g.y, strict=True)
    ]
    return header, rows


def write_outputs(out, lap: LapResult, title: str, *, force: bool = False) -> list:
    """The figures, lap.json and lap.csv, committed together (:class:`OutputDir`)."""
    from aeroride.plots import lap as figs
    from aeroride.plots.style import savefig

    makers = {
        "lap": figs.lap_figure,
        "speed_trace": figs.speed_trace_figure,
        "track_map": figs.track_map_figure,
        "histogram": figs.histogram_figure,
    }
    with OutputDir(out, "lap", force=force) as od:
        od.write("lap.json", json.dumps(lap_dict(lap), indent=2) + "\n")
        write_csv(od.path("lap.csv"), *_trace_rows(lap))
        for name in FIGURES:
            fig = makers[name](lap, title)
            od.write(f"{name}.png", savefig(fig, "png", close_figure=False))
            od.write(f"{name}.svg", savefig(fig, "svg"))
    return list(od.written)


def run(args) -> int:
    if args.out:
        c.require_extra("matplotlib", "lap --out")  # before the lap, not after
        OutputDir(args.out, "lap", force=args.force).check()  # refuse before the lap, not after
    car = c.load_car_arg(args)
    params = lap_parameters(car)
    line = load_track(args.track, kind=args.line)
    lap = simulate_lap(car, resample_line(line.x, line.y, name=line.source), params)
    con = c.console()
    con.print(f"Car: {printable(car.name)}   File: {printable(c.car_source(car))}")
    con.print(f"Line: {printable(line.source)}, {lap.length:.0f} m")
    con.print(
        f"Grip {params.tyre_grip:g} (braking {params.braking_grip:g}), "
        f"{params.power / 1e3:.0f} kW at the wheels, CxS {params.drag_area:g} m^2, "
        f"top speed {to_kph(params.speed_cap(car.aero.air_density)):.0f} km/h"
    )
    con.print()
    m, s = divmod(lap.lap_time, 60.0)
    con.print(f"Lap time {int(m)}:{s:06.3f}   mean {to_kph(lap.mean_speed):.1f} km/h")
    con.print(
        f"Speed min {to_kph(lap.min_speed):.0f}, median {to_kph(lap.median_speed):.0f} (time), "
        f"max {to_kph(lap.max_speed):.0f} km/h"
    )
    c.print_warnings(con, lap.warnings)
    if args.json:
        path = c.write_output("JSON", args.json, write_json, lap_dict(lap))
        con.print(f"Wrote {path}")
    if args.out:
        written = write_outputs(args.out, lap, line.name, force=args.force)
        con.print(c.wrote_line((p.name for p in written), args.out))
    return 0
