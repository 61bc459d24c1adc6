"""Scenarios: a route with speed limits, grade, fixed-time signals and stop signs.

A scenario is a TOML file (the shipped default is ``route19``; see
``ecotai/data/scenarios/route19.toml`` for a commented example). It is loaded
into a frozen :class:`Scenario` and validated at the edge: a malformed file, a
signal beyond the route's end, two signals (or a signal and a stop sign) closer
than ``min_spacing_m``, a non-positive cycle or phase splits that do not fit
the cycle raise one :class:`~ecotai.errors.ConfigError` that names the file,
the field and the allowed range.

Positions are route positions [m]: the distance along the road from the start
of the route. A signal's or a stop sign's ``position_m`` is its *stop line*.
Times are absolute simulation times [s] (the signal programs start at t = 0).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from ecotai.config import check_range, load_dataclass, param, read_toml
from ecotai.errors import ConfigError
from ecotai.paths import SUMO_PREFIX, sumo_file, sumo_homes

MPH = 0.44704
"""One mile per hour [m/s]."""


def _check_step_multiple(source: str, field: str, value: float) -> None:
    """Raise ``ConfigError`` unless ``value`` is a whole number of 0.1 s simulation steps."""
    if abs(round(value * 10) - value * 10) > 1e-6:
        raise ConfigError(source, field, f"{value!r} is not a multiple of the 0.1 s step", "multiples of 0.1 s")


@dataclass(frozen=True)
class Segment:
    """A stretch of road with one speed limit and one grade."""

    start_m: float = param(unit="m", low=0.0)
    """Route position where the segment starts [m]."""
    end_m: float = param(unit="m", low=0.0, low_open=True)
    """Route position where the segment ends [m]."""
    speed_limit_mps: float = param(unit="m/s", low=1.0, high=40.0)
    """Posted speed limit [m/s] (the TOML may give ``speed_limit_mph`` instead)."""
    grade: float = param(0.0, "-", low=-0.08, high=0.08)
    """Road grade, rise over run [-] (+ uphill in the driving direction)."""


@dataclass(frozen=True)
class Phase:
    """One interval of a signal program as the route's movement sees it."""

    duration_s: float = param(unit="s", low=0.0, low_open=True)
    """Duration of the interval [s] (a multiple of the 0.1 s step)."""
    state: str = param(choices=("G", "Y", "R"))
    """The route movement's light during the interval: green, yellow or red."""


def longest_green(phases: tuple[Phase, ...]) -> tuple[float, float]:
    """(green, following yellow) of the longest green window of a program [s], wrapping the cycle."""
    runs: list[list] = []  # merged [state, duration]
    for p in phases:
        if runs and runs[-1][0] == p.state:
            runs[-1][1] += p.duration_s
        else:
            runs.append([p.state, p.duration_s])
    if len(runs) > 1 and runs[0][0] == runs[-1][0]:
        runs[0][1] += runs.pop()[1]
    best = (0.0, 0.0)
    for k, (state, dur) in enumerate(runs):
        if state == "G":
            nxt = runs[(k + 1) % len(runs)]
            yellow = nxt[1] if nxt[0] == "Y" and len(runs) > 1 else 0.0
            best = max(best, (dur, yellow))
    return best


