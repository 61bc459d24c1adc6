"""Eco controller: closed loop on a short route (SUMO-free loop), fallback, history, bad input."""

from __future__ import annotations

import dataclasses
import math
import types

import numpy as np
import pytest
from eco_loop import run_loop  # noqa: E402

from ecotai.control.planner_settings import PlannerSettings
from ecotai.control.thresholds import Thresholds
from ecotai.control.tracker import TrackerSettings
from ecotai.controllers.base import LeadObs, Observation, SignalObs
from ecotai.controllers.eco import EcoController, EcoSettings, check_scenario
from ecotai.errors import EcotaiError
from ecotai.problem import ProblemSettings
from ecotai.scenario import Scenario, Segment, Signal, StopSign

FAST = EcoSettings(problem=ProblemSettings(dv_mps=1.0, ns=5, nu=3, soc_halfspan=0.05),
                   planner=PlannerSettings(horizon_stages=12, dt_grid_s=1.0, horizon_time_s=60.0))


def mini(offset_s: float = 20.0) -> Scenario:
    return Scenario(name="mini", length_m=700.0,
                    segments=(Segment(0.0, 350.0, 13.4, 0.0), Segment(350.0, 700.0, 15.6, 0.01)),
                    signals=(Signal(id="s1", position_m=350.0, cycle_s=60.0, green_s=28.0, yellow_s=3.0,
                                    offset_s=offset_s),),
                    stop_signs=(StopSign(id="a", position_m=40.0), StopSign(id="b", position_m=640.0)),
                    departures_s=(0.0,))


@pytest.fixture(scope="module")
def vehicle():
    from ecotai.vehicle.params import load_vehicle

    return load_vehicle()


@pytest.mark.parametrize("offset_s", [20.0, 50.0])
def test_closed_loop_is_safe_and_arrives(vehicle, offset_s):
    sc = mini(offset_s)
    c = EcoController(predictor="cv", settings=FAST, vehicle=vehicle, solve_period_s=1.0)
    r = run_loop(sc, c, vehicle, lead=True, lead_start_m=25.0, call_period_s=0.1, t_end_s=200.0)
    assert math.isfinite(r.travel_time_s), "the ego did not arrive"
    assert r.red_violations == 0 and r.stop_violations == 0
    gaps = np.asarray(r.gap)[np.asarray(r.ego_v) > 1.0]
    assert gaps.min() >= FAST.gap.d0_m - 0.5
    v = np.asarray(r.ego_v)
    assert v.max() <= 15.6 + 0.5  # speed limits (PI tracking overshoot allowance)
    st = c.stats()
    assert st["mpc_solves"] >= 0.8 * r.travel_time_s  # re-solved every second
    assert st["mpc_solve_ms_median"] < 1000.0


def test_hard_minimum_gap_triggers_the_fallback(vehicle):
    c = EcoController(predictor="cv", settings=FAST, vehicle=vehicle)
    c.reset(mini(), 0)
    obs = Observation(time_s=5.0, position_m=100.0, speed_mps=10.0, accel_mps2=0.0, soc=0.55,
                      lead=LeadObs(gap_m=3.0, speed_mps=5.0, accel_mps2=-1.0, position_m=103.0),
                      signals=(), next_stop_sign_m=640.0, speed_limit_mps=13.4, grade=0.0)
    cmd = c.command(obs)
    assert cmd.fallback and cmd.target_speed_mps < 10.0
    assert c.fallbacks == 1 and "hard minimum" in c.events[0].reason
    assert cmd.override == "safe_gap" and "hard minimum" in cmd.override_reason


