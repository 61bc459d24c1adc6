"""GPU backends equal the NumPy reference (skipped without a GPU)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from ecotai.kernels import init_backend, reference, solve_longterm, solve_shortterm
from ecotai.kernels.archive import load_shortterm
from ecotai.kernels.rollout import rollout
from ecotai.kernels.synthetic import random_longterm, random_shortterm

pytestmark = pytest.mark.gpu


@pytest.fixture(scope="module")
def cuda():
    arch = init_backend("cuda", "f32")
    yield arch
    init_backend("cpu", "f32")  # later tests in this process expect the CPU


@pytest.mark.parametrize("seed", range(3))
def test_cuda_matches_reference(cuda, seed):
    assert cuda == "cuda"
    rng = np.random.default_rng(seed)
    p = random_longterm(rng)
    a, b = solve_longterm(p), reference.solve_longterm(p)
    assert a.backend == "cuda"
    fin = np.isfinite(b.J)
    assert np.array_equal(fin, np.isfinite(a.J))
    np.testing.assert_allclose(a.J[fin], b.J[fin], rtol=1e-4, atol=1e-5)
    p = random_shortterm(rng)
    b = reference.solve_shortterm(p)
    for kernel in ("point", "chunk"):
        a = solve_shortterm(p, kernel=kernel)
        fin = np.isfinite(b.J)
        assert np.array_equal(fin, np.isfinite(a.J))
        np.testing.assert_allclose(a.J[fin], b.J[fin], rtol=1e-4, atol=1e-5)


def test_auto_picks_the_gpu(cuda):
    assert init_backend("auto", "f32") == "cuda"


@pytest.mark.parametrize("path", sorted((Path(__file__).parent / "data").glob("route19_shortterm_*.npz")),
                         ids=lambda p: p.stem)
def test_cuda_reach_plans_equal_full(cuda, path):
    """The reachable-set sweep on the GPU ("point" kernel over the work lists) gives the full
    GPU sweep's plan on the real route19 problems, and J equal on the reach nodes."""
    p, ex = load_shortterm(path)
    i0, soc0 = int(ex["i0"]), float(ex["soc0"])
    start = (float(p.v_grid[i0]), soc0, 0.0)
    full = solve_shortterm(p)
    red = solve_shortterm(p, start=start)
    assert red.backend == "cuda" and red.states_swept < full.states_swept
    m = red.reach.mask(len(p.t_grid))[:, :, None, :]
    np.testing.assert_array_equal(red.J, np.where(m, full.J, np.inf))
    a, b = rollout(p, full, *start), rollout(p, red, *start)
    np.testing.assert_array_equal(a.feasible, b.feasible)
    for key in ("speed_mps", "soc", "time_s", "offset", "bsg_level"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
