"""The Road Holding Performance Index on made-up RMS curves (closed forms, trapezoid by hand)."""

from types import SimpleNamespace

import numpy as np
import pytest
from conftest import KPH

import aeroride as ar
from aeroride.core.rhpi import WindowError, window_integral

# Seed Table 1 "Circuit data": aero configuration, roughness, number of turns, speed [km/h]
# min / median / max, average apex minimum speed [km/h] (copied from the paper).
SEED_TABLE_1 = [
    ("circuit 1", "High downforce", "high", 6, 56, 154, 216, 108),
    ("circuit 2", "High downforce", "low", 11, 80, 158, 224, 122),
    ("circuit 3", "High downforce", "low", 9, 66, 166, 238, 93),
    ("circuit 4", "High downforce", "low", 11, 80, 165, 225, 123),
    ("circuit 5", "Medium downforce", "medium", 12, 62, 170, 245, 115),
    ("circuit 6", "Low downforce", "medium", 13, 63, 184, 241, 136),
]

SPEEDS_KPH = np.arange(0.0, 251.0, 5.0)


def _fake_response(rms_front, rms_rear, valid=None):
    """What rhpi() reads of a ResponseResult: speeds, RMS per axle, validity."""
    v = SPEEDS_KPH
    rms = np.stack([rms_front(v), rms_rear(v)], axis=1)
    valid = np.ones(v.size, bool) if valid is None else valid
    return SimpleNamespace(
        speed=v * KPH, speed_kph=v, rms=np.where(valid[:, None], rms, np.nan), valid=valid
    )


def test_constant_and_linear_rms_integrate_exactly():
    # RMS front 100 N; rear 10 + 2 v N (v in km/h). Window 62-217 km/h (ends off the grid).
    resp = _fake_response(lambda v: np.full_like(v, 100.0), lambda v: 10 + 2 * v)
    c = ar.Circuit("made up", v_min=62 * KPH, v_max=217 * KPH)
    res = ar.rhpi(resp, [c])
    front = 100.0 * (217 - 62)  # N * km/h
    rear = 10 * (217 - 62) + (217**2 - 62**2)  # integral of 10 + 2v from 62 to 217
    np.testing.assert_allclose(res.index[0], [front, rear, (front + rear) / 2], rtol=1e-12)
    np.testing.assert_allclose(res.mean[0], res.index[0] / (217 - 62), rtol=1e-12)
    np.testing.assert_allclose(res.mean[0, 0], 100.0, rtol=1e-12)  # window mean of a constant
    # and the helper alone, with a window that ends on grid speeds
    np.testing.assert_allclose(
        window_integral(SPEEDS_KPH, resp.rms, 50.0, 100.0), [5000.0, 10 * 50 + 100**2 - 50**2]
    )


def test_trapezoid_on_a_curved_rms_by_hand():
    # RMS = v^2 on the 5 km/h grid, window 10-20 km/h: trapezoid 2.5*(100 + 225) + 2.5*(225+400)
    resp = _fake_response(lambda v: v**2, lambda v: v**2)
    res = ar.rhpi(resp, [ar.Circuit("c", 10 * KPH, 20 * KPH)])
    assert res.index[0, 0] == pytest.approx(2.5 * (100 + 225) + 2.5 * (225 + 400), rel=1e-12)


@pytest.mark.parametrize(("lo", "hi"), [(60, 255), (0, 251), (-1, 100)])
def test_window_outside_the_speed_grid_raises(lo, hi):
    resp = _fake_response(lambda v: v, lambda v: v)
    if lo < 0:
        with pytest.raises(ValueError):  # not even a circuit
            ar.Circuit("bad", lo * KPH, hi * KPH)
        return
    with pytest.raises(WindowError, match="outside"):
        ar.rhpi(resp, [ar.Circuit("too fast", lo * KPH, hi * KPH)])


def test_window_over_an_invalid_speed_raises():
    valid = SPEEDS_KPH < 200
    resp = _fake_response(lambda v: v, lambda v: v, valid=valid)
    ar.rhpi(resp, [ar.Circuit("ok", 50 * KPH, 195 * KPH)])
    with pytest.raises(WindowError, match="200"):
        ar.rhpi(resp, [ar.Circuit("into the unstable range", 50 * KPH, 203 * KPH)])


