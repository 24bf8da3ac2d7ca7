"""Edge cases a new user met (third review): missing extras, options and messages that must read
the same on every command. In-process ``main([...])`` runs on short grids."""

from __future__ import annotations

import contextlib
import io
import sys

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
    rc, _out, err = run_main(
        ["optimise", "--circuit", "1", "--range", "rear.bump_stop_gap=3 mm:10 mm",
         "--generations", "1", "--popsize", "2", "--speeds", "40:240:20", "--no-figures",
         "--out", str(tmp_path / "o")]
    )  # fmt: skip
    assert rc == 0, err
    assert (tmp_path / "o" / "optimise.json").is_file()
    assert "matplotlib" not in sys.modules or sys.modules["matplotlib"] is None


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
