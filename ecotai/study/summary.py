"""Study summary: means with Student-t 95 % intervals and savings paired against the baseline.

Per (scenario, driver, controller, predictor) over the trips with status
``ok``: fuel and travel time (mean and the half-width of the 95 % t interval,
mean +- t(0.975, n-1) s / sqrt(n)); the *paired* fuel saving
100 (fuel_baseline - fuel) / fuel_baseline [%] and travel-time change
100 (time - time_baseline) / time_baseline [%] of each trip against the
baseline trip with the same coordinates (scenario, departure, seed, driver),
with their t intervals over the pairs (the baseline's own are 0 by
definition); the same saving on SoC-corrected fuel; and the violations
(collisions + red-light + stop-sign) summed. An interval needs n >= 2 (None
otherwise).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from ecotai.compare import change_pct
from ecotai.targets import pair_key, with_misses

#: keys of one summary entry in ``--json`` (exactly the issue's)
JSON_KEYS = ("scenario", "driver", "controller", "predictor", "n", "fuel_g_mean", "fuel_g_ci95",
             "travel_time_s_mean", "travel_time_s_ci95", "saving_mean", "saving_ci95", "time_change_mean",
             "time_change_ci95", "violations")
#: columns of summary.csv (the JSON keys plus the SoC-corrected saving and the pair count)
#: and the trips meeting every one of issue 14's targets, ``ecotai.targets``; empty for the baseline)
CSV_KEYS = (*JSON_KEYS, "pairs", "saving_soc_corrected_mean", "saving_soc_corrected_ci95", "failed", "targets_met")


def _t_cdf(x: float, df: int) -> float:
    """Student-t CDF by Simpson integration of the density (x >= 0)."""
    c = math.exp(math.lgamma((df + 1) / 2) - math.lgamma(df / 2)) / math.sqrt(df * math.pi)
    n = 2000
    h = x / n
    s = 0.0
    for i in range(n + 1):
        w = 1 if i in (0, n) else (4 if i % 2 else 2)
        s += w * (1 + (i * h) ** 2 / df) ** (-(df + 1) / 2)
    return 0.5 + c * s * h / 3


def t_quantile(p: float, df: int) -> float:
    """Quantile of Student's t with ``df`` degrees of freedom (0.5 < p < 1), by bisection on the CDF."""
    if df < 1:
        raise ValueError("df >= 1")
    lo, hi = 0.0, 1.0
    while _t_cdf(hi, df) < p:
        hi *= 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _t_cdf(mid, df) < p:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def mean_ci95(values: Iterable[float | None]) -> tuple[float | None, float | None, int]:
    """(mean, half-width of the 95 % Student-t interval, n) of the finite values; None where undefined."""
    v = [float(x) for x in values if x is not None and math.isfinite(float(x))]
    n = len(v)
    if n == 0:
        return None, None, 0
    m = sum(v) / n
    if n < 2:
        return m, None, n
    sd = math.sqrt(sum((x - m) ** 2 for x in v) / (n - 1))
    return m, t_quantile(0.975, n - 1) * sd / math.sqrt(n), n


def paired(rows: list[dict], key: str, relative_to: str = "saving") -> dict[tuple, list[float]]:
    """Per group: the paired relative change of ``key`` against the baseline with the same
    coordinates [%] (``ecotai.compare.change_pct``; a saving is its negative)."""
    base = {pair_key(r): r for r in rows if r["controller"] == "baseline" and r.get("status") == "ok"}
    out: dict[tuple, list[float]] = {}
    for r in rows:
        b = base.get(pair_key(r))
        ch = None if r.get("status") != "ok" or b is None else change_pct(r.get(key), b.get(key))
        if ch is None:
            continue
        out.setdefault(_group(r), []).append(-ch if relative_to == "saving" else ch)
    return out


def _group(r: dict) -> tuple:
    return (r["scenario"], r["driver"], r["controller"], r.get("predictor"))


def summarize(rows: list[dict]) -> list[dict[str, Any]]:
    """One entry per (scenario, driver, controller, predictor), in first-seen order (``CSV_KEYS``)."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(_group(r), []).append(r)
    saving = paired(rows, "fuel_g")
    saving_c = paired(rows, "fuel_soc_corrected_g")
    time_change = paired(rows, "travel_time_s", relative_to="change")
    met = {id(r): miss == () for r, miss in with_misses(rows)}
    out = []
    for g, rs in groups.items():
        ok = [r for r in rs if r.get("status") == "ok"]
        fm, fc, n = mean_ci95(r.get("fuel_g") for r in ok)
        tm, tc, _ = mean_ci95(r.get("travel_time_s") for r in ok)
        sm, sc, npairs = mean_ci95(saving.get(g, []))
        cm, cc, _ = mean_ci95(saving_c.get(g, []))
        dm, dc, _ = mean_ci95(time_change.get(g, []))
        viol = sum(int(r.get(k) or 0) for r in ok for k in ("collisions", "red_light_violations",
                                                             "stop_sign_violations"))
        out.append({"scenario": g[0], "driver": g[1], "controller": g[2], "predictor": g[3], "n": n,
                    "fuel_g_mean": fm, "fuel_g_ci95": fc, "travel_time_s_mean": tm, "travel_time_s_ci95": tc,
                    "saving_mean": sm, "saving_ci95": sc, "time_change_mean": dm, "time_change_ci95": dc,
                    "violations": viol, "pairs": npairs, "saving_soc_corrected_mean": cm,
                    "saving_soc_corrected_ci95": cc, "failed": len(rs) - len(ok),
                    "targets_met": None if g[2] == "baseline" else sum(met.get(id(r), False) for r in rs)})
    return out


def json_entries(summary: list[dict]) -> list[dict]:
    """The summary restricted to ``JSON_KEYS``."""
    return [{k: s[k] for k in JSON_KEYS} for s in summary]


def write_summary_csv(summary: list[dict], path: Path) -> None:
    """``summary.csv`` with ``CSV_KEYS``."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_KEYS)
        for s in summary:
            w.writerow(["" if s[k] is None else (f"{s[k]:.4f}" if isinstance(s[k], float) else s[k])
                        for k in CSV_KEYS])


def _pm(m: float | None, c: float | None, nd: int = 1) -> str:
    if m is None:
        return "-"
    return f"{m:.{nd}f}" + (f" ± {c:.{nd}f}" if c is not None else "")


def table_text(summary: list[dict]) -> str:
    """A fixed-width table: mean ± 95 % t half-width per group."""
    head = ("scenario", "driver", "run", "n", "fuel [g]", "time [s]", "saving [%]", "SoC-corr saving [%]",
            "time change [%]", "viol", "failed", "targets")
    rows = [head]
    for s in summary:
        run = s["controller"] if s["predictor"] is None else f"{s['controller']}:{s['predictor']}"
        rows.append((s["scenario"], s["driver"], run, str(s["n"]), _pm(s["fuel_g_mean"], s["fuel_g_ci95"]),
                     _pm(s["travel_time_s_mean"], s["travel_time_s_ci95"]), _pm(s["saving_mean"], s["saving_ci95"]),
                     _pm(s["saving_soc_corrected_mean"], s["saving_soc_corrected_ci95"]),
                     _pm(s["time_change_mean"], s["time_change_ci95"]), str(s["violations"]), str(s["failed"]),
                     "-" if s.get("targets_met") is None else f"{s['targets_met']}/{s['n'] + s['failed']}"))
    widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
    return "\n".join("  ".join(c.ljust(w) if i < 3 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True)))
                     for r in rows)
