"""The lead's forecast: the 10 Hz feature history and the predictor that reads it.

The history {speed, acceleration, distance to the lead's next signal (500 m
when none is known within V2I range)} is kept at 10 Hz; samples missed between
sparser observations (a 1 s control period) are filled by linear interpolation
between the two observations. A gap in the radar track (no lead observed)
or a new radar target (another car in the ego's lane: ``LeadObs.vehicle_id``
changed) starts a new history: until it holds Th of samples the forecast is constant
velocity (the predictor is only given complete histories). The forecast is the
lead's present position and speed plus the predicted speed every
``pred_dt_s``; a standing lead is forecast to stand
(``Thresholds.forecast_standing_lead_mps``) unless it stands at a stop line whose
release the ego knows, and a lead moving off such a line is forecast to
accelerate at least gently to the limit (``ecotai.control.release``). The oracle's true future
is injected by whoever simulates the trip (``set_truth``): this module never
runs a simulation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

HISTORY_DT_S = 0.1
NO_SIGNAL_DIST_M = 500.0


@dataclass(frozen=True)
class SignalInfo:
    """A signal as the planner sees it: stop-line position and absolute green windows."""

    position_m: float
    green_windows: tuple[tuple[float, float], ...]
    legal_windows: tuple[tuple[float, float], ...] = ()
    """Absolute intervals in which entering is legal (green or yellow; () when not known)."""

    def green_at(self, t_s: float, end_margin_s: float = 0.0) -> bool:
        """Whether absolute time ``t_s`` [s] lies in a green window less ``end_margin_s`` at its end."""
        return any(a <= t_s <= b - end_margin_s for a, b in self.green_windows)


@dataclass(frozen=True)
class LeadForecast:
    """The lead car now and its predicted speed at now + dt, now + 2 dt, ..."""

    position_m: float
    """Rear-bumper route position now (ego position + measured gap) [m]."""
    speed_mps: float
    """Measured speed now [m/s]."""
    pred_speed_mps: np.ndarray
    """Predicted speed at now + dt·(1, 2, ...) [m/s]."""
    pred_dt_s: float = HISTORY_DT_S
    """Step of ``pred_speed_mps`` [s]."""
    release_s: float | None = None
    """Absolute time [s] a standing lead is forecast to move off its stop line
    (``ecotai.control.release``); None when it is not a release forecast."""


class LeadHistory:
    """The lead's feature rows at 10 Hz, newest last, at most ``n`` of them."""

    def __init__(self, n: int):
        self.n = int(n)
        self.rows: list[tuple[float, float, float]] = []
        self.last_t = -math.inf

    def add(self, t_s: float, row: tuple[float, float, float]) -> None:
        """Append the row observed at t_s, interpolating the 10 Hz samples since the last one."""
        dt = t_s - self.last_t
        if dt < HISTORY_DT_S - 1e-6:
            return
        steps = 1 if not self.rows else int(round(dt / HISTORY_DT_S))
        steps = max(1, min(steps, self.n))
        prev = self.rows[-1] if self.rows else row
        for k in range(1, steps + 1):
            w = k / steps
            self.rows.append(tuple(p + w * (r - p) if math.isfinite(p) and math.isfinite(r) else r
                                   for p, r in zip(prev, row, strict=True)))
        del self.rows[:-self.n]
        self.last_t = t_s

    def clear(self) -> None:
        """Forget every row (the lead left radar range: its next track is a new history)."""
        self.rows = []
        self.last_t = -math.inf

    @property
    def full(self) -> bool:
        """Holds ``n`` rows: a complete predictor input."""
        return len(self.rows) >= self.n

    def array(self) -> np.ndarray:
        """The rows as [k, 3], oldest first."""
        return np.array(self.rows, dtype=float).reshape(-1, 3)


