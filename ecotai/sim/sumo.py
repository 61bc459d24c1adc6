"""Starting and stopping libsumo, and the demand (route) file of one trip.

Only one SUMO simulation can run in a process at a time (libsumo is a
singleton); :func:`sumo_session` starts it, yields the ``libsumo`` module and
always closes it, so a second run in the same process starts cleanly.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import sys
from collections.abc import Iterator
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from ecotai.drivers import human_driver
from ecotai.errors import EcotaiError
from ecotai.scenario import DriverModel, Scenario
from ecotai.sim.network import RouteMap, find_binary

STEP_S = 0.1
"""SUMO step length [s]."""
LEAD_ID = "lead"
EGO_ID = "ego"
SPEED_MODE_PLANT = 32
"""Speed mode of a plant-driven ego: no safe-speed, acceleration, right-of-way or red-light checks."""


class SimulationError(EcotaiError):
    """SUMO failed or could not start; the message says when and why."""

    def __init__(self, message: str, result=None):
        super().__init__(message)
        self.result = result


def import_libsumo():
    """The ``libsumo`` module, or a clear error when it is missing."""
    try:
        # libsumo prints a pyarrow version warning on stdout at import: keep stdout clean for --json
        with contextlib.redirect_stdout(sys.stderr):
            import libsumo
    except ImportError as exc:
        raise EcotaiError(f"libsumo is not installed ({exc}); `pip install libsumo eclipse-sumo`") from None
    return libsumo


def sumo_error_types() -> tuple[type[BaseException], ...]:
    """Exception types raised by libsumo."""
    ls = import_libsumo()
    return tuple(t for t in (getattr(ls, "TraCIException", None), getattr(ls, "FatalTraCIError", None)) if t)


def _vtype(vid: str, d: DriverModel, *, length_m: float, max_speed: float = 60.0, extra: str = "") -> str:
    attrs = {
        "id": vid, "carFollowModel": d.model, "accel": d.accel_mps2, "decel": d.decel_mps2,
        "emergencyDecel": d.emergency_decel_mps2, "apparentDecel": d.decel_mps2, "tau": d.tau_s,
        "minGap": d.min_gap_m, "length": length_m, "maxSpeed": max_speed, "speedFactor": d.speed_factor,
        "speedDev": 0.0, "actionStepLength": d.action_step_s,
    }
    if d.model == "IDM":
        attrs["delta"] = d.delta
    else:
        attrs["sigma"] = 0.0  # dawdling comes from the trip's own stream (DriverNoise), never SUMO's RNG
    body = " ".join(f"{k}={quoteattr(str(v))}" for k, v in attrs.items())
    return f"  <vType {body}{extra}/>"


CROSS_DRIVER = DriverModel(accel_mps2=2.0, decel_mps2=3.0, tau_s=1.2, speed_noise_std=0.0, length_m=4.5)
"""Driver of the cross-street traffic (deterministic IDM)."""
PLANT_DRIVER = DriverModel(accel_mps2=5.0, decel_mps2=9.0, emergency_decel_mps2=12.0, tau_s=1.0,
                           action_step_s=0.1, speed_noise_std=0.0)
"""Nominal SUMO type of a plant-driven ego (its motion comes from the plant)."""


def write_routes(path: Path, scen: Scenario, rm: RouteMap, departure_s: float, *, ego=None,
                 horizon_s: float, insert_gap_m: float | None = None) -> None:
    """Write the trip's demand: cross flows, the lead (if enabled) and the ego (if ``ego``).

    ``ego`` is None (no ego: the lead's true trajectory), ``"plant"`` or a
    :class:`~ecotai.controllers.base.SumoDriver`. Entries are sorted by departure.
    ``insert_gap_m`` (plant-driven ego only) is its SUMO ``minGap``: SUMO inserts
    the ego only once the gap to the lead ahead is at least this [m]. Under the
    plant's speed mode ``minGap`` has no other effect (collisions are checked with
    ``--collision.mingap-factor 0``).
    """
    lines = ["<routes>", _vtype("cross", CROSS_DRIVER, length_m=CROSS_DRIVER.length_m)]
    lead = human_driver(scen)
    lines.append(_vtype("leadType", lead, length_m=lead.length_m))
    params = ""
    if ego == "plant":
        plant = PLANT_DRIVER
        if insert_gap_m is not None:
            plant = dataclasses.replace(plant, min_gap_m=max(float(insert_gap_m), plant.min_gap_m))
        lines.append(_vtype("egoType", plant, length_m=scen.ego_length_m))
    elif ego is not None:
        lines.append(_vtype("egoType", ego.driver, length_m=scen.ego_length_m))
        if ego.glosa:
            params = "".join(
                f'\n    <param key="{k}" value="{v}"/>' for k, v in (
                    ("has.glosa.device", "true"), ("device.glosa.range", f"{ego.glosa_range_m:g}"),
                    ("device.glosa.min-speed", f"{ego.glosa_min_speed_mps:g}"),
                    ("device.glosa.max-speedfactor", f"{ego.glosa_max_speed_factor:g}")))
    lines.append(f'  <route id="leadRoute" edges="{" ".join(rm.lead_edges)}"/>')
    lines.append(f'  <route id="egoRoute" edges="{" ".join(rm.route_edges)}"/>')
    entries: list[tuple[float, int, str]] = []
    rng = np.random.default_rng([scen.seed, 7919])
    for k, (rid, edges, vph) in enumerate(rm.cross_routes):
        lines.append(f'  <route id="{rid}" edges="{" ".join(edges)}"/>')
        if vph <= 0:
            continue
        period = 3600.0 / vph
        begin = round(float(rng.uniform(0.0, period)), 1)
        entries.append((begin, 0, f'  <flow id="x_{rid}" type="cross" route="{rid}" begin="{begin:.1f}" '
                                  f'end="{horizon_s:.1f}" period="{period:.3f}" departSpeed="max" departPos="base"/>'))
        del k
    lane = "" if rm.depart_lane is None else f' departLane="{rm.depart_lane}"'
    if scen.lead.enabled:
        entries.append((departure_s, 1, f'  <vehicle id="{LEAD_ID}" type="leadType" route="leadRoute" '
                                        f'depart="{departure_s:.1f}" departPos="base" departSpeed="0"{lane}/>'))
    if ego is not None:
        t = departure_s + scen.ego_depart_delay_s
        close = "/>" if not params else f">{params}\n  </vehicle>"
        entries.append((t, 2, f'  <vehicle id="{EGO_ID}" type="egoType" route="egoRoute" depart="{t:.1f}" '
                              f'departPos="base" departSpeed="0"{lane}{close}'))
    lines += [e[2] for e in sorted(entries, key=lambda e: (e[0], e[1]))]
    lines.append("</routes>")
    path.write_text("\n".join(lines) + "\n")


@contextlib.contextmanager
def sumo_session(rm: RouteMap, routes: Path, scen: Scenario, workdir: Path) -> Iterator[object]:
    """Start libsumo on the trip's files; always close it afterwards."""
    ls = import_libsumo()
    find_binary("sumo")
    errors = sumo_error_types()
    try:
        loaded = ls.simulation.isLoaded()
    except errors:
        loaded = False
    if loaded:
        raise SimulationError("another SUMO simulation is already running in this process")
    log = workdir / "sumo.log"
    route_files = ",".join([str(routes), *scen.traffic.route_files])
    add_files = ",".join([*scen.traffic.additional_files, rm.tls_file])  # ecotai's programs load last: SUMO runs them
    cmd = ["sumo", "-n", rm.net_file, "-a", add_files, "-r", route_files,
           "--step-length", f"{STEP_S}", "--step-method.ballistic", "true", "--begin", "0", "--seed", str(scen.seed),
           "--time-to-teleport", "-1", "--collision.action", "warn", "--collision.check-junctions", "true",
           "--collision.mingap-factor", "0", "--no-step-log", "true", "--no-warnings", "true",
           "--duration-log.disable", "true", "--default.speeddev", "0", "--error-log", str(log)]
    try:
        ls.start(cmd)
    except errors as exc:
        detail = log.read_text().strip().splitlines()[-1:] if log.is_file() else []
        raise SimulationError(f"SUMO did not start: {exc} {' '.join(detail)}".strip()) from None
    try:
        yield ls
    finally:
        with contextlib.suppress(*errors):
            ls.close()


