"""``aeroride check [CAR]``: validate a car file, print its derived figures and list every
plausibility warning (values outside the ranges of ``docs/plausibility.md``)."""

from __future__ import annotations

import warnings

from aeroride.cli import _common as c
from aeroride.core.linear import linearise
from aeroride.core.modes import modes
from aeroride.core.quasistatic import AXLES, sweep
from aeroride.core.stability import mode_text, overdamped
from aeroride.errors import AeroRideError, PlausibilityWarning
from aeroride.text import printable

HELP = "validate a car file and print its derived figures"


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "check",
        help=HELP,
        description=HELP + " (wheel rates, loads, masses, frequencies at rest, aeromap) and "
        "list the values outside the ranges race cars use (docs/plausibility.md).",
    )
    c.add_car_argument(p)
    p.set_defaults(func=run)


def run(args) -> int:
    con = c.console()
    with warnings.catch_warnings(record=True) as caught:  # listed at the end, with the others
        warnings.simplefilter("always", PlausibilityWarning)
        try:
            car = c.load_car_arg(args)
        except AeroRideError:
            found = [w for w in caught if issubclass(w.category, PlausibilityWarning)]
            if found:  # they may explain the error
                c.print_warnings(con, [str(w.message) for w in found])
            raise
    for w in caught:  # anything else goes on as usual
        if not issubclass(w.category, PlausibilityWarning):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    rest = sweep(car, [0.0])
    md = modes(linearise(rest))

    con.print(f"Car: {printable(car.name)}")
    con.print(f"File: {printable(c.car_source(car))}")
    if car.description:
        con.print(f"Description: {printable(car.description)}")
    _axles(con, car, rest)
    _masses(con, car)
    _bump_stops(con, car)
    _modes_at_rest(con, md)
    _aero(con, car, rest)
    unstable = _full_car(con, args)
    return _verdict(con, car, md, unstable)


def _axles(con, car, rest) -> None:
    loads = car.static_axle_loads
    total_load = sum(loads)
    axles = (car.front, car.rear)
    t = c.table(con, "per axle", "front", "rear", "unit", title="Axles (both corners summed)")
    rows = [
        ("wheel rate, springs only", [a.wheel_rate * 1e-3 for a in axles], ".1f", "N/mm"),
        ("wheel rate at rest", rest.axle_rate[0] * 1e-3, ".1f", "N/mm"),
        ("tyre rate", [a.tyre_rate * 1e-3 for a in axles], ".1f", "N/mm"),
        ("ride rate (springs + tyre)", [a.ride_rate * 1e-3 for a in axles], ".1f", "N/mm"),
        ("damping at the wheel", [a.damping for a in axles], ".0f", "N*s/m"),
        ("static load", loads, ".0f", "N"),
        ("weight distribution", [100 * x / total_load for x in loads], ".1f", "%"),
        ("unsprung mass", [a.unsprung_mass for a in axles], ".1f", "kg"),
        ("static ride height", [a.static_ride_height * 1e3 for a in axles], ".1f", "mm"),
    ]
    for label, vals, spec, unit in rows:
        t.add_row(label, *(c.fmt(v, spec) for v in vals), unit)
    c.print_table(con, t)


def _masses(con, car) -> None:
    g = car.gravity
    con.print()
    unsprung = car.front.unsprung_mass + car.rear.unsprung_mass
    t = c.table(con, "car", "value", "unit", title="Masses and geometry")
    for label, val, unit in (
        ("total mass", f"{car.total_mass:.1f}", "kg"),
        ("sprung mass", f"{car.sprung_mass:.1f}", "kg"),
        ("unsprung mass", f"{unsprung:.1f}", "kg"),
        ("total weight", f"{car.total_mass * g:.0f}", "N"),
        ("pitch inertia", f"{car.pitch_inertia:.0f}", "kg*m^2"),
        ("wheelbase", f"{car.wheelbase * 1e3:.0f}", "mm"),
        ("CG to front axle", f"{car.a * 1e3:.0f}", "mm"),
        ("dynamic index I/(m*a*b)", f"{car.dynamic_index:.3f}", "-"),
        ("ground clearance", f"{car.ground_clearance * 1e3:.1f}", "mm"),
    ):
        t.add_row(label, val, unit)
    c.print_table(con, t)


def _bump_stops(con, car) -> None:
    axles = (car.front, car.rear)
    con.print()
    t = c.table(
        con,
        "element",
        "gap at spring\nmm",
        "motion ratio\n-",
        "gap at wheel\nmm",
        title="Bump stops (travel from rest to contact)",
    )
    for name, axle in zip(AXLES, axles, strict=True):
        for e in axle.springs:
            kind = "corner springs" if e.count == 2 else "heave element"
            if e.bump_stop is None:
                t.add_row(f"{name} {kind}", "none", c.fmt(e.motion_ratio, ".3f"), "-")
                continue
            t.add_row(
                f"{name} {kind}",
                c.fmt(e.bump_stop_gap * 1e3, ".2f"),
                c.fmt(e.motion_ratio, ".3f"),
                c.fmt(e.wheel_gap * 1e3, ".2f"),
            )
    c.print_table(con, t)


