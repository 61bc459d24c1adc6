"""EcoController: long-term plan + receding-horizon (v, SoC, t) DP behind a predicted lead.

Per trip (``reset`` / first command): the full-route (v, SoC) DP gives J_LT.
Every control period: the short-term DP over the next N_H stages with the
green windows of the signals in V2I range, stop signs not yet served, the gap
constraint to the lead's predicted position (predictor ``cv|ca|gru|oracle``)
and J_LT as terminal cost. Between solves the stored plan is followed (the
target speed is the plan's mean speed over ``target_window_s`` centred
``lookahead_s`` ahead, the BSG torque that of the stage being driven). The
safety layer takes over when the DP has no feasible plan or the measured gap
falls below a hard minimum; each fallback step is an event, counted in
``fallbacks``.

The lead feature history {speed, acceleration, distance to the lead's next
signal (500 m when none is known within V2I range)} is kept at 10 Hz.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from ecotai.config import param
from ecotai.errors import EcotaiError
from ecotai.longterm import LongTermPlan, plan_longterm
from ecotai.mpc import LeadForecast, MpcPlan, MpcSettings, ShortTermMpc, SignalInfo
from ecotai.problem import (
    ProblemSettings,
    route_from_scenario,
    vehicle_bsg_limits_nm,
    vehicle_soc_bounds,
    vehicle_stage_model,
    vehicle_standstill_model,
)
from ecotai.safety import FallbackEvent, GapParams, SafetyLayer, SafetyParams

HISTORY_DT_S = 0.1
NO_SIGNAL_DIST_M = 500.0
PREDICTORS = ("cv", "ca", "gru", "oracle")


@dataclass(frozen=True)
class EcoSettings:
    """All settings of the eco controller (grids, horizon, safety, prediction)."""

    problem: ProblemSettings = ProblemSettings()
    """Grids, γ and comfort bounds."""
    mpc: MpcSettings = MpcSettings()
    """Short-term horizon and grids."""
    gap: GapParams = GapParams()
    """Safe-gap rule to the lead."""
    safety: SafetyParams = SafetyParams()
    """Fallback triggers and braking."""
    th_s: float = param(5.0, "s", low=0.1, high=60.0)
    """Predictor history length Th [s]."""
    tp_s: float = param(10.0, "s", low=0.1, high=60.0)
    """Predictor horizon Tp [s]; beyond it the last predicted speed is held. 10 s (the [5, 10]
    GRU-ED): on route19 departures 0-4 eco + GRU-ED used 247.8 g against 249.5 g with
    Tp = 5 s at the same travel time (the plan looks ~16 s ahead)."""
    standing_lead_mps: float = param(0.5, "m/s", low=0.0, high=5.0)
    """A measured lead slower than this is forecast to stand still (cv/ca/gru; 0 = off): when a
    standing car starts is not in its history; the GRU-ED forecasts an average start-up (0 → ~2
    m/s in 10 s) which, held beyond Tp, reads as a lead creeping away and made the ego creep up
    and stop again (route19 0-4: 244.8 g with it vs 246.2 g without) [m/s]."""
    lookahead_s: float = param(0.5, "s", low=0.0, high=5.0)
    """The target is taken this far ahead in the plan (the centre of ``target_window_s``), at
    least one call period [s]."""
    target_window_s: float = param(4.0, "s", low=0.0, high=10.0)
    """The target is the plan's mean speed over a window this long centred ``lookahead_s``
    ahead (0 = the plan's speed there). The grid's smallest speed step (0.5 m/s over a 10 m
    stage: ≥ 0.75 m/s² at 15 m/s) makes a plan decelerate in steps — a fuelled cruise stage,
    a braking stage beyond the regen, a cruise stage; the window's mean is the gentle
    deceleration the steps approximate (fuel cut, regen). route19 0-4 eco + GRU-ED: 0 s
    243.1 g; with a 21-point sampled mean 2 s 240.7 g, 4 s 239.6 g, 6 s 242.8 g; 4 s with
    this exact mean 240.1 g; travel time within 1.2 s of each other [s]."""
    replan_blend_s: float = param(1.0, "s", low=0.0, high=10.0)
    """Bumpless re-plan: a new plan's target differs from the one the old plan would have given
    (its first-stage acceleration changed, times the lookahead); that step is faded out
    linearly over this time instead of being commanded at once (0 = off). Stepping it made
    the PI driver brake at 4 m/s² for 0.1 s after most re-plans, beyond the BSG's regen [s]."""
    stop_approach_m: float = param(10.0, "m", low=1.0, high=50.0)
    """Within this distance of an unserved stop line the speed is capped by a stopping profile [m]."""
    command_bsg: bool = param(True)
    """Send the plan's BSG torque to the plant (False: the baseline ECM splits the torque) [-]."""
    stop_dwell_s: float = param(1.0, "s", low=0.0, high=30.0)
    """Least standing time at a stop sign; after it the ego waits while the observation reports
    cross traffic at the junction (``Observation.stop_cross_traffic``; SUMO's drivers stand
    ``jmStopSignWait`` = 1 s by default) [s]."""
    stop_dwell_blind_s: float = param(5.0, "s", low=0.0, high=30.0)
    """Standing time at a stop sign when cross traffic is not observed (None): a 3 s dwell
    still met a cross car once on route19 [s]."""
    stop_target_m: float = param(1.5, "m", low=0.0, high=5.0)
    """The stopping profile ends this far before a stop sign's line [m]."""

    def validate(self, source: str) -> None:
        self.problem.validate(source)


def check_scenario(scenario, settings: EcoSettings) -> None:
    """Reject scenario settings no eco plan can satisfy, before simulating.

    A speed limit of 0 (or below the first velocity grid step), or a signal whose
    red + yellow (plus the crossing margins) is longer than the short-term time
    grid can hold — its green window can never be met within a horizon.
    """
    src = getattr(scenario, "source", "") or getattr(scenario, "name", "scenario")
    route = route_from_scenario(scenario)
    route.validate(src)
    for n, (_, _, lim, _) in enumerate(route.segments):
        if lim < settings.problem.dv_mps:
            raise EcotaiError(f"{src}: segments[{n}].speed_limit_mps = {lim:g} leaves no feasible plan "
                              f"(allowed: >= {settings.problem.dv_mps:g} m/s)")
    ms = settings.mpc
    for n, s in enumerate(scenario.signals):
        closed = s.cycle_s - s.green_s + ms.green_start_margin_s + ms.green_end_margin_s
        usable = s.green_s - ms.green_start_margin_s - ms.green_end_margin_s
        if usable <= 0:
            raise EcotaiError(f"{src}: signals[{n}].green_s = {s.green_s:g} s: the green window can never "
                              f"be met with the crossing margins (allowed: > "
                              f"{ms.green_start_margin_s + ms.green_end_margin_s:g} s)")
        if closed >= ms.horizon_time_s - 10.0:
            raise EcotaiError(f"{src}: signals[{n}] is closed for {closed:g} s per cycle, longer than the "
                              f"MPC time grid can wait (allowed: < mpc.horizon_time_s - 10 = "
                              f"{ms.horizon_time_s - 10:g} s)")


_LT_CACHE: dict = {}


class EcoController:
    """The eco-driving MPC as a ``Controller`` (see ``ecotai.controllers.base``)."""

    name = "eco"
    uses_sumo_driver = False

    def __init__(self, predictor: str = "gru", settings: EcoSettings | None = None, vehicle=None,
                 predictor_obj=None, solve_period_s: float | None = None):
        if predictor not in PREDICTORS:
            raise EcotaiError(f"--predictor: {predictor!r} is not a predictor (allowed: one of "
                              f"{', '.join(PREDICTORS)})")
        self.predictor = predictor
        self.settings = settings or EcoSettings()
        #: MPC re-solve period [s]; None = the scenario's control period. The controller may be
        #: called more often (e.g. every 0.1 s step): between solves it follows the stored plan.
        self.solve_period_s = solve_period_s
        self._vehicle = vehicle
        self._predictor_obj = predictor_obj
        self.events: list[FallbackEvent] = []
        self.solve_ms: list[float] = []
        self.fallbacks = 0
        self.longterm_s = float("nan")

    @property
    def insert_gap_m(self) -> float:
        """Smallest gap to the lead at which SUMO may insert the ego [m]: above d0 and the
        safety layer's hard minimum, so the trip does not start in a fallback."""
        st = self.settings
        return max(st.gap.d0_m, st.safety.hard_min_gap_m) + 0.5

    # ------------------------------------------------------------------ setup
    def reset(self, scenario, departure_index: int) -> None:
        """Prepare a trip: validate the scenario, build the predictor, clear the state."""
        st = self.settings
        period = float(self.solve_period_s or scenario.control_period_s)
        if abs(period - st.mpc.control_period_s) > 1e-9:
            st = dataclasses.replace(st, mpc=dataclasses.replace(st.mpc, control_period_s=period))
            self.settings = st
        check_scenario(scenario, st)
        self.scenario = scenario
        self.departure_index = departure_index
        self.route = route_from_scenario(scenario)
        if self._vehicle is None:
            from ecotai.vehicle.params import load_vehicle

            self._vehicle = load_vehicle()
        self.safety = SafetyLayer(st.gap, st.safety)
        self.pred = self._predictor_obj or self._make_predictor(scenario, departure_index)
        self.n_hist = int(round(st.th_s / HISTORY_DT_S))
        self.history: list[tuple[float, float, float]] = []
        self.last_hist_t = -math.inf
        self._target_id: str | None = None  # the radar target's SUMO id (LeadObs.vehicle_id)
        self._target_changed = False
        self.served: set[float] = set()
        self.plan: MpcPlan | None = None
        self.last_solve_t = -math.inf
        self.lt: LongTermPlan | None = None
        self.mpc: ShortTermMpc | None = None
        self.events = []
        self.solve_ms = []
        self.fallbacks = 0
        self.in_fallback = False
        self.last_call_t = -math.inf
        self.call_dt = st.mpc.control_period_s
        self.last_target: float | None = None
        self.last_target_rate = 0.0
        self.blend_offset = 0.0
        self.blend_t = -math.inf
        self.hold_until = -math.inf
        self.stop_x = -math.inf

    def _make_predictor(self, scenario, departure_index: int):
        from ecotai.predictor.base import make_predictor

        st = self.settings
        if self.predictor == "oracle":
            from ecotai.predictor.oracle import OraclePredictor
            from ecotai.sim import lead_trajectory

            t, _, v = lead_trajectory(scenario, departure_index)
            return OraclePredictor(np.asarray(t), np.asarray(v), th_s=st.th_s, tp_s=st.tp_s)
        if self.predictor == "gru":
            import torch

            torch.set_num_threads(1)  # single predictions: more threads only spin-wait
        return make_predictor(self.predictor, th_s=st.th_s, tp_s=st.tp_s)

    def _ensure_plan(self, soc0: float) -> None:
        if self.lt is not None:
            return
        st, veh = self.settings, self._vehicle
        key = (self.scenario.content_hash() if hasattr(self.scenario, "content_hash") else id(self.scenario),
               round(soc0, 4), st.problem, id(veh))
        t0 = time.perf_counter()
        model = vehicle_stage_model(veh)
        lt = _LT_CACHE.get(key)
        if lt is None:
            lt = plan_longterm(self.route, model, st.problem, soc0, vehicle_soc_bounds(veh),
                               vehicle_bsg_limits_nm(veh), backend=st.mpc.backend, solver=self._lt_solver())
            _LT_CACHE.clear()
            _LT_CACHE[key] = lt
        self.lt = lt
        self.mpc = ShortTermMpc(lt, model, vehicle_standstill_model(veh), st.problem, st.mpc, st.gap)
        self.longterm_s = time.perf_counter() - t0

    def _lt_solver(self):
        if self.settings.mpc.backend != "numpy":
            return None
        from ecotai.kernels.reference import solve_longterm

        return solve_longterm

    # ---------------------------------------------------------------- history
    def _lead_signal_dist(self, obs) -> float:
        """The lead's distance to its next signal stop line, as in the training data: from the
        map, when within V2I range of the *lead*, else NO_SIGNAL_DIST_M [m]. (The ego's own V2I
        list would miss a signal the lead is near but the ego is not.)"""
        if obs.lead is None:
            return NO_SIGNAL_DIST_M
        xl = obs.position_m + obs.lead.gap_m
        ahead = [x - xl for x in self.route.signals_m if x > xl]
        return float(min(ahead)) if ahead and min(ahead) <= self.scenario.v2i_range_m else NO_SIGNAL_DIST_M

    def observe(self, obs) -> None:
        """Record the lead features of an observation (call at 10 Hz for a true 10 Hz history)."""
        self._update_history(obs)

    def _update_history(self, obs) -> None:
        """Append the lead features at 10 Hz; samples missed between sparser observations
        (a 1 s control period) are filled by linear interpolation between the two observations."""
        if obs.lead is None:
            row = (math.nan, math.nan, NO_SIGNAL_DIST_M)
        else:
            row = (float(obs.lead.speed_mps), float(obs.lead.accel_mps2), self._lead_signal_dist(obs))
            vid = getattr(obs.lead, "vehicle_id", None)
            if vid is not None and self._target_id is not None and vid != self._target_id:
                self.history.clear()  # another car: a new history (constant velocity until Th is filled)
                self._target_changed = True
            self._target_id = vid
        dt = obs.time_s - self.last_hist_t
        if dt < HISTORY_DT_S - 1e-6:
            return
        steps = 1 if not self.history else int(round(dt / HISTORY_DT_S))
        steps = max(1, min(steps, self.n_hist))
        prev = self.history[-1] if self.history else row
        for k in range(1, steps + 1):
            w = k / steps
            self.history.append(tuple(p + w * (r - p) if math.isfinite(p) and math.isfinite(r) else r
                                      for p, r in zip(prev, row, strict=True)))
        del self.history[:-self.n_hist]
        self.last_hist_t = obs.time_s

    def _forecast(self, obs) -> LeadForecast | None:
        if obs.lead is None:
            return None
        if self.predictor == "oracle":
            pred = self.pred.predict_at(obs.time_s)
        else:
            h = np.array(self.history, dtype=float).reshape(-1, 3)
            new_target = self._target_changed and 0 < len(h) < self.n_hist
            if len(h) >= self.n_hist:
                self._target_changed = False
            if len(h) < self.n_hist and not new_target:
                pad = np.repeat(h[:1], self.n_hist - len(h), axis=0)
                h = np.vstack([pad, h])
            if new_target:  # another car: constant velocity until its own Th of history is filled
                pred = np.full(int(round(self.settings.tp_s / HISTORY_DT_S)), max(float(obs.lead.speed_mps), 0.0))
            else:
                pred = np.asarray(self.pred.predict(h), float)
            if obs.lead.speed_mps < self.settings.standing_lead_mps:
                # a standing lead: when it starts is not in its own history (the GRU-ED predicts
                # the average start-up, which held beyond Tp reads as a lead creeping away)
                pred = np.zeros_like(pred)
        return LeadForecast(position_m=obs.position_m + obs.lead.gap_m, speed_mps=obs.lead.speed_mps,
                            pred_speed_mps=pred, pred_dt_s=HISTORY_DT_S)

    # ---------------------------------------------------------------- control
    def _pending_stop(self, obs) -> float | None:
        """The next stop line ahead not yet served (from the route: the observation reports the
        one after as soon as the ego has stopped, before the ego has crossed it)."""
        ahead = [x for x in self.route.stop_signs_m
                 if x > obs.position_m - 0.5 and not any(abs(x - s) < 0.5 for s in self.served)]
        return min(ahead) if ahead else None

    def _served_boundaries(self) -> tuple[int, ...]:
        pos = self.lt.route_grid.boundary_position_m
        back = self.settings.problem.stop_setback_m
        return tuple(int(np.argmin(np.abs(pos - max(0.0, x - back)))) for x in self.served)

    def command(self, obs):
        from ecotai.controllers.base import Command

        st = self.settings
        # the period at which this controller is called (the sim's control period, or 0.1 s)
        if math.isfinite(self.last_call_t) and obs.time_s > self.last_call_t:
            self.call_dt = obs.time_s - self.last_call_t
        self.last_call_t = obs.time_s
        hold = max(self.call_dt, HISTORY_DT_S)
        self._update_history(obs)
        self._ensure_plan(obs.soc)
        zone = getattr(self.scenario, "stop_zone_m", 5.0)
        stopped_v = getattr(self.scenario, "stop_speed_mps", 0.1)
        pend = self._pending_stop(obs)
        if pend is not None and obs.speed_mps <= stopped_v and 0 <= pend - obs.position_m <= zone:
            self.served.add(pend)
            pend = None
            self.last_solve_t = -math.inf  # re-plan now that the stop is served
            blind = obs.stop_cross_traffic is None
            self.hold_until = obs.time_s + (st.stop_dwell_blind_s if blind else st.stop_dwell_s)
            self.stop_x = obs.position_m
        # stop signs already behind the ego are served by definition
        for s in self.route.stop_signs_m:
            if s < obs.position_m - 1.0:
                self.served.add(s)
        reason = None
        if self.safety.gap_too_small(obs):
            reason = f"gap {obs.lead.gap_m:.1f} m below the hard minimum {st.safety.hard_min_gap_m:g} m"
        solve_ms = None
        due = obs.time_s - self.last_solve_t >= st.mpc.control_period_s - 1e-6
        if reason is None and (due or self.plan is None or not self.plan.feasible):
            if due or self.plan is None:
                fc = self._forecast(obs)
                sigs = [SignalInfo(s.position_m, tuple(tuple(w) for w in s.green_windows))
                        for s in obs.signals if s.position_m > obs.position_m]
                t0 = time.perf_counter()
                self.plan = self.mpc.plan(obs.time_s, obs.position_m, obs.speed_mps, obs.soc, sigs, fc,
                                          self._served_boundaries())
                solve_ms = (time.perf_counter() - t0) * 1e3
                self.solve_ms.append(solve_ms)
                self.last_solve_t = obs.time_s
        if reason is None and self.plan is not None and not self.plan.feasible:
            reason = "no feasible plan"
        plan_dict = None
        if reason is not None:
            ev = self.safety.fallback(obs, reason, hold, pend)
            if not self.in_fallback or solve_ms is not None:
                self.events.append(ev)
            self.in_fallback = True
            self.fallbacks = len(self.events)
            target, bsg, fb = ev.target_speed_mps, None, True
        else:
            self.in_fallback = False
            fb = False
            if self.plan is None:  # at the route's end: hold the speed
                target, bsg = min(obs.speed_mps, obs.speed_limit_mps), None
            else:
                tc = obs.time_s + max(st.lookahead_s, hold)
                w = 0.5 * st.target_window_s
                target = self.plan.mean_speed(tc - w, tc + w) if w > 0 else self.plan.speed_at(tc)
                target = self._bumpless(obs.time_s, target, solve_ms is not None, hold)
                bsg = self.plan.bsg_at(obs.time_s) if st.command_bsg else None
                if target < st.mpc.stopped_mps and obs.speed_mps < st.mpc.stopped_mps:
                    bsg = None  # standing: leave start-stop to the ECM
                plan_dict = self._plan_dict(self.plan)
        if pend is not None:
            # stopping profile to the stop sign, as the speed wanted one call period ahead
            d = pend - obs.position_m - st.stop_target_m
            if d < st.stop_approach_m:
                b = st.problem.decel_max_mps2
                target = min(target, max(0.0, math.sqrt(2 * b * max(d, 0.0)) - b * hold))
        if (obs.stop_cross_traffic and obs.position_m < self.stop_x + 0.5
                and obs.time_s >= self.hold_until - 1e-9):
            self.hold_until = obs.time_s + hold  # still standing at the line: yield to cross traffic
        if obs.time_s < self.hold_until - 1e-9 and not fb:
            target, bsg = 0.0, None  # dwell at the stop sign
        if not fb:
            # rate-limit the target between calls (a re-plan must not step the driver's feed-forward)
            prev = self.last_target if self.last_target is not None else obs.speed_mps
            up = st.problem.accel_max_mps2 * st.mpc.first_stage_slack * hold
            down = st.problem.decel_max_mps2 * 2.0 * hold
            target = min(max(target, prev - down), max(prev, obs.speed_mps) + up)
        target = float(max(target, 0.0))
        if self.last_target is not None:
            self.last_target_rate = (target - self.last_target) / hold
        self.last_target = target
        return Command(target_speed_mps=target, bsg_torque_nm=bsg, fallback=fb,
                       solve_ms=solve_ms, plan=plan_dict)

    def _bumpless(self, t: float, target: float, replanned: bool, hold: float) -> float:
        """The plan's target plus a fading offset that keeps the target continuous across a
        re-plan: at a re-plan the offset is the old target extrapolated by its rate minus the
        new plan's target; it decays linearly to 0 over ``replan_blend_s``, in equal steps from
        the re-plan's own call on [m/s]."""
        tau = self.settings.replan_blend_s
        if tau <= 0 or self.last_target is None:
            return target
        if replanned:
            expected = self.last_target + self.last_target_rate * hold
            self.blend_offset = expected - target
            self.blend_t = t - hold  # this call already takes the first of the fade's steps
        w = 1.0 - (t - self.blend_t) / tau
        if w <= 0:
            self.blend_offset = 0.0
            return target
        return target + self.blend_offset * w

    def _plan_dict(self, p: MpcPlan) -> dict:
        d = {"position_m": p.position_m, "time_s": p.time_s, "speed_mps": p.speed_mps, "soc": p.soc}
        if p.lead_time_s is not None:
            d["lead_time_s"] = p.lead_time_s
            d["lead_position_m"] = p.lead_position_m
        if p.cost_to_go is not None:
            d["cost_to_go"] = p.cost_to_go
        return d

    # ---------------------------------------------------------------- results
    def stats(self) -> dict:
        """Solve-time statistics and fallback count of the trip."""
        a = np.asarray(self.solve_ms, float)
        return {
            "mpc_solve_ms_median": float(np.median(a)) if a.size else None,
            "mpc_solve_ms_p95": float(np.percentile(a, 95)) if a.size else None,
            "mpc_solves": int(a.size),
            "control_period_s": self.settings.mpc.control_period_s,
            "controller_fallbacks": self.fallbacks,
            "longterm_s": self.longterm_s,
        }
