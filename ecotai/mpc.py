"""Receding-horizon (v, SoC, t) DP: the short-term problem solved every control period.

At every control period (default 1 s) the MPC builds the short-term problem
over the next N_H spatial stages of the long-term route grid — green windows
of the signals in V2I range, stop signs not yet served, the gap constraint to
the predicted lead position, speed limits, J_LT at the horizon's end as the
terminal cost — sweeps it with the kernels and reads the plan.

Default sizes and why (2-core CPU shared with other work, real time = the
solve well inside the 1 s control period):

- N_H = 24 stages of Δd ≈ 10 m: ~240 m ahead, more than a comfortable stop
  from the top speed needs (20 m/s at 2 m/s² → 100 m) and most of the 300 m
  V2I range, so a red seen over V2I is inside the horizon within a few
  seconds; beyond it the long-term value J_LT carries the rest of the route.
  N_H = 30 (the whole V2I range) cost ~25 % more solve time for no fuel gain
  in our runs.
- t grid: 1 s steps over 100 s (101 points): the longest closed phase of
  route19 (red + yellow ≈ 52 s) plus the time to drive the horizon from
  standstill fits, so waiting at a red is always representable; 0.5 s steps
  doubled the solve time (median 180 ms) and, on route19 departures 0-4 with
  the CV predictor, drove 2 s faster for 1.2 % more fuel (251.1 g / 561.8 s
  against 248.3 g / 563.9 s). Time is interpolated linearly between grid
  points and a node next to an infeasible one is infeasible, so each stage
  upstream of a time limit (a green's end, the predicted lead) loses up to one
  grid step: plans far in the horizon are conservative by up to ~1 s per stage
  (they are re-solved every second). Over a whole-route horizon (691
  stages, 700 s grid, route19) the creep made the problem infeasible from
  the start; the long-term DP has no time state.
- v grid 0.5 m/s from 0 to the top speed limit (42 points), SoC 11 points,
  5 BSG levels, 27 velocity offsets: 25 × 42 × 11 × 101 ≈ 1.2 M states and
  135 controls each per solve (most cut by the comfort bounds).
  Measured on route19 (``ecotai compare``, two trips in parallel): median
  97–105 ms, p95 123–168 ms per trip; 0.3–0.65 s median when five other jobs
  loaded the machine — see ``ecotai simulate --json`` (mpc_solve_ms_median,
  mpc_solve_ms_p95) and the README.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from ecotai.config import param
from ecotai.kernels.problems import POLICY_WAIT, ShortTermProblem
from ecotai.longterm import LongTermPlan
from ecotai.mpc_rollout import rollout
from ecotai.mpc_stop import crept_to_closed_line, stop_point_m
from ecotai.problem import ProblemSettings, StageModel, StandstillModel, bsg_torques
from ecotai.safety import GapParams


@dataclass(frozen=True)
class MpcSettings:
    """Short-term horizon, grids and margins."""

    horizon_stages: int = param(24, "-", low=2, high=500)
    """N_H: spatial stages of the short-term problem [-]."""
    dt_grid_s: float = param(1.0, "s", low=0.05, high=5.0)
    """Time-grid step, also the waiting step at v = 0 [s]."""
    horizon_time_s: float = param(100.0, "s", low=5.0, high=600.0)
    """Span of the time grid; arrival later is infeasible [s]."""
    control_period_s: float = param(1.0, "s", low=0.1, high=10.0)
    """Re-solve period [s]."""
    min_first_stage_m: float = param(4.0, "m", low=0.5, high=20.0)
    """A first stage shorter than this is merged into the next boundary [m]."""
    first_stage_slack: float = param(1.3, "-", low=1.0, high=3.0)
    """Comfort bounds of the first stage are widened by this factor (off-grid start speed) [-]."""
    green_start_margin_s: float = param(0.5, "s", low=0.0, high=10.0)
    """Crossing no earlier than this after a green starts [s]."""
    green_end_margin_s: float = param(1.5, "s", low=0.0, high=10.0)
    """Crossing no later than this before a green ends [s]."""
    stopped_mps: float = param(0.3, "m/s", low=0.0, high=2.0)
    """Below this speed the ego counts as standing [m/s]."""
    radar_range_m: float = param(250.0, "m", low=10.0, high=1000.0)
    """Radar range [m]; the gap's upper bound when ``keep_lead_in_range``."""
    gap_margin_m: float = param(1.0, "m", low=0.0, high=20.0)
    """Planned gaps keep this much more than the safe-gap rule (tracking margin over d0) [m]."""
    blocked_time_weight: float = param(0.1, "-", low=0.0, high=1.0)
    """When a standing lead ends the horizon early, the time part of the stage cost is scaled by
    this: arriving sooner behind a standing car saves no trip time [-]."""
    stopped_lead_mps: float = param(2.0, "m/s", low=0.0, high=10.0)
    """A measured lead speed below this counts as standing (for ``blocked_time_weight``) [m/s]."""
    reach_slack_s: float = param(20.0, "s", low=0.0, high=300.0)
    """A predicted lead that stops ends the horizon behind where it is this long before the
    time grid's end, so the last boundary can be reached with time to spare (at the grid's
    very end the ego would have to shadow the creeping lead exactly) [s]."""
    keep_lead_in_range: bool = param(False)
    """Bound the planned gap by the radar range (off: a plan may stop at a red while the
    predicted lead drives on out of range)."""
    backend: str = param("cpu", choices=("auto", "cpu", "cuda", "vulkan", "metal", "numpy"))
    """Kernel backend ("numpy" = the NumPy reference sweep)."""
    precision: str = param("f32", choices=("f32", "f64"))
    """Kernel float precision."""
    sweep: str = param("reach", choices=("reach", "full"))
    """Short-term sweep: "reach" evaluates only the nodes reachable from the measured start
    (``ecotai.kernels.reach``; the same plan), "full" every node of the grid."""