@dataclass(frozen=True)
class Signal:
    """A fixed-time signalized intersection seen from the route.

    The cycle starts with green at ``offset_s``: the cycle position at time t is
    ``(t - offset_s) mod cycle_s``; green covers [0, green_s), yellow
    [green_s, green_s + yellow_s), red the rest.

    A signal taken from a network's own program gives ``phases`` instead (the
    route movement's state through the program, from the program's start at
    ``offset_s``; any number of green windows per cycle). ``cycle_s`` is then
    their sum and ``green_s`` / ``yellow_s`` / ``red_s`` describe the longest
    green window (for checks that need one number). Several signals may share
    one ``tls_id``: one light with several stop lines on the route (a joined
    cluster crossed twice).
    """

    id: str = param(choices=None)
    """Signal name, also the SUMO junction / traffic-light id when the network is built."""
    position_m: float = param(unit="m", low=0.0, low_open=True)
    """Route position of the stop line [m]."""
    cycle_s: float | None = param(None, "s", low=0.0, low_open=True)
    """Cycle length [s] (required without ``phases``; their sum with them)."""
    green_s: float | None = param(None, "s", low=0.0, low_open=True)
    """Green time for the route's direction [s] (required without ``phases``)."""
    yellow_s: float = param(4.0, "s", low=0.0)
    """Yellow (amber) time for the route's direction [s]."""
    red_s: float | None = param(None, "s", low=0.0, low_open=True)
    """Red time for the route's direction [s]; derived as cycle - green - yellow when omitted."""
    offset_s: float = param(0.0, "s", low=0.0)
    """Time at which a cycle starts with green [s], taken modulo the cycle."""
    all_red_s: float = param(2.0, "s", low=0.0, high=10.0)
    """All-red clearance at both ends of the cross street's green [s]."""
    cross_flow_vph: float = param(300.0, "veh/h", low=0.0, high=1800.0)
    """Cross-street traffic in each of its two directions [veh/h]."""
    tls_id: str | None = None
    """SUMO traffic-light id in a user-supplied network (default: ``id``)."""
    program_id: str | None = None
    """programID of the network's program the light runs (user networks; None = the one SUMO runs)."""
    phases: tuple[Phase, ...] = ()
    """The route movement's states through the network's own program (user networks; empty =
    the fixed green/yellow/red split above, which re-times the light)."""

    def __post_init__(self) -> None:
        if self.phases and all(isinstance(p, Phase) for p in self.phases) and self.cycle_s is None \
                and self.green_s is None:
            cyc = sum(p.duration_s for p in self.phases)
            green, yellow = longest_green(self.phases)
            object.__setattr__(self, "cycle_s", cyc)
            object.__setattr__(self, "green_s", green)
            object.__setattr__(self, "yellow_s", yellow)
            object.__setattr__(self, "red_s", cyc - green - yellow)
        if self.red_s is None and isinstance(self.cycle_s, (int, float)) and isinstance(self.green_s, (int, float)):
            object.__setattr__(self, "red_s", self.cycle_s - self.green_s - self.yellow_s)

    def check(self, source: str, prefix: str = "") -> None:
        """Check that the splits fill the cycle and leave a cross-street green."""
        name = f"{prefix}." if prefix else ""
        if self.phases:
            self._check_phases(source, name)
            return
        for attr in ("cycle_s", "green_s"):
            if getattr(self, attr) is None:
                raise ConfigError(source, f"{name}{attr}", "required key is missing (or give phases)")
        if abs(self.green_s + self.yellow_s + self.red_s - self.cycle_s) > 1e-6:
            raise ConfigError(
                source, f"{name}red_s", f"green + yellow + red = {self.green_s + self.yellow_s + self.red_s:g} s "
                f"differs from cycle_s = {self.cycle_s:g} s", "red_s = cycle_s - green_s - yellow_s")
        min_red = 2 * self.all_red_s + self.yellow_s + 5.0
        if self.red_s < min_red:
            raise ConfigError(
                source, f"{name}green_s", f"leaves red_s = {self.red_s:g} s for the cross street",
                f"cycle_s - green_s - yellow_s >= 2 * all_red_s + yellow_s + 5 = {min_red:g} s")
        for attr in ("offset_s", "green_s", "yellow_s", "cycle_s", "all_red_s"):
            _check_step_multiple(source, f"{name}{attr}", getattr(self, attr))

    def _check_phases(self, source: str, name: str) -> None:
        """A network program: whole 0.1 s steps, at least one green, cycle_s = the phases' sum."""
        if not any(p.state == "G" for p in self.phases):
            raise ConfigError(source, f"{name}phases", "no green for the route's movement", "at least one \"G\" phase")
        for k, p in enumerate(self.phases):
            _check_step_multiple(source, f"{name}phases[{k}].duration_s", p.duration_s)
        total = sum(p.duration_s for p in self.phases)
        if abs(total - self.cycle_s) > 1e-6:
            raise ConfigError(source, f"{name}cycle_s", f"{self.cycle_s:g} differs from the phases' sum {total:g}",
                              "omit cycle_s and green_s with phases")
        _check_step_multiple(source, f"{name}offset_s", self.offset_s)


