"""``aeroride optimise [CAR]``: the setup with the best index for the circuits, within limits.

Variables: car-file keys with a range (``--range KEY=LO:HI``, as ``study --range``; the old
spelling ``--vary KEY=LO:HI`` still works), integer with
``--integer KEY``; constraints ``--constraint NAME>=V``, ``NAME<=V`` or ``NAME=LO:HI`` in the
units of :data:`UNITS`; ``--objective`` (two or three give a Pareto front). The work is
:func:`aeroride.core.optimise.optimise`'s; this module parses, calls, prints and writes
``optimise.json``, ``optimise.csv``, ``best.toml`` and the figures (docs/optimisation.md).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import hashlib
import json
import math
import re
from pathlib import Path

from aeroride import __version__
from aeroride.cli import _common as c
from aeroride.cli._options import (
    add_clearance_argument,
    add_force_argument,
    add_linearisation_argument,
    clearance_from_args,
    linearisation_from_args,
    with_clearance,
)
from aeroride.core.conventions import KPH
from aeroride.core.optimise import (
    DISTINCT_SHARE,
    HALF_CAR_OBJECTIVES,
    METRICS,
    OBJECTIVES,
    Constraint,
    Evaluation,
    OptimiseResult,
    Problem,
    Variable,
    optimise,
)
from aeroride.io.export import plain, write_csv, write_json
from aeroride.io.outputs import OutputDir
from aeroride.io.study_plan import split_key_value
from aeroride.io.variations import FullSetupBuilder, SetupBuilder, build_car, parse_range
from aeroride.text import printable

HELP = "setup optimisation: the setup with the lowest RHPI for the circuits, within constraints"
TOP = 10  # setups in the printed table and the CSV
DEFAULT_OUT = "aeroride-optimise"  # as ./aeroride-report, ./aeroride-rig, ./aeroride-correlate
_CONSTRAINT = re.compile(r"^\s*(?P<name>[a-z_]+)\s*(?P<op>>=|<=|=)\s*(?P<value>.+?)\s*$")


# fmt: off
UNITS = {  # metric -> (display unit, factor from display to SI)
    "clearance": ("mm", 1e-3), "ground_contact": ("-", 1.0), "damping": ("-", 1.0),
    "balance_shift": ("-", 1.0), "bump_stop_front": ("km/h", KPH),
    "bump_stop_rear": ("km/h", KPH), "cz": ("-", 1.0),
}
_CONSTRAINT_HELP = "NAME>=V, NAME<=V or NAME=LO:HI; names [units]: " + ", ".join(
    f"{k} [{u}]" for k, (u, _) in UNITS.items())
_LIST = {"action": "append", "default": []}
_OPTIONS = (  # (flag, argparse keywords): a table, one option a line
    ("--circuit-weight", {**_LIST, "metavar": "NAME=W", "help": "weight of a circuit (default 1)"}),
    ("--range", {**_LIST, "dest": "ranges", "metavar": "KEY=LO:HI", "help": "a variable and "
     'its range, as study --range ("rear.bump_stop_gap=4 mm:8 mm", '
     '"front.spring_rate=-20%%:+20%%"); repeatable'}),
    # the old spelling (study's --vary is one setting): kept working, not listed
    ("--vary", {"action": "append", "dest": "ranges", "help": argparse.SUPPRESS}),
    ("--integer", {**_LIST, "metavar": "KEY", "help": "a --range key with whole values (clicks)"}),
    ("--constraint", {**_LIST, "metavar": "SPEC", "help": _CONSTRAINT_HELP}),
    ("--objective", {**_LIST, "choices": list(OBJECTIVES), "help": "objective (default rhpi); "
     "the first is optimised, two or three also give a Pareto front"}),
    ("--reference-speed", {"default": "200 km/h", "metavar": "SPEED",
                           "help": 'speed of the cz metric and the downforce objective '
                           '(default "200 km/h"; a bare number is in km/h)'}),
    ("--rng-seed", {"type": int, "default": 0, "dest": "seed", "metavar": "N",
                    "help": "random seed of the search: the same seed, the same answer (0)"}),
    ("--seed", {"type": int, "default": 0, "dest": "seed", "help": argparse.SUPPRESS}),  # old
    ("--generations", {"type": int, "default": 60, "help": "most generations per objective (60)"}),
    ("--popsize", {"type": int, "default": 15, "help": "population per variable (15)"}),
    ("--workers", {"type": int, "default": 1, "metavar": "N", "help": "worker processes (1)"}),
    ("--scheduler", {"metavar": "ADDRESS", "help": "a Dask cluster at tcp://HOST:PORT"}),
    ("--resume", {"action": "store_true", "help": "reuse the evaluations of the run in --out"}),
    ("--no-figures", {"action": "store_true", "help": "no PNG figures"}),
)
# fmt: on


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("optimise", help=HELP, description=HELP + "; docs/optimisation.md")
    c.add_car_argument(p)
    c.add_circuit_arguments(p)
    for flag, kw in _OPTIONS:
        p.add_argument(flag, **kw)
    c.add_analysis_arguments(p)
    add_linearisation_argument(p)
    add_clearance_argument(p)
    p.add_argument(
        "--coherence",
        default="isotropic",
        metavar="RHO",
        help='a full car\'s left/right road coherency: "isotropic" (default) or a number in '
        "[-1, 1] (1: identical tracks)",
    )
    c.add_out_argument(p, DEFAULT_OUT, "output")
    add_force_argument(p)
    p.set_defaults(func=run)


def _variables(specs, integers) -> tuple[tuple[Variable, ...], tuple]:
    out, kinds = [], []
    for spec in specs:
        key, text = split_key_value(spec, "--range")
        kind, lo, hi, unit = parse_range(key, text, "--range")
        shown = "factor" if kind == "scale" else unit
        out.append(Variable(key, lo, hi, integer=key in integers, unit=shown))
        kinds.append((key, kind, unit))
    unknown = set(integers) - {v.key for v in out}
    if unknown:
        raise c.CliError(f"--integer {sorted(unknown)[0]}: not a --range key")
    return tuple(out), tuple(kinds)


def _number(text: str, option: str) -> float:
    with contextlib.suppress(ValueError):
        if math.isfinite(value := float(text)):
            return value
    raise c.CliError(f'{option}: cannot read the number "{printable(text)}"')


def parse_constraint(spec: str) -> Constraint:
    """``"clearance>=5"`` (in :data:`UNITS`) as a :class:`Constraint` in SI units."""
    m = _CONSTRAINT.match(spec)
    if m is None or m["name"] not in METRICS:
        raise c.CliError(
            f'--constraint "{printable(spec)}": expected NAME>=V, NAME<=V or '
            f"NAME=LO:HI with NAME one of {', '.join(METRICS)}"
        )
    factor = UNITS[m["name"]][1]
    if m["op"] == "=":
        parts = m["value"].split(":")
        if len(parts) != 2:
            raise c.CliError(f'--constraint "{printable(spec)}": expected NAME=LO:HI')
        lo, hi = (_number(x.strip(), "--constraint") * factor for x in parts)
        return Constraint(m["name"], low=lo, high=hi)
    value = _number(m["value"], "--constraint") * factor
    return Constraint(m["name"], **({"low": value} if m["op"] == ">=" else {"high": value}))


def _weights(specs, circuits):
    if not specs:
        return None
    names = [ci.name for ci in circuits]
    w = dict.fromkeys(names, 1.0)
    for spec in specs:
        k, v = split_key_value(spec, "--circuit-weight")
        if k not in w:
            raise c.CliError(f"--circuit-weight: no circuit {printable(k)!r} among {names}")
        w[k] = _number(v, "--circuit-weight")
    return tuple(w[n] for n in names)


def analysis_signature(problem: Problem, car) -> dict:
    """What an evaluation's numbers depend on besides its levels: the car (its document's
    hash), the variables' keys and kinds, circuits and weights, road, band, speeds, reference
    speed, the linearisation (when not the tangent one). A resumed run reuses evaluations only
    when this is unchanged."""
    doc = getattr(problem.make_car, "document", None) or car.meta.get("document")
    text = json.dumps(doc, sort_keys=True, default=str) if doc is not None else repr(car)
    road = problem.road
    return plain(
        {
            "car": car.name,
            "car_sha256": hashlib.sha256(text.encode()).hexdigest(),
            "variables": [list(k) for k in getattr(problem.make_car, "kinds", ())],
            "circuits": [ci.name for ci in problem.circuits],
            "circuit_weights": problem.weights.tolist(),
            "road": "ISO 8608 class C" if road is None else getattr(road, "name", repr(road)),
            "band_hz": list(problem.band),
            "speeds_kph": [round(float(x) / KPH, 9) for x in problem.analysis_speeds()],
            "reference_speed_kph": round(problem.reference_speed / KPH, 9),
            **_linearisation(problem),
            **({"model": "full car", "coherence": problem.coherence} if problem.full_car else {}),
        }
    )


def _linearisation(problem: Problem) -> dict:
    """The linearisation for the signature; absent when tangent, so that the runs made before
    the option existed still resume."""
    lin = problem.linearisation
    return {} if lin == "tangent" else {"linearisation": lin}


def _check_signature(found: dict | None, want: dict, where: Path) -> None:
    if found is None:
        return
    diff = [k for k in dict.fromkeys([*want, *found]) if found.get(k) != want.get(k)]
    if diff:
        raise c.CliError(
            f"--resume: the run in {where} analysed another problem ({', '.join(diff)} "
            "differ); run without --resume, or with its options"
        )


def _history(out: Path, journal: Path, keys, signature: dict) -> list[Evaluation]:
    """The evaluations of the previous run in ``out`` and of its journal (an interrupted run),
    if they were made for the same analysis (:func:`analysis_signature`)."""
    rows = []
    try:
        if (out / "optimise.json").is_file():
            data = json.loads((out / "optimise.json").read_text())
            _check_signature(data.get("analysis"), signature, out)
            rows += data["evaluations"]
        if journal.is_file():
            lines = [json.loads(line) for line in journal.read_text().splitlines() if line]
            for line in lines:
                if "analysis" in line:
                    _check_signature(line["analysis"], signature, journal)
            rows += [line for line in lines if "analysis" not in line]
        return [Evaluation.from_dict(r, keys) for r in rows]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise c.CliError(f"--resume: cannot read the previous run in {out}: {e}") from None


def _builder(args, kinds):
    """(builder, baseline half car, full?): a full-car file is optimised as the full car
    (:class:`~aeroride.io.variations.FullSetupBuilder`), a half-car file as before."""
    from aeroride.io.carfile import read_car_document
    from aeroride.io.fullcar import full_setup_builder, is_full_car_document

    clearance_from_args(args)  # a bad length fails before the car is loaded
    if args.car is not None and is_full_car_document(read_car_document(args.car)[0]):
        if args.clearance is not None:
            raise c.CliError("--clearance: the full car takes the clearance of its car file")
        make = full_setup_builder(args.car, kinds)
        args.car_noted = True  # not the half-car reduction's note (a circuit loads the car)
        c.console().print(
            f"Full car: {printable(str(args.car))} is a full-car file, the four-wheel car is "
            "optimised (analyze-full's RHPI)",
            soft_wrap=True,
        )
        return make, make.car, True
    from aeroride.cli.fullcar import refuse_full_car_options

    refuse_full_car_options(args, "optimise")
    car = with_clearance(c.load_car_arg(args), args)  # every setup keeps it (as a study's)
    return SetupBuilder(car, kinds), car, False


def _coherence(args):
    from aeroride.cli.fullcar import _coherence as parse

    return parse(args.coherence)


def run(args) -> int:
    con = c.console()
    if not args.no_figures:  # before the search, not after
        c.require_extra("matplotlib", "optimise", "or --no-figures")
    variables, kinds = _variables(args.ranges, args.integer)
    make, car, full = _builder(args, kinds)
    circuits = c.circuits_from_args(args)
    analysis = {"road": c.road_from_args(args)[0], "band": c.band_from_args(args)}
    problem = Problem(
        make,
        variables,
        circuits,
        objectives=tuple(args.objective) or ("rhpi",),
        constraints=tuple(parse_constraint(s) for s in args.constraint),
        circuit_weights=_weights(args.circuit_weight, circuits),
        speeds=c.speeds_from_args(args, circuits),
        reference_speed=c.parse_one_speed(str(args.reference_speed), "--reference-speed"),
        linearisation=linearisation_from_args(args),
        full_car=full,
        coherence=_coherence(args),
        **analysis,
    )
    for end in ("low", "high"):  # a bad key or unit stops here, and implausible ends warn once
        ends = {v.key: getattr(v, end) for v in variables}
        if full:
            dataclasses.replace(make, quiet=False)(ends)
        else:
            build_car(car, make.variations(ends))
    out = Path(args.out)
    OutputDir(out, "optimise", force=args.force).check()  # refused now, not after the run
    journal = out.parent / f".{out.name}.optimise-journal.jsonl"
    sig = analysis_signature(problem, car)
    history = _history(out, journal, problem.keys, sig) if args.resume else []
    res = _search(args, problem, journal, history, sig)
    print_result(con, res, car)
    written = write_outputs(
        out, res, make, figures=not args.no_figures, force=args.force, signature=sig
    )
    journal.unlink(missing_ok=True)  # everything is in optimise.json now
    con.print("\n" + c.wrote_line((p.name for p in written), out))
    res.require_feasible()
    return 0


def _search(args, problem: Problem, journal: Path, history, signature) -> OptimiseResult:
    """The optimiser, every batch of new evaluations appended to the journal as it finishes
    (its first line the analysis signature)."""
    total = 1 + len(set(problem.objectives)) * (args.generations + 1) * args.popsize
    bar, progress = c.progress_bar(total * len(problem.variables), "setups (at most)")
    try:
        journal.parent.mkdir(parents=True, exist_ok=True)
        log = open(journal, "a" if args.resume else "w")
        if log.tell() == 0:
            log.write(json.dumps({"analysis": signature}) + "\n")
    except OSError as e:
        raise c.CliError(f"cannot write the journal {journal}: {e.strerror or e}") from None

    def on_batch(evals):
        log.writelines(json.dumps(plain(e.as_dict(problem.keys))) + "\n" for e in evals)
        log.flush()

    de = {"seed": args.seed, "popsize": args.popsize, "maxiter": args.generations}
    pool = {"workers": args.workers, "scheduler": args.scheduler, "history": history}
    tick = progress and (lambda n: progress(n, total * len(problem.variables)))
    try:
        if bar is not None:
            bar.start()
        return optimise(problem, **de, **pool, on_batch=on_batch, progress=tick)
    finally:
        log.close()
        if bar is not None:
            bar.stop()


def _fmt(name: str, value: float, spec: str = ".4g") -> str:
    """An objective's value for the table: RHPI in kN*km/h, the others in ``spec``."""
    return c.fmt_rhpi(value) if OBJECTIVES[name][1] == "N*km/h" else c.fmt(value, spec)


