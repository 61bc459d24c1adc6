"""SimLogger: per-step values, red bars, plans, events and the summary land in the recording."""

from __future__ import annotations

from types import SimpleNamespace as NS

import numpy as np
import pytest
from rerun.chunk import RrdReader

from ecotai.record import SimLogger, read_recording


def _run(path, n=120, log_dp=False):
    signals = [NS(id="s1", position_m=250.0, cycle_s=40.0, green_s=20.0, yellow_s=3.0, red_s=17.0, offset_s=0.0),
               {"id": "s2", "position_m": 600.0}]
    summary = {"fuel_g": 0.0, "travel_time_s": 0.0, "min_gap_m": 1e9, "controller": "mpc",
               "fallbacks": 0, "soc_end": None}
    with SimLogger(path, log_dp=log_dp, dp_every=5, background=False) as log:
        log.start({"controller": "mpc", "predictor": "gru", "departure": 2}, signals=signals)
        x = fuel = 0.0
        for k in range(n):
            t = 0.5 * k
            v = 10.0 + np.sin(0.1 * k)
            x += 0.5 * v
            fuel += 0.4
            plant = NS(position_m=x, speed_mps=v, accel_mps2=0.2, soc=0.6 - 1e-4 * k, fuel_g=fuel,
                       fuel_rate_gps=0.8, engine_speed_rpm=1600.0, engine_torque_nm=60.0,
                       bsg_torque_nm=-4.0, gear=3, engine_on=True, brake_force_n=0.0)
            gap = 25.0 - 0.05 * k
            obs = NS(lead=NS(gap_m=gap, speed_mps=v + 0.5, accel_mps2=0.0, position_m=x + gap), signals=())
            tau = np.arange(0.0, 10.0, 0.5)
            cmd = {"target_speed_mps": v, "solve_ms": 20.0 + k % 3, "fallback": k == 7,
                   "plan": {"time_s": t + tau, "speed_mps": np.full(tau.size, v), "position_m": x + v * tau,
                            "lead_speed_mps": np.full(50, v + 0.5), "cost_to_go": np.arange(200 * 90.0).reshape(200, 90)}}
            states = {"s1": "R" if 10 <= t < 27 else "G", "s2": "Y" if k == 3 else "G"}
            log.step(t, k, plant=plant, obs=obs, command=cmd, d_safe_m=12.0, signal_states=states)
            summary.update(fuel_g=fuel, travel_time_s=t, min_gap_m=min(summary["min_gap_m"], gap))
        log.event("red-light violation at s2", "ERROR")
        summary["fallbacks"] = 1
        log.finish(summary)
    return summary


def test_step_series_and_summary(tmp_path):
    path = tmp_path / "sim.rrd"
    summary = _run(path)
    data = read_recording(path)
    assert data.summary == summary  # exact, floats included
    assert data.settings == {"controller": "mpc", "predictor": "gru", "departure": 2}
    for entity in ("ego/speed_mps", "ego/soc", "ego/fuel_g", "ego/fuel_rate_gps", "ego/engine_torque_nm",
                   "ego/bsg_torque_nm", "ego/gear", "ego/position_m", "lead/speed_mps", "lead/position_m",
                   "gap/gap_m", "gap/d_safe_m", "solver/solve_ms", "ego/target_speed_mps", "signals/s1/state"):
        assert len(data.get(entity)) == 120, entity
    np.testing.assert_allclose(data.get("gap/gap_m").values, 25.0 - 0.05 * np.arange(120))
    assert data.get("ego/bsg_torque_nm").unit == "N m"
    red = data.get("signals/s1/red_m")
    np.testing.assert_allclose(red.time_s, 0.5 * np.arange(20, 54))  # 10 <= t < 27
    assert np.all(red.values == 250.0)
    assert data.get("signals/s2/red_m") is None
    assert data.get("signals/s2/state").values[3] == 1.0
    assert [e.level for e in data.events] == ["WARN", "ERROR"]
    assert "fallback" in data.events[0].text and data.events[0].time_s == 3.5
    assert data.static["run/signals"][0] == {"id": "s1", "position_m": 250.0, "cycle_s": 40.0,
                                             "green_s": 20.0, "yellow_s": 3.0, "red_s": 17.0, "offset_s": 0.0}


def test_plan_strips_anchored_at_current_time_and_dp(tmp_path):
    path = tmp_path / "plan.rrd"
    _run(path, n=12, log_dp=True)
    chunks = RrdReader(path).stream().to_chunks()
    rows = [r for c in chunks if c.entity_path == "/plan/position" and not c.is_static
            for r in c.to_record_batch().column("LineStrips2D:strips").to_pylist()]
    assert len(rows) == 12
    ego, lead = rows[-1]
    # step 11: t = 5.5 s; strips in (time, -position)
    assert ego[0][0] == pytest.approx(5.5) and lead[0][0] == pytest.approx(5.6)
    assert lead[0][1] < ego[0][1]  # lead ahead (negated)
    speed_rows = [r for c in chunks if c.entity_path == "/plan/speed" and not c.is_static
                  for r in c.to_record_batch().column("LineStrips2D:strips").to_pylist()]
    assert len(speed_rows) == 12 and len(speed_rows[-1][1]) == 50  # lead prediction: 5 s at 0.1 s
    dp = [c for c in chunks if c.entity_path == "/dp/cost_to_go"]
    assert sum(c.num_rows for c in dp) == 3  # steps 0, 5, 10


def test_step_before_start_is_an_error(tmp_path):
    log = SimLogger(tmp_path / "a.rrd", background=False)
    with pytest.raises(RuntimeError, match="start"):
        log.step(0.0, 0)
    log.close()


