"""Issue 14's per-trip targets: one eco trip against the human driver of the same trip.

A trip meets every target when all of these hold (``NAMES``, in this order):

- ``safety``: no collision, red-light or stop-sign violation;
- ``gap``: its smallest gap to the lead while it moves (``min_gap_driving_m``; a row written
  before that key existed: ``min_gap_m``) is at least d0, the trip's own (``gap.d0_m`` in its
  ``settings_overrides``, else ``GapParams.d0_m``'s default); no lead: met. A car that
  crosses in front of the ego standing at a line is not a gap the ego kept
  (``ecotai.sim.ride_metrics``);
- ``fuel``: its SoC-corrected fuel is at least 5 % below the human driver's;
- ``time``: its travel time is at most 5 % above the human driver's;
- ``comfort``: ``comfort_exceed_s`` (time beyond the comfort bounds outside named
  emergencies) is 0;
- ``creep``: ``creep_time_s`` is at most 2 s (``ecotai.sim.ride_metrics``);
- ``solve``: the MPC's median solve (``mpc_solve_ms_median``) is within the trip's control
  period (``control_period_s``); a controller without an MPC meets it;
- ``completed``: it reached the end of the route.

"The human driver of the same trip" is the baseline trip with the same scenario,
departure, seed and driver model: the same lead, the same signals, the same traffic. The
solve target depends on the machine a study runs on as well as on the controller: a
study on a loaded machine measures that machine.

``compare --suite``, ``compare`` and ``study`` count with ``tally``; the README's "every
target" rows are these counts.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass

from ecotai.compare import change_pct, label
from ecotai.config import param
from ecotai.control.safety import GapParams

#: The targets in the order they are reported.
NAMES = ("safety", "gap", "fuel", "time", "comfort", "creep", "solve", "completed")


@dataclass(frozen=True)
class Targets:
    """The bounds of issue 14's targets."""

    fuel_change_pct: float = param(-5.0, "%", low=-100.0, high=100.0)
    """Largest SoC-corrected fuel change against the human driver [%] (−5: at least 5 % less)."""
    time_change_pct: float = param(5.0, "%", low=-100.0, high=1000.0)
    """Largest travel-time change against the human driver [%]."""
    comfort_exceed_s: float = param(0.0, "s", low=0.0, high=1e6)
    """Largest time beyond the comfort bounds outside named emergencies [s]."""
    creep_time_s: float = param(2.0, "s", low=0.0, high=1e6)
    """Largest creep time [s]."""
    solve_period_fraction: float = param(1.0, "-", low=0.01, high=100.0)
    """Largest MPC median solve time as a fraction of the trip's control period [-]: 1, the
    plan is ready before the next one is due."""
    min_gap_m: float | None = None
    """Smallest admissible gap to the lead [m]; None: each trip's own d0 (``d0_m``), the gap
    its controller was set to keep."""


def _default_period_s() -> float:
    """The scenario's default control period [s], for a row that does not name its own."""
    from ecotai.scenario import Scenario

    return next(f.default for f in dataclasses.fields(Scenario) if f.name == "control_period_s")


def d0_m(trip: dict) -> float:
    """The d0 a trip's controller kept [m]: ``gap.d0_m`` of its ``settings_overrides`` (a dict,
    or its JSON text in a CSV), else ``GapParams``' default."""
    ov = trip.get("settings_overrides")
    if isinstance(ov, str):
        try:
            ov = json.loads(ov) if ov.strip() else {}
        except ValueError:
            ov = {}
    d0 = _num(ov.get("gap.d0_m")) if isinstance(ov, dict) else None
    return GapParams().d0_m if d0 is None else d0


def _num(v) -> float | None:
    """``v`` as a finite float (CSV strings included); None when missing or not a number."""
    if v is None or v == "" or isinstance(v, bool):
        return None
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _ran(row: dict) -> bool:
    """The trip ran to a summary (``compare``: status ``arrived``/``timeout``; ``study``: ``ok``)."""
    return _num(row.get("fuel_soc_corrected_g")) is not None and _num(row.get("travel_time_s")) is not None


def _truthy(v) -> bool:
    return v is True or (isinstance(v, str) and v.strip().lower() == "true") or (
        isinstance(v, (int, float)) and not isinstance(v, bool) and v != 0)


def changes_pct(trip: dict, baseline: dict | None) -> tuple[float, float] | None:
    """(SoC-corrected fuel change, travel-time change) of ``trip`` against ``baseline`` [%]
    (``ecotai.compare.change_pct``: against the magnitude of a negative SoC-corrected fuel);
    None when either trip has no fuel and travel time to compare (an error, a refused
    scenario, a missing baseline)."""
    if baseline is None or not _ran(trip) or not _ran(baseline):
        return None
    fuel = change_pct(_num(trip["fuel_soc_corrected_g"]), _num(baseline["fuel_soc_corrected_g"]))
    time = change_pct(_num(trip["travel_time_s"]), _num(baseline["travel_time_s"]))
    return None if fuel is None or time is None else (fuel, time)


