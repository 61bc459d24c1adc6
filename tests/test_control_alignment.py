"""The short-term time grid aligned to the fastest drive: the drive, the shifts, the gap mask
in shifted frames, and a green reachable only near the limit kept by the planner."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from ecotai.kernels import ShortTermProblem
from ecotai.kernels.tables import lead_ok_mask
from planner_setup import MS, PS, with_settings

from ecotai.control.alignment import (
    fastest_arrivals,
    fastest_of,
    grid_shifts,
    shifted_stage_dt,
    shifted_windows,
)
from ecotai.control.built import BuildOptions
from ecotai.control.forecast import SignalInfo
from ecotai.control.plan import PlanMode
from ecotai.errors import ConfigError


def _kinematic_tables(v: np.ndarray, dd_m: float, no: int, om: int, a_max: float):
    """One profile: moves i -> i + om + o within +-a_max, dt = 2 dd / (v_i + v_j)."""
    nv = v.size
    i = np.arange(nv)[:, None]
    j = i + om + np.arange(no)[None, :]
    jc = np.clip(j, 0, nv - 1)
    acc = (v[jc] ** 2 - v[i] ** 2) / (2 * dd_m)
    ok = (j >= 0) & (j < nv) & (np.abs(acc) <= a_max + 1e-9) & (v[i] + v[jc] > 0)
    dt = np.where(ok, 2 * dd_m / np.maximum(v[i] + v[jc], 1e-12), np.inf)
    cost = np.where(ok, 1.0, np.inf)[None, :, :, None] * np.ones((1, 1, 1, 2))
    return cost, dt[None]


def test_the_fastest_drive_takes_the_highest_speed_that_can_still_brake_for_a_limit():
    v = np.arange(6, dtype=float)  # 0..5 m/s
    cost, dt = _kinematic_tables(v, 10.0, 3, -1, a_max=1.3)  # one grid step per 10 m either way
    vmax = np.array([5, 5, 5, 5, 2, 5])  # 2 m/s at boundary 4: braking starts at 2
    term = np.ones((6, 2))
    t = fastest_arrivals(cost, dt, np.zeros(5, int), vmax, 1, -1, term)
    speeds = [1, 2, 3, 3, 2, 3]  # up one step per stage, held at 3 to brake to 2 at boundary 4
    want = np.concatenate([[0.0], np.cumsum([20.0 / (a + b) for a, b in zip(speeds[:-1], speeds[1:], strict=True)])])
    assert t == pytest.approx(want)
    # no move sequence reaches a finite end: no drive
    assert fastest_arrivals(cost, dt, np.zeros(5, int), vmax, 1, -1, np.full((6, 2), np.inf)) is None


def test_the_shifts_put_the_drive_on_nodes_and_the_frames_move_its_times():
    arrivals = np.array([0.0, 0.7, 1.4, 2.0, 3.95])
    sh = grid_shifts(arrivals, 1.0)
    assert np.all((sh >= 0) & (sh < 1.0))
    assert (arrivals - sh) == pytest.approx(np.round(arrivals - sh), abs=1e-9)  # whole steps
    dt = np.diff(arrivals)[:, None, None] * np.ones((1, 2, 3))
    dt_sh = shifted_stage_dt(dt, sh)
    # along the drive every shifted stage time is a whole number of steps
    assert np.allclose(dt_sh[:, 0, 0], np.round(dt_sh[:, 0, 0]))
    w = np.array([[-np.inf, 5.0], [2.0, np.inf], [-1.0, -1.0], [1.0, 2.0], [0.0, 9.0]])
    ws = shifted_windows(w, sh)
    assert ws[0, 0] == -np.inf and ws[1, 1] == np.inf
    assert ws[3] == pytest.approx(w[3] - sh[3])
    # a move faster than the drive holds at 0 in the shifted frame
    fast = shifted_stage_dt(np.full((1, 1, 1), 0.1), np.array([0.0, 0.9]))
    assert fast[0, 0, 0] == 0.0


def _lead_problem(shift=None):
    nv, ns, nt, n = 4, 3, 12, 3
    v = np.arange(nv, dtype=float) * 3.0
    t = np.arange(nt, dtype=float)
    lt = np.arange(0.0, 15.0, 0.1)
    return ShortTermProblem(
        v_grid=v, soc_grid=np.linspace(0.5, 0.6, ns), t_grid=t, offset_min=-1,
        stage_cost=np.ones((1, nv, 3, 1)), stage_dsoc=np.zeros((1, nv, 3, 1)), stage_dt=np.ones((1, nv, 3)),
        stage_profile=np.zeros(n, np.int32), v_max_index=np.full(n + 1, nv - 1, np.int32),
        terminal_cost=np.zeros((nv, ns)), boundary_position_m=np.array([0.0, 10.0, 20.0, 30.0]),
        window_start=np.full((n + 1, 1), -np.inf), window_end=np.full((n + 1, 1), np.inf),
        has_lead=True, lead_t0_s=0.0, lead_dt_s=0.1, lead_position_m=15.0 + 4.0 * lt,
        lead_speed_mps=np.full(lt.size, 4.0), d0_m=2.0, t_gap_s=1.0, a_max_mps2=1.5, b_max_mps2=2.0,
        time_shift_s=shift)


def test_the_gap_mask_reads_the_lead_at_each_nodes_true_time():
    shift = np.array([0.0, 0.25, 0.5, 0.75])
    shifted = lead_ok_mask(_lead_problem(shift))
    for k, s in enumerate(shift):
        p = _lead_problem()
        at = lead_ok_mask(dataclasses.replace(p, t_grid=p.t_grid + s))
        assert np.array_equal(shifted[k], at[k])
    assert not np.array_equal(shifted, lead_ok_mask(_lead_problem()))  # the shift matters here


def test_a_bad_time_shift_is_named():
    with pytest.raises(ConfigError, match="time_shift_s"):
        _lead_problem(np.zeros(3)).validate()
    with pytest.raises(ConfigError, match="time_shift_s"):
        _lead_problem(np.array([0.0, np.nan, 0.0, 0.0])).validate()
    # each shift lies in [0, dt) of the time grid (dt = 1 s here)
    _lead_problem(np.array([0.0, 0.25, 0.5, 0.999])).validate()
    for bad in (np.array([0.0, -0.1, 0.0, 0.0]), np.array([0.0, 0.0, 1.0, 0.0])):
        with pytest.raises(ConfigError, match=r"time_shift_s.*boundary \d.*0 <= shift < 1 s"):
            _lead_problem(bad).validate()


# ----------------------------------------------------------------------------- planner
@pytest.fixture(scope="module")
def make_planner(mpc):
    """Planners on ``test_control_planner``'s route and long-term plan, ``PlannerSettings``
    changed by keyword."""
    return lambda **kw: with_settings(mpc, **kw)


@pytest.fixture(scope="module")
def planners(make_planner):
    """(always aligned, whole steps without the rounding compensation)."""
    return make_planner(time_alignment="always"), make_planner(time_alignment="off", compensate_time_rounding=False)


def test_a_green_reachable_only_at_the_limit_is_kept_when_aligned(planners):
    """At the 14 m/s limit the line is 0.3 s inside the green less its end margin; every 10 m
    stage takes 0.71 s, which the unaligned sweep rounds up to 1 s next to the green's end:
    the aligned plan crosses in the green, at times the trajectory's own speeds give."""
    aligned, plain = planners
    now, x0, line = 100.0, 200.0, 300.0 - PS.stop_setback_m
    end = now + (line - x0) / 14.0 + MS.green_end_margin_s + 0.3
    sig = SignalInfo(300.0, ((now - 10.0, end), (end + 40.0, end + 70.0)))
    r = aligned.plan(now, x0, 14.0, 0.55, [sig], None)
    assert r.mode is PlanMode.DP, r.reason
    tr = r.trajectory
    k = int(np.argmin(np.abs(tr.position_m - line)))
    assert tr.position_m[k] == pytest.approx(line)
    assert tr.depart_s[k] <= end - MS.green_end_margin_s + 1e-6
    # the times are true times: each stage's at constant acceleration between its speeds
    dx, vs = np.diff(tr.position_m), tr.speed_mps
    kin = 2 * dx / np.maximum(vs[:-1] + vs[1:], 1e-9)
    assert np.diff(tr.time_s) - (tr.depart_s - tr.time_s)[:-1] == pytest.approx(kin, abs=1e-6)
    # without alignment (or compensation) the same green is lost to the rounding
    rp = plain.plan(now, x0, 14.0, 0.55, [sig], None)
    if rp.mode is PlanMode.DP:
        kp = int(np.argmin(np.abs(rp.trajectory.position_m - line)))
        assert rp.trajectory.depart_s[kp] >= end + 40.0
    else:
        assert rp.mode is PlanMode.INFEASIBLE


