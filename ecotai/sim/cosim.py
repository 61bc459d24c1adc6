"""The co-simulation loop: SUMO (lead, lights, traffic) + the ego's plant + a controller.

One trip: the lead departs at ``scenario.departures_s[i]``, the ego
``ego_depart_delay_s`` later (as soon as SUMO has room to insert it). SUMO
steps at 0.1 s; the controller is asked every ``control_period_s``.

- Plant-driven controllers: the target speed (and BSG torque) drives
  ``EgoVehicle.step`` every step; the ego in SUMO (speed mode 32, no lane
  changes) is given the speed that moves it exactly as far as the plant did.
- SUMO-driven controllers (baseline, GLOSA): SUMO moves the ego; the plant
  tracks SUMO's speed every step for fuel and SoC.

The lead's driver noise comes from its own seeded stream and no vehicle draws
from SUMO's random streams, so the lead's motion is the same whatever the ego
does: :func:`lead_trajectory` (a run without the ego) is its true future.
Runs are deterministic for a scenario (seed) and departure. A run stops at
the route's end, at ``max_trip_s`` of simulated time or at ``wall_limit_s``
of wall time; a SUMO failure ends it with the recording closed and a
:class:`~ecotai.sim.sumo.SimulationError`.
"""

from __future__ import annotations

import math
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ecotai import spat
from ecotai.cycles import fuel_l_per_100km
from ecotai.drivers import human_driver
from ecotai.errors import EcotaiError
from ecotai.scenario import Scenario
from ecotai.sim import sumo as S
from ecotai.sim.hooks import RunLog
from ecotai.sim.monitors import Event, SafetyMonitor
from ecotai.sim.network import RouteMap, build_network
from ecotai.sim.permissive import PermissiveLinks
from ecotai.sim.sensors import VehicleState, observe, radar_target, read_vehicle
from ecotai.sim.stopsigns import StopSignJunctions

INSERT_TIMEOUT_S = 120.0
"""Longest wait for SUMO to insert the ego after its departure time [s]."""
TRACE_FIELDS = ("time_s", "ego_position_m", "ego_speed_mps", "ego_accel_mps2", "target_speed_mps",
                "lead_position_m", "lead_speed_mps", "gap_m", "soc", "fuel_g", "sumo_ego_position_m",
                "sumo_ego_speed_mps")


@dataclass
class SimResult:
    """Outcome of one trip: ``summary`` (JSON-ready), per-step ``trace`` arrays and safety ``events``."""

    summary: dict[str, Any]
    trace: dict[str, np.ndarray]
    events: list[Event] = field(default_factory=list)


def _state_char(c: str) -> str:
    return {"G": "G", "g": "G", "y": "Y", "Y": "Y", "u": "R"}.get(c, "R")


class _Trip:
    """State of one running trip (keeps ``run_simulation`` readable)."""

    def __init__(self, scen: Scenario, rm: RouteMap, departure_index: int):
        self.scen, self.rm, self.dep = scen, rm, departure_index
        self.t_dep = scen.departure_s(departure_index)
        self.lead_driver = human_driver(scen)
        self.lead_noise = S.driver_noise(self.lead_driver, scen, departure_index, 1)
        self.lead_in = False
        self.lead_gone = False
        self.keep_lanes = scen.network.net_file is not None and not scen.traffic.lane_changes
        self.radar_lanes = set(rm.driving_lanes or rm.lane_offsets)
        self.target_id: str | None = None
        self.stops = StopSignJunctions(scen, rm)
        """The all-way stops' right of way (``hold_cross`` set for an ego driven from outside)."""
        self.permissive: PermissiveLinks | None = None
        """Yielding on permissive greens, for an ego driven from outside (SUMO's drivers yield)."""

    def step_lead_noise(self, ls, present: set[str]) -> None:
        if S.LEAD_ID in present:
            if not self.lead_in and self.keep_lanes:
                ls.vehicle.setLaneChangeMode(S.LEAD_ID, 0)
            self.lead_in = True
            self.lead_noise.apply(ls, S.LEAD_ID, S.STEP_S)
        elif self.lead_in:
            self.lead_gone = True

    def lead_state(self, ls) -> VehicleState | None:
        if not self.lead_in or self.lead_gone:
            return None
        return read_vehicle(ls, self.rm, S.LEAD_ID, self.lead_driver.length_m)