def test_history_is_10hz_from_1hz_observations(vehicle):
    c = EcoController(predictor="cv", settings=FAST, vehicle=vehicle)
    c.reset(mini(), 0)
    sig = SignalObs("s1", 350.0, "G", 10.0, ((0.0, 28.0),))
    for k, vl in enumerate((8.0, 9.0)):
        obs = Observation(time_s=float(k), position_m=100.0 + 8 * k, speed_mps=8.0, accel_mps2=0.0,
                          soc=0.55, lead=LeadObs(40.0, vl, 1.0, 140.0 + 8 * k), signals=(sig,),
                          next_stop_sign_m=640.0, speed_limit_mps=13.4, grade=0.0)
        c.observe(obs)
    h = np.asarray(c.forecaster.history.rows)
    assert h.shape == (11, 3)
    assert np.allclose(h[1:, 0], np.linspace(8.1, 9.0, 10))
    # distance from the lead's rear bumper to the next signal, 500 m when none is known
    assert h[-1, 2] == pytest.approx(350.0 - (108.0 + 40.0))


def test_registered_and_bad_predictor():
    from ecotai.controllers import make_controller

    c = make_controller("eco", predictor="cv")
    assert isinstance(c, EcoController) and c.predictor == "cv" and not c.uses_sumo_driver
    with pytest.raises(EcotaiError, match="predictor"):
        EcoController(predictor="crystal-ball")


def test_infeasible_scenarios_are_rejected_before_simulating():
    sc = mini()
    with pytest.raises(EcotaiError, match="speed_limit"):
        check_scenario(dataclasses.replace(sc, segments=(Segment(0.0, 350.0, 0.0, 0.0),
                                                          Segment(350.0, 700.0, 15.0, 0.0))), FAST)
    long_red = dataclasses.replace(sc, signals=(dataclasses.replace(sc.signals[0], cycle_s=400.0,
                                                                    red_s=369.0),))
    with pytest.raises(EcotaiError, match=r"signals\[0\] is closed for 372 s.*max_horizon_time_s"):
        check_scenario(long_red, FAST)
    # a major crossing: 150 s and 180 s cycles with 25 s of green are served
    for cycle in (150.0, 180.0):
        check_scenario(dataclasses.replace(sc, signals=(dataclasses.replace(
            sc.signals[0], cycle_s=cycle, green_s=25.0, red_s=cycle - 28.0),)), FAST)
    short_green = dataclasses.replace(sc, signals=(dataclasses.replace(sc.signals[0], green_s=0.8,
                                                                       red_s=56.2),))
    with pytest.raises(EcotaiError, match="never"):
        check_scenario(short_green, FAST)
    check_scenario(sc, FAST)  # the good one passes


def _at_stop(t: float, cross: bool | None, v: float = 0.0, x: float = 638.0, imminent: bool | None = None,
             why: str | None = None) -> Observation:
    return Observation(time_s=t, position_m=x, speed_mps=v, accel_mps2=0.0, soc=0.55, lead=None, signals=(),
                       next_stop_sign_m=640.0, speed_limit_mps=15.6, grade=0.0, stop_cross_traffic=cross,
                       stop_cross_imminent=imminent, stop_cross_reason=why)


@pytest.mark.parametrize("cross,blind", [(False, False), (None, True)])
def test_stop_sign_dwell_depends_on_the_cross_traffic_observation(vehicle, cross, blind):
    """Standing at a stop line: 1 s when the cross street is seen clear, 5 s when not observed."""
    c = EcoController(predictor="cv", settings=FAST, vehicle=vehicle)
    c.reset(mini(), 0)
    dwell = FAST.supervisor.stop_dwell_blind_s if blind else FAST.supervisor.stop_dwell_s
    targets = [(t, c.command(_at_stop(t, cross)).target_speed_mps) for t in np.arange(100.0, 107.0, 0.1)]
    held = [t for t, v in targets if v == 0.0]
    cmd = c.command(_at_stop(107.0, True))  # cross traffic arrives: the rule names why
    assert cmd.override == "stop_dwell" and "cross traffic" in cmd.override_reason and not cmd.fallback
    assert held[0] == pytest.approx(100.0) and held[-1] == pytest.approx(100.0 + dwell - 0.1, abs=1e-6)
    assert all(v > 0.0 for t, v in targets if t > 100.0 + dwell + 1e-6)


