"""Planner: signal windows, the predicted-lead gap, a blocking stopped lead, plan modes,
Taichi against the NumPy reference on problems built from the real vehicle."""

from __future__ import annotations

import dataclasses
import types

import numpy as np
import pytest
from ecotai.kernels import reference as kref
from ecotai.kernels.rollout import rollout
from planner_setup import GAP, MS, PS, VEH, crossing_time, dp

from ecotai.control.forecast import LeadForecast, SignalInfo
from ecotai.control.plan import PlanMode, Trajectory
from ecotai.control.planner import Planner
from ecotai.control.planner_settings import PlannerSettings
from ecotai.control.stops import stop_point_m
from ecotai.longterm import plan_longterm
from ecotai.problem import (
    RouteData,
    vehicle_bsg_limits_nm,
    vehicle_soc_bounds,
    vehicle_stage_model,
    vehicle_standstill_model,
)


def test_red_light_plan_crosses_only_in_green(mpc):
    now = 100.0
    line = 300.0 - PS.stop_setback_m
    # red now, green from now + 25 s: at 12 m/s the ego would arrive after ~8 s
    sig = SignalInfo(300.0, ((now + 25.0, now + 60.0),))
    plan = dp(mpc.plan(now, 200.0, 12.0, 0.55, [sig], None))
    t_cross, _ = crossing_time(plan, line)
    assert t_cross >= now + 25.0 + MS.green_start_margin_s - 1e-6
    assert t_cross <= now + 60.0 - MS.green_end_margin_s + 1e-6
    assert np.all(plan.speed_mps <= 14.0 + 1e-9)
    # the same without the signal goes through earlier
    free = dp(mpc.plan(now, 200.0, 12.0, 0.55, [], None))
    assert crossing_time(free, line)[0] < t_cross


def test_missed_green_waits_for_the_next_one(mpc):
    now = 10.0
    line = 300.0 - PS.stop_setback_m
    # green now but ending in 3 s (too soon to reach the line 98 m away); next green in 40 s
    sig = SignalInfo(300.0, ((now, now + 3.0), (now + 40.0, now + 80.0)))
    plan = dp(mpc.plan(now, 200.0, 10.0, 0.55, [sig], None))
    t_cross, _ = crossing_time(plan, line)
    assert t_cross >= now + 40.0 + MS.green_start_margin_s - 1e-6


def test_plan_keeps_safe_gap_to_predicted_lead(mpc):
    now = 0.0
    x0, v0 = 100.0, 12.0
    lead = LeadForecast(position_m=x0 + 60.0, speed_mps=8.0, pred_speed_mps=np.full(50, 8.0))
    res = mpc.plan(now, x0, v0, 0.55, [], lead)
    plan = dp(res)
    lead_at = np.interp(plan.time_s, res.lead_time_s, res.lead_position_m)
    vl = 8.0
    for x, t, v, xl in zip(plan.position_m, plan.time_s, plan.speed_mps, lead_at, strict=True):
        if t <= now:
            continue
        d_safe = max(GAP.d0_m, GAP.safe_gap_m(v, vl)) + MS.gap_margin_m
        assert xl - x >= d_safe - 1e-6
    # the lead slows the ego down compared with a free road
    free = dp(mpc.plan(now, x0, v0, 0.55, [], None))
    assert plan.time_s[-1] - plan.time_s[0] > 0
    assert np.mean(plan.speed_mps) < np.mean(free.speed_mps)


def test_stopped_lead_close_ahead_holds_the_ego(mpc):
    lead = LeadForecast(position_m=108.0, speed_mps=0.0, pred_speed_mps=np.zeros(50))
    plan = dp(mpc.plan(50.0, 100.0, 0.0, 0.55, [], lead), PlanMode.KINEMATIC_STOP)
    assert np.all(plan.speed_mps == 0.0)
    # moving fast towards it there is no feasible plan: the supervisor must act
    res = mpc.plan(50.0, 100.0, 12.0, 0.55, [], lead)
    assert res.mode is PlanMode.INFEASIBLE and res.trajectory is None and "m/s^2" in res.reason


