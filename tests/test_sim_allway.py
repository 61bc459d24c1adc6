"""Right of way at an all-way stop with synthetic cross cars (no SUMO): arrival order and gaps."""

from __future__ import annotations

import math

import pytest

from ecotai.sim.allway import (
    AllWayParams,
    AllWayStop,
    ConflictGeometry,
    CrossCar,
    clear_time_s,
    cross_reach_s,
    crossing_length_m,
)

P = AllWayParams()
GEO = ConflictGeometry(ego_clear_m=10.4, cross_entry_m=4.0)
#: The ego 1.5 m short of its line: rear clear after 1.5 + 10.4 + 4.6 m from standstill, + margin [s].
NEED = clear_time_s(1.5 + 10.4 + 4.6, P.clear_accel_mps2) + P.clear_margin_s


def _stop() -> AllWayStop:
    return AllWayStop("j", GEO, ego_length_m=4.6, stop_speed_mps=0.1, stop_zone_m=5.0)


def _standing(aw: AllWayStop, t: float, cars=(), x: float = 1.5, v: float = 0.0):
    return aw.update(t, x, v, cars)


def test_clear_street_and_the_clearing_time():
    aw = _stop()
    assert aw.ego_clear_s(1.5) == pytest.approx(NEED)
    assert NEED == pytest.approx(math.sqrt(2 * 16.5 / 1.2) + 1.5)
    r = _standing(aw, 10.0)
    assert not r.cross and r.rule == "clear" and aw.ego_arrival_s == 10.0


def test_a_car_inside_the_junction_always_blocks():
    aw = _stop()
    _standing(aw, 10.0)
    r = _standing(aw, 30.0, [CrossCar("x", 0.0, 0.3, in_junction=True)])  # long after the ego arrived
    assert r.cross and r.imminent and r.rule == "inside" and "x" in r.reason


def test_first_come_first_served_by_our_own_arrival_times():
    """Arrival order is kept here, not SUMO's waiting time: the ego's creep (0.2 m/s at 13 s) does
    not make it later than a car that stopped at 12 s."""
    aw = _stop()
    first = CrossCar("a", 0.3, 0.0)
    r = _standing(aw, 9.0, [first], x=4.0, v=2.0)  # the ego still rolling into the zone
    assert r.cross and r.rule == "first" and aw.ego_arrival_s is None
    _standing(aw, 10.0, [first])
    assert aw.ego_arrival_s == 10.0 and aw.arrivals_s["a"] == 9.0
    assert _standing(aw, 11.0, [first]).rule == "first"
    later = CrossCar("b", 0.4, 0.0)
    _standing(aw, 12.0, [later])  # "a" has gone through; "b" stops after the ego
    r = _standing(aw, 13.0, [later], x=1.4, v=0.2)
    assert aw.ego_arrival_s == 10.0 and aw.arrivals_s == {"b": 12.0}
    assert r.rule == "not_yielding" and not r.imminent  # its turn is the ego's, but it may not yield
    # it stood still and never went: once its wait is over it is still a threat, as long as it is there
    assert _standing(aw, 40.0, [later]).rule == "not_yielding"
    assert not _standing(aw, 41.0, []).cross and aw.arrivals_s == {}


@pytest.mark.parametrize("d,v,blocks", [(80.0, 11.2, False), (30.0, 9.0, False), (12.0, 6.5, True)])
def test_gap_acceptance_of_an_approaching_car_that_can_stop(d, v, blocks):
    aw = _stop()
    _standing(aw, 10.0)
    reach, stops = cross_reach_s(CrossCar("x", d, v), P, GEO.cross_entry_m)
    assert stops and reach == pytest.approx(2 * d / v + P.cross_min_wait_s + clear_time_s(4.0, P.cross_accel_mps2))
    r = _standing(aw, 11.0, [CrossCar("x", d, v)])
    assert r.cross is blocks and (r.rule == "gap") is blocks and not r.imminent
    if not blocks:
        assert "gap accepted" in r.reason


def test_a_car_that_cannot_stop_at_its_line_is_imminent():
    aw = _stop()
    _standing(aw, 10.0)
    fast = CrossCar("x", 20.0, 13.0)  # needs 4.2 m/s^2 to stop: it runs the sign, 1.9 s out
    reach, stops = cross_reach_s(fast, P, GEO.cross_entry_m)
    assert not stops and reach == pytest.approx(24.0 / 13.0)
    r = _standing(aw, 11.0, [fast])
    assert r.cross and r.imminent and r.rule == "running"
    slowing = CrossCar("x", 8.0, 6.0)  # the same car braking: 2.25 m/s^2 to stop, it will stop
    r = _standing(aw, 12.0, [slowing])
    assert r.cross and not r.imminent and r.rule == "gap"


def test_queued_standing_car_short_of_the_line_is_not_an_arrival():
    aw = _stop()
    _standing(aw, 10.0)
    r = _standing(aw, 11.0, [CrossCar("q", 9.0, 0.0)])  # behind another car, 9 m from the line
    assert not r.cross and aw.arrivals_s == {}


def test_crossing_length_from_the_lane_offsets():
    offs = {"a__j_0": 0.0, ":j_5_0": 100.0, "j__b_0": 114.4, "b__c_0": 300.0}
    assert crossing_length_m(offs, 100.0) == pytest.approx(14.4)
    assert crossing_length_m(offs, 400.0) == 0.0


