"""The F3 example car reproduces the seed's published quasi-static behaviour.

Targets: seed section 3.1 (text around Figs. 5-6) as restated in MODEL.md section 9: bump-stop
gaps 3 mm front, 6 mm rear; contact near 130 km/h front and 160 km/h rear; at 230 km/h a front
ride-height drop of about 19 mm, about half of it in the tyre, a rear drop of about 32 mm, 37.5 %
of it in the tyre; Cz falling above about 150 km/h. The tolerances are the brief's.
"""

import numpy as np
import pytest

import aeroride as ar
from conftest import KPH


def _at(sweep, v_kph):
    i = int(np.flatnonzero(np.isclose(sweep.speed_kph, v_kph))[0])
    return i


def test_bump_stop_gaps_are_the_seeds(example_car):
    assert example_car.front.springs[0].bump_stop_gap == pytest.approx(0.003)
    assert example_car.rear.springs[0].bump_stop_gap == pytest.approx(0.006)


def test_front_bump_stop_contact_near_130_kph(example_sweep):
    v = example_sweep.bump_stop_contact_speed[0]
    assert v is not None and v / KPH == pytest.approx(130, abs=10)


def test_rear_bump_stop_contact_near_160_kph(example_sweep):
    v = example_sweep.bump_stop_contact_speed[1]
    assert v is not None and v / KPH == pytest.approx(160, abs=10)


def test_front_drop_at_230_kph(example_sweep):
    i = _at(example_sweep, 230)
    assert example_sweep.ride_height_drop[i, 0] * 1e3 == pytest.approx(19, abs=1.5)


def test_front_tyre_share_at_230_kph(example_sweep):
    i = _at(example_sweep, 230)
    assert example_sweep.tyre_share[i, 0] == pytest.approx(0.50, abs=0.05)


def test_rear_drop_at_230_kph(example_sweep):
    i = _at(example_sweep, 230)
    assert example_sweep.ride_height_drop[i, 1] * 1e3 == pytest.approx(32, abs=2)


def test_rear_tyre_share_at_230_kph(example_sweep):
    i = _at(example_sweep, 230)
    assert example_sweep.tyre_share[i, 1] == pytest.approx(0.375, abs=0.05)


def test_cz_peaks_between_130_and_170_kph_and_falls_by_230(example_sweep):
    cz = example_sweep.cz
    k = int(np.argmax(cz))
    assert 130 <= example_sweep.speed_kph[k] <= 170
    assert cz[_at(example_sweep, 230)] < cz[k]


def test_every_mode_stable_from_0_to_250_kph(example_car):
    sw = ar.sweep(example_car, np.arange(0, 251, 5) * KPH)
    md = ar.modes(ar.linearise(sw))
    assert not md.unstable.any(), md.unstable_kph
    assert np.all(md.eigenvalues.real < 0)
