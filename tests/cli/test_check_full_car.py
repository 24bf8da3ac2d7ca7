"""``aeroride check`` on a full-car file adds what its half-car reduction leaves out: the roll
stiffness per axle and its distribution, the warp stiffness and the seven modes at rest."""

from __future__ import annotations

import math

import numpy as np

from aeroride.cli.main import main
from aeroride.io.fullcar import example_full_car_path, load_full_car


def test_check_of_a_full_car_file_prints_its_roll_stiffness_and_seven_modes(capsys):
    path = str(example_full_car_path())
    assert main(["check", path]) == 0
    out = capsys.readouterr().out
    full = load_full_car(path)
    # K_roll = (k_wheel + k_bar) t^2 / 2 per axle (the lateral load transfer of a roll angle
    # phi at track t: each wheel moves t/2 phi, force k t/2 phi, moment arm t/2, two wheels)
    t = np.array([full.track_front, full.track_rear])
    wheel = np.array([sum(e.wheel_rate for e in corner) for corner in full.corners])
    k = np.array([wheel[0] + wheel[1], wheel[2] + wheel[3]]) / 2
    per_deg = (k + full.anti_roll_bar) * t**2 / 2 * math.pi / 180
    np.testing.assert_allclose(per_deg, full.roll_stiffness * math.pi / 180, rtol=1e-12)
    row = next(line for line in out.splitlines() if line.startswith("front ") and "1580" in line)
    assert f"{per_deg[0]:.0f}" in row.split()
    share = 100 * per_deg[0] / per_deg.sum()  # the file's comment: 61 % front
    assert f"Front share of the roll stiffness {share:.1f} %" in out and 60 < share < 62
    assert "Natural frequencies at rest, four-wheel car" in out
    for mode in ("roll", "front wheel tramp", "rear wheel tramp"):
        assert f"\n{mode} " in out
    assert out.count("OK: ") == 1


def test_check_of_a_half_car_file_has_no_roll_section(capsys):
    assert main(["check"]) == 0
    assert "Roll stiffness" not in capsys.readouterr().out
