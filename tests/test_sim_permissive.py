"""Permissive greens: the gap judgement of ``ecotai.sim.permissive`` on hand-made foes, and the
supervisor's ``permissive_yield`` cap."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from ecotai.control.safety import GapParams, SafetyParams
from ecotai.control.supervisor import PERMISSIVE_YIELD, Supervisor, SupervisorSettings
from ecotai.control.thresholds import Thresholds
from ecotai.sim.permissive import (
    Foe,
    YieldParams,
    _junction_of,
    ego_clear_s,
    foe_arrive_s,
    lane_clear_m,
    must_yield,
    yield_ahead,
)

P = YieldParams()


def test_clearing_and_arrival_times():
    # standing at the line, a 20 m turn and a 4.5 m car at 1.5 m/s^2
    assert ego_clear_s(0.0, 0.0, 20.0, 4.5, 1.5) == pytest.approx(math.sqrt(2 * 24.5 / 1.5))
    assert ego_clear_s(10.0, 5.0, 20.0, 4.5, 1.5) < ego_clear_s(10.0, 0.0, 20.0, 4.5, 1.5)
    assert foe_arrive_s(Foe("a", 70.0, 14.0), P) == pytest.approx(5.0)
    assert foe_arrive_s(Foe("a", 0.0, 0.0, in_junction=True), P) == 0.0
    assert foe_arrive_s(Foe("a", 5.2, 0.0), P) == pytest.approx(math.sqrt(2 * 5.2 / P.foe_accel_mps2))


def test_must_yield_to_a_priority_car_that_arrives_before_the_ego_has_cleared():
    t_clear = ego_clear_s(0.0, 0.0, 20.0, 4.5, P.ego_accel_mps2)
    near = Foe("oncoming", 14.0 * (t_clear + P.margin_s - 0.5), 14.0)
    far = Foe("oncoming", 14.0 * (t_clear + P.margin_s + 0.5), 14.0)
    why = must_yield(0.0, 0.0, 20.0, 4.5, [far, near])
    assert why is not None and "oncoming" in why and "right of way" in why
    assert must_yield(0.0, 0.0, 20.0, 4.5, [far]) is None
    assert must_yield(0.0, 0.0, 20.0, 4.5, []) is None
    assert "inside the junction" in must_yield(0.0, 0.0, 20.0, 4.5, [Foe("x", 0.0, 3.0, in_junction=True)])


def test_a_near_lane_is_crossed_before_a_far_one():
    """An eastbound ego at its line (0, 0): a southbound lane ending 1.6 m east of the line is
    crossed after 3.2 m, a northbound lane ending 8 m east after 9.6 m; a lane behind the line
    counts from 0. A car on the near lane only has to wait out the ego's crossing of that lane."""
    assert lane_clear_m((0.0, 0.0), (1.0, 0.0), (1.6, 6.0), 3.2) == pytest.approx(3.2)
    assert lane_clear_m((0.0, 0.0), (1.0, 0.0), (8.0, -6.0), 3.2) == pytest.approx(9.6)
    assert lane_clear_m((0.0, 0.0), (1.0, 0.0), (-5.0, 6.0), 3.2) == 0.0
    t_near = ego_clear_s(0.0, 0.0, 3.2, 4.5, P.ego_accel_mps2)
    t_far = ego_clear_s(0.0, 0.0, 9.6, 4.5, P.ego_accel_mps2)
    d = 14.0 * (0.5 * (t_near + t_far) + P.margin_s)  # arrives between the two clearing times
    assert must_yield(0.0, 0.0, 20.0, 4.5, [Foe("near", d, 14.0, clear_m=3.2)]) is None
    assert must_yield(0.0, 0.0, 20.0, 4.5, [Foe("far", d, 14.0, clear_m=9.6)]) is not None


def test_junction_of_internal_lanes():
    assert _junction_of(":C1_12_0") == "C1"
    assert _junction_of(":cluster_1_2_3_4_0") == "cluster_1_2_3"
    assert _junction_of("C1C2_1") is None


