"""The full car's rig RK4 compiled by numba, from the very functions of
:mod:`aeroride.core.fullcar.rig_rhs`.

As the half car's :mod:`aeroride.core.rig.fast` (whose switch, import and registration of the
shared pieces this module uses: the bump-stop and element records, the aeromap): the right-hand
side and the RK4 loop are handed to numba (``register_jitable``) and the entry points compiled
with ``njit(cache=True)``: one run (the GIL released, so that a batch runs on threads, each run
its own car, constants, start and road) and the forces at the output samples. numba is
optional (``pip install aeroride[fast]``) and imported only when a rig run asks for it; without
it (or with ``AERORIDE_NO_NUMBA=1``) :func:`kernels` returns None and the rig integrates the
same functions in the interpreter.

The first call compiles (some seconds) and writes numba's cache next to ``rig_rhs.py``; later
processes load it. numba's cache watches the file of the function it compiled only; the entry
points here carry a hash of both right-hand sides' sources, so an edit of either compiles anew.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from aeroride.core.rig import fast as half_fast

__all__ = ["Kernels", "available", "kernels", "reset"]


@dataclass(frozen=True)
class Kernels:
    """The compiled entry points: ``run_one`` (:func:`~aeroride.core.fullcar.rig_rhs.rk4_run`
    on arrays, the GIL released, so that runs go in parallel on threads) and ``loads``
    (:func:`~aeroride.core.fullcar.rig_rhs.sample_forces`)."""

    run_one: Any
    loads: Any


_CACHE: dict[str, Kernels | None] = {}


def _sources_stamp() -> str:
    """A hash of the sources the kernels are compiled from: this package's right-hand side and
    the half car's, whose pieces it calls (numba's cache watches the entry point's file only)."""
    import hashlib
    import inspect

    from aeroride.core.fullcar import rig_rhs
    from aeroride.core.rig import rhs

    digest = hashlib.sha256()
    for module in (rhs, rig_rhs):
        digest.update(inspect.getsource(module).encode())
    return digest.hexdigest()


def _build() -> Kernels:
    import numba
    from numba.extending import register_jitable

    from aeroride.core.fullcar import rig_rhs as r

    pieces: tuple = (r._pick, r._add, r._element_forces, r._tyre, r._damping, r._aero, r.forces)
    pieces += (r._rate, r._derivative, r._stage, r._rk4_sum, r._state, r._put, r.rk4_run)
    for fn in (*pieces, r.sample_forces):
        register_jitable(fn)
    stamp = _sources_stamp()  # in the closures: numba keys its cache on their contents too
    step, sample = r.rk4_run, r.sample_forces

    def run_one(p, tab, const, x0, road, h, n_steps, every, out):
        if stamp == "":
            return -1
        return step(p, tab, const, x0, road, h, n_steps, every, out)

    def loads(p, tab, const, x, road, out):
        if stamp == "":
            return
        sample(p, tab, const, x, road, out)

    # no reference counting (_nrt=False): the kernels allocate nothing, and the counts of the
    # arrays handed from function to function were two thirds of the run time
    opts: dict[str, Any] = {"cache": True, "nogil": True, "_nrt": False}
    return Kernels(run_one=numba.njit(**opts)(run_one), loads=numba.njit(**opts)(loads))


def kernels() -> Kernels | None:
    """The compiled kernels (built once per process), or None without numba."""
    if "k" not in _CACHE:
        # the half car's kernels register the shared pieces and say whether numba is there
        _CACHE["k"] = None if half_fast.kernels() is None else _build()
    return _CACHE["k"]


def available() -> bool:
    """numba is there and the compiled path is on."""
    return kernels() is not None


def reset() -> None:
    """Forget the kernels (the next :func:`kernels` looks for numba again)."""
    _CACHE.clear()
