"""The predictor contract: a lead car's feature history in, its future speed out.

History rows are ``(speed_mps, accel_mps2, dist_to_signal_m)`` sampled every
``dt_s`` = 0.1 s, newest last, ``n = th_s / dt_s`` rows. ``predict`` returns the
speeds [m/s] at ``t + dt, ..., t + tp_s`` (``m = tp_s / dt_s`` values), where
``t`` is the time of the newest history row.

``make_predictor`` builds any of the four predictors by name; GRU-ED loads the
shipped weights ``predictor/weights/gru_th{th}_tp{tp}.pt`` unless a path is
given.
"""

from __future__ import annotations

import logging
import math
from typing import Protocol, runtime_checkable

import numpy as np

from ecotai.errors import EcotaiError

#: Sampling period of histories and predictions [s].
DT_S = 0.1
#: Distance to the next signal when no signal is within V2I range [m].
NO_SIGNAL_DIST_M = 500.0
#: Feature columns of a history, in order.
FEATURES = ("speed_mps", "accel_mps2", "dist_to_signal_m")

log = logging.getLogger("ecotai.predictor")


@runtime_checkable
class Predictor(Protocol):
    """Anything that forecasts the lead car's speed from its feature history."""

    name: str
    th_s: float
    tp_s: float
    dt_s: float

    def predict(self, history: np.ndarray) -> np.ndarray:
        """Speeds [m/s] at t+dt ... t+tp_s from a ``[n, 3]`` history (newest last)."""
        ...


def steps(seconds: float, what: str, dt_s: float = DT_S) -> int:
    """Whole number of ``dt_s`` steps in ``seconds``; anything else is a ``ConfigError``-style error."""
    n = seconds / dt_s
    if not math.isfinite(n) or n < 1 or abs(n - round(n)) > 1e-6:
        raise EcotaiError(f"{what} = {seconds!r} s must be a positive multiple of {dt_s} s")
    return int(round(n))


def as_history(history: np.ndarray, n_steps: int, who: str) -> tuple[np.ndarray, bool]:
    """Check a history's shape and keep its last ``n_steps`` rows.

    Returns ``(rows, complete)``: ``complete`` is False when rows are missing
    (fewer than ``n_steps``) or any value is NaN/inf, i.e. when the caller
    should fall back to constant velocity.
    """
    h = np.asarray(history, dtype=np.float64)
    if h.ndim != 2 or h.shape[1] != len(FEATURES):
        raise EcotaiError(
            f"{who}: history must be an array [n, 3] of ({', '.join(FEATURES)}), got shape {h.shape}"
        )
    h = h[-n_steps:]
    complete = h.shape[0] == n_steps and bool(np.isfinite(h).all())
    return h, complete


def last_speed(h: np.ndarray, who: str) -> float:
    """Newest finite speed of a history [m/s] (for the constant-velocity fallback)."""
    ok = np.isfinite(h[:, 0]) if h.size else np.zeros(0, bool)
    if not ok.any():
        raise EcotaiError(f"{who}: history holds no finite speed to predict from")
    return float(max(h[ok, 0][-1], 0.0))


def cv_fallback(h: np.ndarray, m_steps: int, who: str, n_steps: int) -> np.ndarray:
    """Constant-velocity forecast used when a history is incomplete, with a logged warning."""
    v = last_speed(h, who)
    n_bad = int((~np.isfinite(h)).any(axis=1).sum()) + max(n_steps - h.shape[0], 0)
    log.warning("%s: %d of %d history samples missing or NaN; using constant velocity", who, n_bad, n_steps)
    return np.full(m_steps, v)


def make_predictor(kind: str, th_s: float = 5.0, tp_s: float = 5.0, **kw) -> Predictor:
    """Build a predictor by name: ``"cv"``, ``"ca"``, ``"gru"`` or ``"oracle"``.

    ``gru`` accepts ``weights=PATH`` (default: the shipped weights for
    ``[th_s, tp_s]``) and ``device``; ``oracle`` needs ``time_s`` and
    ``speed_mps`` (the lead's true trajectory).
    """
    from ecotai.predictor.baselines import CAPredictor, CVPredictor

    steps(th_s, "th_s")
    steps(tp_s, "tp_s")
    if kind == "cv":
        return CVPredictor(th_s, tp_s, **kw)
    if kind == "ca":
        return CAPredictor(th_s, tp_s, **kw)
    if kind == "gru":
        from ecotai.predictor.gru import GRUPredictor, load_default_gru

        weights = kw.pop("weights", None)
        if weights is None:
            return load_default_gru(th_s, tp_s, **kw)
        p = GRUPredictor.load(weights, **kw)
        if abs(p.th_s - th_s) > 1e-9 or abs(p.tp_s - tp_s) > 1e-9:
            raise EcotaiError(
                f"{weights}: weights are for Th={p.th_s:g} s, Tp={p.tp_s:g} s, not Th={th_s:g} s, Tp={tp_s:g} s"
            )
        return p
    if kind == "oracle":
        from ecotai.predictor.oracle import OraclePredictor

        return OraclePredictor(th_s=th_s, tp_s=tp_s, **kw)
    raise EcotaiError(f"unknown predictor {kind!r} (allowed: cv, ca, gru, oracle)")
