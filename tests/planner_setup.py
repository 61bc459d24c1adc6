"""The planner the control tests share: a 600 m route (one signal at 300 m, a stop sign at
590 m, 14 m/s) on a coarse grid with the NumPy reference sweep, the real vehicle, and
helpers to read plans. ``conftest.py`` turns ``make_planner`` into the ``mpc`` fixture."""

from __future__ import annotations

import numpy as np
from ecotai.kernels import reference as kref

from ecotai.control.plan import PlanMode, Trajectory
from ecotai.control.planner import Planner
from ecotai.control.planner_settings import PlannerSettings
from ecotai.control.safety import GapParams
from ecotai.longterm import plan_longterm
from ecotai.problem import (
    ProblemSettings,
    RouteData,
    vehicle_bsg_limits_nm,
    vehicle_soc_bounds,
    vehicle_stage_model,
    vehicle_standstill_model,
)
from ecotai.vehicle.params import load_vehicle

ROUTE = RouteData(length_m=600.0, segments=((0.0, 600.0, 14.0, 0.0),), stop_signs_m=(590.0,),
                  signals_m=(300.0,))
PS = ProblemSettings(dv_mps=1.0, ns=5, nu=3, soc_halfspan=0.04)
MS = PlannerSettings(horizon_stages=14, dt_grid_s=1.0, horizon_time_s=60.0, backend="numpy",
                     precision="f64")
GAP = GapParams()
VEH = load_vehicle()


def make_planner() -> Planner:
    """The shared planner on ``ROUTE`` with ``PS``, ``MS`` and ``GAP`` (start SoC 0.55)."""
    model = vehicle_stage_model(VEH)
    lt = plan_longterm(ROUTE, model, PS, 0.55, vehicle_soc_bounds(VEH), vehicle_bsg_limits_nm(VEH),
                       solver=kref.solve_longterm)
    return Planner(lt, model, vehicle_standstill_model(VEH), PS, MS, GAP)


def with_settings(base: Planner, **planner_kw) -> Planner:
    """A planner on ``base``'s route and long-term plan with ``MS`` changed by keyword."""
    import dataclasses

    return Planner(base.lt, base.first.model, vehicle_standstill_model(VEH), PS,
                   dataclasses.replace(MS, **planner_kw), GAP)


def dp(result, mode=PlanMode.DP) -> Trajectory:
    """The trajectory of a result in the expected mode."""
    assert result.mode is mode, (result.mode, result.reason)
    return result.trajectory


def crossing_time(plan, x_line):
    """(departure time [s], speed [m/s]) of the plan at the boundary on ``x_line``."""
    k = int(np.argmin(np.abs(plan.position_m - x_line)))
    assert abs(plan.position_m[k] - x_line) < 1e-6
    return plan.depart_s[k], plan.speed_mps[k]
