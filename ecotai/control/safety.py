"""The safe-gap rule and the IDM fallback the supervisor commands when the planner cannot.

Two triggers (``ecotai.control.supervisor``): the planner has no feasible plan,
or the measured gap to the lead drops below a hard minimum. The fallback is an
IDM-style (intelligent driver model) acceleration, taken as the minimum over
every obstacle ahead — the lead car, the stop line of a red or yellow signal
that can still be stopped for, and the stop line of a stop sign not yet served
— and turned into a target speed for the next step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ecotai.config import param


@dataclass(frozen=True)
class GapParams:
    """Safe-gap rule d_safe = d0 + v·T_gap + v·(v − v_lead)/(2·sqrt(a·b)), clipped at >= d0."""

    d0_m: float = param(5.0, "m", low=0.5, high=50.0)
    """Standstill gap d0 [m]."""
    time_gap_s: float = param(1.2, "s", low=0.0, high=5.0)
    """Desired time gap T_gap [s]."""
    accel_mps2: float = param(1.5, "m/s^2", low=0.1, high=5.0)
    """a_max of the dynamic term [m/s^2]."""
    decel_mps2: float = param(2.0, "m/s^2", low=0.1, high=8.0)
    """b_max (comfortable deceleration) of the dynamic term [m/s^2]."""

    def safe_gap_m(self, v_mps, v_lead_mps):
        """d_safe for ego speed v and lead speed v_lead [m] (floats or arrays, broadcast)."""
        dyn = v_mps * (v_mps - v_lead_mps) / (2 * math.sqrt(self.accel_mps2 * self.decel_mps2))
        return np.maximum(self.d0_m, self.d0_m + v_mps * self.time_gap_s + dyn)


@dataclass(frozen=True)
class SafetyParams:
    """When and how the fallback brakes."""

    hard_min_gap_m: float = param(6.0, "m", low=0.5, high=50.0)
    """Measured gap below which the fallback takes over regardless of the plan [m]."""
    emergency_decel_mps2: float = param(6.0, "m/s^2", low=1.0, high=10.0)
    """Strongest deceleration the fallback commands [m/s^2]."""
    stoppable_decel_mps2: float = param(4.0, "m/s^2", low=0.5, high=10.0)
    """A red/yellow stop line is an obstacle only if stopping needs less than this [m/s^2]."""
    lead_gap_margin_m: float = param(1.5, "m", low=0.0, high=20.0)
    """The fallback's standstill gap to the lead is d0 plus this [m]."""
    idm_delta: float = param(4.0, "-", low=1.0, high=10.0)
    """IDM free-road exponent [-]."""


def idm_accel(v: float, v_des: float, gap_m: float | None, v_obst: float, gap: GapParams,
              s0_m: float, delta: float) -> float:
    """IDM acceleration [m/s^2] towards v_des behind an obstacle at gap_m moving at v_obst."""
    free = 1.0 - (v / max(v_des, 0.1)) ** delta
    if gap_m is None:
        return gap.accel_mps2 * free
    s_star = s0_m + max(0.0, v * gap.time_gap_s
                        + v * (v - v_obst) / (2 * math.sqrt(gap.accel_mps2 * gap.decel_mps2)))
    return gap.accel_mps2 * (free - (s_star / max(gap_m, 0.1)) ** 2)


def fallback_target(obs, gap: GapParams, params: SafetyParams, line_gap_m: float, dt_s: float,
                    pending_stop_m: float | None = None) -> float:
    """IDM braking over every obstacle ahead: the target speed one step ``dt_s`` ahead [m/s].

    line_gap_m: standstill distance kept to a closed stop line [m]; pending_stop_m: route
    position of a stop-sign line not yet served (None if none).
    """
    p, g = params, gap
    v = max(obs.speed_mps, 0.0)
    v_des = max(obs.speed_limit_mps, 0.1)
    accels = [idm_accel(v, v_des, None, 0.0, g, 0.0, p.idm_delta)]
    if obs.lead is not None:
        accels.append(idm_accel(v, v_des, obs.lead.gap_m, obs.lead.speed_mps, g,
                                g.d0_m + p.lead_gap_margin_m, p.idm_delta))
    for sig in obs.signals:
        d = sig.position_m - obs.position_m
        if d <= 0 or sig.state == "G":
            continue
        # a red/yellow line is an obstacle if it can still be stopped for
        if v * v / (2 * max(d - line_gap_m, 0.1)) <= p.stoppable_decel_mps2:
            accels.append(idm_accel(v, v_des, d, 0.0, g, line_gap_m, p.idm_delta))
    if pending_stop_m is not None and pending_stop_m > obs.position_m:
        accels.append(idm_accel(v, v_des, pending_stop_m - obs.position_m, 0.0, g, line_gap_m, p.idm_delta))
    a = max(min(accels), -p.emergency_decel_mps2)
    return max(0.0, min(v + a * dt_s, v_des))
