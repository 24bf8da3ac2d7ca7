"""``aeroride analyze [CAR]``: contact-load RMS per speed and the RHPI of each circuit."""

from __future__ import annotations

import numpy as np

from aeroride.cli import _common as c
from aeroride.cli._options import (
    add_clearance_argument,
    add_linearisation_argument,
    linearisation_from_args,
    output_path,
    with_clearance,
)
from aeroride.core.analysis import analyze, speeds_covering
from aeroride.core.clearance import GROUND_CONTACT_WARNING
from aeroride.core.conventions import to_kph
from aeroride.core.response import LIFT_OFF_WARNING
from aeroride.core.stability import margin_text, onset_text, stability_index
from aeroride.io.export import analysis_dict, write_json
from aeroride.text import printable

HELP = "contact-load RMS on a rough road and the Road Holding Performance Index per circuit"


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "analyze",
        help=HELP,
        description=HELP + " (seed section 4). A circuit whose speed window reaches unstable "
        "or grounded speeds gets no RHPI: its row says why, and the command exits 1 without "
        "writing the JSON.",
    )
    c.add_car_argument(p)
    c.add_circuit_arguments(p)
    c.add_analysis_arguments(p)
    add_linearisation_argument(p)
    add_clearance_argument(p)
    p.add_argument("--json", metavar="PATH", type=output_path, help="write the analysis as JSON")
    p.set_defaults(func=run)


# --------------------------------------------------------------------------------------------
# Tables


def rhpi_table(con, res):
    """The RHPI per circuit in kN*km/h; a circuit left out says why in its row."""
    r = res.rhpi
    u = c.RHPI_UNIT
    t = c.table(
        con,
        "circuit",
        "window\nkm/h",
        f"RHPI F\n{u}",
        f"RHPI R\n{u}",
        f"RHPI avg\n{u}",
        "mean RMS F\nN",
        "mean RMS R\nN",
        "mean RMS avg\nN",
        "road\n(RHPI_t)",
        "RHPI_t F\nN",
        "RHPI_t R\nN",
        "RHPI_t avg\nN",
        *(["note"] if r.skipped else []),
        title="Road Holding Performance Index (lower is better)",
    )
    if r.skipped:
        t.columns[-1].justify = "left"
    note = [""] if r.skipped else []
    for i, circ in enumerate(r.circuits):
        t.add_row(
            printable(circ.name),
            _window(circ),
            *(c.fmt_rhpi(v) for v in r.index[i]),
            *(c.fmt(v, ".0f") for v in r.mean[i]),
            road_label(circ, res.response.road),
            *(c.fmt(v, ".0f") for v in r.time_weighted[i]),
            *note,
        )
    style = "bold red" if con.is_terminal else None
    for circ, reason in r.skipped:
        cells = ["-"] * 6
        t.add_row(
            printable(circ.name),
            _window(circ),
            *cells,
            road_label(circ, res.response.road),
            *["-"] * 3,
            "no RHPI: " + printable(reason),
            style=style,
        )
    return t


def road_label(circ, common) -> str:
    """The road of a circuit's RHPI_t, short: "D" for an ISO class, else its name."""
    road = common if circ.road is None else circ.road
    name = printable(getattr(road, "name", "") or "road")
    return name.removeprefix("ISO 8608 class ")


