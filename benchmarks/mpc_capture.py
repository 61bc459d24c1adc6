"""Capture real short-term problems from a route19 eco trip (for ``mpc_solve.py`` and tests).

Runs one closed-loop trip (route19, eco + GRU-ED by default) and saves every
``every``-th problem the MPC builds, with its start state (i0, soc0) and the
BSG torque table the rollout reads, as compressed ``.npz`` files into a cache
folder (``$ECOTAI_CACHE/mpc_problems/<scenario>-<departure>``, not committed).
A folder that already holds ``count`` problems is reused.

    python benchmarks/mpc_capture.py --count 50
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np


def capture_dir(scenario: str = "route19", departure: int = 0) -> Path:
    """The cache folder of one trip's captured problems."""
    from ecotai.paths import cache_dir

    return cache_dir() / "mpc_problems" / f"{scenario}-{departure}"


def save_problem(path: Path, prob, i0: int, soc0: float, stage_bsg_nm: np.ndarray) -> None:
    """One problem with the MPC's start state (i0, soc0) and BSG torque table (used profiles)."""
    from ecotai.kernels.archive import save_shortterm

    save_shortterm(path, prob, {"i0": np.int64(i0), "soc0": np.float64(soc0)},
                   {"stage_bsg_nm": np.asarray(stage_bsg_nm, np.float32)})


def load_problem(path: Path):
    """(ShortTermProblem, i0, soc0, stage_bsg_nm) saved by ``save_problem``."""
    from ecotai.kernels.archive import load_shortterm

    p, ex = load_shortterm(path)
    return p, int(ex["i0"]), float(ex["soc0"]), np.asarray(ex["stage_bsg_nm"])


def extend_time_grid(prob, horizon_time_s: float):
    """The same problem on a longer time grid (same step): the lead prediction is extended at
    its last speed, as the MPC's builder extends it beyond the predictor's horizon."""
    tg = np.asarray(prob.t_grid, float)
    dtg = tg[1] - tg[0]
    t_grid = dtg * np.arange(int(round(horizon_time_s / dtg)) + 1)
    kw = {"t_grid": t_grid}
    if prob.has_lead:
        lp, lv = np.asarray(prob.lead_position_m, float), np.asarray(prob.lead_speed_mps, float)
        n = int(np.ceil((t_grid[-1] - prob.lead_t0_s) / prob.lead_dt_s)) + 1
        if n > lp.size:
            extra = np.arange(1, n - lp.size + 1) * prob.lead_dt_s
            kw["lead_position_m"] = np.concatenate([lp, lp[-1] + lv[-1] * extra])
            kw["lead_speed_mps"] = np.concatenate([lv, np.full(extra.size, lv[-1])])
    return dataclasses.replace(prob, **kw)


def load_problems(folder: Path) -> list:
    """Every captured problem of a folder, in capture order."""
    return [load_problem(p) for p in sorted(folder.glob("p*.npz"))]


def capture(count: int = 50, scenario: str = "route19", departure: int = 0, predictor: str = "gru",
            every: int = 11, force: bool = False) -> Path:
    """Run the trip and save every ``every``-th built problem (at most ``count``); returns the folder."""
    out = capture_dir(scenario, departure)
    if not force and len(list(out.glob("p*.npz"))) >= count:
        return out
    out.mkdir(parents=True, exist_ok=True)
    for p in out.glob("p*.npz"):
        p.unlink()
    from ecotai.compare import run_controller
    from ecotai.control.planner import BuiltProblem, Planner
    from ecotai.controllers import make_controller
    from ecotai.scenario import load_scenario
    from ecotai.sim import build_network

    scen = load_scenario(scenario)
    seen = {"n": 0, "saved": 0}
    orig = Planner.build

    def build(self, *a, **kw):
        built = orig(self, *a, **kw)
        if isinstance(built, BuiltProblem):
            seen["n"] += 1
            if seen["n"] % every == 1 and seen["saved"] < count:
                save_problem(out / f"p{seen['saved']:03d}.npz", built.problem, built.i0, built.soc0,
                             built.stage_bsg_nm)
                seen["saved"] += 1
        return built

    Planner.build = build
    try:
        ctrl = make_controller("eco", predictor=predictor)
        run_controller(scen, ctrl, departure, recorder=None, progress=True, network=build_network(scen))
    finally:
        Planner.build = orig
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=50)
    ap.add_argument("--every", type=int, default=11, help="save every n-th built problem")
    ap.add_argument("--departure", type=int, default=0)
    ap.add_argument("--force", action="store_true", help="capture again even if the folder is full")
    a = ap.parse_args(argv)
    folder = capture(a.count, departure=a.departure, every=a.every, force=a.force)
    print(json.dumps({"folder": str(folder), "problems": len(list(folder.glob("p*.npz")))}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