@dataclass(frozen=True)
class SignalInfo:
    """A signal as the MPC sees it: stop-line position and absolute green windows."""

    position_m: float
    green_windows: tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class LeadForecast:
    """The lead car now and its predicted speed at now + dt, now + 2 dt, ..."""

    position_m: float
    """Rear-bumper route position now (ego position + measured gap) [m]."""
    speed_mps: float
    pred_speed_mps: np.ndarray
    pred_dt_s: float = 0.1


@dataclass
class MpcPlan:
    """One solve: the planned trajectory per horizon boundary and its first command."""

    feasible: bool
    position_m: np.ndarray
    time_s: np.ndarray
    """Absolute arrival time at each boundary [s]."""
    depart_s: np.ndarray
    """Absolute departure time from each boundary (after any wait at v = 0) [s]."""
    speed_mps: np.ndarray
    soc: np.ndarray
    bsg_torque_nm: np.ndarray
    """BSG torque of the stage leaving each boundary [N m] (last entry repeats)."""
    solve_ms: float
    build_ms: float
    cost: float
    waits: int = 0
    lead_time_s: np.ndarray | None = None
    lead_position_m: np.ndarray | None = None
    cost_to_go: np.ndarray | None = None
    """Cost-to-go slice J[boundary, velocity] at the start SoC and horizon time 0 (NaN where
    infeasible), for ``ecotai simulate --log-dp``."""

    def _knots(self) -> tuple[np.ndarray, np.ndarray]:
        """(time, speed) knots of the piecewise-linear speed profile: arrival and departure at
        every boundary (equal unless the plan waits there)."""
        return np.column_stack([self.time_s, self.depart_s]).reshape(-1), np.repeat(self.speed_mps, 2)

    def speed_at(self, t_abs_s: float) -> float:
        """Planned speed at absolute time t (linear in time within a stage: constant accel)."""
        tk, vk = self._knots()
        return float(np.interp(t_abs_s, tk, vk))

    def mean_speed(self, t0_abs_s: float, t1_abs_s: float) -> float:
        """Time mean of the planned speed over [t0, t1] (exact for the piecewise-linear
        profile; before the plan's start its first speed, after its end its last) [m/s]."""
        if not t1_abs_s > t0_abs_s:
            return self.speed_at(t0_abs_s)
        tk, vk = self._knots()
        ts = np.concatenate([[t0_abs_s], tk[(tk > t0_abs_s) & (tk < t1_abs_s)], [t1_abs_s]])
        vs = np.interp(ts, tk, vk)
        return float(np.sum(0.5 * (vs[1:] + vs[:-1]) * np.diff(ts)) / (t1_abs_s - t0_abs_s))

    def bsg_at(self, t_abs_s: float) -> float | None:
        """BSG torque of the stage being driven at absolute time t [N m]; None while the plan
        stands at a boundary (the ECM's start-stop keeps the engine off) or leaves the split
        to the ECM (NaN torque, e.g. a kinematic stop behind a standing lead)."""
        ka = int(np.searchsorted(self.time_s, t_abs_s, side="right") - 1)
        if 0 <= ka < len(self.depart_s) and t_abs_s < self.depart_s[ka] and self.speed_mps[ka] == 0:
            return None
        k = int(np.searchsorted(self.depart_s, t_abs_s, side="right") - 1)
        tq = float(self.bsg_torque_nm[min(max(k, 0), len(self.bsg_torque_nm) - 1)])
        return tq if math.isfinite(tq) else None


