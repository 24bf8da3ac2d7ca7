"""Static types: ``mypy`` is clean on ``src`` (configuration: ``[tool.mypy]`` in pyproject.toml).

Libraries that ship no type information (scipy, pandas, python-control, dask) are declared there
as untyped, so their calls are not checked; everything of aeroride's is.

mypy takes about 25 s of CPU without its cache (a fresh checkout), under 1 s with it. For the
whole suite the main process starts it in the background before the workers collect
(tests/conftest.py), and this test, run last, reads its result; a run of this file alone runs
mypy here.
"""

import importlib.util

import pytest
from conftest import background_job, run_job

BACKGROUND_JOB = "mypy"  # conftest.py: the job this file reads (and runs it last)


def test_mypy_is_clean_on_src():
    if importlib.util.find_spec("mypy") is None:
        pytest.skip("mypy not installed (it comes with the test extra)")
    result = background_job(BACKGROUND_JOB) or run_job(BACKGROUND_JOB)
    assert result["rc"] == 0, result["output"]
