"""Where the default trip's wall time goes: seconds per part, for one or two code trees.

Runs ``ecotai simulate --no-record`` 's default trip (route19, eco + GRU-ED,
departure 0) in a subprocess per tree and times, by wrapping the functions at
class/module level (no edits to the code under test):

- ``dp_solve``: ``Planner.solve`` (before issue 14: ``ShortTermMpc.solve_problem``), the short-term backward sweep;
- ``problem_build``: ``Planner.build`` (``ShortTermMpc.build``): short-term tables, windows, lead arrays;
- ``rollout``: the MPC's forward pass (the kernels' rollout; before: ``ecotai.mpc.rollout``);
- ``predictor``: ``EcoController._forecast`` (GRU-ED call and the forecast it builds);
- ``controller_other``: the rest of ``EcoController.command`` (tracking, safety, stop logic);
- ``controller_setup``: ``EcoController.reset`` (long-term DP, predictor load);
- ``plant``: ``EgoVehicle.step`` (powertrain and driver model steps);
- ``sumo``: every ``libsumo`` call (``simulationStep`` and the ``vehicle``, ``simulation``,
  ``trafficlight``, ``lane``, ``edge`` getters/setters);
- ``recording``: ``SimLogger.step`` (0 with ``--no-record``);
- ``other``: the trip's wall time minus the parts (the loop, sensors, monitors, trace).

Wrapping costs ~1 µs per call (~150 k libsumo calls: ~0.2 s). ``--repo A --repo B``
times trees in the same run (a base commit checked out with ``git worktree add``);
ratios are only meaningful within one run (the machine may be shared).

    python benchmarks/trip_profile.py --json
    git worktree add /tmp/base4902229 4902229
    python benchmarks/trip_profile.py --repo /tmp/base4902229 --repo . --json
"""

from __future__ import annotations

import argparse
import functools
import importlib.util
import json
import os
import subprocess
import sys
import time
from pathlib import Path

SUMO_GROUPS = ("vehicle", "simulation", "trafficlight", "lane", "edge")


def use_tree(root: Path) -> None:
    """Import ``ecotai`` (and its mapped subpackages) from the checkout ``root``."""
    root = root.resolve()
    sys.path.insert(0, str(root))
    import ecotai

    assert Path(ecotai.__file__).resolve().parent == root / "ecotai", ecotai.__file__
    for sub in ("kernels", "predictor", "cli"):
        spec = importlib.util.spec_from_file_location(f"ecotai.{sub}", root / sub / "__init__.py",
                                                      submodule_search_locations=[str(root / sub)])
        mod = importlib.util.module_from_spec(spec)
        sys.modules[f"ecotai.{sub}"] = mod
        spec.loader.exec_module(mod)
        setattr(ecotai, sub, mod)


class Timers:
    """Inclusive seconds and call counts per name."""

    def __init__(self):
        self.s: dict[str, float] = {}
        self.n: dict[str, int] = {}

    def wrap(self, owner, attr: str, name: str) -> None:
        fn = getattr(owner, attr)
        if isinstance(owner, type) and isinstance(owner.__dict__.get(attr), staticmethod):
            fn = owner.__dict__[attr].__func__

        @functools.wraps(fn)
        def timed(*a, **kw):
            t0 = time.perf_counter()
            try:
                return fn(*a, **kw)
            finally:
                self.s[name] = self.s.get(name, 0.0) + time.perf_counter() - t0
                self.n[name] = self.n.get(name, 0) + 1

        if isinstance(owner, type) and isinstance(owner.__dict__.get(attr), staticmethod):
            setattr(owner, attr, staticmethod(timed))
        else:
            setattr(owner, attr, timed)


