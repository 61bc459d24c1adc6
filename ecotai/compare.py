"""Controller comparison: baseline, GLOSA and eco MPC (cv, gru, oracle) per departure.

``run_trip`` runs one closed-loop SUMO trip of a named controller and returns
its summary (plus, for the plots, a decimated trace). The eco controller is
called every 0.1 s step — the scenario's control period stays its re-solve
period — so that the plant's PI driver tracks the plan's smooth speed profile
instead of a target held for a whole second. ``compare`` runs every
(controller, departure) pair in worker processes, and ``averages`` gives the
paper's Table 2 extended: fuel, travel time, fuel saving against the baseline,
minimum gap, violations, fallbacks and MPC solve times, averaged over departures.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed

import numpy as np

from ecotai.errors import EcotaiError

#: (controller, predictor) pairs of a default comparison, in table order.
DEFAULT_RUNS: tuple[tuple[str, str | None], ...] = (
    ("baseline", None), ("glosa", None), ("eco", "cv"), ("eco", "gru"), ("eco", "oracle"))
#: Co-simulation step [s]: how often a plant-driven eco controller is called.
STEP_S = 0.1
#: Columns of the comparison table / CSV, in order.
COLUMNS = ("controller", "predictor", "departure", "fuel_g", "travel_time_s", "fuel_saving_pct",
           "time_change_pct", "speed_end_mps", "soc_start", "soc_end", "fuel_soc_corrected_g", "corrected_saving_pct", "min_gap_m", "min_gap_driving_m", "collisions",
           "red_light_violations", "stop_sign_violations", "fallbacks", "fallback_time_s",
           "mpc_solve_ms_median", "mpc_solve_ms_p95", "status")
TRACE_KEYS = ("time_s", "ego_position_m", "ego_speed_mps", "lead_position_m", "lead_speed_mps", "gap_m")


def parse_runs(text: str) -> list[tuple[str, str | None]]:
    """``"baseline,glosa,eco+cv,eco+gru"`` -> [(controller, predictor), ...]."""
    out: list[tuple[str, str | None]] = []
    for part in (p.strip() for p in text.split(",")):
        if not part:
            continue
        name, _, pred = part.partition("+")
        out.append((name, pred or None))
    if not out:
        raise EcotaiError("--controllers: empty list (allowed: e.g. baseline,glosa,eco+cv,eco+gru)")
    return out


def run_trip(scenario, controller: str, predictor: str | None, departure: int, settings=None, **kw) -> dict:
    """One closed-loop trip of the controller ``controller`` (+ ``predictor``); see ``run_controller``.

    ``settings`` (``EcoSettings``, e.g. from ``--settings``) go to the eco controller only; the
    baseline and GLOSA keep their own behaviour, so a comparison shows what the settings change.
    """
    from ecotai.controllers import make_controller

    opts = {} if predictor is None else {"predictor": predictor}
    if settings is not None and controller == "eco":
        opts["settings"] = settings
    return run_controller(scenario, make_controller(controller, **opts), departure, **kw)


def run_controller(scenario, ctrl, departure: int, *, recorder=None, progress: bool = False,
                   network=None, wall_limit_s: float = 900.0, keep_trace: bool = False) -> dict:
    """One closed-loop trip; the summary of ``run_simulation`` plus the eco controller's stats.

    For the eco controller: ``fallbacks`` counts control periods in which the
    safety layer commanded (``fallback_time_s`` their duration in 0.1 s steps),
    ``mpc_solve_ms_median/p95`` come from the MPC's own timing, and
    ``control_period_s`` is its re-solve period. ``settings_overrides`` (every controller)
    holds the eco settings that differ from the defaults as ``group.field`` -> value (``{}``: none).
    """
    from ecotai.sim import run_simulation

    eco = hasattr(ctrl, "solve_period_s")
    scen_run = scenario
    if eco:
        ctrl.solve_period_s = scenario.control_period_s
        scen_run = dataclasses.replace(scenario, control_period_s=STEP_S)
    log = None
    if recorder is not None:
        log = _DeferredSummary(recorder, scenario.control_period_s, STEP_S if eco else None)
    res = run_simulation(scen_run, ctrl, departure, recorder=log, progress=progress,
                         wall_limit_s=wall_limit_s, network=network)
    s = dict(res.summary)
    tr = res.trace
    s["control_period_s"] = scenario.control_period_s
    s["fuel_soc_corrected_g"] = _soc_corrected(s)
    s["settings_overrides"] = _overrides(ctrl)
    if eco:
        st = ctrl.stats()
        s["fallback_time_s"] = round(s["fallbacks"] * STEP_S, 1)
        s["fallbacks"] = st["controller_fallbacks"]
        s["mpc_solve_ms_median"] = st["mpc_solve_ms_median"]
        s["mpc_solve_ms_p95"] = st["mpc_solve_ms_p95"]
        s["mpc_solves"] = st["mpc_solves"]
        s["mpc_aligned_plans"] = st["mpc_aligned_plans"]
        s["longterm_solve_s"] = st["longterm_s"]
        s["mean_solve_ms"] = float(np.mean(ctrl.solve_ms)) if ctrl.solve_ms else None
        s["max_solve_ms"] = float(np.max(ctrl.solve_ms)) if ctrl.solve_ms else None
    else:
        s["fallback_time_s"] = 0.0
        s["mpc_solve_ms_median"] = s["mpc_solve_ms_p95"] = None
    if log is not None:
        log.finish_now(s)  # the recording stores exactly the summary returned (and printed)
    if keep_trace:
        s["_trace"] = {k: np.asarray(tr[k], float)[::5] for k in TRACE_KEYS if k in tr}
    return s


class _DeferredSummary:
    """A ``SimLogger`` whose ``finish`` waits for the completed summary (eco stats added).

    It also records the controller's re-solve period as ``control_period_s`` and
    the call period as ``command_period_s`` in the run settings.
    """

    def __init__(self, recorder, control_period_s: float, command_period_s: float | None):
        if hasattr(recorder, "step") and hasattr(recorder, "finish"):
            self._log = recorder
        else:
            from pathlib import Path

            from ecotai.record import SimLogger

            Path(recorder).parent.mkdir(parents=True, exist_ok=True)
            self._log = SimLogger(recorder)
        self._period = control_period_s
        self._cmd_period = command_period_s
        self._done = False

    def start(self, settings: dict, **kw):
        settings = dict(settings)
        settings["control_period_s"] = self._period
        if self._cmd_period is not None:
            settings["command_period_s"] = self._cmd_period
        return self._log.start(settings, **kw)

    def finish(self, summary: dict) -> None:
        """Deferred: ``finish_now`` writes the summary."""

    def finish_now(self, summary: dict) -> None:
        if not self._done:
            self._done = True
            self._log.finish(summary)

    def __getattr__(self, name):
        return getattr(self._log, name)


def _overrides(ctrl) -> dict:
    """The controller's settings that differ from the eco defaults (``{}`` for other controllers)."""
    st = getattr(ctrl, "settings", None)
    if st is None:
        return {}
    from ecotai.controllers.eco import EcoSettings, settings_overrides

    return settings_overrides(st) if isinstance(st, EcoSettings) else {}