def variable_unit(v) -> str:
    """The unit a variable's levels are shown in: its car-file key's, "factor" for a scale."""
    return v.unit or "factor"


def variable_format(v) -> str:
    """One number format per variable: four significant digits at the size of its bounds."""
    big = max(abs(v.low), abs(v.high))
    if v.integer:
        return ".0f"
    return f".{max(0, 3 - math.floor(math.log10(big))) if big > 0 else 3}f"


def top_title(n: int = TOP) -> str:
    """The title of the top-setups table: what "distinct" means."""
    return (
        f"The {n} best distinct setups (each differs from every better one by more than "
        f"{100 * DISTINCT_SHARE:g} % of some variable's range)"
    )


def print_result(con, res: OptimiseResult, car) -> None:
    """The top setups, the constraints at the best, the Pareto knee."""
    from aeroride.report.optimise import column_format, constraint_text, evaluations_text

    p = res.problem
    title = f"Setup optimisation: {car.name} ({evaluations_text(res)}; "
    c.heading(con, printable(title + ", ".join(ci.name for ci in p.circuits) + ")"), first=True)
    names = list(dict.fromkeys(p.objectives))
    units = [c.RHPI_UNIT if OBJECTIVES[n][1] == "N*km/h" else OBJECTIVES[n][1] for n in names]
    heads = [f"{n}\n[{u}]" for n, u in zip(names, units, strict=True)]
    var_heads = [f"{v.key}\n[{variable_unit(v)}]" for v in p.variables]
    formats = [variable_format(v) for v in p.variables]
    tbl = c.table(con, "setup", *var_heads, *heads, title=top_title())
    rows = [("baseline", 0)] + [(f"#{r + 1}", i) for r, i in enumerate(res.top(TOP))]
    got = {n: [res.history[i].objectives.get(n, math.nan) for _, i in rows] for n in names}
    col = {n: column_format(v) for n, v in got.items()}  # one format per column
    for row, (label, i) in enumerate(rows):
        e = res.history[i]
        lv = [c.fmt(x, f) for x, f in zip(e.levels, formats, strict=False)]
        lv = lv or ["-"] * len(p.variables)  # the baseline has no levels
        tbl.add_row(label, *lv, *[_fmt(n, got[n][row], col[n]) for n in names])
    c.print_table(con, tbl)
    for k, value, status in res.constraint_status():
        unit, f = UNITS[k.metric]
        text = constraint_text(k, (unit, 1.0 / f))  # as written on the command line
        con.print(f"constraint {text}: {value / f:.4g} -> {status}")
    for line in res.at_bounds():
        con.print(f"variable {line}")
    if res.knee is not None:
        at = zip(p.variables, res.history[res.knee].levels, strict=True)
        knee = ", ".join(
            f"{v.key} = {x:{variable_format(v)}} {'x baseline' if v.unit == 'factor' else v.unit}"
            for v, x in at
        )
        con.print(f"Pareto front: {len(res.pareto)} setups; knee at {knee}")