def test_yield_ahead_for_a_minor_green_and_a_minor_road_link():
    link = lambda state: ("C1C2_1", False, True, False, ":C1_12_0", state, "l", 10.0)  # noqa: E731
    at = lambda ys: [(y.to_line_m, y.link, y.movement) for y in ys]  # noqa: E731
    assert at(yield_ahead([link("g")], "A_0", 30.0, False, 80.0)) == [(30.0, 0, "permissive green")]
    assert yield_ahead([link("G")], "A_0", 30.0, False, 80.0) == ()  # priority green
    assert yield_ahead([link("r")], "A_0", 30.0, False, 80.0) == ()  # red: the plan stops
    assert yield_ahead([link("g")], "A_0", 120.0, False, 80.0) == ()  # not yet
    assert at(yield_ahead([link("m")], "A_0", 25.0, False, 80.0)) == [(25.0, 0, "minor road")]
    assert yield_ahead([link("M")], "A_0", 25.0, False, 80.0) == ()
    assert yield_ahead([link("g")], "A_0", 5.0, True, 80.0) == ()  # inside: committed


def test_yield_ahead_reads_the_right_of_way_beyond_the_next_junction():
    """A double junction (RiLSA example 2): a left turn on a permissive green through the first
    half, 7.8 m inside it, a 3.1 m median lane, then an uncontrolled link shown ``M`` that still
    yields to the cross street (``lane.getFoes``). Both are found, nearest first; a major link
    without foes is passed, and a red ends the scan."""
    rows = [("ins_0", True, True, False, ":0n_2_0", "g", "l", 7.8),
            ("ms_0", True, True, False, ":0s_0_0", "M", "s", 9.5)]
    lengths = {"ins_0": 3.1, "ms_0": 500.0}.get
    foes = lambda frm, to: ("wm_0", "wm_0", "wm_1") if (frm, to) == ("ins_0", "ms_0") else ()  # noqa: E731
    ys = yield_ahead(rows, "em_2", 20.0, False, 80.0, lane_length=lengths, foes_of=foes)
    assert [(y.link, y.movement) for y in ys] == [(0, "permissive green"), (1, "right of way")]
    assert ys[1].to_line_m == pytest.approx(20.0 + 7.8 + 3.1) and ys[1].foe_lanes == ("wm_0", "wm_1")
    green_first = [rows[0][:5] + ("G",) + rows[0][6:], rows[1]]
    assert [y.link for y in yield_ahead(green_first, "em_2", 20.0, False, 80.0, lengths, foes)] == [1]
    red_first = [rows[0][:5] + ("r",) + rows[0][6:], rows[1]]
    assert yield_ahead(red_first, "em_2", 20.0, False, 80.0, lengths, foes) == ()
    assert yield_ahead(green_first, "em_2", 75.0, False, 80.0, lengths, foes) == ()  # beyond watch_m
    assert yield_ahead(green_first, "em_2", 20.0, False, 80.0) == ()  # the next link only


def test_a_yield_in_a_double_junction_is_waited_for_at_its_first_line(monkeypatch):
    """The median between the two halves (3.1 m) cannot hold the 4.5 m ego: a priority car on the
    cross street, 20 m out at 8.8 m/s, holds it at the first half's line, and the crossing it
    judges runs through both halves."""
    from ecotai.sim import permissive as PM

    rows = [("ins_0", True, True, False, ":0n_2_0", "G", "l", 7.8),
            ("ms_0", True, True, False, ":0s_0_0", "M", "s", 9.5)]
    veh = SimpleNamespace(getNextLinks=lambda vid: rows if vid == "ego" else [("me_0", False, True, False,
                                                                                  ":0s_4_0", "g", "s", 12.0)],
                          getLaneID=lambda vid: "em_2", getLanePosition=lambda vid: 480.0 if vid == "ego" else 480.0,
                          getSpeed=lambda vid: 8.8)
    lane = SimpleNamespace(getLength=lambda lid: {"em_2": 500.0, "ins_0": 3.1, "wm_0": 500.0}.get(lid, 50.0),
                           getFoes=lambda frm, to: ("wm_0",) if (frm, to) == ("ins_0", "ms_0") else (),
                           getLastStepVehicleIDs=lambda lid: ("x_0_wm.5",) if lid == "wm_0" else ())
    ls = SimpleNamespace(vehicle=veh, lane=lane, TraCIException=RuntimeError)
    monkeypatch.setattr(PM, "crossing_length_m", lambda offsets, line: 9.5 if line > 500 else 7.8)
    monkeypatch.setattr(PM.PermissiveLinks, "_foes", lambda self, ls, j, own, lane: [])
    monkeypatch.setattr(PM.S, "EGO_ID", "ego")
    pl = PM.PermissiveLinks(SimpleNamespace(lane_offsets={}), 4.5)
    line, why = pl.step(ls, 475.0, 10.0)
    assert line == pytest.approx(495.0)  # the first half's line, 20 m ahead
    assert why.startswith("right of way: x_0_wm.5 has the right of way")
    assert pl._held.crossing_m == pytest.approx(9.5 + 7.8 + 3.1)  # through both halves
    lane.getLastStepVehicleIDs = lambda lid: ()  # the cross street is clear: go
    assert pl.step(ls, 475.0, 10.0) == (None, None)


