"""Time-at-speed distributions from the seed's Table 1 statistics."""

from __future__ import annotations

import numpy as np
import pytest

from aeroride.core.speed_distribution import (
    SpeedDistribution,
    from_quantiles,
    from_table1,
    speed_bins,
)
from aeroride.errors import InputError
from aeroride.io.circuits import seed_circuits

KPH = 1 / 3.6


@pytest.mark.parametrize("circuit", seed_circuits(), ids=lambda c: c.name)
def test_table1_circuits_match_their_statistics(circuit):
    d = from_table1(circuit.v_min, circuit.v_median, circuit.v_max, name=circuit.name)
    assert d.time_share.sum() == pytest.approx(1.0, abs=1e-12)
    assert (d.time_share >= 0).all()
    # on the bin edges the cumulative share is that of the two uniform halves exactly
    lo, med, hi = circuit.v_min, circuit.v_median, circuit.v_max
    e = d.bin_edges
    exact = np.where(
        e <= med, 0.5 * (e - lo) / (med - lo), 0.5 + 0.5 * (e - med) / (hi - med)
    ).clip(0.0, 1.0)
    assert d.cdf(e) == pytest.approx(exact, abs=1e-12)
    assert e[0] <= lo < e[1] and e[-2] < hi <= e[-1]
    # the binned median lies within one 5 km/h bin of Table 1's
    assert d.quantile(0.5) == pytest.approx(med, abs=5 * KPH)


def test_split_uniform_shares_are_the_bin_overlaps():
    # 50 % uniform on [60, 100] km/h, 50 % on [100, 200] km/h; 20 km/h bins from 60:
    # bins 60-80 and 80-100 hold 25 % each, the five bins above 10 % each
    d = from_table1(60 * KPH, 100 * KPH, 200 * KPH, bin_edges=np.arange(60, 201, 20) * KPH)
    assert d.time_share == pytest.approx([0.25, 0.25, 0.1, 0.1, 0.1, 0.1, 0.1])
    # mean of the two uniform halves: 0.5 * 80 + 0.5 * 150 = 115 km/h
    assert d.mean == pytest.approx(115 * KPH)


def test_it_has_more_entropy_than_a_beta_with_the_same_median():
    # the maximum-entropy density under quantile constraints is piecewise uniform
    # (Cover & Thomas, Elements of Information Theory, ch. 12): any other density on
    # [v_min, v_max] with the same median has less differential entropy
    lo, med, hi = 56.0, 154.0, 216.0
    h_split = 0.5 * np.log(2 * (med - lo)) + 0.5 * np.log(2 * (hi - med))
    m = (med - lo) / (hi - lo)
    for a in (1.5, 2.0, 4.0):
        b = 1.0
        # beta(a, b) with its median at m, solved for b
        from scipy import optimize, stats  # here: the only test of this file that needs them

        b = optimize.brentq(lambda bb, a=a: stats.beta.median(a, bb) - m, 0.05, 100.0)
        h_beta = stats.beta(a, b, loc=lo, scale=hi - lo).entropy()
        assert h_beta < h_split


def test_more_quantiles_refine_the_shape():
    v = np.array([50, 90, 150, 220]) * KPH
    d = from_quantiles(v, [0.0, 0.2, 0.6, 1.0])
    assert d.cdf(v) == pytest.approx([0.0, 0.2, 0.6, 1.0])
    assert d.bin_edges[0] == pytest.approx(v[0]) and d.bin_edges[-1] == pytest.approx(v[-1])


def test_apex_speed_is_carried_not_used():
    a = from_table1(20.0, 40.0, 60.0)
    b = from_table1(20.0, 40.0, 60.0, v_apex_min_avg=30.0)
    assert b.v_apex_min_avg == 30.0
    assert a.time_share == pytest.approx(b.time_share)


def test_speed_bins_cover_the_range():
    e = speed_bins(216 * KPH, v_min=56 * KPH)
    assert e[0] == pytest.approx(55 * KPH) and e[-1] == pytest.approx(220 * KPH)
    assert np.diff(e) == pytest.approx(5 * KPH)


@pytest.mark.parametrize(
    ("args", "match"),
    [((50.0, 40.0, 60.0), "v_min < v_median < v_max"), ((20.0, 40.0, 40.0), "v_median")],
)
def test_bad_statistics_are_named(args, match):
    with pytest.raises(InputError, match=match):
        from_table1(*args, name="circuit 9")


def test_bad_shares_are_rejected():
    with pytest.raises(InputError, match="sum to 1"):
        SpeedDistribution(np.array([0.0, 1.0, 2.0]), np.array([0.5, 0.6]))
    with pytest.raises(InputError, match="do not cover"):
        from_quantiles([10.0, 20.0], [0.0, 1.0], bin_edges=[12.0, 20.0])


def test_quantile_skips_empty_bins():
    # 10 % of the time in 0-10 m/s, none in 10-40, 90 % in 40-50: the median is inside 40-50
    # (40 + (0.5 - 0.1) / 0.9 * 10), the lowest speed with time 0, the top 50
    d = SpeedDistribution(np.array([0.0, 10, 20, 30, 40, 50]), np.array([0.1, 0, 0, 0, 0.9]))
    assert d.quantile(0.5) == pytest.approx(40 + 0.4 / 0.9 * 10, rel=1e-12)
    assert d.quantile(0.1 + 1e-12) == pytest.approx(40.0, abs=1e-9)
    assert d.quantile(1.0) == 50.0
    lead = SpeedDistribution(np.array([0.0, 10, 20, 30]), np.array([0.0, 0.5, 0.5]))
    assert lead.quantile(0.0) == 10.0 and lead.quantile(0.25) == pytest.approx(15.0)
