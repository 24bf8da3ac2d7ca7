"""The seven-post rig's indexes of the full car, per corner and per axle, and the overall index.

The half car's indexes (:mod:`aeroride.core.rig.indexes`, seed section 1.1) are computed from
the full car's runs the way its names say, an axle's signal being the sum of its two contact
loads (left + right, what the half car calls the axle's load) and the mean of its two ride
heights, travels and tyre deflections (what its aeromap and its half-car spring see); so a
symmetric full car on identical tracks scores the half car's values. The floor clearance
(``min_ride_height``) and the lift-off shares take the worst corner. Each axle index also comes
per corner (``_FL`` ... ``_RR``). The scores and the overall index use the half car's weights
and reference scales (``aeroride/data/rig_weights.toml``, :func:`~aeroride.core.rig.check_weights`,
:func:`~aeroride.core.rig.overall_index`).

The full car adds what a four-wheel rig measures beyond the half car's indexes (reported, not
weighted: the shipped weights name the half car's indexes only), from stepped sines of the post
patterns (:func:`~aeroride.core.fullcar.rig.sines`), RMS over the log-spaced frequencies:

==========================  =====================================================  ======
value                       what                                                   unit
==========================  =====================================================  ======
heave_pitch_coupling        abs(phi/u) * L/2 under heave posts (the half car's)    -
pitch_gain                  abs(phi/u) * L/2 under pitch posts                     -
roll_gain                   abs(theta/u) * t/2 under roll posts, t the mean track  -
heave_roll_coupling         abs(theta/u) * t/2 under heave posts (asymmetric car)  -
roll_wheel_load_X           abs(corner load / u) under roll posts, mean of L, R    N/m
warp_wheel_load_X           abs(corner load / u) under warp posts, mean of L, R    N/m
warp_load                   (F_FL + F_RR - F_FR - F_RL)/4 per unit warp, lowest    N/m
                            frequency (the car's warp stiffness at the posts)
==========================  =====================================================  ======
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from aeroride.core.fullcar.car import FullCar
from aeroride.core.fullcar.inputs import kerb_of, kerb_tracks, road_tracks
from aeroride.core.fullcar.rig import RigRun, SteppedSine, rig_run, sines
from aeroride.core.rig.indexes import (
    DEFAULT_TYRE_DAMPING,
    LIFT_OFF_WARN_SHARE,
    SCORE_NAMES,
    SETTLING_BAND,
    UNITS,
    check_weights,
    overall_index,
)
from aeroride.errors import InputError

CORNER_SHORT = ("FL", "FR", "RL", "RR")
_AXLES = (("front", (0, 1)), ("rear", (2, 3)))
RUN_KINDS = ("road", "sine", "kerb")
SINE_PATTERNS = ("heave", "pitch", "roll", "warp")
# the half car's sweep band, 1.2 * 0.5 Hz to 30 / 1.05 Hz, on 12 log-spaced stepped sines
DEFAULT_SINE_FREQ = tuple(float(f) for f in np.geomspace(0.6, 28.6, 12))

FULL_UNITS = {
    **UNITS,
    "pitch_gain": "-",
    "roll_gain": "-",
    "roll_gain_peak": "-",
    "roll_gain_peak_frequency": "Hz",
    "heave_roll_coupling": "-",
    "roll_wheel_load_front": "N/m",
    "roll_wheel_load_rear": "N/m",
    "warp_wheel_load_front": "N/m",
    "warp_wheel_load_rear": "N/m",
    "warp_load": "N/m",
}
for _key, _unit in UNITS.items():
    if _key.endswith(("_front", "_rear")):
        for _c in CORNER_SHORT:
            FULL_UNITS[f"{_key.rsplit('_', 1)[0]}_{_c}"] = _unit


def _rms(x) -> float:
    x = np.asarray(x, dtype=float)
    ok = np.isfinite(x)
    return float(np.sqrt(np.mean(x[ok] ** 2))) if ok.any() else float("nan")


def sine_values(full: FullCar, res: Mapping[str, SteppedSine]) -> dict[str, float]:
    """The indexes of the stepped sines: heave-pitch coupling, roll and warp responses."""
    out: dict[str, float] = {}
    lever, half_t = 0.5 * full.car.wheelbase, 0.25 * (full.track_front + full.track_rear)
    if "heave" in res:
        s = res["heave"]
        c = np.abs(s.q[:, 1]) * lever
        k = int(np.nanargmax(c))
        out["heave_pitch_coupling"] = _rms(c)
        out["heave_pitch_coupling_peak"] = float(c[k])
        out["heave_pitch_coupling_peak_frequency"] = float(s.freq[k])
        out["heave_roll_coupling"] = _rms(np.abs(s.q[:, 2]) * half_t)
    if "pitch" in res:
        out["pitch_gain"] = _rms(np.abs(res["pitch"].q[:, 1]) * lever)
    if "roll" in res:
        s = res["roll"]
        g = np.abs(s.q[:, 2]) * half_t
        k = int(np.nanargmax(g))
        out["roll_gain"] = _rms(g)
        out["roll_gain_peak"] = float(g[k])
        out["roll_gain_peak_frequency"] = float(s.freq[k])
        for ax, idx in _AXLES:
            out[f"roll_wheel_load_{ax}"] = _rms(np.abs(s.contact_load[:, idx]).mean(axis=1))
    if "warp" in res:
        s = res["warp"]
        for ax, idx in _AXLES:
            out[f"warp_wheel_load_{ax}"] = _rms(np.abs(s.contact_load[:, idx]).mean(axis=1))
        k = int(np.argmin(s.freq))
        diag = s.contact_load[k] @ np.array([1.0, -1.0, -1.0, 1.0]) / 4.0
        out["warp_load"] = float(diag.real)
    return out


def _signals(r: RigRun):
    """Corner and axle signals of a run: loads summed, the rest averaged per axle."""
    s = r.sim
    corner = {
        "contact": s.contact_load,
        "ride": s.ride_height,
        "travel": s.wheel_travel,
        "tyre": s.tyre_deflection,
    }
    axle = {k: np.stack([v[:, list(i)].mean(axis=1) for _, i in _AXLES], axis=1)
            for k, v in corner.items()}  # fmt: skip
    axle["contact"] = 2.0 * axle["contact"]
    return corner, axle


def _tyre_damping(full: FullCar, tyre_damping) -> np.ndarray:
    """Per corner [N*s/m]: half the axle's (given, the car's, or the half car's indicator)."""
    if tyre_damping is not None:
        axle = np.broadcast_to(np.asarray(tyre_damping, dtype=float), (2,))
    else:
        ct = np.array([full.car.front.tyre_damping, full.car.rear.tyre_damping])
        axle = np.where(ct > 0, ct, DEFAULT_TYRE_DAMPING)
    return 0.5 * np.repeat(axle, 2)


