"""``aeroride analyze [CAR]``: contact-load RMS per speed and the RHPI of each circuit."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from aeroride.cli import _common as c
from aeroride.core.analysis import analyze, speeds_covering
from aeroride.core.response import DEFAULT_BAND, LIFT_OFF_SHARE
from aeroride.core.rhpi import WindowError, rhpi
from aeroride.core.road import iso8608, profile_psd
from aeroride.io.export import analysis_dict, write_json
from aeroride.io.tables import RoadProfileError, read_profile

HELP = "contact-load RMS on a rough road and the Road Holding Performance Index per circuit"


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "analyze",
        help=HELP,
        description=HELP + " (seed section 4).",
    )
    c.add_car_argument(p)
    c.add_circuit_arguments(p)
    road = p.add_mutually_exclusive_group()
    road.add_argument(
        "--road-class",
        default="C",
        metavar="C",
        help="ISO 8608 road class A-H at its geometric-mean level (default C, the seed's)",
    )
    road.add_argument(
        "--road-profile",
        metavar="CSV",
        help="measured road profile: CSV with a header, distance and elevation columns "
        '(in m unless the header gives a unit: "distance [m], elevation [mm]")',
    )
    p.add_argument(
        "--waviness",
        type=float,
        default=None,
        metavar="W",
        help="ISO 8608 waviness w of the road class (default 2)",
    )
    p.add_argument(
        "--band",
        nargs=2,
        type=float,
        default=list(DEFAULT_BAND),
        metavar=("LO", "HI"),
        help="frequency band [Hz] (default 0.1 60)",
    )
    p.add_argument("--json", metavar="PATH", help="write the analysis as JSON")
    p.set_defaults(func=run)


# --------------------------------------------------------------------------------------------
# Road input


def road_from_args(args):
    """The road: a measured profile's PSD or an ISO 8608 class, and a line describing it."""
    if args.road_profile:
        if args.waviness is not None:
            raise c.CliError(
                "--waviness applies to an ISO 8608 --road-class; a measured profile has its own"
            )
        x, z = read_profile(args.road_profile)
        try:
            road = profile_psd(x, z)
        except ValueError as e:
            raise RoadProfileError(f"{args.road_profile}: {e}") from None
        fit = road.fit
        lam = 1.0 / road.n
        text = (
            f"Road: measured profile {args.road_profile} ({x.size} points over "
            f"{x[-1] - x[0]:.1f} m; wavelengths {lam.min():.2f}-{lam.max():.1f} m measured).\n"
            f"  Fitted power law: Gd(n0 = 0.1 cycle/m) = {fit.level * 1e6:.1f}e-6 m^3, waviness "
            f"w = {fit.waviness:.2f}; equivalent ISO 8608 class {fit.iso_class}"
            + ("" if abs(fit.waviness - 2.0) < 0.25 else " (the ISO class assumes w = 2)")
        )
        return road, text
    waviness = 2.0 if args.waviness is None else args.waviness
    if not (math.isfinite(waviness) and waviness > 0):
        raise c.CliError(f"--waviness: expected a positive number, got {args.waviness}")
    try:
        road = iso8608(args.road_class, waviness)
    except ValueError:
        raise c.CliError(
            f"--road-class: unknown ISO 8608 road class {args.road_class!r}; use one of A-H"
        ) from None
    text = (
        f"Road: {road.name}, Gd(n0 = 0.1 cycle/m) = {road.level * 1e6:.0f}e-6 m^3, "
        f"waviness w = {road.waviness:g}"
    )
    return road, text


# --------------------------------------------------------------------------------------------
# Tables


def rhpi_table(con, res):
    r = res.rhpi
    t = c.table(
        con,
        "circuit",
        "window\nkm/h",
        "RHPI F\nN*km/h",
        "RHPI R\nN*km/h",
        "RHPI avg\nN*km/h",
        "mean RMS F\nN",
        "mean RMS R\nN",
        "mean RMS avg\nN",
        title="Road Holding Performance Index (lower is better)",
    )
    for i, circ in enumerate(r.circuits):
        t.add_row(
            circ.name,
            f"{circ.v_min * 3.6:.0f}-{circ.v_max * 3.6:.0f}",
            *(c.fmt(v, ".4g") for v in r.index[i]),
            *(c.fmt(v, ".0f") for v in r.mean[i]),
        )
    return t


_SHORT = {"front wheel hop": "hop F", "rear wheel hop": "hop R"}


