"""Modes and stability of the linear model at every speed.

The eigenvalues of A (batched over speeds) are assigned to the four degrees of freedom (heave,
pitch, front and rear wheel hop) by the share of the mode's kinetic energy each holds
(``m_i * |v_i|^2`` of the velocity part of the eigenvector), with a one-to-one assignment
(the best of the 24 permutations, tried at once) of whole conjugate pairs and pairs of real
roots. A DOF gets either a complex pair (an oscillatory mode: ``f_n = |lambda|/2pi``,
``zeta = -Re(lambda)/|lambda|``) or two real roots (an overdamped mode: ``w_n = sqrt(l1*l2)``,
``zeta = -(l1+l2)/(2 w_n)``, as for a single-DOF oscillator).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from aeroride.core import checks
from aeroride.core.conventions import to_kph
from aeroride.core.linear import LinearModel
from aeroride.core.model import DOF_NAMES

# a root counts as unstable when its real part exceeds this share of its magnitude
UNSTABLE_TOL = 1e-9


@dataclass(frozen=True)
class ModesResult:
    """Per speed (axis 0) and per DOF (axis 1, in DOF_NAMES order)."""

    speed: np.ndarray  # [m/s] (n,)
    eigenvalues: np.ndarray  # [1/s] (n, 8) complex, as returned by numpy
    frequency: np.ndarray  # [Hz] (n, 4) undamped natural frequency
    damped_frequency: np.ndarray  # [Hz] (n, 4) 0 for overdamped modes
    damping_ratio: np.ndarray  # [-] (n, 4), negative when unstable
    unstable: np.ndarray  # bool (n,) any root in the right half plane
    names: tuple[str, ...] = DOF_NAMES

    @property
    def speed_kph(self) -> np.ndarray:
        """Speeds [km/h] (n,), for display."""
        return np.asarray(to_kph(self.speed))

    @property
    def unstable_kph(self) -> list[float]:
        """The speeds [km/h] with a root in the right half plane."""
        return [float(v) for v in self.speed_kph[self.unstable]]

    def to_dataframe(self):
        """One row per speed and mode (pandas, imported lazily): the modal summary."""
        from aeroride.core.frames import pandas

        pd = pandas()

        rows = []
        for i, v in enumerate(self.speed_kph):
            for j, name in enumerate(self.names):
                rows.append(
                    dict(
                        speed_kph=v,
                        mode=name,
                        frequency_Hz=self.frequency[i, j],
                        damping_ratio=self.damping_ratio[i, j],
                        unstable=bool(self.unstable[i]),
                    )
                )
        return pd.DataFrame(rows)


_PERMUTATIONS = np.array(list(itertools.permutations(range(4))))  # (24, 4)


def _pairings(items):
    """Every way of splitting ``items`` (even length) into pairs."""
    if not items:
        yield []
        return
    first, rest = items[0], items[1:]
    for m in range(len(rest)):
        for tail in _pairings(rest[:m] + rest[m + 1 :]):
            yield [(first, rest[m]), *tail]


def _assign(share: np.ndarray, lam: np.ndarray) -> list[tuple[int, int]]:
    """Root indices (two) of each DOF, with the largest total energy share.

    A complex-conjugate pair always goes to one DOF together; real roots go to the DOFs two by
    two (every pairing of them is tried, each with a one-to-one assignment of the four units).
    """
    units, taken = [], set()
    for i in np.flatnonzero(lam.imag > 0):
        j = min(
            (m for m in np.flatnonzero(lam.imag < 0) if m not in taken),
            key=lambda m: abs(lam[m] - np.conj(lam[i])),
        )
        taken.add(j)
        units.append((int(i), int(j)))
    reals = [int(i) for i in np.flatnonzero(lam.imag == 0)]
    best: list[tuple[int, int]] = []
    best_value = -np.inf
    for pairs in _pairings(reals):
        candidate = units + pairs
        value = np.array([share[:, list(u)].sum(axis=1) for u in candidate])  # (unit, dof)
        # the one-to-one assignment of four units to four DOFs: all 24 tried at once (scipy's
        # linear_sum_assignment gives the same, but importing scipy.optimize costs start-up 0.4 s)
        totals = value[np.arange(4), _PERMUTATIONS].sum(axis=1)
        rows, cols = np.arange(4), _PERMUTATIONS[int(np.argmax(totals))]
        total = totals.max()
        if total > best_value:
            best_value = total
            best = [candidate[u] for u in rows[np.argsort(cols)]]
    return best


_PAIRINGS = {  # every split of 0, 2, ... 8 real roots into pairs: (pairings, pairs, 2)
    n: np.array(list(_pairings(list(range(n)))), dtype=int).reshape(len(p), n // 2, 2)
    for n in range(0, 9, 2)
    for p in [list(_pairings(list(range(n))))]
}


def _assign_many(share: np.ndarray, lam: np.ndarray, nr: int) -> np.ndarray | None:
    """:func:`_assign` of ``m`` speeds with ``nr`` real roots each, at once: (m, 4 dof, 2) root
    indices, or None where the conjugate matching is ambiguous (then :func:`_assign` decides).

    The same choice, tie for tie: each upper root takes the nearest free lower root in order,
    and of every pairing of the real roots and every one-to-one assignment of the units, the
    first with the largest total share (pairings in :func:`_pairings` order, then the 24
    permutations in order, as the loop of :func:`_assign` keeps the first maximum).
    """
    if nr % 2 or nr > 8:
        return None
    m, nc = lam.shape[0], (8 - nr) // 2
    upper = np.argsort(lam.imag <= 0, axis=1, kind="stable")[:, :nc]
    lower = np.argsort(lam.imag >= 0, axis=1, kind="stable")[:, :nc]
    reals = np.argsort(lam.imag != 0, axis=1, kind="stable")[:, :nr]
    if np.any(np.take_along_axis(lam.imag, lower, 1) >= 0):
        return None  # fewer lower roots than upper ones
    up = np.take_along_axis(lam, upper, 1)
    dist = np.abs(np.take_along_axis(lam, lower, 1)[:, None, :] - np.conj(up)[:, :, None])
    taken = np.zeros((m, nc), bool)
    match = np.empty((m, nc), int)
    rows = np.arange(m)
    for t in range(nc):  # greedy, in the order of the upper roots, as _assign
        j = np.argmin(np.where(taken, np.inf, dist[:, t, :]), axis=1)
        taken[rows, j] = True
        match[:, t] = j
    conj = np.stack([upper, np.take_along_axis(lower, match, 1)], axis=2)  # (m, nc, 2)
    pairs = reals[:, _PAIRINGS[nr]]  # (m, pairings, nr/2, 2)
    npair = pairs.shape[1]
    cand = np.concatenate([np.broadcast_to(conj[:, None], (m, npair, nc, 2)), pairs], axis=2)
    sh = share.transpose(0, 2, 1)[rows[:, None, None, None], cand]  # (m, pairing, unit, 2, dof)
    value = sh[..., 0, :] + sh[..., 1, :]  # (m, pairing, unit, dof)
    totals = value[:, :, np.arange(4), _PERMUTATIONS].sum(axis=3)  # (m, pairing, 24)
    best = np.argmax(totals.reshape(m, -1), axis=1)
    pick, perm = best // len(_PERMUTATIONS), _PERMUTATIONS[best % len(_PERMUTATIONS)]
    unit_of_dof = np.argsort(perm, axis=1)  # (m, dof)
    return cand[rows[:, None], pick[:, None], unit_of_dof]  # (m, dof, 2)


def _unit_modes(r: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Natural and damped frequency [Hz] and damping ratio [-] of each DOF from its two roots
    ``r`` (m, 4, 2) [1/s]: a conjugate pair, or two real roots (an overdamped mode, or one in the
    right half plane: a divergence, with a negative ratio)."""
    pair = np.all(np.abs(r.imag) > 0, axis=2)
    r0 = r[..., 0]
    rr0, rr1 = r[..., 0].real, r[..., 1].real
    prod = rr0 * rr1
    wn = np.where(pair, np.abs(r0), np.sqrt(np.abs(prod)))
    safe = np.where(wn > 0, wn, 1.0)
    with np.errstate(invalid="ignore"):
        zeta_pair = np.where(wn > 0, -r0.real / safe, 0.0)
        zeta_real = np.where(wn > 0, -(rr0 + rr1) / (2 * safe), np.inf)
    zeta_real = np.where(prod < 0, np.where(zeta_real != 0, -np.abs(zeta_real), -np.inf), zeta_real)
    freq = wn / (2 * np.pi)
    dfreq = np.where(pair, np.abs(r0.imag) / (2 * np.pi), 0.0)
    return freq, dfreq, np.where(pair, zeta_pair, zeta_real)


