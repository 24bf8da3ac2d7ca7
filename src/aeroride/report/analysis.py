"""The analysis report: every figure as PNG and SVG, the JSON, the CSV and one HTML page.

``write_report(result, out_dir)`` writes through :class:`aeroride.io.outputs.OutputDir`:
everything is built in a staging directory and committed at the end, so an interrupted or
killed run leaves the previous report or the new one, never a mix of half-written files, and a
directory that is not a previous report is never touched (see :mod:`aeroride.io.outputs`).
The page embeds its figures as base64 PNG and its style inline (:mod:`aeroride.report.html`):
it opens from disk with no server and no network.

Files written (``REPORT_FILES`` and ``<figure>.png`` / ``<figure>.svg`` for each of
:data:`aeroride.plots.FIGURES`, and the manifest ``.aeroride-manifest.json``): ``report.html``,
``analysis.json`` (:func:`~aeroride.io.export.analysis_dict`), ``sweep.csv`` (the quasi-static
sweep in engineering units).
"""

from __future__ import annotations

import json
import multiprocessing
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from aeroride import __version__, plots
from aeroride.core.conventions import to_kph
from aeroride.errors import ReportError
from aeroride.io.carwrite import dumps_document as toml_text  # the one car-file writer
from aeroride.io.export import analysis_dict, sweep_rows, write_csv
from aeroride.io.outputs import OutputDir
from aeroride.plots.style import render
from aeroride.report.html import e as _e
from aeroride.report.html import figure_block, page
from aeroride.report.html import num as _num
from aeroride.report.html import table as _table

__all__ = [
    "CAPTIONS",
    "COMMAND",
    "REPORT_FILES",
    "ReportError",
    "check_target",
    "figure_files",
    "figure_names",
    "render_figures",
    "render_html",
    "toml_text",
    "write_report",
]

REPORT_FILES = ("report.html", "analysis.json", "sweep.csv")
COMMAND = "report"  # the owner named in the report directory's manifest


CIRCUIT_FIGURES = ("rhpi_t",)  # drawn by aeroride.plots.circuits, only when there are circuits


def figure_names(res) -> list[str]:
    """The figures a report on ``res`` holds (the RHPI figures only when there are circuits, the
    damper curves only for a car with non-linear dampers)."""
    from aeroride.plots.dampers import has_nonlinear_dampers

    names = [n for n in plots.FIGURES if n != "rhpi_bars" or res.rhpi.circuits]
    if has_nonlinear_dampers(res.sweep.car):
        names.append("damper_curves")
    return names + (list(CIRCUIT_FIGURES) if res.rhpi.circuits else [])


def _figure(res, name: str, circuits):
    return plots.figure(res, name, circuits)


def figure_files(res) -> list[str]:
    """Every figure file of the report: PNG and SVG of each figure."""
    return [f"{n}.{ext}" for n in figure_names(res) for ext in ("png", "svg")]


# --------------------------------------------------------------------------------------------
# Writing


def output_dir(out, *, force: bool = False) -> OutputDir:
    """The report directory ``out`` as an :class:`~aeroride.io.outputs.OutputDir`."""
    return OutputDir(out, COMMAND, force=force, main="report.html")


def check_target(out, *, force: bool = False) -> None:
    """Raise :class:`~aeroride.errors.OutputError` unless ``out`` can take a report.

    It can when it does not exist, is empty, or holds a previous report; with ``force`` also a
    non-empty directory (its other files are left alone).
    """
    output_dir(out, force=force).check()


