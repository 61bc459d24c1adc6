"""A standing lead's release from a stop line (ecotai.control.release) and its use in the forecast."""

import dataclasses
import math

import numpy as np
import pytest

from ecotai.control.forecast import Forecaster
from ecotai.control.release import LeadRelease, ReleaseSettings
from ecotai.controllers.base import LeadObs, Observation, SignalObs

LIMIT = 13.0


def release(**kw) -> LeadRelease:
    return LeadRelease(ReleaseSettings(**kw), stop_signs_m=(600.0,), speed_limit_at=lambda x: LIMIT,
                       d0_m=5.0, comfort_decel_mps2=2.0, control_period_s=1.0, ego_standing_mps=0.3)


def red_until(t_green: float, line_m: float = 300.0) -> SignalObs:
    return SignalObs(id="s", position_m=line_m, state="R", time_to_switch_s=t_green,
                     green_windows=((t_green, t_green + 30.0),))


def obs(t=10.0, x=100.0, v=12.0, gap=193.0, v_lead=0.0, signals=()):
    return Observation(time_s=t, position_m=x, speed_mps=v, accel_mps2=0.0, soc=0.55,
                       lead=LeadObs(gap_m=gap, speed_mps=v_lead, accel_mps2=0.0, position_m=x + gap,
                                    vehicle_id="lead"),
                       signals=signals, next_stop_sign_m=600.0, speed_limit_mps=LIMIT, grade=0.0)


def test_the_release_at_a_signal_is_the_green_onset_plus_the_start_up_of_the_cars_ahead():
    r = release(signal_startup_s=2.0, queue_headway_s=1.5, car_spacing_m=7.5, max_cars_ahead=2)
    sig = (red_until(25.0),)
    assert r.release_time_s(10.0, 293.0, sig) == pytest.approx(27.0)  # head of the queue
    assert r.release_time_s(10.0, 286.0, sig) == pytest.approx(28.5)  # one car ahead
    assert r.release_time_s(10.0, 270.0, sig) is None  # three cars ahead: too uncertain
    assert r.release_time_s(10.0, 298.0, sig) is None  # its front is past the line
    assert r.release_time_s(10.0, 250.0, sig) is None  # not queued at the line
    green_long_ago = (SignalObs(id="s", position_m=300.0, state="G", time_to_switch_s=20.0,
                                green_windows=((0.0, 30.0),)),)
    assert r.release_time_s(10.0, 293.0, green_long_ago) is None  # released, yet standing
    assert r.release_time_s(10.0, 293.0, ()) is None  # no SPaT, no stop sign


def test_the_release_at_a_stop_sign_is_its_wait_per_car_from_now():
    r = release(stop_sign_wait_s=2.0)
    assert r.release_time_s(50.0, 593.0, ()) == pytest.approx(52.0)
    assert r.release_time_s(50.0, 586.0, ()) == pytest.approx(54.0)


def test_the_release_is_used_only_far_enough_ahead_to_stop_comfortably_if_it_fails():
    r = release(arrival_slack_s=5.0)
    assert r.usable(10.0, 12.0, room_m=120.0, ego_speed_mps=12.0)  # arrives at 20 >= 12 + 5
    assert not r.usable(10.0, 12.0, room_m=70.0, ego_speed_mps=12.0)  # arrives at 15.8 < 17
    assert not r.usable(10.0, 12.0, room_m=120.0, ego_speed_mps=0.1)  # a standing ego waits
    # the slack holds, but 1 s of driving plus a 2 m/s^2 stop from 20 m/s needs 120 m
    assert not r.usable(0.0, 0.5, room_m=115.0, ego_speed_mps=20.0)
    assert not r.usable(10.0, 12.0, room_m=-1.0, ego_speed_mps=12.0)


def test_a_standing_lead_far_ahead_is_forecast_to_move_off_at_its_release():
    r = release(stop_sign_wait_s=2.0, launch_accel_mps2=1.0)
    pred, rel = r.predict(obs(gap=493.0, x=100.0), np.zeros(100), 0.1, standing_mps=0.5)
    assert rel == pytest.approx(12.0)
    t = 0.1 * np.arange(1, len(pred) + 1)
    assert np.all(pred[t <= 2.0 + 1e-9] == 0.0)
    assert pred[np.searchsorted(t, 7.0 - 1e-9)] == pytest.approx(5.0)  # 1 m/s^2 for 5 s
    assert pred[-1] == pytest.approx(LIMIT) and len(pred) > 100  # long enough to reach the limit
    assert r.predict(obs(x=560.0, gap=33.0), np.zeros(100), 0.1, 0.5) is None  # too close
    off = LeadRelease(ReleaseSettings(enabled=False), (600.0,), lambda x: LIMIT, 5.0, 2.0, 1.0, 0.3)
    assert off.predict(obs(gap=393.0), np.zeros(100), 0.1, 0.5) is None


def test_a_lead_forecast_to_stop_at_a_red_is_forecast_to_move_off_after_the_green_onset():
    """The predictor has the lead stop 5 s from now; it then stands at the red line's queue head
    until 2 s after the onset and accelerates; before the stop the prediction is kept."""
    r = release(signal_startup_s=2.0, launch_accel_mps2=1.0)
    n = 100
    pred = np.concatenate([np.linspace(9.0, 0.0, 50), np.zeros(n - 50)])  # to a stop in 5 s
    stop_dist = 0.1 * float(np.sum(0.5 * (np.concatenate([[10.0], pred[:49]]) + pred[:50])))
    lead_rear = 300.0 - 7.0 - stop_dist
    o = obs(t=10.0, x=lead_rear - 150.0, v=5.0, gap=150.0, v_lead=10.0, signals=(red_until(30.0),))
    out, rel = r.predict(o, pred, 0.1, standing_mps=0.5)
    assert rel == pytest.approx(32.0)
    i_stop = int(np.nonzero(pred < 0.5)[0][0]) + 1  # the first sample below standing speed, kept
    assert np.array_equal(out[:i_stop], pred[:i_stop])
    t = 0.1 * np.arange(1, len(out) + 1)
    assert np.all(out[i_stop:][t[i_stop:] <= 22.0] == 0.0) and out[-1] == pytest.approx(LIMIT)
    # without the SPaT the stop's end is unknown: the prediction stands
    assert r.predict(dataclasses.replace(o, signals=()), pred, 0.1, 0.5) is None


