"""The signals as the short-term problem sees them: the windows a plan may cross in, where
they sit on the horizon, and the time grid they need.

- ``into_yellow``: a signal's green windows, each ending ``PlannerSettings.yellow_entry_s``
  into the yellow after it;
- ``committed``: a signal's green windows, with the legal window (green and the yellow after
  it) in the dilemma zone, where the ego can no longer stop comfortably;
- ``horizon``: the green windows [N+1, W] in horizon time at each signal's set-back boundary,
  less the crossing margins;
- ``rounding_compensated``: green ends moved later by the sweep's time rounding;
- ``time_span_s``: the span of the time grid, sized from the SPaT in range.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ecotai.control.forecast import SignalInfo
from ecotai.control.planner_settings import PlannerSettings
from ecotai.control.standing import line_boundary
from ecotai.problem import ProblemSettings, RouteGrid


def drive_time_s(length_m: float, v_mps: float, accel_mps2: float, decel_mps2: float) -> float:
    """Time to drive ``length_m`` at ``v_mps`` from standstill to standstill, accelerating and
    braking at the given rates (an upper bound for a plan without waits) [s]."""
    return length_m / v_mps + v_mps / (2 * accel_mps2) + v_mps / (2 * decel_mps2)


def _legal_end(sig: SignalInfo, t_s: float) -> float | None:
    """End of the legal window (green and its yellow) that holds ``t_s``, None where the SPaT
    reports none there [s]."""
    ends = [lb for la, lb in sig.legal_windows if la <= t_s <= lb]
    return max(ends) if ends else None


class SignalWindows:
    """Green windows and the time grid of the short-term problems on one route grid
    (``dv_mps``: the velocity grid's step, the least speed a drive time is taken at)."""

    def __init__(self, route_grid: RouteGrid, dv_mps: float, settings: ProblemSettings, planner: PlannerSettings):
        self.rg = route_grid
        self.dv = dv_mps
        self.settings = settings
        self.mpc = planner

    def drive_time_s(self, length_m: float, v_limit_mps: float) -> float:
        """``drive_time_s`` at the comfort bounds, at least at the velocity grid's step [s]."""
        ps = self.settings
        return drive_time_s(length_m, max(v_limit_mps, self.dv), ps.accel_max_mps2, ps.decel_max_mps2)

    def time_span_s(self, signals: list[SignalInfo], now_s: float, x_m: float, length_m: float,
                    v_limit_mps: float) -> float:
        """Span of the time grid for this solve, the longer of two bounds, within
        [``horizon_time_s``, ``max_horizon_time_s``] and a whole number of grid steps [s]:

        - the longest closed phase of the signals in range (a gap between green windows, or the
          red until the first one) with the crossing margins, plus the time to drive the horizon
          (``length_m`` from ``x_m``) and ``time_slack_s``;
        - a crossing schedule that meets the signals in turn: each leg driven at
          ``v_limit_mps`` from standstill to standstill (``drive_time_s``), a signal crossed on
          arrival inside a green (less the end margin) or else at its next green's start (plus
          the start margin), then the rest of the horizon, plus ``time_slack_s``. Why: a red at
          one signal and then the next signal's following green need more than either's closed
          phase; the grid ended before that green and the plan, 28 m short of a red it could
          have stopped at, had none."""
        ms = self.mpc
        closed = 0.0
        for sig in signals:
            prev_end = now_s
            for a, b in sorted(sig.green_windows):
                closed = max(closed, a - max(prev_end, now_s))
                prev_end = b
        need = (closed + ms.green_start_margin_s + ms.green_end_margin_s
                + self.drive_time_s(length_m, v_limit_mps) + ms.time_slack_s)
        t, x = 0.0, x_m
        for sig in sorted(signals, key=lambda q: q.position_m):
            if not x_m <= sig.position_m <= x_m + length_m:
                continue
            arrive = t + self.drive_time_s(sig.position_m - x, v_limit_mps)
            ends = [(a - now_s, b - now_s) for a, b in sorted(sig.green_windows)
                    if b - now_s - ms.green_end_margin_s >= arrive]
            if not ends:
                break  # no green within the SPaT: the closed-phase bound stands
            a, _ = ends[0]
            t = arrive if a <= arrive else a + ms.green_start_margin_s
            x = sig.position_m
        else:
            need = max(need, t + self.drive_time_s(x_m + length_m - x, v_limit_mps) + ms.time_slack_s)
        span = min(max(need, ms.horizon_time_s), ms.max_horizon_time_s)
        return math.ceil(span / ms.dt_grid_s - 1e-9) * ms.dt_grid_s

    def into_yellow(self, sig: SignalInfo) -> SignalInfo:
        """``sig`` with each green window that a legal window (green and its yellow) continues
        ending ``PlannerSettings.yellow_entry_s`` later, at most at the legal window's end."""
        dy = self.mpc.yellow_entry_s
        if dy <= 0 or not sig.legal_windows:
            return sig
        ext = []
        for a, b in sig.green_windows:
            end = _legal_end(sig, b)
            ext.append((a, b if end is None else min(b + dy, end)))
        return dataclasses.replace(sig, green_windows=tuple(ext))

    def committed(self, sig: SignalInfo, x_m: float, v_mps: float, now_s: float,
                  planned_cross_s: float | None = None) -> SignalInfo:
        """``sig`` with the windows in which the plan may cross it (absolute [s]): its green
        windows, but while the ego cannot stop before its set-back line within the first stage's
        comfort deceleration (``decel_max_mps2`` × ``first_stage_slack``) from its present speed,
        the legal window it is in now (green and the yellow after it) replaces the current green,
        ending earlier by the time the present speed takes over the set-back (none when that
        end has passed: a slow roll there can stop at the line itself).
        Why: a green that closes 3 s ahead of an ego 41 m out at 14.8 m/s can neither be made
        nor comfortably stopped for — the dilemma zone; entering on the yellow is legal and is
        what a driver does, and without it the step had no plan and the emergency fallback
        drove through on the yellow.

        ``planned_cross_s``: when the previous plan crossed the set-back line then, inside a green
        window, that window ends ``green_end_margin_s`` later, never past the yellow's end (the
        margin is taken off again in ``horizon``, so the plan may cross up to the window's end).
        Why: the margin is there for the plant's lag behind the plan; once a plan crosses in a
        green, the lag it was kept for must not take that green away at the next re-plan (a
        plan 0.1 s inside the margin, 270 m out, fell 0.15 s behind in one period and the ego
        waited out a whole red)."""
        if planned_cross_s is not None:
            m, ext = self.mpc.green_end_margin_s, []
            for a, b in sig.green_windows:
                end = _legal_end(sig, b)
                if a <= planned_cross_s <= b:
                    b = b + m if end is None else min(b + m, end)
                ext.append((a, b))
            sig = dataclasses.replace(sig, green_windows=tuple(ext))
        d = sig.position_m - self.settings.stop_setback_m - x_m
        v = max(v_mps, 0.0)
        limit = self.settings.decel_max_mps2 * self.mpc.first_stage_slack
        if not sig.legal_windows or v * v <= 2.0 * limit * max(d, 0.0):
            return sig
        now = [w for w in sig.legal_windows if w[0] <= now_s < w[1]]
        if not now:
            return sig
        la, lb = now[0]
        later = [w for w in sig.green_windows if w[0] >= lb]
        # the legal window holds at the stop line, the plan's windows at the set-back line
        # before it: a crossing there at the present speed reaches the line this much later.
        # Why: rolling at 1.25 m/s onto the set-back line 1.1 s before a 3 s yellow ended, the
        # ego took the yellow and reached the stop line 0.1 s into the red
        lb = lb - self.settings.stop_setback_m / max(v, 0.1)
        if lb <= now_s:
            return sig
        return dataclasses.replace(sig, green_windows=tuple([(la, lb)] + later))

    def rounding_compensated(self, wen: np.ndarray, bpos: np.ndarray, v_ref_mps: float) -> np.ndarray:
        """Green ends [N+1, W] moved later by the time rounding the sweep applies at every stage
        before them along a drive at ``v_ref_mps``: Σ (ceil(dt/Δt)·Δt − dt) [s]."""
        dtg = self.mpc.dt_grid_s
        dt = np.diff(bpos) / v_ref_mps
        loss = np.concatenate([[0.0], np.cumsum(np.ceil(dt / dtg - 1e-9) * dtg - dt)])
        finite = np.isfinite(wen) & (wen >= 0)
        return np.where(finite, wen + loss[:, None], wen)

    def horizon(self, signals: list[SignalInfo], glob: np.ndarray, bpos: np.ndarray, N: int,
                t0_abs: float) -> tuple[np.ndarray, np.ndarray]:
        """Green windows [N+1, W] in horizon time at each signal's set-back boundary (±inf
        elsewhere), less the crossing margins (``glob``: the route-grid boundary of each horizon
        boundary, ``bpos`` their positions [m], ``t0_abs``: the horizon's time 0 [s])."""
        ms, rg = self.mpc, self.rg
        wins: dict[int, list[tuple[float, float]]] = {}
        for sig in signals:
            kb = line_boundary(rg, sig, self.settings.stop_setback_m)
            if kb is None:
                continue
            loc = np.nonzero(glob == kb)[0]
            if len(loc) == 0 and rg.boundary_position_m[kb] <= bpos[0] < sig.position_m:
                loc = np.array([0])  # crept past the set-back boundary: the line is still ahead
            if len(loc) == 0 or loc[0] >= N:
                continue
            ws = []
            for a, b in sig.green_windows:
                a_rel = a - t0_abs + ms.green_start_margin_s
                b_rel = b - t0_abs - ms.green_end_margin_s
                if a - t0_abs <= 0:
                    a_rel = -math.inf  # green now: no start margin needed
                if b_rel >= max(a_rel, 0.0) and b_rel >= 0:
                    ws.append((a_rel, b_rel))
            wins[int(loc[0])] = ws
        W = max([1] + [max(1, len(w)) for w in wins.values()])
        wst = np.full((N + 1, W), -1.0)
        wen = np.full((N + 1, W), -1.0)
        for k in range(N + 1):
            if k in wins:
                for n, (a, b) in enumerate(wins[k]):
                    wst[k, n], wen[k, n] = a, b
            else:
                wst[k, 0], wen[k, 0] = -math.inf, math.inf
        return wst, wen