def _modes_at_rest(con, md, title: str = "Natural frequencies at rest") -> None:
    con.print()
    heads = ["mode", "frequency\nHz", "damping ratio\n-"]
    rows = [(name, *mode_text(md, 0, j)) for j, name in enumerate(md.names)]
    slow = overdamped(md)[0].any()
    t = c.table(con, *heads, *(["time constants\nms"] if slow else []), title=title)
    for row in rows:
        t.add_row(*(row if slow else row[:3]))
    c.print_table(con, t)
    if slow:
        con.print(
            "overdamped: two real roots l1, l2, no oscillation; its damping ratio "
            "-(l1+l2)/(2 sqrt(l1*l2)) is above 1 and a disturbance decays with the time "
            "constants 1/|l1| and 1/|l2|",
            soft_wrap=True,
        )


def _aero(con, car, rest) -> None:
    con.print()
    con.print(
        f"Aeromap at the static ride heights ({car.front.static_ride_height * 1e3:.1f} / "
        f"{car.rear.static_ride_height * 1e3:.1f} mm): Cz = {rest.cz[0]:.4f}, "
        f"Cz*S = {rest.cz[0] * car.aero.reference_area:.4f} m^2, "
        f"balance = {100 * rest.balance[0]:.2f} % front"
    )
    fits = car.meta.get("aeromap_fit") or {}
    if fits:
        t = c.table(
            con, "coefficient", "points", "rms residual", "max residual", title="Aeromap fit"
        )
        for name, fit in fits.items():
            t.add_row(
                name,
                str(fit.n_points),
                c.fmt(fit.rms, ".3g"),
                c.fmt(fit.max_abs_residual, ".3g"),
            )
        c.print_table(con, t)


def _full_car(con, args) -> bool:
    """For a full-car file, what the half-car reduction above leaves out: the roll stiffness
    of each axle (springs and bars) and its distribution, the warp stiffness, and the seven
    modes of the four-wheel car at rest. Returns whether that car is unstable at rest."""
    from aeroride.cli.fullcar import is_full_car_file

    if args.car is None or not is_full_car_file(args.car):
        return False
    from aeroride.core.fullcar import full_modes, warp_stiffness
    from aeroride.core.fullcar import linearise as full_linearise
    from aeroride.core.fullcar import sweep as full_sweep
    from aeroride.io.fullcar import load_full_car

    with warnings.catch_warnings():  # the file's plausibility warnings are listed once, below
        warnings.simplefilter("ignore", PlausibilityWarning)
        full = load_full_car(args.car)
    lin = full_linearise(full_sweep(full, [0.0]))
    _roll(con, full, float(warp_stiffness(lin)[0]))
    md = full_modes(lin)
    _modes_at_rest(con, md, "Natural frequencies at rest, four-wheel car")
    return bool(md.unstable[0])


def _roll(con, full, warp: float) -> None:
    import numpy as np

    deg = np.pi / 180.0  # [rad] per degree: roll stiffness per degree of body roll
    t = np.array([full.track_front, full.track_rear])
    wheel = np.array([sum(e.wheel_rate for e in corner) for corner in full.corners])
    k_wheel = np.array([wheel[0] + wheel[1], wheel[2] + wheel[3]]) / 2.0
    springs, bars = k_wheel * t**2 / 2.0 * deg, full.anti_roll_bar * t**2 / 2.0 * deg
    total = springs + bars  # = full.roll_stiffness [N*m/rad] * deg
    con.print()
    con.print("Four-wheel car (this file's roll keys; the tables above are its half-car reduction)")
    heads = ("axle", "track\nmm", "wheel rate\nN/mm", "bar at wheel\nN/mm", "springs\nN*m/deg",
             "bar\nN*m/deg", "roll stiffness\nN*m/deg", "share of car\n%",
             "bar share\n%")  # fmt: skip
    tab = c.table(con, *heads, title="Roll stiffness, bump stops open")
    for i, ax in enumerate(AXLES):
        tab.add_row(ax, c.fmt(t[i] * 1e3, ".0f"), c.fmt(k_wheel[i] * 1e-3, ".1f"),
                    c.fmt(full.anti_roll_bar[i] * 1e-3, ".1f"), c.fmt(springs[i], ".0f"),
                    c.fmt(bars[i], ".0f"), c.fmt(total[i], ".0f"),
                    c.fmt(100 * total[i] / total.sum(), ".1f"),
                    c.fmt(100 * bars[i] / total[i], ".1f"))  # fmt: skip
    c.print_table(con, tab)
    con.print(
        f"Front share of the roll stiffness {100 * total[0] / total.sum():.1f} %; warp "
        f"stiffness at the wheels (body free) {warp * 1e-3:.1f} N/mm; roll inertia "
        f"{full.roll_inertia:.0f} kg*m^2",
        soft_wrap=True,
    )


def _verdict(con, car, md, full_unstable: bool = False) -> int:
    """The warnings (plausibility and stability at rest), then the verdict line."""
    con.print()
    notes = [str(w) for w in car.meta.get("warnings", ())]
    if md.unstable[0]:
        notes.append("the linear model is unstable at rest")
    if full_unstable:
        notes.append("the four-wheel car's linear model is unstable at rest")
    c.print_warnings(con, notes)
    source = printable(c.car_source(car))
    if notes:
        n = len(notes)
        con.print(f"OK: {source} is a valid car file, with {n} warning{'s' * (n != 1)}.")
    else:
        con.print(f"OK: {source} is a valid car file.")
    con.print(
        "Checked at rest only: the speed sweep (bump-stop and ground contact) is "
        "'aeroride static', the response to the road (lift-off, RHPI) 'aeroride analyze'."
    )
    return 0
