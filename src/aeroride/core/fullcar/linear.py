"""Linearisation of the full car at every speed of a sweep, and its modes.

About the quasi-static state ``M ddq + C dq + K q = B0 u + B1 du`` with road heights
u = (u_FL, u_FR, u_RL, u_RR) and outputs y the four tyre contact-load variations. As for the half
car (``aeroride.core.linear``) the first-order form uses x = (q, dq - M^-1 B1 u)::

    dx = A x + B u,   y = Cs x + Ds u + E du

Modes are named by the share of each eigenvector's kinetic energy in the modal coordinates
``MODE_NAMES``: heave, pitch, roll of the body; the in-phase (hop) and anti-phase (tramp)
motions of each axle's wheels. The warp of the wheels (FL and RR against FR and RL) is not an
eigenmode of its own: it is the anti-phase combination of the two tramps (``warp_stiffness``).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from aeroride.core.cache import DerivedCache
from aeroride.core.conventions import to_kph
from aeroride.core.fullcar import model
from aeroride.core.fullcar.quasistatic import FullSweepResult, aero_gradient, stiffness
from aeroride.core.modes import _unit_modes, unstable_roots
from aeroride.errors import InputError

MODE_NAMES = (
    "heave",
    "pitch",
    "roll",
    "front wheel hop",
    "front wheel tramp",
    "rear wheel hop",
    "rear wheel tramp",
)
# modal coordinates r = MODAL @ q: body (heave, pitch, roll), then per axle (L+R)/2, (L-R)/2
_SEL = np.zeros((4, 7))  # the unsprung heaves of q
_SEL[:, 3:] = np.eye(4)
_MODAL = np.zeros((7, 7))
_MODAL[:3, :3] = np.eye(3)
_MODAL[3, 3:5] = _MODAL[5, 5:7] = 0.5
_MODAL[4, 3:5] = _MODAL[6, 5:7] = (0.5, -0.5)


@dataclass(frozen=True)
class FullLinearModel:
    """The linear full car at each speed. Axis 0 of every array is the speed."""

    sweep: FullSweepResult
    M: np.ndarray  # (n, 7, 7)
    C: np.ndarray  # (n, 7, 7) [N*s/m ...]
    K: np.ndarray  # (n, 7, 7) [N/m ...]
    B0: np.ndarray  # (n, 7, 4) road displacement input (FL, FR, RL, RR)
    B1: np.ndarray  # (n, 7, 4) road velocity input (tyre damping)
    K_aero: np.ndarray  # (n, 7, 7)
    C_aero: np.ndarray  # (n, 7, 7)
    A: np.ndarray  # (n, 14, 14)
    B: np.ndarray  # (n, 14, 4)
    Cs: np.ndarray  # (n, 4, 14) contact-load variation of each corner [N]
    Ds: np.ndarray  # (n, 4, 4)
    E: np.ndarray  # (n, 4, 4) feedthrough of the road velocity
    tau: np.ndarray  # (n,) [s] wheelbase delay L/V (inf at rest)
    _cache: DerivedCache = field(
        default_factory=DerivedCache, init=False, repr=False, compare=False
    )

    @property
    def eig(self) -> tuple[np.ndarray, np.ndarray]:
        """Eigenvalues (n, 14) [1/s] and right eigenvectors (n, 14, 14) of A, computed once."""
        return self._cache.get("eig", lambda: np.linalg.eig(self.A))

    @property
    def speed(self) -> np.ndarray:
        """Speeds [m/s] (n,)."""
        return self.sweep.speed

    @property
    def speed_kph(self) -> np.ndarray:
        """Speeds [km/h] (n,)."""
        return np.asarray(to_kph(self.sweep.speed))

    def ride_height_rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Output maps of the ride height above the road at the corners (FL, FR, RL, RR).

        ``dh_c = z_s + x_c phi + y_c theta - u_c``: the body height above corner c (the rows of
        :func:`aeroride.core.fullcar.model.body_points`) less the road under its tyre, the
        full car's ``-(wheel travel + tyre deflection)``. The first seven states are ``q``
        itself, so ``C = [P, 0]``, ``D = -I`` and ``E = 0``.

        Returns
        -------
        (C (n, 4, 14), D (n, 4, 4), E (n, 4, 4))
            [m/m] per speed, in the form of the contact-load rows ``(Cs, Ds, E)``.
        """
        n = self.speed.size
        c = np.zeros((n, 4, 14))
        c[:, :, :7] = model.body_points(self.sweep.full_car)
        d = np.broadcast_to(-np.eye(4), (n, 4, 4)).copy()
        return c, d, np.zeros((n, 4, 4))

    def to_control(self, i: int):
        """python-control ``StateSpace`` at speed index i (inputs FL, FR, RL, RR road)."""
        import control

        if np.any(self.E[i] != 0):
            raise InputError("with tyre damping (E != 0) there is no proper state-space model")
        return control.ss(self.A[i], self.B[i], self.Cs[i], self.Ds[i])