def _horizon(scen: Scenario, t_dep: float) -> float:
    return t_dep + scen.ego_depart_delay_s + INSERT_TIMEOUT_S + scen.max_trip_s + 10.0


def _make_plant(vehicle):
    from ecotai.vehicle import EgoVehicle, load_vehicle

    if vehicle is None:
        vehicle = load_vehicle()
    return vehicle if isinstance(vehicle, EgoVehicle) else EgoVehicle(vehicle)


def run_simulation(scenario: Scenario, controller, departure_index: int = 0, recorder=None, progress: bool = False,
                   *, vehicle=None, wall_limit_s: float = 900.0, network: RouteMap | None = None) -> SimResult:
    """Run one closed-loop trip; see the module docstring.

    Args:
        scenario: the scenario (``ecotai.scenario.load_scenario``).
        controller: a ``Controller`` (``ecotai.controllers.make_controller``).
        departure_index: index into ``scenario.departures_s``.
        recorder: None, a path for a new ``.rrd``, an ``ecotai.record.Recorder`` or a ``SimLogger``.
        progress: show a progress bar (stderr).
        vehicle: ``VehicleParams`` or an ``EgoVehicle`` for the plant (default: the shipped vehicle).
        wall_limit_s: stop after this much wall-clock time [s].
        network: a prebuilt ``RouteMap`` (default: ``build_network(scenario)``).
    """
    rm = network or build_network(scenario)
    trip = _Trip(scenario, rm, departure_index)
    if getattr(controller, "needs_lead_truth", False):  # the oracle predictor's true future
        t_lead, _, v_lead = lead_trajectory(scenario, departure_index, network=rm)
        controller.set_lead_truth(t_lead, v_lead)
    controller.reset(scenario, departure_index)
    sumo_driven = bool(getattr(controller, "uses_sumo_driver", False))
    driver = getattr(controller, "sumo_driver", None) if sumo_driven else None
    if sumo_driven and driver is None:
        raise EcotaiError(f"controller {controller.name!r} uses the SUMO driver but gave no sumo_driver")
    trip.stops.hold_cross = not sumo_driven
    trip.permissive = None if sumo_driven else PermissiveLinks(rm, scenario.ego_length_m)
    plant = _make_plant(vehicle)
    ego_noise = (S.driver_noise(driver.driver, scenario, departure_index, 2)
                 if driver is not None and driver.speed_noise else None)
    log = RunLog.open(recorder)
    work = Path(tempfile.mkdtemp(prefix="ecotai-sumo-"))
    mon = SafetyMonitor(scenario, "ego", rm.stop_lines)
    lead_mon = SafetyMonitor(scenario, "lead", rm.stop_lines)
    tr: dict[str, list[float]] = {k: [] for k in TRACE_FIELDS}
    info: dict[str, Any] = {"status": "running", "fallbacks": 0, "solve_ms": [], "spat_mismatches": 0,
                            "max_sumo_drift_m": 0.0, "track_err2": 0.0, "n": 0,
                            "max_overspeed_mps": -math.inf, "overrides": [], "last_override": None}
    t_start_wall = time.monotonic()
    t_now = 0.0
    ego_start = None
    st0 = None
    st = None
    bar = None
    try:
        routes = work / "trip.rou.xml"
        S.write_routes(routes, scenario, rm, trip.t_dep, ego=driver if sumo_driven else "plant",
                       horizon_s=_horizon(scenario, trip.t_dep),
                       insert_gap_m=None if sumo_driven else getattr(controller, "insert_gap_m", None))
        log.start(scenario, controller, departure_index, rm)
        errors = S.sumo_error_types()
        with S.sumo_session(rm, routes, scenario, work) as ls:
            try:
                t_now, ego_state = _wait_for_ego(ls, trip, lead_mon)
                if not sumo_driven:
                    ls.vehicle.setSpeedMode(S.EGO_ID, S.SPEED_MODE_PLANT)
                    ls.vehicle.setLaneChangeMode(S.EGO_ID, 0)
                elif trip.keep_lanes:
                    ls.vehicle.setLaneChangeMode(S.EGO_ID, 0)
                st = st0 = plant.reset(speed_mps=0.0, position_m=ego_state.front_m)
                ego_start = t_now
                if progress:
                    from tqdm import tqdm

                    bar = tqdm(total=round(scenario.length_m), unit="m", desc=f"{controller.name} dep {departure_index}",
                               leave=False, mininterval=1.0)
                _loop(ls, trip, controller, plant, st0, ego_noise, sumo_driven, mon, lead_mon, log, tr, info,
                      t_now, t_start_wall, wall_limit_s, bar)
                t_now = info["t_end"]
                st = info["last_state"]
            except errors as exc:
                tail = S.sumo_log_tail(work)
                info["status"] = "sumo_error"
                msg = f"SUMO failed at t={ls.simulation.getTime() if _alive(ls) else t_now:.1f} s: {exc}"
                raise S.SimulationError(msg + (f" ({tail})" if tail else "")) from None
    except BaseException as exc:
        log.abort(exc)
        if isinstance(exc, S.SimulationError) and log.path is not None:
            exc.args = (f"{exc} - recording flushed to {log.path}",)
        raise
    finally:
        if bar is not None:
            bar.close()
        shutil.rmtree(work, ignore_errors=True)
    summary = _summary(scenario, controller, departure_index, trip, st0, st, ego_start, info, mon, lead_mon, tr,
                       plant.params)
    log.finish(summary, mon.events + lead_mon.events)
    return SimResult(summary=summary, trace={k: np.asarray(v, dtype=float) for k, v in tr.items()},
                     events=mon.events + lead_mon.events)