def _soc_corrected(s: dict) -> float | None:
    """Fuel corrected for the SoC difference (``ecotai.cycles.soc_corrected_fuel_g``) [g]."""
    if s.get("soc_start") is None or s.get("soc_end") is None or not math.isfinite(s.get("fuel_g", math.nan)):
        return None
    from ecotai.cycles import soc_corrected_fuel_g
    from ecotai.vehicle.params import load_vehicle

    return float(soc_corrected_fuel_g(load_vehicle(), s["fuel_g"], s["soc_start"], s["soc_end"]))


def _worker(args) -> dict:
    scenario, controller, predictor, departure, keep_trace, settings = args
    import os

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    try:
        return run_trip(scenario, controller, predictor, departure, settings, keep_trace=keep_trace)
    except EcotaiError as exc:
        return {"controller": controller, "predictor": predictor, "departure": departure,
                "status": f"error: {exc}"}


def compare(scenario, departures: Sequence[int], runs: Sequence[tuple[str, str | None]] = DEFAULT_RUNS,
            jobs: int = 1, keep_trace: bool = False,
            on_done: Callable[[dict], None] | None = None, settings=None) -> list[dict]:
    """Run every (controller, predictor) for every departure; summaries in table order.

    ``settings`` (``EcoSettings`` or None) apply to the eco runs (see ``run_trip``)."""
    for d in departures:
        scenario.departure_s(d)
    tasks = [(scenario, c, p, d, keep_trace, settings) for (c, p) in runs for d in departures]
    # longest first (eco runs), so the pool stays busy to the end
    order = sorted(range(len(tasks)), key=lambda n: tasks[n][1] != "eco")
    out: dict[int, dict] = {}
    if jobs <= 1:
        for n in order:
            out[n] = _worker(tasks[n])
            if on_done:
                on_done(out[n])
    else:
        import multiprocessing as mp

        from ecotai.sim import build_network

        build_network(scenario)  # build the cached network once, before the workers start
        with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as ex:
            futs = {ex.submit(_worker, tasks[n]): n for n in order}
            for f in as_completed(futs):
                out[futs[f]] = f.result()
                if on_done:
                    on_done(out[futs[f]])
    rows = [out[n] for n in range(len(tasks))]
    _add_relative(rows)
    return rows