# --------------------------------------------------------------------------------------------
# the same assignment, speed by speed, in scalar code that numba compiles: modes() of a usual
# car costs ~0.4 ms of small-array numpy, most of it the assignment


def _scalar_best_upper(share, up, perms):
    """The oscillatory case of :func:`modes`: the first permutation (dof -> upper root) with the
    largest sum of the upper roots' shares."""
    best, best_v = 0, -np.inf
    for p in range(perms.shape[0]):
        v = 0.0
        for d in range(4):
            v += share[d, up[perms[p, d]]]
        if v > best_v:
            best, best_v = p, v
    return best


def _scalar_assign(share, lam, perms, pairings, out):
    """:func:`modes`' choice of the two roots of each DOF, speed by speed, into ``out`` (n, 4, 2):
    the oscillatory case as :func:`modes` takes it, the others as :func:`_assign_many`. Returns
    False where a speed fits neither (then :func:`modes` decides in numpy)."""
    for n in range(lam.shape[0]):
        im = lam[n].imag
        up = np.flatnonzero(im > 0)
        low = np.flatnonzero(im < 0)
        real = np.flatnonzero(im == 0)
        nc, nr = up.size, real.size
        if nc == 4:
            p = _nb_best_upper(share[n], up, perms)
            for d in range(4):
                out[n, d, 0] = out[n, d, 1] = up[perms[p, d]]
            continue
        if nr % 2 or nr > 8 or nc != (8 - nr) // 2 or low.size < nc:
            return False
        units = np.empty((4, 2), dtype=np.int64)
        taken = np.zeros(low.size, dtype=np.bool_)
        for t in range(nc):  # each upper root takes the nearest free lower root, in order
            j, best = -1, np.inf
            for m in range(low.size):
                dist = abs(lam[n, low[m]] - np.conj(lam[n, up[t]]))
                if not taken[m] and (j < 0 or dist < best):
                    j, best = m, dist
            taken[j] = True
            units[t, 0], units[t, 1] = up[t], low[j]
        _nb_best_units(share[n], real, units, nc, pairings[nr], perms, out[n])
    return True