def write_report(
    res,
    out_dir,
    *,
    progress: Callable[[str], None] | None = None,
    generated: datetime | None = None,
    notes: Sequence[str] = (),
    circuits=None,
    force: bool = False,
    workers: int | None = None,
) -> Path:
    """Write the report of an analysis into ``out_dir``; return the path of ``report.html``.

    Parameters
    ----------
    res : AnalysisResult
    out_dir : path of the report directory: new, empty, or holding a previous report, whose
        files are replaced (those of figures no longer drawn are removed).
    progress : called with a short description after each step (figures, JSON, HTML).
    generated : the date printed in the report, default now (UTC).
    notes : warnings of the edge code (e.g. circuits left out), shown before the analysis's.
    circuits : the speed windows drawn on the RMS figure, default the RHPI's circuits.
    force : also write into a non-empty directory that holds no report (other files stay).
    workers : processes that render the figures (:func:`render_figures`), default automatic.

    Raises
    ------
    OutputError
        If ``out_dir`` is a file, a non-empty directory that holds no report (without
        ``force``), or cannot be written.
    """
    step = progress or (lambda _msg: None)
    generated = generated or datetime.now(UTC)
    output_dir(out_dir, force=force).check()  # fail before the figures, not after
    figures = {}  # rendered before the directory is locked: no worker ever holds its lock
    for name, files in render_figures(res, figure_names(res), circuits, workers=workers):
        figures[name] = files
        step(f"figure {name}")
    pngs = {name: png for name, (png, _) in figures.items()}
    with output_dir(out_dir, force=force) as od:
        for name, (png, svg) in figures.items():
            od.write(f"{name}.png", png)
            od.write(f"{name}.svg", svg)
        data = analysis_dict(res)
        data["warnings"] = [*notes, *data["warnings"]]
        od.write("analysis.json", json.dumps(data, indent=2) + "\n")
        write_csv(od.path("sweep.csv"), *sweep_rows(res.sweep))
        step("analysis.json, sweep.csv")
        od.write("report.html", render_html(res, pngs, generated=generated, notes=notes))
        step("report.html")
    return Path(out_dir).absolute() / "report.html"


# --------------------------------------------------------------------------------------------
# Figures: each drawn once per format, in parallel where the platform forks

_JOB: dict = {}  # the analysis the forked workers render from (inherited, never pickled)


def _die_with_parent() -> None:
    """Pool initializer: end this worker when the process that forked it dies (a SIGKILL
    leaves no one to shut the pool down, and idle workers would wait for work forever)."""
    parent = _JOB.get("parent")
    try:
        import ctypes
        import signal

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux's libc: the pool ends with its parent
        return
    if os.getppid() != parent:  # the parent died before the line above
        os._exit(1)


def _render_one(name: str) -> tuple[bytes, bytes]:
    res, circuits = _JOB["res"], _JOB["circuits"]
    return render(_figure(res, name, circuits))


def _pool_workers(workers: int | None, n: int) -> int:
    """Processes to render ``n`` figures: ``workers``, or two where a core is idle (load
    average), processes fork (a spawned one would import matplotlib again, slower than it
    saves) and pyplot does not drive a GUI (its figures belong to the parent's event loop).
    On a busy machine the pool only adds the cost of its processes (0.7 s of CPU)."""
    if workers is None:
        methods = multiprocessing.get_all_start_methods()
        forks = sys.platform.startswith("linux") and "fork" in methods
        plt = sys.modules.get("matplotlib.pyplot")
        gui = plt is not None and plt.get_backend().lower() not in ("agg", "svg", "pdf")
        cores = os.cpu_count() or 1
        idle = cores - os.getloadavg()[0]  # a second process gains only on a free core
        workers = min(2, cores) if forks and not gui and idle >= 1.0 else 1
    return max(1, min(workers, n))


# [-] relative cost of rendering each figure (PNG + SVG, measured on the example car): the pool
# starts the heaviest first, so that the last figure left to one worker is a light one
_COST = {
    "rhpi_t": 10,
    "frf_magnitude": 8,
    "contact_load_psd": 8,
    "stability": 7,
    "damper_curves": 5,
    "aero_coefficients": 4,
    "ride_heights": 4,
    "contact_load_rms": 4,
    "modes": 3,
    "axle_rates": 2,
    "rhpi_bars": 2,
    "downforce": 1,
}


def heaviest_first(names: Sequence[str]) -> list[str]:
    """``names`` in decreasing order of rendering cost (unknown figures in the middle)."""
    return sorted(names, key=lambda n: -_COST.get(n, 4))