def _add_relative(rows: list[dict]) -> None:
    base = {r["departure"]: r for r in rows if r.get("controller") == "baseline" and "fuel_g" in r}
    for r in rows:
        b = base.get(r.get("departure"))
        r.update(_relative(b if b is not None and "fuel_g" in r else None, r))


def change_pct(value: float | None, base: float | None) -> float | None:
    """Relative change of ``value`` against ``base``, 100 (value - base) / |base| [%]; None when
    either is missing or ``base`` is 0.

    Why the magnitude: SoC-corrected fuel is negative on a trip that charges the battery with
    more energy than its fuel burned (a long descent), and a change against a negative base
    reads backwards: 26 g below a human's -11.7 g came out as +122 %.
    """
    if value is None or base is None or base == 0:
        return None
    return 100.0 * (value - base) / abs(base)


def _relative(base: dict | None, r: dict) -> dict:
    """Fuel saving, travel-time change and SoC-corrected saving of ``r`` against ``base`` [%]
    (all None without a base; ``change_pct``)."""
    if base is None:
        return dict(fuel_saving_pct=None, time_change_pct=None, corrected_saving_pct=None)
    fuel = change_pct(r["fuel_g"], base["fuel_g"])
    corrected = change_pct(r.get("fuel_soc_corrected_g"), base.get("fuel_soc_corrected_g"))
    return dict(fuel_saving_pct=None if fuel is None else -fuel,
                time_change_pct=change_pct(r["travel_time_s"], base["travel_time_s"]),
                corrected_saving_pct=None if corrected is None else -corrected)


def _mean(vals) -> float | None:
    v = [x for x in vals if x is not None and not (isinstance(x, float) and math.isnan(x))]
    return float(np.mean(v)) if v else None


