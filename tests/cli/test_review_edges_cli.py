"""Edge cases a new user met (third review): missing extras, options and messages that must read
the same on every command. In-process ``main([...])`` runs on short grids."""

from __future__ import annotations

import contextlib
import io
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import aeroride
from aeroride.cli.main import main


def run_main(argv) -> tuple[int, str, str]:
    """main(argv) with stdout and stderr captured."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


# --------------------------------------------------------------------------------------------
# Missing extras


@pytest.fixture
def without(request):
    """Hide the optional packages named by the test's parameter (``sys.modules[name] = None``
    makes ``import name`` fail as on a machine without it); aeroride's modules that import them
    are dropped so that they import again, and everything is put back afterwards."""
    hidden = request.param
    saved = dict(sys.modules)
    saved_attrs = {k: getattr(aeroride, k) for k in ("plots", "report") if hasattr(aeroride, k)}

    def dropped(name: str) -> bool:
        mine = name.startswith(("aeroride.plots", "aeroride.report")) or name.endswith("_plots")
        return mine or name.partition(".")[0] in hidden

    for name in [n for n in sys.modules if dropped(n)]:
        del sys.modules[name]
    for name in hidden:
        sys.modules[name] = None
    yield hidden
    for name in [n for n in sys.modules if dropped(n)]:
        del sys.modules[name]
    sys.modules.update((k, v) for k, v in saved.items() if dropped(k))
    for k in ("plots", "report"):
        if k in saved_attrs:
            setattr(aeroride, k, saved_attrs[k])


PLOT_LINE = "needs matplotlib: pip install 'aeroride[plot]'"


@pytest.mark.parametrize("without", [("matplotlib",)], indirect=True)
@pytest.mark.parametrize(
    "argv",
    [
        ["report", "--out", "{tmp}/rep"],
        ["rig", "--input", "kerb", "--out", "{tmp}/rig"],
        ["lap", "--circuit", "Spa", "--out", "{tmp}/lap"],
        ["study", "--vary", "rear.bump_stop_gap=8 mm", "--circuit", "1", "--out", "{tmp}/st"],
        ["optimise", "--circuit", "1", "--vary", "rear.bump_stop_gap=3 mm:10 mm", "--out", "{tmp}"],
    ],
)
def test_a_command_needing_matplotlib_says_the_pip_line_before_its_work(without, argv, tmp_path):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    rc, _out, err = run_main(argv)
    assert rc == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1, err  # one line, no traceback
    assert lines[0].startswith(f"aeroride: error: aeroride {argv[0]}")
    assert PLOT_LINE in lines[0]
    assert not list(tmp_path.iterdir())  # refused before anything was written


@pytest.mark.parametrize("without", [("matplotlib",)], indirect=True)
def test_optimise_no_figures_runs_without_matplotlib(without, tmp_path):
    rc, out, err = run_main(
        ["optimise", "--circuit", "1", "--range", "rear.bump_stop_gap=3 mm:10 mm",
         "--generations", "1", "--popsize", "2", "--speeds", "40:240:40", "--no-figures",
         "--constraint", "clearance>=1", "--constraint", "ground_contact<=0.99",
         "--out", str(tmp_path / "o")]
    )  # fmt: skip
    assert rc == 0, err
    assert (tmp_path / "o" / "optimise.json").is_file()
    assert "matplotlib" not in sys.modules or sys.modules["matplotlib"] is None
    # the constraints echoed as written, one count of setups (the history's, baseline included)
    assert "constraint clearance>=1 [mm]:" in out and "constraint ground_contact<=0.99:" in out
    n = len((tmp_path / "o" / "history.csv").read_text().strip().splitlines()) - 1
    assert f"({n} setups evaluated, the baseline included;" in out


@pytest.mark.parametrize("without", [("matplotlib",)], indirect=True)
def test_study_no_figures_runs_without_matplotlib(without, tmp_path):
    rc, _out, err = run_main(
        ["study", "--vary", "rear.bump_stop_gap=8 mm", "--circuit", "1", "--speeds", "40:240:20",
         "--no-figures", "--out", str(tmp_path / "st")]
    )  # fmt: skip
    assert rc == 0, err
    assert (tmp_path / "st" / "study.json").is_file()


def test_the_missing_module_message_names_the_extra():
    from aeroride.cli.main import missing_extra_message

    e = ModuleNotFoundError("No module named 'pandas'", name="pandas")
    assert missing_extra_message(e, "analyze") == (
        "aeroride analyze needs pandas: pip install 'aeroride[frame]'"
    )
    e = ModuleNotFoundError("No module named 'matplotlib.figure'", name="matplotlib.figure")
    assert "pip install 'aeroride[plot]'" in missing_extra_message(e, "lap")
    assert missing_extra_message(ModuleNotFoundError("x", name="not_an_extra"), "lap") is None


# --------------------------------------------------------------------------------------------
# One option name, one syntax


def _parse(argv):
    from aeroride.cli.main import build_parser

    return build_parser(argv).parse_args(argv)


def test_optimise_takes_range_as_study_and_keeps_vary_hidden():
    from aeroride.cli.main import build_parser

    new = _parse(["optimise", "--range", "rear.bump_stop_gap=3 mm:10 mm"])
    old = _parse(["optimise", "--vary", "rear.bump_stop_gap=3 mm:10 mm"])
    assert new.ranges == old.ranges == ["rear.bump_stop_gap=3 mm:10 mm"]
    sub = build_parser(["optimise"])._subparsers._group_actions[0].choices["optimise"]
    text = sub.format_help()
    assert "--range KEY=LO:HI" in text
    assert "--vary" not in text  # study's --vary is one setting; here it is a hidden old name


@pytest.mark.parametrize("spelling", [["0.5", "30"], ["0.5:30"], ["0.5 Hz", "30 Hz"]])
def test_rig_sweep_range_is_written_as_band_and_the_old_form_works(spelling):
    from aeroride.cli import _common as c

    args = _parse(["rig", "--sweep-range", *spelling])
    assert c.parse_band(args.sweep_range, "--sweep-range", min_lo=0.1) == (0.5, 30.0)


def test_rig_sweep_range_help_shows_the_band_pair():
    from aeroride.cli.main import build_parser

    sub = build_parser(["rig"])._subparsers._group_actions[0].choices["rig"]
    assert "--sweep-range LO HI " in sub.format_help()


def test_optimise_takes_clearance_into_every_setup():
    from aeroride.cli.optimise import _builder

    args = _parse(["optimise", "--clearance", "4 mm", "--range", "rear.bump_stop_gap=3 mm:10 mm"])
    make, car, full = _builder(args, (("rear.bump_stop_gap", "set", "mm"),))
    assert not full
    assert car.ground_clearance == pytest.approx(0.004)
    assert make({"rear.bump_stop_gap": 6.0}).ground_clearance == pytest.approx(0.004)


# --------------------------------------------------------------------------------------------
# Labels


def test_the_full_car_rig_table_labels_min_ride_height_as_the_half_car_does():
    from types import SimpleNamespace

    from aeroride.cli import _common as c
    from aeroride.cli.fullcar import _print_rig
    from aeroride.cli.rig import LABELS

    idx = SimpleNamespace(
        values={"min_clearance_front": -0.0106, "min_ride_height": 0.02496},
        scores={"min_ride_height": 0.312},
        weights={"min_ride_height": 1.0},
        corner_table=lambda: {"min_ride_height": [0.025, 0.024, 0.03, 0.031]},
        overall=0.4,
        notes=[],
    )
    rt = SimpleNamespace(indexes=idx, options={"aero": "map"})
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        _print_rig(c.console(), rt, 150 / 3.6, ("kerb",), [])
    text = buf.getvalue()
    label = LABELS["min_ride_height"]
    assert label == "ride_height_lost (min_ride_height)"
    assert text.count(label) == 2, text  # the axle table and the per-corner table


# --------------------------------------------------------------------------------------------
# Overdamped modes


def test_check_prints_an_overdamped_wheel_mode_with_the_time_constants_of_its_real_roots():
    """The example car's wheel modes at rest are real roots (its low-speed damper rates): the
    table says "overdamped" and the time constants 1/|l|, taken here from the eigenvalues of
    the second-order model M x'' + C x' + K x = 0 (its own state matrix, not ``modes``)."""
    import re

    import numpy as np

    import aeroride as ar
    from aeroride.core.linear import linearise

    lin = linearise(ar.sweep(ar.load_car(), [0.0]))
    m, cc, k = lin.M[0], lin.C[0], lin.K[0]
    n = m.shape[0]
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(m, k), -np.linalg.solve(m, cc)]])
    lam = np.linalg.eigvals(a)
    real_taus = sorted(1e3 / abs(x.real) for x in lam if abs(x.imag) < 1e-9)
    assert len(real_taus) == 4  # two wheel modes, two real roots each

    rc, out, err = run_main(["check"])
    assert rc == 0, err
    rows = [ln for ln in out.splitlines() if "wheel hop" in ln]
    assert rows and all("overdamped" in ln for ln in rows), out
    shown = sorted(float(x) for ln in rows for x in re.findall(r"(\d+\.?\d*) / (\d+\.?\d*)", ln)[0])
    assert shown == pytest.approx(real_taus, rel=0.02)  # printed to 3 digits
    assert "two real roots" in out


