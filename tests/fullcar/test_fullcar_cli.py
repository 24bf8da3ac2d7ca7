"""``aeroride analyze-full``: runs on the built-in full car, writes JSON, refuses bad options."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from aeroride.cli import fullcar
from aeroride.cli.main import main


def _run(argv):
    parser = argparse.ArgumentParser(prog="aeroride")
    fullcar.add_parser(parser.add_subparsers())
    args = parser.parse_args(argv)
    return args.func(args)


def test_analyze_full_writes_json_per_corner(tmp_path, capsys):
    out = tmp_path / "full.json"
    assert _run(["analyze-full", "--circuit", "2", "--coherence", "1", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    row = data["rhpi"]["circuit 2"]
    assert len(row["corner"]) == 4 and len(row["axle"]) == 2
    assert row["car"] == pytest.approx(sum(row["axle"]) / 2)
    assert "RHPI" in capsys.readouterr().out


def test_bad_coherence_is_one_line():
    with pytest.raises(fullcar.c.CliError, match="--coherence"):
        _run(["analyze-full", "--coherence", "2"])


def test_main_registration_if_present(capsys):
    # main.py lists the subcommands by name; "analyze-full" runs aeroride.cli.fullcar
    from aeroride.cli.main import SUBCOMMANDS

    if "analyze-full" not in SUBCOMMANDS:
        pytest.skip("analyze-full is not registered in aeroride.cli.main yet")
    assert main(["analyze-full", "--circuit", "low=20-90", "--speeds", "0:100:10"]) == 0
    assert "RHPI" in capsys.readouterr().out


# ------------------------------------------------------------------------------------------
# every command takes a full-car file: the half-car commands analyse its half-car reduction
# and say so in one line; analyze-full runs the four-wheel car


def _full_file():
    from aeroride.io.fullcar import example_full_car_path

    return str(example_full_car_path())


def _note_lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.startswith("Note: ")]


def test_analyze_reads_a_full_car_file_as_its_half_car(tmp_path, capsys):
    import numpy as np

    import aeroride
    from aeroride.io.fullcar import load_half_car

    out = tmp_path / "a.json"
    assert main(["analyze", _full_file(), "--circuit", "2", "--json", str(out)]) == 0
    notes = _note_lines(capsys.readouterr().out)
    assert len(notes) == 1 and "half-car reduction" in notes[0] and "analyze-full" in notes[0]
    # the numbers are the half car's (a second route: the API on load_half_car)
    res = aeroride.analyze(load_half_car(_full_file()), aeroride.seed_circuits()[1:2])
    got = json.loads(out.read_text())["contact_load_rms_N"]
    np.testing.assert_allclose(got["front"], res.response.rms[:, 0], rtol=1e-9)
    np.testing.assert_allclose(got["rear"], res.response.rms[:, 1], rtol=1e-9)


def test_static_reads_a_full_car_file_as_its_half_car(tmp_path, capsys):
    import numpy as np

    import aeroride
    from aeroride.io.fullcar import load_half_car

    out = tmp_path / "s.json"
    assert main(["static", _full_file(), "--speeds", "0:200:50", "--json", str(out)]) == 0
    assert len(_note_lines(capsys.readouterr().out)) == 1
    sw = aeroride.sweep(load_half_car(_full_file()), np.arange(0, 201, 50) / 3.6)
    got = json.loads(out.read_text())["contact_load_N"]
    np.testing.assert_allclose(got["front"], sw.contact_load[:, 0], rtol=1e-9)


def test_a_half_car_file_gets_no_note(capsys):
    assert main(["static", "--speeds", "0:100:50"]) == 0
    assert _note_lines(capsys.readouterr().out) == []


def test_overrides_are_named_in_the_note(tmp_path):
    from aeroride.io.fullcar import load_any_car

    text = open(_full_file()).read() + '\n[front_left]\nspring_rate = "300 N/mm"\n'
    path = tmp_path / "asym.toml"
    path.write_text(text)
    car, note = load_any_car(path)
    assert "front_left" in note and "left out" in note and "\n" not in note
    # the axle's 385 N/mm (the tuned f3.toml's front spring), not the corner's 300
    assert car.front.springs[0].rate == pytest.approx(385e3)


def test_analyze_full_equivalent_linearisation(tmp_path):
    out = tmp_path / "eq.json"
    argv = ["analyze-full", "--circuit", "low=40-120", "--speeds", "0:120:20",
            "--linearisation", "equivalent", "--json", str(out)]  # fmt: skip
    assert _run(argv) == 0
    data = json.loads(out.read_text())
    assert data["linearisation"] == "equivalent" and len(data["rms_corner_N"]) == 7
    # the equivalent model's ride-height RMS per corner; none at rest, where the road is still
    rms = np.array(data["ride_height_rms_mm"], dtype=float)
    assert rms.shape == (7, 4) and np.all(rms[0] == 0) and np.all(rms[1:] > 0)
    assert len(data["ground_contact_probability"][3]) == 4


def _routed() -> bool:
    """True once the shared CAR loader (cli._common.load_car_arg) reads full-car files."""
    from aeroride.cli import _common
    from aeroride.io.units import CarFileError

    try:
        _common.load_car_arg(argparse.Namespace(car=_full_file()))
    except CarFileError:
        return False
    return True


@pytest.mark.parametrize(
    "argv",
    [
        ["study", "FULL", "--vary", "rear.bump_stop_gap=+1 mm", "--circuit", "x=40-100",
         "--speeds", "0:100:20", "--no-figures"],
    ],
    ids=["study"],
)  # fmt: skip
def test_other_commands_read_a_full_car_file(argv, tmp_path, capsys):
    if not _routed():
        pytest.skip("cli._common.load_car_arg does not route through io.fullcar.load_any_car yet")
    argv = [_full_file() if a == "FULL" else a for a in argv]
    assert main([*argv, "--out", str(tmp_path / "out")]) == 0
    notes = _note_lines(capsys.readouterr().out)
    assert notes and len(set(notes)) == 1  # study loads its car twice, the note is the same


def test_an_incomplete_full_car_file_is_one_line_for_a_half_car_command(tmp_path, capsys):
    # a full-car file (it has roll keys) without its rear track width is refused, by the
    # half-car commands too, in one line naming the key
    text = open(_full_file()).read().replace('track_width = "1.465 m"', "")
    path = tmp_path / "incomplete.toml"
    path.write_text(text)
    assert main(["static", str(path), "--speeds", "0:100:50"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "rear.track_width" in err[0], err


def test_rig_runs_the_seven_post_rig_for_a_full_car_file(tmp_path, capsys):
    """``aeroride rig FULL_CAR`` drives four posts (per-corner indexes), not the half car."""
    argv = ["rig", _full_file(), "--speed", "180 km/h", "--input", "kerb", "--no-figures"]
    assert main([*argv, "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "Per corner" in out and "FL" in out and "RR" in out
    assert not _note_lines(out)  # no half-car reduction


def test_report_writes_the_full_cars_page_for_a_full_car_file(tmp_path, capsys):
    """``aeroride report FULL_CAR`` writes the per-corner page, not the half car's."""
    out = tmp_path / "rep"
    argv = ["report", _full_file(), "--speeds", "0:100:50", "--circuit", "x=10-90"]
    assert main([*argv, "--out", str(out)]) == 0
    assert not _note_lines(capsys.readouterr().out)  # no half-car reduction
    assert {"report.html", "corner_rms.png", "modes.png"} <= {p.name for p in out.iterdir()}
    assert "FL" in (out / "report.html").read_text()


