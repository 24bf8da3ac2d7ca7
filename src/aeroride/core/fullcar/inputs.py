"""Post inputs of the full car's seven-post rig: two tracks, one-side kerbs and steps, patterns.

A :class:`PostInput` gives the heights and rates of the four posts (FL, FR, RL, RR) at any
times. Most are made of the half car's rig inputs (:mod:`aeroride.core.rig.inputs`), one per
side: each gives the front and rear post of its track, the rear a wheelbase later (seed eq. 7),
so a left input and a right input make the four posts:

- :func:`road_tracks`: a random road on two tracks whose coherency is the road's (isotropic,
  a constant, a function; :mod:`aeroride.core.fullcar.road`), each side one wheel path;
- :func:`profile_tracks`: two measured profiles (left and right), each played as the half car's
  :func:`~aeroride.core.rig.profile_input`;
- :func:`kerb_tracks`: the seed's kerb strike, a step on one side (front wheel, then the
  same-side rear L/V later; both sides for the half car's strike);
- :func:`distance_tracks`: any two tracks as functions of distance (``kerb``, ``step`` of
  :mod:`aeroride.core.fullcar.simulation`), e.g. a kerb that comes down again.

References
----------
M. Shinozuka and G. Deodatis, "Simulation of stochastic processes by spectral representation",
Applied Mechanics Reviews 44(4), 191-204, 1991 (two correlated processes from shared phases).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from aeroride.core.fullcar.car import FullCar
from aeroride.core.fullcar.road import Coherence, coherence
from aeroride.core.rig.inputs import (
    HarmonicInput,
    KerbInput,
    RigInput,
    kerb_input,
    profile_input,
    road_input,
)
from aeroride.core.rig.options import DEFAULT_BAND
from aeroride.errors import InputError

SIDES = ("left", "right", "both")


@dataclass(frozen=True, eq=False)
class PostInput:
    """Four post inputs from one half-car input per side (None: that side's posts stay still).

    ``sample(t)`` returns (u, du), each (len(t), 4) [m, m/s], FL, FR, RL, RR, at times t from
    the start of the record; ``warmup`` [s] is simulated before it (the inputs' fade-in).
    """

    kind: str
    left: RigInput | None
    right: RigInput | None
    duration: float  # [s] recorded
    warmup: float = 0.0  # [s]
    description: str = ""

    def sample(self, t) -> tuple[np.ndarray, np.ndarray]:
        posts = self.posts(t)
        return posts[:, :4], posts[:, 4:]

    def posts(self, t) -> np.ndarray:
        """The post heights [m] and rates [m/s] side by side, (len(t), 8): FL, FR, RL, RR,
        then their rates (the rig's road samples)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.zeros((t.size, 8))
        for side, inp in ((0, self.left), (1, self.right)):
            if inp is not None:
                a, b = inp.sample(t)
                out[:, side], out[:, side + 2] = a[:, 0], a[:, 1]
                out[:, 4 + side], out[:, 6 + side] = b[:, 0], b[:, 1]
        return out


@dataclass(frozen=True, eq=False)
class DistanceTrack(RigInput):
    """One track given as a function of distance, ``track(x) -> (height [m], slope [-])``,
    played at ``speed``: the front post at x = V t, the rear at x = V t - L."""

    track: object = None
    speed: float = 1.0  # [m/s]
    wheelbase: float = 1.0  # [m]
    duration: float = 1.0  # [s]
    kind: str = "track"

    def sample(self, t):
        x = self.speed * np.asarray(t, dtype=float)
        front, rear = self.track(x), self.track(x - self.wheelbase)
        u = np.stack([front[0], rear[0]], axis=1)
        return u, self.speed * np.stack([front[1], rear[1]], axis=1)


@dataclass(frozen=True, eq=False)
class PatternInput:
    """The four posts moving as ``pattern`` (4,) times the front post of ``base`` (in phase,
    no wheelbase delay: a rig's sweep or sine); the :class:`PostInput` interface."""

    kind: str
    base: RigInput
    pattern: np.ndarray  # (4,) FL, FR, RL, RR
    description: str = ""

    @property
    def duration(self) -> float:
        return float(self.base.duration)

    @property
    def warmup(self) -> float:
        return float(self.base.warmup)

    def sample(self, t) -> tuple[np.ndarray, np.ndarray]:
        u, du = self.base.sample(np.atleast_1d(np.asarray(t, dtype=float)))
        return u[:, :1] * self.pattern, du[:, :1] * self.pattern


def pattern_input(pattern, base: RigInput, kind: str = "pattern") -> PatternInput:
    """:class:`PatternInput` of a pattern (4 finite numbers) and a half-car input."""
    p = np.asarray(pattern, dtype=float)
    if p.shape != (4,) or not np.all(np.isfinite(p)):
        raise InputError("post pattern: expected 4 finite numbers (FL, FR, RL, RR)")
    return PatternInput(kind, base, p)


def _mixed(left: HarmonicInput, other: HarmonicInput, rho: np.ndarray) -> HarmonicInput:
    """The right track: ``rho c_L + sqrt(1 - rho^2) c_other`` harmonic by harmonic."""
    coef = rho * left.coef + np.sqrt(np.clip(1.0 - rho**2, 0.0, 1.0)) * other.coef
    return dataclasses.replace(left, coef=coef)


def road_tracks(
    full: FullCar,
    road,
    speed: float,
    *,
    coherency: Coherence | str | float = "isotropic",
    duration: float = 60.0,
    band: tuple[float, float] = DEFAULT_BAND,
    seed: int = 0,
    scale: float = 1.0,
    warmup: float = 3.0,
    waviness: float = 2.0,
) -> PostInput:
    """A random road on both tracks: the half car's :func:`~aeroride.core.rig.road_input` on the
    left, the right track of coherency rho(f/V, B) with it (B the mean track width).

    The right track's harmonics are ``rho c_L + sqrt(1 - rho^2) c_I`` with c_I those of an
    independent realisation (seed + 1) of the same PSD (Shinozuka and Deodatis): its expected
    PSD is the road's and its expected coherency with the left track rho. ``coherency=1`` gives
    identical tracks (the half car's road), 0 independent ones. ``waviness`` is the road's ISO
    8608 exponent w, which the isotropic coherency needs (2 for ISO 8608 roads).
    """
    coh = coherence(coherency)
    lb = full.car.wheelbase
    left, other = (
        road_input(
            road, speed, lb, duration=duration, band=band, scale=scale, warmup=warmup, seed=k
        )
        for k in (seed, seed + 1)
    )
    separation = 0.5 * (full.track_front + full.track_rear)
    rho = coh.coherency(left.freq / speed, separation, waviness)
    return PostInput("road", left, _mixed(left, other, rho), left.duration, left.warmup,
                     f"random road, coherency {coh.kind}")  # fmt: skip


def profile_tracks(
    full: FullCar,
    left: tuple[np.ndarray, np.ndarray],
    right: tuple[np.ndarray, np.ndarray],
    speed: float,
    *,
    band: tuple[float, float] | None = DEFAULT_BAND,
    duration: float | None = None,
    warmup: float = 3.0,
) -> PostInput:
    """Two measured profiles, (distance [m], elevation [m]) of the left and the right track,
    each played as the half car's :func:`~aeroride.core.rig.profile_input` (resampled, grade
    removed, ends tapered, band-limited); ``duration`` defaults to one lap of the left one."""
    lb = full.car.wheelbase
    a = profile_input(*left, speed, lb, duration=duration, band=band, warmup=warmup)
    b = profile_input(*right, speed, lb, duration=a.duration, band=band, warmup=warmup)
    return PostInput("profile", a, b, a.duration, a.warmup, "measured profiles")


def kerb_tracks(
    full: FullCar,
    speed: float,
    *,
    side: str = "left",
    height: float = 0.025,
    ramp_length: float = 0.2,
    t_strike: float = 0.2,
    settle: float = 2.5,
) -> PostInput:
    """The seed's kerb strike: a step of ``height`` [m] over ``ramp_length`` [m] of road under
    the front wheel of ``side`` at ``t_strike`` [s], the same under the same-side rear wheel
    L/V later (the half car's :func:`~aeroride.core.rig.kerb_input`); ``side="both"`` strikes
    both sides (the half car's kerb)."""
    if side not in SIDES:
        raise InputError(f"kerb side {side!r}: expected one of {', '.join(SIDES)}")
    k = kerb_input(speed, full.car.wheelbase, height=height, ramp_length=ramp_length,
                   t_strike=t_strike, settle=settle)  # fmt: skip
    left = k if side in ("left", "both") else None
    right = k if side in ("right", "both") else None
    return PostInput("kerb", left, right, k.duration, 0.0, f"kerb strike, {side} side")


def kerb_of(inp: PostInput) -> KerbInput | None:
    """The half-car kerb input of a kerb strike (either side), else None."""
    for side in (inp.left, inp.right):
        if isinstance(side, KerbInput):
            return side
    return None


def distance_tracks(full: FullCar, speed: float, duration: float, *, left=None, right=None,
                    kind: str = "track") -> PostInput:  # fmt: skip
    """Two tracks as functions of distance x -> (height [m], slope [-]) (None: flat), e.g.
    ``left=kerb(0.02, 1.0, start=2.0)``: the front posts at x = V t, the rears a wheelbase
    later."""
    lb = full.car.wheelbase
    sides = [
        None
        if tr is None
        else DistanceTrack(track=tr, speed=speed, wheelbase=lb, duration=duration)
        for tr in (left, right)
    ]
    return PostInput(kind, sides[0], sides[1], duration, 0.0, "tracks of distance")