def test_supervisor_holds_the_ego_short_of_a_permissive_line_while_it_must_yield():
    sup = Supervisor(GapParams(), SafetyParams(), SupervisorSettings(), Thresholds(), (), 5.0, 0.1, 2.0)
    obs = SimpleNamespace(time_s=10.0, position_m=880.0, speed_mps=2.0, lead=None, stop_cross_traffic=None,
                          stop_cross_imminent=False, stop_cross_reason=None, speed_limit_mps=13.9, signals=[],
                          yield_line_m=881.0, yield_reason="permissive green: test")
    out = sup.supervise(obs, 5.0, None, 0.1, None, False)
    assert out.rule == PERMISSIVE_YIELD and out.reason == "permissive green: test"
    assert out.target_speed_mps == 0.0  # within line_gap_m of the line: stand
    obs.position_m = 860.0
    d = 881.0 - 860.0 - Thresholds().line_gap_m
    want = math.sqrt(2 * 2.0 * d) - 2.0 * 0.1
    assert sup.supervise(obs, 12.0, None, 0.1, None, False).target_speed_mps == pytest.approx(want)
    obs.yield_line_m = None
    assert sup.supervise(obs, 5.0, None, 0.1, None, False).rule is None


@pytest.mark.sumo
def test_the_eco_car_yields_on_a_permissive_left_turn_of_a_generated_grid(tmp_path):
    """A 3 x 3 netgenerate grid with two-phase lights (``--tls.layout opposites``): the route
    turns left at B1 on a permissive green through oncoming traffic (the cross flows enter
    every other approach). The eco car, driven from outside, yields there (one
    ``permissive_yield`` override) and collides with nothing (on a larger grid of the same kind
    it had turned into an oncoming car)."""
    import subprocess

    from click.testing import CliRunner
    from ecotai.cli.main import cli

    from ecotai.controllers import make_controller
    from ecotai.scenario import load_scenario
    from ecotai.sim.cosim import run_simulation
    from ecotai.sim.network import find_binary

    net = tmp_path / "g3.net.xml"
    subprocess.run([find_binary("netgenerate"), "--grid", "--grid.number", "3", "--grid.length", "250",
                    "--grid.attach-length", "150", "-L", "2", "-S", "13.9", "-j", "traffic_light",
                    "--tls.green.time", "25", "--tls.layout", "opposites", "-o", str(net)],
                   check=True, capture_output=True)
    toml = tmp_path / "g3.toml"
    res = CliRunner().invoke(cli, ["scenario", "import", str(net), "--from", "left1A1", "--via", "B1B2",
                                   "--to", "B2top1", "--out", str(toml)])
    assert res.exit_code == 0, res.output
    scen = load_scenario(toml)
    out = run_simulation(scen, make_controller("eco", predictor="cv"), 0)
    s = out.summary
    assert s["status"] == "arrived" and s["collisions"] == 0 and s["red_light_violations"] == 0
    assert s["overrides"].get(PERMISSIVE_YIELD, 0) >= 1


