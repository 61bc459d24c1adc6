"""The planner: every cost and constraint of the short-term problem, solved by the kernels.

Every control period the planner builds the short-term problem over the next
N_H spatial stages of the long-term route grid — green windows of the signals
in V2I range, stop signs not yet served, the gap constraint to the lead's
predicted position, speed limits, J_LT at the horizon's end as the terminal
cost — sweeps it with the kernels (:meth:`Planner.solve`, the one call site of
``solve_shortterm``), rolls it out from the exact start state with the
kernels' rollout and returns a :class:`~ecotai.control.plan.PlanResult`.

When a standing lead or a closed line just ahead leaves no stage to drive, the
result is a kinematic stop (``ecotai.control.stops``). Where the plan may stand,
wait or crawl is decided by the free-road rules of ``ecotai.control.standing``.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from ecotai.control.alignment import (
    fastest_arrivals,
    fastest_of,
    gives_up_green,
    grid_shifts,
    per_stage,
    plan_cost,
    shifted_stage_dt,
    shifted_windows,
)
from ecotai.control.built import BuildOptions, BuiltProblem
from ecotai.control.diagnosis import why_infeasible
from ecotai.control.first_stage import FirstStage
from ecotai.control.forecast import LeadForecast, SignalInfo
from ecotai.control.horizon import cut_end, nominal_end
from ecotai.control.plan import PlanMode, PlanResult, Trajectory
from ecotai.control.planner_settings import PlannerSettings
from ecotai.control.safety import GapParams
from ecotai.control.standing import StandingRules, line_boundary
from ecotai.control.stops import KinematicStop, crept_to_closed_line, lead_standing_now
from ecotai.control.thresholds import Thresholds
from ecotai.control.windows import SignalWindows
from ecotai.kernels.problems import ShortTermProblem
from ecotai.kernels.rollout import rollout
from ecotai.longterm import LongTermPlan
from ecotai.problem import ProblemSettings, StageModel, StandstillModel, reach_accel, stage_cost


class Planner:
    """Builds and solves the short-term problem on the long-term route grid."""

    def __init__(self, plan: LongTermPlan, model: StageModel, standstill: StandstillModel,
                 settings: ProblemSettings, planner: PlannerSettings, gap: GapParams,
                 thresholds: Thresholds | None = None):
        self.lt = plan
        self.settings = settings
        self.mpc = planner
        self.gap = gap
        self.th = thresholds or Thresholds()
        #: the signals as the short-term problem sees them (windows, time grid)
        self.windows = SignalWindows(plan.route_grid, plan.grids.dv, settings, planner)
        self._t_grids: dict[int, np.ndarray] = {}
        fuel_w, dsoc_w = standstill(planner.dt_grid_s)
        self.wait_cost = float(stage_cost(settings, fuel_w, planner.dt_grid_s))
        #: SoC drawn by one wait step [-]; priced into the wait's cost, not moved on the SoC grid
        #: (see ``_wait_price``)
        self.wait_drain = max(-float(dsoc_w), 0.0)
        #: fuel of leaving a sail (restart + re-engagement idle) [g]; 0 without the sail control
        self.sail_restart_g = float(model.sail_restart()[0]) if hasattr(model, "sail_restart") else 0.0
        self.first = FirstStage(plan.grids, model, dataclasses.replace(
            settings, accel_max_mps2=settings.accel_max_mps2 * planner.first_stage_slack,
            decel_max_mps2=settings.decel_max_mps2 * planner.first_stage_slack))
        wb = planner.blocked_time_weight
        t, g = plan.tables, plan.grids
        self.standing = StandingRules(plan, settings, planner, gap)
        self.kinematic = KinematicStop(plan.route_grid, settings, planner, gap, self.th)
        j = np.clip(np.arange(len(g.v_grid))[:, None] + g.offset_min + np.arange(g.no)[None, :], 0, len(g.v_grid) - 1)
        self._cost = t.stage_cost
        self._cost_blocked = np.where(np.isfinite(self._cost),
                                      stage_cost(settings, t.stage_fuel_g, t.stage_dt[..., None], time_weight=wb),
                                      np.inf)
        #: per floor of ``StandingRules.levels_mps``, the profiles without the moves into slower
        #: speeds (the free-road floor first), and the same of the blocked-horizon costs
        into = [(g.v_grid < lv - 1e-9)[j][None, :, :, None] for lv in self.standing.levels_mps]
        self._cost_floored = [np.where(m, np.inf, self._cost) for m in into]
        self._cost_blocked_floored = [np.where(m, np.inf, self._cost_blocked) for m in into]
        self._wait_blocked = float(stage_cost(settings, fuel_w, planner.dt_grid_s, time_weight=wb))

    # ----------------------------------------------------------------- building
    def snap_time_s(self, distance_m: float, v_mps: float) -> float:
        """Time at which a first stage too short to plan (``min_first_stage_m``) is taken to
        reach the boundary ahead: the earliest arrival from ``v_mps`` at the comfort
        acceleration [s]. Why not distance / speed: from a slow roll just short of a boundary
        that put the plan's start many seconds ahead, and the ego crept on at its roll speed
        behind a lead that had left (an earlier start is never less safe: the plan may wait
        there, and the lead constraint only tightens)."""
        a, v = self.settings.accel_max_mps2, max(v_mps, 0.0)
        return (math.sqrt(v * v + 2.0 * a * max(distance_m, 0.0)) - v) / a

    def t_grid(self, span_s: float) -> np.ndarray:
        """The time grid 0, dt, ..., span_s [s] (cached per span)."""
        n = int(round(span_s / self.mpc.dt_grid_s))
        if n not in self._t_grids:
            self._t_grids[n] = np.arange(n + 1) * self.mpc.dt_grid_s
        return self._t_grids[n]

    def _lead_arrays(self, lead: LeadForecast, now_s: float, t_off: float, t_grid: np.ndarray):
        """Lead positions and speeds every ``pred_dt_s`` from now over the time grid, the
        prediction's last speed held beyond it."""
        span = t_off + t_grid[-1]
        n = int(math.ceil(span / lead.pred_dt_s)) + 1
        pred = np.clip(np.asarray(lead.pred_speed_mps, float), 0.0, None)
        if pred.size == 0 or not np.all(np.isfinite(pred)):
            pred = np.array([max(lead.speed_mps, 0.0)])
        vs = np.empty(n)
        vs[0] = max(lead.speed_mps, 0.0)
        m = min(n - 1, pred.size)
        vs[1:m + 1] = pred[:m]
        vs[m + 1:] = pred[-1]
        lp = lead.position_m + np.concatenate([[0.0], np.cumsum(0.5 * (vs[1:] + vs[:-1]) * lead.pred_dt_s)])
        return span, vs, lp, now_s + lead.pred_dt_s * np.arange(n)

    def build(self, now_s: float, x_m: float, v_mps: float, soc: float,
              signals: list[SignalInfo], lead: LeadForecast | None,
              served_stops: tuple[int, ...], floor: bool = True, sailing: bool = False,
              trust_forecast: bool = True, aligned: bool | None = None) -> BuiltProblem | PlanMode:
        """The short-term problem at (x, v, soc, now); ``PlanMode.END`` when the route end is
        reached, ``PlanMode.KINEMATIC_STOP`` when a stopped (predicted) lead leaves no stage to
        drive, the ego has crept past a closed signal's set-back boundary, or it rolls within
        ``min_first_stage_m`` of a closed signal's set-back boundary that the snap would make
        the plan's start. ``signals``: the windows the plan may cross in, as given (``plan``
        commits them first, ``SignalWindows.committed``). ``floor``: apply
        ``PlannerSettings.free_min_speed_mps`` on the free boundaries; ``trust_forecast``: free
        also the boundaries within the lead's reach that its forecast keeps clear
        (``StandingRules.free_boundaries``' ``forecast_s``). ``sailing``: the ego sails
        now (``_sail_transition``). ``aligned``: the time grid on the fastest drive's arrivals
        (``ecotai.control.alignment``); None = as ``PlannerSettings.time_alignment`` says."""
        lt, g, ms = self.lt, self.lt.grids, self.mpc
        if aligned is None:
            aligned = ms.time_alignment == "always"
        rg = lt.route_grid
        pos = rg.boundary_position_m
        Ng = len(pos) - 1
        k1 = int(np.searchsorted(pos, x_m + 1e-6, side="left"))
        if k1 > Ng:
            return PlanMode.END
        nv = len(g.v_grid)
        standing = v_mps < self.th.ego_standing_mps
        if crept_to_closed_line(x_m, now_s, signals, self.settings.stop_setback_m, ms.green_end_margin_s):
            return PlanMode.KINEMATIC_STOP
        line_sigs = self._line_signals(signals)
        # snap to the boundary ahead when it is too close for a first stage
        if pos[k1] - x_m < ms.min_first_stage_m:
            t_off = 0.0 if standing else self.snap_time_s(pos[k1] - x_m, v_mps)
            if k1 == Ng:
                return PlanMode.END
            if not standing and self._closed_signal_at(k1, now_s + t_off, line_sigs):
                # the DP would start on a red line it may not leave, still moving: no plan
                return PlanMode.KINEMATIC_STOP
            starts_at_boundary = True
        else:
            t_off, starts_at_boundary = 0.0, False
        k_first = k1
        v0 = 0.0 if standing else v_mps
        i0 = int(np.clip(round(v0 / g.dv), 0, nv - 1))
        # the horizon's extent: ecotai.control.horizon (nominal, then cut by the lead's reach,
        # a served stop and the signals' lines)
        lines = set(line_sigs)
        kN = kN_nominal = nominal_end(k_first, starts_at_boundary, ms.horizon_stages, Ng, lines, served_stops)
        k_lo = max(k_first - 1, 0)
        t_grid = self.t_grid(self.windows.time_span_s(signals, now_s, x_m, pos[kN] - x_m,
                                              float(np.min(rg.limit_cap_mps[k_lo:kN + 1]))))
        lead_kw: dict = {"has_lead": False}
        lt_abs = lp = None
        k_reach = None
        if lead is not None:
            span, vs, lp, lt_abs = self._lead_arrays(lead, now_s, t_off, t_grid)
            lead_kw = dict(has_lead=True, lead_t0_s=-t_off, lead_dt_s=lead.pred_dt_s,
                           lead_position_m=lp, lead_speed_mps=vs, d0_m=self.gap.d0_m + ms.gap_margin_m,
                           t_gap_s=self.gap.time_gap_s, a_max_mps2=self.gap.accel_mps2,
                           b_max_mps2=self.gap.decel_mps2,
                           gap_max_m=ms.radar_range_m if ms.keep_lead_in_range else math.inf)
            # a predicted lead that stops blocks the route: the horizon ends where the
            # ego can still arrive within the time grid (behind the lead's final position)
            i_reach = max(0, int((span - ms.reach_slack_s) / lead.pred_dt_s))
            reach = lp[min(i_reach, len(lp) - 1)] - self.gap.d0_m - ms.gap_margin_m - 0.5
            k_reach = int(np.searchsorted(pos, reach, side="right") - 1)
        kN = cut_end(kN_nominal, k_first, starts_at_boundary, lines, served_stops, k_reach)
        if kN is None:
            return PlanMode.KINEMATIC_STOP
        gk = np.arange(k_first, kN + 1)  # global boundaries in the horizon (after the first)
        if starts_at_boundary:
            bpos, glob = pos[gk], gk
            first_len, first_grade = pos[k_first + 1] - pos[k_first], rg.stage_grade[k_first]
            rest_prof = rg.stage_profile[k_first + 1:kN]
        else:
            bpos, glob = np.concatenate([[x_m], pos[gk]]), np.concatenate([[-1], gk])
            first_len, first_grade = pos[k1] - x_m, rg.stage_grade[k1 - 1]
            rest_prof = rg.stage_profile[k1:kN]
        N = len(bpos) - 1
        # a standing lead ahead ends the horizon early (see PlannerSettings.blocked_time_weight)
        blocked = kN < kN_nominal and lead is not None and lead.speed_mps < self.th.lead_standing_mps
        row = self.first.row(first_len, first_grade, v0)
        cost_row = row.cost
        if blocked:
            dt_fin = np.where(np.isfinite(row.dt_s), row.dt_s, 0.0)[:, None]
            cost_row = np.where(np.isfinite(cost_row), stage_cost(
                self.settings, row.fuel_g, dt_fin, time_weight=ms.blocked_time_weight), np.inf)
        cost_row = self._slack_priced(cost_row, first_len, v0)
        t = lt.tables
        floors, freed = np.zeros(N + 1), False
        on_green = np.zeros(N + 1, bool)
        if floor:
            on_green = self.standing.green_on_arrival(bpos, glob, signals, now_s, x_m, v_mps)

            def floors_at(forecast_s: float) -> np.ndarray:
                return self.standing.floors(
                    bpos, glob, lead, end_fixed=kN < kN_nominal or kN == Ng,
                    lead_at=None if lead is None else (lt_abs - now_s, lp), v0_mps=v0, forecast_s=forecast_s,
                    green=on_green)
            floors = floors_at(0.0)
            if trust_forecast and lead is not None:
                told = floors_at(len(np.asarray(lead.pred_speed_mps)) * lead.pred_dt_s)
                freed = bool(((told > 0) & ~(floors > 0)).any())
                floors = told
        free = floors > 0  # floored: no wait, no move below the boundary's floor
        if free[1]:
            cost_row = np.where((g.v_grid < floors[1] - 1e-9)[:, None], np.inf, cost_row)
        cost_row = self._sail_transition(cost_row, row, sailing)
        c0, d0, dt0, b0 = self.first.as_profile(i0, cost_row, row)
        base = self._cost_blocked if blocked else self._cost
        P = t.stage_cost.shape[0]
        if free.any():  # a copy of the profiles per floor, without the moves below it
            copies = self._cost_blocked_floored if blocked else self._cost_floored
            base = np.concatenate([base, *copies])
            fl, lv = floors[2:N + 1], np.asarray(self.standing.levels_mps)
            level = np.where(fl > 0, 1 + np.argmin(np.abs(fl[:, None] - lv[None, :]), axis=1), 0).astype(np.int32)
            rest_prof = rest_prof + P * level
            dsoc_all, dt_all, bsg_all = (np.concatenate([a] * (1 + len(copies)))
                                         for a in (t.stage_dsoc, t.stage_dt, t.stage_bsg_nm))
        else:
            dsoc_all, dt_all, bsg_all = t.stage_dsoc, t.stage_dt, t.stage_bsg_nm
        stage_cost_all = np.concatenate([base, c0])
        stage_dsoc, stage_dt = np.concatenate([dsoc_all, d0]), np.concatenate([dt_all, dt0])
        stage_bsg = np.concatenate([bsg_all, b0])
        profile = np.concatenate([[base.shape[0]], rest_prof]).astype(np.int32)
        vmax_all = rg.v_max_index(g, served=served_stops)
        vmax = np.array([vmax_all[k] if k >= 0 else nv - 1 for k in glob], dtype=np.int32)
        vmax[0] = max(vmax[0], i0)
        t0_abs = now_s + t_off
        wst, wen = self.windows.horizon(signals, glob, bpos, N, t0_abs)
        shift = None
        if aligned:
            arrivals = fastest_arrivals(stage_cost_all, stage_dt, profile, vmax, i0, int(g.offset_min),
                                        lt.terminal_cost(int(glob[-1])))
            if arrivals is not None:
                shift = grid_shifts(arrivals, ms.dt_grid_s)
                stage_cost_all, stage_dsoc, stage_dt, stage_bsg = per_stage(
                    profile, stage_cost_all, stage_dsoc, stage_dt, stage_bsg)
                stage_dt = shifted_stage_dt(stage_dt, shift)
                profile = np.arange(N, dtype=np.int32)
                wst, wen = shifted_windows(wst, shift), shifted_windows(wen, shift)
        wen_exact = None
        if ms.compensate_time_rounding and shift is None and np.isfinite(wen).any():
            wen_exact = wen
            wen = self.windows.rounding_compensated(wen, bpos, max(v_mps, 1.0))
        soc0 = float(np.clip(soc, g.soc_grid[0], g.soc_grid[-1]))
        # waiting: nowhere free, and not at the start when the ego stands where nothing explains it
        wait = np.full(N + 1, (self._wait_blocked if blocked else self.wait_cost) + self._wait_price(int(glob[-1]), soc0))
        # a green line the ego reaches in its green explains no stand there, also where the
        # launch and stop margins leave its speed free (``StandingRules.free_boundaries``)
        wait[free | on_green] = np.inf
        if floor and v0 == 0.0 and self.standing.free_start(
                x_m, now_s, signals, lead, served_stops, lead_at=None if lead is None else (lt_abs - now_s, lp)):
            wait[0] = np.inf

        prob = ShortTermProblem(
            v_grid=g.v_grid, soc_grid=g.soc_grid, t_grid=t_grid, offset_min=int(g.offset_min),
            stage_cost=stage_cost_all, stage_dsoc=stage_dsoc, stage_dt=stage_dt, stage_profile=profile,
            v_max_index=vmax, terminal_cost=lt.terminal_cost(int(glob[-1])),
            boundary_position_m=bpos, window_start=wst, window_end=wen,
            wait_cost=wait, wait_dsoc=0.0, time_shift_s=shift,
            **lead_kw)
        return BuiltProblem(problem=prob, stage_bsg_nm=stage_bsg,
                            k_global=glob, t_offset_s=t_off, t0_abs_s=t0_abs, i0=i0, soc0=soc0,
                            blocked=blocked, lead_time_s=lt_abs, lead_position_m=lp,
                            exact_window_end=wen_exact, floored=bool(free.any() or np.isinf(wait[0])),
                            forecast_freed=freed, time_shift_s=shift,
                            options=BuildOptions(floor=floor, trust_forecast=trust_forecast, sailing=sailing))

    def _line_signals(self, signals: list[SignalInfo]) -> dict[int, SignalInfo]:
        """The signals in range by their set-back boundary (route index; the first signal
        when two share one; none off the grid)."""
        rg, out = self.lt.route_grid, {}
        for sig in signals:
            k = line_boundary(rg, sig, self.settings.stop_setback_m)
            if k is not None:
                out.setdefault(k, sig)
        return out

    def _closed_signal_at(self, k: int, t_s: float, line_sigs: dict[int, SignalInfo]) -> bool:
        """Route boundary ``k`` is the set-back boundary of a signal in range (``line_sigs``,
        ``_line_signals``) that is not green at absolute time ``t_s`` [s] (less the crossing end
        margin). (An unserved stop sign's boundary is not one: the plan through it is held at
        the line by the supervisor's ``stop_approach`` cap, which stops closer to the line.)"""
        sig = line_sigs.get(k) if k in self.lt.route_grid.signal_boundaries else None
        return sig is not None and not sig.green_at(t_s, self.mpc.green_end_margin_s)

    def _slack_priced(self, cost_row: np.ndarray, length_m: float, v0_mps: float) -> np.ndarray:
        """The first stage's row [nv, nu] with ``PlannerSettings.slack_cost`` added to every move
        beyond the true comfort bounds (within the widened ones): the slack is there so that an
        off-grid start has a plan, not as a cheaper way to brake; without the price the DP
        braked at up to 1.3 x the bound in the first stage whenever that was cheapest."""
        ps = self.settings
        v = self.lt.grids.v_grid
        acc = reach_accel(ps, self.lt.grids.dv, v0_mps, v, max(length_m, 1e-6))
        beyond = (acc > ps.accel_max_mps2 + 1e-9) | (-acc > ps.decel_max_mps2 + 1e-9)
        return np.where(beyond[:, None] & np.isfinite(cost_row), cost_row + self.mpc.slack_cost, cost_row)

    def _wait_price(self, k_end: int, soc: float) -> float:
        """Cost of the SoC one wait step draws (the auxiliary load at standstill), at the price
        J_LT puts on SoC at the horizon's end: the median over speeds of −∂J_LT/∂SoC around
        ``soc`` [cost units]. The wait then leaves SoC on its grid node. Why: the drain of one
        step is ~2 % of a SoC grid step, and moving it on the grid interpolates every wait step
        towards the node below; an infeasible node below (the SoC floor, or the band that the
        previous steps already lost) then makes the waiting node infeasible, so a plan could
        wait at most about one step per SoC node (~10 s on the default grid) and crawled
        towards a long red instead of standing at its line."""
        if self.wait_drain <= 0:
            return 0.0
        J = np.asarray(self.lt.terminal_cost(k_end), float)
        sg = self.lt.grids.soc_grid
        s = int(np.clip(np.searchsorted(sg, soc), 1, len(sg) - 2))
        with np.errstate(invalid="ignore"):
            d = (J[:, s - 1] - J[:, s + 1]) / float(sg[s + 1] - sg[s - 1])
        d = d[np.isfinite(d) & (d > 0)]
        return float(np.median(d)) * self.wait_drain if d.size else 0.0

    def _sail_transition(self, cost_row: np.ndarray, row, sailing: bool) -> np.ndarray:
        """The first stage knows the mode the ego is in, so it charges the restart as a
        transition: sailing now, every engine control pays a whole restart (leaving the sail);
        not sailing, the sail control pays a whole restart in place of its share (entering a
        sail commits to leaving it). Later stages charge the shares of the stage tables
        (``ProblemSettings.sail_restart_amortise_s``); the restart's SoC stays in the shares."""
        g = self.lt.grids
        if not g.sail or self.sail_restart_g <= 0:
            return cost_row
        su = g.sail_level
        out = np.array(cost_row, float)
        gam = self.settings.gamma
        if sailing:
            out[:, :su] += gam * self.sail_restart_g
        else:
            share = np.minimum(np.where(np.isfinite(row.dt_s), row.dt_s, 0.0)
                               / self.settings.sail_restart_amortise_s, 1.0)
            out[:, su] += gam * self.sail_restart_g * (1.0 - share)
        return out

    # ----------------------------------------------------------------- solving
    def solve(self, prob: ShortTermProblem, start: tuple[float, float, float] | None = None):
        """Backward sweep with the configured backend (the one call site of the kernels'
        short-term solve): the kernels' ``ShortTermSolution``. ``start = (v0_mps, soc0, t0_s)``
        with ``PlannerSettings.sweep == "reach"`` sweeps only the nodes reachable from it."""
        start = start if self.mpc.sweep == "reach" else None
        if self.mpc.backend == "numpy":
            from ecotai.kernels.reference import solve_shortterm as ref

            return ref(prob, dtype=np.float64 if self.mpc.precision == "f64" else np.float32, start=start)
        from ecotai.kernels import solve_shortterm
        from ecotai.kernels.backend import init_backend

        init_backend(self.mpc.backend, precision=self.mpc.precision)
        return solve_shortterm(prob, start=start)

    def plan(self, now_s: float, x_m: float, v_mps: float, soc: float,
             signals: list[SignalInfo], lead: LeadForecast | None,
             served_stops: tuple[int, ...] = (), sailing: bool = False,
             previous: Trajectory | None = None) -> PlanResult:
        """Build, solve and roll out (``sailing``: the ego sails now, see ``build``; ``previous``:
        the last plan's trajectory, whose green crossings are kept, ``SignalWindows.committed``)."""
        t0 = time.perf_counter()
        signals = [self.windows.into_yellow(s) for s in signals]
        signals = [self.windows.committed(s, x_m, v_mps, now_s, self._planned_crossing(previous, s))
                   for s in signals]
        built = self.build(now_s, x_m, v_mps, soc, signals, lead, served_stops, sailing=sailing)
        if built is PlanMode.END:
            return PlanResult(PlanMode.END)
        if built is PlanMode.KINEMATIC_STOP:
            return self.kinematic.plan(now_s, x_m, v_mps, soc, signals, lead, served_stops,
                                        time.perf_counter() - t0)
        t1 = time.perf_counter()
        built, sol, ro = self.solve_built(built)
        if not ro.feasible[-1] and built.forecast_freed:
            # the boundaries the lead's forecast freed left no plan (the ego would pass them at the
            # floor before the lead has gone): its reach exempts them again
            built = self.build(now_s, x_m, v_mps, soc, signals, lead, served_stops, sailing=sailing,
                               trust_forecast=False)
            built, sol, ro = self.solve_built(built)
        if not ro.feasible[-1] and built.floored:
            # the free-road floor left no plan: solve again without it
            built = self.build(now_s, x_m, v_mps, soc, signals, lead, served_stops, floor=False,
                               sailing=sailing)
            built, sol, ro = self.solve_built(built)
        if self.mpc.time_alignment == "retry" and built.time_shift_s is None and (
                not ro.feasible[-1] or gives_up_green(built.problem.window_start, built.true_window_end(),
                                                      ro.time_s + ro.wait_s, lambda: fastest_of(built))):
            # the integer grid rounded a green away (or every plan): the aligned frame keeps
            # the fastest drive exact; the cheaper true rollout is the plan
            b = self.build(now_s, x_m, v_mps, soc, signals, lead, served_stops, aligned=True,
                           **built.options.as_kwargs())
            if isinstance(b, BuiltProblem):
                b, s2, r2 = self.solve_built(b)
                if r2.feasible[-1] and (not ro.feasible[-1] or plan_cost(b.problem, r2) < plan_cost(built.problem, ro)):
                    built, sol, ro = b, s2, r2
        t2 = time.perf_counter()
        reason = None
        if not ro.feasible[-1] and self.kinematic.stands_behind(x_m, v_mps, lead):
            return self.kinematic.plan(now_s, x_m, v_mps, soc, signals, lead, served_stops,
                                        time.perf_counter() - t0)
        if not ro.feasible[-1] and lead is not None:
            # the forecast left no plan: plan against the lead standing where it is now
            b = self.build(now_s, x_m, v_mps, soc, signals, lead_standing_now(lead), served_stops,
                           floor=False, sailing=sailing)
            if isinstance(b, BuiltProblem):
                b, s2, r2 = self.solve_built(b)
                if r2.feasible[-1]:
                    built, sol, ro = b, s2, r2
                    reason = ("the lead's forecast left no plan: planned to stop behind the lead where it "
                              "is now")
            t2 = time.perf_counter()
        if not ro.feasible[-1]:
            return PlanResult(PlanMode.INFEASIBLE, solve_ms=(t2 - t1) * 1e3, build_ms=(t1 - t0) * 1e3,
                              reason=why_infeasible(self, now_s, x_m, v_mps, soc, signals, lead,
                                                     served_stops, sailing))
        return PlanResult(PlanMode.DP, self._trajectory(built, ro, now_s, x_m, v_mps, soc),
                          solve_ms=(t2 - t1) * 1e3, build_ms=(t1 - t0) * 1e3, cost=float(ro.cost),
                          waits=int(round(float(np.sum(ro.wait_s)) / self.mpc.dt_grid_s)),
                          lead_time_s=built.lead_time_s, lead_position_m=built.lead_position_m,
                          cost_to_go=self._cost_to_go(sol, built), reason=reason,
                          aligned=built.time_shift_s is not None)

    def _planned_crossing(self, previous: Trajectory | None, sig: SignalInfo) -> float | None:
        """When ``previous`` leaves ``sig``'s set-back line (one of its boundaries) [s]; None
        when it has no such boundary."""
        if previous is None:
            return None
        line = sig.position_m - self.settings.stop_setback_m
        pos = np.asarray(previous.position_m, float)
        k = int(np.argmin(np.abs(pos - line))) if pos.size else -1
        return float(previous.depart_s[k]) if k >= 0 and abs(pos[k] - line) < 0.5 else None

    def solve_built(self, built: BuiltProblem):
        """Sweep and roll out ``built`` from its start: (built, solution, rollout). With
        compensated green ends the rollout checks the true ones; when it finds no plan the
        problem is solved again with the true ends (and ``built`` returned without them)."""
        prob = built.exact_problem()
        start = (float(prob.v_grid[built.i0]), built.soc0, 0.0)
        sol = self.solve(built.problem, start)
        ro = rollout(prob, sol, *start)
        if not ro.feasible[-1] and built.exact_window_end is not None:
            # the compensated green ends led to a plan later than a true end: solve exactly
            compensated = built
            built = dataclasses.replace(built, problem=prob, exact_window_end=None)
            sol = self.solve(prob, start)
            ro = rollout(prob, sol, *start)
            if not ro.feasible[-1]:
                # the true ends lose the crossing to the sweep's rounding: part of the compensation
                for n in range(1, self.mpc.partial_compensation_tries + 1):
                    trial = compensated.partly_compensated(0.5 ** n)
                    sol_t = self.solve(trial.problem, start)
                    ro_t = rollout(prob, sol_t, *start)
                    if ro_t.feasible[-1]:
                        return trial, sol_t, ro_t
        return built, sol, ro

    def _trajectory(self, built: BuiltProblem, ro, now_s: float, x_m: float, v_mps: float,
                    soc: float) -> Trajectory:
        """The rolled-out plan in route positions and absolute times; the BSG torque each
        chosen control commands (the last entry repeats)."""
        prob = built.problem
        n = prob.n_stages
        prof = np.asarray(prob.stage_profile)
        tq = built.stage_bsg_nm[prof, ro.velocity_index[:n], ro.offset, ro.bsg_level]
        tq = np.append(tq, tq[-1])
        pos, speed, socs = prob.boundary_position_m, ro.speed_mps, ro.soc
        shift = 0.0 if built.time_shift_s is None else built.time_shift_s
        tt = ro.time_s + shift + built.t0_abs_s
        td = ro.time_s + ro.wait_s + shift + built.t0_abs_s
        if built.t_offset_s > 0:  # the ego is still short of boundary 0
            pos, tt, td = (np.concatenate([[a], b]) for a, b in ((x_m, pos), (now_s, tt), (now_s, td)))
            speed, socs, tq = (np.concatenate([[a], b]) for a, b in ((v_mps, speed), (soc, socs), (tq[0], tq)))
        return Trajectory(position_m=np.asarray(pos, float), time_s=tt, depart_s=td, speed_mps=speed,
                          soc=socs, bsg_torque_nm=tq)

    @staticmethod
    def _cost_to_go(sol, built: BuiltProblem) -> np.ndarray:
        J = np.asarray(sol.J)
        s_idx = int(np.argmin(np.abs(built.problem.soc_grid - built.soc0)))
        ctg = np.array(J[:, :, s_idx, 0], dtype=np.float32)
        ctg[~np.isfinite(ctg)] = np.nan
        return ctg