def test_aligned_problems_match_the_unaligned_ones_away_from_time_limits(planners):
    """With no signal and no lead (no time constraint) the aligned and unaligned plans are the
    same drive."""
    aligned, plain = planners
    a = aligned.plan(10.0, 100.0, 8.0, 0.55, [], None).trajectory
    b = plain.plan(10.0, 100.0, 8.0, 0.55, [], None).trajectory
    assert a.speed_mps == pytest.approx(b.speed_mps)
    assert a.time_s == pytest.approx(b.time_s, abs=1e-6)


def _fastest_to_line(planner, now, x0, v0, line):
    """The fastest drive's true arrival at the line's boundary (absolute time) [s]."""
    sig = SignalInfo(300.0, ((now - 10.0, now + 100.0),))
    b = planner.build(now, x0, v0, 0.55, [sig], None, ())
    k = int(np.argmin(np.abs(b.problem.boundary_position_m - line)))
    return b.t0_abs_s + fastest_of(b)[k]


def test_retry_solves_the_aligned_frame_when_the_plan_gives_up_a_green(make_planner):
    """At 12 m/s under a 14 m/s limit the green ends 0.3 s (plus the end margin) after the
    fastest drive reaches the line: compensated along the present speed, the whole-step grid
    loses it; the default planner solves the aligned frame as well and crosses in the green,
    the true cost of that plan below the next green's."""
    retry, off = make_planner(time_alignment="retry"), make_planner(time_alignment="off")
    now, x0, line = 100.0, 196.0, 300.0 - PS.stop_setback_m
    end = _fastest_to_line(retry, now, x0, 12.0, line) + MS.green_end_margin_s + 0.3
    sig = SignalInfo(300.0, ((now - 10.0, end), (end + 40.0, end + 70.0)))

    def crossing(r):
        assert r.mode is PlanMode.DP, r.reason
        k = int(np.argmin(np.abs(r.trajectory.position_m - line)))
        return r.trajectory.depart_s[k]
    given_up, kept = off.plan(now, x0, 12.0, 0.55, [sig], None), retry.plan(now, x0, 12.0, 0.55, [sig], None)
    assert crossing(given_up) >= end + 40.0 and not given_up.aligned  # the green given up
    assert crossing(kept) <= end - MS.green_end_margin_s + 1e-6 and kept.aligned
    # without a green at stake the retry keeps the whole-step plan
    assert not retry.plan(now, x0, 12.0, 0.55, [], None).aligned