# --------------------------------------------------------------------------------------------
# Speeds beyond the car's


def test_the_stability_margin_stops_at_the_ground_contact_and_speeds_beyond_the_top_are_noted():
    """Above its quasi-static ground contact the car is on the ground: the margin says "none up
    to" that speed, not the last of --speeds; and --speeds past the car's own top speed (its
    [lap] power and drag) get one note."""
    import re

    import aeroride as ar
    from aeroride.core.conventions import to_kph

    car = ar.load_car()
    rc, out, err = run_main(["analyze", "--speeds", "0:400:20", "--circuit", "1", "--band", "0.5",
                             "30"])  # fmt: skip
    assert rc == 0, err
    ground = ar.sweep(car, np.arange(0, 401, 20) / 3.6).ground_contact_speed
    assert ground is not None and to_kph(ground) < 400  # the premise: it grounds in the grid
    (row,) = [ln for ln in out.splitlines() if ln.startswith("circuit 1") and "none up to" in ln]
    reach = float(re.search(r"none up to (\d+) km/h", row).group(1))
    assert reach == pytest.approx(to_kph(ground), abs=0.5)
    assert "ground contact" in row
    top = to_kph(car.meta["lap"].speed_cap(car.aero.air_density))
    notes = [ln for ln in out.splitlines() if "beyond the car's own top speed" in ln]
    assert len(notes) == 1 and f"{top:.0f} km/h" in notes[0]


