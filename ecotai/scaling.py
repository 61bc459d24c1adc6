"""Grid-resolution scaling study: solve time, throughput, memory and plan quality.

For each setting (velocity step dv, SoC points ns, time step dt, backend) it
builds the real problems of a scenario and vehicle with the core's problem
builder (``ecotai.longterm.plan_longterm``, ``ecotai.control.planner.Planner``),
times the kernel sweeps (median of repeats) and measures what the plan is
worth:

- long-term (v, SoC) sweep over the whole route: solve time, evaluations/s,
  array memory, and the fuel [g], travel time [s] and end SoC of the plan
  rolled out from standstill at the start SoC (signals are not part of the
  long-term problem; stop signs and speed limits are);
- short-term (v, SoC, t) sweep of the first horizon at the route start with
  the scenario's green windows (time step dt, waiting, long-term terminal
  cost): solve time, evaluations/s, memory, and whether the horizon plan is
  feasible, its arrival time at the horizon end and its cost.

Evaluations = stages x states x controls (nominal). Memory = bytes of the
sweep's arrays (cost-to-go, policy, stage tables).
"""

from __future__ import annotations

import dataclasses
import itertools
import statistics
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ecotai.errors import ConfigError

BACKENDS = ("cpu", "auto", "cuda", "vulkan", "metal", "numpy")


@dataclass(frozen=True)
class ScaleSetting:
    """One point of the study."""

    dv_mps: float
    """Velocity grid step [m/s]."""
    ns: int
    """Number of SoC grid points [-]."""
    dt_s: float
    """Short-term time grid step [s]."""
    backend: str
    """Kernel backend (cpu, cuda, ..., or numpy for the reference sweep)."""


def settings_grid(dv: Sequence[float], ns: Sequence[int], dt: Sequence[float],
                  backends: Sequence[str], full: bool = False) -> list[ScaleSetting]:
    """The study's settings: one axis at a time around the first values, or (full) all combinations."""
    for name, vals in (("--dv", dv), ("--ns", ns), ("--dt", dt), ("--backend", backends)):
        if not vals:
            raise ConfigError("scale", name, "empty list")
    for b in backends:
        if b not in BACKENDS:
            raise ConfigError("scale", "--backend", f"unknown backend {b!r}", " | ".join(BACKENDS))
    for d in dv:
        if not 0.05 <= d <= 5.0:
            raise ConfigError("scale", "--dv", f"{d} is out of range", "0.05..5 m/s")
    for n in ns:
        if not 2 <= n <= 401:
            raise ConfigError("scale", "--ns", f"{n} is out of range", "2..401")
    for d in dt:
        if not 0.05 <= d <= 5.0:
            raise ConfigError("scale", "--dt", f"{d} is out of range", "0.05..5 s")
    if full:
        return [ScaleSetting(a, int(b), c, d) for a, b, c, d in itertools.product(dv, ns, dt, backends)]
    base = (dv[0], int(ns[0]), dt[0], backends[0])
    out = [ScaleSetting(*base)]
    for axis, vals in enumerate((dv, ns, dt, backends)):
        for v in vals[1:]:
            s = list(base)
            s[axis] = int(v) if axis == 1 else v
            out.append(ScaleSetting(*s))
    return list(dict.fromkeys(out))


def _timed(fn, repeats: int):
    """(last result, median wall time [s]) of ``repeats`` calls of ``fn``."""
    times, out = [], None
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, statistics.median(times)


def _mb(*arrays) -> float:
    return float(sum(np.asarray(a).nbytes for a in arrays if a is not None) / 2**20)