@dataclass(frozen=True)
class StopSign:
    """An all-way stop on the route."""

    id: str = param()
    """Stop-sign name, also the SUMO junction id when the network is built."""
    position_m: float = param(unit="m", low=0.0, low_open=True)
    """Route position of the stop line [m]."""
    cross_flow_vph: float = param(150.0, "veh/h", low=0.0, high=900.0)
    """Cross-street traffic in each of its two directions [veh/h]."""


@dataclass(frozen=True)
class DriverModel:
    """Human-like SUMO driver of the lead car (and of the baseline ego).

    SUMO's car-following model (``IDM`` or ``Krauss``) plus driver imperfection
    as an Ornstein-Uhlenbeck process on the desired-speed factor, drawn from a
    NumPy generator seeded by the scenario seed (never from SUMO's per-lane
    random streams, so the lead's motion cannot depend on the ego's).
    """

    model: str = param("IDM", choices=("IDM", "Krauss"))
    """SUMO car-following model."""
    accel_mps2: float = param(1.6, "m/s^2", low=0.3, high=5.0)
    """Maximum acceleration [m/s^2]."""
    decel_mps2: float = param(2.5, "m/s^2", low=0.5, high=9.0)
    """Comfortable deceleration [m/s^2]."""
    emergency_decel_mps2: float = param(7.5, "m/s^2", low=1.0, high=12.0)
    """Emergency deceleration [m/s^2]."""
    tau_s: float = param(1.4, "s", low=0.3, high=4.0)
    """Desired time headway [s]."""
    min_gap_m: float = param(2.5, "m", low=0.5, high=10.0)
    """Standstill gap [m]."""
    delta: float = param(4.0, "-", low=1.0, high=8.0)
    """IDM acceleration exponent [-]."""
    sigma: float = param(0.0, "-", low=0.0, high=1.0)
    """Krauss dawdling [-]: each step the speed drops by up to sigma * accel * dt; drawn from the trip's
    own NumPy stream (SUMO itself gets sigma 0: its lane RNGs are shared between cars)."""
    action_step_s: float = param(0.5, "s", low=0.1, high=2.0)
    """Reaction / action step length [s] (multiple of the 0.1 s step)."""
    speed_factor: float = param(1.0, "-", low=0.7, high=1.3)
    """Mean desired speed as a fraction of the speed limit [-]."""
    speed_noise_std: float = param(0.04, "-", low=0.0, high=0.2)
    """Standard deviation of the desired-speed factor [-]."""
    speed_noise_tau_s: float = param(12.0, "s", low=0.5, high=300.0)
    """Correlation time of the desired-speed fluctuation [s]."""
    length_m: float = param(4.8, "m", low=2.0, high=20.0)
    """Vehicle length [m]."""
    accel_noise_std_mps2: float = param(0.0, "m/s^2", low=0.0, high=2.0)
    """Stationary standard deviation of an Ornstein-Uhlenbeck acceleration noise added to the
    model's acceleration [m/s^2] (0 = none; the ``idm-noise`` driver sets it)."""
    accel_noise_tau_s: float = param(1.2, "s", low=0.1, high=30.0)
    """Correlation time of the acceleration noise [s]."""


