"""Result objects to plain data (JSON, CSV) in engineering units: the edge's one mapping."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from aeroride import __version__
from aeroride.core.conventions import to_kph
from aeroride.core.quasistatic import AXLES
from aeroride.core.stability import stability_index
from aeroride.io.outputs import write_file


def plain(x):
    """numpy to plain Python; NaN and inf become None (null in JSON)."""
    if isinstance(x, dict):
        return {k: plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return plain(x.tolist())
    if isinstance(x, np.bool_ | bool):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        x = float(x)
        return x if math.isfinite(x) else None
    return x


def _axles(arr, scale=1.0):
    return {ax: np.asarray(arr)[:, i] * scale for i, ax in enumerate(AXLES)}


def _kph(v):
    return None if v is None else to_kph(v)


def sweep_dict(sw) -> dict:
    """The quasi-static sweep as a dict (the keys of ``sweep.json``); arrays are per speed."""
    return plain(
        {
            "car": sw.car.name,
            "speed_kph": sw.speed_kph,
            "ride_height_mm": _axles(sw.ride_height, 1e3),
            "ride_height_drop_mm": _axles(sw.ride_height_drop, 1e3),
            "suspension_travel_mm": _axles(sw.wheel_travel, 1e3),
            "spring_travel_mm": _axles(sw.spring_travel, 1e3),
            "tyre_deflection_mm": _axles(sw.tyre_deflection, 1e3),
            "bump_stop_force_N": _axles(sw.bump_stop_force),
            "bump_stop_in_contact": _axles(sw.bump_stop_contact),
            "axle_rate_N_per_mm": _axles(sw.axle_rate, 1e-3),
            "axle_downforce_N": _axles(sw.axle_downforce),
            "contact_load_N": _axles(sw.contact_load),
            "downforce_N": sw.downforce,
            "aero_balance_front": sw.balance,
            "cz": sw.cz,
            "czf": sw.czf,
            "czr": sw.czr,
            "cm": sw.cm,
            "pitch_deg": np.degrees(sw.pitch),
            "bump_stop_contact_kph": {
                ax: _kph(v) for ax, v in zip(AXLES, sw.bump_stop_contact_speed, strict=True)
            },
            "ground_contact_kph": _kph(sw.ground_contact_speed),
            "warnings": list(sw.warnings),
        }
    )


def analysis_dict(res) -> dict:
    """The whole analysis as a dict (the keys of ``analysis.json``); arrays are per speed."""
    out = sweep_dict(res.sweep)
    resp, md = res.response, res.modes
    out.update(
        plain(
            {
                "aeroride_version": __version__,
                "road": {
                    "name": getattr(resp.road, "name", ""),
                    "level_m3": resp.road.level,
                    "waviness": resp.road.waviness,
                },
                "band_Hz": [float(resp.freq[0]), float(resp.freq[-1])],
                "frequency_points": int(resp.freq.size),
                "grid_change": resp.grid_change,
                "contact_load_rms_N": _axles(resp.rms),
                "contact_load_rms_share": _axles(resp.rms_share),
                "lift_off_risk": _axles(resp.lift_off_risk),
                "linearisation": getattr(res, "linearisation", "tangent"),
                "liftoff_probability": _axles(res.liftoff_probability),
                "bump_stop_probability": _axles(res.bump_stop_probability),
                "ride_height_rms_mm": _axles(res.ride_height_rms, 1e3),
                "ride_height_min_3sigma_mm": _axles(res.ride_height.min_ride_height, 1e3),
                "ground_contact_probability": _axles(res.ground_contact_probability),
                "ground_clearance_mm": res.sweep.car.ground_clearance * 1e3,
                "rms_valid": resp.valid,
                "modes": _modes(md),
                "unstable_kph": md.unstable_kph,
                "circuits": {
                    c.name: {"v_min_kph": to_kph(c.v_min), "v_max_kph": to_kph(c.v_max)}
                    for c in res.rhpi.circuits
                },
                "circuit_data": {c.name: circuit_dict(c, resp.road) for c in res.rhpi.circuits},
                "rhpi": {
                    c.name: dict(zip(res.rhpi.COLUMNS, res.rhpi.index[i], strict=True))
                    for i, c in enumerate(res.rhpi.circuits)
                },
                "rhpi_mean_N": {
                    c.name: dict(zip(res.rhpi.COLUMNS, res.rhpi.mean[i], strict=True))
                    for i, c in enumerate(res.rhpi.circuits)
                },
                "stability": {
                    c.name: stability_index(
                        res.modes, c, v_physical=res.sweep.ground_contact_speed
                    ).as_dict()
                    for c in res.rhpi.circuits
                },
                "rhpi_t_N": {
                    c.name: dict(zip(res.rhpi.COLUMNS, res.rhpi.time_weighted[i], strict=True))
                    for i, c in enumerate(res.rhpi.circuits)
                },
                "warnings": list(res.warnings),
                "notes": list(getattr(resp, "notes", ())),
                "aero_datum": res.sweep.car.aero.datum,
                "tyre_contact_length_mm": contact_lengths_mm(res.sweep.car),
            }
        )
    )
    return out


def _modes(md) -> list[list[dict]]:
    """Per speed, each mode's name, natural frequency [Hz] and damping ratio."""
    return [
        [
            {
                "name": name,
                "frequency_Hz": md.frequency[i, j],
                "damping_ratio": md.damping_ratio[i, j],
            }
            for j, name in enumerate(md.names)
        ]
        for i in range(md.speed.size)
    ]


