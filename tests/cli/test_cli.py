"""The command line: check, static, analyze (in process, plus one run of the installed entry)."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from aeroride.cli.main import main

DATA = Path(__file__).parents[1] / "data"


def run_main(argv) -> tuple[int, str, str]:
    """main(argv) with stdout and stderr captured (for module-scoped fixtures)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


# the pre-retune example car, frozen (tests/data/golden): the values these tests were written on
GOLDEN_CAR = Path(__file__).resolve().parents[1] / "data" / "golden" / "f3.toml"


def example_text() -> str:
    return GOLDEN_CAR.read_text(encoding="utf-8")


def write_car(tmp_path: Path, text: str, name: str = "car.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def assert_one_line_error(rc: int, err: str, *fragments: str) -> None:
    assert rc != 0
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert lines, "expected an error message on stderr"
    assert lines[-1].startswith("aeroride") and "error" in lines[-1]
    for f in fragments:
        assert f in err


# --------------------------------------------------------------------------------------------
# Results shared by several tests (the analysis takes a fraction of a second)


@pytest.fixture(scope="module")
def static_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("static")
    rc, out, err = run_main(["static", "--json", str(d / "s.json"), "--csv", str(d / "s.csv")])
    return rc, out, err, json.loads((d / "s.json").read_text()), (d / "s.csv")


@pytest.fixture(scope="module")
def analyze_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("analyze")
    argv = [
        "analyze",
        "--circuit",
        "2",
        "--circuit",
        "test=100-150",
        "--circuit",
        "fast=200-245",
        "--json",
        str(d / "a.json"),
    ]
    rc, out, err = run_main(argv)
    return rc, out, err, json.loads((d / "a.json").read_text())


SWEEP_ARRAYS = (
    "speed_kph",
    "ride_height_mm.front",
    "ride_height_mm.rear",
    "suspension_travel_mm.front",
    "suspension_travel_mm.rear",
    "tyre_deflection_mm.front",
    "tyre_deflection_mm.rear",
    "downforce_N",
    "aero_balance_front",
    "cz",
    "axle_rate_N_per_mm.front",
    "axle_rate_N_per_mm.rear",
)
SWEEP_SCALARS = ("bump_stop_contact_kph.front", "bump_stop_contact_kph.rear", "ground_contact_kph")


def get(doc: dict, dotted: str):
    for part in dotted.split("."):
        assert part in doc, f"missing key {dotted!r}"
        doc = doc[part]
    return doc


def assert_sweep_keys(doc: dict) -> int:
    n = len(doc["speed_kph"])
    assert n > 1
    for key in SWEEP_ARRAYS:
        assert len(get(doc, key)) == n, key
    for key in SWEEP_SCALARS:
        value = get(doc, key)
        assert value is None or isinstance(value, float), key
    return n


# --------------------------------------------------------------------------------------------
# check


def test_check_example_car(capsys):
    assert main(["check"]) == 0
    out = capsys.readouterr().out
    # front wheel rate, springs only: 2 corners * MR^2 * k = 2 * 0.53^2 * 385 N/mm (f3.toml)
    assert "216.3" in out
    # total mass = 512 kg sprung + 2 * (17 + 19) kg unsprung (f3.toml)
    assert "584.0" in out
    for word in ("heave", "pitch", "front wheel hop", "rear wheel hop", "Cz", "balance"):
        assert word in out
    assert "valid car file" in out
    assert "\x1b[" not in out  # not a terminal: plain text


def test_check_prints_the_aeromap_fit(tmp_path, capsys):
    lines = [
        ln for ln in example_text().splitlines() if not ln.startswith(("downforce =", "balance ="))
    ]
    grid = (DATA / "aeromap_grid.csv").resolve().as_posix()
    path = write_car(tmp_path, "\n".join(lines) + f'\nmap = "{grid}"\n')
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "Aeromap fit" in out
    assert "rms residual" in out


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ('spring_rate = "290 N/mm"', 'spring_rat = "290 N/mm"', "front.spring_rat"),
        ('spring_rate = "290 N/mm"', "spring_rate = 290", "front.spring_rate"),
    ],
    ids=["unknown key", "bare number"],
)
@pytest.mark.parametrize("command", ["check", "static", "analyze"])
def test_bad_car_file_is_one_line_and_exit_1(tmp_path, capsys, command, old, new, key):
    text = example_text()
    assert old in text
    path = write_car(tmp_path, text.replace(old, new, 1))
    rc = main([command, str(path)])
    captured = capsys.readouterr()
    assert rc == 1
    assert_one_line_error(rc, captured.err, str(path), key)
    assert len(captured.err.strip().splitlines()) == 1