def _scalar_best_units(share, real, units, nc, pairings, perms, out):
    """The first pairing of the real roots and assignment of the units with the largest total
    share (pairings in :func:`_pairings` order, then the permutations), into ``out`` (4, 2)."""
    best_v, best_k, best_p = -np.inf, 0, 0
    for k in range(pairings.shape[0]):
        for u in range(pairings.shape[1]):
            units[nc + u, 0] = real[pairings[k, u, 0]]
            units[nc + u, 1] = real[pairings[k, u, 1]]
        for p in range(perms.shape[0]):
            v = 0.0
            for u in range(4):
                d = perms[p, u]
                v += share[d, units[u, 0]] + share[d, units[u, 1]]
            if v > best_v:
                best_v, best_k, best_p = v, k, p
    for u in range(pairings.shape[1]):
        units[nc + u, 0] = real[pairings[best_k, u, 0]]
        units[nc + u, 1] = real[pairings[best_k, u, 1]]
    for u in range(4):
        out[perms[best_p, u], 0] = units[u, 0]
        out[perms[best_p, u], 1] = units[u, 1]


_nb_best_upper = _scalar_best_upper
_nb_best_units = _scalar_best_units
_COMPILED: dict = {}


def _compiled_assign():
    """:func:`_scalar_assign` compiled (numba, cached on disk), or None: no numba, or the
    contact-load kernel's backend is numpy (:func:`aeroride.core._kernel.backend_in_use`)."""
    from aeroride.core._kernel import backend_in_use

    if backend_in_use() != "numba":
        return None
    if "assign" not in _COMPILED:
        import numba

        jit = numba.njit(cache=True, nogil=True)
        g = globals()
        g["_nb_best_upper"], g["_nb_best_units"] = jit(_scalar_best_upper), jit(_scalar_best_units)
        _COMPILED["assign"] = jit(_scalar_assign)
        _COMPILED["units"] = jit(_scalar_unit_modes)
    return _COMPILED["assign"]


# _PAIRINGS[nr] for nr = 0 ... 8 as one tuple of int64 arrays (none for odd nr)
_PAIRING_TUPLE = tuple(
    np.ascontiguousarray(_PAIRINGS.get(n, np.zeros((0, 0, 2))), dtype=np.int64) for n in range(9)
)


def _compiled_modes(share: np.ndarray, lam: np.ndarray):
    """(freq, dfreq, zeta) of every speed by the compiled assignment, or None."""
    assign = _compiled_assign()
    if assign is None:
        return None
    n = lam.shape[0]
    roots = np.empty((n, 4, 2), dtype=np.int64)
    if not assign(np.ascontiguousarray(share), lam, _PERMUTATIONS, _PAIRING_TUPLE, roots):
        return None
    out = np.empty((3, n, 4))
    _COMPILED["units"](lam, roots, out)
    return out[0], out[1], out[2]


