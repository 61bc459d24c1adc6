"""The tracker: a plan -> one smooth target speed and BSG torque, in one written order.

Order of one call (``track`` then, after the supervisor, ``limit``):

1. target = the plan's mean speed over ``target_window_s`` centred ``lookahead_s``
   ahead (at least one call period ahead); 0 while the ego stands and the plan still stands
   at that instant;
2. bumpless re-plan: a new plan's target step against the old target (extrapolated
   by its rate) is faded out linearly over ``replan_blend_s``;
3. BSG torque = the plan's torque for the stage being driven (None: the ECM splits,
   when ``command_bsg`` is off, the plan stands, or the ego and target stand); a sail stage
   (``ecotai.problem.SAIL_NM``) is commanded as a sail only when the plan sails on for at
   least ``sail_min_s`` or a sail is already under way, else as 0 N m (engine overrun);
   while the command is a sail the target is at most the speed the sail's own coast-down
   reaches one call period ahead, and at most the measured speed where the coast-down slows
   the car: it coasts at its own deceleration (the brakes still act on a target below it), a
   target above its coast built a speed error in the PI driver that it closed beyond the
   comfort bound when the sail ended, and on a descent steep enough for the car to gain speed
   sailing, a cap at the measured speed held it there on the brakes every call (the plan's
   acceleration never reached the car);
4. (supervisor) overrides;
5. rate limit: the target rises at most ``rate_up_factor`` × the comfort acceleration per
   second, above both the previous target and the measured speed (holding the previous
   target while the ego lags it), and
   falls at most ``rate_down_factor`` × the comfort deceleration per second below the
   previous target, or as fast as the plan's own target falls where that is faster (a
   planned stop beyond the bound) — skipped under an emergency override;
6. clipped at 0; its rate is kept for the next re-plan's step 2.

At the route's end (``PlanMode.END``) the target holds the speed within the limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ecotai.config import param
from ecotai.control.plan import PlanResult
from ecotai.problem import is_sail


@dataclass(frozen=True)
class TrackerSettings:
    """How a plan becomes the driver's target."""

    lookahead_s: float = param(0.5, "s", low=0.0, high=5.0)
    """The target is taken this far ahead in the plan (the centre of ``target_window_s``), at
    least one call period: the plant's PI driver lags its target [s]."""
    target_window_s: float = param(4.0, "s", low=0.0, high=10.0)
    """The target is the plan's mean speed over a window this long centred ``lookahead_s``
    ahead (0 = the plan's speed there). The grid's smallest speed step makes a plan
    decelerate in steps — a fuelled cruise stage, a braking stage beyond the regen, a cruise
    stage; the window's mean is the gentle deceleration the steps approximate [s]."""
    replan_blend_s: float = param(1.0, "s", low=0.0, high=10.0)
    """Bumpless re-plan: a new plan's target differs from the one the old plan would have given;
    that step is faded out linearly over this time instead of being commanded at once (0 =
    off): a stepped target makes the PI driver brake hard for one step, beyond the regen [s]."""
    command_bsg: bool = param(True)
    """Send the plan's BSG torque to the plant (False: the baseline ECM splits the torque) [-]."""
    rate_up_factor: float = param(0.95, "-", low=0.1, high=5.0)
    """The target rises at most this times the comfort acceleration per second above the
    measured speed: the PI driver's feed-forward follows the target's rate, so the ego
    accelerates at about this rate; just under 1 keeps the driver's small overshoot inside the
    comfort bound [-]."""
    rate_down_factor: float = param(1.0, "-", low=0.1, high=5.0)
    """The target falls at most this times the comfort deceleration per second, or at the rate
    of the plan's own target (step 1 along the plan) where that falls faster [-]. Why not more:
    at a re-plan from a cruise to a stop the bumpless fade (step 2) adds the step it removes
    to the plan's own deceleration, so a looser bound let the target fall well beyond the
    comfort deceleration for the fade's duration; the plan's own rate is kept so that a
    planned stop (whose first stage may brake at ``first_stage_slack`` x the bound) is not
    lagged behind."""
    sail_min_s: float = param(3.0, "s", low=0.0, high=60.0)
    """A plan's sail (``ProblemSettings.sail``) starts only where the plan sails without a break
    for at least this long from now (a sail in progress goes on while the plan's stage sails):
    the stage tables charge the restart in shares (no mode state), so a plan may sail single
    stages between engine stages, each sail costing a whole restart in the plant; the
    production ECM's least sail, ``sail.min_duration_s`` [s]."""


