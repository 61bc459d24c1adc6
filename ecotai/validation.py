"""Cross-check of the vehicle model against FASTSim (NREL), an independent simulator.

The ecotai car gets the road-load parameters of a FASTSim vehicle — mass,
drag coefficient, frontal area, rolling resistance, wheel radius, wheel
inertia (as a rotating-mass factor), auxiliary load, and the air density
FASTSim's drag power implies (about 1.17 kg/m^3 for its default ambient) — and
both simulators drive the same EPA cycle. Compared per cycle:

- positive tractive energy at the wheels (same road load: should agree
  within 2 %, differences come only from time discretization);
- fuel in conventional mode (BSG disabled) as fuel energy (LHV x mass, so
  the two fuel property conventions cannot bias it): different engines and
  transmissions, so agreement within 15 % is the plausibility target.

FASTSim runs through its Python API: ``Vehicle.from_file`` (FASTSim-3
format) or ``Vehicle.from_f2_file`` (FASTSim-2 database files like the shipped
VW Golf), ``Cycle.from_str(csv, "csv")``, ``SimDrive(veh, cyc).run()`` and
``SimDrive.to_dataframe()``.
"""

from __future__ import annotations

import dataclasses
import warnings
from importlib import resources
from pathlib import Path

import numpy as np

from ecotai.cycles import fuel_l_per_100km, load_cycle, positive_tractive_energy_j, run_cycle
from ecotai.errors import EcotaiError

DEFAULT_FASTSIM_VEHICLE = "fastsim/2020_EU_VW_Golf_1.5TSI.yaml"
VALIDATION_CYCLES = ("udds", "hwfet")
TRACTIVE_TOLERANCE = 0.02
FUEL_TOLERANCE = 0.15


def _fastsim():
    try:
        import fastsim
    except ImportError:  # pragma: no cover - fastsim is a test dependency
        raise EcotaiError("fastsim is not installed (pip install 'ecotai[test]')") from None
    return fastsim


