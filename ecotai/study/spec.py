"""A study file (TOML) and the trips it enumerates.

```toml
[study]
name = "route19-mc"
scenarios = ["route19"]            # shipped names, TOML files (relative to the study file), or "suite"
departures = [0, 1, 2, 3, 4]       # departure indices of every scenario
seeds = { count = 100 }            # or a list of ints
drivers = ["idm", "krauss"]        # human-driver models (ecotai.drivers)
runs = ["baseline", "eco:cv", "eco:gru"]

[overrides."eco:cv"]               # optional, per run
seeds = { count = 20 }             # this run on the first 20 seeds only
problem = { gamma = 0.9 }          # eco runs: EcoSettings fields; others: controller options
```

Every (scenario, departure, seed, driver, run) is one :class:`Trip`. Its SUMO
seed (:func:`trip_seed`) is derived from (scenario, departure, seed, driver)
only, so the baseline and the eco trips of the same coordinates see the same
lead and cross traffic, and a trip's result does not depend on the engine, the
number of workers or the order. :func:`settings_hash` identifies the study's
settings (a results folder keeps it; ``--resume`` refuses another one's).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ecotai.config import read_toml
from ecotai.errors import ConfigError
from ecotai.scenario import (
    HUMAN_MODELS,
    Scenario,
    load_scenario,
    shipped_scenarios,
    suite_scenarios,
)

STUDY_KEYS = ("name", "scenarios", "departures", "seeds", "drivers", "runs")
#: eco predictors a run may name (``eco:<predictor>``)
ECO_PREDICTORS = ("cv", "ca", "gru", "oracle")
SEED_MAX = 2**31 - 1


@dataclass(frozen=True)
class Trip:
    """One trip of a study: its coordinates, the run's options and its derived SUMO seed."""

    scenario: str
    """Scenario name (as in the scenario file)."""
    scenario_ref: str
    """What ``load_scenario`` reads: a shipped name or an absolute TOML path."""
    departure: int
    """Departure index."""
    seed: int
    """Study seed (coordinate)."""
    driver: str
    """Human-driver model of the lead and the baseline ego."""
    controller: str
    """Controller name."""
    predictor: str | None
    """Lead predictor of an eco run (None otherwise)."""
    overrides: tuple[tuple[str, str], ...] = ()
    """The run's settings as (key, JSON value) pairs (hashable, picklable)."""
    trip_seed: int = 0
    """SUMO / noise seed of the trip, from (scenario, departure, seed, driver)."""

    @property
    def key(self) -> str:
        """Unique id of the trip in a study."""
        return trip_key(self.scenario, self.departure, self.seed, self.driver, self.controller, self.predictor)

    @property
    def run(self) -> str:
        """``baseline`` / ``eco:gru`` style run name."""
        return self.controller if self.predictor is None else f"{self.controller}:{self.predictor}"

    def options(self) -> dict[str, Any]:
        """The run's overrides as a dict."""
        return {k: json.loads(v) for k, v in self.overrides}


def trip_key(scenario: str, departure: int, seed: int, driver: str, controller: str, predictor: str | None) -> str:
    """``scenario|departure|seed|driver|controller|predictor`` (predictor '' when None)."""
    return f"{scenario}|{int(departure)}|{int(seed)}|{driver}|{controller}|{predictor or ''}"


def trip_seed(scenario: str, departure: int, seed: int, driver: str) -> int:
    """The trip's SUMO / noise seed: SHA-256 of its coordinates (never of the worker), in 1 .. 2**31 - 2."""
    h = hashlib.sha256(f"{scenario}|{int(departure)}|{int(seed)}|{driver}".encode()).digest()
    return 1 + int.from_bytes(h[:8], "big") % (SEED_MAX - 1)


