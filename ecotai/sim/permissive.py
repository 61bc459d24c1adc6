"""Yielding movements: the ego yields on a minor green and on the minor road of a priority junction.

A light's link state ``g`` (lower case) is a *permissive* green: the movement may go but must
yield to the priority (``G``) movements that cross it — the classic case is a left turn through
oncoming traffic at a two-phase light (``netgenerate --tls.layout opposites``). At an
unsignalized priority junction the minor road's links are ``m`` and yield to the major road's
``M`` (a yield sign; ``priority_stop`` minor links, ``s``, are stop signs and handled by the
all-way-stop logic). SUMO's drivers yield there on their own. An ego driven from outside (``setSpeedMode``) does not, and SUMO's
own foe test (``vehicle.getNextLinks(...)[i][3]``, ``vehicle.getJunctionFoes``) reports no
foe for it because it registers no approach: on a generated grid the eco car turned left into an
oncoming car (a collision). The SPaT only says green.

:class:`PermissiveLinks` reads, every control step while a yielding movement of the ego lies
within ``watch_m`` (:func:`yield_ahead`), the vehicles of the junction's other approaches
whose own next link there has the priority, and those inside the junction off the ego's path;
:func:`must_yield` judges whether one of them can reach its line before the ego has crossed that
car's lane (``lane_clear_m``: near lanes are crossed first) with its length and a margin. The observation then carries the light's stop line (``Observation.yield_line_m``)
and the reason; the supervisor's ``permissive_yield`` rule holds the ego short of that line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ecotai.sim import sumo as S
from ecotai.sim.allway import CrossCar, crossing_length_m
from ecotai.sim.network import RouteMap
from ecotai.sim.sensors import approach_vehicles, cross_approaches, junction_vehicles


@dataclass(frozen=True)
class Foe(CrossCar):
    """A priority vehicle of another approach of the junction (a :class:`CrossCar`; ``stops`` is
    not used here)."""

    clear_m: float | None = None
    """How far past its line the ego has crossed this car's lane (``lane_clear_m``) [m]; None:
    the whole crossing."""


@dataclass(frozen=True)
class YieldParams:
    """Gap acceptance on a permissive green."""

    watch_m: float = 80.0
    """The ego judges the junction from this far before its line [m] (a priority car 120 m out
    at 16.7 m/s reaches it in 7 s, longer than a turn takes)."""
    foe_watch_m: float = 150.0
    """Priority vehicles this far from their line are looked at [m]."""
    ego_accel_mps2: float = 1.5
    """The ego's acceleration through the junction (the comfort bound) [m/s^2]."""
    margin_s: float = 1.0
    """A priority car must arrive this much later than the ego has cleared the junction [s]
    (SUMO's ``jmTimegapMinor`` default; the ego's clearing time is already cautious: the whole
    crossing and its length, not the conflict point)."""
    standing_mps: float = 0.5
    """A priority car slower than this is taken to launch at ``foe_accel_mps2`` [m/s]."""
    foe_accel_mps2: float = 2.6
    """Launch acceleration of a standing priority car (SUMO's passenger default) [m/s^2]."""
    hold_m: float = 1.0
    """An ego held at a yielding line whose front has rolled at most this far past it, slower
    than ``hold_mps``, has not entered the conflict area: it still yields, where it stands [m].
    Why: braked to a stop at the line, the ego's front crossed it by 0.1 m; on the internal
    lane it counted as committed, drove off and was hit by the priority car it had stopped for."""
    hold_mps: float = 1.0
    """See ``hold_m`` [m/s]."""
    stand_gap_m: float = 1.0
    """A lane between two junctions shorter than the ego plus this cannot hold it: a yield at the
    second junction is waited for at the first one's line, and the crossing judged is the whole
    cluster (a double junction's 3 m median) [m]."""


def ego_clear_s(to_line_m: float, speed_mps: float, crossing_m: float, length_m: float, a: float) -> float:
    """Time for the ego's rear to clear a junction ``crossing_m`` long that starts ``to_line_m``
    ahead, from ``speed_mps`` accelerating at ``a`` [s]."""
    d = max(to_line_m, 0.0) + crossing_m + length_m
    v = max(speed_mps, 0.0)
    return (math.sqrt(v * v + 2.0 * a * d) - v) / a