def test_stop_sign_yields_while_cross_traffic_has_the_right_of_way(vehicle):
    c = EcoController(predictor="cv", settings=FAST, vehicle=vehicle)
    c.reset(mini(), 0)
    ts = np.arange(100.0, 110.0, 0.1)
    # cross traffic until t = 106 s, then the cross street is clear
    out = [c.command(_at_stop(t, t < 106.0)).target_speed_mps for t in ts]
    assert all(v == 0.0 for t, v in zip(ts, out, strict=True) if t < 106.0)
    assert out[-1] > 0.0


def test_stop_sign_yields_while_short_of_the_line_after_moving_off(vehicle):
    """The dwell is over and the ego has crept 0.5 m and more towards the line (640 m) when cross
    traffic appears: it yields until its front passes the line, not only where it first stood
    (suite/stop_signs_only met two cross cars that way)."""
    c = EcoController(predictor="cv", settings=FAST, vehicle=vehicle)
    c.reset(mini(), 0)
    for t in np.arange(100.0, 102.0, 0.1):  # served at 638 m, dwell over
        c.command(_at_stop(t, False))
    for x in (638.6, 639.2, 639.9):
        cmd = c.command(_at_stop(102.0 + (x - 638.0), True, v=0.8, x=x))
        assert cmd.target_speed_mps == 0.0 and cmd.override == "stop_dwell", x
    past = c.command(_at_stop(105.0, True, v=2.0, x=640.6))  # in the junction: clear it, never stop there
    assert past.target_speed_mps > 0.0


def test_stop_sign_commits_once_granted_and_moving(vehicle):
    """Granted (dwell over, gap accepted) and moving off, the ego does not stop again for a cross
    car that shows up later — only for one inside the junction while still short of the line, and
    past the line for none (stopping in the junction put it in the cross cars' path)."""
    c = EcoController(predictor="cv", settings=FAST, vehicle=vehicle)
    c.reset(mini(), 0)
    for t in np.arange(100.0, 102.0, 0.1):  # served at 638 m, dwell over, gap accepted
        c.command(_at_stop(t, False))
    go = c.command(_at_stop(102.0, False, v=0.5, x=638.2))
    assert go.target_speed_mps > 0.0 and c.supervisor.committed
    late = c.command(_at_stop(102.5, True, v=0.9, x=638.6, imminent=False, why="x_nb.3 can be in the junction in 6.0 s"))
    assert late.target_speed_mps > 0.0 and late.override != "stop_dwell"
    inside = c.command(_at_stop(103.0, True, v=1.1, x=639.2, imminent=True, why="x_sb.2 is inside the junction"))
    assert inside.target_speed_mps == 0.0 and inside.override == "stop_dwell"
    assert "x_sb.2 is inside the junction" in inside.override_reason and not c.supervisor.committed
    # standing again: a new grant is needed — the late car now holds it
    again = c.command(_at_stop(103.5, True, v=0.0, x=639.3, imminent=False, why="x_nb.3 can be in the junction"))
    assert again.target_speed_mps == 0.0 and "x_nb.3" in again.override_reason
    c.command(_at_stop(104.0, False, v=0.0, x=639.3))
    c.command(_at_stop(104.5, False, v=0.6, x=639.5))
    past = c.command(_at_stop(105.0, True, v=1.5, x=640.3, imminent=True, why="x_nb.4 is inside the junction"))
    assert past.target_speed_mps > 0.0  # in the junction: clear it, never stop there


class _Creeping:
    """A predictor that always forecasts 1 m/s (like the GRU-ED's average start-up)."""

    def predict(self, history):
        return np.ones(100)