def test_missing_car_file(tmp_path, capsys):
    rc = main(["check", str(tmp_path / "nope.toml")])
    assert_one_line_error(rc, capsys.readouterr().err, "nope.toml", "no such file")


# --------------------------------------------------------------------------------------------
# static


def test_static_prints_the_sweep(static_run):
    rc, out, _, _, _ = static_run
    assert rc == 0
    for word in ("km/h", "mm", "N/mm", "downforce", "Cz", "Bump-stop contact", "Ground contact"):
        assert word in out
    assert "never" in out  # the example car stays off the ground up to 230 km/h
    assert "No warnings." in out
    assert "…" not in out  # no cell cut short


def test_static_json_has_the_sweep_keys(static_run):
    doc = static_run[3]
    n = assert_sweep_keys(doc)
    assert n == 50  # 0 to 245 km/h in 5 km/h steps (analyze's default: the seed circuits)
    assert doc["speed_kph"][0] == 0.0
    assert doc["speed_kph"][-1] == pytest.approx(245.0)
    assert doc["ground_contact_kph"] is None


def test_static_csv_has_a_header_and_a_row_per_speed(static_run):
    doc, path = static_run[3], static_run[4]
    rows = list(csv.reader(path.open(newline="")))
    assert rows[0][0] == "speed_kph"
    assert len(rows) == 1 + len(doc["speed_kph"])
    assert all(len(r) == len(rows[0]) for r in rows)
    speeds = [float(r[0]) for r in rows[1:]]
    assert speeds == pytest.approx(doc["speed_kph"])


def test_static_speeds_and_clearance(tmp_path, capsys):
    out_json = tmp_path / "s.json"
    rc = main(["static", "--speeds", "0:250:10", "--clearance", "10 mm", "--json", str(out_json)])
    out = capsys.readouterr().out
    assert rc == 0
    doc = json.loads(out_json.read_text())
    assert doc["speed_kph"] == pytest.approx(np.arange(0, 251, 10))
    # with the clearance raised the car touches the ground inside the sweep
    touch = doc["ground_contact_kph"]
    assert touch is not None and 0 < touch <= 250
    h = np.minimum(doc["ride_height_mm"]["front"], doc["ride_height_mm"]["rear"])
    assert np.interp(touch, doc["speed_kph"], h) == pytest.approx(10.0, abs=0.2)
    assert "WARNING:" in out and "touches the ground" in out


def test_static_speeds_with_a_unit(tmp_path):
    out_json = tmp_path / "s.json"
    assert main(["static", "--speeds", "0:50:10 m/s", "--json", str(out_json)]) == 0
    doc = json.loads(out_json.read_text())
    assert doc["speed_kph"] == pytest.approx(np.arange(0, 51, 10) * 3.6)


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["--speeds", "0:abc"], "--speeds"),
        (["--speeds", "100:0:5"], "--speeds"),
        (["--speeds", "0:100:5 kg"], "not a speed unit"),
        (["--clearance", "-5"], "--clearance"),
        (["--clearance", "5 kg"], "--clearance"),
    ],
)
def test_static_bad_options(capsys, argv, fragment):
    rc = main(["static", *argv])
    assert_one_line_error(rc, capsys.readouterr().err, fragment)


