"""Safety monitors: collisions, red-light and stop-sign violations, gap and headway.

A plant-driven ego runs with SUMO's checks off, so SUMO would not stop it at
a red light or a stop sign; these monitors detect violations from route
positions and the signal program themselves. Pure Python (no libsumo).

- Red light: the front bumper crosses a stop line during a step that starts
  on red (SUMO's light during the step [t, t + dt) is ``signal_state(t)``).
- Stop sign: the front bumper crosses a stop line without having been slower
  than ``scenario.stop_speed_mps`` within ``scenario.stop_zone_m`` before it.
- Collision: the ego overlaps the lead (gap < 0) or SUMO reports a collision
  involving the ego; one event per contact, however many steps it lasts.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

from ecotai import spat
from ecotai.scenario import Scenario


@dataclass(frozen=True)
class Event:
    """A safety event."""

    time_s: float
    """Simulation time [s]."""
    position_m: float
    """Route position of the vehicle's front bumper [m]."""
    kind: str
    """"collision", "red_light", "stop_sign", "radar_target" (the radar's target changed) or
    "cross_yield" (a cross car held at or released from its all-way-stop line, ``vehicle`` its id)."""
    detail: str
    """Human-readable description."""
    vehicle: str = "ego"
    """Which vehicle it concerns."""


@dataclass
class SafetyMonitor:
    """Watches one vehicle (the ego, or the lead for reference)."""

    scenario: Scenario
    vehicle: str = "ego"
    stop_lines: dict[str, float] | None = None
    """Signal / stop-sign id -> stop line position; default: the scenario's positions."""
    events: list[Event] = field(default_factory=list)
    satisfied_stops: set[str] = field(default_factory=set)
    """Stop signs at which the vehicle has come to a full stop within the zone."""
    yellow_entries: int = 0
    """Signal stop lines crossed on the yellow (legal; counted, not an event)."""
    min_gap_m: float = math.inf
    min_time_headway_s: float = math.inf
    _active_contacts: set[tuple[str, str]] = field(default_factory=set)

    def _line(self, fid: str, default: float) -> float:
        return self.stop_lines.get(fid, default) if self.stop_lines else default

    def count(self, kind: str) -> int:
        """Number of events of one kind."""
        return sum(1 for e in self.events if e.kind == kind)

    def update(self, t_prev_s: float, t_s: float, prev_front_m: float, front_m: float, speed_mps: float,
               gap_m: float | None = None, contacts: Iterable[tuple[str, str]] = ()) -> list[Event]:
        """Check one step from ``t_prev_s`` to ``t_s``; returns the new events.

        Args:
            prev_front_m, front_m: front-bumper route position at the step's start and end [m].
            speed_mps: speed at the step's end [m/s].
            gap_m: gap to the lead at the step's end (None: no lead) [m].
            contacts: SUMO collision pairs (collider, victim) this step.
        """
        new: list[Event] = []
        sc = self.scenario
        for stop in sc.stop_signs:
            line = self._line(stop.id, stop.position_m)
            if line - sc.stop_zone_m <= front_m <= line + 1e-6 and speed_mps <= sc.stop_speed_mps:
                self.satisfied_stops.add(stop.id)
            if prev_front_m < line <= front_m and stop.id not in self.satisfied_stops:
                new.append(Event(t_s, front_m, "stop_sign",
                                 f"{self.vehicle} crossed stop sign {stop.id} at {line:.1f} m without stopping",
                                 self.vehicle))
        for sig in sc.signals:
            line = self._line(sig.id, sig.position_m)
            if prev_front_m < line <= front_m:
                state = spat.signal_state(sig, t_prev_s)
                if state == "R":
                    new.append(Event(t_s, front_m, "red_light",
                                     f"{self.vehicle} ran the red light at {sig.id} ({line:.1f} m)", self.vehicle))
                elif state == "Y":
                    self.yellow_entries += 1
        now: set[tuple[str, str]] = set()
        if gap_m is not None:
            self.min_gap_m = min(self.min_gap_m, gap_m)
            if speed_mps > 0.5:
                self.min_time_headway_s = min(self.min_time_headway_s, max(gap_m, 0.0) / speed_mps)
            if gap_m < 0.0:
                now.add(("ego", "lead"))
        for a, b in contacts:
            if self.vehicle in (a, b):
                now.add(tuple(sorted((a, b))))
        for pair in sorted(now - self._active_contacts):
            new.append(Event(t_s, front_m, "collision", f"collision {pair[0]} / {pair[1]}", self.vehicle))
        self._active_contacts = now
        self.events.extend(new)
        return new
