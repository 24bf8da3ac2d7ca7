"""Setup studies: designs over car-file keys and the evaluation of many cars (seed section 5).

A study evaluates many setups of one car with the method of :func:`aeroride.core.analysis.analyze`
(sweep, linearisation, contact-load response on a converged frequency grid, RHPI per circuit) and
keeps per setup only what a comparison needs: the contact-load RMS per speed, the RHPI per
circuit and, optionally, a few quasi-static curves (aero coefficients, axle rates, ride heights).
No frequency response is kept, so a study of 10 000 setups holds a few MB.

The designs here are plain data: dicts of key -> level. What a key and a level mean (a car-file
path and a value with its unit) is the business of the edge, :mod:`aeroride.io.variations`; the
study receives a function ``make_car(setup) -> Car``.

Evaluation
----------
Each setup goes through the core pipeline on its own: :func:`~aeroride.core.quasistatic.sweep`,
:func:`~aeroride.core.linear.linearise`, :func:`~aeroride.core.response.response` (vectorised
over speeds and frequencies, on the grid that setup's own analysis converges on) and
:func:`~aeroride.core.rhpi.rhpi`, circuit by circuit: the results are those of ``analyze``.
Stacking the linear models of many setups into one batch was measured and dropped: with 16 setups
the batch's work arrays (~100 MB) fall out of the cache and it ran three times slower per setup
than one setup at a time, so setups are spread over processes instead.

Large designs are split into chunks evaluated by worker processes (a persistent pool) or on a
Dask cluster (:func:`aeroride.parallel.map_items`, chunks sized from the workers or the cluster's
threads); chunks are submitted a few at a time. A chunk carries the setups (not cars: each worker
builds its cars with ``make_car``) and comes back as a few arrays per chunk, written into the
result arrays as they arrive.

Public API: :func:`run_study` evaluates setups (in this process, on workers or on Dask);
:func:`evaluate` is an older name for the in-process case. The designs are bounded before they
are built: more than :data:`MAX_SETUPS` setups raise a :class:`~aeroride.errors.LimitError`.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from aeroride.core.car import Car
from aeroride.core.clearance import ground_contact_warnings, ride_height_statistics
from aeroride.core.quasistatic import KPH, sweep
from aeroride.core.response import DEFAULT_BAND, response
from aeroride.core.rhpi import Circuit, RhpiResult, rescaled_response, rhpi, road_key
from aeroride.core.road import iso8608
from aeroride.core.stability import COMBINED_WEIGHTS, onset_speed, stability_index
from aeroride.errors import AeroRideError, LimitError, StudyError
from aeroride.parallel import map_items

__all__ = [
    "MAX_SETUPS",
    "StudyError",
    "StudyResult",
    "evaluate",
    "full_factorial",
    "latin_hypercube",
    "one_at_a_time",
    "rank_value",
    "run_study",
]


MAX_SETUPS = 100_000  # setups of one study: about 10 min on 2 cores (10 000 setups a minute)


def check_size(n: int, what: str, limit: int | None = MAX_SETUPS) -> None:
    """Raise a :class:`LimitError` before a design of ``n`` setups above ``limit`` is built."""
    if limit is not None and n > limit:
        raise LimitError(
            f"{what} of {n:,} setups is above the limit of {limit:,} setups (about a minute "
            f"per 10 000 setups on 2 cores); use fewer levels or setups, or split the study "
            f"(in Python: limit=None)"
        )


# --------------------------------------------------------------------------------------------
# Designs


def one_at_a_time(levels: Mapping[str, Sequence]) -> list[dict]:
    """Each level of each key on its own, around the baseline (the empty setup first).

    ``one_at_a_time({"a": [1, 2], "b": [3]})`` is ``[{}, {"a": 1}, {"a": 2}, {"b": 3}]``.
    """
    out: list[dict] = [{}]
    for key, values in levels.items():
        out.extend({key: v} for v in values)
    return out


def full_factorial(levels: Mapping[str, Sequence], *, limit: int | None = MAX_SETUPS) -> list[dict]:
    """Every combination of the levels of the keys (the first key varies slowest).

    Raises a :class:`~aeroride.errors.LimitError` before building more than ``limit`` setups.
    """
    keys = list(levels)
    if not keys:
        return [{}]
    values = [list(v) for v in levels.values()]
    check_size(math.prod(len(v) for v in values), "a full factorial", limit)
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*values)]


def latin_hypercube(
    ranges: Mapping[str, tuple[float, float]],
    n: int,
    *,
    seed: int | None = 0,
    limit: int | None = MAX_SETUPS,
) -> list[dict]:
    """A Latin-hypercube sample of ``n`` setups over the ranges ``key -> (low, high)``.

    Uses :class:`scipy.stats.qmc.LatinHypercube` (one stratum per setup in every key), seeded so
    that a design is reproducible.
    """
    from scipy.stats import qmc

    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise StudyError(f"a Latin hypercube needs an integer of at least 1 setup, got {n!r}")
    check_size(int(n), "a Latin hypercube", limit)
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise StudyError(f"the seed of a Latin hypercube must be an integer >= 0, got {seed!r}")
    if not ranges:
        raise StudyError("a Latin hypercube needs at least one key with a range")
    lo = np.array([float(r[0]) for r in ranges.values()])
    hi = np.array([float(r[1]) for r in ranges.values()])
    if np.any(~np.isfinite(lo) | ~np.isfinite(hi)) or np.any(hi <= lo):
        bad = [k for k, r in ranges.items() if not float(r[0]) < float(r[1])]
        raise StudyError(f"range of {bad[0] if bad else '?'}: expected LOW < HIGH")
    sample = qmc.LatinHypercube(d=lo.size, seed=seed).random(n)
    values = qmc.scale(sample, lo, hi)
    keys = list(ranges)
    return [dict(zip(keys, map(float, row), strict=True)) for row in values]


# --------------------------------------------------------------------------------------------
# Results


@dataclass(frozen=True)
class StudyResult:
    """Summaries of a study, one row per setup. Axis order: setup, then speed or circuit, then
    axle (front, rear) or RHPI column (front, rear, average).

    Setups that could not be evaluated (no equilibrium, an invalid car, a circuit window without
    valid RMS) have NaN rows and their reason in ``errors``; setup ``baseline`` is the reference of
    every change.
    """

    names: tuple[str, ...]  # (s,) setup names
    labels: tuple[str, ...]  # (s,) the variations as text
    groups: tuple[str, ...]  # (s,) family of a one-at-a-time variation ("front ride height")
    circuits: tuple[Circuit, ...]  # (c,)
    speed: np.ndarray  # [m/s] (n,)
    rms: np.ndarray  # [N] (s, n, 2) contact-load RMS, NaN where not valid
    index: np.ndarray  # [N*km/h] (s, c, 3) RHPI front, rear, average
    mean: np.ndarray  # [N] (s, c, 3) window-mean RMS
    frequency_points: np.ndarray  # (s,) points of each setup's converged grid (0: not run)
    errors: tuple[str, ...]  # (s,) "" when evaluated
    warnings: tuple[tuple[str, ...], ...]  # (s,) the analysis warnings of each setup
    cz: np.ndarray | None = None  # [-] (s, n) downforce coefficient
    czf: np.ndarray | None = None  # [-] (s, n) front axle share of Cz
    czr: np.ndarray | None = None  # [-] (s, n) rear axle share of Cz
    axle_rate: np.ndarray | None = None  # [N/m] (s, n, 2) tangent suspension wheel rate
    ride_height: np.ndarray | None = None  # [m] (s, n, 2) at the axles
    bump_stop_contact_speed: np.ndarray | None = None  # [m/s] (s, 2), NaN: no contact
    levels: Mapping[str, np.ndarray] | None = None  # design level per key (s,), NaN: baseline
    baseline: int = 0  # row of the reference setup
    window_errors: tuple[tuple[str, ...], ...] = ()  # (s,) why circuits got no RHPI (NaN)
    band: tuple[float, float] = DEFAULT_BAND  # [Hz] frequency band of the response
    time_weighted: np.ndarray | None = None  # [N] (s, c, 3) RHPI_t on each circuit's road
    stability: np.ndarray | None = None  # [-] (s, c) aero-stability index S, higher is better
    zeta_weighted: np.ndarray | None = None  # [-] (s, c) time-weighted body damping ratio
    zeta_worst: np.ndarray | None = None  # [-] (s, c) least body damping over the circuit
    margin: np.ndarray | None = None  # [-] (s, c) (onset - top speed) / top speed
    onset: np.ndarray | None = None  # [m/s] (s,) lowest unstable speed, NaN: none analysed
    # the dynamic ride height above the analysis road (aeroride.core.clearance), NaN: not valid
    ride_height_rms: np.ndarray | None = None  # [m] (s, n, 2) RMS about the mean
    ground_contact_probability: np.ndarray | None = None  # [-] (s, n, 2) P(h < clearance)

    COLUMNS = RhpiResult.COLUMNS

    @property
    def speed_kph(self) -> np.ndarray:
        return self.speed / KPH

    @property
    def size(self) -> int:
        return len(self.names)

    @property
    def ok(self) -> np.ndarray:
        """bool (s,): the setup was evaluated."""
        return np.array([not e for e in self.errors], dtype=bool)

    def reason(self, s: int) -> str:
        """Why setup ``s`` has no RHPI on some circuit: its error, or the first circuit's reason
        and how many more there are ("" if it has an RHPI on every circuit)."""
        if self.errors[s]:
            return self.errors[s]
        found = self.window_errors[s] if self.window_errors else ()
        more = f" (and {len(found) - 1} more circuits)" if len(found) > 1 else ""
        return found[0] + more if found else ""

    def require_comparison(self) -> None:
        """Raise a :class:`StudyError` when the study compares nothing: the baseline has no RHPI
        on any circuit, or no varied setup has one (a misspelt key, a wrong unit)."""
        base = self.baseline
        if not np.isfinite(self.index[base]).any():
            raise StudyError(
                f"the baseline could not be evaluated ({self.reason(base)}), so no setup can be "
                "compared with it"
            )
        others = [i for i in range(self.size) if i != base]
        if others and not np.isfinite(self.index[others]).any():
            raise StudyError(
                f"all {len(others)} varied setups failed, so nothing is compared with the "
                f"baseline; the first, {self.names[others[0]]}: {self.reason(others[0])}"
            )

    @property
    def change(self) -> np.ndarray:
        """RHPI minus the baseline's [N*km/h] (s, c, 3); negative is better."""
        return self.index - self.index[self.baseline]

    @property
    def change_pct(self) -> np.ndarray:
        """RHPI change from the baseline [%] (s, c, 3)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return 100.0 * self.change / self.index[self.baseline]

    @property
    def balance(self) -> np.ndarray | None:
        """Aero balance, front share of downforce [-] (s, n)."""
        if self.cz is None:
            return None
        with np.errstate(invalid="ignore", divide="ignore"):
            return self.czf / self.cz

    @property
    def combined(self) -> np.ndarray:
        """The combined road-holding and stability index J [-] (s, c), lower is better:
        ``w_r * RHPI / RHPI_baseline + w_s * (1 - S)`` with the average RHPI and
        :data:`~aeroride.core.stability.COMBINED_WEIGHTS` (as
        :func:`~aeroride.core.stability.combined_index`); NaN without an RHPI or an S."""
        if self.stability is None:
            return np.full(self.index.shape[:2], np.nan)
        w_r, w_s = COMBINED_WEIGHTS
        ref = self.index[self.baseline, :, 2]
        with np.errstate(invalid="ignore", divide="ignore"):
            rel = np.where(ref > 0, self.index[:, :, 2] / ref, np.nan)
        return w_r * rel + w_s * (1.0 - self.stability)

    def rank_combined(self) -> np.ndarray:
        """Rank of each setup per circuit by the combined index J (1 = best, lowest), (s, c)
        float; ties share a rank (competition ranking "1, 1, 3"), a setup without a value has
        none (NaN)."""
        return _ranks(self.combined)

    def best_combined(self) -> dict[str, str]:
        """The best setup's name per circuit by J (the first in setup order when tied);
        circuits without any J are left out."""
        return {k: v[0] for k, v in self.leaders_combined().items()}

    def leaders_combined(self) -> dict[str, list[str]]:
        """The names of rank 1 by J per circuit, several when tied."""
        return _leaders(self.names, self.rank_combined(), self.circuits)

    def _by(self, weighted: bool) -> np.ndarray:
        if not weighted:
            return self.index
        if self.time_weighted is None:
            return np.full_like(self.index, np.nan)
        return self.time_weighted

    def rank(self, column: str = "average", *, weighted: bool = False) -> np.ndarray:
        """Rank of each setup per circuit by RHPI, or by RHPI_t if ``weighted`` (1 = best,
        lowest), (s, c) float.

        Ties (equal within :data:`RANK_RTOL`) share the best rank of their group and the next
        rank skips (competition ranking "1, 1, 3"); a setup without a value (NaN) has no rank
        (NaN; :func:`rank_value` gives None).
        """
        j = self.COLUMNS.index(column)
        return _ranks(self._by(weighted)[:, :, j])

    def best(self, column: str = "average", *, weighted: bool = False) -> dict[str, str]:
        """The best setup's name per circuit by RHPI (or RHPI_t if ``weighted``), the first in
        setup order when tied; circuits where no setup has a value are left out."""
        return {k: v[0] for k, v in self.leaders(column, weighted=weighted).items()}

    def leaders(self, column: str = "average", *, weighted: bool = False) -> dict[str, list[str]]:
        """The names of rank 1 per circuit by RHPI (or RHPI_t), several when tied; circuits
        where no setup has a value are left out."""
        return _leaders(self.names, self.rank(column, weighted=weighted), self.circuits)

    def sensitivity(self, column: str = "average") -> tuple[np.ndarray, np.ndarray]:
        """Linear-regression sensitivities of the RHPI change to the design levels.

        Least squares per circuit of the RHPI change [%] on the levels scaled to [-1, 1] over
        their sampled range, with an intercept (the evaluated setups only).

        Returns
        -------
        effect : (k, c) array
            RHPI change [%] from the middle to the top of each key's range (half the low-to-high
            effect), keys in ``levels`` order.
        r2 : (c,) array
            Coefficient of determination of each circuit's fit.
        """
        if not self.levels:
            raise ValueError("the study has no numeric design levels (a Latin hypercube has)")
        j = self.COLUMNS.index(column)
        x = np.stack([np.asarray(v, dtype=float) for v in self.levels.values()], axis=1)
        use = self.ok & np.all(np.isfinite(x), axis=1)
        x = x[use]
        lo, hi = x.min(axis=0), x.max(axis=0)
        span = np.where(hi > lo, hi - lo, 1.0)
        z = 2.0 * (x - lo) / span - 1.0
        a = np.column_stack([np.ones(len(z)), z])
        y = self.change_pct[use][:, :, j]
        coef, *_ = np.linalg.lstsq(a, y, rcond=None)
        fit = a @ coef
        ss_res = ((y - fit) ** 2).sum(axis=0)
        ss_tot = ((y - y.mean(axis=0)) ** 2).sum(axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            r2 = np.where(ss_tot > 0, 1.0 - ss_res / ss_tot, np.nan)
        return coef[1:], r2

    def to_dataframe(self):
        """One row per setup and circuit (pandas, imported lazily)."""
        from aeroride.core.frames import pandas

        pd = pandas()

        rows = []
        rank = self.rank()
        change, pct = self.change, self.change_pct
        stab = self.stability if self.stability is not None else np.full(rank.shape, np.nan)
        comb = self.combined
        for s, name in enumerate(self.names):
            for c, circ in enumerate(self.circuits):
                row = {"setup": name, "variations": self.labels[s], "circuit": circ.name}
                for j, col in enumerate(self.COLUMNS):
                    row[f"rhpi_{col}"] = self.index[s, c, j]
                for j, col in enumerate(self.COLUMNS):
                    row[f"change_{col}"] = change[s, c, j]
                    row[f"change_{col}_pct"] = pct[s, c, j]
                row["rank"] = rank_value(rank[s, c])
                row["stability"], row["combined"] = stab[s, c], comb[s, c]
                row["error"] = self.errors[s]
                rows.append(row)
        return pd.DataFrame(rows)


RANK_RTOL = 1e-9  # [-] values equal within this relative tolerance tie (share a rank)


def _ranks(values: np.ndarray) -> np.ndarray:
    """Competition ranks per column of ``values`` (s, c), 1 = lowest, as float (s, c).

    Ties share the best rank of their group and the next value skips ("1, 1, 3"); values
    within :data:`RANK_RTOL` of the first of a group tie with it. NaN or inf (no result) get
    no rank: NaN.
    """
    v = np.asarray(values, dtype=float)
    ranks = np.full(v.shape, np.nan)
    for c in range(v.shape[1]):
        ok = np.flatnonzero(np.isfinite(v[:, c]))
        order = ok[np.argsort(v[ok, c], kind="stable")]
        lead, lead_rank = np.nan, 0
        for pos, i in enumerate(order, start=1):
            x = v[i, c]
            if not abs(x - lead) <= RANK_RTOL * max(abs(lead), abs(x)):
                lead, lead_rank = x, pos
            ranks[i, c] = lead_rank
    return ranks


def rank_value(rank: float) -> int | None:
    """A rank from :meth:`StudyResult.rank` as an int, None when the setup has none (JSON)."""
    return int(rank) if np.isfinite(rank) else None


def _leaders(names, ranks: np.ndarray, circuits) -> dict[str, list[str]]:
    """The names of rank 1 per circuit (several when tied); circuits without ranks left out."""
    return {
        c.name: [names[int(s)] for s in np.flatnonzero(ranks[:, i] == 1)]
        for i, c in enumerate(circuits)
        if (ranks[:, i] == 1).any()
    }


def evaluate(cars: Iterable[Car | BaseException], circuits: Sequence[Circuit] = (), **kw):
    """Evaluate cars in this process: an older name; use :func:`run_study`.

    ``evaluate(cars, circuits, ...)`` is ``run_study(cars, circuits=circuits, ...)`` with the
    default ``make_car`` (the setups are the cars); an exception in place of a car records that
    setup as failed.
    """
    return run_study(list(cars), _identity, circuits, **kw)


def _empty(n_s: int, n_v: int, n_c: int, keep_sweep: bool) -> dict:
    """Result arrays of ``n_s`` setups (NaN: not evaluated) and their per-setup text."""
    nan = np.nan
    out = {
        "rms": np.full((n_s, n_v, 2), nan),
        "index": np.full((n_s, n_c, 3), nan),
        "mean": np.full((n_s, n_c, 3), nan),
        "time_weighted": np.full((n_s, n_c, 3), nan),
        "stability": np.full((n_s, n_c), nan),
        "zeta_weighted": np.full((n_s, n_c), nan),
        "zeta_worst": np.full((n_s, n_c), nan),
        "margin": np.full((n_s, n_c), nan),
        "onset": np.full(n_s, nan),
        "ride_height_rms": np.full((n_s, n_v, 2), nan),
        "ground_contact_probability": np.full((n_s, n_v, 2), nan),
        "frequency_points": np.zeros(n_s, dtype=int),
        "errors": [""] * n_s,
        "warnings": [()] * n_s,
        "window_errors": [()] * n_s,
    }
    if keep_sweep:
        out.update(
            cz=np.full((n_s, n_v), nan),
            czf=np.full((n_s, n_v), nan),
            czr=np.full((n_s, n_v), nan),
            axle_rate=np.full((n_s, n_v, 2), nan),
            ride_height=np.full((n_s, n_v, 2), nan),
            bump_stop_contact_speed=np.full((n_s, 2), nan),
        )
    return out


def _store(out: dict, start: int, block: dict) -> None:
    """Write a chunk's arrays (as :func:`_empty` lays them out) into the study's, from ``start``."""
    for name, value in block.items():
        out[name][start : start + len(value)] = value


def _result(out, circuits, speed, names, labels, groups, n_s) -> StudyResult:
    names = tuple(names) if names is not None else tuple(f"setup {i}" for i in range(n_s))
    labels = tuple(labels) if labels is not None else names
    groups = tuple(groups) if groups is not None else ("",) * n_s
    return StudyResult(
        names=names,
        labels=labels,
        groups=groups,
        circuits=circuits,
        speed=speed,
        rms=out["rms"],
        index=out["index"],
        mean=out["mean"],
        frequency_points=out["frequency_points"],
        errors=tuple(out["errors"]),
        warnings=tuple(tuple(w) for w in out["warnings"]),
        window_errors=tuple(tuple(w) for w in out["window_errors"]),
        cz=out.get("cz"),
        czf=out.get("czf"),
        czr=out.get("czr"),
        axle_rate=out.get("axle_rate"),
        ride_height=out.get("ride_height"),
        bump_stop_contact_speed=out.get("bump_stop_contact_speed"),
        time_weighted=out["time_weighted"],
        stability=out["stability"],
        zeta_weighted=out["zeta_weighted"],
        zeta_worst=out["zeta_worst"],
        margin=out["margin"],
        onset=out["onset"],
        ride_height_rms=out["ride_height_rms"],
        ground_contact_probability=out["ground_contact_probability"],
    )


def _keep_sweep(out: dict, i: int, sw) -> None:
    out["cz"][i], out["czf"][i], out["czr"][i] = sw.cz, sw.czf, sw.czr
    out["axle_rate"][i], out["ride_height"][i] = sw.axle_rate, sw.ride_height
    out["bump_stop_contact_speed"][i] = [
        np.nan if v is None else v for v in sw.bump_stop_contact_speed
    ]


def _own_roads(resp, circuits, rtol: float, sweep_result=None, linearisation="tangent") -> dict:
    """The response on each circuit's own road, once per distinct road: rescaled from ``resp``
    where that is exact (an ISO road of the same waviness, tangent model), computed otherwise
    (an equivalent model is iterated again on each road: its rates depend on the road)."""
    from aeroride.core.analysis import linearised_response

    out: dict = {}
    for c in circuits:
        if c.road is None or road_key(c.road) in out:
            continue
        if linearisation != "tangent" and sweep_result is not None:
            out[road_key(c.road)] = linearised_response(
                sweep_result, c.road, band=resp.band, rtol=rtol, linearisation=linearisation
            )[1]
            continue
        scaled = rescaled_response(resp, c.road)
        own = response(resp.linear, c.road, band=resp.band, rtol=rtol) if scaled is None else scaled
        out[road_key(c.road)] = own
    return out


def _evaluate_one(
    out: dict, i: int, car, circuits, road, speed, band, rtol, linearisation="tangent"
) -> None:
    """Evaluate one car into row ``i`` of the chunk arrays ``out`` (its error on failure)."""
    from aeroride.core.analysis import linearised_response

    if isinstance(car, BaseException):
        out["errors"][i] = str(car)
        return
    try:
        sw = sweep(car, speed)
    except AeroRideError as err:
        out["errors"][i] = str(err)
        return
    if "cz" in out:
        _keep_sweep(out, i, sw)
    try:
        _, resp, _ = linearised_response(
            sw, road, band=band, rtol=rtol, linearisation=linearisation
        )
    except AeroRideError as err:
        out["errors"][i] = str(err)
        return
    own = _own_roads(resp, circuits, rtol, sw, linearisation)
    r = rhpi(resp, circuits, on_invalid="skip", road_responses=own)
    left_out = {id(circ) for circ, _ in r.skipped}
    rows = [c for c, circ in enumerate(circuits) if id(circ) not in left_out]
    out["index"][i, rows], out["mean"][i, rows] = r.index, r.mean
    out["time_weighted"][i, rows] = r.time_weighted
    out["rms"][i] = resp.rms
    out["frequency_points"][i] = resp.freq.size
    out["window_errors"][i] = tuple(reason for _, reason in r.skipped)
    ground = _ride_height(out, i, resp, linearisation)
    out["warnings"][i] = (*sw.warnings, *resp.warnings, *out["window_errors"][i], *ground)
    _stability(out, i, resp.modes, circuits, sw.ground_contact_speed)


def _ride_height(out: dict, i: int, resp, linearisation: str) -> list[str]:
    """The dynamic ride height of row ``i`` on the analysis road (as ``aeroride analyze``
    gives it) and its ground-contact warnings."""
    st = ride_height_statistics(resp)
    out["ride_height_rms"][i] = st.rms
    out["ground_contact_probability"][i] = st.ground_contact_probability
    return ground_contact_warnings(
        st.speed_kph, st.ground_contact_probability, st.ground_clearance, f"{linearisation} model"
    )


def _stability(out: dict, i: int, md, circuits, v_physical: float | None) -> None:
    """The aero-stability index of row ``i`` on every circuit, from the modes of its analysis
    (also where the circuit has no RHPI: an unstable window is what S is about), up to the
    last physical speed ``v_physical`` [m/s] (the quasi-static ground contact), as analyze."""
    for j, circ in enumerate(circuits):
        st = stability_index(md, circ, v_physical=v_physical)
        out["stability"][i, j], out["margin"][i, j] = st.index, st.margin
        out["zeta_weighted"][i, j], out["zeta_worst"][i, j] = st.zeta_weighted, st.zeta_worst
    onset = onset_speed(md)
    out["onset"][i] = np.nan if onset is None else onset


# --------------------------------------------------------------------------------------------
# Many setups: chunks in this process, on worker processes or on Dask (aeroride.parallel)


def _chunk_task(
    setups, make_car, circuits, road, speed, band, rtol, keep_sweep, linearisation="tangent"
):
    """Build and evaluate one chunk of setups, car by car, where the chunk runs (a worker
    builds its cars itself): the chunk's summaries as arrays (the layout of :func:`_empty`),
    a few kB per setup to send back."""
    out = _empty(len(setups), speed.size, len(circuits), keep_sweep)
    for i, setup in enumerate(setups):
        try:
            car = make_car(setup)
        except AeroRideError as err:
            car = err
        _evaluate_one(out, i, car, circuits, road, speed, band, rtol, linearisation)
    return out


def _identity(car):
    return car


def run_study(
    setups: Sequence,
    make_car: Callable[[object], Car] = _identity,
    circuits: Sequence[Circuit] = (),
    *,
    road=None,
    speeds=None,
    band: tuple[float, float] = DEFAULT_BAND,
    rtol: float = 1e-3,
    names: Sequence[str] | None = None,
    labels: Sequence[str] | None = None,
    groups: Sequence[str] | None = None,
    workers: int = 1,
    chunk_size: int | None = None,
    scheduler=None,
    progress: Callable[[int, int], None] | None = None,
    keep_sweep: bool = True,
    block: int = 8,
    processes: bool | None = None,
    levels: Mapping[str, Sequence[float]] | None = None,
    limit: int | None = MAX_SETUPS,
    linearisation: str = "tangent",
) -> StudyResult:
    """Evaluate a study: in this process, on worker processes, or on a Dask cluster.

    Parameters
    ----------
    setups : sequence
        The setups, in any form ``make_car`` accepts (Cars by default); picklable for workers.
    make_car : callable
        ``make_car(setup) -> Car``; an :class:`~aeroride.errors.AeroRideError` it raises marks
        that setup as failed. Must be picklable (a module-level function or a partial of one)
        for worker processes and Dask.
    circuits : sequence of Circuit
        The circuits to index.
    road : Road or MeasuredRoad, optional
        Default ISO 8608 class C.
    speeds : array [m/s], optional
        Default the analysis grid covering the circuits
        (:func:`aeroride.core.analysis.speeds_covering`).
    band, rtol : as :func:`aeroride.core.analysis.analyze` ([Hz], [-]).
    linearisation : {'tangent', 'equivalent'}
        As :func:`aeroride.core.analysis.analyze`: the seed's tangent model (default) or the
        Gaussian equivalent linearisation, per setup.
    names, labels, groups : sequences of str, optional
        Per setup, for the result (default "setup 0", ...).
    workers : int
        Worker processes of the persistent pool (:mod:`aeroride.parallel`, reused by the next
        study); 1 evaluates in this process.
    chunk_size : int, optional
        Setups per task (default: about 4 tasks per worker process or per thread of the Dask
        cluster, between 1 and 64 setups).
    scheduler : str or dask.distributed.Client, optional
        A Dask scheduler address (``"tcp://host:8786"``) or a client. Needs ``dask.distributed``;
        a client can run any number of studies.
    progress : callable, optional
        ``progress(done, total)`` after each chunk.
    keep_sweep : bool
        Keep the quasi-static curves per setup (Cz, axle rates, ride heights).
    block : int
        Setups per chunk in this process (between two ``progress`` calls).
    processes : bool, optional
        True: the process pool even with one worker (a benchmark's reference); False: this
        process whatever ``workers`` says; default the pool when ``workers > 1``.
    levels : mapping key -> sequence of float, optional
        The numeric design levels of each setup (a Latin hypercube's), kept in the result for
        regression-based sensitivities (NaN for the baseline).
    limit : int or None
        Largest number of setups (:data:`MAX_SETUPS`); None for no limit.

    Returns
    -------
    StudyResult
        Identical, setup for setup, whichever path evaluated it.
    """
    from aeroride.core.analysis import speeds_covering

    setups = list(setups)
    n_s = len(setups)
    if n_s == 0:
        raise StudyError("the study has no setups")
    check_size(n_s, "a study", limit)
    circuits = tuple(circuits)
    road = iso8608("C") if road is None else road
    speed = speeds_covering(circuits) if speeds is None else np.asarray(speeds, dtype=float)
    out = _empty(n_s, speed.size, len(circuits), keep_sweep)
    if linearisation not in ("tangent", "equivalent"):
        raise StudyError(f"linearisation must be 'tangent' or 'equivalent', got {linearisation!r}")
    shared = (make_car, circuits, road, speed, band, rtol, keep_sweep, linearisation)
    n_done = 0

    def done(start, part):
        nonlocal n_done
        _store(out, start, part)
        n_done += len(part["errors"])
        if progress is not None:
            progress(n_done, n_s)

    map_items(
        _chunk_task,
        setups,
        shared,
        done=done,
        workers=workers,
        scheduler=scheduler,
        chunk_size=chunk_size,
        serial_block=block,
        processes=processes,
    )
    res = dataclasses.replace(
        _result(out, circuits, speed, names, labels, groups, n_s),
        band=(float(band[0]), float(band[1])),
    )
    if levels:
        arrays = {k: np.asarray(v, dtype=float) for k, v in levels.items()}
        if any(a.shape != (n_s,) for a in arrays.values()):
            raise StudyError("levels: one value per setup expected for every key")
        res = dataclasses.replace(res, levels=arrays)
    return res