def test_installed_entry_runs_static(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "aeroride.cli.main", "static", "--speeds", "0:230:23"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    assert "Bump-stop contact" in proc.stdout
    assert "Traceback" not in proc.stderr


# --------------------------------------------------------------------------------------------
# analyze


def test_analyze_prints_the_tables(analyze_run):
    rc, out, err, _ = analyze_run
    assert rc == 0, err
    for word in ("RHPI", "N*km/h", "circuit 2", "test", "fast", "Unstable speeds", "hop F"):
        assert word in out


def test_analyze_json_keys(analyze_run):
    doc = analyze_run[3]
    n = assert_sweep_keys(doc)
    for ax in ("front", "rear"):
        assert len(doc["contact_load_rms_N"][ax]) == n
    assert len(doc["modes"]) == n
    assert isinstance(doc["unstable_kph"], list)
    for name in ("circuit 2", "test", "fast"):
        for col in ("front", "rear", "average"):
            assert doc["rhpi"][name][col] > 0
            assert doc["rhpi_mean_N"][name][col] > 0
    assert doc["circuits"]["test"] == {"v_min_kph": 100.0, "v_max_kph": 150.0}
    # the average of the axle indices (seed section 4)
    r = doc["rhpi"]["test"]
    assert r["average"] == pytest.approx(0.5 * (r["front"] + r["rear"]))


def test_analyze_window_to_245_extends_the_sweep(analyze_run):
    doc = analyze_run[3]
    assert doc["speed_kph"][-1] >= 245.0 - 1e-9
    assert doc["rhpi"]["fast"]["front"] is not None


def test_analyze_warnings_are_printed(analyze_run):
    out, doc = analyze_run[1], analyze_run[3]
    for w in doc["warnings"]:
        assert f"WARNING: {w}" in out


def test_analyze_default_circuits_are_the_six_seed_circuits(tmp_path):
    path = tmp_path / "a.json"
    rc, _out, err = run_main(["analyze", "--json", str(path)])
    assert rc == 0, err
    assert sorted(json.loads(path.read_text())["rhpi"]) == [f"circuit {i}" for i in range(1, 7)]


def test_analyze_circuits_file(tmp_path):
    circuits = tmp_path / "circuits.csv"
    circuits.write_text("name,v_min_kph,v_max_kph\nmonaco,50,150\n", encoding="utf-8")
    path = tmp_path / "a.json"
    rc, _out, err = run_main(
        ["analyze", "--circuits-file", str(circuits), "--circuit", "monaco", "--json", str(path)]
    )
    assert rc == 0, err
    assert list(json.loads(path.read_text())["rhpi"]) == ["monaco"]


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["--road-class", "Q"], "road class"),
        (["--circuit", "nowhere"], "nowhere"),
        (["--circuit", "x=200-100"], "x=200-100"),
        (["--road-profile", "missing.csv"], "missing.csv"),
        (["--band", "10", "1"], "--band"),
        (["--waviness", "-1"], "--waviness"),
    ],
)
def test_analyze_bad_options(tmp_path, monkeypatch, capsys, argv, fragment):
    monkeypatch.chdir(tmp_path)
    rc = main(["analyze", *argv])
    assert_one_line_error(rc, capsys.readouterr().err, fragment)


def test_analyze_exclusive_road_options(capsys):
    with pytest.raises(SystemExit) as info:
        main(["analyze", "--road-class", "B", "--road-profile", "p.csv"])
    assert info.value.code != 0
    assert "Traceback" not in capsys.readouterr().err


def _random_profile(tmp_path: Path, unit: str, scale: float) -> Path:
    """A random-walk profile (white-noise slope: waviness 2), elevation in ``unit``."""
    rng = np.random.default_rng(8608)
    dx = 0.25
    x = np.arange(1024) * dx
    # Gd(n) = Gd(n0) * (n/n0)^-2 is a slope PSD of (2*pi*n0)^2 * Gd(n0) (ISO 8608, w = 2):
    # a random walk with steps of variance that PSD / (2 dx); aimed at class C, 256e-6 m^3.
    slope_psd = (2 * np.pi * 0.1) ** 2 * 256e-6
    z = np.cumsum(rng.normal(scale=np.sqrt(slope_psd / (2 * dx)) * dx, size=x.size))
    path = tmp_path / f"profile_{unit}.csv"
    lines = [f"distance [m], elevation [{unit}]"]
    lines += [f"{a:.3f},{b * scale:.9g}" for a, b in zip(x, z, strict=True)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_read_profile_converts_the_units(tmp_path):
    from aeroride.io.tables import read_profile

    x_m, z_m = read_profile(_random_profile(tmp_path, "m", 1.0))
    x_mm, z_mm = read_profile(_random_profile(tmp_path, "mm", 1e3))
    np.testing.assert_allclose(x_mm, x_m)
    np.testing.assert_allclose(z_mm, z_m, rtol=1e-6, atol=1e-12)


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("distance [m], elevation [kg]\n0,0\n", "not a length unit"),
        ("distance [m], elevation [mm]\n0,abc\n", "not a number"),
        ("distance [m], elevation [mm]\n" + "".join(f"{i},0\n" for i in range(10)), "64 points"),
        ("", "empty road profile"),
    ],
)
def test_bad_road_profile(tmp_path, capsys, text, fragment):
    path = tmp_path / "p.csv"
    path.write_text(text, encoding="utf-8")
    rc = main(["analyze", "--road-profile", str(path)])
    assert_one_line_error(rc, capsys.readouterr().err, str(path), fragment)