def summary_table(con, res):
    sw, resp, md = res.sweep, res.response, res.modes
    t = c.table(
        con,
        "speed\nkm/h",
        "RH F\nmm",
        "RH R\nmm",
        "downforce\nN",
        "RMS F\nN",
        "RMS R\nN",
        "RMS/load F\n%",
        "RMS/load R\n%",
        *(f"{_SHORT.get(name, name)}\nHz" for name in md.names),
        "note",
        title="Per speed: contact-load RMS and modes",
        labels=False,
    )
    rms, share = resp.rms, resp.rms_share
    grounded = np.maximum.accumulate(sw.grounded)
    term = con.is_terminal
    for i in range(sw.speed.size):
        notes = []
        if md.unstable[i]:
            notes.append("UNSTABLE")
        if grounded[i]:
            notes.append("GND")
        with np.errstate(invalid="ignore"):
            risky = [ax for ax, s in zip("FR", share[i], strict=True) if s > LIFT_OFF_SHARE]
        if risky:
            notes.append("lift-off " + "".join(risky))
        style = None
        if term and (md.unstable[i] or grounded[i]):
            style = "bold red"
        elif term and risky:
            style = "yellow"
        t.add_row(
            c.fmt(sw.speed_kph[i], ".0f"),
            c.fmt(sw.ride_height[i, 0] * 1e3, ".1f"),
            c.fmt(sw.ride_height[i, 1] * 1e3, ".1f"),
            c.fmt(sw.downforce[i], ".0f"),
            c.fmt(rms[i, 0], ".0f"),
            c.fmt(rms[i, 1], ".0f"),
            c.fmt(100 * share[i, 0], ".1f"),
            c.fmt(100 * share[i, 1], ".1f"),
            *(c.fmt(f, ".2f") for f in md.frequency[i]),
            " ".join(notes),
            style=style,
        )
    return t


# --------------------------------------------------------------------------------------------


def analyze_circuits(car, circuits, **kw):
    """``analyze`` on the speeds covering every circuit, indexing those it can.

    A circuit whose window reaches an invalid speed (unstable, on the ground) does not stop the
    others: it is left out of the RHPI and its message returned in ``failed``.
    """
    res = analyze(car, (), speeds=speeds_covering(circuits), **kw)
    ok, failed = [], []
    for circ in circuits:
        try:
            rhpi(res.response, (circ,))
        except WindowError as e:
            failed.append((circ.name, str(e)))
        else:
            ok.append(circ)
    return dataclasses.replace(res, rhpi=rhpi(res.response, tuple(ok))), failed


def run(args) -> int:
    car = c.load_car_arg(args)
    circuits = c.circuits_from_args(args)
    road, road_text = road_from_args(args)
    lo, hi = args.band
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise c.CliError(f"--band: expected 0 < LO < HI [Hz], got {lo:g} {hi:g}")
    res, failed = analyze_circuits(car, circuits, road=road, band=(lo, hi))
    resp = res.response
    con = c.console()
    con.print(f"Car: {car.name}   File: {c.car_source(car)}")
    con.print(road_text)
    con.print(
        f"Band {lo:g}-{hi:g} Hz on {resp.freq.size} frequency points (RMS converged to "
        f"{resp.grid_change:.1e}); speeds {res.sweep.speed_kph[0]:.0f}-"
        f"{res.sweep.speed_kph[-1]:.0f} km/h"
    )
    con.print()
    if res.rhpi.circuits:
        c.print_table(con, rhpi_table(con, res))
    c.print_errors(con, [f"no RHPI: {msg}" for _, msg in failed])
    con.print()
    c.print_table(con, summary_table(con, res))
    con.print(
        "RMS/load: contact-load RMS over the mean contact load; lift-off: above "
        f"{100 * LIFT_OFF_SHARE:.0f} %; UNSTABLE: a root in the right half plane (no RMS)"
    )
    con.print()
    unstable = res.modes.unstable_kph
    con.print(
        "Unstable speeds: "
        + (", ".join(f"{v:.0f}" for v in unstable) + " km/h" if unstable else "none")
    )
    con.print()
    c.print_warnings(con, res.warnings)
    if args.json:
        path = c.write_output("JSON", args.json, write_json, analysis_dict(res))
        con.print(f"Wrote {path}")
    if failed:
        if len(failed) == 1:
            raise c.CliError(f"no RHPI: {failed[0][1]}")
        raise c.CliError(
            f"no RHPI for {', '.join(repr(name) for name, _ in failed)}: their speed windows "
            "reach speeds without a valid contact-load RMS (see the ERROR lines above)"
        )
    return 0
