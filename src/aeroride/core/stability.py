"""The aero-stability index: how well damped the body is at the speeds a circuit is driven.

The downforce of a ground-effect car depends on its ride heights, so the aerodynamic load adds a
stiffness (the ride-height derivatives of the aeromap) and a damping (the induced angle of attack)
to the heave and pitch modes of the body. Both grow with the square of the speed and both can be
negative: at some speed the body modes may lose their damping and the platform becomes unstable
(porpoising, the pitch divergence of a car that gains downforce as it dips). The contact-load
RHPI says nothing of this as long as the car stays stable; this module turns the modes of the
linear model over a circuit's speeds into one number that does.

Definition (docs/optimisation.md gives the rationale):

- ``zeta_body(v)``: the smaller damping ratio of the two body modes (heave, pitch) at speed v;
  where any root of the model is in the right half plane it is the smallest damping ratio of all
  modes (negative).
- ``zeta_weighted``: ``sum_i w_i * zeta_body(v_i)`` with the time-at-speed weights of the circuit
  (:func:`speed_weights`), the damping the driver feels on average.
- ``onset``: the lowest analysed speed at which the model is unstable, interpolated linearly in
  ``zeta_body`` between the last stable and the first unstable grid speed; ``margin`` the relative
  distance of the onset from the circuit's top speed, ``(onset - v_top) / v_top`` (a lower bound
  from the fastest analysed speed when no speed is unstable).
- the index ``S = zeta_weighted / ZETA_REF - P`` with the onset penalty
  ``P = max(0, 1 - margin / MARGIN_REF)`` when an onset was found, 0 when the model is stable at
  every analysed speed: S is 1 for a body damped at the reference ratio with no onset within
  ``MARGIN_REF`` beyond the top speed; higher is better; negative when the car is unstable
  inside the circuit. Analyse up to ``(1 + MARGIN_REF) * v_top`` at least
  (:func:`speeds_for_margin`), or an onset beyond the grid goes unseen.

:func:`combined_index` joins the RHPI (relative to a reference setup) and ``S`` in one figure of
merit, lower is better, with documented weights.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aeroride.core.conventions import to_kph
from aeroride.core.modes import ModesResult
from aeroride.errors import InputError

__all__ = [
    "BODY_MODES",
    "COMBINED_WEIGHTS",
    "MARGIN_REF",
    "ZETA_REF",
    "StabilityIndex",
    "body_damping",
    "combined_index",
    "margin_text",
    "mode_text",
    "mode_time_constants",
    "onset_speed",
    "onset_text",
    "overdamped",
    "speed_weights",
    "speeds_for_margin",
    "stability_index",
]

BODY_MODES = (0, 1)  # heave and pitch in DOF_NAMES order
ZETA_REF = 0.3  # [-] reference body damping ratio: a well-damped race-car platform
MARGIN_REF = 0.2  # [-] onset of instability wanted at least 20 % above the top speed
COMBINED_WEIGHTS = (0.7, 0.3)  # (road holding, stability) of combined_index


@dataclass(frozen=True)
class StabilityIndex:
    """The aero-stability index of one setup on one circuit and its parts."""

    index: float  # [-] S, higher is better
    zeta_weighted: float  # [-] time-weighted body damping ratio
    zeta_worst: float  # [-] smallest body damping ratio over the circuit's speeds
    onset: float | None  # [m/s] lowest unstable speed; None: stable at every analysed speed
    margin: float  # [-] (onset - v_top) / v_top (a lower bound when onset is None)
    v_top: float  # [m/s] the circuit's top speed
    limit: str = ""  # why the search stopped short of the last analysed speed ("ground contact")

    def as_dict(self) -> dict:
        """Plain numbers, speeds in km/h, for JSON."""
        return {
            "index": self.index,
            "zeta_weighted": self.zeta_weighted,
            "zeta_worst": self.zeta_worst,
            "onset_kph": None if self.onset is None else to_kph(self.onset),
            "margin": self.margin,
            "v_top_kph": to_kph(self.v_top),
        }


def margin_text(st: StabilityIndex, percent: str = " %") -> str:
    """The margin for a table: the onset's distance above the top speed in per cent, or, when
    no speed was unstable, how far the analysis looked: "none up to 245 km/h (top speed)" when
    it stopped at the top speed, "none up to 294 km/h (top speed + 20 %)" beyond it (a lower
    bound of the margin), "(below the top speed, ...)" short of it.

    ``percent`` follows the number (" %", or "" under a header that gives the unit).
    """
    if st.onset is not None:
        return f"{100 * st.margin:.0f}{percent}"
    if not np.isfinite(st.margin):
        return "none"
    top = to_kph(st.v_top)
    reach = top * (1.0 + st.margin)
    first = f"{st.limit}, " if st.limit else ""  # the search stopped on the ground
    if st.limit and st.margin >= 0.005:
        return f"none up to {reach:.0f} km/h ({first}top speed + {100 * st.margin:.0f} %)"
    if st.limit and st.margin > -0.005:
        return f"none up to {reach:.0f} km/h ({first}top speed)"
    if st.limit:
        return f"none up to {reach:.0f} km/h ({first}below the top speed, {top:.0f} km/h)"
    if abs(st.margin) < 0.005:  # the analysed speeds end at the top speed: nothing seen beyond
        return f"none up to {reach:.0f} km/h (top speed)"
    if st.margin < 0:
        return f"none up to {reach:.0f} km/h (below the top speed, {top:.0f} km/h)"
    return f"none up to {reach:.0f} km/h (top speed + {100 * st.margin:.0f} %)"


def onset_text(onset: float | None, v_last: float | None = None) -> str:
    """The onset speed [m/s] for a table in km/h; "none" or "none up to 294 km/h" (the last
    analysed speed ``v_last`` [m/s]) when the model was stable at every analysed speed."""
    if onset is not None and np.isfinite(onset):
        return f"{to_kph(onset):.0f}"
    return "none" if v_last is None else f"none up to {to_kph(v_last):.0f} km/h"


def overdamped(md: ModesResult) -> np.ndarray:
    """Where a mode is two real roots, not an oscillation: bool (n, 4) per speed and DOF.

    :func:`aeroride.core.modes.modes` gives such a DOF ``damped_frequency`` 0 and ``frequency``
    ``sqrt(l1*l2)/2pi`` with ``zeta = -(l1+l2)/(2 sqrt(l1*l2)) > 1``, as for a single-DOF
    oscillator: a frequency at which nothing oscillates. Display it as "overdamped" with its
    time constants (:func:`mode_time_constants`)."""
    zeta = np.asarray(md.damping_ratio, dtype=float)
    still = np.asarray(md.damped_frequency, dtype=float) == 0.0
    with np.errstate(invalid="ignore"):
        return still & np.isfinite(zeta) & (zeta > 1.0) & (np.asarray(md.frequency) > 0)


def mode_time_constants(md: ModesResult) -> tuple[np.ndarray, np.ndarray]:
    """The two time constants [s] (n, 4) of each overdamped mode, fast and slow (NaN elsewhere).

    From ``w_n = 2 pi f`` and ``zeta`` of the mode, its roots are
    ``l = -w_n (zeta -/+ sqrt(zeta^2 - 1))`` and the time constants ``1/|l|``; the decay of a
    disturbance of that DOF is the sum of the two exponentials.
    """
    wn = 2.0 * np.pi * np.asarray(md.frequency, dtype=float)
    zeta = np.asarray(md.damping_ratio, dtype=float)
    mask = overdamped(md)
    root = np.sqrt(np.where(mask, zeta**2 - 1.0, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        fast = np.where(mask, 1.0 / (wn * (zeta + root)), np.nan)
        slow = np.where(mask, 1.0 / (wn * (zeta - root)), np.nan)
    return fast, slow


def mode_text(md: ModesResult, i: int, j: int, digits: str = ".2f") -> tuple[str, str, str]:
    """(frequency [Hz], damping ratio [-], time constants [ms]) of mode ``j`` at speed index
    ``i`` for a table: an oscillatory mode reads ("17.26", "0.287", ""), an overdamped one
    ("overdamped", "1.287", "4.4 / 19.3")."""
    f, z = md.frequency[i, j], md.damping_ratio[i, j]
    zt = "-" if not np.isfinite(z) else f"{z:.3f}"
    if overdamped(md)[i, j]:
        fast, slow = (x[i, j] * 1e3 for x in mode_time_constants(md))
        return "overdamped", zt, f"{fast:.3g} / {slow:.3g}"
    return ("-" if not np.isfinite(f) else f"{f:{digits}}"), zt, ""


def _distribution(circuit):
    """(bin_edges [m/s], time_share) of the circuit's time-at-speed data, or None."""
    dist = getattr(circuit, "distribution", None)
    if dist is None:
        return None
    edges = getattr(dist, "bin_edges", None)
    share = getattr(dist, "time_share", None)
    if edges is None or share is None:
        return None
    return np.asarray(edges, dtype=float), np.asarray(share, dtype=float)


