"""Min-max scaling of features and targets to [0, 1], saved with the GRU-ED weights.

Speed and acceleration bounds come from the training windows; distance to the
signal uses its physical range [0, 500 m] (on I-80 it is always 500 m, so a
data range would be empty). The target is the speed change relative to the
newest observed speed, ``v(t + k dt) - v(t)`` [m/s], scaled by its training
range.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from ecotai.predictor.base import NO_SIGNAL_DIST_M

from ecotai.errors import EcotaiError

#: Smallest range a scaled quantity may have (avoids dividing by zero).
_MIN_SPAN = 1e-3


@dataclass(frozen=True)
class MinMaxScaler:
    """Per-feature ``(x - lo) / (hi - lo)`` and the target's ``(dv - lo) / (hi - lo)``."""

    feature_min: tuple[float, float, float]
    """Lower bounds of (speed [m/s], accel [m/s^2], dist [m])."""
    feature_max: tuple[float, float, float]
    """Upper bounds of (speed [m/s], accel [m/s^2], dist [m])."""
    target_min: float
    """Lower bound of the speed change [m/s]."""
    target_max: float
    """Upper bound of the speed change [m/s]."""

    @classmethod
    def fit(cls, history: np.ndarray, future: np.ndarray) -> MinMaxScaler:
        """Bounds from training windows ``history [N, n, 3]`` and ``future [N, m]`` speeds."""
        if history.shape[0] == 0:
            raise EcotaiError("cannot fit the scaler: no training windows")
        flat = history.reshape(-1, history.shape[-1]).astype(np.float64)
        lo = flat.min(axis=0)
        hi = flat.max(axis=0)
        lo[2], hi[2] = 0.0, NO_SIGNAL_DIST_M
        hi = np.maximum(hi, lo + _MIN_SPAN)
        dv = future.astype(np.float64) - history[:, -1:, 0].astype(np.float64)
        tlo, thi = float(dv.min()), float(dv.max())
        thi = max(thi, tlo + _MIN_SPAN)
        return cls(tuple(float(x) for x in lo), tuple(float(x) for x in hi), tlo, thi)

    def transform(self, history: np.ndarray) -> np.ndarray:
        """Scale a ``[..., 3]`` feature array to [0, 1] (values outside the training range fall outside)."""
        lo = np.asarray(self.feature_min, dtype=history.dtype)
        hi = np.asarray(self.feature_max, dtype=history.dtype)
        return (history - lo) / (hi - lo)

    def inverse_transform(self, history: np.ndarray) -> np.ndarray:
        """Undo ``transform``."""
        lo = np.asarray(self.feature_min, dtype=history.dtype)
        hi = np.asarray(self.feature_max, dtype=history.dtype)
        return history * (hi - lo) + lo

    def target_transform(self, dv_mps: np.ndarray) -> np.ndarray:
        """Scale speed changes [m/s] to [0, 1]."""
        return (dv_mps - self.target_min) / (self.target_max - self.target_min)

    def target_inverse(self, y: np.ndarray) -> np.ndarray:
        """Scaled targets back to speed changes [m/s]."""
        return y * (self.target_max - self.target_min) + self.target_min

    def to_dict(self) -> dict:
        """Plain dict (JSON and ``torch.load(weights_only=True)`` safe)."""
        return {"feature_min": list(self.feature_min), "feature_max": list(self.feature_max),
                "target_min": self.target_min, "target_max": self.target_max}

    @classmethod
    def from_dict(cls, d: dict, source: str = "scaler") -> MinMaxScaler:
        """Inverse of ``to_dict``; a malformed dict is an ``EcotaiError``."""
        try:
            fmin = tuple(float(x) for x in d["feature_min"])
            fmax = tuple(float(x) for x in d["feature_max"])
            tmin, tmax = float(d["target_min"]), float(d["target_max"])
        except (KeyError, TypeError, ValueError) as exc:
            raise EcotaiError(f"{source}: malformed scaler ({exc!r})") from None
        if len(fmin) != 3 or len(fmax) != 3 or not all(b > a for a, b in zip(fmin, fmax, strict=True)) or tmax <= tmin:
            raise EcotaiError(f"{source}: malformed scaler (need 3 increasing feature bounds and target bounds)")
        return cls(fmin, fmax, tmin, tmax)