def test_no_top_speed_note_inside_the_cars_speeds():
    import aeroride as ar
    from aeroride.cli._options import top_speed_note

    car = ar.load_car()
    top = car.meta["lap"].speed_cap(car.aero.air_density)
    assert top_speed_note(car, 0.99 * top, "--speeds") is None
    assert "--speed is" in top_speed_note(car, 1.02 * top, "--speed")


# --------------------------------------------------------------------------------------------
# One warning format


def test_a_car_file_warning_has_the_prefix_of_every_commands_warnings(tmp_path, capsys):
    from aeroride.cli.main import main as run
    from aeroride.io import carfile

    text = Path(carfile.__file__).parent.parent.joinpath("data", "f3.toml").read_text()
    soft = text.replace('tyre_rate = "200 N/mm"', 'tyre_rate = "20 N/mm"', 1)
    assert soft != text
    (tmp_path / "soft.toml").write_text(soft, encoding="utf-8")
    with warnings.catch_warnings():  # restores the display afterwards
        warnings.simplefilter("always")
        assert run(["static", str(tmp_path / "soft.toml"), "--speeds", "0:100:50"]) == 0
    cap = capsys.readouterr()
    (line,) = [ln for ln in cap.err.splitlines() if "front.tyre_rate" in ln]
    assert line.startswith("WARNING: ") and "soft.toml" in line  # as check and print_warnings
    assert "aeroride: warning:" not in cap.err


def test_the_rhpi_window_message_keeps_its_speeds_inside_the_window():
    from types import SimpleNamespace

    from aeroride.core.rhpi import _span_error

    v = np.arange(0.0, 225.0, 5.0)  # [km/h] grid; the window 56-216 is covered by 55 and 220
    resp = SimpleNamespace(speed_kph=v, valid=v < 110)
    msg = _span_error(resp, 56.0, 216.0, "window")
    assert "from 110 to 215 km/h inside its window 56-216 km/h" in msg
    assert "the grid speed 220 km/h that covers its end" in msg


# --------------------------------------------------------------------------------------------
# Defaults and the "Wrote" line


def test_static_sweeps_analyzes_default_speeds():
    from aeroride.cli._options import speeds_from_args
    from aeroride.io.circuits import seed_circuits

    args = _parse(["static"])
    assert args.speeds is None
    want = speeds_from_args(_parse(["analyze"]), seed_circuits())  # analyze's default grid
    rc, out, err = run_main(["static"])
    assert rc == 0, err
    rows = [ln.split()[0] for ln in out.splitlines() if ln[:5].strip().isdigit()]
    assert float(rows[-1]) == pytest.approx(want[-1] * 3.6) and len(rows) == len(want)


@pytest.mark.parametrize("command", ["report", "rig", "optimise", "correlate", "study", "lap"])
def test_every_writing_command_says_the_out_rule_in_its_help(command):
    from aeroride.cli._options import OUT_RULE
    from aeroride.cli.main import build_parser

    sub = build_parser([command])._subparsers._group_actions[0].choices[command]
    helptext = " ".join(sub.format_help().split())
    assert " ".join(OUT_RULE.split()) in helptext


def test_the_wrote_line_has_one_form():
    from aeroride.cli._common import WROTE_NAMES, wrote_line

    assert wrote_line(["a.json", "b.csv"], "out") == "Wrote a.json, b.csv to out"
    many = [f"f{i}.png" for i in range(WROTE_NAMES + 3)]
    assert wrote_line(many, "d").endswith(" and 3 more files to d")


