"""One sweep table: the CSV of ``static --csv``/``sweep.csv`` and ``SweepResult.to_dataframe()``
have the same columns, in the same order, with the same values."""

from __future__ import annotations

import csv

import numpy as np

import aeroride as ar
from aeroride.cli.main import main


def test_static_csv_is_the_dataframe(tmp_path, capsys):
    path = tmp_path / "sweep.csv"
    assert main(["static", "--speeds", "0:240:40", "--csv", str(path)]) == 0
    capsys.readouterr()
    rows = list(csv.reader(path.open(newline="")))
    df = ar.sweep(ar.load_car(), np.arange(0.0, 241.0, 40.0) / 3.6).to_dataframe()
    assert rows[0] == list(df.columns)
    assert "wheel_travel_front_mm" in rows[0] and "bump_stop_contact_rear" in rows[0]
    table = np.array(rows[1:], dtype=float)
    # six significant digits in the file; booleans as 0/1
    np.testing.assert_allclose(table, df.to_numpy(dtype=float), rtol=5e-6, atol=1e-9)