def _alive(ls) -> bool:
    try:
        return bool(ls.simulation.isLoaded())
    except Exception:  # noqa: BLE001 - libsumo in a failed state
        return False


def _wait_for_ego(ls, trip: _Trip, lead_mon: SafetyMonitor) -> tuple[float, VehicleState]:
    """Step until SUMO has inserted the ego; returns (time, ego state)."""
    limit = trip.t_dep + trip.scen.ego_depart_delay_s + INSERT_TIMEOUT_S
    prev_lead = None
    while True:
        t = ls.simulation.getTime()
        present = set(ls.vehicle.getIDList())
        if S.EGO_ID in present:
            ego = read_vehicle(ls, trip.rm, S.EGO_ID, trip.scen.ego_length_m)
            if ego is not None:
                return t, ego
        if t > limit:
            raise S.SimulationError(f"SUMO did not insert the ego by t={t:.1f} s (departure {trip.t_dep:.1f} s)")
        trip.step_lead_noise(ls, present)
        ls.simulationStep()
        lead = trip.lead_state(ls)
        if lead is not None:
            if prev_lead is not None:
                lead_mon.update(t, t + S.STEP_S, prev_lead.front_m, lead.front_m, lead.speed_mps)
            prev_lead = lead
        trip.prev_lead = lead


