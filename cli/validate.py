"""``ecotai validate fastsim``: cross-check the vehicle model against FASTSim."""

from __future__ import annotations

import sys
from pathlib import Path

import click
from ecotai.cli.common import echo_json


@click.group("validate")
def validate() -> None:
    """Validate the vehicle model against independent models.

    \b
    Example:
      ecotai validate fastsim
      ecotai validate fastsim --json
    """


@validate.command("fastsim")
@click.option("--fastsim-vehicle", default=None, metavar="FILE|RESOURCE",
              help="FASTSim vehicle (FASTSim-2 or -3 YAML, or a FASTSim resource name); "
                   "default: ../shared/data/fastsim/2020_EU_VW_Golf_1.5TSI.yaml.")
@click.option("--vehicle", "vehicle_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="ecotai vehicle TOML whose powertrain is used (default: the shipped one).")
@click.option("--cycles", default="udds,hwfet", show_default=True, help="Comma-separated EPA cycles.")
@click.option("--json", "as_json", is_flag=True, help="Print {\"rows\": [...]} as JSON.")
def fastsim(fastsim_vehicle: str | None, vehicle_path: Path | None, cycles: str, as_json: bool) -> None:
    """Compare positive tractive energy (target 2 %) and conventional-mode fuel (15 %) with FASTSim.

    The ecotai car takes the FASTSim vehicle's mass, drag, rolling resistance, wheel radius
    and inertia, air density and aux load; its own engine and 6AT run with the BSG disabled.
    Exit code 1 when a row misses its tolerance.

    \b
    Example:
      ecotai validate fastsim
      ecotai validate fastsim --json
      ecotai validate fastsim --fastsim-vehicle 2012_Ford_Fusion.yaml --cycles udds
    """
    from ecotai.cycles import CYCLES
    from ecotai.errors import EcotaiError
    from ecotai.validation import fastsim_crosscheck
    from ecotai.vehicle import load_vehicle

    names = [c.strip().lower() for c in cycles.split(",") if c.strip()]
    bad = [c for c in names if c not in CYCLES]
    if bad or not names:
        raise EcotaiError(f"--cycles: unknown cycle {bad[0] if bad else '(none)'!r} (allowed: {', '.join(CYCLES)})")
    out = fastsim_crosscheck(load_vehicle(vehicle_path), fastsim_vehicle, tuple(names))
    if as_json:
        echo_json(out)
    else:
        m = out["matched"]
        click.echo(f"FASTSim cross-check with {out['vehicle']}: mass {m['mass_kg']:.0f} kg, CdA {m['cda_m2']:.3f} m^2, "
                   f"crr {m['rolling_resistance']:g}, wheel {m['wheel_radius_m']:.3f} m, aux {m['aux_power_w']:.0f} W")
        click.echo(f"{'cycle':6s} {'E_trac ecotai':>14s} {'FASTSim':>8s} {'err':>7s}   {'fuel ecotai':>12s} {'FASTSim':>8s} {'err':>7s}")
        for r in out["rows"]:
            click.echo(f"{r['cycle']:6s} {r['tractive_energy_mj']:11.3f} MJ {r['fastsim_tractive_energy_mj']:8.3f} "
                       f"{100 * r['tractive_energy_rel_err']:+6.2f}%   {r['fuel_l_per_100km']:6.2f} L/100 "
                       f"{r['fastsim_fuel_l_per_100km']:6.2f} {100 * r['fuel_rel_err']:+6.2f}%  "
                       f"{'ok' if r['passed'] else 'MISS'}")
    if not out["passed"]:
        sys.exit(1)
