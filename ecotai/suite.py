"""Scenario-suite comparison: every controller on every suite scenario against the baseline.

``run_suite`` runs the (scenario, controller, departure) trips of
``ecotai compare --suite`` in worker processes (the same worker as
``ecotai.compare``), ``suite_rows`` averages each scenario's departures per
controller with fuel, SoC-corrected fuel and travel time relative to the
baseline on the same scenario, and ``suite_table_text`` prints one line per
(scenario, controller) with the safety and ride-quality columns and how many of its trips
meet every one of issue 14's targets (``ecotai.targets``).
"""

from __future__ import annotations

import fnmatch
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed

from ecotai import compare as C
from ecotai import targets as T
from ecotai.errors import EcotaiError

#: Controllers of a suite comparison when none are given.
DEFAULT_SUITE_RUNS: tuple[tuple[str, str | None], ...] = (("baseline", None), ("eco", "gru"))
#: Per-(scenario, controller) columns of the suite table / CSV, in order.
SUITE_COLUMNS = ("scenario", "controller", "predictor", "runs", "fuel_g", "fuel_soc_corrected_g", "travel_time_s",
                 "fuel_saving_pct", "corrected_saving_pct", "time_change_pct", "collisions",
                 "red_light_violations", "stop_sign_violations", "min_gap_m", "min_gap_driving_m", "fallbacks",
                 "max_decel_mps2", "max_accel_mps2", "comfort_exceed_s", "creep_time_s", "overrides",
                 "mpc_solve_ms_median", "mpc_solve_ms_p95", "targets_met", "status")
#: Summed (not averaged) over departures.
_SUMMED = ("collisions", "red_light_violations", "stop_sign_violations", "fallbacks", "comfort_exceed_s",
           "creep_time_s")
_MEANS = ("fuel_g", "fuel_soc_corrected_g", "travel_time_s", "mpc_solve_ms_median")
_MAXED = ("max_decel_mps2", "max_accel_mps2", "mpc_solve_ms_p95")


def select_suite(pattern: str | None = None) -> list[str]:
    """Suite names (``suite/NAME``) matching ``pattern``: comma-separated globs or names, on NAME or
    ``suite/NAME`` (None: the whole suite). Raises ``EcotaiError`` (listing the suite) when a part
    matches nothing."""
    from ecotai.scenario import SUITE_PREFIX, suite_scenarios

    suite = suite_scenarios()
    if pattern is None:
        return suite
    out: list[str] = []
    for part in (x.strip() for x in pattern.split(",")):
        if not part:
            continue
        hits = [n for n in suite if fnmatch.fnmatchcase(n[len(SUITE_PREFIX):], part) or fnmatch.fnmatchcase(n, part)]
        if not hits:
            raise EcotaiError(f"--suite-filter: {part!r} matches no suite scenario (allowed: names or globs "
                              f"over {', '.join(suite)})")
        out += [n for n in hits if n not in out]
    if not out:
        raise EcotaiError("--suite-filter: empty (allowed: names or globs, e.g. 'short_greens,long_cycle_*')")
    return out


def run_suite(scenarios: Sequence, departures: Sequence[int], runs: Sequence[tuple[str, str | None]],
              jobs: int = 1, on_done: Callable[[dict], None] | None = None, settings=None) -> list[dict]:
    """One trip per (scenario, controller, departure); per-trip summaries in that order, each with
    ``scenario`` and the fuel / time changes against the baseline trip of the same scenario and departure.
    ``settings`` (``EcoSettings`` or None) apply to the eco runs (see ``ecotai.compare.run_trip``)."""
    for s in scenarios:
        for d in departures:
            s.departure_s(d)
    tasks = [(s, c, p, d, False, settings) for s in scenarios for (c, p) in runs for d in departures]
    order = sorted(range(len(tasks)), key=lambda n: tasks[n][1] != "eco")  # longest first
    out: dict[int, dict] = {}

    def finish(n: int, row: dict) -> None:
        row.setdefault("scenario", tasks[n][0].name)
        out[n] = row
        if on_done:
            on_done(row)

    if jobs <= 1:
        for n in order:
            finish(n, C._worker(tasks[n]))
    else:
        import multiprocessing as mp

        from ecotai.sim import build_network

        for s in scenarios:
            build_network(s)  # cached networks, built once before the workers start
        with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as ex:
            futs = {ex.submit(C._worker, tasks[n]): n for n in order}
            for f in as_completed(futs):
                finish(futs[f], f.result())
    rows = [out[n] for n in range(len(tasks))]
    for name in dict.fromkeys(r["scenario"] for r in rows):
        C._add_relative([r for r in rows if r["scenario"] == name])
    return rows


