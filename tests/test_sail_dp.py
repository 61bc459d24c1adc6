"""Sailing as a decision of the eco plan (issue 16 item 2): the sail control of the stage
tables, the plan choosing it, the tracker's commands and the plant sailing when commanded."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest
from ecotai.kernels import reference as kref

from ecotai.control.plan import PlanMode, PlanResult, Trajectory
from ecotai.control.tracker import Tracker, TrackerSettings
from ecotai.longterm import plan_longterm
from ecotai.problem import (
    SAIL_NM,
    ProblemSettings,
    RouteData,
    is_sail,
    make_grids,
    sail_moves,
    stage_tables,
    vehicle_bsg_limits_nm,
    vehicle_soc_bounds,
    vehicle_stage_model,
)
from ecotai.vehicle import load_vehicle
from ecotai.vehicle.plant import ForwardPlant
from ecotai.vehicle.powertrain import open_driveline, restart_cost

P = load_vehicle()
MODEL = vehicle_stage_model(P)


def _grids(settings, v_top=20.0):
    return make_grids(settings, v_top, 0.55, vehicle_soc_bounds(P), vehicle_bsg_limits_nm(P), 10.0)


def test_restart_of_a_sail_is_the_bsg_restart_plus_idle_over_the_reengagement():
    fuel, dsoc = MODEL.sail_restart()
    f0, d0 = restart_cost(P, P.ecm.soc_target)
    idle = float(open_driveline(P, 0.0, P.engine.idle_rpm).fuel_rate_gps)
    assert fuel == pytest.approx(f0 + idle * P.sail.reengage_delay_s)
    assert fuel > f0 > 0 and dsoc == pytest.approx(float(d0)) and dsoc < 0


def test_sail_move_burns_no_fuel_and_is_feasible_only_at_coast_down_or_harder():
    """Strictly (no tolerance): a move is sail-feasible iff it decelerates at least at the
    coast-down; its fuel is only the restart's share, its dsoc the auxiliary load's drain."""
    st = ProblemSettings(sail=True, sail_end_tolerance_mps=0.0, sail_restart_amortise_s=600.0)
    v0, dd = 15.0, 10.0
    for grade in (0.0, -0.01, 0.02):
        v1c, _ = MODEL.sail_coast_end(np.array(v0), dd, grade)
        v1 = np.array([v1c - 0.2, v1c - 0.02, v1c + 0.02, v1c + 0.2])
        fuel, dt, dsoc, ok = sail_moves(MODEL, st, np.full(4, v0), v1, np.full(4, dd), np.full(4, grade))
        assert ok.tolist() == [True, True, False, False]
        share = dt / st.sail_restart_amortise_s
        assert np.allclose(fuel[ok], (share * MODEL.sail_restart()[0])[ok], rtol=1e-9, atol=1e-12)
        assert np.all(dsoc[ok] < 0)  # the auxiliary load from the battery, no regeneration


def test_sail_within_the_grid_tolerance_pays_its_lost_kinetic_energy():
    st = ProblemSettings(sail=True, sail_end_tolerance_mps=0.25, sail_restart_amortise_s=600.0)
    v0, dd = 15.0, 10.0
    v1c, m_eff = MODEL.sail_coast_end(np.array(v0), dd, 0.0)
    v1 = np.array([v1c + 0.2, v1c + 0.3])
    fuel, dt, _, ok = sail_moves(MODEL, st, np.full(2, v0), v1, np.full(2, dd), np.zeros(2))
    assert ok.tolist() == [True, False]
    deficit_kj = 0.5 * m_eff * (v1[0] ** 2 - v1c**2) / 1e3
    want = st.sail_deficit_g_per_kj * deficit_kj + dt[0] / 600.0 * MODEL.sail_restart()[0]
    assert fuel[0] == pytest.approx(want, rel=1e-6)


def test_sail_outside_the_vehicle_windows_is_infeasible():
    st = ProblemSettings(sail=True)
    slow = P.sail.min_speed_mps - 1.0
    fuel, dt, dsoc, ok = sail_moves(MODEL, st, np.array([slow, 15.0]), np.array([slow - 0.5, 14.0]),
                                    np.array([10.0, 10.0]), np.array([0.0, P.sail.min_grade - 0.01]))
    assert not ok.any()


def test_stage_tables_add_one_sail_control_and_keep_the_engine_controls():
    off = ProblemSettings()
    on = ProblemSettings(sail=True)
    g0, g1 = _grids(off), _grids(on)
    assert g0.n_controls == off.nu and g0.sail_level is None
    assert g1.n_controls == on.nu + 1 and g1.sail_level == on.nu
    t0 = stage_tables(MODEL, g0, off, [10.0, 10.0], [0.0, -0.01])
    t1 = stage_tables(MODEL, g1, on, [10.0, 10.0], [0.0, -0.01])
    assert t1.stage_cost.shape[-1] == t0.stage_cost.shape[-1] + 1
    np.testing.assert_array_equal(t1.stage_cost[..., :-1], t0.stage_cost)
    np.testing.assert_array_equal(t1.stage_dsoc[..., :-1], t0.stage_dsoc)
    sail_ok = np.isfinite(t1.stage_cost[..., -1])
    assert sail_ok.any()
    assert np.all(np.isnan(t1.stage_bsg_nm[..., -1][sail_ok]))
    # no move accelerates in sail on the flat
    i = np.arange(len(g1.v_grid))[:, None]
    j = i + g1.offset_min + np.arange(g1.no)[None, :]
    assert not (sail_ok[0] & (j > i)).any()


def _longterm(settings, grade):
    route = RouteData(length_m=600.0, segments=((0.0, 600.0, 14.0, grade),))
    return plan_longterm(route, MODEL, settings, 0.55, vehicle_soc_bounds(P), vehicle_bsg_limits_nm(P),
                         solver=kref.solve_longterm)


def _sail_stages(lt) -> int:
    """Stages of the long-term policy's greedy roll-out from standstill that sail."""
    g, nu = lt.grids, lt.grids.n_controls
    i, soc, n = 0, lt.soc_start, 0
    for k in range(len(lt.policy)):
        s = int(np.clip(round((soc - g.soc_grid[0]) / (g.soc_grid[1] - g.soc_grid[0])), 0, len(g.soc_grid) - 1))
        a = int(lt.policy[k, i, s])
        assert a >= 0
        o, u = divmod(a, nu)
        n += int(u == g.sail_level)
        soc += lt.tables.stage_dsoc[lt.problem.stage_profile[k], i, o, u]
        i = i + g.offset_min + o
    return n


