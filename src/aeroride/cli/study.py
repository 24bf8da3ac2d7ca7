"""``aeroride study [CAR]``: setup studies (seed section 5, Figs. 11-14).

Setups come from the seed preset (``--preset seed``), single variations (``--vary``), levels per
key (``--levels``, one at a time or ``--factorial``), a Latin hypercube (``--lhs N --range``) or
other car files (``--compare``); :func:`aeroride.io.study_plan.plan_study` builds them and
:func:`aeroride.core.study.run_study` evaluates them. The command prints the RHPI change of every
setup per circuit and its rank (a failed setup with its reason), and writes ``study.csv`` (one
row per setup and circuit), ``study_rms.csv`` (the contact-load RMS per setup and speed),
``study.json``, the figures as PNG and ``study.html``.
"""

from __future__ import annotations

import argparse
import dataclasses
import warnings
from pathlib import Path

import numpy as np

from aeroride.cli import _common as c
from aeroride.cli._options import (
    OUT_RULE,
    add_clearance_argument,
    add_force_argument,
    add_linearisation_argument,
    clearance_from_args,
    linearisation_from_args,
    with_clearance,
)
from aeroride.core.clearance import GROUND_CONTACT_WARNING
from aeroride.core.stability import COMBINED_WEIGHTS, onset_text
from aeroride.core.study import StudyResult, run_study
from aeroride.errors import PlausibilityWarning
from aeroride.io.export import write_csv, write_json
from aeroride.io.outputs import OutputDir
from aeroride.io.study_export import rms_rows, study_dict, study_rows
from aeroride.io.study_plan import plan_study, setup_warnings
from aeroride.parallel import default_workers
from aeroride.text import printable

HELP = "setup studies: RHPI of setup variations per circuit, ranked against the baseline"
TABLE_ROWS = 40  # setups printed in full; larger studies print the best and the baseline
TIED_SHOWN = 3  # names of tied best setups printed per circuit
KEEP_SWEEP_UP_TO = 2000  # setups whose quasi-static curves are kept (figures, JSON)


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "study",
        help=HELP,
        description=HELP + " (seed section 5, Figs. 11-14). Variation values are written as in "
        'the car file ("8 mm"), as a relative change ("+10 %") or as an additive change '
        '("+1 mm", "+0.02"); see docs/studies.md.',
    )
    c.add_car_argument(p)
    c.add_circuit_arguments(p)
    _add_design_arguments(p)
    c.add_analysis_arguments(p)
    add_linearisation_argument(p)
    add_clearance_argument(p)
    p.add_argument(
        "--out",
        "-o",
        metavar="DIR",
        help="write CSV, JSON, figures and an HTML page here (no default: without --out the "
        f"study is printed and nothing is written; {OUT_RULE})",
    )
    p.add_argument("--no-figures", action="store_true", help="no PNG figures and no HTML page")
    add_force_argument(p)
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="worker processes (default: 1 for small studies, all cores from 64 setups)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on a Dask cluster at tcp://HOST:PORT (needs dask.distributed: "
        "pip install 'aeroride[dask]')",
    )
    p.set_defaults(func=run)


def _add_design_arguments(p) -> None:
    p.add_argument(
        "--preset",
        choices=("seed",),
        help="the seed's one-at-a-time study: ride heights, bump-stop gaps, aero balance, "
        "soft/stiff suspension",
    )
    p.add_argument(
        "--step",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a step of the preset: ride_height (default 2 mm), bump_stop_gap (1 mm), balance "
        "(0.02), spring_rate (20, in %%)",
    )
    p.add_argument(
        "--vary",
        action="append",
        default=[],
        metavar="KEY=VALUE[,KEY=VALUE]",
        help='a setup: one or more variations applied together ("rear.bump_stop_gap=8 mm"); '
        "repeatable, each one a setup",
    )
    p.add_argument(
        "--levels",
        action="append",
        default=[],
        metavar="KEY=V1|V2|...",
        help="levels of a key, each a setup (one at a time), or combined with --factorial",
    )
    p.add_argument(
        "--factorial", action="store_true", help="combine the --levels as a full factorial"
    )
    p.add_argument("--lhs", type=int, metavar="N", help="a Latin hypercube of N setups")
    p.add_argument(
        "--range",
        action="append",
        default=[],
        metavar="KEY=LO:HI",
        help='a range of the Latin hypercube ("rear.bump_stop_gap=4 mm:8 mm", '
        '"front.spring_rate=-20%%:+20%%")',
    )
    p.add_argument(
        "--rng-seed",
        type=int,
        default=0,
        dest="seed",
        metavar="N",
        help="random seed of the Latin hypercube (default 0)",
    )
    # the old name, hidden: "--seed" next to "--preset seed" (the paper) read as the same thing
    p.add_argument("--seed", type=int, default=0, dest="seed", help=argparse.SUPPRESS)
    p.add_argument(
        "--compare", nargs="+", default=[], metavar="CAR", help="other car files to compare"
    )


