"""Edge cases a new user met (third review) in the explorer's API and the figures."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from tests.project.test_readme import blocks

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def ctx():
    from aeroride.explore import Context
    from aeroride.io import load_car

    return Context(load_car(None))


def _with(ctx, **values):
    settings = ctx.defaults()
    return dataclasses.replace(settings, values={**settings.values, **values})


def test_a_script_value_is_analysed_as_given_not_snapped_to_the_slider(ctx):
    from aeroride.explore.controls import setup_variations
    from aeroride.io.variations import build_car

    control = next(c for c in ctx.controls if c.key == "rear.spring_rate")
    off_grid = control.default + 0.75 * control.step  # the slider's nearest is a step away
    changes, variations = setup_variations(ctx.controls, {"rear.spring_rate": off_grid})
    assert changes == (f"rear.spring_rate = {off_grid:g} N/mm",)
    # the car analysed has that rate: 1 N/mm = 1000 N/m, at the spring, rear axle
    car = build_car(ctx.car, variations)
    assert car.rear.springs[0].rate == pytest.approx(off_grid * 1e3)


def test_a_value_outside_the_range_or_an_unknown_key_is_refused_in_words(ctx):
    from aeroride.explore import evaluate

    control = next(c for c in ctx.controls if c.key == "rear.spring_rate")
    out = evaluate(ctx, _with(ctx, **{"rear.spring_rate": control.end * 3}))
    assert out.car is None
    (msg,) = [m.text for m in out.messages if m.level == "error"]
    assert "rear.spring_rate" in msg and "outside the explorer's range" in msg
    out = evaluate(ctx, _with(ctx, **{"rear.sprng_rate": 510.0}))
    (msg,) = [m.text for m in out.messages if m.level == "error"]
    assert "rear.sprng_rate: not a control" in msg and "rear.spring_rate" in msg


def test_the_explorer_doc_block_comment_is_what_its_setup_gives(ctx):
    """docs/explorer.md's block sets control values and shows ``print(out.changes)``'s output in a
    comment: the changes of those values must be that comment (tests/project/test_readme.py
    runs the block; this checks the comment, without a second analysis)."""
    import ast

    from aeroride.explore.controls import setup_variations

    (code,) = [c for lang, _, c in blocks(ROOT / "docs" / "explorer.md") if lang == "python"]
    (values,) = re.findall(r"values=\{\*\*settings\.values, (.*?)\}\)", code)
    (shown,) = re.findall(r"print\(out\.changes\)\s+#\s*(.*)$", code, re.MULTILINE)
    changes, _ = setup_variations(ctx.controls, ast.literal_eval("{" + values + "}"))
    assert repr(changes) == shown.strip()


@pytest.fixture(scope="module")
def example_result():
    import aeroride as ar

    return ar.analyze(ar.load_car(), (), speeds=np.arange(0.0, 231.0, 10.0) / 3.6)


def test_the_report_and_the_modes_figure_say_overdamped_for_real_roots(example_result):
    from aeroride import plots
    from aeroride.core.stability import overdamped
    from aeroride.report.analysis import _mode_cell

    md = example_result.modes
    assert overdamped(md)[0, 2]  # the front wheel at rest: two real roots
    assert _mode_cell(md, 0, 2).startswith("overdamped (ζ 1.")
    assert "time constants" in _mode_cell(md, 0, 2)
    assert not overdamped(md)[0, 0] and "overdamped" not in _mode_cell(md, 0, 0)
    fig = plots.modes(md)
    ax = fig.axes[0]
    dotted = [ln for ln in ax.get_lines() if ln.get_linestyle() == ":"]
    assert dotted, "no dotted (overdamped) part"
    assert "overdamped" in ax.get_title()


def test_the_axle_stiffness_legend_is_off_the_axes(example_result):
    from aeroride import plots

    fig = plots.axle_rates(example_result.sweep)
    (ax,) = fig.axes
    assert ax.get_legend() is None  # not on the curves (the bump-stop step sits at the left)
    assert len(fig.legends) == 1 and len(fig.legends[0].get_texts()) == 6


def test_the_report_wraps_the_car_inputs():
    from aeroride.report.html import page

    html = page("t", "<pre>x</pre>")
    css = html[html.index("pre {") : html.index("}", html.index("pre {"))]
    assert "white-space: pre-wrap" in css  # long bump-stop tables wrap, in print too
