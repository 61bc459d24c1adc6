"""Lead-speed predictors: constant velocity, constant acceleration, GRU-ED, oracle.

Each predictor takes the lead car's feature history (speed [m/s], acceleration
[m/s^2], distance to the next signal [m], 500 m when none is within V2I
range) sampled at 10 Hz over Th seconds and returns its speed over the next Tp
seconds. Imports only numpy and torch; torch is imported on first use of the
GRU-ED names (``GRUPredictor``, ``load_default_gru``), so ``import
ecotai.predictor`` stays cheap.

    >>> from ecotai.predictor import make_predictor
    >>> p = make_predictor("gru", th_s=5, tp_s=5)   # shipped weights
    >>> speeds = p.predict(history)                  # history [50, 3] -> speeds [50]
"""

from __future__ import annotations

from ecotai.predictor.base import DT_S, FEATURES, NO_SIGNAL_DIST_M, Predictor, make_predictor
from ecotai.predictor.baselines import CAPredictor, CVPredictor, ca_forecast, cv_forecast
from ecotai.predictor.oracle import OraclePredictor

__all__ = [
    "DT_S", "FEATURES", "NO_SIGNAL_DIST_M", "Predictor", "make_predictor",
    "CVPredictor", "CAPredictor", "cv_forecast", "ca_forecast", "OraclePredictor",
    "GRUPredictor", "GRUED", "load_default_gru", "default_weights_path", "shipped_windows",
]

_LAZY = {"GRUPredictor", "GRUED", "load_default_gru", "default_weights_path", "shipped_windows"}


def __getattr__(name: str):
    if name in _LAZY:
        from ecotai.predictor import gru

        return getattr(gru, name)
    raise AttributeError(f"module 'ecotai.predictor' has no attribute {name!r}")
