"""The ego's sensors: own state, radar, V2I SPaT and the map's stop signs.

Pure functions of route positions and time (no libsumo here), plus
:func:`read_vehicle`, which reads one SUMO vehicle through a libsumo module
passed in by the caller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ecotai import spat
from ecotai.controllers.base import LeadObs, Observation, SignalObs
from ecotai.scenario import Scenario
from ecotai.sim.allway import ConflictGeometry, CrossCar, RightOfWay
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
                legal_windows=tuple(spat.green_windows(sig, t_s, t_s + scen.green_window_horizon_s,
                                                       include_yellow=True)),
            ))
    return tuple(out)


def next_stop_sign(scen: Scenario, ego_front_m: float, satisfied: set[str]) -> float | None:
    """Route position of the next stop line ahead (or at the front bumper) not yet satisfied."""
    for s in scen.stop_signs:
        if s.position_m >= ego_front_m - 1e-6 and s.id not in satisfied:
            return s.position_m
    return None


@dataclass(frozen=True)
class CrossApproaches:
    """The approaches of a stop-controlled junction other than the ego's, read once per junction."""

    edges: tuple[str, ...]
    """Incoming edges of the junction other than the ego's own approach."""
    major_lanes: frozenset[str]
    """Their lanes with a priority link through the junction (the major road of a
    ``priority_stop``: its cars do not stop)."""


def cross_approaches(ls, junction_id: str, own_lanes=()) -> CrossApproaches:
    """Every incoming edge of ``junction_id`` but the ego's own approach (any edge with a lane in
    ``own_lanes``, the ego's path) — the suite's ``<id>_sb_in`` / ``<id>_nb_in``, or any approach
    of an imported network — and which of their lanes have the major road (none when the
    junction is not in the network)."""
    own_edges = {ln.rsplit("_", 1)[0] for ln in own_lanes}
    try:
        edges = tuple(e for e in ls.junction.getIncomingEdges(junction_id)
                      if e not in own_edges and not e.startswith(":"))
    except ls.TraCIException:
        return CrossApproaches((), frozenset())
    lanes = [f"{e}_{k}" for e in edges for k in range(ls.edge.getLaneNumber(e))]
    return CrossApproaches(edges, frozenset(ln for ln in lanes if any(link[1] for link in ls.lane.getLinks(ln))))


def cross_cars(ls, junction_id: str, ego_id: str, own_lanes=(), watch_m: float = 150.0,
               approaches: CrossApproaches | None = None) -> tuple[CrossCar, ...]:
    """The other approaches' vehicles at stop-controlled junction ``junction_id``, for
    :class:`ecotai.sim.allway.AllWayStop`.

    Those on ``approaches`` (default: :func:`cross_approaches`, read now) within ``watch_m`` of
    their stop line (the end of the lane) [m], each marked ``stops`` unless it is on a major-road
    lane, and every vehicle but the ego inside the junction (on one of its internal lanes
    ``:<id>_…``) except on ``own_lanes`` (a lead car ahead there is the radar's, not cross
    traffic).
    """
    if approaches is None:
        approaches = cross_approaches(ls, junction_id, own_lanes)
    out = [CrossCar(vid, d, ls.vehicle.getSpeed(vid), stops=lane not in approaches.major_lanes)
           for vid, lane, d in approach_vehicles(ls, approaches.edges, watch_m)]
    out += [CrossCar(vid, 0.0, ls.vehicle.getSpeed(vid), in_junction=True)
            for vid, _ in junction_vehicles(ls, junction_id, ego_id, own_lanes)]
    return tuple(out)


def approach_vehicles(ls, edges, watch_m: float):
    """``(id, lane, distance to the lane's end [m])`` of the vehicles on ``edges`` whose front is
    within ``watch_m`` of the end of its lane (its stop line); edges not in the network are skipped."""
    for edge in edges:
        try:
            vids = ls.edge.getLastStepVehicleIDs(edge)
        except ls.TraCIException:
            continue
        for vid in vids:
            lane = ls.vehicle.getLaneID(vid)
            d = ls.lane.getLength(lane) - ls.vehicle.getLanePosition(vid)
            if d <= watch_m:
                yield vid, lane, d


