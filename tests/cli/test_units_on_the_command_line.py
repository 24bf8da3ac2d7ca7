"""The command line's one rule for values: a bare number is in the documented unit, and a value
with a unit of the right kind is accepted everywhere (times, frequencies, accelerations)."""

from __future__ import annotations

import pytest

from aeroride.cli.main import build_parser, main


def parsed(argv: list[str]):
    """The namespace the command line ``argv`` gives (no command runs)."""
    return build_parser(argv).parse_args(argv)


@pytest.mark.parametrize(
    ("argv", "dest", "value"),
    [
        # 2 min = 120 s, 500 us = 0.5 ms: SI prefixes and minutes (pint's definitions)
        (["rig", "--duration", "2 min"], "duration", 120.0),
        (["rig", "--duration", "90"], "duration", 90.0),
        (["rig", "--sweep-time", "1.5 min"], "sweep_time", 90.0),
        (["rig", "--dt", "500 us"], "step", 0.5),
        (["rig", "--dt", "0.25"], "step", 0.25),
        (["rig", "--step", "0.002 s"], "step", 2.0),  # the old name reads units too
        (["analyze", "--band", "0.5 Hz", "30"], "band", [0.5, 30.0]),
        (["rig", "--band", "0.2", "1 kHz"], "band", [0.2, 1000.0]),
        # 0.1 standard gravity = 0.980665 m/s^2 (the CGPM's g_n)
        (["correlate", "--log", "log.csv", "--max-accel", "0.1 g0"], "max_accel", 0.980665),
        (["correlate", "--log", "log.csv", "--max-accel", "1.5"], "max_accel", 1.5),
    ],
)
def test_a_unit_or_the_documented_unit(argv, dest, value):
    assert getattr(parsed(argv), dest) == pytest.approx(value, rel=1e-12)


@pytest.mark.parametrize(
    ("argv", "option", "fragment"),
    [
        (["rig", "--duration", "3 kg"], "--duration", 'expected a time such as "60 s" (a bare'),
        (["rig", "--dt", "abc"], "--dt", 'expected a time step such as "1 ms" (a bare number is'),
        (["rig", "--duration", "-5 s"], "--duration", "finite and >= 0"),
        (["analyze", "--band", "0.1", "60 mm"], "--band", 'expected a frequency such as "60 Hz"'),
        (["analyze", "--band", "-1 Hz", "60"], "--band", "LO must be > 0 Hz"),
        (["rig", "--sweep-time", "inf"], "--sweep-time", "finite and >= 0"),
        (["correlate", "--log", "x.csv", "--max-accel", "nan"], "--max-accel", "an acceleration"),
    ],
)
def test_a_wrong_kind_of_value_is_one_line_naming_the_option(argv, option, fragment, capsys):
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"aeroride: error: {option}: ")
    assert fragment in err