@pytest.mark.parametrize("gap", [6.5, 8.0])
def test_standing_behind_a_lead_that_will_start_stands(mpc, gap):
    """Standing 3 m short of boundary 110 behind a waiting lead forecast to start in 3 s:
    the snapped start lies inside the safe gap, so the DP has no plan; standing one more
    period is the plan (it was a fallback)."""
    t = np.arange(1, 601) * 0.1
    lead = LeadForecast(position_m=107.0 + gap, speed_mps=0.0,
                        pred_speed_mps=np.clip(1.5 * (t - 3.0), 0.0, 12.0))
    built = mpc.build(50.0, 107.0, 0.0, 0.55, [], lead, ())
    sol = mpc.solve(built.problem)
    assert not rollout(built.problem, sol, 0.0, built.soc0, 0.0).feasible[-1]
    plan = dp(mpc.plan(50.0, 107.0, 0.0, 0.55, [], lead), PlanMode.KINEMATIC_STOP)
    assert np.all(plan.speed_mps == 0.0)
    assert plan.time_s[-1] - 50.0 == pytest.approx(MS.control_period_s)
    # creeping up at 3.5 m/s to the same waiting lead 13 m ahead: a constant-deceleration stop
    creep = dataclasses.replace(lead, position_m=117.0)
    built = mpc.build(50.0, 104.0, 3.5, 0.55, [], creep, ())
    sol = mpc.solve(built.problem)
    assert not rollout(built.problem, sol, float(built.problem.v_grid[built.i0]), built.soc0, 0.0).feasible[-1]
    plan = dp(mpc.plan(50.0, 104.0, 3.5, 0.55, [], creep), PlanMode.KINEMATIC_STOP)
    assert plan.speed_mps[-1] == 0.0
    assert plan.position_m[-1] == pytest.approx(117.0 - GAP.d0_m - MS.gap_margin_m)
    # far enough behind, the DP's own plan drives off
    lead_far = dataclasses.replace(lead, position_m=120.0)
    plan = dp(mpc.plan(50.0, 107.0, 0.0, 0.55, [], lead_far))
    assert plan.speed_mps.max() > 1.0


def test_slow_approach_to_a_standing_lead_stops_behind_it(mpc):
    """Closer to a standing lead than one stage: a constant-deceleration stop d0 + margin
    behind it, the BSG left to the ECM (was an infeasible plan and a fallback)."""
    lead = LeadForecast(position_m=120.0, speed_mps=0.0, pred_speed_mps=np.zeros(50))
    # boundary 110 is within min_first_stage_m
    plan = dp(mpc.plan(50.0, 107.0, 3.0, 0.55, [], lead), PlanMode.KINEMATIC_STOP)
    stop = 120.0 - GAP.d0_m - MS.gap_margin_m
    assert plan.position_m[-1] == pytest.approx(stop)
    assert plan.speed_mps[-1] == 0.0
    decel = 3.0 ** 2 / (2 * (stop - 107.0))
    assert plan.time_s[-1] - 50.0 == pytest.approx(3.0 / decel)
    # constant deceleration: half-way in time, half the speed
    assert plan.speed_at(50.0 + 0.5 * 3.0 / decel) == pytest.approx(1.5)
    assert plan.bsg_at(50.5) is None
    # a red line (or an unserved stop) before the lead ends the stop there instead
    red = SignalInfo(300.0, ((200.0, 240.0),))
    lead2 = LeadForecast(position_m=310.0, speed_mps=0.0, pred_speed_mps=np.zeros(50))
    assert stop_point_m(295.0, 2.0, 50.0, lead2, [red], [], 6.0, 2.0, 0.3) == 298.0
    green = SignalInfo(300.0, ((0.0, 240.0),))
    assert stop_point_m(295.0, 2.0, 50.0, lead2, [green], [], 6.0, 2.0, 0.3) == 304.0
    assert stop_point_m(295.0, 2.0, 50.0, lead2, [green], [301.0], 6.0, 2.0, 0.3) == 301.0
    # rolling at 1.1 m/s 0.01 m short of the red set-back line: no comfortable stop there
    # (it needed 87 m/s^2, and the plan gave up), the line itself less 0.3 m instead
    assert stop_point_m(297.99, 1.1, 50.0, None, [red], [], 6.0, 2.0, 0.3, decel_mps2=2.6) == pytest.approx(299.7)
    assert stop_point_m(290.0, 1.1, 50.0, None, [red], [], 6.0, 2.0, 0.3, decel_mps2=2.6) == 298.0
    plan = dp(mpc.plan(50.0, 297.99, 1.1, 0.55, [red], None), PlanMode.KINEMATIC_STOP)
    assert plan.position_m[-1] == pytest.approx(299.7) and plan.speed_mps[-1] == 0.0