def circuit_span(circuit) -> tuple[float, float]:
    """Lowest and highest speed [m/s] where the circuit spends time (its window otherwise)."""
    data = _distribution(circuit)
    if data is None:
        return float(circuit.v_min), float(circuit.v_max)
    edges, share = data
    used = np.flatnonzero(share > 0)
    return float(edges[used[0]]), float(edges[used[-1] + 1])


def speed_weights(circuit, speeds) -> np.ndarray:
    """Share of the circuit's time spent nearest to each analysed speed [-] (n,), summing to 1.

    Each grid speed takes the time between the midpoints to its neighbours. The time comes from
    the circuit's time-at-speed distribution when it has one (``circuit.distribution`` with
    ``bin_edges`` [m/s] and ``time_share``, uniform inside each bin), else it is spread uniformly
    over the speed window [v_min, v_max].

    Parameters
    ----------
    circuit : Circuit
        A circuit with a window ``v_min``, ``v_max`` [m/s], optionally a distribution.
    speeds : array_like (n,)
        Ascending analysed speeds [m/s].

    Raises
    ------
    InputError
        If the speeds are not ascending, or none of them lies near the circuit's speeds.
    """
    v = np.asarray(speeds, dtype=float)
    if v.ndim != 1 or v.size == 0 or np.any(np.diff(v) <= 0) or not np.isfinite(v).all():
        raise InputError("speed_weights(): speeds must be a 1-D ascending array [m/s]")
    data = _distribution(circuit)
    if data is None:
        edges, share = np.array([circuit.v_min, circuit.v_max], dtype=float), np.ones(1)
    else:
        edges, share = data
    cum = np.concatenate([[0.0], np.cumsum(share)])
    cut = np.concatenate([[-np.inf], 0.5 * (v[1:] + v[:-1]), [np.inf]])
    cdf = np.interp(cut, edges, cum, left=0.0, right=cum[-1])
    w = np.diff(cdf)
    total = w.sum()
    if not total > 0:
        raise InputError(f"speed_weights(): no analysed speed covers circuit {circuit.name!r}")
    return w / total


