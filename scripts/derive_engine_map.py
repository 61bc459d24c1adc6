"""Derive the 1.8 L turbo GDI fuel map shipped in ``ecotai/data/engine_map_1p8t.csv``.

Source: US EPA ALPHA benchmarking test points of the 2013 Ford 1.6 L EcoBoost
(turbocharged GDI), ``../shared/data/engine/epa_alpha_2013_ford_1.6l_ecoboost.csv``
(columns speed [rpm], torque [N m], fuel rate [g/s], BSFC, efficiency; the
headers contain line breaks). The points lie on 17 speed lines with 12-22
torque points each, from 3.8 N m up to the full-load torque of that speed.

Steps:

1. Per measured speed line, fit the Willans line (fuel = a + b T) to the
   lowest-load points (T <= 60 N m); its zero-fuel intercept -a/b is the
   motoring friction torque, used to extend the map below the lowest test
   point down to -friction (fuel 0 there: fuel cut-off).
2. Interpolate each speed line linearly in torque onto the regular torque
   grid; above the highest point extrapolate with the slope of the last three
   points (only used for bilinear interpolation next to the full-load curve).
3. Interpolate linearly in speed onto the regular speed grid; below the
   lowest (1001 rpm) and above the highest (5635 rpm) line extrapolate at
   constant fuel per revolution and torque (fuel rate proportional to speed).
4. Scale to 1.8 L at equal BMEP and BSFC: torque x (1.8 / 1.6), fuel rate x
   (1.8 / 1.6) at the same speed and scaled torque; friction and full-load
   torque scale likewise. (The production torque and power limits of the
   1.8 L calibration are applied at load time from the vehicle TOML.)

Usage: ``python scripts/derive_engine_map.py [--out ecotai/data/engine_map_1p8t.csv]``.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

SOURCE_NAME = "engine/epa_alpha_2013_ford_1.6l_ecoboost.csv"
SOURCE_DISPLACEMENT_L = 1.6  # Ford 1.6 L EcoBoost (Sigma-based, 1596 cc nominal 1.6 L)
TARGET_DISPLACEMENT_L = 1.8
SPEED_GRID_RPM = np.arange(750.0, 6250.0 + 1.0, 250.0)
TORQUE_GRID_NM = np.arange(-40.0, 300.0 + 1.0, 10.0)
WILLANS_MAX_NM = 60.0


def read_points(path: Path) -> np.ndarray:
    """Read the scattered test points as an (n, 3) array: rpm, N m, g/s."""
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    data = [[float(x) for x in r[:3]] for r in rows[1:] if r and r[0].strip()]
    return np.asarray(data, dtype=float)


def speed_lines(points: np.ndarray) -> list[dict]:
    """Per measured speed: sorted torque/fuel points, Willans friction, full load."""
    lines = []
    for rpm in np.unique(points[:, 0]):
        m = points[:, 0] == rpm
        t, f = points[m, 1], points[m, 2]
        order = np.argsort(t)
        t, f = t[order], f[order]
        low = t <= WILLANS_MAX_NM
        b, a = np.polyfit(t[low], f[low], 1)
        lines.append({"rpm": rpm, "t": t, "f": f, "a": a, "b": b, "friction": a / b, "tmax": t[-1]})
    return lines


def line_on_grid(line: dict, grid: np.ndarray) -> np.ndarray:
    """Fuel rate of one speed line on the torque grid (Willans below, slope above)."""
    t, f = line["t"], line["f"]
    out = np.interp(grid, t, f)
    below = grid < t[0]
    out[below] = np.maximum(line["a"] + line["b"] * grid[below], 0.0)
    slope = np.polyfit(t[-3:], f[-3:], 1)[0]
    above = grid > t[-1]
    out[above] = f[-1] + slope * (grid[above] - t[-1])
    return out


def derive(points: np.ndarray) -> dict[str, np.ndarray]:
    """The regular-grid 1.8 L map: speed, torque grid, fuel[speed, torque], full load, friction."""
    s = TARGET_DISPLACEMENT_L / SOURCE_DISPLACEMENT_L
    lines = speed_lines(points)
    rpm_meas = np.array([ln["rpm"] for ln in lines])
    # Work in the source engine's torque: the target grid torque T corresponds to T / s.
    src_grid = TORQUE_GRID_NM / s
    fuel_lines = np.array([line_on_grid(ln, src_grid) for ln in lines])  # [n_meas, n_torque]
    fric = np.array([ln["friction"] for ln in lines])
    tmax = np.array([ln["tmax"] for ln in lines])
    fuel = np.empty((SPEED_GRID_RPM.size, TORQUE_GRID_NM.size))
    for i, n in enumerate(SPEED_GRID_RPM):
        if n < rpm_meas[0]:
            fuel[i] = fuel_lines[0] * n / rpm_meas[0]
        elif n > rpm_meas[-1]:
            fuel[i] = fuel_lines[-1] * n / rpm_meas[-1]
        else:
            fuel[i] = [np.interp(n, rpm_meas, fuel_lines[:, j]) for j in range(TORQUE_GRID_NM.size)]
    friction = np.interp(SPEED_GRID_RPM, rpm_meas, fric)
    # Friction grows roughly linearly with speed: extrapolate with the end slopes.
    lo = SPEED_GRID_RPM < rpm_meas[0]
    friction[lo] = fric[0] + (fric[1] - fric[0]) / (rpm_meas[1] - rpm_meas[0]) * (SPEED_GRID_RPM[lo] - rpm_meas[0])
    hi = SPEED_GRID_RPM > rpm_meas[-1]
    friction[hi] = fric[-1] + (fric[-1] - fric[-2]) / (rpm_meas[-1] - rpm_meas[-2]) * (SPEED_GRID_RPM[hi] - rpm_meas[-1])
    full_load = np.interp(SPEED_GRID_RPM, rpm_meas, tmax)
    # Below 1001 rpm the full-load torque falls with speed (linear to 750 rpm from the 1001-1151 slope).
    full_load[lo] = tmax[0] + (tmax[1] - tmax[0]) / (rpm_meas[1] - rpm_meas[0]) * (SPEED_GRID_RPM[lo] - rpm_meas[0])
    full_load[hi] = tmax[-1] + (tmax[-1] - tmax[-2]) / (rpm_meas[-1] - rpm_meas[-2]) * (SPEED_GRID_RPM[hi] - rpm_meas[-1])
    friction *= s
    full_load *= s
    fuel *= s
    # Fuel cut-off below the motoring friction torque; never negative.
    fuel = np.where(TORQUE_GRID_NM[None, :] <= -friction[:, None], 0.0, np.maximum(fuel, 0.0))
    return {"speed_rpm": SPEED_GRID_RPM, "torque_nm": TORQUE_GRID_NM, "fuel_gps": fuel,
            "full_load_nm": full_load, "friction_nm": friction}


def write_map(table: dict[str, np.ndarray], out: Path) -> None:
    """Write the wide CSV: speed_rpm, full_load_nm, friction_nm, fuel at each grid torque."""
    header = ["speed_rpm", "full_load_nm", "friction_nm"] + [f"fuel_gps_at_{t:g}nm" for t in table["torque_nm"]]
    with out.open("w", newline="") as fh:
        fh.write(
            "# 1.8 L turbo GDI fuel-rate map [g/s] on a regular (speed, torque) grid, derived by\n"
            "# scripts/derive_engine_map.py from US EPA ALPHA test points of the 2013 Ford 1.6 L\n"
            f"# EcoBoost ({SOURCE_NAME} in the shared reference data), scaled to\n"
            f"# {TARGET_DISPLACEMENT_L} L at equal BMEP and BSFC (torque and fuel x {TARGET_DISPLACEMENT_L / SOURCE_DISPLACEMENT_L:.4f}).\n"
            "# friction_nm: Willans-line motoring friction; full_load_nm: measured full load (scaled);\n"
            "# fuel is 0 at or below -friction_nm (fuel cut-off). Regenerate: python scripts/derive_engine_map.py\n"
        )
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header)
        for i, n in enumerate(table["speed_rpm"]):
            w.writerow([f"{n:g}", f"{table['full_load_nm'][i]:.2f}", f"{table['friction_nm'][i]:.2f}"]
                       + [f"{x:.5f}" for x in table["fuel_gps"][i]])


def main() -> None:
    from ecotai.paths import shared_data_dir

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "ecotai" / "data" / "engine_map_1p8t.csv")
    args = ap.parse_args()
    table = derive(read_points(shared_data_dir() / SOURCE_NAME))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_map(table, args.out)
    print(f"wrote {args.out} ({table['speed_rpm'].size} speeds x {table['torque_nm'].size} torques)")


if __name__ == "__main__":
    main()
