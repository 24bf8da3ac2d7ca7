"""A full-car-only option given with a half-car file is refused in one line, before any work:
it would change nothing, and a silent run would let the user believe it did."""

from __future__ import annotations

import pytest

from aeroride.cli.main import main


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["report", "--rig-speed", "150 km/h"], "--rig-speed"),
        (["report", "--coherence", "0.5"], "--coherence"),
        (["rig", "--input", "kerb", "--coherence", "0.5"], "--coherence"),
        (["rig", "--input", "kerb", "--kerb-side", "right"], "--kerb-side"),
        (["rig", "--input", "road", "--road-profile-right", "r.csv"], "--road-profile-right"),
        (["rig", "--input", "kerb", "--aero-downforce", "4000 N"], "--aero-downforce"),
        (["rig", "--input", "kerb", "--aero-balance", "0.4"], "--aero-balance"),
        (["rig", "--input", "kerb", "--aero-roll-moment", "300 N*m"], "--aero-roll-moment"),
        (
            ["optimise", "--range", "rear.bump_stop_gap=3 mm:10 mm", "--coherence", "1"],
            "--coherence",
        ),
    ],
)
def test_full_car_option_on_a_half_car_is_one_line(argv, flag, tmp_path, capsys):
    out = tmp_path / "out"
    assert (
        main([*argv, "--no-figures" if argv[0] != "report" else "--force", "--out", str(out)]) == 1
    )
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith(f"aeroride: error: {flag} applies to a full-car file; ")
    assert "f3_full.toml" in err
    assert not out.exists()  # refused before anything was written
