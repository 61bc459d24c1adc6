"""SUMO training data: pairs in the NGSIM format with distance-to-signal, readable by the predictor."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from ecotai.cli.main import cli
from ecotai.predictor.data import REQUIRED_COLUMNS, load_tracks
from ecotai.predictor.evaluate import evaluate_tracks

pytestmark = pytest.mark.sumo


def test_random_arterial_is_not_route19():
    from ecotai.scenario import load_scenario
    from ecotai.sim.datagen import random_arterial

    r19 = load_scenario("route19")
    scen = random_arterial(np.random.default_rng(0), 0, 0)
    assert scen.name != r19.name and len(scen.signals) >= 4
    assert [s.position_m for s in scen.signals] != [s.position_m for s in r19.signals]


def test_generate_data_cli_writes_usable_pairs(tmp_path):
    out = tmp_path / "sumo"
    r = CliRunner().invoke(cli, ["predictor", "generate-data", "--out", str(out), "--hours", "0.2",
                                 "--networks", "1", "--seed", "5", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output[r.output.index("{"):])
    files = sorted(out.glob("*.csv"))
    assert d["n_files"] == len(files) >= 1 and d["hours"] > 0.05
    header = files[0].read_text().splitlines()[0].split(",")
    assert set(REQUIRED_COLUMNS) <= set(header) and "dist_signal_leader" in header
    tracks = load_tracks(out)
    for tr in tracks:
        assert tr.speed_mps.min() >= 0 and tr.speed_mps.max() < 30
        assert tr.dist_m.min() >= 0 and tr.dist_m.max() <= 500
        # approaching a signal the distance shrinks as fast as the car drives
        near = np.flatnonzero((tr.dist_m[1:] < 250) & (tr.dist_m[:-1] < 250) & (np.diff(tr.dist_m) < 0))
        if near.size:
            dd = -np.diff(tr.dist_m)[near]
            np.testing.assert_allclose(dd, tr.speed_mps[near + 1] * 0.1, atol=0.35)
    assert any((tr.dist_m < 500).any() for tr in tracks)
    assert any(tr.speed_mps.min() < 0.5 for tr in tracks)  # someone stops at a red light
    res = evaluate_tracks(tracks, 5, 5, stride_s=2.0)
    assert res.n_windows > 50 and res.rmse_mps["cv"] > 0
