"""Longitudinal road load: rolling resistance, aerodynamic drag, grade, inertia.

All functions broadcast over NumPy arrays. ``grade`` is rise over run (0.02 =
2 %); the slope angle is ``arctan(grade)``.
"""

from __future__ import annotations

import numpy as np

from ecotai.vehicle.params import Body


def road_load_force_n(body: Body, speed_mps, grade=0.0, speed_sq_m2ps2=None) -> np.ndarray:
    """Resistance force at the wheels [N]: rolling + aero + grade (no inertia).

    ``speed_sq_m2ps2`` (optional) replaces ``speed_mps**2`` in the drag term, e.g.
    the time mean of v^2 over a constant-acceleration segment.
    """
    v = np.asarray(speed_mps, dtype=float)
    v2 = v * v if speed_sq_m2ps2 is None else np.asarray(speed_sq_m2ps2, dtype=float)
    theta = np.arctan(np.asarray(grade, dtype=float))
    mg = body.mass_kg * body.gravity_mps2
    rolling = mg * body.rolling_resistance * np.cos(theta)
    aero = 0.5 * body.air_density_kgpm3 * body.cda_m2 * v2
    return rolling + aero + mg * np.sin(theta)


def tractive_force_n(body: Body, speed_mps, accel_mps2, grade=0.0, speed_sq_m2ps2=None) -> np.ndarray:
    """Force the wheels must deliver for ``accel_mps2`` at ``speed_mps`` [N] (negative = braking)."""
    m_eff = body.mass_kg * body.rotating_inertia_factor
    return m_eff * np.asarray(accel_mps2, dtype=float) + road_load_force_n(body, speed_mps, grade, speed_sq_m2ps2)


def acceleration_mps2(body: Body, wheel_force_n, speed_mps, grade=0.0) -> np.ndarray:
    """Acceleration from a net wheel force (traction + brakes) [m/s^2]."""
    m_eff = body.mass_kg * body.rotating_inertia_factor
    return (np.asarray(wheel_force_n, dtype=float) - road_load_force_n(body, speed_mps, grade)) / m_eff