@dataclass(frozen=True)
class StudySpec:
    """A validated study file."""

    name: str
    source: str
    scenarios: tuple[Scenario, ...]
    scenario_refs: tuple[str, ...]
    departures: tuple[int, ...]
    seeds: tuple[int, ...]
    drivers: tuple[str, ...]
    runs: tuple[tuple[str, str | None], ...]
    overrides: dict[str, dict[str, Any]] = field(default_factory=dict)

    def trips(self) -> list[Trip]:
        """Every trip, in (scenario, driver, seed, departure, run) order."""
        out = []
        for scen, ref in zip(self.scenarios, self.scenario_refs, strict=True):
            for driver in self.drivers:
                for seed in self.seeds:
                    for dep in self.departures:
                        ts = trip_seed(scen.name, dep, seed, driver)
                        for ctrl, pred in self.runs:
                            run = ctrl if pred is None else f"{ctrl}:{pred}"
                            opts = dict(self.overrides.get(run, {}))
                            run_seeds = opts.pop("seeds", None)
                            if run_seeds is not None and seed not in run_seeds:
                                continue
                            ov = tuple(sorted((k, json.dumps(v, sort_keys=True)) for k, v in opts.items()))
                            out.append(Trip(scen.name, ref, dep, seed, driver, ctrl, pred, ov, ts))
        return out

    def settings(self) -> dict[str, Any]:
        """Everything that determines the trips' results (for the settings hash)."""
        return {"name": self.name, "scenarios": {s.name: s.content_hash() for s in self.scenarios},
                "departures": list(self.departures), "seeds": list(self.seeds), "drivers": list(self.drivers),
                "runs": [list(r) for r in self.runs], "overrides": self.overrides}

    def settings_hash(self) -> str:
        """SHA-256 (16 hex digits) of :meth:`settings`."""
        return hashlib.sha256(json.dumps(self.settings(), sort_keys=True).encode()).hexdigest()[:16]


def _list(src: str, key: str, value: Any, kind: type) -> list:
    if not isinstance(value, list) or not all(isinstance(v, kind) and not isinstance(v, bool) for v in value):
        raise ConfigError(src, f"study.{key}", f"{value!r} is not a list of {kind.__name__}")
    if not value:
        raise ConfigError(src, f"study.{key}", "is empty: the study has no trips", "at least one entry")
    if len(set(value)) != len(value):
        raise ConfigError(src, f"study.{key}", "has duplicate entries")
    return value


def _seeds(src: str, key: str, value: Any) -> tuple[int, ...]:
    if isinstance(value, dict):
        if set(value) != {"count"}:
            raise ConfigError(src, key, f"{value!r}: a table needs exactly the key count", "{ count = N } or a list")
        n = value["count"]
        if not isinstance(n, int) or isinstance(n, bool) or n < 1:
            raise ConfigError(src, f"{key}.count", f"{n!r} is not a positive integer (an empty product)", ">= 1")
        return tuple(range(n))
    if not isinstance(value, list) or not all(isinstance(s, int) and not isinstance(s, bool) for s in value):
        raise ConfigError(src, key, f"{value!r} is not a list of ints", "{ count = N } or a list")
    if not value:
        raise ConfigError(src, key, "is empty: the study has no trips", "at least one seed")
    if len(set(value)) != len(value) or any(s < 0 for s in value):
        raise ConfigError(src, key, "has duplicate or negative seeds", "distinct seeds >= 0")
    return tuple(value)


def _scenarios(src: str, base: Path, names: list[str]) -> tuple[tuple[Scenario, ...], tuple[str, ...]]:
    shipped, suite = shipped_scenarios(), suite_scenarios()
    refs: list[str] = []
    for n in names:
        refs += suite if n == "suite" else [n]
    scens, out_refs = [], []
    for r in refs:
        if r in shipped or r in suite:
            ref = r
        elif r.endswith(".toml") or "/" in r:
            p = Path(r) if Path(r).is_absolute() else base / r
            if not p.is_file():
                raise ConfigError(src, "study.scenarios", f"{r!r}: no such scenario file")
            ref = str(p.resolve())
        else:
            raise ConfigError(src, "study.scenarios", f"{r!r} is not a shipped scenario or a .toml file",
                              "one of " + ", ".join(shipped + suite)
                              + ", 'suite' (all of suite/*) or a path")
        scens.append(load_scenario(ref))
        out_refs.append(ref)
    names_seen = [s.name for s in scens]
    if len(set(names_seen)) != len(names_seen):
        raise ConfigError(src, "study.scenarios", "two scenarios have the same name")
    return tuple(scens), tuple(out_refs)


def _runs(src: str, names: list[str]) -> tuple[tuple[str, str | None], ...]:
    from ecotai.controllers import CONTROLLERS

    out = []
    for r in names:
        ctrl, _, pred = r.partition(":")
        if ctrl not in CONTROLLERS:
            raise ConfigError(src, "study.runs", f"{r!r}: {ctrl!r} is not a controller",
                              "one of " + ", ".join(CONTROLLERS) + " (eco as eco:<predictor>)")
        if ctrl == "eco":
            if pred not in ECO_PREDICTORS:
                raise ConfigError(src, "study.runs", f"{r!r} names no eco predictor",
                                  "eco:" + ", eco:".join(ECO_PREDICTORS))
        elif pred:
            raise ConfigError(src, "study.runs", f"{r!r}: {ctrl} takes no predictor", ctrl)
        out.append((ctrl, pred or None))
    if ("baseline", None) not in out:
        raise ConfigError(src, "study.runs", "has no baseline run (the savings are paired against it)",
                          "include 'baseline'")
    return tuple(out)