def _first_order(mm, kk, cc, b0, b1, kt, ct):
    """(A, B, Cs, Ds, E) with the tyre rates and damping ``kt``, ``ct`` per speed (n, 4)."""
    n = kk.shape[0]
    minv = np.linalg.inv(mm)
    minv_b1 = minv @ b1
    zero = np.zeros((n, 7, 7))
    eye = np.broadcast_to(np.eye(7), (n, 7, 7))
    a_mat = np.concatenate(
        [np.concatenate([zero, eye], axis=2), np.concatenate([-minv @ kk, -minv @ cc], axis=2)],
        axis=1,
    )
    b_mat = np.concatenate([minv_b1, minv @ (b0 - cc @ minv_b1)], axis=1)
    cdq = -ct[:, :, None] * _SEL
    cs = np.concatenate([-kt[:, :, None] * _SEL, cdq], axis=2)
    ds = kt[:, :, None] * np.eye(4) + cdq @ minv_b1
    e = ct[:, :, None] * np.eye(4)
    return a_mat, b_mat, cs, ds, e


def _per_speed(value, default, shape: tuple[int, ...], name: str) -> np.ndarray:
    if value is None:
        return np.broadcast_to(np.asarray(default, dtype=float), shape).copy()
    out = np.asarray(value, dtype=float)
    if out.shape != shape or not np.all(np.isfinite(out)):
        raise InputError(f"full-car linearise(): {name} must be finite and shaped {shape}")
    return out