def test_analyze_road_profile(tmp_path, capsys):
    path = _random_profile(tmp_path, "mm", 1e3)
    out_json = tmp_path / "a.json"
    # a narrow band keeps the frequency grid (and the test) small
    argv = ["analyze", "--road-profile", str(path), "--band", "1", "30", "--circuit", "t=100-150"]
    assert main([*argv, "--json", str(out_json)]) == 0
    out = capsys.readouterr().out
    assert "equivalent ISO 8608 class" in out
    doc = json.loads(out_json.read_text())
    assert doc["band_Hz"] == [1.0, 30.0]
    assert doc["road"]["waviness"] == pytest.approx(2.0, abs=0.5)


def test_analyze_indexes_the_circuits_it_can(tmp_path, capsys):
    # a 10 mm clearance puts the example car on the ground near 198 km/h (see the static test)
    text = example_text().replace('ground_clearance = "0 mm"', 'ground_clearance = "10 mm"')
    path = write_car(tmp_path, text)
    out_json = tmp_path / "a.json"
    argv = ["analyze", str(path), "--circuit", "slow=60-150", "--circuit", "1"]
    rc = main([*argv, "--json", str(out_json)])
    captured = capsys.readouterr()
    assert_one_line_error(rc, captured.err, "circuit 1")
    # the dropped circuit is in the RHPI table with its reason, the others are indexed
    rows = {line.split()[0]: line for line in captured.out.splitlines() if line.strip()}
    assert "no RHPI" in captured.out and "200, 205, 210, 215 km/h inside" in captured.out
    assert "no RHPI" not in rows["slow"] and "kN*km/h" in captured.out
    assert "touches the ground" in captured.out
    assert not out_json.exists()  # a failed command writes nothing


def test_tables_are_never_cut_on_a_narrow_terminal():
    from rich.console import Console

    from aeroride.cli import _common as c

    buf = io.StringIO()
    con = Console(file=buf, width=30, force_terminal=True, color_system=None)
    t = c.table(con, "speed\nkm/h", "ride height front\nmm", "ride height rear\nmm", labels=False)
    t.add_row("230", "12345.678", "98765.432")
    c.print_table(con, t)
    out = buf.getvalue()
    assert "…" not in out
    assert "12345.678" in out and "98765.432" in out
    assert con.width == 30


# --------------------------------------------------------------------------------------------
# The same options in every command; misuse gives one line, never a traceback


def _help(command: str) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit):
        main([command, "--help"])
    return " ".join(out.getvalue().split())


@pytest.mark.parametrize("command", ["analyze", "study"])
def test_analysis_commands_take_the_same_options(command):
    text = _help(command)
    for option in ("--road-class", "--road-profile", "--waviness", "--speeds", "--band"):
        assert option in text
    # one help text, from one definition
    assert "default every 5 km/h from 0 to the fastest circuit's top speed" in text
    assert "default 0.1 60" in text


def test_analyze_speeds_option(tmp_path):
    path = tmp_path / "a.json"
    rc, _out, err = run_main(
        ["analyze", "--circuit", "x=40-100", "--speeds", "0:120:10", "--json", str(path)]
    )
    assert rc == 0, err
    assert json.loads(path.read_text())["speed_kph"] == list(range(0, 121, 10))


