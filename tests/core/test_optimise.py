"""Setup optimisation against references from outside the code.

- The damper of a quarter car that minimises the tyre-load variance under white road velocity
  (an ISO 8608 road with waviness 2 is white in velocity): from the covariance (Lyapunov)
  equation of the quarter car, ``var F = G_v/2 * [c^2 kt M^2 + ks^2 M^3 - 2 ks kt ms mu M +
  kt^2 ms^2 mu] / (2 c ms^2)`` with M = ms + mu, so ``c_opt^2 = (ks^2 M^3 - 2 ks kt ms mu M +
  kt^2 ms^2 mu) / (kt M^2)`` (derived here symbolically; the classic result, cf. Gobbi and
  Mastinu, J. Sound Vib. 245 (2001) 457-481). The same equation gives the variance of the body
  height above the road, ``[c^2 kt M^2 + ks^2 M^3 + 2 ks kt ms^2 M + kt^2 ms^3] /
  (2 c kt^2 ms^2) * G_v/2``.
- The gap at which the rear bump stop touches at a given speed, found by bisection on the
  quasi-static sweep alone.
- Pareto filtering against a brute-force double loop; knee points of curves with a known knee.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import shlex
import warnings
from pathlib import Path

import numpy as np
import pytest

from aeroride.cli.main import main
from aeroride.cli.optimise import parse_constraint
from aeroride.core.analysis import analyze
from aeroride.core.clearance import ride_height_rms_at
from aeroride.core.optimise import (
    Constraint,
    Problem,
    Variable,
    evaluate,
    evaluate_many,
    knee_point,
    non_dominated,
    optimise,
)
from aeroride.core.quasistatic import sweep
from aeroride.core.rhpi import Circuit
from aeroride.core.road import iso8608
from aeroride.errors import AeroRideError, StudyError
from aeroride.io.carfile import load_car
from aeroride.io.variations import SetupBuilder, build_car, vary
from tests.core.test_stability import QUARTER_PAIR

# the pre-retune example car, frozen: linear dampers (front.damper_rate can be varied)
LINEAR_DAMPED = str(Path(__file__).parents[1] / "data" / "golden" / "f3.toml")

KPH = 1 / 3.6


@pytest.fixture(scope="module")
def quarter_pair(tmp_path_factory):
    path = tmp_path_factory.mktemp("cars") / "quarter_pair.toml"
    path.write_text(QUARTER_PAIR)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Cz = 0 on purpose
        return load_car(path)


@pytest.fixture(scope="module")
def f3():
    return load_car(None)


def _quarter(car):
    """Front quarter car of a decoupled half car: (ms, mu, ks, kt) per axle."""
    b = car.wheelbase - car.cg_to_front_axle
    return (
        car.sprung_mass * b / car.wheelbase,
        car.front.unsprung_mass,
        car.front.wheel_rate,
        car.front.tyre_rate,
    )


def _closed_form(car, speed, road):
    ms, mu, ks, kt = _quarter(car)
    c, m = car.front.damping, ms + mu
    gv = 4 * np.pi**2 * road.level * road.n0**2 * speed  # one-sided road-velocity PSD [m^2/s]
    var_f = c**2 * kt * m**2 + ks**2 * m**3 - 2 * ks * kt * ms * mu * m + kt**2 * ms**2 * mu
    var_h = c**2 * kt * m**2 + ks**2 * m**3 + 2 * ks * kt * ms**2 * m + kt**2 * ms**3
    return (
        math.sqrt(var_f / (2 * c * ms**2) * gv / 2),
        math.sqrt(var_h / (2 * c * kt**2 * ms**2) * gv / 2),
        math.sqrt((ks**2 * m**3 - 2 * ks * kt * ms * mu * m + kt**2 * ms**2 * mu) / (kt * m**2)),
    )


def test_quarter_car_closed_forms_hold_for_the_decoupled_half_car(quarter_pair):
    road = iso8608("C")
    band = (0.01, 200.0)  # the closed form integrates 0..inf; the tail beyond is below 1 %
    res = analyze(quarter_pair, speeds=np.array([50.0]), band=band, rtol=1e-6)
    load, height, _ = _closed_form(quarter_pair, 50.0, road)
    np.testing.assert_allclose(res.response.rms[0], load, rtol=0.01)
    # the ride height the optimiser's ground-contact metric uses (aeroride.core.clearance)
    np.testing.assert_allclose(ride_height_rms_at(res, [0])[0], height, rtol=0.01)
    np.testing.assert_allclose(res.ride_height_rms[0], height, rtol=0.01)


def test_optimiser_finds_the_quarter_car_optimal_damper(quarter_pair):
    _, _, c_axle = _closed_form(quarter_pair, 1.0, iso8608("C"))
    c_opt = c_axle / (2 * quarter_pair.front.springs[0].motion_ratio ** 2)  # per damper
    problem = Problem(
        SetupBuilder(quarter_pair, (("front.damper_rate", "set", "N*s/m"),)),
        (Variable("front.damper_rate", 500.0, 8000.0),),
        (Circuit("window", 100 * KPH, 200 * KPH),),
        objectives=("rhpi_front",),
        band=(0.01, 200.0),
        speeds=np.arange(0.0, 221.0, 20.0) * KPH,
    )
    res = optimise(problem, popsize=10, maxiter=40, tol=1e-7)
    (best,) = res.history[res.best].levels
    assert best == pytest.approx(c_opt, rel=0.01)
    assert res.at_bounds() == []


def _contact_gap(car, speed, lo=3.0, hi=12.0):
    """Rear bump-stop gap [mm] whose contact speed is ``speed``: bisection on the sweep."""

    def contact(gap):
        sw = sweep(build_car(car, [vary("rear.bump_stop_gap", f"{gap} mm")]), np.arange(0, 80, 2.0))
        v = sw.bump_stop_contact_speed[1]
        return math.inf if v is None else v

    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if contact(mid) < speed else (lo, mid)
    return 0.5 * (lo + hi)


@pytest.mark.slow(3)
def test_bump_stop_speed_bound_moves_the_optimum_onto_it(f3):
    # the RHPI of circuit 1 falls as the rear gap opens (contact leaves the window), so a cap on
    # the contact speed puts the optimum at the gap whose contact speed is the cap
    cap = 180 * KPH
    problem = Problem(
        SetupBuilder(f3, (("rear.bump_stop_gap", "set", "mm"),)),
        (Variable("rear.bump_stop_gap", 3.0, 12.0),),
        (Circuit("circuit 1", 56 * KPH, 216 * KPH),),
        constraints=(Constraint("bump_stop_rear", high=cap),),
    )
    res = optimise(problem, popsize=8, maxiter=25, tol=1e-7)
    (gap,) = res.history[res.best].levels
    assert gap == pytest.approx(_contact_gap(f3, cap), abs=0.05)
    ((_, value, status),) = res.constraint_status()
    assert status == "active" and value <= cap
    free = optimise(
        problem.__class__(**{**problem.__dict__, "constraints": ()}), popsize=8, maxiter=8
    )
    assert free.history[free.best].levels[0] > gap + 1.0


def test_infeasible_problem_names_the_constraint(f3):
    problem = Problem(
        SetupBuilder(f3, (("rear.bump_stop_gap", "set", "mm"),)),
        (Variable("rear.bump_stop_gap", 3.0, 12.0),),
        (Circuit("circuit 1", 56 * KPH, 216 * KPH),),
        constraints=(Constraint("clearance", low=0.1),),  # 100 mm of clearance at speed
    )
    res = optimise(problem, popsize=5, maxiter=2)
    assert res.best is None
    with pytest.raises(StudyError, match="clearance"):
        res.require_feasible()


def _two_variable_problem(f3):
    return Problem(
        SetupBuilder(
            f3, (("rear.bump_stop_gap", "set", "mm"), ("front.static_ride_height", "set", "mm"))
        ),
        (
            Variable("rear.bump_stop_gap", 3.0, 12.0),
            Variable("front.static_ride_height", 2.0, 30.0, integer=True),
        ),
        (Circuit("circuit 1", 56 * KPH, 216 * KPH),),
        objectives=("rhpi", "stability"),
    )


@pytest.fixture(scope="module")
def two_variable_run(f3):
    """One two-objective run (RHPI and stability), shared by the tests that read a run."""
    return optimise(_two_variable_problem(f3), popsize=5, maxiter=4, seed=3)


@pytest.mark.slow(3)
def test_same_seed_same_answer_and_resume_replays(f3, two_variable_run):
    problem = _two_variable_problem(f3)
    first = two_variable_run
    again = optimise(problem, popsize=5, maxiter=4, seed=3)
    assert [e.levels for e in again.history] == [e.levels for e in first.history]
    assert again.best == first.best and again.pareto == first.pareto
    # integer variable: whole millimetres only; low ride heights fail (ground) without a crash
    assert all(float(e.levels[1]).is_integer() for e in first.history[1:])
    half = first.history[: len(first.history) // 2]
    fresh = []
    resumed = optimise(problem, popsize=5, maxiter=4, seed=3, history=half, on_batch=fresh.extend)
    assert len(fresh) == len(first.history) - len(half)
    assert resumed.history[resumed.best].levels == first.history[first.best].levels


def test_failed_setups_are_recorded_not_raised(f3):
    problem = _two_variable_problem(f3)
    e = evaluate(problem, (6.0, 2.0))  # 2 mm static front ride height: on the ground at speed
    assert not e.ok and e.error
    assert all(math.isnan(v) for v in e.objectives.values())
    broken = Problem(
        SetupBuilder(f3, (("front.spring_rate", "set", "N/mm"),)),
        (Variable("front.spring_rate", -10.0, 10.0),),
        problem.circuits,
    )
    assert "spring_rate" in evaluate(broken, (-5.0,)).error


def _brute_force(f):
    keep = []
    for i in range(len(f)):
        keep.append(not any(np.all(f[j] <= f[i]) and np.any(f[j] < f[i]) for j in range(len(f))))
    return np.array(keep)


@pytest.mark.parametrize("k", [2, 3])
def test_pareto_filter_matches_brute_force(k):
    rng = np.random.default_rng(k)
    f = rng.random((300, k))
    f[::7] = np.round(f[::7], 1)  # ties
    f[5] = f[6]  # a duplicate pair: neither dominates the other
    np.testing.assert_array_equal(non_dominated(f), _brute_force(f))


def test_knee_of_known_curves():
    # y = (1 - x)^2: the distance to the line x + y = 1 is (x - x^2), largest at x = 0.5
    x = np.linspace(0.0, 1.0, 101)
    assert x[knee_point(np.column_stack([x, (1 - x) ** 2]))] == pytest.approx(0.5)
    # scaled objectives do not move it (the front is normalised)
    assert x[knee_point(np.column_stack([1e5 * x, 3.0 + 0.01 * (1 - x) ** 2]))] == pytest.approx(
        0.5
    )
    # 3 objectives: points on the plane through the extremes, and one bulging towards the origin
    plane = np.array(
        [[1, 0, 0], [0, 1, 0], [0, 0, 1], [0.5, 0.5, 0], [0, 0.5, 0.5], [0.2, 0.2, 0.2]]
    )
    assert knee_point(plane) == 5


def test_constraint_specs():
    c = parse_constraint("clearance>=5")
    assert (c.metric, c.low, c.high) == ("clearance", pytest.approx(0.005), None)
    c = parse_constraint("bump_stop_rear=150:200")
    assert (c.low, c.high) == (pytest.approx(150 / 3.6), pytest.approx(200 / 3.6))
    with pytest.raises(AeroRideError, match="NAME"):
        parse_constraint("lift<=3")


def test_cli_writes_a_loadable_best_car(tmp_path, capsys):
    out = tmp_path / "opt"
    args = [
        "optimise",
        LINEAR_DAMPED,  # where the constraint's knee was measured
        "--circuit",
        "1",
        "--vary",
        "rear.bump_stop_gap=4 mm:10 mm",
        "--constraint",
        "bump_stop_rear<=190",
        "--objective",
        "rhpi",
        "--objective",
        "stability",
        "--generations",
        "3",
        "--popsize",
        "5",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "bump_stop_rear" in text and "knee" in text
    files = ("optimise.json", "optimise.csv", "history.csv", "best.toml", "optimise.html")
    for name in (*files, "convergence.png", "pareto.png", "variables.png"):
        assert (out / name).is_file(), name
    run = json.loads((out / "optimise.json").read_text())
    history = (out / "history.csv").read_text().splitlines()
    assert len(history) == 1 + len(run["evaluations"])  # every evaluation, the baseline first
    assert history[0].startswith("evaluation,rear.bump_stop_gap,rhpi,")
    page = (out / "optimise.html").read_text()
    assert page.count("data:image/png;base64,") == 3 and "bump_stop_rear" in page
    assert not re.search(r"""(src|href)=["']?(https?:|//)""", page)  # self-contained
    best = load_car(out / "best.toml")
    rhpi = analyze(best, [Circuit("circuit 1", 56 * KPH, 216 * KPH)]).rhpi.index[0, 2]
    assert rhpi == pytest.approx(run["best"]["objectives"]["rhpi"], rel=1e-6)
    assert run["constraints"][0]["status"] in ("active", "inactive")
    # a resumed run analyses nothing new and gives the same best setup
    assert main([*args, "--resume"]) == 0
    again = json.loads((out / "optimise.json").read_text())
    assert again["best"] == run["best"]
    # evaluations of another problem (another circuit) are not reused: a clear error instead
    other = [a if a != "1" else "2" for a in args]
    assert main([*other, "--resume"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("aeroride: error: --resume:") and "circuits" in err and "\n" not in err


def test_top_setups_are_distinct(f3):
    """A converged search revisits its optimum: the top list keeps the best of each cluster
    of setups that agree within 5 % of every variable's range, best first."""
    from aeroride.core.optimise import Evaluation, OptimiseResult

    problem = _two_variable_problem(f3)  # ranges 9 mm and 28 mm: 5 % = 0.45 mm and 1.4 mm

    def ev(gap, height, rhpi):
        return Evaluation((gap, height), {"rhpi": rhpi, "stability": 0.5}, {})

    history = (
        Evaluation((), {"rhpi": 500.0, "stability": 0.5}, {}),  # the baseline
        ev(6.00, 10.0, 411.86),  # the optimum
        ev(6.25, 11.0, 411.87),  # within 5 % of both ranges: a copy of it
        ev(6.40, 10.0, 411.90),  # a copy of it too
        ev(7.00, 10.0, 412.00),  # 1 mm more gap: > 5 % of 9 mm, distinct
        ev(6.00, 12.0, 412.50),  # 2 mm more height: > 5 % of 28 mm, distinct
        ev(7.05, 10.5, 413.00),  # a copy of the fourth
    )
    res = OptimiseResult(problem, history, 1, (), None, 1, "")
    assert res.top(10) == [1, 4, 5]
    assert res.top(2) == [1, 4]
    assert res.top(10, distinct=0.0) == [1, 2, 3, 4, 5, 6]


def test_linearisation_reaches_the_objective():
    """--linearisation of optimise is analyze()'s: for a car with a digressive (non-linear)
    damper the equivalent model gives another RHPI than the tangent one (the damper's slope
    at zero velocity), and each is the RHPI that analyze() gives with that mode."""
    car = load_car(Path(__file__).parents[1] / "data" / "f3_digressive.toml")
    circuits = (Circuit("circuit 1", 56 * KPH, 216 * KPH),)
    make = SetupBuilder(car, (("rear.bump_stop_gap", "set", "mm"),))
    speeds = np.arange(0.0, 241.0, 40.0) * KPH
    got = {}
    for lin in ("tangent", "equivalent"):
        p = Problem(make, (Variable("rear.bump_stop_gap", 3.0, 12.0),), circuits, speeds=speeds)
        p = dataclasses.replace(p, linearisation=lin)
        got[lin] = evaluate(p, (7.0,)).objectives["rhpi"]
        gap7 = build_car(car, [vary("rear.bump_stop_gap", "7 mm")])
        ref = analyze(gap7, circuits, speeds=p.analysis_speeds(), linearisation=lin)
        assert got[lin] == pytest.approx(ref.rhpi.index[0, 2], rel=1e-9)
    assert abs(got["equivalent"] / got["tangent"] - 1) > 0.05
    with pytest.raises(AeroRideError, match="linearisation"):
        dataclasses.replace(p, linearisation="secant")


def test_cli_options_names_and_default_folder(tmp_path, monkeypatch, capsys):
    """--rng-seed (the old --seed still works, hidden), --linearisation, and the default
    output folder ./aeroride-optimise."""
    from aeroride.cli.main import build_parser

    monkeypatch.chdir(tmp_path)
    args = ["optimise", "--circuit", "1", "--vary", "rear.bump_stop_gap=4 mm:8 mm"]
    args += ["--generations", "1", "--popsize", "2", "--speeds", "0:240:60", "--no-figures"]
    args += ["--linearisation", "equivalent", "--seed", "4"]
    parser = build_parser(args)
    assert parser.parse_args([*args[:-2], "--rng-seed", "4"]).seed == 4
    assert parser.parse_args(args).seed == 4
    assert parser.parse_args(args[:-2]).seed == 0
    with pytest.raises(SystemExit):
        parser.parse_args(["optimise", "--help"])
    shown = capsys.readouterr().out
    assert "--rng-seed" in shown and "--seed" not in shown
    assert main(args) == 0
    run = json.loads((tmp_path / "aeroride-optimise" / "optimise.json").read_text())
    assert run["linearisation"] == "equivalent"
    assert run["analysis"]["linearisation"] == "equivalent"
    assert "aeroride-optimise" in capsys.readouterr().out


def test_cli_bad_constraint_is_one_line(capsys):
    code = main(["optimise", "--vary", "rear.bump_stop_gap=4 mm:10 mm", "--constraint", "x>1"])
    assert code == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("aeroride: error: --constraint") and "\n" not in err


def test_pool_gives_the_in_process_results(f3):
    problem = _two_variable_problem(f3)
    points = [(4.0, 20.0), (7.5, 25.0), (11.0, 28.0), (6.0, 2.0)]
    here = evaluate_many(problem, points)
    pool = evaluate_many(problem, points, workers=2)
    assert [e.objectives for e in pool[:3]] == [e.objectives for e in here[:3]]
    assert [e.error for e in pool] == [e.error for e in here] and here[3].error


def test_front_and_knee_of_a_run_are_non_dominated(two_variable_run):
    res = two_variable_run
    assert res.knee in res.pareto and res.best is not None
    f = np.array(
        [
            [e.objectives["rhpi"], -e.objectives["stability"]]
            for e in res.history[1:]
            if res.feasible(e)
        ]
    )
    front = np.array(
        [
            [res.history[i].objectives["rhpi"], -res.history[i].objectives["stability"]]
            for i in res.pareto
        ]
    )
    assert len(front) == non_dominated(f).sum()
    # the best by the first objective is the front's extreme in it
    assert res.history[res.best].objectives["rhpi"] == pytest.approx(front[:, 0].min())


def test_ground_contact_probability_of_the_quarter_car(quarter_pair):
    # no aero: the mean ride height stays at the static 30 mm; Gaussian ride height with the
    # closed-form RMS at the circuit's top speed (150 km/h, on the grid): P = Phi(-30 mm / RMS)
    from scipy.stats import norm

    top = 150 * KPH
    problem = Problem(
        SetupBuilder(quarter_pair, (("front.damper_rate", "set", "N*s/m"),)),
        (Variable("front.damper_rate", 500.0, 8000.0),),
        (Circuit("window", 60 * KPH, top),),
        band=(0.01, 200.0),
        speeds=np.arange(0.0, 181.0, 10.0) * KPH,
    )
    e = evaluate(problem, ())
    _, rms, _ = _closed_form(quarter_pair, top, iso8608("C"))
    assert e.metrics["clearance"] == pytest.approx(0.030, abs=1e-9)
    assert e.metrics["ground_contact"] == pytest.approx(norm.sf(0.030 / rms), rel=0.03)
    # a slower circuit on its own, rougher road (class E, 16 times the level of C): each circuit
    # is judged at its top speed on its road, and the worse one is the metric
    rough = Circuit("rough", 60 * KPH, 120 * KPH, road=iso8608("E"))
    both = evaluate(dataclasses.replace(problem, circuits=(*problem.circuits, rough)), ())
    _, rms_e, _ = _closed_form(quarter_pair, 120 * KPH, iso8608("E"))
    assert rms_e > rms  # the rough circuit decides
    assert both.metrics["ground_contact"] == pytest.approx(norm.sf(0.030 / rms_e), rel=0.03)


def test_cli_output_shows_each_variable_with_its_unit(tmp_path, capsys):
    args = ["optimise", LINEAR_DAMPED, "--circuit", "1", "--vary", "rear.bump_stop_gap=4 mm:8 mm"]
    args += ["--vary", "front.damper_rate=-20%:+20%", "--objective", "rhpi"]
    args += ["--objective", "downforce", "--generations", "1", "--popsize", "3"]
    args += ["--speeds", "0:240:40", "--no-figures", "--out", str(tmp_path / "o")]
    assert main(args) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("Setup optimisation:")  # no blank line first
    units = next(line for line in lines if line.startswith("setup "))
    assert units.split()[1:3] == ["[mm]", "[factor]"]
    row = next(line for line in lines if line.startswith("#1 "))
    gap, factor = row.split()[1:3]
    assert len(gap.split(".")[1]) == 3 and len(factor.split(".")[1]) == 3  # 4 digits at 8 mm, 1.2
    knee = next((line for line in lines if "knee at" in line), "")
    if knee:
        assert re.search(r"rear\.bump_stop_gap = \d\.\d{3} mm", knee), knee
        assert re.search(r"front\.damper_rate = \d\.\d{3} x baseline", knee), knee
    assert not [line for line in lines if line != line.rstrip()]


def test_rhpi_t_objective_is_the_one_analyze_reports(f3):
    # the seed circuits have their own roads (ISO classes B-D) and speed distributions: the
    # objective is analyze()'s RHPI_t of the setup's car on the same speeds, circuit by circuit,
    # and the circuit-weighted mean of them
    import aeroride as ar

    circuits = tuple(ar.seed_circuits()[:2])
    problem = Problem(
        SetupBuilder(f3, (("rear.bump_stop_gap", "set", "mm"),)),
        (Variable("rear.bump_stop_gap", 3.0, 12.0),),
        circuits,
        objectives=("rhpi_t",),
        circuit_weights=(1.0, 3.0),
    )
    e = evaluate(problem, (7.0,))
    car = build_car(f3, [vary("rear.bump_stop_gap", "7 mm")])
    ref = analyze(car, circuits, speeds=problem.analysis_speeds()).rhpi
    tw = ref.time_weighted[:, 2]
    assert [c.road is not None for c in circuits] == [True, True]
    for c, want in zip(circuits, tw, strict=True):
        assert e.per_circuit[c.name]["rhpi_t"] == pytest.approx(want, rel=1e-9)
    assert e.objectives["rhpi_t"] == pytest.approx(0.25 * tw[0] + 0.75 * tw[1], rel=1e-9)


def test_the_documented_command_runs_on_the_example_car(tmp_path, capsys):
    """docs/optimisation.md's command, as written, on a small budget (the options appended
    last override its --generations): its variables apply to the built-in car's dampers."""
    from aeroride.cli.main import main

    doc = (Path(__file__).parents[2] / "docs" / "optimisation.md").read_text()
    block = doc.split("```bash\n# not run here (about a minute)", 1)[1].split("```", 1)[0]
    argv = shlex.split(block.replace("\\\n", " ").split("\n", 1)[1])[1:]
    out = tmp_path / "opt"
    argv = [*argv[: argv.index("--out")], "--out", str(out), "--generations", "1", "--popsize", "3"]
    assert main(argv) == 0, capsys.readouterr().err
    assert (out / "best.toml").is_file()
