"""The free-road floor (``PlannerSettings.free_min_speed_mps``): which boundaries are free of
stops and crawls, behind a lead that stands, drives off or is forecast to, near signals and
slow turns, and the re-solves when the floor or the forecast's exemption leaves no plan."""

from __future__ import annotations

import types

import numpy as np
import pytest
from ecotai.kernels import reference as kref
from planner_setup import GAP, MS, PS, VEH, dp, with_settings

from ecotai.control.forecast import LeadForecast, SignalInfo
from ecotai.control.plan import PlanMode
from ecotai.control.planner import Planner
from ecotai.longterm import plan_longterm
from ecotai.problem import (
    RouteData,
    vehicle_bsg_limits_nm,
    vehicle_soc_bounds,
    vehicle_stage_model,
    vehicle_standstill_model,
)


def test_the_free_road_floor_applies_only_where_nothing_explains_a_stop(mpc):
    """Free boundaries: not the start, not a signal's set-back boundary, and short of where the
    lead could constrain the ego; with the floor off there are none."""
    sig = SignalInfo(300.0, ((50.0, 80.0),))
    lead = LeadForecast(position_m=260.0, speed_mps=0.0, pred_speed_mps=np.zeros(50))
    b = mpc.build(0.0, 200.0, 10.0, 0.55, [sig], None, ())
    pos = b.problem.boundary_position_m
    free = mpc.standing.free_boundaries(pos, b.k_global, None, end_fixed=False)
    assert not free[0]
    assert not free[np.argmin(np.abs(pos - (300.0 - PS.stop_setback_m)))]
    assert free[(pos > 200.0) & (pos < 290.0)].all()
    with_lead = mpc.standing.free_boundaries(pos, b.k_global, lead, end_fixed=False)
    reach = 260.0 - GAP.d0_m - MS.gap_margin_m - GAP.time_gap_s * 14.0 - PS.dd_m
    assert not with_lead[pos >= reach].any() and with_lead[(pos > 200.0) & (pos < reach)].all()
    off = with_settings(mpc, free_min_speed_mps=0.0)
    assert not off.standing.free_boundaries(pos, b.k_global, None, end_fixed=False).any()
    assert not off.build(0.0, 200.0, 10.0, 0.55, [sig], None, ()).floored
    assert b.floored


def test_rolling_within_a_first_stage_of_a_red_line_is_a_kinematic_stop_to_it(mpc):
    """1.8 m/s, 2.5 m short of a red signal's set-back boundary (closer than
    ``min_first_stage_m``): the snap would start the DP on that boundary still moving, where
    no move may leave it (it had no plan: the supervisor's ``no_plan`` fallback braked); the
    plan is a kinematic stop at the boundary, within the comfort deceleration. Green on
    arrival, the DP drives through as before."""
    line = 300.0 - PS.stop_setback_m
    x = line - 2.5
    assert 2.5 < MS.min_first_stage_m
    red = SignalInfo(300.0, ((50.0, 80.0),))
    r = mpc.plan(10.0, x, 1.8, 0.55, [red], None, ())
    assert r.mode is PlanMode.KINEMATIC_STOP, (r.mode, r.reason)
    assert r.trajectory.position_m[-1] == pytest.approx(line) and r.trajectory.speed_mps[-1] == 0.0
    assert 1.8**2 / (2 * 2.5) <= PS.decel_max_mps2
    green = SignalInfo(300.0, ((0.0, 60.0),))
    assert mpc.plan(10.0, x, 1.8, 0.55, [green], None, ()).mode is PlanMode.DP