def test_stop_sign_is_a_stop_unless_served(mpc):
    k_stop = mpc.lt.route_grid.stop_boundaries[-1]
    plan = dp(mpc.plan(0.0, 450.0, 12.0, 0.58, [], None))
    x_stop = mpc.lt.route_grid.boundary_position_m[k_stop]
    k = int(np.argmin(np.abs(plan.position_m - x_stop)))
    assert plan.speed_mps[k] == 0.0
    served = dp(mpc.plan(0.0, 450.0, 12.0, 0.58, [], None, served_stops=(k_stop,)))
    k = int(np.argmin(np.abs(served.position_m - x_stop)))
    assert served.speed_mps[k] > 0.0


@pytest.mark.parametrize("aligned", [False, True])
def test_taichi_equals_reference_on_a_built_problem(mpc, aligned):
    """Also aligned (``ecotai.control.alignment``): one profile per stage, shifted stage times
    and windows, the gap mask at true times; the shift is not trivial here."""
    from ecotai.kernels import solve_shortterm

    sig = SignalInfo(300.0, ((20.0, 45.0),))
    lead = LeadForecast(position_m=200.0, speed_mps=9.0, pred_speed_mps=np.linspace(9.0, 6.0, 50))
    built = mpc.build(0.0, 150.0, 11.3, 0.553, [sig], lead, (), aligned=aligned)
    prob = built.problem
    if aligned:
        assert built.time_shift_s is not None and np.ptp(built.time_shift_s) > 0.1
        assert np.asarray(prob.stage_profile).tolist() == list(range(prob.n_stages))
    ref = kref.solve_shortterm(prob)
    ti = solve_shortterm(prob)
    fin = np.isfinite(ref.J)
    assert fin.any()
    assert np.array_equal(fin, np.isfinite(ti.J))
    assert np.allclose(ti.J[fin], ref.J[fin], rtol=1e-4, atol=1e-4)


def test_horizon_follows_settings(mpc):
    built = mpc.build(0.0, 123.0, 10.0, 0.55, [], None, ())
    prob = built.problem
    assert prob.n_stages == MS.horizon_stages
    assert prob.boundary_position_m[0] == pytest.approx(123.0)
    assert prob.t_grid[-1] == pytest.approx(MS.horizon_time_s)
    # first stage starts from the actual speed: its row is the start index's
    assert built.i0 == 10
    ms2 = dataclasses.replace(MS, horizon_stages=5)
    m2 = Planner(mpc.lt, mpc.first.model, lambda d: (0.0, 0.0), PS, ms2, GAP)
    assert m2.build(0.0, 123.0, 10.0, 0.55, [], None, ()).problem.n_stages == 5


