"""How much Rerun logging costs: per-step SimLogger time, and a real run with and without it.

Prints JSON. ``synthetic``: SimLogger.step (in-process Recorder) with a realistic payload (plant state,
lead, 5 signals, a 40-boundary plan re-solved every 10 steps and a 50-point lead
prediction; optionally the cost-to-go slice) for ``--steps`` steps: ms per step.
``simulation`` (with ``--sim``): a real co-simulation run with a recorder; the wall
time spent inside the logger's calls over the run's wall time is
``overhead_frac_direct`` (target <= 0.10). With the default child-process writer
(``BackgroundRecorder``) that is the queueing cost only; with ``--inline`` the
in-process ``Recorder`` does the Rerun work and ``import rerun`` (timed in a fresh
process) is added. Paired runs without a recorder give ``overhead_frac_paired``
(noisy on a shared machine).

    python benchmarks/logging_overhead.py --steps 3000
    python benchmarks/logging_overhead.py --sim --controller baseline
    python benchmarks/logging_overhead.py --sim --controller eco --predictor cv
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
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


def synthetic(steps: int, log_dp: bool) -> dict | None:
    from ecotai.record import SimLogger

    rng = np.random.default_rng(0)
    payloads = [_payload(k, rng) for k in range(steps)]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.rrd"
        t0 = time.perf_counter()
        log = SimLogger(path, log_dp=log_dp, background=False)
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


def _timed_logger_class():
    """A SimLogger whose every call adds its wall time to ``spent_s`` (direct measurement)."""
    from ecotai.record import SimLogger

    class TimedSimLogger(SimLogger):
        spent_s = 0.0

        def _timed(name):  # noqa: N805 - a decorator factory inside the class body
            def wrapper(self, *a, **kw):
                t0 = time.perf_counter()
                try:
                    return getattr(SimLogger, name)(self, *a, **kw)
                finally:
                    TimedSimLogger.spent_s += time.perf_counter() - t0
            return wrapper

        start = _timed("start")
        step = _timed("step")
        event = _timed("event")
        finish = _timed("finish")
        close = _timed("close")

    return TimedSimLogger


def simulation(args) -> dict:
    """Time real co-simulation runs: logging's own time, and paired runs with/without it."""
    try:
        from ecotai.controllers import make_controller
        from ecotai.scenario import load_scenario
        from ecotai.sim import run_simulation
    except Exception as exc:  # the co-simulation is another part; report, do not fail
        return {"skipped": f"co-simulation not importable: {type(exc).__name__}: {exc}"}
    scenario = load_scenario(args.scenario)
    opts = {"predictor": args.predictor} if args.controller == "eco" else {}

    def once(record: bool) -> tuple[float, float, dict]:
        ctrl = make_controller(args.controller, **opts)
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            rec = None
            if record:
                cls = _timed_logger_class()
                cls.spent_s = 0.0
                rec = cls(Path(tmp) / "run.rrd", background=not args.inline)
                cls.spent_s += time.perf_counter() - t0
            res = run_simulation(scenario, ctrl, args.departure, recorder=rec)
            wall = time.perf_counter() - t0
            spent = type(rec).spent_s if record else 0.0
        return wall, spent, res.summary

    import_s = 0.0
    if args.inline:  # rerun is imported by this process: count it once, from a fresh process ...
        import_s = _rerun_import_s()
        import ecotai.record.recorder  # noqa: F401  ... so not again inside the timed logger calls
    runs = []
    if args.repeats == 0:  # one recorded run, no paired run without logging
        w1, spent, summary = once(True)
        runs.append({"wall_s_without": None, "wall_s_with": w1, "logging_s": spent})
    else:
        once(False)  # warm-up: network build/cache, kernel compilation
    for _ in range(args.repeats):
        w0, _, summary = once(False)
        w1, spent, _ = once(True)
        runs.append({"wall_s_without": w0, "wall_s_with": w1, "logging_s": spent})
    spent = float(np.median([r["logging_s"] for r in runs]))
    wall = float(np.median([r["wall_s_with"] for r in runs]))
    base = float(np.median([r["wall_s_without"] for r in runs])) if args.repeats else None
    return {"writer": "inline" if args.inline else "background", "scenario": args.scenario,
            "controller": args.controller,
            "predictor": args.predictor if opts else None, "departure": args.departure,
            "control_steps": summary.get("control_steps"), "travel_time_s": summary.get("travel_time_s"),
            "runs": runs, "logging_s_median": spent, "wall_s_with_median": wall, "wall_s_without_median": base,
            "rerun_import_s": import_s, "overhead_frac_direct": (spent + import_s) / wall,
            "overhead_frac_paired": None if base is None else (wall - base) / base, "within_10pct": (spent + import_s) / wall <= 0.10}


def _rerun_import_s() -> float:
    """Wall time of ``import rerun`` in a fresh process that has already imported the simulation."""
    code = ("import time, ecotai.sim.cosim, ecotai.controllers; t = time.perf_counter(); "
            "import ecotai.record.recorder; print(time.perf_counter() - t)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000, help="synthetic steps (default 3000; 0: skip)")
    ap.add_argument("--log-dp", action="store_true", help="also log the cost-to-go slice every 10 steps")
    ap.add_argument("--sim", action="store_true", help="also time a real co-simulation with/without logging")
    ap.add_argument("--scenario", default="route19")
    ap.add_argument("--controller", default="eco")
    ap.add_argument("--predictor", default="cv")
    ap.add_argument("--departure", type=int, default=0)
    ap.add_argument("--inline", action="store_true",
                    help="write in this process (Recorder) instead of the child writer (BackgroundRecorder)")
    ap.add_argument("--repeats", type=int, default=2, help="paired runs with/without logging (default 2; 0: one recorded run only)")
    args = ap.parse_args()
    out = {"cpu_count": os.cpu_count(), "python": sys.version.split()[0]}
    if args.sim:  # first, so that its recorded run pays for importing rerun like a real run
        out["simulation"] = simulation(args)
    if args.steps > 0:
        out["synthetic"] = synthetic(args.steps, args.log_dp)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