def test_a_standing_lead_is_forecast_standing(vehicle):
    st = dataclasses.replace(FAST, thresholds=Thresholds(forecast_standing_lead_mps=0.5))
    c = EcoController(predictor="gru", settings=st, vehicle=vehicle, predictor_obj=_Creeping())
    c.reset(mini(), 0)

    def obs(v_lead):
        return Observation(time_s=5.0, position_m=100.0, speed_mps=5.0, accel_mps2=0.0, soc=0.55,
                           lead=LeadObs(gap_m=30.0, speed_mps=v_lead, accel_mps2=0.0, position_m=130.0),
                           signals=(), next_stop_sign_m=640.0, speed_limit_mps=13.4, grade=0.0)

    def filled(ctrl, v_lead):
        for t in np.arange(0.0, 5.05, 0.1):  # Th = 5 s of history: the predictor is asked
            ctrl.observe(dataclasses.replace(obs(v_lead), time_s=float(t)))
        return ctrl.forecaster.forecast(obs(v_lead))

    assert np.all(filled(c, 0.2).pred_speed_mps == 0.0)
    assert np.all(filled(c, 3.0).pred_speed_mps == 1.0)
    off = EcoController(predictor="gru", settings=dataclasses.replace(
        FAST, thresholds=Thresholds(forecast_standing_lead_mps=0.0)), vehicle=vehicle, predictor_obj=_Creeping())
    off.reset(mini(), 0)
    assert np.all(filled(off, 0.2).pred_speed_mps == 1.0)


def test_a_gap_in_the_radar_track_starts_a_new_history(vehicle, caplog):
    """The lead leaves radar range and comes back: constant velocity until Th of the new track
    is known, then the predictor on complete histories only — no 'missing samples' warning."""
    seen = []

    class _Spy:
        def predict(self, history):
            seen.append(np.asarray(history).copy())
            return np.ones(100)

    c = EcoController(predictor="gru", settings=FAST, vehicle=vehicle, predictor_obj=_Spy())
    c.reset(mini(), 0)

    def obs(t, lead=True):
        ld = LeadObs(gap_m=30.0, speed_mps=6.0, accel_mps2=0.0, position_m=130.0) if lead else None
        return Observation(time_s=t, position_m=100.0, speed_mps=5.0, accel_mps2=0.0, soc=0.55, lead=ld,
                           signals=(), next_stop_sign_m=640.0, speed_limit_mps=13.4, grade=0.0)

    for t in np.arange(0.0, 6.0, 0.1):
        c.observe(obs(float(t)))
    assert np.all(c.forecaster.forecast(obs(6.0)).pred_speed_mps == 1.0) and len(seen) == 1
    c.observe(obs(6.1, lead=False))  # out of radar range
    assert c.forecaster.forecast(obs(6.1, lead=False)) is None
    for t in np.arange(6.2, 8.0, 0.1):
        c.observe(obs(float(t)))
    fc = c.forecaster.forecast(obs(8.0))
    assert np.all(fc.pred_speed_mps == 6.0) and fc.pred_speed_mps.size == round(FAST.tp_s / 0.1)
    assert len(seen) == 1  # the predictor was not given the short track
    for t in np.arange(8.0, 11.5, 0.1):
        c.observe(obs(float(t)))
    assert np.all(c.forecaster.forecast(obs(11.5)).pred_speed_mps == 1.0)
    assert len(seen) == 2 and seen[-1].shape == (50, 3) and np.isfinite(seen[-1]).all()
    assert "missing" not in caplog.text


def test_lead_signal_distance_is_from_the_map_within_the_leads_v2i_range(vehicle):
    c = EcoController(predictor="cv", settings=FAST, vehicle=vehicle)
    sc = dataclasses.replace(mini(), v2i_range_m=300.0)
    c.reset(sc, 0)

    def obs(x_ego, gap):
        return Observation(time_s=5.0, position_m=x_ego, speed_mps=5.0, accel_mps2=0.0, soc=0.55,
                           lead=LeadObs(gap_m=gap, speed_mps=5.0, accel_mps2=0.0, position_m=x_ego + gap),
                           signals=(), next_stop_sign_m=640.0, speed_limit_mps=13.4, grade=0.0)

    # the ego's V2I list is empty here; the lead is 100 m before the signal at 350 m
    assert c.forecaster.lead_signal_dist(obs(50.0, 200.0)) == pytest.approx(100.0)
    assert c.forecaster.lead_signal_dist(obs(0.0, 20.0)) == 500.0  # 330 m away: beyond V2I range
    assert c.forecaster.lead_signal_dist(obs(300.0, 100.0)) == 500.0  # past the last signal