def render_figures(
    res, names: Sequence[str], circuits=None, *, workers: int | None = None
) -> Iterator[tuple[str, tuple[bytes, bytes]]]:
    """``(name, (png, svg))`` of each figure, in the order of ``names``.

    Each figure is laid out once (constrained layout, on the PNG's draw) and its SVG drawn on
    that layout (:func:`aeroride.plots.style.render`). With more than one worker the figures
    are rendered by forked processes at once, the heaviest first; ``workers=1`` renders them here,
    one by one.
    """
    n = _pool_workers(workers, len(names))
    if n == 1:
        for name in names:
            yield name, render(_figure(res, name, circuits))
        return
    _JOB.update(res=res, circuits=circuits, parent=os.getpid())
    fork = multiprocessing.get_context("fork")
    try:
        with ProcessPoolExecutor(n, mp_context=fork, initializer=_die_with_parent) as pool:
            futures = {name: pool.submit(_render_one, name) for name in heaviest_first(names)}
            for name in names:
                yield name, futures[name].result()
    finally:
        _JOB.clear()


# --------------------------------------------------------------------------------------------
# HTML

CAPTIONS = {
    "ride_heights": "Dynamic ride heights, suspension travel at the wheel and tyre deflection vs "
    "speed, front and rear; dashed: bump-stop contact speeds; dotted: ground clearance and the "
    "bump-stop gaps at the wheel (seed Fig. 5).",
    "aero_coefficients": "Downforce coefficient Cz, aero balance (front share of downforce) and "
    "pitch-moment coefficient Cm about the front-axle ground point vs speed, from the aeromap at "
    "the dynamic ride heights (seed Fig. 6).",
    "downforce": "Downforce vs speed: total and per axle.",
    "axle_rates": "Tangent suspension wheel rate of each axle (both corners, springs and bump "
    "stops) vs speed; dashed: the axle's tyre rate, both tyres (seed Fig. 13).",
    "frf_magnitude": "Contact-load frequency response |H| to the road under the front wheels, the "
    "rear input delayed by the wheelbase time, at several speeds; darker is faster (seed Fig. 7).",
    "contact_load_psd": "Contact-load PSD (the seed's inertance): |H|² times the road PSD at each "
    "speed; darker is faster (seed Fig. 9).",
    "contact_load_rms": "Contact-load RMS over the frequency band vs speed; dotted: the RMS at "
    "which a Gaussian contact load is negative 1 % of the time (the mean load over 2.33; above "
    "it the analysis warns of tyre lift-off); below: each circuit's speed "
    "window, over which the RMS is integrated into the RHPI (seed Fig. 10).",
    "damper_curves": "Force-velocity curve of each axle's dampers as the car file gives them "
    "(bump positive), with the equivalent linear damper of a few speeds over +-2 RMS shaft "
    "velocities; right: the equivalent damping at the wheel vs speed beside the tangent "
    "(zero-velocity) rate of the seed's model.",
    "rhpi_bars": "Road Holding Performance Index per circuit, front, rear and their average; "
    "lower is better (seed Fig. 14).",
    "rhpi_t": "Top: time-weighted RHPI_t per circuit, front and rear, on each circuit's own road "
    "(the contact-load RMS the tyre sees on average over a lap); lower is better. Bottom: the "
    "circuits' speed distributions (Table 1 statistics or a lap simulation).",
    "modes": "Undamped natural frequency and damping ratio of the four modes vs speed; speeds "
    "with an unstable root are shaded red. Dotted: an overdamped mode (two real roots, damping "
    "ratio above 1): it does not oscillate, and its frequency is only sqrt(l1*l2)/2pi.",
    "stability": "Top: damping ratio of the body modes (heave, pitch) vs speed and the body "
    "damping the aero-stability index weighs (the smaller of the two; the least damped mode of "
    "all where the model is unstable); dashed: the reference ratio 0.3; red: unstable speeds and "
    "the onset of instability; brown: on the ground (above the quasi-static ground contact); "
    "grey: beyond the analysed speeds. Bottom: the speeds each circuit "
    "is driven at, its index S and margin; red tick: the top speed plus 20 %, where the onset "
    "should lie at the earliest.",
}


_HALF = ("downforce", "axle_rates")  # single-panel figures, side by side


def _summary(res) -> tuple[str, str]:
    """The quasi-static summary: a per-axle table and a whole-car table."""
    return _axle_table(res), _car_table(res)


