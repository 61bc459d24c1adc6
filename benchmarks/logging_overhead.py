"""How much Rerun logging costs: per-step SimLogger time, and a real run with and without it.

Prints JSON. ``synthetic``: SimLogger.step with a realistic payload (plant state,
lead, 5 signals, a 40-boundary plan and a 50-point lead prediction; optionally the
cost-to-go slice) for ``--steps`` steps, timed against the same loop without
logging. ``simulation`` (with ``--sim``): the same co-simulation run twice — without a
recorder and with one — its wall times and the overhead fraction (target <= 0.10).

    python benchmarks/logging_overhead.py --steps 3000
    python benchmarks/logging_overhead.py --sim --controller eco --predictor cv
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace as NS

import numpy as np


def _payload(k: int, rng: np.random.Generator):
    t = 0.1 * k
    x = 12.0 * t
    plant = NS(time_s=t, position_m=x, speed_mps=12.0 + rng.normal(0, 0.1), accel_mps2=0.1, soc=0.6,
               fuel_g=0.3 * t, fuel_rate_gps=0.9, engine_speed_rpm=1700.0, engine_torque_nm=80.0,
               bsg_torque_nm=-6.0, gear=4, engine_on=True, brake_force_n=0.0)
    lead = NS(gap_m=25.0, speed_mps=12.3, accel_mps2=0.0, position_m=x + 25.0)
    sig = tuple(NS(id=f"J{i}", position_m=1000.0 * (i + 1), state="R" if (t + 13 * i) % 60 > 35 else "G",
                   time_to_switch_s=5.0, green_windows=((t, t + 20.0),)) for i in range(5))
    obs = NS(time_s=t, position_m=x, speed_mps=plant.speed_mps, accel_mps2=0.1, soc=0.6, lead=lead,
             signals=sig[:2], next_stop_sign_m=None, speed_limit_mps=13.9, grade=0.0)
    ts = 0.1 * (k - k % 10)  # re-solved every 1 s (route19's control period), kept in between
    tb = ts + np.linspace(0.0, 20.0, 40)
    plan = {"time_s": tb, "position_m": 12.0 * tb, "speed_mps": np.full(40, 12.0), "soc": np.full(40, 0.6),
            "lead_time_s": ts + 0.1 * np.arange(1, 51), "lead_position_m": 12.0 * ts + 25.0 + 1.23 * np.arange(1, 51),
            "cost_to_go": rng.random((40, 120))}
    cmd = NS(target_speed_mps=12.0, bsg_torque_nm=-6.0, fallback=False, solve_ms=35.0, plan=plan)
    return t, plant, obs, cmd, {s.id: s.state for s in sig}


def synthetic(steps: int, log_dp: bool) -> dict:
    from ecotai.record import SimLogger

    rng = np.random.default_rng(0)
    payloads = [_payload(k, rng) for k in range(steps)]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.rrd"
        t0 = time.perf_counter()
        log = SimLogger(path, log_dp=log_dp)
        log.start({"benchmark": True}, signals=[{"id": f"J{i}", "position_m": 1000.0 * (i + 1)} for i in range(5)])
        t1 = time.perf_counter()
        for k, (t, plant, obs, cmd, states) in enumerate(payloads):
            log.step(t, k, plant=plant, obs=obs, command=cmd, d_safe_m=12.0, signal_states=states)
        t2 = time.perf_counter()
        log.finish({"fuel_g": 1.0})
        t3 = time.perf_counter()
        size = path.stat().st_size
    return {"steps": steps, "log_dp": log_dp, "open_s": t1 - t0, "close_s": t3 - t2,
            "step_ms_mean": (t2 - t1) / steps * 1e3, "total_s": t3 - t0, "file_mb": size / 2**20}


def simulation(args) -> dict:
    try:
        from ecotai.cli.simulate import make_controller  # noqa: F401  (optional helper)

        from ecotai.record import SimLogger
        from ecotai.scenario import load_scenario
        from ecotai.sim import run_simulation
    except Exception as exc:  # the co-simulation is another part; report, do not fail
        return {"skipped": f"co-simulation not importable: {type(exc).__name__}: {exc}"}
    scenario = load_scenario(args.scenario)

    def once(record: bool) -> tuple[float, dict]:
        from ecotai.cli.simulate import make_controller

        ctrl = make_controller(args.controller, args.predictor, scenario)
        with tempfile.TemporaryDirectory() as tmp:
            rec = SimLogger(Path(tmp) / "run.rrd") if record else None
            t0 = time.perf_counter()
            res = run_simulation(scenario, ctrl, args.departure, recorder=rec)
            dt = time.perf_counter() - t0
        return dt, res.summary

    base_s, summary = once(False)
    rec_s, _ = once(True)
    return {"scenario": args.scenario, "controller": args.controller, "predictor": args.predictor,
            "departure": args.departure, "wall_s_without": base_s, "wall_s_with": rec_s,
            "overhead_frac": (rec_s - base_s) / base_s, "within_10pct": rec_s <= 1.1 * base_s,
            "travel_time_s": summary.get("travel_time_s")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000, help="synthetic steps (default 3000 = 300 s at 0.1 s)")
    ap.add_argument("--log-dp", action="store_true", help="also log the cost-to-go slice every 10 steps")
    ap.add_argument("--sim", action="store_true", help="also time a real co-simulation with/without logging")
    ap.add_argument("--scenario", default="route19")
    ap.add_argument("--controller", default="eco")
    ap.add_argument("--predictor", default="cv")
    ap.add_argument("--departure", type=int, default=0)
    args = ap.parse_args()
    out = {"cpu_count": os.cpu_count(), "python": sys.version.split()[0],
           "synthetic": synthetic(args.steps, args.log_dp)}
    if args.sim:
        out["simulation"] = simulation(args)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
