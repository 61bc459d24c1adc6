"""When a standing lead moves off: a lead standing at a stop line whose release the ego knows.

A standing lead is forecast to stand (``Thresholds.forecast_standing_lead_mps``):
its own history does not say when it starts. But a lead standing at the head of a
queue, or a few cars back, at a signal whose green onset the ego's SPaT reports,
or at a stop sign's line, moves off within seconds of a time the ego can tell: the
green onset plus a start-up delay per car ahead of it, or a stop sign's dwell.
Forecast to stand there, a lead 200 m ahead made the planner end its horizon
behind it and, at ``PlannerSettings.blocked_time_weight``, coast slowly towards a
car that had left long before the ego arrived.

The release forecast (the lead stands until the release, then accelerates at
``launch_accel_mps2`` up to the speed limit at its position) is used only while the
ego cannot come to depend on it: moving, at its present speed it reaches the lead's
stop position (less the standstill gap) at least ``arrival_slack_s`` after the
release, and one control period from now it could still stop there at the comfort
deceleration. If the lead stays (cross traffic at the stop, a blocked exit), the
next observations show the release passing, the conditions fail while a
comfortable stop is still possible, and the lead is forecast to stand again. A
standing ego keeps the standing forecast: it starts when the lead is seen to move.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ecotai.config import param


@dataclass(frozen=True)
class ReleaseSettings:
    """How a standing lead's release from a stop line is forecast."""

    enabled: bool = param(True)
    """Forecast a lead standing at a stop line to move off at its release (off: it is forecast
    to stand until it is seen to move) [-]."""
    car_spacing_m: float = param(7.5, "m", low=3.0, high=20.0)
    """Queue spacing per car (a car's length plus its standstill gap): a lead whose rear stands
    k spacings or more before the line has k cars ahead of it [m]."""
    max_cars_ahead: int = param(2, "-", low=0, high=10)
    """A lead with more cars ahead of it in the queue is forecast to stand (the release of a
    long queue is too uncertain to plan an approach on) [-]."""
    signal_startup_s: float = param(2.0, "s", low=0.0, high=10.0)
    """The head of a queue at a signal moves off this long after the green onset (reaction
    and start-up) [s]."""
    queue_headway_s: float = param(1.5, "s", low=0.0, high=10.0)
    """Each car further back in the queue moves off this much later (the start-up wave) [s]."""
    stop_sign_wait_s: float = param(2.0, "s", low=0.0, high=30.0)
    """A lead standing at a stop sign's line moves off this long from now: its dwell
    (SUMO's ``jmStopSignWait`` = 1 s) and reaction. Cross traffic holds it longer; the next
    observation, still standing, moves the release on [s]."""
    launch_accel_mps2: float = param(1.0, "m/s^2", low=0.1, high=5.0)
    """Forecast acceleration of the lead from its release up to the speed limit at its
    position: a gentle start, below a human's typical 1.5-2 m/s^2, so the forecast does not
    pull the plan closer than the lead really goes [m/s^2]."""
    arrival_slack_s: float = param(5.0, "s", low=0.0, high=60.0)
    """The release forecast is used only when the ego, at its present speed, reaches the lead's
    stop position at least this long after the release. When the lead stays and the slack
    runs out, the ego is at least this many seconds of driving away: a stop behind the lead
    then needs at most (speed / (2 x slack)) deceleration [s]."""