def speeds_for_margin(circuits, speeds) -> np.ndarray:
    """``speeds`` [m/s] extended at their step to (1 + :data:`MARGIN_REF`) x the top speed of
    the fastest circuit, so that an onset of instability inside the margin is seen."""
    v = np.asarray(speeds, dtype=float)
    top = max((circuit_span(c)[1] for c in circuits), default=0.0) * (1.0 + MARGIN_REF)
    if v.size < 2 or v[-1] >= top - 1e-9:
        return v
    step = v[-1] - v[-2]
    extra = v[-1] + step * np.arange(1, int(np.ceil((top - v[-1]) / step - 1e-9)) + 1)
    return np.concatenate([v, extra])


def body_damping(md: ModesResult) -> np.ndarray:
    """The smaller body-mode damping ratio per speed [-] (n,); the least damped mode of all
    where the model is unstable (then negative)."""
    zeta = np.asarray(md.damping_ratio, dtype=float)
    body = zeta[:, list(BODY_MODES)].min(axis=1)
    worst = zeta.min(axis=1)
    unstable = np.asarray(md.unstable, dtype=bool)
    out = np.where(unstable, np.minimum(body, np.minimum(worst, 0.0)), body)
    return np.where(np.isfinite(out), out, np.where(unstable, -1.0, 1.0))


