"""Oracle predictor: the lead car's true future speed, for upper bounds in simulation.

It is built from the lead's whole trajectory (the lead does not react to the
ego car, so its trajectory can be simulated ahead of time) and answers with
the true speeds at ``t + dt ... t + tp_s``, linearly interpolated; after the
end of the trajectory it holds the last speed.
"""

from __future__ import annotations

import numpy as np
from ecotai.predictor.base import DT_S, steps

from ecotai.errors import EcotaiError


class OraclePredictor:
    """Perfect foresight from a known trajectory ``(time_s, speed_mps)``."""

    name = "oracle"

    def __init__(self, time_s: np.ndarray, speed_mps: np.ndarray, th_s: float = 5.0, tp_s: float = 5.0,
                 dt_s: float = DT_S):
        t = np.asarray(time_s, dtype=np.float64).ravel()
        v = np.asarray(speed_mps, dtype=np.float64).ravel()
        if t.size < 1 or t.shape != v.shape:
            raise EcotaiError(f"oracle: time_s and speed_mps must be equal-length, non-empty (got {t.size}, {v.size})")
        if not (np.isfinite(t).all() and np.isfinite(v).all()):
            raise EcotaiError("oracle: time_s and speed_mps must be finite")
        if t.size > 1 and np.any(np.diff(t) <= 0):
            raise EcotaiError("oracle: time_s must be strictly increasing")
        self.time_s, self.speed_mps = t, v
        self.th_s, self.tp_s, self.dt_s = float(th_s), float(tp_s), float(dt_s)
        self.m_steps = steps(tp_s, "tp_s", dt_s)

    def predict_at(self, t_s: float) -> np.ndarray:
        """True speeds [m/s] at ``t_s + dt ... t_s + tp_s``."""
        tq = float(t_s) + np.arange(1, self.m_steps + 1) * self.dt_s
        return np.interp(tq, self.time_s, self.speed_mps)

    def predict(self, history: np.ndarray | None = None, t_s: float | None = None) -> np.ndarray:
        """Same as ``predict_at(t_s)``; the history is ignored, the time is required."""
        if t_s is None:
            raise EcotaiError("oracle: predict needs the current time (use predict_at(t_s))")
        return self.predict_at(t_s)
