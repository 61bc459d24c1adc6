"""Recorder: what is written to the .rrd comes back through the reader (rerun.chunk.RrdReader)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rerun.chunk import RrdReader

from ecotai.errors import EcotaiError
from ecotai.record import Recorder, read_recording, unit_from_name


def test_scalars_round_trip_with_timelines_and_units(tmp_path):
    path = tmp_path / "a.rrd"
    with Recorder(path) as rec:
        rec.static_json("run/settings", {"controller": "test"})
        for k in range(250):
            rec.set_time(0.1 * k, k)
            rec.scalars({"ego/speed_mps": 2.0 * k, "gap/gap_m": None if k % 2 else 30.0 - k * 0.01})
            rec.scalars({"ego/power": k}, units={"ego/power": "kW"})
    data = read_recording(path)
    v = data.get("ego/speed_mps")
    assert len(v) == 250 and v.unit == "m/s"
    np.testing.assert_allclose(v.time_s, 0.1 * np.arange(250), atol=1e-9)
    np.testing.assert_array_equal(v.step, np.arange(250))
    np.testing.assert_array_equal(v.values, 2.0 * np.arange(250))
    gap = data.get("/gap/gap_m")
    assert len(gap) == 125 and gap.unit == "m"  # None skipped
    np.testing.assert_allclose(gap.values, 30.0 - np.arange(0, 250, 2) * 0.01)
    assert data.get("ego/power").unit == "kW"
    assert data.settings == {"controller": "test"} and data.summary is None
    assert not data.truncated and data.has_blueprint


def test_static_json_converts_numpy_and_non_finite(tmp_path):
    path = tmp_path / "s.rrd"
    summary = {"fuel_g": np.float64(123.456789012345), "n": np.int64(3), "inf": math.inf,
               "nan": float("nan"), "arr": np.arange(3), "third": 1 / 3, "nested": {"t": (1, 2.5)}}
    with Recorder(path) as rec:
        rec.static_json("run/summary", {"old": True})
        rec.static_json("run/summary", summary)  # the last one wins
    got = read_recording(path).summary
    assert got == {"fuel_g": 123.456789012345, "n": 3, "inf": None, "nan": None,
                   "arr": [0, 1, 2], "third": 1 / 3, "nested": {"t": [1, 2.5]}}


def test_events_levels_and_order(tmp_path):
    path = tmp_path / "e.rrd"
    with Recorder(path) as rec:
        rec.static_json("run/settings", {})
        rec.set_time(2.0, 20)
        rec.event("second", "warning")
        rec.set_time(1.0, 10)
        rec.event("first")
        rec.set_time(3.0, 30)
        rec.event("third", "ERROR")
        with pytest.raises(ValueError, match="level"):
            rec.event("bad", "LOUD")
    ev = read_recording(path).events
    assert [(e.time_s, e.level, e.text) for e in ev] == [
        (1.0, "INFO", "first"), (2.0, "WARN", "second"), (3.0, "ERROR", "third")]


def test_line_strips_and_blueprint_in_file(tmp_path):
    path = tmp_path / "l.rrd"
    with Recorder(path) as rec:
        rec.static_json("run/settings", {})
        rec.strip_style("plan/speed", colors=[(0, 0, 255), (255, 0, 0)], labels=["ego", "lead"])
        rec.set_time(0.0, 0)
        rec.line_strip("plan/speed", [np.c_[np.arange(5.0), np.zeros(5)], np.c_[np.arange(3.0), np.ones(3)]])
        rec.line_strip("plan/one", np.c_[np.arange(4.0), np.arange(4.0)], color=(1, 2, 3))
    reader = RrdReader(path)
    assert [b.application_id for b in reader.blueprints()] == ["ecotai"]
    chunks = [c for c in reader.stream().to_chunks() if c.entity_path == "/plan/speed" and not c.is_static]
    strips = chunks[0].to_record_batch().column("LineStrips2D:strips").to_pylist()[0]
    assert [len(s) for s in strips] == [5, 3]
    assert strips[1][2] == [2.0, 1.0]


def test_exception_in_context_logs_error_and_closes(tmp_path):
    path = tmp_path / "x.rrd"
    with pytest.raises(ZeroDivisionError):
        with Recorder(path) as rec:
            rec.static_json("run/settings", {"a": 1})
            rec.set_time(5.0, 50)
            rec.scalars({"ego/speed_mps": 3.0})
            1 / 0  # noqa: B018
    assert rec.closed
    data = read_recording(path)
    assert data.events[-1].level == "ERROR" and "ZeroDivisionError" in data.events[-1].text
    assert data.get("ego/speed_mps").values.tolist() == [3.0]
    rec.close()  # twice is fine
    with pytest.raises(RuntimeError, match="closed"):
        rec.scalars({"a": 1.0})


def test_scalars_need_a_time(tmp_path):
    with Recorder(tmp_path / "t.rrd") as rec, pytest.raises(RuntimeError, match="set_time"):
        rec.scalars({"ego/speed_mps": 1.0})


def test_folder_path_is_a_user_error(tmp_path):
    with pytest.raises(EcotaiError, match="folder"):
        Recorder(tmp_path)
    (tmp_path / "file").write_text("")
    with pytest.raises(EcotaiError, match="cannot create the folder"):
        Recorder(tmp_path / "file" / "run.rrd")


@pytest.mark.parametrize(
    ("name", "unit"),
    [("ego/speed_mps", "m/s"), ("ego/accel_mps2", "m/s²"), ("gap/d_safe_m", "m"), ("ego/fuel_g", "g"),
     ("ego/fuel_rate_gps", "g/s"), ("ego/bsg_torque_nm", "N m"), ("ego/soc", "-"), ("solver/solve_ms", "ms"),
     ("ego/engine_speed_rpm", "rpm"), ("run/travel_time_s", "s"), ("ego/gear", "-")],
)
def test_unit_from_name(name, unit):
    assert unit_from_name(name) == unit


@pytest.mark.parametrize("kind", ["Recorder", "BackgroundRecorder"])
def test_an_exception_in_the_with_block_is_logged_and_the_file_closed(tmp_path, kind):
    from ecotai.record import BackgroundRecorder

    cls = Recorder if kind == "Recorder" else BackgroundRecorder
    path = tmp_path / "aborted.rrd"
    with pytest.raises(ValueError, match="boom"):
        with cls(path) as rec:
            rec.set_time(0.0, 0)
            rec.event("close to the lead car", level="warning")
            with pytest.raises(ValueError, match="is not one of"):
                rec.event("x", level="LOUD")
            raise ValueError("boom")
    assert rec.closed
    events = [(e.level, e.text) for e in read_recording(path, require_ecotai=False).events]
    assert events == [("WARN", "close to the lead car"), ("ERROR", "run aborted: ValueError: boom")]
