"""What ``ecotai review`` shows: summaries, solver-time statistics and figures of recordings.

``review_summary(data)`` is the stored ``run/summary`` plus ``recording`` (the file's
path), i.e. the dict ``ecotai simulate --json --record FILE`` printed. A run that crashed has no stored summary:
a partial one is derived from what was logged up to the crash, with
``complete: False`` and ``ended_at_s``; counts that only the simulation knows
(collisions, violations) are None there.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ecotai.figures import LeadTrace, RunTrace, SignalPhases, red_intervals
from ecotai.record.reader import RecordingData, Series

#: Summary keys shown first, in this order (others follow alphabetically).
MAIN_KEYS = (
    "scenario", "controller", "predictor", "departure", "fuel_g", "travel_time_s", "distance_m",
    "min_gap_m", "min_time_headway_s", "collisions", "red_light_violations", "stop_sign_violations",
    "fallbacks", "soc_start", "soc_end",
)
_SETTING_KEYS = ("scenario", "controller", "predictor", "departure")


def _last(s: Series | None) -> float | None:
    return float(s.values[-1]) if s is not None and len(s) else None


def _first(s: Series | None) -> float | None:
    return float(s.values[0]) if s is not None and len(s) else None


def solver_stats(data: RecordingData) -> dict[str, float] | None:
    """Statistics of ``solver/solve_ms`` [ms]: n, mean, median, p95, max (None if not logged)."""
    s = data.get("solver/solve_ms")
    if s is None or not len(s):
        return None
    v = s.values[np.isfinite(s.values)]
    if not v.size:
        return None
    return {"n": int(v.size), "mean_ms": float(v.mean()), "median_ms": float(np.median(v)),
            "p95_ms": float(np.percentile(v, 95)), "max_ms": float(v.max())}


def partial_summary(data: RecordingData) -> dict[str, Any]:
    """A summary derived from the logged series of a run that did not finish."""
    settings = data.settings or {}
    out: dict[str, Any] = {k: settings.get(k) for k in _SETTING_KEYS}
    pos = data.get("ego/position_m")
    speed = data.get("ego/speed_mps")
    gap = data.get("gap/gap_m")
    times = [s.time_s for s in data.series.values() if len(s)]
    t0 = min(float(t[0]) for t in times) if times else 0.0
    t1 = max(float(t[-1]) for t in times) if times else 0.0
    fuel = _last(data.get("ego/fuel_g"))
    out["fuel_g"] = fuel
    out["travel_time_s"] = t1 - t0 if times else None
    out["distance_m"] = (_last(pos) - _first(pos)) if pos is not None and len(pos) else None
    out["min_gap_m"] = float(np.nanmin(gap.values)) if gap is not None and len(gap) else None
    out["min_time_headway_s"] = _min_headway(gap, speed)
    out["collisions"] = None
    out["red_light_violations"] = None
    out["stop_sign_violations"] = None
    out["fallbacks"] = sum(1 for e in data.events if "fallback" in e.text.lower())
    out["soc_start"] = _first(data.get("ego/soc"))
    out["soc_end"] = _last(data.get("ego/soc"))
    out["complete"] = False
    out["ended_at_s"] = t1
    return out


def _min_headway(gap: Series | None, speed: Series | None) -> float | None:
    if gap is None or speed is None or not len(gap) or not len(speed):
        return None
    v = np.interp(gap.time_s, speed.time_s, speed.values)
    ok = v > 0.5
    if not ok.any():
        return None
    return float(np.nanmin(gap.values[ok] / v[ok]))


def review_summary(data: RecordingData) -> dict[str, Any]:
    """The run's summary: the stored one, else :func:`partial_summary`; plus ``recording``.

    ``ecotai simulate --json`` adds ``"recording": PATH`` to the summary it prints
    (the run's summary stored in the file does not have it): the review adds the
    path of the file it read, so both print the same keys.
    """
    out = dict(data.summary) if data.summary is not None else partial_summary(data)
    out.setdefault("recording", str(data.path))
    return out


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        if v == int(v) and abs(v) < 1e9:
            return f"{v:.1f}"
        return f"{v:.4g}" if abs(v) < 1e-2 or abs(v) >= 1e5 else f"{v:.3f}".rstrip("0").rstrip(".")
    if isinstance(v, (list, dict)):
        text = str(v)
        return text if len(text) <= 40 else text[:37] + "..."
    return str(v)


def summary_rows(summaries: Sequence[dict[str, Any]]) -> list[str]:
    """The keys to show, main keys first, then every other key in any summary."""
    keys = [k for k in MAIN_KEYS if any(k in s for s in summaries)]
    rest = sorted({k for s in summaries for k in s} - set(keys))
    return keys + rest


def format_table(names: Sequence[str], summaries: Sequence[dict[str, Any]],
                 stats: Sequence[dict[str, float] | None]) -> str:
    """Summaries side by side: one row per key, one column per recording."""
    rows = [("", list(names))]
    for key in summary_rows(summaries):
        rows.append((key, [_fmt(s.get(key)) for s in summaries]))
    for stat in ("mean_ms", "median_ms", "p95_ms", "max_ms"):
        if any(st for st in stats):
            rows.append((f"solve {stat}", [_fmt(st.get(stat)) if st else "-" for st in stats]))
    w0 = max(len(r[0]) for r in rows)
    widths = [max(len(r[1][j]) for r in rows) for j in range(len(names))]
    lines = []
    for key, cells in rows:
        lines.append("  ".join([key.ljust(w0)] + [c.rjust(w) for c, w in zip(cells, widths, strict=True)]))
    return "\n".join(lines)


def run_label(data: RecordingData) -> str:
    """A legend label: ``controller + predictor`` from the settings, else the file stem."""
    s = data.summary or data.settings or {}
    parts = [str(s[k]) for k in ("controller", "predictor") if s.get(k)]
    return " + ".join(parts) if parts else data.path.stem


def traces(data: RecordingData) -> tuple[RunTrace, LeadTrace | None, list[SignalPhases]]:
    """The ego run, the lead and the signals' red phases as figure inputs."""
    speed = data.get("ego/speed_mps")
    if speed is None or not len(speed):
        from ecotai.errors import EcotaiError

        raise EcotaiError(f"{data.path}: no ego speed series (ego/speed_mps) to plot")
    t = speed.time_s

    def on_t(entity: str) -> np.ndarray | None:
        s = data.get(entity)
        if s is None or not len(s):
            return None
        # samples may be missing (no lead in range): NaN there, not interpolated
        out = np.full(t.shape, np.nan)
        idx = np.searchsorted(t, s.time_s)
        ok = (idx < t.size) & np.isclose(t[np.minimum(idx, t.size - 1)], s.time_s, atol=1e-6)
        out[idx[ok]] = s.values[ok]
        return out

    run = RunTrace(label=run_label(data), time_s=t, speed_mps=speed.values,
                   position_m=on_t("ego/position_m"), gap_m=on_t("gap/gap_m"), d_safe_m=on_t("gap/d_safe_m"))
    lead = None
    lv, lp = on_t("lead/speed_mps"), on_t("lead/position_m")
    if lv is not None or lp is not None:
        lead = LeadTrace(time_s=t, speed_mps=lv, position_m=lp)
    positions = {}
    for item in data.static.get("run/signals") or []:
        if isinstance(item, dict) and "id" in item and item.get("position_m") is not None:
            positions[str(item["id"])] = float(item["position_m"])
    signals = []
    for entity, s in sorted(data.series.items()):
        if entity.startswith("signals/") and entity.endswith("/state"):
            sid = entity[len("signals/"):-len("/state")]
            red = data.get(f"signals/{sid}/red_m")
            pos = positions.get(sid, _first(red))
            if pos is not None:
                signals.append(SignalPhases(sid, pos, red_intervals(s.time_s, s.values == 2.0)))
    return run, lead, signals


def stop_sign_positions(data: RecordingData) -> list[float]:
    """Route positions of the stop signs in ``run/settings["stop_signs"]`` [m]."""
    out = []
    for item in (data.settings or {}).get("stop_signs") or []:
        pos = item.get("position_m") if isinstance(item, dict) else item
        if isinstance(pos, (int, float)):
            out.append(float(pos))
    return out
