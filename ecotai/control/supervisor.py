"""The supervisor: named override rules over the tracker's command, each with its reason.

Rules, in the order they are checked (the first that applies names the override):

- ``safe_gap`` (emergency): the measured gap is below ``SafetyParams.hard_min_gap_m``;
  the IDM fallback (``ecotai.control.safety.fallback_target``) commands, the planner is
  not asked.
- ``no_plan`` (emergency): the planner's result is INFEASIBLE; the IDM fallback commands.
- ``stop_dwell``: standing at a stop sign — the least dwell, then while the observation
  reports cross traffic with the right of way — the target is 0 and the ECM splits the torque.
  Once the observation has granted the junction (cross street clear or gap accepted) and the
  ego has moved off, it is committed: a cross car that shows up later no longer stops it —
  only one inside the junction or about to run into it (``Observation.stop_cross_imminent``),
  and only while the ego is still short of its line. Past the line it never stops for cross
  traffic: stopping inside the junction is what put the ego in the cross cars' path.
- ``speed_limit``: the target is capped by the speed limit where the ego is and, ahead, by
  a comfortable braking profile into each lower limit (reached ``speed_limit_lead_m``
  before it starts). The plan meets the limits at its boundaries, but the tracker reads the
  plan by time: an ego a little behind the plan's schedule inside a short slow segment (a
  turn through a junction) was given the speed the plan had planned for the road after it.
  Also under an emergency.
- ``permissive_yield``: the observation reports that the next light shows the ego a permissive
  green and a priority car could reach the junction before the ego has cleared it
  (``Observation.yield_line_m``): the target is capped by a comfortable stopping profile
  ending ``Thresholds.line_gap_m`` before that line (also under an emergency).
- ``permissive_stop`` (emergency): the same yield, but the ego is too close to the line for a
  stop at the comfort deceleration: it brakes at the deceleration that stops it at the line,
  up to ``SafetyParams.emergency_decel_mps2`` (beyond that it cannot stop and drives on). Why:
  the comfortable profile, rate-limited by the tracker, let an ego that reached a light at its
  green onset at 6 m/s, 5.6 m short of the line, roll past it at 2 m/s, and the rule ends at
  the line: it turned left into the oncoming car it was to yield to. At the line itself (an ego stopped with its
  front just over it, which the observation still holds, ``YieldParams.hold_m``) the hold is a
  ``permissive_yield``, not an emergency.
- ``stop_approach``: within ``stop_approach_m`` of an unserved stop sign the target is
  capped by a comfortable stopping profile ending ``Thresholds.stop_sign_target_m``
  before the line (also under an emergency: the fallback's own profile may be later).

Only the emergencies may exceed the comfort bounds. Each override is returned
with its rule and reason on the command; fallback steps are also kept as
``OverrideEvent`` (one per entered fallback and per re-plan within it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ecotai.config import param
from ecotai.control.safety import GapParams, SafetyParams, fallback_target
from ecotai.control.thresholds import Thresholds

SAFE_GAP = "safe_gap"
NO_PLAN = "no_plan"
STOP_DWELL = "stop_dwell"
STOP_APPROACH = "stop_approach"
SPEED_LIMIT = "speed_limit"
PERMISSIVE_YIELD = "permissive_yield"
PERMISSIVE_STOP = "permissive_stop"
#: Rules that may exceed the comfort bounds.
EMERGENCIES = (SAFE_GAP, NO_PLAN, PERMISSIVE_STOP)


@dataclass(frozen=True)
class SupervisorSettings:
    """Stop-sign rules of the supervisor."""

    stop_approach_m: float = param(10.0, "m", low=1.0, high=50.0)
    """Within this distance of an unserved stop line the speed is capped by a stopping profile:
    the DP stops at the stop boundary on the grid, the cap keeps the last metres from
    overshooting it with the plant's tracking lag [m]."""
    stop_dwell_s: float = param(1.0, "s", low=0.0, high=30.0)
    """Least standing time at a stop sign; after it the ego waits while the observation reports
    cross traffic at the junction (``Observation.stop_cross_traffic``; SUMO's drivers stand
    ``jmStopSignWait`` = 1 s by default) [s]."""
    stop_dwell_blind_s: float = param(5.0, "s", low=0.0, high=30.0)
    """Standing time at a stop sign when cross traffic is not observed (None): without the
    observation the ego must leave a cross car time to show up [s]."""
    speed_limit_lead_m: float = param(1.0, "m", low=0.0, high=20.0)
    """The ``speed_limit`` rule's braking profile reaches a lower limit this far before the
    segment where it starts: the plant follows its target with a lag of a few tenths of a
    metre at turn speeds [m]."""