def _name(base: str, ax_or_corner: str) -> str:
    return f"{base}_{ax_or_corner}"


def road_values(full: FullCar, r: RigRun, *, tyre_damping=None) -> dict[str, float]:
    """Indexes of a road (or profile) run per axle and per corner (the half car's, see the
    module docstring)."""
    from scipy.integrate import trapezoid

    corner, axle = _signals(r)
    s = r.sim
    out: dict[str, float] = {}
    for sig, names in ((axle, [a for a, _ in _AXLES]), (corner, CORNER_SHORT)):
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = sig["tyre"].std(axis=0) / sig["travel"].std(axis=0)
        for i, n in enumerate(names):
            out[_name("ride_height_variation", n)] = float(sig["ride"][:, i].std())
            out[_name("wheel_load_variation", n)] = float(sig["contact"][:, i].std())
            out[_name("deflection_ratio", n)] = float(ratio[i])
    ct = _tyre_damping(full, tyre_damping)
    energy = ct * trapezoid(s.tyre_deflection_rate**2, x=s.time, axis=0)  # (4,) [J]
    off = s.contact_load <= 0.0
    hmin = s.ride_height.min(axis=0)
    for i, c in enumerate(CORNER_SHORT):
        out[_name("tyre_energy", c)] = float(energy[i])
        out[_name("lift_off_share", c)] = float(off[:, i].mean())
        out[_name("min_clearance", c)] = float(hmin[i])
    for ax, idx in _AXLES:
        out[_name("tyre_energy", ax)] = float(energy[list(idx)].sum())
        out[_name("lift_off_share", ax)] = float(off[:, list(idx)].any(axis=1).mean())
        out[_name("min_clearance", ax)] = float(hmin[list(idx)].min())
    span = float(s.time[-1] - s.time[0]) + float(np.median(np.diff(s.time)))
    out["tyre_energy_total"] = float(energy.sum())
    out["tyre_energy"] = float(energy.sum()) / span
    out["min_ride_height"] = float(np.max(r.equilibrium_ride_height - hmin))
    return out


