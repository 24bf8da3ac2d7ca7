"""``aeroride report``: every file written, a self-contained HTML page, atomic replacement, and a
car file with an error failing cleanly. Headless Chromium checks the page renders when installed.
"""

import importlib.util
import json
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from browser import ensure_chromium

import aeroride as ar
from aeroride import report
from aeroride.cli.main import main
from aeroride.errors import AeroRideError
from aeroride.io import load_car
from aeroride.io.outputs import MANIFEST
from aeroride.report import analysis as report_analysis

# the pre-retune example car, frozen (tests/data/golden): the values these tests were written on
GOLDEN_CAR = Path(__file__).resolve().parents[1] / "data" / "golden" / "f3.toml"


@pytest.fixture(scope="module")
def frozen_car():
    return load_car(GOLDEN_CAR)


ROOT = Path(__file__).resolve().parents[2]
SPEEDS = "0:250:25"


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """One report from the command line on a coarse grid, with two circuits."""
    out = tmp_path_factory.mktemp("cli") / "rep"
    # on the frozen pre-retune car: linear dampers, so no damper figure (counted below)
    argv = ["report", str(GOLDEN_CAR), "--out", str(out), "--speeds", SPEEDS]
    rc = main([*argv, "--circuit", "1", "--circuit", "2"])
    assert rc == 0
    return out


@pytest.fixture(scope="module")
def res():
    circuits = ar.seed_circuits()[:2]
    return ar.analyze(ar.load_car(GOLDEN_CAR), circuits, speeds=np.arange(0.0, 251.0, 50.0) / 3.6)


class _Refs(HTMLParser):
    def __init__(self):
        super().__init__()
        self.refs: list[tuple[str, str, str]] = []
        self.tags: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        for k, v in attrs:
            if k in ("src", "href", "srcset", "data", "action", "poster") and v is not None:
                self.refs.append((tag, k, v))