def load_fastsim_vehicle(path: str | Path | None = None):
    """A FASTSim ``Vehicle`` from a file (FASTSim-3 or -2 YAML) or a FASTSim resource name."""
    fs = _fastsim()
    p = Path(str(resources.files("ecotai") / "data" / DEFAULT_FASTSIM_VEHICLE)) if path is None else Path(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if p.is_file():
            try:
                return fs.Vehicle.from_file(str(p))
            except Exception:
                try:
                    return fs.Vehicle.from_f2_file(str(p))
                except Exception as exc:
                    raise EcotaiError(f"{p}: not a FASTSim vehicle file ({str(exc).splitlines()[0][:200]})") from None
        names = [str(r) for r in fs.Vehicle.list_resources()]
        if str(path) in names:
            return fs.Vehicle.from_resource(str(path))
    raise EcotaiError(f"FASTSim vehicle not found: {p} (a file, or one of: {', '.join(names)})")


def _fastsim_cycle(fs, name: str):
    path = Path(str(resources.files("ecotai") / "data" / "cycles" / f"{name}.csv"))
    lines = path.read_text().splitlines()
    text = "\n".join(",".join(line.split(",")[:3]) for line in lines) + "\n"  # cycSecs, cycMps, cycGrade
    return fs.Cycle.from_str(text, "csv")


def run_fastsim(veh, cycle_name: str) -> dict:
    """Run FASTSim over an EPA cycle; returns its time, tractive power, fuel energy, mass, air density."""
    fs = _fastsim()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sd = fs.SimDrive(veh, _fastsim_cycle(fs, cycle_name))
        sd.run()
        df = sd.to_dataframe()
    fuel_cols = [c for c in df.columns if c.endswith("fc.history.energy_fuel_joules")]
    if not fuel_cols:
        raise EcotaiError("the FASTSim vehicle has no fuel converter (use a conventional vehicle)")
    t = df["veh.history.time_seconds"].to_numpy()
    p = df["veh.history.pwr_tractive_watts"].to_numpy()
    dt = np.diff(t, prepend=t[0])
    # FASTSim's effective air density: its drag power over 0.5 Cd A v_avg^3 (v_avg = step mean speed).
    ch = veh.to_dict()["chassis"]
    v = df["veh.history.speed_ach_meters_per_second"].to_numpy()
    v_avg = 0.5 * (v[1:] + v[:-1])
    moving = v_avg > 1.0
    p_drag = df["veh.history.pwr_drag_watts"].to_numpy()[1:]
    cda = float(ch["drag_coef"]) * float(ch["frontal_area_square_meters"])
    rho = float(np.median(p_drag[moving] / (0.5 * cda * v_avg[moving] ** 3))) if moving.any() else 1.2
    return {
        "time_s": t,
        "tractive_power_w": p,
        "positive_tractive_energy_j": float(np.sum(np.maximum(p, 0.0) * dt)),
        "fuel_energy_j": float(df[fuel_cols[0]].to_numpy()[-1]),
        "distance_m": float(df["veh.history.dist_meters"].to_numpy()[-1]),
        "mass_kg": float(np.nanmedian(df["veh.history.mass_kilograms"].to_numpy())),
        "air_density_kgpm3": rho,
    }


def matched_params(params, veh, fs_run: dict):
    """The ecotai vehicle with the FASTSim vehicle's road load and aux load, BSG disabled."""
    d = veh.to_dict()
    ch = d["chassis"]
    m = fs_run["mass_kg"] if np.isfinite(fs_run["mass_kg"]) else float(d.get("mass_kilograms") or np.nan)
    if not np.isfinite(m) or m <= 0:
        raise EcotaiError("the FASTSim vehicle has no usable mass")
    r = float(ch["wheel_radius_meters"])
    inertia = float(ch["wheel_inertia_kilogram_square_meters"]) * float(ch["num_wheels"])
    body = dataclasses.replace(
        params.body, mass_kg=m, drag_coefficient=float(ch["drag_coef"]),
        frontal_area_m2=float(ch["frontal_area_square_meters"]), rolling_resistance=float(ch["wheel_rr_coef"]),
        wheel_radius_m=r, rotating_inertia_factor=1.0 + inertia / (r * r * m),
        air_density_kgpm3=fs_run["air_density_kgpm3"])
    aux = dataclasses.replace(params.aux, power_w=float(d.get("pwr_aux_base_watts", params.aux.power_w)),
                              alternator_efficiency=1.0)  # FASTSim takes aux power straight off the engine
    return dataclasses.replace(params, body=body, aux=aux).with_bsg(False)


def fastsim_crosscheck(params, fastsim_vehicle: str | Path | None = None, cycles=VALIDATION_CYCLES,
                       progress: bool = False) -> dict:
    """Compare ecotai and FASTSim per cycle; returns ``{"vehicle", "rows": [...], "passed"}``."""
    veh = load_fastsim_vehicle(fastsim_vehicle)
    if not cycles:
        raise EcotaiError("no cycles to compare")
    rows = []
    for name in cycles:
        fs_run = run_fastsim(veh, name)
        p = matched_params(params, veh, fs_run)
        run = run_cycle(p, load_cycle(name), progress=progress)
        e_ours = positive_tractive_energy_j(run)
        e_fs = fs_run["positive_tractive_energy_j"]
        fuel_g = float(run.fuel_g[-1])
        fuel_j = fuel_g * p.engine.fuel_lhv_mjpkg * 1e3
        fs_fuel_g = fs_run["fuel_energy_j"] / (p.engine.fuel_lhv_mjpkg * 1e3)
        dist = float(run.position_m[-1])
        te_err = e_ours / e_fs - 1.0
        fuel_err = fuel_j / fs_run["fuel_energy_j"] - 1.0
        rows.append({
            "cycle": name,
            "tractive_energy_mj": e_ours / 1e6,
            "fastsim_tractive_energy_mj": e_fs / 1e6,
            "tractive_energy_rel_err": te_err,
            "fuel_energy_mj": fuel_j / 1e6,
            "fastsim_fuel_energy_mj": fs_run["fuel_energy_j"] / 1e6,
            "fuel_rel_err": fuel_err,
            "fuel_l_per_100km": fuel_l_per_100km(p, fuel_g, dist),
            "fastsim_fuel_l_per_100km": fuel_l_per_100km(p, fs_fuel_g, fs_run["distance_m"]),
            "distance_km": dist / 1e3,
            "fastsim_distance_km": fs_run["distance_m"] / 1e3,
            "trace_rmse_mps": run.summary["trace_rmse_mps"],
            "passed": abs(te_err) <= TRACTIVE_TOLERANCE and abs(fuel_err) <= FUEL_TOLERANCE,
        })
    return {
        "vehicle": str(veh.to_dict().get("name", fastsim_vehicle)),
        "matched": {"mass_kg": p.body.mass_kg, "cda_m2": p.body.cda_m2,
                    "rolling_resistance": p.body.rolling_resistance, "wheel_radius_m": p.body.wheel_radius_m,
                    "rotating_inertia_factor": p.body.rotating_inertia_factor,
                    "air_density_kgpm3": p.body.air_density_kgpm3, "aux_power_w": p.aux.power_w},
        "tolerances": {"tractive_energy_rel_err": TRACTIVE_TOLERANCE, "fuel_rel_err": FUEL_TOLERANCE},
        "rows": rows,
        "passed": all(r["passed"] for r in rows),
    }
