"""Ride-quality metrics of one trip from its 0.1 s trace: acceleration extremes, comfort, creeping.

Pure NumPy on plain arrays (the co-simulation's trace), so each metric is
testable on synthetic traces. Applied to every controller (the baseline too),
with the same comfort bounds.

- ``max_accel_mps2`` / ``max_decel_mps2``: the largest acceleration and the
  largest deceleration (a positive number) of the plant's 10 Hz acceleration
  trace after a centred moving average over ``smoothing_s`` (0.5 s = 5 samples;
  it removes single-step spikes of gear shifts and the PI driver, not braking).
- ``comfort_exceed_s``: time during which that smoothed acceleration lies
  beyond the comfort bounds (``accel > comfort_accel + tol`` or
  ``-accel > comfort_decel + tol``), except at steps where a named emergency
  rule of the supervisor (``Command.override`` in ``emergency_rules``) was
  active at the step or within the preceding ``emergency_hold_s``.
- ``creep_time_s``: time of the steps at which the ego *creeps*: all of
    1. it moves slowly: ``stop_speed_mps < v < creep_speed_mps`` (3 m/s);
    2. it is not launching: its smoothed acceleration is below
       ``launch_accel_mps2`` (a start from standstill passes through 0-3 m/s);
    3. no standing or slow obstacle explains it: no lead slower than
       ``slow_lead_mps`` within ``explain_gap_m`` (radar gap, bumper to bumper);
    4. no closed stop line explains it: no signal showing red or yellow at that
       time whose stop line lies within ``explain_line_m`` ahead of the front
       bumper, and no stop sign not yet served (no stop below ``stop_speed_mps``
       within ``stop_zone_m`` before its line so far) within ``explain_line_m``
       ahead, and the supervisor is not holding it short of a permissive green's
       line (``permissive_yield``: a priority car has the junction, so that line is
       closed to the ego for the time).
- ``overrides``: per supervisor rule, how often it became active (a run of
  consecutive steps with the same ``Command.override`` counts once).
- ``min_gap_driving_m``: the smallest radar gap at the steps where the ego moves
  (``v > stop_speed_mps``); None when it never had a lead while moving. The summary's
  ``min_gap_m`` counts every step: at a line, cars of other approaches that cross or turn in
  in front of the standing ego come 1.3–3.6 m close without the ego closing on them, and the
  radar reports each as the lead for a step. The gap the ego keeps is the one it drives at.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ecotai import spat
from ecotai.config import param
from ecotai.control.supervisor import EMERGENCIES, PERMISSIVE_STOP, PERMISSIVE_YIELD

#: Supervisor rules that may exceed the comfort bounds (the supervisor's emergencies).
EMERGENCY_RULES: tuple[str, ...] = EMERGENCIES


@dataclass(frozen=True)
class RideSettings:
    """Thresholds of the ride metrics (see the module docstring for the definitions)."""

    smoothing_s: float = param(0.5, "s", low=0.1, high=5.0)
    """Width of the centred moving average over the plant's acceleration: long enough to drop
    single 0.1 s spikes (gear shifts, tracking transients), short against a braking manoeuvre [s]."""
    comfort_tol_mps2: float = param(0.05, "m/s^2", low=0.0, high=1.0)
    """Tolerance above a comfort bound before a step counts as exceeding it: the plant tracks the
    plan's bound-limited profile with a small PI overshoot [m/s^2]."""
    emergency_hold_s: float = param(1.0, "s", low=0.0, high=10.0)
    """How long after an emergency override the braking it started is still excused (the
    plant's speed lags the command) [s]."""
    creep_speed_mps: float = param(3.0, "m/s", low=0.5, high=10.0)
    """Moving below this speed counts as slow (the issue's creeping: 1-3 m/s between greens) [m/s]."""
    launch_accel_mps2: float = param(0.5, "m/s^2", low=0.05, high=3.0)
    """At or above this acceleration a slow ego is starting, not creeping [m/s^2]."""
    slow_lead_mps: float = param(4.0, "m/s", low=0.0, high=15.0)
    """A lead slower than this is a standing or slow obstacle (creep speed plus 1 m/s, so that
    following a lead that crawls just above the creep speed is explained) [m/s]."""
    explain_gap_m: float = param(20.0, "m", low=0.0, high=200.0)
    """A slow lead this close (bumper to bumper) explains slow driving: the standstill gap plus a
    few metres of closing in [m]."""
    explain_line_m: float = param(15.0, "m", low=0.0, high=200.0)
    """A closed stop line this close ahead explains slow driving: a comfortable stop from 3 m/s
    ends within a few metres, plus the setback before the line [m]."""


@dataclass(frozen=True)
class RideMetrics:
    """The ride metrics of one trip (summary keys; see the module docstring)."""

    max_accel_mps2: float | None
    max_decel_mps2: float | None
    comfort_exceed_s: float
    creep_time_s: float
    overrides: dict[str, int]
    min_gap_driving_m: float | None = None

    def summary(self) -> dict:
        """The summary keys of ``simulate --json`` / the recording's run/summary."""
        return {"max_accel_mps2": self.max_accel_mps2, "max_decel_mps2": self.max_decel_mps2,
                "comfort_exceed_s": self.comfort_exceed_s, "creep_time_s": self.creep_time_s,
                "overrides": dict(self.overrides), "min_gap_driving_m": self.min_gap_driving_m}