def averages(rows: list[dict]) -> list[dict]:
    """Per (controller, predictor): means over departures (violations and fallbacks summed,
    min gap the minimum); fuel saving and time change of the averages against the baseline."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["controller"], r.get("predictor")), []).append(r)
    out = []
    for (c, p), rs in groups.items():
        ok = [r for r in rs if "fuel_g" in r]
        a = {"controller": c, "predictor": p, "runs": len(ok), "departures": [r["departure"] for r in ok]}
        for k in ("fuel_g", "travel_time_s", "speed_end_mps", "soc_start", "soc_end", "fuel_soc_corrected_g",
                  "mpc_solve_ms_median", "mpc_solve_ms_p95", "fallback_time_s"):
            a[k] = _mean(r.get(k) for r in ok)
        for k in ("collisions", "red_light_violations", "stop_sign_violations", "fallbacks"):
            a[k] = int(sum(r.get(k) or 0 for r in ok))
        for k in ("min_gap_m", "min_gap_driving_m"):
            vals = [r.get(k) for r in ok if r.get(k) is not None]
            a[k] = float(min(vals)) if vals else None
        a["completed"] = all(r.get("status") == "arrived" for r in rs)
        out.append(a)
    base = next((a for a in out if a["controller"] == "baseline"), None)
    for a in out:
        a.update(_relative(base if base and base["fuel_g"] and a["fuel_g"] is not None else None, a))
    return out


def label(controller: str, predictor: str | None) -> str:
    """``eco+gru`` style label."""
    return controller if predictor is None else f"{controller}+{predictor}"


def _fmt(v, nd: int = 1) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


def table_text(avgs: list[dict]) -> str:
    """The averages as a fixed-width table (the paper's Table 2 extended)."""
    head = ("controller", "fuel [g]", "time [s]", "saving [%]", "time [%]", "v end [m/s]", "SoC end", "SoC-corr [%]",
            "min gap [m]", "coll", "red", "stop", "fallbacks", "solve med [ms]", "solve p95 [ms]")
    lines = ["  ".join(f"{h:>12s}" if i else f"{h:<12s}" for i, h in enumerate(head))]
    for a in avgs:
        vals = (label(a["controller"], a["predictor"]), _fmt(a["fuel_g"]), _fmt(a["travel_time_s"]),
                _fmt(a["fuel_saving_pct"]), _fmt(a["time_change_pct"]), _fmt(a["speed_end_mps"]),
                _fmt(a["soc_end"], 3), _fmt(a["corrected_saving_pct"]), _fmt(a["min_gap_m"], 2),
                _fmt(a["collisions"]), _fmt(a["red_light_violations"]), _fmt(a["stop_sign_violations"]), _fmt(a["fallbacks"]), _fmt(a["mpc_solve_ms_median"]),
                _fmt(a["mpc_solve_ms_p95"]))
        lines.append("  ".join(f"{v:>12s}" if i else f"{v:<12s}" for i, v in enumerate(vals)))
    return "\n".join(lines)


def write_csv(rows: list[dict], avgs: list[dict], path) -> None:
    """Per-run rows then the averages (departure = "mean") as CSV."""
    import csv

    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        for r in rows:
            w.writerow([_csv(r.get(c)) for c in COLUMNS])
        for a in avgs:
            w.writerow([_csv("mean" if c == "departure" else a.get(c)) for c in COLUMNS])


def _csv(v):
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.4g}" if abs(v) < 1e-3 and v != 0 else f"{v:.3f}"
    return v


def figures(scenario, rows: list[dict], out_dir) -> list:
    """Per departure: speed + time-space with signal phases, and speed + gap to the lead (PNGs)."""
    from pathlib import Path

    from ecotai import spat
    from ecotai.figures import (
        LeadTrace,
        RunTrace,
        SignalPhases,
        save_figure,
        speed_gap_figure,
        speed_timespace_figure,
    )

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for d in sorted({r["departure"] for r in rows}):
        rs = [r for r in rows if r["departure"] == d and "_trace" in r]
        if not rs:
            continue
        runs = [RunTrace(label(r["controller"], r.get("predictor")), r["_trace"]["time_s"],
                         r["_trace"]["ego_speed_mps"], position_m=r["_trace"]["ego_position_m"],
                         gap_m=r["_trace"]["gap_m"]) for r in rs]
        t0 = min(float(np.nanmin(r["_trace"]["time_s"])) for r in rs)
        t1 = max(float(np.nanmax(r["_trace"]["time_s"])) for r in rs)
        tr = rs[0]["_trace"]
        lead = LeadTrace(tr["time_s"], speed_mps=tr["lead_speed_mps"], position_m=tr["lead_position_m"])
        sigs = []
        for s in scenario.signals:
            greens = spat.green_windows(s, t0, t1, include_yellow=True)
            reds, prev = [], t0
            for a, b in greens:
                if a > prev:
                    reds.append((prev, a))
                prev = b
            if prev < t1:
                reds.append((prev, t1))
            sigs.append(SignalPhases(s.id, s.position_m, red_s=reds))
        title = f"{scenario.name} departure {d}"
        p1 = save_figure(speed_timespace_figure(runs, lead=lead, signals=sigs,
                                                stop_signs_m=[s.position_m for s in scenario.stop_signs],
                                                title=title), out_dir / f"{scenario.name}-dep{d}-timespace.png")
        p2 = save_figure(speed_gap_figure(runs, lead=lead, title=title), out_dir / f"{scenario.name}-dep{d}-gap.png")
        paths += [p1, p2]
    return paths
