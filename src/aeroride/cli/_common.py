"""Helpers shared by the subcommands: the CAR argument and the options every command spells the
same way (circuits, road, speeds, band), the console and its tables.

Output goes through a rich :class:`~rich.console.Console`. On a terminal it has colour; when
stdout is a pipe or a file it degrades to plain text: no escape codes, ASCII table rules, and a
width large enough that no table is wrapped or truncated.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

from rich import box
from rich.console import Console
from rich.table import Table
from rich.text import Text

from aeroride.cli._options import (  # re-exported: every command takes them from here
    DEFAULT_ROAD_CLASS,
    DEFAULT_WAVINESS,
    HERTZ,
    MAX_BAND_HZ,
    MAX_SPEEDS,
    RHPI_UNIT,
    SPEEDS_HELP,
    CliError,
    add_analysis_arguments,
    add_band_argument,
    add_out_argument,
    add_road_arguments,
    add_speed_argument,
    band_from_args,
    check_band,
    finite_positive,
    fmt_rhpi,
    number_in,
    parse_band,
    parse_length,
    parse_one_speed,
    parse_speeds,
    parse_velocity,
    require_extra,
    road_from_args,
    speeds_from_args,
    top_speed_note,
)
from aeroride.core.conventions import to_kph
from aeroride.errors import CircuitError
from aeroride.text import printable

if TYPE_CHECKING:  # the circuits and roads load with the commands that take them (start-up)
    from aeroride.core.car import Car
    from aeroride.core.rhpi import Circuit
    from aeroride.core.road import Road, RoadPSD

__all__ = [
    "DEFAULT_ROAD_CLASS",
    "DEFAULT_WAVINESS",
    "HERTZ",
    "MAX_BAND_HZ",
    "MAX_SPEEDS",
    "RHPI_UNIT",
    "SPEEDS_HELP",
    "CliError",
    "add_analysis_arguments",
    "add_band_argument",
    "add_car_argument",
    "add_circuit_arguments",
    "add_out_argument",
    "add_road_arguments",
    "add_speed_argument",
    "band_from_args",
    "check_band",
    "circuits_from_args",
    "console",
    "finite_positive",
    "fmt",
    "fmt_rhpi",
    "number_in",
    "parse_band",
    "parse_length",
    "parse_one_speed",
    "parse_speeds",
    "parse_velocity",
    "progress_bar",
    "require_extra",
    "road_from_args",
    "speeds_from_args",
    "table",
    "top_speed_note",
    "write_output",
    "wrote_line",
]

# Table rules in plain ASCII for pipes and files (rich's box.SIMPLE drawn with "-").
_ASCII_SIMPLE = box.Box("    \n    \n -- \n    \n    \n -- \n    \n    \n", ascii=True)
_PLAIN_WIDTH = 250  # [characters] console width when stdout is not a terminal


# --------------------------------------------------------------------------------------------
# Console


def console() -> Console:
    """A console on the current stdout: colour on a terminal, plain text otherwise."""
    file = sys.stdout
    tty = bool(getattr(file, "isatty", lambda: False)())
    if tty:
        return Console(file=file, highlight=False, markup=False, emoji=False)
    return Console(
        file=file,
        highlight=False,
        markup=False,
        emoji=False,
        color_system=None,
        force_terminal=False,
        width=_PLAIN_WIDTH,
        soft_wrap=False,
    )


def table(con: Console, *columns: str, title: str | None = None, labels: bool = True) -> Table:
    """A table with right-aligned columns, the first left-aligned if it holds ``labels``.

    A header "name\\nunit" reads over two lines.
    """
    plain = not con.is_terminal
    t = Table(
        title=title,
        title_justify="left",
        title_style=None if plain else "bold",
        box=_ASCII_SIMPLE if plain else box.SIMPLE_HEAD,
        header_style=None if plain else "bold cyan",
        pad_edge=False,
        show_edge=False,
    )
    for i, name in enumerate(columns):
        t.add_column(name, justify="left" if (i == 0 and labels) else "right", no_wrap=True)
    return t


def print_table(con: Console, tbl: Table) -> None:
    """Print a table at least as wide as it needs (never wrapped or cut), with no trailing
    spaces on its lines (rich pads the title and the last cells to the table's width).

    A plain table of ASCII text on a pipe or a file is laid out here, character for character
    as rich lays it out (tests/cli/test_startup.py compares them): rich's layout of the 47-row
    summary of ``aeroride analyze`` takes 0.1 s. Anything else is rich's.
    """
    lines = None if con.is_terminal else _plain_lines(tbl)
    if lines is not None:
        con.file.write("".join(line + "\n" for line in lines))
        return
    from rich.segment import Segment, Segments

    # rendered on a page wider than any table: it takes its natural width, in one pass
    rendered = con.render_lines(tbl, con.options.update_width(10_000), pad=False)
    out: list[Segment] = []
    for line in rendered:
        while line and not line[-1].control and not line[-1].text.rstrip():
            line = line[:-1]
        if line and not line[-1].control:
            line = [*line[:-1], Segment(line[-1].text.rstrip(), line[-1].style)]
        out += [*line, Segment.line()]
    con.print(Segments(out), crop=False, soft_wrap=True)


def _plain_text(x) -> bool:
    return isinstance(x, str) and x.isascii() and x.isprintable()


def _plain_lines(tbl: Table) -> list[str] | None:
    """The lines of a :func:`table` on a pipe or a file (ASCII rules, single-line ASCII cells),
    as rich renders them; None for any other table (rich's to draw)."""
    cols = tbl.columns
    simple = (
        cols
        and tbl.box is _ASCII_SIMPLE
        and tbl.show_header
        and not (tbl.show_footer or tbl.show_edge or tbl.pad_edge or tbl.show_lines)
        and not (tbl.expand or tbl.width or tbl.min_width or tbl.caption or tbl.leading)
        and tbl.padding == (0, 1, 0, 1)
        and all(not (r.end_section or r.style) for r in tbl.rows)
    )
    if not simple:
        return None
    header: list[list[str]] = []
    body: list[list[str]] = []
    for col in cols:
        head, cells = col.header, [c for c in col._cells if isinstance(c, str) and _plain_text(c)]
        if not (isinstance(head, str) and _plain_text(head.replace("\n", ""))):
            return None
        if col.justify not in ("left", "right") or len(cells) != len(col._cells):
            return None
        if col.width or col.min_width or col.max_width or col.ratio:
            return None
        header.append(head.split("\n"))
        body.append(cells)
    widths = [
        max([len(h) for h in lines] + [len(cell) for cell in cells])
        for lines, cells in zip(header, body, strict=True)
    ]
    total = sum(widths) + 3 * (len(cols) - 1)
    title = tbl.title
    if title is not None and not (isinstance(title, str) and _plain_text(title)):
        return None
    if title is not None and len(title) > total:  # rich wraps a title wider than the table
        return None

    def line(cells) -> str:
        parts = [
            cell.ljust(w) if col.justify == "left" else cell.rjust(w)
            for cell, w, col in zip(cells, widths, cols, strict=True)
        ]
        return "   ".join(parts).rstrip()

    height = max(len(h) for h in header)
    bottom = [[""] * (height - len(h)) + h for h in header]  # header cells sit at the bottom
    out = [] if not isinstance(title, str) else [title.rstrip()]
    out += [line([h[k] for h in bottom]) for k in range(height)]
    out.append("-" * total)
    out += [line(row) for row in zip(*body, strict=True)]
    return out


def heading(con: Console, text: str, *, first: bool = False) -> None:
    """A bold underlined heading after a blank line (none when it is the ``first`` output)."""
    if not first:
        con.print()
    con.print(Text(text, style="bold underline" if con.is_terminal else ""))


def print_warnings(con: Console, warnings: Iterable[str]) -> None:
    """Every warning on its own line, prefixed "WARNING:", bold yellow on a terminal."""
    warnings = list(warnings)
    if not warnings:
        con.print(Text("No warnings.", style="green" if con.is_terminal else ""))
        return
    for w in warnings:
        line = Text("WARNING: ", style="bold yellow reverse" if con.is_terminal else "")
        line.append(printable(w), style="bold yellow" if con.is_terminal else "")
        con.print(line)


def fmt(x, spec: str = ".1f", none: str = "-") -> str:
    """A number for a table; None, NaN and inf print as ``none``."""
    if x is None:
        return none
    x = float(x)
    if not math.isfinite(x):
        return none
    return format(x, spec)


def kph_or_never(speed_ms: float | None) -> str:
    """A speed [m/s] as "123.4 km/h", or "never"."""
    return "never" if speed_ms is None else f"{to_kph(speed_ms):.1f} km/h"


# --------------------------------------------------------------------------------------------
# The CAR argument


def add_car_argument(parser) -> None:
    parser.add_argument(
        "car",
        nargs="?",
        metavar="CAR",
        default=None,
        help="car file (TOML, docs/car-file.md); default: the built-in F3 example",
    )


def load_car_arg(args) -> Car:
    """The car named by the CAR argument (the built-in example when absent).

    A full-car file gives its half-car reduction and a one-line note saying so, printed once
    (:func:`aeroride.io.fullcar.load_any_car`; ``analyze-full`` runs the four-wheel car).
    """
    from aeroride.io.fullcar import load_any_car

    car, note = load_any_car(args.car)
    if note and not getattr(args, "car_noted", False):  # once per command (a study loads twice)
        args.car_noted = True
        console().print(f"Note: {note}", soft_wrap=True)
    return car


def car_source(car: Car) -> str:
    return str(car.meta.get("file", "")) or "(built in)"


# --------------------------------------------------------------------------------------------
# Circuits


def add_circuit_arguments(parser) -> None:
    parser.add_argument(
        "--circuit",
        action="append",
        default=[],
        metavar="NAME",
        help='a seed circuit ("circuit 2" or "2"), a built-in circuit ("Spa", "monza": the '
        "car's lap on its racing line gives the speeds), a racing-line CSV file (x and y "
        'columns), or "NAME=LO-HI" in km/h; repeatable (default: all six seed circuits)',
    )
    parser.add_argument(
        "--circuits-file",
        metavar="CSV",
        default=None,
        help="circuits from a CSV file with columns name, v_min_kph, v_max_kph (optional "
        "v_median_kph, roughness, road_class, ...)",
    )
    parser.add_argument(
        "--circuit-road",
        action="append",
        default=[],
        metavar="NAME=CLASS",
        help="the ISO 8608 road class (A-H) of one circuit, overriding its default (Table 1 "
        "roughness low/medium/high = B/C/D; built-in circuits C); repeatable",
    )
    parser.add_argument(
        "--circuit-roads",
        choices=("own", "common"),
        default="own",
        help="RHPI_t on each circuit's own road (default) or on the common --road-class / "
        "--road-profile road for every circuit",
    )


def _road_overrides(args) -> dict[str, Road]:
    from aeroride.io.circuits import road_for

    out = {}
    for spec in getattr(args, "circuit_road", None) or []:
        name, sep, cls = spec.rpartition("=")
        if not sep or not name.strip():
            raise CliError(f"--circuit-road {printable(spec)!r}: expected NAME=CLASS, e.g. Spa=B")
        out[name.strip().lower()] = road_for(cls, f"--circuit-road {printable(spec)!r}")
    return out


def _with_roads(args, circuits: list[Circuit]) -> list[Circuit]:
    """Apply --circuit-road and --circuit-roads to the chosen circuits."""
    import dataclasses

    overrides = _road_overrides(args)
    names = {c.name.lower() for c in circuits}
    unknown = [n for n in overrides if n not in names and f"circuit {n}" not in names]
    if unknown:
        raise CliError(
            f"--circuit-road: no circuit {unknown[0]!r} among "
            + ", ".join(printable(c.name) for c in circuits)
        )
    out = []
    for c in circuits:
        short = c.name.lower().removeprefix("circuit ")
        road: RoadPSD | None = overrides.get(c.name.lower(), overrides.get(short))
        if getattr(args, "circuit_roads", "own") == "common":
            road = None
        elif road is None:
            road = c.road
        out.append(dataclasses.replace(c, road=road))
    return out


def circuits_from_args(args, car: Car | None = None) -> tuple[Circuit, ...]:
    """The circuits to index: the file's, then each --circuit; all seed circuits if neither.

    A --circuit name is looked up among the file's circuits first, then the seed's, then the
    built-in circuits and files (driven by ``car``'s lap: the CAR argument when not given).
    """
    from aeroride.io.circuits import load_circuits, parse_circuit, seed_circuits

    seed = seed_circuits()
    from_file = load_circuits(Path(args.circuits_file)) if args.circuits_file else ()
    chosen = list(from_file)
    for spec in args.circuit:
        known = (*from_file, *seed)
        try:
            chosen.append(parse_circuit(spec, known=known))
        except CircuitError:
            car = load_car_arg(args) if car is None else car
            chosen.append(parse_circuit(spec, known=known, car=car))
    if not chosen:
        chosen = list(seed)
    out: dict[str, Circuit] = {}
    for c in chosen:
        if c.name in out:
            old = out[c.name]
            if (old.v_min, old.v_max) != (c.v_min, c.v_max):
                raise CliError(
                    f"circuit {c.name!r} is given twice with different speed windows "
                    f"({to_kph(old.v_min):.0f}-{to_kph(old.v_max):.0f} and "
                    f"{to_kph(c.v_min):.0f}-{to_kph(c.v_max):.0f} km/h)"
                )
            continue
        out[c.name] = c
    return tuple(_with_roads(args, list(out.values())))


# --------------------------------------------------------------------------------------------
# Output files


def write_output(what: str, path, writer, *payload) -> Path:
    """Write an output file via ``writer(path, *payload)``; an OSError becomes one line."""
    try:
        return writer(path, *payload)
    except OSError as e:
        raise CliError(f"cannot write the {what} file {path}: {e.strerror or e}") from None


def progress_bar(n_total: int, what: str):
    """A rich progress bar on stderr when it is a terminal, and its ``progress(done, total)``
    callback; (None, None) otherwise or for a single item."""
    if not sys.stderr.isatty() or n_total < 2:
        return None, None
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    bar = Progress(
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        console=Console(stderr=True),
        transient=True,
    )
    task = bar.add_task(what, total=n_total)
    return bar, lambda done, total: bar.update(task, completed=done)


WROTE_NAMES = 6  # files a "Wrote ..." line names before it counts the rest


def wrote_line(names: Iterable[str], out) -> str:
    """The one "Wrote ..." line of a command that writes a folder: ``"Wrote a.json, b.csv to
    DIR"``, the first :data:`WROTE_NAMES` names and a count of the rest for a long list; hidden
    files (the folder's ``.aeroride-manifest.json``) are not listed."""
    names = [printable(str(n)) for n in names if not str(n).startswith(".")]
    shown = ", ".join(names[:WROTE_NAMES])
    if len(names) > WROTE_NAMES:
        shown += f" and {len(names) - WROTE_NAMES} more files"
    return f"Wrote {shown} to {printable(str(out))}"
