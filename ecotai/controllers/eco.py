"""EcoController: long-term plan + receding-horizon (v, SoC, t) DP behind a predicted lead.

Per trip (``reset`` / first command): the full-route (v, SoC) DP gives J_LT.
Every call, one control step of :mod:`ecotai.control`: forecast the lead →
plan (the short-term DP, every control period) → track (plan → smooth target
and BSG torque) → supervise (named override rules: safe-gap and no-plan
fallbacks, stop-sign dwell and approach). Each fallback step is an
``OverrideEvent``, counted in ``fallbacks``; every override names its rule on
the ``Command``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from ecotai import spat
from ecotai.config import changed_fields, load_toml_dataclass, param
from ecotai.control.forecast import HISTORY_DT_S, Forecaster, SignalInfo
from ecotai.control.plan import PlanMode, PlanResult
from ecotai.control.planner import Planner
from ecotai.control.planner_settings import PlannerSettings
from ecotai.control.release import LeadRelease, ReleaseSettings
from ecotai.control.safety import GapParams, SafetyParams
from ecotai.control.supervisor import NO_PLAN, SAFE_GAP, Supervisor, SupervisorSettings
from ecotai.control.thresholds import Thresholds
from ecotai.control.tracker import Tracker, TrackerSettings
from ecotai.control.windows import drive_time_s
from ecotai.errors import ConfigError, EcotaiError
from ecotai.longterm import LongTermPlan, plan_longterm
from ecotai.problem import (
    ProblemSettings,
    is_sail,
    route_from_scenario,
    vehicle_bsg_limits_nm,
    vehicle_soc_bounds,
    vehicle_soc_value_g,
    vehicle_stage_model,
    vehicle_standstill_model,
)
from ecotai.scenario import MPH

PREDICTORS = ("cv", "ca", "gru", "oracle")


@dataclass(frozen=True)
class EcoSettings:
    """All settings of the eco controller, one group per stage."""

    problem: ProblemSettings = ProblemSettings(gamma=0.6, sail=True)
    """Grids, γ and comfort bounds (shared by the long- and short-term DP). The controller plans
    with the sail decision (``ProblemSettings.sail``: the car it drives sails, so its plan may
    glide engine-off where the coast-down fits) and at γ = 0.6, not the class default 0.8:
    with the sail control the plan slows into more glides, and the higher time weight
    keeps its travel time where it was without them (docs/vehicle.md, "The eco plan's sail
    decision", measures both settings on the suite and route19; ``[problem] gamma = 0.8`` and ``sail = false`` give the
    plan without the decision)."""
    planner: PlannerSettings = PlannerSettings()
    """Short-term horizon, time grid and margins."""
    tracker: TrackerSettings = TrackerSettings()
    """Plan → target speed and BSG torque."""
    supervisor: SupervisorSettings = SupervisorSettings()
    """Stop-sign rules."""
    thresholds: Thresholds = Thresholds()
    """Standing speeds and stop distances used by every stage."""
    release: ReleaseSettings = ReleaseSettings()
    """When a lead standing at a stop line is forecast to move off (forecast stage)."""
    gap: GapParams = GapParams()
    """Safe-gap rule to the lead (planner constraint and fallback)."""
    safety: SafetyParams = SafetyParams()
    """Fallback triggers and braking."""
    th_s: float = param(5.0, "s", low=0.1, high=60.0)
    """Predictor history length Th [s] (the shipped GRU-ED weights are [5, 10])."""
    tp_s: float = param(10.0, "s", low=0.1, high=60.0)
    """Predictor horizon Tp [s]; beyond it the last predicted speed is held. The plan looks
    ~16 s ahead, so a longer forecast is used by it."""

    def validate(self, source: str) -> None:
        self.problem.validate(source)


def load_eco_settings(path) -> EcoSettings:
    """``EcoSettings`` from a TOML file of overrides (``ecotai simulate/compare --settings``).

    Top-level keys are ``th_s``/``tp_s`` and one table per group (``[planner]``,
    ``[tracker]``, ...); a field left out keeps its default. Any unknown group or field,
    wrong type, bad choice or out-of-range value raises one ``ConfigError`` naming the
    file, ``group.field``, the value and the allowed range with its unit.
    """
    from pathlib import Path

    p = Path(path)
    if p.is_dir():
        raise ConfigError(str(p), "<file>", "is a directory, not a settings TOML file")
    return load_toml_dataclass(EcoSettings, p)


def settings_overrides(settings: EcoSettings) -> dict:
    """``group.field`` -> value of every setting that differs from the defaults (``{}``: none).

    What a run's summary and recording report, so a result can be traced to its settings.
    """
    return changed_fields(settings, EcoSettings())


def check_scenario(scenario, settings: EcoSettings) -> None:
    """Reject scenario settings no eco plan can satisfy, before simulating.

    A speed limit of 0 (or below the first velocity grid step), a signal whose greens during
    the trips are all shorter than the crossing margins, or one closed (red + yellow) for
    longer at a time during the trips than the planner's longest time grid can wait (``PlannerSettings.max_horizon_time_s`` less the time to drive the
    horizon at the signal's limit, the margins and ``time_slack_s``).
    """
    src = getattr(scenario, "source", "") or getattr(scenario, "name", "scenario")
    route = route_from_scenario(scenario)
    route.validate(src)
    for n, (_, _, lim, _) in enumerate(route.segments):
        if lim < settings.problem.dv_mps:
            dv = settings.problem.dv_mps
            raise EcotaiError(f"{src}: segments[{n}] speed limit {lim:g} m/s ({lim / MPH:.1f} mph) is below the "
                              f"planner's velocity step: no feasible plan (allowed: speed_limit_mps >= {dv:g} "
                              f"m/s, speed_limit_mph >= {dv / MPH:.2f} mph)")
    ms, ps = settings.planner, settings.problem
    horizon_m = ms.horizon_stages * ps.dd_m
    margins = ms.green_start_margin_s + ms.green_end_margin_s
    # the trips' time span: a closed phase that no trip can meet does not matter
    t0 = min(scenario.departures_s)
    t1 = max(scenario.departures_s) + getattr(scenario, "ego_depart_delay_s", 0.0) + scenario.max_trip_s
    for n, s in enumerate(scenario.signals):
        wins = spat.green_windows(s, t0, t1)
        if not wins:
            field = "phases" if s.phases else "offset_s"
            raise EcotaiError(f"{src}: signals[{n}] ({field}) shows the route no green during the trips "
                              f"({t0:g} to {t1:g} s: departures_s to max_trip_s after the last), so no plan "
                              f"can cross it (allowed: a green window within that span)")
        full = [b - a for a, b in wins if a > t0 and b < t1] or [b - a for a, b in wins]
        if max(full) - margins <= 0:
            what = f"green_s = {s.green_s:g} s" if s.green_s is not None else "its longest green phase"
            raise EcotaiError(f"{src}: signals[{n}] {what}: the green window can never "
                              f"be met with the crossing margins (allowed: > {margins:g} s)")
        # the planner's grid holds the closed phase + the horizon's drive time + slack (SignalWindows.time_span_s)
        v = route.speed_limit_at(s.position_m)
        drive = drive_time_s(horizon_m, v, ps.accel_max_mps2, ps.decel_max_mps2)
        allowed = ms.max_horizon_time_s - ms.time_slack_s - drive - margins
        ends = [t0] + [b for _, b in wins]
        starts = [a for a, _ in wins] + [t1]
        closed = max(a - e for e, a in zip(ends, starts, strict=True))
        if closed > allowed:
            raise EcotaiError(f"{src}: signals[{n}] is closed for {closed:g} s at a time during the trips "
                              f"(departures_s to max_trip_s after the last), longer than the planner's time "
                              f"grid can wait (allowed: <= {allowed:.0f} s with planner.max_horizon_time_s = "
                              f"{ms.max_horizon_time_s:g} s)")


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
        self._lead_truth: tuple[np.ndarray, np.ndarray] | None = None
        self.events = []
        self.solve_ms: list[float] = []
        self.aligned_plans = 0
        """Solves whose plan came from the aligned time grid (``PlannerSettings.time_alignment``)."""
        self.fallbacks = 0
        self.longterm_s = float("nan")

    @property
    def needs_lead_truth(self) -> bool:
        """The oracle predictor needs the lead's true future (``set_lead_truth``) before ``reset``."""
        return self.predictor == "oracle" and self._predictor_obj is None

    def set_lead_truth(self, time_s, speed_mps) -> None:
        """The lead's true speed over time [s, m/s], for the oracle (the simulation injects it)."""
        self._lead_truth = (np.asarray(time_s, float), np.asarray(speed_mps, float))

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
        if abs(period - st.planner.control_period_s) > 1e-9:
            st = dataclasses.replace(st, planner=dataclasses.replace(st.planner, control_period_s=period))
            self.settings = st
        check_scenario(scenario, st)
        self.scenario = scenario
        self.departure_index = departure_index
        self.route = route_from_scenario(scenario)
        if self._vehicle is None:
            from ecotai.vehicle.params import load_vehicle

            self._vehicle = load_vehicle()
        th, ps = st.thresholds, st.problem
        self.forecaster = Forecaster(self._predictor_obj or self._make_predictor(),
                                     int(round(st.th_s / HISTORY_DT_S)), int(round(st.tp_s / HISTORY_DT_S)),
                                     th.forecast_standing_lead_mps,
                                     self.route.signals_m, scenario.v2i_range_m, oracle=self.predictor == "oracle",
                                     green_pass_margin_s=st.planner.green_end_margin_s,
                                     release=LeadRelease(st.release, self.route.stop_signs_m,
                                                         self.route.speed_limit_at, st.gap.d0_m,
                                                         ps.decel_max_mps2, period, th.ego_standing_mps))
        self.supervisor = Supervisor(st.gap, st.safety, st.supervisor, th, self.route.stop_signs_m,
                                     getattr(scenario, "stop_zone_m", 5.0),
                                     getattr(scenario, "stop_speed_mps", 0.1), ps.decel_max_mps2,
                                     segments=self.route.segments)
        self.model = vehicle_stage_model(self._vehicle)
        """The vehicle's quasi-static stage model: the DP's tables and the tracker's coast-down."""
        self.tracker = Tracker(st.tracker, ps.accel_max_mps2, ps.decel_max_mps2, th.ego_standing_mps,
                               coast_end=self.model.sail_coast_end)
        self.result: PlanResult | None = None
        self.last_solve_t = -math.inf
        self.lt: LongTermPlan | None = None
        self.planner: Planner | None = None
        self.events = self.supervisor.events
        self.solve_ms = []
        self.aligned_plans = 0
        self.fallbacks = 0
        self.last_call_t = -math.inf
        # the period this controller is called at, learnt from the second call on; the first
        # call assumes the simulation step, so the first target of a launch cannot step up by a
        # whole control period's rate (a target step the PI driver follows at ~2 m/s^2)
        self.call_dt = HISTORY_DT_S

    def _make_predictor(self):
        from ecotai.predictor.base import make_predictor

        st = self.settings
        if self.predictor == "oracle":
            from ecotai.predictor.oracle import OraclePredictor

            if self._lead_truth is None:
                raise EcotaiError("--predictor oracle: the lead's true trajectory was not given "
                                  "(the simulation injects it with set_lead_truth before reset)")
            return OraclePredictor(*self._lead_truth, th_s=st.th_s, tp_s=st.tp_s)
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
        model = self.model
        lt = _LT_CACHE.get(key)
        if lt is None:
            lt = plan_longterm(self.route, model, st.problem, soc0, vehicle_soc_bounds(veh),
                               vehicle_bsg_limits_nm(veh), backend=st.planner.backend, solver=self._lt_solver(),
                               soc_value_g=vehicle_soc_value_g(veh, soc0))
            _LT_CACHE.clear()
            _LT_CACHE[key] = lt
        self.lt = lt
        self.planner = Planner(lt, model, vehicle_standstill_model(veh), st.problem, st.planner, st.gap,
                               st.thresholds)
        self.longterm_s = time.perf_counter() - t0

    def _lt_solver(self):
        if self.settings.planner.backend != "numpy":
            return None
        from ecotai.kernels.reference import solve_longterm

        return solve_longterm

    def observe(self, obs) -> None:
        """Record the lead features of an observation (call at 10 Hz for a true 10 Hz history)."""
        self.forecaster.observe(obs)

    def _served_boundaries(self) -> tuple[int, ...]:
        pos = self.lt.route_grid.boundary_position_m
        back = self.settings.problem.stop_setback_m
        return tuple(int(np.argmin(np.abs(pos - max(0.0, x - back)))) for x in self.supervisor.served)

    # ---------------------------------------------------------------- control
    def command(self, obs):
        """One control step: forecast → plan (when due) → track → supervise."""
        from ecotai.controllers.base import Command

        if math.isfinite(self.last_call_t) and obs.time_s > self.last_call_t:
            self.call_dt = obs.time_s - self.last_call_t  # the period this controller is called at
        self.last_call_t = obs.time_s
        hold = max(self.call_dt, HISTORY_DT_S)
        self.forecaster.observe(obs)
        self._ensure_plan(obs.soc)
        if self.supervisor.update_stops(obs):
            self.last_solve_t = -math.inf  # re-plan now that the stop is served
        breach = self.supervisor.gap_breach(obs)
        solve_ms = None
        due = obs.time_s - self.last_solve_t >= self.settings.planner.control_period_s - 1e-6
        if breach is None and (due or self.result is None or self.result.mode is PlanMode.END):
            solve_ms = self._plan(obs)
        r = self.result
        emergency = ((SAFE_GAP, breach) if breach is not None else
                     (NO_PLAN, r.reason) if r is not None and r.mode is PlanMode.INFEASIBLE else None)
        target, bsg = (0.0, None) if emergency else self.tracker.track(r, obs, hold, solve_ms is not None)
        sup = self.supervisor.supervise(obs, target, bsg, hold, emergency, solve_ms is not None)
        self.fallbacks = len(self.events)
        target = self.tracker.limit(sup.target_speed_mps, obs, hold, sup.emergency)
        plan_dict = self._plan_dict(r) if emergency is None and r is not None and r.drivable else None
        bsg = sup.bsg_torque_nm
        sail = is_sail(bsg)  # the plan sails this stage (ProblemSettings.sail)
        return Command(target_speed_mps=target, bsg_torque_nm=None if sail else bsg, sail=sail,
                       fallback=sup.emergency,
                       solve_ms=solve_ms, plan=plan_dict, override=sup.rule, override_reason=sup.reason)

    def _plan(self, obs) -> float:
        """Re-plan from this observation; returns the solve's wall time [ms]."""
        fc = self.forecaster.forecast(obs)
        sigs = [SignalInfo(s.position_m, tuple(tuple(w) for w in s.green_windows),
                           tuple(tuple(w) for w in s.legal_windows))
                for s in obs.signals if s.position_m > obs.position_m]
        t0 = time.perf_counter()
        prev = self.result.trajectory if self.result is not None and self.result.mode is PlanMode.DP else None
        self.result = self.planner.plan(obs.time_s, obs.position_m, obs.speed_mps, obs.soc, sigs, fc,
                                        self._served_boundaries(), sailing=self.tracker.sailing, previous=prev)
        ms = (time.perf_counter() - t0) * 1e3
        self.solve_ms.append(ms)
        self.aligned_plans += int(self.result.aligned)
        self.last_solve_t = obs.time_s
        return ms

    @staticmethod
    def _plan_dict(r: PlanResult) -> dict:
        p = r.trajectory
        d = {"position_m": p.position_m, "time_s": p.time_s, "speed_mps": p.speed_mps, "soc": p.soc}
        if r.lead_time_s is not None:
            d["lead_time_s"] = r.lead_time_s
            d["lead_position_m"] = r.lead_position_m
        if r.cost_to_go is not None:
            d["cost_to_go"] = r.cost_to_go
        return d

    # ---------------------------------------------------------------- results
    def stats(self) -> dict:
        """Solve-time statistics and fallback count of the trip."""
        a = np.asarray(self.solve_ms, float)
        return {
            "mpc_solve_ms_median": float(np.median(a)) if a.size else None,
            "mpc_solve_ms_p95": float(np.percentile(a, 95)) if a.size else None,
            "mpc_solves": int(a.size),
            "mpc_aligned_plans": self.aligned_plans,
            "control_period_s": self.settings.planner.control_period_s,
            "controller_fallbacks": self.fallbacks,
            "longterm_s": self.longterm_s,
        }
