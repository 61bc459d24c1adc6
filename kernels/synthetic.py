"""Synthetic DP problems (no vehicle model) for tests and throughput benchmarks.

The tables follow the contract's shapes and a rough kinematic logic: stage
length ``dd_m``, travel time 2 dd / (v_i + v_j), random positive costs, SoC
changes of a few grid steps either way, a fraction of infeasible controls.
They are not physics; the core's problem builder makes the real tables.
"""

from __future__ import annotations

import numpy as np

from .problems import LongTermProblem, ShortTermProblem


def _tables(rng: np.random.Generator, nv: int, ns: int, no: int, nu: int, profiles: int,
            dd_m: float, v_top: float, soc_lo: float, soc_hi: float, p_infeasible: float):
    v = np.linspace(0.0, v_top, nv)
    soc = np.linspace(soc_lo, soc_hi, ns)
    ds = soc[1] - soc[0]
    om = -(no // 2)
    i = np.arange(nv)[:, None]
    j = i + om + np.arange(no)[None, :]
    vj = v[np.clip(j, 0, nv - 1)]
    vavg = 0.5 * (v[:, None] + vj)
    with np.errstate(divide="ignore"):
        dt = np.where((j >= 0) & (j < nv) & (vavg > 0), dd_m / np.maximum(vavg, 1e-300), np.inf)
    dt = np.broadcast_to(dt, (profiles, nv, no)).copy()
    cost = rng.uniform(0.1, 1.0, (profiles, nv, no, nu)) + 0.05 * np.where(np.isfinite(dt), dt, 0.0)[..., None]
    cost[rng.random(cost.shape) < p_infeasible] = np.inf
    cost[~np.isfinite(dt)] = np.inf
    dsoc = rng.uniform(-2.5, 2.5, cost.shape) * ds
    return v, soc, om, cost, dsoc, dt


def random_longterm(rng: np.random.Generator, nv: int = 8, ns: int = 6, n_stages: int = 5,
                    no: int = 5, nu: int = 3, profiles: int = 2, p_infeasible: float = 0.2,
                    dd_m: float = 10.0) -> LongTermProblem:
    """A random long-term problem with some infeasible controls and speed limits."""
    v, soc, om, cost, dsoc, dt = _tables(rng, nv, ns, no, nu, profiles, dd_m, 20.0, 0.4, 0.6, p_infeasible)
    vmax = rng.integers(nv // 2, nv, n_stages + 1).astype(np.int32)
    term = rng.uniform(0.0, 2.0, (nv, ns))
    term[:, : ns // 3] = np.inf  # charge-sustaining terminal SoC
    return LongTermProblem(v_grid=v, soc_grid=soc, offset_min=om, stage_cost=cost, stage_dsoc=dsoc,
                           stage_profile=rng.integers(0, profiles, n_stages).astype(np.int32),
                           v_max_index=vmax, terminal_cost=term, stage_dt=dt,
                           boundary_position_m=dd_m * np.arange(n_stages + 1))


def random_shortterm(rng: np.random.Generator, nv: int = 8, ns: int = 6, nt: int = 16,
                     n_stages: int = 4, no: int = 5, nu: int = 3, profiles: int = 2,
                     p_infeasible: float = 0.2, dd_m: float = 10.0, dt_grid_s: float = 1.0,
                     v_top: float = 20.0, lead: bool = True, windows: bool = True,
                     wait: bool = True) -> ShortTermProblem:
    """A random short-term problem: windows, waiting, lead constraint, infeasible controls."""
    v, soc, om, cost, dsoc, dt = _tables(rng, nv, ns, no, nu, profiles, dd_m, v_top, 0.4, 0.6, p_infeasible)
    t = dt_grid_s * np.arange(nt)
    n = n_stages
    ws = np.full((n + 1, 2), -np.inf)
    we = np.full((n + 1, 2), np.inf)
    if windows:
        for k in rng.choice(n + 1, size=max(1, n // 2), replace=False):
            a = rng.uniform(0, t[-1] * 0.5)
            ws[k] = [a, a + t[-1] * 0.6]
            we[k] = [a + rng.uniform(0.5, 0.3 * t[-1]), np.inf]
    pos = dd_m * np.arange(n + 1)
    kw = {}
    if lead:
        lt = np.arange(0.0, t[-1] + 1.0, 0.1)
        vl = rng.uniform(2.0, 0.6 * v_top)
        kw = dict(has_lead=True, lead_t0_s=0.0, lead_dt_s=0.1, lead_position_m=rng.uniform(8, 25) + vl * lt,
                  lead_speed_mps=np.full(lt.size, vl), d0_m=2.0, t_gap_s=0.3, a_max_mps2=2.0,
                  b_max_mps2=3.0, gap_max_m=200.0)
    term = rng.uniform(0.0, 2.0, (nv, ns))
    term[:, : ns // 4] = np.inf
    return ShortTermProblem(v_grid=v, soc_grid=soc, t_grid=t, offset_min=om, stage_cost=cost,
                            stage_dsoc=dsoc, stage_dt=dt,
                            stage_profile=rng.integers(0, profiles, n).astype(np.int32),
                            v_max_index=rng.integers(nv // 2, nv, n + 1).astype(np.int32),
                            terminal_cost=term, boundary_position_m=pos, window_start=ws, window_end=we,
                            wait_cost=float(rng.uniform(0.05, 0.5)) if wait else np.inf,
                            wait_dsoc=float(rng.uniform(-1.5, 0.0) * (soc[1] - soc[0])), **kw)
