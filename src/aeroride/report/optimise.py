"""The setup-optimisation page: the best setup, its constraints, the top setups and the figures.

One self-contained HTML file in the shell of :mod:`aeroride.report.html`, beside the run's JSON,
CSV and car files (``aeroride optimise --out DIR``).
"""

from __future__ import annotations

import math
from datetime import UTC, datetime

from aeroride.core.optimise import DISTINCT_SHARE, METRICS, OBJECTIVES, OptimiseResult
from aeroride.errors import StudyError
from aeroride.report.html import e, figure_block, num, page, table

__all__ = ["PAGE", "TITLES", "metric_display", "render_html"]

PAGE = "optimise.html"
TOP = 10  # setups in the page's table of the best
TITLES = {
    "convergence": "The first objective of every evaluated setup (feasible in colour) and the "
    "best feasible value so far; dashed: the baseline.",
    "pareto": "The feasible setups in the plane of the first two objectives, the non-dominated "
    "front, its knee, the best setup and the baseline.",
    "variables": "Parallel coordinates: each feasible setup a line across the variables' ranges, "
    "darker is better; the best setup on top.",
}
_DISPLAY = {"m": ("mm", 1e3), "m/s": ("km/h", 3.6)}  # SI unit -> (shown unit, factor)


def metric_display(metric: str) -> tuple[str, float]:
    """(unit, factor from SI) a constraint metric is shown in: mm, km/h or its own."""
    unit = METRICS[metric][1]
    return _DISPLAY.get(unit, (unit, 1.0))


def constraint_text(k, display: tuple[str, float] | None = None) -> str:
    """A constraint as the user writes it on the command line, in its display unit:
    ``"clearance>=6 [mm]"``, ``"ground_contact<=0.45"``, ``"damping=0.2:0.4"``."""
    unit, f = display or metric_display(k.metric)
    if k.low is not None and k.high is not None:
        text = f"{k.metric}={k.low * f:g}:{k.high * f:g}"
    elif k.low is not None:
        text = f"{k.metric}>={k.low * f:g}"
    else:
        text = f"{k.metric}<={k.high * f:g}"
    return text if unit in ("-", "") else f"{text} [{unit}]"


def column_format(values) -> str:
    """One format for a column of numbers: fixed decimals that give the largest four
    significant digits (0.6033 and 0.5940, not 0.6033 and 0.594)."""
    finite = [abs(float(x)) for x in values if x is not None and math.isfinite(float(x))]
    big = max(finite, default=0.0)
    if big == 0.0:
        return ".4f"
    return f".{max(0, 3 - math.floor(math.log10(big)))}f"


def evaluations_text(res: OptimiseResult) -> str:
    """The one count of a run: every setup evaluated, the baseline included."""
    return f"{len(res.history)} setups evaluated, the baseline included"


def optimiser_text(message: str) -> str:
    """The optimiser's messages joined without a stray full stop (".;")."""
    parts = [m.strip().rstrip(".") for m in str(message).split(";")]
    return "; ".join(m for m in parts if m)


def _objective_unit(name: str) -> tuple[str, float]:
    unit = OBJECTIVES[name][1]
    return ("kN·km/h", 1e-3) if unit == "N*km/h" else (unit, 1.0)


def _model(p) -> list[tuple[str, str]]:
    """The model row of a full car's page (none for the half car, whose page is unchanged)."""
    if not getattr(p, "full_car", False):
        return []
    return [("Model", e(f"full car, four wheels; left/right road coherency {p.coherence}"))]


def _fmt(x: float, spec: str = ".4g") -> str:
    return num(x, spec) if not (isinstance(x, float) and math.isinf(x)) else "none"


def _best_tables(res: OptimiseResult) -> str:
    """Variables and objectives of the baseline, the best setup and the knee."""
    p = res.problem
    best = res.history[res.best] if res.best is not None else None
    knee = res.history[res.knee] if res.knee is not None else None
    bounds = set(res.at_bounds(best)) if best is not None else set()
    var_rows = []
    for j, v in enumerate(p.variables):
        note = next((b.split(" at ")[1] for b in bounds if b.startswith(f"{v.key} at ")), "")
        vf = column_format([x.levels[j] for x in (best, knee) if x is not None and x.levels])
        var_rows.append(
            (
                e(v.key),
                e(v.unit or "factor"),
                f"{v.low:g} – {v.high:g}" + (" (whole)" if v.integer else ""),
                _fmt(best.levels[j], vf) if best else "–",
                _fmt(knee.levels[j], vf) if knee else "–",
                e(note),
            )
        )
    head = ["Variable", "Unit", "Range", "Best", "Knee", "Note"]
    out = table(head, var_rows)
    obj_rows = []
    for name in dict.fromkeys(p.objectives):
        unit, f = _objective_unit(name)
        base = res.baseline.objectives.get(name, math.nan)
        val = best.objectives.get(name, math.nan) if best else math.nan
        change = 100 * (val - base) / abs(base) if base and math.isfinite(base) else math.nan
        kv = knee.objectives.get(name, math.nan) if knee else math.nan
        of = column_format([base * f, val * f, kv * f])  # one format for the row's values
        obj_rows.append(
            (
                e(name),
                e(unit),
                "lower" if OBJECTIVES[name][2] > 0 else "higher",
                _fmt(base * f, of),
                _fmt(val * f, of),
                _fmt(kv * f, of) if knee else "–",
                num(change, "+.2f"),
            )
        )
    head = ["Objective", "Unit", "Better", "Baseline", "Best", "Knee", "Best vs baseline [%]"]
    return out + table(head, obj_rows)


