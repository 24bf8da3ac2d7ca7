"""``to_dataframe()`` without pandas says which extra brings it."""

from __future__ import annotations

import sys

import pytest

import aeroride as ar


def test_to_dataframe_without_pandas_names_the_extra(monkeypatch):
    res = ar.analyze(ar.load_car(), (), speeds=[0.0, 30.0])
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas now fails, as uninstalled
    for table in (res.sweep, res.response, res.modes, res):
        with pytest.raises(
            ModuleNotFoundError, match=r"needs pandas: pip install 'aeroride\[frame\]'"
        ):
            table.to_dataframe()
