"""The analysis report: every figure as PNG and SVG, the JSON, and one self-contained HTML page.

``write_report(result, out_dir)`` writes into a temporary directory next to ``out_dir`` and swaps
it in at the end, so an interrupted run never leaves a half-written report in place of a good one.
The HTML embeds its figures as base64 PNG and its style inline: it opens from disk with no server
and no network (no http, no CDN, no external CSS or JS).

Files written (``REPORT_FILES`` and ``<figure>.png`` / ``<figure>.svg`` for each of
:data:`aeroride.plots.FIGURES`): ``report.html``, ``analysis.json`` (:func:`~aeroride.io.export.
analysis_dict`), ``sweep.csv`` (the quasi-static sweep in engineering units).
"""

from __future__ import annotations

import base64
import html
import io
import json
import os
import shutil
import sys
import tempfile
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from aeroride import __version__, plots
from aeroride.core.quasistatic import KPH
from aeroride.errors import AeroRideError
from aeroride.io.export import analysis_dict, sweep_rows, write_atomic, write_csv

__all__ = [
    "CAPTIONS",
    "REPORT_FILES",
    "ReportError",
    "check_target",
    "figure_files",
    "figure_names",
    "render_html",
    "toml_text",
    "write_report",
]

REPORT_FILES = ("report.html", "analysis.json", "sweep.csv")


class ReportError(AeroRideError):
    """The report cannot be written where asked."""


def figure_names(res) -> list[str]:
    """The figures a report on ``res`` holds (the RHPI bars only when there are circuits)."""
    return [n for n in plots.FIGURES if n != "rhpi_bars" or res.rhpi.circuits]


def figure_files(res) -> list[str]:
    """Every figure file of the report: PNG and SVG of each figure."""
    return [f"{n}.{ext}" for n in figure_names(res) for ext in ("png", "svg")]


# --------------------------------------------------------------------------------------------
# Writing


def check_target(out: Path) -> None:
    """Refuse to replace anything but a previous report (or an empty directory)."""
    if out.is_symlink() or (out.exists() and not out.is_dir()):
        raise ReportError(f"{out}: exists and is not a directory; choose another --out")
    if out.is_dir() and any(out.iterdir()) and not (out / "report.html").is_file():
        raise ReportError(
            f"{out}: directory exists, is not empty and holds no report.html; refusing to "
            "replace it (choose another --out)"
        )


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _close(fig) -> None:
    plt = sys.modules.get("matplotlib.pyplot")
    if plt is not None:
        plt.close(fig)


def _swap_in(tmp: Path, out: Path) -> None:
    """Replace ``out`` by ``tmp``: rename the old report aside, rename the new one in."""
    old = None
    if out.exists():
        old = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.old-"))
        old.rmdir()
        os.replace(out, old)
    try:
        os.replace(tmp, out)
    except BaseException:
        if old is not None:
            os.replace(old, out)  # put the good report back
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def write_report(
    res,
    out_dir,
    *,
    progress: Callable[[str], None] | None = None,
    generated: datetime | None = None,
    notes: Sequence[str] = (),
    circuits=None,
) -> Path:
    """Write the report of an analysis into ``out_dir``; return the path of ``report.html``.

    Parameters
    ----------
    res : AnalysisResult
    out_dir : path of the report directory; replaced as a whole if it holds a previous report.
    progress : called with a short description after each step (figures, JSON, HTML).
    generated : the date printed in the report, default now (UTC).
    notes : warnings of the edge code (e.g. circuits left out), shown before the analysis's.
    circuits : the speed windows drawn on the RMS figure, default the RHPI's circuits.

    Raises
    ------
    ReportError
        If ``out_dir`` is a file or a non-empty directory that holds no report, or cannot be
        written.
    """
    out = Path(out_dir).absolute()
    check_target(out)
    step = progress or (lambda _msg: None)
    generated = generated or datetime.now(UTC)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.tmp-"))
        tmp.chmod(0o777 & ~_umask())  # mkdtemp makes it private; a report is for reading
    except OSError as e:
        raise ReportError(f"{out}: cannot create the report directory: {e.strerror}") from None
    try:
        pngs = {}
        for name in figure_names(res):
            fig = plots.figure(res, name, circuits)
            buf = io.BytesIO()
            fig.savefig(buf, format="png")
            pngs[name] = buf.getvalue()
            (tmp / f"{name}.png").write_bytes(pngs[name])
            fig.savefig(tmp / f"{name}.svg", format="svg", metadata={"Date": None})
            _close(fig)
            step(f"figure {name}")
        data = analysis_dict(res)
        data["warnings"] = [*notes, *data["warnings"]]
        write_atomic(tmp / "analysis.json", json.dumps(data, indent=2) + "\n")
        write_csv(tmp / "sweep.csv", *sweep_rows(res.sweep))
        step("analysis.json, sweep.csv")
        page = render_html(res, pngs, generated=generated, notes=notes)
        write_atomic(tmp / "report.html", page)
        step("report.html")
        _swap_in(tmp, out)
    except OSError as e:
        shutil.rmtree(tmp, ignore_errors=True)
        raise ReportError(f"{out}: cannot write the report: {e.strerror or e}") from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out / "report.html"