def kerb_values(full: FullCar, r: RigRun, *, band: float = SETTLING_BAND) -> dict[str, float]:
    """Indexes of a kerb strike per axle and per corner: peak loads over the quasi-static,
    settling time (from the rear strike until every corner load stays within ``band`` times its
    quasi-static load of its final value), the floor's ride height lost."""
    kerb = kerb_of(r.input)
    if kerb is None:
        raise InputError("kerb_values needs a kerb strike run (kerb_tracks)")
    corner, axle = _signals(r)
    s, fc0 = r.sim, r.equilibrium_contact
    fs = s.suspension_load + full.static_suspension_loads
    out: dict[str, float] = {}
    axle0 = np.array([fc0[list(i)].sum() for _, i in _AXLES])
    fs_axle = np.stack([fs[:, list(i)].sum(axis=1) for _, i in _AXLES], axis=1)
    for names, load, susp, ref in (
        ([a for a, _ in _AXLES], axle["contact"], fs_axle, axle0),
        (CORNER_SHORT, corner["contact"], fs, fc0),
    ):
        for i, n in enumerate(names):
            out[_name("kerb_peak_contact", n)] = float(load[:, i].max())
            out[_name("kerb_peak_load", n)] = float(load[:, i].max() - ref[i])
            out[_name("kerb_peak_suspension", n)] = float(susp[:, i].max())
    t = s.time
    t_rear = kerb.t_strike + kerb.delay
    final = s.contact_load[t >= t[-1] - 0.1].mean(axis=0)
    outside = np.any(np.abs(s.contact_load - final) > band * fc0, axis=1) & (t >= kerb.t_strike)
    t_last = t[outside].max() if outside.any() else t_rear
    out["settling_time"] = float(max(0.0, t_last - t_rear))
    out["settled"] = float(t_last < t[-1] - 0.1)
    hmin = s.ride_height.min(axis=0)
    for i, c in enumerate(CORNER_SHORT):
        out[_name("min_clearance", c)] = float(hmin[i])
    for ax, idx in _AXLES:
        out[_name("min_clearance", ax)] = float(hmin[list(idx)].min())
    out["min_ride_height"] = float(np.max(r.equilibrium_ride_height - hmin))
    return out


def run_notes(r: RigRun, *, lift_off_share: float = LIFT_OFF_WARN_SHARE) -> list[str]:
    """Ground contact (a corner's ride height above its post below zero) and tyres off the
    ground longer than ``lift_off_share`` of a run, one line each."""
    where = f"the {r.kind} run at {r.speed * 3.6:.4g} km/h"
    s, notes = r.sim, []
    h = s.ride_height
    for i, c in enumerate(CORNER_SHORT):
        below = h[:, i] < 0
        if below.any():
            k = int(np.argmax(below))
            notes.append(
                f"{where}: ground contact at {c}: the ride height above the post is negative "
                f"from t = {s.time[k]:.3g} s, {100 * below.mean():.3g} % of the record, deepest "
                f"{-1e3 * h[:, i].min():.3g} mm; the rig has no plank/skid model"
            )
    share = (s.contact_load <= 0).mean(axis=0)
    for i, c in enumerate(CORNER_SHORT):
        if share[i] > lift_off_share:
            notes.append(
                f"{where}: the {c} tyre is off the ground {100 * share[i]:.3g} % of the time "
                f"(warning above {100 * lift_off_share:.3g} %)"
            )
    return notes


@dataclass(frozen=True)
class FullRigIndexes:
    """Values (SI, see ``FULL_UNITS``), the half car's scores and the overall index."""

    speed: float  # [m/s]
    values: dict  # name -> value [SI]; axle names as the half car's, corners _FL ... _RR
    scores: dict  # name -> value / reference [-], for the names in SCORE_NAMES present
    weights: dict
    references: dict
    overall: float  # [-] weighted mean of the scores present
    notes: tuple[str, ...] = ()

    def corner_table(self) -> dict[str, list[float]]:
        """Per-corner values as name -> [FL, FR, RL, RR] (NaN where a run is missing)."""
        bases = sorted({k.rsplit("_", 1)[0] for k in self.values if k[-2:] in CORNER_SHORT})
        return {b: [self.values.get(f"{b}_{c}", float("nan")) for c in CORNER_SHORT] for b in bases}


def full_rig_indexes(
    full: FullCar,
    *,
    road: RigRun | None = None,
    sine: Mapping[str, SteppedSine] | None = None,
    kerb: RigRun | None = None,
    weights: Mapping[str, float] | None = None,
    references: Mapping[str, float] | None = None,
    tyre_damping=None,
) -> FullRigIndexes:
    """All indexes of the runs given, the half car's scores and the overall index."""
    runs = [r for r in (road, kerb) if r is not None]
    if not runs and not sine:
        raise InputError("full_rig_indexes needs at least one run")
    w, ref = check_weights(weights, references)
    values: dict[str, float] = {}
    mins, notes = [], []
    if sine:
        values.update(sine_values(full, sine))
    if road is not None:
        v = road_values(full, road, tyre_damping=tyre_damping)
        mins.append(v.pop("min_ride_height"))
        values.update(v)
    if kerb is not None:
        v = kerb_values(full, kerb)
        mins.append(v.pop("min_ride_height"))
        for k in [k for k in v if k.startswith("min_clearance_")]:
            v[k] = min(v[k], values.get(k, np.inf))
        values.update(v)
        if not v["settled"]:
            notes.append("kerb strike: the contact loads had not settled by the end of the run")
    if mins:
        values["min_ride_height"] = float(max(mins))
    for r in runs:
        notes.extend(run_notes(r))
    scores = {n: values[n] / ref[n] for n in SCORE_NAMES if n in values and ref[n]}
    speed = runs[0].speed if runs else float("nan")
    return FullRigIndexes(speed, values, scores, w, ref, overall_index(scores, w), tuple(notes))


