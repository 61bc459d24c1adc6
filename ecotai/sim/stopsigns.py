"""The co-simulation's side of the all-way stops: one :class:`~ecotai.sim.allway.AllWayStop` at a
time, read from SUMO every step it is needed, and the cross cars it holds.

:class:`StopSignJunctions` keeps the arrival order of the all-way stop the ego is at (from its
arrival in the stop zone until it reaches the next stop), turns the cross cars that SUMO reports
into :class:`~ecotai.sim.allway.CrossCar` rows, and, for an ego driven from outside
(``hold_cross``), holds the cross cars that owe the ego its turn at their lines
(``traci.vehicle.setSpeed(id, 0)``) and releases them (``setSpeed(id, -1)``) as
:meth:`AllWayStop.yields <ecotai.sim.allway.AllWayStop.yields>` decides; each hold and release
is a ``cross_yield`` event. A SUMO-driven ego (the human baseline) is yielded to by SUMO
itself: nothing is held for it.
"""

from __future__ import annotations

from ecotai.scenario import Scenario
from ecotai.sim import sumo as S
from ecotai.sim.allway import AllWayStop, ConflictGeometry, RightOfWay, crossing_length_m
from ecotai.sim.monitors import Event
from ecotai.sim.network import RouteMap
from ecotai.sim.sensors import (
    CrossApproaches,
    cross_approaches,
    cross_cars,
    junction_conflict,
    stop_sign_near,
)


class StopSignJunctions:
    """Right of way at the scenario's all-way stops for one trip (see the module docstring)."""

    def __init__(self, scen: Scenario, rm: RouteMap, hold_cross: bool = False):
        self.scen, self.rm = scen, rm
        self.hold_cross = hold_cross
        """The ego is driven from outside (not by SUMO): hold the cross cars that owe it its turn."""
        self.current: AllWayStop | None = None
        """The all-way stop the ego is at or last was at."""
        self.line_m = 0.0
        """Route position of ``current``'s stop line [m]."""
        self.approaches = CrossApproaches((), frozenset())
        """``current``'s other approaches (read from the network once per junction)."""

    def _stop(self, ls, stop) -> AllWayStop:
        if self.current is None or self.current.junction_id != stop.id:  # the previous one is done with
            line = self.rm.stop_lines.get(stop.id, stop.position_m)
            ego_lane = next((ln for ln in self.rm.lane_offsets if ln.endswith(f"__{stop.id}_0")), "")
            geo = (junction_conflict(ls, ego_lane, (f"{stop.id}_sb_in_0", f"{stop.id}_nb_in_0"))
                   or ConflictGeometry(crossing_length_m(self.rm.lane_offsets, line)))
            self.line_m = line
            self.approaches = cross_approaches(ls, stop.id, self.rm.lane_offsets)
            self.current = AllWayStop(stop.id, geo, self.scen.ego_length_m, self.scen.stop_speed_mps,
                                      self.scen.stop_zone_m, cross_yields=self.hold_cross)
        return self.current

    def step(self, ls, t_s: float, x_m: float, v_mps: float) -> tuple[RightOfWay | None, list[Event]]:
        """The right-of-way judgement at the stop sign near the ego's front ``x_m`` [m] at ``v_mps``
        [m/s] (None: none near), and the cross cars held or released this step (``cross_yield``
        events)."""
        near = stop_sign_near(self.scen, x_m)
        cross = None
        if near is not None:
            aw = self._stop(ls, near)
            cars = cross_cars(ls, near.id, S.EGO_ID, self.rm.lane_offsets, aw.params.watch_m, self.approaches)
            cross = aw.update(t_s, self.line_m - x_m, v_mps, cars)
        events = []
        if self.current is not None:
            hold, release = self.current.yields(t_s, self.line_m - x_m, v_mps)
            for vid, speed, what in ([(v, 0.0, "held at its line: it owes the ego its turn") for v in hold]
                                     + [(v, -1.0, "released") for v in release]):
                try:
                    ls.vehicle.setSpeed(vid, speed)
                except ls.TraCIException:
                    continue  # it has left the network
                events.append(Event(t_s, x_m, "cross_yield", f"{vid} at {self.current.junction_id} {what}", vid))
        return cross, events
