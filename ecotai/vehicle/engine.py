"""Engine: fuel-rate map, full-load curve, motoring friction (all vectorized).

The map (``EngineMap``) holds the fuel rate on a regular (speed, brake torque)
grid that reaches down to the motoring friction torque, where the fuel is 0
(fuel cut-off). Speeds outside the grid are clamped to its ends.
"""

from __future__ import annotations

import numpy as np

from ecotai.vehicle.params import EngineMap

RPM_TO_RADPS = np.pi / 30.0


def bilinear(x_grid: np.ndarray, y_grid: np.ndarray, table: np.ndarray, x, y) -> np.ndarray:
    """Bilinear interpolation on a rectilinear grid, clamped at the edges."""
    x = np.minimum(np.maximum(np.asarray(x, dtype=float), x_grid[0]), x_grid[-1])
    y = np.minimum(np.maximum(np.asarray(y, dtype=float), y_grid[0]), y_grid[-1])
    i = np.minimum(np.maximum(np.searchsorted(x_grid, x, side="right") - 1, 0), x_grid.size - 2)
    j = np.minimum(np.maximum(np.searchsorted(y_grid, y, side="right") - 1, 0), y_grid.size - 2)
    tx = (x - x_grid[i]) / (x_grid[i + 1] - x_grid[i])
    ty = (y - y_grid[j]) / (y_grid[j + 1] - y_grid[j])
    return ((1 - tx) * (1 - ty) * table[i, j] + tx * (1 - ty) * table[i + 1, j]
            + (1 - tx) * ty * table[i, j + 1] + tx * ty * table[i + 1, j + 1])


def full_load_torque_nm(emap: EngineMap, speed_rpm) -> np.ndarray:
    """Maximum brake torque at ``speed_rpm`` [N m] (calibration limits applied)."""
    return np.interp(speed_rpm, emap.speed_rpm, emap.full_load_nm)


def friction_torque_nm(emap: EngineMap, speed_rpm) -> np.ndarray:
    """Motoring friction torque (positive number) at ``speed_rpm`` [N m]."""
    return np.interp(speed_rpm, emap.speed_rpm, emap.friction_nm)


def fuel_rate_gps(emap: EngineMap, speed_rpm, torque_nm) -> np.ndarray:
    """Fuel mass rate [g/s] at a running speed and brake torque.

    At or below minus the friction torque the engine is motored with fuel cut
    off and burns nothing.
    """
    rate = bilinear(emap.speed_rpm, emap.torque_nm, emap.fuel_gps, speed_rpm, torque_nm)
    cut = np.asarray(torque_nm) <= -friction_torque_nm(emap, speed_rpm)
    return np.where(cut, 0.0, np.maximum(rate, 0.0))


def bsfc_gpkwh(emap: EngineMap, speed_rpm, torque_nm) -> np.ndarray:
    """Brake-specific fuel consumption [g/kWh] (inf at zero or negative power)."""
    p_kw = np.asarray(speed_rpm) * RPM_TO_RADPS * np.asarray(torque_nm) / 1e3
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(p_kw > 0, fuel_rate_gps(emap, speed_rpm, torque_nm) * 3600.0 / p_kw, np.inf)
