"""The fused variance kernel against independent routes.

References: the FRF -> delay -> PSD -> Simpson chain of :mod:`aeroride.core.response` (frf,
delayed_sum, simpson_weights), python-control's frequency response of each speed's state-space
model with the delay ``exp(-j w tau)`` applied by hand, the direct batched solve of the
second-order equations (frf_direct), the textbook partial-fraction identity and Simpson's rule on
a closed-form integral.
"""

import subprocess
import sys

import numpy as np
import pytest

import aeroride as ar
from aeroride.core import _kernel as K
from aeroride.core import response as R

FREQ = np.linspace(0.1, 60.0, 1025)  # [Hz] the example's converged grid (2**10 + 1 points)
BACKENDS = [
    "numpy",
    pytest.param(
        "numba", marks=pytest.mark.skipif("K._numba_kernel() is None", reason="numba not installed")
    ),
]


def _reference_sums(lin, road, freq, weights):
    """The response module's own chain, summed with the same weights."""
    h = R.delayed_sum(R.frf(lin, freq), freq, lin.tau)
    psd = (h.real**2 + h.imag**2) * road.temporal_psd(freq, lin.speed)[:, :, None]
    return np.einsum("nfo,wf->nwo", psd, weights)


def _rel(a, b):
    scale = np.maximum(np.abs(b), np.finfo(float).tiny)
    return float(np.max(np.where(b == 0, np.abs(a), np.abs(a - b) / scale)))


def _pair_sums(lin, road, freq, weights, backend):
    """The pair-form kernel (compiled or its numpy twin) on every speed of ``lin``."""
    rows, pairs = K._pairs_of(lin)
    assert rows.size == lin.speed.size  # the example: every speed well conditioned
    scale, shape = K.road_factors(road, freq, lin.speed)
    return K.fused_sums(freq, pairs, lin.Ds, lin.E, lin.tau, scale, shape, weights, backend=backend)


@pytest.mark.parametrize("backend", BACKENDS)
def test_pair_kernel_equals_the_response_chain(example_linear, backend):
    road = ar.iso8608("C")
    w = K.simpson_rows(FREQ)
    got = _pair_sums(example_linear, road, FREQ, w, backend)
    assert _rel(got, _reference_sums(example_linear, road, FREQ, w)) < 1e-12


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("v_kph", [5, 100, 160, 230])
def test_kernel_equals_python_control_with_the_delay_by_hand(example_linear, v_kph, backend):
    import control  # python-control loads only for the tests that use it

    lin = example_linear
    i = int(np.flatnonzero(np.isclose(lin.speed_kph, v_kph))[0])
    road = ar.iso8608("C")
    omega = 2 * np.pi * FREQ
    ref = control.frequency_response(lin.to_control(i), omega).complex  # (2 out, 2 in, f)
    h = ref[:, 0, :] + ref[:, 1, :] * np.exp(-1j * omega * lin.tau[i])  # (2 out, f)
    psd = np.abs(h) ** 2 * road.temporal_psd(FREQ, lin.speed[i : i + 1])[0]
    want = psd @ R.simpson_weights(FREQ)  # (2,) [N^2]
    w = R.simpson_weights(FREQ)[None, :]
    got = K.variance_sums(lin, road, FREQ, w, backend=backend)[i, 0]
    assert _rel(got, want) < 1e-12


def test_numba_equals_numpy_twin_equals_plain_loops(example_linear):
    road = ar.iso8608("B")
    w = K.simpson_rows(FREQ)
    by_numpy = _pair_sums(example_linear, road, FREQ, w, "numpy")
    if K._numba_kernel() is not None:
        by_numba = _pair_sums(example_linear, road, FREQ, w, "numba")
        assert _rel(by_numba, by_numpy) < 1e-13
    # the uncompiled loops (the numba source run as Python) on a few speeds and points
    rows, pairs = K._pairs_of(example_linear)
    sel = rows[[3, 20, -1]]
    f = np.linspace(0.5, 40.0, 97)
    scale, shape = K.road_factors(road, f, example_linear.speed[sel])
    k = np.searchsorted(rows, sel)
    sub = K.PairForm(pairs.p[k], pairs.q[k], pairs.a[k], pairs.b[k], pairs.ok[k])
    args = (
        2 * np.pi * f,
        sub.p,
        sub.q,
        sub.a,
        sub.b,
        example_linear.Ds[sel].reshape(-1, 4),
        example_linear.E[sel].reshape(-1, 4),
        example_linear.tau[sel],
        scale,
        shape,
        np.ones((1, f.size)),
    )
    assert _rel(K._sums_loops(*args), K._sums_numpy(*args)) < 1e-13


