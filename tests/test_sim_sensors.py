"""Cross-street vehicles and junction geometry at an all-way stop, read from a libsumo-like object
(no SUMO needed)."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from ecotai.sim.sensors import cross_cars, junction_conflict


def _ls(vehicles: dict[str, dict], lane_length: float = 200.0, shapes: dict | None = None):
    """vehicles: id -> {edge, pos, speed} (edge ':j_0' = inside junction j); shapes: lane -> points."""

    class TraCIException(Exception):
        pass

    def on_edge(edge):
        if edge not in {"j_sb_in", "j_nb_in", "j_wb_in", "main_in"}:
            raise TraCIException(edge)
        return [v for v, d in vehicles.items() if d["edge"] == edge]

    def shape(lane):
        if not shapes or lane not in shapes:
            raise TraCIException(lane)
        return shapes[lane]

    veh = SimpleNamespace(
        getLaneID=lambda v: vehicles[v]["edge"] + "_0",
        getLanePosition=lambda v: vehicles[v]["pos"],
        getSpeed=lambda v: vehicles[v]["speed"],
        getRoadID=lambda v: vehicles[v]["edge"],
        getIDList=lambda: list(vehicles),
    )
    def links(lane):  # (to lane, has priority, ...): j_wb_in is the major road of a priority stop
        return [("out_0", lane == "j_wb_in_0", True, True, ":j_1_0", "M" if lane == "j_wb_in_0" else "w", "s", 10.0)]

    def incoming(junction):
        if junction != "j":
            raise TraCIException(junction)
        return ["main_in", "j_sb_in", "j_nb_in", "j_wb_in", ":j_w0"]

    lane = SimpleNamespace(getLength=lambda ln: lane_length, getShape=shape, getWidth=lambda ln: 3.2,
                           getLinks=links)
    return SimpleNamespace(TraCIException=TraCIException, edge=SimpleNamespace(getLastStepVehicleIDs=on_edge, getLaneNumber=lambda e: 1),
                           vehicle=veh, lane=lane, junction=SimpleNamespace(getIncomingEdges=incoming))


EGO = {"edge": "main_in", "pos": 195.0, "speed": 0.0}


def test_cross_cars_on_the_approaches_and_in_the_junction():
    cars = {"ego": EGO, "far": {"edge": "j_sb_in", "pos": 10.0, "speed": 11.0},
            "near": {"edge": "j_nb_in", "pos": 190.0, "speed": 6.0},
            "inside": {"edge": ":j_0", "pos": 3.0, "speed": 4.0},
            "lead": {"edge": ":j_5", "pos": 2.0, "speed": 5.0}}  # ahead on the ego's own path
    got = {c.vehicle_id: c for c in cross_cars(_ls(cars), "j", "ego", own_lanes={":j_5_0", "main_in_0"},
                                               watch_m=150.0)}
    assert set(got) == {"near", "inside"}  # not the ego on its own approach, not the lead on its path
    assert got["near"].to_line_m == pytest.approx(10.0) and got["near"].speed_mps == 6.0
    assert not got["near"].in_junction and got["inside"].in_junction and got["near"].stops


def test_every_incoming_edge_but_the_ego_s_is_an_approach_and_the_major_road_does_not_stop():
    """An imported network's junction: its approaches are whatever edges come in (here j_wb_in,
    the major road of a priority stop, beside the suite-like ones), not only <id>_sb_in/_nb_in."""
    cars = {"ego": EGO, "major": {"edge": "j_wb_in", "pos": 150.0, "speed": 13.0},
            "behind": {"edge": "main_in", "pos": 180.0, "speed": 2.0}}  # queued behind the ego
    got = {c.vehicle_id: c for c in cross_cars(_ls(cars), "j", "ego", own_lanes={"main_in_0"})}
    assert set(got) == {"major"} and not got["major"].stops and got["major"].to_line_m == pytest.approx(50.0)
    assert cross_cars(_ls(cars), "nowhere", "ego", own_lanes={"main_in_0"}) == ()


def test_junction_conflict_from_the_lane_shapes():
    """The suite's built junction st4: the ego eastbound at y = -1.6, the cross lanes at x = 1405.47
    (southbound, line at y = 4) and 1408.67 (northbound, line at y = -7.2), all 3.2 m wide."""
    shapes = {"main_0": [(964.29, -1.6), (1399.87, -1.6)],
              "j_sb_in_0": [(1405.47, 120.0), (1405.47, 4.0)],
              "j_nb_in_0": [(1408.67, -120.0), (1408.67, -7.2)]}
    geo = junction_conflict(_ls({}, shapes=shapes), "main_0", ("j_sb_in_0", "j_nb_in_0"))
    assert geo.ego_clear_m == pytest.approx(1408.67 + 1.6 - 1399.87)  # far edge of the northbound lane
    assert geo.cross_entry_m == pytest.approx(4.0)  # both lines are 4 m from the ego's lane
    assert junction_conflict(_ls({}, shapes=shapes), "missing_0", ("j_sb_in_0",)) is None


def test_v2i_reports_the_green_and_the_legal_green_plus_yellow_windows():
    from ecotai.scenario import Scenario, Segment, Signal
    from ecotai.sim.sensors import v2i

    sig = Signal(id="s", position_m=200.0, cycle_s=60.0, green_s=20.0, yellow_s=4.0, offset_s=0.0)
    sc = Scenario(name="one", length_m=400.0, segments=(Segment(0.0, 400.0, 13.4, 0.0),), signals=(sig,),
                  departures_s=(0.0,))
    (obs,) = v2i(sc, 10.0, 50.0)
    assert obs.green_windows[0] == pytest.approx((10.0, 20.0))
    assert obs.legal_windows[0] == pytest.approx((10.0, 24.0))
    assert obs.legal_windows[1] == pytest.approx((60.0, 84.0))
    assert v2i(sc, 10.0, 250.0) == ()  # past the line