def test_analyze_full_rhpi_t_on_each_circuits_own_road(tmp_path, capsys):
    # circuit 2 is Table 1's "low" roughness (ISO class B); moved to class D (16x Gd(n0) at
    # the same waviness) its RHPI_t is exactly 4x: the model is linear in the road
    import numpy as np

    def rhpi_t(*extra):
        out = tmp_path / f"t{len(extra)}.json"
        argv = ["analyze-full", "--circuit", "2", "--speeds", "0:240:40", "--json", str(out)]
        assert _run([*argv, *extra]) == 0
        return json.loads(out.read_text())["rhpi"]["circuit 2"]

    own = rhpi_t()
    assert own["road"] == "ISO 8608 class B"
    assert len(own["rhpi_t_corner_N"]) == 4 and len(own["rhpi_t_axle_N"]) == 2
    assert own["rhpi_t_car_N"] == pytest.approx(sum(own["rhpi_t_axle_N"]) / 2, rel=1e-12)
    text = capsys.readouterr().out
    assert "RHPI_t" in text and "own road" in text
    rough = rhpi_t("--circuit-road", "circuit 2=D")
    np.testing.assert_allclose(rough["rhpi_t_axle_N"], 4 * np.array(own["rhpi_t_axle_N"]),
                               rtol=1e-9)  # fmt: skip
    np.testing.assert_allclose(rough["axle"], own["axle"], rtol=1e-12)  # on the analysis road
    common = rhpi_t("--circuit-roads", "common")  # class C: 4x class B's Gd, 2x the RMS
    np.testing.assert_allclose(common["rhpi_t_corner_N"], 2 * np.array(own["rhpi_t_corner_N"]),
                               rtol=1e-9)  # fmt: skip