def _num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def suite_rows(rows: list[dict]) -> list[dict]:
    """Per (scenario, controller, predictor): the departures' means (fuel, time, solve times),
    sums (violations, fallbacks, comfort and creep seconds, overrides per rule), extremes (min gap,
    max accel/decel), relative changes against that scenario's baseline, ``targets_met`` (trips
    meeting every target of ``ecotai.targets``; None for the baseline) and a status (``ok``, or
    the first non-arrived trip's status, e.g. a refused scenario's error)."""
    met = {id(r): miss == () for r, miss in T.with_misses(rows)}
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["scenario"], r["controller"], r.get("predictor")), []).append(r)
    out = []
    for (scen, c, p), rs in groups.items():
        ok = [r for r in rs if "fuel_g" in r]
        a: dict = {"scenario": scen, "controller": c, "predictor": p, "runs": len(ok),
                   "departures": [r["departure"] for r in ok]}
        for k in _MEANS:
            a[k] = C._mean(r.get(k) for r in ok)
        for k in _SUMMED:
            vals = [r.get(k) for r in ok if _num(r.get(k))]
            a[k] = (sum(vals) if vals else None)
        for k in _MAXED:
            vals = [r.get(k) for r in ok if _num(r.get(k))]
            a[k] = max(vals) if vals else None
        for k in ("min_gap_m", "min_gap_driving_m"):
            vals = [r.get(k) for r in ok if _num(r.get(k))]
            a[k] = min(vals) if vals else None
        ov: dict[str, int] = {}
        for r in ok:
            for rule, n in (r.get("overrides") or {}).items():
                ov[rule] = ov.get(rule, 0) + int(n)
        a["overrides"] = ov
        a["targets_met"] = None if c == "baseline" else sum(met.get(id(r), False) for r in rs)
        a["trips"] = len(rs)
        bad = [r for r in rs if r.get("status") != "arrived"]
        a["status"] = "ok" if not bad else str(bad[0].get("status"))
        out.append(a)
    for scen in dict.fromkeys(a["scenario"] for a in out):
        group = [a for a in out if a["scenario"] == scen]
        base = next((a for a in group if a["controller"] == "baseline" and a["fuel_g"] is not None), None)
        for a in group:
            a.update(C._relative(base if base is not None and a["fuel_g"] is not None else None, a))
    return out


def _overrides_text(ov: dict | None) -> str:
    if not ov:
        return "-"
    return ",".join(f"{k}:{v}" for k, v in sorted(ov.items()))


def _status_text(status: str) -> str:
    """A trip's status for the table: an error without the scenario file's path."""
    if status.startswith("error: ") and ".toml: " in status:
        return "error: " + status.split(".toml: ", 1)[1]
    return status


def suite_table_text(avgs: list[dict]) -> str:
    """The suite table, one line per (scenario, controller): fixed-width text."""
    head = ("scenario", "controller", "fuel [g]", "SoC-corr [g]", "time [s]", "fuel [%]", "corr [%]", "time [%]",
            "coll", "red", "stop", "gap [m]", "decel", "accel", "comfort [s]", "creep [s]", "fallb",
            "solve [ms]", "targets", "overrides / status")
    widths = (18, 10, 8, 12, 8, 8, 8, 8, 4, 4, 4, 7, 5, 5, 11, 9, 5, 10, 7, 0)
    f = C._fmt

    def line(vals) -> str:
        return " ".join((f"{v:<{w}s}" if i < 2 or w == 0 else f"{v:>{w}s}")
                        for i, (v, w) in enumerate(zip(vals, widths, strict=True))).rstrip()

    lines = [line(head)]
    for a in avgs:
        tail = _status_text(a["status"]) if a["status"] != "ok" else _overrides_text(a.get("overrides"))
        vals = (a["scenario"], C.label(a["controller"], a["predictor"]), f(a["fuel_g"]),
                f(a["fuel_soc_corrected_g"]), f(a["travel_time_s"]), f(a.get("fuel_saving_pct")),
                f(a.get("corrected_saving_pct")), f(a.get("time_change_pct")), f(a["collisions"]),
                f(a["red_light_violations"]), f(a["stop_sign_violations"]), f(a["min_gap_m"], 2),
                f(a["max_decel_mps2"]), f(a["max_accel_mps2"]), f(a["comfort_exceed_s"]), f(a["creep_time_s"]),
                f(a["fallbacks"]), f(a["mpc_solve_ms_median"]),
                "-" if a.get("targets_met") is None else f"{a['targets_met']}/{a['trips']}", tail[:100])
        lines.append(line(vals))
    return "\n".join(lines)


def write_suite_csv(avgs: list[dict], path) -> None:
    """The suite table as CSV (``overrides`` as ``rule:count;...``)."""
    import csv

    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(SUITE_COLUMNS)
        for a in avgs:
            w.writerow([_overrides_text(a.get(c)).replace(",", ";") if c == "overrides" else C._csv(a.get(c))
                        for c in SUITE_COLUMNS])
