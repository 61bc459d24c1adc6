"""Right of way at an all-way stop, judged as a driver would: arrival order and gap acceptance.

Pure Python (no libsumo): :func:`ecotai.sim.sensors.cross_cars` reads the
cross-street vehicles into :class:`CrossCar` rows, and an :class:`AllWayStop`
per junction — owned by the co-simulation loop for as long as the ego is in
that stop's zone — keeps the arrival order and answers, every control step,
whether a cross car has the right of way (:class:`RightOfWay`).

Why our own bookkeeping: SUMO's ``getWaitingTime`` of the ego restarts each
time the ego rolls above 0.1 m/s, so comparing waiting times let every cross
car that arrived after the ego go first, and with a cross car every ~15 s the
ego waited forever (``suite/stop_signs_only``). SUMO's cross cars do not
yield to the ego (it runs under ``setSpeedMode`` for the external plant), so
the ego must also find a gap itself: a cross car still approaching counts
only if it could reach the junction before the ego has cleared it.

The rules, in order (the first that applies is the reason):

1. a cross car inside the junction blocks (always; *imminent*);
2. a cross car that is still approaching but can no longer stop at its line
   at ``cross_stop_decel_mps2`` is about to run into the junction, and so is
   one on the major road of a priority stop (``CrossCar.stops`` False): it
   blocks if it reaches the line at its speed before the ego has cleared
   (*imminent*);
3. a cross car that stopped at its line before the ego stopped at its own,
   or at the same step, goes first (first come, first served; a tie is the
   cross car's: with a tie counted neither first nor later, it was neither
   yielded to nor held, and the ego met it in the junction);
4. with ``cross_yields`` (the co-simulation makes the cross drivers keep
   the arrival order, :mod:`ecotai.sim.crossyield`) and the ego standing
   at its line: a cross car that stopped at its line after the ego, or that
   is still approaching and can stop there, yields to the ego (it owes the
   ego its turn); one of those that moves off its line anyway blocks
   (*imminent*, ``entering``);
5. otherwise gap acceptance for the others: a cross car that can stop at
   its line reaches the junction at the earliest after stopping there
   (constant deceleration) and standing ``cross_min_wait_s``, one that
   stopped there after the ego ``cross_min_wait_s`` after it stopped (it has
   no right of way, but nothing makes it yield); it blocks if that is
   before the ego has cleared.

Why the co-simulation enforces the order: SUMO's cross cars do not see the
ego's request at the junction (it is driven from outside, under
``setSpeedMode``), so they do not yield to it; with the gap rule alone, a
cross car every few seconds on each side kept the ego standing at its line
for minutes while every cross car that came after it went first. A human
cross driver at an all-way stop lets the car that stopped first go: the
co-simulation holds the cross cars that owe the ego its turn at their lines
(``AllWayStop.yields``) until the ego's rear has cleared the junction, or
until the ego has stood ``yield_patience_s`` with its turn; then they are
released and go first.

Times are absolute simulation seconds, distances metres along each car's own
road.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ecotai.config import param


@dataclass(frozen=True)
class AllWayParams:
    """Thresholds of the all-way-stop right-of-way test."""

    watch_m: float = param(150.0, "m", low=10.0, high=1000.0)
    """Cross cars closer than this to their stop line are read: farther than the fastest cross car
    travels in the ego's clearing time (11.2 m/s x ~7 s = 80 m on the suite's streets) [m]."""
    standing_mps: float = param(0.5, "m/s", low=0.0, high=3.0)
    """Slower than this a cross car counts as standing (SUMO's drivers crawl the last metre to the
    line at 0.2-0.9 m/s before they stand) [m/s]."""
    at_line_m: float = param(3.0, "m", low=0.0, high=20.0)
    """A cross car standing within this of its stop line has arrived there (its arrival time is the
    first step it was seen so) [m]."""
    clear_accel_mps2: float = param(1.2, "m/s^2", low=0.1, high=5.0)
    """The ego's acceleration from standstill for the clearing time: below the planner's comfort
    bound (``ProblemSettings.accel_max_mps2`` = 1.5) because the DP plan and the PI driver start
    more gently than that [m/s^2]."""
    clear_margin_s: float = param(1.5, "s", low=0.0, high=10.0)
    """Added to the ego's clearing time: a cross car must be this much later than the ego's rear
    leaves the junction (reaction and an error in the cross car's speed) [s]."""
    cross_stop_decel_mps2: float = param(3.0, "m/s^2", low=0.5, high=9.0)
    """A cross car that would need a harder deceleration than this to stop at its line is taken to
    run it (SUMO's passenger cars brake at 4.5 m/s^2 at most, and approach stop signs at
    1-1.5 m/s^2) [m/s^2]."""
    cross_min_wait_s: float = param(1.0, "s", low=0.0, high=10.0)
    """Least standing time of a cross car at its line before it can enter (SUMO's
    ``jmStopSignWait`` = 1 s) [s]."""
    yield_patience_s: float = param(8.0, "s", low=1.0, high=60.0)
    """With ``AllWayStop.cross_yields``: how long the cross drivers that owe the ego its turn wait for
    a standing ego that has it; then they go first (a driver whose turn it is and who does not
    take it within a few seconds is waved through or passed; no published value, a modelling
    choice that keeps the cross street from stalling behind an ego that waits for its lead) [s]."""
    cross_accel_mps2: float = param(2.5, "m/s^2", low=0.5, high=9.0)
    """A cross car's acceleration from its line into the ego's lane (the suite's cross drivers,
    ``ecotai.sim.sumo.CROSS_DRIVER``, accelerate at 2.0 m/s^2 at most) [m/s^2]."""


@dataclass(frozen=True)
class ConflictGeometry:
    """Where the ego's path and the cross lanes meet, from the network."""

    ego_clear_m: float
    """From the ego's stop line to the far edge of the farthest cross lane, along its path: its
    rear must be past this to be clear of the cross street [m]."""
    cross_entry_m: float = 0.0
    """From a cross car's stop line to the near edge of the ego's lane (the least over the cross
    approaches; 0 = at the line, the cautious value) [m]."""


@dataclass(frozen=True)
class CrossCar:
    """A cross-street vehicle near the junction."""

    vehicle_id: str
    """SUMO vehicle id."""
    to_line_m: float
    """Distance of its front bumper to its own stop line (0 inside the junction) [m]."""
    speed_mps: float
    """Speed [m/s]."""
    in_junction: bool = False
    """Its front is inside the junction (on an internal lane) [-]."""
    stops: bool = True
    """Its approach has a stop sign (every approach of an all-way stop; the minor ones of a
    priority stop). False: the major road of a priority stop, whose cars keep their speed through
    the junction, never take a place in the arrival order and are never held [-]."""


@dataclass(frozen=True)
class RightOfWay:
    """The right-of-way judgement of one control step."""

    cross: bool
    """A cross car has the right of way: the ego waits short of its line [-]."""
    imminent: bool = False
    """That car is inside the junction or about to run into it: even an ego that has already
    been granted the junction and moved off stops for it while short of its line [-]."""
    reason: str = "the cross street is clear"
    """Why, for the supervisor's override reason."""
    rule: str = "clear"
    """Which rule decided: ``inside``, ``running`` (cannot stop at its line), ``entering`` (moves off
    its line though it owes the ego its turn), ``first`` (stopped first), ``not_yielding`` (stopped
    after the ego, nothing makes it yield), ``gap`` (can reach the junction before the ego clears),
    ``clear`` (none: the ego may go)."""


def clear_time_s(distance_m: float, accel_mps2: float) -> float:
    """Time to cover ``distance_m`` from standstill at constant ``accel_mps2`` [s]."""
    return math.sqrt(2.0 * max(distance_m, 0.0) / accel_mps2)


def crossing_length_m(lane_offsets: dict[str, float], stop_line_m: float) -> float:
    """Length of the ego's path through the junction whose line is at ``stop_line_m``: from the line
    to the start of the first normal (non-internal) lane after it, from the route's lane offsets —
    the cautious ``ConflictGeometry.ego_clear_m`` where the cross lanes are not known [m]."""
    after = [off for lane, off in lane_offsets.items() if not lane.startswith(":") and off > stop_line_m + 1e-6]
    return (min(after) - stop_line_m) if after else 0.0


def cross_reach_s(car: CrossCar, p: AllWayParams, entry_m: float = 0.0) -> tuple[float, bool]:
    """(earliest time from now the car can be in the ego's lane ``entry_m`` past its line [s], whether
    it can still stop at its line): one that can stops there at constant deceleration, stands
    ``cross_min_wait_s`` and accelerates at ``cross_accel_mps2``; one that cannot keeps its speed."""
    v, d = car.speed_mps, max(car.to_line_m, 0.0)
    if v <= p.standing_mps:
        return math.inf, car.stops
    stops = car.stops and d > 0 and v * v / (2.0 * d) <= p.cross_stop_decel_mps2
    if not stops:
        return (d + entry_m) / v, False
    return 2.0 * d / v + p.cross_min_wait_s + clear_time_s(entry_m, p.cross_accel_mps2), True


@dataclass
class AllWayStop:
    """Arrival order and right of way at one all-way stop, seen by the ego.

    ``geometry``: where the ego's path meets the cross lanes;
    ``ego_length_m``: the ego's length [m]; ``stop_speed_mps``: the scenario's standing speed
    for a served stop [m/s]; ``stop_zone_m``: the scenario's stop zone before the line [m].
    """

    junction_id: str
    geometry: ConflictGeometry
    ego_length_m: float
    stop_speed_mps: float
    stop_zone_m: float
    params: AllWayParams = field(default_factory=AllWayParams)
    ego_arrival_s: float | None = None
    """When the ego came to a stop within the stop zone [s]."""
    arrivals_s: dict[str, float] = field(default_factory=dict)
    """Cross car id -> when it was first seen standing at its line [s]."""
    cross_yields: bool = False
    """The co-simulation holds the cross cars that owe the ego its turn (rule 4 of the module
    docstring, :meth:`yields`); False: nothing makes them yield (rule 5 only)."""
    held: set[str] = field(default_factory=set)
    """Cross cars the co-simulation holds at their lines now."""
    turn_since_s: float | None = None
    """Since when the standing ego has had its turn (the judgement ``clear``) [s]."""

    @property
    def turn_owed(self) -> bool:
        """Rule 4 applies: the co-simulation keeps the arrival order and the ego has stopped here."""
        return self.cross_yields and self.ego_arrival_s is not None

    def ego_clear_s(self, to_line_m: float) -> float:
        """Time the ego needs from standstill ``to_line_m`` short of the line until its rear has left
        the junction, plus the margin [s]."""
        p = self.params
        dist = to_line_m + self.geometry.ego_clear_m + self.ego_length_m
        return clear_time_s(dist, p.clear_accel_mps2) + p.clear_margin_s

    def update(self, t_s: float, ego_to_line_m: float, ego_speed_mps: float, cars) -> RightOfWay:
        """Record arrivals at time ``t_s`` and judge the right of way (see the module docstring)."""
        p = self.params
        if (self.ego_arrival_s is None and ego_speed_mps <= self.stop_speed_mps
                and -0.5 <= ego_to_line_m <= self.stop_zone_m):
            self.ego_arrival_s = t_s
        seen = set()
        for c in cars:
            seen.add(c.vehicle_id)
            if (c.vehicle_id not in self.arrivals_s and not c.in_junction and c.stops
                    and c.speed_mps <= p.standing_mps and c.to_line_m <= p.at_line_m):
                self.arrivals_s[c.vehicle_id] = t_s
        for vid in [v for v in self.arrivals_s if v not in seen]:  # gone: through the junction
            del self.arrivals_s[vid]
        r = self._judge(t_s, ego_to_line_m, cars)
        if self.turn_owed and not r.cross:
            self.turn_since_s = t_s if self.turn_since_s is None else self.turn_since_s
        else:
            self.turn_since_s = None
        return r

    def _judge(self, t_s: float, ego_to_line_m: float, cars) -> RightOfWay:
        p = self.params
        need = self.ego_clear_s(max(ego_to_line_m, 0.0))
        entry = self.geometry.cross_entry_m
        for c in cars:
            if c.in_junction:
                return RightOfWay(True, True, f"{c.vehicle_id} is inside the junction", "inside")
        for c in cars:
            if c.in_junction or c.vehicle_id in self.arrivals_s:
                continue
            reach, stops = cross_reach_s(c, p, entry)
            if not stops and reach < need:
                return RightOfWay(True, True, f"{c.vehicle_id} ({c.speed_mps:.1f} m/s, {c.to_line_m:.1f} m out) "
                                              + ("cannot stop at its line" if c.stops else "has the major road")
                                              + f" and reaches it in {reach:.1f} s; "
                                              f"the ego needs {need:.1f} s to clear", "running")
        owes = self.turn_owed
        if owes:
            for c in cars:
                t_arr = self.arrivals_s.get(c.vehicle_id)
                if (t_arr is not None and t_arr > self.ego_arrival_s and c.vehicle_id not in self.held
                        and not c.in_junction and c.speed_mps > p.standing_mps):
                    return RightOfWay(True, True, f"{c.vehicle_id} moves off its line ({c.speed_mps:.1f} m/s, "
                                                  f"{c.to_line_m:.1f} m out) though it owes the ego its turn",
                                      "entering")
        first = [(t, v) for v, t in self.arrivals_s.items()
                 if self.ego_arrival_s is None or t <= self.ego_arrival_s]
        if first:
            t, vid = min(first)
            return RightOfWay(True, False, f"{vid} stopped at its line first ({t:.1f} s)", "first")
        if owes:  # rule 4: the others owe the standing ego its turn (the co-simulation holds them)
            n = sum(1 for c in cars if not c.in_junction)
            return RightOfWay(False, False, f"the ego's turn (it stopped first, {self.ego_arrival_s:.1f} s)"
                              + (f": {n} cross car(s) yield" if n else ""))
        for c in cars:
            if c.in_junction:
                continue
            if c.vehicle_id in self.arrivals_s:  # stopped at its line after the ego
                reach = (max(0.0, self.arrivals_s[c.vehicle_id] + p.cross_min_wait_s - t_s)
                         + clear_time_s(entry, p.cross_accel_mps2))
                if reach < need:
                    return RightOfWay(True, False, f"{c.vehicle_id} stopped at its line after the ego but need "
                                                   f"not yield (SUMO's cross cars do not): it can enter in "
                                                   f"{reach:.1f} s, the ego needs {need:.1f} s to clear",
                                      "not_yielding")
                continue
            reach, stops = cross_reach_s(c, p, entry)
            if stops and reach < need:
                return RightOfWay(True, False, f"{c.vehicle_id} ({c.speed_mps:.1f} m/s, {c.to_line_m:.1f} m out) "
                                               f"can be in the junction in {reach:.1f} s; the ego needs "
                                               f"{need:.1f} s to clear", "gap")
        return RightOfWay(False, False, "the cross street is clear" if not cars else
                          f"gap accepted: the ego clears in {need:.1f} s")

    def yields(self, t_s: float, ego_to_line_m: float, ego_speed_mps: float) -> tuple[list[str], list[str]]:
        """(cross cars to hold at their lines from now, held cars to release) at time ``t_s`` [s], with
        the ego's front ``ego_to_line_m`` short of its line [m] (negative: past it) at
        ``ego_speed_mps`` [m/s]; empty unless ``cross_yields`` and the ego has stopped here.

        Held are the cars that stopped at their lines after the ego (they owe it its turn). All are
        released once the ego's rear has cleared the junction, or when the ego has stood with its
        turn for ``yield_patience_s``: then they count as arrived before it and go first."""
        if not self.turn_owed:
            return [], []
        cleared = ego_to_line_m < -(self.geometry.ego_clear_m + self.ego_length_m)
        waited = (self.turn_since_s is not None and t_s - self.turn_since_s >= self.params.yield_patience_s
                  and ego_speed_mps <= self.stop_speed_mps and ego_to_line_m >= 0.0)
        if cleared or waited:
            release = sorted(self.held)
            if waited:
                for vid in release:  # their turn now: first in the arrival order
                    self.arrivals_s[vid] = self.ego_arrival_s - 1e-3
                self.turn_since_s = None
            self.held.clear()
            if cleared:
                self.cross_yields = False  # done here: nothing more to hold
            return [], release
        hold = [vid for vid, t in self.arrivals_s.items() if t > self.ego_arrival_s and vid not in self.held]
        self.held.update(hold)
        return hold, []
