"""Constant-velocity and constant-acceleration lead-speed predictors.

Both extrapolate from the newest history row (time ``t``): constant velocity
keeps ``v(t)``; constant acceleration returns ``max(v(t) + a(t) * k * dt, 0)``
for ``k = 1 .. m`` (a car does not reverse). Batch versions take the newest
speeds and accelerations of many windows at once (used by the evaluation).
"""

from __future__ import annotations

import numpy as np
from ecotai.predictor.base import DT_S, as_history, cv_fallback, steps


def cv_forecast(last_speed_mps: np.ndarray, m_steps: int) -> np.ndarray:
    """Constant velocity: ``[B] -> [B, m]`` speeds [m/s] (negative inputs clipped at 0)."""
    v = np.maximum(np.asarray(last_speed_mps, dtype=np.float64), 0.0)
    return np.repeat(v[..., None], m_steps, axis=-1)


def ca_forecast(last_speed_mps: np.ndarray, last_accel_mps2: np.ndarray, m_steps: int, dt_s: float = DT_S) -> np.ndarray:
    """Constant acceleration: ``v + a * k * dt`` for k = 1..m, clipped at 0; ``[B] -> [B, m]`` [m/s]."""
    v = np.asarray(last_speed_mps, dtype=np.float64)[..., None]
    a = np.asarray(last_accel_mps2, dtype=np.float64)[..., None]
    k = np.arange(1, m_steps + 1, dtype=np.float64) * dt_s
    return np.maximum(v + a * k, 0.0)


class CVPredictor:
    """Constant velocity: the lead keeps its newest speed for the whole window."""

    name = "cv"

    def __init__(self, th_s: float = 5.0, tp_s: float = 5.0, dt_s: float = DT_S):
        self.th_s, self.tp_s, self.dt_s = float(th_s), float(tp_s), float(dt_s)
        self.n_steps = steps(th_s, "th_s", dt_s)
        self.m_steps = steps(tp_s, "tp_s", dt_s)

    def predict(self, history: np.ndarray) -> np.ndarray:
        """Speeds [m/s] at t+dt ... t+tp_s."""
        h, complete = as_history(history, self.n_steps, self.name)
        if not complete:
            return cv_fallback(h, self.m_steps, self.name, self.n_steps)
        return cv_forecast(h[-1, 0], self.m_steps)


class CAPredictor(CVPredictor):
    """Constant acceleration from the newest speed and acceleration, speed clipped at 0."""

    name = "ca"

    def predict(self, history: np.ndarray) -> np.ndarray:
        """Speeds [m/s] at t+dt ... t+tp_s."""
        h, complete = as_history(history, self.n_steps, self.name)
        if not complete:
            return cv_fallback(h, self.m_steps, self.name, self.n_steps)
        return ca_forecast(h[-1, 0], h[-1, 1], self.m_steps, self.dt_s)