def _axle_table(res) -> str:
    """Per axle: ride heights, drop, bump-stop contact, rates, loads and the largest RMS."""
    sw = res.sweep
    v = sw.speed_kph
    top = v[-1]
    h0 = sw.ride_height[0] * 1e3
    h = sw.ride_height[-1] * 1e3
    drop = sw.ride_height_drop[-1] * 1e3
    share = sw.tyre_share[-1] * 100
    contact = [None if s is None else to_kph(s) for s in sw.bump_stop_contact_speed]
    rate0 = sw.axle_rate[0] * 1e-3
    rate1 = sw.axle_rate[-1] * 1e-3
    load0 = sw.contact_load[0]
    load1 = sw.contact_load[-1]
    rms_max = np.nanmax(res.response.rms, axis=0) if res.response.valid.any() else [None] * 2
    rows = [
        ("Static ride height [mm]", h0),
        (f"Ride height at {top:.0f} km/h [mm]", h),
        (f"Ride-height drop at {top:.0f} km/h [mm]", drop),
        (f"Tyre share of the drop at {top:.0f} km/h [%]", share),
        ("Bump-stop contact speed [km/h]", contact),
        ("Suspension wheel rate at rest, axle [N/mm]", rate0),
        (f"Suspension wheel rate at {top:.0f} km/h, axle [N/mm]", rate1),
        ("Tyre rate, both tyres of the axle [N/mm]", sw.tyre_rate * 1e-3),
        (f"Downforce at {top:.0f} km/h [N]", sw.axle_downforce[-1]),
        ("Mean contact load at rest [N]", load0),
        (f"Mean contact load at {top:.0f} km/h [N]", load1),
        ("Largest contact-load RMS [N]", rms_max),
    ]
    axle = _table(
        ["Per axle", "front", "rear"],
        [(label, _num(vals[0]), _num(vals[1])) for label, vals in rows],
        classes=[None, "front", "rear"],
    )
    return axle


def _car_table(res) -> str:
    """Whole car: speeds, ground contact, Cz, balance, downforce, pitch, stability, modes."""
    sw = res.sweep
    v = sw.speed_kph
    top = v[-1]
    j = int(np.nanargmax(sw.cz))
    md = res.modes
    car_rows = [
        ("Speeds analysed [km/h]", f"{v[0]:.0f}–{top:.0f} ({v.size} speeds)"),
        (
            "Ground contact speed, quasi-static [km/h]",
            "never" if sw.ground_contact_speed is None else _num(to_kph(sw.ground_contact_speed)),
        ),
        (
            "Cz at rest / peak / top speed [-]",
            f"{sw.cz[0]:.3f} / {sw.cz[j]:.3f} at {v[j]:.0f} km/h / {sw.cz[-1]:.3f}",
        ),
        (
            "Aero balance, front, at rest / top speed [%]",
            f"{sw.balance[0] * 100:.2f} / {sw.balance[-1] * 100:.2f}",
        ),
        (f"Downforce at {top:.0f} km/h [N]", f"{sw.downforce[-1]:.0f}"),
        (f"Pitch at {top:.0f} km/h [deg], nose-up +", f"{np.degrees(sw.pitch[-1]):.2f}"),
        (
            "Unstable speeds (linear model) [km/h]",
            ", ".join(f"{x:.0f}" for x in md.unstable_kph) or "none",
        ),
    ]
    for k, name in enumerate(md.names):
        car_rows.append(
            (
                f"{name}: frequency [Hz] / damping ratio at rest → {top:.0f} km/h",
                f"{_mode_cell(md, 0, k)} → {_mode_cell(md, -1, k)}",
            )
        )
    return _table(["Whole car", "value"], car_rows)


def _mode_cell(md, i: int, k: int) -> str:
    """ "4.14 / 0.339", or "overdamped (ζ 1.287; time constants 4.4 / 19.3 ms)" for two real
    roots (no oscillation: their sqrt(l1*l2)/2pi is not a frequency of anything)."""
    from aeroride.core.stability import mode_text

    f, z, taus = mode_text(md, i, k)
    if taus:
        return f"overdamped (ζ {z}; time constants {taus} ms)"
    return f"{f} / {z}"


