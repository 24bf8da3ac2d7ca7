"""``aeroride static [CAR]``: the quasi-static speed sweep as a race engineer reads it."""

from __future__ import annotations

from aeroride.cli import _common as c
from aeroride.cli._options import (
    add_clearance_argument,
    clearance_from_args,
    output_path,
    with_clearance,
)
from aeroride.core.quasistatic import sweep
from aeroride.io.circuits import seed_circuits
from aeroride.io.export import sweep_dict, sweep_rows, write_csv, write_json
from aeroride.text import printable

HELP = "quasi-static speed sweep: ride heights, travels, bump stops, downforce"


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "static",
        help=HELP,
        description=HELP + " (seed section 3.1).",
    )
    c.add_car_argument(p)
    c.add_speed_argument(p)
    p.add_argument("--json", metavar="PATH", type=output_path, help="write the sweep as JSON")
    p.add_argument(
        "--csv", metavar="PATH", type=output_path, help="write the sweep as CSV (one row per speed)"
    )
    add_clearance_argument(p)
    p.set_defaults(func=run)


def sweep_table(con, sw):
    """The sweep, one row per speed, in km/h, mm, N, N/mm."""
    t = c.table(
        con,
        "speed\nkm/h",
        "RH F\nmm",
        "RH R\nmm",
        "travel F\nmm",
        "travel R\nmm",
        "tyre F\nmm",
        "tyre R\nmm",
        "bump\nstops",
        "rate F\nN/mm",
        "rate R\nN/mm",
        "downforce\nN",
        "balance\n% F",
        "Cz\n-",
        title=f"Quasi-static sweep: {printable(sw.car.name)}",
        labels=False,
    )
    style_bump = "yellow" if con.is_terminal else None
    style_ground = "bold red" if con.is_terminal else None
    grounded = sw.grounded_from_contact
    for i in range(sw.speed.size):
        marks = " ".join(ax for ax, on in zip("FR", sw.bump_stop_contact[i], strict=True) if on)
        if grounded[i]:
            marks = (marks + " GND").strip()
        rh = sw.ride_height[i] * 1e3
        tr = sw.wheel_travel[i] * 1e3
        ty = sw.tyre_deflection[i] * 1e3
        k = sw.axle_rate[i] * 1e-3
        t.add_row(
            c.fmt(sw.speed_kph[i], ".0f"),
            c.fmt(rh[0], ".1f"),
            c.fmt(rh[1], ".1f"),
            c.fmt(tr[0], ".2f"),
            c.fmt(tr[1], ".2f"),
            c.fmt(ty[0], ".2f"),
            c.fmt(ty[1], ".2f"),
            marks or ".",
            c.fmt(k[0], ".0f"),
            c.fmt(k[1], ".0f"),
            c.fmt(sw.downforce[i], ".0f"),
            c.fmt(100 * sw.balance[i], ".1f"),
            c.fmt(sw.cz[i], ".3f"),
            style=style_ground if grounded[i] else (style_bump if marks else None),
        )
    return t


def print_contacts(con, sw) -> None:
    """Bump-stop contact speeds per axle and the ground-contact speed."""
    f, r = sw.bump_stop_contact_speed
    con.print(f"Bump-stop contact: front {c.kph_or_never(f)}, rear {c.kph_or_never(r)}")
    con.print(
        f"Ground contact, quasi-static (mean ride height at the {sw.car.ground_clearance * 1e3:.1f}"
        f" mm clearance): {c.kph_or_never(sw.ground_contact_speed)}"
    )
    con.print(
        "  quasi-static only: on a rough road the ride height varies about this mean and can "
        "reach the ground at lower speeds; `aeroride analyze` gives the dynamic ride-height RMS "
        "and the probability of ground contact per speed"
    )


def run(args) -> int:
    clearance_from_args(args)  # a bad length fails before the car is loaded
    car = with_clearance(c.load_car_arg(args), args)
    speeds = c.speeds_from_args(args, seed_circuits())  # analyze's default grid (0-245 km/h)
    sw = sweep(car, speeds)
    con = c.console()
    con.print(f"Car: {printable(car.name)}   File: {printable(c.car_source(car))}")
    c.print_table(con, sweep_table(con, sw))
    con.print("bump stops: F/R = corner bump stop in contact; GND = on the ground")
    con.print()
    print_contacts(con, sw)
    con.print()
    c.print_warnings(con, sw.warnings)
    if args.json:
        path = c.write_output("JSON", args.json, write_json, sweep_dict(sw))
        con.print(f"Wrote {path}")
    if args.csv:
        path = c.write_output("CSV", args.csv, write_csv, *sweep_rows(sw))
        con.print(f"Wrote {path}")
    return 0