HUMAN_MODELS = ("idm", "idm-noise", "idm-sampled", "krauss")
"""Human-driver models of the lead and the baseline ego (``ecotai.drivers.human_driver``)."""


@dataclass(frozen=True)
class LeadCar:
    """The unconnected, human-driven lead car."""

    enabled: bool = True
    """Whether the lead car runs (tests switch it off to drive the ego alone)."""
    driver: DriverModel = DriverModel()
    """Its driver model."""
    human_model: str = param("idm", choices=HUMAN_MODELS)
    """Which human-driver model drives the lead and the baseline ego: ``idm`` = ``driver`` as given;
    the others derive from it per seed (``ecotai.drivers``)."""


@dataclass(frozen=True)
class Network:
    """Where the SUMO network comes from."""

    net_file: str | None = None
    """An existing .net.xml (relative to the scenario file, or ``sumo:PATH`` = PATH inside the
    installed SUMO, e.g. ``sumo:tools/game/DRT/osm.net.xml``, so a scenario can drive SUMO's own
    example networks without a copy); None = build with netconvert."""
    edges: tuple[str, ...] = ()
    """The route as a list of edge ids of ``net_file`` (required with ``net_file``)."""
    cross_street_length_m: float = param(250.0, "m", low=50.0, high=2000.0)
    """Length of each cross-street arm in a built network [m]."""
    cross_speed_limit_mps: float = param(13.4, "m/s", low=3.0, high=30.0)
    """Speed limit of the cross streets [m/s]."""
    exit_length_m: float = param(400.0, "m", low=0.0, high=2000.0)
    """Road beyond the route's end that the lead car drives on [m] (built networks)."""


@dataclass(frozen=True)
class Traffic:
    """Other traffic of a user network (SUMO's vehicles; the ego and the lead keep their ids)."""

    route_files: tuple[str, ...] = ()
    """The network's own demand: SUMO route files (relative to the scenario file)."""
    additional_files: tuple[str, ...] = ()
    """SUMO additional files (detectors, stops, ...; relative to the scenario file)."""
    cross_flows: bool = True
    """Generate flows on every route light's other approaches at the signal's ``cross_flow_vph``."""
    lane_changes: bool = False
    """Let SUMO change lanes for the ego (SUMO-driven) and the lead; off = both keep the route's driving lane."""


