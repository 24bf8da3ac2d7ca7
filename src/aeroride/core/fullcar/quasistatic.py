"""Quasi-static speed sweep of the full car: the static equilibrium with the aero loads.

At each speed ``Q(q, 0, 0, 0) = 0`` (``aeroride.core.fullcar.model``) is solved for the seven
coordinates by Newton's method with the tangent stiffness (``stiffness``) and a backtracking
line search, vectorised over speeds. A symmetric car settles with no roll and equal left and
right travels: the half car's sweep.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aeroride.core import checks
from aeroride.core.conventions import MAX_SPEEDS, to_kph
from aeroride.core.fullcar import model
from aeroride.core.fullcar.car import CORNERS, FullCar
from aeroride.core.quasistatic import default_speeds
from aeroride.errors import AeroRideError, EquilibriumError, InputError


def aero_gradient(full: FullCar, speed, h) -> tuple[np.ndarray, np.ndarray]:
    """d F_axle / d h (n, 2, 2) [N/m] and its per-speed velocity share [N*s/m] (G / V)."""
    aero = full.car.aero
    _, _, dczf, dczr = aero.axle_coefficients(h[:, 0], h[:, 1])
    dcz = np.stack([np.stack(dczf, axis=-1), np.stack(dczr, axis=-1)], axis=1)
    rho_s = aero.air_density * aero.reference_area
    v = np.asarray(speed, dtype=float)[:, None, None]
    return 0.5 * rho_s * v**2 * dcz, 0.5 * rho_s * v * dcz


def stiffness(full: FullCar, speed, q) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tangent stiffness ``K = -dQ/dq`` (n, 7, 7) at the states q (n, 7), and its parts.

    Returns
    -------
    K : (n, 7, 7) [N/m ...]
    K_aero : (n, 7, 7) aero part
    corner_rate : (n, 4, 4) tangent suspension stiffness in wheel-travel space [N/m]
    """
    t = model.travel_map(full)
    s = q @ t.T
    _, ks = model.suspension(full, s)
    h = model.axle_ride_heights(full, speed, q, np.zeros_like(q))
    g, _ = aero_gradient(full, speed, h)
    p, pa = model.body_points(full), model.axle_points(full)
    split = 0.5 * model._PAIR.T  # corner share of each axle's load (4, 2)
    k_aero = (p.T @ split) @ g @ pa  # P' S G Pa (matmul: einsum is slower on these sizes)
    k_aero[:, 2, 2] -= model.roll_moment_rate(full, speed)
    k_tyre = np.zeros((7, 7))
    k_tyre[3:, 3:] = np.diag(full.tyre_rate)
    k = t.T @ ks @ t + k_tyre + k_aero
    return k, k_aero, ks


def _residual(full: FullCar, speed, q) -> np.ndarray:
    zero = np.zeros((q.shape[0], 4))
    return model.generalised_forces(full, speed, q, np.zeros_like(q), zero, zero)[0]


def half_car_start(full: FullCar, speed) -> np.ndarray:
    """Newton's first iterate: the half car's equilibrium (n, 7), zero roll (zeros if none).

    For a symmetric car it is the solution (the half car is the symmetric full car), so Newton's
    method only confirms it; for an asymmetric one it is close.
    """
    from aeroride.core.quasistatic import sweep as half_sweep

    q = np.zeros((np.size(speed), 7))
    try:
        hs = half_sweep(full.car, speed)
    except AeroRideError:
        return q
    q[:, 0], q[:, 1] = hs.heave, hs.pitch
    q[:, 3:] = -hs.tyre_deflection[:, [0, 0, 1, 1]]  # z_u = -(tyre compression)
    return np.where(np.isfinite(q), q, 0.0)


