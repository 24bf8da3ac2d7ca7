"""The full car's report: its analysis (RHPI and contact-load RMS per corner and axle, the
dynamic ride height and ground contact per corner, modes with roll and warp) and, when given,
its seven-post rig test, as one self-contained HTML page with every figure as PNG and SVG and
the results as JSON.

``write_full_report(result, out_dir, rig=None)`` writes through
:class:`aeroride.io.outputs.OutputDir` as the half car's report does (all files or none; a
folder that holds no previous report is refused unless ``force``). Files: ``report.html``,
``analysis.json``, ``corner_rms.png/.svg``, ``ride_height.png/.svg``, ``modes.png/.svg`` and
with a rig test ``rig_indexes.json``, ``rig_<run>.png/.svg`` for its road and kerb runs and
``rig_sine_response.png/.svg``.
"""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from aeroride import __version__
from aeroride.core.conventions import to_kph
from aeroride.io.carwrite import dumps_document
from aeroride.io.export import full_car_dict, plain, write_json
from aeroride.io.outputs import OutputDir
from aeroride.plots import fullcar as pf
from aeroride.plots.style import render
from aeroride.report.html import e as _e
from aeroride.report.html import figure_block, page
from aeroride.report.html import num as _num
from aeroride.report.html import table as _table

__all__ = ["CAPTIONS", "COMMAND", "analysis_dict", "render_html", "write_full_report"]

COMMAND = "report"  # the same owner as the half car's report: one replaces the other
SHORT = ("FL", "FR", "RL", "RR")
CAPTIONS = {
    "corner_rms": "Contact-load RMS per corner (left solid, right dashed) and per axle "
    "(left + right loads, the half car's) against speed, on the analysis road.",
    "ride_height": "Dynamic ride height above the road per corner against speed: the "
    "quasi-static mean with a band of +-1 RMS on the analysis road (left solid, right dashed), "
    "the ground clearance (dotted), and the Gaussian probability that the floor touches the "
    "ground at each corner.",
    "modes": "Natural frequencies of the seven modes against speed (roll; the wheel tramps in "
    "anti-phase make the warp of the wheels), and the roll and warp stiffness.",
    "rig_road": "Seven-post rig, road run: the four posts, the ride heights above them, the "
    "four contact loads and the body's pitch and roll.",
    "rig_kerb": "Seven-post rig, the seed's kerb strike: one front wheel, then the same-side "
    "rear a wheelbase later.",
    "rig_sine_response": "Seven-post rig, stepped sines of the heave, pitch, roll and warp "
    "patterns: body motion and the four corner loads per unit post motion (dashed: linear).",
}


def analysis_dict(res) -> dict:
    """The analysis as plain JSON values (:func:`aeroride.io.export.full_car_dict`)."""
    return full_car_dict(res)


def _figures(res, rig) -> dict:
    figs = {
        "corner_rms": pf.corner_rms(res.response),
        "ride_height": pf.ride_height(res.ride_height),
        "modes": pf.modes(res.modes, res.linear),
    }
    if rig is not None:
        full = res.sweep.full_car
        for kind in ("road", "kerb"):
            run = getattr(rig, kind)
            if run is not None:
                figs[f"rig_{kind}"] = pf.rig_time_history(run)
        if rig.sine:
            from aeroride.core.fullcar.rig import linear_sines

            f = next(iter(rig.sine.values())).freq
            fine = np.geomspace(f[0], f[-1], 120)
            aero = rig.options.get("aero", "map")
            lin = linear_sines(full, rig.indexes.speed, rig.sine.keys(), fine, aero=aero)
            lever = (0.5 * full.car.wheelbase, 0.25 * (full.track_front + full.track_rear))
            figs["rig_sine_response"] = pf.rig_sine_response(rig.sine, linear=lin, lever=lever)
    return figs


def _rhpi_table(res) -> str:
    r = res.rhpi
    unit = "kN&middot;km/h"
    header = ["circuit", *(f"{s} [{unit}]" for s in SHORT), f"front axle [{unit}]",
              f"rear axle [{unit}]", f"car [{unit}]"]  # fmt: skip
    rows = [
        [_e(c.name), *(_num(1e-3 * v, ".1f") for v in (*r.corner[i], *r.axle[i], r.car[i]))]
        for i, c in enumerate(r.circuits)
    ]
    return _table(header, rows, [None] + ["num"] * 7)


def _road_name(circ, common) -> str:
    """The name of the road of a circuit's RHPI_t."""
    return str(getattr(common if circ.road is None else circ.road, "name", "") or "road")