def test_an_ego_stopped_with_its_front_just_over_a_yield_line_still_yields(monkeypatch):
    """Braked to a stop for a priority car (``permissive_stop``), the ego's front crossed the line
    by 0.1 m: on the junction's internal lane it counted as committed, drove off, and was hit by
    that car. Within ``YieldParams.hold_m`` of the line and slower than ``hold_mps`` it still
    yields, held where it stands, until the car has passed; further in, or moving, it is
    committed."""
    from ecotai.sim import permissive as PM

    state = {"lane": "A_0", "pos": 98.0, "foes": [Foe("f", 40.0, 13.6)]}
    veh = SimpleNamespace(
        getNextTLS=lambda _id: [("J", 3, 100.0 - state["pos"], "g")] if not state["lane"].startswith(":") else [],
        getNextLinks=lambda _id: [("B_0", False, True, False, ":J_3_0", "g", "l", 10.0)],
        getLaneID=lambda _id: state["lane"],
        getLanePosition=lambda _id: state["pos"] if not state["lane"].startswith(":") else state["pos"] - 100.0)
    lane = SimpleNamespace(getLength=lambda lid: 100.0 if not lid.startswith(":") else 15.0)
    ls = SimpleNamespace(vehicle=veh, lane=lane, TraCIException=RuntimeError)
    monkeypatch.setattr(PM, "crossing_length_m", lambda offsets, line: 15.0)
    monkeypatch.setattr(PM.PermissiveLinks, "_foes", lambda self, ls, j, own, lane: state["foes"])
    pl = PM.PermissiveLinks(SimpleNamespace(lane_offsets={}), 4.5)
    line, why = pl.step(ls, 98.0, 3.0)
    assert line == 100.0 and "f has the right of way" in why
    state.update(lane=":J_3_0", pos=100.1)  # stopped 0.1 m over the line
    line, why = pl.step(ls, 100.1, 0.1)
    assert line == 100.1 and "f has the right of way" in why
    sup = Supervisor(GapParams(), SafetyParams(), SupervisorSettings(), Thresholds(), (), 5.0, 0.1, 2.0)
    obs = SimpleNamespace(time_s=10.0, position_m=100.1, speed_mps=0.1, lead=None, stop_cross_traffic=None,
                          stop_cross_imminent=False, stop_cross_reason=None, speed_limit_mps=13.9, signals=[],
                          yield_line_m=line, yield_reason=why)
    out = sup.supervise(obs, 3.0, None, 0.1, None, False)
    assert out.rule == PERMISSIVE_YIELD and out.target_speed_mps == 0.0
    state["foes"] = []  # the priority car has passed: go, and from then on committed
    assert pl.step(ls, 100.1, 0.1) == (None, None)
    state["foes"] = [Foe("g", 40.0, 13.6)]
    assert pl.step(ls, 100.3, 0.5) == (None, None)
    # held again on the approach, then rolled 1.5 m in (or faster than 1 m/s): committed
    state.update(lane="A_0", pos=98.0)
    assert pl.step(ls, 98.0, 3.0)[0] == 100.0
    state.update(lane=":J_3_0", pos=101.5)
    assert pl.step(ls, 101.5, 0.1) == (None, None)


@pytest.mark.sumo
def test_the_eco_car_yields_in_the_second_half_of_a_double_junction(tmp_path):
    """SUMO's RiLSA example 2 splits its junction in two halves 3.1 m apart; the route turns left
    through the first half on the light and leaves through the second on an uncontrolled link
    (``M``) that yields to the cross street (``lane.getFoes``). With this trip's seed the eco
    car, reading only the letters, drove on at 12 m/s and was hit twice by cross cars in the
    second half; it now waits at the first half's line (``permissive_yield``)."""
    import dataclasses

    from ecotai.controllers import make_controller
    from ecotai.scenario import load_scenario
    from ecotai.sim.cosim import run_simulation

    toml = _import_sumo_route(tmp_path, "tools/sumolib/scenario/scenarios/RealWorld/RiLSA_example2/rilsa2.net.xml",
                              "em", "ms", "rilsa2")
    scen = dataclasses.replace(load_scenario(toml), seed=738666588)
    s = run_simulation(scen, make_controller("eco", predictor="gru"), 0).summary
    assert s["status"] == "arrived" and s["collisions"] == 0 and s["red_light_violations"] == 0
    assert s["overrides"].get(PERMISSIVE_YIELD, 0) >= 1


