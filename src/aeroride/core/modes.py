"""Modes and stability of the linear model at every speed.

The eigenvalues of A (batched over speeds) are assigned to the four degrees of freedom (heave,
pitch, front and rear wheel hop) by the share of the mode's kinetic energy each holds
(``m_i * |v_i|^2`` of the velocity part of the eigenvector), with a one-to-one assignment
(scipy's ``linear_sum_assignment``). A DOF gets either a complex pair (an oscillatory mode:
``f_n = |lambda|/2pi``, ``zeta = -Re(lambda)/|lambda|``) or two real roots (an overdamped mode:
``w_n = sqrt(l1*l2)``, ``zeta = -(l1+l2)/(2 w_n)``, as for a single-DOF oscillator).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from aeroride.core.linear import LinearModel
from aeroride.core.model import DOF_NAMES
from aeroride.core.quasistatic import to_kph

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
        return to_kph(self.speed)

    @property
    def unstable_kph(self) -> list[float]:
        return [float(v) for v in self.speed_kph[self.unstable]]

    def to_dataframe(self):
        import pandas as pd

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


def modes(lin: LinearModel) -> ModesResult:
    """Natural frequencies, damping ratios and stability at every speed."""
    lam, vec = np.linalg.eig(lin.A)  # (n, 8), (n, 8, 8)
    masses = np.diagonal(lin.M, axis1=1, axis2=2)  # (n, 4)
    vel = vec[:, 4:, :]  # velocity part (n, 4, 8)
    energy = masses[:, :, None] * np.abs(vel) ** 2
    share = energy / energy.sum(axis=1, keepdims=True)  # (n, 4 dof, 8 roots)
    n = lam.shape[0]
    freq = np.zeros((n, 4))
    dfreq = np.zeros((n, 4))
    zeta = np.zeros((n, 4))
    for k in range(n):
        # each DOF has two slots, each root takes one; conjugates have equal shares, so they
        # land on the same DOF
        cost = -np.repeat(share[k], 2, axis=0)  # (8 slots, 8 roots)
        rows, cols = linear_sum_assignment(cost)
        for dof in range(4):
            r = lam[k, cols[rows // 2 == dof]]
            if np.all(np.abs(r.imag) > 0):
                wn = np.abs(r[0])
                freq[k, dof] = wn / (2 * np.pi)
                dfreq[k, dof] = np.abs(r[0].imag) / (2 * np.pi)
                zeta[k, dof] = -r[0].real / wn if wn > 0 else 0.0
            else:
                rr = r.real
                prod = rr[0] * rr[1]
                wn = np.sqrt(abs(prod))
                freq[k, dof] = wn / (2 * np.pi)
                zeta[k, dof] = -(rr[0] + rr[1]) / (2 * wn) if wn > 0 else np.inf
                if prod < 0:  # one root in the right half plane: divergence
                    zeta[k, dof] = -abs(zeta[k, dof]) if zeta[k, dof] != 0 else -np.inf
    unstable = np.any(lam.real > UNSTABLE_TOL * np.maximum(np.abs(lam), 1.0), axis=1)
    return ModesResult(
        speed=lin.speed,
        eigenvalues=lam,
        frequency=freq,
        damped_frequency=dfreq,
        damping_ratio=zeta,
        unstable=unstable,
    )