SMALL = ProblemSettings(ns=5, nu=3, soc_halfspan=0.04, exit_length_m=0.0)


def test_plan_sails_a_gentle_downhill_when_cheaper_and_never_without_the_control():
    on = dataclasses.replace(SMALL, sail=True)
    assert _sail_stages(_longterm(on, -0.01)) > 10
    assert _sail_stages(_longterm(SMALL, -0.01)) == 0
    # priced out: a glide's lost kinetic energy at 1 g/kJ and a restart on every stage
    dear = dataclasses.replace(on, sail_deficit_g_per_kj=1.0, sail_restart_amortise_s=0.1)
    assert _sail_stages(_longterm(dear, -0.01)) < _sail_stages(_longterm(on, -0.01))


def _plan(bsg):
    n = len(bsg)
    t = np.arange(n + 1, dtype=float)
    return PlanResult(PlanMode.DP, Trajectory(position_m=15.0 * t, time_s=t, depart_s=t.copy(),
                                              speed_mps=np.full(n + 1, 15.0), soc=np.full(n + 1, 0.55),
                                              bsg_torque_nm=np.append(bsg, bsg[-1])))


def test_trajectory_sail_end():
    plan = _plan(np.array([SAIL_NM, SAIL_NM, 5.0, SAIL_NM])).trajectory
    assert plan.sail_end_s(0.5) == pytest.approx(2.0)
    assert plan.sail_end_s(2.5) == pytest.approx(2.5)
    assert is_sail(plan.bsg_at(0.5)) and not is_sail(plan.bsg_at(2.5)) and not is_sail(None)


def test_tracker_commands_a_sail_only_when_the_plan_sails_long_enough():
    obs = SimpleNamespace(time_s=0.2, speed_mps=15.0, speed_limit_mps=20.0)
    short = _plan(np.array([SAIL_NM, SAIL_NM, 0.0, 0.0, 0.0, 0.0]))
    long = _plan(np.array([SAIL_NM] * 5 + [0.0]))
    tr = Tracker(TrackerSettings(sail_min_s=3.0), 1.5, 2.0, 0.3)
    _, bsg = tr.track(short, obs, 0.1, True)
    assert bsg == 0.0 and not tr.sailing  # 1.8 s of sail ahead: the engine's overrun
    _, bsg = tr.track(long, obs, 0.1, True)
    assert is_sail(bsg) and tr.sailing
    _, bsg = tr.track(short, obs, 0.1, True)  # under way: goes on while the plan's stage sails
    assert is_sail(bsg)


