"""Long-term plan: the full-route (v, SoC) DP, solved once per trip.

From route information alone — speed limits, stop signs (v = 0 at the stop
line), grade — and the powertrain's quasi-static view, a backward DP over the
whole route (Δd ≈ 10 m, ~700 stages over the 7 km route) gives the value
function J_LT[k, v, SoC]: the optimal γ·fuel + (1−γ)·time from boundary k to
the route's end, with the charge-sustaining terminal constraint SoC_end ≥
SoC_start (+inf below). J_LT is the terminal cost of every short-term
problem (approximate DP). Signals are not part of it: their timing is only
known within V2I range, so they enter the short-term problem.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ecotai.kernels.problems import LongTermProblem
from ecotai.problem import (
    Grids,
    ProblemSettings,
    ProfileTables,
    RouteData,
    RouteGrid,
    StageModel,
    build_route_grid,
    make_grids,
    stage_tables,
)


def charge_sustaining_terminal(grids: Grids, soc_start: float, v_max_index_end: int) -> np.ndarray:
    """terminal_cost[nv, ns]: 0 where SoC >= soc_start and v admissible, +inf otherwise."""
    nv = len(grids.v_grid)
    term = np.where(grids.soc_grid[None, :] >= soc_start - 1e-9, 0.0, np.inf) * np.ones((nv, 1))
    term[v_max_index_end + 1:] = np.inf
    return term


def build_longterm_problem(route_grid: RouteGrid, grids: Grids, tables: ProfileTables,
                           soc_start: float) -> LongTermProblem:
    """Assemble the long-term kernel problem from a route grid and its profile tables."""
    vmax = route_grid.v_max_index(grids)
    return LongTermProblem(
        v_grid=grids.v_grid, soc_grid=grids.soc_grid, offset_min=int(grids.offset_min),
        stage_cost=tables.stage_cost, stage_dsoc=tables.stage_dsoc,
        stage_profile=route_grid.stage_profile.astype(np.int32), v_max_index=vmax,
        terminal_cost=charge_sustaining_terminal(grids, soc_start, int(vmax[-1])),
        stage_dt=tables.stage_dt, boundary_position_m=route_grid.boundary_position_m)


def _solve_kernels(problem: LongTermProblem, backend: str):
    from ecotai.kernels import solve_longterm
    from ecotai.kernels.backend import init_backend

    init_backend(backend)
    sol = solve_longterm(problem)
    return np.asarray(sol.J, dtype=np.float64), np.asarray(sol.policy)


@dataclass
class LongTermPlan:
    """The solved long-term problem: J_LT per route boundary and what built it."""

    route: RouteData
    route_grid: RouteGrid
    grids: Grids
    tables: ProfileTables
    problem: LongTermProblem
    J: np.ndarray
    """[N+1, nv, ns] cost-to-go J_LT."""
    policy: np.ndarray
    """[N, nv, ns] int32 o·nu+u, −1 infeasible."""
    soc_start: float
    solve_s: float
    """Wall time of the backward sweep [s]."""

    def terminal_cost(self, k: int) -> np.ndarray:
        """J_LT at route boundary k, as the terminal cost [nv, ns] of a short-term problem."""
        return self.J[k]

    def greedy_profile(self, soc0: float | None = None) -> dict:
        """Roll the policy forward from the start (v = 0, soc0) on the grid (nearest SoC node).

        Returns per-boundary ``position_m, speed_mps, soc, time_s, fuel_g`` — the
        planned speed profile of the long-term problem (for plots and tests).
        """
        g, t = self.grids, self.tables
        soc = self.soc_start if soc0 is None else soc0
        nu = len(g.bsg_levels_nm)
        i, tt, fuel = 0, 0.0, 0.0
        out = {"position_m": [], "speed_mps": [], "soc": [], "time_s": [], "fuel_g": []}
        N = len(self.policy)
        for k in range(N + 1):
            out["position_m"].append(self.route_grid.boundary_position_m[k])
            out["speed_mps"].append(g.v_grid[i])
            out["soc"].append(soc)
            out["time_s"].append(tt)
            out["fuel_g"].append(fuel)
            if k == N:
                break
            s = int(np.clip(round((soc - g.soc_grid[0]) / (g.soc_grid[1] - g.soc_grid[0])), 0,
                            len(g.soc_grid) - 1))
            a = int(self.policy[k, i, s])
            if a < 0:
                out["feasible"] = False
                break
            o, u = divmod(a, nu)
            p = self.problem.stage_profile[k]
            soc += t.stage_dsoc[p, i, o, u]
            tt += t.stage_dt[p, i, o]
            fuel += t.stage_fuel_g[p, i, o, u]
            i = i + g.offset_min + o
        out.setdefault("feasible", True)
        return {k: (np.asarray(v) if isinstance(v, list) else v) for k, v in out.items()}


def plan_longterm(route: RouteData, model: StageModel, settings: ProblemSettings,
                  soc_start: float, soc_bounds: tuple[float, float],
                  bsg_limits_nm: tuple[float, float], backend: str = "cpu",
                  solver=None) -> LongTermPlan:
    """Build and solve the full-route (v, SoC) DP.

    model: the powertrain stage model (``problem.vehicle_stage_model``);
    soc_start: SoC at departure, also the charge-sustaining floor at the end;
    solver: optional callable(LongTermProblem) -> solution with ``J`` and
    ``policy`` replacing the Taichi kernels (tests pass the NumPy reference
    ``ecotai.kernels.reference.solve_longterm``).
    """
    rg = build_route_grid(route, settings)
    v_top = float(np.max(rg.speed_cap_mps))
    grids = make_grids(settings, v_top, soc_start, soc_bounds, bsg_limits_nm,
                       float(np.max(rg.stage_length_m)))
    tables = stage_tables(model, grids, settings, rg.profile_length_m, rg.profile_grade)
    problem = build_longterm_problem(rg, grids, tables, soc_start)
    t0 = time.perf_counter()
    if solver is None:
        J, pol = _solve_kernels(problem, backend)
    else:
        sol = solver(problem)
        J, pol = sol.J, sol.policy
    solve_s = time.perf_counter() - t0
    return LongTermPlan(route=route, route_grid=rg, grids=grids, tables=tables, problem=problem,
                        J=np.asarray(J, float), policy=np.asarray(pol), soc_start=soc_start,
                        solve_s=solve_s)
