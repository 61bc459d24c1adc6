"""Problem builder and long-term plan: route grid, grids, stage tables, the long-term DP.

The long-term DP is checked against an independent plain NumPy DP written from
the contract (tests/eco_numpy_dp.py) and against the kernels' reference.
"""

from __future__ import annotations

import numpy as np
import pytest
from eco_numpy_dp import solve_longterm as indep_longterm  # noqa: E402
from ecotai.kernels import reference as kref

from ecotai.errors import ConfigError, EcotaiError
from ecotai.longterm import plan_longterm
from ecotai.problem import (
    ProblemSettings,
    RouteData,
    build_route_grid,
    make_grids,
    route_from_scenario,
    stage_tables,
    vehicle_bsg_limits_nm,
    vehicle_soc_bounds,
    vehicle_stage_model,
)


@pytest.fixture(scope="module")
def vehicle():
    from ecotai.vehicle.params import load_vehicle

    return load_vehicle()


ROUTE = RouteData(length_m=400.0, segments=((0.0, 200.0, 15.0, 0.0), (200.0, 400.0, 12.0, 0.02)),
                  stop_signs_m=(30.0, 390.0), signals_m=(250.0,))
SMALL = ProblemSettings(dv_mps=1.0, ns=5, nu=3, soc_halfspan=0.04)


def test_route_grid_puts_events_on_boundaries():
    rg = build_route_grid(ROUTE, SMALL)
    pos = rg.boundary_position_m
    back = SMALL.stop_setback_m
    for x in (30.0 - back, 390.0 - back, 250.0 - back, 200.0, 0.0, 400.0):
        assert np.min(np.abs(pos - x)) < 1e-9
    assert np.all(np.diff(pos) >= SMALL.min_stage_m - 1e-9)
    assert np.all(np.diff(pos) <= SMALL.dd_m + SMALL.min_stage_m + 1e-9)
    # stop lines admit only v = 0; speed caps follow the segments
    for k in rg.stop_boundaries:
        assert rg.speed_cap_mps[k] == 0.0
    k250 = rg.signal_boundaries[0]
    assert rg.speed_cap_mps[k250] == pytest.approx(12.0)
    # stages share profiles: far fewer profiles than stages, and each matches its stage
    assert len(rg.profile_length_m) < len(rg.stage_length_m) / 3
    assert np.allclose(rg.profile_length_m[rg.stage_profile], rg.stage_length_m, atol=1e-3)
    assert np.allclose(rg.profile_grade[rg.stage_profile], rg.stage_grade)


def test_grids_place_start_soc_on_a_node_and_span_bsg_limits(vehicle):
    lo, hi = vehicle_soc_bounds(vehicle)
    gen, mot = vehicle_bsg_limits_nm(vehicle)
    assert gen < 0 < mot
    g = make_grids(ProblemSettings(), 20.1, 0.5537, (lo, hi), (gen, mot), 10.0)
    assert np.min(np.abs(g.soc_grid - 0.5537)) < 1e-12
    assert g.v_grid[0] == 0 and g.v_grid[-1] >= 20.1
    assert g.bsg_levels_nm[0] == pytest.approx(gen) and g.bsg_levels_nm[-1] == pytest.approx(mot)
    assert 0.0 in g.bsg_levels_nm
    # offsets reach 0 -> sqrt(2 a dd) and back
    assert g.offset_min * g.dv <= -np.sqrt(2 * 2.0 * 10.0) + 1e-9