def result_dict(res: OptimiseResult, car, signature: dict | None = None) -> dict:
    """The run as JSON: the car, the analysis signature, then :meth:`OptimiseResult.as_dict`."""
    meta = {"aeroride_version": __version__, "car": car.name}
    meta["car_file"] = str(car.meta.get("file", ""))
    if signature is not None:
        meta["analysis"] = signature
    return plain({**meta, **res.as_dict()})


def history_rows(res: OptimiseResult) -> tuple[list[str], list[list]]:
    """Every evaluation in order: levels, every objective, every metric (mm, km/h), whether it
    meets the constraints, the violated ones, the error."""
    from aeroride.report.optimise import metric_display

    p = res.problem
    shown = {m: metric_display(m) for m in METRICS}
    metrics = [m if u == "-" else f"{m}_{u.replace('/', '_per_')}" for m, (u, _) in shown.items()]
    names = OBJECTIVES if p.full_car else HALF_CAR_OBJECTIVES
    header = ["evaluation", *p.keys, *names, *metrics]
    header += ["feasible", "violated", "error"]
    rows = []
    for i, e in enumerate(res.history):
        levels: list = list(e.levels) or [""] * len(p.keys)
        bad = [n for n, v in res.violations(e).items() if v > 0 and n != "analysis"]
        rows.append(
            [i, *levels, *(e.objectives.get(o, math.nan) for o in names)]
            + [e.metrics.get(m, math.nan) * f for m, (_, f) in shown.items()]
            + [int(res.feasible(e)), "; ".join(bad), e.error]
        )
    return header, rows