def run_one(departure: int, predictor: str) -> dict:
    """Time one trip in this process (the tree already on sys.path)."""
    from ecotai.compare import run_controller
    from ecotai.controllers import make_controller
    from ecotai.controllers.eco import EcoController
    from ecotai.scenario import load_scenario
    from ecotai.sim import build_network
    from ecotai.sim.sumo import import_libsumo
    from ecotai.vehicle import EgoVehicle

    tm = Timers()
    try:  # the planner -> tracker -> supervisor layout (issue 14)
        import ecotai.control.planner as planner
        from ecotai.control.forecast import Forecaster

        tm.wrap(planner.Planner, "solve", "dp_solve")
        tm.wrap(planner.Planner, "build", "problem_build")
        tm.wrap(planner, "rollout", "rollout")
        tm.wrap(Forecaster, "forecast", "predictor")
    except ImportError:  # the layout before it (commit 4902229): ecotai.mpc
        import ecotai.mpc as mpc

        tm.wrap(mpc.ShortTermMpc, "solve_problem", "dp_solve")
        tm.wrap(mpc.ShortTermMpc, "build", "problem_build")
        tm.wrap(mpc, "rollout", "rollout")
        tm.wrap(EcoController, "_forecast", "predictor")
    tm.wrap(EcoController, "command", "command")
    tm.wrap(EcoController, "reset", "controller_setup")
    tm.wrap(EgoVehicle, "step", "plant")
    try:
        from ecotai.record import SimLogger

        tm.wrap(SimLogger, "step", "recording")
    except ImportError:  # pragma: no cover
        pass
    ls = import_libsumo()
    tm.wrap(ls, "simulationStep", "sumo")
    for group in SUMO_GROUPS:
        cls = getattr(ls, group)
        for attr in dir(cls):
            if attr.startswith(("get", "set")) and callable(getattr(cls, attr)):
                tm.wrap(cls, attr, "sumo")
    scen = load_scenario("route19")
    rm = build_network(scen)
    ctrl = make_controller("eco", predictor=predictor)
    t0 = time.perf_counter()
    summary = run_controller(scen, ctrl, departure, recorder=None, progress=False, network=rm)
    total = time.perf_counter() - t0
    s = tm.s
    parts = {
        "dp_solve": s.get("dp_solve", 0.0),
        "problem_build": s.get("problem_build", 0.0),
        "rollout": s.get("rollout", 0.0),
        "predictor": s.get("predictor", 0.0),
        "controller_setup": s.get("controller_setup", 0.0),
        "plant": s.get("plant", 0.0),
        "sumo": s.get("sumo", 0.0),
        "recording": s.get("recording", 0.0),
    }
    # build/solve/rollout/predictor run inside command (plan is called from command)
    parts["controller_other"] = max(0.0, s.get("command", 0.0) - parts["dp_solve"] - parts["problem_build"]
                                    - parts["rollout"] - parts["predictor"])
    parts["other"] = max(0.0, total - sum(parts.values()))
    return {"total_s": round(total, 2), "parts_s": {k: round(v, 2) for k, v in parts.items()},
            "calls": {"dp_solve": tm.n.get("dp_solve", 0), "sumo": tm.n.get("sumo", 0),
                      "plant": tm.n.get("plant", 0)},
            "fuel_g": summary.get("fuel_g"), "travel_time_s": summary.get("travel_time_s"),
            "mpc_solve_ms_median": summary.get("mpc_solve_ms_median")}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repo", action="append", type=Path, help="code tree to time (repeatable; default: this one)")
    ap.add_argument("--departure", type=int, default=0)
    ap.add_argument("--predictor", default="gru")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--one", type=Path, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.one:
        use_tree(a.one)
        print(json.dumps(run_one(a.departure, a.predictor)))
        return 0
    repos = a.repo or [Path(__file__).resolve().parents[1]]
    rows = []
    info = {"cpu_count": os.cpu_count(), "loadavg_start": os.getloadavg()[0]}
    for r in repos:
        print(f"[trip_profile] {r} ...", file=sys.stderr, flush=True)
        out = subprocess.run([sys.executable, __file__, "--one", str(r), "--departure", str(a.departure),
                              "--predictor", a.predictor], capture_output=True, text=True)
        if out.returncode != 0:
            rows.append({"repo": str(r), "error": out.stderr.strip().splitlines()[-3:]})
            continue
        rows.append({"repo": str(r), **json.loads(out.stdout.strip().splitlines()[-1])})
    info["loadavg_end"] = os.getloadavg()[0]
    if len(rows) > 1 and all("total_s" in x for x in rows):
        base = rows[0]
        for x in rows[1:]:
            x["speedup_vs_first"] = round(base["total_s"] / x["total_s"], 2)
            if base.get("fuel_g") and x.get("fuel_g"):
                x["fuel_change_pct_vs_first"] = round(100 * (x["fuel_g"] / base["fuel_g"] - 1), 3)
    res = {"trip": {"scenario": "route19", "controller": "eco", "predictor": a.predictor,
                    "departure": a.departure}, "rows": rows, "machine": info}
    if a.json:
        print(json.dumps(res, indent=2))
    else:
        for x in rows:
            print(x)
    return 0


if __name__ == "__main__":
    sys.exit(main())
