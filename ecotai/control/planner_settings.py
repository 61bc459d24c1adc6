"""Settings of the short-term planner: horizon, time grid, first stage, crossing margins, gap.

Why the defaults (a 2-core CPU shared with other work; the solve must sit well
inside the 1 s control period; measurements in docs/controller.md, "One control step"):

- N_H = 30 stages of Δd ≈ 10 m: ~300 m ahead, the V2I range, so a signal is
  inside the horizon as soon as its SPaT is known (with 24 stages a green that
  needed the first 60 m of that range to be reached was planned as a stop), and
  more than a comfortable stop from the top speed needs (20 m/s at 2 m/s² →
  100 m); beyond it the long-term value J_LT carries the rest of the route.
- t grid: 1 s steps, its span sized per solve from the SPaT in range. Time is interpolated linearly between grid points and a
  node next to an infeasible one is infeasible, so each stage upstream of a
  time limit (a green's end, the predicted lead) loses up to one grid step;
  plans far in the horizon are conservative by up to ~1 s per stage (they are
  re-solved every second).
"""

from __future__ import annotations

from dataclasses import dataclass

from ecotai.config import param


@dataclass(frozen=True)
class PlannerSettings:
    """Short-term horizon, grids and margins."""

    horizon_stages: int = param(30, "-", low=2, high=500)
    """N_H: spatial stages of the short-term problem [-]."""
    dt_grid_s: float = param(1.0, "s", low=0.05, high=5.0)
    """Time-grid step, also the waiting step at v = 0 [s]."""
    horizon_time_s: float = param(100.0, "s", low=5.0, high=600.0)
    """Least span of the time grid; arrival later is infeasible [s]. Each solve sizes the grid
    from the SPaT in range (see ``SignalWindows.time_span_s``): the longest closed phase, or the
    lights met in turn, plus the time to drive the horizon plus ``time_slack_s``, at least this,
    at most ``max_horizon_time_s``."""
    max_horizon_time_s: float = param(240.0, "s", low=5.0, high=1200.0)
    """Longest span of the time grid [s]: the solve time grows in proportion to it; 240 s holds a
    180 s cycle's longest closed phase (with a 25 s green: 157 s with the margins) plus the time
    to drive the horizon."""
    time_slack_s: float = param(10.0, "s", low=0.0, high=120.0)
    """Added to the closed phase + drive time when sizing the grid: the lead-reach rule
    (``reach_slack_s``) and the first stage's snap need the grid to end beyond the last crossing [s]."""
    control_period_s: float = param(1.0, "s", low=0.1, high=10.0)
    """Re-solve period [s]."""
    min_first_stage_m: float = param(4.0, "m", low=0.5, high=20.0)
    """A first stage shorter than this is merged into the next boundary: a very short stage
    from an off-grid speed admits only tiny speed changes within the comfort bounds [m]."""
    first_stage_slack: float = param(1.3, "-", low=1.0, high=3.0)
    """Comfort bounds of the first stage are widened by this factor: the start speed is off
    the grid and the nearest grid speeds may need slightly more than the bound [-]."""
    slack_cost: float = param(5.0, "-", low=0.0, high=1000.0)
    """Added to the cost of a first-stage move beyond the true comfort bounds (inside the
    widened ones) [cost units, ~g of fuel]: the widening gives an off-grid start a plan, it
    is not a cheaper way to brake (0 = off)."""
    green_start_margin_s: float = param(0.5, "s", low=0.0, high=10.0)
    """Crossing no earlier than this after a green starts (the plant lags its target) [s]."""
    green_end_margin_s: float = param(0.5, "s", low=0.0, high=10.0)
    """Crossing planned no later than this before a green ends [s]: the plant's lag behind the
    plan (the same as the start margin); the yellow that follows (3-5 s) is legal to enter
    and covers a larger tracking error. A larger margin gives up greens the human driver
    makes, each costing a whole red."""
    yellow_entry_s: float = param(2.0, "s", low=0.0, high=10.0)
    """A plan may cross a signal up to this long into the yellow that follows a green (never
    past the yellow's end; ``green_end_margin_s`` is kept before this later end) [s]. Why:
    entering on the yellow is legal, and the human driver the eco car is judged against does
    it; with greens only, a green the human makes in its last second or on the yellow was a
    whole red for the eco car (its cruise is slower than the limit while the signal is still
    out of V2I range). Half the usual 4 s yellow keeps the plant's lag behind the plan, and
    the all-red after it, as clearance before the cross traffic. 0: greens only (the yellow
    is then entered only in the dilemma zone, ``SignalWindows.committed``)."""
    time_alignment: str = param("retry", choices=("off", "retry", "always"))
    """Where the time grid's nodes sit (``ecotai.control.alignment``). The sweep treats a time
    node next to an infeasible one as infeasible, so next to a green's end every stage rounds
    its arrival up to the next grid step, and next to the lead's forecast (arriving too early)
    it rounds it later. "off": nodes at whole steps at every boundary (the rounding compensation
    below bounds the first). "always": each boundary's grid shifted onto the fastest drive's
    arrival there, so that drive ends every stage on a node and every green it makes is kept
    (no compensation). "retry": whole steps, and the aligned problem is solved as well when a
    plan gives up a green the fastest drive makes, or there is no plan; the cheaper of the two
    rollouts at their true costs is the plan. Why not always: aligned on the fastest drive,
    the rounding next to the lead's forecast falls on the other drives' fractions only, and
    the plans follow a lead closer, with less room to smooth its speed changes
    (docs/controller.md)."""
    compensate_time_rounding: bool = param(True)
    """Bound the time-interpolation creep at green ends: the sweep treats a time node next to an
    infeasible one as infeasible, so each stage before a green's end rounds the arrival up to
    the next grid step (``ceil(dt) - dt`` per stage: ~2.4 s over 12 stages of 10 m at 12 m/s)
    and a green reachable at the current speed was refused. The DP's green ends are moved later
    by that rounding along a drive at the current speed; the rollout checks the true green
    windows at the exact times, and if it finds no plan the problem is solved again with the
    true windows (so a plan is never later than a green's true end). On the whole-step grid
    only (``time_alignment`` "off", and "retry"'s first sweep)."""
    partial_compensation_tries: int = param(2, "-", low=0, high=8)
    """When neither the compensated nor the true green ends give a plan whose rollout keeps the
    true ends, the sweep is tried this many times more with 1/2, 1/4, ... of the rounding
    compensation (0 = off). Why: the compensated sweep may cross later than a true end where
    nothing downstream makes an early crossing pay (a red at the next signal that is waited
    out anyway), while the true ends lose the crossing to the sweep's rounding; a smaller
    share leaves the sweep less slack to spend [-]."""
    free_min_speed_mps: float = param(3.5, "m/s", low=0.0, high=10.0)
    """On a *free* boundary — no stop line (a signal's or a stop sign's set-back boundary), not
    the end of a horizon cut short by the lead or the route, and short of where the lead's
    present rear, less the safe gap at the limit and one stage, could constrain the ego (or,
    within the lead's forecast, where that forecast keeps it ahead of a drive at the floor:
    ``StandingRules.free_boundaries``) — the
    plan neither stands (no wait, no zero-wait stop) nor moves slower than this (0 = off) [m/s];
    nor does it wait at its start when the ego stands where nothing explains it (a green or no
    line ahead, the lead out of reach). Standing and crawling are then planned only where
    something explains them. Why: the stage cost hardly separates
    a crawl from a stop at the line (both burn about idle fuel for the same time), so without
    it the DP crawls at 1-3 m/s towards a red from up to 200 m out, or stops with zero wait
    at every boundary; half a grid step above the ride metrics' creep speed (3 m/s) keeps
    tracking error from reading as creep. When no plan meets it, the problem is solved again
    without it (the floor never makes a problem infeasible)."""
    radar_range_m: float = param(250.0, "m", low=10.0, high=1000.0)
    """Radar range [m]; the gap's upper bound when ``keep_lead_in_range``."""
    gap_margin_m: float = param(1.0, "m", low=0.0, high=20.0)
    """Planned gaps keep this much more than the safe-gap rule (tracking margin over d0) [m]."""
    blocked_time_weight: float = param(0.1, "-", low=0.0, high=1.0)
    """When a standing lead ends the horizon early, the time part of the stage cost is scaled by
    this: arriving sooner behind a standing car saves no trip time [-]."""
    reach_slack_s: float = param(20.0, "s", low=0.0, high=300.0)
    """A predicted lead that stops ends the horizon behind where it is this long before the
    time grid's end, so the last boundary can be reached with time to spare (at the grid's
    very end the ego would have to shadow the creeping lead exactly) [s]."""
    keep_lead_in_range: bool = param(False)
    """Bound the planned gap by the radar range (off: a plan may stop at a red while the
    predicted lead drives on out of range)."""
    backend: str = param("cpu", choices=("auto", "cpu", "cuda", "vulkan", "metal", "numpy"))
    """Kernel backend ("numpy" = the NumPy reference sweep)."""
    precision: str = param("f32", choices=("f32", "f64"))
    """Kernel float precision."""
    sweep: str = param("reach", choices=("reach", "full"))
    """Short-term sweep: "reach" evaluates only the nodes reachable from the measured start
    (``ecotai.kernels.reach``; the same plan), "full" every node of the grid."""