class _Recording(EcoController):
    """Keeps every command's target speed and whether a solve happened on that call."""

    def reset(self, scenario, departure_index):
        super().reset(scenario, departure_index)
        self.log = []

    def command(self, obs):
        cmd = super().command(obs)
        self.log.append((obs.time_s, cmd.target_speed_mps, cmd.solve_ms is not None, cmd.fallback))
        return cmd


def _replan_steps(settings, vehicle):
    c = _Recording(predictor="cv", settings=settings, vehicle=vehicle, solve_period_s=1.0)
    r = run_loop(mini(20.0), c, vehicle, lead=True, lead_start_m=25.0, call_period_s=0.1, t_end_s=200.0)
    assert math.isfinite(r.travel_time_s) and r.red_violations == 0 and r.stop_violations == 0
    log = c.log
    # change of the target's per-call step on the call of a re-plan (outside fallbacks and
    # standstill): Δa·(lookahead − call period) without the fade, ~0 with it
    out = []
    for a, b, c_ in zip(log, log[1:], log[2:], strict=False):
        if c_[2] and not (a[3] or b[3] or c_[3]) and min(a[1], b[1], c_[1]) > 1.0:
            out.append(abs((c_[1] - b[1]) - (b[1] - a[1])))
    return np.asarray(out)


def test_launch_target_does_not_run_away_from_a_lagging_ego(vehicle):
    """Standing at a green with the engine starting (the ego does not move yet): the target
    rises at most rate_up_factor × a_max × call period above the measured speed (the first call
    assumes the 0.1 s simulation step) and then holds while the ego stands."""
    c = EcoController(predictor="cv", settings=FAST, vehicle=vehicle)
    c.reset(mini(), 0)
    sig = SignalObs("s1", 350.0, "G", 20.0, ((0.0, 28.0),))
    up = FAST.tracker.rate_up_factor * FAST.problem.accel_max_mps2 * 0.1
    out = []
    for t in np.arange(10.0, 11.0, 0.1):
        obs = Observation(time_s=float(t), position_m=100.0, speed_mps=0.0, accel_mps2=0.0, soc=0.55, lead=None,
                          signals=(sig,), next_stop_sign_m=640.0, speed_limit_mps=13.4, grade=0.0)
        out.append(c.command(obs).target_speed_mps)
    assert 0.0 < out[0] <= up + 1e-9 and max(out) == out[0]


def test_replans_do_not_step_the_target(vehicle):
    # lookahead 0.5 s at 10 Hz calls: a changed first-stage acceleration Δa steps the target by
    # Δa * 0.4 m/s in one 0.1 s call unless the step is faded out over replan_blend_s
    # (the plan's own speed as the target: the mean over target_window_s bends the target's
    # rate between re-plans too)
    # (the rate limit at rate_up_factor = 5 never binds here: only the fade shapes re-plans)
    plain = dataclasses.replace(FAST, tracker=TrackerSettings(target_window_s=0.0, rate_up_factor=5.0))
    on = _replan_steps(plain, vehicle)
    off = _replan_steps(dataclasses.replace(plain, tracker=TrackerSettings(
        target_window_s=0.0, rate_up_factor=5.0, replan_blend_s=0.0)), vehicle)
    assert len(on) > 20 and len(off) > 20
    assert off.max() > 0.2  # without the fade: a re-plan changes the commanded accel by > 2 m/s^2
    assert on.max() < 0.25 * off.max()


class _Seen:
    """A predictor that records the length of every history it is given."""

    def __init__(self):
        self.rows = []

    def predict(self, history):
        self.rows.append(len(history))
        return np.ones(100)