def _rhpi_t_table(res) -> str:
    """RHPI_t [N] per corner, axle and car, each circuit on its own road."""
    r = res.rhpi
    header = ["circuit", "road", *(f"{s} [N]" for s in SHORT), "front axle [N]",
              "rear axle [N]", "car [N]"]  # fmt: skip
    rows = [
        [_e(c.name), _e(_road_name(c, res.response.road)),
         *(_num(v, ".0f") for v in (*r.corner_t[i], *r.axle_t[i], r.car_t[i]))]
        for i, c in enumerate(r.circuits)
    ]  # fmt: skip
    intro = (
        "<p>RHPI (above) is the seed's window integral on the analysis road. RHPI_t is the "
        "contact-load RMS averaged over the time the car spends at each speed, on each "
        "circuit's own road (lower is better).</p>"
    )
    return intro + _table(header, rows, [None, None] + ["num"] * 7)


def _ride_height_table(res) -> str:
    """Per speed and corner: the ride height's mean +- RMS [mm] and P(ground contact) [%]."""
    rh = res.ride_height
    header = ["speed [km/h]", *(f"{s} mean &plusmn; RMS [mm]" for s in SHORT),
              *(f"P(ground contact) {s} [%]" for s in SHORT)]  # fmt: skip
    rows = []
    for k, v in enumerate(rh.speed_kph):
        cells = [_num(v, ".0f")]
        for i in range(4):
            mean, rms = 1e3 * rh.mean[k, i], 1e3 * rh.rms[k, i]
            shown = _num(mean, ".1f")
            cells.append(shown if not np.isfinite(rms) else f"{shown} &plusmn; {_num(rms, '.2f')}")
        cells += [_num(100 * p, ".1f") for p in rh.ground_contact_probability[k]]
        rows.append(cells)
    note = (
        "<p>The ride height above the road under each tyre: its quasi-static mean, its RMS on "
        "the analysis road (both tracks, with their coherency) and the probability that it "
        f"reaches the {_e(f'{rh.ground_clearance * 1e3:.1f}')} mm ground clearance (a Gaussian "
        "ride height; a warning from 1 %). A dash: no valid response at that speed.</p>"
    )
    return _table(header, rows, [None] + ["num"] * 8) + note


def _rig_table(rig) -> str:
    from aeroride.core.fullcar.rig_indexes import FULL_UNITS
    from aeroride.io.rig_export import engineering_value

    idx = rig.indexes
    rows = []
    for name, v in idx.values.items():
        if name[-2:] in SHORT:
            continue
        val, unit = engineering_value(name, v, FULL_UNITS)
        if unit == "N/m":
            val, unit = 1e-3 * val, "N/mm"
        s = idx.scores.get(name)
        rows.append([_e(name), _num(val, ".4g"), _e(unit), _num(s, ".3f") if s else ""])
    table = _table(["index", "value", "unit", "score"], rows, [None, "num", None, "num"])
    corner = idx.corner_table()
    crow = []
    for base, row in corner.items():
        unit = FULL_UNITS.get(f"{base}_FL", "-")
        scale, shown = (1e3, "mm") if unit == "m" else (1.0, unit)
        crow.append([_e(base), *(_num(x * scale, ".4g") for x in row), _e(shown)])
    table += _table(["per corner", *SHORT, "unit"], crow, [None, "num", "num", "num", "num", None])
    return table + f"<p><b>Overall index</b> (lower is better): {_num(idx.overall, '.3f')}</p>"


def _coherence_text(coh) -> str:
    """The left/right coherency of the analysis road in words."""
    if coh is None:
        return ""
    if coh.kind == "isotropic":
        return "isotropic (Kamash and Robson's, from the road's waviness)"
    if coh.kind == "constant":
        return f"{coh.value:g} at every wavelength" + (
            " (identical tracks)" if coh.value == 1 else ""
        )
    return "a function of the wavelength and the track"


def _info(res, generated: datetime) -> list[tuple[str, str]]:
    """The facts at the top of the page, as the half car's report gives them, with the
    left/right coherency of the road and the linearisation."""
    car, resp = res.sweep.full_car.car, res.response
    road, v, f = resp.road, res.sweep.speed_kph, resp.band
    step = float(np.min(np.diff(v))) if v.size > 1 else 0.0
    level = (
        f", level {road.level:.3e} m³, waviness {road.waviness:g}" if hasattr(road, "level") else ""
    )
    circuits = ", ".join(
        f"{c.name} ({to_kph(c.v_min):.0f}–{to_kph(c.v_max):.0f} km/h)" for c in res.rhpi.circuits
    )
    return [
        ("Car", _e(car.name)),
        ("Car file", _e(str(car.meta.get("file", "")) or "(built in code)")),
        ("Road", _e(f"{getattr(road, 'name', 'road')}{level}")),
        ("Left/right coherency", _e(_coherence_text(getattr(resp, "coherence", None)))),
        ("Frequency band", f"{f[0]:g}–{f[1]:g} Hz, {resp.frequency_points} points"),
        ("Speeds", f"{v[0]:.0f}–{v[-1]:.0f} km/h" + (f", step {step:g} km/h" if step else "")),
        ("Linearisation", _e(str(getattr(res, "linearisation", "tangent")))),
        ("Circuits", _e(circuits) or "none"),
        ("aeroride", _e(__version__)),
        ("Generated", _e(generated.astimezone(UTC).strftime("%Y-%m-%d %H:%M UTC"))),
    ]


