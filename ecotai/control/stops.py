"""Kinematic stops the spatial DP grid cannot place: behind a standing lead, before a line.

The short-term DP stops only at route-grid boundaries. When a standing lead
closer than one stage, or a closed signal whose set-back boundary the ego has
already crept past, leaves no stage to drive, the planner plans a
constant-deceleration stop to the point these helpers give. Route positions in
metres, absolute times in seconds.
"""

from __future__ import annotations

import math

import numpy as np

from ecotai.control.forecast import LeadForecast, SignalInfo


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
                 setback_m: float, crept_stop_m: float) -> float:
    """Where a kinematic stop must end: ``d_behind_m`` behind the standing lead, or at the
    first red signal line (less ``setback_m``; ``crept_stop_m`` once the ego is past the
    set-back) or unserved stop boundary on the way [m]."""
    stop = math.inf if lead is None else lead.position_m - d_behind_m
    for sig in signals:
        line = sig.position_m - setback_m
        if line <= x_m < sig.position_m:
            line = max(x_m, sig.position_m - crept_stop_m)  # crept past the set-back: the line itself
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