def sumo_log_tail(workdir: Path) -> str:
    """Last line of SUMO's error log in ``workdir`` ('' when empty)."""
    log = workdir / "sumo.log"
    if not log.is_file():
        return ""
    lines = [x for x in log.read_text().splitlines() if x.strip()]
    return lines[-1] if lines else ""


class SpeedNoise:
    """Ornstein-Uhlenbeck fluctuation of a driver's desired-speed factor.

    f(t + dt) = f + (mean - f) dt / tau + std sqrt(2 dt / tau) N(0, 1), clipped to mean +- 3 std:
    stationary standard deviation ``std``, correlation time ``tau``.
    """

    def __init__(self, d: DriverModel, rng: np.random.Generator):
        self.mean = d.speed_factor
        self.std = d.speed_noise_std
        self.tau = d.speed_noise_tau_s
        self.rng = rng
        self.value = self.mean + (self.std * float(rng.standard_normal()) if self.std > 0 else 0.0)

    def step(self, dt_s: float) -> float:
        """Advance one step; returns the new factor."""
        if self.std > 0:
            a = dt_s / self.tau
            self.value += (self.mean - self.value) * a + self.std * math.sqrt(2 * a) * float(self.rng.standard_normal())
            lim = 3 * self.std
            self.value = min(max(self.value, self.mean - lim), self.mean + lim)
        return self.value


