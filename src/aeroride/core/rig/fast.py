"""The rig's RK4 compiled by numba, from the very functions of :mod:`aeroride.core.rig.rhs`.

Nothing is written twice: :func:`kernels` hands ``rhs.bump_forces``, ``rhs.element_forces``
(damper curves and hysteresis loops), ``rhs.loads``,
``rhs.accelerations`` and ``rhs.rk4_run`` to numba (``register_jitable``: callable from
compiled code, unchanged in Python) and compiles the entry points with ``njit(cache=True)``:
one run, many runs in parallel over the runs (``prange``), and the loads at the output
samples. numba is optional (``pip install aeroride[fast]``): it is imported only when a rig
run asks for it; without it :func:`kernels` returns None and the rig integrates in the
interpreter with the same functions.

The first call compiles (a few seconds) and writes numba's cache next to ``rhs.py``; later
processes load it (well under a second). ``AERORIDE_NO_NUMBA=1`` in the environment turns the
compiled path off (the same switch as the contact-load kernel's, see
:func:`aeroride.core._kernel.numba_switched_off`; the older ``AERORIDE_KERNEL=numpy`` too).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

from aeroride.core._kernel import numba_switched_off

__all__ = ["Kernels", "available", "kernels"]


@dataclass(frozen=True)
class Kernels:
    """The compiled entry points: ``run_one`` (:func:`~aeroride.core.rig.rhs.rk4_run` on
    arrays), ``run_many`` (:func:`~aeroride.core.rig.rhs.rk4_runs`, parallel) and ``loads``
    (:func:`~aeroride.core.rig.rhs.sample_loads`)."""

    run_one: Any
    run_many: Any
    loads: Any


_CACHE: dict[str, Kernels | None] = {}


def _import_numba():
    """numba, or None when it is not installed or turned off (the tests replace this)."""
    if numba_switched_off():
        return None
    try:
        return importlib.import_module("numba")
    except ImportError:
        return None


def _build(numba) -> Kernels:
    from numba.extending import register_jitable

    from aeroride.core.rig import rhs

    for fn in (
        rhs.bump_record_force,
        rhs.bump_record_length,
        rhs.bump_range_forces,
        rhs.bump_forces,
        rhs._curve_length,
        rhs.curve_value,
        rhs.element_record_force,
        rhs.element_record_length,
        rhs.element_forces,
        rhs.aero_coefficients,
        rhs._grid_row,
        rhs.grid_value,
        rhs.loads,
        rhs.accelerations,
        rhs.rk4_run,
    ):
        register_jitable(fn)
    rhs.prange = numba.prange  # range in the interpreter too; parallel loop when compiled
    run_one = numba.njit(cache=True, nogil=True)(rhs.rk4_run)
    run_many = numba.njit(cache=True, parallel=True)(rhs.rk4_runs)
    loads = numba.njit(cache=True, nogil=True)(rhs.sample_loads)
    return Kernels(run_one=run_one, run_many=run_many, loads=loads)


def kernels() -> Kernels | None:
    """The compiled kernels (built once per process), or None without numba."""
    if "k" not in _CACHE:
        numba = _import_numba()
        _CACHE["k"] = None if numba is None else _build(numba)
    return _CACHE["k"]


def available() -> bool:
    """numba is there and the compiled path is on."""
    return kernels() is not None


def reset() -> None:
    """Forget the kernels (the next :func:`kernels` looks for numba again)."""
    _CACHE.clear()
