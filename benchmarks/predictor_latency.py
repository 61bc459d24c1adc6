"""Latency of one lead-speed prediction (GRU-ED, CV, CA) on this CPU; prints JSON.

Each call is the full ``predictor.predict(history)`` path the MPC uses (shape
check, scaling, the TorchScript GRU-ED, inverse scaling) on a ``[Th/0.1, 3]``
history. Reports the median, 90th and 99th percentile over ``--n`` calls after
a warm-up, for every shipped GRU-ED window, with 1 torch thread (what the MPC
should use for single predictions) and with torch's default. Never asserts a
time: the JSON is the result (target: median < 2 ms).

    python3 benchmarks/predictor_latency.py --n 2000
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np
import torch
from ecotai.predictor import make_predictor, shipped_windows


def _history(n: int, rng: np.random.Generator) -> np.ndarray:
    v = np.clip(12.0 + np.cumsum(rng.normal(0, 0.05, n)), 0, None)
    return np.column_stack([v, np.gradient(v, 0.1), np.full(n, 500.0)])


def _time(pred, hist: np.ndarray, n: int) -> dict:
    for _ in range(50):
        pred.predict(hist)
    ts = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter()
        pred.predict(hist)
        ts[i] = time.perf_counter() - t0
    ms = ts * 1e3
    return {"median_ms": float(np.median(ms)), "p90_ms": float(np.percentile(ms, 90)),
            "p99_ms": float(np.percentile(ms, 99)), "mean_ms": float(ms.mean()), "calls": n}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000, help="timed calls per case")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    default_threads = torch.get_num_threads()
    out = {"cpu": platform.processor() or platform.machine(), "torch": torch.__version__,
           "default_threads": default_threads, "target_ms": 2.0, "cases": []}
    for th, tp in shipped_windows():
        hist = _history(int(round(th * 10)), rng)
        for kind in ("gru", "cv", "ca"):
            pred = make_predictor(kind, th, tp)
            for threads in sorted({1, default_threads}):
                if kind != "gru" and threads != 1:
                    continue
                torch.set_num_threads(threads)
                case = {"predictor": kind, "th_s": th, "tp_s": tp, "threads": threads}
                if kind == "gru":
                    case["torchscript"] = isinstance(pred.runner, torch.jit.ScriptModule)
                case.update(_time(pred, hist, args.n))
                out["cases"].append(case)
    torch.set_num_threads(default_threads)
    gru = [c for c in out["cases"] if c["predictor"] == "gru" and c["threads"] == 1]
    out["worst_gru_median_ms_1_thread"] = max(c["median_ms"] for c in gru) if gru else None
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