def test_stage_tables_physics(vehicle):
    s = ProblemSettings(dv_mps=1.0, ns=5, nu=5)
    g = make_grids(s, 15.0, 0.55, vehicle_soc_bounds(vehicle), vehicle_bsg_limits_nm(vehicle), 10.0)
    t = stage_tables(vehicle_stage_model(vehicle), g, s, [10.0], [0.0])
    i0, om = 0, g.offset_min
    # 0 -> 0 is infeasible, 0 -> 1 m/s is feasible with the zero BSG level
    u0 = int(np.argmin(np.abs(g.bsg_levels_nm)))
    assert np.all(np.isinf(t.stage_cost[0, i0, 0 - om]))
    assert np.isfinite(t.stage_cost[0, i0, 1 - om, u0])
    # comfort bound: 10 -> 15 m/s in 10 m needs 6.25 m/s^2: infeasible
    assert np.all(np.isinf(t.stage_cost[0, 10, 5 - om]))
    # cruise at 12 m/s: generating charges (dsoc > 0) and costs fuel
    c = 12
    fuel = t.stage_fuel_g[0, c, -om]
    dsoc = t.stage_dsoc[0, c, -om]
    ok = np.isfinite(fuel)
    assert ok[u0]
    gen_ok = [u for u in range(len(g.bsg_levels_nm)) if ok[u] and g.bsg_levels_nm[u] < 0]
    assert gen_ok
    assert all(dsoc[u] > 0 for u in gen_ok) and all(fuel[u] > fuel[u0] for u in gen_ok)
    # accelerating 12 -> 13 m/s: assisting discharges and saves fuel
    fa, da = t.stage_fuel_g[0, c, 1 - om], t.stage_dsoc[0, c, 1 - om]
    mot_ok = [u for u in range(len(g.bsg_levels_nm)) if np.isfinite(fa[u]) and g.bsg_levels_nm[u] > 0]
    assert mot_ok
    assert all(da[u] < da[u0] and fa[u] < fa[u0] for u in mot_ok)
    # stage time is kinematic: 2 dd / (v0 + v1)
    assert t.stage_dt[0, c, -om] == pytest.approx(10.0 / 12.0)
    # cost = gamma fuel + (1 - gamma) dt
    assert t.stage_cost[0, c, -om, u0] == pytest.approx(s.gamma * fuel[u0] + (1 - s.gamma) * 10 / 12)


def test_longterm_matches_independent_dp_and_kernels(vehicle):
    model = vehicle_stage_model(vehicle)
    args = (ROUTE, model, SMALL, 0.55, vehicle_soc_bounds(vehicle), vehicle_bsg_limits_nm(vehicle))
    plan = plan_longterm(*args, solver=kref.solve_longterm)
    p = plan.problem
    J2, _ = indep_longterm(p.v_grid, p.soc_grid, p.stage_cost, p.stage_dsoc, p.stage_profile,
                           p.v_max_index, p.terminal_cost, p.offset_min)
    fin = np.isfinite(plan.J)
    assert np.array_equal(fin, np.isfinite(J2))
    assert np.allclose(plan.J[fin], J2[fin], rtol=1e-9)
    # the start (v = 0, SoC = start) is feasible; the charge-sustaining end holds
    k_soc = int(np.argmin(np.abs(p.soc_grid - 0.55)))
    assert np.isfinite(plan.J[0, 0, k_soc])
    prof = plan.greedy_profile()
    assert prof["feasible"]
    assert prof["soc"][-1] >= 0.55 - 1e-9
    # stops at both stop lines, never above the limit
    for k in plan.route_grid.stop_boundaries:
        assert prof["speed_mps"][k] == 0.0
    assert np.all(prof["speed_mps"] <= plan.route_grid.limit_cap_mps + 1e-9)
    # the Taichi sweep agrees with the reference
    plan_ti = plan_longterm(*args, backend="cpu")
    fin2 = np.isfinite(plan_ti.J)
    assert np.array_equal(fin, fin2)
    assert np.allclose(plan_ti.J[fin], plan.J[fin], rtol=1e-4)


def test_gamma_trades_fuel_for_time(vehicle):
    model = vehicle_stage_model(vehicle)
    out = []
    for gamma in (0.2, 0.95):
        s = ProblemSettings(dv_mps=1.0, ns=5, nu=3, soc_halfspan=0.04, gamma=gamma)
        plan = plan_longterm(ROUTE, model, s, 0.55, vehicle_soc_bounds(vehicle),
                             vehicle_bsg_limits_nm(vehicle), solver=kref.solve_longterm)
        prof = plan.greedy_profile()
        out.append((prof["time_s"][-1], prof["fuel_g"][-1]))
    (t_fast, f_fast), (t_eco, f_eco) = out
    assert t_fast < t_eco and f_eco < f_fast