def _loop(ls, trip, controller, plant, st0, ego_noise, sumo_driven, mon, lead_mon, log, tr, info,
          t_now, t_wall0, wall_limit_s, bar) -> None:
    scen, rm = trip.scen, trip.rm
    dt = S.STEP_S
    n_ctrl = max(1, round(scen.control_period_s / dt))
    t_ego0 = t_now
    st = st0
    prev_front = st0.position_m
    prev_lead = getattr(trip, "prev_lead", None)
    lead = trip.lead_state(ls)
    target = radar_target(ls, rm, trip.radar_lanes, S.EGO_ID, st0.position_m)
    cmd = None
    obs = None
    sumo_prev = read_vehicle(ls, rm, S.EGO_ID, scen.ego_length_m)
    k = 0
    tls = [(sig, rm.tls_ids[sig.id], rm.tls_link_index[sig.id]) for sig in scen.signals]
    while True:
        if trip.stops.hold_cross or k % n_ctrl == 0:  # every step while cross cars may be held
            cross, held = trip.stops.step(ls, t_now, st.position_m, st.speed_mps)
            mon.events.extend(held)
            for e in held:
                log.event(e)
        if k % n_ctrl == 0:
            yield_at = ((None, None) if trip.permissive is None
                        else trip.permissive.step(ls, st.position_m, st.speed_mps))
            obs = observe(scen, t_now, position_m=st.position_m, speed_mps=st.speed_mps, accel_mps2=st.accel_mps2,
                          soc=st.soc, lead=target, satisfied_stops=mon.satisfied_stops, cross=cross,
                          yield_at=yield_at)
            w0 = time.perf_counter()
            cmd = controller.command(obs)
            if cmd.solve_ms is None:
                info["solve_ms"].append((time.perf_counter() - w0) * 1e3)
            else:
                info["solve_ms"].append(float(cmd.solve_ms))
            if cmd.fallback:
                info["fallbacks"] += 1
            rule = getattr(cmd, "override", None)
            if rule is not None and rule != info["last_override"]:
                log.override(t_now, st.position_m, rule, getattr(cmd, "override_reason", None))
            info["last_override"] = rule
            log.control_step(t_now, k, st, obs, cmd, scen, rm)
        present = set(ls.vehicle.getIDList())
        trip.step_lead_noise(ls, present)
        if sumo_driven:
            if ego_noise is not None and S.EGO_ID in present:
                ego_noise.apply(ls, S.EGO_ID, dt)
            ls.simulationStep()
        else:
            st = plant.step(cmd.target_speed_mps, dt, scen.grade_at(st.position_m), cmd.bsg_torque_nm,
                            sail=getattr(cmd, "sail", False))
            ls.vehicle.setSpeed(S.EGO_ID, _push_speed(st, sumo_prev, dt))
            ls.simulationStep()
        t_prev, t_now = t_now, ls.simulation.getTime()
        arrived = S.EGO_ID in ls.simulation.getArrivedIDList()
        ego_sumo = None if arrived else read_vehicle(ls, rm, S.EGO_ID, scen.ego_length_m)
        if sumo_driven:
            if ego_sumo is None and not arrived:
                raise S.SimulationError(f"the ego left the route at t={t_now:.1f} s")
            v_sumo = ego_sumo.speed_mps if ego_sumo else st.speed_mps
            st = plant.step(v_sumo, dt, scen.grade_at(st.position_m))
            info["track_err2"] += (st.speed_mps - v_sumo) ** 2
            front = ego_sumo.front_m if ego_sumo else max(rm.route_length_m, prev_front)
            speed = ego_sumo.speed_mps if ego_sumo else st.speed_mps
        else:
            front, speed = st.position_m, st.speed_mps
            sumo_prev = ego_sumo
            if ego_sumo is not None:
                info["max_sumo_drift_m"] = max(info["max_sumo_drift_m"], abs(ego_sumo.front_m - front))
        info["n"] += 1
        info["max_overspeed_mps"] = max(info["max_overspeed_mps"], speed - scen.speed_limit_at(min(front, scen.length_m)))
        lead = trip.lead_state(ls)
        target = radar_target(ls, rm, trip.radar_lanes, S.EGO_ID, front)
        contacts = [(c.collider, c.victim) for c in ls.simulation.getCollisions()]
        gap = None if target is None else target.rear_m - front
        new = mon.update(t_prev, t_now, prev_front, front, speed, gap, contacts)
        if target is not None and target.vehicle_id != trip.target_id:
            if trip.target_id is not None:
                ev = Event(t_now, front, "radar_target", f"radar target {trip.target_id} -> {target.vehicle_id} "
                           f"(gap {gap:.1f} m): a new predictor history", "ego")
                mon.events.append(ev)
                new.append(ev)
            trip.target_id = target.vehicle_id
        if lead is not None and prev_lead is not None:
            lead_mon.update(t_prev, t_now, prev_lead.front_m, lead.front_m, lead.speed_mps)
        for e in new:
            log.event(e)
        for sig, tid, idx in tls:
            if _state_char(ls.trafficlight.getRedYellowGreenState(tid)[idx]) != spat.signal_state(sig, t_prev):
                info["spat_mismatches"] += 1
        _append(tr, t_now, front, speed, st, cmd, target, gap, ego_sumo)
        info["overrides"].append(info["last_override"])
        if bar is not None and k % 10 == 0:
            bar.update(max(0, min(round(front), bar.total) - bar.n))
        prev_front, prev_lead = front, lead
        k += 1
        if arrived or front >= scen.length_m:
            info["status"] = "arrived"
            break
        if t_now - t_ego0 > scen.max_trip_s:
            info["status"] = "time_limit"
            break
        if time.monotonic() - t_wall0 > wall_limit_s:
            info["status"] = "wall_limit"
            break
        if not sumo_driven and ego_sumo is None:
            raise S.SimulationError(f"the ego vanished from SUMO at t={t_now:.1f} s ({front:.1f} m)")
    info["t_end"] = t_now
    info["last_state"] = st


