"""Calibrate the IDM on each NGSIM I-80 car-following pair: ``ecotai/data/idm_ngsim_i80.csv``.

Source: the 302 leader/follower pairs of US DOT FHWA NGSIM I-80 (4:00-5:30 pm)
in ``../shared/data/ngsim_i80/pairs`` (feet, 0.1 s; see its SOURCES.md).

Method (Punzo, Montanino & Ciuffo's recommended set-up for trajectory
calibration; Treiber & Kesting, "Traffic Flow Dynamics", 2013, ch. 16):
per pair, the follower is simulated with the IDM (delta = 4, ballistic update
at 0.1 s) behind the *measured* leader from the measured initial speed and
spacing, and (a, b, T, s0, v0) minimise the RMSE of the simulated spacing
against the measured one. The search is a bounded random search (4000
candidates) refined by three rounds of local perturbation (600 candidates,
the box shrunk 3x each round). A pair whose simulated follower collides is
infeasible for that candidate.

The output also holds, per pair, the acceleration residual of the fitted
model (measured acceleration minus the acceleration of the
closed-loop simulated follower, after a 1 s moving average that removes
most of NGSIM's position-differencing noise): its standard deviation and its 1/e correlation
time. ``ecotai.drivers`` draws the ``idm-sampled`` drivers from the fitted
rows and sets the ``idm-noise`` acceleration noise from the residuals.

Usage: ``python scripts/calibrate_idm_ngsim.py [--out ecotai/data/idm_ngsim_i80.csv]``.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numba
import numpy as np

FT = 0.3048
DT = 0.1
#: search box: a [m/s^2], b [m/s^2], T [s], s0 [m], v0 [m/s] (inside DriverModel's allowed ranges)
LOW = np.array([0.3, 0.5, 0.3, 0.5, 5.0])
HIGH = np.array([4.0, 5.0, 4.0, 8.0, 40.0])


@numba.njit(cache=True)
def _rmse(theta, xl, vl, length_l, x0, v0_f, s_meas):
    a, b, T, s0, v0 = theta[0], theta[1], theta[2], theta[3], theta[4]
    x, v = x0, v0_f
    err = 0.0
    n = len(xl)
    sq = math.sqrt(a * b)
    for k in range(n - 1):
        s = xl[k] - length_l - x
        if s <= 0.1:
            return 1e9
        sstar = s0 + max(0.0, v * T + v * (v - vl[k]) / (2.0 * sq))
        acc = a * (1.0 - (v / v0) ** 4 - (sstar / s) ** 2)
        vn = max(0.0, v + acc * DT)
        x += 0.5 * (v + vn) * DT
        v = vn
        d = (xl[k + 1] - length_l - x) - s_meas[k + 1]
        err += d * d
    return math.sqrt(err / (n - 1))


@numba.njit(cache=True)
def _batch(thetas, xl, vl, length_l, x0, v0_f, s_meas):
    out = np.empty(len(thetas))
    for i in range(len(thetas)):
        out[i] = _rmse(thetas[i], xl, vl, length_l, x0, v0_f, s_meas)
    return out


def _simulated_accel(theta, xl, vl, length_l, x0, v0_f) -> np.ndarray:
    """The calibrated IDM follower's acceleration along the closed-loop simulation [m/s^2]."""
    a, b, T, s0, v0 = theta
    x, v = x0, v0_f
    out = np.zeros(len(xl))
    for k in range(len(xl) - 1):
        s = max(xl[k] - length_l - x, 0.1)
        sstar = s0 + max(0.0, v * T + v * (v - vl[k]) / (2.0 * math.sqrt(a * b)))
        acc = a * (1.0 - (v / v0) ** 4 - (sstar / s) ** 2)
        vn = max(0.0, v + acc * DT)
        out[k] = (vn - v) / DT
        x += 0.5 * (v + vn) * DT
        v = vn
    out[-1] = out[-2]
    return out


def _residual_noise(acc_sim, acc) -> tuple[float, float]:
    """Std [m/s^2] and 1/e correlation time [s] of measured (1 s-smoothed) minus simulated acceleration."""
    r = acc - acc_sim
    k = np.ones(10) / 10.0
    r = np.convolve(r, k, mode="valid")
    r = r - r.mean()
    std = float(r.std())
    if std == 0.0:
        return 0.0, 0.0
    ac = np.correlate(r, r, mode="full")[len(r) - 1:] / (r.var() * len(r))
    below = np.nonzero(ac < math.exp(-1.0))[0]
    tau = float(below[0] * DT) if len(below) else float(len(r) * DT)
    return std, tau


def calibrate(path: Path, rng: np.random.Generator) -> dict:
    raw = np.genfromtxt(path, delimiter=",", names=True)
    xl, vl = raw["x_leader"] * FT, raw["v_leader"] * FT
    xf, vf, af = raw["x_follower"] * FT, raw["v_follower"] * FT, raw["a_follower"] * FT
    length_l = float(raw["leader_length"][0]) * FT
    s_meas = raw["spacing"] * FT - length_l  # NGSIM spacing is front-to-front: gap = spacing - leader length
    args = (xl, vl, length_l, float(xf[0]), float(vf[0]), s_meas)
    cand = LOW + (HIGH - LOW) * rng.random((4000, 5))
    err = _batch(cand, *args)
    best = cand[np.argmin(err)]
    width = (HIGH - LOW) / 3.0
    for _ in range(3):
        loc = np.clip(best + width * (rng.random((600, 5)) - 0.5), LOW, HIGH)
        loc[0] = best
        e = _batch(loc, *args)
        best = loc[np.argmin(e)]
        width = width / 3.0
    rmse = float(_rmse(best, *args))
    std, tau = _residual_noise(_simulated_accel(best, *args[:5]), af)
    return {"pair": path.stem, "a_mps2": best[0], "b_mps2": best[1], "tau_s": best[2], "s0_m": best[3],
            "v0_mps": best[4], "rmse_spacing_m": rmse, "mean_speed_mps": float(vf.mean()),
            "residual_accel_std_mps2": std, "residual_accel_tau_s": tau}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=Path, default=Path(__file__).resolve().parents[1].parent / "shared/data/ngsim_i80/pairs")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "ecotai/data/idm_ngsim_i80.csv")
    a = ap.parse_args()
    rng = np.random.default_rng(20260101)
    rows = [calibrate(p, rng) for p in sorted(a.pairs.glob("*.csv"))]
    cols = list(rows[0])
    with open(a.out, "w", newline="") as fh:
        fh.write("# IDM (delta = 4) calibrated per NGSIM I-80 pair by scripts/calibrate_idm_ngsim.py "
                 "(spacing RMSE); SI units\n")
        w = csv.writer(fh)
        w.writerow(cols)
        for r in rows:
            w.writerow([r["pair"]] + [f"{r[c]:.4f}" for c in cols[1:]])
    arr = {c: np.array([r[c] for r in rows]) for c in cols[1:]}
    for c, v in arr.items():
        print(f"{c:26s} median {np.median(v):8.3f}  p10 {np.percentile(v, 10):8.3f}  p90 {np.percentile(v, 90):8.3f}")
    print(f"{len(rows)} pairs -> {a.out}")


if __name__ == "__main__":
    main()