def test_a_sails_target_follows_the_coast_down_up_a_descent_and_never_above_the_measured_speed_else():
    """While sailing, the target may rise above the measured speed only as far as the coast-down
    itself takes the car (a descent); capped at the measured speed, a car sailing downhill was held
    at its speed on the brakes every call however much the plan accelerated."""
    n = 8
    t = np.arange(n + 1, dtype=float)
    v = 6.0 + 0.5 * t  # the plan gains 0.5 m/s per second, sailing throughout
    plan = PlanResult(PlanMode.DP, Trajectory(position_m=np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]))]),
                                              time_s=t, depart_s=t.copy(), speed_mps=v, soc=np.full(n + 1, 0.55),
                                              bsg_torque_nm=np.full(n + 1, SAIL_NM)))
    coast = MODEL.sail_coast_end
    hold = 1.0
    for grade in (-0.04, 0.0, 0.02):
        obs = SimpleNamespace(time_s=0.0, speed_mps=6.0, speed_limit_mps=20.0, grade=grade)
        tr = Tracker(TrackerSettings(sail_min_s=3.0), 1.5, 2.0, 0.3, coast_end=coast)
        target, bsg = tr.track(plan, obs, hold, True)
        assert is_sail(bsg)
        v1 = float(coast(np.asarray(6.0), 6.0 * hold, grade)[0])
        if grade < 0:
            assert v1 > 6.05 and target == pytest.approx(v1)  # the plan wants more: the coast-down's
        else:
            assert v1 < 6.0 and target == pytest.approx(6.0)
        plain = Tracker(TrackerSettings(sail_min_s=3.0), 1.5, 2.0, 0.3)
        assert plain.track(plan, obs, hold, True)[0] == pytest.approx(6.0)  # no coast model: the old cap


def test_plant_sails_when_commanded_and_restarts_when_the_command_ends():
    plant = ForwardPlant(P)
    plant.reset(speed_mps=15.0, soc=0.55)
    f0 = plant.fuel_g
    for _ in range(20):
        st = plant.step(-0.1, 0.1, 0.0, None, None, sail=True)
        assert st.sailing and st.engine_speed_rpm == 0.0 and st.fuel_rate_gps == 0.0
    assert plant.fuel_g == pytest.approx(f0)
    assert st.sail_events == 1 and st.sail_time_s == pytest.approx(2.0)
    starts = st.engine_starts
    st = plant.step(0.0, 0.1, 0.0, None, 0.0, sail=False)
    assert not st.sailing and st.engine_starts == starts + 1
    assert plant.fuel_g - f0 >= P.engine.start_fuel_g


def test_commanded_sail_coasts_down_at_the_open_driveline_rate():
    """A traction request is not delivered while sailing: the car coasts down."""
    plant = ForwardPlant(P)
    plant.reset(speed_mps=15.0, soc=0.55)
    for _ in range(30):
        st = plant.step(0.5, 0.1, 0.0, None, None, sail=True)
    assert st.sailing and st.speed_mps < 15.0 and st.trace_miss


def test_plant_does_not_sail_on_command_below_the_soc_floor():
    plant = ForwardPlant(P)
    plant.reset(speed_mps=15.0, soc=P.battery.soc_min - 0.001)
    st = plant.step(-0.1, 0.1, 0.0, None, None, sail=True)
    assert not st.sailing and st.engine_on


def test_sail_settings_are_validated():
    from ecotai.config import load_dataclass
    from ecotai.errors import ConfigError

    with pytest.raises(ConfigError, match="sail_end_tolerance_mps"):
        load_dataclass(ProblemSettings, {"sail_end_tolerance_mps": -1.0}, source="x.toml")
    assert not ProblemSettings().sail and math.isfinite(ProblemSettings().sail_deficit_g_per_kj)


def test_first_stage_charges_the_restart_as_a_transition():
    """Sailing now: every engine control of the first stage pays a whole restart; not sailing:
    the sail control pays the whole restart in place of its share."""
    from ecotai.control.planner import Planner

    st = ProblemSettings(sail=True, nu=3)
    g = _grids(st)
    me = SimpleNamespace(lt=SimpleNamespace(grids=g), sail_restart_g=0.2, settings=st)
    cost = np.ones((len(g.v_grid), g.n_controls))
    row = SimpleNamespace(dt_s=np.full(len(g.v_grid), 1.0))
    sailing = Planner._sail_transition(me, cost, row, True)
    np.testing.assert_allclose(sailing[:, :-1], 1.0 + st.gamma * 0.2)
    np.testing.assert_allclose(sailing[:, -1], 1.0)
    engine = Planner._sail_transition(me, cost, row, False)
    np.testing.assert_allclose(engine[:, :-1], 1.0)
    np.testing.assert_allclose(engine[:, -1], 1.0 + st.gamma * 0.2 * (1 - 1.0 / st.sail_restart_amortise_s))
