"""Ride metrics on synthetic 0.1 s traces: each rule both ways (counted / explained)."""

from __future__ import annotations

import numpy as np
import pytest

from ecotai.scenario import Signal, StopSign
from ecotai.sim.ride_metrics import RideSettings, count_overrides, ride_metrics, smooth

DT = 0.1
BOUNDS = dict(comfort_accel_mps2=1.5, comfort_decel_mps2=2.0)


def _trace(speed, x0=0.0, lead_gap=np.nan, lead_speed=np.nan):
    v = np.asarray(speed, dtype=float)
    t = np.arange(len(v)) * DT
    x = x0 + np.concatenate(([0.0], np.cumsum((v[1:] + v[:-1]) / 2 * DT)))
    a = np.gradient(v, DT)
    gap = np.broadcast_to(np.asarray(lead_gap, float), v.shape)
    vl = np.broadcast_to(np.asarray(lead_speed, float), v.shape)
    return t, x, v, a, gap, vl


def _m(tr, **kw):
    t, x, v, a, gap, vl = tr
    return ride_metrics(t, x, v, a, gap, vl, **{**BOUNDS, **kw})


def test_smooth_is_a_centred_mean_and_drops_single_spikes():
    x = np.zeros(21)
    x[10] = 5.0
    s = smooth(x, 5)
    assert s[10] == pytest.approx(1.0) and s[8] == pytest.approx(1.0) and s[7] == 0.0
    assert smooth(np.ones(7), 5) == pytest.approx(np.ones(7))


def test_max_accel_and_decel_from_the_trace():
    v = np.concatenate((np.linspace(0, 10, 101), np.full(50, 10.0), np.linspace(10, 0, 51)))  # +1, -2 m/s^2
    m = _m(_trace(v))
    assert m.max_accel_mps2 == pytest.approx(1.0, abs=0.05)
    assert m.max_decel_mps2 == pytest.approx(2.0, abs=0.05)
    assert m.comfort_exceed_s == 0.0


def test_comfort_exceed_counts_harsh_braking_but_not_a_named_emergency():
    v = np.concatenate((np.full(30, 12.0), np.linspace(12, 0, 41), np.zeros(20)))  # 3 m/s^2 for 4 s
    tr = _trace(v)
    m = _m(tr)
    assert m.max_decel_mps2 == pytest.approx(3.0, abs=0.05)
    assert 3.5 <= m.comfort_exceed_s <= 4.5
    ov = [None] * len(v)
    for k in range(30, 71):
        ov[k] = "safe_gap"
    assert _m(tr, overrides=ov).comfort_exceed_s == 0.0
    for k in range(30, 71):
        ov[k] = "stop_approach"  # not an emergency: still counted
    assert _m(tr, overrides=ov).comfort_exceed_s == pytest.approx(m.comfort_exceed_s)


def test_creep_in_the_open_counts():
    v = np.concatenate((np.linspace(0, 2, 11), np.full(100, 2.0)))  # 10 s at 2 m/s, nothing ahead
    m = _m(_trace(v, x0=100.0))
    assert 9.5 <= m.creep_time_s <= 10.5


def test_creep_explained_while_the_supervisor_holds_the_ego_at_a_permissive_green():
    v = np.concatenate((np.linspace(0, 2, 11), np.full(100, 2.0)))  # 10 s at 2 m/s, nothing ahead
    ov = [None] * len(v)
    for k in range(11, 61):
        ov[k] = "permissive_yield"  # 5 s of it: a priority car has the junction
    m = _m(_trace(v, x0=100.0), overrides=ov)
    assert 4.5 <= m.creep_time_s <= 5.5


def test_launch_from_standstill_is_not_creep():
    v = np.concatenate((np.zeros(10), np.linspace(0, 10, 51), np.full(30, 10.0)))  # 2 m/s^2 start
    assert _m(_trace(v)).creep_time_s == 0.0


def test_creep_explained_by_a_slow_lead_close_ahead_but_not_a_far_one():
    v = np.full(100, 2.0)
    assert _m(_trace(v, lead_gap=8.0, lead_speed=2.0)).creep_time_s == 0.0
    assert _m(_trace(v, lead_gap=80.0, lead_speed=0.0)).creep_time_s == pytest.approx(10.0)
    assert _m(_trace(v, lead_gap=8.0, lead_speed=12.0)).creep_time_s == pytest.approx(10.0)


def test_creep_explained_by_a_red_line_close_ahead_only():
    red = Signal(id="s", position_m=110.0, cycle_s=60.0, green_s=20.0, yellow_s=4.0, offset_s=30.0)  # red for t in 0..30 s
    v = np.full(50, 1.0)  # 5 s at 1 m/s from 100 m: the line 10 m ahead, red
    assert _m(_trace(v, x0=100.0), signals=(red,)).creep_time_s == 0.0
    far = Signal(id="s", position_m=200.0, cycle_s=60.0, green_s=20.0, yellow_s=4.0, offset_s=30.0)
    assert _m(_trace(v, x0=100.0), signals=(far,)).creep_time_s == pytest.approx(5.0)
    green = Signal(id="s", position_m=110.0, cycle_s=60.0, green_s=20.0, yellow_s=4.0, offset_s=0.0)
    assert _m(_trace(v, x0=100.0), signals=(green,)).creep_time_s == pytest.approx(5.0)


