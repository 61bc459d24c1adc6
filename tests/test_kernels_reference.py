"""Taichi sweeps equal the NumPy reference on random small problems (f32 and f64)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from ecotai.kernels import init_backend, reference, solve_longterm, solve_shortterm
from ecotai.kernels.synthetic import random_longterm, random_shortterm

RTOL = 1e-4


@pytest.fixture(scope="module", params=["f32", "f64"])
def precision(request):
    """Taichi on the CPU in each precision (initialised once per precision)."""
    init_backend("cpu", request.param)
    return request.param


def _assert_same(ours, ref, what: str):
    fin = np.isfinite(ref.J)
    assert np.array_equal(fin, np.isfinite(ours.J)), f"{what}: feasibility differs"
    assert np.all(ours.J[~fin] == np.inf), f"{what}: infeasible must be +inf"
    np.testing.assert_allclose(ours.J[fin], ref.J[fin], rtol=RTOL, atol=1e-5, err_msg=what)
    # Policies agree except at near-ties (f32 rounding may pick another argmin of equal cost).
    agree = (ours.policy == ref.policy).mean()
    assert agree > 0.99, f"{what}: policy agreement {agree:.4f}"
    n = ref.policy.shape[0]
    assert np.all((ours.policy == -1) == ~np.isfinite(ours.J[:n])), f"{what}: -1 exactly where infeasible"


@pytest.mark.parametrize("seed", range(6))
def test_longterm_matches_reference(precision, seed):
    rng = np.random.default_rng(seed)
    p = random_longterm(rng, nv=9, ns=7, n_stages=6, no=5, nu=3, profiles=3)
    ours, ref = solve_longterm(p), reference.solve_longterm(p)
    assert ours.J.dtype == (np.float32 if precision == "f32" else np.float64)
    fin = np.isfinite(ref.J)
    assert 0.2 < fin.mean() < 1.0, "the random problem should mix feasible and infeasible states"
    _assert_same(ours, ref, f"longterm seed {seed}")


@pytest.mark.parametrize("kernel", ["slab", "rows", "chunk", "point"])
@pytest.mark.parametrize("seed", range(6))
def test_shortterm_matches_reference(precision, kernel, seed):
    rng = np.random.default_rng(100 + seed)
    p = random_shortterm(rng, nv=8, ns=6, nt=16, n_stages=5, no=5, nu=3, profiles=2,
                         lead=seed % 3 != 2, windows=seed % 2 == 0)
    ref = reference.solve_shortterm(p)
    ours = solve_shortterm(p, kernel=kernel, t_chunk=5)
    fin = np.isfinite(ref.J[:-1])
    assert 0.0 < fin.mean() < 1.0
    _assert_same(ours, ref, f"shortterm {kernel} seed {seed}")


def test_shortterm_waits_and_windows_exercised(precision):
    """Across the random problems the reference uses waiting; Taichi agrees on where."""
    waits = 0
    for seed in range(4):
        p = random_shortterm(np.random.default_rng(seed), lead=False)
        ref = reference.solve_shortterm(p)
        ours = solve_shortterm(p)
        waits += int((ref.policy == -2).sum())
        assert np.array_equal(ref.policy == -2, ours.policy == -2) or (
            (ref.policy == -2) != (ours.policy == -2)).mean() < 0.01
    assert waits > 0


def test_wait_kernels_agree(precision):
    """The GPU's per-time-step wait launches equal the CPU's serial wait kernel."""
    p = random_shortterm(np.random.default_rng(3), lead=True)
    a = solve_shortterm(p, wait_kernel="serial", kernel="point")
    b = solve_shortterm(p, wait_kernel="steps", kernel="point")
    assert (a.policy == -2).any()
    np.testing.assert_array_equal(a.J, b.J)
    np.testing.assert_array_equal(a.policy, b.policy)


@pytest.mark.parametrize("kernel", ["slab", "rows", "chunk"])
def test_shortterm_chunk_sizes_agree(precision, kernel):
    p = random_shortterm(np.random.default_rng(7), nt=150)
    a = solve_shortterm(p, kernel=kernel, t_chunk=1)
    b = solve_shortterm(p, kernel=kernel, t_chunk=64)
    c = solve_shortterm(p, kernel=kernel)  # balanced chunks: 2 x 75 (rows), 1 x 150 (chunk)
    for other in (b, c):
        np.testing.assert_array_equal(a.J, other.J)
        np.testing.assert_array_equal(a.policy, other.policy)


def test_rows_kernel_falls_back_on_wide_soc_spread(precision):
    """SoC changes spanning more rows than the rows kernel's buffer still give the reference."""
    p = random_shortterm(np.random.default_rng(8), ns=20)
    wide = dataclasses.replace(p, stage_dsoc=p.stage_dsoc * 5.0)  # up to +-12 SoC steps
    _assert_same(solve_shortterm(wide, kernel="rows"), reference.solve_shortterm(wide), "wide dsoc")