def onset_speed(md: ModesResult) -> float | None:
    """Lowest speed [m/s] at which the model is unstable, None if stable at every speed.

    Interpolated linearly in the body damping between the last stable and the first unstable
    speed; the first grid speed itself if the model is unstable there.
    """
    unstable = np.asarray(md.unstable, dtype=bool)
    if not unstable.any():
        return None
    k = int(np.argmax(unstable))
    v = np.asarray(md.speed, dtype=float)
    if k == 0:
        return float(v[0])
    z = body_damping(md)
    z0, z1 = z[k - 1], min(z[k], 0.0)
    t = z0 / (z0 - z1) if z0 > z1 else 1.0
    return float(v[k - 1] + np.clip(t, 0.0, 1.0) * (v[k] - v[k - 1]))


def stability_index(
    md: ModesResult, circuit, *, v_physical: float | None = None, limit: str = "ground contact"
) -> StabilityIndex:
    """The aero-stability index of a setup on a circuit (module docstring).

    Parameters
    ----------
    md : ModesResult
        The modes over the analysed speeds [m/s] (``analyze(car).modes``).
    circuit : Circuit
        The circuit: its window or time-at-speed distribution weights the speeds.
    v_physical : float, optional
        The last physical speed [m/s] (``analyze(car).sweep.ground_contact_speed``: above it
        the car is on the ground and the model's modes describe nothing). An onset above it is
        not one, and "stable up to" stops there; None: every analysed speed counts.
    limit : str
        What ``v_physical`` is, for :func:`margin_text` ("ground contact").

    Returns
    -------
    StabilityIndex
    """
    w = speed_weights(circuit, md.speed)
    z = body_damping(md)
    used = w > 0
    v_top = circuit_span(circuit)[1]
    onset = onset_speed(md)
    last = float(md.speed[-1])
    ground = last if v_physical is None or not np.isfinite(v_physical) else float(v_physical)
    cut = ground < last
    if cut and onset is not None and onset > ground:
        onset = None  # on the ground: not an instability of the car on its springs
    reach = (ground if cut else last) if onset is None else onset
    margin = (reach - v_top) / v_top if v_top > 0 else np.inf
    zw = float(w @ z)
    penalty = 0.0 if onset is None else max(0.0, 1.0 - margin / MARGIN_REF)
    index = zw / ZETA_REF - penalty
    return StabilityIndex(
        index=float(index),
        zeta_weighted=zw,
        zeta_worst=float(z[used].min()),
        onset=onset,
        margin=float(margin),
        v_top=v_top,
        limit=limit if cut and onset is None else "",
    )


def combined_index(
    rhpi: float,
    rhpi_ref: float,
    stability: float,
    weights: tuple[float, float] = COMBINED_WEIGHTS,
) -> float:
    """Road holding and aero stability in one figure of merit [-], lower is better.

    ``J = w_r * rhpi / rhpi_ref + w_s * (1 - S)``: the RHPI relative to a reference setup (the
    baseline; 1 there) and the stability index's shortfall from 1.

    Parameters
    ----------
    rhpi, rhpi_ref : float
        The setup's RHPI and the reference's [N*km/h] (or any one unit), ``rhpi_ref > 0``.
    stability : float
        The stability index S [-].
    weights : (float, float)
        (w_r, w_s), default :data:`COMBINED_WEIGHTS` (0.7, 0.3).
    """
    if not rhpi_ref > 0:
        raise InputError(f"combined_index(): rhpi_ref must be positive, got {rhpi_ref!r}")
    w_r, w_s = weights
    return float(w_r * rhpi / rhpi_ref + w_s * (1.0 - stability))