def _push_speed(st, sumo_prev: VehicleState | None, dt: float) -> float:
    """Speed for SUMO's ego so that its ballistic step ends at the plant's position.

    SUMO moves (v_old + v_new) / 2 * dt per step, as the plant integrates, so
    this is the plant's speed; the correction only removes accumulated
    round-off and is limited to +-0.5 m/s.
    """
    v = st.speed_mps
    if sumo_prev is None:
        return max(0.0, v)
    want = 2.0 * (st.position_m - sumo_prev.front_m) / dt - sumo_prev.speed_mps
    return max(0.0, min(max(want, v - 0.5), v + 0.5))


def _append(tr, t, front, speed, st, cmd, lead, gap, ego_sumo) -> None:
    nan = math.nan
    tr["time_s"].append(t)
    tr["ego_position_m"].append(front)
    tr["ego_speed_mps"].append(speed)
    tr["ego_accel_mps2"].append(st.accel_mps2)
    tr["target_speed_mps"].append(cmd.target_speed_mps if cmd is not None else nan)
    tr["lead_position_m"].append(lead.rear_m if lead is not None else nan)
    tr["lead_speed_mps"].append(lead.speed_mps if lead is not None else nan)
    tr["gap_m"].append(gap if gap is not None else nan)
    tr["soc"].append(st.soc)
    tr["fuel_g"].append(st.fuel_g)
    tr["sumo_ego_position_m"].append(ego_sumo.front_m if ego_sumo is not None else nan)
    tr["sumo_ego_speed_mps"].append(ego_sumo.speed_mps if ego_sumo is not None else nan)