def contact_lengths_mm(car) -> dict[str, float]:
    """The tyre contact lengths of the road filter per axle [mm] (0: point contact)."""
    return {ax: 1e3 * getattr(car, ax).tyre_contact_length for ax in AXLES}


def road_dict(road) -> dict:
    """A road's name, ISO 8608 level [m^3] and waviness."""
    return {"name": getattr(road, "name", ""), "level_m3": road.level, "waviness": road.waviness}


def circuit_dict(c, common_road) -> dict:
    """A circuit: its window, Table 1 statistics, road (of RHPI_t) and speed distribution."""
    d = c.speed_distribution
    return plain(
        {
            "v_min_kph": to_kph(c.v_min),
            "v_max_kph": to_kph(c.v_max),
            "v_median_kph": _kph(c.v_median),
            "v_apex_min_avg_kph": _kph(c.v_apex_min_avg),
            "aero_configuration": c.aero_configuration,
            "roughness": c.roughness,
            "turns": c.turns,
            "source": c.source,
            "road": road_dict(common_road if c.road is None else c.road),
            "own_road": c.road is not None,
            "speed_bins_kph": np.round(to_kph(np.asarray(d.bin_edges)), 9),
            "time_share": d.time_share,
        }
    )


def write_atomic(path, text: str) -> Path:
    """Write text to path through the path (:func:`aeroride.io.outputs.write_file`).

    A regular file is replaced atomically, keeping its permissions; a symlink's target is
    written; ``/dev/null`` or a pipe receives the text as a stream and is never replaced.
    """
    return write_file(path, text)


def write_json(path, data: dict) -> Path:
    """Write ``data`` as indented JSON (:func:`write_atomic`)."""
    return write_atomic(path, json.dumps(data, indent=2) + "\n")


def sweep_rows(sw) -> tuple[list[str], list[list]]:
    """The sweep as a CSV table (header, rows) in engineering units: the columns of
    ``SweepResult.to_dataframe()`` (:meth:`~aeroride.core.quasistatic.SweepResult.columns`),
    six significant digits, bump-stop contact as 0/1."""
    table = sw.columns()
    cols = [np.asarray(v, dtype=float) for v in table.values()]
    rows = [[f"{c[i]:.6g}" for c in cols] for i in range(sw.speed.size)]
    return list(table), rows


def write_csv(path, header, rows) -> Path:
    """Write a CSV table, the header first (:func:`write_atomic`)."""
    import io

    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(header)
    w.writerows(rows)
    return write_atomic(path, buf.getvalue())


def full_car_dict(res) -> dict:
    """A full-car analysis (:func:`aeroride.core.fullcar.analyze_full`) as plain JSON values:
    per speed and per circuit, corners FL, FR, RL, RR; what ``analyze-full --json`` and the
    full-car report's analysis.json write."""
    import numpy as np

    from aeroride.core.fullcar.car import CORNERS

    resp, r, rh = res.response, res.rhpi, res.ride_height

    def clean(a):
        return plain(np.ravel(a))  # a flat list, NaN and inf as None

    def road_name(circ) -> str:
        road = resp.road if circ.road is None else circ.road
        return str(getattr(road, "name", "") or "road")

    return plain(
        {
            "car": res.sweep.full_car.car.name,
            "linearisation": res.linearisation,
            "corners": list(CORNERS),
            "speed_kph": clean(resp.speed_kph),
            "rms_corner_N": [clean(row) for row in resp.rms_corner],
            "rms_axle_N": [clean(row) for row in resp.rms_axle],
            "modes": {n: clean(res.modes.frequency[:, j]) for j, n in enumerate(res.modes.names)},
            # the dynamic ride height above the road per speed and corner (core/fullcar/clearance)
            "ride_height_mm": [clean(row) for row in 1e3 * rh.mean],
            "ride_height_rms_mm": [clean(row) for row in 1e3 * rh.rms],
            "ride_height_min_3sigma_mm": [clean(row) for row in 1e3 * rh.min_ride_height],
            "ground_contact_probability": [clean(row) for row in rh.ground_contact_probability],
            "ground_clearance_mm": rh.ground_clearance * 1e3,
            "ride_height_grid_change": rh.grid_change,
            "rhpi": {
                circ.name: {
                    "corner": clean(r.corner[i]),
                    "axle": clean(r.axle[i]),
                    "car": float(r.car[i]),
                    "road": road_name(circ),
                    "rhpi_t_corner_N": clean(r.corner_t[i]),
                    "rhpi_t_axle_N": clean(r.axle_t[i]),
                    "rhpi_t_car_N": float(r.car_t[i]),
                }
                for i, circ in enumerate(r.circuits)
            },
            "warnings": list(res.warnings),
        }
    )
