"""The explorer in a real browser: headless Chromium (Debian's package) driven by Playwright.

A server is started with ``aeroride explore --port 0`` in a subprocess; the page is opened, a
slider is moved with the keyboard, and the RHPI the page shows is compared with the one that
``build_car`` + ``analyze`` give for that car, computed here. The time from each key press to the
RHPI text updating is measured and printed (a median above 200 ms gives a warning, not a failure:
the machine is shared). The test fails on any console error or page error and on any request
that leaves localhost (BokehJS must come from the server itself). A bad setup must show a message
and leave the page alive; the downloaded car file must pass ``aeroride check`` and reproduce the
analysis; a snapshot adds a row.

Chromium is not downloaded: Playwright starts ``/usr/bin/chromium`` (on Debian:
``apt-get install -y chromium``). Without it, or without Playwright or Bokeh, the test is
skipped with the reason. Screenshots go to ``$AERORIDE_SCREENSHOTS`` if set, else the test's
temporary directory.
"""

from __future__ import annotations

import importlib.util
import os
import re
import statistics
import subprocess
import sys
import time
import warnings
from pathlib import Path
from urllib.parse import urlparse

import pytest
from browser import ensure_chromium

from aeroride.cli.main import main
from aeroride.core.analysis import analyze, speeds_covering
from aeroride.core.rhpi import rhpi
from aeroride.core.road import iso8608
from aeroride.io import load_car
from aeroride.io.circuits import seed_circuits
from aeroride.io.variations import build_car, vary

# the pre-retune example car, frozen (tests/data/golden): the values these tests were written on
GOLDEN_CAR = Path(__file__).resolve().parents[1] / "data" / "golden" / "f3.toml"

FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
]
LOCAL_HOSTS = {"127.0.0.1", "localhost"}
LATENCY_BUDGET_MS = 200.0

# found, not imported: only the worker that runs these tests imports Playwright (the page)
if importlib.util.find_spec("bokeh") is None:
    pytest.skip("the explorer needs Bokeh (the explore extra)", allow_module_level=True)
if importlib.util.find_spec("playwright") is None:
    pytest.skip("Playwright for Python is not installed (test extra)", allow_module_level=True)
CHROMIUM, _missing = ensure_chromium()
if CHROMIUM is None:
    pytest.skip(_missing, allow_module_level=True)

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def server():
    """``aeroride explore --port 0 --no-browser`` in a subprocess; yields its URL."""
    env = dict(os.environ)
    src = str(Path(__file__).resolve().parents[2] / "src")
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("DISPLAY", None)
    env.pop("WAYLAND_DISPLAY", None)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "aeroride.cli.main",
            "explore",
            str(GOLDEN_CAR),
            "--port",
            "0",
            "--no-browser",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    url, seen = None, []
    deadline = time.monotonic() + 120
    assert proc.stdout is not None
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        seen.append(line)
        m = re.search(r"http://127\.0\.0\.1:\d+/", line)
        if m:
            url = m.group(0)
            break
    if url is None:
        proc.kill()
        pytest.fail("the explorer did not print its URL:\n" + "".join(seen))
    yield url
    proc.terminate()
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()