def test_a_new_radar_target_starts_a_new_history():
    """LeadObs.vehicle_id changes (a car turned in): the history restarts and the forecast is
    constant velocity until Th is filled (the predictor is not called); the same car never resets it."""
    from ecotai.control.forecast import Forecaster

    seen = _Seen()
    n_hist, n_pred = 50, 100
    f = Forecaster(seen, n_hist, n_pred, standing_mps=0.5, route_signals_m=(), v2i_range_m=500.0)

    def obs(t, vid):
        return Observation(time_s=t, position_m=100.0, speed_mps=8.0, accel_mps2=0.0, soc=0.55,
                           lead=LeadObs(gap_m=30.0, speed_mps=8.0, accel_mps2=0.0, position_m=130.0,
                                        vehicle_id=vid),
                           signals=(), next_stop_sign_m=640.0, speed_limit_mps=13.4, grade=0.0)

    for k in range(60):
        f.observe(obs(0.1 * k, "lead"))
    f.forecast(obs(6.0, "lead"))
    assert len(f.history.rows) == n_hist and seen.rows[-1] == n_hist
    n_calls = len(seen.rows)
    f.observe(obs(6.1, "x_cross.3"))
    fc = f.forecast(obs(6.1, "x_cross.3"))
    assert len(f.history.rows) == 1 and len(seen.rows) == n_calls  # constant velocity, not the GRU-ED
    assert np.all(fc.pred_speed_mps == 8.0) and len(fc.pred_speed_mps) == n_pred
    for k in range(2, 2 + n_hist):
        f.observe(obs(6.0 + 0.1 * k, "x_cross.3"))
    f.forecast(obs(6.0 + 0.1 * (1 + n_hist), "x_cross.3"))
    assert seen.rows[-1] == n_hist


def test_launch_target_rises_at_the_rate_bound_when_the_ego_runs_ahead_of_it():
    """An ego that runs slightly ahead of its target (the PI driver's overshoot) does not pull
    the target up faster than rate_up_factor × a_max per second."""
    from ecotai.control.tracker import Tracker, TrackerSettings

    ts = TrackerSettings()
    tr = Tracker(ts, accel_max_mps2=1.5, decel_max_mps2=2.0, standing_mps=0.3)
    up = ts.rate_up_factor * 1.5 * 0.1
    v, prev, rates = 2.0, None, []
    for k in range(40):
        obs = types.SimpleNamespace(time_s=0.1 * k, speed_mps=v)
        target = tr.limit(15.0, obs, 0.1, emergency=False)  # the plan wants far more speed
        if prev is not None:
            rates.append(target - prev)
        prev = target
        v = target + 0.05  # the ego overshoots its target by 5 cm/s
    assert max(rates) <= up + 1e-9
    assert min(rates[1:]) >= up - 1e-9  # and it does rise at that rate


def test_standing_plan_gives_a_zero_target_until_it_launches():
    """The plan stands at its first boundary until t = 3 s, then launches: while the ego stands
    the target is exactly 0 (the 4 s window mean alone would already ask for a slow roll), and
    it rises once the plan's speed at the lookahead instant does."""
    from ecotai.control.plan import PlanMode, PlanResult, Trajectory
    from ecotai.control.tracker import Tracker, TrackerSettings

    traj = Trajectory(position_m=np.array([100.0, 100.0, 110.0, 130.0]), time_s=np.array([0.0, 0.0, 5.7, 9.0]),
                      depart_s=np.array([0.0, 3.0, 5.7, 9.0]), speed_mps=np.array([0.0, 0.0, 3.5, 8.0]),
                      soc=np.full(4, 0.55), bsg_torque_nm=None)
    res = PlanResult(PlanMode.DP, traj)
    tr = Tracker(TrackerSettings(), accel_max_mps2=1.5, decel_max_mps2=2.0, standing_mps=0.3)
    before = [tr.track(res, types.SimpleNamespace(time_s=t, speed_mps=0.0), 0.1, False)[0]
              for t in np.arange(0.0, 2.55, 0.1)]
    assert max(before) == 0.0
    assert TrackerSettings().target_window_s > 0 and traj.mean_speed(0.5, 4.5) > 0.3  # what leaked before
    after = tr.track(res, types.SimpleNamespace(time_s=4.5, speed_mps=0.0), 0.1, False)[0]
    assert after > 0.3


