"""The Road Holding Performance Index (seed section 4, Figs. 8, 10, 14) and its time-weighted form.

Two indexes per circuit, per axle and for the whole car (front/rear average); lower is better:

* the seed's **window integral** ``RHPI``: the integral of the contact-load RMS over the circuit's
  speed window [v_min, v_max], speed in km/h (unit N*km/h), on the analysis road. It weights
  every speed of the window equally and is kept to reproduce the seed. The window mean
  (RHPI / window width, in N) compares circuits of different speed ranges.
* the **time-weighted** ``RHPI_t = sum over speed bins of RMS(V) * time share(V)`` [N]: the
  contact-load RMS the tyre sees on average over a lap, on the circuit's own road. The RMS is
  averaged over each bin of the circuit's speed distribution (the piecewise-linear RMS between
  grid speeds, integrated exactly), so a uniform distribution over the window gives the window
  mean, and a distribution in one narrow bin gives the RMS at that speed.

A circuit is valid when the analysed speeds cover its window and the speeds its distribution
spends time at, and the RMS is valid (stable linear model, car off the ground) at every grid
speed either index touches. :func:`rhpi` either raises on the first invalid circuit
(``on_invalid="raise"``, the default) or indexes the valid ones and returns the others with their
reasons in :attr:`RhpiResult.skipped` (``on_invalid="skip"``): the one policy every command uses.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from aeroride.core.quasistatic import KPH
from aeroride.core.response import ResponseResult
from aeroride.core.road import Road, RoadPSD
from aeroride.core.speed_distribution import SpeedDistribution
from aeroride.errors import CircuitError, InputError, WindowError

__all__ = [
    "Circuit",
    "RhpiResult",
    "WindowError",
    "bin_average",
    "rescaled_response",
    "rhpi",
    "road_key",
    "time_weighted",
    "window_error",
    "window_integral",
]


@dataclass(frozen=True)
class Circuit:
    """A circuit: its speed window, the time its car spends at each speed and its road.

    Parameters
    ----------
    name : str
    v_min, v_max : float
        The speed window [m/s] of the seed's window integral (kept for reproduction).
    v_median : float, optional
        Time-weighted median speed [m/s] (Table 1).
    v_apex_min_avg : float, optional
        Average of the minimum apex speeds [m/s] (Table 1).
    aero_configuration : str
        Aero configuration name ("High downforce", ...), carried for the user.
    roughness : str
        Table 1's roughness level ("low", "medium", "high") where known.
    turns : int, optional
    distribution : SpeedDistribution, optional
        Time share per speed bin; default uniform over the window (the window integral's own
        weighting, so ``RHPI_t`` is then the window mean).
    road : RoadPSD, optional
        The circuit's own road (an ISO 8608 class, a measured profile's PSD); default the
        analysis road.
    source : str
        Where the circuit comes from ("Table 1", "lap simulation on Spa's racing line", ...).
    """

    name: str
    v_min: float  # [m/s] lowest speed of the window
    v_max: float  # [m/s] highest speed of the window
    v_median: float | None = None  # [m/s]
    v_apex_min_avg: float | None = None  # [m/s] average minimum speed at the apexes
    aero_configuration: str = ""
    roughness: str = ""
    turns: int | None = None  # [-] number of corners, when known
    distribution: SpeedDistribution | None = field(default=None, compare=False, hash=False)
    road: RoadPSD | None = field(default=None, compare=False, hash=False)
    source: str = ""

    def __post_init__(self) -> None:
        if not (0 <= self.v_min < self.v_max < np.inf):
            raise CircuitError(f"circuit {self.name!r}: expected 0 <= v_min < v_max (finite)")
        if self.distribution is not None and not isinstance(self.distribution, SpeedDistribution):
            raise CircuitError(f"circuit {self.name!r}: distribution must be a SpeedDistribution")
        if self.road is not None and not isinstance(self.road, RoadPSD):
            raise CircuitError(f"circuit {self.name!r}: road must be a RoadPSD (aeroride.iso8608)")

    @property
    def speed_distribution(self) -> SpeedDistribution:
        """The distribution, or the uniform one over the window when none is given."""
        if self.distribution is not None:
            return self.distribution
        edges = np.linspace(self.v_min, self.v_max, 2)
        return SpeedDistribution(edges, np.ones(1), name=self.name, source="uniform over window")

    @property
    def support(self) -> tuple[float, float]:
        """Lowest and highest speed [m/s] of the bins where the distribution spends time."""
        d = self.speed_distribution
        used = np.flatnonzero(np.asarray(d.time_share) > 0)
        e = np.asarray(d.bin_edges, dtype=float)
        return float(e[used[0]]), float(e[used[-1] + 1])

    @property
    def top_speed(self) -> float:
        """The highest speed [m/s] either index needs analysed."""
        return max(self.v_max, self.support[1])


def road_key(road):
    """A dictionary key for a road: the road itself when hashable (equal ISO roads share it),
    else its identity (a measured road holds arrays)."""
    try:
        hash(road)
    except TypeError:
        return ("id", id(road))
    return road


def rescaled_response(resp: ResponseResult, road) -> ResponseResult | None:
    """``resp`` moved onto another power-law road of the same shape, or None if it is not one.

    The contact-load response is linear in the road: on a road whose PSD is ``k`` times the
    analysed one at every frequency (an ISO 8608 road of the same waviness and ``n0``, another
    level) the variance is ``k`` times, on the same converged grid. This is exact, and saves a
    response per road where only the level differs (a setup study over Table 1's roughness).
    The result has no warnings of its own (those of ``resp`` are about the analysis road).
    """
    base = resp.road
    if not (isinstance(road, Road) and isinstance(base, Road)):
        return None
    if road.waviness != base.waviness or road.n0 != base.n0 or not base.level > 0:
        return None
    k = road.level / base.level
    return dataclasses.replace(resp, road=road, variance=resp.variance * k, warnings=())


@dataclass(frozen=True)
class RhpiResult:
    """RHPI per circuit. Arrays are (n_circuits, 3) with columns (front, rear, average).

    ``skipped`` holds the circuits left out by ``rhpi(..., on_invalid="skip")``, each with the
    reason it is not valid; they have no row in the arrays.
    """

    circuits: tuple[Circuit, ...]
    index: np.ndarray  # [N*km/h] integral of the RMS over the window
    mean: np.ndarray  # [N] window-mean RMS
    skipped: tuple[tuple[Circuit, str], ...] = ()
    time_weighted: np.ndarray | None = None  # [N] RHPI_t, the time-weighted RMS

    COLUMNS = ("front", "rear", "average")

    def __post_init__(self) -> None:
        if self.time_weighted is None:
            object.__setattr__(self, "time_weighted", np.full_like(self.index, np.nan))

    def as_dict(self) -> dict:
        tw = np.asarray(self.time_weighted)
        return {
            c.name: {
                "rhpi": dict(zip(self.COLUMNS, map(float, self.index[i]), strict=True)),
                "mean_N": dict(zip(self.COLUMNS, map(float, self.mean[i]), strict=True)),
                "rhpi_t_N": dict(zip(self.COLUMNS, map(float, tw[i]), strict=True)),
            }
            for i, c in enumerate(self.circuits)
        }

    def to_dataframe(self):
        from aeroride.core.frames import pandas

        pd = pandas()

        rows = []
        tw = np.asarray(self.time_weighted)
        for i, c in enumerate(self.circuits):
            row = {"circuit": c.name, "v_min_kph": c.v_min / KPH, "v_max_kph": c.v_max / KPH}
            for j, col in enumerate(self.COLUMNS):
                row[f"rhpi_{col}"] = self.index[i, j]
                row[f"mean_{col}_N"] = self.mean[i, j]
                row[f"rhpi_t_{col}_N"] = tw[i, j]
            rows.append(row)
        return pd.DataFrame(rows)


def window_integral(speed_kph, values, v_lo_kph: float, v_hi_kph: float) -> np.ndarray:
    """Trapezoidal integral of ``values`` (n, ...) over [v_lo, v_hi] in km/h.

    The window's ends are interpolated linearly between grid speeds.
    """
    v = np.asarray(speed_kph, dtype=float)
    y = np.asarray(values, dtype=float)
    inner = (v > v_lo_kph) & (v < v_hi_kph)
    ends = np.stack(
        [np.array([np.interp(v_lo_kph, v, col), np.interp(v_hi_kph, v, col)]) for col in y.T],
        axis=1,
    )
    vv = np.concatenate([[v_lo_kph], v[inner], [v_hi_kph]])
    yy = np.concatenate([ends[:1], y[inner], ends[1:]])
    return np.trapezoid(yy, vv, axis=0)


def _primitive(v: np.ndarray, y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Integral from v[0] to each x of the piecewise-linear y(v), exactly; (len(x), k)."""
    h = np.diff(v)
    cum = np.concatenate(
        [np.zeros((1, y.shape[1])), np.cumsum(0.5 * h[:, None] * (y[1:] + y[:-1]), axis=0)]
    )
    i = np.clip(np.searchsorted(v, x, side="right") - 1, 0, v.size - 2)
    t = (x - v[i])[:, None]
    slope = (y[i + 1] - y[i]) / h[i][:, None]
    return cum[i] + y[i] * t + 0.5 * slope * t**2


def bin_average(speed, values, bin_edges) -> np.ndarray:
    """Mean of the piecewise-linear ``values`` (n, k) over each speed bin, (m, k).

    Parameters
    ----------
    speed : (n,) array
        Ascending grid speeds [any unit, the same as ``bin_edges``].
    values : (n, k) array
        Values at the grid speeds.
    bin_edges : (m+1,) array
        Ascending bin edges inside the grid.
    """
    v = np.asarray(speed, dtype=float)
    y = np.asarray(values, dtype=float).reshape(v.size, -1)
    e = np.asarray(bin_edges, dtype=float)
    f = _primitive(v, y, e)
    return np.diff(f, axis=0) / np.diff(e)[:, None]


def time_weighted(speed_kph, rms, dist: SpeedDistribution) -> np.ndarray:
    """``sum_k share_k * mean RMS over bin k`` (k,): the time-weighted RMS [N].

    Bins without time are left out (they may lie outside the grid).
    """
    share = np.asarray(dist.time_share, dtype=float)
    used = np.flatnonzero(share > 0)
    e = np.asarray(dist.bin_edges, dtype=float)[used[0] : used[-1] + 2] / KPH
    avg = bin_average(speed_kph, rms, e)
    return share[used[0] : used[-1] + 1] @ avg


def _span_error(resp: ResponseResult, lo: float, hi: float, what: str) -> str | None:
    """Why the speeds lo..hi [km/h] cannot be indexed on ``resp`` ('what' names them)."""
    v = resp.speed_kph
    if lo < v[0] - 1e-9 or hi > v[-1] + 1e-9:
        return (
            f"{what} {lo:.0f}-{hi:.0f} km/h is outside the analysed speeds "
            f"{v[0]:.0f}-{v[-1]:.0f} km/h"
        )
    first = int(np.searchsorted(v, lo, side="right")) - 1
    last = min(int(np.searchsorted(v, hi, side="left")), v.size - 1)
    touched = (v >= v[max(first, 0)]) & (v <= v[last])
    if resp.valid[touched].all():
        return None
    bad = v[touched & ~resp.valid]
    inside = bad[(bad >= lo - 1e-9) & (bad <= hi + 1e-9)]
    edge = bad[(bad < lo - 1e-9) | (bad > hi + 1e-9)]  # grid speeds that cover the window's ends
    grid = ", ".join(f"{x:.0f}" for x in edge)
    cover = (
        f"the grid speed {grid} km/h that covers its end"
        if edge.size == 1
        else f"the grid speeds {grid} km/h that cover its ends"
    )
    if inside.size == 0:
        head = f"no valid contact-load RMS on its {what} {lo:.0f}-{hi:.0f} km/h: at {cover}"
    else:
        at = ", ".join(f"{x:.0f}" for x in inside)
        if inside.size > 4:
            at = f"{inside.size} speeds from {inside[0]:.0f} to {inside[-1]:.0f}"
        more = f", and at {cover}" if edge.size else ""
        head = f"no valid contact-load RMS at {at} km/h inside its {what} {lo:.0f}-{hi:.0f} km/h"
        head += more
    return f"{head} ({_invalid_reason(resp, touched & ~resp.valid)})"


def _invalid_reason(resp: ResponseResult, bad: np.ndarray) -> str:
    """Why the speeds ``bad`` (bool mask) have no valid RMS: unstable, on the ground, or both
    (the generic words for a response that carries neither its sweep nor its modes)."""
    linear, modes = getattr(resp, "linear", None), getattr(resp, "modes", None)
    if linear is None or modes is None:
        return "unstable or on the ground"
    sw = linear.sweep
    reasons = []
    ground = np.asarray(sw.grounded_from_contact)[bad]
    if ground.any():
        first = float(resp.speed_kph[np.flatnonzero(np.asarray(sw.grounded_from_contact))[0]])
        clearance = 1e3 * sw.car.ground_clearance
        reasons.append(
            f"on the ground: the ride height reaches the {clearance:.1f} mm clearance from "
            f"{first:.0f} km/h"
        )
    if np.asarray(modes.unstable)[bad].any():
        reasons.append("the linear model is unstable")
    return "; ".join(reasons) or "unstable or on the ground"


def window_error(
    resp: ResponseResult, circuit: Circuit, own: ResponseResult | None = None
) -> str | None:
    """Why ``circuit`` cannot be indexed, or None if it can.

    Parameters
    ----------
    resp : ResponseResult
        The contact-load response on the analysis road (its speeds [km/h], RMS and validity):
        the window integral's.
    circuit : Circuit
        The circuit whose window and distribution [m/s] are checked.
    own : ResponseResult, optional
        The response on the circuit's own road (``RHPI_t``'s); default ``resp``.
    """
    why = _span_error(resp, circuit.v_min / KPH, circuit.v_max / KPH, "window")
    if why is None:
        lo, hi = circuit.support
        why = _span_error(resp if own is None else own, lo / KPH, hi / KPH, "speed distribution")
        if why is not None and own is not None and circuit.road is not None:
            why += f" on its road {getattr(circuit.road, 'name', '')}".rstrip()
    return None if why is None else f"circuit {circuit.name!r}: {why}"


def own_response(
    resp, circuit: Circuit, road_responses, where: str = "rhpi()", by: str = "aeroride.analyze()"
):
    """The response of ``circuit``'s RHPI_t: ``resp`` on the analysis road, or the one of
    ``road_responses`` on its own road; None when it has its own road and none is given.

    The half car's and the full car's alike (``where`` and ``by`` name the caller and what
    computes the responses in the error).
    """
    if circuit.road is None:
        return resp
    if road_responses is None:
        return None
    key = road_key(circuit.road)
    if key not in road_responses:
        raise InputError(
            f"{where}: circuit {circuit.name!r}: road_responses holds no response on its road "
            f"{getattr(circuit.road, 'name', '')!r} ({by} computes them)"
        )
    return road_responses[key]


def rhpi(
    resp: ResponseResult,
    circuits,
    *,
    on_invalid: Literal["raise", "skip"] = "raise",
    road_responses: Mapping | None = None,
) -> RhpiResult:
    """RHPI (window integral) and RHPI_t (time-weighted) of each circuit.

    Parameters
    ----------
    resp : ResponseResult
        Contact-load RMS [N] per speed [km/h] and its validity, on the analysis road.
    circuits : iterable of Circuit
        The circuits to index, in order.
    on_invalid : {"raise", "skip"}
        What an invalid circuit does (window or distribution outside the analysed speeds, or
        over a speed without a valid RMS): ``"raise"`` a :class:`WindowError`; ``"skip"`` leave
        it out of the arrays and list it with its reason in :attr:`RhpiResult.skipped`. Never
        silently clipped.
    road_responses : mapping, optional
        ``{road_key(road): ResponseResult}`` for the circuits with their own road, on the same
        speeds as ``resp``. Without it, ``RHPI_t`` of a circuit with its own road is NaN (not
        computed); the window integral never needs it.

    Returns
    -------
    RhpiResult
        RHPI [N*km/h], window mean [N] and RHPI_t [N] of the indexed circuits.

    Raises
    ------
    WindowError
        With ``on_invalid="raise"``, at the first circuit that is not valid.
    """
    if on_invalid not in ("raise", "skip"):
        raise InputError(f'on_invalid: expected "raise" or "skip", got {on_invalid!r}')
    kept, own, skipped = [], [], []
    for c in circuits:
        r = own_response(resp, c, road_responses)
        reason = window_error(resp, c, r)
        if reason is None:
            kept.append(c)
            own.append(r)
        elif on_invalid == "raise":
            raise WindowError(reason)
        else:
            skipped.append((c, reason))
    v = resp.speed_kph
    out = np.empty((len(kept), 3))
    tw = np.empty((len(kept), 3))
    for i, c in enumerate(kept):
        out[i, :2] = window_integral(v, np.nan_to_num(resp.rms), c.v_min / KPH, c.v_max / KPH)
        r = own[i]
        tw[i, :2] = (
            np.nan
            if r is None
            else time_weighted(r.speed_kph, np.nan_to_num(r.rms), c.speed_distribution)
        )
    out[:, 2] = out[:, :2].mean(axis=1)
    tw[:, 2] = tw[:, :2].mean(axis=1)
    widths = np.array([(c.v_max - c.v_min) / KPH for c in kept]).reshape(-1, 1)
    return RhpiResult(
        circuits=tuple(kept),
        index=out,
        mean=out / widths,
        skipped=tuple(skipped),
        time_weighted=tw,
    )
