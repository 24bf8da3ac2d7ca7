"""``aeroride optimise`` of a full-car file: the four-wheel car is optimised.

References from outside the optimiser:

- The best file is checked by a second route: loaded back with ``load_full_car`` and analysed
  by ``analyze_full`` directly, its car RHPI equals the reported objective.
- Symmetry: on a left/right symmetric car the axle load (left plus right) is the symmetric
  part of the response, which the roll motion (antisymmetric) does not enter in a linear model;
  so in the tangent linearisation an anti-roll bar changes the corner loads but not the axle
  RHPI, and every setup of a bar-only search has the same car RHPI.
- With identical left and right tracks (coherence 1) a symmetric full car moves in heave and
  pitch only and each axle is the half car's (two corners summed): the full car's optimum of a
  half-car key is the half car's, found through a different model (the seven-coordinate full
  car against the four-coordinate half car), and so are its platform limits: clearance and
  ground contact (the corners' ride heights), body damping, bump-stop contact speeds, and the
  stability index. With the default isotropic coherency the tracks
  differ and the two are not expected to agree.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from aeroride.cli.main import main
from aeroride.core.fullcar import analyze_full
from aeroride.core.optimise import Constraint, Problem, Variable, optimise
from aeroride.core.rhpi import Circuit
from aeroride.io.fullcar import (
    example_full_car_path,
    full_setup_builder,
    load_full_car,
    load_half_car,
)
from aeroride.io.variations import SetupBuilder

KPH = 1 / 3.6
FULL = str(example_full_car_path())
CIRCUIT = (Circuit("window", 100 * KPH, 220 * KPH),)
SPEEDS = np.arange(60.0, 235.0, 10.0) * KPH


def _run(tmp_path, *extra: str) -> int:
    return main(
        [
            "optimise",
            FULL,
            "--circuit",
            "window=100-220",
            "--speeds",
            "60:230:10",
            "--generations",
            "2",
            "--popsize",
            "3",
            "--no-figures",
            "--out",
            str(tmp_path / "out"),
            *extra,
        ]
    )


def test_bar_rate_optimise_writes_a_full_car_that_reproduces_its_rhpi(tmp_path):
    assert _run(tmp_path, "--vary", "front.anti_roll_bar=40 N/mm:80 N/mm") == 0
    out = tmp_path / "out"
    data = json.loads((out / "optimise.json").read_text())
    best = data["best"]
    bar = best["levels"]["front.anti_roll_bar"]
    assert 40.0 <= bar <= 80.0
    assert data["analysis"]["model"] == "full car"

    full = load_full_car(out / "best.toml")  # a valid full-car file
    # the level as its variation is written (6 significant digits, as every evaluated car is
    # built), [N/mm] -> [N/m]
    assert full.anti_roll_bar_front == pytest.approx(float(f"{bar:.6g}") * 1e3, rel=1e-12)
    assert full.anti_roll_bar_rear == pytest.approx(30e3, rel=1e-12)  # untouched
    speeds = np.array(data["analysis"]["speeds_kph"]) * KPH
    res = analyze_full(full, CIRCUIT, speeds=speeds)
    assert res.rhpi.car[0] == pytest.approx(best["objectives"]["rhpi"], rel=1e-9)
    assert np.asarray(res.rhpi.car_t)[0] == pytest.approx(best["objectives"]["rhpi_t"], rel=1e-9)

    # symmetry: the bar changes the corner loads, not the axle sums (tangent model)
    base = analyze_full(load_full_car(FULL), CIRCUIT, speeds=speeds)
    assert abs(bar - 60.0) > 1e-3  # the search moved away from the file's 60 N/mm
    assert not np.allclose(res.rhpi.corner, base.rhpi.corner, rtol=1e-6)
    rhpi = [e["objectives"]["rhpi"] for e in data["evaluations"]]
    assert np.allclose(rhpi, rhpi[0], rtol=1e-9, atol=0)


def _problem(make, *, full: bool) -> Problem:
    return Problem(
        make,
        (Variable("rear.bump_stop_gap", 3.0, 9.0, unit="mm"),),
        CIRCUIT,
        speeds=SPEEDS,
        full_car=full,
        coherence=1.0,
    )


def test_symmetric_full_car_on_coherent_tracks_has_the_half_cars_optimum():
    kinds = (("rear.bump_stop_gap", "set", "mm"),)
    full = optimise(_problem(full_setup_builder(FULL, kinds), full=True), popsize=5, maxiter=4)
    half_car = load_half_car(FULL)
    half = optimise(_problem(SetupBuilder(half_car, kinds), full=False), popsize=5, maxiter=4)
    fb, hb = full.history[full.best], half.history[half.best]
    assert fb.levels == pytest.approx(hb.levels, rel=1e-9)
    for name in ("rhpi", "rhpi_front", "rhpi_rear", "rhpi_t", "downforce", "stability",
                 "combined"):  # fmt: skip
        assert fb.objectives[name] == pytest.approx(hb.objectives[name], rel=1e-9)
    # the platform limits: the corners' ride heights (left = right) are the axles' of the half
    # car, its body modes (heave, pitch) the half car's, its bump stops touch at the same speed
    for name in ("balance_shift", "clearance", "ground_contact", "damping", "bump_stop_front",
                 "bump_stop_rear"):  # fmt: skip
        assert fb.metrics[name] == pytest.approx(hb.metrics[name], rel=1e-9, abs=1e-12), name
    assert math.isfinite(fb.metrics["bump_stop_rear"]) and fb.metrics["ground_contact"] > 0
    # the gap matters (the rear bump stop touches inside the window): not a flat objective
    values = [e.objectives["rhpi"] for e in full.history]
    assert max(values) > 1.01 * min(values)


def test_corner_override_is_varied(tmp_path):
    kinds = (("front_left.spring_rate", "set", "N/mm"),)
    make = full_setup_builder(FULL, kinds)
    car = make({"front_left.spring_rate": 420.0})  # the file has no [front_left]: created
    base = load_full_car(FULL)
    assert car.corner_springs is not None and base.corner_springs is None
    res = analyze_full(car, CIRCUIT, speeds=SPEEDS)
    ref = analyze_full(base, CIRCUIT, speeds=SPEEDS)
    assert not math.isclose(res.rhpi.corner[0, 0], ref.rhpi.corner[0, 0], rel_tol=1e-6)


def test_full_car_takes_the_platform_limits(tmp_path):
    # the clearance and ground-contact limits of the four corners and the stability objective,
    # refused before the full car had ride-height statistics
    extra = ("--constraint", "clearance>=-100", "--constraint", "ground_contact<=1",
             "--objective", "rhpi", "--objective", "stability")  # fmt: skip
    assert _run(tmp_path, "--vary", "front.anti_roll_bar=40 N/mm:80 N/mm", *extra) == 0
    data = json.loads((tmp_path / "out" / "optimise.json").read_text())
    best = data["best"]
    full = load_full_car(tmp_path / "out" / "best.toml")
    speeds = np.array(data["analysis"]["speeds_kph"]) * KPH
    res = analyze_full(full, CIRCUIT, speeds=speeds)
    rh = res.ride_height  # the whole grid's statistics, against the optimiser's top speed
    k = int(np.argmin(np.abs(speeds - 220 * KPH)))  # the window's top speed is a grid speed
    gap = full.car.ground_clearance
    assert best["metrics"]["clearance"] == pytest.approx((rh.mean[k] - gap).min(), rel=1e-9)
    p = rh.ground_contact_probability[k].max()
    assert best["metrics"]["ground_contact"] == pytest.approx(p, rel=1e-9)
    assert math.isfinite(best["objectives"]["stability"])


def test_problem_takes_a_clearance_constraint_for_a_full_car():
    make = full_setup_builder(FULL, (("front.anti_roll_bar", "set", "N/mm"),))
    for metric in ("clearance", "cz"):
        ok = Problem(
            make,
            (Variable("front.anti_roll_bar", 40.0, 80.0),),
            CIRCUIT,
            constraints=(Constraint(metric, low=0.005),),
            full_car=True,
        )
        assert ok.full_car


def test_coherence_is_refused_for_a_half_car(tmp_path, capsys):
    code = main(
        ["optimise", "--vary", "rear.bump_stop_gap=4 mm:8 mm", "--coherence", "1",
         "--out", str(tmp_path / "o")]
    )  # fmt: skip
    assert code != 0
    assert "--coherence applies to a full-car file; " in capsys.readouterr().err


def test_bar_rate_moves_the_corner_rhpi_objective(tmp_path):
    code = _run(
        tmp_path, "--vary", "rear.anti_roll_bar=10 N/mm:60 N/mm", "--objective", "rhpi_corner"
    )
    assert code == 0
    data = json.loads((tmp_path / "out" / "optimise.json").read_text())
    values = [e["objectives"]["rhpi_corner"] for e in data["evaluations"]]
    assert max(values) > (1 + 1e-4) * min(values)  # the bar acts on the corner loads
    full = load_full_car(tmp_path / "out" / "best.toml")
    speeds = np.array(data["analysis"]["speeds_kph"]) * KPH
    res = analyze_full(full, CIRCUIT, speeds=speeds)
    best = data["best"]["objectives"]
    assert res.rhpi.corner[0].mean() == pytest.approx(best["rhpi_corner"], rel=1e-9)
    assert best["rhpi_corner"] == pytest.approx(min(values), rel=1e-12)


def test_half_car_refuses_the_corner_objective(tmp_path, capsys):
    code = main(
        ["optimise", "--vary", "rear.bump_stop_gap=4 mm:8 mm", "--objective", "rhpi_corner",
         "--out", str(tmp_path / "o")]
    )  # fmt: skip
    assert code != 0
    assert "objective 'rhpi_corner': for a full car only" in capsys.readouterr().err