@pytest.fixture(scope="module")
def page(server, tmp_path_factory):
    """The explorer's page in headless Chromium, with its console errors and requests kept."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=FLAGS, headless=True)
        context = browser.new_context(
            viewport={"width": 1680, "height": 1120}, accept_downloads=True
        )
        pg = context.new_page()
        pg.errors = []  # console errors and uncaught page errors
        pg.urls = []  # every request and websocket
        pg.on("console", lambda m: pg.errors.append(m.text) if m.type == "error" else None)
        pg.on("pageerror", lambda e: pg.errors.append(f"page error: {e}"))
        pg.on("request", lambda r: pg.urls.append(r.url))
        pg.on("websocket", lambda ws: pg.urls.append(ws.url))
        pg.goto(server)
        pg.wait_for_selector("#rhpi-value", timeout=60_000)
        pg.wait_for_function("() => window.Bokeh && Bokeh.documents.length > 0")
        _install_timers(pg)
        yield pg
        context.close()
        browser.close()


@pytest.fixture(scope="module")
def shots(tmp_path_factory) -> Path:
    where = os.environ.get("AERORIDE_SCREENSHOTS")
    path = Path(where) if where else tmp_path_factory.mktemp("explorer-screens")
    path.mkdir(parents=True, exist_ok=True)
    return path


def _install_timers(pg) -> None:
    """Record the time of every key press and of every update of the RHPI text (after the
    next frame is drawn)."""
    pg.evaluate(
        """() => {
        window.__keys = []; window.__rhpi = [];
        window.addEventListener('keydown', () => window.__keys.push(performance.now()), true);
        const m = Bokeh.documents[0].get_model_by_name('rhpi');
        m.properties.text.change.connect(() =>
            requestAnimationFrame(() => window.__rhpi.push(performance.now())));
    }"""
    )


def _model_value(pg, name: str):
    return pg.evaluate(f"() => Bokeh.documents[0].get_model_by_name({name!r}).value")


def _press(pg, key_css: str, key: str) -> float:
    """Press ``key`` on a slider's handle; the time [ms] until the RHPI text updates."""
    n = pg.evaluate("() => window.__rhpi.length")
    pg.locator(f".{key_css} .noUi-handle").press(key)
    pg.wait_for_function(f"() => window.__rhpi.length > {n}", timeout=10_000)
    return pg.evaluate("() => window.__rhpi[window.__rhpi.length - 1] - window.__keys.at(-1)")


_SNAPSHOT_ROWS = "() => Bokeh.documents[0].get_model_by_name('snapshots').source.data['n'].length"


def _reset(pg) -> None:
    """Every control back to the car file (the reset button), and the baseline shown."""
    pg.locator(".ctl-reset button").click()
    _wait_for_rhpi(pg, f"{_expected_rhpi([]):.2f}")


def _wait_for_rhpi(pg, text: str) -> None:
    """Wait until the headline shows ``text`` as the average RHPI."""
    pg.wait_for_function(
        f"() => Bokeh.documents[0].get_model_by_name('rhpi').text.includes('>{text}<')",
        timeout=15_000,
    )


def _analysis_ms(pg) -> float:
    """The analysis time the page reports ("analysed in 23 ms") [ms]."""
    text = pg.evaluate("() => Bokeh.documents[0].get_model_by_name('rhpi').text")
    return float(re.search(r"analysed in (\d+) ms", text).group(1))


def _shown_rhpi(pg) -> str:
    return pg.locator("#rhpi-value").inner_text().strip()


def _expected_rhpi(variations, circuit_index: int = 0) -> float:
    """Average RHPI [kN*km/h] of the example car with the variations, for the first seed
    circuit on the class C road: the page's headline, computed here without the page."""
    circuits = seed_circuits()
    car = build_car(load_car(GOLDEN_CAR), variations)
    res = analyze(car, (), road=iso8608("C"), speeds=speeds_covering(circuits))
    return rhpi(res.response, circuits).index[circuit_index, 2] / 1e3


def test_slider_moves_the_rhpi_as_analyze_predicts(page, shots):
    _reset(page)
    base_text = _shown_rhpi(page)
    assert base_text == f"{_expected_rhpi([]):.2f}"
    page.screenshot(path=str(shots / "explorer-baseline.png"), full_page=True)
    latencies, analysis = [], []
    for _ in range(6):
        latencies.append(_press(page, "ctl-front-spring_rate", "ArrowRight"))
        analysis.append(_analysis_ms(page))
    value = _model_value(page, "front.spring_rate")
    assert value == pytest.approx(290.0 + 6 * 10.0)  # six steps of the 10 N/mm grid
    expected = _expected_rhpi([vary("front.spring_rate", f"{value:g} N/mm")])
    shown = _shown_rhpi(page)
    assert shown == f"{expected:.2f}"
    assert shown != base_text
    change = page.locator("#rhpi-change").inner_text().strip()
    assert float(change) == pytest.approx(expected - float(base_text), abs=0.011)
    page.screenshot(path=str(shots / "explorer-modified.png"), full_page=True)
    median = statistics.median(latencies)
    print(
        f"\nexplorer: key press to RHPI text updated: median {median:.0f} ms, "
        f"max {max(latencies):.0f} ms over {len(latencies)} changes (of which the server's "
        f"build_car + analyze: median {statistics.median(analysis):.0f} ms; load average "
        f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)"
    )
    if median > LATENCY_BUDGET_MS:
        warnings.warn(
            f"explorer update took {median:.0f} ms (median), over the {LATENCY_BUDGET_MS:.0f} ms "
            "budget on this machine",
            stacklevel=1,
        )


