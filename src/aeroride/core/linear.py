"""Linearisation at every speed of a sweep (seed eqs. 13-14, 16, 18-19).

About the quasi-static state the equations of motion (``aeroride.core.model``) become::

    M ddq + C dq + K q = B0 u + B1 du,        y = Cq q + Cdq dq + Du u + Ddu du

with road heights u = (u_front, u_rear) and outputs y the front and rear tyre contact-load
variations. K holds the tangent wheel rates, the tyres and the aero stiffness (the aeromap's
ride-height derivatives, not symmetric in general); C the dampers, the tyre damping and the aero
damping of the induced angle of attack (proportional to rho*V/2, so it vanishes at rest).

The first-order form uses x = (q, dq - M^-1 B1 u) so that no input derivative enters the state
equation::

    dx = A x + B u,   y = Cs x + Ds u + E du

E = Ddu is the tyre-damping feedthrough of the road *velocity*; it is zero for undamped tyres
(the seed's case, seed eq. 19), and then (A, B, Cs, Ds) is an ordinary proper state-space model.

Beside the contact loads the model carries the *motion* outputs ``ym = Cm x + Dm u + Em du``
(:data:`MOTION_OUTPUTS`): wheel travel, its velocity, tyre deflection and its rate per axle, the
quantities the equivalent linearisation and the contact probabilities need.

With ``aero.datum = "road"`` the aero loads act on the clearance to the road under each axle:
the road enters the aero forces through ``P' G`` in ``B0`` (:func:`aero_road_input`), so a long
road wave that lifts car and road together changes no downforce.

The element rates are the tangent ones at the quasi-static point unless given per speed
(``linearise(sweep, wheel_rate=..., wheel_damping=..., tyre_rate=..., tyre_damping=...)``), as
the equivalent linearisation (:mod:`aeroride.core.equivalent_analysis`) does.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, TypeVar

import numpy as np

from aeroride.core import checks
from aeroride.core.cache import DerivedCache
from aeroride.core.conventions import to_kph
from aeroride.core.model import mass_matrix
from aeroride.core.quasistatic import SweepResult
from aeroride.errors import InputError

T = TypeVar("T")

# body points at the axles: (hf, hr) = P @ q
_SEL_U = np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])

MOTION_OUTPUTS = (
    "travel_front",  # [m] wheel travel from the quasi-static point, compression positive
    "travel_rear",
    "travel_velocity_front",  # [m/s] its rate (the damper's shaft velocity at the wheel)
    "travel_velocity_rear",
    "tyre_deflection_front",  # [m] road height minus unsprung height, compression positive
    "tyre_deflection_rear",
    "tyre_deflection_rate_front",  # [m/s]
    "tyre_deflection_rate_rear",
)
"""Rows of the motion outputs ``Cm x + Dm u + Em du`` of a :class:`LinearModel`."""


def _kinematics(a: float, b: float):
    """T: wheel travels from q; P: body heights at the axles from q."""
    t = np.array([[-1.0, -a, 1.0, 0.0], [-1.0, b, 0.0, 1.0]])
    p = np.array([[1.0, a, 0.0, 0.0], [1.0, -b, 0.0, 0.0]])
    return t, p


@dataclass(frozen=True)
class LinearModel:
    """The linear half car at each speed of a sweep. Axis 0 of every array is the speed.

    Attributes hold the second-order form (M, C, K, B0, B1 and the output maps) and the
    first-order form (A, B, Cs, Ds, E); ``tau`` is the wheelbase delay L/V (inf at rest).
    The eigen-decomposition of A is computed on first use (``eig``) and kept in a cache created
    with the model, so a ``dataclasses.replace`` copy never sees a stale one.
    """

    sweep: SweepResult
    M: np.ndarray  # (n, 4, 4) [kg, kg*m^2]
    C: np.ndarray  # (n, 4, 4) damping [N*s/m ...]
    K: np.ndarray  # (n, 4, 4) stiffness [N/m ...]
    B0: np.ndarray  # (n, 4, 2) road displacement input
    B1: np.ndarray  # (n, 4, 2) road velocity input (tyre damping)
    K_aero: np.ndarray  # (n, 4, 4) aero part of K
    C_aero: np.ndarray  # (n, 4, 4) aero part of C
    A: np.ndarray  # (n, 8, 8)
    B: np.ndarray  # (n, 8, 2) columns: front road, rear road (delayed by tau)
    Cs: np.ndarray  # (n, 2, 8) rows: front, rear contact-load variation [N]
    Ds: np.ndarray  # (n, 2, 2)
    E: np.ndarray  # (n, 2, 2) feedthrough of the road velocity (tyre damping)
    tau: np.ndarray  # (n,) [s] L/V
    Cm: np.ndarray  # (n, 8, 8) motion outputs (MOTION_OUTPUTS) from the state
    Dm: np.ndarray  # (n, 8, 2) from the road heights
    Em: np.ndarray  # (n, 8, 2) from the road velocities
    aero_on_road: np.ndarray  # bool (n,): the aero loads act on the height above the road
    _cache: DerivedCache = field(
        default_factory=DerivedCache, init=False, repr=False, compare=False
    )

    @property
    def speed(self) -> np.ndarray:
        """Speeds [m/s] (n,), those of the sweep."""
        return self.sweep.speed

    @property
    def eig(self) -> tuple[np.ndarray, np.ndarray]:
        """Eigenvalues (n, 8) [1/s] and right eigenvectors (n, 8, 8) of A, computed once."""
        return self._cache.get("eig", lambda: np.linalg.eig(self.A))

    def cached(self, key: str, compute: Callable[[], T]) -> T:
        """A value derived from this model, computed by ``compute()`` on first use, then kept."""
        return self._cache.get(key, compute)

    def seed_cache(self, key: str, value: Any) -> None:
        """Store a derived value computed elsewhere (a slice of a larger model's ``eig``)."""
        self._cache.put(key, value)

    def rows(self, rows) -> LinearModel:
        """The speeds ``rows`` (indices or a mask) of the per-speed arrays.

        The ``sweep`` stays whole (pass the speeds separately); an eigen-decomposition already
        computed is sliced, not recomputed (one not yet computed is left to the slice).
        """
        import dataclasses

        kw = {
            f.name: getattr(self, f.name)[rows]
            for f in dataclasses.fields(self)
            if f.init and f.name != "sweep"
        }
        out = dataclasses.replace(self, **kw)
        if "eig" in self._cache:
            lam, vec = self.eig
            out.seed_cache("eig", (lam[rows], vec[rows]))
        return out

    @property
    def speed_kph(self) -> np.ndarray:
        """Speeds [km/h] (n,), for display."""
        return np.asarray(to_kph(self.sweep.speed))

    def to_control(self, i: int):
        """python-control ``StateSpace`` at speed index i (inputs: front road, rear road).

        The rear input is the front one delayed by ``tau[i]``; python-control has no pure delay,
        so apply ``exp(-j*w*tau)`` to the second column yourself. Needs tyre damping zero and
        the python-control package (an ``InputError`` saying how to install it otherwise).
        """
        try:
            import control
        except ImportError:
            raise InputError(
                "LinearModel.to_control() needs the python-control package: "
                "pip install 'aeroride[control]'"
            ) from None

        if np.any(self.E[i] != 0):
            raise InputError(
                "with tyre damping the contact load feeds the road velocity through "
                "(E != 0): no proper state-space model with road-height inputs exists"
            )
        return control.ss(self.A[i], self.B[i], self.Cs[i], self.Ds[i])


def axle_damping(axle) -> float:
    """``axle.damping`` [N*s/m] (the dampers' tangent rate at the wheel), kept per axle: a
    damper curve's rate at zero velocity costs ~13 us, asked several times per analysis."""
    try:
        return _axle_damping(axle)
    except TypeError:  # an unhashable axle
        return float(axle.damping)


@lru_cache(maxsize=256)
def _axle_damping(axle) -> float:
    return float(axle.damping)


def _dampings(car) -> list[float]:
    """The tangent wheel damping [N*s/m] of the (front, rear) axle."""
    return [axle_damping(car.front), axle_damping(car.rear)]


def _per_speed(value, default, n: int, name: str) -> np.ndarray:
    """An (n, 2) array of element rates per speed and axle (the default where None)."""
    if value is None:
        return np.broadcast_to(np.asarray(default, dtype=float), (n, 2))
    out = np.asarray(value, dtype=float)
    if out.shape != (n, 2) or not np.all(np.isfinite(out)) or np.any(out < 0.0):
        raise InputError(
            f"linearise(): {name} must be finite, >= 0 and shaped (speeds, 2 axles) = ({n}, 2)"
        )
    return out


def _first_order(mm, cc, kk, b0, b1, kt, ct):
    """The first-order form (A, B, Cs, Ds, E) of ``M q'' + C q' + K q = B0 u + B1 u'``.

    The state is ``x = (q, q' - M^-1 B1 u)``, so that u' does not enter the state equation;
    the contact-load output is ``Cs x + Ds u + E u'``. ``kt`` and ``ct`` are the tyre rates and
    damping per speed and axle (n, 2). Also returns ``M^-1 B1`` for the motion outputs.
    """
    n = mm.shape[0]
    # one mass matrix for every speed (a broadcast view): one inverse, the same numbers
    minv = (
        np.broadcast_to(np.linalg.inv(mm[0]), mm.shape) if mm.strides[0] == 0 else np.linalg.inv(mm)
    )
    minv_b1 = minv @ b1
    zero = np.zeros((n, 4, 4))
    eye = np.broadcast_to(np.eye(4), (n, 4, 4))
    a_mat = np.concatenate(
        [np.concatenate([zero, eye], axis=2), np.concatenate([-minv @ kk, -minv @ cc], axis=2)],
        axis=1,
    )
    b_mat = np.concatenate([minv_b1, minv @ (b0 - cc @ minv_b1)], axis=1)
    cq = -kt[:, :, None] * _SEL_U
    cdq = -ct[:, :, None] * _SEL_U
    cs = np.concatenate([cq, cdq], axis=2)
    ds = kt[:, :, None] * np.eye(2) + cdq @ minv_b1
    e = ct[:, :, None] * np.eye(2)
    return a_mat, b_mat, cs, ds, e, minv_b1


def linearise(
    sweep: SweepResult,
    *,
    wheel_rate=None,
    wheel_damping=None,
    tyre_rate=None,
    tyre_damping=None,
) -> LinearModel:
    """Linear model about the quasi-static state at each speed of ``sweep``.

    Parameters
    ----------
    sweep : SweepResult
        The quasi-static sweep (:func:`aeroride.sweep`) the model is linearised about.
    wheel_rate, wheel_damping, tyre_rate, tyre_damping : array (n, 2), optional
        Element rates per speed and axle [N/m, N*s/m] replacing the tangent ones: the
        suspension wheel rate (default the sweep's ``axle_rate``), the suspension wheel damping
        (default the dampers' rate at zero velocity), the tyre rate and damping (default the
        car's). The equivalent linearisation passes its own.

    Returns
    -------
    LinearModel
        Mass, damping and stiffness matrices and the road input per speed.

    Notes
    -----
    Stiffness: ``K = T' diag(K_wheel) T + diag(0, 0, k_tf, k_tr) + P' G P`` with T the wheel
    travel and P the body heights at the axles (seed eqs. 10-11), and ``G[i, j] = q*S*dCzX_i/dh_j``
    the aero stiffness (seed eqs. 13-14). Damping: ``C = T' diag(c) T + diag(0, 0, c_tf, c_tr) +
    (rho*S*V/2) P' dCz/dh W`` with W the induced-angle map of (dz_s, dphi) to the effective ride
    heights times V (seed eqs. 15-16, with the sign of ``docs/conventions.md``).
    """
    checks.instance(sweep, SweepResult, "linearise()", "a SweepResult", "from aeroride.sweep(car)")
    car = sweep.car
    n = sweep.speed.size
    a, b = car.a, car.b
    t, p = _kinematics(a, b)
    lq = car.induced_lever
    w = np.array([[-a, a * lq, 0.0, 0.0], [b, -b * lq, 0.0, 0.0]])  # V * d h_eff / d dq

    h = sweep.ride_height
    _, _, dczf, dczr = car.aero.axle_coefficients(h[:, 0], h[:, 1])
    dcz = np.array([dczf, dczr]).transpose(2, 0, 1)  # (n, 2 axles, d/dhf and d/dhr)
    rho_s = car.aero.air_density * car.aero.reference_area
    g_stiff = 0.5 * rho_s * sweep.speed[:, None, None] ** 2 * dcz
    g_damp = 0.5 * rho_s * sweep.speed[:, None, None] * dcz

    kw = _per_speed(wheel_rate, sweep.axle_rate, n, "wheel_rate")
    cw = _per_speed(wheel_damping, _dampings(car), n, "wheel_damping")
    kt = _per_speed(tyre_rate, [car.front.tyre_rate, car.rear.tyre_rate], n, "tyre_rate")
    ct = _per_speed(
        tyre_damping, [car.front.tyre_damping, car.rear.tyre_damping], n, "tyre_damping"
    )

    k_susp = np.einsum("ia,ni,ib->nab", t, kw, t)
    c_susp = np.einsum("ia,ni,ib->nab", t, cw, t)
    k_tyre = np.einsum("ia,ni,ib->nab", _SEL_U, kt, _SEL_U)
    c_tyre = np.einsum("ia,ni,ib->nab", _SEL_U, ct, _SEL_U)
    k_aero = np.einsum("ia,nij,jb->nab", p, g_stiff, p)
    c_aero = np.einsum("ia,nij,jb->nab", p, g_damp, w)

    mm = np.broadcast_to(mass_matrix(car), (n, 4, 4))
    kk = k_susp + k_tyre + k_aero
    cc = c_susp + c_tyre + c_aero
    b0 = _SEL_U.T[None] * kt[:, None, :]
    if car.aero.datum == "road":
        b0 = b0 + aero_road_input(k_aero, car.a, car.b)
    b1 = _SEL_U.T[None] * ct[:, None, :]

    first = _first_order(mm, cc, kk, b0, b1, kt, ct)
    return assembled(sweep, np.array(mm), cc, kk, np.array(b0), np.array(b1), k_aero, c_aero,
                     first, t)  # fmt: skip


def assembled(sweep, mm, cc, kk, b0, b1, k_aero, c_aero, first, t) -> LinearModel:
    """The :class:`LinearModel` of second-order matrices (n, 4, 4) / (n, 4, 2) at the speeds of
    ``sweep``, with their first-order form ``first = (A, B, Cs, Ds, E, M^-1 B1)`` and the
    motion outputs through ``t`` (the wheel-travel map), as :func:`linearise` builds them (and
    the equivalent model's direct assembly)."""
    a_mat, b_mat, cs, ds, e, minv_b1 = first
    cm, dm, em = _motion_outputs(t, minv_b1)
    car = sweep.car
    return LinearModel(
        sweep=sweep,
        M=mm,
        C=cc,
        K=kk,
        B0=b0,
        B1=b1,
        K_aero=k_aero,
        C_aero=c_aero,
        A=a_mat,
        B=b_mat,
        Cs=cs,
        Ds=ds,
        E=e,
        tau=_wheelbase_delay(car.wheelbase, sweep.speed),
        Cm=cm,
        Dm=dm,
        Em=em,
        aero_on_road=np.full(sweep.speed.size, car.aero.datum == "road"),
    )


def _wheelbase_delay(wheelbase: float, speed: np.ndarray) -> np.ndarray:
    """tau = L/V [s] per speed, inf at rest."""
    moving = speed > 0
    with np.errstate(divide="ignore"):
        return np.where(moving, wheelbase / np.where(moving, speed, 1), np.inf)


def aero_road_input(k_aero: np.ndarray, a: float, b: float) -> np.ndarray:
    """Road input (n, 4, 2) of the aero loads when they act on the height above the road.

    The aero force at the axles is ``G (P q - u)`` instead of ``G P q`` (``aero.datum =
    "road"``): the road heights u under the axles enter the body equations through ``P' G``,
    recovered from the aero stiffness ``K_aero = P' G P`` by the body columns of P. The contact
    loads are tyre forces, so no output map changes; the induced-angle damping stays on the
    body's rates (the road's slope under a wheel is no angle of attack of the car).
    """
    p_body = np.array([[1.0, a], [1.0, -b]])  # (hf, hr) per (z_s, phi)
    return k_aero[:, :, :2] @ np.linalg.inv(p_body)


def with_aero_on_road(lin: LinearModel) -> LinearModel:
    """The linear model with the aero loads acting on the height above the road.

    The same model as :func:`linearise` of a car with ``aero.datum = "road"`` (returned as it is
    when it already is one): ``B0`` gains :func:`aero_road_input` and the first-order input map
    ``B`` follows.
    """
    import dataclasses

    if np.all(lin.aero_on_road):
        return lin
    car = lin.sweep.car
    off = ~np.asarray(lin.aero_on_road, dtype=bool)
    b0 = lin.B0 + off[:, None, None] * aero_road_input(lin.K_aero, car.a, car.b)
    minv = np.linalg.inv(lin.M)
    b_low = lin.B[:, 4:] + minv @ (b0 - lin.B0)
    return dataclasses.replace(
        lin,
        B0=b0,
        B=np.concatenate([lin.B[:, :4], b_low], axis=1),
        aero_on_road=np.ones_like(off),
    )


def _motion_outputs(t: np.ndarray, minv_b1: np.ndarray):
    """(Cm, Dm, Em) of :data:`MOTION_OUTPUTS` for the state x = (q, dq - M^-1 B1 u).

    Travel ``T q``; its velocity ``T dq = T x_v + T M^-1 B1 u``; tyre deflection ``u - S q``
    (S selects the unsprung heights); its rate ``du - S x_v - S M^-1 B1 u``.
    """
    n = minv_b1.shape[0]
    z42 = np.zeros((2, 4))
    eye = np.eye(2)
    rows = np.concatenate(
        [
            np.concatenate([t, z42], axis=1),
            np.concatenate([z42, t], axis=1),
            np.concatenate([-_SEL_U, z42], axis=1),
            np.concatenate([z42, -_SEL_U], axis=1),
        ]
    )
    cm = np.broadcast_to(rows, (n, 8, 8)).copy()
    zero = np.zeros((n, 2, 2))
    dm = np.concatenate(
        [zero, t @ minv_b1, np.broadcast_to(eye, (n, 2, 2)), -_SEL_U @ minv_b1], axis=1
    )
    em = np.concatenate([zero, zero, zero, np.broadcast_to(eye, (n, 2, 2))], axis=1)
    return cm, dm, em
