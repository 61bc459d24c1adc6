"""Pair CSV loading (feet -> metres), the split by vehicle, windowing, bad files."""

from __future__ import annotations

import numpy as np
import pytest
from ecotai.predictor.data import (
    NGSIM_SUBDIR,
    check_lengths,
    load_pair_file,
    load_tracks,
    make_windows,
    split_by_vehicle,
)
from predictor_helpers import FT, write_pair

from ecotai.errors import EcotaiError


def test_load_converts_feet_and_sets_500m(tmp_path):
    p = write_pair(tmp_path / "x_f7_l3_00001.csv", n=120)
    lead, fol = load_pair_file(p)
    raw = np.loadtxt(p, delimiter=",", skiprows=1)
    np.testing.assert_allclose(lead.speed_mps, raw[:, 5] * FT)
    np.testing.assert_allclose(fol.accel_mps2, raw[:, 3] * FT)
    np.testing.assert_allclose(lead.dist_m, 500.0)
    assert (lead.vehicle, lead.partner, fol.vehicle) == ("x/3", "x/7", "x/7")
    assert lead.n == 120 and lead.features().shape == (120, 3)


def test_dist_column_is_read_in_feet_and_capped(tmp_path):
    d = np.linspace(1000.0, 100.0, 80) / FT
    p = write_pair(tmp_path / "s_f1_l0.csv", n=80, extra_cols={"dist_signal_follower": d, "dist_signal_leader": d * 2})
    lead, fol = load_pair_file(p)
    np.testing.assert_allclose(fol.dist_m, np.minimum(d * FT, 500.0), atol=1e-5)
    assert lead.dist_m.max() == 500.0


@pytest.mark.parametrize("case", ["missing", "text", "step"])
def test_bad_files_raise_one_clear_error(tmp_path, case):
    p = tmp_path / "bad.csv"
    if case == "missing":
        write_pair(p, drop=("v_leader",))
        match = "missing column.*v_leader"
    elif case == "text":
        write_pair(p)
        p.write_text(p.read_text().replace("\n5.1", "\nabc", 1))
        match = "not a numeric CSV"
    else:
        write_pair(p, extra_cols={"t": np.arange(400) * 0.2})
        match = "step by 0.1 s"
    with pytest.raises(EcotaiError, match=match):
        load_pair_file(p)


def test_windows_and_lengths(tmp_path):
    write_pair(tmp_path / "a_f1_l2.csv", n=200, seed=1)
    write_pair(tmp_path / "a_f3_l4.csv", n=60, seed=2)
    tracks = load_tracks(tmp_path)
    w = make_windows(tracks, 50, 50, 10)
    # 200 samples: starts 0, 10, ..., 100 -> 11 windows per track, 2 long tracks; 60-sample tracks give none
    assert len(w) == 22 and w.history.shape == (22, 50, 3) and w.future.shape == (22, 50)
    tr = tracks[w.track[3]]
    np.testing.assert_allclose(w.future[3], tr.speed_mps[80:130], rtol=1e-6)
    np.testing.assert_allclose(w.history[3, :, 0], tr.speed_mps[30:80], rtol=1e-6)
    assert len(check_lengths(tracks, 5, 5, "x")) == 2
    with pytest.raises(EcotaiError, match="shorter than Th \\+ Tp"):
        check_lengths(tracks, 20, 20, "x")


def test_split_never_shares_a_vehicle(shared_data):
    tracks = load_tracks(shared_data / NGSIM_SUBDIR)
    assert len(tracks) == 604
    train, test = split_by_vehicle(tracks, 0.3, seed=0)
    seen_train = {t.vehicle for t in train} | {t.partner for t in train}
    assert not seen_train & {t.vehicle for t in test}
    share = sum(t.n for t in test) / sum(t.n for t in tracks)
    assert 0.28 < share < 0.36
    train2, test2 = split_by_vehicle(tracks, 0.3, seed=0)
    assert [t.name for t in test2] == [t.name for t in test]
    assert {t.name for t in split_by_vehicle(tracks, 0.3, seed=1)[1]} != {t.name for t in test}