def test_a_slow_turn_keeps_the_floor_elsewhere_and_is_not_free_itself():
    """A 9 m turn at 3.65 m/s (below twice the 3.5 m/s floor) at 450 m: the floor stays 3.5 m/s
    on the rest of the route (it used to halve for the whole route: the plan crawled at
    2-2.5 m/s towards reds far from the turn), and the turn's own boundaries are not free,
    so its limit stays plannable; the plan through the turn keeps to its limit."""
    route = RouteData(length_m=600.0, segments=((0.0, 450.0, 14.0, 0.0), (450.0, 459.0, 3.65, 0.0),
                                                (459.0, 600.0, 14.0, 0.0)), signals_m=(300.0,))
    veh = VEH
    model = vehicle_stage_model(veh)
    lt = plan_longterm(route, model, PS, 0.55, vehicle_soc_bounds(veh), vehicle_bsg_limits_nm(veh),
                       solver=kref.solve_longterm)
    slow = Planner(lt, model, vehicle_standstill_model(veh), PS, MS, GAP)
    assert slow.standing.floor_mps == pytest.approx(4.0)  # the 1 m/s grid's first speed >= 3.5
    b = slow.build(0.0, 330.0, 10.0, 0.55, [], None, ())
    pos = b.problem.boundary_position_m
    free = slow.standing.free_boundaries(pos, b.k_global, None, end_fixed=False)
    turn = (pos >= 450.0 - 1e-6) & (pos <= 459.0 + 1e-6)
    assert turn.any() and not free[turn].any()
    assert free[(pos > 340.0) & (pos < 440.0)].all()
    plan = dp(slow.plan(0.0, 330.0, 10.0, 0.55, [], None, ()))
    inside = (plan.position_m >= 450.0) & (plan.position_m <= 459.0)
    assert inside.any() and np.all(plan.speed_mps[inside] <= 3.65 + 1e-9)
    before = (plan.position_m > 340.0) & (plan.position_m < 440.0)
    assert np.all(plan.speed_mps[before] >= slow.standing.floor_mps - 1e-9)


def _junction_planner():
    """A signal at 300 m whose stop line starts a 9 m turn at 6.5 m/s (a junction's internal
    lane, as imported networks have them), the next signal at 400 m."""
    route = RouteData(length_m=600.0, segments=((0.0, 300.0, 14.0, 0.0), (300.0, 309.0, 6.5, 0.0),
                                                (309.0, 600.0, 14.0, 0.0)), signals_m=(300.0, 400.0))
    model = vehicle_stage_model(VEH)
    lt = plan_longterm(route, model, PS, 0.55, vehicle_soc_bounds(VEH), vehicle_bsg_limits_nm(VEH),
                       solver=kref.solve_longterm)
    return Planner(lt, model, vehicle_standstill_model(VEH), PS, MS, GAP)


def test_a_turn_through_a_junction_has_its_own_floor_and_no_stand():
    """The turn's boundaries (6.5 m/s, below twice the floor) get half their limit as a floor,
    3 m/s on the 1 m/s grid (``StandingRules.slow_floor_mps``). Standing at 280 m with 40 s of
    green at 300 m and the next light red until 60 s: the plan drives through the junction and
    stands at the next red line; with no floor on the turn it stood at the turn's exit, inside
    the junction, from 17 s to 50 s. Red at 300 m: it stops at that line and launches through
    the turn at 3 m/s or more."""
    jp = _junction_planner()
    st = jp.standing
    pos = jp.lt.route_grid.boundary_position_m
    turn = (pos >= 300.0 - 1e-6) & (pos <= 309.0 + 1e-6)
    assert st.levels_mps == [4.0, 3.0] and np.all(st.slow_floor_mps[turn] == 3.0)
    assert not st.slow_floor_mps[~turn].any()
    nxt = 400.0 - PS.stop_setback_m
    green = [SignalInfo(300.0, ((0.0, 40.0),)), SignalInfo(400.0, ((60.0, 100.0),))]
    plan = dp(jp.plan(0.0, 280.0, 0.0, 0.55, green, None, ()))
    inside = (plan.position_m >= 300.0 - 1e-6) & (plan.position_m <= 309.0 + 1e-6)
    assert inside.any() and np.all(plan.speed_mps[inside] >= 3.0 - 1e-9)
    k = int(np.argmin(np.abs(plan.position_m - nxt)))
    assert plan.speed_mps[k] == 0.0 and plan.depart_s[k] >= 60.0 - 1e-9  # it waits at the red line
    red = [SignalInfo(300.0, ((30.0, 70.0),)), SignalInfo(400.0, ((30.0, 100.0),))]
    plan = dp(jp.plan(0.0, 250.0, 8.0, 0.55, red, None, ()))
    k = int(np.argmin(np.abs(plan.position_m - (300.0 - PS.stop_setback_m))))
    assert plan.speed_mps[k] == 0.0 and plan.depart_s[k] >= 30.0 - 1e-9
    after = (plan.position_m > 300.0 + 1e-6) & (plan.position_m <= 309.0 + 1e-6)
    assert after.any() and np.all(plan.speed_mps[after] >= 3.0 - 1e-9)


