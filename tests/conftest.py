"""Shared fixtures: the built-in F3 example car and a small hand-built linear car; and how the
suite runs: slow files first, work stealing between pytest-xdist workers, and the first-run costs
(mypy's cache, numba's kernels) paid once per run in the background (the end of this file).

The hand-built car is made directly from the dataclasses of :mod:`aeroride.core.car` (no loader):
linear springs, no bump stops, constant Cz and aero balance unless told otherwise, so that every
quantity of the quasi-static sweep and of the linear model has a closed form.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# Bytecode caches: an environment with PYTHONDONTWRITEBYTECODE set (this machine's is) makes
# every worker and every command-line subprocess of the suite compile the package and rewrite
# the test modules from source on every run (about 7 CPU-s a run in the workers alone). The
# suite writes them (into the git-ignored __pycache__ folders) for its own processes.
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
sys.dont_write_bytecode = False

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import aeroride as ar  # noqa: E402
from aeroride.core.car import Aero, Axle, BumpStop, Car, Polynomial2, SpringElement  # noqa: E402

KPH = 1.0 / 3.6  # [m/s] per km/h

# The hand-built car, SI units, per axle unless said otherwise.
HAND = dict(
    sprung_mass=500.0,  # [kg]
    pitch_inertia=600.0,  # [kg*m^2] dynamic index 600 / (500*1.1*1.4) = 0.78
    wheelbase=2.5,  # [m]
    a=1.1,  # [m] CG behind the front axle
    unsprung_mass=(40.0, 44.0),  # [kg] per axle
    tyre_rate=(3.0e5, 3.4e5),  # [N/m] per axle
    spring_rate=(9.0e4, 8.0e4),  # [N/m] per corner spring, at the spring
    motion_ratio=(1.0, 1.0),  # [-]
    damper_rate=(2500.0, 2800.0),  # [N*s/m] per corner damper, at the damper
    static_ride_height=(0.040, 0.070),  # [m]
    cz=3.0,  # [-] constant downforce coefficient (S = 1 m^2)
    balance=0.4,  # [-] constant front share
)


def make_car(
    *,
    sprung_mass: float = HAND["sprung_mass"],
    pitch_inertia: float | None = HAND["pitch_inertia"],
    dynamic_index: float | None = None,
    wheelbase: float = HAND["wheelbase"],
    a: float = HAND["a"],
    unsprung_mass=HAND["unsprung_mass"],
    tyre_rate=HAND["tyre_rate"],
    tyre_damping=(0.0, 0.0),
    spring_rate=HAND["spring_rate"],
    motion_ratio=HAND["motion_ratio"],
    damper_rate=HAND["damper_rate"],
    static_ride_height=HAND["static_ride_height"],
    bump_stop_gap=(0.0, 0.0),
    bump_stop=(None, None),
    downforce: Polynomial2 | None = None,
    balance: Polynomial2 | None = None,
    ground_clearance: float = 0.0,
    name: str = "hand-built linear car",
) -> Car:
    """A small car from the dataclasses; pairs are (front, rear). ``dynamic_index`` overrides
    ``pitch_inertia`` with ``dynamic_index * m_s * a * b``."""
    b = wheelbase - a
    if dynamic_index is not None:
        pitch_inertia = dynamic_index * sprung_mass * a * b
    axles = []
    for i in range(2):
        spring = SpringElement(
            rate=spring_rate[i],
            motion_ratio=motion_ratio[i],
            bump_stop_gap=bump_stop_gap[i],
            bump_stop=bump_stop[i],
            count=2,
            damper_rate=damper_rate[i],
        )
        axles.append(
            Axle(
                unsprung_mass=unsprung_mass[i],
                tyre_rate=tyre_rate[i],
                static_ride_height=static_ride_height[i],
                springs=(spring,),
                tyre_damping=tyre_damping[i],
            )
        )
    aero = Aero(
        reference_area=1.0,
        air_density=1.225,
        ride_height_reference_front=static_ride_height[0],
        ride_height_reference_rear=static_ride_height[1],
        downforce=Polynomial2(c0=HAND["cz"]) if downforce is None else downforce,
        balance=Polynomial2(c0=HAND["balance"]) if balance is None else balance,
    )
    return Car(
        name=name,
        sprung_mass=sprung_mass,
        pitch_inertia=pitch_inertia,
        wheelbase=wheelbase,
        cg_to_front_axle=a,
        front=axles[0],
        rear=axles[1],
        aero=aero,
        ground_clearance=ground_clearance,
    )


def no_aero(car: Car) -> Car:
    """The same car with Cz = 0 (no aero stiffness, damping or load)."""
    return dataclasses.replace(car, aero=dataclasses.replace(car.aero, downforce=Polynomial2()))


def quarter_car_matrices(m_s, m_u, k, c, k_t):
    """Quarter car in relative coordinates x = (z_s - z_u, z_u - z_road, dz_s, dz_u).

    Input: road velocity w = dz_road; output: tyre contact-load variation -k_t*(z_u - z_road).
    Written out by hand from Newton's law (not from the package):
    m_s dd z_s = -k x1 - c (x3 - x4),  m_u dd z_u = k x1 + c (x3 - x4) - k_t x2.
    """
    a = np.array(
        [
            [0.0, 0.0, 1.0, -1.0],
            [0.0, 0.0, 0.0, 1.0],
            [-k / m_s, 0.0, -c / m_s, c / m_s],
            [k / m_u, -k_t / m_u, c / m_u, -c / m_u],
        ]
    )
    b = np.array([[0.0], [-1.0], [0.0], [0.0]])
    c_out = np.array([[0.0, -k_t, 0.0, 0.0]])
    return a, b, c_out


@pytest.fixture(scope="session")
def example_car() -> Car:
    return ar.load_car()


@pytest.fixture(scope="session")
def example_sweep(example_car):
    return ar.sweep(example_car)


@pytest.fixture(scope="session")
def example_linear(example_sweep):
    return ar.linearise(example_sweep)


@pytest.fixture(scope="session")
def example_response(example_linear):
    return ar.response(example_linear, ar.iso8608("C"))


@pytest.fixture(scope="session")
def hand_car() -> Car:
    return make_car()


@pytest.fixture(scope="session")
def bump_stop_table() -> BumpStop:
    """A progressive bump stop: 0, 200, 800, 1800 N at 0, 2, 4, 6 mm."""
    return BumpStop(travel=(0.0, 0.002, 0.004, 0.006), force=(0.0, 200.0, 800.0, 1800.0))


@pytest.fixture(autouse=True)
def _close_figures():
    """Close every matplotlib figure a test left open (the suite turns RuntimeWarnings, such as
    matplotlib's "more than 20 figures", into errors)."""
    yield
    import sys

    if "matplotlib.pyplot" in sys.modules:
        sys.modules["matplotlib.pyplot"].close("all")


@pytest.fixture(autouse=True)
def _run_in_an_empty_directory(tmp_path_factory, monkeypatch):
    """Each test starts in its own empty working directory, so that a relative path a test (or
    the code under test) writes to lands there: nothing is shared between parallel workers
    (pytest-xdist) and nothing is left in the checkout. ``tmp_path`` stays a separate, empty
    directory."""
    monkeypatch.chdir(tmp_path_factory.mktemp("cwd"))


def _slow_cost(item) -> float:
    """The rough cost [s] of a test marked ``slow`` (``slow(25)``; 3 s unless told), else 0;
    -1 for a test that reads a background job of this run (it runs last, when the job is done).
    """
    job = getattr(getattr(item, "module", None), "BACKGROUND_JOB", None)
    if job is not None and job_started(job):
        return -1.0
    mark = item.get_closest_marker("slow")
    if mark is None:
        return 0.0
    return float(mark.args[0]) if mark.args else 3.0


def pytest_collection_modifyitems(config, items):
    """Run the files that hold tests marked ``slow`` first, the costliest first.

    pytest-xdist hands the tests out in this order, so the long ones start while there is still
    plenty of short work to balance the workers with, instead of ending the run on one worker
    while the other waits. A file moves as a whole (a stable sort: the order inside a file and
    between files of the same cost stays), so a module-scoped fixture is not built twice on one
    worker. Every worker sorts the same collection the same way, as xdist needs.
    """

    def file_of(item) -> str:
        return item.nodeid.split("::")[0]

    cost: dict[str, float] = {}
    for item in items:
        cost[file_of(item)] = max(cost.get(file_of(item), -1.0), _slow_cost(item))
    first = _NUMPY_ROUTE_FIRST if job_started("kernels") else ()
    items.sort(key=lambda item: (not file_of(item).startswith(first), -cost[file_of(item)]))


# On a fresh checkout the workers' first numba compilation waits for the kernels' job (below);
# the command-line tests run on the numpy route, so they go first and keep the workers busy.
_NUMPY_ROUTE_FIRST = ("tests/cli/", "tests/io/")


def pytest_xdist_make_scheduler(config, log):
    """Work stealing, unless ``--dist`` is given: a worker that runs out of tests takes half of
    what the other still has queued. pytest-xdist's default (``load``) queues tests on a worker
    in chunks, so that one worker could end the run alone on a dozen seconds of queued tests."""
    args = config.invocation_params.args
    if config.option.dist != "load" or any(a == "-d" or a.startswith("--dist") for a in args):
        return None  # the scheduler asked for
    from xdist.scheduler import WorkStealingScheduling

    return WorkStealingScheduling(config, log)


# --------------------------------------------------------------------------------------------
# First-run costs, paid once per run and while the workers collect
#
# On a fresh checkout two things cost far more than any test: mypy without its cache (about
# 25 s of CPU, tests/project/test_typing.py) and numba compiling the kernels into their cache
# (about 12 s, which every pytest-xdist worker would pay on its own). For the whole suite
# (``pytest`` with no paths, the README's command) the main process starts them as background
# jobs before the workers start collecting: mypy's result is picked up by its test, and a worker
# about to compile a numba function first waits for the kernels' job, then loads its cache. A
# warm checkout runs mypy from its cache (under 1 s) and starts no kernel job.

ROOT = Path(__file__).resolve().parents[1]
_JOBS_DIR = "AERORIDE_TEST_JOBS"  # environment: the folder of this run's background jobs
# the modules whose numba kernels the job compiles (their cache files carry the module's name)
_KERNEL_SOURCES = (
    "core/_kernel.py",
    "core/equivalent.py",
    "core/modes.py",
    "core/quasistatic.py",
    "core/fullcar/kernel.py",
    "core/fullcar/rig_fast.py",
    "core/rig/fast.py",
    "core/rig/rhs.py",
)
_JOB_TIMEOUT = 900.0  # [s] a background job's result is waited for this long at most
_started: dict[str, subprocess.Popen] = {}
_folder: list[Path] = []


def _mypy_job() -> tuple[int, str]:
    """mypy on ``src`` with the project's configuration: (exit code, its output)."""
    out = subprocess.run(
        [sys.executable, "-m", "mypy", "--config-file", str(ROOT / "pyproject.toml")],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    return out.returncode, out.stdout + out.stderr


def _kernels_job() -> tuple[int, str]:
    """Compile every numba kernel of the package into its cache: the half car's sweep, modes,
    variance sums, ride-height and motion statistics and equivalent elements, the full car's
    sums and coherence table, and the half and full car's rig runs (single and batch)."""
    import warnings

    import aeroride as ar
    from aeroride.core import _kernel
    from aeroride.core import rig as rig_module
    from aeroride.core.fullcar import FullCar
    from aeroride.core.fullcar.analysis import analyze_full
    from aeroride.core.fullcar.inputs import kerb_tracks
    from aeroride.core.fullcar.kernel import isotropic_w2
    from aeroride.core.fullcar.rig import rig_runs

    warnings.simplefilter("ignore")
    car = ar.load_car()
    speeds = np.array([50.0, 200.0]) / 3.6
    with _kernel.prefer("numba"):
        for mode in ("tangent", "equivalent"):
            res = ar.analyze(car, (), speeds=speeds, linearisation=mode)
            res.ride_height, res.bump_stop_probability  # noqa: B018 (lazy statistics)
        full = FullCar(car=car, roll_inertia=120.0, track_front=1.5, track_rear=1.5)
        analyze_full(full, (), speeds=speeds).ride_height  # noqa: B018
        isotropic_w2([0.5], np.array([1.0, 2.0]))
        kerb = kerb_tracks(full, 20.0, height=0.01, settle=0.05)
        rig_runs(full, 20.0, [kerb, kerb], compiled=True)
    inp = rig_module.road_input(ar.iso8608("C"), 50.0, car.wheelbase, duration=0.2, warmup=0.1)
    rig_module.simulate(car, 50.0, inp)
    rig_module.simulate_batch(car, [50.0, 45.0], inp, compiled=True, parallel=True)
    return 0, ""


JOBS = {"mypy": _mypy_job, "kernels": _kernels_job}


def run_job(name: str) -> dict:
    """Run the job ``name`` here: ``{"rc": exit code, "output": what it printed}``."""
    try:
        rc, output = JOBS[name]()
    except Exception as exc:  # reported by whoever reads the result
        rc, output = 1, f"{type(exc).__name__}: {exc}"
    return {"rc": rc, "output": output}


def _write_job_result(name: str, result: Path) -> None:
    """Run a job and write its result as JSON (atomically: a reader sees all of it or none)."""
    tmp = result.with_suffix(".tmp")
    tmp.write_text(json.dumps(run_job(name)))
    os.replace(tmp, result)


def _kernels_cached() -> bool:
    """Whether numba's cache holds the kernels of every kernel module, newer than its source."""
    src = ROOT / "src" / "aeroride"
    for rel in _KERNEL_SOURCES:
        path = src / rel
        index = list((path.parent / "__pycache__").glob(f"{path.stem}.*.nbi"))
        if not index or max(p.stat().st_mtime for p in index) < path.stat().st_mtime:
            return False
    return True


def _whole_suite(config) -> bool:
    """The run is the whole suite: no paths, selection or collection-only run asked for."""
    opt = config.option
    return (
        config.args_source == pytest.Config.ArgsSource.TESTPATHS
        and not (opt.keyword or opt.markexpr or opt.collectonly or opt.deselect)
        and not getattr(opt, "lf", False)
    )


def _start_jobs(config) -> None:
    """In the main process, before the workers start: the background jobs of this run."""
    jobs = ["mypy"]
    workers = getattr(config.option, "numprocesses", None) or 0
    if workers > 1 and not _kernels_cached():
        jobs.append("kernels")  # else each worker compiles the same kernels
    folder = Path(tempfile.mkdtemp(prefix="aeroride-test-jobs-"))
    _folder.append(folder)
    os.environ[_JOBS_DIR] = str(folder)  # the workers inherit it
    for name in jobs:
        (folder / f"{name}.started").touch()
        _started[name] = subprocess.Popen(
            [sys.executable, __file__, name, str(folder / f"{name}.json")],
            cwd=ROOT,
            stdin=subprocess.DEVNULL,
        )


def job_started(name: str) -> bool:
    """Whether the main process started the background job ``name`` for this run."""
    folder = os.environ.get(_JOBS_DIR)
    return bool(folder) and (Path(folder) / f"{name}.started").exists()


def background_job(name: str) -> dict | None:
    """The result (``{"rc", "output"}``) of this run's background job ``name``, waiting for it
    to finish; None when no such job was started (the caller runs the work itself)."""
    if not job_started(name):
        return None
    folder = os.environ[_JOBS_DIR]
    result = Path(folder) / f"{name}.json"
    deadline = time.monotonic() + _JOB_TIMEOUT
    while not result.exists():
        if time.monotonic() > deadline:
            raise TimeoutError(f"the background job {name!r} gave no result in {_JOB_TIMEOUT} s")
        time.sleep(0.05)
    return json.loads(result.read_text())


def _compile_after_the_kernels_job() -> None:
    """In a worker: the first numba compilation waits for the kernels' job, so that it loads
    what the job compiled instead of compiling it again."""
    if not job_started("kernels"):
        return
    try:
        from numba.core.dispatcher import Dispatcher
    except ImportError:
        return
    compile_for_args = Dispatcher._compile_for_args

    def first(self, *args, **kwargs):
        Dispatcher._compile_for_args = compile_for_args
        background_job("kernels")
        return compile_for_args(self, *args, **kwargs)

    Dispatcher._compile_for_args = first


def pytest_configure(config):
    if hasattr(config, "workerinput"):  # a pytest-xdist worker
        _compile_after_the_kernels_job()
    elif _whole_suite(config):
        _start_jobs(config)


def pytest_unconfigure(config):
    for proc in _started.values():
        if proc.poll() is None:
            proc.kill()
        proc.wait()
    _started.clear()
    while _folder:
        shutil.rmtree(_folder.pop(), ignore_errors=True)


if __name__ == "__main__":  # python tests/conftest.py JOB RESULT: one background job
    _write_job_result(sys.argv[1], Path(sys.argv[2]))