def run_setting(s: ScaleSetting, scenario, vehicle, *, repeats: int = 3, precision: str = "f32",
                warmup: bool = True) -> dict:
    """Build, solve (timed) and evaluate one setting; returns one result row."""
    from ecotai.control.forecast import SignalInfo
    from ecotai.control.planner import BuiltProblem, Planner
    from ecotai.control.planner_settings import PlannerSettings
    from ecotai.control.safety import GapParams
    from ecotai.kernels import reference, rollout
    from ecotai.longterm import plan_longterm
    from ecotai.problem import (
        ProblemSettings,
        route_from_scenario,
        vehicle_bsg_limits_nm,
        vehicle_soc_bounds,
        vehicle_soc_value_g,
        vehicle_stage_model,
        vehicle_standstill_model,
    )
    from ecotai.spat import green_windows

    row: dict = dataclasses.asdict(s)
    dtype = np.float64 if precision == "f64" else np.float32
    if s.backend == "numpy":
        row["arch"] = "numpy"

        def solve_lt(p):
            return reference.solve_longterm(p, dtype=dtype)

        def solve_st(p):
            return reference.solve_shortterm(p, dtype=dtype)
    else:
        from ecotai.kernels import init_backend, solve_longterm, solve_shortterm

        row["arch"] = init_backend(s.backend, precision)
        solve_lt, solve_st = solve_longterm, solve_shortterm

    ps = ProblemSettings(dv_mps=s.dv_mps, ns=s.ns)
    soc0 = float(vehicle.battery.soc_initial)
    model = vehicle_stage_model(vehicle)
    timing: dict = {}

    def lt_solver(p):
        t_in = time.perf_counter()
        if warmup and s.backend != "numpy":
            solve_lt(p)  # compile / load kernels outside the timing
        sol, med = _timed(lambda: solve_lt(p), repeats)
        timing["lt"] = med
        timing["lt_total"] = time.perf_counter() - t_in
        return sol

    t0 = time.perf_counter()
    lt = plan_longterm(route_from_scenario(scenario), model, ps, soc0, vehicle_soc_bounds(vehicle),
                       vehicle_bsg_limits_nm(vehicle), solver=lt_solver,
                       soc_value_g=vehicle_soc_value_g(vehicle, soc0))
    row["lt_build_s"] = round(time.perf_counter() - t0 - timing["lt_total"], 3)
    p = lt.problem
    n, (nv, ns_) = p.n_stages, p.shape
    nc = int(np.prod(np.shape(p.stage_cost)[2:]))
    row.update(lt_stages=n, lt_states=nv * ns_, lt_controls=nc, lt_solve_s=round(timing["lt"], 5),
               lt_evals_per_s=float(f"{n * nv * ns_ * nc / timing['lt']:.4g}"),
               lt_mem_mb=round(_mb(lt.J, lt.policy, p.stage_cost, p.stage_dsoc, p.stage_dt), 2))
    plan = rollout(p, lt, 0.0, float(np.clip(soc0, p.soc_grid[0], p.soc_grid[-1])))
    fe = plan.feasible
    if fe[-1]:
        prof = np.asarray(p.stage_profile)
        fuel = lt.tables.stage_fuel_g[prof, plan.velocity_index[:-1], plan.offset, plan.bsg_level]
        row.update(fuel_g=round(float(np.sum(fuel)), 3), travel_time_s=round(float(plan.time_s[-1]), 3),
                   soc_end=round(float(plan.soc[-1]), 5), lt_feasible=True)
    else:
        row.update(fuel_g=None, travel_time_s=None, soc_end=None, lt_feasible=False)

    ms = PlannerSettings(dt_grid_s=s.dt_s)
    mpc = Planner(lt, model, vehicle_standstill_model(vehicle), ps, ms, GapParams())
    sigs = [SignalInfo(position_m=float(g.position_m),
                       green_windows=tuple(green_windows(g, 0.0, ms.horizon_time_s)))
            for g in scenario.signals if g.position_m <= scenario.v2i_range_m]
    built = mpc.build(0.0, 0.0, 0.0, soc0, sigs, None, ())
    if not isinstance(built, BuiltProblem):
        row.update(st_feasible=False)
        return row
    sp = built.problem
    if warmup and s.backend != "numpy":
        solve_st(sp)
    sol, med = _timed(lambda: solve_st(sp), repeats)
    nst, (v1, s1, t1) = sp.n_stages, sp.shape
    nc1 = int(np.prod(np.shape(sp.stage_cost)[2:]))
    row.update(st_stages=nst, st_states=v1 * s1 * t1, st_controls=nc1, st_solve_s=round(med, 5),
               st_evals_per_s=float(f"{nst * v1 * s1 * t1 * nc1 / med:.4g}"),
               st_mem_mb=round(_mb(sol.J, sol.policy, sp.stage_cost, sp.stage_dsoc, sp.stage_dt), 2))
    sp_plan = rollout(sp, sol, float(sp.v_grid[built.i0]), built.soc0, 0.0)
    row.update(st_feasible=bool(sp_plan.feasible[-1]),
               st_horizon_time_s=round(float(sp_plan.time_s[-1]), 3) if sp_plan.feasible[-1] else None,
               st_cost=round(float(sp_plan.cost), 4) if sp_plan.feasible[-1] else None)
    return row


def run_study(settings: Sequence[ScaleSetting], scenario, vehicle, *, repeats: int = 3,
              precision: str = "f32", progress: bool = True, on_row=None) -> list[dict]:
    """Run every setting (progress bar on stderr); ``on_row(i, row)`` after each."""
    from tqdm import tqdm

    rows = []
    for i, s in enumerate(tqdm(settings, desc="scale", unit="setting", disable=not progress)):
        row = run_setting(s, scenario, vehicle, repeats=repeats, precision=precision)
        rows.append(row)
        if on_row is not None:
            on_row(i, row)
    return rows