def test_a_boundary_too_close_after_a_stop_line_for_a_launch_to_the_floor_is_not_free(mpc):
    """A stage of 4 m after a stop line is shorter than a launch from standstill to the floor
    speed at the comfort acceleration (3.5^2 / (2 x 1.5) = 4.1 m): that boundary is not free
    (else standing at the line had no plan), the next one (10 m on) is."""
    rg = mpc.lt.route_grid
    assert rg.signal_boundaries
    k_sig = rg.signal_boundaries[0]
    others = [k for k in range(1, 40) if k not in rg.signal_boundaries and k not in rg.stop_boundaries][:3]
    bpos = np.array([200.0, 210.0, 220.0, 224.0, 234.0])
    glob = np.array([-1, others[0], k_sig, others[1], others[2]])
    free = mpc.standing.free_boundaries(bpos, glob, None, end_fixed=False)
    assert free.tolist() == [False, True, False, False, True]
    assert mpc.standing.floor_mps ** 2 / (2 * PS.accel_max_mps2) > 4.0
    wide = mpc.standing.free_boundaries(np.array([200.0, 210.0, 220.0, 230.0, 240.0]), glob, None, end_fixed=False)
    assert wide.tolist() == [False, True, False, True, True]


def test_a_boundary_just_short_of_a_green_line_is_free(mpc):
    """3 m before a signal's set-back boundary (less than a stop from the floor speed at the
    comfort deceleration, 3.5^2 / (2 x 2.0) = 3.06 m) a boundary is not free while the ego
    might stop at that line; when a drive reaches the line in green (``green_on_arrival``,
    handed in as ``green``) it is free, and so is the line: the plan launched behind a queue
    crawled at 2 m/s through a green 12 m ahead."""
    rg = mpc.lt.route_grid
    k_sig = rg.signal_boundaries[0]
    others = [k for k in range(1, 40) if k not in rg.signal_boundaries and k not in rg.stop_boundaries][:3]
    bpos = np.array([200.0, 210.0, 217.0, 220.0, 230.0])
    glob = np.array([-1, others[0], others[1], k_sig, others[2]])
    assert mpc.standing.floor_mps ** 2 / (2 * PS.decel_max_mps2) > 3.0
    closed = mpc.standing.free_boundaries(bpos, glob, None, end_fixed=False)
    assert closed.tolist() == [False, True, False, False, True]
    green = np.array([False, False, False, True, False])
    open_ = mpc.standing.free_boundaries(bpos, glob, None, end_fixed=False, green=green)
    assert open_.tolist() == [False, True, True, True, True]


def test_a_lead_that_drives_off_does_not_hold_a_standing_ego(mpc):
    """Standing at 100 m, 25 m behind a lead: a lead forecast to stand holds the ego (it may wait
    at its start); one forecast to drive off at 2 m/s² does not (``StandingRules.free_start``
    on the forecast: a launch now keeps the safe gap; the present-rear rule held it), and the
    plan drives off at once."""
    t = np.arange(1, 601) * 0.1
    standing = LeadForecast(position_m=125.0, speed_mps=0.0, pred_speed_mps=np.zeros(600))
    leaving = LeadForecast(position_m=125.0, speed_mps=1.0, pred_speed_mps=np.clip(1.0 + 2.0 * t, 0.0, 14.0))
    rules = mpc.standing
    for lead, held in ((standing, True), (leaving, False)):
        b = mpc.build(50.0, 100.0, 0.0, 0.55, [], lead, ())
        lead_at = (b.lead_time_s - 50.0, b.lead_position_m)
        assert rules.launch_blocked(100.0, *lead_at) is held
        assert rules.free_start(100.0, 50.0, [], lead, (), lead_at=lead_at) is not held
        assert np.isinf(b.problem.wait_cost_at(0)) is not held
    assert 100.0 >= rules.lead_reach_m(125.0, float(np.max(mpc.lt.route_grid.limit_cap_mps)))
    plan = dp(mpc.plan(50.0, 100.0, 0.0, 0.55, [], leaving))
    assert plan.depart_s[0] == pytest.approx(plan.time_s[0])  # no wait at the start
    assert plan.speed_at(53.0) > 1.0