def test_analyze_rhpi_is_shown_in_kn_kph(analyze_run):
    # the table shows kN*km/h; the JSON keeps N*km/h (1 kN*km/h = 1000 N*km/h by definition)
    _rc, out, _err, doc = analyze_run
    first = next(iter(doc["rhpi"].values()))["average"]
    assert "kN*km/h" in out and "N*km/h" not in out.replace("kN*km/h", "")
    assert f"{first / 1e3:.2f}" in out


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["analyze", "--band", "0.1", "1e5"], "limit of 200 Hz"),
        (["analyze", "--band", "0.1", "inf"], "--band"),
        (["analyze", "--band", "nan", "10"], "--band"),
        (["analyze", "--speeds", "0:100000:0.01"], "above the limit"),
        (["analyze", "--speeds", "0:inf:5"], "--speeds"),
        (["static", "--speeds", "0,nan"], "--speeds"),
        (["study", "--preset", "seed", "--step", "balance=abc"], "--step balance"),
        (["study", "--preset", "seed", "--step", "bogus=1"], "unknown step"),
        (["study", "--preset", "seed", "--scheduler", "foo"], "tcp://host:8786"),
        (["study", "--lhs", "1000000000", "--range", "rear.bump_stop_gap=4 mm:8 mm"], "limit"),
        (["study", "--vary", "rear.bump_stop_gap"], "KEY=VALUE"),
        (
            ["study", "--lhs", "3", "--range", "rear.bump_stop_gap=4 mm:8 mm", "--seed", "-1"],
            "seed",
        ),
        (["study", "--vary", "rear.bump_stop_gap=8 mm", "--workers", "100000"], "limit of 256"),
        (["analyze", "--circuit", "1", "--speeds", "0,50"], "outside the analysed speeds"),
        (["study"], "no setups"),
    ],
)
def test_cli_misuse_is_one_line(capsys, argv, fragment):
    rc = main(argv)
    assert_one_line_error(rc, capsys.readouterr().err, fragment)


def test_a_ten_billion_setup_factorial_is_refused_before_it_is_built(capsys):
    levels = "|".join(f"+{i} %" for i in range(1, 11))
    keys = [f"{ax}.{k}" for ax in ("front", "rear") for k in ("spring_rate", "motion_ratio")]
    keys += ["front.bump_stop_gap", "rear.bump_stop_gap", "front.static_ride_height"]
    keys += ["rear.static_ride_height", "front.tyre_rate", "rear.tyre_rate"]
    argv = ["study", "--factorial"] + [a for k in keys for a in ("--levels", f"{k}={levels}")]
    rc = main(argv)
    err = capsys.readouterr().err
    assert_one_line_error(rc, err, "10,000,000,000 setups", "100,000")  # 10 keys x 10 levels


def test_study_with_every_variation_failing_is_an_error(tmp_path, capsys):
    # a misspelt key in a Latin hypercube: stopped before the evaluation, nothing written
    out = tmp_path / "s"
    argv = ["study", "--lhs", "4", "--range", "rear.bump_stop_gapp=4 mm:8 mm", "--out", str(out)]
    rc = main(argv)
    assert_one_line_error(rc, capsys.readouterr().err, "bump_stop_gapp", "did you mean")
    assert not out.exists()
    # a setup evaluated but without a valid window anywhere (springs at 1 %: on the ground)
    rc = main(["study", "--vary", "*.spring_rate=-99 %", "--circuit", "1", "--out", str(out)])
    captured = capsys.readouterr()
    assert_one_line_error(rc, captured.err, "all 1 varied setups failed")
    assert "no RHPI: circuit 'circuit 1'" in captured.out  # the reason is in the table
    assert "Best per circuit" in captured.out and not out.exists()


def test_control_characters_of_user_strings_are_escaped(capsys):
    rc = main(["analyze", "--road-class", "\x1b[2J\u202e"])
    err = capsys.readouterr().err
    assert_one_line_error(rc, err, "road class")
    assert "\x1b" not in err and "\u202e" not in err and "\\x1b" in err


@pytest.mark.parametrize("where", ["build_parser", "run"])
def test_sigint_during_start_up_is_one_line_and_exit_130(monkeypatch, capsys, where):
    # Ctrl-C while the subcommands' modules load (build_parser imports them) or while running
    import aeroride.cli.main as cli_main

    def interrupted(*_args):
        raise KeyboardInterrupt

    if where == "build_parser":
        monkeypatch.setattr(cli_main, "build_parser", interrupted)
    else:
        monkeypatch.setattr("aeroride.cli.static.run", interrupted)
        monkeypatch.setattr("aeroride.cli.static.sweep", interrupted)
    rc = cli_main.main(["static"])
    err = capsys.readouterr().err
    assert rc == 130
    assert err.strip().splitlines() == ["aeroride: interrupted"]


