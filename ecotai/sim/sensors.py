"""The ego's sensors: own state, radar, V2I SPaT and the map's stop signs.

Pure functions of route positions and time (no libsumo here), plus
:func:`read_vehicle`, which reads one SUMO vehicle through a libsumo module
passed in by the caller.
"""

from __future__ import annotations

from dataclasses import dataclass

from ecotai import spat
from ecotai.controllers.base import LeadObs, Observation, SignalObs
from ecotai.scenario import Scenario
from ecotai.sim.network import RouteMap


@dataclass(frozen=True)
class VehicleState:
    """A SUMO vehicle seen from the route."""

    front_m: float
    """Route position of the front bumper [m]."""
    rear_m: float
    """Route position of the rear bumper [m]."""
    speed_mps: float
    """Speed [m/s]."""
    accel_mps2: float
    """Acceleration over the last step [m/s^2]."""
    vehicle_id: str | None = None
    """SUMO vehicle id."""


def read_vehicle(ls, rm: RouteMap, vid: str, length_m: float) -> VehicleState | None:
    """State of vehicle ``vid`` from SUMO, or None when it is not (or no longer) on the route."""
    try:
        lane = ls.vehicle.getLaneID(vid)
    except ls.TraCIException:
        return None
    front = rm.route_position(lane, ls.vehicle.getLanePosition(vid))
    if front is None:
        return None
    return VehicleState(front, front - length_m, ls.vehicle.getSpeed(vid), ls.vehicle.getAcceleration(vid), vid)


def radar_target(ls, rm: RouteMap, lanes: set[str], ego_id: str, ego_front_m: float) -> VehicleState | None:
    """The nearest vehicle ahead in the ego's lane: on the route's driving lanes ``lanes``, front bumper
    ahead of the ego's, smallest rear-bumper position (the radar's range is applied by :func:`radar`)."""
    best = None
    for vid in ls.vehicle.getIDList():
        if vid == ego_id:
            continue
        lane = ls.vehicle.getLaneID(vid)
        if lane not in lanes:
            continue
        front = rm.lane_offsets[lane] + ls.vehicle.getLanePosition(vid)
        if front < ego_front_m:
            continue
        rear = front - ls.vehicle.getLength(vid)
        if best is None or rear < best[1]:
            best = (vid, rear, front)
    if best is None:
        return None
    vid, rear, front = best
    return VehicleState(front, rear, ls.vehicle.getSpeed(vid), ls.vehicle.getAcceleration(vid), vid)


def radar(ego_front_m: float, lead: VehicleState | None, range_m: float) -> LeadObs | None:
    """Gap and lead speed when the lead is ahead within ``range_m`` (gap <= range)."""
    if lead is None:
        return None
    gap = lead.rear_m - ego_front_m
    if gap > range_m or lead.front_m < ego_front_m:
        return None
    return LeadObs(gap_m=gap, speed_mps=lead.speed_mps, accel_mps2=lead.accel_mps2, position_m=lead.rear_m,
                   vehicle_id=lead.vehicle_id)


def v2i(scen: Scenario, t_s: float, ego_front_m: float, stop_lines: dict[str, float] | None = None) -> tuple[SignalObs, ...]:
    """SPaT of every signal whose stop line is ahead within ``scen.v2i_range_m``, nearest first."""
    out = []
    for sig in scen.signals:
        pos = stop_lines.get(sig.id, sig.position_m) if stop_lines else sig.position_m
        d = pos - ego_front_m
        if 0.0 <= d <= scen.v2i_range_m:
            out.append(SignalObs(
                id=sig.id, position_m=pos, state=spat.signal_state(sig, t_s),
                time_to_switch_s=spat.time_to_switch(sig, t_s),
                green_windows=tuple(spat.green_windows(sig, t_s, t_s + scen.green_window_horizon_s)),
            ))
    return tuple(out)


def next_stop_sign(scen: Scenario, ego_front_m: float, satisfied: set[str]) -> float | None:
    """Route position of the next stop line ahead (or at the front bumper) not yet satisfied."""
    for s in scen.stop_signs:
        if s.position_m >= ego_front_m - 1e-6 and s.id not in satisfied:
            return s.position_m
    return None


#: A moving cross-street vehicle closer than this to a stop-sign junction is cross traffic [m].
CROSS_WATCH_M = 25.0
#: Slower than this a cross vehicle counts as standing at its own stop line [m/s].
CROSS_STANDING_MPS = 0.5


def cross_traffic(ls, junction_id: str, ego_id: str, watch_m: float = CROSS_WATCH_M) -> bool:
    """Whether a cross-street vehicle has the right of way at all-way stop ``junction_id``.

    True when a vehicle other than the ego is inside the junction, or on a cross approach
    (``<id>_sb_in``, ``<id>_nb_in``) within ``watch_m`` of it and either moving in, or standing
    at its line for longer than the ego has stood at its own (first come, first served).
    """
    ego_wait = ls.vehicle.getWaitingTime(ego_id)
    for edge in (f"{junction_id}_sb_in", f"{junction_id}_nb_in"):
        try:
            vids = ls.edge.getLastStepVehicleIDs(edge)
        except ls.TraCIException:
            continue
        for vid in vids:
            lane = ls.vehicle.getLaneID(vid)
            if ls.lane.getLength(lane) - ls.vehicle.getLanePosition(vid) > watch_m:
                continue
            if (ls.vehicle.getSpeed(vid) > CROSS_STANDING_MPS
                    or ls.vehicle.getWaitingTime(vid) > ego_wait):
                return True
    internal = f":{junction_id}_"
    return any(vid != ego_id and ls.vehicle.getRoadID(vid).startswith(internal)
               for vid in ls.vehicle.getIDList())


def stop_sign_near(scen: Scenario, ego_front_m: float):
    """The stop sign whose line is within the scenario's stop zone ahead of the front bumper
    (whether or not the ego has stopped there yet), else None."""
    for s in scen.stop_signs:
        if -0.5 <= s.position_m - ego_front_m <= scen.stop_zone_m:
            return s
    return None


def observe(scen: Scenario, t_s: float, *, position_m: float, speed_mps: float, accel_mps2: float, soc: float,
            lead: VehicleState | None, satisfied_stops: set[str], cross: bool | None = None) -> Observation:
    """The :class:`Observation` of one control step (``cross``: see ``Observation.stop_cross_traffic``)."""
    return Observation(
        time_s=t_s, position_m=position_m, speed_mps=speed_mps, accel_mps2=accel_mps2, soc=soc,
        lead=radar(position_m, lead, scen.radar_range_m),
        signals=v2i(scen, t_s, position_m),
        next_stop_sign_m=next_stop_sign(scen, position_m, satisfied_stops),
        speed_limit_mps=scen.speed_limit_at(position_m),
        grade=scen.grade_at(position_m),
        stop_cross_traffic=cross,
    )