def _staircase_plan():
    """17 → 13 m/s in 0.5 m/s steps: each step a 10 m braking stage, then a 10 m cruise stage."""
    v = [17.0]
    for _ in range(8):
        v += [v[-1] - 0.5, v[-1] - 0.5]
    v = np.asarray(v)
    dt = 2 * 10.0 / (v[1:] + v[:-1])
    t = np.concatenate([[100.0], 100.0 + np.cumsum(dt)])
    n = len(v)
    return Trajectory(position_m=10.0 * np.arange(n), time_s=t, depart_s=t.copy(),
                      speed_mps=v, soc=np.full(n, 0.55), bsg_torque_nm=np.zeros(n))


def test_mean_speed_is_the_exact_time_mean_of_the_plan():
    plan = _staircase_plan()
    for t0, t1 in ((100.0, 104.0), (99.0, 101.3), (103.7, 112.0), (105.2, 105.9)):
        ts = np.linspace(t0, t1, 200001)
        dense = np.mean([plan.speed_at(t) for t in ts[::1000]])  # coarse sanity
        fine = np.trapezoid(np.interp(ts, np.column_stack([plan.time_s, plan.depart_s]).reshape(-1),
                                      np.repeat(plan.speed_mps, 2)), ts) / (t1 - t0)
        assert plan.mean_speed(t0, t1) == pytest.approx(fine, abs=1e-9)
        assert plan.mean_speed(t0, t1) == pytest.approx(dense, abs=0.02)
    assert plan.mean_speed(90.0, 95.0) == 17.0  # before the plan: its first speed
    assert plan.mean_speed(200.0, 210.0) == 13.0  # after its end: its last
    assert plan.mean_speed(101.0, 101.0) == plan.speed_at(101.0)


def test_a_window_mean_turns_a_staircase_into_a_gentle_deceleration():
    """The plan brakes at ~0.8 m/s^2 in every other stage; a 4 s window's mean decelerates
    at about the staircase's average rate, never at the step rate."""
    plan = _staircase_plan()
    ts = np.arange(102.5, plan.time_s[-1] - 2.5, 0.1)
    step_rate = np.diff([plan.speed_at(t) for t in ts]) / 0.1
    mean_rate = np.diff([plan.mean_speed(t - 2.0, t + 2.0) for t in ts]) / 0.1
    average = (13.0 - 17.0) / (plan.time_s[-1] - plan.time_s[0])
    assert step_rate.min() < -0.75
    assert mean_rate.min() > 0.6 * step_rate.min()
    assert mean_rate.max() < 1e-9
    assert np.median(mean_rate) == pytest.approx(average, rel=0.35)


def test_the_time_grid_holds_a_long_red(mpc):
    """A 150 s cycle with 25 s of green (closed 125 s): the grid is sized from the SPaT (longest
    closed phase + margins + the horizon's drive time + slack), beyond the least span; without
    signals the least span is used, and it is capped at max_horizon_time_s. (The 600 m fixture
    route cannot recharge a standstill much longer than ~30 s: the plan stands, it does not crawl.)"""
    now, x0 = 100.0, 200.0
    sig = SignalInfo(300.0, ((now + 40.0, now + 65.0), (now + 190.0, now + 215.0)))
    built = mpc.build(now, x0, 10.0, 0.55, [sig], None, ())
    length = built.problem.boundary_position_m[-1] - x0
    need = 125.0 + MS.green_start_margin_s + MS.green_end_margin_s + mpc.windows.drive_time_s(length, 14.0) + MS.time_slack_s
    assert built.problem.t_grid[-1] == pytest.approx(min(np.ceil(need), MS.max_horizon_time_s))
    assert built.problem.t_grid[-1] > 150.0
    plan = dp(mpc.plan(now, x0, 10.0, 0.55, [sig], None))
    t_cross, _ = crossing_time(plan, 300.0 - PS.stop_setback_m)
    assert now + 40.0 + MS.green_start_margin_s - 1e-6 <= t_cross <= now + 65.0 - MS.green_end_margin_s + 1e-6
    assert mpc.build(now, x0, 10.0, 0.55, [], None, ()).problem.t_grid[-1] == MS.horizon_time_s
    far = SignalInfo(300.0, ((now + 400.0, now + 430.0),))
    assert mpc.build(now, x0, 10.0, 0.55, [far], None, ()).problem.t_grid[-1] == MS.max_horizon_time_s


