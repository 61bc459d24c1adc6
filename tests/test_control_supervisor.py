"""Supervisor rules on hand-made observations: the speed-limit cap (a short slow segment)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from ecotai.control.safety import GapParams, SafetyParams
from ecotai.control.supervisor import SPEED_LIMIT, Supervisor, SupervisorSettings
from ecotai.control.thresholds import Thresholds

# a 16.7 m/s road with a 9 m turn at 6.51 m/s through a junction at 1042.8 m
SEGMENTS = ((0.0, 1042.8, 16.7, 0.0), (1042.8, 1051.8, 6.51, 0.0), (1051.8, 2094.6, 16.7, 0.0))


def _sup(segments=SEGMENTS, lead_m: float = 1.0) -> Supervisor:
    return Supervisor(GapParams(), SafetyParams(), SupervisorSettings(speed_limit_lead_m=lead_m), Thresholds(),
                      (), 5.0, 0.1, 2.0, segments=segments)


def _obs(x_m: float, v_mps: float, t_s: float = 10.0, limit_mps: float = 16.7):
    return SimpleNamespace(time_s=t_s, position_m=x_m, speed_mps=v_mps, lead=None, stop_cross_traffic=None,
                           stop_cross_imminent=False, stop_cross_reason=None, speed_limit_mps=limit_mps,
                           signals=[], yield_line_m=None, yield_reason=None)


def test_limit_cap_is_the_segment_limit_inside_it_and_a_braking_profile_before_it():
    sup = _sup()
    assert sup.limit_cap(1045.0, 0.1)[0] == pytest.approx(6.51)
    assert sup.limit_cap(500.0, 0.1)[0] == pytest.approx(16.7)  # far out: the road's own limit
    # 20 m before the turn: reach 6.51 m/s 1 m before it at 2 m/s^2, one call period ahead
    d = 1042.8 - 1022.8 - 1.0
    want = math.sqrt(6.51**2 + 2 * 2.0 * d) - 2.0 * 0.1
    cap, why = sup.limit_cap(1022.8, 0.1)
    assert cap == pytest.approx(want) and "6.51 m/s limit from 1042.8 m" in why
    assert sup.limit_cap(1042.0, 0.1)[0] == pytest.approx(6.51)  # within the lead distance
    assert sup.limit_cap(1051.8, 0.1)[0] == pytest.approx(16.7)  # out of the turn
    # the profile falls no faster with distance than the comfort deceleration allows
    xs = [1000.0 + 0.5 * n for n in range(80)]
    caps = [sup.limit_cap(x, 0.0)[0] for x in xs]
    pairs = list(zip(xs, caps, strict=True))
    for (x1, c1), (x2, c2) in zip(pairs, pairs[1:], strict=False):
        assert c1 >= c2 - 1e-9 and (c1 * c1 - c2 * c2) / (2 * (x2 - x1)) <= 2.0 + 1e-6


def test_speed_limit_rule_caps_a_target_above_the_limit_and_names_itself():
    sup = _sup()
    out = sup.supervise(_obs(1046.0, 6.5), 7.4, 5.0, 0.1, None, False)
    assert out.target_speed_mps == pytest.approx(6.51)
    assert out.rule == SPEED_LIMIT and "6.51 m/s limit" in out.reason
    assert out.bsg_torque_nm == 5.0  # a cap, not an emergency: the plan's torque split stays
    free = sup.supervise(_obs(1046.0, 6.5), 6.0, 5.0, 0.1, None, False)
    assert free.target_speed_mps == pytest.approx(6.0) and free.rule is None
    # no segments (a supervisor built without the route): no cap
    assert _sup(segments=()).supervise(_obs(1046.0, 6.5), 7.4, None, 0.1, None, False).rule is None


def test_speed_limit_rule_also_caps_an_emergency_fallback_without_renaming_it():
    sup = _sup()
    # 10 m before the turn at 12 m/s: the IDM fallback wants the road's 16.7 m/s limit
    out = sup.supervise(_obs(1032.8, 12.0), 0.0, None, 0.1, ("no_plan", "test"), False)
    assert out.rule == "no_plan" and out.emergency
    assert out.target_speed_mps == pytest.approx(sup.limit_cap(1032.8, 0.1)[0])
    assert out.target_speed_mps < 12.0 + 0.1 * 1.5


def test_a_yield_the_comfortable_profile_cannot_meet_is_an_emergency_stop_at_the_line():
    """``permissive_yield`` / ``permissive_stop``: 9.5 m short of the yield line at 6 m/s the cap is
    the comfortable stopping profile (not an emergency); 5.6 m short, where a stop at the
    comfort deceleration (2 m/s^2) needs 9 m, the ego brakes at the deceleration that stops it
    at the line (3.2 m/s^2, a named emergency, the ECM splitting the torque); 1 m short, where
    that would exceed ``SafetyParams.emergency_decel_mps2``, it cannot stop and is not braked
    harder than the comfortable cap."""
    from ecotai.control.supervisor import EMERGENCIES, PERMISSIVE_STOP, PERMISSIVE_YIELD

    sup = _sup(segments=())
    line = 400.0

    def at(x, v):
        o = _obs(x, v)
        o.yield_line_m, o.yield_reason = line, "priority car"
        return sup.supervise(o, 6.0, 5.0, 0.1, None, False)

    far = at(line - 9.5, 6.0)
    assert far.rule == PERMISSIVE_YIELD and not far.emergency and far.bsg_torque_nm == 5.0
    assert far.target_speed_mps == pytest.approx(sup.braking_cap(0.0, 9.5 - Thresholds().line_gap_m, 0.1))
    assert far.target_speed_mps < 6.0
    near = at(line - 5.6, 6.0)
    need = 36.0 / (2 * 5.6)
    assert near.rule == PERMISSIVE_STOP and near.emergency and PERMISSIVE_STOP in EMERGENCIES
    assert near.target_speed_mps == pytest.approx(6.0 - need * 0.1) and near.bsg_torque_nm is None
    assert "5.6 m to the line" in near.reason and "priority car" in near.reason
    too_close = at(line - 1.0, 6.0)  # 18 m/s^2 would be needed
    assert too_close.rule == PERMISSIVE_YIELD and not too_close.emergency
    assert at(line + 0.5, 3.0).rule is None  # past the line: the rule has ended