def foe_arrive_s(foe: Foe, p: YieldParams) -> float:
    """Earliest time the priority car's front reaches its line (0 inside the junction) [s]."""
    if foe.in_junction or foe.to_line_m <= 0:
        return 0.0
    if foe.speed_mps < p.standing_mps:
        return math.sqrt(2.0 * foe.to_line_m / p.foe_accel_mps2)
    return foe.to_line_m / foe.speed_mps


def must_yield(to_line_m: float, speed_mps: float, crossing_m: float, length_m: float, foes,
               p: YieldParams = YieldParams(), movement: str = "permissive green") -> str | None:
    """Why the ego must wait short of its line (the first foe that arrives before the ego has
    crossed that foe's lane — ``Foe.clear_m``, else the whole ``crossing_m`` — plus its length and
    ``margin_s``), or None when it may go; ``movement`` names the yielding movement in the reason."""
    for f in sorted(foes, key=lambda f: foe_arrive_s(f, p)):
        t = foe_arrive_s(f, p)
        if f.in_junction:
            return f"{f.vehicle_id} is inside the junction"
        cross = crossing_m if f.clear_m is None else min(f.clear_m, crossing_m)
        t_clear = ego_clear_s(to_line_m, speed_mps, cross, length_m, p.ego_accel_mps2)
        if t < t_clear + p.margin_s:
            return (f"{movement}: {f.vehicle_id} has the right of way, {f.to_line_m:.0f} m out at "
                    f"{f.speed_mps:.1f} m/s, there in {t:.1f} s (the ego clears in {t_clear:.1f} s)")
    return None


#: Link states that must yield (SUMO: a minor green at a light, a minor link of a priority junction).
YIELD_STATES = ("g", "m")
#: Link states with the right of way over them (a priority green, a major link, a light that is off).
PRIORITY_STATES = ("G", "M", "O")
#: A right-of-way foe (``YieldAhead.foe_lanes``) whose own next link shows this stops there (red).
CLOSED_STATES = ("r",)


@dataclass(frozen=True)
class YieldAhead:
    """The next movement on the ego's route it must yield at (:func:`yield_ahead`)."""

    to_line_m: float
    """Distance to that movement's own line (the end of the lane it leaves) [m]."""
    link: int
    """Its row in ``getNextLinks``."""
    movement: str
    """What makes it yield: "permissive green", "minor road" or "right of way" (below)."""
    foe_lanes: tuple[str, ...] = ()
    """For "right of way": the lanes that have the right of way over it (``lane.getFoes``)."""
    lines_m: tuple[float, ...] = ()
    """Distance to the line of each link up to this one (rows 0..``link``) [m]."""


@dataclass(frozen=True)
class HeldYield:
    """A yield the ego waits for (``PermissiveLinks.step``), kept to judge it again while the
    ego stands with its front just over the line (``YieldParams.hold_m``)."""

    line_m: float
    """Route position of the line the ego waits short of [m]."""
    crossing_m: float
    """The crossing judged from that line (through a whole cluster of junctions) [m]."""
    junction: str
    """The junction of the yielding movement."""
    own_internal: str
    """The ego's internal lane through it."""
    approach: str
    """The lane the ego enters it from."""
    movement: str
    """``YieldAhead.movement``."""
    foe_lanes: tuple[str, ...]
    """``YieldAhead.foe_lanes``."""
    reason: str
    """Why the ego waits (``must_yield``)."""


def yield_ahead(links, lane: str, lane_left_m: float, on_internal: bool, watch_m: float,
                lane_length=None, foes_of=None) -> tuple[YieldAhead, ...]:
    """The movements within ``watch_m`` along the ego's next links (``getNextLinks`` rows:
    approached lane, ..., internal lane, state at index 5, direction, internal length) that must
    yield, nearest first: a permissive green (``g``), a minor link (``m``), or a major-looking
    link (``M``) that SUMO's right of way still makes yield, ``foes_of(from_lane, to_lane)``
    (``lane.getFoes``) naming lanes over it — the second half of a double junction, whose
    uncontrolled link inside a light's junction yields to the cross street's green (RiLSA
    example 2: the eco car, turning left through the first half, was hit in the second). The
    scan passes priority links (``G``, ``O``, ``M`` without foes) and yielding ones, and ends at
    any other state (a red or yellow: the plan stops there; a stop sign: the all-way logic).
    ``lane_length(lane)`` [m] measures the lanes between junctions; without it (or
    ``foes_of``) only the next link is read. () on an internal lane (the ego is inside a
    junction: committed)."""
    if on_internal:
        return ()
    out, d, frm, lines = [], lane_left_m, lane, []
    for k, row in enumerate(links):
        if d > watch_m:
            break
        lines.append(d)
        state = row[5]
        if state in YIELD_STATES:
            out.append(YieldAhead(d, k, "minor road" if state == "m" else "permissive green", (), tuple(lines)))
        elif state not in PRIORITY_STATES:
            break
        elif state == "M" and foes_of is not None:
            foes = tuple(dict.fromkeys(foes_of(frm, row[0])))
            if foes:
                out.append(YieldAhead(d, k, "right of way", foes, tuple(lines)))
        if lane_length is None or foes_of is None:
            break
        d += float(row[7]) + float(lane_length(row[0]))
        frm = row[0]
    return tuple(out)


