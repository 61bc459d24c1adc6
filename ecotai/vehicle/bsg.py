"""Belted starter-generator (P0, on the crankshaft): limits and electrical power.

Torques here are at the crankshaft unless named ``shaft``: positive motoring
(assist), negative generating. The BSG turns at ``belt_ratio`` x engine speed.
Its losses follow ``P_loss = k_c T^2 + k_i w + k_w w^2 + P_0`` (shaft torque T,
BSG speed w), so the efficiency falls at low torque and at high speed.
"""

from __future__ import annotations

import numpy as np

from ecotai.vehicle.engine import RPM_TO_RADPS
from ecotai.vehicle.params import Bsg

#: Nominal crank <-> battery efficiency of the BSG path for energy bookkeeping where no operating
#: point is known (the SoC correction of fuel, the ECM's torque equivalent of the auxiliary load);
#: the loss model below gives 0.86-0.92 from 20 N m at the crank up, 0.5-0.8 below 10 N m [-].
NOMINAL_EFFICIENCY = 0.85


def shaft_torque_limit_nm(bsg: Bsg, engine_rpm, motoring: bool) -> np.ndarray:
    """Peak BSG shaft torque at engine speed ``engine_rpm`` (torque and power limit) [N m]."""
    w = np.maximum(np.asarray(engine_rpm, dtype=float) * bsg.belt_ratio * RPM_TO_RADPS, 1e-6)
    p = (bsg.max_motoring_power_kw if motoring else bsg.max_generating_power_kw) * 1e3
    lim = np.minimum(bsg.max_torque_nm, p / w)
    over = np.asarray(engine_rpm) * bsg.belt_ratio > bsg.max_rpm
    return np.where(over | (np.asarray(engine_rpm) <= 0), 0.0, lim)


def crank_torque_limits_nm(bsg: Bsg, engine_rpm):
    """``(max_motoring, max_generating)`` BSG torque at the crank, both >= 0 [N m].

    Zero when the BSG is disabled or the engine is stopped.
    """
    if not bsg.enabled:
        z = np.zeros_like(np.asarray(engine_rpm, dtype=float))
        return z, z
    mot = shaft_torque_limit_nm(bsg, engine_rpm, True) * bsg.belt_ratio * bsg.belt_efficiency
    gen = shaft_torque_limit_nm(bsg, engine_rpm, False) * bsg.belt_ratio / bsg.belt_efficiency
    return mot, gen


def peak_crank_torque_nm(bsg: Bsg) -> tuple[float, float]:
    """``(motoring, generating)`` peak crank torque over all speeds, for picking DP levels [N m]."""
    if not bsg.enabled:
        return 0.0, 0.0
    return (bsg.max_torque_nm * bsg.belt_ratio * bsg.belt_efficiency,
            bsg.max_torque_nm * bsg.belt_ratio / bsg.belt_efficiency)


def electrical_power_w(bsg: Bsg, engine_rpm, crank_torque_nm) -> np.ndarray:
    """Power the BSG draws from the 48 V bus [W] (negative = it charges the battery)."""
    tc = np.asarray(crank_torque_nm, dtype=float)
    w = np.asarray(engine_rpm, dtype=float) * bsg.belt_ratio * RPM_TO_RADPS
    shaft = np.where(tc >= 0, tc / (bsg.belt_ratio * bsg.belt_efficiency), tc * bsg.belt_efficiency / bsg.belt_ratio)
    active = np.abs(tc) > 1e-9
    loss = (bsg.copper_loss_w_per_nm2 * shaft ** 2 + bsg.iron_loss_w_per_radps * w
            + bsg.windage_loss_w_per_radps2 * w ** 2 + bsg.inverter_loss_w)
    return np.where(active, shaft * w + loss, 0.0)


def efficiency(bsg: Bsg, engine_rpm, crank_torque_nm) -> np.ndarray:
    """Electrical-to-crank (motoring) or crank-to-electrical (generating) efficiency [-]."""
    p_e = electrical_power_w(bsg, engine_rpm, crank_torque_nm)
    p_m = np.asarray(crank_torque_nm, dtype=float) * np.asarray(engine_rpm, dtype=float) * RPM_TO_RADPS
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(p_m > 0, p_m / p_e, np.where(p_m < 0, p_e / p_m, 0.0))