# ----------------------------------------------------------------------------- commitment
def test_a_green_the_previous_plan_crosses_in_keeps_its_true_end(planners):
    """The previous plan crosses in the green: that window ends ``green_end_margin_s`` later
    for the next plan (the margin is taken off again on the horizon: the true end), the other
    windows and a crossing outside every green change nothing."""
    aligned, _ = planners
    sig = SignalInfo(300.0, ((100.0, 120.0), (160.0, 180.0)))
    w = aligned.windows
    assert w.committed(sig, 100.0, 10.0, 105.0, 118.0).green_windows == (
        (100.0, 120.0 + MS.green_end_margin_s), (160.0, 180.0))
    assert w.committed(sig, 100.0, 10.0, 105.0, 140.0).green_windows == sig.green_windows
    assert w.committed(sig, 100.0, 10.0, 105.0, None).green_windows == sig.green_windows


def test_a_green_lost_only_to_the_lag_behind_the_last_plan_is_kept(planners):
    """The fastest drive reaches the line 0.2 s inside the green's end margin (0.3 s before the
    true end): a first plan gives the green up, one whose previous plan crossed in it keeps it
    and crosses before the true end."""
    aligned, _ = planners
    now, x0, line = 100.0, 200.0, 300.0 - PS.stop_setback_m
    end = _fastest_to_line(aligned, now, x0, 14.0, line) + 0.3
    sig = SignalInfo(300.0, ((now - 10.0, end), (end + 40.0, end + 70.0)))
    first = aligned.plan(now, x0, 14.0, 0.55, [sig], None)
    k = int(np.argmin(np.abs(first.trajectory.position_m - line)))
    assert first.trajectory.depart_s[k] >= end + 40.0
    prev = dataclasses.replace(first.trajectory, depart_s=np.where(
        np.arange(first.trajectory.depart_s.size) == k, end - 1.0, first.trajectory.depart_s))
    kept = aligned.plan(now, x0, 14.0, 0.55, [sig], None, previous=prev)
    assert kept.mode is PlanMode.DP
    kk = int(np.argmin(np.abs(kept.trajectory.position_m - line)))
    assert kept.trajectory.depart_s[kk] <= end + 1e-6