def test_a_slow_roll_just_short_of_a_boundary_starts_the_plan_at_its_earliest_arrival(mpc):
    """Rolling at 0.3 m/s 2 m short of a boundary (closer than ``min_first_stage_m``): the plan
    starts there at the earliest arrival at the comfort acceleration (~1.5 s), not at
    distance / speed (~6.7 s), which made the ego crawl at its roll speed."""
    pos = mpc.lt.route_grid.boundary_position_m
    x = float(pos[10]) - 2.0
    b = mpc.build(50.0, x, 0.3, 0.55, [], None, ())
    a = PS.accel_max_mps2
    assert b.t_offset_s == pytest.approx((np.sqrt(0.09 + 2 * a * 2.0) - 0.3) / a)
    assert b.t_offset_s < 2.0 / 0.3 / 3
    fast = mpc.build(50.0, x, 12.0, 0.55, [], None, ())
    assert fast.t_offset_s == pytest.approx(2.0 / 12.0, rel=0.02)  # at speed: about distance / speed


def test_the_boundary_just_ahead_of_an_ego_rolling_at_the_floor_is_free(mpc):
    """4.5 m short of a boundary (less than a launch to the floor speed at the comfort
    acceleration): from standstill it is not free (the floor would leave no plan), rolling at
    the floor speed it is — the launch rule let the DP stop there and crawl off again."""
    rules = mpc.standing
    pos = mpc.lt.route_grid.boundary_position_m
    x = float(pos[10]) - 4.5
    assert 4.5 < rules.floor_mps ** 2 / (2 * PS.accel_max_mps2)
    b = mpc.build(0.0, x, rules.floor_mps, 0.55, [], None, ())
    bp, glob = b.problem.boundary_position_m, b.k_global
    assert bp[1] == pytest.approx(pos[10])
    assert not rules.free_boundaries(bp, glob, None, end_fixed=False, v0_mps=0.0)[1]
    rolling = rules.free_boundaries(bp, glob, None, end_fixed=False, v0_mps=rules.floor_mps)
    assert rolling[1] and not rolling[0]


def test_a_lead_driving_off_ahead_exempts_no_boundary_within_its_forecast_from_the_floor(mpc):
    """Rolling at 1.2 m/s at 100 m, 12 m behind a lead that drives off at 1.5 m/s² (forecast
    for 10 s, then held): a drive at the floor keeps the safe gap to it (``floor_blocked`` is
    False), so the boundaries the ego reaches within the forecast are free: the sweep, timing a
    green 60 s away at the signal at 300 m, has no state below the floor there; only boundaries beyond
    the forecast keep the lead's reach (the held forecast does not say where the lead will
    stop). A lead forecast to stop holds the ego below the floor: its reach stands."""
    rules = mpc.standing
    t = np.arange(1, 101) * 0.1
    leaving = LeadForecast(position_m=112.0, speed_mps=4.5, pred_speed_mps=np.clip(4.5 + 1.5 * t, 0.0, 14.0))
    stopping = LeadForecast(position_m=112.0, speed_mps=4.5, pred_speed_mps=np.clip(4.5 - 1.5 * t, 0.0, 14.0))
    now, x0, v0 = 50.0, 100.0, 1.2
    sig = SignalInfo(300.0, ((now + 60.0, now + 90.0),))
    horizon = 100 * 0.1
    for lead, blocked in ((leaving, False), (stopping, True)):
        b = mpc.build(now, x0, v0, 0.55, [sig], lead, ())
        bp, glob = b.problem.boundary_position_m, b.k_global
        lead_at = (b.lead_time_s - now, b.lead_position_m)
        assert rules.floor_blocked(bp[0], v0, *lead_at) is blocked
        reach = rules.free_boundaries(bp, glob, lead, end_fixed=False, lead_at=lead_at, v0_mps=v0)
        told = rules.free_boundaries(bp, glob, lead, end_fixed=False, lead_at=lead_at, v0_mps=v0,
                                     forecast_s=horizon)
        assert np.all(reach <= told)  # the forecast only ever frees boundaries
        if blocked:
            assert np.array_equal(reach, told)
        else:
            freed = told & ~reach
            assert freed.any() and np.all(bp[freed] < 300.0)
    # the sweep itself: no state below the floor (standing or crawling) on the freed boundaries
    # (before, every speed was reachable there)
    b = mpc.build(now, x0, v0, 0.55, [sig], leaving, ())
    _, sol, _ = mpc.solve_built(b)
    J = np.asarray(sol.J)
    bp = b.problem.boundary_position_m
    crawl = mpc.lt.grids.v_grid < rules.floor_mps - 1e-9
    near = np.nonzero((bp > x0 + 5.0) & (bp < x0 + 60.0))[0]
    assert len(near) and crawl.any()
    for j in near:
        assert not np.isfinite(J[j][crawl]).any()
        assert np.isfinite(J[j][~crawl]).any()