def full_car_file_text(make: FullSetupBuilder, levels, written_by: str) -> str:
    """The full-car file of a setup: the baseline's whole document (roll keys and corner
    tables) with its variations, loadable by :func:`aeroride.io.fullcar.load_full_car`."""
    from aeroride.io.carwrite import absolute_paths, dumps_document

    doc = make.document_of(levels)
    file = make.file
    absolute_paths(doc, file if file and not file.startswith("<") else "")
    listed = [str(v) for v in make.variations(levels)]
    header = [
        f"Full-car file written by {written_by}.",
        f"Baseline: {file}",
        "Changes from the baseline:" if listed else "No changes from the baseline.",
        *(f"  {x}" for x in listed),
    ]
    return dumps_document(doc, header)


def write_outputs(
    out: Path,
    res: OptimiseResult,
    make: SetupBuilder | FullSetupBuilder,
    *,
    figures=True,
    force=False,
    signature: dict | None = None,
) -> list[Path]:
    """``optimise.json``, ``optimise.csv`` (the top setups), ``history.csv`` (every
    evaluation), ``best.toml``, the figures and ``optimise.html``, through OutputDir."""
    from aeroride.io.carwrite import car_file_text
    from aeroride.report.optimise import PAGE

    p = res.problem
    names = list(dict.fromkeys(p.objectives))
    with OutputDir(out, "optimise", force=force, main=PAGE if figures else None) as od:
        write_json(od.path("optimise.json"), result_dict(res, make.car, signature))
        write_csv(od.path("history.csv"), *history_rows(res))
        header = ["rank", *p.keys, *names, "error"]
        rows = [
            [r + 1, *e.levels, *[e.objectives[n] for n in names], e.error]
            for r, e in enumerate(res.history[i] for i in res.top(TOP))
        ]
        write_csv(od.path("optimise.csv"), header, rows)
        if res.best is not None:
            levels = dict(zip(p.keys, res.history[res.best].levels, strict=True))
            by = f"aeroride optimise (the best setup of {len(res.history)})"
            if isinstance(make, FullSetupBuilder):
                od.write("best.toml", full_car_file_text(make, levels, by))
            else:
                text = car_file_text(make.car, make.variations(levels), written_by=by)
                od.write("best.toml", text)
        if figures:
            from aeroride.plots.optimise import figure_pngs
            from aeroride.report.optimise import render_html

            pngs = figure_pngs(res)
            for name, png in pngs.items():
                od.write(f"{name}.png", png)
            od.write(PAGE, render_html(res, make.car, pngs))
    return [Path(out) / q.name for q in od.written]
