"""Long-term plan: the full-route (v, SoC) DP, solved once per trip.

From route information alone — speed limits, stop signs (v = 0 at the stop
line), grade — and the powertrain's quasi-static view, a backward DP over the
whole route (Δd ≈ 10 m, ~700 stages over the 7 km route) gives the value
function J_LT[k, v, SoC]: the optimal γ·fuel + (1−γ)·time from boundary k to
the route's end, charge-sustaining: an end below SoC_start pays
``ProblemSettings.soc_deficit_price`` times the fuel the deficit is worth (+inf
with a price of 0), an end above it is credited ``ProblemSettings.soc_surplus_credit``
times the fuel the surplus is worth. The road goes on past the end, so J at the end is the
cost-to-go over a short exit that must end near its speed limit
(``exit_terminal_cost``): a plan cannot bank kinetic energy by coasting out of
the route. J_LT is the terminal cost of every short-term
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


def soc_terminal_row(grids: Grids, soc_start: float, deficit_price: float = 0.0,
                     surplus_credit: float = 0.0) -> np.ndarray:
    """[ns] the terminal cost of ending at each SoC node: ``deficit_price`` [cost per unit SoC]
    times the deficit below ``soc_start`` (+inf when the price is 0), less ``surplus_credit``
    [cost per unit SoC] times the surplus above it (0 at the start)."""
    d = soc_start - grids.soc_grid
    return np.where(d > 1e-9, d * deficit_price if deficit_price > 0 else np.inf,
                    np.minimum(d, 0.0) * surplus_credit)


def charge_sustaining_terminal(grids: Grids, soc_start: float, v_max_index_end: int,
                               deficit_price: float = 0.0, surplus_credit: float = 0.0) -> np.ndarray:
    """terminal_cost[nv, ns]: ``soc_terminal_row`` on every admissible speed, +inf above
    ``v_max_index_end``."""
    nv = len(grids.v_grid)
    term = soc_terminal_row(grids, soc_start, deficit_price, surplus_credit)[None, :] * np.ones((nv, 1))
    term[v_max_index_end + 1:] = np.inf
    return term


def exit_route(route: RouteData, length_m: float) -> RouteData:
    """The road past the route's end: ``length_m`` at the last segment's limit and grade."""
    _, _, limit, grade = route.segments[-1]
    return RouteData(length_m=length_m, segments=((0.0, length_m, limit, grade),))


def _fastest_reachable(route_grid: RouteGrid, grids: Grids, tables: ProfileTables,
                       vmax: np.ndarray) -> int:
    """Highest velocity index the stage tables reach at the last boundary from standstill at
    the first (a coarse grid may not climb to the limit within its stages)."""
    reach = np.zeros(len(grids.v_grid), dtype=bool)
    reach[0] = True
    for k, p in enumerate(route_grid.stage_profile):
        ok = np.isfinite(tables.stage_cost[p]).any(axis=-1) & reach[:, None]  # [nv, no]
        nxt = np.zeros_like(reach)
        i, o = np.nonzero(ok)
        j = i + int(grids.offset_min) + o
        j = j[(j >= 0) & (j <= int(vmax[k + 1]))]
        nxt[j] = True
        reach = nxt
    return int(np.max(np.nonzero(reach)[0])) if reach.any() else 0


def exit_terminal_cost(route: RouteData, model: StageModel, settings: ProblemSettings,
                       grids: Grids, soc_start: float, solve, deficit_price: float = 0.0,
                       surplus_credit: float = 0.0) -> np.ndarray | None:
    """Terminal cost [nv, ns] at the route's end: the optimal γ·fuel + (1−γ)·time over the exit
    (``exit_route``) to its end within one velocity step of the exit's speed cap (or of the
    fastest speed the grid reaches there from standstill, if lower), its end SoC priced as
    ``soc_terminal_row``; None (the plain charge-sustaining terminal) when
    ``settings.exit_length_m`` is 0.

    solve: callable(LongTermProblem) -> (J, policy), the same solver as the route's.
    """
    if settings.exit_length_m <= 0:
        return None
    ex = build_route_grid(exit_route(route, settings.exit_length_m), settings)
    tables = stage_tables(model, grids, settings, ex.profile_length_m, ex.profile_grade)
    vmax = ex.v_max_index(grids)
    top = min(int(vmax[-1]), _fastest_reachable(ex, grids, tables, vmax))
    term = charge_sustaining_terminal(grids, soc_start, int(vmax[-1]), deficit_price, surplus_credit)
    term[: max(top - 1, 0)] = np.inf
    problem = build_longterm_problem(ex, grids, tables, soc_start, terminal_cost=term,
                                     deficit_price=deficit_price, surplus_credit=surplus_credit)
    J, _ = solve(problem)
    return np.asarray(J, float)[0]


def build_longterm_problem(route_grid: RouteGrid, grids: Grids, tables: ProfileTables,
                           soc_start: float, terminal_cost: np.ndarray | None = None,
                           deficit_price: float = 0.0, surplus_credit: float = 0.0) -> LongTermProblem:
    """Assemble the long-term kernel problem from a route grid and its profile tables, the end
    SoC priced as ``soc_terminal_row``. With ``terminal_cost`` [nv, ns] (the exit's): speeds
    above the end's cap stay +inf, SoC at or above the start costs the exit from there, and
    below the start (with a price) the exit driven from the start SoC plus the priced deficit:
    a deficit is not put back on the exit that no trip is charged for (without a price: +inf
    below the start; the route itself is charge-sustaining)."""
    vmax = route_grid.v_max_index(grids)
    term = charge_sustaining_terminal(grids, soc_start, int(vmax[-1]), deficit_price, surplus_credit)
    if terminal_cost is not None:
        tc = np.array(terminal_cost, float)
        g = grids.soc_grid
        below, at = g < soc_start - 1e-9, np.abs(g - soc_start) < 1e-9
        if deficit_price > 0 and below.any() and at.any():
            k0 = int(np.argmax(at))  # the start SoC's node (make_grids puts it on one)
            tc[:, below] = tc[:, [k0]] + soc_terminal_row(grids, soc_start, deficit_price)[below]
        term = np.where(np.isfinite(term), tc, np.inf)
    return LongTermProblem(
        v_grid=grids.v_grid, soc_grid=grids.soc_grid, offset_min=int(grids.offset_min),
        stage_cost=tables.stage_cost, stage_dsoc=tables.stage_dsoc,
        stage_profile=route_grid.stage_profile.astype(np.int32), v_max_index=vmax,
        terminal_cost=term,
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
    """Wall time of the backward sweeps (exit and route) [s]."""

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
        nu = g.n_controls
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
                  solver=None, soc_value_g: float = 0.0) -> LongTermPlan:
    """Build and solve the full-route (v, SoC) DP.

    model: the powertrain stage model (``problem.vehicle_stage_model``);
    soc_start: SoC at departure, also the charge-sustaining floor at the end;
    soc_value_g: the fuel one unit of SoC is worth [g] (``ecotai.cycles.soc_fuel_value_g``):
    an end below soc_start pays γ · ``settings.soc_deficit_price`` times it per unit of
    deficit (0: the hard charge-sustaining terminal, +inf below the start);
    solver: optional callable(LongTermProblem) -> solution with ``J`` and
    ``policy`` replacing the Taichi kernels (tests pass the NumPy reference
    ``ecotai.kernels.reference.solve_longterm``).
    """
    rg = build_route_grid(route, settings)
    v_top = float(np.max(rg.speed_cap_mps))
    grids = make_grids(settings, v_top, soc_start, soc_bounds, bsg_limits_nm,
                       float(np.max(rg.stage_length_m)))
    tables = stage_tables(model, grids, settings, rg.profile_length_m, rg.profile_grade)

    def solve(problem):
        if solver is None:
            return _solve_kernels(problem, backend)
        sol = solver(problem)
        return sol.J, sol.policy

    t0 = time.perf_counter()
    price = settings.gamma * settings.soc_deficit_price * soc_value_g
    credit = settings.gamma * settings.soc_surplus_credit * soc_value_g
    term = exit_terminal_cost(route, model, settings, grids, soc_start, solve, price, credit)
    problem = build_longterm_problem(rg, grids, tables, soc_start, terminal_cost=term, deficit_price=price,
                                     surplus_credit=credit)
    J, pol = solve(problem)
    solve_s = time.perf_counter() - t0
    return LongTermPlan(route=route, route_grid=rg, grids=grids, tables=tables, problem=problem,
                        J=np.asarray(J, float), policy=np.asarray(pol), soc_start=soc_start,
                        solve_s=solve_s)