def test_lap_out_prints_the_wrote_line(tmp_path, monkeypatch):
    import aeroride.cli.lap as lap_cli

    def fake(out, lap, title, force=False):  # the figures are tests/figures' (seconds)
        return [Path(out) / n for n in ("lap.json", "lap.csv", "lap.png")]

    monkeypatch.setattr(lap_cli, "write_outputs", fake)
    rc, out, err = run_main(["lap", "--circuit", "Spa", "--out", str(tmp_path / "lap")])
    assert rc == 0, err
    (line,) = [ln for ln in out.splitlines() if ln.startswith("Wrote ")]
    assert line.startswith("Wrote lap.json, lap.csv") and line.endswith(str(tmp_path / "lap"))


def test_optimise_page_helpers_echo_and_format_one_way():
    from aeroride.core.optimise import Constraint
    from aeroride.report.optimise import column_format, constraint_text, optimiser_text

    assert constraint_text(Constraint("clearance", low=0.006)) == "clearance>=6 [mm]"
    assert constraint_text(Constraint("ground_contact", high=0.45)) == "ground_contact<=0.45"
    assert constraint_text(Constraint("damping", low=0.2, high=0.4)) == "damping=0.2:0.4"
    spec = column_format([0.6033, 0.594])
    assert [format(x, spec) for x in (0.6033, 0.594)] == ["0.6033", "0.5940"]
    assert optimiser_text("a: done.; b: done.") == "a: done; b: done"


# --------------------------------------------------------------------------------------------
# rig --compare-linear's columns


def test_compare_linear_footnote_says_what_small_is(tmp_path, monkeypatch):
    """The 'small F/R' columns are explained under the table with the scale that made them,
    and --help gives --small-scale's default (a stand-in comparison: the rig runs are
    tests/rig's)."""
    from types import SimpleNamespace

    import aeroride.core.rig as core_rig
    from aeroride.cli.main import build_parser
    from aeroride.cli.rig import COMPARE_TABLE

    def fake(car, speeds, road, scale=1.0, **kw):
        n = len(speeds)
        cols = [(name, np.ones(n)) for _, name, *_ in COMPARE_TABLE if name != "se3"]
        return SimpleNamespace(
            runs=[], sampling_error=np.zeros((n, 2)), columns=lambda small=None: cols
        )

    monkeypatch.setattr(core_rig, "compare_linear", fake)
    rc, out, err = run_main(["rig", "--compare-linear", "--speeds", "100,200", "--no-figures",
                             "--small-scale", "0.02", "--out", str(tmp_path / "r")])  # fmt: skip
    assert rc == 0, err
    assert "small F/R: the ratio rig/linear of the same runs on the road scaled by 0.02" in out
    sub = build_parser(["rig"])._subparsers._group_actions[0].choices["rig"]
    assert "default 0.01" in " ".join(sub.format_help().split())


# --------------------------------------------------------------------------------------------
# study --compare names


def test_compared_copies_of_one_car_are_named_by_their_files(tmp_path):
    import aeroride as ar
    from aeroride.cli.study import short_compare_names
    from aeroride.io import carfile
    from aeroride.io.study_plan import plan_study

    text = Path(carfile.__file__).parent.parent.joinpath("data", "f3.toml").read_text()
    files = []
    for name, edit in (("rh35.toml", ('"25 mm"', '"35 mm"')), ("other.toml", None)):
        body = (
            text.replace(*edit, 1)
            if edit
            else text.replace('name = "F3 example', 'name = "Another F3', 1)
        )
        (tmp_path / name).write_text(body, encoding="utf-8")
        files.append(str(tmp_path / name))
    car = ar.load_car()
    plan = plan_study(car, compare=files[:1])
    short = short_compare_names(plan, files[:1])
    assert short.names == ["baseline", "rh35.toml"]
    assert [s.name for s, _ in short.setups] == short.names
    mixed = plan_study(car, compare=files)  # the cars are named apart: their names stay
    assert short_compare_names(mixed, files).names == mixed.names


def test_a_measured_road_says_rhpi_t_uses_the_circuits_own_roads():
    from types import SimpleNamespace

    from aeroride.cli.analyze import own_roads_note

    road = SimpleNamespace(name="ISO 8608 class D")
    circuits = [SimpleNamespace(name="circuit 1", road=road)]
    args = SimpleNamespace(road_profile="prof.csv", circuit_roads="own")
    note = own_roads_note(args, circuits)
    assert "circuit 1: ISO 8608 class D" in note and "prof.csv" in note
    assert "--circuit-roads common" in note
    assert own_roads_note(SimpleNamespace(road_profile=None, circuit_roads="own"), circuits) is None
    common = SimpleNamespace(road_profile="prof.csv", circuit_roads="common")
    assert own_roads_note(common, circuits) is None