def test_pair_form_is_the_partial_fraction_sum():
    # sum_k R_k/(s - l_k) with real roots between the complex ones (any order numpy may give)
    rng = np.random.default_rng(3)
    lam = np.array([[-3.0, -1 + 8j, -1 - 8j, -0.5, -2 + 30j, -2 - 30j, -7.0, -40.0]])
    res = rng.normal(size=(1, 8, 4)) + 1j * rng.normal(size=(1, 8, 4))
    pf = K.pair_form(lam, res)
    assert pf.ok.all()
    s = 1j * 2 * np.pi * np.linspace(0.1, 20, 50)
    direct = (res[0][None, :, :] / (s[:, None, None] - lam[0][None, :, None])).sum(axis=1)
    pairs = (
        (pf.a[0][None] * s[:, None, None] + pf.b[0][None])
        / (
            s[:, None, None] ** 2
            + pf.p[0][None, :, None] * s[:, None, None]
            + pf.q[0][None, :, None]
        )
    ).sum(axis=1)
    assert np.abs(pairs - direct).max() < 1e-12 * np.abs(direct).max()


def test_pair_form_flags_roots_that_do_not_pair():
    lam = np.array([[-1 + 2j, -1 - 2.5j, -3.0, -4.0], [-1 + 2j, -1 - 2j, -3.0, -4.0]])
    pf = K.pair_form(lam, np.ones((2, 4, 4)))
    assert pf.ok.tolist() == [False, True]


@pytest.mark.parametrize("share", [0.0, 0.5])  # all speeds or the worse-conditioned half
def test_ill_conditioned_speeds_take_the_direct_solve(example_car, monkeypatch, share):
    lin = ar.linearise(ar.sweep(example_car))  # fresh: the residues are cached per model
    cond = np.linalg.cond(lin.eig[1])
    limit = np.quantile(cond, share) if share else 0.0
    monkeypatch.setattr(R, "_COND_LIMIT", limit)
    rows, _ = K._pairs_of(lin)
    assert rows.size == np.count_nonzero(cond < limit) < lin.speed.size
    road = ar.iso8608("C")
    w = K.simpson_rows(FREQ)
    got = K.variance_sums(lin, road, FREQ, w)
    # the direct solve agrees with the pole-residue chain to 1e-9 (test_response)
    ref = _reference_sums(ar.linearise(ar.sweep(example_car)), road, FREQ, w)
    assert _rel(got, ref) < 1e-9


def test_rest_gives_zero_and_every_moving_speed_a_positive_variance(example_linear):
    assert example_linear.speed[0] == 0 and np.isinf(example_linear.tau[0])
    for backend in ("numpy", None):
        got = K.variance_sums(
            example_linear, ar.iso8608("C"), FREQ, K.simpson_rows(FREQ), backend=backend
        )
        assert np.all(got[0] == 0.0)
        assert np.all(got[1:] > 0.0) and np.all(np.isfinite(got))


def test_tyre_damping_feedthrough(example_car):
    car = ar.replace_path(example_car, "front.tyre_damping", 1500.0)
    car = ar.replace_path(car, "rear.tyre_damping", 1800.0)
    lin = ar.linearise(ar.sweep(car))
    road = ar.iso8608("C")
    w = K.simpson_rows(FREQ)
    assert _rel(K.variance_sums(lin, road, FREQ, w), _reference_sums(lin, road, FREQ, w)) < 1e-12


def test_measured_road_is_evaluated_as_it_is(example_linear):
    rng = np.random.default_rng(8)
    x = np.arange(0.0, 2000.0, 0.05)
    z = np.cumsum(rng.normal(scale=2e-4, size=x.size))  # a random walk: a w = 2 road
    road = ar.profile_psd(x, z)
    w = K.simpson_rows(FREQ)
    got = K.variance_sums(example_linear, road, FREQ, w)
    assert _rel(got, _reference_sums(example_linear, road, FREQ, w)) < 1e-12


def test_simpson_rows_coarse_and_fine():
    x = np.linspace(0.0, 2.0, 65)
    w = K.simpson_rows(x)
    np.testing.assert_allclose(w[0, 0::2], R.simpson_weights(x[0::2]), rtol=1e-15)
    assert np.all(w[0, 1::2] == 0.0)
    np.testing.assert_allclose(w[1], R.simpson_weights(x), rtol=1e-15)
    assert (x**3) @ w[0] == pytest.approx(4.0, rel=1e-14)  # Simpson is exact for cubics


def test_backend_choice(monkeypatch):
    with pytest.raises(ValueError, match="kernel backend"):
        K.backend_in_use("fortran")
    monkeypatch.setenv("AERORIDE_KERNEL", "numpy")
    assert K.backend_in_use() == "numpy"


def test_one_switch_turns_numba_off_everywhere(monkeypatch):
    """``AERORIDE_NO_NUMBA=1`` (the documented switch) holds for this kernel and the rig's."""
    from aeroride.core.rig import fast

    monkeypatch.delenv("AERORIDE_KERNEL", raising=False)
    monkeypatch.setenv("AERORIDE_NO_NUMBA", "1")
    assert K.numba_switched_off() and K.backend_in_use() == "numpy"
    fast.reset()
    try:
        assert fast.kernels() is None  # the rig integrates in the interpreter
    finally:
        fast.reset()
    monkeypatch.setenv("AERORIDE_NO_NUMBA", "0")  # "0" leaves numba on
    assert not K.numba_switched_off()
    monkeypatch.setenv("AERORIDE_KERNEL", "numpy")  # the older spelling still works
    assert K.numba_switched_off()


