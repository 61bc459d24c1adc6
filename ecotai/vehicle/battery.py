"""48 V Li-ion battery: zeroth-order equivalent circuit (OCV source + R_int).

Terminal power ``P = V_oc I - R I^2`` (discharge positive); the current is the
smaller root ``I = (V_oc - sqrt(V_oc^2 - 4 R P)) / (2 R)``. A power above
``V_oc^2 / (4 R)`` cannot be delivered at all. ``dSoC/dt = -I / Q``.
"""

from __future__ import annotations

import numpy as np

from ecotai.vehicle.params import Battery


def ocv_v(bat: Battery, soc) -> np.ndarray:
    """Open-circuit voltage at ``soc`` [V] (table interpolation, clamped)."""
    return np.interp(soc, bat.ocv_soc, bat.ocv_v)


def current_a(bat: Battery, soc, power_w):
    """``(current_a, feasible)`` for terminal power ``power_w`` (discharge positive) [A]."""
    voc = ocv_v(bat, soc)
    r = bat.internal_resistance_ohm
    disc = voc * voc - 4.0 * r * np.asarray(power_w, dtype=float)
    ok = disc >= 0
    i = (voc - np.sqrt(np.maximum(disc, 0.0))) / (2.0 * r)
    return i, ok


def power_feasible(bat: Battery, power_w) -> np.ndarray:
    """True where terminal power lies within the charge/discharge power limits."""
    p = np.asarray(power_w, dtype=float)
    return (p <= bat.max_discharge_power_kw * 1e3 + 1e-6) & (p >= -bat.max_charge_power_kw * 1e3 - 1e-6)


def soc_rate_per_s(bat: Battery, current) -> np.ndarray:
    """SoC change rate for a current (discharge positive) [1/s]."""
    return -np.asarray(current, dtype=float) / bat.capacity_c


def dsoc(bat: Battery, soc, power_w, duration_s):
    """``(soc_change, feasible)`` for a constant terminal power held ``duration_s`` [-]."""
    i, ok = current_a(bat, soc, power_w)
    return soc_rate_per_s(bat, i) * np.asarray(duration_s, dtype=float), ok & power_feasible(bat, power_w)