def test_every_report_file_is_written(built):
    names = {p.name for p in built.iterdir()}
    figures = [*report.plots.FIGURES, *report.CIRCUIT_FIGURES]  # the circuits' RHPI_t figure
    expected = set(report.REPORT_FILES) | {f"{n}.{e}" for n in figures for e in ("png", "svg")}
    expected |= {MANIFEST}
    assert names == expected
    for n in names:
        assert (built / n).stat().st_size > 0, n
    for n in figures:
        assert (built / f"{n}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert "<svg" in (built / f"{n}.svg").read_text()[:2000]
    data = json.loads((built / "analysis.json").read_text())
    assert set(data["rhpi"]) == {"circuit 1", "circuit 2"}
    assert data["speed_kph"] == pytest.approx(list(range(0, 251, 25)))
    header = (built / "sweep.csv").read_text().splitlines()[0]
    assert header.startswith("speed_kph,ride_height_front_mm")
    # no temporary or old directories left next to the report
    assert [p.name for p in built.parent.iterdir()] == ["rep"]


def test_report_files_match_golden(built):
    """The report's files, as saved before the layout was restructured (tests/example/
    test_golden.py holds the JSON comparisons): none added, renamed or dropped."""
    want = (GOLDEN_CAR.parent / "report_files.txt").read_text().split()
    assert sorted(p.name for p in built.iterdir()) == want


def test_html_is_self_contained(built):
    text = (built / "report.html").read_text()
    parser = _Refs()
    parser.feed(text)
    imgs = [v for tag, k, v in parser.refs if tag == "img"]
    assert len(imgs) == len(report.plots.FIGURES) + len(report.CIRCUIT_FIGURES)
    for tag, key, value in parser.refs:
        if key == "href":
            assert value.startswith("#"), (tag, key, value[:80])
        else:
            assert value.startswith("data:image/png;base64,"), (tag, key, value[:80])
    assert "link" not in parser.tags and "script" not in parser.tags and "iframe" not in parser.tags
    assert not re.search(r"(src|href)\s*=\s*[\"']?\s*(https?:|//|file:)", text, re.I)
    assert "url(" not in text and "@import" not in text
    assert "http://" not in text and "https://" not in text


def test_html_content(built):
    text = (built / "report.html").read_text()
    data = json.loads((built / "analysis.json").read_text())
    assert f"aeroride {ar.__version__}" in text
    assert re.search(r"\d{4}-\d\d-\d\d \d\d:\d\d UTC", text)
    assert "F3 example" in text
    # the RHPI table, in kN*km/h
    for name, row in data["rhpi"].items():
        assert name in text
        for col in ("front", "rear", "average"):
            assert f"{row[col] * 1e-3:.1f}" in text
    # the quasi-static summary and the car inputs as parsed
    assert "Bump-stop contact speed [km/h]" in text
    assert f"{data['bump_stop_contact_kph']['front']:.1f}" in text
    assert "[chassis]" in text and "sprung_mass = &quot;512 kg&quot;" in text
    for w in data["warnings"]:
        assert w.replace("'", "&#x27;") in text or w in text


def test_toml_echo_round_trips():
    import tomllib

    doc = ar.load_car(GOLDEN_CAR).meta["document"]
    assert tomllib.loads(report.toml_text(doc)) == doc


def test_report_replaces_a_previous_report_atomically(res, tmp_path, monkeypatch):
    out = tmp_path / "rep"
    monkeypatch.setattr(report_analysis, "figure_names", lambda r: ["downforce", "rhpi_bars"])
    report.write_report(res, out)
    (out / "mine.txt").write_text("the user's")
    first = (out / "report.html").read_text()

    # an interrupted second run leaves the first report as it was, and no temporary files
    def boom(r, name, circuits=None):
        raise KeyboardInterrupt

    monkeypatch.setattr(report.plots, "figure", boom)
    with pytest.raises(KeyboardInterrupt):
        report.write_report(res, out)
    assert (out / "report.html").read_text() == first
    assert (out / "mine.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]

    monkeypatch.undo()
    monkeypatch.setattr(report_analysis, "figure_names", lambda r: ["downforce"])
    report.write_report(res, out)
    assert (out / "mine.txt").read_text() == "the user's"  # never written by the report: kept
    assert not (out / "rhpi_bars.png").exists()  # the previous report's, no longer drawn
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]
    assert (out / "report.html").stat().st_mode & 0o044  # readable, not mkstemp-private


def test_refuses_to_replace_other_directories(res, tmp_path):
    (tmp_path / "precious").mkdir()
    (tmp_path / "precious" / "thesis.tex").write_text("do not delete")
    with pytest.raises(AeroRideError, match="refusing to write there"):
        report.write_report(res, tmp_path / "precious")
    assert (tmp_path / "precious" / "thesis.tex").read_text() == "do not delete"
    (tmp_path / "afile").write_text("x")
    with pytest.raises(AeroRideError, match="not a directory"):
        report.write_report(res, tmp_path / "afile")


def test_bad_car_file_fails_cleanly(tmp_path, capsys):
    car = tmp_path / "bad.toml"
    text = GOLDEN_CAR.read_text().replace('sprung_mass = "512 kg"', 'sprung_mass = "lots"')
    car.write_text(text)
    out = tmp_path / "rep"
    assert main(["report", str(car), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("aeroride: error: ") and err.count("\n") == 1, err
    assert "sprung_mass" in err
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["bad.toml"]

    # a previous good report survives a failing run
    out.mkdir()
    (out / "report.html").write_text("good")
    (out / MANIFEST).write_text(
        '{"tool": "aeroride", "command": "report", "files": ["report.html"]}'
    )
    assert main(["report", str(car), "--out", str(out)]) == 1
    assert (out / "report.html").read_text() == "good"


def test_bad_options_fail_cleanly(tmp_path, capsys):
    out = tmp_path / "rep"
    assert main(["report", "--out", str(out), "--road-class", "Z"]) == 1
    assert "road class" in capsys.readouterr().err
    assert main(["report", "--out", str(out), "--circuit", "nowhere"]) == 1
    assert "unknown circuit" in capsys.readouterr().err
    assert not out.exists()


def test_cli_prints_where_and_is_quiet_off_a_terminal(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(report_analysis, "figure_names", lambda r: ["downforce"])
    out = tmp_path / "rep"
    assert main(["report", "--out", str(out), "--speeds", "0:100:50", "--circuit", "x=10-90"]) == 0
    cap = capsys.readouterr()
    assert cap.err == ""  # no progress bar when not on a terminal
    assert str(out / "report.html") in cap.out


def _screenshot_tool():
    spec = importlib.util.spec_from_file_location(
        "screenshot_report", ROOT / "tools" / "screenshot_report.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_report_renders_in_headless_chromium(built, tmp_path):
    tool = _screenshot_tool()
    exe, missing = ensure_chromium()
    if exe is None:
        pytest.skip(missing)
    png = tool.screenshot(built / "report.html", tmp_path / "shot.png", height=2000)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    n_figures = len(report.plots.FIGURES) + len(report.CIRCUIT_FIGURES)
    assert tool.count_images(built / "report.html") == (n_figures, 0)
    # the probe does see a broken image
    bad = tmp_path / "bad.html"
    bad.write_text('<html><body><img src="data:image/png;base64,AAAA"></body></html>')
    assert tool.count_images(bad) == (1, 1)


def test_grounded_car_still_gets_a_report(tmp_path, capsys, monkeypatch):
    """Circuits whose window reaches over grounded speeds are left out of the RHPI, with a note."""
    text = GOLDEN_CAR.read_text()
    text = text.replace('f = "-0.012 /mm"', 'f = "-0.05 /mm"')
    text = text.replace('static_ride_height = "25 mm"', 'static_ride_height = "12 mm"')
    car = tmp_path / "low.toml"
    car.write_text(text)
    monkeypatch.setattr(report_analysis, "figure_names", lambda r: ["contact_load_rms"])
    out = tmp_path / "rep"
    argv = ["report", str(car), "--out", str(out), "--speeds", "0:250:10"]
    assert main([*argv, "--circuit", "1", "--circuit", "slow=40-120"]) == 0
    data = json.loads((out / "analysis.json").read_text())
    assert data["ground_contact_kph"] is not None
    assert list(data["rhpi"]) == ["slow"]
    assert any(w.startswith("no RHPI for circuit 'circuit 1'") for w in data["warnings"])
    assert "no RHPI for circuit" in (out / "report.html").read_text()
    assert "no RHPI for circuit" in capsys.readouterr().out


def test_damper_figure_only_for_non_linear_dampers_and_linearisation_reaches_report(frozen_car):
    import dataclasses

    from aeroride.cli import report as report_cli
    from aeroride.cli.main import build_parser
    from aeroride.core.dampers import DamperBranch, KneeDamper

    knee = KneeDamper(
        DamperBranch((6000.0, 2000.0), (0.05,)), DamperBranch((9000.0, 3000.0), (0.05,))
    )

    def axle(a):
        e = dataclasses.replace(a.springs[0], damper_rate=0.0, damper=knee)
        return dataclasses.replace(a, springs=(e, *a.springs[1:]))

    car = dataclasses.replace(frozen_car, front=axle(frozen_car.front), rear=axle(frozen_car.rear))
    speeds = np.arange(0.0, 201.0, 50.0) / 3.6
    road = ar.iso8608("C")
    plain, _ = report_cli.analyze_for_report(frozen_car, (), road=road, speeds=speeds)
    assert "damper_curves" not in report.figure_names(plain)
    res, _ = report_cli.analyze_for_report(
        car, (), road=road, speeds=speeds, linearisation="equivalent"
    )
    assert res.linearisation == "equivalent"
    assert report.figure_names(res)[-1] == "damper_curves"
    assert report.plots.figure(res, "damper_curves").axes
    argv = ["report", "--linearisation", "equivalent"]
    args = build_parser(argv).parse_args(argv)
    assert args.linearisation == "equivalent"


def _section(text: str, anchor: str) -> str:
    start = text.index(f'<h2 id="{anchor}">')
    return text[start : text.index("<h2 ", start + 1)]


def test_stability_section_holds_the_index_of_every_circuit(built):
    text = (built / "report.html").read_text()
    data = json.loads((built / "analysis.json").read_text())
    section = _section(text, "stability")
    for name in ("circuit 1", "circuit 2"):
        st = data["stability"][name]  # stability_index(res.modes, circuit).as_dict()
        row = section[section.index(f"<td>{name}</td>") :].split("</tr>")[0]
        assert f"{st['index']:.2f}" in row and f"{st['zeta_worst']:.3f}" in row
    assert "stable at every analysed speed, up to 250 km/h" in section
    assert 'href="#stability"' in text and 'id="stability"' in text


def test_stability_section_names_the_onset_of_an_unstable_car(tmp_path):
    # the static divergence of tests/core/test_stability.py: a downforce growing 0.05 /mm as both
    # ride heights drop cancels the ride rates at V = sqrt(2 k / (rho S |dCz/dh|)) = 236.6 km/h
    import warnings

    from aeroride.core.stability import onset_speed
    from aeroride.io.carfile import loads_car
    from aeroride.io.variations import build_car, vary
    from tests.core.test_stability import QUARTER_PAIR

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        car = build_car(
            loads_car(QUARTER_PAIR),
            [vary("aero.downforce.f", "=-0.05 /mm"), vary("aero.downforce.r", "=-0.05 /mm")],
        )
        circuit = ar.Circuit("fast", 50 / 3.6, 200 / 3.6)
        res = ar.analyze(car, [circuit], speeds=np.arange(0.0, 261.0, 10.0) / 3.6)
    v_div = np.sqrt(2 * (2 * 2e5 * 4e5 / 6e5) / (1.225 * 100.0)) * 3.6
    onset = onset_speed(res.modes) * 3.6
    assert abs(onset - v_div) < 10.0  # within a grid step
    section = _section(report.render_html(res, {}), "stability")
    assert f"unstable from {onset:.0f} km/h" in section
    assert f"<td>{onset:.0f}</td>" in section  # the circuit's onset column


def test_per_speed_tables_are_rounded_and_readable(res):
    """The page's sweep table has headers with units, not sweep.csv's machine names, and the
    precision of the terminal tables; a per-speed table gives the lift-off and bump-stop
    probabilities (in %) that the warnings are about, from the analysis itself."""
    text = report.render_html(res, {})
    sweep = text[text.index("The whole sweep, per speed") : text.index('<h2 id="rhpi">')]
    assert "ride_height_front_mm" not in sweep and "Ride height F [mm]" in sweep
    assert "Aero balance, front [%]" in sweep and "Axle rate R [N/mm]" in sweep
    cells = re.findall(r"<td>([^<]*)</td>", sweep)
    sw = res.sweep
    assert len(cells) == 19 * sw.speed.size
    row = cells[19 * 3 : 19 * 4]  # 150 km/h
    assert row[0] == "150" and row[1] == f"{sw.ride_height[3, 0] * 1e3:.1f}"
    assert row[16] == f"{sw.cz[3]:.3f}" and row[17] == f"{100 * sw.balance[3]:.1f}"
    assert all(len(c.partition(".")[2]) <= 3 for c in cells)  # no 0.00534569
    probs = text[text.index('id="probabilities"') : text.index('<h2 id="stability">')]
    cells = re.findall(r"<td>([^<]*)</td>", probs)
    assert "P(lift-off) F [%]" in probs and "P(bump stop) R [%]" in probs
    assert len(cells) == 13 * sw.speed.size
    lift, stop = res.liftoff_probability, res.bump_stop_probability
    for k in range(sw.speed.size):
        row = cells[13 * k : 13 * (k + 1)]
        if not res.response.valid[k]:
            assert row[1:] == ["–"] * 12
            continue
        assert row[5] == f"{100 * lift[k, 0]:.1f}" and row[6] == f"{100 * lift[k, 1]:.1f}"
        assert row[7] == f"{100 * stop[k, 0]:.1f}" and row[8] == f"{100 * stop[k, 1]:.1f}"
    assert any(float(c) > 0 for c in cells[5::13] if c != "–")  # the example car lifts off