def _rhpi_table(res) -> str:
    r = res.rhpi
    if not r.circuits:
        return (
            "<p>No RHPI: no circuit has valid results over its speed window (see the warnings).</p>"
        )
    rows = []
    for i, c in enumerate(r.circuits):
        rows.append(
            (
                _e(c.name),
                f"{to_kph(c.v_min):.0f}–{to_kph(c.v_max):.0f}",
                *(_num(x * 1e-3, ".1f") for x in r.index[i]),
                *(_num(x, ".0f") for x in r.mean[i]),
                _e(_road_name(c, res.response.road)),
                *(_num(x, ".0f") for x in r.time_weighted[i]),
            )
        )
    return _table(
        [
            "Circuit",
            "Window [km/h]",
            "RHPI front [kN·km/h]",
            "RHPI rear [kN·km/h]",
            "RHPI average [kN·km/h]",
            "Mean RMS front [N]",
            "Mean RMS rear [N]",
            "Mean RMS average [N]",
            "Road (RHPI<sub>t</sub>)",
            "RHPI<sub>t</sub> front [N]",
            "RHPI<sub>t</sub> rear [N]",
            "RHPI<sub>t</sub> average [N]",
        ],
        rows,
        classes=[None, None, *(["front", "rear", None] * 2), None, "front", "rear", None],
    )


def _stability_section(res) -> str:
    """The aero-stability index per circuit and the onset of instability (docs/optimisation.md)."""
    from aeroride.core.stability import (
        MARGIN_REF,
        ZETA_REF,
        margin_text,
        onset_speed,
        stability_index,
    )

    md = res.modes
    top = md.speed_kph[-1]
    onset = onset_speed(md)
    ground = res.sweep.ground_contact_speed
    if ground is not None and to_kph(ground) < top and (onset is None or onset > ground):
        verdict = (
            "The linear model is stable up to the quasi-static ground contact at "
            f"{to_kph(ground):.0f} km/h; the speeds above it (to {top:.0f} km/h) are on the "
            "ground and say nothing of the car's stability."
        )
    elif onset is None:
        verdict = f"The linear model is stable at every analysed speed, up to {top:.0f} km/h."
    else:
        verdict = (
            f"<b>The linear model is unstable from {to_kph(onset):.0f} km/h</b> (interpolated "
            "between the last stable and the first unstable speed)."
        )
    intro = (
        "<p>The aero-stability index S is the body damping (the smaller damping ratio of heave "
        f"and pitch) weighted by the time the circuit spends at each speed, over {ZETA_REF:g}, "
        "less a penalty when the onset of instability comes within "
        f"{100 * MARGIN_REF:.0f} % of the circuit's top speed; higher is better "
        "(docs/optimisation.md). The margin is the onset's distance above the top speed; when no "
        "onset was found it says up to which speed the model was analysed and found stable (the "
        f"margin is then at least that). {verdict}</p>"
    )
    if not res.rhpi.circuits:
        return intro
    rows = []
    for c in res.rhpi.circuits:
        st = stability_index(md, c, v_physical=res.sweep.ground_contact_speed)
        rows.append(
            (
                _e(c.name),
                _num(to_kph(st.v_top), ".0f"),
                _num(st.index, ".2f"),
                _num(st.zeta_weighted, ".3f"),
                _num(st.zeta_worst, ".3f"),
                "none" if st.onset is None else _num(to_kph(st.onset), ".0f"),
                _e(margin_text(st, "")),
            )
        )
    head = [
        "Circuit",
        "Top speed [km/h]",
        "Index S [-]",
        "Body ζ, time-weighted [-]",
        "Body ζ, worst [-]",
        "Onset [km/h]",
        "Margin [%]",
    ]
    return intro + _table(head, rows)


def _road_name(c, common) -> str:
    road = common if c.road is None else c.road
    return getattr(road, "name", "") or "road"


