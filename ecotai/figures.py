"""Paper-style figures of a run (or several runs) from plain arrays.

Two figures, as in eco-driving papers:

- :func:`speed_timespace_figure`: speed over time above the time-space diagram
  (route position over time) with each signal's red phases as bars at its position;
- :func:`speed_gap_figure`: ego and lead speed above the relative distance to the
  lead (gap) with the safe-gap bound.

:func:`run_figure` stacks the three panels (speed, time-space, gap) in one figure
(what ``ecotai review --plot`` draws). The ``plot_*`` functions draw one panel
on a given matplotlib ``Axes`` so callers (``ecotai compare``) can compose
their own layouts. Inputs are :class:`RunTrace` / :class:`LeadTrace` /
:class:`SignalPhases` holding NumPy arrays in SI units; the axes show speeds
in m/s, positions in m, times in s. Uses ``matplotlib.figure.Figure``
directly (no pyplot, no GUI backend): save with ``fig.savefig(path)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ecotai.errors import EcotaiError

LEAD_COLOR = "#7f7f7f"
RED_COLOR = "#d62728"
RUN_COLORS = ("#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf")


@dataclass(frozen=True)
class RunTrace:
    """One ego run: arrays sampled at ``time_s``; optional arrays may be None."""

    label: str
    """Legend label (e.g. ``"eco-MPC + GRU-ED"``)."""
    time_s: np.ndarray
    """Simulated time [s]."""
    speed_mps: np.ndarray
    """Ego speed [m/s]."""
    position_m: np.ndarray | None = None
    """Ego route position [m] (time-space panel)."""
    gap_m: np.ndarray | None = None
    """Gap to the lead, ego front to lead rear [m] (NaN where no lead)."""
    d_safe_m: np.ndarray | None = None
    """Safe-gap bound [m] (drawn dashed in the gap panel)."""


@dataclass(frozen=True)
class LeadTrace:
    """The lead car's trajectory."""

    time_s: np.ndarray
    """Simulated time [s]."""
    speed_mps: np.ndarray | None = None
    """Lead speed [m/s]."""
    position_m: np.ndarray | None = None
    """Route position of the lead's rear bumper [m]."""
    label: str = "lead"
    """Legend label."""


@dataclass(frozen=True)
class SignalPhases:
    """A signal's red phases at its stop line."""

    id: str
    """Signal name."""
    position_m: float
    """Route position of the stop line [m]."""
    red_s: Sequence[tuple[float, float]] = field(default_factory=tuple)
    """Red intervals ``(start_s, end_s)`` in simulated time [s]."""


def red_intervals(time_s: np.ndarray, is_red: np.ndarray) -> list[tuple[float, float]]:
    """Red intervals from sampled states: each run of red samples, extended to the next sample.

    ``is_red`` is a boolean array (or signal-state codes, red = 2) aligned with
    ``time_s`` [s]; the last sample of a run lasts one median sample spacing.
    """
    t = np.asarray(time_s, dtype=np.float64)
    r = np.asarray(is_red)
    r = (r == 2) if r.dtype != bool else r
    if t.size == 0 or not r.any():
        return []
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    out = []
    edges = np.diff(np.concatenate([[0], r.astype(np.int8), [0]]))
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
        end = t[b] if b < t.size else t[b - 1] + dt
        out.append((float(t[a]), float(end)))
    return out


def _legend(ax: Axes, loc: str) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc=loc, fontsize=8)


def _as_runs(runs: RunTrace | Sequence[RunTrace]) -> list[RunTrace]:
    items = [runs] if isinstance(runs, RunTrace) else list(runs)
    if not items:
        raise EcotaiError("no run to plot")
    return items


def plot_speed(ax: Axes, runs: RunTrace | Sequence[RunTrace], *, lead: LeadTrace | None = None,
               speed_limit: tuple[np.ndarray, np.ndarray] | None = None) -> None:
    """Speed [m/s] over time [s]: each run, the lead (grey) and an optional limit ``(time_s, limit_mps)``."""
    for i, run in enumerate(_as_runs(runs)):
        ax.plot(run.time_s, run.speed_mps, color=RUN_COLORS[i % len(RUN_COLORS)], lw=1.4, label=run.label)
    if lead is not None and lead.speed_mps is not None:
        ax.plot(lead.time_s, lead.speed_mps, color=LEAD_COLOR, lw=1.0, ls="--", label=lead.label)
    if speed_limit is not None:
        ax.plot(speed_limit[0], speed_limit[1], color="k", lw=0.8, ls=":", label="speed limit")
    ax.set_ylabel("speed [m/s]")
    ax.set_ylim(bottom=0.0)
    ax.grid(True, alpha=0.3)
    _legend(ax, "best")


