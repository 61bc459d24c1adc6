"""Kinematic stops the spatial DP grid cannot place: behind a standing lead, before a line.

The short-term DP stops only at route-grid boundaries. When a standing lead
closer than one stage, or a closed signal whose set-back boundary the ego has
already crept past, leaves no stage to drive, the planner plans a
constant-deceleration stop (``KinematicStop``) to the point these helpers give. Route positions in
metres, absolute times in seconds.
"""

from __future__ import annotations

import math

import numpy as np

from ecotai.control.forecast import LeadForecast, SignalInfo
from ecotai.control.plan import PlanMode, PlanResult, Trajectory
from ecotai.control.planner_settings import PlannerSettings
from ecotai.control.safety import GapParams
from ecotai.control.thresholds import Thresholds
from ecotai.problem import ProblemSettings, RouteGrid


def crept_to_closed_line(x_m: float, now_s: float, signals: list[SignalInfo], setback_m: float,
                         end_margin_s: float) -> bool:
    """The ego is past a signal's set-back boundary but short of its line while the signal is
    not green (the horizon would start at or beyond the line and lose the signal)."""
    for sig in signals:
        if sig.position_m - setback_m - 1e-6 <= x_m < sig.position_m and not sig.green_at(now_s, end_margin_s):
            return True
    return False


def stop_point_m(x_m: float, v_mps: float, now_s: float, lead: LeadForecast | None,
                 signals: list[SignalInfo], stop_boundaries_m, d_behind_m: float,
                 setback_m: float, crept_stop_m: float, decel_mps2: float = math.inf) -> float:
    """Where a kinematic stop must end: ``d_behind_m`` behind the standing lead, or at the
    first red signal line (less ``setback_m``; ``crept_stop_m`` once the ego is past the
    set-back, or closer to it than a stop at ``decel_mps2`` needs) or unserved stop boundary
    on the way [m]. Why the second: rolling at 1.1 m/s 0.01 m short of the set-back, the stop
    there needed 87 m/s^2 and the plan gave up (``no_plan``), with the line itself 2 m on."""
    stop = math.inf if lead is None else lead.position_m - d_behind_m
    reach = v_mps * v_mps / (2.0 * decel_mps2) if decel_mps2 > 0 else math.inf
    for sig in signals:
        line = sig.position_m - setback_m
        if line - reach < x_m < sig.position_m:
            line = max(x_m, line, sig.position_m - crept_stop_m)  # crept to the set-back: the line itself
        if not x_m <= line < stop:
            continue
        eta = now_s + 2 * (line - x_m) / max(v_mps, 0.1)
        if not any(a <= now_s and eta <= b for a, b in sig.green_windows):
            stop = line
    for xs in stop_boundaries_m:
        if x_m < xs < stop:
            stop = xs
    return stop


def lead_standing_now(lead: LeadForecast) -> LeadForecast:
    """The lead standing at its present position from now on: the worst case of any
    forecast (a car does not back up), the bound the planner falls back to when the forecast
    leaves no plan. Why: a forecast of a lead creeping on at 0.6 m/s through a red line, held
    beyond its horizon, left the ego 130 m behind it no time grid to follow it in, and the
    emergency fallback drove a stop any plan could have made within the comfort bounds."""
    n = max(len(np.asarray(lead.pred_speed_mps)), 1)
    return LeadForecast(position_m=lead.position_m, speed_mps=0.0, pred_speed_mps=np.zeros(n),
                        pred_dt_s=lead.pred_dt_s)


class KinematicStop:
    """The planner's kinematic stop: stand one more period, or brake at a constant rate to
    ``stop_point_m`` (the spatial grid cannot place a stop between its boundaries)."""

    def __init__(self, route_grid: RouteGrid, settings: ProblemSettings, planner: PlannerSettings,
                 gap: GapParams, thresholds: Thresholds):
        """``route_grid``: the long-term route grid (its stop boundaries); ``settings``: the
        comfort deceleration, set-back and stage length; ``planner``: the control period,
        gap margin and first-stage settings; ``gap``: d0 and the time gap."""
        self.rg, self.settings, self.mpc, self.gap, self.th = route_grid, settings, planner, gap, thresholds

    def plan(self, now_s: float, x_m: float, v_mps: float, soc: float, signals: list[SignalInfo],
             lead: LeadForecast | None, served_stops: tuple[int, ...], build_s: float) -> PlanResult:
        """Stand still, or brake at a constant rate to stop ``d0 + gap_margin`` behind the
        standing lead or before the closed line. INFEASIBLE when that needs more than the first
        stage's comfort deceleration (the supervisor brakes then). ``build_s``: the time spent
        building so far [s]."""
        ms, period = self.mpc, self.mpc.control_period_s
        if v_mps < self.th.ego_standing_mps:
            pos, tt, speed = np.array([x_m, x_m]), np.array([now_s, now_s + period]), np.zeros(2)
        else:
            rg = self.rg
            unserved = [float(rg.boundary_position_m[k]) for k in rg.stop_boundaries if k not in served_stops]
            stop = stop_point_m(x_m, v_mps, now_s, lead, signals, unserved, self.gap.d0_m + ms.gap_margin_m,
                                self.settings.stop_setback_m, self.th.crept_stop_m,
                                self.settings.decel_max_mps2 * ms.first_stage_slack)
            d = stop - x_m
            decel = v_mps * v_mps / (2 * d) if d > 0 else math.inf
            if not decel <= self.settings.decel_max_mps2 * ms.first_stage_slack:
                return PlanResult(PlanMode.INFEASIBLE, build_ms=build_s * 1e3,
                                  reason=f"a stop {d:.1f} m ahead needs {decel:.1f} m/s^2")
            pos, tt = np.array([x_m, x_m + max(d, 0.0)]), np.array([now_s, now_s + 2 * d / v_mps])
            speed = np.array([v_mps, 0.0])
        traj = Trajectory(position_m=pos, time_s=tt, depart_s=tt + np.array([0.0, period]), speed_mps=speed,
                          soc=np.array([soc, soc]), bsg_torque_nm=None)
        return PlanResult(PlanMode.KINEMATIC_STOP, traj, build_ms=build_s * 1e3)

    def stands_behind(self, x_m: float, v_mps: float, lead: LeadForecast | None) -> bool:
        """Within one stage (plus d0 + margin) of the lead while the ego or the measured lead
        stands: if the DP then has no plan, the kinematic stop (stand one more period, or brake
        at a constant rate to d0 + margin behind the lead's present position) is one — safe
        whatever the lead does next. The grid snaps the ego onto a boundary ahead, which can
        lie inside the safe gap to a lead that waits at a red but is forecast to move."""
        if lead is None or (v_mps >= self.th.ego_standing_mps and lead.speed_mps >= self.th.lead_standing_mps):
            return False
        near = self.gap.d0_m + self.mpc.gap_margin_m + self.settings.dd_m + self.mpc.min_first_stage_m
        return lead.position_m - x_m < near