def smooth(values: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average over ``window`` samples (shrinking at the ends); NaN-free input."""
    x = np.asarray(values, dtype=float)
    if window <= 1 or len(x) == 0:
        return x.copy()
    c = np.concatenate(([0.0], np.cumsum(x)))
    n = len(x)
    lo = np.clip(np.arange(n) - window // 2, 0, n)
    hi = np.clip(np.arange(n) + (window - window // 2), 0, n)
    return (c[hi] - c[lo]) / (hi - lo)


def count_overrides(overrides: Sequence[str | None]) -> dict[str, int]:
    """Per rule: how many runs of consecutive steps carried it."""
    out: dict[str, int] = {}
    prev = None
    for rule in overrides:
        if rule is not None and rule != prev:
            out[rule] = out.get(rule, 0) + 1
        prev = rule
    return out


def _emergency_mask(overrides: Sequence[str | None], n: int, hold: int, rules: tuple[str, ...]) -> np.ndarray:
    em = np.zeros(n, dtype=bool)
    for k, rule in enumerate(overrides[:n]):
        if rule in rules:
            em[k:k + hold + 1] = True
    return em


def _closed_line_near(time_s, position_m, speed_mps, signals, stop_signs, stop_zone_m, stop_speed_mps,
                      explain_m) -> np.ndarray:
    """Per step: a red/yellow signal line or an unserved stop-sign line within ``explain_m`` ahead."""
    n = len(time_s)
    near = np.zeros(n, dtype=bool)
    for sig in signals:
        ahead = (position_m <= sig.position_m) & (sig.position_m - position_m <= explain_m)
        for k in np.nonzero(ahead)[0]:
            if spat.signal_state(sig, float(time_s[k])) != "G":
                near[k] = True
    for stop in stop_signs:
        line = stop.position_m
        stopped = (line - stop_zone_m <= position_m) & (position_m <= line + 1e-6) & (speed_mps <= stop_speed_mps)
        served = np.cumsum(stopped) > 0
        ahead = (position_m <= line) & (line - position_m <= explain_m)
        near |= ahead & ~served
    return near


def ride_metrics(time_s, position_m, speed_mps, accel_mps2, gap_m, lead_speed_mps, *, signals=(), stop_signs=(),
                 stop_zone_m: float = 5.0, stop_speed_mps: float = 0.1, comfort_accel_mps2: float,
                 comfort_decel_mps2: float, overrides: Sequence[str | None] = (),
                 emergency_rules: tuple[str, ...] = EMERGENCY_RULES, settings: RideSettings = RideSettings(),
                 dt_s: float = 0.1) -> RideMetrics:
    """The ride metrics of a trace sampled every ``dt_s`` (see the module docstring).

    Args:
        time_s, position_m, speed_mps, accel_mps2: the ego's trace (front-bumper route position).
        gap_m, lead_speed_mps: radar gap and lead speed per step (NaN without a lead).
        signals, stop_signs: the scenario's ``Signal`` / ``StopSign`` objects (stop lines).
        comfort_accel_mps2, comfort_decel_mps2: the comfort bounds (decel positive).
        overrides: per step, the command's supervisor rule (None when no rule changed it).
    """
    t = np.asarray(time_s, dtype=float)
    n = len(t)
    ov = list(overrides) + [None] * max(0, n - len(overrides))
    counts = count_overrides(ov)
    if n == 0:
        return RideMetrics(None, None, 0.0, 0.0, counts)
    x = np.asarray(position_m, dtype=float)
    v = np.asarray(speed_mps, dtype=float)
    a = smooth(np.nan_to_num(np.asarray(accel_mps2, dtype=float)), max(1, round(settings.smoothing_s / dt_s)))
    gap = np.asarray(gap_m, dtype=float)
    vl = np.asarray(lead_speed_mps, dtype=float)
    em = _emergency_mask(ov, n, round(settings.emergency_hold_s / dt_s), emergency_rules)
    beyond = ((a > comfort_accel_mps2 + settings.comfort_tol_mps2)
              | (-a > comfort_decel_mps2 + settings.comfort_tol_mps2))
    slow = (v > stop_speed_mps) & (v < settings.creep_speed_mps) & (a < settings.launch_accel_mps2)
    with np.errstate(invalid="ignore"):
        obstacle = np.isfinite(gap) & (gap <= settings.explain_gap_m) & (vl < settings.slow_lead_mps)
    line = _closed_line_near(t, x, v, signals, stop_signs, stop_zone_m, stop_speed_mps, settings.explain_line_m)
    line |= np.array([rule in (PERMISSIVE_YIELD, PERMISSIVE_STOP) for rule in ov[:n]], dtype=bool)
    creep = slow & ~obstacle & ~line
    driving = np.isfinite(gap) & (v > stop_speed_mps)
    return RideMetrics(min_gap_driving_m=float(gap[driving].min()) if driving.any() else None,
                       max_accel_mps2=float(max(0.0, a.max())), max_decel_mps2=float(max(0.0, -a.min())),
                       comfort_exceed_s=round(float(np.count_nonzero(beyond & ~em)) * dt_s, 1),
                       creep_time_s=round(float(np.count_nonzero(creep)) * dt_s, 1), overrides=counts)