def plot_timespace(ax: Axes, runs: RunTrace | Sequence[RunTrace], *, lead: LeadTrace | None = None,
                   signals: Sequence[SignalPhases] = (), stop_signs_m: Sequence[float] = ()) -> None:
    """Time-space diagram: position [m] over time [s], red phases as bars at each signal."""
    t_max = 0.0
    for i, run in enumerate(_as_runs(runs)):
        if run.position_m is not None:
            ax.plot(run.time_s, run.position_m, color=RUN_COLORS[i % len(RUN_COLORS)], lw=1.4, label=run.label)
        if len(run.time_s):
            t_max = max(t_max, float(np.nanmax(run.time_s)))
    if lead is not None and lead.position_m is not None:
        ax.plot(lead.time_s, lead.position_m, color=LEAD_COLOR, lw=1.0, ls="--", label=lead.label)
    first = True
    for sig in signals:
        for a, b in sig.red_s:
            ax.plot([a, b], [sig.position_m, sig.position_m], color=RED_COLOR, lw=4.0, solid_capstyle="butt",
                    label="red phase" if first else None)
            first = False
        ax.annotate(sig.id, (0.0, sig.position_m), xytext=(2, 2), textcoords="offset points", fontsize=7)
    for pos in stop_signs_m:
        ax.axhline(pos, color="k", lw=0.8, ls=":")
    if t_max > 0:
        ax.set_xlim(0.0, t_max)
    ax.set_ylabel("position [m]")
    ax.grid(True, alpha=0.3)
    _legend(ax, "upper left")


def plot_gap(ax: Axes, runs: RunTrace | Sequence[RunTrace]) -> None:
    """Relative distance to the lead [m] over time [s]; the safe-gap bound dashed."""
    for i, run in enumerate(_as_runs(runs)):
        color = RUN_COLORS[i % len(RUN_COLORS)]
        if run.gap_m is not None:
            ax.plot(run.time_s, run.gap_m, color=color, lw=1.4, label=f"{run.label}: gap")
        if run.d_safe_m is not None:
            ax.plot(run.time_s, run.d_safe_m, color=color, lw=0.9, ls="--", label=f"{run.label}: d_safe")
    ax.set_ylabel("relative distance [m]")
    ax.set_ylim(bottom=0.0)
    ax.grid(True, alpha=0.3)
    _legend(ax, "best")


def speed_timespace_figure(runs: RunTrace | Sequence[RunTrace], *, lead: LeadTrace | None = None,
                           signals: Sequence[SignalPhases] = (), stop_signs_m: Sequence[float] = (),
                           title: str | None = None) -> Figure:
    """Speed (top) and time-space diagram with red phases (bottom), shared time axis."""
    fig = Figure(figsize=(8.0, 6.5), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True, height_ratios=[1, 1.4])
    plot_speed(ax1, runs, lead=lead)
    plot_timespace(ax2, runs, lead=lead, signals=signals, stop_signs_m=stop_signs_m)
    ax2.set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    return fig


def speed_gap_figure(runs: RunTrace | Sequence[RunTrace], *, lead: LeadTrace | None = None,
                     title: str | None = None) -> Figure:
    """Ego and lead speed (top) and relative distance with d_safe (bottom), shared time axis."""
    fig = Figure(figsize=(8.0, 5.5), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    plot_speed(ax1, runs, lead=lead)
    plot_gap(ax2, runs)
    ax2.set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    return fig


def run_figure(runs: RunTrace | Sequence[RunTrace], *, lead: LeadTrace | None = None,
               signals: Sequence[SignalPhases] = (), stop_signs_m: Sequence[float] = (),
               title: str | None = None) -> Figure:
    """Speed, time-space with red phases, and relative distance stacked (``ecotai review --plot``).

    The time-space panel is drawn when a run has positions, the gap panel when a
    run has gaps (a drive-cycle recording has neither: speed only).
    """
    items = _as_runs(runs)
    has_pos = any(r.position_m is not None for r in items)
    has_gap = any(r.gap_m is not None or r.d_safe_m is not None for r in items)
    ratios = [1.0] + ([1.4] if has_pos else []) + ([1.0] if has_gap else [])
    fig = Figure(figsize=(8.0, 3.0 + 2.0 * len(ratios)), layout="constrained")
    axes = fig.subplots(len(ratios), 1, sharex=True, height_ratios=ratios, squeeze=False)[:, 0]
    plot_speed(axes[0], items, lead=lead)
    i = 1
    if has_pos:
        plot_timespace(axes[i], items, lead=lead, signals=signals, stop_signs_m=stop_signs_m)
        i += 1
    if has_gap:
        plot_gap(axes[i], items)
    axes[-1].set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    return fig


def save_figure(fig: Figure, path: str | Path, dpi: int = 150) -> Path:
    """Write ``fig`` to ``path`` (format from the suffix: .png, .pdf, .svg); folders are created."""
    path = Path(path)
    if path.suffix.lower() not in (".png", ".pdf", ".svg", ".jpg", ".jpeg"):
        raise EcotaiError(f"{path}: unknown figure format (allowed: .png, .pdf, .svg, .jpg)")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=dpi)
    except OSError as exc:
        raise EcotaiError(f"{path}: cannot write the figure ({exc.strerror})") from None
    return path