def test_full_report_page_has_the_rhpi_t_table():
    import aeroride
    from aeroride.core.fullcar import analyze_full
    from aeroride.io.fullcar import load_full_car
    from aeroride.report.fullcar import analysis_dict, render_html

    circuits = aeroride.seed_circuits()[:2]
    res = analyze_full(load_full_car(_full_file()), circuits, speeds=[0, 15, 30, 45, 60, 70])
    html = render_html(res, {})
    assert 'id="rhpi_t"' in html and "ISO 8608 class D" in html
    row = analysis_dict(res)["rhpi"]["circuit 1"]
    assert row["road"] == "ISO 8608 class D"
    assert row["rhpi_t_axle_N"] == pytest.approx(list(res.rhpi.axle_t[0]), rel=1e-12)


def test_full_report_page_states_its_road_coherency_and_warnings_first():
    # the facts a reader needs to put the page beside the half car's: the road, the left/right
    # coherency (it is why the axle RHPI differs from the half car's), band, speeds, circuits
    import aeroride
    from aeroride.core.fullcar import analyze_full
    from aeroride.io.fullcar import load_full_car
    from aeroride.report.fullcar import render_html

    full = load_full_car(_full_file())
    res = analyze_full(full, aeroride.seed_circuits()[:1], speeds=[0, 30, 60, 90])
    html = render_html(res, {})
    top = res.sweep.speed_kph[-1]  # the sweep reaches the circuit's window
    for fact in ("Left/right coherency", "isotropic", "ISO 8608 class C", "Frequency band",
                 f"0–{top:.0f} km/h", "circuit 1 (56–216 km/h)", "tangent"):  # fmt: skip
        assert fact in html, fact
    assert html.index('id="warnings"') < html.index('id="rhpi"')  # warnings first
    assert "equal the half car's only on identical left and right" in html
    assert 'id="inputs"' in html and "anti_roll_bar" in html  # the car file as parsed
    same = analyze_full(full, aeroride.seed_circuits()[:1], speeds=[0, 30, 60, 90], coherence=1.0)
    assert "1 at every wavelength (identical tracks)" in render_html(same, {})


def test_analyze_full_prints_the_ride_heights_and_takes_clearance(tmp_path, capsys):
    # the per-corner table shows what the JSON holds; a higher clearance (2 mm) raises every
    # P(ground contact) of a Gaussian ride height, and is the one the table and warnings name
    def run(*extra):
        out = tmp_path / f"a{len(extra)}.json"
        argv = ["analyze-full", "--circuit", "1", "--speeds", "0:240:40", "--json", str(out)]
        assert main([*argv, *extra]) == 0
        return capsys.readouterr().out, json.loads(out.read_text())

    text, doc = run()
    assert "Per speed: ride height above the road" in text and "at 0.0 mm clearance" in text
    p = np.array(doc["ground_contact_probability"])  # (speeds, 4 corners)
    row = [line for line in text.splitlines() if line.strip().startswith("200 ")][-1]  # its table
    assert row.split()[-4:] == [f"{100 * x:.1f}" for x in p[5]]
    high, doc2 = run("--clearance", "2 mm")
    assert "at 2.0 mm clearance" in high and "reaches the 2.0 mm ground clearance" in high
    moved = np.array(doc2["ground_contact_probability"])
    assert np.all(moved[1:] > p[1:])
