"""Where the short-term plan may stand: the free-road rules of the planner.

A *free* boundary is one where nothing explains standing or crawling — no stop
line, beyond the lead's reach, not within a launch or a stop of a line; there
the plan neither stands, waits nor moves below ``PlannerSettings.free_min_speed_mps``
(the planner masks those moves and waits). A signal's set-back boundary that
the present speed reaches inside a green is free too, and a standing start
where nothing explains standing may not wait. Why: with start-stop the stage
cost hardly separates standing or crawling here from standing at the next red,
so without these rules the DP crawled towards reds and stood through greens.
"""

from __future__ import annotations

import numpy as np

from ecotai.control.forecast import LeadForecast, SignalInfo
from ecotai.control.planner_settings import PlannerSettings
from ecotai.control.safety import GapParams
from ecotai.longterm import LongTermPlan
from ecotai.problem import ProblemSettings


class StandingRules:
    """The free-road rules on one long-term plan's route grid."""

    def __init__(self, plan: LongTermPlan, settings: ProblemSettings, planner: PlannerSettings, gap: GapParams):
        self.lt = plan
        self.settings = settings
        self.mpc = planner
        self.gap = gap
        g = plan.grids
        # speeds a move may not end at on a free boundary: v = 0 and the crawl speeds; none when
        # the floor is off
        floor = planner.free_min_speed_mps
        #: [nv] grid speeds a move may not end at on a free boundary
        self.unfree_speed = (g.v_grid < floor - 1e-9) if floor > 0 else np.zeros(len(g.v_grid), bool)
        #: the floor's smallest grid speed [m/s] (0: off)
        self.floor_mps = float(g.v_grid[np.argmax(~self.unfree_speed)]) if floor > 0 else 0.0
        #: [N+1] route boundaries whose speed limit is below twice the floor (a turn through a
        #: junction, a U-turn): never free, slow speeds are explained there by the limit, and a
        #: limit itself stays plannable. Why per boundary: one 3.65 m/s U-turn used to halve the
        #: floor for the whole route, and the plan crawled at 2-2.5 m/s towards reds far from it.
        self.slow_limit = np.asarray(plan.route_grid.limit_cap_mps) < 2.0 * floor - 1e-9
        #: [N+1] the floor of a slow-limit boundary: the largest grid speed not above half its
        #: limit [m/s] (0: none). Why: a slow limit explains driving below the floor, not
        #: standing or crawling; a boundary with no floor at all let the plan stand inside a
        #: junction (the exit of a 6.5 m/s turn, 9 m past the stop line) and crawl through it
        #: at 1.3 m/s to time the next red, 65 m on. Half the limit leaves the limit plannable.
        lim = np.asarray(plan.route_grid.limit_cap_mps, float)
        idx = np.searchsorted(g.v_grid, np.minimum(lim / 2.0, floor) + 1e-9) - 1
        self.slow_floor_mps = np.where(self.slow_limit & (idx >= 1) & (floor > 0),
                                       g.v_grid[np.clip(idx, 0, len(g.v_grid) - 1)], 0.0)
        #: the floors a boundary can have, the free-road floor first [m/s]
        self.levels_mps = ([self.floor_mps] if floor > 0 else []) + sorted(
            {float(v) for v in self.slow_floor_mps if v > 0})

    def free_start(self, x_m: float, now_s: float, signals: list[SignalInfo], lead: LeadForecast | None,
                    served_stops: tuple[int, ...],
                    lead_at: tuple[np.ndarray, np.ndarray] | None = None) -> bool:
        """The ego stands where nothing explains standing (it then may not wait there): no
        unserved stop sign and no signal that is not green now within one stage and the
        set-back ahead, and the lead does not hold it. With the lead's forecast ``lead_at = (time
        from now [s], rear [m])`` the lead holds it when a launch now (``launch_blocked``)
        would come closer to the forecast rear than the safe gap; without it, when the ego is
        past where the lead's present rear could constrain it (the rule of ``free_boundaries``).
        Why: start-stop burns no fuel at standstill, so the stage cost barely separates
        standing at a green from standing at the next red — behind a lead that drives off the
        DP stood through the green for the next signal's."""
        rg, ps, ms = self.lt.route_grid, self.settings, self.mpc
        if not self.unfree_speed.any():
            return False
        near = ps.dd_m + 2 * ps.stop_setback_m + ms.min_first_stage_m
        pos = rg.boundary_position_m
        if any(k not in served_stops and -ms.min_first_stage_m <= pos[k] - x_m <= near for k in rg.stop_boundaries):
            return False
        for sig in signals:
            green = any(a <= now_s and now_s + ms.green_end_margin_s <= b for a, b in sig.green_windows)
            if 0.0 <= sig.position_m - x_m <= near and not green:
                return False
        if lead is not None:
            if lead_at is not None:
                return not self.launch_blocked(x_m, *lead_at)
            if x_m >= self.lead_reach_m(lead.position_m, float(np.max(rg.limit_cap_mps))):
                return False
        return True

    def launch_blocked(self, x_m: float, t_s: np.ndarray, rear_m: np.ndarray) -> bool:
        """Whether a launch from standstill at ``x_m`` now, at the comfort acceleration up to the
        route's highest limit, comes closer to the lead's forecast rear (``rear_m`` at ``t_s``
        from now) than d0 + the gap margin + the time gap at the ego's speed, within the time the
        launch takes to reach that limit [-]."""
        a = self.settings.accel_max_mps2
        v_top = max(float(np.max(self.lt.route_grid.limit_cap_mps)), 0.1)
        t_s, rear_m = np.asarray(t_s, float), np.asarray(rear_m, float)
        keep = (t_s >= 0.0) & (t_s <= v_top / a)
        t = t_s[keep]
        v = np.minimum(a * t, v_top)
        s = x_m + 0.5 * a * t * t
        need = self.gap.d0_m + self.mpc.gap_margin_m + self.gap.time_gap_s * v
        return bool(np.any(rear_m[keep] - s < need - 1e-9))

    def floor_blocked(self, x_m: float, v0_mps: float | None, t_s: np.ndarray, rear_m: np.ndarray) -> bool:
        """Whether the lead's forecast (rear ``rear_m`` at ``t_s`` from now) comes closer than
        the planner's safe gap (``GapParams.safe_gap_m`` plus the gap margin, as the sweep's
        gap constraint) to an ego that goes from ``v0_mps`` (None: the horizon's
        highest limit) to the free-road floor at the comfort bounds and holds it, from ``x_m``
        now [-]. Only then can the lead hold the ego below the floor; a lead that keeps ahead
        of a drive at the floor explains no crawl, and within the forecast's horizon its reach
        does not exempt boundaries from the floor (``free_boundaries``). Why: the lead's reach
        is taken at the highest speed the ego can have
        there, so a lead driving off a green 12 m ahead exempted the next 50 m, and the plan
        crawled behind it at 1-2 m/s (timing the next signal's green) while the lead pulled
        away at 5 m/s."""
        if self.floor_mps <= 0:
            return True
        ps = self.settings
        t, rear = np.asarray(t_s, float), np.asarray(rear_m, float)
        keep = t >= 0.0
        t, rear = t[keep], rear[keep]
        if len(t) == 0:
            return True
        vf = self.floor_mps
        v0 = vf if v0_mps is None else max(float(v0_mps), 0.0)
        a = ps.accel_max_mps2 if v0 < vf else -ps.decel_max_mps2
        t1 = (vf - v0) / a
        v = np.where(t < t1, v0 + a * t, vf)
        s = x_m + np.where(t < t1, v0 * t + 0.5 * a * t * t, v0 * t1 + 0.5 * a * t1 * t1 + vf * (t - t1))
        vl = np.gradient(rear, t) if len(t) > 1 else np.zeros(1)
        need = self.gap.safe_gap_m(v, vl) + self.mpc.gap_margin_m
        return bool(np.any(rear - s < need - 1e-9))

    def lead_reach_m(self, rear_m, v_mps):
        """Where the lead could start to constrain the ego: its rear less d0, the gap margin,
        the time gap at the ego's speed ``v_mps`` there and one stage [m] (arrays broadcast)."""
        return rear_m - self.gap.d0_m - self.mpc.gap_margin_m - self.gap.time_gap_s * v_mps - self.settings.dd_m

    def green_on_arrival(self, bpos: np.ndarray, glob: np.ndarray, signals: list[SignalInfo], now_s: float,
                          x_m: float, v_mps: float) -> np.ndarray:
        """[N+1] signal set-back boundaries that a drive at the present speed (at least the
        free-road floor) reaches inside a green window less the crossing margins (a green that
        has not started yet: less a grid step per stage as well): the plan neither stops nor
        waits there (as on a free boundary). Why: a green reachable at the
        present speed is taken; the DP would otherwise be free to stand through it (at zero
        fuel with start-stop) and leave for the next signal's green instead."""
        out = np.zeros(len(bpos), bool)
        if not self.unfree_speed.any() or not signals:
            return out
        ms, back = self.mpc, self.settings.stop_setback_m
        v = max(v_mps, ms.free_min_speed_mps)
        for sig in signals:
            kb = line_boundary(self.lt.route_grid, sig, back)
            loc = np.nonzero(glob == kb)[0] if kb is not None else []
            if len(loc) == 0 or loc[0] == 0:
                continue
            t = now_s + (bpos[loc[0]] - x_m) / v
            # a green still to start must start early enough for the sweep's time rounding
            # (up to one grid step per stage) to leave a drive that arrives after it
            late = ms.green_start_margin_s + loc[0] * ms.dt_grid_s
            if any((a <= now_s or a + late <= t) and t <= b - ms.green_end_margin_s for a, b in sig.green_windows):
                out[loc[0]] = True
        return out

    def free_boundaries(self, bpos: np.ndarray, glob: np.ndarray, lead: LeadForecast | None,
                         end_fixed: bool, lead_at: tuple[np.ndarray, np.ndarray] | None = None,
                         v0_mps: float | None = None, forecast_s: float = 0.0,
                         green: np.ndarray | None = None) -> np.ndarray:
        """[N+1] the horizon's free boundaries (``floors`` at the free-road floor)."""
        f = self.floors(bpos, glob, lead, end_fixed, lead_at, v0_mps, forecast_s, green)
        return (f > 0) & (f >= self.floor_mps - 1e-9)

    def floors(self, bpos: np.ndarray, glob: np.ndarray, lead: LeadForecast | None,
               end_fixed: bool, lead_at: tuple[np.ndarray, np.ndarray] | None = None,
               v0_mps: float | None = None, forecast_s: float = 0.0,
               green: np.ndarray | None = None) -> np.ndarray:
        """[N+1] the least speed a plan may pass each boundary at [m/s] (0: none; a floored
        boundary allows no wait). The free boundaries get the free-road floor; the boundaries
        that are free but for a slow limit (``slow_limit``: a turn through a junction) get their
        own, ``slow_floor_mps``, under the same exceptions (the lead's reach, a horizon end
        fixed, a launch or a stop too short), each taken from the speed of the neighbour it
        launches from or stops at. The free boundaries (``PlannerSettings.free_min_speed_mps``): not the
        start, no signal's or stop sign's set-back boundary, none whose speed limit is below twice
        the floor (``slow_limit``), not a horizon end the lead or the route fixes (``end_fixed``),
        and short of the lead's rear less d0, the gap margin, the
        time gap at the highest speed the ego can have there and one stage — unless the ego
        reaches the boundary within ``forecast_s`` (the forecast's own horizon, before it holds
        its last speed) and the forecast keeps the lead ahead of a drive at the floor
        (``floor_blocked``): there the forecast is the lead's, and a lead that keeps ahead
        explains no crawl; beyond it the held forecast says nothing of where the lead will
        stop (a red ahead of it), and the reach stands. The lead's rear is
        its present one, or with ``lead_at = (time from now [s], rear [m])`` its forecast
        position at the earliest time the ego could reach the boundary, the least position it
        can have when the ego gets there if the forecast holds. The ego's earliest time and
        highest speed: from ``v0_mps`` (None: already at the horizon's highest limit) at the
        first stage's comfort acceleration up to that limit. ``green``: [N+1] signal set-back
        boundaries a drive reaches in green (``green_on_arrival``), free whatever the lead; they
        join the mask before the launch and stop margins below, so a boundary just short of a
        green line is not held back as if the ego might stop at that line (it crawled at 2 m/s
        through a green 12 m ahead, launching behind a queue)."""
        f = np.zeros(len(bpos))
        if not self.unfree_speed.any():
            return f
        rg = self.lt.route_grid
        k = glob[1:]
        kc = np.clip(k, 0, len(self.slow_limit) - 1)
        slow = (k >= 0) & self.slow_limit[kc]
        f[1:] = np.where(np.isin(k, rg.stop_boundaries + rg.signal_boundaries), 0.0,
                         np.where(slow, self.slow_floor_mps[kc], self.floor_mps))
        if end_fixed:
            f[-1] = 0.0
        if lead is not None:
            k = glob[glob >= 0]
            v_top = float(np.max(rg.limit_cap_mps[k])) if len(k) else float(np.max(rg.limit_cap_mps))
            d = np.maximum(bpos - bpos[0], 0.0)
            v_top = max(v_top, 0.1)
            v0 = v_top if v0_mps is None else min(max(v0_mps, 0.0), v_top)
            a = self.settings.accel_max_mps2 * self.mpc.first_stage_slack
            d1 = (v_top ** 2 - v0 ** 2) / (2 * a)  # distance to reach v_top
            v_at = np.minimum(np.sqrt(v0 ** 2 + 2 * a * d), v_top)
            t_min = np.where(d <= d1, (v_at - v0) / a, (v_top - v0) / a + (d - d1) / v_top)
            rear = np.full(len(bpos), lead.position_m)
            if lead_at is not None:
                rear = np.maximum(rear, np.interp(t_min, *lead_at))
            exempt = bpos >= self.lead_reach_m(rear, v_at)
            if forecast_s > 0 and lead_at is not None and not self.floor_blocked(bpos[0], v0_mps, *lead_at):
                # the forecast keeps the lead ahead of a drive at the floor: where the ego gets
                # within the forecast's own horizon, the lead explains no crawl
                exempt &= t_min > forecast_s
            f[exempt] = 0.0
        if green is not None:
            f[green] = self.floor_mps
        # a boundary closer to a stop (or to a start slower than the floor) than a launch to / a
        # stop from its floor needs at the comfort bounds, from / to the neighbour's floor, loses
        # its floor: the floor would leave no plan there. A start at the floor speed or faster
        # needs no launch (the rule let the DP stop at the boundary just ahead of an ego rolling
        # at the floor). A slow floor counts as the neighbour's: a green line's set-back
        # boundary 2 m before the first boundary of a turn kept no floor while the turn had none,
        # and the plan stood at that green line
        ps = self.settings
        f[0] = self.floor_mps if v0_mps is not None and v0_mps >= self.floor_mps - 1e-9 else 0.0
        gaps = np.diff(bpos)
        changed = True
        while changed:
            lo, hi = f[:-1], f[1:]
            after = (hi > lo) & (gaps < (hi ** 2 - lo ** 2) / (2 * ps.accel_max_mps2))
            before = (lo > hi) & (gaps < (lo ** 2 - hi ** 2) / (2 * ps.decel_max_mps2))
            changed = bool(after.any() or before.any())
            f[1:][after] = 0.0
            f[:-1][before] = 0.0
        f[0] = 0.0
        return f


def line_boundary(rg, sig, setback_m: float) -> int | None:
    """Global boundary index of a signal's set-back line (``setback_m`` before its stop line),
    None if not on the grid."""
    return boundary_of(rg, sig.position_m - setback_m)


def boundary_of(rg, x_m: float) -> int | None:
    """Global boundary index of an event position (exact insert), None if not on the grid."""
    pos = rg.boundary_position_m
    k = int(np.argmin(np.abs(pos - x_m)))
    return k if abs(pos[k] - x_m) < 0.5 else None