# --------------------------------------------------------------------------------------------
# Running


def run(args) -> int:
    con = c.console()
    # plausibility warnings of the car files are listed per setup, not one Python warning each
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PlausibilityWarning)
        clearance_from_args(args)  # a bad length fails before the car is loaded
        if args.out and not args.no_figures:  # before the study, not after
            c.require_extra("matplotlib", "study --out", "or --no-figures")
        car = with_clearance(c.load_car_arg(args), args)
        circuits = c.circuits_from_args(args)
        road, _ = c.road_from_args(args)
        band = c.band_from_args(args)
        speeds = c.speeds_from_args(args, circuits)
        plan = plan_study(
            car,
            preset=args.preset,
            steps=args.step,
            vary=args.vary,
            levels=args.levels,
            factorial=args.factorial,
            lhs=args.lhs,
            ranges=args.range,
            seed=args.seed,
            compare=args.compare,
        )
        plan = short_compare_names(plan, args.compare)
        if args.compare and args.clearance is not None:  # every compared car file
            cars = [(s, with_clearance(x, args)) for s, x in plan.setups]
            plan = dataclasses.replace(plan, setups=cars)
        res = _run(args, plan, circuits, road, band, speeds)
        car_notes = setup_warnings(plan, car)
    print_study(con, res, car)
    print_car_warnings(con, car_notes)
    res.require_comparison()  # nothing compared: an error, and no files written
    if args.out:
        out = Path(args.out)
        written = write_outputs(out, res, car, road, figures=not args.no_figures, force=args.force)
        con.print("\n" + c.wrote_line((p.name for p in written), out))
    return 0


def _run(args, plan, circuits, road, band, speeds) -> StudyResult:
    """Evaluate the plan's setups, with a progress bar on a terminal."""
    n = len(plan.setups)
    workers = default_workers(n) if args.workers is None else args.workers
    if workers < 1:
        raise c.CliError(f"--workers: expected 1 or more, got {workers}")
    bar, progress = c.progress_bar(n, "setups")
    try:
        if bar is not None:
            bar.start()
        return run_study(
            plan.setups,
            plan.make_car,
            circuits,
            road=road,
            speeds=speeds,
            band=band,
            names=plan.names,
            labels=plan.labels,
            groups=plan.groups,
            workers=workers,
            scheduler=args.scheduler,
            progress=progress,
            keep_sweep=n <= KEEP_SWEEP_UP_TO,
            levels=plan.levels,
            linearisation=linearisation_from_args(args),
        )
    finally:
        if bar is not None:
            bar.stop()


def short_compare_names(plan, files):
    """A comparison of car files that share the baseline's ``name`` (copies of one car) names
    each by its file alone ("rh35.toml"; "baseline" for the CAR argument), not by the car's
    name and the file: the tables stay readable. Cars named apart keep their names."""
    if plan.kind != "compare" or not files:
        return plan
    cars = [car for _, car in plan.setups]
    if any(car.name != cars[0].name for car in cars):
        return plan
    shown = [Path(p).name for p in files]
    if len(set(shown)) < len(shown):  # the same file name in two folders: the paths as given
        shown = [str(p) for p in files]
    names = ["baseline", *shown]
    if len(set(names)) < len(names):
        return plan
    setups = [
        (dataclasses.replace(setup, name=n), car)
        for (setup, car), n in zip(plan.setups, names, strict=True)
    ]
    return dataclasses.replace(plan, setups=setups, names=names)


def print_car_warnings(con, notes: list[tuple[str, tuple[str, ...]]]) -> None:
    """The car-file warnings per setup (values outside their typical range)."""
    if not notes:
        return
    c.heading(con, "Warnings of the car files")
    for name, found in notes:
        c.print_warnings(con, [f"{name}: {w}" for w in found])  # printable there


# --------------------------------------------------------------------------------------------
# Table