def _scalar_unit_modes(lam, roots, out):
    """:func:`_unit_modes` of the roots ``lam[n, roots[n, d]]`` into ``out`` (3, n, 4): the
    same operations, element by element."""
    two_pi = 2 * np.pi
    for n in range(lam.shape[0]):
        for d in range(4):
            r0, r1 = lam[n, roots[n, d, 0]], lam[n, roots[n, d, 1]]
            pair = abs(r0.imag) > 0 and abs(r1.imag) > 0
            prod = r0.real * r1.real
            wn = abs(r0) if pair else np.sqrt(abs(prod))
            safe = wn if wn > 0 else 1.0
            if pair:
                zeta = -r0.real / safe if wn > 0 else 0.0
            else:
                zeta = -(r0.real + r1.real) / (2 * safe) if wn > 0 else np.inf
                if prod < 0:
                    zeta = -abs(zeta) if zeta != 0 else -np.inf
            out[0, n, d] = wn / two_pi
            out[1, n, d] = abs(r0.imag) / two_pi if pair else 0.0
            out[2, n, d] = zeta


def _numpy_modes(share: np.ndarray, lam: np.ndarray):
    """(freq, dfreq, zeta) of every speed, the DOFs' roots chosen in numpy."""
    n = lam.shape[0]
    freq = np.zeros((n, 4))
    dfreq = np.zeros((n, 4))
    zeta = np.zeros((n, 4))
    # the usual case, four conjugate pairs: try the 24 assignments of the upper roots at once
    oscillatory = np.count_nonzero(lam.imag > 0, axis=1) == 4
    if oscillatory.any():
        lo, sh = lam[oscillatory], share[oscillatory]
        upper = np.argsort(lo.imag <= 0, axis=1, kind="stable")[:, :4]  # roots with Im > 0
        sh_up = np.take_along_axis(sh, upper[:, None, :], axis=2)  # (m, dof, root)
        value = sh_up[:, np.arange(4), _PERMUTATIONS].sum(axis=2)  # (m, 24)
        best = _PERMUTATIONS[np.argmax(value, axis=1)]  # (m, dof) -> upper-root slot
        r = np.take_along_axis(lo, np.take_along_axis(upper, best, axis=1), axis=1)
        wn = np.abs(r)
        freq[oscillatory] = wn / (2 * np.pi)
        dfreq[oscillatory] = np.abs(r.imag) / (2 * np.pi)
        zeta[oscillatory] = np.where(wn > 0, -r.real / np.where(wn > 0, wn, 1.0), 0.0)
    rest = np.flatnonzero(~oscillatory)  # real roots: paired up, speeds with as many at once
    for nr in np.unique(np.count_nonzero(lam[rest].imag == 0, axis=1)):
        ks = rest[np.count_nonzero(lam[rest].imag == 0, axis=1) == nr]
        roots = _assign_many(share[ks], lam[ks], int(nr))
        if roots is None:  # a conjugate pair not found as such: the speed-by-speed search
            roots = np.array([_assign(share[k], lam[k]) for k in ks])
        freq[ks], dfreq[ks], zeta[ks] = _unit_modes(np.take_along_axis(lam[ks, None], roots, 2))
    return freq, dfreq, zeta


def unstable_roots(lam: np.ndarray) -> np.ndarray:
    """bool (n,): any root of the speed's eigenvalues (n, k) in the right half plane."""
    return np.any(lam.real > UNSTABLE_TOL * np.maximum(np.abs(lam), 1.0), axis=1)


def modes(lin: LinearModel) -> ModesResult:
    """Natural frequencies, damping ratios and stability at every speed.

    Parameters
    ----------
    lin : LinearModel

    Returns
    -------
    ModesResult
    """
    checks.instance(lin, LinearModel, "modes()", "a LinearModel", "from aeroride.linearise(sweep)")
    lam, vec = lin.eig  # (n, 8), (n, 8, 8)
    masses = np.diagonal(lin.M, axis1=1, axis2=2)  # (n, 4)
    vel = vec[:, 4:, :]  # velocity part (n, 4, 8)
    energy = masses[:, :, None] * np.abs(vel) ** 2
    share = energy / energy.sum(axis=1, keepdims=True)  # (n, 4 dof, 8 roots)
    fast = _compiled_modes(share, lam)
    freq, dfreq, zeta = _numpy_modes(share, lam) if fast is None else fast
    unstable = unstable_roots(lam)
    return ModesResult(
        speed=lin.speed,
        eigenvalues=lam,
        frequency=freq,
        damped_frequency=dfreq,
        damping_ratio=zeta,
        unstable=unstable,
    )