# The per-speed sweep of the page: (header, values per speed, format), at the precision of
# ``aeroride static``'s table; sweep.csv keeps every digit under its machine-readable names.
def _sweep_columns(sw) -> list[tuple[str, np.ndarray, str]]:
    f, r = (0, 1)
    mm, kn = 1e3, 1e-3
    return [
        ("Speed [km/h]", sw.speed_kph, ".0f"),
        ("Ride height F [mm]", mm * sw.ride_height[:, f], ".1f"),
        ("Ride height R [mm]", mm * sw.ride_height[:, r], ".1f"),
        ("Suspension travel F [mm]", mm * sw.wheel_travel[:, f], ".2f"),
        ("Suspension travel R [mm]", mm * sw.wheel_travel[:, r], ".2f"),
        ("Spring travel F [mm]", mm * sw.spring_travel[:, f], ".2f"),
        ("Spring travel R [mm]", mm * sw.spring_travel[:, r], ".2f"),
        ("Tyre deflection F [mm]", mm * sw.tyre_deflection[:, f], ".2f"),
        ("Tyre deflection R [mm]", mm * sw.tyre_deflection[:, r], ".2f"),
        ("Bump-stop force F [N]", sw.bump_stop_force[:, f], ".0f"),
        ("Bump-stop force R [N]", sw.bump_stop_force[:, r], ".0f"),
        ("Axle rate F [N/mm]", kn * sw.axle_rate[:, f], ".0f"),
        ("Axle rate R [N/mm]", kn * sw.axle_rate[:, r], ".0f"),
        ("Downforce F [N]", sw.axle_downforce[:, f], ".0f"),
        ("Downforce R [N]", sw.axle_downforce[:, r], ".0f"),
        ("Downforce [N]", sw.downforce, ".0f"),
        ("Cz [-]", sw.cz, ".3f"),
        ("Aero balance, front [%]", 100 * np.asarray(sw.balance, dtype=float), ".1f"),
        ("Cm [-]", sw.cm, ".3f"),
    ]


def _per_speed(columns) -> str:
    """A table of (header, values, format) columns, one row per speed; "–" without a value."""
    values = [np.asarray(v, dtype=float) for _, v, _ in columns]
    rows = [
        [_num(v[i], spec) for v, (_, _, spec) in zip(values, columns, strict=True)]
        for i in range(values[0].size)
    ]
    return _table([_e(h) for h, _, _ in columns], rows)


def _sweep_table(res) -> str:
    return _per_speed(_sweep_columns(res.sweep))


def _probability_table(res) -> str:
    """Per speed: the contact-load RMS, its share of the mean load, the probabilities of tyre
    lift-off and of running on the bump stops, the dynamic ride-height RMS and the probability
    of ground contact (the warnings' figures), with a line on the ride-height columns."""
    resp = res.response
    valid = np.where(np.asarray(resp.valid, dtype=bool), 1.0, np.nan)  # "–" where not valid
    lift, stop = res.liftoff_probability, res.bump_stop_probability
    rh = res.ride_height
    cols = [("Speed [km/h]", res.sweep.speed_kph, ".0f")]
    for i, ax in enumerate(("F", "R")):
        cols.append((f"Contact-load RMS {ax} [N]", valid * resp.rms[:, i], ".0f"))
        cols.append((f"RMS / mean load {ax} [%]", 100 * valid * resp.rms_share[:, i], ".1f"))
    for i, ax in enumerate(("F", "R")):
        cols.append((f"P(lift-off) {ax} [%]", 100 * valid * lift[:, i], ".1f"))
    for i, ax in enumerate(("F", "R")):
        cols.append((f"P(bump stop) {ax} [%]", 100 * valid * stop[:, i], ".1f"))
    for i, ax in enumerate(("F", "R")):
        cols.append((f"Ride-height RMS {ax} [mm]", 1e3 * valid * rh.rms[:, i], ".2f"))
    for i, ax in enumerate(("F", "R")):
        p = rh.ground_contact_probability[:, i]
        cols.append((f"P(ground contact) {ax} [%]", 100 * valid * p, ".1f"))
    note = (
        "<p>Ride height: the RMS of the ride height above the road under each axle about its "
        "mean, and the probability that it reaches the "
        f"{_e(f'{rh.ground_clearance * 1e3:.1f}')} mm ground clearance (a Gaussian ride "
        "height, docs/ride-height.md).</p>"
    )
    return _per_speed(cols) + "\n" + note


