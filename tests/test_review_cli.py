"""`ecotai review` through click's CliRunner: JSON equals what was stored, bad files exit 2."""

from __future__ import annotations

import json
import math
import os
import time
from types import SimpleNamespace as NS

import numpy as np
import pytest
from click.testing import CliRunner
from ecotai.cli.main import cli

from ecotai.record import Recorder, SimLogger
from ecotai.record.jsonable import to_jsonable

SUMMARY = {
    "scenario": "route19", "controller": "mpc", "predictor": "gru", "departure": 3,
    "fuel_g": 187.12345678901234, "travel_time_s": 301.7, "collisions": 0, "red_light_violations": 0,
    "stop_sign_violations": 1, "min_gap_m": 7.250000000000001, "min_time_headway_s": math.inf,
    "fallbacks": 2, "soc_start": 0.6, "soc_end": np.float64(0.5873), "distance_m": 3140.5,
    "solve_ms_mean": 41.3, "nothing": None,
}


def _sim(path, n=80, finish=True, controller="mpc"):
    log = SimLogger(path, background=finish)  # a crash is simulated on an in-process recorder
    log.start({"scenario": "route19", "controller": controller, "predictor": "gru", "departure": 3},
              signals=[{"id": "J1", "position_m": 120.0}])
    for k in range(n):
        t = 0.1 * k
        log.step(t, k, plant=NS(position_m=10.0 * t, speed_mps=10.0, soc=0.6 - 1e-4 * k, fuel_g=0.2 * k),
                 obs=NS(lead=NS(gap_m=30.0 - 0.1 * k, speed_mps=9.0, position_m=10.0 * t + 30.0 - 0.1 * k)),
                 command=NS(target_speed_mps=10.0, solve_ms=40.0 + k % 5, fallback=k in (5, 6), plan=None),
                 d_safe_m=12.0, signal_states={"J1": "R" if 2.0 <= t < 5.0 else "G"})
    if finish:
        log.finish(SUMMARY)
    else:
        log.rec.flush()  # a crash after this point: no summary, no clean close
        log.rec._rec.disconnect()
        log.rec._closed = True
    return path


def _run(*args):
    return CliRunner().invoke(cli, ["review", *map(str, args)])


def test_json_equals_the_printed_summary(tmp_path):
    path = _sim(tmp_path / "a.rrd")
    res = _run(path, "--json")
    assert res.exit_code == 0, res.output
    # what `ecotai simulate --json --record PATH` prints (echo_json of the summary + recording)
    printed = {**SUMMARY, "recording": str(path)}
    assert json.loads(res.stdout) == json.loads(json.dumps(to_jsonable(printed)))
    assert list(json.loads(res.stdout)) == list(printed)


def test_text_summary_and_side_by_side(tmp_path):
    a = _sim(tmp_path / "a.rrd")
    b = _sim(tmp_path / "b.rrd", controller="baseline")
    res = _run(a)
    assert res.exit_code == 0
    assert "fuel_g" in res.stdout and "187.123" in res.stdout and "solve mean_ms" in res.stdout
    res = _run(a, b, "--json")
    assert res.exit_code == 0
    assert len(json.loads(res.stdout)) == 2
    res = _run(a, b)
    header = res.stdout.splitlines()[0]
    assert "a.rrd" in header and "b.rrd" in header


def test_crashed_run_is_read_up_to_the_crash(tmp_path):
    res = _run(_sim(tmp_path / "c.rrd", finish=False), "--json")
    assert res.exit_code == 0, res.output
    got = json.loads(res.stdout)
    assert got["complete"] is False and got["controller"] == "mpc"
    assert got["fuel_g"] == pytest.approx(0.2 * 79)
    assert got["ended_at_s"] == pytest.approx(7.9)
    assert got["min_gap_m"] == pytest.approx(30.0 - 7.9)
    assert got["fallbacks"] == 2
    assert "did not finish" in res.stderr


def test_plot_from_the_recording(tmp_path):
    out = tmp_path / "fig" / "run.png"
    res = _run(_sim(tmp_path / "a.rrd"), "--plot", out)
    assert res.exit_code == 0, res.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 20_000
    res = _run(tmp_path / "a.rrd", "--plot", tmp_path / "x.bmpx")
    assert res.exit_code == 2 and "unknown figure format" in res.stderr


def _one_line_error(res, match):
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error:") and match in lines[0], res.stderr
    assert "Traceback" not in res.output


def test_bad_files(tmp_path):
    _one_line_error(_run(tmp_path / "missing.rrd"), "no such file")
    (tmp_path / "empty.rrd").write_bytes(b"")
    _one_line_error(_run(tmp_path / "empty.rrd"), "empty file")
    (tmp_path / "junk.rrd").write_text("time,speed\n0,1\n")
    _one_line_error(_run(tmp_path / "junk.rrd"), "not a Rerun recording")
    full = _sim(tmp_path / "full.rrd").read_bytes()
    (tmp_path / "cut.rrd").write_bytes(full[:40])
    _one_line_error(_run(tmp_path / "cut.rrd"), "truncated")
    with Recorder(tmp_path / "other.rrd", application_id="someone_else") as rec:
        rec.static_json("run/summary", {"fuel_g": 1.0})
    _one_line_error(_run(tmp_path / "other.rrd"), "not an ecotai recording")
    with Recorder(tmp_path / "nosummary.rrd") as rec:
        rec.set_time(0.0, 0)
        rec.scalars({"x": 1.0})
    _one_line_error(_run(tmp_path / "nosummary.rrd"), "no ecotai run settings or summary")


def test_open_without_display(tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    _one_line_error(_run(_sim(tmp_path / "a.rrd"), "--open"), "no display")
    res = _run(tmp_path / "a.rrd", "--web")
    assert res.exit_code == 2 and "--web needs --open" in res.output


def test_help_has_example():
    res = CliRunner().invoke(cli, ["review", "--help"])
    assert res.exit_code == 0 and "Example:" in res.output and "ecotai review" in res.output


def _fake_rerun(tmp_path, monkeypatch):
    """A `rerun` on PATH that records its arguments."""
    bindir = tmp_path / "bin"
    bindir.mkdir()
    log = tmp_path / "rerun-args.txt"
    exe = bindir / "rerun"
    exe.write_text(f"#!/bin/sh\necho \"$@\" > {log}\n")
    exe.chmod(0o755)
    monkeypatch.setenv("PATH", f"{bindir}:{os.environ['PATH']}")
    return log


def test_open_with_display_starts_the_viewer(tmp_path, monkeypatch):
    log = _fake_rerun(tmp_path, monkeypatch)
    monkeypatch.setenv("DISPLAY", ":99")
    path = _sim(tmp_path / "a.rrd")
    res = _run(path, "--open")
    assert res.exit_code == 0, res.output
    for _ in range(100):  # the viewer is started detached
        if log.exists() and log.read_text().strip():
            break
        time.sleep(0.05)
    assert log.read_text().strip() == str(path)
    res = _run(path, "--open", "--web")
    assert res.exit_code == 0, res.output
    assert log.read_text().strip() == f"--web-viewer {path}"