def test_bad_route_settings_are_clear_errors():
    with pytest.raises(ConfigError, match="speed limit of 0"):
        RouteData(length_m=100.0, segments=((0.0, 100.0, 0.0, 0.0),)).validate("x.toml")
    with pytest.raises(ConfigError, match="off the route"):
        RouteData(length_m=100.0, segments=((0.0, 100.0, 10.0, 0.0),), signals_m=(150.0,)).validate()
    with pytest.raises(EcotaiError):
        make_grids(SMALL, 0.0, 0.5, (0.3, 0.8), (-10, 10), 10.0)


def test_route_from_scenario_matches_route19():
    from ecotai.scenario import load_scenario

    sc = load_scenario("route19")
    r = route_from_scenario(sc)
    assert r.length_m == sc.length_m
    assert len(r.signals_m) == len(sc.signals) and len(r.stop_signs_m) == len(sc.stop_signs)
    assert r.speed_limit_at(4500.0) == pytest.approx(sc.speed_limit_at(4500.0))
    assert r.grade_at(4500.0) == pytest.approx(sc.grade_at(4500.0))


def test_exit_terminal_cost_leaves_the_route_near_its_speed_limit(vehicle):
    import dataclasses

    from ecotai.longterm import exit_route
    from ecotai.problem import build_route_grid as brg

    model = vehicle_stage_model(vehicle)
    route = RouteData(length_m=400.0, segments=((0.0, 200.0, 15.0, 0.0), (200.0, 400.0, 12.0, 0.02)),
                      stop_signs_m=(30.0,))
    plans = {}
    for L in (0.0, 150.0):
        s = dataclasses.replace(SMALL, exit_length_m=L)
        plans[L] = plan_longterm(route, model, s, 0.55, vehicle_soc_bounds(vehicle),
                                 vehicle_bsg_limits_nm(vehicle), solver=kref.solve_longterm)
    free, ex = plans[0.0], plans[150.0]
    cap = ex.grids.v_grid[ex.route_grid.v_max_index(ex.grids)[-1]]
    v_free = free.greedy_profile()["speed_mps"][-1]
    v_exit = ex.greedy_profile()["speed_mps"][-1]
    assert v_free < cap - 2.0  # a free end speed: the plan coasts out of the route
    assert v_exit > v_free
    # the terminal cost is the exit's own DP (independent solver), cap within one step at its end
    s = dataclasses.replace(SMALL, exit_length_m=150.0)
    eg = brg(exit_route(route, 150.0), s)
    tab = stage_tables(model, ex.grids, s, eg.profile_length_m, eg.profile_grade)
    term = np.where(ex.grids.soc_grid[None, :] >= 0.55 - 1e-9, 0.0, np.inf) * np.ones((len(ex.grids.v_grid), 1))
    vm = int(eg.v_max_index(ex.grids)[-1])
    term[:vm - 1] = np.inf
    term[vm + 1:] = np.inf
    J_exit, _ = indep_longterm(ex.grids.v_grid, ex.grids.soc_grid, tab.stage_cost, tab.stage_dsoc,
                               eg.stage_profile, eg.v_max_index(ex.grids), term, ex.grids.offset_min)
    J_exit[0][:, ex.grids.soc_grid < 0.55 - 1e-9] = np.inf  # the route itself is charge-sustaining
    fin = np.isfinite(ex.J[-1])
    assert fin.any() and np.array_equal(fin, np.isfinite(J_exit[0]))
    assert np.allclose(ex.J[-1][fin], J_exit[0][fin], rtol=1e-9)


@pytest.mark.parametrize("length_m, accel_max, frac", [(20.0, 1.5, 0.0), (20.0, 1.5, 0.5), (50.0, 0.5, 0.0),
                                                       (200.0, 1.5, 0.0)])