def print_study(con, res: StudyResult, car) -> None:
    """Per setup: the average RHPI change per circuit [%] and rank; a failed setup's reason."""
    title = f"Setup study: {car.name} ({res.size} setups, {len(res.circuits)} circuits)"
    c.heading(con, printable(title), first=True)
    rank = res.rank()
    pct = res.change_pct[:, :, 2]
    design = any(n.startswith(("lhs ", "factorial ")) for n in res.names)
    reasons = [res.reason(s) for s in range(res.size)]
    failed = any(reasons)
    cols = ["setup"] + [f"{printable(ci.name)}\n% (rank)" for ci in res.circuits]
    cols += ["mean\nrank"] + (["variations"] if design else []) + (["note"] if failed else [])
    tbl = c.table(con, *cols)
    if failed:
        tbl.columns[-1].justify = "left"
    blank = [""] * (design + failed)
    base = [c.fmt_rhpi(b, ".1f") for b in res.index[res.baseline, :, 2]]
    tbl.add_row(f"baseline RHPI [{c.RHPI_UNIT}]", *base, "", *blank)
    mean_rank = _mean_rank(res, rank)
    order = list(range(res.size))
    if res.size > TABLE_ROWS:
        best = [int(i) for i in np.argsort(np.nan_to_num(mean_rank, nan=np.inf), kind="stable")]
        order = sorted(
            {res.baseline, *best[: TABLE_ROWS - 1]},
            key=lambda i: (np.isnan(mean_rank[i]), np.nan_to_num(mean_rank[i])),
        )
    red = "bold red" if con.is_terminal else None
    for s in order:
        more = [printable(res.labels[s]) if s != res.baseline else ""] if design else []
        if res.errors[s]:
            dashes = ["-"] * (len(res.circuits) + 1)
            why = "failed: " + printable(res.errors[s])
            tbl.add_row(printable(res.names[s]), *dashes, *more, why, style=red)
            continue
        cells = [
            f"{c.fmt(pct[s, j], '+.2f')} ({c.fmt(rank[s, j], '.0f')})"
            for j in range(len(res.circuits))
        ]
        note = [("no RHPI: " + printable(reasons[s])) if reasons[s] else ""] if failed else []
        tbl.add_row(printable(res.names[s]), *cells, c.fmt(mean_rank[s], ".1f"), *more, *note)
    c.print_table(con, tbl)
    n_failed = int((~res.ok).sum())
    if res.size > TABLE_ROWS:
        con.print(f"(the {len(order)} setups of best mean rank; all {res.size} are in study.csv)")
    if n_failed:
        con.print(
            f"{n_failed} of {res.size} setups could not be evaluated (the reasons above "
            "and in study.csv)"
        )
    winners = res.leaders()
    con.print("Best per circuit (lowest average RHPI): " + _winners(winners))
    print_time_weighted(con, res, order)
    print_stability(con, res, order)
    print_ground_contact(con, res)
    base_warn = res.warnings[res.baseline]
    if base_warn:
        c.heading(con, "Warnings of the baseline")
        c.print_warnings(con, base_warn)


def print_ground_contact(con, res: StudyResult) -> None:
    """One line naming the setups whose dynamic ride height reaches the ground clearance with a
    probability above the warning level at some speed (nothing if none does)."""
    p = res.ground_contact_probability
    if p is None:
        return
    worst = np.nan_to_num(p, nan=0.0).reshape(res.size, -1).max(axis=1, initial=0.0)
    hit = [s for s in range(res.size) if worst[s] > GROUND_CONTACT_WARNING]
    if not hit:
        return
    names = ", ".join(printable(res.names[s]) for s in hit[:TIED_SHOWN])
    more = f" and {len(hit) - TIED_SHOWN} more" if len(hit) > TIED_SHOWN else ""
    con.print(
        f"Ground contact above {GROUND_CONTACT_WARNING:.0%} at some speed on the analysis road: "
        f"{len(hit)} of {res.size} setups ({names}{more}; per speed in study.json and "
        "study_rms.csv)"
    )


def _onset(onset: float, res: StudyResult) -> str:
    """A setup's onset of instability [km/h], or up to which speed it was found stable."""
    last = float(res.speed[-1]) if len(res.speed) else None
    return onset_text(None if np.isnan(onset) else float(onset), last)