def test_study_takes_the_road_speed_and_band_options(tmp_path):
    out = tmp_path / "s"
    argv = ["study", "--vary", "rear.bump_stop_gap=+1 mm", "--circuit", "x=40-100"]
    argv += ["--speeds", "0:120:10", "--band", "1", "30", "--road-class", "B", "--waviness", "2.5"]
    rc, stdout, err = run_main([*argv, "--no-figures", "--out", str(out)])
    assert rc == 0, err
    doc = json.loads((out / "study.json").read_text())
    assert doc["speed_kph"] == pytest.approx(list(range(0, 121, 10)), abs=1e-9)
    assert doc["road"] == "ISO 8608 class B"
    assert "baseline RHPI [kN*km/h]" in stdout
    # the same setup analysed alone with the same options: the same RHPI (a second route)
    same = ["--circuit", "x=40-100", "--speeds", "0:120:10", "--band", "1", "30"]
    same += ["--road-class", "B", "--waviness", "2.5", "--json", str(tmp_path / "a.json")]
    rc, _, err = run_main(["analyze", *same])
    assert rc == 0, err
    base = doc["setups"][0]["rhpi"]["x"]["rhpi"]["average"]
    assert base == pytest.approx(
        json.loads((tmp_path / "a.json").read_text())["rhpi"]["x"]["average"], rel=1e-9
    )


def test_study_table_states_why_a_setup_failed():
    import aeroride as ar
    from aeroride.cli import _common as c
    from aeroride.cli.study import print_study
    from aeroride.core.study import run_study
    from aeroride.errors import EquilibriumError

    car = ar.load_car()
    bad = EquilibriumError("no equilibrium at 180 km/h: the front bump stop cannot hold the car")
    res = run_study([car, bad, car], circuits=ar.seed_circuits()[:1], keep_sweep=False)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        print_study(c.console(), res, car)
    row = next(line for line in out.getvalue().splitlines() if line.startswith("setup 1"))
    assert "failed: no equilibrium at 180 km/h" in row
    assert "1 of 3 setups could not be evaluated" in out.getvalue()
    assert out.getvalue().startswith("Setup study:")  # no blank line before the first heading


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("1e-9:30", "below 0.1 Hz"),
        ("0.5:1e5", "limit of 200 Hz"),
        ("30:1", "LO must be below HI"),
        ("a", "LO:HI"),
    ],
)
def test_shared_band_parser_for_a_sine_sweep(text, fragment):
    from aeroride.cli import _common as c
    from aeroride.errors import AeroRideError

    with pytest.raises(AeroRideError, match=fragment):
        c.parse_band(text, "--sweep-range", min_lo=0.1)
    assert c.parse_band("0.5:30", "--sweep-range", min_lo=0.1) == (0.5, 30.0)


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["static", "--speeds", "0:100:abc"], "expected START:STOP:STEP [unit]"),
        (["static", "--speeds", "0:100:5 abc"], '"abc" is not a speed unit; expected numbers'),
        (["analyze", "--band", "0.1", "inf"], "LO and HI must be finite numbers"),
        (["analyze", "--band", "0", "60"], "LO must be > 0 Hz"),
        (["analyze", "--band", "60", "10"], "LO must be below HI"),
        (["rig", "--input", "kerb", "--speed", "-5 km/h"], "expected one finite speed > 0"),
        (["rig", "--input", "kerb", "--speed", "900"], "above the limit of 612 km/h"),
        (["static", "--speeds", "0:1000:5"], '"0:1000:5" reaches 1000 km/h, above the limit'),
    ],
)
def test_value_errors_say_what_was_expected(tmp_path, capsys, argv, words):
    assert main([*argv, *(["--out", str(tmp_path / "o")] if argv[0] == "rig" else [])]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
    assert "unit registry" not in err[0] and "strictly ascending" not in err[0]


def test_api_band_error_names_analyze():
    import math

    import aeroride as ar
    from aeroride.errors import InputError

    with pytest.raises(InputError, match=r"^analyze\(\): the band's high end"):
        ar.analyze(ar.load_car(), band=(0.1, math.inf))


def test_folder_options_are_spelled_the_same_in_every_command(capsys):
    """One --force help (add_force_argument), -o on every --out, rig's metavars and its one
    road-profile option (--profile is a hidden old name)."""
    from aeroride.cli._options import FORCE_HELP

    helps = {}
    for name in ("report", "study", "rig", "optimise", "correlate"):
        with pytest.raises(SystemExit):
            main([name, "--help"])
        helps[name] = " ".join(capsys.readouterr().out.split())
        assert "-o DIR, --out DIR" in helps[name] or "--out DIR, -o DIR" in helps[name], name
        assert " ".join(FORCE_HELP.split()) in helps[name], name
    rig = helps["rig"]
    for flag in ("--speeds SPEC", "--dt MS", "--road-profile CSV"):
        assert flag in rig, flag
    assert "--profile" not in rig.replace("--road-profile", "")
    assert "nothing is written" in helps["study"]
    with pytest.raises(SystemExit):
        main(["study", "--help"])
    assert "--workers N" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["optimise", "--help"])
    assert "--workers N" in capsys.readouterr().out