def test_module_works_without_numba():
    code = (
        "import sys; sys.modules['numba'] = None\n"
        "import numpy as np, aeroride as ar\n"
        "from aeroride.core import _kernel as K\n"
        "assert K.backend_in_use() == 'numpy'\n"
        "lin = ar.linearise(ar.sweep(ar.load_car(), ar.default_speeds(50.0)))\n"
        "f = np.linspace(0.1, 60, 257)\n"
        "v = K.variance_sums(lin, ar.iso8608('C'), f, K.simpson_rows(f))\n"
        "assert v.shape == (lin.speed.size, 3, 2) and np.all(v[1:] > 0)\n"
        "with __import__('pytest').raises(ImportError): K.backend_in_use('numba')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr


def test_conditioning_test_decides_as_the_svd(example_linear):
    vec = example_linear.eig[1]
    cond = np.linalg.cond(vec)  # the reference: singular values
    for limit in (1e10, *np.quantile(cond, [0.1, 0.5, 0.9]), 1.0):
        assert np.array_equal(K.well_conditioned_fast(vec, limit), cond < limit)
    rng = np.random.default_rng(5)
    u = rng.normal(size=(30, 8, 8)) + 1j * rng.normal(size=(30, 8, 8))
    u[:10, :, 0] = u[:10, :, 1] * (1 + 1e-12)  # nearly dependent columns: cond ~ 1e12
    singular = u.copy()
    singular[3, :, 0] = singular[3, :, 1]  # exactly singular: inv fails, the SVD decides
    for mats in (u, singular):
        assert np.array_equal(K.well_conditioned_fast(mats, 1e10), np.linalg.cond(mats) < 1e10)
    assert not K.well_conditioned_fast(u, 1e10)[:10].any()


def test_the_condition_check_hands_back_the_inverse_it_computed():
    """conditioned_inverse: numpy.linalg.cond's decision (the reference) and V^-1 with
    V V^-1 = I, so the residues need no second factorisation."""
    from aeroride.core._kernel import conditioned_inverse

    rng = np.random.default_rng(5)
    vec = rng.normal(size=(6, 8, 8)) + 1j * rng.normal(size=(6, 8, 8))
    vec[2, :, 1] = vec[2, :, 0] * (1 + 1e-13)  # nearly dependent columns: ill-conditioned
    ok, inv = conditioned_inverse(vec, 1e10)
    np.testing.assert_array_equal(ok, np.linalg.cond(vec) < 1e10)
    assert not ok[2] and ok.sum() == 5
    eye = np.broadcast_to(np.eye(8), (5, 8, 8))
    np.testing.assert_allclose(vec[ok] @ inv[ok], eye, atol=1e-11)
    singular = vec.copy()
    singular[0, :, 3] = 0.0
    ok0, inv0 = conditioned_inverse(singular, 1e10)
    assert inv0 is None and not ok0[0] and ok0[1]


def test_the_modes_of_many_speeds_at_once_pick_what_the_speed_by_speed_search_picks():
    """modes() pairs up real roots of all speeds at once (_assign_many); the reference is the
    speed-by-speed exhaustive search (_assign) on random roots and energy shares, with repeated
    roots and tied shares, for every count of real roots."""
    import numpy as np

    from aeroride.core.modes import _assign, _assign_many

    rng = np.random.default_rng(7)
    for trial in range(400):
        nr = (0, 2, 4, 6, 8)[trial % 5]
        nc = (8 - nr) // 2
        pairs = rng.normal(size=nc) + 1j * np.abs(rng.normal(size=nc))
        lam = np.concatenate([pairs, np.conj(pairs), rng.normal(size=nr)])
        if trial % 7 == 0 and nr >= 2:
            lam[-1] = lam[-2]  # a repeated real root
        if trial % 11 == 0 and nc >= 2:
            lam[1], lam[nc + 1] = lam[0], lam[nc]  # a repeated pair
        lam = lam[rng.permutation(8)]
        share = rng.random((4, 8))
        if trial % 3 == 0:
            share = np.round(share, 1)  # ties between assignments
        share /= share.sum(axis=0, keepdims=True)
        got = _assign_many(share[None], lam[None], nr)
        assert got is not None
        assert got[0].tolist() == [list(u) for u in _assign(share, lam)], trial


def test_the_normal_cdf_without_scipy_special_is_scipys():
    """response.normal_cdf (the standard library's erf/erfc) against scipy.special.ndtr over the
    body and both tails, NaN passed through."""
    import numpy as np
    from scipy.special import ndtr

    from aeroride.core.response import normal_cdf

    x = np.concatenate([np.linspace(-38.0, 9.0, 4001), [np.nan, -np.inf, np.inf]])
    got, ref = normal_cdf(x), ndtr(x)
    both = np.isfinite(ref) & (ref > 0)
    assert np.allclose(got[both], ref[both], rtol=1e-13, atol=0)
    assert np.isnan(got[-3]) and got[-2] == 0.0 and got[-1] == 1.0
