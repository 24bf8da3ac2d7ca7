"""The rig's RK4 compiled by numba, from the very functions of :mod:`aeroride.core.rig.rhs`.

Nothing is written twice: :func:`kernels` hands ``rhs.bump_forces``, ``rhs.element_forces``
(damper curves and hysteresis loops), ``rhs.loads``,
``rhs.accelerations`` and ``rhs.rk4_run`` to numba (``register_jitable``: callable from
compiled code, unchanged in Python) and compiles the entry points with ``njit(cache=True)``:
one run and the loads at the output samples without reference counting (``_nrt=False``: they
allocate nothing; twice as fast, the same bits), and many runs in parallel over the runs
(``prange``). The single-run entry points carry a hash of ``rhs.py``: numba's cache watches
the file of the function it compiled only, and not its options. numba is optional (``pip
install aeroride[fast]``): it is imported only when a rig run asks for it; without it
:func:`kernels` returns None and the rig integrates in the interpreter with the same functions.

The first call compiles (a few seconds) and writes numba's cache next to ``rhs.py`` and this
file; later processes load it (well under a second). ``AERORIDE_NO_NUMBA=1`` in the
environment turns the compiled path off (the same switch as the contact-load kernel's, see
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
        rhs.sample_loads,
    ):
        register_jitable(fn)
    rhs.prange = numba.prange  # range in the interpreter too; parallel loop when compiled
    stamp = _source_stamp(rhs)  # in the closures: numba keys its cache on their contents too
    step, many, sample = rhs.rk4_run, rhs.rk4_runs, rhs.sample_loads

    def run_one(p, bump, run, x0, uf, ur, duf, dur, h, n_steps, every, out):
        if stamp == "":
            return -1
        return step(p, bump, run, x0, uf, ur, duf, dur, h, n_steps, every, out)

    def loads(p, bump, run, x, uf, ur, duf, dur, out):
        if stamp == "":
            return
        sample(p, bump, run, x, uf, ur, duf, dur, out)

    # no reference counting (_nrt=False) in the single-run kernels: they allocate nothing, and
    # the counts of the arrays handed from function to function cost a share of the run time
    flat: dict[str, Any] = {"cache": True, "nogil": True, "_nrt": False}
    return Kernels(
        run_one=numba.njit(**flat)(run_one),
        run_many=numba.njit(cache=True, parallel=True)(many),
        loads=numba.njit(**flat)(loads),
    )


def _source_stamp(module) -> str:
    """A hash of the right-hand side's source and of the compile options: the entry points are
    defined here, and numba's cache watches their file only (and not the options)."""
    import hashlib
    import inspect

    return hashlib.sha256((inspect.getsource(module) + "nrt-off").encode()).hexdigest()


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