class ShortTermMpc:
    """Builds and solves the short-term problem on the long-term route grid."""

    def __init__(self, plan: LongTermPlan, model: StageModel, standstill: StandstillModel,
                 settings: ProblemSettings, mpc: MpcSettings, gap: GapParams):
        self.lt = plan
        self.model = model
        self.settings = settings
        self.mpc = mpc
        self.gap = gap
        g = plan.grids
        self.t_grid = np.arange(int(round(mpc.horizon_time_s / mpc.dt_grid_s)) + 1) * mpc.dt_grid_s
        fuel_w, dsoc_w = standstill(mpc.dt_grid_s)
        self.wait_cost = settings.gamma * fuel_w + (1 - settings.gamma) * mpc.dt_grid_s
        self.wait_dsoc = dsoc_w
        self._first_cache: dict = {}
        self.nu = len(g.bsg_levels_nm)
        self._first_settings = dataclasses.replace(
            settings, accel_max_mps2=settings.accel_max_mps2 * mpc.first_stage_slack,
            decel_max_mps2=settings.decel_max_mps2 * mpc.first_stage_slack)
        gm, wb = settings.gamma, mpc.blocked_time_weight
        t = plan.tables
        self._cost_blocked = np.where(np.isfinite(t.stage_cost),
                                      gm * t.stage_fuel_g + (1 - gm) * wb * t.stage_dt[..., None], np.inf)
        self._wait_blocked = gm * fuel_w + (1 - gm) * wb * mpc.dt_grid_s

    # ----------------------------------------------------------------- building
    def _first_stage_row(self, length_m: float, grade: float, v0: float):
        """Stage-table row of the first stage from the actual (off-grid) speed v0."""
        key = (round(length_m, 1), round(grade, 6), round(v0, 2))
        hit = self._first_cache.get(key)
        if hit is not None:
            return hit
        g = self.lt.grids
        v = g.v_grid
        # moves from v0 to every grid speed
        v1 = v[None, :, None]
        dd = np.full((1, 1, 1), key[0])
        gr = np.full((1, 1, 1), grade)
        v0a = np.full((1, 1, 1), max(v0, 0.0))
        fs = self._first_settings
        accel = (v1**2 - v0a**2) / (2 * dd)
        v1e = np.where((v0a < 1e-6) & (v1 == 0), 0.1, v1)
        u = bsg_torques(self.model, g, v0a[..., 0], v1e[..., 0], dd[..., 0], gr[..., 0])
        shape = np.broadcast_shapes(v1.shape, u.shape)
        fuel, dt, dsoc, feas = self.model(np.broadcast_to(v0a, shape), np.broadcast_to(v1e, shape),
                                          np.broadcast_to(dd, shape), np.broadcast_to(gr, shape),
                                          np.broadcast_to(u, shape))
        ok = (np.asarray(feas, bool) & (accel <= fs.accel_max_mps2 + 1e-9)
              & (accel >= -fs.decel_max_mps2 - 1e-9) & ~((v0a < 1e-6) & (v1 == 0)))
        ok &= np.isfinite(fuel) & np.isfinite(dsoc)
        gm = self.settings.gamma
        smooth = self.settings.accel_weight * accel**2 * np.where(np.isfinite(dt), dt, 0.0)
        cost = np.where(ok, gm * np.asarray(fuel) + (1 - gm) * np.asarray(dt) + smooth, np.inf)[0]
        dsoc = np.where(ok, dsoc, 0.0)[0]
        dt_kin = 2 * key[0] / np.maximum(v0a[0, 0, 0] + v, 1e-12)
        dt_kin = np.where((v0a[0, 0, 0] < 1e-6) & (v == 0), np.inf, dt_kin)
        tq = np.where(ok, np.broadcast_to(u, shape), 0.0)[0]
        out = (cost, dsoc, dt_kin, np.where(ok, fuel, np.inf)[0], tq)  # [nv_next, nu] / [nv_next]
        if len(self._first_cache) > 4096:
            self._first_cache.clear()
        self._first_cache[key] = out
        return out

    def build(self, now_s: float, x_m: float, v_mps: float, soc: float,
              signals: list[SignalInfo], lead: LeadForecast | None,
              served_stops: tuple[int, ...]) -> tuple[ShortTermProblem, dict] | str | None:
        """The short-term problem at (x, v, soc, now); None when the route end is reached,
        "blocked" when a stopped (predicted) lead leaves no stage to drive, or when the ego has
        crept past a closed signal's set-back boundary (``plan`` then stops kinematically).

        Returns (problem, meta) with meta = {k_global, t_offset_s, i0, soc0, ...}.
        """
        lt, g, ms = self.lt, self.lt.grids, self.mpc
        rg = lt.route_grid
        pos = rg.boundary_position_m
        Ng = len(pos) - 1
        k1 = int(np.searchsorted(pos, x_m + 1e-6, side="left"))
        if k1 > Ng:
            return None
        nv = len(g.v_grid)
        standing = v_mps < ms.stopped_mps
        if crept_to_closed_line(x_m, now_s, signals, self.settings.stop_setback_m, ms.green_end_margin_s):
            return "blocked"
        # snap to the boundary ahead when it is too close for a first stage
        if pos[k1] - x_m < ms.min_first_stage_m:
            t_off = 0.0 if standing else (pos[k1] - x_m) / max(v_mps, 0.1)
            if k1 == Ng:
                return None
            starts_at_boundary, k_first = True, k1
        else:
            t_off, starts_at_boundary, k_first = 0.0, False, k1
        v0 = 0.0 if standing else v_mps
        i0 = int(np.clip(round(v0 / g.dv), 0, nv - 1))
        kN = min(k_first + ms.horizon_stages - (0 if starts_at_boundary else 1), Ng)
        kN_nominal = kN
        # lead arrays from now (lead_t0_s = -t_off in horizon time)
        lead_kw: dict = {"has_lead": False}
        lt_abs = lp = None
        if lead is not None:
            span = t_off + self.t_grid[-1]
            n = int(math.ceil(span / lead.pred_dt_s)) + 1
            pred = np.clip(np.asarray(lead.pred_speed_mps, float), 0.0, None)
            if pred.size == 0 or not np.all(np.isfinite(pred)):
                pred = np.array([max(lead.speed_mps, 0.0)])
            vs = np.empty(n)
            vs[0] = max(lead.speed_mps, 0.0)
            m = min(n - 1, pred.size)
            vs[1:m + 1] = pred[:m]
            vs[m + 1:] = pred[-1]
            lp = lead.position_m + np.concatenate(
                [[0.0], np.cumsum(0.5 * (vs[1:] + vs[:-1]) * lead.pred_dt_s)])
            lt_abs = now_s + lead.pred_dt_s * np.arange(n)
            lead_kw = dict(has_lead=True, lead_t0_s=-t_off, lead_dt_s=lead.pred_dt_s,
                           lead_position_m=lp, lead_speed_mps=vs, d0_m=self.gap.d0_m + ms.gap_margin_m,
                           t_gap_s=self.gap.time_gap_s, a_max_mps2=self.gap.accel_mps2,
                           b_max_mps2=self.gap.decel_mps2,
                           gap_max_m=ms.radar_range_m if ms.keep_lead_in_range else math.inf)
        if lp is not None:
            # a predicted lead that stops blocks the route: the horizon ends where the
            # ego can still arrive within the time grid (behind the lead's final position)
            i_reach = max(0, int((span - ms.reach_slack_s) / lead.pred_dt_s))
            reach = lp[min(i_reach, len(lp) - 1)] - self.gap.d0_m - ms.gap_margin_m - 0.5
            k_reach = int(np.searchsorted(pos, reach, side="right") - 1)
            kN = min(kN, k_reach)
        if kN in served_stops and kN > k_first:
            kN -= 1  # J_LT at a stop line admits only v = 0; end the horizon before a served one
        if kN < k_first + (1 if starts_at_boundary else 0):
            return "blocked"
        gk = np.arange(k_first, kN + 1)  # global boundaries in the horizon (after the first)
        if starts_at_boundary:
            bpos = pos[gk]
            first_len = pos[k_first + 1] - pos[k_first]
            first_grade = rg.stage_grade[k_first]
            rest_prof = rg.stage_profile[k_first + 1:kN]
            glob = gk
        else:
            bpos = np.concatenate([[x_m], pos[gk]])
            first_len = pos[k1] - x_m
            first_grade = rg.stage_grade[k1 - 1]
            rest_prof = rg.stage_profile[k1:kN]
            glob = np.concatenate([[-1], gk])
        N = len(bpos) - 1
        cost_row, dsoc_row, dt_row, fuel_row, tq_row = self._first_stage_row(first_len, first_grade, v0)
        # the first stage is an extra profile P0 whose row i0 holds the moves from v0
        t = lt.tables
        P0 = t.stage_cost.shape[0]
        no, nu = g.no, self.nu
        j = i0 + g.offset_min + np.arange(no)
        jin = (j >= 0) & (j < nv)
        jc = np.clip(j, 0, nv - 1)
        c0 = np.full((1, nv, no, nu), np.inf)
        d0 = np.zeros((1, nv, no, nu))
        dt0 = np.full((1, nv, no), np.inf)
        # a standing lead ahead ends the horizon early (see MpcSettings.blocked_time_weight)
        blocked = kN < kN_nominal and lead is not None and lead.speed_mps < ms.stopped_lead_mps
        if blocked:
            gm, wb = self.settings.gamma, ms.blocked_time_weight
            cost_row = np.where(np.isfinite(cost_row),
                                gm * fuel_row + (1 - gm) * wb * np.where(np.isfinite(dt_row), dt_row, 0.0)[:, None],
                                np.inf)
        c0[0, i0] = np.where(jin[:, None], cost_row[jc], np.inf)
        d0[0, i0] = np.where(jin[:, None], dsoc_row[jc], 0.0)
        dt0[0, i0] = np.where(jin, dt_row[jc], np.inf)
        b0 = np.zeros((1, nv, no, nu))
        b0[0, i0] = np.where(jin[:, None], tq_row[jc], 0.0)
        stage_cost = np.concatenate([self._cost_blocked if blocked else t.stage_cost, c0])
        stage_dsoc = np.concatenate([t.stage_dsoc, d0])
        stage_dt = np.concatenate([t.stage_dt, dt0])
        profile = np.concatenate([[P0], rest_prof]).astype(np.int32)
        vmax_all = rg.v_max_index(g, served=served_stops)
        vmax = np.array([vmax_all[k] if k >= 0 else nv - 1 for k in glob], dtype=np.int32)
        vmax[0] = max(vmax[0], i0)
        # signal windows (horizon time = absolute time - (now + t_off))
        t0_abs = now_s + t_off
        wins: dict[int, list[tuple[float, float]]] = {}
        for sig in signals:
            kb = _boundary_of(rg, sig.position_m - self.settings.stop_setback_m)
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
        soc0 = float(np.clip(soc, g.soc_grid[0], g.soc_grid[-1]))
        prob = ShortTermProblem(
            v_grid=g.v_grid, soc_grid=g.soc_grid, t_grid=self.t_grid, offset_min=int(g.offset_min),
            stage_cost=stage_cost, stage_dsoc=stage_dsoc, stage_dt=stage_dt, stage_profile=profile,
            v_max_index=vmax, terminal_cost=lt.terminal_cost(int(glob[-1])),
            boundary_position_m=bpos, window_start=wst, window_end=wen,
            wait_cost=self._wait_blocked if blocked else self.wait_cost, wait_dsoc=self.wait_dsoc,
            **lead_kw)
        meta = dict(blocked=blocked, stage_bsg_nm=np.concatenate([t.stage_bsg_nm, b0]), k_global=glob, t_offset_s=t_off, t0_abs=t0_abs, i0=i0, soc0=soc0,
                    fuel_row=fuel_row, lead_time_s=lt_abs, lead_position_m=lp)
        return prob, meta


    def _stop_plan(self, now_s: float, x_m: float, v_mps: float, soc: float,
                   signals: list[SignalInfo], lead: LeadForecast | None, served_stops: tuple[int, ...],
                   build_s: float) -> MpcPlan:
        """The plan when a standing lead or a closed line just ahead blocks the horizon: stand
        still, or brake at a constant rate to stop ``d0 + gap_margin`` behind the lead or before
        the line (the spatial grid cannot place a stop between its boundaries). Infeasible when
        that needs more than the first stage's comfort deceleration (the safety layer brakes
        then). The BSG torque is left to the ECM (NaN: regenerative braking)."""
        ms, period = self.mpc, self.mpc.control_period_s
        if v_mps < ms.stopped_mps:
            pos, tt, speed, ok = np.array([x_m, x_m]), np.array([now_s, now_s + period]), np.zeros(2), True
        else:
            rg = self.lt.route_grid
            unserved = [float(rg.boundary_position_m[k]) for k in rg.stop_boundaries if k not in served_stops]
            stop = stop_point_m(x_m, v_mps, now_s, lead, signals, unserved,
                                 self.gap.d0_m + ms.gap_margin_m, self.settings.stop_setback_m)
            d = stop - x_m
            decel = v_mps * v_mps / (2 * d) if d > 0 else math.inf
            ok = decel <= self.settings.decel_max_mps2 * ms.first_stage_slack
            t_stop = 2 * d / v_mps if ok else period
            pos, tt = np.array([x_m, x_m + max(d, 0.0)]), np.array([now_s, now_s + t_stop])
            speed = np.array([v_mps, 0.0])
        return MpcPlan(feasible=bool(ok), position_m=pos, time_s=tt, depart_s=tt + np.array([0.0, period]),
                       speed_mps=speed, soc=np.array([soc, soc]), bsg_torque_nm=np.full(2, np.nan),
                       solve_ms=0.0, build_ms=build_s * 1e3, cost=float("nan"), waits=0)

    def _stands_behind(self, x_m: float, v_mps: float, lead: LeadForecast | None) -> bool:
        """Within one stage (plus d0 + margin) of the lead while the ego or the measured lead
        stands: if the DP then has no plan, the kinematic stop plan (stand one more period, or
        brake at a constant rate to d0 + margin behind the lead's present position) is one —
        safe whatever the lead does next. The grid snaps the ego onto a boundary ahead, which
        can lie inside the safe gap to a lead that waits at a red but is forecast to move (an
        oracle), so no plan starts there; on route19 departure 2 that was 19 of eco + oracle's
        20 fallback periods while standing, 5 more of the remaining periods while creeping."""
        ms = self.mpc
        if lead is None or (v_mps >= ms.stopped_mps and lead.speed_mps >= ms.stopped_lead_mps):
            return False
        near = self.gap.d0_m + ms.gap_margin_m + self.settings.dd_m + ms.min_first_stage_m
        return lead.position_m - x_m < near

    # ----------------------------------------------------------------- solving
    def solve_problem(self, prob: ShortTermProblem, start: tuple[float, float, float] | None = None):
        """Backward sweep with the configured backend: (J, solution). ``start = (v0_mps, soc0,
        t0_s)`` with ``MpcSettings.sweep == "reach"`` sweeps only the nodes reachable from it."""
        start = start if self.mpc.sweep == "reach" else None
        if self.mpc.backend == "numpy":
            from ecotai.kernels.reference import solve_shortterm as ref

            sol = ref(prob, dtype=np.float64 if self.mpc.precision == "f64" else np.float32, start=start)
        else:
            from ecotai.kernels import solve_shortterm
            from ecotai.kernels.backend import init_backend

            init_backend(self.mpc.backend, precision=self.mpc.precision)
            sol = solve_shortterm(prob, start=start)
        return np.asarray(sol.J), sol

    def plan(self, now_s: float, x_m: float, v_mps: float, soc: float,
             signals: list[SignalInfo], lead: LeadForecast | None,
             served_stops: tuple[int, ...] = ()) -> MpcPlan | None:
        """Build, solve and roll out; None at the route's end."""
        t0 = time.perf_counter()
        built = self.build(now_s, x_m, v_mps, soc, signals, lead, served_stops)
        if built is None:
            return None
        if isinstance(built, str):  # blocked by a stopped lead: stop behind it
            return self._stop_plan(now_s, x_m, v_mps, soc, signals, lead, served_stops,
                                   time.perf_counter() - t0)
        prob, meta = built
        t1 = time.perf_counter()
        J, _ = self.solve_problem(prob, (float(prob.v_grid[meta["i0"]]), meta["soc0"], 0.0))
        t2 = time.perf_counter()
        out = rollout(prob, J, meta["i0"], meta["soc0"], 0.0, meta["stage_bsg_nm"])
        if not out["feasible"] and self._stands_behind(x_m, v_mps, lead):
            return self._stop_plan(now_s, x_m, v_mps, soc, signals, lead, served_stops,
                                   time.perf_counter() - t0)
        s_idx = int(np.argmin(np.abs(prob.soc_grid - meta["soc0"])))
        ctg = np.array(J[:, :, s_idx, 0], dtype=np.float32)
        ctg[~np.isfinite(ctg)] = np.nan
        n = len(out["speed_mps"])
        pos = prob.boundary_position_m[:n]
        tt = out["time_s"] + meta["t0_abs"]
        td = out["depart_s"] + meta["t0_abs"]
        if meta["t_offset_s"] > 0:  # the ego is still short of boundary 0
            pos = np.concatenate([[x_m], pos])
            tt = np.concatenate([[now_s], tt])
            td = np.concatenate([[now_s], td])
            out["speed_mps"] = np.concatenate([[v_mps], out["speed_mps"]])
            out["soc"] = np.concatenate([[soc], out["soc"]])
            out["bsg_nm"] = np.concatenate([[out["bsg_nm"][0]], out["bsg_nm"]])
        return MpcPlan(feasible=out["feasible"], position_m=pos, time_s=tt, depart_s=td,
                       speed_mps=out["speed_mps"], soc=out["soc"], bsg_torque_nm=out["bsg_nm"],
                       solve_ms=(t2 - t1) * 1e3, build_ms=(t1 - t0) * 1e3, cost=out["cost"],
                       waits=out["waits"], lead_time_s=meta["lead_time_s"],
                       lead_position_m=meta["lead_position_m"], cost_to_go=ctg)


def _boundary_of(rg, x_m: float) -> int | None:
    """Global boundary index of an event position (exact insert), None if not on the grid."""
    pos = rg.boundary_position_m
    k = int(np.argmin(np.abs(pos - x_m)))
    return k if abs(pos[k] - x_m) < 0.5 else None


__all__ = ["MpcSettings", "ShortTermMpc", "SignalInfo", "LeadForecast", "MpcPlan", "POLICY_WAIT",
           "rollout"]
