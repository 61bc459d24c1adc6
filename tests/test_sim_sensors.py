"""Cross traffic at an all-way stop, read from a libsumo-like object (no SUMO needed)."""

from __future__ import annotations

from types import SimpleNamespace

from ecotai.sim.sensors import CROSS_WATCH_M, cross_traffic


def _ls(vehicles: dict[str, dict], lane_length: float = 200.0):
    """vehicles: id -> {edge, pos, speed, wait} (edge ':j_0' = inside junction j)."""

    class TraCIException(Exception):
        pass

    def on_edge(edge):
        if edge not in {"j_sb_in", "j_nb_in"}:
            raise TraCIException(edge)
        return [v for v, d in vehicles.items() if d["edge"] == edge]

    veh = SimpleNamespace(
        getLaneID=lambda v: vehicles[v]["edge"] + "_0",
        getLanePosition=lambda v: vehicles[v]["pos"],
        getSpeed=lambda v: vehicles[v]["speed"],
        getWaitingTime=lambda v: vehicles[v]["wait"],
        getRoadID=lambda v: vehicles[v]["edge"],
        getIDList=lambda: list(vehicles),
    )
    return SimpleNamespace(TraCIException=TraCIException, edge=SimpleNamespace(getLastStepVehicleIDs=on_edge),
                           vehicle=veh, lane=SimpleNamespace(getLength=lambda lane: lane_length))


EGO = {"edge": "main_in", "pos": 195.0, "speed": 0.0, "wait": 2.0}


def test_clear_cross_street():
    far = {"edge": "j_sb_in", "pos": 200.0 - CROSS_WATCH_M - 5.0, "speed": 13.0, "wait": 0.0}
    assert cross_traffic(_ls({"ego": EGO, "far": far}), "j", "ego") is False


def test_vehicle_in_the_junction_or_moving_in_is_cross_traffic():
    inside = {"edge": ":j_0", "pos": 3.0, "speed": 4.0, "wait": 0.0}
    assert cross_traffic(_ls({"ego": EGO, "x": inside}), "j", "ego") is True
    coming = {"edge": "j_nb_in", "pos": 200.0 - 10.0, "speed": 6.0, "wait": 0.0}
    assert cross_traffic(_ls({"ego": EGO, "x": coming}), "j", "ego") is True


def test_standing_cross_vehicle_goes_first_only_if_it_arrived_first():
    first = {"edge": "j_sb_in", "pos": 199.5, "speed": 0.0, "wait": 3.0}
    later = {"edge": "j_sb_in", "pos": 199.5, "speed": 0.0, "wait": 1.0}
    assert cross_traffic(_ls({"ego": EGO, "x": first}), "j", "ego") is True
    assert cross_traffic(_ls({"ego": EGO, "x": later}), "j", "ego") is False