# --------------------------------------------------------------------------------------------
# HTML

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Helvetica, Arial, sans-serif;
       margin: 0 auto; max-width: 1240px; padding: 1.2em 2em 3em; color: #222;
       line-height: 1.4; }
h1 { font-size: 1.7em; margin-bottom: 0.1em; }
h2 { font-size: 1.3em; border-bottom: 2px solid #ddd; padding-bottom: 0.15em; margin-top: 1.6em; }
.sub { color: #555; margin-top: 0; }
table { border-collapse: collapse; margin: 0.6em 0 1em; font-size: 0.92em; }
th, td { padding: 0.25em 0.7em; border-bottom: 1px solid #e3e3e3; text-align: right; }
th { background: #f3f4f6; }
td:first-child, th:first-child { text-align: left; white-space: nowrap; }
td.front { color: #1f5fa8; } td.rear { color: #c8501e; }
.meta td { text-align: left; }
.warn { background: #fff4d6; border-left: 4px solid #e0a800; padding: 0.4em 0.8em;
        margin: 0.3em 0; }
.ok { color: #2e7d32; }
figure { margin: 1.2em 0 2em; }
figure.half { display: inline-block; vertical-align: top; width: 49%; margin-right: 1%; }
figure img { max-width: 100%; height: auto; border: 1px solid #eee; }
figcaption { color: #444; font-size: 0.92em; margin-top: 0.3em; }
pre { background: #f7f7f7; border: 1px solid #e5e5e5; padding: 0.8em; overflow-x: auto;
      font-size: 0.85em; }
.scroll { overflow-x: auto; }
nav a { margin-right: 1em; }
footer { margin-top: 3em; color: #777; font-size: 0.85em; }
"""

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
    "contact_load_rms": "Contact-load RMS over the frequency band vs speed; dotted: a third of the "
    "mean contact load (above it the linear model is doubtful); below: each circuit's speed "
    "window, over which the RMS is integrated into the RHPI (seed Fig. 10).",
    "rhpi_bars": "Road Holding Performance Index per circuit, front, rear and their average; "
    "lower is better (seed Fig. 14).",
    "modes": "Undamped natural frequency and damping ratio of the four modes vs speed; speeds "
    "with an unstable root are shaded red.",
}


_HALF = ("downforce", "axle_rates")  # single-panel figures, side by side


def _e(x) -> str:
    return html.escape(str(x), quote=True)


def _num(x, spec: str = ".1f") -> str:
    if x is None:
        return "–"
    x = float(x)
    return format(x, spec) if np.isfinite(x) else "–"


def _table(header, rows, classes=None) -> str:
    head = "".join(f"<th>{h}</th>" for h in header)
    body = []
    for row in rows:
        cells = []
        for j, cell in enumerate(row):
            cls = f' class="{classes[j]}"' if classes and classes[j] else ""
            cells.append(f"<td{cls}>{cell}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, datetime):
        return v.isoformat()
    return repr(v)


def toml_text(doc: dict, prefix: str = "") -> str:
    """A parsed TOML document written back as TOML (comments are not kept by the parser)."""
    lines = []
    tables = []
    for k, v in doc.items():
        nested = isinstance(v, dict) and any(isinstance(x, dict) for x in v.values())
        if isinstance(v, dict) and (not prefix or nested):
            tables.append((k, v))
        else:
            lines.append(f"{k} = {_toml_value(v)}")
    for k, v in tables:
        name = f"{prefix}{k}"
        lines.append(f"\n[{name}]")
        lines.append(toml_text(v, prefix=f"{name}.").strip("\n"))
    return "\n".join(line for line in lines if line != "")


def _summary(res) -> tuple[str, str]:
    """The quasi-static summary: a per-axle table and a whole-car table."""
    sw = res.sweep
    v = sw.speed_kph
    top = v[-1]
    h0 = sw.ride_height[0] * 1e3
    h = sw.ride_height[-1] * 1e3
    drop = sw.ride_height_drop[-1] * 1e3
    share = sw.tyre_share[-1] * 100
    contact = [None if s is None else s / KPH for s in sw.bump_stop_contact_speed]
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
    j = int(np.nanargmax(sw.cz))
    md = res.modes
    car_rows = [
        ("Speeds analysed [km/h]", f"{v[0]:.0f}–{top:.0f} ({v.size} speeds)"),
        (
            "Ground contact speed [km/h]",
            "never" if sw.ground_contact_speed is None else _num(sw.ground_contact_speed / KPH),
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
                f"{_num(md.frequency[0, k], '.2f')} / {_num(md.damping_ratio[0, k], '.3f')} → "
                f"{_num(md.frequency[-1, k], '.2f')} / {_num(md.damping_ratio[-1, k], '.3f')}",
            )
        )
    whole = _table(["Whole car", "value"], car_rows)
    return axle, whole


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
                f"{c.v_min / KPH:.0f}–{c.v_max / KPH:.0f}",
                *(_num(x * 1e-3, ".1f") for x in r.index[i]),
                *(_num(x, ".0f") for x in r.mean[i]),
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
        ],
        rows,
        classes=[None, None, "front", "rear", None, "front", "rear", None],
    )


def _sweep_table(res) -> str:
    header, rows = sweep_rows(res.sweep)
    return _table([_e(h) for h in header], [[_e(x) for x in row] for row in rows])


def render_html(
    res, pngs: dict[str, bytes], *, generated: datetime | None = None, notes: Sequence[str] = ()
) -> str:
    """The self-contained report page: figures as base64 PNG, style inline, nothing external."""
    generated = generated or datetime.now(UTC)
    sw, resp = res.sweep, res.response
    car = sw.car
    meta = getattr(car, "meta", {}) or {}
    source = str(meta.get("file", "")) or "(built in code)"
    doc = meta.get("document")
    road = resp.road
    date = generated.astimezone(UTC).strftime("%Y-%m-%d %H:%M UTC")
    v = sw.speed_kph
    step = float(np.min(np.diff(v))) if v.size > 1 else 0.0
    circuits = ", ".join(
        f"{c.name} ({c.v_min / KPH:.0f}–{c.v_max / KPH:.0f} km/h)" for c in res.rhpi.circuits
    )
    info = [
        ("Car", _e(car.name)),
        ("Description", _e(doc.get("description", "")) if isinstance(doc, dict) else ""),
        ("Car file", _e(source)),
        (
            "Road",
            _e(
                f"{getattr(road, 'name', 'road')}"
                + (
                    f", level {road.level:.3e} m³, waviness {road.waviness:g}"
                    if hasattr(road, "level")
                    else ""
                )
            ),
        ),
        ("Frequency band", f"{resp.freq[0]:g}–{resp.freq[-1]:g} Hz, {resp.freq.size} points"),
        ("Speeds", f"{v[0]:.0f}–{v[-1]:.0f} km/h" + (f", step {step:g} km/h" if step else "")),
        ("Circuits", _e(circuits) or "none"),
        ("aeroride", _e(__version__)),
        ("Generated", _e(date)),
    ]
    meta_rows = "".join(f"<tr><td><b>{k}</b></td><td>{x}</td></tr>" for k, x in info if x)
    warnings = (
        "".join(f'<div class="warn">{_e(w)}</div>' for w in (*notes, *res.warnings))
        or '<p class="ok">No warnings.</p>'
    )
    axle_table, car_table = _summary(res)
    figures = []
    for k, (name, png) in enumerate(pngs.items(), start=1):
        b64 = base64.b64encode(png).decode("ascii")
        title = plots.FIGURES.get(name, name)
        half = ' class="half"' if name in _HALF else ""
        figures.append(
            f'<figure id="{_e(name)}"{half}>'
            f'<img src="data:image/png;base64,{b64}" alt="{_e(title)}">'
            f"<figcaption><b>Figure {k}.</b> "
            f"{_e(CAPTIONS.get(name, ''))} "
            f"<i>Files: {_e(name)}.png, {_e(name)}.svg.</i></figcaption></figure>"
        )
    if isinstance(doc, dict):
        inputs = f"<pre>{_e(toml_text(doc))}</pre>"
    else:
        inputs = f"<pre>{_e(repr(car))}</pre>"
    nav = " ".join(
        f'<a href="#{a}">{t}</a>'
        for a, t in (
            ("warnings", "Warnings"),
            ("summary", "Quasi-static summary"),
            ("rhpi", "RHPI"),
            ("figures", "Figures"),
            ("inputs", "Car inputs"),
        )
    )
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>aeroride report: {_e(car.name)}</title>
<style>{_CSS}</style>
</head>
<body>
<h1>aeroride report: {_e(car.name)}</h1>
<p class="sub">Ride and aero-platform analysis: quasi-static speed sweep, linearised tyre
contact-load response on a rough road and the Road Holding Performance Index (RHPI).</p>
<table class="meta">{meta_rows}</table>
<nav>{nav}</nav>
<h2 id="warnings">Warnings</h2>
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
<h2 id="figures">Figures</h2>
{"".join(figures)}
<h2 id="inputs">Car inputs</h2>
<p>The car file as parsed ({_e(source)}); values with their units as written.</p>
{inputs}
<footer>Generated by aeroride {_e(__version__)} on {_e(date)}. The same data are in
analysis.json and sweep.csv next to this page.</footer>
</body>
</html>
"""