class Tracker:
    """Per-trip tracker state: the last target, its rate and the re-plan fade."""

    def __init__(self, settings: TrackerSettings, accel_max_mps2: float, decel_max_mps2: float,
                 standing_mps: float, coast_end=None):
        self.s = settings
        self.coast_end = coast_end
        """``coast_end(v0 [m/s], distance [m], grade [-])`` -> the sailing coast-down's end speed
        without brakes [m/s] (``StageModel.sail_coast_end``'s first return); None: the sail's
        target is capped at the measured speed."""
        self.accel_max_mps2 = accel_max_mps2
        self.decel_max_mps2 = decel_max_mps2
        self.standing_mps = standing_mps
        self.last_target: float | None = None
        self.last_rate = 0.0
        self.blend_offset = 0.0
        self.blend_t = -float("inf")
        self.sailing = False
        """The last command was a sail."""
        self.plan_fall_mps2 = 0.0
        """How fast the plan's own target (step 1) falls at this call [m/s^2] (0 when it rises)."""

    def track(self, result: PlanResult | None, obs, hold_s: float, replanned: bool
              ) -> tuple[float, float | None]:
        """Steps 1–3: (target speed [m/s], BSG torque [N m] or None)."""
        s = self.s
        self.plan_fall_mps2 = 0.0
        if result is None or not result.drivable:  # END (INFEASIBLE: the supervisor commands)
            return min(obs.speed_mps, obs.speed_limit_mps), None
        plan = result.trajectory
        tc = obs.time_s + max(s.lookahead_s, hold_s)
        target = self._plan_target(plan, tc)
        self.plan_fall_mps2 = max(0.0, (target - self._plan_target(plan, tc + hold_s)) / hold_s)
        if obs.speed_mps < self.standing_mps and plan.speed_at(tc) < self.standing_mps:
            target = 0.0  # the plan still stands: its later launch must not leak into a slow roll
        target = self._bumpless(obs.time_s, target, replanned, hold_s)
        bsg = plan.bsg_at(obs.time_s) if s.command_bsg else None
        t = obs.time_s
        if is_sail(bsg) and not (self.sailing or plan.sail_end_s(t) - t >= s.sail_min_s - 1e-9):
            bsg = 0.0  # too short a sail for its restart: the engine's overrun
        if target < self.standing_mps and obs.speed_mps < self.standing_mps:
            bsg = None  # standing: leave start-stop to the ECM
        self.sailing = is_sail(bsg)
        if self.sailing:
            target = min(target, self.coast_cap(obs, hold_s))  # the sail's own coast-down sets the speed
        return target, bsg

    def coast_cap(self, obs, hold_s: float) -> float:
        """Step 3's cap on a sail's target: the measured speed, or the speed the coast-down
        reaches ``hold_s`` ahead where it is higher (a descent) [m/s]."""
        v = max(obs.speed_mps, 0.0)
        if self.coast_end is None or v <= 0.0:
            return v
        v1 = float(np.asarray(self.coast_end(np.asarray(v), v * hold_s, float(obs.grade))[0]))
        return max(v, v1)

    def _plan_target(self, plan, tc: float) -> float:
        """Step 1's target at centre time ``tc``: the plan's mean speed over the window [m/s]."""
        w = 0.5 * self.s.target_window_s
        return plan.mean_speed(tc - w, tc + w) if w > 0 else plan.speed_at(tc)

    def limit(self, target: float, obs, hold_s: float, emergency: bool) -> float:
        """Steps 5–6: the rate-limited, non-negative target [m/s]."""
        if not emergency:
            prev = self.last_target if self.last_target is not None else obs.speed_mps
            up = self.accel_max_mps2 * self.s.rate_up_factor * hold_s
            down = max(self.decel_max_mps2 * self.s.rate_down_factor, self.plan_fall_mps2) * hold_s
            # rising: at most ``up`` above the previous target (its own rate; the PI driver's
            # feed-forward follows it) and at most ``up`` above the measured speed, so the target
            # never runs away from an ego that lags it (an engine start at a launch, a climb): it
            # holds instead. The previous-target bound matters when the ego runs slightly ahead
            # of its target (the PI driver's overshoot): measured speed + ``up`` then rose faster
            # than ``up`` per call and the ego launched at ~1.2 x the comfort bound
            target = min(max(target, prev - down), prev + up, max(prev, obs.speed_mps + up))
        target = float(max(target, 0.0))
        if self.last_target is not None:
            self.last_rate = (target - self.last_target) / hold_s
        self.last_target = target
        return target

    def _bumpless(self, t: float, target: float, replanned: bool, hold_s: float) -> float:
        """The plan's target plus a fading offset that keeps the target continuous across a
        re-plan: at a re-plan the offset is the old target extrapolated by its rate minus the
        new plan's target; it decays linearly to 0 over ``replan_blend_s``, in equal steps from
        the re-plan's own call [m/s]."""
        tau = self.s.replan_blend_s
        if tau <= 0 or self.last_target is None:
            return target
        if replanned:
            self.blend_offset = self.last_target + self.last_rate * hold_s - target
            self.blend_t = t - hold_s  # this call already takes the first of the fade's steps
        w = 1.0 - (t - self.blend_t) / tau
        if w <= 0:
            self.blend_offset = 0.0
            return target
        return target + self.blend_offset * w
