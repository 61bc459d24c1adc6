"""Constant-velocity / constant-acceleration math, the oracle, NaN fallback, make_predictor."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from ecotai.predictor import (
    CAPredictor,
    CVPredictor,
    OraclePredictor,
    ca_forecast,
    cv_forecast,
    make_predictor,
)

from ecotai.errors import EcotaiError


def _hist(n=50, v=12.0, a=0.5):
    return np.column_stack([np.linspace(v - 1, v, n), np.full(n, a), np.full(n, 500.0)])


def test_cv_repeats_last_speed():
    out = CVPredictor(5, 5).predict(_hist(v=12.0))
    assert out.shape == (50,)
    np.testing.assert_allclose(out, 12.0, rtol=0, atol=1e-12)


def test_ca_exact_ramp_and_clip_at_zero():
    out = CAPredictor(5, 5).predict(_hist(v=12.0, a=0.5))
    np.testing.assert_allclose(out, 12.0 + 0.5 * 0.1 * np.arange(1, 51), rtol=0, atol=1e-12)
    out = CAPredictor(5, 10).predict(_hist(v=2.0, a=-1.0))
    k = np.arange(1, 101) * 0.1
    np.testing.assert_allclose(out, np.maximum(2.0 - k, 0.0), atol=1e-12)
    assert out[19] == pytest.approx(0.0) and out[-1] == 0.0 and out[9] == pytest.approx(1.0)


def test_batch_forms_match_single():
    v, a = np.array([3.0, 0.0, 20.0]), np.array([-1.0, 2.0, 0.3])
    cv, ca = cv_forecast(v, 7), ca_forecast(v, a, 7)
    assert cv.shape == ca.shape == (3, 7)
    np.testing.assert_allclose(cv[2], 20.0)
    np.testing.assert_allclose(ca[1], 2.0 * 0.1 * np.arange(1, 8))
    np.testing.assert_allclose(ca[0], np.maximum(3.0 - 0.1 * np.arange(1, 8), 0))


def test_nan_and_short_history_fall_back_to_cv_with_warning(caplog):
    h = _hist(v=9.0, a=2.0)
    h[10, 1] = np.nan
    with caplog.at_level(logging.WARNING, logger="ecotai.predictor"):
        out = CAPredictor(5, 5).predict(h)
    np.testing.assert_allclose(out, 9.0)
    assert "constant velocity" in caplog.text
    out = CAPredictor(5, 5).predict(_hist(n=20, v=7.0, a=2.0))
    np.testing.assert_allclose(out, 7.0)
    h = _hist(v=9.0)
    h[-1, 0] = np.nan  # newest speed missing: the newest finite one is used
    np.testing.assert_allclose(CVPredictor(5, 5).predict(h), h[-2, 0])


def test_bad_history_shape_and_no_speed_raise():
    with pytest.raises(EcotaiError, match="shape"):
        CVPredictor(5, 5).predict(np.zeros((50, 2)))
    with pytest.raises(EcotaiError, match="no finite speed"):
        CVPredictor(5, 5).predict(np.full((50, 3), np.nan))
    with pytest.raises(EcotaiError, match="multiple"):
        CVPredictor(5.05, 5)


def test_oracle_interpolates_and_holds_last():
    t = np.arange(0, 20.01, 0.5)
    v = 2.0 * t
    o = OraclePredictor(t, v, th_s=5, tp_s=5)
    np.testing.assert_allclose(o.predict_at(3.0), 2.0 * (3.0 + 0.1 * np.arange(1, 51)), atol=1e-9)
    np.testing.assert_allclose(o.predict_at(19.0)[-1], 40.0)
    with pytest.raises(EcotaiError):
        o.predict(None)
    with pytest.raises(EcotaiError, match="increasing"):
        OraclePredictor([0, 1, 1], [0, 1, 2])


def test_make_predictor_kinds():
    assert make_predictor("cv", 5, 10).predict(_hist()).shape == (100,)
    assert make_predictor("ca").name == "ca"
    assert make_predictor("oracle", time_s=[0, 1], speed_mps=[1, 1]).name == "oracle"
    with pytest.raises(EcotaiError, match="unknown predictor"):
        make_predictor("lstm")