def _window(circ) -> str:
    return f"{to_kph(circ.v_min):.0f}-{to_kph(circ.v_max):.0f}"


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
        "lift-off\n% F/R",
        "bump stop\n% F/R",
        "RH RMS\nmm F/R",
        "ground\n% F/R",
        *(f"{_SHORT.get(name, name)}\nHz" for name in md.names),
        "note",
        title="Per speed: contact-load RMS and modes",
        labels=False,
    )
    rms, share = resp.rms, resp.rms_share
    lift, stop = res.liftoff_probability, res.bump_stop_probability
    rh_rms, ground = res.ride_height_rms, res.ground_contact_probability
    grounded = sw.grounded_from_contact
    term = con.is_terminal
    for i in range(sw.speed.size):
        notes, style = _row_notes(md.unstable[i], grounded[i], lift[i], ground[i], term)
        t.add_row(
            c.fmt(sw.speed_kph[i], ".0f"),
            c.fmt(sw.ride_height[i, 0] * 1e3, ".1f"),
            c.fmt(sw.ride_height[i, 1] * 1e3, ".1f"),
            c.fmt(sw.downforce[i], ".0f"),
            c.fmt(rms[i, 0], ".0f"),
            c.fmt(rms[i, 1], ".0f"),
            c.fmt(100 * share[i, 0], ".1f"),
            c.fmt(100 * share[i, 1], ".1f"),
            _pair(lift[i]),
            _pair(stop[i]),
            "/".join(c.fmt(1e3 * x, ".1f") for x in rh_rms[i]),
            _pair(ground[i]),
            *(c.fmt(f, ".2f") for f in md.frequency[i]),
            " ".join(notes),
            style=style,
        )
    return t


def _row_notes(unstable, grounded, lift, ground, term: bool) -> tuple[list[str], str | None]:
    """The note words of one speed's row and its style on a terminal."""
    notes = ["UNSTABLE"] * bool(unstable) + ["GND"] * bool(grounded)
    with np.errstate(invalid="ignore"):
        risky = [ax for ax, p in zip("FR", lift, strict=True) if p > LIFT_OFF_WARNING]
        low = [ax for ax, p in zip("FR", ground, strict=True) if p > GROUND_CONTACT_WARNING]
    if risky:
        notes.append("lift-off " + "".join(risky))
    if low:
        notes.append("ground " + "".join(low))
    style = None
    if term and (unstable or grounded):
        style = "bold red"
    elif term and (risky or low):
        style = "yellow"
    return notes, style


def _pair(p) -> str:
    """Two probabilities as per cent, "12.3/0.1"."""
    return "/".join(c.fmt(100 * x, ".1f") for x in p)


# --------------------------------------------------------------------------------------------


def analyze_circuits(car, circuits, **kw):
    """``analyze`` on the speeds covering every circuit (unless ``speeds=`` is given), with the
    RHPI of the circuits whose windows are valid; the others are in ``res.rhpi.skipped``."""
    kw.setdefault("speeds", speeds_covering(circuits))
    return analyze(car, circuits, on_invalid="skip", **kw)


def stability_table(con, res):
    """The aero-stability index per circuit (docs/optimisation.md): higher is better."""
    t = c.table(
        con,
        "circuit",
        "index S\n-",
        "body zeta\ntime-weighted",
        "body zeta\nworst",
        "onset\nkm/h",
        "margin\n%",
        title="Aero-stability index per circuit (higher is better)",
    )
    for circ in res.rhpi.circuits:
        st = stability_index(res.modes, circ, v_physical=res.sweep.ground_contact_speed)
        t.add_row(
            printable(circ.name),
            c.fmt(st.index, ".2f"),
            c.fmt(st.zeta_weighted, ".3f"),
            c.fmt(st.zeta_worst, ".3f"),
            onset_text(st.onset),
            margin_text(st, ""),
        )
    return t


