"""Setup studies: variations of car-file keys, designs, the evaluation and its paths.

Reference values come from outside the study code: the example car file's own values with the
arithmetic done by hand, closed forms of the aero balance (CzF = Cz - Cm with the pitch moment
about the ground under the front axle, docs/conventions.md), and the single analysis of a car
loaded from an edited TOML text (``aeroride.analyze``).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import re
from pathlib import Path

import numpy as np
import pytest

import aeroride as ar
from aeroride import errors
from aeroride.cli.main import main
from aeroride.core import study as st
from aeroride.core.stability import combined_index, stability_index
from aeroride.io.carfile import car_from_dict, loads_car
from aeroride.io.outputs import MANIFEST
from aeroride.io.units import CarFileError
from aeroride.io.variations import (
    BALANCE_SHIFT,
    Setup,
    apply_variations,
    build_car,
    factorial_setups,
    latin_hypercube_setups,
    parse_range,
    seed_preset,
    vary,
)

MM = 1e-3
N_PER_MM = 1e3


# the pre-retune example car, frozen (tests/data/golden): the values these tests were written on
GOLDEN_CAR = Path(__file__).resolve().parents[1] / "data" / "golden" / "f3.toml"


@pytest.fixture(scope="module")
def car():
    return ar.load_car(GOLDEN_CAR)


@pytest.fixture(scope="module")
def circuits():
    return ar.seed_circuits()


@pytest.fixture(scope="module")
def seed_study(car, circuits):
    setups = seed_preset(car)
    res = st.run_study(
        setups,
        functools.partial(build_car, car),
        circuits,
        names=[s.name for s in setups],
        groups=[s.group for s in setups],
    )
    return setups, res


# --------------------------------------------------------------------------------------------
# Variations, checked by hand against the values of aeroride/data/f3.toml


def test_relative_variations_by_hand(car):
    # f3.toml: front spring_rate = "290 N/mm", rear = "470 N/mm"
    up = build_car(car, [vary("front.spring_rate", "+10 %")])
    assert up.front.springs[0].rate == pytest.approx(319.0 * N_PER_MM, rel=1e-12)
    down = build_car(car, [vary("rear.spring_rate", "-5%")])
    assert down.rear.springs[0].rate == pytest.approx(446.5 * N_PER_MM, rel=1e-12)
    both = build_car(car, [vary("*.spring_rate", "x1.2")])
    assert both.front.springs[0].rate == pytest.approx(348.0 * N_PER_MM, rel=1e-12)
    assert both.rear.springs[0].rate == pytest.approx(564.0 * N_PER_MM, rel=1e-12)
    # a list scales entry by entry: front bump-stop force [0, 57, 228, 570, 1064] N
    stiff = build_car(car, [vary("front.bump_stop.force", "+20 %")])
    np.testing.assert_allclose(
        stiff.front.springs[0].bump_stop.force, [0, 68.4, 273.6, 684, 1276.8]
    )


def test_additive_and_set_variations_by_hand(car):
    # rear bump_stop_gap = "6 mm", front static_ride_height = "25 mm", balance c0 = 0.41
    gap = build_car(car, [vary("rear.bump_stop_gap", "+1 mm")])
    assert gap.rear.springs[0].bump_stop_gap == pytest.approx(7.0 * MM)
    low = build_car(car, [vary("front.static_ride_height", "-1.5 mm")])
    assert low.front.static_ride_height == pytest.approx(23.5 * MM)
    bal = build_car(car, [vary("aero.balance.c0", "+0.02")])
    assert bal.aero.balance.c0 == pytest.approx(0.43)
    inch = build_car(car, [vary("rear.bump_stop_gap", "0.25 in")])  # 6.35 mm
    assert inch.rear.springs[0].bump_stop_gap == pytest.approx(6.35 * MM)
    neg = build_car(car, [vary("aero.downforce.f", "=-0.010 /mm")])
    assert neg.aero.downforce.f == pytest.approx(-10.0)  # [1/m]
    one = build_car(car, [vary("front.bump_stop.force[3]", "600 N")])
    assert one.front.springs[0].bump_stop.force[3] == 600.0
    mr = build_car(car, [vary("front.motion_ratio", "+0.05")])
    assert mr.front.springs[0].motion_ratio == pytest.approx(0.80)


def test_variation_never_mutates(car):
    doc_before = json.dumps(car.meta["document"], sort_keys=True)
    new = build_car(car, [vary("front.spring_rate", "+10 %"), vary(BALANCE_SHIFT, "+0.02")])
    assert new is not car
    assert json.dumps(car.meta["document"], sort_keys=True) == doc_before
    assert car.front.springs[0].rate == pytest.approx(290.0 * N_PER_MM)
    out = apply_variations(car.meta["document"], [vary("rear.bump_stop_gap", "9 mm")])
    assert out["rear"]["bump_stop_gap"] == "9 mm"
    assert car.meta["document"]["rear"]["bump_stop_gap"] == "6 mm"


def _pitch_moment_doc(car, sign: str) -> dict:
    """The example car with its aero balance rewritten as a pitch-moment polynomial.

    Cm (nose-up) = CzR = (1 - balance) * Cz, approximated here by a made-up polynomial: the
    test only needs *some* Cm map to shift.
    """
    doc = json.loads(json.dumps(car.meta["document"]))
    del doc["aero"]["balance"]
    s = 1.0 if sign == "nose-up" else -1.0
    doc["aero"]["pitch_moment"] = {
        "c0": s * 2.1,
        "f": f"{s * 0.004} /mm",
        "r": f"{s * -0.006} /mm",
        "rr": f"{s * -1e-4} /mm^2",
    }
    doc["aero"]["pitch_moment_sign"] = sign
    return doc


@pytest.mark.parametrize("sign", ["nose-up", "nose-down"])
def test_balance_shift_with_pitch_moment_keeps_total(car, sign):
    base = car_from_dict(_pitch_moment_doc(car, sign), "pm.toml")
    moved = build_car(base, [vary(BALANCE_SHIFT, "+0.02")])
    hf = np.array([0.015, 0.025, 0.030])
    hr = np.array([0.030, 0.050, 0.060])
    f0, r0, _, _ = base.aero.axle_coefficients(hf, hr)
    f1, r1, _, _ = moved.aero.axle_coefficients(hf, hr)
    cz = f0 + r0
    np.testing.assert_allclose(f1 + r1, cz, rtol=1e-12)  # constant total downforce
    np.testing.assert_allclose(f1 / cz - f0 / cz, 0.02, rtol=1e-9)  # balance +0.02 everywhere


def test_balance_shift_with_balance_polynomial(car):
    moved = build_car(car, [vary(BALANCE_SHIFT, "-0.03")])
    assert moved.aero.balance.c0 == pytest.approx(0.38)
    assert moved.aero.downforce == car.aero.downforce


@pytest.mark.parametrize(
    ("key", "value", "bad_key", "words"),
    [
        ("rear.bump_stop_gp", "8 mm", "rear.bump_stop_gp", "did you mean 'bump_stop_gap'"),
        ("aero.balanc.c0", "+0.1", "aero.balanc", "did you mean 'balance'"),
        ("rear.bump_stop_gap", "8 N", "rear.bump_stop_gap", "expected a length"),
        ("rear.bump_stop_gap", "8 blorps", "rear.bump_stop_gap", 'cannot read the unit "blorps"'),
        ("front.spring_rate", "+10", "front.spring_rate", "has a unit"),
        ("front.spring_rate", "+1 mm", "front.spring_rate", "differ in dimension"),
        ("rear.bump_stop_gap", "10 %", "rear.bump_stop_gap", "needs its sign"),
        ("front.bump_stop.force", "+1 N", "front.bump_stop.force", "is a list"),
        ("front.spring_rate.x", "1", "front.spring_rate", "not a table"),
        ("chassis.gravity", "+1 m/s^2", "chassis.gravity", "not given in the car file"),
        ("aero.balance.c0", "+0.7", "aero.balance.c0", "between 0 and 1"),
        ("front.motion_ratio", "0.8 mm", "front.motion_ratio", "bare number"),
    ],
)
def test_bad_variations_name_the_key(car, key, value, bad_key, words):
    with pytest.raises(CarFileError) as info:
        build_car(car, [vary(key, value)])
    assert info.value.key == bad_key
    assert words in str(info.value)


# --------------------------------------------------------------------------------------------
# Designs


def test_designs():
    assert st.one_at_a_time({"a": [1, 2], "b": [3]}) == [{}, {"a": 1}, {"a": 2}, {"b": 3}]
    ff = st.full_factorial({"a": [1, 2], "b": [3, 4, 5]})
    assert len(ff) == 6 and ff[0] == {"a": 1, "b": 3} and ff[-1] == {"a": 2, "b": 5}
    n = 20
    lhs = st.latin_hypercube({"x": (4.0, 8.0), "y": (-1.0, 1.0)}, n, seed=3)
    assert lhs == st.latin_hypercube({"x": (4.0, 8.0), "y": (-1.0, 1.0)}, n, seed=3)
    for key, (lo, hi) in {"x": (4.0, 8.0), "y": (-1.0, 1.0)}.items():
        v = np.array([p[key] for p in lhs])
        strata = np.floor((v - lo) / (hi - lo) * n).astype(int)
        assert sorted(strata) == list(range(n))  # one sample in each of n strata
    with pytest.raises(st.StudyError):
        st.latin_hypercube({"x": (2.0, 1.0)}, 4)


def test_design_setups_build(car):
    fac = factorial_setups(
        {"rear.bump_stop_gap": ["5 mm", "7 mm"], "front.spring_rate": ["-10 %", "+10 %"]}
    )
    assert [s.name for s in fac][:2] == ["baseline", "factorial 1"] and len(fac) == 5
    last = build_car(car, fac[-1])
    assert last.rear.springs[0].bump_stop_gap == pytest.approx(7 * MM)
    assert last.front.springs[0].rate == pytest.approx(319 * N_PER_MM)
    assert parse_range("front.spring_rate", "-20%:+20%") == ("scale", 0.8, 1.2, "")
    kind, lo, hi, unit = parse_range("rear.bump_stop_gap", "4 mm:0.8 cm")
    assert (kind, lo, unit) == ("set", 4.0, "mm") and hi == pytest.approx(8.0)
    lhs = latin_hypercube_setups(
        {"rear.bump_stop_gap": "4 mm:8 mm", "front.spring_rate": "-20%:+20%"}, 5
    )
    for s in lhs[1:]:
        c = build_car(car, s)
        assert 4 * MM <= c.rear.springs[0].bump_stop_gap <= 8 * MM
        assert c.rear.springs[0].bump_stop_gap == pytest.approx(
            s.levels["rear.bump_stop_gap"] * MM, rel=1e-5
        )
        assert c.front.springs[0].rate == pytest.approx(
            290e3 * s.levels["front.spring_rate"], rel=1e-5
        )


def test_seed_preset(car):
    setups = seed_preset(car, {"ride_height": "3 mm", "spring_rate": 10})
    names = [s.name for s in setups]
    assert names[0] == "baseline" and len(setups) == 13
    assert "front ride height +3 mm" in names and "stiff suspension +10 %" in names
    stiff = build_car(car, setups[names.index("stiff suspension +10 %")])
    assert stiff.front.springs[0].rate == pytest.approx(319 * N_PER_MM)
    assert stiff.rear.springs[0].rate == pytest.approx(517 * N_PER_MM)


# --------------------------------------------------------------------------------------------
# The study equals single analyses of edited car files


def _edited(text: str, old: str, new: str) -> str:
    assert text.count(old) == 1, old
    return text.replace(old, new)


def test_one_at_a_time_equals_single_analyses(seed_study, circuits):
    _, res = seed_study
    text = GOLDEN_CAR.read_text()
    edits = {
        "baseline": [],
        "front ride height +2 mm": [
            ('static_ride_height = "25 mm"', 'static_ride_height = "27 mm"')
        ],
        "rear bump-stop gap -1 mm": [('bump_stop_gap = "6 mm"', 'bump_stop_gap = "5 mm"')],
        "aero balance +0.02 (forward)": [("balance = { c0 = 0.41,", "balance = { c0 = 0.43,")],
        "soft suspension -20 %": [
            ('spring_rate = "290 N/mm"', 'spring_rate = "232 N/mm"'),
            ('spring_rate = "470 N/mm"', 'spring_rate = "376 N/mm"'),
        ],
    }
    for name, changes in edits.items():
        t = text
        for old, new in changes:
            t = _edited(t, old, new)
        ref = ar.analyze(loads_car(t), circuits)
        i = res.names.index(name)
        assert res.errors[i] == ""
        assert res.frequency_points[i] == ref.response.freq.size
        np.testing.assert_allclose(res.rms[i], ref.response.rms, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(res.index[i], ref.rhpi.index, rtol=1e-9)
        np.testing.assert_allclose(res.mean[i], ref.rhpi.mean, rtol=1e-9)
        np.testing.assert_allclose(res.cz[i], ref.sweep.cz, rtol=1e-12)
        np.testing.assert_allclose(res.axle_rate[i], ref.sweep.axle_rate, rtol=1e-12)
        # the dynamic ride height and its warnings are analyze()'s (docs/ride-height.md)
        np.testing.assert_allclose(res.ride_height_rms[i], ref.ride_height_rms, rtol=1e-12)
        np.testing.assert_allclose(
            res.ground_contact_probability[i], ref.ground_contact_probability, rtol=1e-12
        )
        assert set(ref.ride_height.warnings) <= set(res.warnings[i])
        for j, circ in enumerate(circuits):  # the stability index of analyze()'s modes
            want = stability_index(ref.modes, circ)
            assert res.stability[i, j] == pytest.approx(want.index, rel=1e-12)
            assert res.zeta_worst[i, j] == pytest.approx(want.zeta_worst, rel=1e-12)
            assert res.margin[i, j] == pytest.approx(want.margin, rel=1e-12)


def test_combined_index_and_its_ranking(seed_study):
    # J = 0.7 RHPI / RHPI_baseline + 0.3 (1 - S), per circuit, with combined_index's scalar form
    _, res = seed_study
    j = res.combined
    for s in (0, 3, res.size - 1):
        for c in range(len(res.circuits)):
            want = combined_index(res.index[s, c, 2], res.index[0, c, 2], res.stability[s, c])
            assert j[s, c] == pytest.approx(want, rel=1e-12)
    np.testing.assert_allclose(j[0], 0.7 + 0.3 * (1 - res.stability[0]), rtol=1e-12)
    df = res.to_dataframe()  # one row per setup and circuit, setup-major
    np.testing.assert_allclose(df["combined"], j.ravel(), rtol=1e-12)
    np.testing.assert_allclose(df["stability"], res.stability.ravel(), rtol=1e-12)
    rank = res.rank_combined()
    for c, circ in enumerate(res.circuits):
        assert rank[np.argmin(j[:, c]), c] == 1
        assert res.best_combined()[circ.name] == res.names[int(np.argmin(j[:, c]))]


def test_changes_and_ranking(seed_study):
    _, res = seed_study
    assert np.all(res.change[res.baseline] == 0)
    np.testing.assert_allclose(
        res.change_pct, 100 * (res.index - res.index[0]) / res.index[0], rtol=1e-12
    )
    rank = res.rank()
    for c in range(len(res.circuits)):
        assert sorted(rank[:, c]) == list(range(1, res.size + 1))
        order = np.argsort(res.index[:, c, 2])
        assert rank[order[0], c] == 1
    # seed section 5: a softer suspension lowers the RHPI, a stiffer one raises it
    soft, stiff = (
        res.names.index("soft suspension -20 %"),
        res.names.index("stiff suspension +20 %"),
    )
    assert np.all(res.change[soft, :, 2] < 0) and np.all(res.change[stiff, :, 2] > 0)


def test_failed_setups_are_recorded(car, circuits):
    setups = [Setup("baseline"), Setup("bad", (vary("aero.balance.c0", "+0.9"),))]
    res = st.run_study(setups, functools.partial(build_car, car), circuits[:1], keep_sweep=False)
    assert res.errors[0] == "" and "between 0 and 1" in res.errors[1]
    assert np.all(np.isnan(res.index[1])) and np.isfinite(res.index[0]).all()
    assert np.isnan(res.rank()[1, 0]) and res.rank()[0, 0] == 1 and res.cz is None


def _made_up_study(avg):
    """A StudyResult with the given average RHPI per setup (one circuit), NaN = no result."""
    avg = np.asarray(avg, dtype=float)
    n = avg.size
    index = avg[:, None, None] * np.ones((1, 1, 3))
    return st.StudyResult(
        names=tuple(f"s{i}" for i in range(n)),
        labels=("",) * n,
        groups=("",) * n,
        circuits=(ar.Circuit("c", 10.0, 50.0),),
        speed=np.array([0.0, 10.0]),
        rms=np.zeros((n, 2, 2)),
        index=index,
        mean=index / 40.0,
        frequency_points=np.full(n, 2049),
        errors=("",) * n,
        warnings=((),) * n,
        time_weighted=index / 40.0,
        stability=np.where(np.isfinite(avg), 0.5, np.nan)[:, None],
        onset=np.full(n, np.nan),
    )


def test_ties_share_a_rank_and_a_setup_without_a_value_has_none(capsys):
    """Competition ranking ("1, 1, 3"): three equal setups (to 1e-12 relative, as three
    identical car files give) share rank 1, the next ranks 4; a NaN gets no rank."""
    from aeroride.cli import _common as c
    from aeroride.cli.study import print_study
    from aeroride.io.study_export import study_dict, study_rows
    from aeroride.report.study import _table

    res = _made_up_study([500e3, 500e3 * (1 + 1e-12), 500e3, np.nan, 400e3, 600e3])
    np.testing.assert_array_equal(res.rank()[:, 0], [2, 2, 2, np.nan, 1, 5])
    res = _made_up_study([500e3, 500e3, 500e3, np.nan])
    np.testing.assert_array_equal(res.rank(weighted=True)[:, 0], [1, 1, 1, np.nan])
    assert res.leaders() == {"c": ["s0", "s1", "s2"]} and res.best() == {"c": "s0"}
    header, rows = study_rows(res)
    k = header.index("rank")
    assert [r[k] for r in rows] == [1, 1, 1, ""]
    ranks = [d["rhpi"]["c"]["rank"] for d in study_dict(res)["setups"]]
    assert ranks == [1, 1, 1, None]
    html = _table(res)
    assert html.count("+0.00 % (1)") == 3 and "- (-)" in html and "nan" not in html
    print_study(c.console(), res, type("Car", (), {"name": "car"})())
    out = capsys.readouterr().out
    assert out.count("+0.00 (1)") == 3 and "- (-)" in out and "nan" not in out
    assert "c: s0 = s1 = s2 (tied)" in out
    print_study(c.console(), _made_up_study([1.0] * 5), type("Car", (), {"name": "car"})())
    assert "c: s0 = s1 = s2 and 2 more, tied" in capsys.readouterr().out
    # no onset of instability up to the last analysed speed (10 m/s): said so, not just "none"
    assert out.count("none up to 36 km/h") == 4


# --------------------------------------------------------------------------------------------
# In-process, process pool and Dask give identical results


def _small_study(car):
    setups = [
        Setup("baseline"),
        Setup("gap", (vary("rear.bump_stop_gap", "+1 mm"),)),
        Setup("soft", (vary("*.spring_rate", "-10 %"),)),
        Setup("bal", (vary(BALANCE_SHIFT, "-0.02"),)),
        Setup("bad", (vary("rear.bump_stop_gap", "=-1 mm"),)),
    ]
    return setups, functools.partial(build_car, car)


def _assert_identical(a, b):
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert np.array_equal(x, y, equal_nan=True), f.name
        else:
            assert x == y, f.name


def test_process_pool_identical(car, circuits):
    setups, make = _small_study(car)
    ref = st.run_study(setups, make, circuits, block=3)
    pool = st.run_study(setups, make, circuits, workers=2, chunk_size=2)
    _assert_identical(ref, pool)
    assert ref.errors[-1] and not any(ref.errors[:-1])


def test_dask_identical_for_three_studies_on_one_client(car, circuits):
    # a client runs study after study: the scattered car and circuits of one study get keys of
    # their own, so the next study does not lose them while the scheduler releases the first's
    distributed = pytest.importorskip("dask.distributed")
    setups, make = _small_study(car)
    ref = st.run_study(setups, make, circuits)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        for chunk_size in (2, None, 1):
            got = st.run_study(setups, make, circuits, scheduler=client, chunk_size=chunk_size)
            _assert_identical(ref, got)


def test_progress_callback(car, circuits):
    setups, make = _small_study(car)
    seen = []
    st.run_study(
        setups[:3], make, circuits[:1], chunk_size=1, progress=lambda d, t: seen.append((d, t))
    )
    assert seen == [(1, 3), (2, 3), (3, 3)]


# --------------------------------------------------------------------------------------------
# Command line


@pytest.mark.slow(4)
def test_cli_seed_preset_writes_everything(tmp_path, capsys):
    out = tmp_path / "study"
    argv = ["study", "--preset", "seed", "--out", str(out), "--circuit", "1", "--circuit", "5"]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "soft suspension -20 %" in text and "Best per circuit" in text
    for name in (
        "study.csv",
        "study_rms.csv",
        "study.json",
        "study.html",
        "fig11_rms.png",
        "fig12_aero.png",
        "fig13_stiffness.png",
        "fig14_rhpi.png",
        "tornado.png",
    ):
        assert (out / name).stat().st_size > 0, name
    data = json.loads((out / "study.json").read_text())
    assert len(data["setups"]) == 13 and set(data["circuits"]) == {"circuit 1", "circuit 5"}
    assert data["setups"][0]["rhpi"]["circuit 1"]["change_pct"]["average"] == 0.0
    rows = (out / "study.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 13 * 2
    page = (out / "study.html").read_text()
    assert page.count("data:image/png;base64,") == 6  # five seed figures and stability
    assert 'id="stability"' in page and "S / J (rank)" in page
    assert (out / "stability.png").stat().st_size > 0
    entry = data["setups"][1]["rhpi"]["circuit 5"]
    assert set(entry["stability"]) == {
        "index",
        "zeta_weighted",
        "zeta_worst",
        "onset_kph",
        "margin",
    }
    assert entry["combined"] == pytest.approx(
        0.7 * entry["rhpi"]["average"] / data["setups"][0]["rhpi"]["circuit 5"]["rhpi"]["average"]
        + 0.3 * (1 - entry["stability"]["index"]),
        rel=1e-9,
    )
    assert "stability_index" in rows[0] and "Aero-stability index S" in text
    assert not re.search(r"""(src|href)=["']?(https?:|//)""", page)  # self-contained
    # a rerun without figures drops the old figures and the page, and keeps the user's files
    (out / "keep.md").write_text("mine")
    assert main([*argv, "--no-figures"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted([MANIFEST, "keep.md", "study.csv", "study.json", "study_rms.csv"])


def test_cli_vary_lhs_and_errors(tmp_path, capsys):
    rc = main(
        [
            "study",
            "--vary",
            "rear.bump_stop_gap=8 mm",
            "--vary",
            "front.spring_rate=+10 %,rear.spring_rate=+10 %",
            "--lhs",
            "2",
            "--range",
            "rear.bump_stop_gap=4 mm:8 mm",
            "--circuit",
            "2",
            "--out",
            str(tmp_path),
            "--no-figures",
        ]
    )
    assert rc == 0
    data = json.loads((tmp_path / "study.json").read_text())
    assert [s["name"] for s in data["setups"]][:3] == [
        "baseline",
        "rear.bump_stop_gap 8 mm",
        "front.spring_rate +10 %; rear.spring_rate +10 %",
    ]
    assert len(data["setups"]) == 5 and not (tmp_path / "study.html").exists()
    capsys.readouterr()
    assert main(["study", "--vary", "rear.bump_stop_gp=8 mm"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "rear.bump_stop_gp" in err and "did you mean 'bump_stop_gap'" in err
    assert main(["study", "--vary", "rear.bump_stop_gap=8 N"]) == 1
    assert "rear.bump_stop_gap: expected a length" in capsys.readouterr().err


def test_cli_ground_contact_in_table_json_and_csv(tmp_path, capsys):
    # the frozen car at 0 mm clearance reaches the ground on the default road above ~75 km/h
    # (analyze's warning); with the plank 5 mm lower it reaches it more often at every speed
    args = ["study", str(GOLDEN_CAR), "--vary", "chassis.ground_clearance=5 mm"]
    args += ["--circuit", "slow=40-120"]
    args += ["--speeds", "0:200:100", "--out", str(tmp_path), "--no-figures"]
    assert main(args) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "Ground contact above 1% at some speed on the analysis road: 2 of 2 setups" in text
    assert "front ground-contact probability above 1%" in text  # the baseline's warning
    data = json.loads((tmp_path / "study.json").read_text())
    base, low = data["setups"]
    ref = ar.analyze(ar.load_car(GOLDEN_CAR), speeds=np.array([0.0, 100.0, 200.0]) / 3.6)
    np.testing.assert_allclose(base["ride_height_rms_mm"]["rear"], 1e3 * ref.ride_height_rms[:, 1])
    np.testing.assert_allclose(
        base["ground_contact_probability"]["front"], ref.ground_contact_probability[:, 0]
    )
    for ax in ("front", "rear"):
        p, p0 = (x["ground_contact_probability"][ax][1:] for x in (low, base))
        assert all(a > b for a, b in zip(p, p0, strict=True))
    header = (tmp_path / "study_rms.csv").read_text().splitlines()[0].split(",")
    assert header[-4:] == [
        "ride_height_rms_front_mm",
        "ride_height_rms_rear_mm",
        "ground_contact_probability_front",
        "ground_contact_probability_rear",
    ]


def test_cli_compare_car_files(tmp_path, capsys):
    text = GOLDEN_CAR.read_text()
    other = tmp_path / "soft.toml"
    other.write_text(_edited(text, 'spring_rate = "290 N/mm"', 'spring_rate = "250 N/mm"'))
    out = tmp_path / "cmp"
    args = ["study", str(GOLDEN_CAR), "--compare", str(other), "--circuit", "3"]
    args += ["--out", str(out), "--no-figures"]
    assert main(args) == 0
    data = json.loads((out / "study.json").read_text())
    assert [s["variations"] for s in data["setups"]][1].endswith("soft.toml")
    # a softer front spring: lower front RHPI (as the seed preset's soft setup)
    ch = data["setups"][1]["rhpi"]["circuit 3"]["change"]["front"]
    assert ch < 0


def test_sensitivity_recovers_a_linear_response():
    """A made-up study whose RHPI change is exactly linear in two levels: the regression
    returns the half-range effects (3 % and -1.5 %) with R^2 = 1."""
    rng = np.random.default_rng(0)
    n = 12
    x1, x2 = rng.uniform(4.0, 8.0, n), rng.uniform(0.8, 1.2, n)
    x1[[0, 1]], x2[[0, 1]] = (4.0, 8.0), (0.8, 1.2)  # the sampled range is the full range
    z1, z2 = (x1 - 6.0) / 2.0, (x2 - 1.0) / 0.2
    base = 500e3
    pct = 0.4 + 3.0 * z1 - 1.5 * z2
    index = np.concatenate([[base], base * (1 + pct / 100)])[:, None, None] * np.ones((1, 1, 3))
    res = st.StudyResult(
        names=tuple(f"s{i}" for i in range(n + 1)),
        labels=("",) * (n + 1),
        groups=("",) * (n + 1),
        circuits=(ar.Circuit("c", 10.0, 50.0),),
        speed=np.array([0.0, 10.0]),
        rms=np.zeros((n + 1, 2, 2)),
        index=index,
        mean=index / 40.0,
        frequency_points=np.full(n + 1, 2049),
        errors=("",) * (n + 1),
        warnings=((),) * (n + 1),
        levels={"a": np.r_[np.nan, x1], "b": np.r_[np.nan, x2]},
    )
    effect, r2 = res.sensitivity()
    np.testing.assert_allclose(effect[:, 0], [3.0, -1.5], rtol=1e-9)
    assert r2[0] == pytest.approx(1.0)


# --------------------------------------------------------------------------------------------
# Bounded designs, one public API, the parallel module


def test_designs_are_bounded_before_they_are_built():
    # 10 keys of 10 levels: 10**10 combinations, refused from the level counts alone
    levels = {f"k{i}": range(10) for i in range(10)}
    with pytest.raises(errors.LimitError, match="10,000,000,000 setups"):
        st.full_factorial(levels)
    with pytest.raises(errors.LimitError, match=f"{st.MAX_SETUPS:,}"):
        st.latin_hypercube({"x": (0.0, 1.0)}, 10**9)
    with pytest.raises(errors.LimitError):
        st.run_study([object()] * (st.MAX_SETUPS + 1))
    assert len(st.full_factorial({"a": range(3), "b": range(4)}, limit=12)) == 12
    with pytest.raises(st.StudyError):
        st.latin_hypercube({"x": (0.0, 1.0)}, 2.5)


def test_evaluate_is_run_study_on_cars(car, circuits):
    cars = [car, build_car(car, [vary("rear.bump_stop_gap", "+1 mm")])]
    a = st.evaluate(cars, circuits[:2], keep_sweep=False)
    b = st.run_study(cars, circuits=circuits[:2], keep_sweep=False)
    np.testing.assert_array_equal(a.index, b.index)
    assert a.names == b.names == ("setup 0", "setup 1")


def test_a_window_without_valid_rms_is_nan_with_its_reason(car):
    # a made-up circuit beyond the analysed speeds: no RHPI, the reason kept per setup
    fast = ar.Circuit("fast", 100 / 3.6, 250 / 3.6)
    speeds = np.arange(0.0, 61.0, 5.0)  # [m/s] 0-216 km/h
    res = st.run_study([car], circuits=[ar.seed_circuits()[0], fast], speeds=speeds)
    assert np.isfinite(res.index[0, 0]).all() and np.isnan(res.index[0, 1]).all()
    assert res.errors[0] == "" and "outside the analysed speeds" in res.reason(0)
    assert res.best() == {"circuit 1": "setup 0"}  # circuit 1 (56-216 km/h) is inside 0-60 m/s


def test_parallel_is_a_leaf_and_maps_chunks_in_order():
    import ast
    from pathlib import Path

    import aeroride.parallel as par

    tree = ast.parse(Path(par.__file__).read_text())
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert {m for m in imported if m and m.startswith("aeroride")} == {"aeroride.errors"}
    got = {}
    par.map_chunks(sum, [(0, [1, 2]), (2, [3])], done=got.__setitem__)
    assert got == {0: 3, 2: 3}
    with pytest.raises(errors.InputError):
        par.map_chunks(sum, [], done=got.__setitem__, workers=0)
    with pytest.raises(errors.StudyError, match="tcp://"):
        par.map_chunks(sum, [], done=got.__setitem__, scheduler="foo")
    assert par.default_workers(1) == 1


def test_equivalent_linearisation_equals_single_analyses(car, circuits):
    """--linearisation reaches the per-setup evaluation: each setup's RHPI is that of
    ar.analyze(..., linearisation="equivalent") of the same car, and differs from the tangent
    one (the example car lifts its tyres, so the equivalent tyre model changes the RMS)."""
    cars = [car, dataclasses.replace(car, sprung_mass=car.sprung_mass + 20.0)]
    speeds = np.arange(0.0, 201.0, 25.0) / 3.6
    circ = circuits[:2]
    eq = st.run_study(cars, circuits=circ, speeds=speeds, linearisation="equivalent")
    tan = st.run_study(cars, circuits=circ, speeds=speeds)
    for i, one in enumerate(cars):
        ref = ar.analyze(one, (), speeds=speeds, linearisation="equivalent")
        assert eq.errors[i] == ""
        np.testing.assert_allclose(eq.rms[i], ref.response.rms, rtol=1e-9, atol=1e-9)
        assert not np.allclose(eq.rms[i], tan.rms[i], rtol=1e-3)
        np.testing.assert_allclose(eq.ride_height_rms[i], ref.ride_height_rms, rtol=1e-9)
    with pytest.raises(errors.StudyError, match="linearisation must be"):
        st.run_study(cars, circuits=circ, speeds=speeds, linearisation="secant")


@pytest.mark.parametrize("key", ["front.anti_roll_bar", "*.anti_roll_bar", "rear_left.spring_rate"])
def test_full_car_keys_are_refused_with_the_reason(car, key):
    # the pitch-plane half car has no roll: a bar varied there would change nothing, silently
    with pytest.raises(CarFileError, match=r"full-car key.*no roll"):
        build_car(car, [vary(key, "+10 %")])


def test_rng_seed_is_the_latin_hypercube_seed_and_seed_its_hidden_old_name(capsys):
    from aeroride.cli.main import build_parser

    parser = build_parser(["study"])
    assert parser.parse_args(["study", "--rng-seed", "5"]).seed == 5
    assert parser.parse_args(["study", "--seed", "6"]).seed == 6  # the old name still works
    assert parser.parse_args(["study"]).seed == 0
    with pytest.raises(SystemExit):
        parser.parse_args(["study", "--help"])
    shown = capsys.readouterr().out
    assert "--rng-seed N" in shown and "--seed" not in shown and "--preset {seed}" in shown