@dataclass(frozen=True)
class Scenario:
    """A complete co-simulation scenario (frozen; see the module docstring)."""

    name: str = param()
    """Scenario name."""
    length_m: float = param(unit="m", low=100.0, high=100_000.0)
    """Route length [m]: the ego's trip ends when its front bumper reaches it."""
    segments: tuple[Segment, ...] = ()
    """Contiguous segments from 0 to length_m."""
    signals: tuple[Signal, ...] = ()
    """Signalized intersections, by position."""
    stop_signs: tuple[StopSign, ...] = ()
    """Stop signs, by position."""
    departures_s: tuple[float, ...] = ()
    """Departure times of the lead car [s]; the ego departs ego_depart_delay_s later."""
    description: str = ""
    """One line about the scenario."""
    ego_depart_delay_s: float = param(2.0, "s", low=0.5, high=30.0)
    """Delay of the ego's departure after the lead's [s]."""
    ego_length_m: float = param(4.6, "m", low=2.0, high=20.0)
    """Length of the ego car in SUMO [m]."""
    v2i_range_m: float = param(300.0, "m", low=0.0, high=2000.0)
    """DSRC range within which a signal's SPaT is received [m]."""
    radar_range_m: float = param(250.0, "m", low=0.0, high=1000.0)
    """Radar range within which the lead's gap and speed are measured [m]."""
    control_period_s: float = param(1.0, "s", low=0.1, high=10.0)
    """Controller update period [s] (multiple of the 0.1 s step)."""
    green_window_horizon_s: float = param(240.0, "s", low=10.0, high=3600.0)
    """How far ahead V2I reports green windows [s]."""
    stop_zone_m: float = param(5.0, "m", low=0.5, high=30.0)
    """A stop counts for a stop sign when made within this distance before its line [m]."""
    stop_speed_mps: float = param(0.1, "m/s", low=0.0, high=1.0)
    """Speed below which the ego counts as stopped [m/s]."""
    min_spacing_m: float = param(30.0, "m", low=1.0, high=1000.0)
    """Minimum distance between two signals / stop signs [m]."""
    max_trip_s: float = param(1800.0, "s", low=10.0, high=86_400.0)
    """Simulated-time limit of one trip after the ego's departure [s]."""
    seed: int = param(0, "-", low=0, high=2**31 - 1)
    """Seed of SUMO and of the drivers' noise."""
    lead: LeadCar = LeadCar()
    """The lead car."""
    human_driver: DriverModel | None = None
    """Driver model of the human-driven baseline ego (and GLOSA's SUMO driver); None = the lead's
    model. Set it when the lead is deliberately unusual (aggressive, noisy, slow), so the baseline
    the eco controller is judged against stays a normal driver."""
    network: Network = Network()
    """Network source."""
    traffic: Traffic = Traffic()
    """Other traffic on a user network."""
    source: str = ""
    """File the scenario was read from (set by the loader)."""

    def validate(self, source: str) -> None:
        """Cross-field checks: contiguous segments, features on the route, spacing."""
        if not self.segments:
            raise ConfigError(source, "segments", "at least one segment is required")
        pos = 0.0
        for i, s in enumerate(self.segments):
            if abs(s.start_m - pos) > 1e-6:
                raise ConfigError(source, f"segments[{i}].start_m", f"{s.start_m:g} leaves a gap or overlap",
                                  f"= {pos:g} (end of the previous segment)")
            if s.end_m <= s.start_m:
                raise ConfigError(source, f"segments[{i}].end_m", f"{s.end_m:g} is not after start_m",
                                  f"> {s.start_m:g}")
            pos = s.end_m
        if abs(pos - self.length_m) > 1e-6:
            raise ConfigError(source, f"segments[{len(self.segments) - 1}].end_m",
                              f"{pos:g} differs from length_m", f"= {self.length_m:g}")
        features: list[tuple[float, str]] = []
        for kind, items in (("signals", self.signals), ("stop_signs", self.stop_signs)):
            for i, f in enumerate(items):
                if f.position_m >= self.length_m:
                    raise ConfigError(source, f"{kind}[{i}].position_m", f"{f.position_m:g} is beyond the route's end",
                                      f"0 < position_m < length_m = {self.length_m:g}")
                if kind == "signals":
                    f.check(source, f"signals[{i}]")
                features.append((f.position_m, f"{kind}[{i}]"))
        features.sort()
        light = {f"signals[{i}]": sig.tls_id or sig.id for i, sig in enumerate(self.signals)}
        for (p0, n0), (p1, n1) in zip(features, features[1:], strict=False):
            if n0 in light and light[n0] == light.get(n1):
                continue  # stop lines of one light (a joined cluster crossed twice)
            if p1 - p0 < self.min_spacing_m:
                raise ConfigError(source, f"{n1}.position_m", f"{p1:g} overlaps {n0} at {p0:g}",
                                  f"at least min_spacing_m = {self.min_spacing_m:g} m apart")
        ids = [f.id for f in (*self.signals, *self.stop_signs)]
        if len(set(ids)) != len(ids):
            raise ConfigError(source, "signals/stop_signs.id", "ids are not unique")
        if not self.departures_s:
            raise ConfigError(source, "departures_s", "at least one departure time is required")
        if any(d < 0 for d in self.departures_s):
            raise ConfigError(source, "departures_s", "negative departure time", ">= 0")
        _check_step_multiple(source, "control_period_s", self.control_period_s)
        _check_step_multiple(source, "ego_depart_delay_s", self.ego_depart_delay_s)
        _check_step_multiple(source, "lead.driver.action_step_s", self.lead.driver.action_step_s)
        if self.network.net_file is not None and not self.network.edges:
            raise ConfigError(source, "network.edges", "required with network.net_file",
                              "the route as a list of edge ids")

    # -- lookups -----------------------------------------------------------------
    def segment_at(self, position_m: float) -> Segment:
        """The segment containing ``position_m`` (clamped to the route)."""
        for s in self.segments:
            if position_m < s.end_m:
                return s
        return self.segments[-1]

    def speed_limit_at(self, position_m: float) -> float:
        """Posted speed limit at a route position [m/s]."""
        return self.segment_at(position_m).speed_limit_mps

    def grade_at(self, position_m: float) -> float:
        """Road grade at a route position [-]."""
        return self.segment_at(position_m).grade

    def elevation_at(self, position_m: float) -> float:
        """Road elevation relative to the start [m] (integral of the grade)."""
        z = 0.0
        for s in self.segments:
            if position_m <= s.start_m:
                break
            z += s.grade * (min(position_m, s.end_m) - s.start_m)
        return z

    def human_driver_model(self) -> DriverModel:
        """The human driver of the baseline ego: ``human_driver``, else the lead's model."""
        return self.human_driver if self.human_driver is not None else self.lead.driver

    def departure_s(self, departure_index: int) -> float:
        """Lead departure time of ``departure_index`` [s]; a bad index raises ``ConfigError``."""
        if not 0 <= departure_index < len(self.departures_s):
            raise ConfigError(self.source or self.name, "departure", f"{departure_index} is not a departure index",
                              f"0 .. {len(self.departures_s) - 1}")
        return self.departures_s[departure_index]

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (JSON-ready)."""
        return dataclasses.asdict(self)

    def content_hash(self) -> str:
        """SHA-256 of the scenario's content (without its source path)."""
        d = self.to_dict()
        d.pop("source", None)
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