def linearise(
    sw: FullSweepResult,
    *,
    corner_rate=None,
    corner_damping=None,
    tyre_rate=None,
    tyre_damping=None,
) -> FullLinearModel:
    """Linear model of the full car about the quasi-static state at each speed of ``sw``.

    Parameters
    ----------
    sw : FullSweepResult
    corner_rate, corner_damping : array (n, 4, 4), optional
        Suspension stiffness [N/m] and damping [N*s/m] in wheel-travel space (corner, heave and
        bar or roll-damper blocks) replacing the tangent ones (the sweep's ``corner_rate``, the
        dampers' rates at zero velocity); the equivalent linearisation passes its own.
    tyre_rate, tyre_damping : array (n, 4), optional
        Tyre rate [N/m] and damping [N*s/m] per corner (default the car's).

    Notes
    -----
    ``K = T' K_s T + diag(0, 0, 0, k_t) + P' S G Pa`` with T the wheel travels, K_s the tangent
    suspension stiffness in wheel space (corner springs and bump stops, heave elements on the
    mean travel, bars on the difference), P the body points, S the equal left/right split of the
    axle loads, G the aero stiffness of the half car and Pa the mean axle heights;
    ``C = T' C_s T + diag(0, 0, 0, c_t) + P' S (G/V) W`` with W the induced-angle map. With
    ``aero.datum = "road"`` the road under each axle (the mean of its two tracks) enters the aero
    loads: ``B0`` gains ``P' S G Ua``, Ua the axle means of the four road heights.
    """
    if not isinstance(sw, FullSweepResult):
        raise InputError("full-car linearise(): expected a FullSweepResult (fullcar.sweep)")
    full = sw.full_car
    n = sw.speed.size
    _, k_aero, ks_tangent = stiffness(full, sw.speed, sw.q)
    ks = _per_speed(corner_rate, ks_tangent, (n, 4, 4), "corner_rate")
    cs_w = _per_speed(
        corner_damping, model.damping_matrix_corners(full), (n, 4, 4), "corner_damping"
    )
    kt = _per_speed(tyre_rate, full.tyre_rate, (n, 4), "tyre_rate")
    ct = _per_speed(tyre_damping, full.tyre_damping, (n, 4), "tyre_damping")
    t, p = model.travel_map(full), model.body_points(full)
    g_stiff, g_damp = aero_gradient(full, sw.speed, sw.axle_ride_height)
    split = 0.5 * model._PAIR.T
    ps = p.T @ split  # (7, 2): the axle loads' generalised forces
    c_aero = ps @ g_damp @ model.induced_map(full)
    kk = t.T @ ks @ t + k_aero
    cc = t.T @ cs_w @ t + c_aero
    kk[:, 3:, 3:] += kt[:, :, None] * np.eye(4)
    cc[:, 3:, 3:] += ct[:, :, None] * np.eye(4)
    mm = np.broadcast_to(full.mass_matrix, (n, 7, 7)).copy()
    b0 = kt[:, None, :] * _SEL.T[None]
    if full.car.aero.datum == "road":  # the aero loads see the height above the road under
        # each axle, the mean of its two tracks: Q gains P' S G Ua u (the half car's P' G u)
        b0 = b0 + ps @ g_stiff @ (0.5 * model._PAIR)
    b1 = ct[:, None, :] * _SEL.T[None]
    a_mat, b_mat, cs, ds, e = _first_order(mm, kk, cc, b0, b1, kt, ct)
    with np.errstate(divide="ignore"):
        v = np.where(sw.speed > 0, sw.speed, 1.0)
        tau = np.where(sw.speed > 0, full.car.wheelbase / v, np.inf)
    return FullLinearModel(
        sweep=sw, M=mm, C=cc, K=kk, B0=b0, B1=b1, K_aero=k_aero, C_aero=c_aero,
        A=a_mat, B=b_mat, Cs=cs, Ds=ds, E=e, tau=tau,
    )  # fmt: skip


@dataclass(frozen=True)
class FullModesResult:
    """Per speed (axis 0) and per mode (axis 1, in ``MODE_NAMES`` order).

    As for the half car (``aeroride.core.modes``): an oscillatory mode (a conjugate pair) has
    ``f_n = |lambda|/2pi`` and ``zeta = -Re(lambda)/|lambda|``; an overdamped one (two real
    roots l1, l2) ``f_n = sqrt(l1 l2)/2pi``, ``zeta = -(l1 + l2)/(2 w_n) >= 1`` and a damped
    frequency of 0; a divergence (real roots of opposite signs) a negative ratio.
    """

    speed: np.ndarray  # [m/s] (n,)
    eigenvalues: np.ndarray  # [1/s] (n, 14)
    frequency: np.ndarray  # [Hz] (n, 7) undamped natural frequency
    damping_ratio: np.ndarray  # [-] (n, 7)
    unstable: np.ndarray  # bool (n,)
    names: tuple[str, ...] = MODE_NAMES
    damped_frequency: np.ndarray | None = None  # [Hz] (n, 7), 0 for overdamped modes
    roots: np.ndarray | None = None  # (n, 7, 2) indices into eigenvalues of each mode's roots


def _units(lam_k: np.ndarray) -> tuple[list[tuple[int, int]], list[int]]:
    """The conjugate pairs (upper, lower root) and the real roots of one speed's eigenvalues.

    Each upper root takes the nearest free lower root, in order (as ``aeroride.core.modes``).
    """
    pairs, free = [], [int(j) for j in np.flatnonzero(lam_k.imag < 0)]
    for i in np.flatnonzero(lam_k.imag > 0):
        j = min(free, key=lambda m: abs(lam_k[m] - np.conj(lam_k[i])))
        free.remove(j)
        pairs.append((int(i), j))
    return pairs, [int(i) for i in np.flatnonzero(lam_k.imag == 0)]


