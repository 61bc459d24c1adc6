"""Fixed-time SPaT: state, time to switch and green windows agree with each other."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from ecotai import spat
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
@example(t=-1e-9, off=0.0)  # the modulo's rounding put this exactly-_EPS-early time in the red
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


def test_multi_phase_program_with_two_green_windows():
    """A network's own program: R 10, G 20, Y 3, R 17, G 15, Y 3, R 12 (cycle 80 s), offset 5 s."""
    from ecotai.scenario import Phase

    ph = tuple(Phase(d, c) for d, c in ((10, "R"), (20, "G"), (3, "Y"), (17, "R"), (15, "G"), (3, "Y"), (12, "R")))
    sig = Signal(id="m", position_m=50.0, offset_s=5.0, phases=ph)
    sig.check("test")
    assert sig.cycle_s == pytest.approx(80.0) and sig.green_s == pytest.approx(20.0) and sig.yellow_s == 3.0
    assert spat.signal_state(sig, 5.0) == "R" and spat.signal_state(sig, 15.0) == "G"
    assert spat.signal_state(sig, 35.0) == "Y" and spat.signal_state(sig, 56.0) == "G"
    assert spat.time_to_switch(sig, 15.0) == pytest.approx(20.0)
    # the last red runs into the next cycle's first red: one 22 s red
    assert spat.time_to_switch(sig, 73.0) == pytest.approx(22.0)
    flat = [x for w in spat.green_windows(sig, 0.0, 170.0) for x in w]
    assert flat == pytest.approx([15.0, 35.0, 55.0, 70.0, 95.0, 115.0, 135.0, 150.0])
    flat = [x for w in spat.green_windows(sig, 20.0, 60.0, include_yellow=True) for x in w]
    assert flat == pytest.approx([20.0, 38.0, 55.0, 60.0])
    # agrees with a step-by-step reading of the states
    for t in np.arange(0.0, 160.0, 0.1):
        inside = any(a <= t < b for a, b in spat.green_windows(sig, 0.0, 200.0))
        assert inside == (spat.signal_state(sig, t) == "G"), t


def test_phases_without_green_are_rejected():
    from ecotai.errors import ConfigError
    from ecotai.scenario import Phase

    sig = Signal(id="m", position_m=50.0, phases=(Phase(30.0, "R"), Phase(3.0, "Y")))
    with pytest.raises(ConfigError, match="no green"):
        sig.check("test.toml", "signals[0]")
