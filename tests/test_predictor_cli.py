"""`ecotai predictor` through click's CliRunner: evaluate JSON, sensitivity, bad input -> exit 2."""

from __future__ import annotations

import json

import pytest
import torch
from click.testing import CliRunner
from ecotai.cli.main import cli
from ecotai.predictor.gru import GRUED, GRUPredictor
from ecotai.predictor.scaler import MinMaxScaler
from predictor_helpers import write_pair


def _run(*args):
    return CliRunner().invoke(cli, ["predictor", *args])


@pytest.fixture
def pairs_dir(tmp_path):
    d = tmp_path / "pairs"
    d.mkdir()
    for i in range(6):
        write_pair(d / f"t_f{2 * i}_l{2 * i + 1}.csv", n=260, seed=i)
    return d


@pytest.fixture
def tiny_weights(tmp_path):
    torch.manual_seed(0)
    model = GRUED(20, 20, hidden=8)
    p = GRUPredictor(model, MinMaxScaler((0.0, -3.0, 0.0), (30.0, 3.0, 500.0), -5.0, 5.0), 2.0, 2.0,
                     meta={"train_config": {"test_fraction": 0.3, "seed": 0}})
    return p.save(tmp_path / "w.pt")


def test_help_has_examples():
    for sub in ("train", "evaluate", "sensitivity", "generate-data"):
        r = _run(sub, "--help")
        assert r.exit_code == 0 and "Example:" in r.output


def test_evaluate_json(pairs_dir, tiny_weights):
    r = _run("evaluate", "--data", str(pairs_dir), "--th", "2", "--tp", "2", "--weights", str(tiny_weights),
             "--json")
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert {"th_s", "tp_s", "rmse_mps", "per_second", "n_windows"} <= set(d)
    assert set(d["rmse_mps"]) == {"gru", "cv", "ca"} and len(d["per_second"]["cv"]) == 2
    # 12 tracks x starts 0, 10, ..., 220 -> 23 windows each
    assert d["n_windows"] == 12 * 23 and d["th_s"] == 2.0
    r = _run("evaluate", "--data", str(pairs_dir), "--th", "2", "--tp", "2", "--weights", str(tiny_weights),
             "--split", "test", "--plots", str(pairs_dir.parent / "png"))
    assert r.exit_code == 0, r.output
    assert "GRU-ED" in r.output and (pairs_dir.parent / "png" / "correlation_th2_tp2.png").is_file()


def _one_error_line(r):
    assert r.exit_code == 2, r.output
    lines = [x for x in r.output.strip().splitlines() if x]
    assert len(lines) == 1 and lines[0].startswith("Error:") and "Traceback" not in r.output
    return lines[0]


def test_bad_columns(tmp_path, tiny_weights):
    write_pair(tmp_path / "a.csv", drop=("a_follower",))
    msg = _one_error_line(_run("evaluate", "--data", str(tmp_path), "--th", "2", "--tp", "2", "--weights", str(tiny_weights)))
    assert "a_follower" in msg


def test_tracks_shorter_than_window(tmp_path):
    write_pair(tmp_path / "a.csv", n=80)
    msg = _one_error_line(_run("evaluate", "--data", str(tmp_path), "--th", "5", "--tp", "5"))
    assert "shorter than Th + Tp" in msg
    msg = _one_error_line(_run("evaluate", "--data", str(tmp_path), "--th", "5", "--tp", "5.03"))
    assert "multiple of 0.1" in msg


def test_missing_and_corrupt_weights(pairs_dir, tmp_path):
    msg = _one_error_line(_run("evaluate", "--data", str(pairs_dir), "--weights", str(tmp_path / "no.pt")))
    assert "not found" in msg
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"\x00garbage")
    _one_error_line(_run("evaluate", "--data", str(pairs_dir), "--weights", str(bad)))
    msg = _one_error_line(_run("evaluate", "--data", str(pairs_dir), "--th", "3", "--tp", "7"))
    assert "no shipped GRU-ED weights" in msg
    _one_error_line(_run("evaluate", "--data", str(tmp_path / "nothing")))


@pytest.mark.slow
def test_train_and_sensitivity_small(pairs_dir, tmp_path):
    out = tmp_path / "w.pt"
    r = _run("train", "--data", str(pairs_dir), "--th", "1", "--tp", "1", "--epochs", "2", "--hidden", "8",
             "--stride", "1", "--out", str(out), "--json")
    assert r.exit_code == 0, r.output
    d = json.loads(r.output[r.output.index("{"):])
    assert out.is_file() and d["test"]["n_windows"] > 0 and "--th 1 --tp 1" in json.loads(
        out.with_suffix(".json").read_text())["meta"]["command"]
    sdir = tmp_path / "sens"
    r = _run("sensitivity", "--data", str(pairs_dir), "--pairs", "1:1,1:2", "--epochs", "1", "--out-dir", str(sdir))
    assert r.exit_code == 0, r.output
    assert "paper GRU-ED" in r.output and (sdir / "sensitivity.csv").is_file()
    assert (sdir / "pred_vs_actual_th1_tp2.png").is_file() and (sdir / "sensitivity.png").is_file()
    assert len((sdir / "sensitivity.csv").read_text().strip().splitlines()) == 3
    msg = _one_error_line(_run("sensitivity", "--pairs", "5-5"))
    assert "Th:Tp" in msg


def test_resume_without_checkpoint_is_a_usage_error_before_data_is_read(tmp_path):
    r = _run("train", "--resume", "--data", str(tmp_path / "no_such_folder"))
    assert r.exit_code == 2
    assert "--resume needs --checkpoint" in r.output