def missed(trip: dict, baseline: dict | None, targets: Targets | None = None) -> tuple[str, ...] | None:
    """The targets ``trip`` misses against ``baseline`` (``NAMES`` order; () = every target met);
    None when there is nothing to compare (``changes_pct``)."""
    tg = targets or Targets()
    ch = changes_pct(trip, baseline)
    if ch is None:
        return None
    fuel_pct, time_pct = ch
    viol = sum(_num(trip.get(k)) or 0.0 for k in ("collisions", "red_light_violations", "stop_sign_violations"))
    gap = _num(trip["min_gap_driving_m"] if "min_gap_driving_m" in trip else trip.get("min_gap_m"))
    min_gap = d0_m(trip) if tg.min_gap_m is None else tg.min_gap_m
    solve_ms, period_s = _num(trip.get("mpc_solve_ms_median")), _num(trip.get("control_period_s"))
    eps = 1e-9  # a change exactly at a bound (105 s against 100 s) meets it despite rounding
    ok = {
        "safety": viol == 0,
        "gap": gap is None or gap >= min_gap - eps,
        "fuel": fuel_pct <= tg.fuel_change_pct + eps,
        "time": time_pct <= tg.time_change_pct + eps,
        "comfort": (_num(trip.get("comfort_exceed_s")) or 0.0) <= tg.comfort_exceed_s,
        "creep": (_num(trip.get("creep_time_s")) or 0.0) <= tg.creep_time_s,
        "solve": solve_ms is None or solve_ms <= 1000.0 * tg.solve_period_fraction * (
            period_s if period_s is not None else _default_period_s()) + eps,
        "completed": _truthy(trip.get("completed")),
    }
    return tuple(n for n in NAMES if not ok[n])


def pair_key(row: dict) -> tuple:
    """The coordinates that pair a trip with its baseline: (scenario, departure, seed, driver)."""
    return (row.get("scenario"), row.get("departure"), row.get("seed"), row.get("driver"))


def run_label(row: dict) -> str:
    """``eco+gru`` style label of a row's controller and predictor (a CSV's empty predictor
    is none)."""
    return label(row["controller"], row.get("predictor") or None)


def _baselines(rows: Sequence[dict]) -> dict[tuple, dict]:
    return {pair_key(r): r for r in rows if r.get("controller") == "baseline"}


def with_misses(rows: Sequence[dict], targets: Targets | None = None) -> list[tuple[dict, tuple[str, ...] | None]]:
    """Every non-baseline row with its ``missed`` targets against the baseline row with the
    same scenario, departure, seed and driver (None without one), in the rows' order."""
    base = _baselines(rows)
    return [(r, missed(r, base.get(pair_key(r)), targets)) for r in rows if r.get("controller") != "baseline"]


def tally(rows: Sequence[dict], targets: Targets | None = None) -> dict[str, dict]:
    """Per run label (``eco+gru``): ``trips`` (rows of that run), ``met`` (trips meeting every
    target), ``compared`` (trips with a baseline to compare with), ``per_target`` (trips
    meeting each target), ``fuel_change_pct`` and ``time_change_pct`` (the means of the
    compared trips' SoC-corrected fuel and travel-time changes [%]; None without one) and
    ``missed`` (one ``{"scenario", "departure", "seed", "driver", "targets"}`` per trip that
    misses one, ``targets`` None when it could not be compared)."""
    out: dict[str, dict] = {}
    base = _baselines(rows)
    changes: dict[str, list[tuple[float, float]]] = {}
    for r, miss in with_misses(rows, targets):
        run = run_label(r)
        t = out.setdefault(run, {"trips": 0, "met": 0, "compared": 0, "per_target": dict.fromkeys(NAMES, 0),
                                 "fuel_change_pct": None, "time_change_pct": None, "missed": []})
        t["trips"] += 1
        if miss is not None:
            t["compared"] += 1
            for n in NAMES:
                t["per_target"][n] += n not in miss
            changes.setdefault(run, []).append(changes_pct(r, base[pair_key(r)]))
        if miss == ():
            t["met"] += 1
        else:
            t["missed"].append({"scenario": r.get("scenario"), "departure": r.get("departure"),
                                "seed": r.get("seed"), "driver": r.get("driver"),
                                "targets": None if miss is None else list(miss)})
    for run, ch in changes.items():
        out[run]["fuel_change_pct"] = sum(f for f, _ in ch) / len(ch)
        out[run]["time_change_pct"] = sum(d for _, d in ch) / len(ch)
    return out


def tally_text(counts: dict[str, dict], listed: int = 12) -> list[str]:
    """Lines for the text output: per run, the trips meeting every target and each target,
    then up to ``listed`` trips that miss."""
    lines = []
    for run, t in counts.items():
        per = ", ".join(f"{n} {t['per_target'][n]}" for n in NAMES)
        mean = ("" if t["fuel_change_pct"] is None else
                f"; mean SoC-corrected fuel {t['fuel_change_pct']:+.1f} %, time {t['time_change_pct']:+.1f} %")
        lines.append(f"issue-14 targets, {run}: {t['met']} of {t['trips']} trips meet every target ({per}{mean}; "
                     "docs/suite.md defines them)")
        for m in t["missed"][:listed]:
            where = f"{m['scenario']} departure {m['departure']}"
            if m.get("seed") not in (None, ""):
                where += f" seed {m['seed']}"
            if m.get("driver") not in (None, ""):
                where += f" ({m['driver']})"
            what = "no baseline trip to compare with" if m["targets"] is None else ", ".join(m["targets"])
            lines.append(f"  misses: {where}: {what}")
        if len(t["missed"]) > listed:
            lines.append(f"  ... and {len(t['missed']) - listed} more (--json lists every one)")
    return lines

