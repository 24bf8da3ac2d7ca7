"""Saved outputs of the example car, compared key by key and number by number.

The golden files under ``tests/data/golden/`` were written by the commands below before the
layout was restructured, on the example car of that time, frozen next to them as
``tests/data/golden/f3.toml``: the built-in example has been re-tuned since, so every command
here is given that frozen file (the JSON compares only the car file's name, hence the same name
``f3.toml``). A refactor must leave every JSON key, every number (to 1e-9 relative) and every
report file in place. A deliberate change of behaviour updates the golden file in the same
commit, with the reason in the message.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from aeroride.cli.main import main

GOLDEN = Path(__file__).parents[1] / "data" / "golden"
CAR = str(GOLDEN / "f3.toml")  # the pre-retune example car, frozen


def _compare(got, want, where: str = "$") -> None:
    if isinstance(want, dict):
        assert isinstance(got, dict), where
        assert set(got) == set(want), f"{where}: keys {set(got) ^ set(want)} differ"
        for key in want:
            _compare(got[key], want[key], f"{where}.{key}")
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), where
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            _compare(g, w, f"{where}[{i}]")
    elif isinstance(want, float) and not isinstance(want, bool):
        assert isinstance(got, int | float), where
        assert math.isclose(got, want, rel_tol=1e-9, abs_tol=1e-9), f"{where}: {got} != {want}"
    elif where.endswith(".car_file"):  # an absolute path: only the file name is the same
        assert Path(got).name == Path(want).name, where
    else:
        assert got == want, f"{where}: {got!r} != {want!r}"


@pytest.mark.parametrize(
    ("argv", "golden"),
    [
        (["analyze", CAR, "--json", "{out}"], "analysis_f3.json"),
        (["static", CAR, "--speeds", "0:230:5", "--json", "{out}"], "static_f3.json"),
    ],
)
def test_cli_json_matches_golden(tmp_path, capsys, argv, golden):
    out = tmp_path / "out.json"
    main([a.format(out=out) for a in argv])
    capsys.readouterr()
    _compare(json.loads(out.read_text()), json.loads((GOLDEN / golden).read_text()))


def test_study_matches_golden(tmp_path, capsys):
    """The report's files are compared with ``report_files.txt`` in tests/figures/test_report.py,
    on the report those tests build (the list does not depend on the speeds or circuits)."""
    main(["study", CAR, "--preset", "seed", "--no-figures", "--out", str(tmp_path / "study")])
    capsys.readouterr()
    got = json.loads((tmp_path / "study" / "study.json").read_text())
    _compare(got, json.loads((GOLDEN / "study_seed_f3.json").read_text()))
