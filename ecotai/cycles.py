"""EPA drive cycles (UDDS, HWFET, US06) and running the forward plant over them.

Cycles are shipped in the package (``ecotai/data/cycles/<name>.csv``, 1 Hz,
columns ``cycSecs`` [s], ``cycMps`` [m/s], ``cycGrade`` [-]). ``run_cycle``
drives ``EgoVehicle`` over a cycle at ``dt_s`` (default 0.1 s) with the PI
driver aiming at the cycle speed one step ahead.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from ecotai.errors import EcotaiError

CYCLES = ("udds", "hwfet", "us06")
#: Miles per US gallon per L/100 km: mpg = MPG_PER_INV_L100KM / (L/100 km).
MPG_PER_INV_L100KM = 235.214583


@dataclass(frozen=True)
class Cycle:
    """A speed trace sampled at its own time points."""

    name: str
    """Cycle name (udds, hwfet, us06)."""
    time_s: np.ndarray
    """Sample times [s]."""
    speed_mps: np.ndarray
    """Target speed [m/s]."""
    grade: np.ndarray
    """Road grade [-]."""

    @property
    def duration_s(self) -> float:
        """Cycle duration [s]."""
        return float(self.time_s[-1] - self.time_s[0])

    @property
    def distance_m(self) -> float:
        """Distance of the trace (trapezoidal) [m]."""
        return float(np.trapezoid(self.speed_mps, self.time_s))


def load_cycle(name: str) -> Cycle:
    """Load an EPA cycle by name; an unknown name raises ``EcotaiError``."""
    key = name.strip().lower()
    if key not in CYCLES:
        raise EcotaiError(f"unknown cycle {name!r} (allowed: {', '.join(CYCLES)})")
    path = Path(str(resources.files("ecotai") / "data" / "cycles" / f"{key}.csv"))
    if not path.is_file():
        raise EcotaiError(f"cycle file not found: {path}")
    return read_cycle_csv(path, key)


def read_cycle_csv(path: Path, name: str) -> Cycle:
    """Read a FASTSim-style cycle CSV (cycSecs, cycMps, optional cycGrade)."""
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    try:
        t = np.array([float(r["cycSecs"]) for r in rows])
        v = np.array([float(r["cycMps"]) for r in rows])
        g = np.array([float(r.get("cycGrade") or 0.0) for r in rows])
    except (KeyError, ValueError) as exc:
        raise EcotaiError(f"{path}: not a cycle file ({exc})") from None
    return Cycle(name=name, time_s=t, speed_mps=v, grade=g)


@dataclass
class CycleRun:
    """Outcome of driving a cycle with the forward plant."""

    cycle: str
    bsg: bool
    time_s: np.ndarray
    target_mps: np.ndarray
    speed_mps: np.ndarray
    position_m: np.ndarray
    soc: np.ndarray
    fuel_g: np.ndarray
    fuel_rate_gps: np.ndarray
    engine_speed_rpm: np.ndarray
    engine_torque_nm: np.ndarray
    bsg_torque_nm: np.ndarray
    gear: np.ndarray
    brake_force_n: np.ndarray
    battery_power_w: np.ndarray
    tractive_power_w: np.ndarray
    trace_miss: np.ndarray
    engine_starts: int
    sailing: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    """Sailing over the step ending at each sample [bool]."""
    sail_events: int = 0
    """Sails entered [-]."""
    summary: dict = field(default_factory=dict)


def soc_corrected_fuel_g(params, fuel_g: float, soc_start: float, soc_end: float, mean_engine_eff: float = 0.30) -> float:
    """Fuel corrected for the battery energy balance (SAE J1711-style energy correction) [g].

    The net electrical energy taken from the battery is valued at the fuel the
    engine would burn to put it back through the BSG: ``E / (eta_engine x eta_bsg x LHV)``.
    """
    return fuel_g + soc_fuel_value_g(params, soc_start, soc_end, mean_engine_eff)


def soc_fuel_value_g(params, soc_start: float, soc_end: float, mean_engine_eff: float = 0.30) -> float:
    """The fuel the battery's net discharge from ``soc_start`` to ``soc_end`` is worth [g]
    (negative for a net charge): the energy at the mean open-circuit voltage, put back by
    the engine (``mean_engine_eff``) through the BSG (its nominal efficiency)."""
    bat = params.battery
    from ecotai.vehicle.battery import ocv_v
    from ecotai.vehicle.bsg import NOMINAL_EFFICIENCY

    soc_mid = 0.5 * (soc_start + soc_end)
    e_j = (soc_start - soc_end) * bat.capacity_c * float(ocv_v(bat, soc_mid))
    eta_chain = mean_engine_eff * NOMINAL_EFFICIENCY
    return e_j / (eta_chain * params.engine.fuel_lhv_mjpkg * 1e6) * 1e3


def fuel_l_per_100km(params, fuel_g: float, distance_m: float) -> float:
    """Fuel consumption [L/100 km]."""
    if distance_m <= 0:
        return math.inf
    return fuel_g / 1e3 / params.engine.fuel_density_kgpl / (distance_m / 1e5)


#: The speed tolerance of an EPA dynamometer test around the trace (40 CFR 86.115-78: 2 mph) [m/s].
EPA_TRACE_TOLERANCE_MPS = 2.0 * 0.44704
#: ``ecotai cycle --roll-within``'s default band [m/s]: the EPA tolerance less what ending a roll
#: adds before the car follows the trace again (the restart's 0.5 s re-engagement without traction
#: and the PI driver's catch-up), so that the speed stays within the EPA tolerance throughout.
ROLL_BAND_MPS = 0.6


def run_cycle(params, cycle: Cycle, dt_s: float = 0.1, soc_start: float | None = None,
              progress: bool = False, recorder=None, roll_within_mps: float | None = None) -> CycleRun:
    """Drive ``cycle`` with ``EgoVehicle(params)`` at ``dt_s`` and summarize it.

    ``roll_within_mps``: while the car sails, the driver keeps the pedals released for as long
    as its speed stays within this much of the trace (``EgoVehicle.step(roll=True)``); None: the
    PI driver follows the trace at every step. A driver who presses the pedal whenever the trace
    falls slower than the coast-down ends every sail within a second (the strict default); the
    EPA's own tolerance (``EPA_TRACE_TOLERANCE_MPS``) is the band a test driver may use."""
    from ecotai.vehicle import EgoVehicle
    from ecotai.vehicle.road_load import road_load_force_n

    ego = EgoVehicle(params)
    st0 = ego.reset(speed_mps=float(cycle.speed_mps[0]), soc=soc_start)
    n = int(round(cycle.duration_s / dt_s))
    t_rel = cycle.time_s - cycle.time_s[0]
    cols = {k: np.empty(n + 1) for k in ("time_s", "target_mps", "speed_mps", "position_m", "soc", "fuel_g",
                                         "fuel_rate_gps", "engine_speed_rpm", "engine_torque_nm",
                                         "bsg_torque_nm", "gear", "brake_force_n", "battery_power_w",
                                         "trace_miss", "tractive_power_w", "sailing")}

    def put(i, st, target):
        for k, val in (("time_s", st.time_s), ("target_mps", target), ("speed_mps", st.speed_mps),
                       ("position_m", st.position_m), ("soc", st.soc), ("fuel_g", st.fuel_g),
                       ("fuel_rate_gps", st.fuel_rate_gps), ("engine_speed_rpm", st.engine_speed_rpm),
                       ("engine_torque_nm", st.engine_torque_nm), ("bsg_torque_nm", st.bsg_torque_nm),
                       ("gear", st.gear), ("brake_force_n", st.brake_force_n),
                       ("battery_power_w", st.battery_power_w), ("trace_miss", st.trace_miss),
                       ("sailing", st.sailing)):
            cols[k][i] = val

    put(0, st0, float(cycle.speed_mps[0]))
    cols["tractive_power_w"][0] = 0.0
    m_eff = params.body.mass_kg * params.body.rotating_inertia_factor
    it = range(1, n + 1)
    if progress:
        import sys

        from tqdm import tqdm

        it = tqdm(it, desc=f"cycle {cycle.name}", unit="step", file=sys.stderr, mininterval=0.5, disable=None)
    for i in it:
        t_next = i * dt_s
        target = float(np.interp(t_next, t_rel, cycle.speed_mps))
        grade = float(np.interp(t_next - dt_s, t_rel, cycle.grade))
        v_prev = float(cols["speed_mps"][i - 1])
        roll = (roll_within_mps is not None and bool(ego.state.sailing)
                and abs(v_prev - target) <= roll_within_mps)
        st = ego.step(target, dt_s, grade, roll=roll)
        put(i, st, target)
        # Power at the wheels over the step: net wheel force (inertia + road load) x mean speed.
        f_net = m_eff * st.accel_mps2 + float(road_load_force_n(params.body, v_prev, grade))
        cols["tractive_power_w"][i] = f_net * 0.5 * (v_prev + st.speed_mps)
        if recorder is not None:
            recorder.set_time(st.time_s, i)
            recorder.scalars({
                "ego/speed_mps": st.speed_mps, "ego/target_speed_mps": target, "ego/soc": st.soc,
                "powertrain/fuel_rate_gps": st.fuel_rate_gps, "powertrain/fuel_g": st.fuel_g,
                "powertrain/engine_speed_rpm": st.engine_speed_rpm,
                "powertrain/engine_torque_nm": st.engine_torque_nm,
                "powertrain/bsg_torque_nm": st.bsg_torque_nm, "powertrain/gear": float(st.gear),
                "powertrain/battery_power_w": st.battery_power_w, "powertrain/sailing": float(st.sailing),
            }, units={"powertrain/battery_power_w": "W", "powertrain/gear": "-", "powertrain/sailing": "-"})
    run = CycleRun(cycle=cycle.name, bsg=params.bsg.enabled, engine_starts=ego.state.engine_starts,
                   trace_miss=cols.pop("trace_miss").astype(bool), gear=cols.pop("gear").astype(int),
                   sailing=cols.pop("sailing").astype(bool), sail_events=ego.state.sail_events, **cols)
    run.summary = summarize(params, run)
    run.summary["driver_rolls_within_mps"] = roll_within_mps
    return run


