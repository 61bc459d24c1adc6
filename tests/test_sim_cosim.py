"""Closed-loop co-simulation on the 1.5 km test scenario (marker sumo)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from ecotai.controllers import make_controller
from ecotai.controllers.base import Command
from ecotai.errors import EcotaiError
from ecotai.scenario import load_scenario
from ecotai.spat import signal_state

pytestmark = pytest.mark.sumo
MINI = Path(__file__).parent / "data" / "scenario_mini.toml"


class ConstantSpeed:
    """Plant-driven test controller that ignores lights, stop signs and the lead."""

    name = "constant"
    predictor = None
    uses_sumo_driver = False

    def __init__(self, speed_mps: float):
        self.speed_mps = speed_mps

    def reset(self, scenario, departure_index):
        pass

    def command(self, obs):
        return Command(target_speed_mps=self.speed_mps)


class Follower(ConstantSpeed):
    """Plant-driven test controller: keeps a safe gap, ignores lights and stop signs."""

    name = "follower"

    def __init__(self):
        super().__init__(0.0)

    def command(self, obs):
        v = obs.speed_limit_mps
        if obs.lead is not None:
            v = min(v, max(0.0, obs.lead.speed_mps + (obs.lead.gap_m - 8.0 - 1.5 * obs.speed_mps) / 3.0))
        return Command(target_speed_mps=v)


class Saboteur(ConstantSpeed):
    """Removes the ego from SUMO mid-run: a SUMO failure."""

    def command(self, obs):
        if obs.time_s > 8.0:
            import libsumo

            libsumo.vehicle.remove("ego")
        return Command(target_speed_mps=8.0)


@pytest.fixture(scope="module")
def scen():
    return load_scenario(MINI)


@pytest.fixture(scope="module")
def net(scen):
    from ecotai.sim import build_network

    return build_network(scen)


@pytest.fixture(scope="module")
def baseline(scen, net):
    from ecotai.sim import run_simulation

    return run_simulation(scen, make_controller("baseline"), 0, network=net)


def _crossings(trace, line):
    x, t = trace["ego_position_m"], trace["time_s"]
    k = np.nonzero((x[:-1] < line) & (x[1:] >= line))[0]
    return [float(t[i]) for i in k]  # step start times of the crossing steps


def test_baseline_completes_safely(baseline, scen):
    s = baseline.summary
    assert s["status"] == "arrived" and s["completed"]
    for key in ("fuel_g", "travel_time_s", "collisions", "red_light_violations", "stop_sign_violations",
                "min_gap_m", "fallbacks", "controller", "predictor", "departure"):
        assert key in s
    assert s["collisions"] == 0 and s["red_light_violations"] == 0 and s["stop_sign_violations"] == 0
    assert 4.0 < s["distance_m"] / s["travel_time_s"] < 16.0
    assert 20.0 < s["fuel_g"] < 200.0
    assert s["min_gap_m"] > 1.0
    assert s["spat_mismatches"] == 0
    assert s["speed_tracking_rms_mps"] < 0.05


def test_lead_obeys_the_lights(baseline, scen, net):
    from ecotai.sim import lead_trajectory

    assert baseline.summary["lead_red_light_violations"] == 0
    assert baseline.summary["lead_stop_sign_violations"] == 0
    t, x, v = lead_trajectory(scen, 0, network=net)
    front = x + scen.lead.driver.length_m
    sig = scen.signals[0]
    waiting = (front > sig.position_m - 10) & (front <= sig.position_m + 1e-6) & (v < 0.1)
    assert waiting.any(), "departure 0 should make the lead wait at sig_a"
    assert signal_state(sig, t[waiting][0]) != "G"  # it stopped for the red ...
    assert (t[waiting][-1] - sig.offset_s) % sig.cycle_s < 3.0  # ... and pulled away within 3 s of green
    for g in scen.signals:  # and it crosses every stop line on green or yellow
        k = np.nonzero((front[:-1] < g.position_m) & (front[1:] >= g.position_m))[0]
        assert len(k) == 1 and signal_state(g, t[k[0]]) != "R"


def test_deterministic_and_sumo_twice_in_one_process(baseline, scen, net):
    from ecotai.sim import run_simulation

    again = run_simulation(scen, make_controller("baseline"), 0, network=net)
    for key, arr in baseline.trace.items():
        np.testing.assert_array_equal(arr, again.trace[key], err_msg=key)
    assert again.summary["fuel_g"] == baseline.summary["fuel_g"]


def test_lead_trajectory_is_the_closed_loop_lead(baseline, scen, net):
    from ecotai.sim import lead_trajectory, run_simulation

    t, x, _ = lead_trajectory(scen, 0, network=net)
    plant_run = run_simulation(scen, Follower(), 0, network=net)
    assert not any(e.kind == "collision" and "lead" in e.detail for e in plant_run.events)
    for res in (baseline, plant_run):
        tt, lp = res.trace["time_s"], res.trace["lead_position_m"]
        m = ~np.isnan(lp)
        assert m.sum() > 500
        idx = np.searchsorted(t, tt[m] - 1e-6)
        np.testing.assert_allclose(t[idx], tt[m], atol=1e-9)
        np.testing.assert_allclose(x[idx], lp[m], atol=1e-9)
    assert plant_run.summary["max_sumo_drift_m"] < 1e-6


def test_injected_red_light_and_stop_sign_runs(scen, net):
    from ecotai.sim import run_simulation

    alone = dataclasses.replace(scen, lead=dataclasses.replace(scen.lead, enabled=False))
    res = run_simulation(alone, ConstantSpeed(12.0), 0, network=net)
    assert res.summary["status"] == "arrived"
    expected_red = 0
    for g in scen.signals:
        (tc,) = _crossings(res.trace, g.position_m)
        expected_red += signal_state(g, tc) == "R"
    assert expected_red >= 1, "the test should drive through at least one red"
    assert res.summary["red_light_violations"] == expected_red
    assert res.summary["stop_sign_violations"] == 2
    kinds = sorted(e.kind for e in res.events)
    assert kinds.count("stop_sign") == 2 and kinds.count("red_light") == expected_red


def test_injected_collision_counted_once(scen, net):
    from ecotai.sim import run_simulation

    short = dataclasses.replace(scen, max_trip_s=30.0)
    res = run_simulation(short, ConstantSpeed(14.0), 0, network=net)
    assert res.summary["collisions"] == 1
    assert res.summary["min_gap_m"] < 0
    assert res.summary["status"] == "time_limit" and not res.summary["completed"]


def test_sumo_failure_mid_run_flushes_the_recording(scen, net, tmp_path):
    from ecotai.record import read_recording
    from ecotai.sim import run_simulation
    from ecotai.sim.sumo import SimulationError

    rrd = tmp_path / "fail.rrd"
    with pytest.raises(SimulationError, match="SUMO failed at t=.*recording flushed"):
        run_simulation(scen, Saboteur(8.0), 0, recorder=rrd, network=net)
    data = read_recording(rrd)
    assert not data.complete
    # SUMO starts again afterwards
    res = run_simulation(dataclasses.replace(scen, max_trip_s=5.0), ConstantSpeed(5.0), 0, network=net)
    assert res.summary["status"] == "time_limit"


def test_wall_limit_stops_a_run(scen, net):
    from ecotai.sim import run_simulation

    # Every step exceeds a zero limit: no race with a trip fast enough to arrive (~0.8 s in all).
    res = run_simulation(scen, make_controller("glosa"), 1, network=net, wall_limit_s=0.0)
    assert res.summary["status"] == "wall_limit" and not res.summary["completed"]


def test_unknown_controller_and_departure():
    with pytest.raises(EcotaiError, match="baseline"):
        make_controller("nope")
    with pytest.raises(EcotaiError, match="unknown option"):
        make_controller("baseline", predictor="gru")


def test_cli_simulate_json(tmp_path):
    from ecotai.cli.main import cli

    rrd = tmp_path / "g.rrd"
    r = CliRunner().invoke(cli, ["simulate", "--scenario", str(MINI), "--controller", "glosa", "--departure", "1",
                                 "--json", "--record", str(rrd)])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["controller"] == "glosa" and d["departure"] == 1 and d["status"] == "arrived"
    assert d["red_light_violations"] == 0 and d["collisions"] == 0
    from ecotai.record import read_summary

    assert read_summary(rrd)["fuel_g"] == pytest.approx(d["fuel_g"])
    bad = CliRunner().invoke(cli, ["simulate", "--scenario", str(MINI), "--departure", "7"])
    assert bad.exit_code == 2 and "departure" in bad.output


def test_glosa_glides_through_a_red_where_the_human_stops(scen, net):
    from ecotai.sim import run_simulation

    alone = dataclasses.replace(scen, lead=dataclasses.replace(scen.lead, enabled=False))
    sig = scen.signals[0]
    stopped = {}
    for name, kw in (("baseline", {"speed_noise": False}), ("glosa", {})):
        res = run_simulation(alone, make_controller(name, **kw), 0, network=net)
        assert res.summary["red_light_violations"] == 0
        x, v = res.trace["ego_position_m"], res.trace["ego_speed_mps"]
        stopped[name] = bool(((x > sig.position_m - 30) & (x <= sig.position_m) & (v < 0.1)).any())
    assert stopped == {"baseline": True, "glosa": False}