def _fin(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def _summary(scen, controller, dep, trip, st0, st, ego_start, info, mon, lead_mon, tr, params) -> dict[str, Any]:
    t_end = info.get("t_end", math.nan)
    solve = np.asarray(info["solve_ms"], dtype=float)
    dist = (st.position_m - st0.position_m) if st is not None and st0 is not None else 0.0
    if tr["ego_position_m"] and st0 is not None:
        dist = tr["ego_position_m"][-1] - st0.position_m
    fuel = (st.fuel_g - st0.fuel_g) if st is not None else math.nan
    travel = t_end - ego_start if ego_start is not None else math.nan
    return {
        "scenario": scen.name, "driver": scen.lead.human_model, "controller": controller.name, "predictor": getattr(controller, "predictor", None),
        "departure": dep, "depart_time_s": trip.t_dep, "ego_start_time_s": ego_start, "arrive_time_s": t_end,
        "status": info["status"], "completed": info["status"] == "arrived",
        "fuel_g": float(fuel), "travel_time_s": float(travel), "distance_m": float(dist),
        "fuel_l_per_100km": float(fuel_l_per_100km(params, fuel, dist)) if dist > 0 else None,
        "soc_start": float(st0.soc) if st0 else None, "soc_end": float(st.soc) if st else None,
        "speed_end_mps": float(st.speed_mps) if st else None,
        "collisions": mon.count("collision"), "red_light_violations": mon.count("red_light"),
        "stop_sign_violations": mon.count("stop_sign"), "yellow_entries": mon.yellow_entries,
        "min_gap_m": _fin(mon.min_gap_m), "min_time_headway_s": _fin(mon.min_time_headway_s),
        "fallbacks": info["fallbacks"], "control_steps": len(solve),
        "mean_solve_ms": float(solve.mean()) if len(solve) else None,
        "max_solve_ms": float(solve.max()) if len(solve) else None,
        "lead_red_light_violations": lead_mon.count("red_light"),
        "lead_stop_sign_violations": lead_mon.count("stop_sign"),
        "max_overspeed_mps": _fin(info["max_overspeed_mps"]),
        "spat_mismatches": info["spat_mismatches"], "max_sumo_drift_m": float(info["max_sumo_drift_m"]),
        "speed_tracking_rms_mps": float(math.sqrt(info["track_err2"] / info["n"])) if info["n"] else None,
        "engine_starts": int(getattr(st, "engine_starts", 0) - getattr(st0, "engine_starts", 0)) if st else 0,
        "sail_time_s": float(getattr(st, "sail_time_s", 0.0) - getattr(st0, "sail_time_s", 0.0)) if st else 0.0,
        "sail_events": int(getattr(st, "sail_events", 0) - getattr(st0, "sail_events", 0)) if st else 0,
        "seed": scen.seed,
        **_ride(scen, controller, tr, info).summary(),
    }


def _ride(scen, controller, tr, info):
    """Ride metrics of the trace (``ecotai.sim.ride_metrics``) with the controller's comfort bounds
    (``settings.problem``; the default ``ProblemSettings`` for the baseline and GLOSA)."""
    from ecotai.problem import ProblemSettings
    from ecotai.sim.ride_metrics import ride_metrics

    bounds = getattr(getattr(controller, "settings", None), "problem", None) or ProblemSettings()
    return ride_metrics(tr["time_s"], tr["ego_position_m"], tr["ego_speed_mps"], tr["ego_accel_mps2"], tr["gap_m"],
                        tr["lead_speed_mps"], signals=scen.signals, stop_signs=scen.stop_signs,
                        stop_zone_m=scen.stop_zone_m, stop_speed_mps=scen.stop_speed_mps,
                        comfort_accel_mps2=bounds.accel_max_mps2, comfort_decel_mps2=bounds.decel_max_mps2,
                        overrides=info["overrides"], dt_s=S.STEP_S)


_LEAD_CACHE: dict[tuple[str, int], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def lead_trajectory(scenario: Scenario, departure_index: int = 0, *, network: RouteMap | None = None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The lead's true motion for a departure: ``(time_s, position_m, speed_mps)``.

    Absolute simulation times every 0.1 s from the lead's insertion until it
    leaves the network (or ``max_trip_s`` after the ego's departure);
    ``position_m`` is the route position of its rear bumper (as in ``LeadObs``).
    It is the closed-loop lead of ``run_simulation`` for the same scenario and
    departure (the lead never reacts to the ego). Cached per process.
    """
    if not scenario.lead.enabled:
        raise EcotaiError(f"scenario {scenario.name!r} has no lead car")
    key = (scenario.content_hash(), departure_index)
    if key in _LEAD_CACHE:
        return tuple(a.copy() for a in _LEAD_CACHE[key])
    rm = network or build_network(scenario)
    trip = _Trip(scenario, rm, departure_index)
    work = Path(tempfile.mkdtemp(prefix="ecotai-lead-"))
    t_end = trip.t_dep + scenario.ego_depart_delay_s + scenario.max_trip_s
    ts, xs, vs = [], [], []
    try:
        routes = work / "lead.rou.xml"
        S.write_routes(routes, scenario, rm, trip.t_dep, ego=None, horizon_s=_horizon(scenario, trip.t_dep))
        errors = S.sumo_error_types()
        with S.sumo_session(rm, routes, scenario, work) as ls:
            try:
                while True:
                    trip.step_lead_noise(ls, set(ls.vehicle.getIDList()))
                    if trip.lead_gone:
                        break
                    ls.simulationStep()
                    t = ls.simulation.getTime()
                    lead = trip.lead_state(ls)
                    if lead is not None:
                        ts.append(t)
                        xs.append(lead.rear_m)
                        vs.append(lead.speed_mps)
                    if t > t_end:
                        break
            except errors as exc:
                raise S.SimulationError(f"SUMO failed while computing the lead trajectory: {exc}") from None
    finally:
        shutil.rmtree(work, ignore_errors=True)
    out = (np.asarray(ts), np.asarray(xs), np.asarray(vs))
    _LEAD_CACHE[key] = out
    return tuple(a.copy() for a in out)