def test_plan_with_lead_positions_only(tmp_path):
    """The eco MPC's plan dict: absolute times, lead_time_s + lead_position_m, no lead speeds."""
    path = tmp_path / "mpc.rrd"
    with SimLogger(path, background=False) as log:
        log.start({"controller": "eco"})
        plan = {"time_s": np.array([3.0, 4.0, 5.5]), "position_m": np.array([30.0, 40.0, 55.0]),
                "speed_mps": np.array([10.0, 10.0, 10.0]), "soc": np.array([0.6, 0.6, 0.6]),
                "lead_time_s": np.array([3.0, 4.0]), "lead_position_m": np.array([60.0, 70.0])}
        log.step(3.2, 32, plant={"speed_mps": 10.0, "position_m": 32.0}, command={"target_speed_mps": 10.0, "plan": plan})
        log.finish({"fuel_g": 1.0})
    chunks = RrdReader(path).stream().to_chunks()
    (ego, lead), = [r for c in chunks if c.entity_path == "/plan/position" and not c.is_static
                    for r in c.to_record_batch().column("LineStrips2D:strips").to_pylist()]
    assert ego == [[3.0, -30.0], [4.0, -40.0], [5.5, -55.0]] and lead == [[3.0, -60.0], [4.0, -70.0]]
    (ego_v, lead_v), = [r for c in chunks if c.entity_path == "/plan/speed" and not c.is_static
                        for r in c.to_record_batch().column("LineStrips2D:strips").to_pylist()]
    assert len(ego_v) == 3 and lead_v == [[3.0, -10.0], [4.0, -10.0]]  # from the lead positions


def test_a_plan_kept_between_solves_is_logged_once(tmp_path):
    path = tmp_path / "keep.rrd"
    plan_a = {"time_s": np.array([0.0, 1.0]), "position_m": np.array([0.0, 10.0]), "speed_mps": np.array([10.0, 10.0])}
    plan_b = {"time_s": np.array([1.0, 2.0]), "position_m": np.array([10.0, 20.0]), "speed_mps": np.array([10.0, 10.0])}
    with SimLogger(path, background=False) as log:
        log.start({"controller": "eco"})
        for k in range(20):
            plan = dict(plan_a if k < 10 else plan_b)  # a fresh dict each step, same arrays
            log.step(0.1 * k, k, plant={"speed_mps": 10.0}, command={"target_speed_mps": 10.0, "plan": plan})
        log.finish({})
    chunks = RrdReader(path).stream().to_chunks()
    rows = [r for c in chunks if c.entity_path == "/plan/position" and not c.is_static
            for r in c.to_record_batch().column("LineStrips2D:strips").to_pylist()]
    assert len(rows) == 2 and rows[1][0][0] == [1.0, -10.0]


def test_d_safe_from_the_gap_rule_when_not_given(tmp_path):
    from ecotai.control.safety import GapParams

    rule = GapParams(d0_m=4.0, time_gap_s=1.5, accel_mps2=1.0, decel_mps2=4.0)
    path = tmp_path / "dsafe.rrd"
    with SimLogger(path, background=False) as log:
        log.start({"controller": "baseline"}, safe_gap=rule)
        log.step(0.0, 0, plant={"speed_mps": 10.0}, obs={"lead": {"gap_m": 30.0, "speed_mps": 8.0}})
        log.step(1.0, 10, plant={"speed_mps": 10.0}, obs={"lead": None})
        log.step(2.0, 20, plant={"speed_mps": 10.0}, obs={"lead": {"gap_m": 30.0, "speed_mps": 8.0}}, d_safe_m=7.0)
        log.finish({})
    d = read_recording(path).get("gap/d_safe_m")
    # 4 + 10*1.5 + 10*(10-8)/(2*sqrt(1*4)) = 24
    assert d.values.tolist() == [24.0, 7.0] and d.time_s.tolist() == [0.0, 2.0]


def test_long_prediction_strips_are_thinned(tmp_path):
    path = tmp_path / "thin.rrd"
    lt = 0.1 * np.arange(1, 1002)
    with SimLogger(path, strip_max_points=100, background=False) as log:
        log.start({"controller": "eco"})
        log.step(0.0, 0, plant={"speed_mps": 10.0}, command={"target_speed_mps": 10.0, "plan": {
            "lead_time_s": lt, "lead_position_m": 20.0 + 10.0 * lt}})
        log.finish({})
    chunks = RrdReader(path).stream().to_chunks()
    (_, lead), = [r for c in chunks if c.entity_path == "/plan/position" and not c.is_static
                  for r in c.to_record_batch().column("LineStrips2D:strips").to_pylist()]
    assert len(lead) <= 101 and lead[0] == pytest.approx([0.1, -21.0]) and lead[-1] == pytest.approx([100.1, -1021.0])


def test_controller_events_from_the_plan(tmp_path):
    path = tmp_path / "ev.rrd"
    with SimLogger(path, background=False) as log:
        log.start({"controller": "eco"})
        log.step(1.0, 10, plant={"speed_mps": 1.0}, command={"target_speed_mps": 1.0, "plan": {
            "events": ["replan: stop sign served", ("WARN", "horizon truncated")]}})
        log.step(2.0, 20, plant={"speed_mps": 1.0}, command={"target_speed_mps": 1.0, "plan": {"events": "replan"}})
        log.finish({})
    ev = read_recording(path).events
    assert [(e.time_s, e.level, e.text) for e in ev] == [
        (1.0, "INFO", "replan: stop sign served"), (1.0, "WARN", "horizon truncated"), (2.0, "INFO", "replan")]
