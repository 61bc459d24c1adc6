"""6-speed automatic: ratios and efficiencies, shift schedule, torque converter.

Gears are 1-based integers (1..n). Torque flows through ``ratio x efficiency``
when the engine drives the wheels and ``ratio / efficiency`` when the wheels
drive the engine (overrun), so losses always oppose the flow.

The torque converter locks above ``lockup_min_turbine_rpm`` in gears from
``lockup_min_gear`` up. Below lock-up the simple slip model sets the pump
(engine) speed to ``max(idle, turbine + k_slip x pump torque)`` with unit torque
ratio: the slip power ``torque x (pump - turbine speed)`` is lost as heat.
"""

from __future__ import annotations

import numpy as np

from ecotai.vehicle.engine import RPM_TO_RADPS
from ecotai.vehicle.params import Transmission


def _gear_index(gear) -> np.ndarray:
    return np.asarray(gear, dtype=np.int64) - 1


def overall_ratio(trans: Transmission, gear) -> np.ndarray:
    """Engine-to-wheel speed ratio (gear x final drive) of ``gear`` [-]."""
    return np.asarray(trans.gear_ratios)[_gear_index(gear)] * trans.final_drive_ratio


def overall_efficiency(trans: Transmission, gear) -> np.ndarray:
    """Mechanical efficiency of gear and final drive [-]."""
    return np.asarray(trans.gear_efficiency)[_gear_index(gear)] * trans.final_drive_efficiency


def turbine_speed_rpm(trans: Transmission, wheel_radius_m: float, speed_mps, gear) -> np.ndarray:
    """Gearbox input (turbine) speed at vehicle speed ``speed_mps`` in ``gear`` [rpm]."""
    return np.asarray(speed_mps, dtype=float) / wheel_radius_m * overall_ratio(trans, gear) / RPM_TO_RADPS


def input_torque_nm(trans: Transmission, wheel_radius_m: float, wheel_force_n, gear) -> np.ndarray:
    """Gearbox input torque that yields ``wheel_force_n`` at the wheels [N m]."""
    tw = np.asarray(wheel_force_n, dtype=float) * wheel_radius_m
    r, eta = overall_ratio(trans, gear), overall_efficiency(trans, gear)
    return np.where(tw >= 0, tw / (r * eta), tw * eta / r)


def wheel_force_n(trans: Transmission, wheel_radius_m: float, input_torque, gear) -> np.ndarray:
    """Wheel force produced by gearbox input torque ``input_torque`` [N] (inverse of input_torque_nm)."""
    t = np.asarray(input_torque, dtype=float)
    r, eta = overall_ratio(trans, gear), overall_efficiency(trans, gear)
    return np.where(t >= 0, t * r * eta, t * r / eta) / wheel_radius_m


def upshift_speed_mps(trans: Transmission, gear, load) -> np.ndarray:
    """Vehicle speed of the upshift out of ``gear`` at pedal ``load`` in [0, 1] [m/s] (inf in top gear)."""
    light = np.append(np.asarray(trans.upshift_speed_light_mps), np.inf)
    full = np.append(np.asarray(trans.upshift_speed_full_mps), np.inf)
    g = _gear_index(gear)
    ld = np.minimum(np.maximum(np.asarray(load, dtype=float), 0.0), 1.0)
    lo, hi = light[g], full[g]
    top = np.isinf(lo)
    lo_f, hi_f = np.where(top, 0.0, lo), np.where(top, 0.0, hi)
    return np.where(top, np.inf, lo_f + (hi_f - lo_f) * ld)


def scheduled_gear(trans: Transmission, speed_mps, load) -> np.ndarray:
    """Gear of the shift schedule at ``speed_mps`` and pedal ``load`` (no hysteresis) [-]."""
    v = np.asarray(speed_mps, dtype=float)
    ld = np.minimum(np.maximum(np.asarray(load, dtype=float), 0.0), 1.0)
    light = np.asarray(trans.upshift_speed_light_mps)
    full = np.asarray(trans.upshift_speed_full_mps)
    thresholds = light + (full - light) * ld[..., None]
    return (1 + np.sum(v[..., None] > thresholds, axis=-1)).astype(np.int64)


def _upshift_scalar(trans: Transmission, gear: int, load: float) -> float:
    if gear >= trans.n_gears:
        return float("inf")
    lo, hi = trans.upshift_speed_light_mps[gear - 1], trans.upshift_speed_full_mps[gear - 1]
    return lo + (hi - lo) * min(max(load, 0.0), 1.0)


def shift_with_hysteresis(trans: Transmission, gear: int, speed_mps: float, load: float) -> int:
    """Next gear of the forward plant's gearbox controller: one shift per call, with hysteresis."""
    if gear < trans.n_gears and speed_mps > _upshift_scalar(trans, gear, load):
        return gear + 1
    if gear > 1 and speed_mps < _upshift_scalar(trans, gear - 1, load) * (1.0 - trans.downshift_hysteresis):
        return gear - 1
    return gear


def converter(trans: Transmission, idle_rpm: float, gear, turbine_rpm, pump_torque_nm):
    """Torque-converter state: ``(engine_speed_rpm, locked)``.

    Locked: the engine turns with the turbine. Open: slip model (see module doc).
    """
    t_rpm = np.asarray(turbine_rpm, dtype=float)
    locked = (np.asarray(gear) >= trans.lockup_min_gear) & (t_rpm >= trans.lockup_min_turbine_rpm)
    slip = trans.converter_slip_rpm_per_nm * np.maximum(np.asarray(pump_torque_nm, dtype=float), 0.0)
    open_rpm = np.maximum(idle_rpm, t_rpm + slip)
    return np.where(locked, t_rpm, open_rpm), locked