def _overrides(src: str, raw: Any, runs, seeds: tuple[int, ...]) -> dict[str, dict[str, Any]]:
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise ConfigError(src, "overrides", "is not a table of runs")
    names = {c if p is None else f"{c}:{p}" for c, p in runs}
    out = {}
    for run, opts in raw.items():
        if run not in names:
            raise ConfigError(src, f"overrides.{run}", "names no run of the study", "one of " + ", ".join(sorted(names)))
        if not isinstance(opts, dict):
            raise ConfigError(src, f"overrides.{run}", "is not a table")
        opts = dict(opts)
        if "seeds" in opts:
            sub = _seeds(src, f"overrides.{run}.seeds", opts["seeds"])
            if not set(sub) <= set(seeds):
                raise ConfigError(src, f"overrides.{run}.seeds", "has seeds outside study.seeds")
            if run == "baseline":
                raise ConfigError(src, "overrides.baseline.seeds", "the baseline runs on every seed")
            opts["seeds"] = list(sub)
        check_run_options(run, {k: v for k, v in opts.items() if k != "seeds"}, f"{src}: overrides.{run}")
        out[run] = opts
    return out


def check_run_options(run: str, opts: dict[str, Any], source: str) -> None:
    """Build the run's controller once so that a bad override fails before any trip starts."""
    build_controller(run, opts, source)


def build_controller(run: str, opts: dict[str, Any], source: str = "overrides"):
    """The controller of ``run`` (``baseline``, ``eco:gru``, ...) with its override options."""
    from ecotai.controllers import make_controller

    ctrl, _, pred = run.partition(":")
    if ctrl == "eco":
        from ecotai.config import load_dataclass
        from ecotai.controllers.eco import EcoSettings

        settings = load_dataclass(EcoSettings, opts, source=source)
        return make_controller("eco", predictor=pred, settings=settings)
    return make_controller(ctrl, **opts)


def baseline_eco_study_toml(name: str, scenarios) -> str:
    """The text of a study file that runs the baseline and eco + GRU-ED on every scenario file in
    ``scenarios`` (absolute paths), departures 0 and 1, one seed, the IDM driver (what the
    scripts that write scenario sets — shifted suite offsets, generated networks — put beside them)."""
    listed = ", ".join(f'"{p}"' for p in scenarios)
    return (f'[study]\nname = "{name}"\nscenarios = [{listed}]\ndepartures = [0, 1]\n'
            f'seeds = {{ count = 1 }}\ndrivers = ["idm"]\nruns = ["baseline", "eco:gru"]\n')


def load_study(path: str | Path) -> StudySpec:
    """Read and validate a study file (any bad entry raises ``ConfigError`` naming the file and the field)."""
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise ConfigError(src, "file", "does not exist")
    raw = read_toml(path)
    unknown = sorted(set(raw) - {"study", "overrides"})
    if unknown:
        raise ConfigError(src, unknown[0], "unknown key", "study, overrides")
    st = raw.get("study")
    if not isinstance(st, dict):
        raise ConfigError(src, "study", "the [study] table is missing")
    unknown = sorted(set(st) - set(STUDY_KEYS))
    if unknown:
        raise ConfigError(src, f"study.{unknown[0]}", "unknown key", "one of " + ", ".join(STUDY_KEYS))
    missing = [k for k in STUDY_KEYS if k not in st and k != "name"]
    if missing:
        raise ConfigError(src, f"study.{missing[0]}", "required key is missing")
    name = st.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise ConfigError(src, "study.name", f"{name!r} is not a name")
    scens, refs = _scenarios(src, path.parent, _list(src, "scenarios", st["scenarios"], str))
    deps = _list(src, "departures", st["departures"], int)
    for s in scens:
        for d in deps:
            if not 0 <= d < len(s.departures_s):
                raise ConfigError(src, "study.departures", f"{d} is not a departure of scenario {s.name!r}",
                                  f"0 .. {len(s.departures_s) - 1}")
    seeds = _seeds(src, "study.seeds", st["seeds"])
    drivers = _list(src, "drivers", st["drivers"], str)
    for d in drivers:
        if d not in HUMAN_MODELS:
            raise ConfigError(src, "study.drivers", f"{d!r} is not a human-driver model", "one of " + ", ".join(HUMAN_MODELS))
    runs = _runs(src, _list(src, "runs", st["runs"], str))
    overrides = _overrides(src, raw.get("overrides"), runs, seeds)
    return StudySpec(name, src, scens, refs, tuple(deps), seeds, tuple(drivers), runs, overrides)
