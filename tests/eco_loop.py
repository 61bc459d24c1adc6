"""A SUMO-free closed loop for testing the eco controller on short routes.

The ego is the real forward plant (``EgoVehicle``) driven by the controller's
commands at 10 Hz with a control period from the scenario; the lead is a
plain IDM driver in Python that stops for red/yellow lights and stop signs.
Signals use ``ecotai.spat``. It measures what the SUMO monitors measure (gap,
red-light crossings, stop-sign stops) so controller tests stay fast and need
no SUMO. Not used by the package.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ecotai.control.safety import GapParams, idm_accel
from ecotai.controllers.base import LeadObs, Observation, SignalObs
from ecotai.spat import green_windows, signal_state, time_to_switch


@dataclass
class LoopResult:
    time_s: list = field(default_factory=list)
    ego_x: list = field(default_factory=list)
    ego_v: list = field(default_factory=list)
    lead_x: list = field(default_factory=list)
    gap: list = field(default_factory=list)
    soc: list = field(default_factory=list)
    fuel_g: float = 0.0
    travel_time_s: float = math.nan
    red_violations: int = 0
    stop_violations: int = 0
    min_gap_m: float = math.inf
    fallbacks: int = 0


#: The lead driver's IDM parameters.
LEAD_IDM = GapParams(d0_m=2.5, time_gap_s=1.4, accel_mps2=1.6, decel_mps2=2.5)


def _idm(v, v_des, gap, v_obst, s0=2.5):
    return idm_accel(v, v_des, gap, v_obst, LEAD_IDM, s0, 4.0)


def run_loop(scenario, controller, vehicle, *, lead_start_m=30.0, lead=True, t_end_s=400.0,
             t0_s=0.0, lead_speed_factor=1.0, call_period_s=None, lead_stop_dwell_s=0.0) -> LoopResult:
    """Drive ``controller`` over ``scenario`` from position 0 (ego) / lead_start_m (lead).

    The controller is called every ``call_period_s`` (default: the scenario's control period);
    the lead stands ``lead_stop_dwell_s`` at each stop sign (0: it leaves once it has stopped).
    """
    from ecotai.vehicle.ego import EgoVehicle

    dt = 0.1
    ego = EgoVehicle(vehicle)
    st = ego.reset(0.0)
    controller.reset(scenario, 0)
    per = int(round((call_period_s or scenario.control_period_s) / dt))
    xl, vl, al = lead_start_m, 0.0, 0.0
    lead_stopped_at: set = set()
    lead_leaves_s: dict = {}
    ego_stopped_at: set = set()
    res = LoopResult()
    cmd = None
    t = t0_s
    n = 0
    L = scenario.length_m
    stops = [s.position_m for s in scenario.stop_signs]
    while t < t0_s + t_end_s:
        x, v = st.position_m, st.speed_mps
        gap = xl - x - vehicle_len(scenario) if lead else None
        if n % per == 0:
            sig_obs = []
            for s in scenario.signals:
                if 0 < s.position_m - x <= scenario.v2i_range_m:
                    sig_obs.append(SignalObs(s.id, s.position_m, signal_state(s, t), time_to_switch(s, t),
                                             tuple(green_windows(s, t, t + scenario.green_window_horizon_s)),
                                             tuple(green_windows(s, t, t + scenario.green_window_horizon_s,
                                                                 include_yellow=True))))
            nxt = [p for p in stops if p > x - 0.5 and p not in ego_stopped_at]
            lo = None
            if lead and gap is not None and gap <= scenario.radar_range_m:
                lo = LeadObs(gap_m=gap, speed_mps=vl, accel_mps2=al, position_m=xl - vehicle_len(scenario))
            obs = Observation(time_s=t, position_m=x, speed_mps=v, accel_mps2=st.accel_mps2, soc=st.soc,
                              lead=lo, signals=tuple(sig_obs), next_stop_sign_m=min(nxt) if nxt else None,
                              speed_limit_mps=scenario.speed_limit_at(x), grade=scenario.grade_at(x))
            cmd = controller.command(obs)
            res.fallbacks += int(cmd.fallback)
        # lead
        if lead:
            obst = []
            for s in scenario.signals:
                d = s.position_m - xl
                if 0 < d < 150 and signal_state(s, t) != "G" and vl * vl / (2 * max(d, 0.1)) < 3.0:
                    obst.append((d, 0.0))
            for p in stops:
                d = p - xl
                if 0 < d < 100 and p not in lead_stopped_at:
                    if vl < 0.1 and d < 4.0:
                        lead_leaves_s.setdefault(p, t + lead_stop_dwell_s)
                        if t >= lead_leaves_s[p]:
                            lead_stopped_at.add(p)
                    if p not in lead_stopped_at:
                        obst.append((d + 0.5, 0.0))  # the front stops ~0.5 m short of the line (s0 = 1 m)
            a_lead = _idm(vl, scenario.speed_limit_at(xl) * lead_speed_factor, None, 0.0)
            for d, vo in obst:
                a_lead = min(a_lead, _idm(vl, scenario.speed_limit_at(xl) * lead_speed_factor, d, vo, s0=1.0))
            a_lead = max(a_lead, -7.5)
            v_new = max(0.0, vl + a_lead * dt)
            xl += 0.5 * (vl + v_new) * dt
            al, vl = (v_new - vl) / dt, v_new
        # ego
        st = ego.step(cmd.target_speed_mps, dt, scenario.grade_at(x), cmd.bsg_torque_nm)
        x1 = st.position_m
        for s in scenario.signals:
            if x < s.position_m <= x1 and signal_state(s, t) == "R":
                res.red_violations += 1
        for p in stops:
            if p - scenario.stop_zone_m <= x1 <= p and st.speed_mps <= scenario.stop_speed_mps:
                ego_stopped_at.add(p)
            if x < p <= x1 and p not in ego_stopped_at:
                res.stop_violations += 1
                ego_stopped_at.add(p)
        t += dt
        n += 1
        if lead:
            g = xl - x1 - vehicle_len(scenario)
            res.min_gap_m = min(res.min_gap_m, g)
            res.gap.append(g)
        res.time_s.append(t)
        res.ego_x.append(x1)
        res.ego_v.append(st.speed_mps)
        res.lead_x.append(xl)
        res.soc.append(st.soc)
        if x1 >= L:
            res.travel_time_s = t - t0_s
            break
    res.fuel_g = st.fuel_g
    return res


def vehicle_len(scenario) -> float:
    return scenario.lead.driver.length_m


def as_arrays(res: LoopResult) -> dict:
    return {k: np.asarray(getattr(res, k)) for k in ("time_s", "ego_x", "ego_v", "lead_x", "gap", "soc")}