class LeadRelease:
    """The release time and release forecast of a standing lead at a stop line."""

    def __init__(self, settings: ReleaseSettings, stop_signs_m: Sequence[float],
                 speed_limit_at: Callable[[float], float], d0_m: float,
                 comfort_decel_mps2: float, control_period_s: float, ego_standing_mps: float):
        self.settings = settings
        self.ego_standing_mps = float(ego_standing_mps)
        self.stop_signs_m = tuple(float(x) for x in stop_signs_m)
        self.speed_limit_at = speed_limit_at
        self.d0_m = float(d0_m)
        self.decel = float(comfort_decel_mps2)
        self.period_s = float(control_period_s)

    def _cars_ahead(self, line_m: float, lead_rear_m: float) -> int | None:
        """Cars ahead of the lead in the queue at the line (None: not queued at it)."""
        d = line_m - lead_rear_m
        if d < 0.5 * self.settings.car_spacing_m:
            return None  # its front is past the line: standing in the junction, reason unknown
        k = int(d // self.settings.car_spacing_m)
        return k if k <= self.settings.max_cars_ahead else None

    def _line_ahead(self, x_m: float, signals):
        """The next stop line ahead of a car whose rear is at ``x_m`` and within the queue span
        (``max_cars_ahead`` + 1 spacings): (line position [m], its ``SignalObs`` or None for a stop
        sign, cars ahead of the car in its queue); None when none is near or the car is not
        queued at it."""
        s = self.settings
        span = (s.max_cars_ahead + 1) * s.car_spacing_m
        sig = min((g for g in signals if g.position_m > x_m), key=lambda g: g.position_m, default=None)
        stop = min((x for x in self.stop_signs_m if x > x_m), default=None)
        if sig is not None and (stop is None or sig.position_m <= stop):
            line, sig_obs = sig.position_m, sig
        elif stop is not None:
            line, sig_obs = stop, None
        else:
            return None
        k = self._cars_ahead(line, x_m) if line - x_m <= span else None
        return None if k is None else (line, sig_obs, k)

    def release_time_s(self, now_s: float, lead_rear_m: float, signals) -> float | None:
        """Absolute time [s] the lead standing with its rear at ``lead_rear_m`` moves off: at the
        next stop line ahead of it, if it queues there; None when unknown (no line near, too
        many cars ahead, the line's state not in SPaT, or a green that should already have
        released it)."""
        s = self.settings
        line = self._line_ahead(lead_rear_m, signals)
        if line is None:
            return None
        _, sig, k = line
        if sig is None:  # a stop sign: each car ahead stops and waits in turn
            return now_s + s.stop_sign_wait_s * (k + 1)
        onset = next((a for a, b in sig.green_windows if b > now_s), None)
        if onset is None:
            return None
        release = onset + s.signal_startup_s + k * s.queue_headway_s
        return release if release > now_s else None  # released, yet standing: reason unknown

    def can_stop(self, ego_speed_mps: float, room_m: float) -> bool:
        """One control period of driving at ``ego_speed_mps`` and a stop at the comfort
        deceleration fit in ``room_m`` [m]."""
        v = max(float(ego_speed_mps), 0.0)
        return v * self.period_s + v * v / (2.0 * self.decel) <= room_m

    def usable(self, now_s: float, release_s: float, room_m: float, ego_speed_mps: float) -> bool:
        """The release may shape the plan: the ego moves, at its present speed covers the
        ``room_m`` to the lead's stop position (less the standstill gap) ``arrival_slack_s``
        after the release, and can still stop there at the comfort deceleration one control
        period from now."""
        v = float(ego_speed_mps)
        if v < self.ego_standing_mps or room_m <= 0:
            return False
        if now_s + room_m / v < release_s + self.settings.arrival_slack_s:
            return False
        return self.can_stop(v, room_m)

    def predict(self, obs, pred_mps: np.ndarray, dt_s: float, standing_mps: float
                ) -> tuple[np.ndarray, float] | None:
        """(forecast speeds, release time) when the lead stands, or is forecast to come to a
        stand within ``pred_mps`` (speeds at now + dt·(1, 2, ...)), at a stop line whose
        release is known and usable; None otherwise (the forecast stands as it is). Until it
        stands the forecast is ``pred_mps``; from the release on, ``launch_accel_mps2`` up to
        the speed limit at its stop position, long enough to reach it."""
        if not self.settings.enabled or obs.lead is None:
            return None
        now = obs.time_s
        rear = obs.position_m + obs.lead.gap_m
        pred = np.asarray(pred_mps, float)
        if obs.lead.speed_mps < standing_mps:
            i_stop, x_stop = 0, rear
        else:
            low = np.nonzero(pred < standing_mps)[0]
            if not low.size:
                return None
            i_stop = int(low[0]) + 1
            v = np.concatenate([[max(float(obs.lead.speed_mps), 0.0)], pred[:i_stop]])
            x_stop = rear + float(np.sum(0.5 * (v[1:] + v[:-1]))) * dt_s
        t_stop = now + i_stop * dt_s
        rel = self.release_time_s(t_stop, x_stop, obs.signals)
        if rel is None or not self.usable(now, rel, x_stop - obs.position_m - self.d0_m, obs.speed_mps):
            return None
        cap = float(self.speed_limit_at(x_stop))
        t_end = rel - now + cap / self.settings.launch_accel_mps2 + dt_s
        n = max(len(pred), int(math.ceil(t_end / dt_s)))
        t = dt_s * np.arange(1, n + 1)
        out = np.clip(self.settings.launch_accel_mps2 * (t - (rel - now)), 0.0, cap)
        out[:i_stop] = pred[:i_stop]
        return out, rel

    def _released_from(self, x_m: float, now_s: float, signals) -> bool:
        """A car that stood with its rear at ``x_m`` queued at a line that has released it: a stop
        sign's, or a signal's green now."""
        line = self._line_ahead(x_m, signals)
        if line is None:
            return False
        sig = line[1]
        return sig is None or any(a <= now_s <= b for a, b in sig.green_windows)

    def launch(self, obs, history: np.ndarray, pred_mps: np.ndarray, dt_s: float,
               standing_mps: float) -> np.ndarray | None:
        """Forecast speeds [m/s] at now + dt·(1, 2, ...) of a lead moving off a stop line: it
        stood, within its feature ``history`` ([k, 3] at ``dt_s``, newest last), queued at a line
        that has released it (a stop sign, a signal green now). The forecast is at least
        ``launch_accel_mps2`` from its present speed up to the speed limit at its position
        (the predictor's start-up is the mean of the starts it learned from and is held
        beyond Tp: a lead plateauing at a walking pace, which made the plan crawl to the next
        line behind it), long enough to reach the limit; used only while the ego could stop
        behind the lead's present position should it stop again (``can_stop``). None when it is
        not launching."""
        if not self.settings.enabled or obs.lead is None or len(history) < 2:
            return None
        v_hist = np.asarray(history, float)[:, 0]
        stood = np.nonzero(v_hist < standing_mps)[0]
        v_now = float(obs.lead.speed_mps)
        if not stood.size or v_now < standing_mps:
            return None
        j = int(stood[-1])
        rear = obs.position_m + obs.lead.gap_m
        x_stand = rear - float(np.sum(0.5 * (v_hist[j + 1:] + v_hist[j:-1]))) * dt_s
        cap = float(self.speed_limit_at(rear))
        if v_now >= cap or not self._released_from(x_stand, obs.time_s, obs.signals):
            return None
        if not self.can_stop(obs.speed_mps, obs.lead.gap_m - self.d0_m):
            return None
        pred = np.asarray(pred_mps, float)
        n = max(len(pred), int(math.ceil((cap - v_now) / self.settings.launch_accel_mps2 / dt_s)) + 1)
        ramp = np.minimum(v_now + self.settings.launch_accel_mps2 * dt_s * np.arange(1, n + 1), cap)
        out = ramp.copy()
        out[:len(pred)] = np.maximum(pred, ramp[:len(pred)])
        return out
