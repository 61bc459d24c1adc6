"""The quasi-static (DP) view and the forward (time-stepped) view agree on an EPA cycle."""

from __future__ import annotations

import numpy as np
import pytest

from ecotai.cycles import load_cycle, run_cycle, soc_corrected_fuel_g
from ecotai.vehicle import load_vehicle, quasi_static, quasi_static_ecm, standstill

P = load_vehicle()


def _quasi_static_cycle(params, cycle, soc0):
    """Integrate the cycle second by second with the quasi-static view and the baseline ECM."""
    v, t = cycle.speed_mps, cycle.time_s
    soc, fuel = soc0, 0.0
    for k in range(v.size - 1):
        dt = t[k + 1] - t[k]
        if v[k] == 0 and v[k + 1] == 0:
            f, ds = standstill(params, dt, soc)
        else:
            r = quasi_static_ecm(params, v[k], v[k + 1], 0.5 * (v[k] + v[k + 1]) * dt, cycle.grade[k], soc=soc)
            assert bool(r.feasible), k
            f, ds = r.fuel_g, r.dsoc
        fuel += float(f)
        soc += float(ds)
    return fuel, soc


@pytest.fixture(scope="module")
def udds():
    return load_cycle("udds")


@pytest.mark.parametrize("bsg", [True, False], ids=["mild-hybrid", "conventional"])
def test_views_agree_within_3_percent_fuel(udds, bsg):
    p = P.with_bsg(bsg)
    fwd = run_cycle(p, udds, dt_s=0.1)
    soc0 = float(fwd.soc[0])
    fuel_q, soc_q = _quasi_static_cycle(p, udds, soc0)
    fuel_f, soc_f = float(fwd.fuel_g[-1]), float(fwd.soc[-1])
    assert fuel_q == pytest.approx(fuel_f, rel=0.03)
    corr_q = soc_corrected_fuel_g(p, fuel_q, soc0, soc_q)
    corr_f = soc_corrected_fuel_g(p, fuel_f, soc0, soc_f)
    assert corr_q == pytest.approx(corr_f, rel=0.03)
    if bsg:
        assert abs(soc_q - soc_f) < 0.05
        # The DP-facing API fed with the BSG torque the forward plant applied (per-second mean).
        v = udds.speed_mps
        tb = np.array([fwd.bsg_torque_nm[10 * k + 1: 10 * k + 11].mean() for k in range(v.size - 1)])
        soc_k = fwd.soc[::10][: v.size - 1]
        moving = (v[:-1] + v[1:]) > 0
        r = quasi_static(p, v[:-1][moving], v[1:][moving], 0.5 * (v[:-1] + v[1:])[moving], 0.0,
                         tb[moving], soc=soc_k[moving])
        fs, _ = standstill(p, 1.0, soc_k[~moving])
        total = float(r.fuel_g[r.feasible].sum() + fs.sum())
        assert r.feasible.mean() > 0.98
        assert total == pytest.approx(fuel_f, rel=0.03)
