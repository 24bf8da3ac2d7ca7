"""``aeroride correlate [CAR] --log FILE``: the quasi-static sweep against logged ride heights.

Reads the speed, the two laser ride heights and (when logged) the accelerations, curvature or
steering of a log (CSV or MDF4, :mod:`aeroride.io.logs`), keeps the straight-line steady-speed
samples, bins them by speed and fits the static ride heights (and with ``--fit-aero-scale`` a
factor on the downforce) that bring the sweep closest to the bins
(:mod:`aeroride.core.correlate`). Writes into ``--out``: ``correlation.png``,
``correlation.csv`` (one row per speed bin), ``correlation.json`` and ``fitted_car.toml``, the
car file with the fitted values (and, for a car with an ``aero.map`` grid and a fitted
downforce factor, ``aeromap_fitted.csv`` next to it).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from aeroride import __version__
from aeroride.cli import _common as c
from aeroride.cli._options import (
    CliError,
    add_force_argument,
    finite_positive,
    number_in,
    output_path,
)
from aeroride.core.conventions import KPH  # [m/s] per km/h
from aeroride.core.correlate import CorrelationResult, SteadyCriteria, correlate, steady_mask
from aeroride.core.quasistatic import AXLES
from aeroride.core.speed_distribution import speed_bins
from aeroride.io.carwrite import car_document, dumps_document
from aeroride.io.export import plain, write_csv, write_json
from aeroride.io.logs import DEFAULT_NAMES, LapLog, LoggedLap, read_log
from aeroride.io.outputs import OutputDir
from aeroride.io.tables import cell_number, parse_header, read_rows, read_text
from aeroride.io.variations import Scale, Set, Variation
from aeroride.text import printable

HELP = "fit the static ride heights (and downforce) to a log's laser ride heights"
FITTED_CAR = "fitted_car.toml"
FITTED_MAP = "aeromap_fitted.csv"
REQUIRED = ("ride_height_front", "ride_height_rear")
_FILTER = ("accel_long", "accel_lat", "curvature", "steer")


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("correlate", help=HELP, description=HELP + " (seed Fig. 4).")
    c.add_car_argument(p)
    p.add_argument("--log", required=True, metavar="FILE", help="the log: CSV or MDF4 (.mf4)")
    c.add_out_argument(p, "aeroride-correlate", "output")
    add_force_argument(p)
    p.add_argument("--lap", type=int, metavar="N", help="use lap N only (default: the whole log)")
    p.add_argument(
        "--channel",
        action="append",
        default=[],
        metavar="ROLE=NAME",
        help="the log's channel for a role (" + ", ".join(DEFAULT_NAMES) + ")",
    )
    p.add_argument(
        "--fit-aero-scale",
        action="store_true",
        help="also fit a factor on the downforce (balance unchanged)",
    )
    p.add_argument(
        "--bin-width",
        default="10 km/h",
        metavar="SPEED",
        help='width of the speed bins (default "10 km/h"; a bare number is in km/h)',
    )
    p.add_argument(
        "--max-accel",
        type=number_in("--max-accel", "m/s^2", "an acceleration", "1 m/s^2", zero=True),
        default=1.0,
        metavar="ACCEL",
        help="largest longitudinal and lateral acceleration of a steady sample [m/s^2; "
        '"0.1 g0" or "1 m/s^2"] (default 1)',
    )
    p.add_argument(
        "--json", metavar="PATH", type=output_path, help="also write correlation.json to PATH"
    )
    p.set_defaults(func=run)


def parse_channels(specs) -> dict[str, str]:
    """``["speed=vCar", ...]`` -> ``{"speed": "vCar"}``; a bad spec is a one-line error."""
    out = {}
    for spec in specs:
        role, sep, name = spec.partition("=")
        role, name = role.strip().lower(), name.strip()
        if not sep or not name or role not in DEFAULT_NAMES:
            raise CliError(
                f"--channel {printable(spec)!r}: expected ROLE=NAME with ROLE one of "
                f"{', '.join(DEFAULT_NAMES)}"
            )
        out[role] = name
    return out


def compute(args, car) -> tuple[CorrelationResult, tuple, str]:
    """Read the log, pick the lap, correlate; return (result, steady samples, what was used)."""
    width = c.parse_one_speed(str(args.bin_width), "--bin-width")
    accel = finite_positive(args.max_accel, "--max-accel", "m/s^2")
    criteria = SteadyCriteria(max_accel_long=accel, max_accel_lat=accel)
    log = read_log(args.log, channels=parse_channels(args.channel), require=REQUIRED)
    data: LapLog | LoggedLap = log
    used = "the whole log"
    if args.lap is not None:
        data = log.lap(args.lap)
        used = f"lap {data.number}"
    ch, v, t = data.channels, data.speed, data.time
    steady = {k: ch.get(k) for k in _FILTER}
    h = (ch["ride_height_front"], ch["ride_height_rear"])
    edges = speed_bins(float(np.nanmax(v)), width)
    res = correlate(car, v, *h, time=t, criteria=criteria, bin_edges=edges,
                    fit_aero_scale=args.fit_aero_scale, **steady)  # type: ignore[arg-type]  # fmt: skip
    mask = steady_mask(v, time=t, criteria=criteria, **steady)
    return res, (v[mask], h[0][mask], h[1][mask]), used


def fit_variations(res: CorrelationResult, doc: dict) -> list[Variation]:
    """The fit as car-file changes: the static ride heights set, every downforce and pitch
    moment term scaled (a map car's scale goes into its scaled map instead)."""
    out = [
        Variation(f"{ax}.static_ride_height", text, Set(text))
        for ax, h in zip(AXLES, res.static_ride_height, strict=True)
        for text in [f"{float(h) * 1e3!r} mm"]
    ]
    aero = doc.get("aero", {})
    if res.aero_scale_fitted and "map" not in aero:
        k = float(res.aero_scale)
        for table in ("downforce", "pitch_moment"):
            for term in aero.get(table, {}):
                out.append(Variation(f"aero.{table}.{term}", f"x{k!r}", Scale(k)))
    return out


def scaled_map(path: str, factor: float) -> str:
    """The aeromap CSV with its cz and cm columns times ``factor`` (other columns as written)."""
    text = read_text(
        Path(path), what="aeromap table", limit=1 << 26, error=lambda m: CliError(f"{path}: {m}")
    )
    header, rows = read_rows(text)
    cols = [i for i, h in enumerate(header or []) if (parse_header(h) or ("",))[0] in ("cz", "cm")]
    lines = [",".join(header or [])]
    for _, cells in rows:
        lines.append(
            ",".join(
                repr(cell_number(x.strip()) * factor) if i in cols else x
                for i, x in enumerate(cells)
            )
        )
    return "\n".join(lines) + "\n"


def fitted_car_files(res: CorrelationResult, car, log: str, used: str) -> dict[str, str]:
    """``fitted_car.toml`` (and a scaled aeromap) as {file name: text}."""
    doc = car.meta.get("document") or {}
    variations = fit_variations(res, doc)
    fitted = car_document(car, variations)
    files = {}
    if res.aero_scale_fitted and "map" in fitted.get("aero", {}):
        files[FITTED_MAP] = scaled_map(fitted["aero"]["map"], res.aero_scale)
        fitted["aero"]["map"] = FITTED_MAP
    h, se = res.static_ride_height * 1e3, res.standard_error
    head = [
        "Car file written by aeroride correlate.",
        f"Baseline: {c.car_source(car)}",
        f"Fitted to the steady samples of {used} of {log}:",
        f"  static ride heights {h[0]:.3f} +- {se[0] * 1e3:.3f} mm (front), {h[1]:.3f} +- "
        f"{se[1] * 1e3:.3f} mm (rear)",
    ]
    if res.aero_scale_fitted:
        head.append(f"  downforce x {res.aero_scale:.5f} +- {se[2]:.5f}")
    files[FITTED_CAR] = dumps_document(fitted, head)
    return files


def result_dict(res: CorrelationResult, car, log: str, used: str) -> dict:
    """The correlation as JSON: per axle in mm, the bins as rows."""
    b, se = res.logged, res.standard_error
    axle = lambda a: {ax: float(a[i]) * 1e3 for i, ax in enumerate(AXLES)}  # noqa: E731
    return plain(
        {
            "aeroride_version": __version__,
            "car": car.name,
            "car_file": c.car_source(car),
            "log": log,
            "used": used,
            "rms_before_mm": axle(res.rms_before),
            "rms_after_mm": axle(res.rms_after),
            "static_ride_height_before_mm": axle(res.static_ride_height_before),
            "static_ride_height_mm": axle(res.static_ride_height),
            "aero_scale": res.aero_scale,
            "aero_scale_fitted": res.aero_scale_fitted,
            "standard_error": {
                "static_ride_height_front_mm": se[0] * 1e3,
                "static_ride_height_rear_mm": se[1] * 1e3,
                "aero_scale": se[2] if res.aero_scale_fitted else None,
            },
            "n_samples": res.n_samples,
            "n_steady": res.n_steady,
            "confidence": b.confidence,
            "bins": [dict(zip(CSV_HEADER, row, strict=True)) for row in bin_rows(res)],
            "warnings": list(res.warnings),
        }
    )


CSV_HEADER = [
    "speed_kph",
    "count",
    *(f"{q}_{ax}_mm" for q in ("rh", "std", "ci", "sweep_before", "sweep_after") for ax in AXLES),
]


def bin_rows(res: CorrelationResult) -> list[list]:
    """One row per kept speed bin: mean speed, count, and per axle mean, std, confidence
    half-width, the sweep before and after the fit [km/h, -, mm]."""
    b = res.logged
    cols = [
        b.speed / KPH,
        b.count,
        *(
            1e3 * a[:, i]
            for a in (b.ride_height, b.std, b.half_width, res.predicted_before, res.predicted_after)
            for i in (0, 1)
        ),
    ]
    return [
        [int(x) if j == 1 else float(x) for j, x in enumerate(r)] for r in zip(*cols, strict=True)
    ]


def print_result(con, res: CorrelationResult, used: str) -> None:
    c.heading(con, printable(f"Ride-height correlation: {res.car.name} ({used})"))
    se = res.standard_error
    t = c.table(
        con,
        "axle",
        "RMS before\nmm",
        "RMS after\nmm",
        "static given\nmm",
        "static fitted\nmm",
        "std error\nmm",
    )
    for i, ax in enumerate(AXLES):
        t.add_row(
            ax,
            c.fmt(res.rms_before[i] * 1e3, ".2f"),
            c.fmt(res.rms_after[i] * 1e3, ".2f"),
            c.fmt(res.static_ride_height_before[i] * 1e3, ".2f"),
            c.fmt(res.static_ride_height[i] * 1e3, ".2f"),
            c.fmt(se[i] * 1e3, ".3f"),
        )
    c.print_table(con, t)
    if res.aero_scale_fitted:
        con.print(f"Aero scale (downforce factor): {res.aero_scale:.4f} +- {se[2]:.4f}")
    else:
        con.print("Aero scale: 1 (not fitted; --fit-aero-scale fits it)")
    b = res.logged
    con.print(
        f"{res.n_steady} steady samples of {res.n_samples} in {b.speed.size} speed bins "
        f"({b.speed.min() / KPH:.0f}-{b.speed.max() / KPH:.0f} km/h)"
    )
    con.print("Standard errors assume independent samples: on a real log they are lower bounds.")
    c.print_warnings(con, res.warnings)


def run(args) -> int:
    c.require_extra("matplotlib", "correlate")  # before the fit, not after
    car = c.load_car_arg(args)
    out = Path(args.out)
    OutputDir(out, "correlate", force=args.force).check()  # fail before the fit, not after
    res, samples, used = compute(args, car)
    log = printable(args.log)
    from aeroride.plots.correlate import correlation_figure
    from aeroride.plots.style import savefig

    data = result_dict(res, car, log, used)
    with OutputDir(out, "correlate", force=args.force) as od:
        fig = correlation_figure(res, samples=samples)
        od.write("correlation.png", savefig(fig, "png"))
        write_csv(od.path("correlation.csv"), CSV_HEADER, bin_rows(res))
        od.write("correlation.json", json.dumps(data, indent=2) + "\n")
        for name, text in fitted_car_files(res, car, log, used).items():
            od.write(name, text)
    con = c.console()
    print_result(con, res, used)
    if args.json:
        c.write_output("JSON", args.json, write_json, data)
        con.print(f"Wrote {args.json}")
    con.print(c.wrote_line((p.name for p in od.written), out))
    return 0
