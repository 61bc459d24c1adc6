"""Scoring predictors on held-out tracks: RMSE overall and per second of horizon.

Every track long enough for ``Th + Tp`` is cut into windows every
``stride_s``; each predictor forecasts the ``Tp / 0.1 s`` speeds of every
window and the RMSE [m/s] is taken over all windows and horizon steps
(``per_second[k]`` over the steps in ``(k, k + 1]`` s). Constant velocity and
constant acceleration are always scored beside GRU-ED.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from ecotai.predictor.base import DT_S, steps
from ecotai.predictor.baselines import ca_forecast, cv_forecast
from ecotai.predictor.data import Track, check_lengths, make_windows

from ecotai.errors import EcotaiError


@dataclass
class EvalResult:
    """RMSE of each predictor on one ``[Th, Tp]`` window setting."""

    th_s: float
    tp_s: float
    n_windows: int
    n_tracks: int
    n_tracks_skipped: int
    """Tracks shorter than Th + Tp (no window)."""
    rmse_mps: dict[str, float]
    """Predictor name -> RMSE over all windows and steps [m/s]."""
    per_second: dict[str, list[float]]
    """Predictor name -> RMSE over each second of the horizon [m/s] (index 0 = first second)."""
    truth_mps: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 0)))
    """``[N, m]`` true future speeds (for plots)."""
    predictions_mps: dict[str, np.ndarray] = field(repr=False, default_factory=dict)
    """Predictor name -> ``[N, m]`` predicted speeds (for plots)."""
    history_mps: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 0)))
    """``[N, n]`` history speeds (for plots)."""

    def improvement_over_cv(self, name: str = "gru") -> float:
        """Relative RMSE reduction of ``name`` against constant velocity (0.15 = 15 % lower)."""
        return 1.0 - self.rmse_mps[name] / self.rmse_mps["cv"]

    def to_dict(self) -> dict:
        """The JSON form: ``th_s, tp_s, rmse_mps, per_second, n_windows`` and counts."""
        return {"th_s": self.th_s, "tp_s": self.tp_s, "rmse_mps": dict(self.rmse_mps),
                "per_second": {k: list(v) for k, v in self.per_second.items()},
                "per_second_s": list(range(1, len(next(iter(self.per_second.values()))) + 1)),
                "n_windows": self.n_windows, "n_tracks": self.n_tracks,
                "n_tracks_skipped": self.n_tracks_skipped}


def rmse_table(pred: np.ndarray, truth: np.ndarray) -> tuple[float, list[float]]:
    """Overall RMSE and RMSE per second of horizon [m/s] of ``[N, m]`` forecasts."""
    err2 = (np.asarray(pred, np.float64) - np.asarray(truth, np.float64)) ** 2
    per_s = int(round(1.0 / DT_S))
    n_sec = int(np.ceil(err2.shape[1] / per_s))
    per = [float(np.sqrt(err2[:, k * per_s:(k + 1) * per_s].mean())) for k in range(n_sec)]
    return float(np.sqrt(err2.mean())), per


def evaluate_tracks(tracks: list[Track], th_s: float, tp_s: float, gru=None, stride_s: float = 1.0,
                    where: str = "data", extra: dict | None = None) -> EvalResult:
    """Score CV, CA and (if given) GRU-ED — plus any ``extra`` name -> predictor with ``predict_batch``."""
    n, m = steps(th_s, "th_s"), steps(tp_s, "tp_s")
    stride = steps(stride_s, "stride_s")
    usable = check_lengths(tracks, th_s, tp_s, where)
    w = make_windows(usable, n, m, stride, dtype=np.float64)
    if len(w) == 0:
        raise EcotaiError(f"{where}: no window of Th + Tp = {th_s + tp_s:g} s fits the data")
    last_v, last_a = w.history[:, -1, 0], w.history[:, -1, 1]
    preds = {"cv": cv_forecast(last_v, m), "ca": ca_forecast(last_v, last_a, m)}
    if gru is not None:
        if abs(gru.th_s - th_s) > 1e-9 or abs(gru.tp_s - tp_s) > 1e-9:
            raise EcotaiError(f"GRU-ED weights are for Th={gru.th_s:g} s, Tp={gru.tp_s:g} s, not Th={th_s:g} s, Tp={tp_s:g} s")
        preds["gru"] = gru.predict_batch(w.history)
    for name, p in (extra or {}).items():
        preds[name] = p.predict_batch(w.history)
    rmse, per = {}, {}
    for name, p in preds.items():
        rmse[name], per[name] = rmse_table(p, w.future)
    return EvalResult(th_s=float(th_s), tp_s=float(tp_s), n_windows=len(w), n_tracks=len(usable),
                      n_tracks_skipped=len(tracks) - len(usable), rmse_mps=rmse, per_second=per,
                      truth_mps=w.future, predictions_mps=preds, history_mps=w.history[:, :, 0])
