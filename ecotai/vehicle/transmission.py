"""6-speed automatic: ratios and efficiencies, shift schedule, torque converter.

Gears are 1-based integers (1..n). Torque flows through ``ratio x efficiency``
when the engine drives the wheels and ``ratio / efficiency`` when the wheels
drive the engine (overrun), so losses always oppose the flow.

The torque converter locks above ``lockup_min_turbine_rpm`` in gears from
``lockup_min_gear`` up. Open, it follows a K-factor capacity model with torque
multiplication below the coupling point and a linear slip above it (see
``converter``); the slip power ``pump torque x pump speed - turbine torque x
turbine speed`` is lost as heat.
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


def converter(trans: Transmission, idle_rpm: float, gear, turbine_rpm, turbine_torque_nm):
    """Torque-converter state: ``(engine_speed_rpm, locked, torque_ratio)``.

    Locked: the engine turns with the turbine, torque ratio 1. Open, with turbine
    (gearbox input) torque T_t > 0: capacity ``n_p = K sqrt(T_p)`` with torque ratio
    ``TR = TR_0 - (TR_0 - 1) SR / SR_c`` below the coupling point SR_c (SR = n_t / n_p,
    T_p = T_t / TR), solved in closed form:
    ``n_p = (c n_t + sqrt(c^2 n_t^2 + 4 TR_0 K^2 T_t)) / (2 TR_0)``, ``c = (TR_0 - 1) / SR_c``;
    above the coupling point TR = 1 and ``n_p = max(K sqrt(T_t), n_t + k_slip T_t)``.
    The pump never turns slower than idle. With T_t <= 0 the pump idles (TR = 1).
    """
    n_t = np.asarray(turbine_rpm, dtype=float)
    t_t = np.maximum(np.asarray(turbine_torque_nm, dtype=float), 0.0)
    locked = (np.asarray(gear) >= trans.lockup_min_gear) & (n_t >= trans.lockup_min_turbine_rpm)
    k, tr0, src = trans.converter_k_factor, trans.converter_stall_torque_ratio, trans.converter_coupling_speed_ratio
    c = (tr0 - 1.0) / src
    n_conv = (c * n_t + np.sqrt(c * c * n_t * n_t + 4.0 * tr0 * k * k * t_t)) / (2.0 * tr0)
    in_conv = (t_t > 0) & (n_t < src * n_conv)
    n_coup = np.maximum(k * np.sqrt(t_t), n_t + trans.converter_slip_rpm_per_nm * t_t)
    n_open = np.maximum(np.where(in_conv, n_conv, n_coup), idle_rpm)
    sr = n_t / n_open
    tr = np.where(t_t > 0, np.maximum(1.0, tr0 - (tr0 - 1.0) * sr / src), 1.0)
    return np.where(locked, n_t, n_open), locked, np.where(locked, 1.0, tr)