def solve_equilibrium(
    full: FullCar, speed, *, tol: float = 1e-9, max_iter: int = 100, initial=None
):
    """Coordinates q (n, 7) at equilibrium, the residual (n, 7) [N] and converged (n,).

    ``initial`` (n, 7) is the first iterate (default zero, the state at rest).
    """
    speed = np.atleast_1d(np.asarray(speed, dtype=float))
    q = np.zeros((speed.size, 7)) if initial is None else np.array(initial, dtype=float)
    r = _residual(full, speed, q)
    norm = np.abs(r).max(axis=1)
    for _ in range(max_iter):
        active = norm > tol
        if not active.any():
            break
        step = np.linalg.solve(stiffness(full, speed, q)[0], r[..., None])[..., 0]
        step[~active] = 0.0
        lam = np.ones(speed.size)
        for _ in range(40):
            trial = q + lam[:, None] * step
            r_t = _residual(full, speed, trial)
            norm_t = np.abs(r_t).max(axis=1)
            ok = (norm_t < norm) | ~active
            if ok.all():
                break
            lam = np.where(ok, lam, 0.5 * lam)
        q, r, norm = trial, r_t, norm_t
    return q, r, norm <= tol


@dataclass(frozen=True)
class FullSweepResult:
    """The quasi-static state at each speed. Axis 0 the speed; corner axes FL, FR, RL, RR."""

    full_car: FullCar
    speed: np.ndarray  # [m/s] (n,)
    q: np.ndarray  # (n, 7) coordinates (z_s, phi, theta, z_FL, z_FR, z_RL, z_RR)
    wheel_travel: np.ndarray  # [m] (n, 4) compression positive
    ride_height: np.ndarray  # [m] (n, 4) at the corners
    axle_ride_height: np.ndarray  # [m] (n, 2) mean of each axle, where the aeromap is read
    axle_downforce: np.ndarray  # [N] (n, 2)
    contact_load: np.ndarray  # [N] (n, 4) mean tyre loads (static + aero)
    corner_rate: np.ndarray  # [N/m] (n, 4, 4) tangent suspension stiffness, wheel space
    residual: np.ndarray  # (n, 7)
    grounded: np.ndarray  # bool (n,) a corner ride height at or below the ground clearance
    warnings: tuple[str, ...] = ()

    @property
    def speed_kph(self) -> np.ndarray:
        """Speeds [km/h] (n,), for display."""
        return np.asarray(to_kph(self.speed))

    @property
    def roll(self) -> np.ndarray:
        """Roll angle [rad] (n,), left side up positive."""
        return self.q[:, 2]

    @property
    def axle_contact_load(self) -> np.ndarray:
        """Mean tyre load of each axle, left plus right [N] (n, 2)."""
        return self.contact_load @ model._PAIR.T


def sweep(full: FullCar, speeds=None) -> FullSweepResult:
    """Quasi-static equilibrium of the full car at each speed (vectorised).

    Parameters
    ----------
    full : FullCar
    speeds : array_like, optional
        Forward speeds [m/s], ascending; default 0-230 km/h in 5 km/h steps.

    Returns
    -------
    FullSweepResult

    Raises
    ------
    EquilibriumError
        If no equilibrium is found at a speed where the car is still off the ground.
    """
    if not isinstance(full, FullCar):
        raise InputError("full-car sweep(): expected a FullCar (aeroride.io.fullcar.load_full_car)")
    speed = default_speeds() if speeds is None else checks.speeds(speeds, "sweep()", MAX_SPEEDS)
    q, res, ok = solve_equilibrium(full, speed, initial=half_car_start(full, speed))
    if not ok.all():  # the half car's state was no help: start again from rest
        q0, res0, ok0 = solve_equilibrium(full, speed)
        q, res, ok = (np.where(ok[:, None] if x.ndim == 2 else ok, x, y)
                      for x, y in ((q, q0), (res, res0), (ok, ok0)))  # fmt: skip
    s = q @ model.travel_map(full).T
    h = full.static_ride_height + q @ model.body_points(full).T
    ha = model.axle_ride_heights(full, speed, q, np.zeros_like(q))
    fa = model.aero_loads(full.car, speed, ha[:, 0], ha[:, 1])
    grounded = h.min(axis=1) <= full.car.ground_clearance
    bad = ~ok & ~np.maximum.accumulate(grounded)
    if bad.any():
        at = ", ".join(f"{v:.1f}" for v in to_kph(speed[bad]))
        raise EquilibriumError(
            f"full car: no quasi-static equilibrium at {at} km/h (Newton's method did not "
            f"converge; largest residual {np.abs(res[bad]).max():.3g} N)"
        )
    warnings = []
    if grounded.any():
        k = int(np.flatnonzero(grounded)[0])
        c = CORNERS[int(np.argmin(h[k]))]
        warnings.append(
            f"the {c} corner touches the ground at {to_kph(float(speed[k])):.0f} km/h; results "
            "above it are not physical"
        )
    return FullSweepResult(
        full_car=full,
        speed=speed,
        q=q,
        wheel_travel=s,
        ride_height=h,
        axle_ride_height=ha,
        axle_downforce=fa,
        contact_load=full.static_contact_loads - full.tyre_rate * q[:, 3:],
        corner_rate=stiffness(full, speed, q)[2],
        residual=res,
        grounded=grounded,
        warnings=tuple(warnings),
    )