def positive_tractive_energy_j(run: CycleRun) -> float:
    """Energy delivered at the wheels while driving (traction only, braking excluded) [J]."""
    dt = np.diff(run.time_s)
    return float(np.sum(np.maximum(run.tractive_power_w[1:], 0.0) * dt))


def summarize(params, run: CycleRun) -> dict:
    """The figures ``ecotai cycle`` prints."""
    dist = float(run.position_m[-1] - run.position_m[0])
    fuel = float(run.fuel_g[-1])
    s0, s1 = float(run.soc[0]), float(run.soc[-1])
    fuel_corr = soc_corrected_fuel_g(params, fuel, s0, s1) if params.bsg.enabled else fuel
    l100 = fuel_l_per_100km(params, fuel, dist)
    l100c = fuel_l_per_100km(params, fuel_corr, dist)
    err = run.speed_mps - run.target_mps
    dt = np.diff(run.time_s)
    return {
        "cycle": run.cycle,
        "bsg": run.bsg,
        "duration_s": float(run.time_s[-1] - run.time_s[0]),
        "distance_km": dist / 1e3,
        "fuel_g": fuel,
        "fuel_l_per_100km": l100,
        "fuel_soc_corrected_g": fuel_corr,
        "fuel_soc_corrected_l_per_100km": l100c,
        "mpg": MPG_PER_INV_L100KM / l100 if l100 > 0 else math.inf,
        "mpg_soc_corrected": MPG_PER_INV_L100KM / l100c if l100c > 0 else math.inf,
        "soc_start": s0,
        "soc_end": s1,
        "trace_rmse_mps": float(np.sqrt(np.mean(err ** 2))),
        "trace_max_error_mps": float(np.max(np.abs(err))),
        "trace_misses_s": float(np.sum(dt[run.trace_miss[1:]])),
        "positive_tractive_energy_mj": positive_tractive_energy_j(run) / 1e6,
        "engine_starts": int(run.engine_starts),
        "engine_off_s": float(np.sum(dt[run.engine_speed_rpm[1:] <= 0])),
        "sail": bool(params.bsg.enabled and params.sail.enabled),
        "sail_time_s": float(np.sum(dt[run.sailing[1:]])) if run.sailing.size else 0.0,
        "sail_events": int(run.sail_events),
    }