def test_seed_circuits_are_table_1():
    circuits = ar.seed_circuits()
    assert len(circuits) == len(SEED_TABLE_1)
    for c, (name, aero, rough, turns, vmin, vmed, vmax, apex) in zip(
        circuits, SEED_TABLE_1, strict=True
    ):
        assert c.name == name
        assert c.aero_configuration == aero
        assert c.roughness == rough
        assert c.turns == turns
        for got, want in ((c.v_min, vmin), (c.v_median, vmed), (c.v_max, vmax)):
            assert got / KPH == pytest.approx(want, rel=1e-12)
        assert c.v_apex_min_avg / KPH == pytest.approx(apex, rel=1e-12)


@pytest.fixture(scope="module")
def seed_analysis(example_car):
    return ar.analyze(example_car, ar.seed_circuits())


def test_analyze_extends_the_sweep_to_cover_245_kph(seed_analysis):
    v = seed_analysis.sweep.speed_kph
    assert v[0] == 0 and v[-1] >= 245
    np.testing.assert_allclose(np.diff(v), 5.0)
    res = seed_analysis.rhpi
    assert len(res.circuits) == 6
    assert np.all(np.isfinite(res.index)) and np.all(res.index > 0)
    # window mean = integral / width for every circuit and column
    widths = np.array([row[6] - row[4] for row in SEED_TABLE_1], dtype=float)
    np.testing.assert_allclose(res.mean, res.index / widths[:, None], rtol=1e-12)
    np.testing.assert_allclose(res.index[:, 2], res.index[:, :2].mean(axis=1), rtol=1e-12)


def test_rhpi_of_the_analysis_is_the_trapezoid_of_its_rms(seed_analysis):
    """Second route: numpy's trapezoid over the window on the RMS interpolated at its ends."""
    resp = seed_analysis.response
    v, rms = resp.speed_kph, resp.rms
    for i, c in enumerate(seed_analysis.rhpi.circuits):
        lo, hi = c.v_min / KPH, c.v_max / KPH
        grid = np.unique(np.concatenate([[lo, hi], v[(v > lo) & (v < hi)]]))
        for j in range(2):
            want = np.trapezoid(np.interp(grid, v, rms[:, j]), grid)
            assert seed_analysis.rhpi.index[i, j] == pytest.approx(want, rel=1e-12)


def test_skip_policy_indexes_the_valid_windows_and_lists_the_rest():
    valid = SPEEDS_KPH < 200
    resp = _fake_response(lambda v: np.full_like(v, 100.0), lambda v: np.full_like(v, 50.0), valid)
    ok = ar.Circuit("ok", 50 * KPH, 150 * KPH)
    hot = ar.Circuit("hot", 50 * KPH, 203 * KPH)
    far = ar.Circuit("far", 50 * KPH, 260 * KPH)
    res = ar.rhpi(resp, [hot, ok, far], on_invalid="skip")
    assert res.circuits == (ok,)
    # constant RMS: the integral is RMS * width, 100 N * 100 km/h and 50 N * 100 km/h
    np.testing.assert_allclose(res.index[0], [10_000.0, 5_000.0, 7_500.0], rtol=1e-12)
    assert [c for c, _ in res.skipped] == [hot, far]
    assert "at 200 km/h inside" in res.skipped[0][1] and "205 km/h" in res.skipped[0][1]
    assert "outside" in res.skipped[1][1]
    assert list(res.as_dict()) == ["ok"]  # the JSON of the indexed circuits is unchanged
    empty = ar.rhpi(resp, [far], on_invalid="skip")
    assert empty.index.shape == (0, 3) and len(empty.skipped) == 1
    with pytest.raises(WindowError, match="hot"):
        ar.rhpi(resp, [ok, hot])  # the default raises
    with pytest.raises(ValueError, match="on_invalid"):
        ar.rhpi(resp, [ok], on_invalid="clip")