@pytest.mark.parametrize("x0", [170.0, 200.0])
def test_a_green_reachable_at_the_current_speed_is_taken(mpc, x0):
    """Cruising at 12 m/s reaches the line 1 s before the green's end less its margin: the plan
    goes (the sweep's time rounding, ~0.2 s per stage here, is compensated), and the rollout's
    exact check keeps the crossing inside the true window."""
    now, line = 100.0, 300.0 - PS.stop_setback_m
    end = now + (line - x0) / 12.0 + MS.green_end_margin_s + 1.0
    sig = SignalInfo(300.0, ((now - 10.0, end), (end + 30.0, end + 60.0)))
    t_cross, v = crossing_time(dp(mpc.plan(now, x0, 12.0, 0.55, [sig], None)), line)
    assert t_cross <= end - MS.green_end_margin_s + 1e-6 and v > 8.0


def test_a_long_red_is_waited_at_its_line_not_crawled_towards(mpc):
    """Red for 60 s, 100 m ahead: the plan stands at the signal's set-back boundary for most of
    the red (a wait longer than one step per SoC node: the standstill's SoC drain is priced, not
    interpolated on the SoC grid), and between it and the ego no boundary is planned standing or
    below the free-road floor."""
    now, x0 = 0.0, 200.0
    line = 300.0 - PS.stop_setback_m
    sig = SignalInfo(300.0, ((now + 60.0, now + 95.0),))
    plan = dp(mpc.plan(now, x0, 10.0, 0.55, [sig], None))
    t_cross, _ = crossing_time(plan, line)
    assert now + 60.0 + MS.green_start_margin_s - 1e-6 <= t_cross <= now + 95.0 - MS.green_end_margin_s + 1e-6
    k = int(np.argmin(np.abs(plan.position_m - line)))
    assert plan.speed_mps[k] == 0.0
    assert plan.depart_s[k] - plan.time_s[k] >= 30.0  # waits at the line
    before = (plan.position_m > x0 + 1e-6) & (plan.position_m < line - 1e-6)
    assert np.all(plan.speed_mps[before] >= MS.free_min_speed_mps - 1e-9)
    assert np.all(plan.depart_s[before] - plan.time_s[before] < 1e-9)  # no stop short of the line


def test_the_wait_price_is_the_soc_the_standstill_draws(mpc):
    """One wait step costs the standstill's stage cost plus its SoC drain at J_LT's SoC price, and
    leaves SoC on its node."""
    prob = mpc.build(0.0, 200.0, 10.0, 0.55, [], None, ()).problem
    assert prob.wait_dsoc == 0.0
    assert mpc.wait_drain > 0
    J = mpc.lt.terminal_cost(len(mpc.lt.route_grid.boundary_position_m) - 1)
    assert np.isfinite(J).any()
    wc = np.asarray(prob.wait_cost)
    fin = wc[np.isfinite(wc)]
    assert fin.size and np.all(fin > mpc.wait_cost)
    assert np.all(fin - mpc.wait_cost < 0.5 * mpc.wait_cost + 1.0)  # a price, not a ban


def test_first_stage_moves_beyond_the_true_comfort_bounds_pay_the_slack_cost(mpc):
    """The first stage's widened bounds give an off-grid start a plan; a move inside them but
    beyond the true bounds costs PlannerSettings.slack_cost more, a move within costs the same.
    A speed-up is tested at the low edge of its grid cell (``accel_cell_fraction``), a
    slow-down at its own speed."""
    L, v0 = 10.0, 8.0
    row = mpc.first.row(L, 0.0, v0)
    priced = mpc._slack_priced(row.cost, L, v0)
    v = mpc.lt.grids.v_grid
    edge = np.where(v > v0, np.maximum(v - PS.accel_cell_fraction * PS.dv_mps, v0), v)
    acc = (edge ** 2 - v0 ** 2) / (2 * L)
    within = (acc <= PS.accel_max_mps2) & (-acc <= PS.decel_max_mps2)
    fin = np.isfinite(row.cost)
    beyond = fin & ~within[:, None]
    assert beyond.any() and (fin & within[:, None]).any()
    np.testing.assert_allclose(priced[beyond] - row.cost[beyond], MS.slack_cost)
    np.testing.assert_array_equal(priced[fin & within[:, None]], row.cost[fin & within[:, None]])


