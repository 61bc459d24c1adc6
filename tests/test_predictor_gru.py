"""GRU-ED: shapes, scaler round trip, save/load, bad weights, a tiny training run, shipped weights."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from ecotai.predictor import make_predictor
from ecotai.predictor.data import NGSIM_SUBDIR, load_tracks, split_by_vehicle
from ecotai.predictor.evaluate import evaluate_tracks
from ecotai.predictor.gru import (
    GRUED,
    GRUPredictor,
    default_weights_path,
    load_default_gru,
    shipped_windows,
)
from ecotai.predictor.scaler import MinMaxScaler
from ecotai.predictor.train import TrainConfig, train_gru
from predictor_helpers import write_pair

from ecotai.errors import EcotaiError


def _tiny(th=1.0, tp=2.0, seed=0) -> GRUPredictor:
    torch.manual_seed(seed)
    n, m = int(th * 10), int(tp * 10)
    model = GRUED(n, m, hidden=8, frame_steps=5)
    scaler = MinMaxScaler((0.0, -3.0, 0.0), (30.0, 3.0, 500.0), -5.0, 5.0)
    return GRUPredictor(model, scaler, th, tp, meta={"note": "tiny"})


def test_model_shapes():
    model = GRUED(50, 100, hidden=16, frame_steps=5)
    assert model(torch.rand(4, 50, 3)).shape == (4, 100)
    with pytest.raises(EcotaiError, match="multiples"):
        GRUED(52, 50)


def test_scaler_round_trip_and_fit():
    rng = np.random.default_rng(0)
    h = np.stack([rng.uniform(0, 25, (30, 50)), rng.uniform(-2, 2, (30, 50)), np.full((30, 50), 500.0)], -1)
    f = rng.uniform(0, 25, (30, 20))
    s = MinMaxScaler.fit(h, f)
    x = s.transform(h)
    assert x.min() == pytest.approx(0.0) and x.max() == pytest.approx(1.0)
    np.testing.assert_allclose(x[..., 2], 1.0)  # dist scaled by its physical range
    np.testing.assert_allclose(s.inverse_transform(x), h, atol=1e-9)
    dv = f - h[:, -1:, 0]
    y = s.target_transform(dv)
    assert y.min() == pytest.approx(0.0) and y.max() == pytest.approx(1.0)
    np.testing.assert_allclose(s.target_inverse(y), dv, atol=1e-9)
    assert MinMaxScaler.from_dict(json.loads(json.dumps(s.to_dict()))) == s
    with pytest.raises(EcotaiError, match="malformed scaler"):
        MinMaxScaler.from_dict({"feature_min": [0, 0, 0]})


def test_predict_shape_clip_and_fallback():
    p = _tiny()
    h = np.column_stack([np.full(10, 0.01), np.zeros(10), np.full(10, 500.0)])
    out = p.predict(h)
    assert out.shape == (20,) and np.all(out >= 0)
    h[3, 0] = np.nan
    np.testing.assert_allclose(p.predict(h), 0.01)
    batch = p.predict_batch(np.repeat(h[None, :, :], 3, 0).clip(0, None) + 5.0)
    assert batch.shape == (3, 20)


def test_save_load_round_trip(tmp_path):
    p = _tiny()
    path = p.save(tmp_path / "w.pt")
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["config"]["th_s"] == 1.0 and meta["scaler"]["target_max"] == 5.0 and meta["meta"]["note"] == "tiny"
    q = GRUPredictor.load(path)
    h = np.column_stack([np.linspace(5, 8, 10), np.full(10, 0.3), np.full(10, 120.0)])
    np.testing.assert_allclose(q.predict(h), p.predict(h), atol=1e-6)
    assert q.scaler == p.scaler


def test_missing_and_corrupt_weights(tmp_path):
    with pytest.raises(EcotaiError, match="not found"):
        GRUPredictor.load(tmp_path / "nope.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(EcotaiError, match="not a readable"):
        GRUPredictor.load(bad)
    torch.save({"format": "ecotai-gru-ed/1", "config": {"th_s": 1.0}}, tmp_path / "half.pt")
    with pytest.raises(EcotaiError, match="corrupt"):
        GRUPredictor.load(tmp_path / "half.pt")
    with pytest.raises(EcotaiError, match="no shipped GRU-ED weights"):
        load_default_gru(7, 3)
    with pytest.raises(EcotaiError, match="weights are for"):
        make_predictor("gru", 5, 5, weights=_tiny().save(tmp_path / "t.pt"))


def test_tiny_training_run_is_seeded_and_learns(tmp_path):
    for i in range(12):
        write_pair(tmp_path / f"syn_f{2 * i}_l{2 * i + 1}.csv", n=300, seed=i)
    tracks = load_tracks(tmp_path)
    cfg = TrainConfig(th_s=2, tp_s=2, hidden=8, epochs=3, patience=3, stride_s=0.5, seed=3, lr=1e-2)
    events = []
    p1, rep = train_gru(tracks, cfg, progress=events.append)
    p2, _ = train_gru(tracks, cfg)
    assert len(events) == len(rep.val_rmse_mps) >= 1 and rep.best_epoch >= 1
    assert rep.n_test_tracks > 0 and rep.n_val_tracks > 0
    h = tracks[0].features()[:20]
    np.testing.assert_allclose(p1.predict(h), p2.predict(h), atol=1e-6)
    assert p1.meta["train_config"]["seed"] == 3
    assert min(rep.val_rmse_mps) < 1.5 * rep.val_rmse_mps[0] + 1e-9


def test_inputs_outside_training_range_are_clipped():
    p = _tiny()
    h = np.column_stack([np.full(10, 90.0), np.full(10, 20.0), np.full(10, 500.0)])
    out = p.predict(h)
    assert np.all(np.isfinite(out))
    h2 = h.copy()
    h2[:, 0] = 30.0  # the top of the scaled speed range: same network input after clipping
    # the forecast is the network's change anchored at the true last speed
    np.testing.assert_allclose(out - 90.0, p.predict(h2) - 30.0, atol=1e-5)


def test_checkpoint_resume_matches_uninterrupted_run(tmp_path):
    for i in range(8):
        write_pair(tmp_path / f"syn_f{2 * i}_l{2 * i + 1}.csv", n=200, seed=i)
    tracks = load_tracks(tmp_path)
    kw = dict(th_s=1, tp_s=1, hidden=8, patience=10, stride_s=1.0, seed=1, lr=1e-2)
    ck = tmp_path / "run.ckpt"
    straight, rep3 = train_gru(tracks, TrainConfig(epochs=3, **kw))
    train_gru(tracks, TrainConfig(epochs=2, **kw), checkpoint=ck)
    resumed, rep = train_gru(tracks, TrainConfig(epochs=3, **kw), checkpoint=ck, resume=True)
    assert len(rep.val_rmse_mps) == 3
    np.testing.assert_allclose(rep.val_rmse_mps, rep3.val_rmse_mps, rtol=1e-6)
    h = tracks[0].features()[:10]
    np.testing.assert_allclose(resumed.predict(h), straight.predict(h), atol=1e-6)
    with pytest.raises(EcotaiError, match="other settings"):
        train_gru(tracks, TrainConfig(epochs=3, **{**kw, "hidden": 16}), checkpoint=ck, resume=True)
    ck.write_bytes(b"junk")
    with pytest.raises(EcotaiError, match="not a readable training checkpoint"):
        train_gru(tracks, TrainConfig(epochs=3, **kw), checkpoint=ck, resume=True)


@pytest.mark.parametrize("variant", ["", "human"])
def test_shipped_windows_include_default_and_are_small(variant):
    have = shipped_windows(variant)
    assert (5.0, 5.0) in have and (5.0, 10.0) in have
    for th, tp in have:
        path = default_weights_path(th, tp, variant)
        assert path.stat().st_size < 5e6
        meta = json.loads(path.with_suffix(".json").read_text())
        assert {"command", "data", "train_config", "test"} <= set(meta["meta"])
        assert meta["scaler"]["feature_max"][2] == 500.0
        assert len(meta["meta"]["data"]["paths"]) == (1 if variant == "human" else 2)


@pytest.mark.parametrize("th,tp,variant", [(5.0, 5.0, ""), (5.0, 10.0, ""), (5.0, 5.0, "human")])
def test_shipped_weights_beat_cv_on_held_out_vehicles(shared_data, th, tp, variant):
    gru = load_default_gru(th, tp, variant=variant)
    cfg = gru.meta["train_config"]
    tracks = load_tracks(shared_data / NGSIM_SUBDIR)
    _, test = split_by_vehicle(tracks, cfg["test_fraction"], cfg["seed"])
    res = evaluate_tracks(test[::2], th, tp, gru=gru, stride_s=2.0)
    assert res.n_windows > 1000
    assert res.rmse_mps["gru"] < res.rmse_mps["cv"]
    if (th, tp) == (5.0, 5.0):
        assert res.rmse_mps["gru"] < 0.85 * res.rmse_mps["cv"]
