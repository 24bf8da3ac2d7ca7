"""The full car's figures and ``aeroride rig`` with a full-car file: files written, one-line
errors, figures that show what they say (all four posts, roll and warp)."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

import aeroride
from aeroride.cli import fullcar
from aeroride.cli import rig as cli_rig
from aeroride.errors import AeroRideError
from aeroride.io.fullcar import example_full_car_path, load_full_car
from aeroride.plots.style import savefig

PNG = b"\x89PNG\r\n\x1a\n"


def _rig(argv):
    """``aeroride rig`` parsed as cli.rig declares it, plus the full car's options."""
    parser = argparse.ArgumentParser(prog="aeroride")
    sub = parser.add_subparsers()
    cli_rig.add_parser(sub)
    rig_parser = sub.choices["rig"]
    if "--kerb-side" not in rig_parser._option_string_actions:
        fullcar.add_rig_arguments(rig_parser)
    args = parser.parse_args(["rig", *argv])
    assert fullcar.is_full_car_file(args.car)
    return fullcar.run_rig(args)


def test_rig_with_a_full_car_file_writes_indexes_histories_and_figures(tmp_path, capsys):
    out = tmp_path / "rig"
    argv = [str(example_full_car_path()), "--speed", "120 km/h", "--out", str(out),
            "--input", "kerb", "--kerb-side", "right", "--kerb-height", "15 mm",
            "--no-figures"]  # fmt: skip
    assert _rig(argv) == 0
    doc = json.loads((out / "indexes.json").read_text())
    assert doc["full_car"] and doc["options"]["kerb_side"] == "right"
    v = doc["values"]
    assert v["kerb_peak_load_FR"] > v["kerb_peak_load_FL"]  # the struck side
    assert "kerb_peak_load_front" in doc["scores"] and np.isfinite(doc["overall_index"])
    head = (out / "kerb_time_history.csv").read_text().splitlines()[0].split(",")
    assert {"post_FL_mm", "post_RR_mm", "contact_load_RL_N", "roll_deg"} <= set(head)
    assert not (out / "kerb_time_history.png").exists()  # rendered in the test below
    text = capsys.readouterr().out
    assert "Per corner" in text and "Overall index" in text


def test_rig_full_car_refuses_half_car_only_options(tmp_path):
    base = [str(example_full_car_path()), "--out", str(tmp_path / "x"), "--input", "kerb"]
    with pytest.raises(fullcar.c.CliError, match="--compare-linear"):
        _rig([*base, "--compare-linear"])
    with pytest.raises(fullcar.c.CliError, match="--aero-balance"):
        _rig([*base, "--aero-balance", "1.5"])
    with pytest.raises(fullcar.c.CliError, match="--road-profile"):
        _rig([*base, "--road-profile-right", "r.csv"])
    assert not (tmp_path / "x").exists()
    assert not fullcar.is_full_car_file(None)
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "notes.txt").write_text("mine")
    with pytest.raises(AeroRideError, match="busy"):  # refused before anything runs
        _rig([str(example_full_car_path()), "--out", str(busy), "--input", "kerb"])
    assert [p.name for p in busy.iterdir()] == ["notes.txt"]


def _axes_lines(fig):
    return [len(ax.get_lines()) for ax in fig.axes]


def test_rig_figures_show_the_four_posts_and_the_sines():
    from aeroride.core.fullcar.inputs import kerb_tracks
    from aeroride.core.fullcar.rig import linear_sines, rig_run, sines
    from aeroride.plots import fullcar as pf

    full, speed = load_full_car(), 120 / 3.6
    run = rig_run(full, speed, kerb_tracks(full, speed, settle=0.3))
    fig = pf.rig_time_history(run)
    labels = [ln.get_label() for ln in fig.axes[0].get_lines()]
    assert labels == ["FL", "FR", "RL", "RR"]
    post = fig.axes[0].get_lines()[2].get_ydata()  # the rear left post reaches the kerb
    assert post.max() == pytest.approx(25.0)
    assert savefig(fig).startswith(PNG)
    res = sines(full, speed, ("heave", "roll", "warp"), [3.0, 9.0], settle=0.5, periods=2)
    lin = linear_sines(full, speed, res.keys(), [3.0, 9.0])
    fig = pf.rig_sine_response(res, linear=lin)
    assert all(n >= 4 for n in _axes_lines(fig)[1:])  # four corners in each load panel