def run(args) -> int:
    car = with_clearance(c.load_car_arg(args), args)  # a bad --clearance: before any work
    circuits = c.circuits_from_args(args, car)
    road, road_text = c.road_from_args(args)
    lo, hi = c.band_from_args(args)
    speeds = c.speeds_from_args(args, circuits)
    res = analyze_circuits(
        car,
        circuits,
        road=road,
        band=(lo, hi),
        speeds=speeds,
        linearisation=linearisation_from_args(args),
    )
    skipped = res.rhpi.skipped
    con = c.console()
    print_header(con, car, road_text, res, (lo, hi))
    c.print_table(con, rhpi_table(con, res))
    con.print(
        "RHPI: the seed's integral of the RMS over the window, on the common road; RHPI_t: the "
        "RMS weighted by the time spent at each speed, on the circuit's road (docs/circuits.md)"
    )
    own = own_roads_note(args, res.rhpi.circuits)
    if own:
        con.print(own)
    con.print()
    if res.rhpi.circuits:
        print_stability(con, res)
    c.print_table(con, summary_table(con, res))
    con.print(
        "RMS/load: contact-load RMS over the mean contact load; lift-off, bump stop: "
        "probability that the tyre leaves the ground or the wheel travel reaches the bump stop "
        f"(note above {100 * LIFT_OFF_WARNING:.0f} %); RH RMS: dynamic ride height above the "
        "road about RH (docs/ride-height.md); ground: probability that it is below the "
        f"{res.sweep.car.ground_clearance * 1e3:.1f} mm ground clearance (note above "
        f"{100 * GROUND_CONTACT_WARNING:.0f} %); UNSTABLE: a root in the right half plane (no RMS)"
    )
    con.print()
    unstable = res.modes.unstable_kph
    con.print(
        "Unstable speeds: "
        + (", ".join(f"{v:.0f}" for v in unstable) + " km/h" if unstable else "none")
    )
    con.print()
    beyond = c.top_speed_note(car, float(speeds[-1]), "--speeds") if args.speeds else None
    c.print_warnings(con, [*([beyond] if beyond else []), *res.warnings])
    if skipped:  # nothing written: a failed command leaves a previous JSON as it was
        names = ", ".join(repr(printable(circ.name)) for circ, _ in skipped)
        if len(skipped) == 1:
            raise c.CliError(f"no RHPI: {skipped[0][1]}")
        raise c.CliError(
            f"no RHPI for {names}: their speed windows are not covered by valid results "
            "(see the RHPI table)"
        )
    if args.json:
        path = c.write_output("JSON", args.json, write_json, analysis_dict(res))
        con.print(f"Wrote {path}")
    return 0


def print_stability(con, res) -> None:
    """The aero-stability table and its footnote."""
    c.print_table(con, stability_table(con, res))
    con.print(
        "S: the time-weighted body (heave, pitch) damping ratio over 0.3, less a penalty when "
        "the onset of instability is within 20 % of the circuit's top speed "
        "(docs/optimisation.md); margin: onset over the top speed, or 'none up to' the last "
        "analysed speed off the ground (the quasi-static ground contact ends the search)"
    )
    con.print()


def own_roads_note(args, circuits) -> str | None:
    """With a measured --road-profile, a line saying that RHPI_t still uses each circuit's own
    road (the default --circuit-roads own), and how to use the profile for it."""
    if not getattr(args, "road_profile", None) or getattr(args, "circuit_roads", "own") != "own":
        return None
    roads = [
        f"{printable(ci.name)}: {printable(getattr(ci.road, 'name', 'the common road'))}"
        for ci in circuits
        if ci.road is not None
    ]
    if not roads:
        return None
    return (
        f"RHPI_t uses each circuit's own road ({'; '.join(roads)}), not the profile "
        f"{printable(args.road_profile)}; --circuit-roads common uses the profile for it too"
    )


def print_header(con, car, road_text: str, res, band) -> None:
    resp = res.response
    con.print(f"Car: {printable(car.name)}   File: {printable(c.car_source(car))}")
    con.print(road_text)
    con.print(
        f"Band {band[0]:g}-{band[1]:g} Hz on {resp.freq.size} frequency points (RMS converged "
        f"to {resp.grid_change:.1e}); speeds {res.sweep.speed_kph[0]:.0f}-"
        f"{res.sweep.speed_kph[-1]:.0f} km/h; {res.linearisation} linearisation"
        + _fixed_point_text(res)
    )
    con.print()


def _fixed_point_text(res) -> str:
    eq = res.equivalent
    if eq is None or not eq.included.any():
        return ""
    return f" (fixed point in at most {int(eq.iterations.max())} iterations per speed)"