def lane_clear_m(ego_end, ego_dir, foe_end, foe_width_m: float) -> float:
    """How far past its stop line (``ego_end``, heading the unit vector ``ego_dir``) the ego has
    crossed a foe lane whose stop line is at ``foe_end`` [m]: the foe lane's offset along the ego's
    heading plus half its width, at least 0 (straight crossings: a perpendicular lane lies across
    the ego's path where it ends; the near lanes are crossed first)."""
    along = (foe_end[0] - ego_end[0]) * ego_dir[0] + (foe_end[1] - ego_end[1]) * ego_dir[1]
    return max(0.0, along + foe_width_m / 2.0)


def _junction_of(internal_lane: str) -> str | None:
    """``:<junction>_<link>_<lane>`` -> ``<junction>`` (None for a normal lane)."""
    if not internal_lane.startswith(":"):
        return None
    parts = internal_lane[1:].rsplit("_", 2)
    return parts[0] if len(parts) == 3 else None


class PermissiveLinks:
    """The permissive-green judgement for one trip of an ego driven from outside."""

    def __init__(self, rm: RouteMap, ego_length_m: float, params: YieldParams = YieldParams()):
        self.rm, self.length_m, self.p = rm, ego_length_m, params
        self._approaches: dict[str, tuple[str, ...]] = {}
        self._clear: dict[tuple[str, str], float | None] = {}
        self._rights: dict[tuple[str, str], tuple[str, ...]] = {}
        #: the yield waited for at the last step (None: none)
        self._held: HeldYield | None = None

    def _edges(self, ls, junction: str) -> tuple[str, ...]:
        if junction not in self._approaches:
            self._approaches[junction] = cross_approaches(ls, junction, self.rm.lane_offsets).edges
        return self._approaches[junction]

    def _clear_m(self, ls, ego_lane: str, foe_lane: str) -> float | None:
        key = (ego_lane, foe_lane)
        if key not in self._clear:
            try:
                (ax, ay), (px, py) = ls.lane.getShape(ego_lane)[-2:]
                q = ls.lane.getShape(foe_lane)[-1]
                n = math.hypot(px - ax, py - ay)
                self._clear[key] = (lane_clear_m((px, py), ((px - ax) / n, (py - ay) / n), q,
                                                 ls.lane.getWidth(foe_lane)) if n > 0 else None)
            except ls.TraCIException:
                self._clear[key] = None
        return self._clear[key]

    def _foes(self, ls, junction: str, own_internal: str, ego_lane: str) -> list[Foe]:
        out = []
        for vid, lane, d in approach_vehicles(ls, self._edges(ls, junction), self.p.foe_watch_m):
            links = ls.vehicle.getNextLinks(vid)
            if links and links[0][5] in PRIORITY_STATES and _junction_of(links[0][4]) == junction:
                out.append(Foe(vid, d, ls.vehicle.getSpeed(vid), clear_m=self._clear_m(ls, ego_lane, lane)))
        own = own_internal.rsplit("_", 1)[0]
        # off the ego's path through the junction (its internal lanes are route lanes, and other
        # lanes of its own internal edge): a car ahead of it is the radar's, not a foe
        out += [Foe(vid, 0.0, ls.vehicle.getSpeed(vid), in_junction=True)
                for vid, lane in junction_vehicles(ls, junction, S.EGO_ID, self.rm.lane_offsets)
                if lane.rsplit("_", 1)[0] != own]
        return out

    def _static_foes(self, ls, frm: str, to: str) -> tuple[str, ...]:
        """``lane.getFoes(frm, to)``, cached: the incoming lanes with the right of way over the
        connection (the junction's fixed right of way; () where SUMO has none)."""
        key = (frm, to)
        if key not in self._rights:
            try:
                self._rights[key] = tuple(ls.lane.getFoes(frm, to))
            except ls.TraCIException:
                self._rights[key] = ()
        return self._rights[key]

    def _lane_foes(self, ls, lanes, have) -> list[Foe]:
        """The vehicles on ``lanes`` (a right-of-way yield's ``foe_lanes``) within ``foe_watch_m`` of
        their line whose own next link is not red, except the ids in ``have``; the whole crossing
        is theirs (``clear_m`` None)."""
        out = []
        for foe_lane in lanes:
            try:
                vids = ls.lane.getLastStepVehicleIDs(foe_lane)
                length = ls.lane.getLength(foe_lane)
            except ls.TraCIException:
                continue
            for vid in vids:
                if vid == S.EGO_ID or vid in have:
                    continue
                d = length - ls.vehicle.getLanePosition(vid)
                nxt = ls.vehicle.getNextLinks(vid)
                if d <= self.p.foe_watch_m and not (nxt and nxt[0][5] in CLOSED_STATES):
                    have = have | {vid}
                    out.append(Foe(vid, d, ls.vehicle.getSpeed(vid)))
        return out

    def _all_foes(self, ls, junction: str, own: str, approach: str, foe_lanes) -> list[Foe]:
        foes = self._foes(ls, junction, own, approach)
        return foes + self._lane_foes(ls, foe_lanes, {f.vehicle_id for f in foes}) if foe_lanes else foes

    def step(self, ls, x_m: float, v_mps: float) -> tuple[float | None, str | None]:
        """(route position of the stop line the ego must wait short of, why) now; (None, None) when
        no yielding movement (``yield_ahead``) lies within ``watch_m`` or it may go."""
        try:
            links = ls.vehicle.getNextLinks(S.EGO_ID)
            lane = ls.vehicle.getLaneID(S.EGO_ID)
            left = ls.lane.getLength(lane) - ls.vehicle.getLanePosition(S.EGO_ID)
        except ls.TraCIException:
            return None, None
        held = self._held
        if lane.startswith(":") and held is not None and 0.0 <= x_m - held.line_m <= self.p.hold_m \
                and v_mps <= self.p.hold_mps:
            # stopped for a yield with the front just over the line: not in the conflict area yet
            foes = self._all_foes(ls, held.junction, held.own_internal, held.approach, held.foe_lanes)
            why = must_yield(0.0, v_mps, held.crossing_m, self.length_m, foes, self.p, movement=held.movement)
            if why is None:
                self._held = None
            return (x_m, why) if why is not None else (None, None)
        self._held = None
        for ya in yield_ahead(links, lane, left, lane.startswith(":"), self.p.watch_m,
                              lane_length=lambda lid: ls.lane.getLength(lid),
                              foes_of=lambda frm, to: self._static_foes(ls, frm, to)):
            held = self._judge(ls, x_m, v_mps, links, lane, ya)
            if held is not None:
                self._held = held
                return held.line_m, held.reason
        return None, None

    def _judge(self, ls, x_m: float, v_mps: float, links, lane: str, ya: YieldAhead) -> HeldYield | None:
        """The wait, when the ego must wait for the movement ``ya``; None when it may go (or the
        movement is not through a junction)."""
        k = ya.link
        own = links[k][4]
        junction = _junction_of(own)
        if junction is None:
            return None
        approach = links[k - 1][0] if k > 0 else lane
        crossing = crossing_length_m(self.rm.lane_offsets, x_m + ya.to_line_m)
        # where to wait: this movement's line, or that of the first junction of a cluster whose
        # lanes in between cannot hold the ego (then the crossing judged runs through them)
        # (the lane between lines j-1 and j is their distance less link j-1's internal length)
        wait_k = k
        while wait_k > 0 and (ya.lines_m[wait_k] - ya.lines_m[wait_k - 1] - float(links[wait_k - 1][7])
                              < self.length_m + self.p.stand_gap_m):
            wait_k -= 1
        wait_d = ya.lines_m[wait_k]
        crossing += ya.to_line_m - wait_d
        why = must_yield(wait_d, v_mps, crossing, self.length_m,
                         self._all_foes(ls, junction, own, approach, ya.foe_lanes), self.p, movement=ya.movement)
        if why is None:
            return None
        return HeldYield(x_m + wait_d, crossing, junction, own, approach, ya.movement, ya.foe_lanes, why)