def test_bad_setup_is_a_message_and_the_page_lives(page, shots):
    _reset(page)
    _press(page, "ctl-rear-static_ride_height", "Home")  # 0 mm: on the ground at rest
    assert _model_value(page, "rear.static_ride_height") == 0.0
    error = page.locator(".msg-error").first.inner_text()
    assert "rear.static_ride_height" in error and "ground clearance" in error
    assert _shown_rhpi(page) == "-"
    page.screenshot(path=str(shots / "explorer-invalid.png"), full_page=True)
    n = page.evaluate("() => window.__rhpi.length")
    page.locator(".ctl-reset button").click()
    page.wait_for_function(f"() => window.__rhpi.length > {n}", timeout=10_000)
    assert _shown_rhpi(page) == f"{_expected_rhpi([]):.2f}"
    assert page.locator(".msg-error").count() == 0


def test_snapshot_and_car_file_round_trip(page, shots, tmp_path):
    _reset(page)
    rows = page.evaluate(_SNAPSHOT_ROWS)
    for _ in range(2):
        _press(page, "ctl-rear-bump_stop_gap", "ArrowLeft")
    gap = _model_value(page, "rear.bump_stop_gap")
    assert gap == pytest.approx(5.8)
    expected = _expected_rhpi([vary("rear.bump_stop_gap", f"{gap:g} mm")])
    assert _shown_rhpi(page) == f"{expected:.2f}"
    page.locator(".ctl-snapshot button").click()
    page.wait_for_function(f"() => ({_SNAPSHOT_ROWS})() === {rows + 1}")
    assert "rear.bump_stop_gap = 5.8 mm" in page.locator(".slick-row").nth(rows).inner_text()
    with page.expect_download() as info:
        page.locator(".ctl-export button").click()
    path = tmp_path / "explored.toml"
    info.value.save_as(path)
    assert main(["check", str(path)]) == 0
    circuits = seed_circuits()
    res = analyze(load_car(path), (), road=iso8608("C"), speeds=speeds_covering(circuits))
    assert rhpi(res.response, circuits).index[0, 2] / 1e3 == pytest.approx(expected, rel=1e-12)
    page.screenshot(path=str(shots / "explorer-snapshot.png"), full_page=True)


def test_a_burst_of_changes_ends_on_the_last_setup(page):
    # a dragged slider sends changes faster than they are analysed: they are folded, and the
    # page must end on the last one
    _reset(page)
    handle = page.locator(".ctl-rear-damper_rate .noUi-handle")
    for _ in range(6):
        handle.press("ArrowLeft")
    page.wait_for_function(
        "() => Bokeh.documents[0].get_model_by_name('rear.damper_rate').value === 4800"
    )
    expected = f"{_expected_rhpi([vary('rear.damper_rate', '4800 N*s/m')]):.2f}"
    _wait_for_rhpi(page, expected)
    assert _shown_rhpi(page) == expected


def test_an_unstable_car_from_the_more_changes_box(page, shots):
    _reset(page)
    box = page.locator(".ctl-extra textarea")
    box.fill("aero.downforce.r = =-0.2 /mm")
    box.blur()  # the text area sends its value when it loses the focus
    page.wait_for_function(
        "() => Bokeh.documents[0].get_model_by_name('rhpi').text.includes('unstable from')",
        timeout=15_000,
    )
    assert "unstable from 40 km/h" in page.locator(".msg-error").first.inner_text()
    assert _shown_rhpi(page) == "-"  # every window reaches unstable speeds
    page.screenshot(path=str(shots / "explorer-unstable.png"), full_page=True)
    _reset(page)
    assert box.input_value() == ""


def test_no_console_errors_and_nothing_but_localhost(page):
    # last in this module: everything the tests above did on this page is in the logs
    assert page.errors == []
    parsed = [urlparse(u) for u in page.urls]
    # blob: and data: are made in the page itself (the downloads); everything else is network
    assert {p.scheme for p in parsed} <= {"http", "ws", "blob", "data"}
    hosts = {p.hostname for p in parsed if p.scheme in ("http", "ws")}
    assert hosts <= LOCAL_HOSTS, f"requests outside localhost: {sorted(hosts - LOCAL_HOSTS)}"
    assert any("/static/js/bokeh" in u for u in page.urls)  # BokehJS from the server itself