def _mean_rank(res: StudyResult, rank: np.ndarray) -> np.ndarray:
    """Each setup's mean rank over the circuits (s,); NaN for a failed setup or one without a
    rank on some circuit."""
    if not res.circuits:
        return np.full(res.size, np.nan)
    return np.where(
        res.ok & np.isfinite(rank).all(axis=1), np.nan_to_num(rank).mean(axis=1), np.nan
    )


def _winners(leaders: dict[str, list[str]]) -> str:
    """The best setups per circuit, "a = b (tied)" when several share rank 1 (the first
    :data:`TIED_SHOWN` of them and how many more)."""
    parts = []
    for k, names in leaders.items():
        shown = " = ".join(printable(n) for n in names[:TIED_SHOWN])
        more = len(names) - TIED_SHOWN
        tied = f" and {more} more, tied" if more > 0 else " (tied)" if len(names) > 1 else ""
        parts.append(f"{printable(k)}: {shown}{tied}")
    return "; ".join(parts) or "none"


def print_time_weighted(con, res: StudyResult, order) -> None:
    """Per setup: RHPI_t [N] (average of the axles) on each circuit's road, and its rank."""
    if not res.circuits or res.time_weighted is None:
        return
    tw, rank = res.time_weighted[:, :, 2], res.rank(weighted=True)
    c.heading(con, "Time-weighted RHPI_t [N] on each circuit's road (rank)")
    tbl = c.table(con, "setup", *(f"{printable(ci.name)}\nN (rank)" for ci in res.circuits))
    for s in order:
        cells = [
            f"{c.fmt(tw[s, j], '.0f')} ({c.fmt(rank[s, j], '.0f')})"
            for j in range(len(res.circuits))
        ]
        tbl.add_row(printable(res.names[s]), *cells)
    c.print_table(con, tbl)
    winners = res.leaders(weighted=True)
    con.print("Best per circuit (lowest average RHPI_t): " + _winners(winners))


def print_stability(con, res: StudyResult, order) -> None:
    """Per setup and circuit: the aero-stability index S, the combined index J and J's rank."""
    if not res.circuits or res.stability is None:
        return
    w_r, w_s = COMBINED_WEIGHTS
    c.heading(
        con, "Aero-stability index S (higher is better) and combined index J (lower is better)"
    )
    tbl = c.table(con, "setup", *(f"{printable(ci.name)}\nS / J (rank)" for ci in res.circuits))
    tbl.add_column("onset\nkm/h")
    stab, comb, rank = res.stability, res.combined, res.rank_combined()
    for s in order:
        cells = [
            f"{c.fmt(stab[s, j], '.2f')} / {c.fmt(comb[s, j], '.3f')} ({c.fmt(rank[s, j], '.0f')})"
            for j in range(len(res.circuits))
        ]
        onset = res.onset[s] if res.onset is not None else np.nan
        tbl.add_row(printable(res.names[s]), *cells, _onset(onset, res))
    c.print_table(con, tbl)
    con.print(
        "S: time-weighted body (heave, pitch) damping ratio over 0.3, less a penalty when the "
        f"onset of instability is near the circuit's top speed; J = {w_r:g} RHPI/RHPI_baseline "
        f"+ {w_s:g} (1 - S) (docs/optimisation.md); onset: the lowest unstable speed, or "
        '"none up to" the last analysed speed'
    )
    winners = res.leaders_combined()
    con.print("Best per circuit (lowest J): " + _winners(winners))


# --------------------------------------------------------------------------------------------
# Files


def write_outputs(
    out: Path, res: StudyResult, car, road, *, figures: bool = True, force: bool = False
) -> list[Path]:
    """Write the study's files into ``out`` (:class:`~aeroride.io.outputs.OutputDir`).

    Everything is built first and committed at the end; a rerun replaces the previous study's
    files and removes those it no longer writes (the figures with ``--no-figures``).
    """
    from aeroride.report.study import PAGE, figure_pngs, render_html  # imports matplotlib

    with OutputDir(out, "study", force=force, main=PAGE) as od:
        write_csv(od.path("study.csv"), *study_rows(res))
        write_csv(od.path("study_rms.csv"), *rms_rows(res))
        write_json(od.path("study.json"), study_dict(res, car, road))
        if figures:
            pngs = figure_pngs(res)
            for name, png in pngs.items():
                od.write(f"{name}.png", png)
            od.write(PAGE, render_html(res, car, road, pngs))
    return [Path(out) / p.name for p in od.written]