def _info(res, generated: datetime) -> list[tuple[str, str]]:
    """The facts at the top of the page: car, file, road, band, speeds, circuits, version."""
    sw, resp = res.sweep, res.response
    car = sw.car
    meta = getattr(car, "meta", {}) or {}
    doc = meta.get("document")
    road = resp.road
    v = sw.speed_kph
    step = float(np.min(np.diff(v))) if v.size > 1 else 0.0
    circuits = ", ".join(
        f"{c.name} ({to_kph(c.v_min):.0f}–{to_kph(c.v_max):.0f} km/h)" for c in res.rhpi.circuits
    )
    level = (
        f", level {road.level:.3e} m³, waviness {road.waviness:g}" if hasattr(road, "level") else ""
    )
    return [
        ("Car", _e(car.name)),
        ("Description", _e(doc.get("description", "")) if isinstance(doc, dict) else ""),
        ("Car file", _e(_source(car))),
        ("Road", _e(f"{getattr(road, 'name', 'road')}{level}")),
        ("Frequency band", f"{resp.freq[0]:g}–{resp.freq[-1]:g} Hz, {resp.freq.size} points"),
        ("Speeds", f"{v[0]:.0f}–{v[-1]:.0f} km/h" + (f", step {step:g} km/h" if step else "")),
        ("Circuits", _e(circuits) or "none"),
        ("aeroride", _e(__version__)),
        ("Generated", _e(_date(generated))),
    ]


def _source(car) -> str:
    return str((getattr(car, "meta", {}) or {}).get("file", "")) or "(built in code)"


def _date(generated: datetime) -> str:
    return generated.astimezone(UTC).strftime("%Y-%m-%d %H:%M UTC")


def _figures(pngs: dict[str, bytes]) -> str:
    return "".join(
        figure_block(
            name,
            png,
            k,
            CAPTIONS.get(name, plots.FIGURES.get(name, name)),
            (f"{name}.png", f"{name}.svg"),
            half=name in _HALF,
        )
        for k, (name, png) in enumerate(pngs.items(), start=1)
    )


_NAV = (
    ("warnings", "Warnings"),
    ("summary", "Quasi-static summary"),
    ("rhpi", "RHPI"),
    ("stability", "Stability"),
    ("figures", "Figures"),
    ("inputs", "Car inputs"),
)


def render_html(
    res, pngs: dict[str, bytes], *, generated: datetime | None = None, notes: Sequence[str] = ()
) -> str:
    """The self-contained report page: figures as base64 PNG, style inline, nothing external."""
    generated = generated or datetime.now(UTC)
    car = res.sweep.car
    doc = (getattr(car, "meta", {}) or {}).get("document")
    warnings = (
        "".join(f'<div class="warn">{_e(w)}</div>' for w in (*notes, *res.warnings))
        or '<p class="ok">No warnings.</p>'
    )
    axle_table, car_table = _summary(res)
    inputs = toml_text(doc) if isinstance(doc, dict) else repr(car)
    body = f"""<h2 id="warnings">Warnings</h2>
{warnings}
<h2 id="summary">Quasi-static summary</h2>
{axle_table}
{car_table}
<details><summary>The whole sweep, per speed (also in sweep.csv)</summary>
<div class="scroll">{_sweep_table(res)}</div></details>
<h2 id="rhpi">Road Holding Performance Index</h2>
<p>The integral of the contact-load RMS over each circuit's speed window (unit N·km/h, shown in
kN·km/h); the mean RMS is the RHPI divided by the window's width. Lower is better.</p>
{_rhpi_table(res)}
<h3 id="probabilities">Per speed: lift-off, bump-stop and ground-contact probabilities</h3>
<p>The contact-load RMS on the common road and the probability, per axle, that the tyre leaves
the ground (contact load below zero), that the wheel runs on its bump stop, and that the
dynamic ride height reaches the ground clearance (its RMS beside it; docs/ride-height.md), from
a Gaussian response about the operating point ({_e(res.linearisation)} linearisation); "–"
where the model has no valid response (on the ground, unstable). The quasi-static ground
contact speed above is the mean ride height's alone.</p>
{_probability_table(res)}
<h2 id="stability">Aero stability</h2>
{_stability_section(res)}
<h2 id="figures">Figures</h2>
{_figures(pngs)}
<h2 id="inputs">Car inputs</h2>
<p>The car file as parsed ({_e(_source(car))}); values with their units as written.</p>
<pre>{_e(inputs)}</pre>"""
    return page(
        f"aeroride report: {car.name}",
        body,
        subtitle="Ride and aero-platform analysis: quasi-static speed sweep, linearised tyre "
        "contact-load response on a rough road and the Road Holding Performance Index (RHPI).",
        meta=_info(res, generated),
        nav=_NAV,
        footer=f" on {_e(_date(generated))}. The same data are in analysis.json and sweep.csv "
        "next to this page.",
    )
