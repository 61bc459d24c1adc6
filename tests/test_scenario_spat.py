"""Fixed-time SPaT: state, time to switch and green windows agree with each other."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ecotai.scenario import Signal
from ecotai.spat import cycle_position, green_windows, signal_state, time_to_switch

SIG = Signal(id="s", position_m=100.0, cycle_s=90.0, green_s=40.0, yellow_s=4.0, offset_s=12.0)


def test_states_at_phase_edges():
    assert SIG.red_s == pytest.approx(46.0)
    assert signal_state(SIG, 11.9) == "R"
    assert signal_state(SIG, 12.0) == "G"
    assert signal_state(SIG, 51.9) == "G"
    assert signal_state(SIG, 52.0) == "Y"
    assert signal_state(SIG, 56.0) == "R"
    assert signal_state(SIG, 102.0) == "G"
    assert time_to_switch(SIG, 12.0) == pytest.approx(40.0)
    assert time_to_switch(SIG, 0.0) == pytest.approx(12.0)


def test_green_windows_clipped_and_spaced():
    w = green_windows(SIG, 0.0, 300.0)
    assert w == [pytest.approx((12.0, 52.0)), pytest.approx((102.0, 142.0)),
                 pytest.approx((192.0, 232.0)), pytest.approx((282.0, 300.0))]
    w = green_windows(SIG, 30.0, 120.0)
    assert w[0] == pytest.approx((30.0, 52.0))
    assert green_windows(SIG, 60.0, 60.0) == []
    wy = green_windows(SIG, 0.0, 100.0, include_yellow=True)
    assert wy[0] == pytest.approx((12.0, 56.0))


@settings(max_examples=200, deadline=None)
@given(t=st.floats(min_value=-500.0, max_value=5000.0), off=st.floats(min_value=0.0, max_value=200.0))
def test_state_matches_windows(t, off):
    sig = Signal(id="s", position_m=1.0, cycle_s=80.0, green_s=35.0, yellow_s=3.0, offset_s=round(off, 1))
    c = cycle_position(sig, t)
    assert 0.0 <= c < sig.cycle_s
    # boundaries within 1e-9 s count as reached (float noise), as in ecotai.spat
    in_window = any(a - 1e-9 <= t < b - 1e-9 for a, b in green_windows(sig, t - 1.0, t + 200.0))
    assert in_window == (signal_state(sig, t) == "G")
    dt = time_to_switch(sig, t)
    assert 0.0 < dt <= max(sig.green_s, sig.yellow_s, sig.red_s) + 1e-6
    assert signal_state(sig, t + dt + 1e-3) != signal_state(sig, t + dt - 1e-3) or dt < 2e-3