def test_a_long_red_that_no_trip_meets_is_accepted():
    """A test-network light green for 10005 s and red for 10008 s per cycle (closed far longer
    than the time grid can wait, but only after every trip has ended) is served; the same light
    with trips long enough to meet the red is refused, naming the signal."""
    sc = mini()
    sig = dataclasses.replace(sc.signals[0], cycle_s=20016.0, green_s=10005.0, red_s=10008.0, offset_s=0.0)
    check_scenario(dataclasses.replace(sc, signals=(sig,), max_trip_s=1800.0), FAST)
    with pytest.raises(EcotaiError, match=r"signals\[0\] is closed for \d{4,} s at a time during the trips"):
        check_scenario(dataclasses.replace(sc, signals=(sig,), max_trip_s=20000.0), FAST)


def test_a_replan_to_a_stop_does_not_brake_the_target_beyond_the_comfort_bound():
    """A re-plan from a cruise at 15 m/s to a stop at the comfort deceleration (2 m/s²): the
    bumpless fade adds the step it removes to the plan's own deceleration, and the rate limit
    keeps the target's fall at the comfort bound (it fell at up to 4 m/s² with factor 2); a
    plan that itself brakes harder than the bound is followed at its own rate."""
    from ecotai.control.plan import PlanMode, PlanResult, Trajectory
    from ecotai.control.tracker import Tracker, TrackerSettings

    def stop_plan(t0, v0, decel):
        t = t0 + np.linspace(0.0, v0 / decel, 30)
        v = np.maximum(v0 - decel * (t - t0), 0.0)
        x = 100.0 + v0 * (t - t0) - 0.5 * decel * (t - t0) ** 2
        return PlanResult(PlanMode.DP, Trajectory(position_m=x, time_s=t, depart_s=t, speed_mps=v,
                                                  soc=np.full(30, 0.55), bsg_torque_nm=None))

    for decel, bound in ((2.0, 2.0), (2.6, 2.6)):
        tr = Tracker(TrackerSettings(), accel_max_mps2=1.5, decel_max_mps2=2.0, standing_mps=0.3)
        cruise = PlanResult(PlanMode.DP, Trajectory(
            position_m=np.array([0.0, 600.0]), time_s=np.array([0.0, 40.0]), depart_s=np.array([0.0, 40.0]),
            speed_mps=np.array([15.0, 15.0]), soc=np.full(2, 0.55), bsg_torque_nm=None))
        targets, res = [], cruise
        for k in range(60):
            t = 0.1 * k
            if k == 20:
                res = stop_plan(t, 15.0, decel)
            obs = types.SimpleNamespace(time_s=t, speed_mps=targets[-1] if targets else 15.0)
            target, _ = tr.track(res, obs, 0.1, replanned=k == 20)
            targets.append(tr.limit(target, obs, 0.1, emergency=False))
        fall = -np.diff(targets) / 0.1
        assert fall.max() <= bound + 1e-6
        assert fall.max() >= 0.95 * decel  # and the target does brake at the plan's rate