@pytest.mark.sumo
def test_cross_cars_of_a_short_approach_enter_upstream_and_miss_the_left_turning_eco_car(tmp_path):
    """Braunschweig's ``fokr_bs`` (SUMO's ``tools/game``): the route turns left at light 38 on a
    permissive green. The cross flow of the 17.6 m approach edge ``-5.5`` used to start on that
    edge, its cars appeared 1.3 s before the line at full speed, and with this trip's seed one
    hit the eco car after it had found the approach clear. Cross routes now start
    ``CROSS_APPROACH_M`` before their light, or where the network begins (here 132 m)."""
    import dataclasses
    import gzip
    import shutil

    from click.testing import CliRunner
    from ecotai.cli.main import cli

    from ecotai.controllers import make_controller
    from ecotai.paths import sumo_file
    from ecotai.scenario import load_scenario
    from ecotai.sim.cosim import run_simulation
    from ecotai.sim.network import CROSS_APPROACH_M, build_network

    src = sumo_file("tools/game/fokr_bs_demo/fokr_bs.net.xml.gz")
    if src is None:
        pytest.skip("the installed SUMO has no fokr_bs demo")
    net = tmp_path / "fokr.net.xml"
    with gzip.open(src) as f, open(net, "wb") as g:
        shutil.copyfileobj(f, g)
    toml = tmp_path / "fokr.toml"
    res = CliRunner().invoke(cli, ["scenario", "import", str(net), "--from", "1", "--to", "-3", "--out", str(toml)])
    assert res.exit_code == 0, res.output
    scen = dataclasses.replace(load_scenario(toml), seed=2120273827)
    import sumolib

    sn = sumolib.net.readNet(str(net))
    rm = build_network(scen, use_cache=False)
    short = [r for r in rm.cross_routes if r[1][-2] == "-5.5"]
    edges = short[0][1][:-1]  # the route up to the light, its exit left out
    assert edges[-1] == "-5.5" and len(edges) >= 3  # back to where the network begins (a dead end's turnaround)
    assert 100.0 < sum(sn.getEdge(e).getLength() for e in edges) < CROSS_APPROACH_M
    s = run_simulation(scen, make_controller("eco", predictor="gru"), 0).summary
    assert s["status"] == "arrived" and s["collisions"] == 0 and s["red_light_violations"] == 0


@pytest.mark.sumo
def test_cross_routes_walk_upstream_over_normal_edges_only(tmp_path):
    """SUMO's grid6 lists internal edges among an edge's predecessors; a cross route that took
    one was refused by SUMO ("no connection between edge 'bottom_in' and edge ':gneJ14_2'")."""
    from ecotai.scenario import load_scenario
    from ecotai.sim.network import build_network

    toml = _import_sumo_route(tmp_path, "tools/game/grid6/grid6.net.xml", "gneE28", "gneE29", "grid6")
    rm = build_network(load_scenario(toml), use_cache=False)
    assert rm.cross_routes and all(not e.startswith(":") for _, edges, _ in rm.cross_routes for e in edges)
    assert any(len(edges) > 2 for _, edges, _ in rm.cross_routes)  # some walked upstream


def _import_sumo_route(tmp_path, rel: str, frm: str, to: str, name: str):
    """``ecotai scenario import`` of a route on a network SUMO ships (``rel`` under SUMO_HOME;
    the test is skipped where the installed SUMO lacks it): the scenario TOML's path."""
    from click.testing import CliRunner
    from ecotai.cli.main import cli

    from ecotai.paths import sumo_file

    net = sumo_file(rel)
    if net is None:
        pytest.skip(f"the installed SUMO has no {rel}")
    toml = tmp_path / f"{name}.toml"
    res = CliRunner().invoke(cli, ["scenario", "import", str(net), "--from", frm, "--to", to, "--out", str(toml)])
    assert res.exit_code == 0, res.output
    return toml
