"""The explorer's Bokeh page and command without a browser: the document the server would send,
its callbacks, and the command's errors.

The page is built on a bare ``bokeh.document.Document`` (what a server session holds); a control
is changed as the browser would change it, and the page's figures and headline are checked
against the model layer and against ``build_car`` + ``analyze`` of the same setup.
"""

from __future__ import annotations

import importlib.util
import re
import socket
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

from aeroride.cli.main import main
from aeroride.core.analysis import analyze, speeds_covering
from aeroride.core.road import iso8608
from aeroride.io import load_car
from aeroride.io.circuits import seed_circuits
from aeroride.io.variations import build_car, vary

if importlib.util.find_spec("bokeh") is None:
    pytest.skip("the explorer needs Bokeh (the explore extra)", allow_module_level=True)

# Bokeh and the page are imported where they are used: collection (in every pytest-xdist worker)
# stays free of them, and only the worker that runs these tests pays for the import
if TYPE_CHECKING:
    from aeroride.explore.app import ExplorerPage
    from aeroride.explore.model import Context

# the pre-retune example car, frozen (tests/data/golden): the values these tests were written on
GOLDEN_CAR = Path(__file__).resolve().parents[1] / "data" / "golden" / "f3.toml"


@pytest.fixture(scope="module")
def ctx() -> Context:
    from aeroride.explore.model import Context

    return Context(load_car(GOLDEN_CAR))


@pytest.fixture
def page(ctx) -> ExplorerPage:
    from bokeh.document import Document

    from aeroride.explore.app import ExplorerPage

    return ExplorerPage(ctx, Document())


def _shown_rhpi(page) -> str:
    m = re.search(r"id='rhpi-value'[^>]*>([^<]+)<", page.rhpi_div.text)
    assert m, page.rhpi_div.text
    return m.group(1)


def _rhpi(variations, road="C", circuit=0) -> float:
    """Average RHPI [kN*km/h] of the example car with the variations (second route)."""
    circuits = seed_circuits()
    car = build_car(load_car(GOLDEN_CAR), variations)
    res = analyze(car, circuits, road=iso8608(road), speeds=speeds_covering(circuits))
    return res.rhpi.index[circuit, 2] / 1e3


def test_the_page_opens_on_the_baseline(page):
    assert page.sliders["front.spring_rate"].value == 290.0
    assert "[N/mm]" in page.sliders["front.spring_rate"].title
    assert _shown_rhpi(page) == f"{_rhpi([]):.2f}"
    assert "change <b id='rhpi-change'>+0.00</b>" in page.rhpi_div.text
    assert page.doc.title.startswith("aeroride explore: F3 example")
    np.testing.assert_array_equal(page.mod_src.data["rh_f"], page.base_src.data["rh_f"])


def test_a_slider_change_redraws_with_the_new_car(page):
    page.sliders["rear.spring_rate"].value = 510.0  # as a browser would send it
    assert page.pending  # the refresh waits for the next tick, folding further changes
    page.sliders["rear.spring_rate"].value = 530.0
    page._tick()
    assert not page.pending
    expected = _rhpi([vary("rear.spring_rate", "530 N/mm")])
    assert _shown_rhpi(page) == f"{expected:.2f}"
    res = page.outcome.result
    np.testing.assert_allclose(page.mod_src.data["rms_r"], res.response.rms[:, 1])
    assert not np.allclose(page.mod_src.data["rms_r"], page.base_src.data["rms_r"])
    from aeroride.explore.carfile_text import car_file_text

    text = page.toml_src.data["text"][0]
    assert text == car_file_text(page.ctx.car, page.outcome.variations, page.outcome.changes)
    assert 'spring_rate = "530 N/mm"' in text


def test_road_class_and_circuit_controls(page):
    page.road.value = "D"
    page.circuit.value = "circuit 4"
    page.refresh()
    assert _shown_rhpi(page) == f"{_rhpi([], road='D', circuit=3):.2f}"
    assert page.window.left == pytest.approx(80.0) and page.window.right == pytest.approx(225.0)
    assert "circuit 4" in page.fig_rms.title.text


def test_a_bad_setup_is_a_message_and_reset_recovers(page):
    page.sliders["front.static_ride_height"].value = 0.0
    page.refresh()
    assert _shown_rhpi(page) == "-"
    assert "msg-error" in page.rhpi_div.text and "front.static_ride_height" in page.rhpi_div.text
    assert page.export_button.disabled
    assert page.mod_src.data["speed_kph"].size == 0
    page.reset()
    page.refresh()
    assert page.sliders["front.static_ride_height"].value == 25.0
    assert _shown_rhpi(page) == f"{_rhpi([]):.2f}" and not page.export_button.disabled


def test_html_in_user_text_is_escaped(page):
    page.extra.value = "front.<b>x</b> = 1 mm"
    page.refresh()
    assert "<b>x</b>" not in page.rhpi_div.text and "&lt;b&gt;x&lt;/b&gt;" in page.rhpi_div.text


def test_snapshots_add_rows(page):
    page.snapshot()
    page.sliders["front.bump_stop_gap"].value = 4.0
    page.refresh()
    page.snapshot()
    data = page.table_src.data
    assert list(data["n"]) == [1, 2]
    assert list(data["changes"]) == ["baseline", "front.bump_stop_gap = 4 mm"]
    expected = _rhpi([vary("front.bump_stop_gap", "4 mm")])
    assert data["rhpi_avg"][1] == f"{expected:.2f}"


def test_an_unexpected_failure_is_one_line_not_a_dead_page(page, monkeypatch):
    import aeroride.explore.app as app

    def broken(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr(app, "evaluate", broken)
    page.refresh()
    assert "internal error" in page.rhpi_div.text and "boom" in page.rhpi_div.text


def test_css_classes_name_the_controls():
    from aeroride.explore.app import css_class

    assert css_class("front.spring_rate") == "ctl-front-spring_rate"
    assert css_class("aero.scale") == "ctl-aero-scale"


# --------------------------------------------------------------------------------------------
# The command


def test_explore_refuses_a_port_out_of_range(capsys):
    assert main(["explore", "--port", "70000", "--no-browser"]) == 1
    assert "--port: expected 0 to 65535" in capsys.readouterr().err


def test_explore_on_a_taken_port_is_one_line(capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        assert main(["explore", "--port", str(port), "--no-browser"]) == 1
    err = capsys.readouterr().err
    assert f"cannot listen on 127.0.0.1:{port}" in err and "Traceback" not in err


def test_explore_without_bokeh_says_how_to_install_it(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "bokeh", None)
    monkeypatch.setitem(sys.modules, "bokeh.application", None)
    assert main(["explore", "--no-browser"]) == 1
    assert "pip install 'aeroride[explore]'" in capsys.readouterr().err


def test_explore_bad_car_file_is_the_car_files_message(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text('name = "x"\n')
    assert main(["explore", str(path), "--no-browser"]) == 1
    assert "bad.toml" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("platform", "env", "expected"),
    [
        ("linux", {}, False),
        ("linux", {"DISPLAY": ":0"}, True),
        ("linux", {"WAYLAND_DISPLAY": "wayland-0"}, True),
        ("darwin", {}, True),
    ],
)
def test_a_browser_is_opened_only_with_a_desktop(monkeypatch, platform, env, expected):
    from aeroride.explore import server as srv

    monkeypatch.setattr(srv.sys, "platform", platform)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    assert srv.has_display() is expected
