"""Safety monitors on synthetic motion (no SUMO): each violation caught once, legal driving passes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ecotai.scenario import load_scenario
from ecotai.sim.monitors import SafetyMonitor
from ecotai.spat import signal_state

MINI = Path(__file__).parent / "data" / "scenario_mini.toml"


@pytest.fixture(scope="module")
def scen():
    return load_scenario(MINI)


def _drive(mon, t, x, v, gap=None):
    for k in range(1, len(t)):
        mon.update(t[k - 1], t[k], x[k - 1], x[k], v[k], None if gap is None else gap[k])


def test_red_light_crossing_is_caught_once(scen):
    sig = scen.signals[0]  # sig_a: green [0, 25), yellow [25, 29), red [29, 60)
    t = np.arange(0.0, 60.0, 0.1)
    x = sig.position_m - 400 + 10.0 * t  # crosses the line at t = 40 s, on red
    mon = SafetyMonitor(scen)
    _drive(mon, t, x, np.full_like(t, 10.0))
    assert signal_state(sig, 40.0) == "R"
    assert mon.count("red_light") == 1
    assert "sig_a" in mon.events[0].detail and mon.events[0].time_s == pytest.approx(40.0, abs=0.11)


def test_green_and_yellow_crossings_are_legal(scen):
    sig = scen.signals[0]
    for cross_t in (10.0, 27.0):  # green, yellow
        t = np.arange(0.0, 50.0, 0.1)
        x = sig.position_m + 10.0 * (t - cross_t)
        mon = SafetyMonitor(scen)
        _drive(mon, t, x, np.full_like(t, 10.0))
        assert mon.count("red_light") == 0, cross_t
        assert mon.yellow_entries == (1 if signal_state(sig, cross_t) == "Y" else 0), cross_t


def test_stop_sign_rolling_vs_full_stop(scen):
    line = scen.stop_signs[0].position_m  # 60 m
    t = np.arange(0.0, 20.0, 0.1)
    rolling = SafetyMonitor(scen)
    _drive(rolling, t, 20.0 + 5.0 * t, np.full_like(t, 5.0))  # never below 5 m/s
    assert rolling.count("stop_sign") == 1
    # stop 2 m before the line for 2 s, then go
    x = np.concatenate([np.linspace(20.0, line - 2.0, 100), np.full(20, line - 2.0), np.linspace(line - 2.0, line + 30, 80)])
    v = np.concatenate([np.full(99, 4.0), [0.0], np.zeros(20), np.full(80, 4.0)])
    full = SafetyMonitor(scen)
    _drive(full, t, x, v)
    assert full.count("stop_sign") == 0
    assert "stop_a" in full.satisfied_stops
    # a stop too far before the line (beyond stop_zone_m) does not count
    x2 = np.concatenate([np.linspace(20.0, line - 12.0, 100), np.full(20, line - 12.0), np.linspace(line - 12.0, line + 30, 80)])
    far = SafetyMonitor(scen)
    _drive(far, t, x2, v)
    assert far.count("stop_sign") == 1


def test_collision_counted_once_per_contact(scen):
    t = np.arange(0.0, 10.0, 0.1)
    gap = np.where((t > 2.0) & (t < 4.0), -0.5, 3.0)   # one contact lasting 2 s
    gap = np.where((t > 6.0) & (t < 6.5), -0.1, gap)   # a second one
    mon = SafetyMonitor(scen)
    x = 200.0 + t  # no stop line crossed
    _drive(mon, t, x, np.full_like(t, 1.0), gap)
    assert mon.count("collision") == 2
    assert mon.min_gap_m == pytest.approx(-0.5)
    # SUMO's collision list repeats a crash every step: still one event
    mon2 = SafetyMonitor(scen)
    for k in range(1, 30):
        mon2.update(t[k - 1], t[k], x[k - 1], x[k], 1.0, 3.0, [("ego", "x_sig_a_sb.3")] if 5 <= k < 20 else [])
    assert mon2.count("collision") == 1


def test_time_headway(scen):
    mon = SafetyMonitor(scen)
    mon.update(0.0, 0.1, 200.0, 201.0, 10.0, 15.0)
    mon.update(0.1, 0.2, 201.0, 202.0, 10.0, 12.0)
    assert mon.min_gap_m == pytest.approx(12.0)
    assert mon.min_time_headway_s == pytest.approx(1.2)