def test_the_forecaster_gives_the_release_forecast_to_a_lead_standing_at_a_line():
    class _Creeping:
        def predict(self, history):
            return np.ones(100)

    def forecast(x_ego, release_on=True):
        f = Forecaster(_Creeping(), 50, 100, standing_mps=0.5, route_signals_m=(), v2i_range_m=300.0,
                       release=release(enabled=release_on))
        o = obs(x=x_ego, gap=593.0 - x_ego)
        for k in range(60):
            f.observe(dataclasses.replace(o, time_s=0.1 * k))
        return f.forecast(dataclasses.replace(o, time_s=6.0))

    far = forecast(300.0)
    assert far.release_s == pytest.approx(8.0) and far.pred_speed_mps[-1] == pytest.approx(LIMIT)
    near = forecast(560.0)
    assert near.release_s is None and np.all(near.pred_speed_mps == 0.0)
    off = forecast(300.0, release_on=False)
    assert off.release_s is None and np.all(off.pred_speed_mps == 0.0)


def test_a_lead_moving_off_a_line_that_released_it_is_forecast_to_reach_the_limit():
    """It stood at a stop sign's line 3 s ago: the predictor's start-up plateau (2 m/s, held
    beyond Tp) is raised to 1 m/s^2 up to the limit; not when it stood elsewhere, never stood,
    or when the ego could not stop behind it should it stop again."""
    r = release(launch_accel_mps2=1.0)
    v_hist = np.concatenate([np.zeros(20), np.linspace(0.0, 3.0, 31)[1:]])  # stood, then 1 m/s^2
    hist = np.stack([v_hist, np.zeros_like(v_hist), np.full_like(v_hist, 500.0)], axis=1)
    moved = 0.1 * float(np.sum(0.5 * (v_hist[1:] + v_hist[:-1])))
    rear = 593.0 + moved  # stood with its rear 7 m before the line at 600
    o = obs(x=rear - 40.0, v=5.0, gap=40.0, v_lead=3.0)
    plateau = np.full(100, 2.0)
    out = r.launch(o, hist, plateau, 0.1, standing_mps=0.5)
    assert out[0] == pytest.approx(3.1) and out[49] == pytest.approx(8.0)
    assert out[-1] == pytest.approx(LIMIT) and len(out) > 100
    assert np.all(out[:100] >= plateau)
    moved_on = np.stack([np.full(50, 3.0), np.zeros(50), np.full(50, 500.0)], axis=1)
    assert r.launch(o, moved_on, plateau, 0.1, 0.5) is None  # never stood in its history
    elsewhere = obs(x=393.0 + moved - 40.0, v=5.0, gap=40.0, v_lead=3.0)
    assert r.launch(elsewhere, hist, plateau, 0.1, 0.5) is None  # stood 207 m before the line
    # 12 m behind at 8 m/s: 1 s of driving and a 2 m/s^2 stop need 24 m > 12 - d0
    assert r.launch(obs(x=rear - 12.0, v=8.0, gap=12.0, v_lead=3.0), hist, plateau, 0.1, 0.5) is None


def test_closed_loop_behind_a_lead_through_stop_signs_uses_the_release_and_stays_safe(monkeypatch):
    """SUMO-free loop (tests/eco_loop.py): the lead stands 2 s at each stop sign ahead of the ego.
    The release forecasts are used on the way, and the trip stays safe and arrives."""
    from eco_loop import run_loop

    from ecotai.control.forecast import Forecaster
    from ecotai.controllers.eco import EcoController, EcoSettings
    from ecotai.problem import ProblemSettings
    from ecotai.scenario import Scenario, Segment, StopSign
    from ecotai.vehicle.params import load_vehicle

    vehicle = load_vehicle()
    sc = Scenario(name="stops", length_m=900.0, segments=(Segment(0.0, 900.0, 13.4, 0.0),),
                  signals=(), stop_signs=(StopSign(id="a", position_m=300.0), StopSign(id="b", position_m=600.0)),
                  departures_s=(0.0,))
    fast = EcoSettings(problem=ProblemSettings(dv_mps=1.0, ns=5, nu=3, soc_halfspan=0.05, gamma=0.6, sail=True))
    used = []
    orig = Forecaster.forecast

    def spy(self, obs):
        f = orig(self, obs)
        used.append(f is not None and f.release_s is not None)
        return f

    monkeypatch.setattr(Forecaster, "forecast", spy)
    c = EcoController(predictor="cv", settings=fast, vehicle=vehicle, solve_period_s=1.0)
    r = run_loop(sc, c, vehicle, lead=True, lead_start_m=120.0, call_period_s=0.1, t_end_s=300.0,
                 lead_stop_dwell_s=2.0)
    assert math.isfinite(r.travel_time_s), "the ego did not arrive"
    assert r.red_violations == 0 and r.stop_violations == 0
    gaps = np.asarray(r.gap)[np.asarray(r.ego_v) > 1.0]
    assert gaps.min() >= fast.gap.d0_m - 0.5
    assert sum(used) >= 3  # on several steps, not one lucky one