def _check_mph(source: str, field: str, mph: float) -> None:
    """Range-check a limit given in mph against ``Segment.speed_limit_mps``'s range, in mph,
    so that the error names the field the user wrote."""
    meta = {f.name: f.metadata for f in dataclasses.fields(Segment)}["speed_limit_mps"]
    mps = mph * MPH
    if not check_range(mps, meta):
        allowed = f"{meta['low'] / MPH:.1f} mph <= {field.rsplit('.', 1)[-1]} <= {meta['high'] / MPH:.1f} mph"
        raise ConfigError(source, field, f"{mph:g} mph is out of range", allowed)


def _preprocess(raw: dict[str, Any], source: str) -> dict[str, Any]:
    """Accept ``speed_limit_mph`` in segments (converted to m/s)."""
    raw = dict(raw)
    segs = raw.get("segments")
    if isinstance(segs, list):
        out = []
        for i, s in enumerate(segs):
            if isinstance(s, dict) and "speed_limit_mph" in s:
                s = dict(s)
                if "speed_limit_mps" in s:
                    raise ConfigError(source, f"segments[{i}]", "give speed_limit_mps or speed_limit_mph, not both")
                mph = s.pop("speed_limit_mph")
                if isinstance(mph, bool) or not isinstance(mph, (int, float)):
                    raise ConfigError(source, f"segments[{i}].speed_limit_mph", f"expected a number, got {mph!r}")
                _check_mph(source, f"segments[{i}].speed_limit_mph", float(mph))
                s["speed_limit_mps"] = float(mph) * MPH
            out.append(s)
        raw["segments"] = out
    return raw


SUITE_PREFIX = "suite/"
"""Name prefix of the scenario suite (``load_scenario("suite/short_greens")``)."""


def _scenario_root():
    return resources.files("ecotai") / "data" / "scenarios"