@dataclass(frozen=True)
class OverrideEvent:
    """One override: when, where, which rule and why."""

    time_s: float
    position_m: float
    rule: str
    reason: str
    target_speed_mps: float


@dataclass(frozen=True)
class Supervised:
    """The command after the supervisor."""

    target_speed_mps: float
    bsg_torque_nm: float | None
    rule: str | None = None
    reason: str | None = None

    @property
    def emergency(self) -> bool:
        return self.rule in EMERGENCIES


class Supervisor:
    """Stop-sign bookkeeping and the override rules of one trip (``decel_mps2``: the comfort
    deceleration of the stop-sign approach profile [m/s^2]; ``stop_zone_m``, ``stop_speed_mps``:
    the scenario's rule for a served stop)."""

    def __init__(self, gap: GapParams, safety: SafetyParams, settings: SupervisorSettings,
                 thresholds: Thresholds, stop_signs_m, stop_zone_m: float, stop_speed_mps: float,
                 decel_mps2: float, segments=()):
        self.gap, self.safety, self.settings, self.th = gap, safety, settings, thresholds
        self.decel_mps2 = decel_mps2
        #: (start_m, end_m, limit_mps) of the route's speed-limit segments (the planner's limits)
        self.segments = tuple((float(a), float(b), float(lim)) for a, b, lim, *_ in segments)
        self.stop_signs_m = tuple(stop_signs_m)
        self.stop_zone_m = stop_zone_m
        self.stop_speed_mps = stop_speed_mps
        self.served: set[float] = set()
        self.hold_until = -math.inf
        self.stop_x = -math.inf
        """Where the ego stood when it served the last stop sign [m]."""
        self.stop_line_m = -math.inf
        """That stop sign's line: cross traffic is yielded to until the ego's front passes it [m]."""
        self.events: list[OverrideEvent] = []
        self.in_fallback = False
        self.granted = False
        """The observation has let the ego go at the current stop (dwell over, no cross car with
        the right of way); cleared whenever it has to yield again."""
        self.committed = False
        """Granted and moved off: later cross cars stop it only if imminent (see the module docstring)."""

    # ------------------------------------------------------------- stop signs
    def pending_stop(self, x_m: float) -> float | None:
        """The next stop line ahead not yet served (from the route: the observation reports the
        one after as soon as the ego has stopped, before the ego has crossed it)."""
        ahead = [x for x in self.stop_signs_m
                 if x > x_m - 0.5 and not any(abs(x - s) < 0.5 for s in self.served)]
        return min(ahead) if ahead else None

    def update_stops(self, obs) -> bool:
        """Serve a stop sign the ego stands at (starting its dwell) and those behind it;
        True when one was served just now (the planner re-plans without it)."""
        pend = self.pending_stop(obs.position_m)
        served_now = False
        if (pend is not None and obs.speed_mps <= self.stop_speed_mps
                and 0 <= pend - obs.position_m <= self.stop_zone_m):
            self.served.add(pend)
            served_now = True
            blind = obs.stop_cross_traffic is None
            self.hold_until = obs.time_s + (self.settings.stop_dwell_blind_s if blind else self.settings.stop_dwell_s)
            self.stop_x = obs.position_m
            self.stop_line_m = pend
            self.granted = self.committed = False
        for s in self.stop_signs_m:  # stop signs already behind the ego are served by definition
            if s < obs.position_m - 1.0:
                self.served.add(s)
        return served_now

    # ------------------------------------------------------------------ rules
    def braking_cap(self, v_end_mps: float, d_m: float, hold_s: float, decel_mps2: float | None = None) -> float:
        """The speed wanted one call period (``hold_s`` [s]) ahead on the profile at the comfort
        deceleration (or ``decel_mps2``) that reaches ``v_end_mps`` ``d_m`` ahead [m/s]: never
        below ``v_end_mps``, and that speed itself once ``d_m`` <= 0."""
        if d_m <= 0:
            return v_end_mps
        b = self.decel_mps2 if decel_mps2 is None else decel_mps2
        return max(v_end_mps, math.sqrt(v_end_mps * v_end_mps + 2 * b * d_m) - b * hold_s)

    def limit_cap(self, x_m: float, hold_s: float) -> tuple[float, str | None]:
        """The ``speed_limit`` rule's cap at route position x_m [m/s] and what sets it: the limit
        of the segment the ego is in, or the braking profile at the comfort deceleration into a
        lower one ahead, as the speed wanted one call period ahead (``hold_s`` [s])."""
        cap, why = math.inf, None
        for a, e, lim in self.segments:
            if e <= x_m:
                continue
            c = lim if a <= x_m else self.braking_cap(lim, a - x_m - self.settings.speed_limit_lead_m, hold_s)
            if c < cap:
                cap, why = c, f"{lim:.2f} m/s limit from {a:.1f} m"
        return cap, why

    def gap_breach(self, obs) -> str | None:
        """The ``safe_gap`` rule's reason when the measured gap is below the hard minimum."""
        if obs.lead is not None and obs.lead.gap_m < self.safety.hard_min_gap_m:
            return f"gap {obs.lead.gap_m:.1f} m below the hard minimum {self.safety.hard_min_gap_m:g} m"
        return None

    def supervise(self, obs, target: float, bsg: float | None, hold_s: float,
                  emergency: tuple[str, str] | None, replanned: bool) -> Supervised:
        """Apply the rules to the tracker's (target, bsg); ``emergency`` = (rule, reason) of a
        safe-gap breach or an infeasible plan, ``hold_s`` the call period [s]."""
        pend = self.pending_stop(obs.position_m)
        rule = reason = None
        if emergency is not None:
            rule, reason = emergency
            target = fallback_target(obs, self.gap, self.safety, self.th.line_gap_m, hold_s, pend)
            bsg = None
            if not self.in_fallback or replanned:
                self.events.append(OverrideEvent(obs.time_s, obs.position_m, rule, reason, target))
            self.in_fallback = True
        else:
            self.in_fallback = False

        def cap(speed: float, name: str, why: str | None) -> None:
            # a cap lowers the target; the first rule that applies names the override
            nonlocal target, rule, reason
            if speed < target:
                target = speed
                if rule is None:
                    rule, reason = name, why

        limit, why_limit = self.limit_cap(obs.position_m, hold_s)
        cap(limit, SPEED_LIMIT, why_limit)
        line = obs.yield_line_m
        if line is not None and obs.position_m <= line:  # at the line: held where it stands
            why_yield = obs.yield_reason or "permissive green: yield"
            to_line, v = line - obs.position_m, max(obs.speed_mps, 0.0)
            need = v * v / (2.0 * max(to_line, 1e-3))  # the deceleration that stops it at the line
            if to_line > 0 and self.decel_mps2 < need <= self.safety.emergency_decel_mps2:
                target, bsg = min(target, self.braking_cap(0.0, to_line, hold_s, need)), None
                rule, reason = PERMISSIVE_STOP, (f"{why_yield}; {to_line:.1f} m to the line at {v:.1f} m/s: "
                                                 f"braking at {need:.1f} m/s^2")
            else:
                cap(self.braking_cap(0.0, to_line - self.th.line_gap_m, hold_s), PERMISSIVE_YIELD, why_yield)
        if pend is not None:
            # stopping profile to the stop sign, as the speed wanted one call period ahead
            d = pend - obs.position_m - self.th.stop_sign_target_m
            if d < self.settings.stop_approach_m:
                cap(self.braking_cap(0.0, d, hold_s), STOP_APPROACH,
                    f"stop sign at {pend:.1f} m, {d:.1f} m to the stop point")
        why = "dwell"
        if obs.position_m < self.stop_line_m and obs.time_s >= self.hold_until - 1e-9:
            # dwell over, not yet past the line (standing, or rolling up to it)
            if obs.stop_cross_traffic and (not self.committed or obs.stop_cross_imminent):
                self.hold_until = obs.time_s + hold_s  # yield; judge the gap again from standstill
                self.granted = self.committed = False
            elif obs.stop_cross_traffic is False:
                self.granted = True
            if self.granted and obs.speed_mps > self.stop_speed_mps:
                self.committed = True
        elif obs.position_m >= self.stop_line_m and self.granted:
            self.hold_until = -math.inf  # inside the junction: a yield of the last step ends here
        if obs.stop_cross_traffic:
            why = obs.stop_cross_reason or "cross traffic has the right of way"
        if obs.time_s < self.hold_until - 1e-9 and emergency is None:
            target, bsg, rule, reason = 0.0, None, STOP_DWELL, f"stop sign at {self.stop_line_m:.1f} m: {why}"
        return Supervised(float(target), bsg, rule, reason)