def noise_rng(scen: Scenario, departure_index: int, stream: int) -> np.random.Generator:
    """Seeded generator of one noise stream (1 = lead, 2 = baseline ego)."""
    return np.random.default_rng([scen.seed, departure_index, stream])


class DriverNoise:
    """A human driver's imperfection in SUMO, every draw from the trip's own NumPy streams.

    - desired speed: :class:`SpeedNoise` on the speed factor (the stream ``rng``, as before);
    - acceleration noise (``accel_noise_std_mps2`` > 0): an Ornstein-Uhlenbeck acceleration xi
      (std, ``accel_noise_tau_s``) added to the model's speed after each step as xi * dt
      (``setPreviousSpeed``; not while standing). SUMO's position of that step keeps the model's
      speed: the noise enters the position one step later (|xi| dt^2 / 2 <= 0.7 cm a step, zero mean);
    - Krauss dawdling (``sigma`` > 0; SUMO runs Krauss with sigma 0): with u ~ U(0, 1) per step the
      acceleration limit becomes accel (1 - sigma u) and the desired speed drops by
      sigma accel dt u, so the next speed is SUMO's min(v + accel dt, v_max) - sigma accel dt u as in
      Krauss's dawdle; where the safe speed (leader, stop line) binds it is not dawdled below.
    The extra streams are children of ``[seed, departure, stream]`` (``noise_rng``), so ``idm``
    runs draw exactly what they drew before these models existed.
    """

    def __init__(self, d: DriverModel, rng: np.random.Generator, key: tuple[int, ...]):
        self.speed = SpeedNoise(d, rng)
        self.accel = d.accel_mps2
        self.sigma = d.sigma if d.model == "Krauss" else 0.0
        self.dawdle_rng = np.random.default_rng([*key, 1]) if self.sigma > 0 else None
        self.xi_std, self.xi_tau = d.accel_noise_std_mps2, d.accel_noise_tau_s
        self.xi_rng = np.random.default_rng([*key, 2]) if self.xi_std > 0 else None
        self.xi = self.xi_std * float(self.xi_rng.standard_normal()) if self.xi_rng is not None else 0.0

    def apply(self, ls, vid: str, dt_s: float) -> None:
        """Set this step's speed factor (and acceleration limit / speed) of vehicle ``vid``."""
        factor = self.speed.step(dt_s)
        if self.dawdle_rng is not None:
            u = float(self.dawdle_rng.random())
            lane_speed = ls.lane.getMaxSpeed(ls.vehicle.getLaneID(vid))
            if lane_speed > 0:
                factor = max(0.1, factor - self.sigma * self.accel * dt_s * u / lane_speed)
            ls.vehicle.setAccel(vid, self.accel * (1.0 - self.sigma * u))
        ls.vehicle.setSpeedFactor(vid, factor)
        if self.xi_rng is not None:
            a = dt_s / self.xi_tau
            self.xi += -self.xi * a + self.xi_std * math.sqrt(2 * a) * float(self.xi_rng.standard_normal())
            self.xi = min(max(self.xi, -3 * self.xi_std), 3 * self.xi_std)
            v = ls.vehicle.getSpeed(vid)
            if v > 0:
                ls.vehicle.setPreviousSpeed(vid, max(0.0, v + self.xi * dt_s), ls.vehicle.getAcceleration(vid))


def driver_noise(d: DriverModel, scen: Scenario, departure_index: int, stream: int) -> DriverNoise:
    """The :class:`DriverNoise` of stream ``stream`` (1 = lead, 2 = baseline ego) of a trip."""
    return DriverNoise(d, noise_rng(scen, departure_index, stream), (scen.seed, departure_index, stream))