def test_full_car_analysis_figures_have_corners_roll_and_warp():
    from aeroride.core.fullcar import coherence, full_response, linearise, sweep
    from aeroride.plots import fullcar as pf

    lin = linearise(sweep(load_full_car(), np.arange(0, 201, 50) / 3.6))
    resp = full_response(lin, aeroride.iso8608("C"), coherence("isotropic"))
    fig = pf.corner_rms(resp)
    assert [ln.get_label() for ln in fig.axes[0].get_lines()] == ["FL", "FR", "RL", "RR"]
    np.testing.assert_allclose(fig.axes[0].get_lines()[0].get_ydata(), resp.rms_corner[:, 0])
    fig = pf.modes(resp.modes, lin)
    labels = [ln.get_label() for ln in fig.axes[0].get_lines()]
    assert "roll" in labels and "front wheel tramp" in labels
    assert any("warp" in ln.get_label() for ax in fig.axes[1:] for ln in ax.get_lines())
    # the ride height: mean and +-RMS per corner with the ground, then P(ground contact)
    from aeroride.core.fullcar.clearance import full_ride_height_statistics

    rh = full_ride_height_statistics(resp)
    fig = pf.ride_height(rh)
    front = {ln.get_label(): ln for ln in fig.axes[0].get_lines()}
    assert {"FL mean", "FR mean", "ground clearance"} <= set(front)
    np.testing.assert_allclose(front["FL mean"].get_ydata(), 1e3 * rh.mean[:, 0])
    lower = fig.axes[0].get_lines()[1].get_ydata()  # the band's lower edge: mean - RMS
    np.testing.assert_allclose(lower, 1e3 * (rh.mean[:, 0] - rh.rms[:, 0]))
    assert [ln.get_label() for ln in fig.axes[2].get_lines()][:4] == ["FL", "FR", "RL", "RR"]
    p = fig.axes[2].get_lines()[2].get_ydata()
    np.testing.assert_allclose(p, 100 * np.nan_to_num(rh.ground_contact_probability[:, 2]))


def test_report_with_a_full_car_file_writes_the_page_and_figures(tmp_path):
    from aeroride.cli import report as cli_report

    parser = argparse.ArgumentParser(prog="aeroride")
    sub = parser.add_subparsers()
    cli_report.add_parser(sub)
    rp = sub.choices["report"]
    if "--rig-speed" not in rp._option_string_actions:
        fullcar.add_report_arguments(rp)
    out = tmp_path / "rep"
    argv = ["report", str(example_full_car_path()), "--out", str(out), "--circuit", "2",
            "--speeds", "0:240:40", "--clearance", "2 mm"]  # fmt: skip
    args = parser.parse_args(argv)
    assert fullcar.run_report(args) == 0
    page = (out / "report.html").read_text()
    assert "FL [kN&middot;km/h]" in page and "corner_rms.png" in page and "modes.png" in page
    assert (out / "modes.png").read_bytes().startswith(PNG)
    doc = json.loads((out / "analysis.json").read_text())
    assert len(doc["rms_corner_N"][0]) == 4 and "roll" in doc["modes"]
    # the dynamic ride height: its table, figure and keys (per speed, four corners)
    assert "ride_height.png" in page and "P(ground contact) FL [%]" in page
    assert (out / "ride_height.png").read_bytes().startswith(PNG)
    for key in ("ride_height_mm", "ride_height_rms_mm", "ride_height_min_3sigma_mm",
                "ground_contact_probability"):  # fmt: skip
        assert len(doc[key]) == len(doc["speed_kph"]) and len(doc[key][-1]) == 4, key
    # --clearance is the car's chassis.ground_clearance for this page (the file has 0 mm)
    assert doc["ground_clearance_mm"] == pytest.approx(2.0, rel=1e-12)
    assert doc["ride_height_mm"][0] == pytest.approx([25, 25, 50, 50], rel=1e-12)
    assert "2.0 mm ground clearance" in page
    mean, rms = np.array(doc["ride_height_mm"][-1]), np.array(doc["ride_height_rms_mm"][-1])
    np.testing.assert_allclose(doc["ride_height_min_3sigma_mm"][-1], mean - 3 * rms)
