"""Paper-style figures from plain arrays (ecotai.figures)."""

from __future__ import annotations

import numpy as np
import pytest

from ecotai.errors import EcotaiError
from ecotai.figures import (
    LeadTrace,
    RunTrace,
    SignalPhases,
    red_intervals,
    run_figure,
    save_figure,
    speed_gap_figure,
    speed_timespace_figure,
)


def test_red_intervals_from_samples():
    t = np.arange(0.0, 10.0, 0.5)
    red = (t >= 2.0) & (t < 4.0) | (t >= 9.0)
    assert red_intervals(t, red) == [(2.0, 4.0), (9.0, 10.0)]
    codes = np.where(red, 2.0, 0.0)
    assert red_intervals(t, codes) == [(2.0, 4.0), (9.0, 10.0)]
    assert red_intervals(t, np.zeros(t.size, bool)) == []


def _runs():
    t = np.linspace(0.0, 60.0, 601)
    mpc = RunTrace("mpc", t, np.full(t.size, 12.0), 12.0 * t, gap_m=20.0 + 0.1 * t, d_safe_m=np.full(t.size, 9.0))
    base = RunTrace("baseline", t, np.full(t.size, 11.0), 11.0 * t, gap_m=15.0 + 0 * t)
    lead = LeadTrace(t, np.full(t.size, 12.5), 25.0 + 12.5 * t)
    sigs = [SignalPhases("J1", 300.0, [(10.0, 30.0)]), SignalPhases("J2", 600.0, [(0.0, 5.0), (45.0, 60.0)])]
    return [mpc, base], lead, sigs


def test_speed_timespace_figure_draws_runs_lead_and_red_bars(tmp_path):
    runs, lead, sigs = _runs()
    fig = speed_timespace_figure(runs, lead=lead, signals=sigs, stop_signs_m=[450.0], title="t")
    ax_speed, ax_ts = fig.axes
    assert len(ax_speed.lines) == 3  # two runs and the lead
    red = [ln for ln in ax_ts.lines if ln.get_linewidth() == 4.0]
    assert len(red) == 3
    assert list(red[0].get_xdata()) == [10.0, 30.0] and list(red[0].get_ydata()) == [300.0, 300.0]
    out = save_figure(fig, tmp_path / "ts.png")
    assert out.read_bytes()[:4] == b"\x89PNG"


def test_speed_gap_and_run_figures(tmp_path):
    runs, lead, sigs = _runs()
    fig = speed_gap_figure(runs[0], lead=lead)
    assert len(fig.axes) == 2 and len(fig.axes[1].lines) == 2  # gap and d_safe
    fig = run_figure(runs, lead=lead, signals=sigs)
    assert len(fig.axes) == 3
    save_figure(fig, tmp_path / "run.pdf")
    assert (tmp_path / "run.pdf").read_bytes()[:4] == b"%PDF"
    with pytest.raises(EcotaiError, match="format"):
        save_figure(fig, tmp_path / "run.txt")
    with pytest.raises(EcotaiError, match="no run"):
        speed_gap_figure([])


def test_run_figure_without_positions_or_gaps_is_speed_only():
    t = np.linspace(0.0, 10.0, 11)
    fig = run_figure(RunTrace("udds", t, np.ones(11)))
    assert len(fig.axes) == 1 and fig.axes[0].get_xlabel() == "time [s]"