def test_a_sail_target_follows_the_coast_down_not_the_plan():
    """While the command is a sail the target is at most the measured speed: the plan's sail
    stage (a window mean above the coast-down) would otherwise build a speed error that the PI
    driver closed at up to 1.8 m/s² once the engine was back. Under an engine stage of the same
    plan the plan's speed is the target again."""
    from ecotai.control.plan import PlanMode, PlanResult, Trajectory
    from ecotai.control.tracker import Tracker, TrackerSettings
    from ecotai.problem import SAIL_NM

    t = np.array([0.0, 8.0, 16.0])
    traj = Trajectory(position_m=np.array([0.0, 78.0, 158.0]), time_s=t, depart_s=t,
                      speed_mps=np.array([10.0, 9.5, 10.5]), soc=np.full(3, 0.55),
                      bsg_torque_nm=np.array([SAIL_NM, 0.0, 0.0]))
    res = PlanResult(PlanMode.DP, traj)
    tr = Tracker(TrackerSettings(), accel_max_mps2=1.5, decel_max_mps2=2.0, standing_mps=0.3)
    target, bsg = tr.track(res, types.SimpleNamespace(time_s=1.0, speed_mps=9.2), 0.1, False)
    assert np.isnan(bsg) and target == pytest.approx(9.2)
    assert traj.mean_speed(-0.5, 3.5) > 9.2  # what the target was
    target, bsg = tr.track(res, types.SimpleNamespace(time_s=9.0, speed_mps=9.2), 0.1, False)
    assert bsg == 0.0 and target > 9.5


class _Slows:
    """A predictor that forecasts a slow-down to 5 m/s (the approach-to-a-signal mean)."""

    def predict(self, history):
        return np.linspace(14.0, 5.0, 100)


def test_a_lead_that_reaches_a_green_at_its_speed_is_forecast_through_it():
    """The lead 150 m before a signal at 14 m/s (arrival in ~10.7 s): inside a green the
    predictor's slow-down is dropped (the forecast is at least the present speed); at a red on
    arrival, without the signal's SPaT, or without the margin setting it is kept."""
    from ecotai.control.forecast import Forecaster
    from ecotai.controllers.base import SignalObs

    def obs(t, windows, with_spat=True):
        sig = SignalObs(id="s", position_m=280.0, state="G", time_to_switch_s=20.0, green_windows=windows)
        return Observation(time_s=t, position_m=100.0, speed_mps=14.0, accel_mps2=0.0, soc=0.55,
                           lead=LeadObs(gap_m=30.0, speed_mps=14.0, accel_mps2=0.0, position_m=130.0,
                                        vehicle_id="lead"),
                           signals=(sig,) if with_spat else (), next_stop_sign_m=640.0,
                           speed_limit_mps=14.0, grade=0.0)

    def forecast(windows, with_spat=True, margin=0.5):
        f = Forecaster(_Slows(), 50, 100, standing_mps=0.5, route_signals_m=(280.0,), v2i_range_m=300.0,
                       green_pass_margin_s=margin)
        for k in range(60):
            f.observe(obs(0.1 * k, windows, with_spat))
        return f.forecast(obs(6.0, windows, with_spat)).pred_speed_mps

    green = ((0.0, 30.0),)  # arrival at 6 + 150/14 = 16.7 s
    red = ((20.0, 50.0),)
    assert np.all(forecast(green) >= 14.0)
    assert forecast(red)[-1] == pytest.approx(5.0)
    assert forecast(((0.0, 17.0),))[-1] == pytest.approx(5.0)  # ends within the margin of the arrival
    assert forecast(green, with_spat=False)[-1] == pytest.approx(5.0)
    assert forecast(green, margin=None)[-1] == pytest.approx(5.0)


def test_a_signal_that_shows_no_green_during_the_trips_is_refused_for_that():
    """SUMO's A10KW game network starts its lights with 20018 s of red: no trip meets a green.
    The refusal names the signal's program and the trips' span; it used to quote the green's
    length as too short for the crossing margins."""
    sc = mini()
    sig = dataclasses.replace(sc.signals[0], cycle_s=40000.0, green_s=10000.0, yellow_s=4.0,
                              red_s=29996.0, offset_s=-20018.0)
    with pytest.raises(EcotaiError, match=r"signals\[0\] \(offset_s\) shows the route no green during "
                                          r"the trips \(0 to \d+ s") as e:
        check_scenario(dataclasses.replace(sc, signals=(sig,), max_trip_s=1800.0), FAST)
    assert "crossing margins" not in str(e.value)