def _engagement(full: FullCar, s) -> np.ndarray:
    """Largest bump-stop compression [m] (negative: open) of each axle (..., 2) at wheel travels
    ``s`` (..., 4): its corner springs' (``MR * s_c - gap``) and its heave elements' on the
    axle's mean travel; -inf for an axle without a bump stop."""
    s = np.asarray(s, dtype=float)
    mean = 0.5 * (s @ model._PAIR.T)
    out = np.full((*s.shape[:-1], 2), -np.inf)
    for i in range(2):
        for c in (2 * i, 2 * i + 1):
            for e in full.corners[c]:
                if e.bump_stop is not None:
                    out[..., i] = np.maximum(
                        out[..., i], e.motion_ratio * s[..., c] - e.bump_stop_gap
                    )
        for e in full.heave_elements[i]:
            if e.bump_stop is not None:
                out[..., i] = np.maximum(
                    out[..., i], e.motion_ratio * mean[..., i] - e.bump_stop_gap
                )
    return out


def bump_stop_contact_speed(sw: FullSweepResult) -> tuple[float | None, float | None]:
    """First speed [m/s] at which a bump stop of each axle (front, rear) touches; None: never.

    As the half car's sweep (:mod:`aeroride.core.quasistatic`): the grid interval where the
    engagement first turns positive is resolved on 33 speeds by the equilibrium (started from
    the grid states interpolated; both axles' brackets in one solve), then interpolated
    linearly; the first grid speed if a stop touches there. Either corner of an axle, or its
    heave element, counts.
    """
    full, v = sw.full_car, sw.speed
    grid = _engagement(full, sw.wheel_travel)
    out: list[float | None] = [None, None]
    brackets = []
    for i in range(2):
        idx = np.flatnonzero(grid[:, i] > 0.0)
        if idx.size and idx[0] == 0:
            out[i] = float(v[0])
        elif idx.size:
            brackets.append((i, np.linspace(v[idx[0] - 1], v[idx[0]], 33)))
    if not brackets:
        return out[0], out[1]
    fine = np.concatenate([b for _, b in brackets])
    q0 = np.stack([np.interp(fine, v, sw.q[:, j]) for j in range(7)], axis=1)
    q, _, _ = solve_equilibrium(full, fine, initial=q0)
    y_all = _engagement(full, q @ model.travel_map(full).T)
    for j, (i, speeds) in enumerate(brackets):
        y = y_all[33 * j : 33 * (j + 1), i]
        k = max(int(np.argmax(y > 0.0)), 1)
        lo, hi, y_lo, y_hi = speeds[k - 1], speeds[k], y[k - 1], y[k]
        ok = np.isfinite(y_lo) and np.isfinite(y_hi) and y_hi != y_lo
        out[i] = float(lo + (hi - lo) * (-y_lo) / (y_hi - y_lo)) if ok else float(hi)
    return out[0], out[1]
