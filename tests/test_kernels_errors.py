"""Bad input to the kernels: one clear EcotaiError naming the argument, never a crash."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
from ecotai.kernels import init_backend, rollout, solve_longterm, solve_shortterm
from ecotai.kernels.backend import probe
from ecotai.kernels.synthetic import random_longterm, random_shortterm

from ecotai.errors import EcotaiError


@pytest.fixture(scope="module")
def lt():
    return random_longterm(np.random.default_rng(0))


@pytest.fixture(scope="module")
def st():
    return random_shortterm(np.random.default_rng(0))


def _bad(p, **changes):
    return dataclasses.replace(p, **changes)


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("v_grid", np.array([]), "v_grid"),
        ("v_grid", np.array([0.0, 2.0, 1.0, 3.0, 4.0, 5.0, 6.0, 7.0]), "not strictly increasing"),
        ("v_grid", np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 9.0]), "not uniform"),
        ("v_grid", np.arange(1.0, 9.0), "must start at 0"),
        ("soc_grid", np.array([0.5]), "soc_grid"),
        ("soc_grid", np.array([0.4, 0.5, np.nan, 0.6, 0.7, 0.8]), "NaN"),
        ("stage_dsoc", np.zeros((2, 8, 5, 2)), "stage_dsoc"),
        ("stage_profile", np.array([0, 1, 2, 0, 0], dtype=np.int32), "stage_profile"),
        ("v_max_index", np.array([7, 7, 8, 7, 7, 7], dtype=np.int32), "v_max_index"),
        ("v_max_index", np.array([7, 7, 7], dtype=np.int32), "v_max_index"),
        ("terminal_cost", np.zeros((8, 5)), "terminal_cost"),
        ("offset_min", 1.5, "offset_min"),
    ],
)
def test_longterm_bad_input(lt, field, value, message):
    with pytest.raises(EcotaiError, match=message) as exc:
        _bad(lt, **{field: value}).validate()
    assert field in str(exc.value)


def test_nan_cost_named(lt, st):
    for p in (lt, st):
        c = p.stage_cost.copy()
        c[1, 3, 2, 0] = np.nan
        with pytest.raises(EcotaiError, match=r"stage_cost.*NaN.*\(1, 3, 2, 0\)"):
            _bad(p, stage_cost=c).validate()


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("t_grid", np.array([0.0, 1.0, 1.0, 2.0]), "t_grid"),
        ("t_grid", np.array([]), "t_grid"),
        ("stage_dt", np.ones((2, 8, 4)), "stage_dt"),
        ("window_start", np.zeros((3, 1)), "window_start"),
        ("window_end", np.full((5, 2), -1e9), "window_end"),
        ("boundary_position_m", np.array([0.0, 10.0, 5.0, 30.0, 40.0]), "boundary_position_m"),
        ("lead_position_m", np.array([1.0, np.nan]), "lead"),
        ("wait_cost", float("nan"), "wait_cost"),
        ("a_max_mps2", 0.0, "a_max_mps2"),
    ],
)
def test_shortterm_bad_input(st, field, value, message):
    with pytest.raises(EcotaiError, match=message):
        _bad(st, **{field: value}).validate()


def test_nan_dt_of_a_feasible_move(st):
    dt = st.stage_dt.copy()
    i, o = np.argwhere(np.isfinite(st.stage_cost[0]).any(axis=2))[0]
    dt[0, i, o] = np.nan
    with pytest.raises(EcotaiError, match="stage_dt"):
        _bad(st, stage_dt=dt).validate()


def test_too_many_states_is_refused_before_allocating(st):
    big = _bad(st, v_grid=np.linspace(0, 20, 2000), soc_grid=np.linspace(0.3, 0.8, 2000),
               t_grid=np.linspace(0, 60, 600))
    with pytest.raises(EcotaiError, match=r"2\^31"):
        big.validate()
    init_backend("cpu")
    with pytest.raises(EcotaiError, match="states"):
        solve_shortterm(big)


def test_too_many_entries_over_all_stages(st):
    """Each stage fits int32 indexing but the whole cost-to-go array would not."""
    n = 40
    big = _bad(st, v_grid=np.linspace(0, 20, 100), soc_grid=np.linspace(0.3, 0.8, 100),
               t_grid=np.linspace(0, 60, 6000), stage_profile=np.zeros(n, np.int32),
               v_max_index=np.full(n + 1, 99, np.int32), terminal_cost=np.zeros((100, 100)),
               boundary_position_m=np.arange(n + 1.0), window_start=np.full((n + 1, 1), -np.inf),
               window_end=np.full((n + 1, 1), np.inf), stage_cost=np.ones((1, 100, 5, 3)),
               stage_dsoc=np.zeros((1, 100, 5, 3)), stage_dt=np.ones((1, 100, 5)), has_lead=False)
    big.validate()  # 6e7 states per stage are fine
    init_backend("cpu")
    with pytest.raises(EcotaiError, match="cost-to-go entries"):
        solve_shortterm(big)


def test_unknown_backend_and_precision():
    with pytest.raises(EcotaiError, match="unknown backend 'tpu'"):
        init_backend("tpu")
    with pytest.raises(EcotaiError, match="precision"):
        init_backend("cpu", "f16")


def test_unknown_kernel(st):
    init_backend("cpu")
    with pytest.raises(EcotaiError, match="kernel"):
        solve_shortterm(st, kernel="fast")


def test_cuda_without_gpu_is_a_clear_error():
    if probe("cuda"):
        pytest.skip("this machine has a CUDA GPU")
    with pytest.raises(EcotaiError, match="cuda requested but no working cuda device"):
        init_backend("cuda")


def test_rollout_start_outside_grid(lt):
    init_backend("cpu")
    sol = solve_longterm(lt)
    with pytest.raises(EcotaiError, match="v0_mps"):
        rollout(lt, sol, 25.0, 0.5)
    with pytest.raises(EcotaiError, match="soc0"):
        rollout(lt, sol, 5.0, 0.9)


def test_import_is_light():
    """``import ecotai.kernels`` imports no taichi, torch, libsumo or rerun."""
    code = ("import sys, ecotai.kernels, ecotai.kernels.reference, ecotai.kernels.rollout; "
            "bad = [m for m in ('taichi', 'torch', 'libsumo', 'rerun') if m in sys.modules]; "
            "print(bad); sys.exit(1 if bad else 0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