def test_fastest_reachable_is_the_kinematic_climb_from_standstill(vehicle, length_m, accel_max, frac):
    """The exit's end cap is lowered to what the grid reaches from standstill: stage by stage
    v_next = the highest grid speed whose cell's low edge, v_next less ``accel_cell_fraction``
    of a grid step, the bound reaches: ((v_next − f·dv)² − v²) / (2 Δd) <= accel_max (the
    powertrain is not the limit at these accelerations), never above the cap."""
    import dataclasses

    from ecotai.longterm import _fastest_reachable, exit_route

    s = dataclasses.replace(ProblemSettings(), accel_max_mps2=accel_max, accel_cell_fraction=frac)
    route = RouteData(length_m=400.0, segments=((0.0, 400.0, 15.0, 0.0),))
    eg = build_route_grid(exit_route(route, length_m), s)
    grids = make_grids(s, 15.0, 0.55, vehicle_soc_bounds(vehicle), vehicle_bsg_limits_nm(vehicle),
                       float(np.max(eg.profile_length_m)))
    tab = stage_tables(vehicle_stage_model(vehicle), grids, s, eg.profile_length_m, eg.profile_grade)
    vmax = eg.v_max_index(grids)
    got = _fastest_reachable(eg, grids, tab, vmax)
    v, dv = 0.0, s.dv_mps
    for k, L in enumerate(np.diff(eg.boundary_position_m)):
        reach = np.sqrt(v**2 + 2 * accel_max * L) + s.accel_cell_fraction * dv
        v = min(np.floor(reach / dv + 1e-9) * dv, grids.v_grid[vmax[k + 1]])
    assert grids.v_grid[got] == pytest.approx(v)
    if length_m == 20.0:
        # two 10 m stages: 0 -> 5.0 -> 7.0 m/s tested at v_next, 0 -> 5.5 -> 8.0 at half a step below
        assert grids.v_grid[got] == pytest.approx(7.0 if frac == 0.0 else 8.0)
    if length_m == 200.0:
        assert got == vmax[-1]  # a long exit climbs to the cap


def test_a_priced_soc_deficit_keeps_the_plan_charge_sustaining_and_the_end_finite(vehicle):
    """``ProblemSettings.soc_deficit_price``: an end below the start SoC costs the exit from the
    start SoC plus γ · price · value per unit of deficit instead of +inf; the cost-to-go is a
    relaxation of the hard terminal's, and the plan from the start SoC stays charge-sustaining."""
    from ecotai.problem import vehicle_soc_value_g

    model = vehicle_stage_model(vehicle)
    args = (ROUTE, model, SMALL, 0.55, vehicle_soc_bounds(vehicle), vehicle_bsg_limits_nm(vehicle))
    hard = plan_longterm(*args, solver=kref.solve_longterm)
    value = vehicle_soc_value_g(vehicle, 0.55)
    assert 50.0 < value < 500.0  # g per unit SoC: ~1.4 g per 0.01 of a 48 V, 8.5 Ah pack
    soft = plan_longterm(*args, solver=kref.solve_longterm, soc_value_g=value)
    price = SMALL.gamma * SMALL.soc_deficit_price * value
    g = soft.grids.soc_grid
    below = g < 0.55 - 1e-9
    k0 = int(np.argmax(~below))
    assert below.any() and np.isinf(hard.J[-1][:, below]).all()
    end = soft.J[-1]
    rows = np.isfinite(end[:, k0])
    assert rows.any()
    assert np.allclose(end[rows][:, below], end[rows][:, [k0]] + price * (0.55 - g[below]))
    assert np.isinf(end[~rows]).all()
    # a relaxation: never dearer, finite wherever the hard one is; from the start SoC the plan
    # stays charge-sustaining, and it gains less than the price of one grid step of deficit
    # (what it gains is the interpolation's overcharge: under the hard terminal any state a hair
    # below the start reads the infeasible node below it)
    fin = np.isfinite(hard.J)
    assert np.isfinite(soft.J[fin]).all() and np.all(soft.J[fin] <= hard.J[fin] + 1e-9)
    assert np.isfinite(soft.J).sum() > fin.sum()
    ps = soft.greedy_profile()
    assert ps["feasible"] and ps["soc"][-1] >= 0.55 - 1e-9
    ds = g[1] - g[0]
    assert hard.J[0][0, k0] - price * ds < soft.J[0][0, k0] <= hard.J[0][0, k0]