def test_tables_have_no_trailing_spaces(capsys):
    assert main(["check"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out and not [line for line in out if line != line.rstrip()]
    assert any(line == "Axles (both corners summed)" for line in out)


def test_one_rule_for_values_a_bare_number_takes_the_documented_unit():
    """Speeds in km/h, lengths in mm, velocities in m/s when no unit is given; units otherwise."""
    from aeroride.cli._options import parse_length, parse_one_speed, parse_speeds, parse_velocity

    assert parse_one_speed("200") == pytest.approx(200 / 3.6)  # km/h, as --speeds
    assert parse_one_speed("55 m/s") == pytest.approx(55.0)
    assert parse_speeds("0:200:100") == pytest.approx([0, 100 / 3.6, 200 / 3.6])
    assert parse_length("5", "--kerb-height") == pytest.approx(0.005)  # mm
    assert parse_length("0.02 m", "--kerb-height") == pytest.approx(0.02)
    assert parse_velocity("0.3", "--sweep-velocity") == pytest.approx(0.3)  # m/s
    assert parse_velocity("30 mm/s", "--sweep-velocity") == pytest.approx(0.03)


# --clearance: the same override of chassis.ground_clearance in every command that judges
# ground contact; the reference is the car file edited to the same clearance


def _clearance_pair(tmp_path):
    text = example_text()
    assert text.count('ground_clearance = "0 mm"') == 1
    edited = write_car(
        tmp_path, text.replace('ground_clearance = "0 mm"', 'ground_clearance = "6 mm"')
    )
    return str(GOLDEN_CAR), str(edited)


CLEARANCE_RUN = ["--speeds", "0:150:75", "--circuit", "slow=40-120"]


def _analysis(tmp_path, car, *extra, name="a"):
    path = tmp_path / f"{name}.json"
    assert main(["analyze", car, *CLEARANCE_RUN, *extra, "--json", str(path)]) == 0
    return json.loads(path.read_text())


def test_analyze_honours_clearance(tmp_path, capsys):
    base, edited = _clearance_pair(tmp_path)
    over = _analysis(tmp_path, base, "--clearance", "6 mm", name="a")
    ref = _analysis(tmp_path, edited, name="b")
    assert over["ground_clearance_mm"] == pytest.approx(6.0)
    for key in ("ground_contact_probability", "ride_height_rms_mm"):
        assert over[key] == ref[key]
    plain = _analysis(tmp_path, base, name="c")  # 0 mm: less often on the ground
    p0, p6 = (
        plain["ground_contact_probability"]["front"],
        over["ground_contact_probability"]["front"],
    )
    assert p0[1] < p6[1]
    capsys.readouterr()


def test_study_honours_clearance_in_every_setup(tmp_path, capsys):
    # the setups are rebuilt from the car's document with their variations: the override
    # must survive that (a spring-rate setup as the edited file gives it)
    base, edited = _clearance_pair(tmp_path)
    studies = []
    for car, extra, name in ((base, ["--clearance", "6 mm"], "sa"), (edited, [], "sb")):
        args = ["study", car, *CLEARANCE_RUN, *extra, "--vary", "front.spring_rate=+10 %"]
        assert main([*args, "--no-figures", "--out", str(tmp_path / name)]) == 0
        studies.append(json.loads((tmp_path / name / "study.json").read_text()))
    assert len(studies[0]["setups"]) == 2
    for a, b in zip(studies[0]["setups"], studies[1]["setups"], strict=True):
        assert a["ground_contact_probability"] == b["ground_contact_probability"]
    capsys.readouterr()


@pytest.mark.parametrize("command", ["analyze", "study", "rig", "static"])
def test_bad_clearance_is_one_line_before_any_work(capsys, command):
    rc = main([command, "--clearance", "5 kg"])
    assert_one_line_error(rc, capsys.readouterr().err, "--clearance")
