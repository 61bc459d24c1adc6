"""One study trip as a result row (runs inside whatever worker the engine chose).

The row holds the trip's coordinates, every key of ``ecotai simulate --json``
(its ``status`` renamed ``sim_status``), ``trip_seed``, ``settings_hash``,
``code_version``, ``wall_s`` and ``status``: ``ok`` for a completed trip, else
the one-line reason (an error, or a trip that did not arrive). Nothing in it
depends on the worker except the timing keys (:data:`TIMING_KEYS`).
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import time
from pathlib import Path
from typing import Any

from ecotai.study.results import table_value
from ecotai.study.spec import Trip, build_controller

COORDINATES = ("scenario", "departure", "seed", "driver", "controller", "predictor")
#: keys measured in wall-clock time (they differ between runs of the same trip)
TIMING_KEYS = ("wall_s", "mean_solve_ms", "max_solve_ms", "mpc_solve_ms_median", "mpc_solve_ms_p95",
               "longterm_solve_s")
_SCENARIOS: dict[str, Any] = {}


def code_version() -> str:
    """``ecotai <version>`` plus the git commit (``+dirty`` with uncommitted changes) when in a checkout."""
    from ecotai import __version__

    root = Path(__file__).resolve().parents[2]
    try:
        rev = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"], capture_output=True,
                             text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        rev, dirty = "", ""
    return f"ecotai {__version__}" + (f" {rev}{'+dirty' if dirty else ''}" if rev else "")


def trip_scenario(trip: Trip):
    """The trip's scenario: the study scenario with its human-driver model and the trip's seed."""
    from ecotai.drivers import with_human_model
    from ecotai.scenario import load_scenario

    if trip.scenario_ref not in _SCENARIOS:
        _SCENARIOS[trip.scenario_ref] = load_scenario(trip.scenario_ref)
    scen = with_human_model(_SCENARIOS[trip.scenario_ref], trip.driver)
    return dataclasses.replace(scen, seed=trip.trip_seed)


def _row(trip: Trip, settings_hash: str, version: str) -> dict[str, Any]:
    return {"key": trip.key, "scenario": trip.scenario, "departure": trip.departure, "seed": trip.seed,
            "driver": trip.driver, "controller": trip.controller, "predictor": trip.predictor,
            "trip_seed": trip.trip_seed, "settings_hash": settings_hash, "code_version": version}


def run_trip(trip: Trip, settings_hash: str, version: str, wall_limit_s: float = 1800.0) -> dict[str, Any]:
    """Run one trip; never raises for a failed trip (the row's ``status`` says why)."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    row = _row(trip, settings_hash, version)
    t0 = time.monotonic()
    try:
        import torch

        torch.set_num_threads(1)
        from ecotai.compare import run_controller

        scen = trip_scenario(trip)
        ctrl = build_controller(trip.run, trip.options(), f"overrides.{trip.run}")
        summary = run_controller(scen, ctrl, trip.departure, wall_limit_s=wall_limit_s)
        for k, v in summary.items():
            if k.startswith("_") or k in row:
                continue
            row["sim_status" if k == "status" else k] = v
        row["status"] = "ok" if summary.get("completed") else f"not completed: {summary.get('status')}"
    except Exception as exc:  # noqa: BLE001 - a failed trip is recorded and the study goes on
        row["status"] = f"error: {type(exc).__name__}: {' '.join(str(exc).split())}"
    row["wall_s"] = time.monotonic() - t0
    return {k: table_value(v) for k, v in row.items()}  # the values the table stores and reads back