def test_creep_explained_by_an_unserved_stop_sign_until_served():
    stop = StopSign(id="st", position_m=105.0)
    # approach at 1 m/s to 3 m before the line, stand 1 s (served), then crawl 1 m/s to the line and on
    v = np.concatenate((np.full(20, 1.0), np.zeros(10), np.full(40, 1.0)))
    m = _m(_trace(v, x0=100.0), stop_signs=(stop,))
    assert 3.5 <= m.creep_time_s <= 4.5  # only the crawl after the stop counts


def test_the_driving_gap_skips_cars_that_pass_in_front_of_the_standing_ego():
    """Standing at a line (0 m/s), a crossing car 1.3 m ahead for one step does not count; the
    gap while it drives (8 m, then 5.5 m as it rolls up behind a lead) does; no lead while
    moving: None."""
    v = np.concatenate([np.zeros(30), np.full(30, 4.0), np.full(10, 0.5)])
    gap = np.concatenate([np.full(30, np.nan), np.full(30, 8.0), np.full(10, 5.5)])
    gap[10] = 1.3  # the crossing car, the ego standing
    m = _m(_trace(v, lead_gap=gap, lead_speed=np.full(len(v), 4.0)))
    assert m.min_gap_driving_m == pytest.approx(5.5) and m.summary()["min_gap_driving_m"] == pytest.approx(5.5)
    gap[65] = 1.3  # the same car while the ego rolls at 0.5 m/s: it counts
    assert _m(_trace(v, lead_gap=gap, lead_speed=np.full(len(v), 4.0))).min_gap_driving_m == pytest.approx(1.3)
    standing_only = np.where(v == 0.0, 1.3, np.nan)
    assert _m(_trace(v, lead_gap=standing_only)).min_gap_driving_m is None


def test_overrides_count_activations_per_rule():
    ov = [None, "stop_approach", "stop_approach", None, "safe_gap", "safe_gap", "no_plan", "safe_gap", None]
    assert count_overrides(ov) == {"stop_approach": 1, "safe_gap": 2, "no_plan": 1}
    v = np.full(len(ov), 10.0)
    assert _m(_trace(v), overrides=ov).summary()["overrides"] == {"stop_approach": 1, "safe_gap": 2, "no_plan": 1}


def test_settings_change_the_thresholds():
    v = np.full(100, 3.5)
    assert _m(_trace(v)).creep_time_s == 0.0
    assert _m(_trace(v), settings=RideSettings(creep_speed_mps=4.0)).creep_time_s == pytest.approx(10.0)


class _Creeper:
    """Plant-driven test controller: crawls at 2 m/s in the open, a named rule on some periods."""

    name = "creeper"
    predictor = None
    uses_sumo_driver = False

    def reset(self, scenario, departure_index):
        pass

    def command(self, obs):
        from ecotai.controllers.base import Command

        rule = "stop_approach" if 20.0 <= obs.position_m < 40.0 or 60.0 <= obs.position_m < 70.0 else None
        return Command(target_speed_mps=2.0, override=rule, override_reason=f"test rule at {obs.position_m:.0f} m"
                       if rule else None)


@pytest.mark.sumo
def test_cosim_summary_and_recording_carry_the_ride_metrics(tmp_path):
    """A real SUMO trip: the summary and the recording's run/summary have the keys; overrides are
    counted per activation and logged with their reason."""
    import dataclasses

    from ecotai.record import read_recording
    from ecotai.scenario import load_scenario
    from ecotai.sim import run_simulation

    sc = load_scenario("suite/no_lead")
    sc = dataclasses.replace(sc, length_m=100.0, segments=(dataclasses.replace(sc.segments[0], end_m=100.0),),
                             signals=())
    path = tmp_path / "creep.rrd"
    res = run_simulation(sc, _Creeper(), 0, recorder=path)
    s = res.summary
    assert s["status"] == "arrived" and s["overrides"] == {"stop_approach": 2}
    assert s["creep_time_s"] > 0.8 * s["travel_time_s"]  # 2 m/s with nothing ahead: creeping
    assert 0.0 < s["max_accel_mps2"] and s["comfort_exceed_s"] >= 0.0
    data = read_recording(path)
    for k in ("max_decel_mps2", "max_accel_mps2", "comfort_exceed_s", "creep_time_s", "overrides",
              "min_gap_driving_m"):
        assert data.summary[k] == s[k]
    assert s["min_gap_driving_m"] is None  # no lead on this route
    texts = [e.text for e in data.events if "supervisor rule" in e.text]
    assert len(texts) == 2 and "stop_approach: test rule at 2" in texts[0]