def test_when_the_true_green_ends_leave_no_plan_part_of_the_compensation_is_tried(mpc, monkeypatch):
    """The compensated sweep's plan crosses after a true green end and the sweep with the true
    ends finds none (its rounding): 1/2, then 1/4 of the compensation is swept, each rollout
    checked against the true ends, and the first that keeps them is the plan."""
    import ecotai.control.planner as planner_mod

    now, x0 = 100.0, 200.0
    line = 300.0 - PS.stop_setback_m
    sig = SignalInfo(300.0, ((now - 10.0, now + (line - x0) / 12.0 + 2.0), (now + 80.0, now + 110.0)))
    built = mpc.build(now, x0, 12.0, 0.55, [sig], None, ())
    exact = np.asarray(built.exact_window_end, float)
    comp = np.asarray(built.problem.window_end, float)
    k = int(np.nonzero(np.isfinite(exact[:, 0]) & (exact[:, 0] >= 0))[0][0])
    assert comp[k, 0] > exact[k, 0]  # the rounding compensation moved the green's end
    swept = []

    def solve(prob, start=None):
        swept.append(float(np.asarray(prob.window_end)[k, 0]))
        return len(swept)

    def fake_rollout(prob, sol, *start):  # only the sweep at 1/4 of the compensation keeps the true ends
        assert np.array_equal(np.asarray(prob.window_end), exact)  # checked against the true ends
        share = (swept[sol - 1] - exact[k, 0]) / (comp[k, 0] - exact[k, 0])
        ok = abs(share - 0.25) < 1e-9
        return types.SimpleNamespace(feasible=np.array([True, ok]))

    monkeypatch.setattr(mpc, "solve", solve)
    monkeypatch.setattr(planner_mod, "rollout", fake_rollout)
    chosen, sol, ro = mpc.solve_built(built)
    shares = [(w - exact[k, 0]) / (comp[k, 0] - exact[k, 0]) for w in swept]
    assert shares == pytest.approx([1.0, 0.0, 0.5, 0.25])
    assert ro.feasible[-1] and sol == 4
    assert np.asarray(chosen.problem.window_end)[k, 0] == pytest.approx(exact[k, 0] + 0.25 * (comp[k, 0] - exact[k, 0]))
    off = dataclasses.replace(mpc.mpc, partial_compensation_tries=0)
    monkeypatch.setattr(mpc, "mpc", off)
    swept.clear()
    _, _, ro = mpc.solve_built(built)
    assert len(swept) == 2 and not ro.feasible[-1]  # without the retries: compensated, then exact


def test_a_car_a_little_below_the_start_soc_near_the_route_end_still_has_a_plan():
    """The plant's SoC lies between the grid's nodes: with the hard charge-sustaining terminal
    a car a few joules below the start SoC two stages from the end read the infeasible node
    below it (no plan); with the priced deficit (``ProblemSettings.soc_deficit_price``) it
    drives out of the route at its speed."""
    from ecotai.problem import vehicle_soc_value_g

    veh = VEH
    model = vehicle_stage_model(veh)
    route = RouteData(length_m=400.0, segments=((0.0, 400.0, 14.0, 0.0),))
    out = {}
    for value in (0.0, vehicle_soc_value_g(veh, 0.55)):
        lt = plan_longterm(route, model, PS, 0.55, vehicle_soc_bounds(veh), vehicle_bsg_limits_nm(veh),
                           solver=kref.solve_longterm, soc_value_g=value)
        planner = Planner(lt, model, vehicle_standstill_model(veh), PS, MS, GAP)
        out[value > 0] = planner.plan(50.0, 384.0, 13.0, 0.5497, [], None)
    assert out[False].mode is PlanMode.INFEASIBLE
    plan = dp(out[True])
    assert plan.position_m[-1] == pytest.approx(400.0)
    assert np.all(plan.speed_mps >= 11.0)