@dataclass(frozen=True, eq=False)
class FullRigTest:
    """The runs of one full car at one speed and their indexes."""

    road: RigRun | None
    sine: dict | None  # pattern name -> SteppedSine
    kerb: RigRun | None
    indexes: FullRigIndexes
    options: dict = field(default_factory=dict)


def full_rig_test(
    full: FullCar,
    speed: float,
    *,
    inputs: tuple[str, ...] = RUN_KINDS,
    road=None,
    coherency="isotropic",
    road_duration: float = 60.0,
    seed: int = 0,
    road_scale: float = 1.0,
    profile=None,
    sine_freq=DEFAULT_SINE_FREQ,
    sine_amplitude: float = 5e-4,
    sine_velocity: float | None = None,
    kerb_side: str = "left",
    kerb_height: float = 0.025,
    kerb_ramp: float = 0.2,
    kerb_settle: float = 2.5,
    aero="map",
    step: float = 1e-3,
    weights: Mapping[str, float] | None = None,
    references: Mapping[str, float] | None = None,
    tyre_damping=None,
    compiled: bool | None = None,
) -> FullRigTest:
    """The full car's rig test at one speed: two-track road, stepped sines, kerb strike.

    ``road`` defaults to ISO 8608 class C on both tracks of coherency ``coherency``; ``profile``
    (:func:`~aeroride.core.fullcar.inputs.profile_tracks`) replaces it by two measured tracks.
    The stepped sines run the heave, pitch, roll and warp patterns at ``sine_freq`` [Hz] with
    posts of ``sine_amplitude`` [m], or of a constant peak velocity ``sine_velocity`` [m/s]
    (amplitude v / (2 pi f), the half car's sweep); the kerb strike is the seed's, on
    ``kerb_side`` (``both``: the half car's), ``kerb_height`` [m] over ``kerb_ramp`` [m] of
    road, recorded ``kerb_settle`` [s] after the rear strike. ``aero`` and ``step`` [s] as
    :func:`~aeroride.core.fullcar.rig.rig_run`; ``compiled`` the numba-compiled RK4 (default
    when numba is installed) or the interpreter.
    """
    from aeroride.core.road import iso8608

    unknown = set(inputs) - set(RUN_KINDS)
    if unknown or not inputs:
        raise InputError(f"rig inputs {inputs}: expected some of {', '.join(RUN_KINDS)}")
    check_weights(weights, references)  # refused before anything runs
    kw = dict(aero=aero, step=step, compiled=compiled)
    road_run = sine_res = kerb_run = None
    if "road" in inputs:
        inp = profile or road_tracks(
            full, iso8608("C") if road is None else road, speed, coherency=coherency,
            duration=road_duration, seed=seed, scale=road_scale,
        )  # fmt: skip
        road_run = rig_run(full, speed, inp, **kw)
    if "sine" in inputs:
        f = np.asarray(sine_freq, dtype=float)
        amp = sine_amplitude if sine_velocity is None else sine_velocity / (2 * np.pi * f)
        sine_res = sines(full, speed, SINE_PATTERNS, f, amplitude=amp, aero=aero, max_step=step,
                         compiled=compiled)  # fmt: skip
    if "kerb" in inputs:
        inp = kerb_tracks(full, speed, side=kerb_side, height=kerb_height, ramp_length=kerb_ramp,
                          settle=kerb_settle)  # fmt: skip
        kerb_run = rig_run(full, speed, inp, **kw)
    idx = full_rig_indexes(full, road=road_run, sine=sine_res, kerb=kerb_run, weights=weights,
                           references=references, tyre_damping=tyre_damping)  # fmt: skip
    if not np.isfinite(idx.speed):
        idx = FullRigIndexes(float(speed), *list(idx.__dict__.values())[1:])
    from aeroride.core.fullcar.rig import rig_aero

    opts = {"kerb_side": kerb_side, "aero": rig_aero(aero).mode}
    return FullRigTest(road_run, sine_res, kerb_run, idx, opts)