def test_a_plan_gives_up_a_green_when_it_leaves_after_the_window_the_fastest_drive_is_in():
    from ecotai.control.alignment import gives_up_green

    inf = np.inf
    ws = np.array([[-inf, -1.0], [-inf, 30.0], [-inf, -1.0]])
    we = np.array([[inf, -1.0], [8.0, 50.0], [inf, -1.0]])
    asked = []

    def fastest(t1):
        def f():
            asked.append(t1)
            return np.array([0.0, t1, t1 + 2.0])
        return f

    def depart(d1):
        return np.array([0.0, d1, d1 + 2.0])
    assert not gives_up_green(ws, we, depart(7.5), fastest(7.0))  # crosses in the green the fastest drive makes
    assert asked == []  # inside its first open window: the fastest drive is not needed
    assert gives_up_green(ws, we, depart(31.0), fastest(7.0))  # waits for the next one
    assert not gives_up_green(ws, we, depart(31.0), fastest(9.0))  # the fastest drive misses it too
    assert not gives_up_green(ws, we, depart(31.0), lambda: None)
    assert asked == [7.0, 9.0]


def test_the_fastest_drive_of_an_aligned_problem_is_in_true_time(planners):
    """``fastest_of`` gives the same true arrivals for the aligned and the whole-step problem."""
    sig = SignalInfo(300.0, ((90.0, 200.0),))
    a, p = (pl.build(100.0, 200.0, 12.0, 0.55, [sig], None, ()) for pl in planners)
    assert a.time_shift_s is not None and p.time_shift_s is None
    assert fastest_of(a) == pytest.approx(fastest_of(p), abs=1e-9)


def test_a_plans_true_cost_adds_the_terminal_cost_at_its_end_state():
    import types

    from ecotai.control.alignment import plan_cost

    prob = types.SimpleNamespace(terminal_cost=np.array([[np.inf, np.inf, np.inf], [4.0, 2.0, 1.0]]),
                                 soc_grid=np.array([0.5, 0.55, 0.6]))
    ro = types.SimpleNamespace(feasible=np.array([True, True]), cost=10.0, velocity_index=np.array([0, 1]),
                               soc=np.array([0.55, 0.5125]))
    assert plan_cost(prob, ro) == pytest.approx(10.0 + 0.75 * 4.0 + 0.25 * 2.0)
    ro.soc = np.array([0.55, 0.55])
    assert plan_cost(prob, ro) == pytest.approx(12.0)
    ro.feasible = np.array([True, False])
    assert plan_cost(prob, ro) == np.inf


def test_a_problem_carries_the_build_options_a_retry_rebuilds_it_with(mpc):
    """The aligned retry rebuilds the problem with the options of the whole-step one
    (``BuiltProblem.options``): the same problem but for the time frame."""
    sig = SignalInfo(300.0, ((0.0, 40.0), (90.0, 130.0)))
    b = mpc.build(0.0, 120.0, 10.0, 0.55, [sig], None, (), floor=False, sailing=True)
    assert b.options == BuildOptions(floor=False, trust_forecast=True, sailing=True)
    again = mpc.build(0.0, 120.0, 10.0, 0.55, [sig], None, (), **b.options.as_kwargs())
    np.testing.assert_array_equal(again.problem.stage_cost, b.problem.stage_cost)
    np.testing.assert_array_equal(again.problem.wait_cost, b.problem.wait_cost)
    default = mpc.build(0.0, 120.0, 10.0, 0.55, [sig], None, ())
    assert default.options == BuildOptions()
    assert default.floored and not b.floored and not again.floored
