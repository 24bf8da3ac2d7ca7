"""The rig's Python warnings name the user's line, once per condition (third review)."""

from __future__ import annotations

import warnings

import pytest

from aeroride.errors import AeroRideWarning


@pytest.fixture(scope="module")
def road_run_setup():
    import aeroride as ar
    from aeroride.core import rig

    car = ar.load_car()
    v = 200 / 3.6
    # the example car's road run at 200 km/h leaves the aeromap's range (docs/rig.md)
    return car, v, rig.road_input(ar.iso8608("C"), v, car.wheelbase, duration=1.0)


def test_rig_warnings_point_at_the_callers_line_and_are_not_repeated(road_run_setup):
    from aeroride.core import rig

    car, v, inp = road_run_setup
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default", AeroRideWarning)
        for _ in range(2):  # the same line twice: Python shows each warning once
            rig.simulate(car, v, inp)
    found = [w for w in caught if issubclass(w.category, AeroRideWarning)]
    assert found, "the premise: the road run leaves the aeromap's range"
    assert {w.filename for w in found} == {__file__}  # this file's line, not aeroride's
    texts = [str(w.message) for w in found]
    assert len(texts) == len(set(texts))  # one per condition (axle), not one per internal call


def test_the_aeromap_range_warning_names_the_datum_and_the_way_out(road_run_setup):
    from aeroride.core import rig

    car, v, inp = road_run_setup
    assert car.aero.datum == "mean plane"  # the example car's default datum
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", AeroRideWarning)
        mean = rig.simulate(car, v, inp)
        road = rig.simulate(car, v, inp, rig.RigOptions(aero_on_road=True))
    texts = [str(w.message) for w in caught if "aeromap sees" in str(w.message)]
    assert texts, "the premise: the road run leaves the aeromap's range"
    on_mean = [t for t in texts if "above the mean plane" in t]
    assert on_mean and all("--aero-datum road" in t for t in on_mean)
    assert mean.aero_datum == "mean plane" and road.aero_datum == "road"
    assert all("above the mean plane" in t or "(the road datum)" in t for t in texts)


def test_the_time_history_adds_the_ride_height_names_of_analyze(road_run_setup):
    """``ride_height_above_post_*`` is the ride height above the road under the wheel (the
    rig's ``ride_height`` above the mean plane less the post), ``height_above_mean_plane_*``
    the older ``ride_height_*``; the older columns keep their names and values."""
    import numpy as np

    from aeroride.cli.rig import CLEAR_NAMES, clear_names
    from aeroride.core import rig
    from aeroride.io.rig_export import history_rows

    car, v, inp = road_run_setup
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AeroRideWarning)
        run = rig.simulate(car, v, inp)
    header, rows = history_rows(run)
    new_header, new_rows = clear_names(header, rows)
    assert new_header[: len(header)] == header  # nothing renamed or moved
    col = {name: np.array([float(r[i]) for r in new_rows]) for i, name in enumerate(new_header)}
    for ax, i in (("front", 0), ("rear", 1)):
        above_post = (run.ride_height[:, i] - run.road[:, i]) * 1e3  # [mm], from the result
        np.testing.assert_allclose(col[f"ride_height_above_post_{ax}_mm"], above_post, atol=1e-3)
        np.testing.assert_array_equal(
            col[f"height_above_mean_plane_{ax}_mm"], col[f"ride_height_{ax}_mm"]
        )
    assert len(new_header) == len(header) + len(CLEAR_NAMES)
