"""Closed loop: the eco controller through busy all-way stops (cross cars that do not yield)."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.sumo


@pytest.mark.parametrize("departure", [0, 1])
def test_eco_crosses_busy_all_way_stops_without_contact(departure):
    from test_eco_controller import FAST

    from ecotai.compare import run_controller
    from ecotai.controllers.eco import EcoController
    from ecotai.scenario import load_scenario

    # five all-way stops, 150-250 cross cars per hour each way; the ego used to wait at the
    # 1400 m stop until the 600 s limit (the human baseline takes ~233 s)
    s = run_controller(load_scenario("suite/stop_signs_only"), EcoController(predictor="cv", settings=FAST),
                       departure)
    assert s["status"] == "arrived", s["status"]
    assert s["collisions"] == 0
    assert s["stop_sign_violations"] == 0
    assert s["travel_time_s"] < 350.0  # 1.5 x the baseline (the old observation: 424 and 445 s)


def test_cross_cars_that_came_after_the_ego_are_held_until_it_has_cleared():
    """A seed whose cross cars on both sides kept the gap rule closed: the ego stood at its line
    until the 600 s limit while every later cross car went first. Those cars now owe it its turn."""
    import dataclasses

    from test_eco_controller import FAST

    from ecotai.controllers.eco import EcoController
    from ecotai.scenario import load_scenario
    from ecotai.sim.cosim import run_simulation

    scen = dataclasses.replace(load_scenario("suite/stop_signs_only"), seed=745036119)
    res = run_simulation(scen, EcoController(predictor="cv", settings=FAST), 1)
    s = res.summary
    assert s["status"] == "arrived" and s["collisions"] == 0 and s["stop_sign_violations"] == 0
    assert s["travel_time_s"] < 350.0
    held = [e for e in res.events if e.kind == "cross_yield"]
    assert any("held" in e.detail for e in held)
    # every hold is released (the ego's rear cleared the junction, or it did not take its turn)
    assert sum("held" in e.detail for e in held) == sum("released" in e.detail for e in held)