def test_a_step_without_a_plan_names_what_leaves_none(mpc):
    """The ``no_plan`` event's reason: the lead's forecast, a signal's green windows or the
    route itself, each found by solving again without the lead and without each signal."""
    now = 100.0
    red = SignalInfo(300.0, ((now + 30.0, now + 60.0),))
    r = mpc.plan(now, 263.0, 14.0, 0.55, [red], None)
    assert r.mode is PlanMode.INFEASIBLE
    assert "signal 37 m ahead" in r.reason and "closed now, next green 30.0-60.0 s" in r.reason
    # the same ego before the same red, with a second signal behind it that is not the cause
    r = mpc.plan(now, 263.0, 14.0, 0.55, [red, SignalInfo(450.0, ((now, now + 100.0),))], None)
    assert "signal 37 m ahead" in r.reason
    standing = LeadForecast(position_m=130.0, speed_mps=0.0, pred_speed_mps=np.zeros(50))
    r = mpc.plan(now, 100.0, 14.0, 0.55, [], standing)
    assert r.mode is PlanMode.INFEASIBLE and "safe gap to the lead's forecast (lead 30 m ahead" in r.reason
    # no signal and no lead: the stop sign at 590 m, 12 m ahead at 14 m/s
    r = mpc.plan(now, 578.0, 14.0, 0.55, [], None)
    assert r.mode is PlanMode.INFEASIBLE and "speed limits and stop lines of the route" in r.reason


@pytest.fixture(scope="module")
def long_route():
    """A 900 m route at 14 m/s with signals at 500 and 700 m, the default planner settings."""

    veh = VEH
    model = vehicle_stage_model(veh)
    route = RouteData(length_m=900.0, segments=((0.0, 900.0, 14.0, 0.0),), signals_m=(500.0, 700.0))
    lt = plan_longterm(route, model, PS, 0.55, vehicle_soc_bounds(veh), vehicle_bsg_limits_nm(veh),
                       solver=kref.solve_longterm)
    return Planner(lt, model, vehicle_standstill_model(veh), PS, PlannerSettings(backend="numpy", precision="f64"),
                   GAP)


def test_the_time_grid_holds_a_red_and_then_the_next_signals_following_green(long_route):
    """A red at 500 m until +25 s, and the 700 m light's green at +14.5-35.5 s already missed
    after it: the plan waits for that light's next green at +124.5 s, longer than either
    light's closed phase (the time grid's old bound) plus the drive."""
    now = 100.0
    a = SignalInfo(500.0, ((now + 25.2, now + 83.2),))
    b = SignalInfo(700.0, ((now + 14.5, now + 35.5), (now + 124.5, now + 145.5)))
    built = long_route.build(now, 472.0, 5.0, 0.55, [a, b], None, ())
    assert built.problem.t_grid[-1] >= 124.5 + 0.5
    plan = dp(long_route.plan(now, 472.0, 5.0, 0.55, [a, b], None))
    t_a, _ = crossing_time(plan, 500.0 - PS.stop_setback_m)
    t_b, _ = crossing_time(plan, 700.0 - PS.stop_setback_m)
    assert now + 25.2 <= t_a <= now + 83.2 and now + 124.5 <= t_b <= now + 145.5


