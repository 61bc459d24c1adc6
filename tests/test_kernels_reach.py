"""Reachable-set short-term sweep: same cost-to-go and plan from the start as the full sweep.

Real problems: tests/data/route19_shortterm_*.npz are four short-term problems
the MPC built on a route19 eco + GRU-ED trip (departure 0; captured by
``benchmarks/mpc_capture.py``, saved with ``ecotai.kernels.archive``, used
stage profiles only): a standing start behind a lead, two moving starts with
signal windows, one near a stop.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from ecotai.kernels import init_backend, reference, rollout, solve_shortterm
from ecotai.kernels.archive import load_shortterm
from ecotai.kernels.problems import POLICY_WAIT
from ecotai.kernels.reach import full_set, reachable_set, work_items
from ecotai.kernels.synthetic import random_shortterm
from test_kernels_behaviour import _brute_shortterm, _tiny_shortterm

from ecotai.errors import ConfigError

DATA = Path(__file__).parent / "data"
REAL = sorted(DATA.glob("route19_shortterm_*.npz"))
KERNELS = ("slab", "rows", "chunk", "point")


@pytest.fixture(scope="module", autouse=True)
def _taichi_cpu():
    init_backend("cpu", "f64")


def _feasible_start(p, full, rng, off_grid: bool):
    """A start (v0, soc0, t0) whose neighbour nodes are feasible in the full sweep."""
    nv, ns, nt = p.shape
    fin = np.isfinite(full.J[0])
    ok = fin[:, :-1, :-1] & fin[:, 1:, :-1] & fin[:, :-1, 1:] & fin[:, 1:, 1:]
    cand = np.argwhere(ok[:, :, : max(2, nt // 4)])
    if len(cand) == 0:
        return None
    i, s, t = cand[rng.integers(len(cand))]
    ds, dtg = p.soc_grid[1] - p.soc_grid[0], p.t_grid[1] - p.t_grid[0]
    f = rng.uniform(0.1, 0.9) if off_grid else 0.0
    return float(p.v_grid[i]), float(p.soc_grid[s] + f * ds), float(p.t_grid[t] + f * dtg)


def _banded(J, reach, nt):
    m = reach.mask(nt)[:, :, None, :]
    return np.where(m, J, np.inf)


@pytest.mark.parametrize("seed", range(8))
def test_reach_equals_full_on_random_problems(seed):
    rng = np.random.default_rng(100 + seed)
    start = None
    while start is None:  # a problem with a feasible start (deterministic per seed)
        p = random_shortterm(rng, nv=10, ns=7, nt=30, n_stages=5, dt_grid_s=0.5, p_infeasible=0.05)
        full_ref = reference.solve_shortterm(p)
        start = _feasible_start(p, full_ref, rng, off_grid=bool(seed % 2))
    nt = len(p.t_grid)
    reach_ref = reference.solve_shortterm(p, start=start)
    assert reach_ref.reach is not None and reach_ref.states_swept < full_ref.states_swept
    # exact on every node of the reach set, +inf elsewhere (same arithmetic)
    np.testing.assert_array_equal(reach_ref.J, _banded(full_ref.J, reach_ref.reach, nt))
    for kernel in KERNELS:
        full = solve_shortterm(p, kernel=kernel)
        red = solve_shortterm(p, kernel=kernel, start=start)
        np.testing.assert_array_equal(red.J, _banded(full.J, red.reach, nt))
        pf, pr = rollout(p, full, *start), rollout(p, red, *start)
        assert np.isfinite(pf.expected_cost)
        assert pr.expected_cost == pytest.approx(pf.expected_cost, rel=1e-6)
        assert pr.cost == pytest.approx(pf.cost, rel=1e-6)
        np.testing.assert_array_equal(pr.offset, pf.offset)
        np.testing.assert_array_equal(pr.bsg_level, pf.bsg_level)
        np.testing.assert_array_equal(pr.wait_s, pf.wait_s)


@pytest.mark.parametrize("seed", range(3))
def test_reach_brute_force_on_tiny_problems(seed):
    p = _tiny_shortterm(seed)
    bf = _brute_shortterm(p)
    nv, ns, nt = p.shape
    starts = np.argwhere(np.isfinite(bf))
    assert len(starts)
    for i, s, t in starts[:: max(1, len(starts) // 6)]:
        start = (float(p.v_grid[i]), float(p.soc_grid[s]), float(p.t_grid[t]))
        for kernel in KERNELS:
            sol = solve_shortterm(p, kernel=kernel, start=start)
            assert sol.J[0, i, s, t] == pytest.approx(bf[i, s, t], rel=1e-9)
        assert reference.solve_shortterm(p, start=start).J[0, i, s, t] == pytest.approx(bf[i, s, t], rel=1e-9)


@pytest.mark.parametrize("path", REAL, ids=[p.stem for p in REAL])
def test_reach_plans_equal_full_on_route19_problems(path):
    p, ex = load_shortterm(path)
    i0, soc0 = int(ex["i0"]), float(ex["soc0"])
    start = (float(p.v_grid[i0]), soc0, 0.0)
    for kernel in ("slab", "rows", "point"):
        full = solve_shortterm(p, kernel=kernel)
        red = solve_shortterm(p, kernel=kernel, start=start)
        assert red.states_swept < full.states_swept
        pa, pb = rollout(p, full, *start), rollout(p, red, *start)
        np.testing.assert_array_equal(pb.feasible, pa.feasible)
        assert pb.cost == pytest.approx(pa.cost, rel=1e-6)
        assert pb.expected_cost == pytest.approx(pa.expected_cost, rel=1e-6)
        for key in ("speed_mps", "soc", "time_s", "wait_s", "offset", "bsg_level"):
            np.testing.assert_array_equal(getattr(pb, key), getattr(pa, key))
    ref = reference.solve_shortterm(p, start=start)
    assert rollout(p, ref, *start).expected_cost == pytest.approx(pa.expected_cost, rel=1e-6)


def test_reach_band_starts_at_the_start_and_is_thin_early():
    p, ex = load_shortterm(REAL[1])
    i0 = int(ex["i0"])
    r = reachable_set(p, float(p.v_grid[i0]), float(ex["soc0"]), 0.0)
    nonempty = np.nonzero(r.band_hi[0] >= r.band_lo[0])[0]
    assert list(nonempty) == [i0] and r.band_lo[0, i0] == 0 and r.band_hi[0, i0] == 0
    assert r.band_hi[1].max() <= 3  # the first stage takes about a second
    assert r.terminal_reachable


@pytest.mark.parametrize("name,start", [("v0_mps", (99.0, 0.5, 0.0)), ("soc0", (1.0, 0.9, 0.0)),
                                        ("t0_s", (1.0, 0.5, 1e3)), ("v0_mps", (-1.0, 0.5, 0.0))])
def test_start_outside_the_grids_names_the_argument(name, start):
    p = random_shortterm(np.random.default_rng(0))
    with pytest.raises(ConfigError, match=name):
        solve_shortterm(p, start=start)
    with pytest.raises(ConfigError, match=name):
        reference.solve_shortterm(p, start=start)


def test_no_reachable_terminal_node_is_infeasible_not_nan():
    p = random_shortterm(np.random.default_rng(3), wait=False)
    # every move takes longer than the whole time grid: nothing reaches the last boundary
    p = dataclasses.replace(p, stage_dt=np.where(np.isfinite(p.stage_dt), 1e3, p.stage_dt))
    start = (float(p.v_grid[2]), float(p.soc_grid[3]), 0.0)
    assert not reachable_set(p, *start).terminal_reachable
    for kernel in KERNELS:
        sol = solve_shortterm(p, kernel=kernel, start=start)
        assert not np.isnan(sol.J).any() and not np.isfinite(sol.J).any()
        plan = rollout(p, sol, *start)
        assert not plan.feasible[0] and plan.expected_cost == np.inf


def test_full_set_and_work_items_cover_every_node():
    p = random_shortterm(np.random.default_rng(1), nt=40)
    fs = full_set(p)
    assert fs.states_swept == p.n_stages * np.prod(p.shape)
    w = work_items(fs.move_lo, fs.move_hi, 16)
    counts = np.zeros((p.n_stages, p.shape[0], p.shape[2]), int)
    for k in range(p.n_stages):
        for q in range(w.start[k], w.start[k + 1]):
            assert 0 < w.tb[q] - w.ta[q] <= 16
            counts[k, w.i[q], w.ta[q]:w.tb[q]] += 1
    assert (counts == 1).all()


def test_window_between_grid_times_keeps_the_rollouts_move():
    """A green window that lies strictly between two time nodes of boundary 1: the sweep never
    moves in it (its nodes are closed), but the rollout, standing there at an off-grid time
    (arrival 7.0 s on a 0.8 s grid), departs inside it and reads J downstream of those nodes;
    the reach set must hold them."""
    rng = np.random.default_rng(5)
    p = random_shortterm(rng, nv=8, ns=5, nt=40, n_stages=4, lead=False, windows=False, wait=True,
                         p_infeasible=0.0, dt_grid_s=0.8)
    ws = np.full((p.n_stages + 1, 2), -np.inf)
    we = np.full((p.n_stages + 1, 2), np.inf)
    ws[1], we[1] = [8.3, 12.0], [8.7, np.inf]
    p = dataclasses.replace(p, window_start=ws, window_end=we, wait_cost=2.0, wait_dsoc=0.0,
                            v_max_index=np.full(p.n_stages + 1, 7, dtype=np.int32))
    start = (float(p.v_grid[1]), float(p.soc_grid[2]), 0.0)
    full = solve_shortterm(p)
    red = solve_shortterm(p, start=start)
    pf, pr = rollout(p, full, *start), rollout(p, red, *start)
    assert pf.feasible.all() and pf.time_s[1] == pytest.approx(7.0)
    assert pf.wait_s[1] == pytest.approx(1.6)  # departs at 8.6 s, inside the window
    assert pr.cost == pytest.approx(pf.cost, rel=1e-9)
    np.testing.assert_array_equal(pr.offset, pf.offset)
    np.testing.assert_array_equal(pr.wait_s, pf.wait_s)


def test_slab_needs_few_soc_points():
    p = random_shortterm(np.random.default_rng(2), ns=20)
    with pytest.raises(ConfigError, match="kernel"):
        solve_shortterm(p, kernel="slab")
    sol = solve_shortterm(p)  # auto takes rows for > 16 SoC points
    np.testing.assert_allclose(sol.J, reference.solve_shortterm(p).J, rtol=1e-9)


def test_per_boundary_wait_cost_forbids_standing_where_it_is_inf():
    """``wait_cost`` per boundary: +inf where the plan may not stand. Every kernel and the reach
    sweep agree with the reference, no policy waits at a boundary whose cost is +inf, waits
    remain where it is finite, and the scalar cost equals a constant array."""
    rng = np.random.default_rng(11)
    used = 0
    for _ in range(6):
        p = random_shortterm(rng, nv=10, ns=7, nt=30, n_stages=5, dt_grid_s=0.5, p_infeasible=0.05)
        n = p.n_stages
        const = dataclasses.replace(p, wait_cost=np.full(n + 1, float(p.wait_cost)))
        np.testing.assert_array_equal(reference.solve_shortterm(const).J, reference.solve_shortterm(p).J)
        wc = np.full(n + 1, float(p.wait_cost))
        wc[1::2] = np.inf
        q = dataclasses.replace(p, wait_cost=wc)
        ref = reference.solve_shortterm(q)
        assert not (ref.policy[1::2] == POLICY_WAIT).any()
        used += int((ref.policy[0::2] == POLICY_WAIT).sum())
        for kernel in KERNELS:
            ours = solve_shortterm(q, kernel=kernel)
            np.testing.assert_allclose(ours.J, ref.J, rtol=1e-5, atol=1e-5)
            assert not (ours.policy[1::2] == POLICY_WAIT).any()
        start = _feasible_start(q, ref, rng, off_grid=False)
        if start is not None:
            red = solve_shortterm(q, start=start)
            np.testing.assert_array_equal(red.J, _banded(solve_shortterm(q).J, red.reach, len(q.t_grid)))
            ro = rollout(q, red, *start)
            assert not np.any(ro.wait_s[1::2] > 0)
    assert used > 0


@pytest.mark.parametrize("seed", range(4))
def test_read_closure_is_exact_and_inside_the_reach_bands(seed):
    """The floor of benchmarks/reach_floor.py: sweeping only the closure nodes gives the full
    sweep's J on them (so at the start), and the reach bands contain every closure node."""
    from ecotai.kernels.reach import read_closure
    from ecotai.kernels.tables import lead_ok_mask, move_ok_mask

    rng = np.random.default_rng(300 + seed)
    start = None
    while start is None:
        p = random_shortterm(rng, nv=10, ns=7, nt=30, n_stages=5, dt_grid_s=0.5, p_infeasible=0.05)
        full = reference.solve_shortterm(p)
        start = _feasible_start(p, full, rng, off_grid=bool(seed % 2))
    n, nt = p.n_stages, len(p.t_grid)
    cl = read_closure(p, full.J, *start)
    assert cl[0].any() and cl[:n].sum() < np.isfinite(full.J[:n]).sum()
    lead_ok, move_ok = lead_ok_mask(p), move_ok_mask(p)
    J = np.where(cl, full.J, np.inf)  # the closure's terminal values; the stages are swept below
    for k in range(n - 1, -1, -1):
        jk, _ = reference.shortterm_stage(p, k, J[k + 1], move_ok[k], lead_ok[k])
        J[k] = np.where(cl[k], jk, np.inf)
    np.testing.assert_array_equal(J[0][cl[0]], full.J[0][cl[0]])
    reach = reachable_set(p, *start)
    assert not (cl & ~reach.mask(nt)[:, :, None, :]).any()