def _inputs(car) -> str:
    """The car file as parsed (its full-car keys too: the file is read again), or the half-car
    part the loader kept when the file is not there (a car built in code); "" if neither."""
    from aeroride.errors import AeroRideError
    from aeroride.io.carfile import read_car_document

    file = car.meta.get("file")
    try:
        doc, _ = read_car_document(file) if file else (None, "")
        what = f"The car file as parsed ({_e(file)}); values with their units as written."
    except AeroRideError:  # moved or changed since it was loaded
        doc = None
    if not isinstance(doc, dict):
        doc = car.meta.get("document")
        what = "The half-car part of the car as parsed (the file is not there to read again)."
        if not isinstance(doc, dict):
            return ""
    return f"<p>{what}</p><pre>{_e(dumps_document(doc))}</pre>"


AXLE_NOTE = (
    "<p>The axle columns are the left + right contact loads of each axle, the quantity the half "
    "car's index is computed on. They equal the half car's only on identical left and right "
    "tracks (coherency 1): on a road whose tracks are partly independent (the isotropic "
    "coherency above) part of the road's roughness rolls the car instead of heaving it, so the "
    "axle's load varies less and its RHPI is lower than the half car's on the same road.</p>"
)


def render_html(res, pngs: dict, rig=None, notes=(), *, generated: datetime | None = None) -> str:
    """The page from the results and the figures' PNG bytes: the facts of the run, the warnings
    first (as the half car's report), the indexes, ride heights, figures, the rig test and the
    car file as parsed."""
    generated = generated or datetime.now(UTC)
    car = res.sweep.full_car.car
    blocks = [
        figure_block(n, png, k + 1, CAPTIONS[n], [f"{n}.png", f"{n}.svg"])
        for k, (n, png) in enumerate(pngs.items())
    ]
    analysis = [b for n, b in zip(pngs, blocks, strict=True) if not n.startswith("rig")]
    rig_blocks = [b for n, b in zip(pngs, blocks, strict=True) if n.startswith("rig")]
    warn = [*notes, *res.warnings, *(rig.indexes.notes if rig is not None else ())]
    body = '<h2 id="warnings">Warnings</h2>' + (
        "".join(f'<div class="warn">{_e(w)}</div>' for w in warn)
        or '<p class="ok">No warnings.</p>'
    )
    body += '<h2 id="rhpi">Road Holding Performance Index per corner, axle and car</h2>'
    body += _rhpi_table(res) + AXLE_NOTE
    if res.rhpi.circuits:
        body += '<h2 id="rhpi_t">Time-weighted RHPI_t on each circuit\'s own road</h2>'
        body += _rhpi_t_table(res)
    body += '<h2 id="ride_height">Dynamic ride height and ground contact per corner</h2>'
    body += _ride_height_table(res)
    body += '<h2 id="figures">Figures</h2>' + "".join(analysis)
    nav = [("warnings", "Warnings"), ("rhpi", "RHPI")]
    nav += [("rhpi_t", "RHPI_t")] if res.rhpi.circuits else []
    nav += [("ride_height", "Ride height"), ("figures", "Figures")]
    nav += [("rig", "Seven-post rig")] if rig is not None else []
    if rig is not None:
        body += f'<h2 id="rig">Seven-post rig at {rig.indexes.speed * 3.6:.0f} km/h</h2>'
        body += _rig_table(rig) + "".join(rig_blocks)
    inputs = _inputs(car)
    if inputs:
        nav += [("inputs", "Car inputs")]
        body += f'<h2 id="inputs">Car inputs</h2>{inputs}'

    subtitle = "Four-wheel car: roll, anti-roll bars, two wheel tracks"
    return page(f"aeroride full-car report: {car.name}", body, meta=_info(res, generated),
                nav=nav, subtitle=subtitle)  # fmt: skip


def write_full_report(res, out_dir, *, rig=None, notes=(), force: bool = False) -> Path:
    """Write the full car's report to ``out_dir``; returns the path of ``report.html``."""
    out = Path(out_dir)
    figs = _figures(res, rig)
    pngs = {}
    with OutputDir(out, COMMAND, force=force, main="report.html") as od:
        for name, fig in figs.items():
            png, svg = render(fig)
            od.write(f"{name}.png", png)
            od.write(f"{name}.svg", svg)
            pngs[name] = png
        write_json(od.path("analysis.json"), analysis_dict(res))
        if rig is not None:
            values = plain(rig.indexes.values)
            doc = {
                "values_SI": values,
                "scores": rig.indexes.scores,
                "overall_index": rig.indexes.overall,
                "notes": list(rig.indexes.notes),
            }
            write_json(od.path("rig_indexes.json"), plain(doc))
        od.write("report.html", render_html(res, pngs, rig, notes).encode("utf-8"))
    return out / "report.html"
