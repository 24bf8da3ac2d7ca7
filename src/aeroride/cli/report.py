"""``aeroride report [CAR] --out DIR``: every figure, the JSON and one self-contained HTML page.

The target is checked first and the car loaded and analysed before anything is written, so a
bad target or a car file with an error fails with one line and leaves nothing behind; the report
is built in a staging directory and committed at the end (:mod:`aeroride.io.outputs`): DIR
holds the previous report or the new one, and files the report did not write are never touched.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

from aeroride.cli import _common as c
from aeroride.cli._options import (
    add_clearance_argument,
    add_force_argument,
    add_linearisation_argument,
    clearance_from_args,
    linearisation_from_args,
    with_clearance,
)
from aeroride.core.analysis import AnalysisResult, analyze, speeds_covering
from aeroride.core.conventions import DEFAULT_BAND
from aeroride.text import printable

if TYPE_CHECKING:
    from rich.progress import Progress

HELP = "write every figure, the analysis JSON and a self-contained HTML report"
DEFAULT_OUT = "aeroride-report"


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "report",
        help=HELP,
        description=HELP + " (seed Figs. 5-14). A previous report in DIR is replaced; any other "
        "non-empty directory is refused unless --force is given, and even then only the "
        "report's own files are written.",
    )
    c.add_car_argument(p)
    c.add_out_argument(p, DEFAULT_OUT, "report")
    add_force_argument(p)
    c.add_circuit_arguments(p)
    c.add_analysis_arguments(p)
    add_linearisation_argument(p)
    add_clearance_argument(p)
    from aeroride.cli.fullcar import add_report_arguments

    add_report_arguments(p)  # a full-car file gets the full car's page (per corner, roll, warp)
    p.set_defaults(func=run)


def _progress() -> Progress:
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    err = Console(file=sys.stderr)
    return Progress(
        TextColumn("{task.description:<34}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TimeElapsedColumn(),
        console=err,
        transient=True,
        disable=not err.is_terminal,
    )


def analyze_for_report(
    car, circuits, *, road, speeds=None, band=DEFAULT_BAND, linearisation="tangent"
) -> tuple[AnalysisResult, list[str]]:
    """The analysis, with the RHPI of every circuit whose window has valid results.

    A report is most needed when something goes wrong, so a circuit whose window reaches over
    unstable or grounded speeds (or outside ``speeds``) is left out of the RHPI with a note,
    instead of failing the whole report as ``aeroride analyze`` does.
    """
    grid = speeds_covering(circuits) if speeds is None else speeds
    res = analyze(
        car,
        circuits,
        road=road,
        speeds=grid,
        band=band,
        on_invalid="skip",
        linearisation=linearisation,
    )
    return res, [f"no RHPI for {reason}" for _, reason in res.rhpi.skipped]


def run(args) -> int:
    c.require_extra("matplotlib", "report")  # before the analysis, not after
    from aeroride import report  # matplotlib is imported only by the command that needs it
    from aeroride.cli.fullcar import is_full_car_file, refuse_full_car_options, run_report

    if is_full_car_file(args.car):
        return run_report(args)
    refuse_full_car_options(args, "report")

    road, _ = c.road_from_args(args)
    band = c.band_from_args(args)
    speeds = c.parse_speeds(args.speeds) if args.speeds else None
    out = Path(args.out)
    clearance_from_args(args)  # a bad --clearance fails before anything is done
    report.check_target(out, force=args.force)  # fail before the analysis, not after
    with _progress() as bar:
        task = bar.add_task("loading the car", total=2 + len(report.plots.FIGURES) + 2)
        car = with_clearance(c.load_car_arg(args), args)
        circuits = c.circuits_from_args(args, car)
        bar.update(task, advance=1, description="analysing")
        res, notes = analyze_for_report(
            car,
            circuits,
            road=road,
            speeds=speeds,
            band=band,
            linearisation=linearisation_from_args(args),
        )
        total = 2 + len(report.figure_names(res)) + 2
        bar.update(task, advance=1, description="writing the report", total=total)

        def step(msg: str) -> None:
            bar.update(task, advance=1, description=msg)

        path = report.write_report(
            res, out, progress=step, notes=notes, circuits=circuits, force=args.force
        )
    con = c.console()
    if notes or res.warnings:
        c.print_warnings(con, [*notes, *res.warnings])
    names = sorted((p.name for p in path.parent.iterdir()), key=lambda n: (n != path.name, n))
    con.print(c.wrote_line(names, path.parent))
    con.print(f"Open {printable(path)}")
    return 0
