"""Kernel behaviour: brute-force optimality, analytic, red-light and lead cases, rollout."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from ecotai.kernels import (
    LongTermProblem,
    ShortTermProblem,
    init_backend,
    reference,
    rollout,
    solve_longterm,
    solve_shortterm,
)


@pytest.fixture(scope="module", autouse=True)
def _taichi_cpu():
    init_backend("cpu", "f64")


# ----------------------------------------------------------------------------- brute force
def _tiny_longterm(seed: int) -> LongTermProblem:
    rng = np.random.default_rng(seed)
    nv, ns, no, nu, n, p = 4, 5, 3, 2, 3, 2
    cost = rng.uniform(0.1, 2.0, (p, nv, no, nu))
    cost[rng.random(cost.shape) < 0.25] = np.inf
    soc = np.linspace(0.4, 0.6, ns)
    dsoc = rng.integers(-1, 2, cost.shape) * (soc[1] - soc[0])
    term = rng.uniform(0, 1, (nv, ns))
    term[rng.random(term.shape) < 0.2] = np.inf
    return LongTermProblem(v_grid=np.arange(nv, dtype=float), soc_grid=soc, offset_min=-1,
                           stage_cost=cost, stage_dsoc=dsoc, stage_profile=rng.integers(0, p, n),
                           v_max_index=rng.integers(2, nv, n + 1), terminal_cost=term)


def _brute_longterm(p: LongTermProblem) -> np.ndarray:
    """min over every control sequence of the total cost, per start state (i, s)."""
    nv, ns = p.shape
    _, _, no, nu = p.stage_cost.shape
    ds = p.soc_grid[1] - p.soc_grid[0]
    best = np.full((nv, ns), np.inf)
    seqs = list(itertools.product(range(no * nu), repeat=p.n_stages))
    for i0, s0 in itertools.product(range(nv), range(ns)):
        for seq in seqs:
            i, s, tot = i0, s0, 0.0
            if i > p.v_max_index[0]:
                break
            for k, a in enumerate(seq):
                o, u = divmod(a, nu)
                j = i + p.offset_min + o
                c = p.stage_cost[p.stage_profile[k], i, o, u]
                if not (0 <= j <= p.v_max_index[k + 1]) or not np.isfinite(c):
                    tot = np.inf
                    break
                s = s + int(round(p.stage_dsoc[p.stage_profile[k], i, o, u] / ds))
                if not 0 <= s < ns:
                    tot = np.inf
                    break
                tot, i = tot + c, j
            if np.isfinite(tot):
                best[i0, s0] = min(best[i0, s0], tot + p.terminal_cost[i, s])
    return best


@pytest.mark.parametrize("seed", range(3))
def test_longterm_brute_force(seed):
    p = _tiny_longterm(seed)
    bf = _brute_longterm(p)
    assert np.isfinite(bf).any() and not np.isfinite(bf).all()
    for sol in (solve_longterm(p), reference.solve_longterm(p)):
        np.testing.assert_allclose(sol.J[0], bf, rtol=1e-9)
    sol = solve_longterm(p)
    for i0, s0 in zip(*np.nonzero(np.isfinite(bf)), strict=True):
        plan = rollout(p, sol, float(p.v_grid[i0]), float(p.soc_grid[s0]))
        assert plan.feasible.all()
        assert plan.cost == pytest.approx(bf[i0, s0] - p.terminal_cost[plan.velocity_index[-1],
                                                                        int(round((plan.soc[-1] - 0.4) / 0.05))])


def _tiny_shortterm(seed: int) -> ShortTermProblem:
    rng = np.random.default_rng(seed)
    nv, ns, nt, no, nu, n, p = 3, 3, 8, 3, 2, 2, 2
    soc = np.linspace(0.4, 0.6, ns)
    ds = soc[1] - soc[0]
    cost = rng.uniform(0.1, 2.0, (p, nv, no, nu))
    cost[rng.random(cost.shape) < 0.2] = np.inf
    ws = np.full((n + 1, 1), -np.inf)
    we = np.full((n + 1, 1), np.inf)
    ws[1, 0], we[1, 0] = 2.0, 4.0
    lt = np.arange(0, 12.0, 0.5)
    return ShortTermProblem(
        v_grid=np.arange(nv, dtype=float), soc_grid=soc, t_grid=np.arange(nt, dtype=float),
        offset_min=-1, stage_cost=cost, stage_dsoc=rng.integers(-1, 2, cost.shape) * ds,
        stage_dt=rng.integers(1, 4, (p, nv, no)).astype(float), stage_profile=rng.integers(0, p, n),
        v_max_index=np.array([2, 2, 2]), terminal_cost=rng.uniform(0, 1, (nv, ns)),
        boundary_position_m=np.array([0.0, 3.0, 6.0]), window_start=ws, window_end=we,
        wait_cost=0.3, wait_dsoc=-ds, has_lead=True, lead_t0_s=0.0, lead_dt_s=0.5,
        lead_position_m=4.0 + 1.0 * lt, lead_speed_mps=np.full(lt.size, 1.0), d0_m=1.0, t_gap_s=0.5,
        a_max_mps2=1.0, b_max_mps2=1.0, gap_max_m=20.0)


def _brute_shortterm(p: ShortTermProblem) -> np.ndarray:
    """Enumerate every path (moves and waits) from every start (i, s, t), no memoisation."""
    nv, ns, nt = p.shape
    _, _, no, nu = p.stage_cost.shape
    ds = p.soc_grid[1] - p.soc_grid[0]

    def lead_ok(k, i, t):
        tt = p.t_grid[t]
        lp = np.interp(tt, p.lead_t0_s + p.lead_dt_s * np.arange(p.lead_position_m.size), p.lead_position_m)
        v, vl = p.v_grid[i], p.lead_speed_mps[0]
        gap = lp - p.boundary_position_m[k]
        dsafe = max(p.d0_m, p.d0_m + v * p.t_gap_s + v * (v - vl) / (2 * math.sqrt(p.a_max_mps2 * p.b_max_mps2)))
        return dsafe <= gap <= p.gap_max_m

    def paths(k, i, s, t):
        if not (0 <= s < ns and 0 <= t < nt) or i > p.v_max_index[k] or not lead_ok(k, i, t):
            return np.inf
        if k == p.n_stages:
            return p.terminal_cost[i, s]
        out = np.inf
        if i == 0:
            out = min(out, p.wait_cost + paths(k, 0, s + int(round(p.wait_dsoc / ds)), t + 1))
        tt = p.t_grid[t]
        if np.any((tt >= p.window_start[k]) & (tt <= p.window_end[k])):
            pr = p.stage_profile[k]
            for o, u in itertools.product(range(no), range(nu)):
                j = i + p.offset_min + o
                c = p.stage_cost[pr, i, o, u]
                if 0 <= j < nv and np.isfinite(c):
                    out = min(out, c + paths(k + 1, j, s + int(round(p.stage_dsoc[pr, i, o, u] / ds)),
                                             t + int(round(p.stage_dt[pr, i, o]))))
        return out

    return np.array([[[paths(0, i, s, t) for t in range(nt)] for s in range(ns)] for i in range(nv)])


@pytest.mark.parametrize("seed", range(3))
def test_shortterm_brute_force(seed):
    p = _tiny_shortterm(seed)
    bf = _brute_shortterm(p)
    assert np.isfinite(bf).any() and not np.isfinite(bf).all()
    for kernel in ("slab", "rows", "chunk", "point"):
        np.testing.assert_allclose(solve_shortterm(p, kernel=kernel).J[0], bf, rtol=1e-9)
    np.testing.assert_allclose(reference.solve_shortterm(p).J[0], bf, rtol=1e-9)


# ----------------------------------------------------------------------------- physical cases
def _kinematic(nv=11, dv=1.0, dd=1.0, no=3, nu=1, accel_pen=0.0):
    """Stage tables of a flat road: cost = travel time (+ speed-change penalty), no SoC change."""
    v = dv * np.arange(nv)
    om = -(no // 2)
    i = np.arange(nv)[:, None]
    j = i + om + np.arange(no)[None, :]
    vs = 0.5 * (v[:, None] + v[np.clip(j, 0, nv - 1)])
    with np.errstate(divide="ignore"):
        dt = np.where((j >= 0) & (j < nv) & (vs > 0), dd / np.where(vs > 0, vs, 1.0), np.inf)
    cost = (dt + accel_pen * np.abs(j - i))[None, :, :, None].repeat(nu, axis=3)
    return v, om, cost, np.zeros_like(cost), dt[None]


def test_analytic_pure_time_accelerates_to_limit():
    """Flat road, no lead, pure time cost: accelerate at the bound to the speed limit, hold it."""
    n, limit = 12, 7
    v, om, cost, dsoc, dt = _kinematic()
    soc = np.array([0.4, 0.5, 0.6])
    common = dict(v_grid=v, soc_grid=soc, offset_min=om, stage_cost=cost, stage_dsoc=dsoc,
                  stage_profile=np.zeros(n, int), v_max_index=np.full(n + 1, limit),
                  terminal_cost=np.zeros((v.size, 3)))
    expect = np.minimum(np.arange(n + 1), limit)
    lt = LongTermProblem(stage_dt=dt, **common)
    plan = rollout(lt, solve_longterm(lt), 0.0, 0.5)
    np.testing.assert_array_equal(plan.velocity_index, expect)
    t_expected = float(np.sum(2.0 / (v[expect[:-1]] + v[expect[1:]])))
    assert plan.time_s[-1] == pytest.approx(t_expected)
    assert plan.cost == pytest.approx(t_expected)
    st = ShortTermProblem(t_grid=np.arange(0, 10.0001, 0.05), stage_dt=dt,
                          boundary_position_m=np.arange(n + 1.0), window_start=np.full((n + 1, 1), -np.inf),
                          window_end=np.full((n + 1, 1), np.inf), wait_cost=0.05, **common)
    for kernel in ("slab", "rows", "chunk", "point"):
        plan = rollout(st, solve_shortterm(st, kernel=kernel), 0.0, 0.5, 0.0)
        np.testing.assert_array_equal(plan.velocity_index, expect)
        assert plan.time_s[-1] == pytest.approx(t_expected)
        assert plan.wait_s.sum() == 0.0


def _signal_problem(t_green: float, n=10, k_sig=5, lead=None):
    v, om, cost, dsoc, dt = _kinematic(nv=11, dd=10.0, no=5, accel_pen=0.5)
    ws = np.full((n + 1, 1), -np.inf)
    we = np.full((n + 1, 1), np.inf)
    ws[k_sig, 0] = t_green
    dtg = 0.25
    kw = {} if lead is None else lead
    return ShortTermProblem(
        v_grid=v, soc_grid=np.array([0.4, 0.5, 0.6]), t_grid=np.arange(0, 40.0001, dtg), offset_min=om,
        stage_cost=cost, stage_dsoc=dsoc, stage_dt=dt, stage_profile=np.zeros(n, int),
        v_max_index=np.full(n + 1, 10), terminal_cost=np.zeros((11, 3)),
        boundary_position_m=10.0 * np.arange(n + 1), window_start=ws, window_end=we,
        wait_cost=dtg, wait_dsoc=0.0, **kw)


def test_red_light_plan_waits_for_green():
    """A red light at boundary 5 until t = 15 s: the plan crosses only after green."""
    free = _signal_problem(-np.inf)
    free_plan = rollout(free, solve_shortterm(free), 5.0, 0.5, 0.0)
    depart_free = free_plan.time_s[5] + free_plan.wait_s[5]
    assert depart_free < 10.0, "without the light the car would cross early"
    red = _signal_problem(15.0)
    sol = solve_shortterm(red)
    np.testing.assert_allclose(sol.J, reference.solve_shortterm(red).J, rtol=1e-9)
    plan = rollout(red, sol, 5.0, 0.5, 0.0)
    assert plan.feasible.all()
    depart = plan.time_s[5] + plan.wait_s[5]
    assert depart >= 15.0 - 1e-9
    # It either rolls up slowly (arrives at green, no wait) or stops at the line and waits.
    if plan.wait_s[5] > 0:
        assert plan.speed_mps[5] == 0.0
    else:
        assert plan.time_s[5] >= 15.0 - 1e-9 and plan.speed_mps[5] > 0.0
    assert plan.speed_mps[4] < free_plan.speed_mps[4], "it slows down before the light"
    # Red forever (window after the horizon): no feasible plan crosses.
    never = _signal_problem(1e6)
    assert not rollout(never, solve_shortterm(never), 5.0, 0.5, 0.0).feasible[-1]


def test_lead_gap_never_below_safe_distance():
    d0, tg, a, b, vl, x0 = 2.0, 1.0, 2.0, 3.0, 5.0, 30.0
    lt = np.arange(0, 41.0, 0.25)
    lead = dict(has_lead=True, lead_t0_s=0.0, lead_dt_s=0.25, lead_position_m=x0 + vl * lt,
                lead_speed_mps=np.full(lt.size, vl), d0_m=d0, t_gap_s=tg, a_max_mps2=a, b_max_mps2=b,
                gap_max_m=250.0)

    def dsafe(v):
        return max(d0, d0 + v * tg + v * (v - vl) / (2 * math.sqrt(a * b)))

    free = _signal_problem(-np.inf)
    fp = rollout(free, solve_shortterm(free), 10.0, 0.5, 0.0)
    free_gaps = [x0 + vl * fp.time_s[k] - 10.0 * k - dsafe(fp.speed_mps[k]) for k in range(11)]
    assert min(free_gaps) < 0, "without the constraint the car would close in too far"
    p = _signal_problem(-np.inf, lead=lead)
    sol = solve_shortterm(p)
    np.testing.assert_allclose(sol.J, reference.solve_shortterm(p).J, rtol=1e-9)
    plan = rollout(p, sol, 10.0, 0.5, 0.0)
    assert plan.feasible.all()
    margins = [x0 + vl * plan.time_s[k] - 10.0 * k - dsafe(plan.speed_mps[k]) for k in range(11)]
    assert min(margins) >= -1e-9
    assert min(margins) < 3.0, "the constraint binds somewhere"


def test_offgrid_start_interpolates_between_neighbours():
    p = _signal_problem(-np.inf)
    sol = solve_shortterm(p)
    lo = rollout(p, sol, 5.0, 0.5, 0.0).expected_cost
    hi = rollout(p, sol, 6.0, 0.5, 0.0).expected_cost
    mid = rollout(p, sol, 5.25, 0.5, 0.0)
    assert mid.expected_cost == pytest.approx(0.75 * lo + 0.25 * hi)
    assert mid.feasible.all() and mid.velocity_index[0] == 5


# ----------------------------------------------------------------------------- sentinel pass
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_sentinel_to_inf_is_the_threshold_mask(dtype):
    """The bit-pattern comparison marks exactly J >= thresh (negative, zero, huge, +inf),
    and NaN as infeasible; the policy's rows follow J's leading boundaries."""
    from ecotai.kernels.tables import big_value, sentinel_to_inf

    big, thresh = big_value(dtype)
    rng = np.random.default_rng(7)
    J = rng.uniform(-5.0, 5.0, (4, 3, 2, 50)).astype(dtype)
    pick = rng.random(J.shape)
    J[pick < 0.3] = big
    J[(pick >= 0.3) & (pick < 0.35)] = np.nextafter(dtype(thresh), dtype(0))  # just below: feasible
    J[(pick >= 0.35) & (pick < 0.4)] = thresh  # at: infeasible
    J[(pick >= 0.4) & (pick < 0.42)] = -big  # hugely negative: feasible
    J[0, 0, 0, :3] = (np.nan, np.inf, -0.0)
    pol = rng.integers(0, 9, (3, 3, 2, 50)).astype(np.int32)
    want_bad = ~(J < thresh)  # NaN counts as infeasible
    want_pol = np.where(want_bad[:3], -1, pol)
    out = sentinel_to_inf(J.copy(), thresh, pol, -1)
    assert np.array_equal(np.isinf(out) & (out > 0), want_bad)
    assert np.array_equal(out[~want_bad], J[~want_bad])
    assert np.array_equal(pol, want_pol)
    with pytest.raises(TypeError, match="float32 or float64"):
        sentinel_to_inf(np.zeros(3, np.int32), thresh)
