"""GPU backends equal the NumPy reference (skipped without a GPU)."""

from __future__ import annotations

import numpy as np
import pytest
from ecotai.kernels import init_backend, reference, solve_longterm, solve_shortterm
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