def junction_vehicles(ls, junction_id: str, ego_id: str, own_lanes=()):
    """``(id, lane)`` of every vehicle but ``ego_id`` inside junction ``junction_id`` (on one of its
    internal lanes ``:<id>_…``) except on ``own_lanes`` (the ego's path: a car ahead there is the
    radar's)."""
    internal = f":{junction_id}_"
    for vid in ls.vehicle.getIDList():
        if vid == ego_id or not ls.vehicle.getRoadID(vid).startswith(internal):
            continue
        lane = ls.vehicle.getLaneID(vid)
        if lane not in own_lanes:
            yield vid, lane


def junction_conflict(ls, ego_lane: str, cross_lanes) -> ConflictGeometry | None:
    """Where the ego's approach lane ``ego_lane`` and the cross approaches ``cross_lanes`` meet, from
    the lanes' shapes and widths (straight crossings: each lane's last segment is taken as its
    direction through the junction); None when a lane is not in the network."""
    try:
        (ax, ay), (px, py) = ls.lane.getShape(ego_lane)[-2:]
        w_ego = ls.lane.getWidth(ego_lane)
        ends = [(ls.lane.getShape(c)[-2:], ls.lane.getWidth(c)) for c in cross_lanes]
    except ls.TraCIException:
        return None
    n = math.hypot(px - ax, py - ay)
    if n <= 0 or not ends:
        return None
    ux, uy = (px - ax) / n, (py - ay) / n  # the ego's direction; left normal (-uy, ux)
    clear, entry = 0.0, math.inf
    for ((bx, by), (qx, qy)), w in ends:
        along = (qx - px) * ux + (qy - py) * uy
        clear = max(clear, along + w / 2)
        side = -(qx - px) * uy + (qy - py) * ux  # the cross line's offset from the ego's lane centre
        m = math.hypot(qx - bx, qy - by)
        towards = -((qx - bx) * -uy + (qy - by) * ux) / m * math.copysign(1.0, side) if m > 0 else 0.0
        if towards > 1e-6:
            entry = min(entry, max(0.0, (abs(side) - w_ego / 2) / towards))
    return ConflictGeometry(clear, 0.0 if math.isinf(entry) else entry)


def stop_sign_near(scen: Scenario, ego_front_m: float):
    """The stop sign whose line is within the scenario's stop zone ahead of the front bumper
    (whether or not the ego has stopped there yet), else None."""
    for s in scen.stop_signs:
        if -0.5 <= s.position_m - ego_front_m <= scen.stop_zone_m:
            return s
    return None


def observe(scen: Scenario, t_s: float, *, position_m: float, speed_mps: float, accel_mps2: float, soc: float,
            lead: VehicleState | None, satisfied_stops: set[str], cross: RightOfWay | None = None,
            yield_at: tuple[float | None, str | None] = (None, None)) -> Observation:
    """The :class:`Observation` of one control step (``cross``: the all-way stop's judgement, None when
    not observed; see ``Observation.stop_cross_traffic``; ``yield_at``: the permissive-green
    judgement, ``ecotai.sim.permissive.PermissiveLinks.step``)."""
    return Observation(
        time_s=t_s, position_m=position_m, speed_mps=speed_mps, accel_mps2=accel_mps2, soc=soc,
        lead=radar(position_m, lead, scen.radar_range_m),
        signals=v2i(scen, t_s, position_m),
        next_stop_sign_m=next_stop_sign(scen, position_m, satisfied_stops),
        speed_limit_mps=scen.speed_limit_at(position_m),
        grade=scen.grade_at(position_m),
        stop_cross_traffic=None if cross is None else cross.cross,
        stop_cross_imminent=None if cross is None else cross.imminent,
        stop_cross_reason=None if cross is None else cross.reason,
        yield_line_m=yield_at[0],
        yield_reason=yield_at[1],
    )