def _yielding() -> AllWayStop:
    return AllWayStop("j", GEO, ego_length_m=4.6, stop_speed_mps=0.1, stop_zone_m=5.0, cross_yields=True)


def test_cross_cars_that_stop_after_the_ego_owe_it_its_turn_and_are_held():
    aw = _yielding()
    first = CrossCar("a", 0.3, 0.0)
    _standing(aw, 9.0, [first], x=4.0, v=2.0)  # "a" stands at its line before the ego arrives
    assert _standing(aw, 10.0, [first]).rule == "first"
    assert aw.yields(10.0, 1.5, 0.0) == ([], [])  # "a" goes first: nothing to hold
    later = CrossCar("b", 0.4, 0.0)
    approaching = CrossCar("c", 12.0, 6.5)  # can stop at its line (1.8 m/s^2): it will, and then yield
    r = _standing(aw, 12.0, [later, approaching])  # "a" has gone through
    assert not r.cross and "ego's turn" in r.reason and aw.turn_since_s == 12.0
    assert aw.yields(12.0, 1.5, 0.0) == (["b"], [])
    assert aw.yields(12.1, 1.5, 0.0) == ([], [])  # held once
    # the ego moves off and through: "b" is released once the ego's rear is clear of the junction
    assert aw.yields(15.0, -5.0, 4.0) == ([], [])
    assert aw.yields(17.0, -(GEO.ego_clear_m + 4.6) - 0.1, 6.0) == ([], ["b"])
    assert aw.yields(18.0, -30.0, 8.0) == ([], []) and not aw.cross_yields


def test_a_cross_car_that_stops_at_the_same_step_as_the_ego_goes_first():
    """Both stand from the same step: the cross car is first (not held, not left to go unheld
    into a junction the ego was told is its own); once it has gone, the ego's turn."""
    aw = _yielding()
    tie = CrossCar("a", 0.6, 0.4)
    _standing(aw, 28.7, [CrossCar("a", 0.7, 0.6)], v=0.2)  # neither stands yet
    r = _standing(aw, 28.8, [tie])
    assert r.cross and r.rule == "first" and aw.arrivals_s["a"] == aw.ego_arrival_s == 28.8
    assert aw.yields(28.8, 1.5, 0.0) == ([], [])  # it goes first: nothing to hold
    assert _standing(aw, 31.0, [CrossCar("a", 0.1, 0.6)]).rule == "first"  # moving off: still its turn
    assert _standing(aw, 33.0, []).rule == "clear"  # gone through


def test_without_the_held_order_a_later_car_still_blocks():
    """The same scene with nothing that makes cross cars yield: rule 5's gap test."""
    aw = _stop()
    _standing(aw, 10.0)
    assert _standing(aw, 12.0, [CrossCar("b", 0.4, 0.0)]).rule == "not_yielding"
    assert aw.yields(12.0, 1.5, 0.0) == ([], [])


def test_a_car_that_owes_the_turn_but_moves_off_blocks():
    aw = _yielding()
    _standing(aw, 10.0)
    _standing(aw, 11.0, [CrossCar("b", 0.4, 0.0)])
    assert aw.arrivals_s == {"b": 11.0}  # not held yet (the co-simulation holds at its next step)
    r = _standing(aw, 11.1, [CrossCar("b", 0.2, 1.0)])
    assert r.cross and r.imminent and r.rule == "entering" and aw.turn_since_s is None


def test_held_cars_go_first_when_the_ego_does_not_take_its_turn():
    aw = _yielding()
    _standing(aw, 10.0)
    b = CrossCar("b", 0.4, 0.0)
    assert not _standing(aw, 11.0, [b]).cross
    assert aw.yields(11.0, 1.5, 0.0) == (["b"], [])
    patience = P.yield_patience_s
    assert aw.yields(10.0 + patience - 0.1, 1.5, 0.0) == ([], [])  # still waiting for the ego
    assert aw.yields(11.0 + patience, 1.5, 0.0) == ([], ["b"])  # the ego stood with its turn
    r = _standing(aw, 11.1 + patience, [b])
    assert r.cross and r.rule == "first"  # "b" is now ahead in the order
    assert aw.yields(11.1 + patience, 1.5, 0.0) == ([], [])  # and not held again


def test_major_road_cars_of_a_priority_stop_keep_their_speed_and_are_never_held():
    aw = _yielding()
    _standing(aw, 10.0)
    near = CrossCar("m", 40.0, 12.0, stops=False)  # would stop comfortably, but it has no stop sign
    reach, stops = cross_reach_s(near, P, GEO.cross_entry_m)
    assert not stops and reach == pytest.approx(44.0 / 12.0)
    r = _standing(aw, 11.0, [near])
    assert r.cross and r.imminent and r.rule == "running" and "major road" in r.reason
    far = CrossCar("m", 150.0, 12.0, stops=False)
    assert not _standing(aw, 12.0, [far]).cross
    queued = CrossCar("q", 0.5, 0.0, stops=False)  # standing at the junction: no place in the order
    assert not _standing(aw, 13.0, [queued]).cross and aw.arrivals_s == {}
    assert aw.yields(13.0, 1.5, 0.0) == ([], [])