def _constraints(res: OptimiseResult) -> str:
    """Each constraint's bounds, value at the best (or closest) setup and status."""
    if not res.problem.constraints:
        return "<p>No constraints: only the variables' ranges bound the search.</p>"
    rows = []
    for k, value, status in res.constraint_status():
        _, f = metric_display(k.metric)
        cls = "err" if status == "violated" else ""
        rows.append(
            (
                e(k.metric),
                e(METRICS[k.metric][0]),
                e(constraint_text(k)),
                _fmt(value * f),
                f'<span class="{cls}">{e(status)}</span>',
            )
        )
    return table(["Constraint", "What", "Bound", "Value", "Status"], rows)


def _top(res: OptimiseResult) -> str:
    p = res.problem
    names = list(dict.fromkeys(p.objectives))
    head = ["Setup", *(e(f"{v.key} [{v.unit or 'factor'}]") for v in p.variables)]
    head += [e(f"{n} [{_objective_unit(n)[0]}]") for n in names]
    shown = [("baseline", 0)] + [(f"#{r + 1}", i) for r, i in enumerate(res.top(TOP))]
    evs = [res.history[i] for _, i in shown]
    lv_fmt = [
        column_format([ev.levels[j] for ev in evs if ev.levels]) for j in range(len(p.variables))
    ]
    ob = {n: [ev.objectives.get(n, math.nan) * _objective_unit(n)[1] for ev in evs] for n in names}
    ob_fmt = {n: column_format(v) for n, v in ob.items()}
    rows = []
    for k, ((label, _), ev) in enumerate(zip(shown, evs, strict=True)):
        levels = [_fmt(x, f) for x, f in zip(ev.levels, lv_fmt, strict=False)]
        levels = levels or ["–"] * len(p.variables)
        objs = [_fmt(ob[n][k], ob_fmt[n]) for n in names]
        rows.append((label, *levels, *objs))
    return table(head, rows)


def _verdict(res: OptimiseResult) -> str:
    try:
        res.require_feasible()
    except StudyError as err:
        return f'<div class="warn">{e(err)}</div>'
    n_feasible = sum(res.feasible(ev) for ev in res.history)
    failed = sum(not ev.ok for ev in res.history)
    more = f"; {failed} could not be analysed" if failed else ""
    knee = f" The Pareto front has {len(res.pareto)} setups." if res.knee is not None else ""
    return (
        f"<p>{n_feasible} of the {len(res.history)} setups evaluated (the baseline included) "
        f"meet every constraint{more}.{knee}</p>"
    )


def render_html(res: OptimiseResult, car, pngs: dict[str, bytes], *, generated=None) -> str:
    """The self-contained optimisation page: tables and the figures as base64 PNG."""
    p = res.problem
    generated = generated or datetime.now(UTC)
    date = generated.astimezone(UTC).strftime("%Y-%m-%d %H:%M UTC")
    figs = "".join(
        figure_block(name, png, k, TITLES.get(name, name), (f"{name}.png",))
        for k, (name, png) in enumerate(pngs.items(), start=1)
    )
    circuits = ", ".join(
        f"{e(ci.name)} ({w:.2g})" for ci, w in zip(p.circuits, p.weights, strict=True)
    )
    meta = [
        ("Car file", e(str(car.meta.get("file", "")) or "(built in)")),
        ("Circuits (weight)", circuits),
        *_model(p),
        ("Objectives", e(", ".join(p.objectives))),
        ("Evaluations", f"{evaluations_text(res)}, {res.generations} generations"),
        ("Optimiser", e(optimiser_text(res.message))),
        ("Generated", e(date)),
    ]
    body = f"""<h2 id="best">Best setup</h2>
{_verdict(res)}
<p>The best feasible setup by the first objective ({e(p.objectives[0])}); the knee is the
Pareto front's point farthest from the plane through its extremes (docs/optimisation.md). Its
car file is best.toml.</p>
{_best_tables(res)}
<h2 id="constraints">Constraints</h2>
<p>At the best setup, or at the setup closest to meeting them when none does: active within
1 % of a bound.</p>
{_constraints(res)}
<h2 id="top">Top setups</h2>
<p>The {TOP} best distinct feasible setups by {e(p.objectives[0])}: each differs from every
better one by more than {100 * DISTINCT_SHARE:g} % of some variable's range (of a cluster of
nearly equal setups, as the search gathers round its optimum, only the best is listed).</p>
{_top(res)}
<p>Every evaluation is in history.csv and optimise.json.</p>
<h2 id="figures">Figures</h2>
{figs}"""
    return page(
        f"aeroride setup optimisation: {car.name}",
        body,
        meta=meta,
        nav=(
            ("best", "Best setup"),
            ("constraints", "Constraints"),
            ("top", "Top setups"),
            ("figures", "Figures"),
        ),
        footer=f" on {e(date)}. The data are in optimise.json, optimise.csv and history.csv "
        "next to this page.",
    )