def test_when_the_boundaries_the_forecast_frees_leave_no_plan_the_leads_reach_exempts_them_again(mpc, monkeypatch):
    """The floor on the boundaries the lead's forecast freed leaves no plan (a lead forecast to
    move off its queue later than the ego would pass them at the floor): the planner solves
    again with the lead's reach exempting them, and drops the floor only when that leaves no
    plan either — one weaker floor at a time, not straight to none."""
    t = np.arange(1, 101) * 0.1
    leaving = LeadForecast(position_m=140.0, speed_mps=4.5, pred_speed_mps=np.clip(4.5 + 0.5 * t, 0.0, 14.0))
    now, x0, v0 = 50.0, 100.0, 1.2
    sig = SignalInfo(300.0, ((now + 60.0, now + 90.0),))
    assert mpc.build(now, x0, v0, 0.55, [sig], leaving, ()).forecast_freed
    reach = mpc.build(now, x0, v0, 0.55, [sig], leaving, (), trust_forecast=False)
    assert reach.floored and not reach.forecast_freed
    real = Planner.solve_built

    def failing(reach_ok: bool, tried: list):
        """``solve_built`` that finds no plan on a forecast-freed floor (and, unless
        ``reach_ok``, on any floor), recording (floored, forecast_freed) of each build."""
        def solve_built(self, built):
            floored = bool(built.floored)
            tried.append((floored, bool(built.forecast_freed)))
            b, sol, ro = real(self, built)
            if built.forecast_freed or (floored and not reach_ok):
                ro = types.SimpleNamespace(**{**vars(ro), "feasible": np.array([True, False])})
            return b, sol, ro
        return solve_built

    for reach_ok, expect in ((True, [(True, True), (True, False)]),
                             (False, [(True, True), (True, False), (False, False)])):
        tried: list = []
        monkeypatch.setattr(Planner, "solve_built", failing(reach_ok, tried))
        r = mpc.plan(now, x0, v0, 0.55, [sig], leaving)
        assert r.mode is PlanMode.DP
        assert tried[:len(expect)] == expect
        monkeypatch.setattr(Planner, "solve_built", real)


def test_no_stand_at_a_green_line_just_after_a_slow_start():
    """A light's set-back line 3 m past the boundary the ego starts from at 2 m/s (under the
    floor): the launch margin leaves that line's speed free (the floor could not be reached
    in 3 m), which also allowed a stand there; the DP, with a long red further on, planned
    to stop at the green line and wait through it. A green reached in its green explains no
    stand: the wait there is closed; a red line keeps it."""
    route = RouteData(length_m=600.0, segments=((0.0, 600.0, 14.0, 0.0),), stop_signs_m=(590.0,),
                      signals_m=(295.0,))
    model = vehicle_stage_model(VEH)
    lt = plan_longterm(route, model, PS, 0.55, vehicle_soc_bounds(VEH), vehicle_bsg_limits_nm(VEH),
                       solver=kref.solve_longterm)
    planner = Planner(lt, model, vehicle_standstill_model(VEH), PS, MS, GAP)
    line = 295.0 - PS.stop_setback_m
    for v0 in (1.0, 2.0, 3.0):
        green = planner.build(100.0, 289.9, v0, 0.55, [SignalInfo(295.0, ((0.0, 1000.0),))], None, ())
        red = planner.build(100.0, 289.9, v0, 0.55, [SignalInfo(295.0, ((200.0, 260.0),))], None, ())
        k = int(np.argmin(np.abs(green.problem.boundary_position_m - line)))
        assert k == 1 and green.problem.boundary_position_m[k] == pytest.approx(line)
        assert np.isinf(green.problem.wait_cost[k])
        assert np.isfinite(red.problem.wait_cost[k])