def test_a_surplus_credit_prices_an_end_above_the_start_soc(vehicle):
    """``ProblemSettings.soc_surplus_credit``: an end above the start SoC is credited γ · credit ·
    value per unit of surplus (exactly, without the exit; through the exit's own end with it),
    an end at or below the start is priced as before, and the credit never makes a plan
    dearer."""
    import dataclasses

    from ecotai.problem import vehicle_soc_value_g

    model = vehicle_stage_model(vehicle)
    value = vehicle_soc_value_g(vehicle, 0.55)
    bounds, bsg = vehicle_soc_bounds(vehicle), vehicle_bsg_limits_nm(vehicle)
    for exit_m in (0.0, SMALL.exit_length_m):
        plain_s = dataclasses.replace(SMALL, exit_length_m=exit_m)
        cred_s = dataclasses.replace(plain_s, soc_surplus_credit=0.5)
        plain = plan_longterm(ROUTE, model, plain_s, 0.55, bounds, bsg, solver=kref.solve_longterm,
                              soc_value_g=value)
        cred = plan_longterm(ROUTE, model, cred_s, 0.55, bounds, bsg, solver=kref.solve_longterm,
                             soc_value_g=value)
        g = cred.grids.soc_grid
        above = g > 0.55 + 1e-9
        assert above.any()
        end_p, end_c = plain.J[-1], cred.J[-1]
        rows = np.isfinite(end_p[:, above]).all(axis=1)
        assert rows.any()
        credit = cred_s.gamma * 0.5 * value * (g[above] - 0.55)
        if exit_m == 0.0:  # the end row itself
            assert np.allclose(end_c[rows][:, above], end_p[rows][:, above] - credit)
            assert np.allclose(end_c[rows][:, ~above], end_p[rows][:, ~above])
        else:  # through the exit: cheaper above the start, dearer nowhere
            assert np.all(end_c[rows][:, above] < end_p[rows][:, above] - 1e-9)
        fin = np.isfinite(plain.J)
        assert np.array_equal(fin, np.isfinite(cred.J))
        assert np.all(cred.J[fin] <= plain.J[fin] + 1e-9)
        prof = cred.greedy_profile()
        assert prof["feasible"] and prof["soc"][-1] >= 0.55 - 1e-9


def test_a_speed_up_is_tested_at_the_low_edge_of_its_grid_cell_a_slow_down_at_its_speed(vehicle):
    """At 15 m/s over 10 m the bound (1.5 m/s^2) reaches 15.97 m/s: with ``accel_cell_fraction``
    0.5 a move to 16.0 (whose cell starts at 15.75) is feasible, one to 16.5 (16.25) is not;
    tested at v1 itself (the default 0) 16.0 needs 1.55 m/s^2 and only 15.5 is left (0.76 m/s^2). Braking is tested at the move's
    own speed: 15 -> 14.0 (1.48 m/s^2) is feasible at the 2.0 bound, 15 -> 13.5 (2.19) is not."""
    from ecotai.problem import reach_accel

    def feasible(frac):
        s = ProblemSettings(accel_cell_fraction=frac)
        g = make_grids(s, 20.0, 0.55, vehicle_soc_bounds(vehicle), vehicle_bsg_limits_nm(vehicle), 10.0)
        t = stage_tables(vehicle_stage_model(vehicle), g, s, [10.0], [0.0])
        i = int(round(15.0 / s.dv_mps))
        return {round(float(g.v_grid[i + g.offset_min + o]), 1): bool(np.isfinite(t.stage_cost[0, i, o]).any())
                for o in range(g.no) if 0 <= i + g.offset_min + o < len(g.v_grid)}

    half = feasible(0.5)
    assert half[16.0] and not half[16.5] and half[14.0] and not half[13.5]
    strict = feasible(0.0)
    assert strict[15.5] and not strict[16.0] and strict[14.0] and not strict[13.5]
    v1 = np.array([16.0, 14.0, 15.2])
    np.testing.assert_allclose(reach_accel(ProblemSettings(accel_cell_fraction=0.5), 0.5, 15.0, v1, 10.0),
                               [(15.75**2 - 225) / 20, (196 - 225) / 20, 0.0], atol=1e-12)
    np.testing.assert_allclose(reach_accel(ProblemSettings(), 0.5, 15.0, v1, 10.0), (v1**2 - 225) / 20)