def _assign_roots(lam_k: np.ndarray, share_k: np.ndarray) -> np.ndarray:
    """Root indices (7 modes, 2) of one speed with the largest total energy share.

    A mode takes a whole conjugate pair or two real roots (an overdamped mode). Every choice of
    the modes that take the pairs is tried; for each, the pairs go one-to-one to those modes and
    the real roots two by two to the others (two assignments), and the best total is kept: the
    optimum over every pairing of the real roots and every one-to-one assignment, as the half
    car's search, without enumerating the pairings (up to 13!! of them here).
    """
    from scipy.optimize import linear_sum_assignment  # scipy.optimize only when pairing

    pairs, reals = _units(lam_k)
    nm = share_k.shape[0]
    vc = share_k[:, pairs].sum(axis=2).T if pairs else np.zeros((0, nm))  # (pair, mode)
    vr = share_k[:, reals].T  # (real root, mode)
    none = np.zeros(0, int)
    best, best_total = np.zeros((nm, 2), int), -np.inf
    for chosen in itertools.combinations(range(nm), len(pairs)):
        sub = np.array(chosen, dtype=int)
        slots = np.repeat(np.setdiff1d(np.arange(nm), sub), 2)  # two real roots per mode
        rc, cc = linear_sum_assignment(-vc[:, sub]) if pairs else (none, none)
        rr, cr = linear_sum_assignment(-vr[:, slots]) if reals else (none, none)
        total = vc[rc, sub[cc]].sum() + vr[rr, slots[cr]].sum()
        if total > best_total:
            best_total = total
            for u, c in zip(rc, cc, strict=True):
                best[sub[c]] = pairs[u]
            for m in np.unique(slots):
                best[m] = sorted(reals[r] for r, c in zip(rr, cr, strict=True) if slots[c] == m)
    return best


def _energy_share(lin: FullLinearModel, vec: np.ndarray) -> np.ndarray:
    """Share (n, 7 modal coordinates, 14 roots) of each root's kinetic energy."""
    inv = np.linalg.inv(_MODAL)
    modal_mass = np.diagonal(inv.T @ lin.M[0] @ inv)  # diagonal for equal left/right masses
    vel = np.einsum("ij,njk->nik", _MODAL, vec[:, 7:, :])
    energy = modal_mass[None, :, None] * np.abs(vel) ** 2
    return energy / energy.sum(axis=1, keepdims=True)


def full_modes(lin: FullLinearModel) -> FullModesResult:
    """Natural frequencies and damping ratios of the named modes at every speed.

    Each mode is named by its modal participation: the share of its roots' kinetic energy in
    the body's heave, pitch and roll and in each axle's in-phase (hop) and anti-phase (tramp)
    wheel motion, with the one-to-one assignment of conjugate pairs and pairs of real roots of
    the largest total share (``_assign_roots``). Overdamped modes are reported as the half car's.

    Parameters
    ----------
    lin : FullLinearModel

    Returns
    -------
    FullModesResult
    """
    lam, vec = lin.eig
    share = _energy_share(lin, vec)
    roots = np.array([_assign_roots(lam[k], share[k]) for k in range(lam.shape[0])], dtype=int)
    roots = roots.reshape(lam.shape[0], 7, 2)
    freq, dfreq, zeta = _unit_modes(np.take_along_axis(lam[:, None, :], roots, axis=2))
    return FullModesResult(
        speed=lin.speed,
        eigenvalues=lam,
        frequency=freq,
        damping_ratio=zeta,
        unstable=unstable_roots(lam),
        damped_frequency=dfreq,
        roots=roots,
    )


def warp_stiffness(lin: FullLinearModel) -> np.ndarray:
    """Static warp stiffness at the wheels with the body free [N/m] (n,).

    The force per unit warp ``w`` of the wheel heights (FL and RR up by w/2, FR and RL down
    by w/2) with the body (heave, pitch, roll) in equilibrium: the Schur complement of the
    suspension stiffness, tyres and aero excluded.
    """
    k = lin.K - lin.K_aero
    k = k.copy()
    k[:, 3:, 3:] -= np.diag(lin.sweep.full_car.tyre_rate)
    kbb, kbw, kww = k[:, :3, :3], k[:, :3, 3:], k[:, 3:, 3:]
    kw = kww - np.swapaxes(kbw, 1, 2) @ np.linalg.solve(kbb, kbw)
    w = np.array([0.5, -0.5, -0.5, 0.5])
    return np.einsum("i,nij,j->n", w, kw, w)