def shipped_scenarios() -> list[str]:
    """Names of the scenarios shipped in ``ecotai/data/scenarios`` (the suite not included)."""
    return sorted(p.name[:-5] for p in _scenario_root().iterdir() if p.name.endswith(".toml"))


def suite_scenarios() -> list[str]:
    """Names of the scenario suite (``ecotai/data/scenarios/suite/*.toml``), as ``suite/NAME``."""
    root = _scenario_root() / "suite"
    if not root.is_dir():
        return []
    return sorted(SUITE_PREFIX + p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def scenario_path(name_or_path: str | Path) -> Path:
    """Resolve a shipped scenario name (``route19``, ``suite/NAME``) or a path to a TOML file.

    A directory, an unknown shipped name or an unknown suite name raises ``ConfigError``
    (the latter two list the shipped names).
    """
    text = str(name_or_path)
    p = Path(name_or_path)
    if p.is_dir():
        raise ConfigError(text, "--scenario", "is a directory, not a scenario file",
                          "a .toml file, or one of " + ", ".join(shipped_scenarios() + suite_scenarios()))
    if text.startswith(SUITE_PREFIX) and not p.exists():
        ref = _scenario_root() / "suite" / f"{text[len(SUITE_PREFIX):]}.toml"
        if not ref.is_file():
            raise ConfigError("--scenario", "name", f"{text!r} is not a suite scenario",
                              "one of " + ", ".join(suite_scenarios()))
        return Path(str(ref))
    if p.suffix == ".toml" or p.exists() or "/" in text:
        return p
    ref = _scenario_root() / f"{text}.toml"
    if not ref.is_file():
        raise ConfigError("--scenario", "name", f"{text!r} is neither a file nor a shipped scenario",
                          "a .toml path or one of " + ", ".join(shipped_scenarios() + suite_scenarios()))
    return Path(str(ref))


def load_scenario(name_or_path: str | Path = "route19") -> Scenario:
    """Load and validate a scenario by shipped name (``"route19"``) or TOML path."""
    path = scenario_path(name_or_path)
    src = str(path)
    raw = _preprocess(read_toml(path), src)
    raw.setdefault("name", path.stem)
    if "source" in raw:
        raise ConfigError(src, "source", "unknown key")
    scen = load_dataclass(Scenario, raw, source=src)
    scen = dataclasses.replace(
        scen,
        source=src,
        signals=tuple(sorted(scen.signals, key=lambda s: s.position_m)),
        stop_signs=tuple(sorted(scen.stop_signs, key=lambda s: s.position_m)),
    )
    if scen.network.net_file is not None:
        name = scen.network.net_file
        if name.startswith(SUMO_PREFIX):
            rel = name[len(SUMO_PREFIX):].lstrip("/")
            net = sumo_file(rel)
            if net is None:
                tried = ", ".join(str(h) for h in sumo_homes()) or "no SUMO installation found"
                raise ConfigError(src, "network.net_file", f"{rel} is not in the installed SUMO ({tried})",
                                  "a path relative to SUMO_HOME, e.g. sumo:tools/game/DRT/osm.net.xml")
        else:
            net = Path(name)
            if not net.is_absolute():
                net = (path.parent / net).resolve()
        if not net.is_file():
            raise ConfigError(src, "network.net_file", f"{net} does not exist")
        scen = dataclasses.replace(scen, network=dataclasses.replace(scen.network, net_file=str(net)))
    files = {}
    for kind in ("route_files", "additional_files"):
        out = []
        for i, f in enumerate(getattr(scen.traffic, kind)):
            q = Path(f) if Path(f).is_absolute() else (path.parent / f).resolve()
            if not q.is_file():
                raise ConfigError(src, f"traffic.{kind}[{i}]", f"{q} does not exist")
            out.append(str(q))
        files[kind] = tuple(out)
    if any(files.values()):
        scen = dataclasses.replace(scen, traffic=dataclasses.replace(scen.traffic, **files))
    return scen
