"""Crossing in the first seconds of a yellow (``PlannerSettings.yellow_entry_s``): the windows
the plan may cross in, and a plan that takes a green's yellow only as far as the setting says."""

from __future__ import annotations

import dataclasses

import pytest
from planner_setup import MS, PS, crossing_time, dp, with_settings

from ecotai.config import load_dataclass
from ecotai.control.forecast import SignalInfo
from ecotai.control.plan import PlanMode
from ecotai.control.planner_settings import PlannerSettings
from ecotai.control.windows import SignalWindows
from ecotai.errors import ConfigError


def _windows(mpc, entry_s: float) -> SignalWindows:
    return SignalWindows(mpc.lt.route_grid, mpc.lt.grids.dv, PS, dataclasses.replace(MS, yellow_entry_s=entry_s))


def test_a_green_followed_by_its_yellow_ends_later_by_the_entry_never_past_the_yellow(mpc):
    sig = SignalInfo(300.0, ((0.0, 30.0), (90.0, 120.0)), ((0.0, 34.0), (90.0, 124.0)))
    assert _windows(mpc, 2.0).into_yellow(sig).green_windows == ((0.0, 32.0), (90.0, 122.0))
    assert _windows(mpc, 6.0).into_yellow(sig).green_windows == ((0.0, 34.0), (90.0, 124.0))
    assert _windows(mpc, 0.0).into_yellow(sig) == sig
    # without the yellow reported (no legal windows) nothing is extended
    bare = SignalInfo(300.0, ((0.0, 30.0),))
    assert _windows(mpc, 2.0).into_yellow(bare) == bare
    # a green whose end no legal window continues (a yellow-less program) keeps its end
    odd = SignalInfo(300.0, ((0.0, 30.0),), ((40.0, 60.0),))
    assert _windows(mpc, 2.0).into_yellow(odd).green_windows == ((0.0, 30.0),)


def _planner(mpc, entry_s: float):
    return with_settings(mpc, yellow_entry_s=entry_s)


@pytest.mark.parametrize("entry_s", [1.0, 2.0])
def test_a_green_made_only_on_the_yellow_is_crossed_within_the_entry(mpc, entry_s):
    """At 14 m/s (the limit) 118 m from the line, 8 s of green and a 4 s yellow left: the line
    is 8.4 s away, so the plan crosses on the yellow with the entry, and waits for the next
    green without it (it can stop comfortably: not the dilemma zone)."""
    now, x0, v0 = 50.0, 300.0 - PS.stop_setback_m - 118.0, 14.0
    green = ((now - 20.0, now + 8.0), (now + 70.0, now + 100.0))
    legal = ((now - 20.0, now + 12.0), (now + 70.0, now + 104.0))
    sig = SignalInfo(300.0, green, legal)
    line = 300.0 - PS.stop_setback_m
    plan = dp(_planner(mpc, entry_s).plan(now, x0, v0, 0.55, [sig], None))
    t, _ = crossing_time(plan, line)
    assert now + 8.0 < t <= now + 8.0 + entry_s - MS.green_end_margin_s + 1e-9
    plain = dp(_planner(mpc, 0.0).plan(now, x0, v0, 0.55, [sig], None))
    t0, _ = crossing_time(plain, line)
    assert t0 >= now + 70.0


def test_an_entry_too_short_for_the_line_waits_for_the_next_green(mpc):
    """The same approach with the line 9.1 s away: 1 s of yellow does not reach it."""
    now, x0, v0 = 50.0, 300.0 - PS.stop_setback_m - 127.0, 14.0
    sig = SignalInfo(300.0, ((now - 20.0, now + 8.0), (now + 70.0, now + 100.0)),
                     ((now - 20.0, now + 12.0), (now + 70.0, now + 104.0)))
    res = _planner(mpc, 1.0).plan(now, x0, v0, 0.55, [sig], None)
    assert res.mode is PlanMode.DP
    t, _ = crossing_time(res.trajectory, 300.0 - PS.stop_setback_m)
    assert t >= now + 70.0
    # 2 s of yellow do reach it
    t2, _ = crossing_time(dp(_planner(mpc, 2.0).plan(now, x0, v0, 0.55, [sig], None)), 300.0 - PS.stop_setback_m)
    assert now + 8.0 < t2 <= now + 9.5 + 1e-9


def test_a_bad_entry_is_named():
    with pytest.raises(ConfigError, match="yellow_entry_s"):
        load_dataclass(PlannerSettings, {"yellow_entry_s": -1.0}, source="t.toml")


def test_a_committed_crossing_keeps_its_margin_only_within_the_yellow(mpc):
    """A plan committed to a crossing gets the end margin back, but never past the yellow's end:
    with a 2 s yellow the 2 s entry already reaches it, and the release adds nothing."""
    w = _windows(mpc, 2.0)
    short = SignalInfo(300.0, ((0.0, 30.0),), ((0.0, 32.0),))
    got = w.committed(w.into_yellow(short), 0.0, 10.0, 20.0, planned_cross_s=31.9)
    assert got.green_windows == ((0.0, 32.0),)
    usual = SignalInfo(300.0, ((0.0, 30.0),), ((0.0, 34.0),))
    got = w.committed(w.into_yellow(usual), 0.0, 10.0, 20.0, planned_cross_s=31.9)
    assert got.green_windows == ((0.0, 32.0 + MS.green_end_margin_s),)
    # without a reported yellow the whole margin is released, as before the yellow entry
    bare = SignalInfo(300.0, ((0.0, 30.0),))
    assert w.committed(bare, 0.0, 10.0, 20.0, planned_cross_s=29.8).green_windows == ((0.0, 30.5),)


def test_a_slow_roll_onto_the_set_back_line_at_the_yellows_end_stops(mpc):
    """A 3 s yellow ending in 1.1 s; the ego rolls at 1.25 m/s 0.03 m past the set-back line
    (2 m before the stop line). It cannot stop at the set-back line (the dilemma rule's
    test), but the legal window holds at the stop line, which it would reach 1.6 s later, in
    the red: the legal window is not taken, and the plan is a stop short of the stop line (it
    took the window and crossed 0.1 s into the red). At 14.8 m/s, 30 m out, the window ends
    only the 0.14 s the set-back takes earlier."""
    w = _windows(mpc, 2.0)
    now, setback = 100.0, PS.stop_setback_m
    sig = SignalInfo(300.0, ((now - 20.0, now - 1.9), (now + 60.0, now + 90.0)),
                     ((now - 20.0, now + 1.1), (now + 60.0, now + 94.0)))
    x = 300.0 - setback + 0.03
    entry = w.into_yellow(sig)
    assert entry.green_windows[0] == (now - 20.0, pytest.approx(now + 0.1))
    assert w.committed(entry, x, 1.25, now).green_windows == entry.green_windows
    fast = w.committed(entry, 300.0 - setback - 30.0, 14.8, now).green_windows
    assert fast[0] == (now - 20.0, pytest.approx(now + 1.1 - setback / 14.8))
    res = mpc.plan(now, x, 1.25, 0.55, [sig], None)
    assert res.mode is PlanMode.KINEMATIC_STOP, (res.mode, res.reason)
    assert res.trajectory.position_m[-1] < 300.0 and res.trajectory.speed_mps[-1] == 0.0