class Forecaster:
    """Lead history + predictor -> ``LeadForecast`` (None without a lead in radar range)."""

    def __init__(self, predictor, n_hist: int, n_pred: int, standing_mps: float, route_signals_m,
                 v2i_range_m: float, oracle: bool = False, green_pass_margin_s: float | None = None,
                 release=None):
        self.pred = predictor
        #: ``ecotai.control.release.LeadRelease`` (None: a standing lead is always forecast to stand)
        self.release = release
        self.history = LeadHistory(n_hist)
        self.n_pred = int(n_pred)
        self.standing_mps = standing_mps
        self.signals_m = tuple(route_signals_m)
        self.v2i_range_m = float(v2i_range_m)
        self.oracle = oracle
        #: The lead is taken to pass a green it reaches at its present speed this long before the
        #: green ends (None: the predictor's forecast is never corrected; see ``through_green``) [s].
        self.green_pass_margin_s = green_pass_margin_s
        self.target_id: str | None = None
        """SUMO id of the car the history belongs to (None when unknown)."""

    def lead_signal_dist(self, obs) -> float:
        """The lead's distance to its next signal stop line, as in the training data: from the
        map, when within V2I range of the *lead*, else NO_SIGNAL_DIST_M [m]. (The ego's own V2I
        list would miss a signal the lead is near but the ego is not.)"""
        if obs.lead is None:
            return NO_SIGNAL_DIST_M
        xl = obs.position_m + obs.lead.gap_m
        ahead = [x - xl for x in self.signals_m if x > xl]
        return float(min(ahead)) if ahead and min(ahead) <= self.v2i_range_m else NO_SIGNAL_DIST_M

    def through_green(self, obs) -> bool:
        """The lead reaches its next signal's stop line at its present speed inside a green window
        of the ego's SPaT, ``green_pass_margin_s`` before it ends: it drives through, so a
        slow-down in the predictor's forecast is dropped (the forecast is at least the present
        speed). Why: the predictor sees the distance to the signal, not its phase, and forecasts
        the mean of the approaches it learned from, part of which met a red; held as a hard gap
        constraint, that slow-down made the plan give up a green the lead (and the ego behind
        it) could make. False without SPaT for that signal (beyond the ego's V2I range)."""
        if self.green_pass_margin_s is None or obs.lead is None or obs.lead.speed_mps < self.standing_mps:
            return False
        xl = obs.position_m + obs.lead.gap_m
        ahead = [s for s in obs.signals if s.position_m > xl]
        nxt = [x for x in self.signals_m if x > xl]
        if not ahead or not nxt:
            return False
        sig = min(ahead, key=lambda s: s.position_m)
        if sig.position_m > min(nxt) + 1e-6:
            return False  # the lead's next signal is not in the ego's SPaT
        t = obs.time_s + (sig.position_m - xl) / float(obs.lead.speed_mps)
        return any(a <= t <= b - self.green_pass_margin_s for a, b in sig.green_windows)

    def observe(self, obs) -> None:
        """Record the lead features of an observation (no lead: the history starts anew)."""
        if obs.lead is None:
            self.history.clear()
            return
        vid = getattr(obs.lead, "vehicle_id", None)
        if vid is not None and vid != self.target_id:
            self.history.clear()  # another car: its own history
            self.target_id = vid
        row = (float(obs.lead.speed_mps), float(obs.lead.accel_mps2), self.lead_signal_dist(obs))
        self.history.add(obs.time_s, row)

    def forecast(self, obs) -> LeadForecast | None:
        """The lead's forecast at this observation."""
        if obs.lead is None:
            return None
        if self.oracle:
            pred = self.pred.predict_at(obs.time_s)
        else:
            if self.history.full:
                pred = np.asarray(self.pred.predict(self.history.array()), float)
            else:  # a new track, shorter than Th: constant velocity
                pred = np.full(self.n_pred, max(float(obs.lead.speed_mps), 0.0))
            if obs.lead.speed_mps < self.standing_mps:
                # a standing lead: when it starts is not in its own history
                pred = np.zeros_like(pred)
            elif self.through_green(obs):
                pred = np.maximum(pred, float(obs.lead.speed_mps))
            # ... but may be in the stop line it stands at, or comes to a stand at
            rel = None if self.release is None else self.release.predict(
                obs, pred, HISTORY_DT_S, self.standing_mps)
            if rel is not None:
                return LeadForecast(position_m=obs.position_m + obs.lead.gap_m,
                                    speed_mps=obs.lead.speed_mps, pred_speed_mps=rel[0],
                                    pred_dt_s=HISTORY_DT_S, release_s=rel[1])
            launch = None if self.release is None else self.release.launch(
                obs, self.history.array(), pred, HISTORY_DT_S, self.standing_mps)
            if launch is not None:
                pred = launch
        return LeadForecast(position_m=obs.position_m + obs.lead.gap_m, speed_mps=obs.lead.speed_mps,
                            pred_speed_mps=pred, pred_dt_s=HISTORY_DT_S)