def test_a_lead_forecast_that_leaves_no_plan_is_replaced_by_the_lead_standing_where_it_is(long_route):
    """A lead 9 m short of a red line, forecast to stop and then creep on through the red at
    0.3 m/s: following it takes longer than any time grid. The plan stops behind where the lead
    is now instead (the worst case of any forecast), and says so."""
    now = 100.0
    red = SignalInfo(500.0, ((now + 14.7, now + 36.7), (now + 104.7, now + 126.7)))
    pred = np.interp(np.arange(1, 101) * 0.1, np.arange(11), [2.38, 1.39, 0.51, 0, 0, 0, 0, 0.04, 0.25, 0.45, 0.63])
    pred[60:] = np.linspace(0.04, 0.3, 40)
    lead = LeadForecast(490.7, 2.38, pred)
    built = long_route.build(now, 360.7, 11.9, 0.55, [red], lead, (), floor=False)
    assert not long_route.solve_built(built)[2].feasible[-1]  # the forecast itself: no plan
    r = long_route.plan(now, 360.7, 11.9, 0.55, [red], lead)
    plan = dp(r)
    assert "planned to stop behind the lead where it is now" in r.reason
    # it never plans to come closer than d0 to where the lead is now, and is slowing to it
    assert plan.position_m.max() <= 490.7 - GAP.d0_m + 1e-6 and plan.speed_mps[-1] <= 3.0


def test_in_the_dilemma_zone_the_plan_enters_on_the_yellow(mpc):
    """A green that ends in 3.1 s, 43 m ahead of an ego at 14.8 m/s: it can neither be made nor
    stopped for within the comfort bounds. With the yellow reported (``legal_windows``) the plan
    crosses on it; without, there is no plan. An ego that can still stop does not use the yellow."""
    now = 100.0
    green = ((now - 20.0, now + 3.1), (now + 60.0, now + 90.0))
    legal = ((now - 20.0, now + 7.1), (now + 60.0, now + 94.0))
    line = 300.0 - PS.stop_setback_m
    plan = dp(mpc.plan(now, 257.0, 14.8, 0.55, [SignalInfo(300.0, green, legal)], None))
    t, _ = crossing_time(plan, line)
    assert now + 3.1 - MS.green_end_margin_s < t <= now + 7.1 - MS.green_end_margin_s
    assert mpc.plan(now, 257.0, 14.8, 0.55, [SignalInfo(300.0, green)], None).mode is PlanMode.INFEASIBLE
    # 68 m out at 10 m/s the ego stops comfortably and cannot reach the line within
    # ``yellow_entry_s`` of the yellow: it waits for the next green
    plan = dp(mpc.plan(now, 230.0, 10.0, 0.55, [SignalInfo(300.0, green, legal)], None))
    t, _ = crossing_time(plan, line)
    assert t >= now + 60.0



def test_a_horizon_never_ends_on_a_signal_line(mpc):
    """From 160 m the 14-stage horizon would end on the set-back boundary of the light at 300 m,
    where no window applies (a window constrains departures; J_LT knows no signals), and the plan
    reached it at 13 m/s in the red. It takes one stage more: the plan stops at the line and
    leaves it in the next green. Cut short onto the line by a lead standing past it, the horizon
    ends one stage before the line instead."""
    line = 300.0 - PS.stop_setback_m
    sig = SignalInfo(300.0, ((100.0, 101.0), (160.0, 190.0)))
    plan = dp(mpc.plan(100.0, 160.0, 10.0, 0.55, [sig], None))
    assert plan.position_m[-1] > line
    depart, speed = crossing_time(plan, line)
    assert speed == pytest.approx(0.0) and depart >= 160.0 + MS.green_start_margin_s - 1e-6
    lead = LeadForecast(position_m=line + GAP.d0_m + MS.gap_margin_m + 0.5 + 4.0, speed_mps=0.0,
                        pred_speed_mps=np.zeros(200))
    built = mpc.build(100.0, 160.0, 10.0, 0.55, [sig], lead, ())
    assert built.problem.boundary_position_m[-1] < line
    assert dp(mpc.plan(100.0, 160.0, 10.0, 0.55, [sig], lead)).position_m[-1] < line
